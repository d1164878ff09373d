//! The FMI 3.0 co-simulation state machine (FMI 3.0 §4.2, co-simulation without event mode), as
//! allowed-states masks over the instance's states, one per function, after the Reference FMUs.
//!
//! The states this FMU reaches: Instantiated, Initialization Mode, Step Mode (the core's
//! `StepComplete`), Terminated, and the error states. Event Mode, Configuration and
//! Reconfiguration Mode, Clock Activation and Intermediate Update Mode are never entered
//! (`hasEventMode="false"`, no structural parameters, no clocks, no intermediate update), so the
//! functions that are legal only there are legal nowhere.

use crate::fsm::{Mask, State};

const INSTANTIATED: Mask = State::Instantiated as u32;
const INIT: Mask = State::InitializationMode as u32;
const STEP: Mask = State::StepComplete as u32;
const STEP_FAILED: Mask = State::StepFailed as u32;
const TERMINATED: Mask = State::Terminated as u32;
const ERROR: Mask = State::Error as u32;
const FATAL: Mask = State::Fatal as u32;

/// Every state but Fatal.
pub const ALIVE: Mask = INSTANTIATED | INIT | STEP | STEP_FAILED | TERMINATED | ERROR;

pub const SET_DEBUG_LOGGING: Mask = ALIVE;
pub const FREE_INSTANCE: Mask = ALIVE | FATAL;
/// `fmi3EnterInitializationMode` (which also takes the experiment's times).
pub const ENTER_INITIALIZATION_MODE: Mask = INSTANTIATED;
pub const EXIT_INITIALIZATION_MODE: Mask = INIT;
/// Legal only in Event Mode, which is never entered.
pub const ENTER_EVENT_MODE: Mask = 0;
/// `fmi3EnterStepMode` leaves Event Mode; without event mode, Exit Initialization Mode enters Step
/// Mode directly.
pub const ENTER_STEP_MODE: Mask = 0;
/// Also after an error, so that an importer's clean-up works (as for FMI 2.0).
pub const TERMINATE: Mask = STEP | STEP_FAILED | ERROR;
pub const RESET: Mask = ALIVE;
/// Values are readable from Initialization Mode on, and after an error for diagnosis.
pub const GET: Mask = INIT | STEP | STEP_FAILED | TERMINATED | ERROR;
pub const SET: Mask = INSTANTIATED | INIT | STEP;
pub const FMU_STATE: Mask = ALIVE;
pub const DO_STEP: Mask = STEP;
pub const DERIVATIVES: Mask = INIT | STEP | TERMINATED | ERROR;
pub const OUTPUT_DERIVATIVES: Mask = STEP | TERMINATED | ERROR;
/// Configuration Mode needs structural parameters; there are none.
pub const CONFIGURATION_MODE: Mask = 0;
/// Clocks, intervals, shifts and model partitions: there are no clocks.
pub const CLOCKS: Mask = 0;
/// `fmi3UpdateDiscreteStates`, `fmi3EvaluateDiscreteStates`: Event Mode only.
pub const DISCRETE_STATES: Mask = 0;
/// Model exchange functions: a co-simulation instance never allows them.
pub const MODEL_EXCHANGE: Mask = 0;
/// `fmi3GetNumberOfVariableDependencies`, `fmi3GetVariableDependencies`.
pub const DEPENDENCIES: Mask = INIT | STEP | TERMINATED | ERROR;

/// Whether `state` is in `mask`.
pub fn allows(mask: Mask, state: State) -> bool {
    crate::fsm::allows(mask, state)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_mode_follows_initialization_and_event_mode_is_never_legal() {
        assert!(allows(ENTER_INITIALIZATION_MODE, State::Instantiated));
        assert!(!allows(ENTER_INITIALIZATION_MODE, State::StepComplete));
        assert!(allows(DO_STEP, State::StepComplete));
        assert!(!allows(DO_STEP, State::InitializationMode));
        assert!(!allows(GET, State::Instantiated));
        assert!(allows(SET, State::Instantiated));
        assert!(!allows(SET, State::Terminated));
        assert!(allows(FREE_INSTANCE, State::Fatal));
        for state in [
            State::Instantiated,
            State::InitializationMode,
            State::StepComplete,
            State::Terminated,
            State::Error,
        ] {
            for mask in [
                ENTER_EVENT_MODE,
                ENTER_STEP_MODE,
                CONFIGURATION_MODE,
                CLOCKS,
                MODEL_EXCHANGE,
            ] {
                assert!(!allows(mask, state));
            }
        }
    }
}
