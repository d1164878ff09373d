//! The crate's one error type (openrr/k style: struct variants that carry the facts).

use std::path::PathBuf;

/// Everything that can go wrong in the stability analysis.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The robot description or the plant model refused (file, TOML, dimensions, D(q) singular…).
    #[error(transparent)]
    Robot(#[from] flexible_robot::Error),
    /// The DAFC parameters are invalid (kp, kd, k1, α not positive; Q or P of eq. (28) not
    /// positive definite).
    #[error(transparent)]
    Controller(#[from] controllers::dafc::Error),
    /// The communication step h of docs/MODEL.md §2 is not positive and finite.
    #[error("the communication step h must be positive and finite (got {h})")]
    Step {
        /// The offending step (s).
        h: f64,
    },
    /// An analysis setting is out of range.
    #[error("--{setting} is out of range: {reason} (got {value})")]
    Setting {
        /// The option.
        setting: &'static str,
        /// The offending value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The number of adaptation gains does not match the robot.
    #[error("--alpha needs one adaptation gain per joint: the robot has {expected}, got {got}")]
    AlphaCount {
        /// Joints of the robot.
        expected: usize,
        /// Gains given.
        got: usize,
    },
    /// The number of start positions does not match the robot.
    #[error("--q0 needs one position per joint: the robot has {expected}, got {got}")]
    StartCount {
        /// Joints of the robot.
        expected: usize,
        /// Positions given.
        got: usize,
    },
    /// The linearised plant has non-finite entries (e.g. a singular D(q) at q0).
    #[error("the linearised plant at q0 has a non-finite entry {what}[{row},{col}] = {value}")]
    NonFiniteLinearisation {
        /// `A` or `B`.
        what: &'static str,
        /// Row (0-based).
        row: usize,
        /// Column (0-based).
        col: usize,
        /// The entry.
        value: f64,
    },
    /// The real Schur decomposition did not converge.
    #[error("the eigenvalue iteration did not converge for the {dimension}x{dimension} {what}")]
    EigenNoConvergence {
        /// Which matrix.
        what: &'static str,
        /// Its dimension.
        dimension: usize,
    },
    /// No uniform scale of the paper's α gives a stable loop, so there is no start for the
    /// stable design.
    #[error(
        "no uniform scale s of the adaptation gains in [{min}, {max}] gives a stable loop: \
         no stable design can be proposed"
    )]
    NoStableUniformScale {
        /// Smallest scale scanned.
        min: f64,
        /// Largest scale scanned.
        max: f64,
    },
    /// Writing the JSON report failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Serialising the JSON report failed.
    #[error("cannot serialise the report as JSON: {0}")]
    Json(#[from] serde_json::Error),
}
