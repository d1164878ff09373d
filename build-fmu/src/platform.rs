//! The platforms an FMU carries binaries for, and how each is built from this Linux machine.
//!
//! | FMI 2.0.4 folder | Rust target(s)                              | toolchain                        |
//! |------------------|---------------------------------------------|----------------------------------|
//! | `linux64`        | `x86_64-unknown-linux-gnu.2.17`             | cargo-zigbuild (glibc 2.17 ABI)  |
//! | `win64`          | `x86_64-pc-windows-gnu`                     | rustup target + mingw-w64 gcc    |
//! | `darwin64`       | `x86_64-apple-darwin` + `aarch64-apple-darwin` | rust-lld (ld64) + llvm-lipo   |
//! | `aarch64-darwin` | `aarch64-apple-darwin`                      | rust-lld (ld64)                  |
//!
//! `native` is the host's own `cargo build --release` library, packaged under its FMI folder
//! (`linux64` on this machine): fast, no cross toolchain, but tied to the build host's glibc.
//!
//! The macOS links use the `libSystem.tbd` of the `ziglang` wheel as a minimal SDK root
//! (`scripts/setup-cross.sh` prepares it); rustc passes the exported-symbols list of the cdylib
//! (only the `fmi2*` functions) and the minimum OS (10.12 on x86_64, 11.0 on arm64), and rust-lld
//! signs the arm64 binary ad hoc, as macOS requires on Apple silicon.

use std::path::{Path, PathBuf};

/// One binary folder of the FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Platform {
    /// The build host's own library (`target/release`), under the host's FMI folder.
    Native,
    Linux64,
    Win64,
    Darwin64,
    Aarch64Darwin,
}

/// Every cross platform, in the order they are built and packaged.
pub const CROSS: [Platform; 4] = [
    Platform::Linux64,
    Platform::Win64,
    Platform::Darwin64,
    Platform::Aarch64Darwin,
];

pub const LINUX_TARGET: &str = "x86_64-unknown-linux-gnu";
/// The glibc version cargo-zigbuild links against (`<target>.<glibc>`).
pub const LINUX_GLIBC: &str = "2.17";
pub const WINDOWS_TARGET: &str = "x86_64-pc-windows-gnu";
pub const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc";
pub const DARWIN_X86_64_TARGET: &str = "x86_64-apple-darwin";
pub const DARWIN_ARM64_TARGET: &str = "aarch64-apple-darwin";

/// Why a `--platforms` list could not be read.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("unknown platform `{0}` (known: linux64, win64, darwin64, aarch64-darwin, native, all)")]
pub struct UnknownPlatform(pub String);

impl Platform {
    /// The command-line name (also the FMI folder, except for `native`).
    pub fn name(self) -> &'static str {
        match self {
            Platform::Native => "native",
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
            Platform::Darwin64 => "darwin64",
            Platform::Aarch64Darwin => "aarch64-darwin",
        }
    }

    /// The folder under `binaries/` (FMI 2.0.4 §2.3).
    pub fn folder(self) -> &'static str {
        match self {
            Platform::Native => native_folder(),
            other => other.name(),
        }
    }

    /// The file name of the shared library `model_identifier` in its folder.
    pub fn library_file(self, model_identifier: &str) -> String {
        let extension = match self.folder() {
            "win64" | "win32" => "dll",
            "darwin64" | "aarch64-darwin" => "dylib",
            _ => "so",
        };
        format!("{model_identifier}.{extension}")
    }

    /// Reads `linux64,win64`, `native` or `all` (every cross platform).
    pub fn parse_list(list: &str) -> Result<Vec<Platform>, UnknownPlatform> {
        let mut platforms = Vec::new();
        for word in list.split(',').map(str::trim).filter(|w| !w.is_empty()) {
            let found: &[Platform] = match word {
                "all" => &CROSS,
                "native" => &[Platform::Native],
                "linux64" => &[Platform::Linux64],
                "win64" => &[Platform::Win64],
                "darwin64" => &[Platform::Darwin64],
                "aarch64-darwin" => &[Platform::Aarch64Darwin],
                other => return Err(UnknownPlatform(other.to_owned())),
            };
            platforms.extend_from_slice(found);
        }
        if platforms.is_empty() {
            return Err(UnknownPlatform(list.to_owned()));
        }
        platforms.sort();
        platforms.dedup();
        Ok(platforms)
    }
}

/// The FMI folder of the build host.
fn native_folder() -> &'static str {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => "linux64",
        ("linux", "x86") => "linux32",
        ("windows", "x86_64") => "win64",
        ("windows", "x86") => "win32",
        ("macos", "aarch64") => "aarch64-darwin",
        ("macos", _) => "darwin64",
        ("linux", "aarch64") => "aarch64-linux",
        _ => "unknown",
    }
}

/// Where the cross tools are: `PATH`, then the tool folder `scripts/setup-cross.sh` fills
/// (`<workspace>/.venv-cross`, or `FJR_CROSS_DIR`).
#[derive(Debug, Clone)]
pub struct Tools {
    pub cross_dir: PathBuf,
    search: Vec<PathBuf>,
}

