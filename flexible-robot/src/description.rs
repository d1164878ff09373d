//! The robot description: DH table, link inertias and motor constants, read from TOML.
//!
//! The schema is fixed (SPEC §1; a Python Pinocchio reference parses the same files):
//!
//! ```toml
//! name = "SCARA of the paper (Tables 1-3)"
//! gravity = [0.0, 0.0, -9.81]          # m/s^2 in frame 0
//! [[joints]]
//! kind = "revolute"                    # or "prismatic"
//! theta = 0.0                          # rad. revolute: offset added to q; prismatic: constant
//! d = 0.0                              # m. prismatic: offset added to q; revolute: constant
//! a = 0.6                              # m
//! alpha = 0.0                          # rad
//! [joints.link]
//! mass = 26.14                         # kg
//! com = [-0.318, 0.0, 0.0]             # m, in frame i
//! inertia = { xx = 0.0939, yy = 1.3441, zz = 1.3996, xy = 0.0, xz = 0.0051, yz = 0.0 }
//! [joints.motor]
//! J = 0.0002
//! B = 0.001
//! r = 0.01
//! K = 750.0
//! R = 1.6
//! L = 0.001
//! Kb = 0.26
//! Km = 0.26
//! u_max = 42.0
//! ```
//!
//! Standard DH (SPEC §1): `A_i = Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)`.

use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::Error;

/// The SCARA of the paper (Tables 1–3, SPEC §1), the default robot.
pub const SCARA_TOML: &str = include_str!("../robots/scara.toml");
/// The Puma 560 of Corke's Robotics Toolbox (standard DH), with SPEC §1 motors.
pub const PUMA560_TOML: &str = include_str!("../robots/puma560.toml");
/// A synthetic 12-joint spatial chain (benchmarks and tests of long chains).
pub const CHAIN12_TOML: &str = include_str!("../robots/chain12.toml");

/// Kind of joint i: which DH entry is the joint variable q_i.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// θ_i = q_i + theta (rad); d_i constant.
    Revolute,
    /// d_i = q_i + d (m); θ_i constant.
    Prismatic,
}

/// Whole robot: name, gravity and the serial chain of joints (base to tip).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDescription {
    /// Free-text name.
    pub name: String,
    /// Gravitational acceleration in frame 0 (m/s²); SPEC §1: (0, 0, −9.81).
    pub gravity: [f64; 3],
    /// Joints 1..n, base to tip.
    pub joints: Vec<JointDescription>,
    /// Largest internal integration step (s) this robot's dynamics need, when the integrator's
    /// default ([`IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP`](crate::IntegratorSettings),
    /// converged for the SCARA) is not enough: optional, the Plant FMU's default of its
    /// `max_internal_step` parameter. (No `skip_serializing_if`: the FMU state's postcard
    /// encoding is not self-describing and needs every field; TOML omits `None` by itself.)
    #[serde(default)]
    pub max_internal_step: Option<f64>,
}

/// One DH row with the link it moves and the motor that drives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDescription {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// θ_i (rad): offset added to q_i for a revolute joint, constant for a prismatic one.
    pub theta: f64,
    /// d_i (m): offset added to q_i for a prismatic joint, constant for a revolute one.
    pub d: f64,
    /// a_i (m), link length.
    pub a: f64,
    /// α_i (rad), link twist.
    pub alpha: f64,
    /// Inertial parameters of link i (Table 2).
    pub link: LinkDescription,
    /// The DC motor and transmission of joint i (Table 3).
    pub motor: MotorDescription,
}

/// Inertial parameters of link i, in frame i (SPEC §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDescription {
    /// m_i (kg). Zero is allowed (Corke's Puma 560 gives m_1 = 0); negative is not.
    pub mass: f64,
    /// r_ci (m): centre of mass in frame i.
    pub com: [f64; 3],
    /// I_i (kg m²): inertia tensor about the centre of mass, in frame i's axes.
    pub inertia: InertiaDescription,
}

/// Entries of the symmetric inertia tensor `[[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct InertiaDescription {
    pub xx: f64,
    pub yy: f64,
    pub zz: f64,
    pub xy: f64,
    pub xz: f64,
    pub yz: f64,
}

impl InertiaDescription {
    /// The tensor as a symmetric 3×3 matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.xx, self.xy, self.xz, //
            self.xy, self.yy, self.yz, //
            self.xz, self.yz, self.zz,
        )
    }
}

