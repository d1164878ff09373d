//! The robot description: DH table, link inertias and motor constants, read from TOML.
//!
//! The schema (docs/MODEL.md §1; the Python Pinocchio reference parses the same files):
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
//! v_max = 42.0
//! ```
//!
//! Every number of a `[[joints]]` entry is one row of [`JOINT_PARAMETERS`]: its TOML key, its
//! symbol, unit, rule and accessor. The TOML reader and writer, the validation, and the plant
//! FMU's parameters (names, units, descriptions, min/max) are all derived from that table.
//!
//! Standard DH (docs/MODEL.md §1): `A_i = Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)`.

use std::fmt;
use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::Error;

/// The SCARA of the paper (Tables 1–3, docs/MODEL.md §1), the default robot.
pub const SCARA_TOML: &str = include_str!("../robots/scara.toml");
/// The Puma 560 of Corke's Robotics Toolbox (standard DH), with the paper's motors.
pub const PUMA560_TOML: &str = include_str!("../robots/puma560.toml");
/// A synthetic 12-joint spatial chain (benchmarks and tests of long chains).
pub const CHAIN12_TOML: &str = include_str!("../robots/chain12.toml");
/// The Universal Robots UR5 (published DH and masses, cylinder inertias, assumed drives).
pub const UR5_TOML: &str = include_str!("../robots/ur5.toml");

/// Kind of joint i: which DH entry is the joint variable q_i.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum JointKind {
    /// θ_i = q_i + theta (rad); d_i constant.
    Revolute,
    /// d_i = q_i + d (m); θ_i constant.
    Prismatic,
}

impl JointKind {
    /// Every kind, in the order of [`JointKind::key`]s an error lists.
    pub const ALL: [JointKind; 2] = [JointKind::Revolute, JointKind::Prismatic];

    /// The value of `kind` in a description file.
    pub const fn key(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic => "prismatic",
        }
    }
}

// The descriptions derive serde for the FMU state's (postcard) encoding only; TOML is read and
// written through the parameter table below, which names every field in its errors.

/// Whole robot: name, gravity and the serial chain of joints (base to tip).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotDescription {
    /// Free-text name (required).
    pub name: String,
    /// Gravitational acceleration in frame 0 (m/s²); docs/MODEL.md §1: (0, 0, −9.81).
    pub gravity: [f64; 3],
    /// Joints 1..n, base to tip.
    pub joints: Vec<JointDescription>,
    /// Largest internal integration step (s) this robot's dynamics need, when the integrator's
    /// default ([`IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP`](crate::IntegratorSettings),
    /// converged for the SCARA) is not enough: optional, the Plant FMU's default of its
    /// `max_internal_step` parameter.
    pub max_internal_step: Option<f64>,
}

/// One DH row with the link it moves and the motor that drives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// Inertial parameters of link i, in frame i (docs/MODEL.md §1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkDescription {
    /// m_i (kg). Zero is allowed (Corke's Puma 560 gives m_1 = 0); negative is not.
    pub mass: f64,
    /// r_ci (m): centre of mass in frame i.
    pub com: [f64; 3],
    /// I_i (kg m²): inertia tensor about the centre of mass, in frame i's axes.
    pub inertia: InertiaDescription,
}

/// Entries of the symmetric inertia tensor `[[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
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
/// TOML keys, units and rules: [`JOINT_PARAMETERS`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MotorDescription {
    /// J (kg m²): rotor inertia.
    pub rotor_inertia: f64,
    /// B (N m s/rad): rotor viscous damping.
    pub rotor_damping: f64,
    /// r: gear reduction (link side = r · rotor side; m/rad for a prismatic joint).
    pub gear_ratio: f64,
    /// K (N m/rad, or N/m for a prismatic joint): joint stiffness.
    pub joint_stiffness: f64,
    /// R (Ω): armature resistance.
    pub armature_resistance: f64,
    /// L (H): armature inductance.
    pub armature_inductance: f64,
    /// Kb (V s/rad): back-emf constant.
    pub back_emf_constant: f64,
    /// Km (N m/A): torque constant.
    pub torque_constant: f64,
    /// v_max (V): voltage limit (Assumption 3). Informational: the controllers saturate, the
    /// plant applies whatever voltage it is given.
    pub v_max: f64,
}

// ------------------------------------------------------------------------------------------
// The per-joint parameter table
// ------------------------------------------------------------------------------------------

/// What a parameter's value must satisfy. Every rule includes "finite".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Any finite value.
    Finite,
    /// Finite and ≥ 0.
    NonNegative,
    /// Finite and > 0, checked as ≥ [`f64::MIN_POSITIVE`] (the smallest positive normal
    /// double): FMI's `min` is inclusive, so this is the declared bound that coincides with
    /// "> 0" on every value a model can meaningfully hold, and the check is exactly the bound.
    Positive,
}

impl Rule {
    /// The inclusive lower bound the rule declares (`min` in a model description); no rule
    /// has an upper bound.
    pub const fn min(self) -> Option<f64> {
        match self {
            Rule::Finite => None,
            Rule::NonNegative => Some(0.0),
            Rule::Positive => Some(f64::MIN_POSITIVE),
        }
    }

    /// Checks `value` against the rule; the error names `field`.
    pub fn check(self, field: impl FnOnce() -> FieldPath, value: f64) -> Result<(), Error> {
        let problem = if !value.is_finite() {
            Problem::NotFinite { value }
        } else if self.min().is_none_or(|min| value >= min) {
            return Ok(());
        } else if self == Rule::Positive {
            Problem::NotPositive { value }
        } else {
            Problem::Negative { value }
        };
        Err(Error::Field {
            field: field(),
            problem,
        })
    }
}

/// The unit of a parameter (Modelica unit grammar), which may depend on the joint's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// The same for both kinds.
    Same(&'static str),
    /// Revolute, prismatic.
    ByKind(&'static str, &'static str),
}

impl Unit {
    /// The unit for a joint of `kind`.
    pub const fn of(self, kind: JointKind) -> &'static str {
        match (self, kind) {
            (Unit::Same(u), _) => u,
            (Unit::ByKind(u, _), JointKind::Revolute) => u,
            (Unit::ByKind(_, u), JointKind::Prismatic) => u,
        }
    }
}

