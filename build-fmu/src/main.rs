//! `build-fmu`: builds the FMU crates in release mode and packages each as a `.fmu`.
//!
//! For every FMU: `cargo build --release` of its crate (the shared library and its describe tool),
//! the robot description staged as `resources/robot.toml`, the model description and
//! documentation written by the crate's describe tool (the same code the binary runs), and a
//! deflated zip with `modelDescription.xml`, `binaries/linux64/<modelIdentifier>.so`,
//! `resources/` and `documentation/`.
//!
//! Then, for each controller, the closed loop Trajectory -> controller -> Plant as an SSP 1.0
//! package (`ClosedLoop-Dafc.ssp`, `ClosedLoop-Mfpic.ssp`): the system structure derived from the
//! three staged model descriptions (see `ssp`), the three `.fmu` files under `resources/`. An SSP
//! is written only when its three FMUs were built in this run (`--only` may leave it out; then an
//! older one whose FMUs were rebuilt is removed, as it would hold stale copies); `--no-ssp` skips
//! them.
#![forbid(unsafe_code)]

mod fmi3;
mod interface;
mod ssp;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use clap::Parser;
use flexible_robot::{RESOURCE_FILE, RobotDescription};

/// One closed loop packaged as SSP: its file and its controller (model identifier).
struct ClosedLoop {
    file_name: &'static str,
    controller: &'static str,
}

const TRAJECTORY: &str = "Trajectory";
const PLANT: &str = "Plant";

const LOOPS: [ClosedLoop; 2] = [
    ClosedLoop {
        file_name: "ClosedLoop-Dafc.ssp",
        controller: "Dafc",
    },
    ClosedLoop {
        file_name: "ClosedLoop-Mfpic.ssp",
        controller: "Mfpic",
    },
];

/// One FMU of the project: its crate and model identifier.
struct Fmu {
    crate_name: &'static str,
    model_identifier: &'static str,
}

const FMUS: [Fmu; 4] = [
    Fmu {
        crate_name: "fmu-trajectory",
        model_identifier: "Trajectory",
    },
    Fmu {
        crate_name: "fmu-plant",
        model_identifier: "Plant",
    },
    Fmu {
        crate_name: "fmu-dafc",
        model_identifier: "Dafc",
    },
    Fmu {
        crate_name: "fmu-mfpic",
        model_identifier: "Mfpic",
    },
];

#[derive(Parser)]
#[command(version, about = "Build the project's FMI 2.0 co-simulation FMUs")]
struct Args {
    /// Robot description (TOML) the FMUs are built for; default: the paper's SCARA.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Folder the .fmu files are written to.
    #[arg(long, value_name = "DIR", default_value = "target/fmu")]
    out: PathBuf,
    /// Build only these FMUs (model identifiers: Trajectory, Plant, Dafc, Mfpic).
    #[arg(long, value_name = "NAME")]
    only: Vec<String>,
    /// Do not write the closed-loop SSP packages (ClosedLoop-Dafc.ssp, ClosedLoop-Mfpic.ssp).
    #[arg(long)]
    no_ssp: bool,
    /// Which standards to package: 2 (`Plant.fmu`), 3 (`Plant-fmi3.fmu`) or both.
    #[arg(long, value_enum, default_value = "both")]
    fmi: fmi3::Standards,
}

#[derive(Debug, thiserror::Error)]
enum Failure {
    #[error("robot description {path}: {message}")]
    Robot { path: PathBuf, message: String },
    #[error("unknown FMU `{0}` (known: Trajectory, Plant, Dafc, Mfpic)")]
    UnknownFmu(String),
    #[error("`cargo build --release` of {crates} failed (exit status {status})")]
    Build { crates: String, status: String },
    #[error("could not run {program}: {source}")]
    Spawn {
        program: String,
        source: std::io::Error,
    },
    #[error("the model description of {fmu} failed: {message}")]
    Describe { fmu: String, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing {path}: {source}")]
    Zip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
    #[error("the model description of {fmu}: {source}")]
    Interface {
        fmu: String,
        source: interface::Error,
    },
    #[error("{ssp}: {source}")]
    Ssp {
        ssp: String,
        source: Box<ssp::Error>,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Failure + '_ {
    move |source| Failure::Io {
        path: path.to_owned(),
        source,
    }
}

/// The workspace root (this crate's parent folder).
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("build-fmu lives inside the workspace")
        .to_owned()
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root.join(p) })
        .unwrap_or_else(|| root.join("target"))
}

