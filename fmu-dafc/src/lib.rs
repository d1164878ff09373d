//! The DAFC (decentralized direct adaptive fuzzy controller) of "Decentralized Direct Adaptive
//! Fuzzy Control for Flexible-Joint Robots", section 3, as specified by SPEC.md §2.
//!
//! [`controller`] holds the controller as a plain Rust type ([`Dafc`]): f64 in, f64 out, no FMI
//! and no allocation per step. [`fmu`] wraps it as the FMI 2.0 co-simulation FMU `Dafc`
//! ([`DafcFmu`], SPEC §7).
// `deny`, not `forbid`: the `fmi2*` symbols that `fmi_export::export_fmu!` generates (in `fmu`)
// are the only `unsafe` code, and the macro allows it for its own module.
#![deny(unsafe_code)]

pub mod controller;
mod error;
pub mod fmu;

pub use controller::{
    Dafc, DafcInputs, DafcJointParams, DafcJointState, DafcOutput, DafcParams, DafcState,
    LinearisedGains, LinearisedStateSpace, Symmetric2, linearised_gains, solve_lyapunov,
};
pub use error::Error;
pub use fmu::DafcFmu;