/// Where a parameter sits in a `[[joints]]` entry of the TOML file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TomlKey {
    /// The tables from the joint's entry down: `[]`, `["link"]`, `["link", "inertia"]`, `["motor"]`.
    pub tables: &'static [&'static str],
    /// The key in the innermost table.
    pub key: &'static str,
    /// For an element of an array value (`link.com`): which one, from 0.
    pub element: Option<usize>,
}

impl TomlKey {
    /// The dotted path inside the joint's entry, e.g. `motor.K`, `link.com`.
    pub fn path(&self) -> String {
        let mut path = String::new();
        for table in self.tables {
            path.push_str(table);
            path.push('.');
        }
        path.push_str(self.key);
        path
    }
}

/// One per-joint constant of the description.
#[derive(Debug)]
pub struct JointParameter {
    /// Its place in the TOML file.
    pub key: TomlKey,
    /// Its symbol, also the base of its plant-FMU variable name (`K` is `K[i]`; `com` with an
    /// element is `com[i,k]`).
    pub symbol: &'static str,
    /// Its unit.
    pub unit: Unit,
    /// What its value must satisfy.
    pub rule: Rule,
    /// The largest magnitude accepted, |value| <= max (in the unit of [`JointParameter::unit`]):
    /// far beyond any robot, physically motivated (docs/MODEL.md §7.1); `None` for the DH angles,
    /// whose every finite value is a rotation.
    pub max: Option<f64>,
    /// Plain physical meaning, `{i}` standing for the joint number.
    pub meaning: &'static str,
    /// Where it enters the model: the paper's equation (`eq. 2`), or empty.
    pub equation: &'static str,
    /// Reads it from a joint.
    pub get: fn(&JointDescription) -> f64,
    /// Writes it into a joint.
    pub set: fn(&mut JointDescription, f64),
}

impl JointParameter {
    /// The field of joint `joint` (counted from 1), for errors.
    pub fn field(&self, joint: usize) -> FieldPath {
        FieldPath {
            joint: Some(joint),
            key: self.key.path(),
            element: self.key.element,
        }
    }

    /// The physical meaning for joint `joint` (counted from 1).
    pub fn meaning(&self, joint: usize) -> String {
        self.meaning.replace("{i}", &joint.to_string())
    }

    /// The declared (min, max) of the parameter, both or neither (as FMI tools expect): the
    /// rule's minimum (else -max) and the magnitude bound (else the largest double).
    pub fn bounds(&self) -> Option<(f64, f64)> {
        match (self.rule.min(), self.max) {
            (None, None) => None,
            (min, max) => Some((
                min.unwrap_or(-max.unwrap_or(f64::MAX)),
                max.unwrap_or(f64::MAX),
            )),
        }
    }

    /// Checks `value` against the rule and the magnitude bound; the error names joint `joint`'s
    /// field.
    pub fn check(&self, joint: usize, value: f64) -> Result<(), Error> {
        self.rule.check(|| self.field(joint), value)?;
        match self.max {
            Some(max) if value.abs() > max => Err(Error::Field {
                field: self.field(joint),
                problem: Problem::TooLarge { value, max },
            }),
            _ => Ok(()),
        }
    }
}

macro_rules! parameter {
    (@element) => { None };
    (@element $element:literal) => { Some($element) };
    (@max) => { None };
    (@max $max:literal) => { Some($max) };
    (
        [$($table:literal),*] $key:literal $([$element:literal])?,
        $symbol:literal, $unit:expr, $rule:ident $(<= $max:literal)?, $meaning:literal,
        $equation:literal, |$j:ident| $place:expr
    ) => {
        JointParameter {
            key: TomlKey {
                tables: &[$($table),*],
                key: $key,
                element: parameter!(@element $($element)?),
            },
            symbol: $symbol,
            unit: $unit,
            rule: Rule::$rule,
            max: parameter!(@max $($max)?),
            meaning: $meaning,
            equation: $equation,
            get: |$j| $place,
            set: |$j, value| $place = value,
        }
    };
}

const ANGLE: Unit = Unit::Same("rad");
const LENGTH: Unit = Unit::Same("m");
const INERTIA: Unit = Unit::Same("kg.m2");