/// The geared permanent-magnet DC motor and spring of joint i (Table 3, eqs. (2)–(4)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorDescription {
    /// J (kg m²): rotor inertia.
    #[serde(rename = "J")]
    pub rotor_inertia: f64,
    /// B (N m s/rad): rotor viscous damping.
    #[serde(rename = "B")]
    pub rotor_damping: f64,
    /// r: gear reduction (link side = r · rotor side; m/rad for a prismatic joint).
    #[serde(rename = "r")]
    pub gear_ratio: f64,
    /// K (N m/rad, or N/m for a prismatic joint): joint stiffness.
    #[serde(rename = "K")]
    pub joint_stiffness: f64,
    /// R (Ω): armature resistance.
    #[serde(rename = "R")]
    pub armature_resistance: f64,
    /// L (H): armature inductance.
    #[serde(rename = "L")]
    pub armature_inductance: f64,
    /// Kb (V s/rad): back-emf constant.
    #[serde(rename = "Kb")]
    pub back_emf_constant: f64,
    /// Km (N m/A): torque constant.
    #[serde(rename = "Km")]
    pub torque_constant: f64,
    /// u_max (V): voltage limit (Assumption 3). Informational: the controllers saturate, the
    /// plant applies whatever voltage it is given.
    pub u_max: f64,
}

const ROBOT_FIELDS: &[&str] = &["name", "gravity", "joints"];
const JOINT_FIELDS: &[&str] = &["kind", "theta", "d", "a", "alpha", "link", "motor"];
const LINK_FIELDS: &[&str] = &["mass", "com", "inertia"];
const INERTIA_FIELDS: &[&str] = &["xx", "yy", "zz", "xy", "xz", "yz"];
const MOTOR_FIELDS: &[&str] = &["J", "B", "r", "K", "R", "L", "Kb", "Km", "u_max"];

/// Relative tolerance of the positive semi-definiteness check of an inertia tensor.
pub const INERTIA_PSD_RELATIVE_TOLERANCE: f64 = 1e-9;

impl RobotDescription {
    /// The paper's SCARA (SPEC §1 Tables 1–3), from the shipped `robots/scara.toml`.
    pub fn scara() -> Self {
        Self::from_toml_str(SCARA_TOML).expect("shipped robots/scara.toml is valid")
    }

    /// Corke's Puma 560 (standard DH) with SPEC §1 motors, from `robots/puma560.toml`.
    pub fn puma560() -> Self {
        Self::from_toml_str(PUMA560_TOML).expect("shipped robots/puma560.toml is valid")
    }

    /// A synthetic 12-joint spatial chain, from `robots/chain12.toml`.
    pub fn chain12() -> Self {
        Self::from_toml_str(CHAIN12_TOML).expect("shipped robots/chain12.toml is valid")
    }

    /// Parses and validates a description.
    ///
    /// Missing and unknown fields are reported with their TOML path
    /// (`joints[1].motor.K is missing`), then the values are checked by [`validate`](Self::validate).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| Error::Syntax {
            message: e.to_string(),
        })?;
        check_schema(&table)?;
        let description: RobotDescription =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| Error::InvalidType {
                    field: "robot description".to_owned(),
                    message: e.message().to_owned(),
                })?;
        description.validate()?;
        Ok(description)
    }

    /// Reads, parses and validates a description file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// Writes the description in the same schema (parsing the result gives back `self`).
    pub fn to_toml_string(&self) -> Result<String, Error> {
        toml::to_string(self).map_err(|e| Error::Serialize {
            message: e.to_string(),
        })
    }

    /// Number of joints n.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Checks every value: all finite; link mass ≥ 0; inertia tensor positive semi-definite;
    /// J, r, K, R, L, u_max > 0; B, Kb, Km ≥ 0; at least one joint.
    ///
    /// Kb = Km = 0 is allowed (it switches the electro-mechanical coupling off, as the
    /// energy tests do).
    pub fn validate(&self) -> Result<(), Error> {
        for (k, &g) in self.gravity.iter().enumerate() {
            finite(&format!("gravity[{k}]"), g)?;
        }
        if self.joints.is_empty() {
            return Err(Error::NoJoints);
        }
        if let Some(step) = self.max_internal_step {
            positive("max_internal_step", step)?;
        }
        for (i, joint) in self.joints.iter().enumerate() {
            let p = format!("joints[{i}]");
            finite(&format!("{p}.theta"), joint.theta)?;
            finite(&format!("{p}.d"), joint.d)?;
            finite(&format!("{p}.a"), joint.a)?;
            finite(&format!("{p}.alpha"), joint.alpha)?;

            let link = &joint.link;
            non_negative(&format!("{p}.link.mass"), link.mass)?;
            for (k, &c) in link.com.iter().enumerate() {
                finite(&format!("{p}.link.com[{k}]"), c)?;
            }
            let inertia = &link.inertia;
            for (name, value) in [
                ("xx", inertia.xx),
                ("yy", inertia.yy),
                ("zz", inertia.zz),
                ("xy", inertia.xy),
                ("xz", inertia.xz),
                ("yz", inertia.yz),
            ] {
                finite(&format!("{p}.link.inertia.{name}"), value)?;
            }
            let tensor = inertia.matrix();
            let scale = tensor.amax();
            let tolerance = INERTIA_PSD_RELATIVE_TOLERANCE * scale + 1e-15;
            let min_eigenvalue = SymmetricEigen::new(tensor).eigenvalues.min();
            if min_eigenvalue < -tolerance {
                return Err(Error::InertiaNotPositiveSemiDefinite {
                    field: format!("{p}.link.inertia"),
                    min_eigenvalue,
                    tolerance,
                });
            }

            let m = &joint.motor;
            let q = format!("{p}.motor");
            positive(&format!("{q}.J"), m.rotor_inertia)?;
            non_negative(&format!("{q}.B"), m.rotor_damping)?;
            positive(&format!("{q}.r"), m.gear_ratio)?;
            positive(&format!("{q}.K"), m.joint_stiffness)?;
            positive(&format!("{q}.R"), m.armature_resistance)?;
            positive(&format!("{q}.L"), m.armature_inductance)?;
            non_negative(&format!("{q}.Kb"), m.back_emf_constant)?;
            non_negative(&format!("{q}.Km"), m.torque_constant)?;
            positive(&format!("{q}.u_max"), m.u_max)?;
        }
        Ok(())
    }
}

