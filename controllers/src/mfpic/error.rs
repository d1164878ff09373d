//! The controller's one error type.
//!
//! Joint indices in the variants are 0-based (Rust indexing); the messages name the FMI variable
//! with its 1-based index (`kp[1]` is joint 0), as in docs/MODEL.md §7.

/// What can go wrong when an MFPIC is built, fed or stepped.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter violates its requirement (`requirement` says which, e.g. "positive and
    /// finite").
    #[error("parameter `{parameter}[{}]` must be {requirement}, got {value}", .joint + 1)]
    InvalidParameter {
        parameter: &'static str,
        joint: usize,
        value: f64,
        requirement: &'static str,
    },

    /// A controller with no joints was requested.
    #[error("an MFPIC needs at least one joint")]
    NoJoints,

    /// A joint index at or beyond the number of joints.
    #[error("joint index {joint} (0-based) is out of range: the controller has {n} joints")]
    JointOutOfRange { joint: usize, n: usize },

    /// An input value is infinite or NaN.
    #[error("input `{input}[{}]` must be finite, got {value}", .joint + 1)]
    NonFiniteInput {
        joint: usize,
        input: &'static str,
        value: f64,
    },

    /// The communication step size is zero, negative, infinite or NaN.
    #[error("the communication step size must be positive and finite, got {h}")]
    StepSize { h: f64 },

    /// A saved state for a different number of joints was restored.
    #[error("a state of {found} joints cannot be restored into a controller of {expected} joints")]
    StateSize { expected: usize, found: usize },
}
