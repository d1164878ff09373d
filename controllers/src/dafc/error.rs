//! The controller's one error type.
//!
//! Joint indices in the variants are 0-based (Rust indexing); the messages name the FMI variable
//! with its 1-based index (`alpha[1]` is joint 0), as in docs/MODEL.md §7.

/// What can go wrong when a DAFC is built, fed or stepped.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A shared gain (`kp`, `kd`, `k1`, `sigma`, `v_max`) is zero, negative, infinite or NaN.
    #[error("parameter `{parameter}` must be positive and finite, got {value}")]
    NotPositive { parameter: &'static str, value: f64 },

    /// An adaptation gain α of eq. (27)/(31) is zero, negative, infinite or NaN.
    #[error("parameter `alpha[{}]` (adaptation gain) must be positive and finite, got {value}", .joint + 1)]
    AdaptationGain { joint: usize, value: f64 },

    /// An initial output centre ŷ_l(0) of eq. (35) is infinite or NaN.
    #[error("parameter `yhat0[{},{}]` must be finite, got {value}", .joint + 1, .rule + 1)]
    InitialCentre {
        joint: usize,
        rule: usize,
        value: f64,
    },

    /// A full 2×2 Q was given whose off-diagonal entries differ.
    #[error("Q must be symmetric, but Q[1,2] = {q12} and Q[2,1] = {q21}")]
    QNotSymmetric { q12: f64, q21: f64 },

    /// Q of eq. (28) is not (finite and) positive definite.
    #[error(
        "Q = [[{q11}, {q12}], [{q12}, {q22}]] must be positive definite \
         (Q[1,1] > 0 and Q[1,1] Q[2,2] - Q[1,2]^2 > 0, all finite)"
    )]
    QNotPositiveDefinite { q11: f64, q12: f64, q22: f64 },

    /// P solved from eq. (28) is not (finite and) positive definite. With valid kp, kd and Q this
    /// happens only when P cannot be represented in f64 (extreme gains).
    #[error(
        "P = [[{p11}, {p12}], [{p12}, {p22}]] solved from A^T P + P A = -Q (eq. 28) with \
         kp = {kp}, kd = {kd} is not positive definite and finite"
    )]
    PNotPositiveDefinite {
        p11: f64,
        p12: f64,
        p22: f64,
        kp: f64,
        kd: f64,
    },

    /// A controller with no joints was requested.
    #[error("a DAFC needs at least one joint")]
    NoJoints,

    /// A per-joint error shared with the other controller (an index, an input or a restored
    /// state that is not finite, the step size, the state's size): see [`crate::joint::Error`].
    #[error(transparent)]
    Joint(#[from] crate::joint::Error),
}
