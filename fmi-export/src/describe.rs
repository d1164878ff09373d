//! The describe tool of an FMU crate: writes the FMU's `modelDescription.xml` and documentation
//! from the same code its binary runs. `build-fmu` calls it for every FMU it packages.
//!
//! (The description is not produced by the shared library itself, which exports `fmi2*` symbols
//! only, nor by linking every model into `build-fmu`, which would define each `fmi2*` symbol once
//! per model.)

use std::path::Path;

use crate::model::Model;
use crate::model_description;

/// Writes `modelDescription.xml` (and `documentation/index.html` when the model has documentation)
/// into `out`, for the configuration read from `resources`.
pub fn write_description<M: Model>(resources: &Path, out: &Path) -> Result<(), String> {
    let config = M::configure(Some(resources)).map_err(|e| e.to_string())?;
    let description = model_description::<M>(&config);
    let xml = description.to_xml().map_err(|e| {
        format!(
            "the model description of {} does not check out: {e}",
            M::model_identifier(&config)
        )
    })?;
    crate::description::xml::parse(&xml)
        .map_err(|e| format!("the written XML does not read back: {e}"))?;
    write_files::<M>(&config, &xml, out)
}

/// Writes `xml` as `out/modelDescription.xml` and the model's documentation beside it.
pub(crate) fn write_files<M: Model>(
    config: &M::Config,
    xml: &str,
    out: &Path,
) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let file = out.join("modelDescription.xml");
    std::fs::write(&file, xml).map_err(|e| format!("{}: {e}", file.display()))?;
    if let Some(text) = M::documentation(config) {
        let folder = out.join("documentation");
        std::fs::create_dir_all(&folder).map_err(|e| format!("{}: {e}", folder.display()))?;
        let html = format!(
            "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{id}</title></head>\n<body><h1>{id}</h1>\n<pre>{}</pre>\n</body></html>\n",
            escape_html(&text),
            id = M::model_identifier(config),
        );
        let file = folder.join("index.html");
        std::fs::write(&file, html).map_err(|e| format!("{}: {e}", file.display()))?;
    }
    Ok(())
}

fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// `main` of an FMU crate's describe binary: `<resources-dir> <output-dir> [--fmi3]` (FMI 2.0
/// unless `--fmi3`).
pub fn main<M: Model>() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let fmi3 = args.len() == 4 && args[3] == "--fmi3";
    if !(args.len() == 3 || fmi3) {
        eprintln!("usage: {} <resources-dir> <output-dir> [--fmi3]", args[0]);
        return std::process::ExitCode::from(2);
    }
    let write = if fmi3 {
        crate::fmi3::write_description::<M>
    } else {
        write_description::<M>
    };
    match write(Path::new(&args[1]), Path::new(&args[2])) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            std::process::ExitCode::FAILURE
        }
    }
}
