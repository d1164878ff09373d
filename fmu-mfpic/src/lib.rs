//! The MFPIC (modified fuzzy PI controller) that the paper "Decentralized Direct Adaptive Fuzzy
//! Control for Flexible-Joint Robots" compares against in its Simulation 2, in the interpretation
//! of docs/MODEL.md §4 (the paper cites Tang, Chen and Lu (2001) and gives only an outline), as
//! the FMI 2.0 co-simulation FMU `Mfpic` ([`MfpicFmu`], docs/MODEL.md §7). The controller itself
//! is `controllers::mfpic`; this crate only maps it onto FMI variables.
// `deny`, not `forbid`: the `fmi2*` symbols that `fmi_export::export_fmu!` generates (in `fmu`)
// are the only `unsafe` code, and the macro allows it for its own module.
#![deny(unsafe_code)]

pub mod fmu;

pub use fmu::MfpicFmu;
