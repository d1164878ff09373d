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

    /// A per-joint error shared with the other controller (an index, an input or a restored
    /// state that is not finite, the step size, the state's size): see [`crate::joint::Error`].
    #[error(transparent)]
    Joint(#[from] crate::joint::Error),
}
