//! The host's refusals, on packages made here (no built FMU needed): each names the file and
//! what is wrong with it; a missing FMU names the command that builds it.
use std::io::Write;

use super::*;

fn scratch(name: &str) -> Unpacked {
    Unpacked(fresh_folder(name).unwrap())
}

fn zip_with(path: &Path, entries: &[(&str, &str)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, text) in entries {
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        zip.start_file(*name, options).unwrap();
        zip.write_all(text.as_bytes()).unwrap();
    }
    zip.finish().unwrap();
}

fn open_error(path: &Path) -> String {
    match Fmu::open(path) {
        Ok(_) => panic!("{} opened", path.display()),
        Err(e) => e.to_string(),
    }
}

const XML: &str = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <CoSimulation modelIdentifier="M"/><ModelVariables/></fmiModelDescription>"#;

#[test]
fn a_missing_fmu_names_the_build_command() {
    let dir = scratch("missing");
    let path = dir.0.join("Plant.fmu");
    let message = open_error(&path);
    assert!(message.contains(&*path.to_string_lossy()), "{message}");
    assert!(message.contains(BUILD_COMMAND), "{message}");
    assert!(message.contains("FJR_FMU_DIR"), "{message}");
}

#[test]
fn a_file_that_is_not_a_zip_is_refused() {
    let dir = scratch("notzip");
    let path = dir.0.join("Plant.fmu");
    std::fs::write(&path, "no zip here").unwrap();
    let message = open_error(&path);
    assert!(message.contains("not a zip"), "{message}");
}

#[test]
fn a_zip_without_model_description_is_refused() {
    let dir = scratch("nomd");
    let path = dir.0.join("Plant.fmu");
    zip_with(&path, &[("resources/x.txt", "x")]);
    let message = open_error(&path);
    assert!(message.contains("modelDescription.xml"), "{message}");
}

#[test]
fn an_fmu_without_this_platforms_library_is_refused() {
    let dir = scratch("nobin");
    let path = dir.0.join("M.fmu");
    zip_with(&path, &[("modelDescription.xml", XML)]);
    let message = open_error(&path);
    let (platform, extension) = PLATFORM.unwrap();
    assert!(
        message.contains(&format!("no binaries/{platform}/M.{extension}")),
        "{message}"
    );
}

#[test]
fn a_library_that_does_not_load_is_refused_and_the_folder_removed() {
    let dir = scratch("badbin");
    let path = dir.0.join("M.fmu");
    let (platform, extension) = PLATFORM.unwrap();
    let entry = format!("binaries/{platform}/M.{extension}");
    zip_with(&path, &[("modelDescription.xml", XML), (&entry, "not ELF")]);
    let before = unpacked_folders("M");
    let message = open_error(&path);
    assert!(message.starts_with("loading "), "{message}");
    assert_eq!(
        unpacked_folders("M"),
        before,
        "the unpacked folder is removed"
    );
}

fn unpacked_folders(model: &str) -> usize {
    let prefix = format!("fmi-host-{}-", std::process::id());
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with(&prefix) && name.ends_with(&format!("-{model}"))
        })
        .count()
}

#[test]
fn file_uris_percent_encode_what_is_not_unreserved() {
    assert_eq!(
        file_uri(Path::new("/tmp/a b/résumé")),
        "file:///tmp/a%20b/r%C3%A9sum%C3%A9"
    );
    assert_eq!(
        file_uri(Path::new(r"C:\x\y")),
        "file:///C:/x/y",
        "a Windows path"
    );
}

#[test]
fn process_cpu_time_counts_this_process_work() {
    let Some(t0) = process_cpu_time() else {
        return; // not offered on this platform
    };
    let mut x = 0.0f64;
    let start = std::time::Instant::now();
    while start.elapsed().as_secs_f64() < 0.05 {
        x = std::hint::black_box(x + 1.0);
    }
    let used = process_cpu_time().unwrap() - t0;
    assert!(used > 0.0 && used < 1.0, "{used}");
}