/// Every per-joint constant, in the order of the plant FMU's parameters.
///
/// The rules are what the model needs to run and to mean something physically: J and L divide
/// in eqs. (2) and (3); K > 0 and r > 0 make the joint a spring behind a gear (the equilibrium
/// start divides by both); R > 0 and v_max > 0 are physical resistances and limits; B ≥ 0 and
/// mass ≥ 0 are physical; Kb, Km ≥ 0 so that Kb = Km = 0 can switch the electro-mechanical
/// coupling off (the energy tests do; the equilibrium start refuses Km = 0 by name). The
/// diagonal of an inertia tensor is ≥ 0; the tensor as a whole is checked by
/// [`RobotDescription::validate`].
pub static JOINT_PARAMETERS: &[JointParameter] = &[
    parameter!([] "theta", "dh_theta", ANGLE, Finite,
        "DH angle theta of joint {i}: offset added to q (revolute joint) or constant (prismatic joint)",
        "", |j| j.theta),
    parameter!([] "d", "dh_d", LENGTH, Finite <= 1e3,
        "DH offset d of joint {i}: constant (revolute joint) or offset added to q (prismatic joint)",
        "", |j| j.d),
    parameter!([] "a", "dh_a", LENGTH, Finite <= 1e3, "DH link length a of link {i}", "", |j| j.a),
    parameter!([] "alpha", "dh_alpha", ANGLE, Finite, "DH link twist alpha of link {i}", "",
        |j| j.alpha),
    parameter!(["link"] "mass", "m", Unit::Same("kg"), NonNegative <= 1e6, "Mass of link {i}", "eq. 1",
        |j| j.link.mass),
    parameter!(["link"] "com"[0], "com", LENGTH, Finite <= 1e3,
        "Centre of mass of link {i}, x in frame {i}", "eq. 1", |j| j.link.com[0]),
    parameter!(["link"] "com"[1], "com", LENGTH, Finite <= 1e3,
        "Centre of mass of link {i}, y in frame {i}", "eq. 1", |j| j.link.com[1]),
    parameter!(["link"] "com"[2], "com", LENGTH, Finite <= 1e3,
        "Centre of mass of link {i}, z in frame {i}", "eq. 1", |j| j.link.com[2]),
    parameter!(["link", "inertia"] "xx", "I_xx", INERTIA, NonNegative <= 1e9,
        "Inertia tensor of link {i} about its centre of mass, entry xx (axes of frame {i})",
        "eq. 1", |j| j.link.inertia.xx),
    parameter!(["link", "inertia"] "yy", "I_yy", INERTIA, NonNegative <= 1e9,
        "Inertia tensor of link {i} about its centre of mass, entry yy (axes of frame {i})",
        "eq. 1", |j| j.link.inertia.yy),
    parameter!(["link", "inertia"] "zz", "I_zz", INERTIA, NonNegative <= 1e9,
        "Inertia tensor of link {i} about its centre of mass, entry zz (axes of frame {i})",
        "eq. 1", |j| j.link.inertia.zz),
    parameter!(["link", "inertia"] "xy", "I_xy", INERTIA, Finite <= 1e9,
        "Inertia tensor of link {i} about its centre of mass, entry xy (axes of frame {i})",
        "eq. 1", |j| j.link.inertia.xy),
    parameter!(["link", "inertia"] "xz", "I_xz", INERTIA, Finite <= 1e9,
        "Inertia tensor of link {i} about its centre of mass, entry xz (axes of frame {i})",
        "eq. 1", |j| j.link.inertia.xz),
    parameter!(["link", "inertia"] "yz", "I_yz", INERTIA, Finite <= 1e9,
        "Inertia tensor of link {i} about its centre of mass, entry yz (axes of frame {i})",
        "eq. 1", |j| j.link.inertia.yz),
    parameter!(["motor"] "J", "J", INERTIA, Positive <= 1e3, "Rotor inertia J of motor {i}", "eq. 2",
        |j| j.motor.rotor_inertia),
    parameter!(["motor"] "B", "B", Unit::Same("N.m.s/rad"), NonNegative <= 1e6,
        "Rotor viscous damping B of motor {i}", "eq. 2", |j| j.motor.rotor_damping),
    parameter!(["motor"] "r", "r", Unit::ByKind("1", "m/rad"), Positive <= 1e3,
        "Gear reduction r of joint {i} (link side = r times rotor side)", "eqs. 1-2",
        |j| j.motor.gear_ratio),
    parameter!(["motor"] "K", "K", Unit::ByKind("N.m/rad", "N/m"), Positive <= 1e12,
        "Joint stiffness K of joint {i}", "eqs. 1-2", |j| j.motor.joint_stiffness),
    parameter!(["motor"] "R", "R", Unit::Same("Ohm"), Positive <= 1e6,
        "Armature resistance R of motor {i}", "eq. 3", |j| j.motor.armature_resistance),
    parameter!(["motor"] "L", "L", Unit::Same("H"), Positive <= 1e3,
        "Armature inductance L of motor {i}", "eq. 3", |j| j.motor.armature_inductance),
    parameter!(["motor"] "Kb", "Kb", Unit::Same("V.s/rad"), NonNegative <= 1e3,
        "Back-emf constant Kb of motor {i}", "eq. 3", |j| j.motor.back_emf_constant),
    parameter!(["motor"] "Km", "Km", Unit::Same("N.m/A"), NonNegative <= 1e3,
        "Torque constant Km of motor {i}", "eq. 4", |j| j.motor.torque_constant),
    parameter!(["motor"] "v_max", "v_max", Unit::Same("V"), Positive <= 1e6,
        "Voltage limit of motor {i}; informational, the plant applies the voltage it is given",
        "Assumption 3", |j| j.motor.v_max),
];

/// The key of a joint's kind (the one per-joint field that is not a number).
const KIND_KEY: &str = "kind";

// ------------------------------------------------------------------------------------------
// Field paths and problems
// ------------------------------------------------------------------------------------------

/// Where in a description a problem is: a field of joint n (counted from 1, as the plant FMU's
/// variable names count), or a top-level field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldPath {
    /// The joint, from 1 (`None`: a top-level field).
    pub joint: Option<usize>,
    /// The dotted TOML key inside the joint's entry (`motor.K`; empty for the entry itself) or
    /// at the top level (`gravity`).
    pub key: String,
    /// The element of an array value, from 0 (shown from 1: `gravity[3]` is z).
    pub element: Option<usize>,
}

impl FieldPath {
    /// A top-level field.
    pub fn top(key: &str, element: Option<usize>) -> Self {
        FieldPath {
            joint: None,
            key: key.to_owned(),
            element,
        }
    }

    /// A field of joint `joint` (from 1).
    pub fn joint(joint: usize, key: &str) -> Self {
        FieldPath {
            joint: Some(joint),
            key: key.to_owned(),
            element: None,
        }
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.joint, self.key.is_empty()) {
            (Some(joint), true) => write!(f, "joint {joint}")?,
            (Some(joint), false) => write!(f, "joint {joint} {}", self.key)?,
            (None, _) => f.write_str(&self.key)?,
        }
        if let Some(element) = self.element {
            write!(f, "[{}]", element + 1)?;
        }
        Ok(())
    }
}

