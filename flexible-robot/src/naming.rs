//! The name of a plant FMU: its FMI `modelIdentifier`, which is also the name of its `.fmu` file,
//! of its shared library in every `binaries/<platform>/` folder and of its component in the
//! closed-loop SSPs (docs/MODEL.md §7).
//!
//! `build-fmu --robot FILE` names the plant after the robot: `--name NAME`, else the file's `name`
//! made an identifier by [`identifier_from_name`]; the paper's SCARA stays [`DEFAULT_PLANT`]. The
//! chosen name is written into the FMU as `resources/model_identifier.txt`
//! ([`IDENTIFIER_FILE`]), from which the describe tool writes the model description and the
//! shared library declares the same identifier at run time (its GUID depends on it).

use std::path::Path;

/// The name of the paper's SCARA plant (and of a plant FMU without [`IDENTIFIER_FILE`]).
pub const DEFAULT_PLANT: &str = "Plant";

/// File of an FMU's `resources` folder that holds the plant's model identifier (one line).
pub const IDENTIFIER_FILE: &str = "model_identifier.txt";

/// The longest model identifier accepted (a file name on every platform with room to spare for
/// `-fmi3.fmu` and the library's prefix and extension).
pub const MAX_IDENTIFIER_LEN: usize = 64;

/// The keywords of C (C23), which no C identifier may be: an importer that generates C code or a
/// Modelica/Simulink wrapper from the model identifier needs a name it can declare.
const C_KEYWORDS: &[&str] = &[
    "alignas",
    "alignof",
    "auto",
    "bool",
    "break",
    "case",
    "char",
    "const",
    "constexpr",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "false",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "nullptr",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "static_assert",
    "struct",
    "switch",
    "thread_local",
    "true",
    "typedef",
    "typeof",
    "typeof_unqual",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
];

/// Names Windows reserves for devices: `binaries/win64/CON.dll` cannot be a file there.
const WINDOWS_DEVICES: &[&str] = &[
    "CON", "PRN", "AUX", "NUL", "COM1", "COM2", "COM3", "COM4", "COM5", "COM6", "COM7", "COM8",
    "COM9", "LPT1", "LPT2", "LPT3", "LPT4", "LPT5", "LPT6", "LPT7", "LPT8", "LPT9",
];

/// Why a name cannot be a plant's model identifier.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// Empty, or (from a robot name) nothing left after dropping what is not an ASCII letter or
    /// digit.
    #[error("`{0}` has no ASCII letter or digit to make a model identifier of")]
    Empty(String),
    /// Starts with a digit (or an underscore, reserved in C at file scope).
    #[error("`{0}` does not start with an ASCII letter, as a C identifier must")]
    BadStart(String),
    /// A character other than an ASCII letter, digit or `_`.
    #[error("`{name}` holds {character:?}: a model identifier is ASCII letters, digits and `_`")]
    BadCharacter {
        /// The name.
        name: String,
        /// The first character not allowed.
        character: char,
    },
    /// A C keyword.
    #[error("`{0}` is a keyword of C and cannot be a C identifier")]
    Keyword(String),
    /// A Windows device name (in any case).
    #[error("`{0}` is a device name on Windows, so `{0}.dll` cannot be a file there")]
    WindowsDevice(String),
    /// Longer than [`MAX_IDENTIFIER_LEN`].
    #[error("`{0}` is longer than {MAX_IDENTIFIER_LEN} characters")]
    TooLong(String),
    /// A robot name whose identifier form is refused.
    #[error("the robot name `{name}` gives `{made}`, but {reason}")]
    Derived {
        /// The robot's name.
        name: String,
        /// What [`identifier_from_name`] made of it.
        made: String,
        /// Why that is no identifier.
        reason: Box<NameError>,
    },
}

/// Checks that `name` can be a plant's model identifier as given: an ASCII letter, then ASCII
/// letters, digits and `_` (a C identifier: the FMI standard requires the `modelIdentifier` to be
/// one), at most [`MAX_IDENTIFIER_LEN`] characters, no C keyword and no Windows device name.
pub fn check_identifier(name: &str) -> Result<(), NameError> {
    let owned = || name.to_owned();
    let Some(first) = name.chars().next() else {
        return Err(NameError::Empty(owned()));
    };
    if let Some(character) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(NameError::BadCharacter {
            name: owned(),
            character,
        });
    }
    if !first.is_ascii_alphabetic() {
        return Err(NameError::BadStart(owned()));
    }
    if name.len() > MAX_IDENTIFIER_LEN {
        return Err(NameError::TooLong(owned()));
    }
    if C_KEYWORDS.contains(&name) {
        return Err(NameError::Keyword(owned()));
    }
    if WINDOWS_DEVICES.iter().any(|d| d.eq_ignore_ascii_case(name)) {
        return Err(NameError::WindowsDevice(owned()));
    }
    Ok(())
}

