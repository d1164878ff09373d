//! The crate's one error type (openrr/k style: struct variants that carry the facts).

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
///
/// Description errors name the offending field with its TOML path, e.g.
/// `joints[2].link.mass must not be negative (got -1)`.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The text is not valid TOML (toml's message, with line and column, is included).
    #[error("robot description is not valid TOML: {message}")]
    Syntax {
        /// The TOML parser's message.
        message: String,
    },
    /// A required field is absent.
    #[error("{field} is missing")]
    MissingField {
        /// TOML path of the missing field, e.g. `joints[0].motor.K`.
        field: String,
    },
    /// A field that the schema does not know.
    #[error("{field} is not a known field (expected one of: {expected})")]
    UnknownField {
        /// TOML path of the unknown field.
        field: String,
        /// The fields allowed at that place.
        expected: String,
    },
    /// A field has the wrong type or shape (e.g. a string where a number belongs).
    #[error("{field} has the wrong type or shape: {message}")]
    InvalidType {
        /// TOML path of the field (or section) that failed to decode.
        field: String,
        /// The decoder's message.
        message: String,
    },
    /// A value that must be strictly positive is not.
    #[error("{field} must be positive (got {value})")]
    NotPositive {
        /// TOML path of the field.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A value that must be non-negative is negative.
    #[error("{field} must not be negative (got {value})")]
    Negative {
        /// TOML path of the field.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A value is NaN or infinite.
    #[error("{field} must be finite (got {value})")]
    NotFinite {
        /// TOML path of the field.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A link's inertia tensor about its centre of mass is not positive semi-definite.
    #[error(
        "{field} is not positive semi-definite (smallest eigenvalue {min_eigenvalue} kg m^2 < -{tolerance})"
    )]
    InertiaNotPositiveSemiDefinite {
        /// TOML path of the inertia table, e.g. `joints[1].link.inertia`.
        field: String,
        /// Smallest eigenvalue of the tensor.
        min_eigenvalue: f64,
        /// Tolerance used (relative to the tensor's largest entry, with an absolute floor).
        tolerance: f64,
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