/// What is wrong with a field of a description.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    /// A required field is absent.
    #[error("is missing")]
    Missing,
    /// A field the schema does not know.
    #[error("is not a known field (expected one of: {expected})")]
    Unknown {
        /// The fields allowed at that place.
        expected: String,
    },
    /// A value of the wrong type or shape.
    #[error("has the wrong type: expected {expected}, found {found}")]
    WrongType {
        /// What the schema wants.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// NaN or infinite.
    #[error("must be finite (got {value})")]
    NotFinite {
        /// The value.
        value: f64,
    },
    /// Must be strictly positive.
    #[error("must be positive (got {value})")]
    NotPositive {
        /// The value.
        value: f64,
    },
    /// Must not be negative.
    #[error("must not be negative (got {value})")]
    Negative {
        /// The value.
        value: f64,
    },
    /// An older name of a key given beside the key itself ([`ALIASES`]).
    #[error("is an older name of {key}, which is given too: give one")]
    AliasConflict {
        /// The key it stands for.
        key: String,
    },
    /// Beyond the parameter's magnitude bound ([`JointParameter::max`]).
    #[error("must not exceed {max:e} in magnitude (got {value:e})")]
    TooLarge {
        /// The value.
        value: f64,
        /// The bound.
        max: f64,
    },
    /// An inertia tensor about the centre of mass that is not positive semi-definite.
    #[error(
        "is not positive semi-definite (smallest eigenvalue {min_eigenvalue:e} kg.m2 < -{tolerance:e})"
    )]
    InertiaNotPositiveSemiDefinite {
        /// Smallest eigenvalue of the tensor.
        min_eigenvalue: f64,
        /// Tolerance used (relative to the tensor's largest entry, with an absolute floor).
        tolerance: f64,
    },
    /// Principal moments that no rigid body has: the two smaller sum to less than the largest.
    #[error(
        "breaks the triangle inequality of principal moments of inertia (I1 + I2 >= I3 for \
         every rigid body): principal moments {principal:?} kg.m2"
    )]
    InertiaTriangleInequality {
        /// The principal moments, ascending.
        principal: [f64; 3],
    },
    /// This link and every link beyond it have zero mass and zero inertia: the revolute joint
    /// moves nothing, so D(q) of eq. (1) is singular.
    #[error(
        "and every link beyond it have zero mass and zero inertia: joint {joint} moves nothing, \
         so D(q) of eq. (1) is singular"
    )]
    JointMovesNothing {
        /// The joint, from 1.
        joint: usize,
    },
    /// This link and every link beyond it have zero mass: the prismatic joint moves no mass
    /// (inertia without mass does not resist a translation), so D(q) of eq. (1) is singular.
    #[error(
        "and every link beyond it have zero mass: the prismatic joint {joint} moves no mass, \
         so D(q) of eq. (1) is singular"
    )]
    JointMovesNoMass {
        /// The joint, from 1.
        joint: usize,
    },
}

/// Relative tolerance of the positive semi-definiteness and triangle-inequality checks of an
/// inertia tensor.
pub const INERTIA_PSD_RELATIVE_TOLERANCE: f64 = 1e-9;

const ROBOT_FIELDS: &[&str] = &["name", "gravity", "joints"];
/// Keys of the top level that may be absent.
const OPTIONAL_ROBOT_FIELDS: &[&str] = &["max_internal_step"];

fn field_error(field: FieldPath, problem: Problem) -> Error {
    Error::Field { field, problem }
}

impl RobotDescription {
    /// The paper's SCARA (docs/MODEL.md §1, Tables 1–3), from the shipped `robots/scara.toml`.
    pub fn scara() -> Self {
        Self::from_toml_str(SCARA_TOML).expect("shipped robots/scara.toml is valid")
    }

    /// Corke's Puma 560 (standard DH) with the paper's motors, from `robots/puma560.toml`.
    pub fn puma560() -> Self {
        Self::from_toml_str(PUMA560_TOML).expect("shipped robots/puma560.toml is valid")
    }

    /// A synthetic 12-joint spatial chain, from `robots/chain12.toml`.
    pub fn chain12() -> Self {
        Self::from_toml_str(CHAIN12_TOML).expect("shipped robots/chain12.toml is valid")
    }

    /// The UR5 (its plant FMU: UR5.fmu), from `robots/ur5.toml`.
    pub fn ur5() -> Self {
        Self::from_toml_str(UR5_TOML).expect("shipped robots/ur5.toml is valid")
    }

    /// The names of the shipped robots, as [`shipped`](Self::shipped) takes them.
    pub const SHIPPED: [&'static str; 4] = ["scara", "puma560", "chain12", "ur5"];

    /// A shipped robot by its file's stem (`scara`, `puma560`, `chain12`, `ur5`).
    pub fn shipped(name: &str) -> Option<Self> {
        match name {
            "scara" => Some(Self::scara()),
            "puma560" => Some(Self::puma560()),
            "chain12" => Some(Self::chain12()),
            "ur5" => Some(Self::ur5()),
            _ => None,
        }
    }

    /// Parses and validates a description.
    ///
    /// Missing, unknown and mistyped fields are reported with their place
    /// (`joint 2 motor.K is missing`), then the values are checked by [`validate`](Self::validate).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        let root: toml::Table = text.parse().map_err(|e: toml::de::Error| Error::Syntax {
            message: e.to_string(),
        })?;
        check_keys(&root, None, &[], ROBOT_FIELDS, OPTIONAL_ROBOT_FIELDS)?;
        let name = match &root["name"] {
            toml::Value::String(name) => name.clone(),
            other => return Err(wrong_type(FieldPath::top("name", None), "a string", other)),
        };
        let gravity = read_array(&root["gravity"], || FieldPath::top("gravity", None))?;
        let max_internal_step = root
            .get("max_internal_step")
            .map(|value| {
                number(value).ok_or_else(|| {
                    wrong_type(FieldPath::top("max_internal_step", None), "a number", value)
                })
            })
            .transpose()?;
        let joints = match &root["joints"] {
            toml::Value::Array(joints) => joints,
            other => {
                return Err(wrong_type(
                    FieldPath::top("joints", None),
                    "an array of tables ([[joints]])",
                    other,
                ));
            }
        };
        let joints = joints
            .iter()
            .enumerate()
            .map(|(i, joint)| read_joint(joint, i + 1))
            .collect::<Result<Vec<_>, _>>()?;
        let description = RobotDescription {
            name,
            gravity,
            joints,
            max_internal_step,
        };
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
        let mut root = toml::Table::new();
        root.insert("name".into(), self.name.clone().into());
        root.insert(
            "gravity".into(),
            toml::Value::Array(self.gravity.iter().map(|&g| g.into()).collect()),
        );
        if let Some(step) = self.max_internal_step {
            root.insert("max_internal_step".into(), step.into());
        }
        let joints = self.joints.iter().map(write_joint).collect();
        root.insert("joints".into(), toml::Value::Array(joints));
        toml::to_string(&root).map_err(|e| Error::Serialize {
            message: e.to_string(),
        })
    }

    /// Number of joints n.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Checks every value: each parameter of [`JOINT_PARAMETERS`] by its rule; gravity finite;
    /// `max_internal_step` positive; at least one joint; every inertia tensor positive
    /// semi-definite with principal moments that satisfy the triangle inequality; and no joint
    /// that moves nothing (a massless, inertia-free tail of links leaves D(q) singular for
    /// every q).
    ///
    /// These are necessary conditions: D(q) can still be singular at particular
    /// configurations (e.g. a tip link whose only mass lies on its joint axis), which the
    /// dynamics report when they meet it.
    pub fn validate(&self) -> Result<(), Error> {
        for (k, &g) in self.gravity.iter().enumerate() {
            Rule::Finite.check(|| FieldPath::top("gravity", Some(k)), g)?;
        }
        if self.joints.is_empty() {
            return Err(Error::NoJoints);
        }
        if let Some(step) = self.max_internal_step {
            Rule::Positive.check(|| FieldPath::top("max_internal_step", None), step)?;
        }
        for (i, joint) in self.joints.iter().enumerate() {
            for parameter in JOINT_PARAMETERS {
                parameter.check(i + 1, (parameter.get)(joint))?;
            }
            check_inertia(&joint.link.inertia, i + 1)?;
        }
        check_every_joint_moves_something(&self.joints)
    }
}

