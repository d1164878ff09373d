//! The FMI 3.0 packages: `<modelIdentifier>-fmi3.fmu` beside each FMI 2.0 `<modelIdentifier>.fmu`.
//!
//! Both hold the same shared library (it exports the `fmi2*` and the `fmi3*` functions, see
//! `fmi_export::fmi3`) and the same resources and documentation; they differ in
//! `modelDescription.xml`, written by the crate's describe tool with `--fmi3` (array variables,
//! an instantiation token). One binary for both standards keeps one build per platform and makes
//! a model's FMI 2.0 and FMI 3.0 FMUs compute the same thing by construction.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::{Failure, Fmu, add_file, add_folder, io, stage_resources};

/// Which standards `build-fmu` packages (`--fmi`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Standards {
    /// FMI 2.0 only: `<name>.fmu`.
    #[value(name = "2")]
    Fmi2,
    /// FMI 3.0 only: `<name>-fmi3.fmu`.
    #[value(name = "3")]
    Fmi3,
    /// Both.
    Both,
}

impl Standards {
    pub fn fmi2(self) -> bool {
        self != Standards::Fmi3
    }

    pub fn fmi3(self) -> bool {
        self != Standards::Fmi2
    }
}

/// The file name of a model's FMI 3.0 FMU.
pub fn file_name(model_identifier: &str) -> String {
    format!("{model_identifier}-fmi3.fmu")
}

/// The FMI 3.0 platform tuple (FMI 3.0 §2.5.1.1, `<arch>-<os>`) of an FMI 2.0 binaries folder.
pub fn platform_folder(fmi2_folder: &str) -> Option<&'static str> {
    match fmi2_folder {
        "linux64" => Some("x86_64-linux"),
        "win64" => Some("x86_64-windows"),
        "darwin64" => Some("x86_64-darwin"),
        "aarch64-darwin" => Some("aarch64-darwin"),
        _ => None,
    }
}

/// Packages `fmu` as an FMI 3.0 co-simulation FMU in `out`, with `binaries` (built library, entry
/// name under `binaries/<platform tuple>/`, the same libraries as the FMI 2.0 FMU); returns its
/// path.
pub fn package(
    fmu: &Fmu,
    robot_toml: &str,
    target: &Path,
    out: &Path,
    binaries: &[(PathBuf, String)],
) -> Result<PathBuf, Failure> {
    let release = target.join("release");
    let stage = target.join("fmu-stage").join(format!(
        "{}-fmi3-{}",
        fmu.model_identifier,
        std::process::id()
    ));
    if stage.exists() {
        fs::remove_dir_all(&stage).map_err(io(&stage))?;
    }
    let resources = stage.join("resources");
    fs::create_dir_all(&resources).map_err(io(&resources))?;
    stage_resources(fmu, robot_toml, &resources)?;

    let describe = release.join(format!("{}-describe", fmu.crate_name));
    let output = Command::new(&describe)
        .arg(&resources)
        .arg(&stage)
        .arg("--fmi3")
        .output()
        .map_err(|source| Failure::Spawn {
            program: describe.display().to_string(),
            source,
        })?;
    if !output.status.success() {
        return Err(Failure::Describe {
            fmu: format!("{} (FMI 3.0)", fmu.model_identifier),
            message: String::from_utf8_lossy(&output.stderr).trim().to_owned(),
        });
    }

    let fmu_path = out.join(file_name(&fmu.model_identifier));
    let partial = out.join(format!(
        ".{}.{}",
        file_name(&fmu.model_identifier),
        std::process::id()
    ));
    let file = fs::File::create(&partial).map_err(io(&partial))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    add_file(
        &mut zip,
        &stage.join("modelDescription.xml"),
        "modelDescription.xml",
        options,
        &fmu_path,
    )?;
    for (library, entry) in binaries {
        add_file(
            &mut zip,
            library,
            entry,
            options.unix_permissions(0o755),
            &fmu_path,
        )?;
    }
    add_folder(&mut zip, &resources, "resources", options, &fmu_path)?;
    let documentation = stage.join("documentation");
    if documentation.is_dir() {
        add_folder(
            &mut zip,
            &documentation,
            "documentation",
            options,
            &fmu_path,
        )?;
    }
    zip.finish().map_err(|source| Failure::Zip {
        path: fmu_path.clone(),
        source,
    })?;
    fs::rename(&partial, &fmu_path).map_err(io(&fmu_path))?;
    fs::remove_dir_all(&stage).map_err(io(&stage))?;
    Ok(fmu_path)
}
