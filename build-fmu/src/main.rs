//! `build-fmu`: builds the FMU crates in release mode and packages each as a `.fmu`.
//!
//! For every FMU: `cargo build --release` of its crate (the shared library and its describe tool),
//! the robot description staged as `resources/robot.toml`, the model description and
//! documentation written by the crate's describe tool (the same code the binary runs), and a
//! deflated zip with `modelDescription.xml`, `binaries/<platform>/<modelIdentifier>.<ext>` for
//! each platform of `--platforms` (see `platform`: linux64, win64, darwin64, aarch64-darwin, each
//! cross-built from this machine, or `native`), `resources/` and `documentation/` (FMI 2.0.4 §2.3).
//!
//! The workspace is the one around the current directory (`cargo locate-project`), found at run
//! time: a copied or moved checkout packages its own code.
//!
//! Then, for each controller, the closed loop Trajectory -> controller -> Plant as an SSP 1.0
//! package (`ClosedLoop-Dafc.ssp`, `ClosedLoop-Mfpic.ssp`): the system structure derived from the
//! three staged model descriptions (see `ssp`), the three `.fmu` files under `resources/`. An SSP
//! is written only when its three FMUs were built in this run (`--only` may leave it out; then an
//! older one whose FMUs were rebuilt is removed, as it would hold stale copies); `--no-ssp` skips
//! them.
#![forbid(unsafe_code)]

mod docs;
mod fmi3;
mod icon;
mod interface;
mod platform;
mod presets;
mod ssp;
mod step_check;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use clap::Parser;
use flexible_robot::{RESOURCE_FILE, RobotDescription, naming};
use fmi3::Version;
use platform::{Platform, Tools};

/// One closed loop packaged as SSP: its file and its controller (model identifier).
struct ClosedLoop {
    file_name: &'static str,
    /// The SSD's and the system's name: an identifier (see `ssp::is_identifier`).
    system_name: &'static str,
    controller: &'static str,
}

const TRAJECTORY: &str = "Trajectory";
const PLANT: &str = "Plant";

const LOOPS: [ClosedLoop; 2] = [
    ClosedLoop {
        file_name: "ClosedLoop-Dafc.ssp",
        system_name: "ClosedLoop_Dafc",
        controller: "Dafc",
    },
    ClosedLoop {
        file_name: "ClosedLoop-Mfpic.ssp",
        system_name: "ClosedLoop_Mfpic",
        controller: "Mfpic",
    },
];

/// One FMU of the project: its crate, its role (the default name) and the model identifier it is
/// packaged under (the plant's is named after its robot, see [`plant_identifier`]).
struct Fmu {
    crate_name: &'static str,
    role: &'static str,
    model_identifier: String,
}

/// The crates and roles of the project's FMUs.
const FMUS: [(&str, &str); 4] = [
    ("fmu-trajectory", TRAJECTORY),
    ("fmu-plant", PLANT),
    ("fmu-dafc", "Dafc"),
    ("fmu-mfpic", "Mfpic"),
];

impl Fmu {
    fn is_plant(&self) -> bool {
        self.role == PLANT
    }
}

/// The plant's model identifier: `--name`, checked as given; else `Plant` for the paper's SCARA
/// (no `--robot`, or a file that describes it), else the robot's `name` made an identifier
/// ([`naming::identifier_from_name`]). No other FMU's name (in any case: macOS and Windows file
/// systems ignore it) may be taken.
fn plant_identifier(name: Option<&str>, robot: &RobotDescription) -> Result<String, Failure> {
    let identifier = match name {
        Some(name) => {
            naming::check_identifier(name).map_err(|e| Failure::Name(format!("--name: {e}")))?;
            name.to_owned()
        }
        None if *robot == RobotDescription::scara() => naming::DEFAULT_PLANT.to_owned(),
        None => naming::identifier_from_name(&robot.name).map_err(|e| {
            Failure::Name(format!(
                "cannot name the plant after its robot: {e}; give it a name with --name"
            ))
        })?,
    };
    if let Some((_, taken)) = FMUS
        .iter()
        .find(|(_, role)| *role != PLANT && role.eq_ignore_ascii_case(&identifier))
    {
        return Err(Failure::Name(format!(
            "the plant cannot be named `{identifier}`: that is the name of the {taken} FMU; give \
             another with --name"
        )));
    }
    Ok(identifier)
}