fn finite(field: &str, value: f64) -> Result<(), Error> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::NotFinite {
            field: field.to_owned(),
            value,
        })
    }
}

fn positive(field: &str, value: f64) -> Result<(), Error> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(Error::NotPositive {
            field: field.to_owned(),
            value,
        })
    }
}

fn non_negative(field: &str, value: f64) -> Result<(), Error> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(Error::Negative {
            field: field.to_owned(),
            value,
        })
    }
}

/// Checks that each table holds exactly the schema's keys, so that the error can name the
/// field by its full path (serde alone reports only the key, not where it is).
fn check_schema(root: &toml::Table) -> Result<(), Error> {
    check_keys_with_optional(root, "", ROBOT_FIELDS, OPTIONAL_ROBOT_FIELDS)?;
    let joints = match &root["joints"] {
        toml::Value::Array(joints) => joints,
        other => return Err(wrong_type("joints", "an array of tables", other)),
    };
    for (i, joint) in joints.iter().enumerate() {
        let p = format!("joints[{i}]");
        let joint = as_table(joint, &p)?;
        check_keys(joint, &p, JOINT_FIELDS)?;
        let link_path = format!("{p}.link");
        let link = as_table(&joint["link"], &link_path)?;
        check_keys(link, &link_path, LINK_FIELDS)?;
        let inertia_path = format!("{link_path}.inertia");
        check_keys(
            as_table(&link["inertia"], &inertia_path)?,
            &inertia_path,
            INERTIA_FIELDS,
        )?;
        let motor_path = format!("{p}.motor");
        check_keys(
            as_table(&joint["motor"], &motor_path)?,
            &motor_path,
            MOTOR_FIELDS,
        )?;
        // Type errors inside a joint are reported with the joint's path.
        toml::Value::Table(joint.clone())
            .try_into::<JointDescription>()
            .map_err(|e| Error::InvalidType {
                field: p.clone(),
                message: e.message().to_owned(),
            })?;
    }
    Ok(())
}

fn as_table<'a>(value: &'a toml::Value, path: &str) -> Result<&'a toml::Table, Error> {
    value
        .as_table()
        .ok_or_else(|| wrong_type(path, "a table", value))
}

fn wrong_type(path: &str, expected: &str, got: &toml::Value) -> Error {
    Error::InvalidType {
        field: path.to_owned(),
        message: format!("expected {expected}, found a {}", got.type_str()),
    }
}

/// Keys of the top level that may be absent.
const OPTIONAL_ROBOT_FIELDS: &[&str] = &["max_internal_step"];

fn check_keys(table: &toml::Table, path: &str, fields: &[&str]) -> Result<(), Error> {
    check_keys_with_optional(table, path, fields, &[])
}