/// Positive semi-definite, and principal moments I1 ≤ I2 ≤ I3 with I1 + I2 ≥ I3.
fn check_inertia(inertia: &InertiaDescription, joint: usize) -> Result<(), Error> {
    let field = || FieldPath::joint(joint, "link.inertia");
    let tensor = inertia.matrix();
    let tolerance = INERTIA_PSD_RELATIVE_TOLERANCE * tensor.amax() + 1e-15;
    let mut principal: [f64; 3] = SymmetricEigen::new(tensor).eigenvalues.into();
    principal.sort_by(f64::total_cmp);
    if principal[0] < -tolerance {
        return Err(field_error(
            field(),
            Problem::InertiaNotPositiveSemiDefinite {
                min_eigenvalue: principal[0],
                tolerance,
            },
        ));
    }
    if principal[0] + principal[1] < principal[2] - tolerance {
        return Err(field_error(
            field(),
            Problem::InertiaTriangleInequality { principal },
        ));
    }
    Ok(())
}

/// A joint whose links from it to the tip carry no mass (prismatic) or no mass and no inertia
/// (revolute) contributes a zero row and column to D(q).
fn check_every_joint_moves_something(joints: &[JointDescription]) -> Result<(), Error> {
    let mut tail_mass = 0.0;
    let mut tail_inertia = false;
    let mut first_bad = None;
    for (i, joint) in joints.iter().enumerate().rev() {
        tail_mass += joint.link.mass;
        tail_inertia |= joint.link.inertia.matrix().amax() > 0.0;
        let prismatic = joint.kind == JointKind::Prismatic;
        if tail_mass == 0.0 && (prismatic || !tail_inertia) {
            first_bad = Some((i + 1, prismatic));
        }
    }
    match first_bad {
        None => Ok(()),
        Some((joint, prismatic)) => Err(field_error(
            FieldPath::joint(joint, "link"),
            if prismatic {
                Problem::JointMovesNoMass { joint }
            } else {
                Problem::JointMovesNothing { joint }
            },
        )),
    }
}

// ------------------------------------------------------------------------------------------
// Reading and writing TOML through the table
// ------------------------------------------------------------------------------------------

/// The keys of the table at `tables` inside a joint's entry, in the table's order: the keys of
/// the parameters that live there and the sub-tables on the way to others.
fn joint_schema(tables: &[&str]) -> Vec<&'static str> {
    let mut keys: Vec<&'static str> = if tables.is_empty() {
        vec![KIND_KEY]
    } else {
        vec![]
    };
    for parameter in JOINT_PARAMETERS {
        let t = parameter.key.tables;
        let key = if t == tables {
            Some(parameter.key.key)
        } else if t.len() > tables.len() && &t[..tables.len()] == tables {
            Some(t[tables.len()])
        } else {
            None
        };
        if let Some(key) = key.filter(|k| !keys.contains(k)) {
            keys.push(key);
        }
    }
    keys
}

/// The length of the array value at `tables`.`key` (the number of its elements in the table).
fn array_len(key: &TomlKey) -> usize {
    JOINT_PARAMETERS
        .iter()
        .filter(|p| p.key.tables == key.tables && p.key.key == key.key)
        .count()
}

fn is_subtable(tables: &[&str], key: &str) -> bool {
    let mut path = tables.to_vec();
    path.push(key);
    JOINT_PARAMETERS
        .iter()
        .any(|p| p.key.tables.len() >= path.len() && p.key.tables[..path.len()] == path[..])
}

/// Keys of a joint's entry read as another: (tables, older key, key). The voltage limit was
/// `motor.u_max` before it became `v_max` in every FMU (docs/MODEL.md §7); files that say
/// `u_max` still read, and the writer writes `v_max`.
pub const ALIASES: &[(&[&str], &str, &str)] = &[(&["motor"], "u_max", "v_max")];

/// The joint's entry with every [`ALIASES`] key renamed to its key.
fn resolve_aliases(value: &toml::Value, joint: usize) -> Result<toml::Value, Error> {
    let mut value = value.clone();
    for (tables, old, new) in ALIASES {
        let mut table = value.as_table_mut();
        for name in *tables {
            table = table
                .and_then(|t| t.get_mut(*name))
                .and_then(|v| v.as_table_mut());
        }
        let Some(table) = table else { continue };
        if let Some(found) = table.remove(*old) {
            let mut path = tables.to_vec();
            if table.contains_key(*new) {
                path.push(old);
                return Err(field_error(
                    FieldPath::joint(joint, &path.join(".")),
                    Problem::AliasConflict {
                        key: {
                            path.pop();
                            path.push(new);
                            path.join(".")
                        },
                    },
                ));
            }
            table.insert((*new).to_owned(), found);
        }
    }
    Ok(value)
}

