//! The FMI 2.0 co-simulation state machine (FMI 2.0.4 §4.2.4), as bit flags with one
//! allowed-states mask per function, after the Reference FMUs.

use serde::{Deserialize, Serialize};

/// The state of an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u32)]
pub enum State {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    StepFailed = 1 << 3,
    Terminated = 1 << 4,
    Error = 1 << 5,
    Fatal = 1 << 6,
}

impl State {
    pub fn bit(self) -> u32 {
        self as u32
    }
}

/// A set of states, for the masks below.
pub type Mask = u32;

const INSTANTIATED: Mask = State::Instantiated as u32;
const INIT: Mask = State::InitializationMode as u32;
const STEP_COMPLETE: Mask = State::StepComplete as u32;
const STEP_FAILED: Mask = State::StepFailed as u32;
const TERMINATED: Mask = State::Terminated as u32;
const ERROR: Mask = State::Error as u32;
const FATAL: Mask = State::Fatal as u32;

/// Every state but `Fatal`.
const ALIVE: Mask = INSTANTIATED | INIT | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;

pub const SET_DEBUG_LOGGING: Mask = ALIVE;
pub const SETUP_EXPERIMENT: Mask = INSTANTIATED;
pub const ENTER_INITIALIZATION_MODE: Mask = INSTANTIATED;
pub const EXIT_INITIALIZATION_MODE: Mask = INIT;
/// `fmi2Terminate` also from `Error`, so that an importer's clean-up after a failed step works.
pub const TERMINATE: Mask = STEP_COMPLETE | STEP_FAILED | ERROR;
pub const RESET: Mask = ALIVE;
pub const FREE_INSTANCE: Mask = ALIVE | FATAL;
pub const GET: Mask = INIT | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
pub const SET: Mask = INSTANTIATED | INIT | STEP_COMPLETE;
pub const FMU_STATE: Mask = ALIVE;
/// `fmi2FreeFMUstate` also after `Fatal`, so that an importer can release every state it holds.
pub const FREE_FMU_STATE: Mask = ALIVE | FATAL;
pub const DIRECTIONAL_DERIVATIVE: Mask = INIT | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
pub const INPUT_DERIVATIVES: Mask = INSTANTIATED | INIT | STEP_COMPLETE;
pub const OUTPUT_DERIVATIVES: Mask = STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR;
pub const DO_STEP: Mask = STEP_COMPLETE;
/// No state allows it: this FMU never returns `fmi2Pending`, so there is no step to cancel.
pub const CANCEL_STEP: Mask = 0;
pub const GET_STATUS: Mask = STEP_COMPLETE | STEP_FAILED | TERMINATED;

/// Whether `state` is in `mask`.
pub fn allows(mask: Mask, state: State) -> bool {
    mask & state.bit() != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_standard_transitions_are_allowed() {
        assert!(allows(SETUP_EXPERIMENT, State::Instantiated));
        assert!(!allows(SETUP_EXPERIMENT, State::InitializationMode));
        assert!(!allows(DO_STEP, State::InitializationMode));
        assert!(!allows(DO_STEP, State::Instantiated));
        assert!(!allows(DO_STEP, State::Terminated));
        assert!(allows(DO_STEP, State::StepComplete));
        assert!(
            !allows(DO_STEP, State::Error),
            "no step after an error (only terminate, reset or free)"
        );
        assert!(!allows(DO_STEP, State::StepFailed));
        assert!(!allows(DO_STEP, State::Fatal));
        assert!(allows(FREE_FMU_STATE, State::Fatal));
        assert!(!allows(FMU_STATE, State::Fatal));
        assert!(
            !allows(GET, State::Instantiated),
            "outputs are not defined before initialization"
        );
        assert!(
            allows(GET, State::Error),
            "values stay readable after an error"
        );
        assert!(!allows(SET, State::Terminated));
        assert!(!allows(EXIT_INITIALIZATION_MODE, State::StepComplete));
        assert!(allows(FREE_INSTANCE, State::Fatal));
        assert!(!allows(RESET, State::Fatal));
        for state in [
            State::Instantiated,
            State::InitializationMode,
            State::StepComplete,
            State::Terminated,
            State::Error,
            State::Fatal,
        ] {
            assert!(!allows(CANCEL_STEP, state));
        }
    }
}
