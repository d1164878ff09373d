//! The MFPIC (modified fuzzy PI controller) that the paper "Decentralized Direct Adaptive Fuzzy
//! Control for Flexible-Joint Robots" compares against in its Simulation 2, in the interpretation
//! fixed by SPEC.md §4 (the paper cites Tang, Chen and Lu (2001) and gives only an outline).
//!
//! [`controller`] holds the controller as a plain Rust type ([`Mfpic`]): f64 in, f64 out, no FMI
//! and no allocation per step. [`fmu`] wraps it as the FMI 2.0 co-simulation FMU `Mfpic`
//! ([`MfpicFmu`], SPEC §7).
// `deny`, not `forbid`: the `fmi2*` symbols that `fmi_export::export_fmu!` generates (in `fmu`)
// are the only `unsafe` code, and the macro allows it for its own module.
#![deny(unsafe_code)]

pub mod controller;
mod error;
pub mod fmu;

pub use controller::{
    Mfpic, MfpicInputs, MfpicJointParams, MfpicJointState, MfpicOutput, MfpicParams, MfpicState,
};
pub use error::Error;
pub use fmu::MfpicFmu;