fn check_keys_with_optional(
    table: &toml::Table,
    path: &str,
    fields: &[&str],
    optional: &[&str],
) -> Result<(), Error> {
    let join = |key: &str| {
        if path.is_empty() {
            key.to_owned()
        } else {
            format!("{path}.{key}")
        }
    };
    let known = |k: &str| fields.contains(&k) || optional.contains(&k);
    if let Some(unknown) = table.keys().find(|k| !known(k.as_str())) {
        return Err(Error::UnknownField {
            field: join(unknown),
            expected: fields
                .iter()
                .chain(optional)
                .copied()
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    if let Some(missing) = fields.iter().find(|f| !table.contains_key(**f)) {
        return Err(Error::MissingField {
            field: join(missing),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_optional_internal_step_is_checked() {
        assert_eq!(RobotDescription::scara().max_internal_step, None);
        assert_eq!(RobotDescription::puma560().max_internal_step, Some(1e-4));
        let with = |line: &str| scara_with(|t| *t = format!("{line}\n{t}"));
        assert_eq!(
            with("max_internal_step = 2e-4").unwrap().max_internal_step,
            Some(2e-4)
        );
        let error = with("max_internal_step = -1.0").unwrap_err().to_string();
        assert!(
            error.contains("max_internal_step must be positive"),
            "{error}"
        );
        let error = with("max_internal_stp = 1e-4").unwrap_err().to_string();
        assert!(
            error.contains("max_internal_stp is not a known field"),
            "{error}"
        );
        for robot in [RobotDescription::scara(), RobotDescription::puma560()] {
            let toml = robot.to_toml_string().unwrap();
            assert_eq!(RobotDescription::from_toml_str(&toml).unwrap(), robot);
            let bytes = postcard::to_stdvec(&robot).unwrap();
            assert_eq!(
                postcard::from_bytes::<RobotDescription>(&bytes).unwrap(),
                robot
            );
        }
    }

    fn scara_with(edit: impl FnOnce(&mut String)) -> Result<RobotDescription, Error> {
        let mut text = SCARA_TOML.to_owned();
        edit(&mut text);
        RobotDescription::from_toml_str(&text)
    }

    /// Replaces the `occurrence`-th (0-based) match of `from` in the SCARA text.
    fn replace_nth(text: &mut String, from: &str, to: &str, occurrence: usize) {
        let (index, _) = text
            .match_indices(from)
            .nth(occurrence)
            .unwrap_or_else(|| panic!("{from:?} #{occurrence} not in scara.toml"));
        text.replace_range(index..index + from.len(), to);
    }

    fn message(result: Result<RobotDescription, Error>) -> String {
        result
            .expect_err("description must be rejected")
            .to_string()
    }

    #[test]
    fn shipped_robots_parse_and_match_spec_tables() {
        let scara = RobotDescription::scara();
        assert_eq!(scara.joint_count(), 4);
        assert_eq!(scara.gravity, [0.0, 0.0, -9.81]);
        let kinds: Vec<_> = scara.joints.iter().map(|j| j.kind).collect();
        use JointKind::{Prismatic, Revolute};
        assert_eq!(kinds, [Revolute, Revolute, Prismatic, Revolute]);
        assert_eq!(scara.joints[1].alpha, std::f64::consts::PI);
        assert_eq!(scara.joints[3].d, 0.08);
        assert_eq!(scara.joints[1].link.inertia.xz, -0.0187);
        assert_eq!(scara.joints[3].link.inertia.zz, 4.3e-5);
        for j in &scara.joints {
            assert_eq!(j.motor.joint_stiffness, 750.0);
            assert_eq!(j.motor.torque_constant, j.motor.back_emf_constant);
        }
        assert_eq!(RobotDescription::puma560().joint_count(), 6);
        assert_eq!(RobotDescription::chain12().joint_count(), 12);
    }

    #[test]
    fn toml_round_trip_is_lossless() {
        for d in [
            RobotDescription::scara(),
            RobotDescription::puma560(),
            RobotDescription::chain12(),
        ] {
            let text = d.to_toml_string().unwrap();
            assert_eq!(RobotDescription::from_toml_str(&text).unwrap(), d);
        }
    }

    #[test]
    fn negative_mass_names_the_field() {
        let m = message(scara_with(|t| {
            replace_nth(t, "mass = 2.35", "mass = -1", 0)
        }));
        assert_eq!(m, "joints[2].link.mass must not be negative (got -1)");
    }

    #[test]
    fn non_positive_motor_constants_name_the_field() {
        let m = message(scara_with(|t| replace_nth(t, "R = 1.6", "R = 0.0", 1)));
        assert_eq!(m, "joints[1].motor.R must be positive (got 0)");
        let m = message(scara_with(|t| replace_nth(t, "K = 750.0", "K = -5.0", 3)));
        assert_eq!(m, "joints[3].motor.K must be positive (got -5)");
        for (field, from, to) in [
            ("L", "L = 0.001", "L = 0.0"),
            ("J", "J = 0.0002", "J = -0.0002"),
            ("r", "r = 0.01", "r = 0.0"),
            ("u_max", "u_max = 42.0", "u_max = 0.0"),
        ] {
            let m = message(scara_with(|t| replace_nth(t, from, to, 2)));
            assert!(
                m.starts_with(&format!("joints[2].motor.{field} must be positive")),
                "{m}"
            );
        }
        let m = message(scara_with(|t| replace_nth(t, "B = 0.001", "B = -0.001", 0)));
        assert_eq!(m, "joints[0].motor.B must not be negative (got -0.001)");
    }

    #[test]
    fn non_finite_values_name_the_field() {
        let m = message(scara_with(|t| replace_nth(t, "a = 0.6", "a = nan", 0)));
        assert_eq!(m, "joints[0].a must be finite (got NaN)");
        let m = message(scara_with(|t| {
            replace_nth(
                t,
                "gravity = [0.0, 0.0, -9.81]",
                "gravity = [0.0, inf, -9.81]",
                0,
            )
        }));
        assert_eq!(m, "gravity[1] must be finite (got inf)");
        let m = message(scara_with(|t| replace_nth(t, "xz = 0.0051", "xz = inf", 0)));
        assert_eq!(m, "joints[0].link.inertia.xz must be finite (got inf)");
    }

    #[test]
    fn missing_and_unknown_fields_are_named_with_their_path() {
        let m = message(scara_with(|t| replace_nth(t, "Kb = 0.26\n", "", 3)));
        assert_eq!(m, "joints[3].motor.Kb is missing");
        let m = message(scara_with(|t| {
            replace_nth(t, "mass = 19.1\n", "mas = 19.1\n", 0)
        }));
        assert!(
            m.starts_with(
                "joints[1].link.mas is not a known field (expected one of: mass, com, inertia)"
            ),
            "{m}"
        );
        let m = message(scara_with(|t| {
            replace_nth(t, "yz = 0.0 }", "yz = 0.0, zx = 0.0 }", 0)
        }));
        assert!(
            m.starts_with("joints[0].link.inertia.zx is not a known field"),
            "{m}"
        );
        let m = message(scara_with(|t| replace_nth(t, "name = ", "nam = ", 0)));
        assert!(m.starts_with("nam is not a known field"), "{m}");
    }

    #[test]
    fn wrong_types_and_syntax_are_reported() {
        let m = message(scara_with(|t| {
            replace_nth(t, "kind = \"prismatic\"", "kind = \"screw\"", 0)
        }));
        assert!(
            m.starts_with("joints[2] has the wrong type or shape"),
            "{m}"
        );
        assert!(m.contains("screw"), "{m}");
        let m = message(scara_with(|t| {
            replace_nth(t, "com = [-0.274, 0.0, 0.0]", "com = [1.0]", 0)
        }));
        assert!(
            m.starts_with("joints[1] has the wrong type or shape"),
            "{m}"
        );
        let m = message(scara_with(|t| replace_nth(t, "a = 0.4", "a = = 0.4", 0)));
        assert!(m.starts_with("robot description is not valid TOML"), "{m}");
        assert!(m.contains("line"), "toml's message with the position: {m}");
    }

    #[test]
    fn inertia_must_be_positive_semi_definite() {
        // Ixy larger than sqrt(Ixx Iyy): an indefinite tensor.
        let m = message(scara_with(|t| replace_nth(t, "xy = 0.0001", "xy = 0.5", 0)));
        assert!(
            m.starts_with("joints[1].link.inertia is not positive semi-definite"),
            "{m}"
        );
        // A zero tensor (point mass) is positive semi-definite and allowed.
        let mut d = RobotDescription::scara();
        d.joints[3].link.inertia = InertiaDescription {
            xx: 0.0,
            yy: 0.0,
            zz: 0.0,
            xy: 0.0,
            xz: 0.0,
            yz: 0.0,
        };
        d.validate().unwrap();
    }

    #[test]
    fn no_joints_is_an_error() {
        let text = "name = \"empty\"\ngravity = [0.0, 0.0, -9.81]\njoints = []\n";
        assert_eq!(
            message(RobotDescription::from_toml_str(text)),
            "joints must hold at least one joint"
        );
    }

    #[test]
    fn from_file_reports_the_path() {
        let m = message(RobotDescription::from_file("/nonexistent/robot.toml"));
        assert!(m.contains("/nonexistent/robot.toml"), "{m}");
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/scara.toml");
        assert_eq!(
            RobotDescription::from_file(path).unwrap(),
            RobotDescription::scara()
        );
    }
}
