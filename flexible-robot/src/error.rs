//! The crate's one error type (openrr/k style: struct variants that carry the facts).

use std::path::PathBuf;

use crate::description::{FieldPath, Problem};

/// Everything that can go wrong in this crate.
///
/// Description errors ([`Error::Field`]) carry the offending field as a [`FieldPath`] (joint
/// counted from 1, TOML key), e.g. `joint 3 link.mass must not be negative (got -1)`.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The text is not valid TOML (toml's message, with line and column, is included).
    #[error("robot description is not valid TOML: {message}")]
    Syntax {
        /// The TOML parser's message.
        message: String,
    },
    /// A field of a robot description is missing, unknown, mistyped or out of its rule.
    #[error("{field} {problem}")]
    Field {
        /// Where: the joint (from 1) and the TOML key.
        field: FieldPath,
        /// What is wrong.
        problem: Problem,
    },
    /// A value is NaN or infinite.
    #[error("{field} must be finite (got {value})")]
    NotFinite {
        /// Name of the argument, e.g. `v[2]`.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// The description has an empty `joints` array.
    #[error("joints must hold at least one joint")]
    NoJoints,
    /// Reading or writing a description file failed.
    #[error("cannot read robot description {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Serialising a description to TOML failed.
    #[error("cannot write robot description as TOML: {message}")]
    Serialize {
        /// The serialiser's message.
        message: String,
    },
    /// A vector or matrix argument has the wrong length.
    #[error("{what} must have length {expected} (got {got})")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// An integrator setting or step argument is out of range.
    #[error("{setting} is out of range: {reason} (got {value})")]
    InvalidSetting {
        /// Name of the setting or argument (as the FMU exposes it).
        setting: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },
    /// The link inertia matrix D(q) of eq. (1) is not positive definite at this configuration
    /// (e.g. a massless, inertia-free link), so q'' is undefined.
    #[error(
        "inertia matrix D(q) is not positive definite at t = {time} s (pivot {pivot} of {joints})"
    )]
    SingularInertiaMatrix {
        /// Simulation time at which it happened.
        time: f64,
        /// 1-based joint index of the failing Cholesky pivot.
        pivot: usize,
        /// Number of joints.
        joints: usize,
    },
    /// Integration produced a NaN or infinite state.
    #[error("state {state} became non-finite ({value}) at t = {time} s")]
    NonFiniteState {
        /// Name of the state with its 1-based joint, e.g. `dq[4]` (see [`crate::StateBlock::name`]).
        state: String,
        /// The value.
        value: f64,
        /// Simulation time at the end of the internal step where it happened.
        time: f64,
    },
}

impl Error {
    /// The description field an error is about, if it is about one.
    pub fn field(&self) -> Option<&FieldPath> {
        match self {
            Error::Field { field, .. } => Some(field),
            _ => None,
        }
    }
}