fn cargo_build(root: &Path, fmus: &[&Fmu]) -> Result<(), Failure> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut command = Command::new(&cargo);
    command
        .current_dir(root)
        .args(["build", "--release", "--quiet"]);
    for fmu in fmus {
        command.args(["-p", fmu.crate_name]);
    }
    let status = command.status().map_err(|source| Failure::Spawn {
        program: cargo.clone(),
        source,
    })?;
    if status.success() {
        Ok(())
    } else {
        Err(Failure::Build {
            crates: fmus
                .iter()
                .map(|f| f.crate_name)
                .collect::<Vec<_>>()
                .join(", "),
            status: status.to_string(),
        })
    }
}

/// Adds every file below `folder` to the zip under `prefix/`, in sorted order.
fn add_folder(
    zip: &mut zip::ZipWriter<fs::File>,
    folder: &Path,
    prefix: &str,
    options: zip::write::SimpleFileOptions,
    fmu_path: &Path,
) -> Result<(), Failure> {
    let mut entries: Vec<_> = fs::read_dir(folder)
        .map_err(io(folder))?
        .collect::<Result<_, _>>()
        .map_err(io(folder))?;
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let path = entry.path();
        let name = format!("{prefix}/{}", entry.file_name().to_string_lossy());
        if path.is_dir() {
            add_folder(zip, &path, &name, options, fmu_path)?;
        } else {
            add_file(zip, &path, &name, options, fmu_path)?;
        }
    }
    Ok(())
}

fn add_file(
    zip: &mut zip::ZipWriter<fs::File>,
    path: &Path,
    name: &str,
    options: zip::write::SimpleFileOptions,
    fmu_path: &Path,
) -> Result<(), Failure> {
    let zip_error = |source| Failure::Zip {
        path: fmu_path.to_owned(),
        source,
    };
    let bytes = fs::read(path).map_err(io(path))?;
    zip.start_file(name, options).map_err(zip_error)?;
    zip.write_all(&bytes).map_err(io(fmu_path))?;
    Ok(())
}

/// A packaged FMU: where it is and the model description it holds.
struct Packaged {
    path: PathBuf,
    model_description: String,
}