#[derive(Parser)]
#[command(version, about = "Build the project's FMI 2.0 co-simulation FMUs")]
struct Args {
    /// Robot description (TOML) the FMUs are built for; default: the paper's SCARA.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// The plant FMU's name (modelIdentifier, file, library): a C identifier. Default: `Plant`
    /// for the paper's SCARA, else the robot file's `name` made one (`UR5` -> UR5.fmu).
    #[arg(long, value_name = "NAME")]
    name: Option<String>,
    /// Folder the .fmu files are written to.
    #[arg(long, value_name = "DIR", default_value = "target/fmu")]
    out: PathBuf,
    /// Build only these FMUs (Trajectory, Plant, Dafc, Mfpic; the plant also by its --name).
    #[arg(long, value_name = "NAME")]
    only: Vec<String>,
    /// Do not write the closed-loop SSP packages (ClosedLoop-Dafc.ssp, ClosedLoop-Mfpic.ssp).
    #[arg(long)]
    no_ssp: bool,
    /// Do not check the plant's default internal step for convergence (the robot's 15 s
    /// accuracy scenario at that step and at half of it; a warning with a converged step if it
    /// is not).
    #[arg(long)]
    no_step_check: bool,
    /// Binary platforms, comma-separated: linux64, win64, darwin64, aarch64-darwin, `all`, or
    /// `native` (the host's own build only: fast, no cross toolchain). Default: every platform
    /// whose toolchain is present (`scripts/setup-cross.sh` installs them), naming the missing.
    #[arg(long, value_name = "LIST")]
    platforms: Option<String>,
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
    #[error("{0}")]
    Name(String),
    #[error("`{command}` failed ({status})")]
    Build { command: String, status: String },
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
    #[error("the presets of {ssp}: {source}")]
    Presets { ssp: String, source: presets::Error },
    #[error("{ssp}: {source}")]
    Ssp {
        ssp: String,
        source: Box<ssp::Error>,
    },
    #[error(transparent)]
    Platform(#[from] platform::UnknownPlatform),
    #[error("cannot build {platform}: missing {}; run scripts/setup-cross.sh", .missing.join(", "))]
    Toolchain {
        platform: &'static str,
        missing: Vec<String>,
    },
    #[error("no Cargo workspace around {dir}: {message}")]
    Workspace { dir: PathBuf, message: String },
    #[error("{program} failed: {message}")]
    Tool { program: String, message: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Failure + '_ {
    move |source| Failure::Io {
        path: path.to_owned(),
        source,
    }
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

/// The root of the Cargo workspace around `dir`, asked of cargo at run time (never the folder
/// this binary was compiled in: a copied checkout must package its own code).
fn workspace_root(dir: &Path) -> Result<PathBuf, Failure> {
    let cargo = cargo();
    let output = Command::new(&cargo)
        .current_dir(dir)
        .args(["locate-project", "--workspace", "--message-format", "plain"])
        .output()
        .map_err(|source| Failure::Spawn {
            program: cargo.clone(),
            source,
        })?;
    let failure = |message: String| Failure::Workspace {
        dir: dir.to_owned(),
        message,
    };
    if !output.status.success() {
        return Err(failure(
            String::from_utf8_lossy(&output.stderr).trim().to_owned(),
        ));
    }
    let manifest = PathBuf::from(String::from_utf8_lossy(&output.stdout).trim());
    let root = manifest
        .parent()
        .ok_or_else(|| failure(format!("odd manifest path {}", manifest.display())))?;
    if !root.join("build-fmu").join("Cargo.toml").is_file() {
        return Err(failure(format!(
            "{} is not this project's workspace (no build-fmu/)",
            root.display()
        )));
    }
    Ok(root.to_owned())
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root.join(p) })
        .unwrap_or_else(|| root.join("target"))
}

/// `cargo build --release` of the FMU crates for the host (libraries and describe tools).
fn cargo_build(root: &Path, fmus: &[&Fmu]) -> Result<(), Failure> {
    let mut command = Command::new(cargo());
    command
        .current_dir(root)
        .args(["build", "--release", "--quiet"]);
    run_build(command, fmus)
}

fn run_build(mut command: Command, fmus: &[&Fmu]) -> Result<(), Failure> {
    for fmu in fmus {
        command.args(["-p", fmu.crate_name]);
    }
    let program = command.get_program().to_string_lossy().into_owned();
    let status = command.status().map_err(|source| Failure::Spawn {
        program: program.clone(),
        source,
    })?;
    if status.success() {
        Ok(())
    } else {
        Err(Failure::Build {
            command: std::iter::once(program)
                .chain(command.get_args().map(|a| a.to_string_lossy().into_owned()))
                .collect::<Vec<_>>()
                .join(" "),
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

/// The reference figure of the documentation: the paper's loop, so only for the paper's SCARA.
fn reference_figure(robot_toml: &str) -> Option<PathBuf> {
    let checkout = Path::new(env!("CARGO_MANIFEST_DIR")).parent()?;
    (robot_toml == flexible_robot::description::SCARA_TOML)
        .then(|| checkout.join("docs").join("s1-stable-errors.png"))
}

/// Writes the FMU's `resources/`: the robot, and the plant's name (read back by its describe tool
/// and its library, see [`naming`]).
fn stage_resources(fmu: &Fmu, robot_toml: &str, resources: &Path) -> Result<(), Failure> {
    let robot_file = resources.join(RESOURCE_FILE);
    fs::write(&robot_file, robot_toml).map_err(io(&robot_file))?;
    if fmu.is_plant() {
        let file = resources.join(naming::IDENTIFIER_FILE);
        fs::write(&file, format!("{}\n", fmu.model_identifier)).map_err(io(&file))?;
    }
    Ok(())
}

/// A packaged FMU: where it is and the model description it holds.
struct Packaged {
    path: PathBuf,
    model_description: String,
}

/// Packages `fmu` for one standard: stages the resources, runs the describe tool, writes the
/// documentation page and the icon, and zips them with the libraries of `platforms`.
fn package(
    fmu: &Fmu,
    robot_toml: &str,
    target: &Path,
    out: &Path,
    platforms: &[Platform],
    version: Version,
) -> Result<Packaged, Failure> {
    let release = target.join("release");
    let file_name = version.file_name(&fmu.model_identifier);
    // A staging folder of this run only, so that concurrent runs cannot mix robots.
    let stage = target
        .join("fmu-stage")
        .join(format!("{file_name}-{}", std::process::id()));
    if stage.exists() {
        fs::remove_dir_all(&stage).map_err(io(&stage))?;
    }
    let resources = stage.join("resources");
    fs::create_dir_all(&resources).map_err(io(&resources))?;
    stage_resources(fmu, robot_toml, &resources)?;

    let describe = release.join(format!("{}-describe", fmu.crate_name));
    let label = format!("{} (FMI {})", fmu.model_identifier, version.number());
    let output = Command::new(&describe)
        .arg(&resources)
        .arg(&stage)
        .args(version.describe_args())
        .output()
        .map_err(|source| Failure::Spawn {
            program: describe.display().to_string(),
            source,
        })?;
    if !output.status.success() {
        return Err(Failure::Describe {
            fmu: label,
            message: String::from_utf8_lossy(&output.stderr).trim().to_owned(),
        });
    }

    docs::write(
        &stage,
        &fmu.model_identifier,
        reference_figure(robot_toml).as_deref(),
        version,
    )
    .map_err(|e| Failure::Describe {
        fmu: label.clone(),
        message: e.to_string(),
    })?;
    let fmu_path = out.join(&file_name);
    // Written beside the target and renamed at the end: a reader never sees half a zip.
    let partial = out.join(format!(".{file_name}.{}", std::process::id()));
    let file = fs::File::create(&partial).map_err(io(&partial))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for entry in ["modelDescription.xml", version.icon_entry()] {
        add_file(&mut zip, &stage.join(entry), entry, options, &fmu_path)?;
    }
    for &platform in platforms {
        add_file(
            &mut zip,
            &built_library(target, platform, fmu),
            &format!(
                "binaries/{}/{}",
                version.binaries_folder(platform),
                platform.library_file(&fmu.model_identifier)
            ),
            options.unix_permissions(0o755),
            &fmu_path,
        )?;
    }
    add_folder(&mut zip, &resources, "resources", options, &fmu_path)?;
    add_folder(
        &mut zip,
        &stage.join("documentation"),
        "documentation",
        options,
        &fmu_path,
    )?;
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

/// Where the build of `platform` leaves the shared library of `fmu`. The macOS libraries carry
/// their model identifier (install name `@rpath/<modelIdentifier>.dylib`), so they are kept per
/// identifier: building another plant name must not overwrite what a `Plant.fmu` was packaged from.
fn built_library(target: &Path, platform: Platform, fmu: &Fmu) -> PathBuf {
    let stem = fmu.crate_name.replace('-', "_");
    match platform {
        Platform::Native => target.join("release").join(format!(
            "{}{stem}{}",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        )),
        Platform::Linux64 => target
            .join(platform::LINUX_TARGET)
            .join("release")
            .join(format!("lib{stem}.so")),
        Platform::Win64 => target
            .join(platform::WINDOWS_TARGET)
            .join("release")
            .join(format!("{stem}.dll")),
        Platform::Darwin64 | Platform::Aarch64Darwin => target
            .join(darwin_folder(platform))
            .join(&fmu.model_identifier)
            .join(format!("lib{stem}.dylib")),
    }
}

/// The folder of the target dir where the macOS libraries of `platform` are kept per model
/// identifier (the universal x86_64 + arm64 dylib, or the arm64 one).
fn darwin_folder(platform: Platform) -> &'static str {
    if platform == Platform::Darwin64 {
        "darwin-universal"
    } else {
        "darwin-arm64"
    }
}

/// The Rust targets installed for the toolchain that builds in `root`.
fn installed_targets(root: &Path) -> Vec<String> {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let Some(sysroot) = rust_sysroot(root, &rustc) else {
        return Vec::new();
    };
    fs::read_dir(sysroot.join("lib").join("rustlib"))
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter(|e| e.path().join("lib").is_dir())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

fn rust_sysroot(root: &Path, rustc: &str) -> Option<PathBuf> {
    let output = Command::new(rustc)
        .current_dir(root)
        .args(["--print", "sysroot"])
        .output()
        .ok()?;
    output
        .status
        .success()
        .then(|| PathBuf::from(String::from_utf8_lossy(&output.stdout).trim()))
}

/// The platforms to build: the requested ones (each must have its toolchain), or by default every
/// cross platform whose toolchain is present, and the host build for linux64 when cargo-zigbuild
/// is missing.
fn choose_platforms(
    requested: Option<&str>,
    tools: &Tools,
    targets: &[String],
) -> Result<Vec<Platform>, Failure> {
    if let Some(list) = requested {
        let platforms = Platform::parse_list(list)?;
        if platforms.contains(&Platform::Native)
            && platforms
                .iter()
                .any(|p| p.folder() == Platform::Native.folder() && *p != Platform::Native)
        {
            return Err(Failure::Tool {
                program: "--platforms".into(),
                message: format!(
                    "native and {} both fill binaries/{}: give one",
                    Platform::Native.folder(),
                    Platform::Native.folder()
                ),
            });
        }
        for &platform in &platforms {
            let missing = tools.missing(platform, targets);
            if !missing.is_empty() {
                return Err(Failure::Toolchain {
                    platform: platform.name(),
                    missing,
                });
            }
        }
        return Ok(platforms);
    }
    let mut platforms = Vec::new();
    for platform in platform::CROSS {
        let missing = tools.missing(platform, targets);
        if missing.is_empty() {
            platforms.push(platform);
        } else {
            eprintln!(
                "build-fmu: leaving out {}: missing {} (scripts/setup-cross.sh installs it)",
                platform.name(),
                missing.join(", ")
            );
        }
    }
    if !platforms.contains(&Platform::Linux64) {
        eprintln!(
            "build-fmu: packaging the host build as binaries/{} instead (it needs this machine's glibc)",
            Platform::Native.folder()
        );
        platforms.insert(0, Platform::Native);
    }
    Ok(platforms)
}

/// A `--config` value for cargo.
fn config(key: &str, value: &str) -> [String; 2] {
    ["--config".to_owned(), format!("{key}={value}")]
}

/// `-C strip=symbols` plus `extra`, as a target's rustflags: only the FMU libraries are stripped,
/// and the host's build scripts stay shared with the native build.
fn rustflags(target: &str, extra: &[&str]) -> [String; 2] {
    let mut flags = vec!["\"-C\"", "\"strip=symbols\""]
        .into_iter()
        .map(str::to_owned)
        .collect::<Vec<_>>();
    for flag in extra {
        flags.push(format!("\"{flag}\""));
    }
    config(
        &format!("target.{target}.rustflags"),
        &format!("[{}]", flags.join(",")),
    )
}

/// Builds the FMU libraries for a cross platform.
fn cross_build(
    root: &Path,
    tools: &Tools,
    platform: Platform,
    fmus: &[&Fmu],
    target_dir: &Path,
) -> Result<(), Failure> {
    let cargo_command = |program: &Path, zigbuild: bool, target: &str| {
        let mut command = Command::new(program);
        command
            .current_dir(root)
            .env("PATH", tools.path_env())
            .arg(if zigbuild { "zigbuild" } else { "build" })
            .args(["--release", "--quiet", "--lib", "--target", target]);
        command
    };
    let cargo = PathBuf::from(cargo());
    match platform {
        Platform::Native => Ok(()),
        Platform::Linux64 => {
            let zigbuild = tools.find("cargo-zigbuild").expect("checked by missing()");
            let mut command = cargo_command(
                &zigbuild,
                true,
                &format!("{}.{}", platform::LINUX_TARGET, platform::LINUX_GLIBC),
            );
            // The ziglang wheel's zig: through the Python of the venv cargo-zigbuild came with.
            if let Some(python) = zigbuild.parent().map(|d| d.join("python3"))
                && python.is_file()
                && std::env::var_os("CARGO_ZIGBUILD_PYTHON_PATH").is_none()
            {
                command.env("CARGO_ZIGBUILD_PYTHON_PATH", python);
            }
            command.args(rustflags(platform::LINUX_TARGET, &[]));
            run_build(command, fmus)
        }
        Platform::Win64 => {
            let gcc = tools
                .find(platform::MINGW_GCC)
                .expect("checked by missing()");
            let mut command = cargo_command(&cargo, false, platform::WINDOWS_TARGET);
            command
                .args(config(
                    &format!("target.{}.linker", platform::WINDOWS_TARGET),
                    &format!("{:?}", gcc.display().to_string()),
                ))
                .args(rustflags(platform::WINDOWS_TARGET, &[]));
            run_build(command, fmus)
        }
        Platform::Darwin64 | Platform::Aarch64Darwin => {
            let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
            let lld = rust_sysroot(root, &rustc)
                .and_then(|sysroot| tools.rust_lld(&sysroot))
                .ok_or_else(|| Failure::Toolchain {
                    platform: platform.name(),
                    missing: vec!["rust-lld of the active toolchain".into()],
                })?;
            let targets: &[(&str, &str)] = if platform == Platform::Darwin64 {
                &[
                    (platform::DARWIN_X86_64_TARGET, "10.12"),
                    (platform::DARWIN_ARM64_TARGET, "11.0"),
                ]
            } else {
                &[(platform::DARWIN_ARM64_TARGET, "11.0")]
            };
            for (target, minimum_os) in targets {
                // One `cargo rustc` per crate: each dylib gets its own install name
                // (`@rpath/<modelIdentifier>.dylib`, its name in the FMU, not the build folder), passed to its link only.
                for fmu in fmus {
                    let mut command = Command::new(&cargo);
                    command
                        .current_dir(root)
                        .env("PATH", tools.path_env())
                        .env("SDKROOT", tools.darwin_sdk())
                        .env("MACOSX_DEPLOYMENT_TARGET", minimum_os)
                        .args(["rustc", "--release", "--quiet", "--lib", "--target", target])
                        .args(config(
                            &format!("target.{target}.linker"),
                            &format!("{:?}", lld.display().to_string()),
                        ))
                        .args(rustflags(target, &["-C", "linker-flavor=ld64.lld"]))
                        .args(["-p", fmu.crate_name, "--", "-C", "link-arg=-install_name"])
                        .arg(format!(
                            "-Clink-arg=@rpath/{}",
                            Platform::Darwin64.library_file(&fmu.model_identifier)
                        ));
                    run_build(command, &[])?;
                }
            }
            if platform == Platform::Darwin64 {
                lipo(tools, fmus, target_dir)?;
            } else {
                for fmu in fmus {
                    let file = format!("lib{}.dylib", fmu.crate_name.replace('-', "_"));
                    let slice = target_dir
                        .join(platform::DARWIN_ARM64_TARGET)
                        .join("release")
                        .join(&file);
                    let kept = built_library(target_dir, platform, fmu);
                    let folder = kept.parent().expect("a file in a folder");
                    fs::create_dir_all(folder).map_err(io(folder))?;
                    fs::copy(&slice, &kept).map_err(io(&kept))?;
                }
            }
            Ok(())
        }
    }
}

/// The universal (x86_64 + arm64) dylibs of `darwin64`.
fn lipo(tools: &Tools, fmus: &[&Fmu], target_dir: &Path) -> Result<(), Failure> {
    let lipo = tools.find("llvm-lipo").expect("checked by missing()");
    for fmu in fmus {
        let file = format!("lib{}.dylib", fmu.crate_name.replace('-', "_"));
        let universal = built_library(target_dir, Platform::Darwin64, fmu);
        let folder = universal.parent().expect("a file in a folder");
        fs::create_dir_all(folder).map_err(io(folder))?;
        let slices = [
            platform::DARWIN_X86_64_TARGET,
            platform::DARWIN_ARM64_TARGET,
        ]
        .map(|t| target_dir.join(t).join("release").join(&file));
        let output = Command::new(&lipo)
            .arg("-create")
            .args(&slices)
            .arg("-output")
            .arg(&universal)
            .output()
            .map_err(|source| Failure::Spawn {
                program: lipo.display().to_string(),
                source,
            })?;
        if !output.status.success() {
            return Err(Failure::Tool {
                program: lipo.display().to_string(),
                message: String::from_utf8_lossy(&output.stderr).trim().to_owned(),
            });
        }
    }
    Ok(())
}

/// Writes `out/<loop file>` from the three packaged FMUs.
fn package_ssp(
    closed_loop: &ClosedLoop,
    fmus: [&Packaged; 3],
    out: &Path,
    analysis: &presets::Analysis,
) -> Result<PathBuf, Failure> {
    let [trajectory, controller, plant] = fmus.map(|p| {
        interface::Interface::parse(&p.model_description).map_err(|source| Failure::Interface {
            fmu: p.path.display().to_string(),
            source,
        })
    });
    let (trajectory, controller, plant) = (trajectory?, controller?, plant?);
    let name = closed_loop.system_name;
    let ssp_failure = |source| Failure::Ssp {
        ssp: closed_loop.file_name.into(),
        source: Box::new(source),
    };
    let mut ssd = ssp::closed_loop(name, &trajectory, &controller, &plant).map_err(ssp_failure)?;
    let ssv_files =
        presets::attach(&mut ssd, &fmus[1].model_description, analysis).map_err(|source| {
            Failure::Presets {
                ssp: closed_loop.file_name.into(),
                source,
            }
        })?;
    let ssd = ssd.to_xml().map_err(ssp_failure)?;
    let mut resources: Vec<(String, PathBuf)> = [&trajectory, &controller, &plant]
        .iter()
        .zip(fmus)
        .map(|(i, p)| (format!("{}.fmu", i.model_identifier), p.path.clone()))
        .collect();
    resources.extend(ssv_files);
    let path = out.join(closed_loop.file_name);
    ssp::write_ssp(&path, &ssd, &resources).map_err(ssp_failure)?;
    Ok(path)
}

fn run(args: Args) -> Result<(), Failure> {
    let here = std::env::current_dir().map_err(io(Path::new(".")))?;
    let root = workspace_root(&here)?;
    let tools = Tools::new(&root);
    let platforms = choose_platforms(args.platforms.as_deref(), &tools, &installed_targets(&root))?;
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
    let robot = RobotDescription::from_toml_str(&robot_toml).map_err(|e| Failure::Robot {
        path: args.robot.clone().unwrap_or_default(),
        message: e.to_string(),
    })?;
    let plant = plant_identifier(args.name.as_deref(), &robot)?;
    let fmus: Vec<Fmu> = FMUS
        .iter()
        .map(|&(crate_name, role)| Fmu {
            crate_name,
            role,
            model_identifier: if role == PLANT {
                plant.clone()
            } else {
                role.to_owned()
            },
        })
        .collect();
    let selected: Vec<&Fmu> = if args.only.is_empty() {
        fmus.iter().collect()
    } else {
        args.only
            .iter()
            .map(|name| {
                fmus.iter()
                    .find(|f| {
                        f.role.eq_ignore_ascii_case(name)
                            || f.model_identifier.eq_ignore_ascii_case(name)
                    })
                    .ok_or_else(|| Failure::UnknownFmu(name.clone()))
            })
            .collect::<Result<_, _>>()?
    };
    if !args.no_step_check && selected.iter().any(|f| f.role == PLANT) {
        step_check::report(&robot, &plant);
    }
    cargo_build(&root, &selected)?;
    let target = target_dir(&root);
    for &platform in &platforms {
        cross_build(&root, &tools, platform, &selected, &target)?;
    }
    let out = if args.out.is_absolute() {
        args.out.clone()
    } else {
        std::env::current_dir()
            .map_err(io(Path::new(".")))?
            .join(&args.out)
    };
    fs::create_dir_all(&out).map_err(io(&out))?;
    let mut built: Vec<(&str, Packaged)> = Vec::new();
    for fmu in selected {
        if args.fmi.fmi3() {
            let packaged = package(fmu, &robot_toml, &target, &out, &platforms, Version::Fmi3)?;
            println!("{}", packaged.path.display());
        }
        if !args.fmi.fmi2() {
            continue;
        }
        let packaged = package(fmu, &robot_toml, &target, &out, &platforms, Version::Fmi2)?;
        println!("{}", packaged.path.display());
        built.push((fmu.role, packaged));
    }
    let find = |id: &str| built.iter().find(|(b, _)| *b == id).map(|(_, p)| p);
    for closed_loop in &LOOPS {
        let needed = [TRAJECTORY, closed_loop.controller, PLANT];
        let path = out.join(closed_loop.file_name);
        if let (false, [Some(t), Some(c), Some(p)]) = (args.no_ssp, needed.map(find)) {
            let analysis = presets::Analysis {
                root: &root,
                target: &target,
                robot: args.robot.as_deref(),
            };
            let path = package_ssp(closed_loop, [t, c, p], &out, &analysis)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plant_is_named_after_its_robot_and_the_scara_stays_plant() {
        let ur5 = RobotDescription::ur5();
        assert_eq!(plant_identifier(None, &ur5).unwrap(), "UR5");
        assert_eq!(
            plant_identifier(None, &RobotDescription::scara()).unwrap(),
            "Plant"
        );
        assert_eq!(
            plant_identifier(Some("Arm_2"), &RobotDescription::scara()).unwrap(),
            "Arm_2"
        );
        assert_eq!(plant_identifier(Some("Plant"), &ur5).unwrap(), "Plant");
        let mut puma = RobotDescription::puma560();
        assert_eq!(plant_identifier(None, &puma).unwrap(), "Puma560");
        puma.name = "Puma 560 (Corke RTB, standard DH) with docs/MODEL.md §1 motors".into();
        assert_eq!(
            plant_identifier(None, &puma).unwrap(),
            "Puma_560_Corke_RTB_standard_DH_with_docs_MODEL_md_1_motors"
        );
        puma.name = "560 (Puma)".into();
        let refused = plant_identifier(None, &puma).unwrap_err().to_string();
        assert!(
            refused
                .starts_with("cannot name the plant after its robot: the robot name `560 (Puma)`")
                && refused.ends_with("give it a name with --name"),
            "{refused}"
        );
    }

    #[test]
    fn a_bad_or_taken_name_is_refused_naming_it() {
        let scara = RobotDescription::scara();
        let refused = |name: &str| {
            plant_identifier(Some(name), &scara)
                .unwrap_err()
                .to_string()
        };
        assert!(
            refused("UR-5").starts_with("--name: `UR-5` holds '-'"),
            "{}",
            refused("UR-5")
        );
        assert!(refused("5R").contains("does not start with an ASCII letter"));
        assert!(refused("int").contains("keyword of C"));
        for taken in ["Dafc", "mfpic", "TRAJECTORY"] {
            let message = refused(taken);
            assert!(message.contains("that is the name of the"), "{message}");
        }
        let mut robot = scara.clone();
        robot.name = "Dafc".into();
        robot.joints[0].link.mass += 1.0;
        assert!(plant_identifier(None, &robot).is_err());
    }
}