fn read_joint(value: &toml::Value, joint: usize) -> Result<JointDescription, Error> {
    let value = &resolve_aliases(value, joint)?;
    let root = as_table(value, FieldPath::joint(joint, ""))?;
    check_joint_tables(root, joint, &mut Vec::new())?;
    let kind = match &root[KIND_KEY] {
        toml::Value::String(s) => JointKind::ALL.into_iter().find(|k| k.key() == s),
        _ => None,
    }
    .ok_or_else(|| {
        let expected = JointKind::ALL
            .map(|k| format!("{:?}", k.key()))
            .join(" or ");
        wrong_type(
            FieldPath::joint(joint, KIND_KEY),
            &expected,
            &root[KIND_KEY],
        )
    })?;
    let mut description = JointDescription {
        kind,
        theta: 0.0,
        d: 0.0,
        a: 0.0,
        alpha: 0.0,
        link: LinkDescription::default(),
        motor: MotorDescription::default(),
    };
    for parameter in JOINT_PARAMETERS {
        let mut table = root;
        for name in parameter.key.tables {
            table = table[*name]
                .as_table()
                .expect("checked by check_joint_tables");
        }
        let raw = &table[parameter.key.key];
        let field = || FieldPath::joint(joint, &parameter.key.path());
        let value = match parameter.key.element {
            None => number(raw).ok_or_else(|| wrong_type(field(), "a number", raw))?,
            Some(k) => read_elements(raw, array_len(&parameter.key), field)?[k],
        };
        (parameter.set)(&mut description, value);
    }
    Ok(description)
}

/// Checks the keys of every table of a joint's entry, from `tables` down.
fn check_joint_tables(
    table: &toml::Table,
    joint: usize,
    tables: &mut Vec<&'static str>,
) -> Result<(), Error> {
    let schema = joint_schema(tables);
    check_keys(table, Some(joint), tables, &schema, &[])?;
    for key in schema {
        if is_subtable(tables, key) {
            tables.push(key);
            let path = FieldPath::joint(joint, &tables.join("."));
            check_joint_tables(as_table(&table[key], path)?, joint, tables)?;
            tables.pop();
        }
    }
    Ok(())
}

fn read_array<const N: usize>(
    value: &toml::Value,
    field: impl Fn() -> FieldPath,
) -> Result<[f64; N], Error> {
    let elements = read_elements(value, N, field)?;
    Ok(std::array::from_fn(|k| elements[k]))
}

fn read_elements(
    value: &toml::Value,
    len: usize,
    field: impl Fn() -> FieldPath,
) -> Result<Vec<f64>, Error> {
    let expected = || format!("an array of {len} numbers");
    let toml::Value::Array(array) = value else {
        return Err(wrong_type(field(), &expected(), value));
    };
    if array.len() != len {
        return Err(field_error(
            field(),
            Problem::WrongType {
                expected: expected(),
                found: format!("an array of {}", array.len()),
            },
        ));
    }
    array
        .iter()
        .enumerate()
        .map(|(k, element)| {
            number(element).ok_or_else(|| {
                let mut path = field();
                path.element = Some(k);
                wrong_type(path, "a number", element)
            })
        })
        .collect()
}

/// A TOML float or integer as f64.
fn number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn as_table(value: &toml::Value, field: FieldPath) -> Result<&toml::Table, Error> {
    value
        .as_table()
        .ok_or_else(|| wrong_type(field, "a table", value))
}

fn wrong_type(field: FieldPath, expected: &str, found: &toml::Value) -> Error {
    let found = match found {
        toml::Value::String(s) => format!("the string {s:?}"),
        toml::Value::Array(a) => format!("an array of {}", a.len()),
        other => format!("a {}", other.type_str()),
    };
    field_error(
        field,
        Problem::WrongType {
            expected: expected.to_owned(),
            found,
        },
    )
}

/// Checks that `table` holds exactly `fields` (plus any of `optional`).
fn check_keys(
    table: &toml::Table,
    joint: Option<usize>,
    tables: &[&str],
    fields: &[&str],
    optional: &[&str],
) -> Result<(), Error> {
    let field = |key: &str| {
        let mut path = tables.to_vec();
        path.push(key);
        FieldPath {
            joint,
            key: path.join("."),
            element: None,
        }
    };
    let known = |k: &str| fields.contains(&k) || optional.contains(&k);
    if let Some(unknown) = table.keys().find(|k| !known(k.as_str())) {
        let expected = fields.iter().chain(optional).copied().collect::<Vec<_>>();
        return Err(field_error(
            field(unknown),
            Problem::Unknown {
                expected: expected.join(", "),
            },
        ));
    }
    if let Some(missing) = fields.iter().find(|f| !table.contains_key(**f)) {
        return Err(field_error(field(missing), Problem::Missing));
    }
    Ok(())
}

