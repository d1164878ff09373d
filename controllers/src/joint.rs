//! What the two controllers share as sets of independent per-joint controllers (docs/MODEL.md §2
//! for the DAFC, §4 for the MFPIC): the bookkeeping, not the equations.
//!
//! Each controller has, per joint, the inputs last set at the communication point (held until
//! the next set: the sample-and-hold of docs/MODEL.md §2 and §4) and its own integrated
//! quantities (the DAFC's ∫e and ŷ, the MFPIC's u = τ_d). [`JointStates`] keeps one
//! [`JointState`] per joint and does, once for both, what does not depend on the equations:
//! index checks, finiteness of the inputs set and of a state restored, the step-size check,
//! restore and reset. The equations ([`crate::dafc`], [`crate::mfpic`]) read and advance the
//! states through [`JointStates::joints`] and [`JointStates::joints_mut`].

use serde::{Deserialize, Serialize};

/// The per-joint errors both controllers share; each controller's error wraps them
/// (`dafc::Error::Joint`, `mfpic::Error::Joint`) with the same message.
///
/// Joint indices are 0-based (Rust indexing); the messages name the FMI variable with its
/// 1-based index (`q[1]` is joint 0), as in docs/MODEL.md §7.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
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

    /// A restored state holds an infinite or NaN integrated quantity (a crafted or corrupted
    /// FMU state). `element` is the 1-based element of a per-joint vector (the rule l of ŷ).
    #[error("the restored state `{}` must be finite, got {value}", state_name(.field, .joint, .element))]
    NonFiniteState {
        joint: usize,
        field: &'static str,
        element: Option<usize>,
        value: f64,
    },

    /// The communication step size is zero, negative, infinite or NaN.
    #[error("the communication step size must be positive and finite, got {h}")]
    StepSize { h: f64 },

    /// A saved state for a different number of joints was restored.
    #[error("a state of {found} joints cannot be restored into a controller of {expected} joints")]
    StateSize { expected: usize, found: usize },
}

/// The FMI name of a state element: `int_e[2]`, `yhat[2,5]`.
fn state_name(field: &str, joint: &usize, element: &Option<usize>) -> String {
    match element {
        Some(l) => format!("{field}[{},{l}]", joint + 1),
        None => format!("{field}[{}]", joint + 1),
    }
}

/// One joint's inputs: a fixed set of measured and desired values, each with its FMI name.
pub trait JointInputs: Copy + Default {
    /// Each input as (FMI name without the joint index, value).
    fn named(&self) -> impl IntoIterator<Item = (&'static str, f64)>;

    /// Every input finite, or the first that is not, named.
    fn check_finite(&self, joint: usize) -> Result<(), Error> {
        match self.named().into_iter().find(|(_, v)| !v.is_finite()) {
            None => Ok(()),
            Some((input, value)) => Err(Error::NonFiniteInput {
                joint,
                input,
                value,
            }),
        }
    }
}

/// One joint's saved state: its integrated quantities and the inputs last set.
pub trait JointState: Copy {
    /// The joint's parameters, from which its initial state follows.
    type Params;
    /// The joint's inputs.
    type Inputs: JointInputs;

    /// The state at the start (and after a reset) for a joint with `params`, inputs 0.
    fn initial(params: &Self::Params) -> Self;

    /// The inputs as last set.
    fn inputs(&self) -> &Self::Inputs;

    /// Replaces the inputs (already checked finite).
    fn set_inputs(&mut self, inputs: Self::Inputs);

    /// Each integrated quantity as (FMI name without the joint index, element from 1 for a
    /// per-joint vector, value).
    fn integrated(&self) -> impl IntoIterator<Item = (&'static str, Option<usize>, f64)>;

    /// The inputs and the integrated quantities all finite, or the first that is not, named.
    fn check_finite(&self, joint: usize) -> Result<(), Error> {
        self.inputs().check_finite(joint)?;
        match self
            .integrated()
            .into_iter()
            .find(|(_, _, v)| !v.is_finite())
        {
            None => Ok(()),
            Some((field, element, value)) => Err(Error::NonFiniteState {
                joint,
                field,
                element,
                value,
            }),
        }
    }
}

/// The states of n independent joint controllers: everything an FMU must save to restore a
/// controller bit for bit (`fmi2GetFMUstate`); parameters are not part of it. Nothing here
/// allocates after [`JointStates::new`].
///
/// Serialized as a struct of one field, the vector of joint states (the FMU state's byte format).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointStates<S> {
    pub(crate) joints: Vec<S>,
}

impl<S: JointState> JointStates<S> {
    /// One initial state per entry of `params`.
    pub fn new(params: &[S::Params]) -> Self {
        Self {
            joints: params.iter().map(S::initial).collect(),
        }
    }

    /// Per-joint states.
    pub fn joints(&self) -> &[S] {
        &self.joints
    }

    /// Per-joint states, for the equations that advance them.
    pub(crate) fn joints_mut(&mut self) -> &mut [S] {
        &mut self.joints
    }

    /// Number of joints n.
    pub fn n_joints(&self) -> usize {
        self.joints.len()
    }

    /// Joint `joint`'s state.
    pub fn joint(&self, joint: usize) -> Result<&S, Error> {
        let n = self.n_joints();
        self.joints
            .get(joint)
            .ok_or(Error::JointOutOfRange { joint, n })
    }

    /// Sets joint `joint`'s inputs, which must be finite; changes no integrated quantity.
    pub fn set_inputs(&mut self, joint: usize, inputs: S::Inputs) -> Result<(), Error> {
        let n = self.n_joints();
        let state = self
            .joints
            .get_mut(joint)
            .ok_or(Error::JointOutOfRange { joint, n })?;
        inputs.check_finite(joint)?;
        state.set_inputs(inputs);
        Ok(())
    }

    /// Restores a saved state bit for bit, after checking it has this controller's number of
    /// joints and only finite inputs and integrated quantities; changes nothing if it fails.
    /// No allocation.
    pub fn restore(&mut self, saved: &Self) -> Result<(), Error> {
        if saved.n_joints() != self.n_joints() {
            return Err(Error::StateSize {
                expected: self.n_joints(),
                found: saved.n_joints(),
            });
        }
        for (joint, state) in saved.joints.iter().enumerate() {
            state.check_finite(joint)?;
        }
        self.joints.copy_from_slice(&saved.joints);
        Ok(())
    }

    /// Back to the initial state of each joint (`fmi2Reset`); `params` has one entry per joint.
    pub fn reset(&mut self, params: &[S::Params]) {
        for (state, p) in self.joints.iter_mut().zip(params) {
            *state = S::initial(p);
        }
    }
}

/// The step size h of [`crate::dafc::Dafc::advance`] and [`crate::mfpic::Mfpic::advance`]:
/// positive and finite.
pub fn check_step(h: f64) -> Result<(), Error> {
    if h.is_finite() && h > 0.0 {
        Ok(())
    } else {
        Err(Error::StepSize { h })
    }
}

#[cfg(test)]
mod tests;