/// A robot's free-text `name` made a model identifier: every run of characters other than ASCII
/// letters and digits becomes one `_`, and `_` at either end is dropped (`"UR5"` stays `UR5`,
/// `"Two-link arm (v2)"` is `Two_link_arm_v2`); the result must then pass [`check_identifier`]
/// (so a name that starts with a digit, is a C keyword, or has no ASCII letter or digit at all is
/// refused, naming the original).
pub fn identifier_from_name(name: &str) -> Result<String, NameError> {
    let mut identifier = String::with_capacity(name.len());
    let mut gap = false;
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            if gap && !identifier.is_empty() {
                identifier.push('_');
            }
            gap = false;
            identifier.push(c);
        } else {
            gap = true;
        }
    }
    if identifier.is_empty() {
        return Err(NameError::Empty(name.to_owned()));
    }
    if identifier != name {
        check_identifier(&identifier).map_err(|reason| NameError::Derived {
            name: name.to_owned(),
            made: identifier.clone(),
            reason: Box::new(reason),
        })?;
        return Ok(identifier);
    }
    check_identifier(&identifier)?;
    Ok(identifier)
}

/// The plant's model identifier packaged in `resources` ([`IDENTIFIER_FILE`], checked by
/// [`check_identifier`]); [`DEFAULT_PLANT`] when there is no resources folder or no such file (a
/// plant FMU packaged before plants were named, or a test's own folder).
pub fn identifier_from_resources(resources: Option<&Path>) -> Result<String, String> {
    let Some(file) = resources.map(|r| r.join(IDENTIFIER_FILE)) else {
        return Ok(DEFAULT_PLANT.to_owned());
    };
    if !file.is_file() {
        return Ok(DEFAULT_PLANT.to_owned());
    }
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let name = text.trim();
    check_identifier(name).map_err(|e| format!("{}: {e}", file.display()))?;
    Ok(name.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_names_become_identifiers() {
        for (name, identifier) in [
            ("UR5", "UR5"),
            ("TwoLink", "TwoLink"),
            ("Two-link arm (v2)", "Two_link_arm_v2"),
            ("  spaced  out  ", "spaced_out"),
            (
                "SCARA of the paper (Tables 1-3)",
                "SCARA_of_the_paper_Tables_1_3",
            ),
            ("Greifer für Ø 5 mm", "Greifer_f_r_5_mm"),
            ("already_an_identifier", "already_an_identifier"),
            ("_under_", "under"),
        ] {
            assert_eq!(identifier_from_name(name).unwrap(), identifier, "{name}");
            check_identifier(identifier).unwrap();
        }
    }

    #[test]
    fn what_cannot_be_made_an_identifier_is_refused_naming_it() {
        let refused = |name: &str| identifier_from_name(name).unwrap_err().to_string();
        assert_eq!(
            refused("ロボット"),
            "`ロボット` has no ASCII letter or digit to make a model identifier of"
        );
        assert!(refused("").contains("has no ASCII letter or digit"));
        assert!(refused("---").contains("`---` has no ASCII"));
        assert_eq!(
            refused("6-axis arm"),
            "the robot name `6-axis arm` gives `6_axis_arm`, but `6_axis_arm` does not start \
             with an ASCII letter, as a C identifier must"
        );
        assert!(refused("int").contains("keyword of C"));
        assert!(
            refused("(int)")
                .starts_with("the robot name `(int)` gives `int`, but `int` is a keyword")
        );
        assert!(refused("con").contains("device name on Windows"));
        assert!(refused("LPT1").contains("device name on Windows"));
        assert!(refused(&"a".repeat(MAX_IDENTIFIER_LEN + 1)).contains("longer than 64"));
        identifier_from_name(&"a".repeat(MAX_IDENTIFIER_LEN)).unwrap();
    }

    #[test]
    fn a_given_identifier_is_checked_not_rewritten() {
        check_identifier("UR5").unwrap();
        check_identifier("Plant").unwrap();
        check_identifier("a_1").unwrap();
        let refused = |name: &str| check_identifier(name).unwrap_err();
        assert_eq!(
            refused("UR-5"),
            NameError::BadCharacter {
                name: "UR-5".into(),
                character: '-'
            }
        );
        assert_eq!(refused("5R"), NameError::BadStart("5R".into()));
        assert_eq!(refused("_x"), NameError::BadStart("_x".into()));
        assert_eq!(refused(""), NameError::Empty("".into()));
        assert_eq!(refused("while"), NameError::Keyword("while".into()));
        assert_eq!(refused("Nul"), NameError::WindowsDevice("Nul".into()));
        assert!(matches!(
            refused("Ø"),
            NameError::BadCharacter {
                character: 'Ø', ..
            }
        ));
    }

    #[test]
    fn the_packaged_identifier_is_read_and_checked() {
        assert_eq!(identifier_from_resources(None).unwrap(), DEFAULT_PLANT);
        let dir = std::env::temp_dir().join(format!("fjr-naming-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(
            identifier_from_resources(Some(&dir)).unwrap(),
            DEFAULT_PLANT
        );
        std::fs::write(dir.join(IDENTIFIER_FILE), "UR5\n").unwrap();
        assert_eq!(identifier_from_resources(Some(&dir)).unwrap(), "UR5");
        std::fs::write(dir.join(IDENTIFIER_FILE), "UR 5\n").unwrap();
        let error = identifier_from_resources(Some(&dir)).unwrap_err();
        assert!(
            error.contains(IDENTIFIER_FILE) && error.contains("`UR 5` holds ' '"),
            "{error}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