fn write_joint(joint: &JointDescription) -> toml::Value {
    let mut root = toml::Table::new();
    root.insert(KIND_KEY.into(), joint.kind.key().into());
    for parameter in JOINT_PARAMETERS {
        let mut table = &mut root;
        for name in parameter.key.tables {
            table = table
                .entry(*name)
                .or_insert_with(|| toml::Table::new().into())
                .as_table_mut()
                .expect("a table of the schema");
        }
        let value = (parameter.get)(joint);
        match parameter.key.element {
            None => {
                table.insert(parameter.key.key.into(), value.into());
            }
            Some(k) => {
                let len = array_len(&parameter.key);
                let array = table
                    .entry(parameter.key.key)
                    .or_insert_with(|| toml::Value::Array(vec![0.0.into(); len]));
                array.as_array_mut().expect("an array of the schema")[k] = value.into();
            }
        }
    }
    toml::Value::Table(root)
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
        assert_eq!(m, "joint 3 link.mass must not be negative (got -1)");
    }

    #[test]
    fn non_positive_motor_constants_name_the_field() {
        let m = message(scara_with(|t| replace_nth(t, "R = 1.6", "R = 0.0", 1)));
        assert_eq!(m, "joint 2 motor.R must be positive (got 0)");
        let m = message(scara_with(|t| replace_nth(t, "K = 750.0", "K = -5.0", 3)));
        assert_eq!(m, "joint 4 motor.K must be positive (got -5)");
        for (field, from, to) in [
            ("L", "L = 0.001", "L = 0.0"),
            ("J", "J = 0.0002", "J = -0.0002"),
            ("r", "r = 0.01", "r = 0.0"),
            ("v_max", "v_max = 42.0", "v_max = 0.0"),
        ] {
            let m = message(scara_with(|t| replace_nth(t, from, to, 2)));
            assert!(
                m.starts_with(&format!("joint 3 motor.{field} must be positive")),
                "{m}"
            );
        }
        let m = message(scara_with(|t| replace_nth(t, "B = 0.001", "B = -0.001", 0)));
        assert_eq!(m, "joint 1 motor.B must not be negative (got -0.001)");
    }

    #[test]
    fn non_finite_values_name_the_field() {
        let m = message(scara_with(|t| replace_nth(t, "a = 0.6", "a = nan", 0)));
        assert_eq!(m, "joint 1 a must be finite (got NaN)");
        let m = message(scara_with(|t| {
            replace_nth(
                t,
                "gravity = [0.0, 0.0, -9.81]",
                "gravity = [0.0, inf, -9.81]",
                0,
            )
        }));
        assert_eq!(m, "gravity[2] must be finite (got inf)");
        let m = message(scara_with(|t| replace_nth(t, "xz = 0.0051", "xz = inf", 0)));
        assert_eq!(m, "joint 1 link.inertia.xz must be finite (got inf)");
    }

    #[test]
    fn missing_and_unknown_fields_are_named_with_their_path() {
        let m = message(scara_with(|t| replace_nth(t, "Kb = 0.26\n", "", 3)));
        assert_eq!(m, "joint 4 motor.Kb is missing");
        let m = message(scara_with(|t| {
            replace_nth(t, "mass = 19.1\n", "mas = 19.1\n", 0)
        }));
        assert!(
            m.starts_with(
                "joint 2 link.mas is not a known field (expected one of: mass, com, inertia)"
            ),
            "{m}"
        );
        let m = message(scara_with(|t| {
            replace_nth(t, "yz = 0.0 }", "yz = 0.0, zx = 0.0 }", 0)
        }));
        assert!(
            m.starts_with("joint 1 link.inertia.zx is not a known field"),
            "{m}"
        );
        let m = message(scara_with(|t| replace_nth(t, "name = ", "nam = ", 0)));
        assert!(m.starts_with("nam is not a known field"), "{m}");
    }

    #[test]
    fn wrong_types_and_syntax_name_the_field() {
        let m = message(scara_with(|t| {
            replace_nth(t, "kind = \"prismatic\"", "kind = \"screw\"", 0)
        }));
        assert_eq!(
            m,
            "joint 3 kind has the wrong type: expected \"revolute\" or \"prismatic\", found the \
             string \"screw\""
        );
        let m = message(scara_with(|t| {
            replace_nth(t, "com = [-0.274, 0.0, 0.0]", "com = [1.0]", 0)
        }));
        assert_eq!(
            m,
            "joint 2 link.com has the wrong type: expected an array of 3 numbers, found an array of 1"
        );
        let m = message(scara_with(|t| {
            replace_nth(t, "com = [-0.274, 0.0, 0.0]", "com = [1.0, true, 0.0]", 0)
        }));
        assert_eq!(
            m,
            "joint 2 link.com[2] has the wrong type: expected a number, found a boolean"
        );
        let m = message(scara_with(|t| {
            replace_nth(t, "mass = 19.1", "mass = \"heavy\"", 0)
        }));
        assert_eq!(
            m,
            "joint 2 link.mass has the wrong type: expected a number, found the string \"heavy\""
        );
        let m = message(scara_with(|t| {
            replace_nth(t, "gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0]", 0)
        }));
        assert_eq!(
            m,
            "gravity has the wrong type: expected an array of 3 numbers, found an array of 2"
        );
        let m = message(scara_with(|t| replace_nth(t, "name = ", "name = 3 #", 0)));
        assert_eq!(
            m,
            "name has the wrong type: expected a string, found a integer"
        );
        let m = message(scara_with(|t| {
            replace_nth(
                t,
                "[joints.motor]\nJ = 0.0002",
                "motor = 1\n[joints.moto]\nJ = 0.0002",
                1,
            )
        }));
        assert!(m.starts_with("joint 2 moto is not a known field"), "{m}");
        let m = message(scara_with(|t| replace_nth(t, "a = 0.4", "a = = 0.4", 0)));
        assert!(m.starts_with("robot description is not valid TOML"), "{m}");
        assert!(m.contains("line"), "toml's message with the position: {m}");
        // Integers are numbers.
        let d = scara_with(|t| replace_nth(t, "K = 750.0", "K = 750", 0)).unwrap();
        assert_eq!(d.joints[0].motor.joint_stiffness, 750.0);
    }

    #[test]
    fn errors_carry_the_field_as_a_structure() {
        let error = scara_with(|t| replace_nth(t, "K = 750.0", "K = -5.0", 1)).unwrap_err();
        assert_eq!(
            error.field(),
            Some(&FieldPath {
                joint: Some(2),
                key: "motor.K".into(),
                element: None
            })
        );
        assert!(matches!(
            error,
            Error::Field {
                problem: Problem::NotPositive { value: -5.0 },
                ..
            }
        ));
    }

    #[test]
    fn inertia_must_satisfy_the_triangle_inequality() {
        // Izz above Ixx + Iyy: no mass distribution has these principal moments.
        let m = message(scara_with(|t| replace_nth(t, "zz = 0.0002", "zz = 0.2", 0)));
        assert!(
            m.starts_with("joint 3 link.inertia breaks the triangle inequality"),
            "{m}"
        );
        // The same tensor rotated (products of inertia) is caught on its principal moments.
        let mut d = RobotDescription::scara();
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let rotation = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let tensor =
            rotation * Matrix3::from_diagonal(&[0.01, 0.2, 0.3].into()) * rotation.transpose();
        d.joints[1].link.inertia = InertiaDescription {
            xx: tensor[(0, 0)],
            yy: tensor[(1, 1)],
            zz: tensor[(2, 2)],
            xy: tensor[(0, 1)],
            xz: tensor[(0, 2)],
            yz: tensor[(1, 2)],
        };
        let error = d.validate().unwrap_err();
        assert!(
            matches!(
                error,
                Error::Field {
                    problem: Problem::InertiaTriangleInequality { .. },
                    ..
                }
            ),
            "{error}"
        );
        // The limiting case (a flat plate: Ixx + Iyy = Izz) is a rigid body.
        d.joints[1].link.inertia = InertiaDescription {
            xx: 0.1,
            yy: 0.2,
            zz: 0.3,
            ..Default::default()
        };
        d.validate().unwrap();
    }

    #[test]
    fn a_joint_that_moves_nothing_is_rejected() {
        let mut d = RobotDescription::scara();
        d.joints[3].link.mass = 0.0;
        d.joints[3].link.inertia = InertiaDescription::default();
        assert_eq!(
            d.validate().unwrap_err().to_string(),
            "joint 4 link and every link beyond it have zero mass and zero inertia: joint 4 moves \
             nothing, so D(q) of eq. (1) is singular"
        );
        // Joint 3 is prismatic: the inertia of link 4 does not resist its translation.
        let mut d = RobotDescription::scara();
        d.joints[2].link.mass = 0.0;
        d.joints[3].link.mass = 0.0;
        let m = d.validate().unwrap_err().to_string();
        assert!(
            m.starts_with("joint 3 link and every link beyond it have zero mass: the prismatic"),
            "{m}"
        );
        // A massless link with inertia (Puma 560 link 1), or a massless link with mass beyond
        // it, moves something.
        let mut d = RobotDescription::scara();
        d.joints[0].link.mass = 0.0;
        d.joints[0].link.inertia = InertiaDescription::default();
        d.validate().unwrap();
        RobotDescription::puma560().validate().unwrap();
    }

    /// The table is the one home of the per-joint fields: it covers every number of a joint
    /// exactly once, its keys are the file's keys, and its rules are what the reader enforces.
    #[test]
    fn the_parameter_table_covers_every_joint_field_once() {
        let mut joint = RobotDescription::scara().joints[0].clone();
        for (k, parameter) in JOINT_PARAMETERS.iter().enumerate() {
            (parameter.set)(&mut joint, 1000.0 + k as f64);
        }
        for (k, parameter) in JOINT_PARAMETERS.iter().enumerate() {
            assert_eq!(
                (parameter.get)(&joint),
                1000.0 + k as f64,
                "{}",
                parameter.symbol
            );
        }
        // postcard writes each f64 as 8 bytes and the kind as 1: a field the table misses
        // would add 8 bytes (and keep its old value).
        let bytes = postcard::to_stdvec(&joint).unwrap();
        assert_eq!(bytes.len(), 1 + 8 * JOINT_PARAMETERS.len());

        // Every key of a shipped file's joint is the table's (or `kind`), and vice versa.
        let root: toml::Table = SCARA_TOML.parse().unwrap();
        let first = root["joints"].as_array().unwrap()[0].as_table().unwrap();
        let mut file_keys = vec![];
        fn walk(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
            for (k, v) in t {
                let path = format!("{prefix}{k}");
                match v {
                    toml::Value::Table(sub) => walk(sub, &format!("{path}."), out),
                    _ => out.push(path),
                }
            }
        }
        walk(first, "", &mut file_keys);
        let mut table_keys: Vec<String> = JOINT_PARAMETERS.iter().map(|p| p.key.path()).collect();
        table_keys.push(KIND_KEY.into());
        table_keys.dedup();
        file_keys.sort();
        table_keys.sort();
        assert_eq!(file_keys, table_keys);

        // Each rule is enforced at its declared bound: the bound passes, just below fails.
        for parameter in JOINT_PARAMETERS {
            let Some(min) = parameter.rule.min() else {
                continue;
            };
            for (value, ok) in [(min, true), (min.next_down(), false)] {
                let mut d = RobotDescription::scara();
                (parameter.set)(&mut d.joints[1], value);
                // Keep the inertia tensor consistent while probing a diagonal entry.
                if parameter.key.tables == ["link", "inertia"] {
                    d.joints[1].link.inertia = InertiaDescription::default();
                    (parameter.set)(&mut d.joints[1], value);
                }
                let result = d.validate();
                assert_eq!(
                    result.is_ok(),
                    ok,
                    "{} = {value}: {result:?}",
                    parameter.symbol
                );
                if let Err(error) = result {
                    assert_eq!(error.field(), Some(&parameter.field(2)));
                }
            }
        }
    }

    #[test]
    fn inertia_must_be_positive_semi_definite() {
        // Ixy larger than sqrt(Ixx Iyy): an indefinite tensor.
        let m = message(scara_with(|t| replace_nth(t, "xy = 0.0001", "xy = 0.5", 0)));
        assert!(
            m.starts_with("joint 2 link.inertia is not positive semi-definite"),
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
    fn the_voltage_limit_reads_under_its_older_name_and_is_written_under_its_own() {
        let old = SCARA_TOML.replace("v_max = 42.0", "u_max = 42.0");
        assert_ne!(old, SCARA_TOML);
        assert_eq!(
            RobotDescription::from_toml_str(&old).unwrap(),
            RobotDescription::scara()
        );
        let written = RobotDescription::scara().to_toml_string().unwrap();
        assert!(written.contains("v_max = 42.0") && !written.contains("u_max"));
        let both = SCARA_TOML.replacen("v_max = 42.0", "v_max = 42.0\nu_max = 42.0", 1);
        assert_eq!(
            message(RobotDescription::from_toml_str(&both)),
            "joint 1 motor.u_max is an older name of motor.v_max, which is given too: give one"
        );
    }

    #[test]
    fn each_magnitude_bound_is_enforced_at_its_value_naming_the_field() {
        for parameter in JOINT_PARAMETERS {
            let Some(max) = parameter.max else {
                assert!(parameter.symbol.starts_with("dh_") && parameter.unit == ANGLE);
                continue;
            };
            for (value, ok) in [(max, true), (max.next_up(), false), (f64::MAX, false)] {
                let mut d = RobotDescription::scara();
                if parameter.key.tables == ["link", "inertia"] {
                    // Inside a tensor with the largest diagonal, so that the diagonal entries
                    // at their bound stay a rigid body's.
                    d.joints[1].link.inertia = InertiaDescription {
                        xx: max,
                        yy: max,
                        zz: max,
                        ..Default::default()
                    };
                }
                (parameter.set)(&mut d.joints[1], value);
                let result = d.validate();
                let too_large = matches!(
                    &result,
                    Err(Error::Field {
                        problem: Problem::TooLarge { .. },
                        ..
                    })
                );
                // At the bound an off-diagonal inertia entry leaves a tensor no rigid body has,
                // refused by the tensor's own check, not by the bound.
                assert_eq!(too_large, !ok, "{} = {value}: {result:?}", parameter.symbol);
                if !ok {
                    let error = result.unwrap_err();
                    assert_eq!(error.field(), Some(&parameter.field(2)), "{error}");
                    assert!(error.to_string().contains("must not exceed 1e"), "{error}");
                }
            }
            assert_eq!(
                parameter.bounds(),
                Some((parameter.rule.min().unwrap_or(-max), max))
            );
        }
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
