//! The FMI 3.0 packages: `<modelIdentifier>-fmi3.fmu` beside each FMI 2.0 `<modelIdentifier>.fmu`.
//!
//! Both hold the same shared library (it exports the `fmi2*` and the `fmi3*` functions, see
//! `fmi_export::fmi3`), the same resources, documentation page and icon, packaged by the one
//! packager (`crate::package`); they differ in what [`Version`] says: `modelDescription.xml`,
//! written by the crate's describe tool with `--fmi3` (array variables, an instantiation token),
//! the platform folders and where the icon goes. One binary for both standards keeps one build
//! per platform and makes a model's FMI 2.0 and FMI 3.0 FMUs compute the same thing by
//! construction.

use crate::platform::Platform;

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

/// The standard one package is built for: what differs between `Plant.fmu` and
/// `Plant-fmi3.fmu` (everything else is [`crate::package`], written once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    Fmi2,
    Fmi3,
}

impl Version {
    /// The FMU's file name.
    pub fn file_name(self, model_identifier: &str) -> String {
        match self {
            Version::Fmi2 => format!("{model_identifier}.fmu"),
            Version::Fmi3 => file_name(model_identifier),
        }
    }

    /// The binaries folder of `platform` (FMI 2.0: `linux64`, FMI 3.0: `x86_64-linux`).
    pub fn binaries_folder(self, platform: Platform) -> &'static str {
        match self {
            Version::Fmi2 => platform.folder(),
            Version::Fmi3 => {
                platform_folder(platform.folder()).expect("every platform has an FMI 3.0 tuple")
            }
        }
    }

    /// The describe tool's arguments after the folders.
    pub fn describe_args(self) -> &'static [&'static str] {
        match self {
            Version::Fmi2 => &[],
            Version::Fmi3 => &["--fmi3"],
        }
    }

    /// Where the icon goes in the archive: FMI 2.0 §2.3 `model.png`, FMI 3.0 §2.5
    /// `terminalsAndIcons/icon.png`.
    pub fn icon_entry(self) -> &'static str {
        match self {
            Version::Fmi2 => "model.png",
            Version::Fmi3 => "terminalsAndIcons/icon.png",
        }
    }

    /// "2.0" or "3.0".
    pub fn number(self) -> &'static str {
        match self {
            Version::Fmi2 => "2.0",
            Version::Fmi3 => "3.0",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_packages_differ_in_name_folders_and_icon_only() {
        assert_eq!(Version::Fmi2.file_name("Plant"), "Plant.fmu");
        assert_eq!(Version::Fmi3.file_name("Plant"), "Plant-fmi3.fmu");
        let folders = |v: Version| {
            [
                Platform::Linux64,
                Platform::Win64,
                Platform::Darwin64,
                Platform::Aarch64Darwin,
            ]
            .map(|p| v.binaries_folder(p))
        };
        assert_eq!(
            folders(Version::Fmi2),
            ["linux64", "win64", "darwin64", "aarch64-darwin"]
        );
        assert_eq!(
            folders(Version::Fmi3),
            [
                "x86_64-linux",
                "x86_64-windows",
                "x86_64-darwin",
                "aarch64-darwin"
            ]
        );
        assert_eq!(Version::Fmi2.icon_entry(), "model.png");
        assert_eq!(Version::Fmi3.icon_entry(), "terminalsAndIcons/icon.png");
        assert!(Version::Fmi2.describe_args().is_empty());
        assert_eq!(Version::Fmi3.describe_args(), ["--fmi3"]);
    }
}