impl Tools {
    pub fn new(root: &Path) -> Tools {
        let cross_dir = std::env::var_os("FJR_CROSS_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join(".venv-cross"));
        let mut search: Vec<PathBuf> = std::env::var_os("PATH")
            .map(|p| std::env::split_paths(&p).collect())
            .unwrap_or_default();
        search.push(cross_dir.join("bin"));
        // Debian's llvm-14 keeps llvm-lipo here when the unversioned `llvm` package is absent.
        search.push(PathBuf::from("/usr/lib/llvm-14/bin"));
        Tools { cross_dir, search }
    }

    /// The first executable `name` on the search path.
    pub fn find(&self, name: &str) -> Option<PathBuf> {
        self.search
            .iter()
            .map(|dir| dir.join(name))
            .find(|p| p.is_file())
    }

    /// The `PATH` to run cross tools with (cargo-zigbuild must find the wheel's `python-zig`).
    pub fn path_env(&self) -> std::ffi::OsString {
        std::env::join_paths(&self.search).unwrap_or_default()
    }

    /// The minimal macOS SDK root (`usr/lib/libSystem.tbd`).
    pub fn darwin_sdk(&self) -> PathBuf {
        self.cross_dir.join("darwin-sdk")
    }

    /// The rust-lld of the active toolchain.
    pub fn rust_lld(&self, sysroot: &Path) -> Option<PathBuf> {
        let host = sysroot.join("lib").join("rustlib");
        std::fs::read_dir(&host)
            .ok()?
            .filter_map(Result::ok)
            .map(|e| e.path().join("bin").join("rust-lld"))
            .find(|p| p.is_file())
    }

    /// What `platform` lacks on this machine (empty: it can be built).
    pub fn missing(&self, platform: Platform, installed_targets: &[String]) -> Vec<String> {
        let mut missing = Vec::new();
        let need_target = |target: &str, missing: &mut Vec<String>| {
            if !installed_targets.iter().any(|t| t == target) {
                missing.push(format!("rust target {target} (rustup target add {target})"));
            }
        };
        match platform {
            Platform::Native => {}
            Platform::Linux64 => {
                if self.find("cargo-zigbuild").is_none() {
                    missing.push("cargo-zigbuild (PyPI cargo-zigbuild + ziglang)".into());
                }
            }
            Platform::Win64 => {
                need_target(WINDOWS_TARGET, &mut missing);
                if self.find(MINGW_GCC).is_none() {
                    missing.push(format!("{MINGW_GCC} (Debian gcc-mingw-w64-x86-64)"));
                }
            }
            Platform::Darwin64 | Platform::Aarch64Darwin => {
                if platform == Platform::Darwin64 {
                    need_target(DARWIN_X86_64_TARGET, &mut missing);
                    if self.find("llvm-lipo").is_none() {
                        missing.push("llvm-lipo (Debian llvm)".into());
                    }
                }
                need_target(DARWIN_ARM64_TARGET, &mut missing);
                let tbd = self.darwin_sdk().join("usr/lib/libSystem.tbd");
                if !tbd.is_file() {
                    missing.push(format!(
                        "the macOS SDK stub {} (scripts/setup-cross.sh makes it from the ziglang wheel)",
                        tbd.display()
                    ));
                }
            }
        }
        missing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn platform_lists_parse() {
        assert_eq!(Platform::parse_list("all").unwrap(), CROSS.to_vec());
        assert_eq!(
            Platform::parse_list("win64, linux64,win64").unwrap(),
            vec![Platform::Linux64, Platform::Win64]
        );
        assert_eq!(
            Platform::parse_list("native").unwrap(),
            vec![Platform::Native]
        );
        assert_eq!(
            Platform::parse_list("linux64,macos"),
            Err(UnknownPlatform("macos".into()))
        );
        assert!(Platform::parse_list(" , ").is_err());
    }

    #[test]
    fn library_files_follow_fmi_2_0_4() {
        assert_eq!(Platform::Linux64.library_file("Plant"), "Plant.so");
        assert_eq!(Platform::Win64.library_file("Plant"), "Plant.dll");
        assert_eq!(Platform::Darwin64.library_file("Plant"), "Plant.dylib");
        assert_eq!(Platform::Aarch64Darwin.library_file("Plant"), "Plant.dylib");
        assert_eq!(Platform::Aarch64Darwin.folder(), "aarch64-darwin");
    }

    #[test]
    fn a_missing_toolchain_is_named() {
        let dir = std::env::temp_dir().join(format!("build-fmu-tools-{}", std::process::id()));
        let tools = Tools {
            cross_dir: dir.clone(),
            search: vec![dir.join("bin")],
        };
        let missing = tools.missing(Platform::Win64, &[]);
        assert!(
            missing.iter().any(|m| m.contains(WINDOWS_TARGET)),
            "{missing:?}"
        );
        assert!(missing.iter().any(|m| m.contains(MINGW_GCC)), "{missing:?}");
        let missing = tools.missing(Platform::Darwin64, &[]);
        assert!(
            missing.iter().any(|m| m.contains("llvm-lipo")),
            "{missing:?}"
        );
        assert!(
            missing.iter().any(|m| m.contains("libSystem.tbd")),
            "{missing:?}"
        );
        assert!(tools.missing(Platform::Native, &[]).is_empty());
    }
}