fn package(fmu: &Fmu, robot_toml: &str, target: &Path, out: &Path) -> Result<Packaged, Failure> {
    let release = target.join("release");
    // A staging folder of this run only, so that concurrent runs cannot mix robots.
    let stage =
        target
            .join("fmu-stage")
            .join(format!("{}-{}", fmu.model_identifier, std::process::id()));
    if stage.exists() {
        fs::remove_dir_all(&stage).map_err(io(&stage))?;
    }
    let resources = stage.join("resources");
    fs::create_dir_all(&resources).map_err(io(&resources))?;
    let robot_file = resources.join(RESOURCE_FILE);
    fs::write(&robot_file, robot_toml).map_err(io(&robot_file))?;

    let describe = release.join(format!("{}-describe", fmu.crate_name));
    let output = Command::new(&describe)
        .arg(&resources)
        .arg(&stage)
        .output()
        .map_err(|source| Failure::Spawn {
            program: describe.display().to_string(),
            source,
        })?;
    if !output.status.success() {
        return Err(Failure::Describe {
            fmu: fmu.model_identifier.into(),
            message: String::from_utf8_lossy(&output.stderr).trim().to_owned(),
        });
    }

    let library = release.join(format!("lib{}.so", fmu.crate_name.replace('-', "_")));
    let fmu_path = out.join(format!("{}.fmu", fmu.model_identifier));
    // Written beside the target and renamed at the end: a reader never sees half a zip.
    let partial = out.join(format!(
        ".{}.fmu.{}",
        fmu.model_identifier,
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
    add_file(
        &mut zip,
        &library,
        &format!("binaries/linux64/{}.so", fmu.model_identifier),
        options.unix_permissions(0o755),
        &fmu_path,
    )?;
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
    let model_description_path = stage.join("modelDescription.xml");
    let model_description =
        fs::read_to_string(&model_description_path).map_err(io(&model_description_path))?;
    fs::rename(&partial, &fmu_path).map_err(io(&fmu_path))?;
    fs::remove_dir_all(&stage).map_err(io(&stage))?;
    Ok(Packaged {
        path: fmu_path,
        model_description,
    })
}

/// Writes `out/<loop file>` from the three packaged FMUs.
fn package_ssp(
    closed_loop: &ClosedLoop,
    fmus: [&Packaged; 3],
    out: &Path,
) -> Result<PathBuf, Failure> {
    let [trajectory, controller, plant] = fmus.map(|p| {
        interface::Interface::parse(&p.model_description).map_err(|source| Failure::Interface {
            fmu: p.path.display().to_string(),
            source,
        })
    });
    let (trajectory, controller, plant) = (trajectory?, controller?, plant?);
    let name = closed_loop.file_name.trim_end_matches(".ssp");
    let ssp_failure = |source| Failure::Ssp {
        ssp: closed_loop.file_name.into(),
        source: Box::new(source),
    };
    let ssd = ssp::closed_loop(name, &trajectory, &controller, &plant)
        .and_then(|ssd| ssd.to_xml())
        .map_err(ssp_failure)?;
    let resources: Vec<(String, PathBuf)> = [&trajectory, &controller, &plant]
        .iter()
        .zip(fmus)
        .map(|(i, p)| (format!("{}.fmu", i.model_identifier), p.path.clone()))
        .collect();
    let path = out.join(closed_loop.file_name);
    ssp::write_ssp(&path, &ssd, &resources).map_err(ssp_failure)?;
    Ok(path)
}

fn run(args: Args) -> Result<(), Failure> {
    let root = workspace_root();
    let robot_toml = match &args.robot {
        Some(path) => {
            let text = fs::read_to_string(path).map_err(|e| Failure::Robot {
                path: path.clone(),
                message: e.to_string(),
            })?;
            RobotDescription::from_toml_str(&text).map_err(|e| Failure::Robot {
                path: path.clone(),
                message: e.to_string(),
            })?;
            text
        }
        None => flexible_robot::description::SCARA_TOML.to_owned(),
    };
    let selected: Vec<&Fmu> = if args.only.is_empty() {
        FMUS.iter().collect()
    } else {
        args.only
            .iter()
            .map(|name| {
                FMUS.iter()
                    .find(|f| f.model_identifier.eq_ignore_ascii_case(name))
                    .ok_or_else(|| Failure::UnknownFmu(name.clone()))
            })
            .collect::<Result<_, _>>()?
    };
    cargo_build(&root, &selected)?;
    let out = if args.out.is_absolute() {
        args.out.clone()
    } else {
        std::env::current_dir()
            .map_err(io(Path::new(".")))?
            .join(&args.out)
    };
    fs::create_dir_all(&out).map_err(io(&out))?;
    let target = target_dir(&root);
    let mut built: Vec<(&str, Packaged)> = Vec::new();
    for fmu in selected {
        if args.fmi.fmi3() {
            let binaries = [fmi3::host_binary(fmu, &target)];
            let path = fmi3::package(fmu, &robot_toml, &target, &out, &binaries)?;
            println!("{}", path.display());
        }
        if !args.fmi.fmi2() {
            continue;
        }
        let packaged = package(fmu, &robot_toml, &target, &out)?;
        println!("{}", packaged.path.display());
        built.push((fmu.model_identifier, packaged));
    }
    let find = |id: &str| built.iter().find(|(b, _)| *b == id).map(|(_, p)| p);
    for closed_loop in &LOOPS {
        let needed = [TRAJECTORY, closed_loop.controller, PLANT];
        let path = out.join(closed_loop.file_name);
        if let (false, [Some(t), Some(c), Some(p)]) = (args.no_ssp, needed.map(find)) {
            let path = package_ssp(closed_loop, [t, c, p], &out)?;
            println!("{}", path.display());
            continue;
        }
        let reason = if args.no_ssp {
            "--no-ssp".to_owned()
        } else {
            let missing: Vec<&str> = needed.into_iter().filter(|id| find(id).is_none()).collect();
            format!("{} not built in this run", missing.join(", "))
        };
        let rebuilt: Vec<&str> = needed.into_iter().filter(|id| find(id).is_some()).collect();
        if !rebuilt.is_empty() && path.exists() {
            fs::remove_file(&path).map_err(io(&path))?;
            eprintln!(
                "build-fmu: removed {}: its copies of {} are older than the ones just built ({reason})",
                path.display(),
                rebuilt.join(", ")
            );
        } else if !args.no_ssp {
            eprintln!("build-fmu: skipped {}: {reason}", closed_loop.file_name);
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("build-fmu: error: {failure}");
            ExitCode::FAILURE
        }
    }
}
