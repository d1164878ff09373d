//! The DAFC (decentralized direct adaptive fuzzy controller) of "Decentralized Direct Adaptive
//! Fuzzy Control for Flexible-Joint Robots", section 3 (docs/MODEL.md §2), as the FMI 2.0
//! co-simulation FMU `Dafc` ([`DafcFmu`], docs/MODEL.md §7). The controller itself is
//! `controllers::dafc`; this crate only maps it onto FMI variables.
// `deny`, not `forbid`: the `fmi2*` symbols that `fmi_export::export_fmu!` generates (in `fmu`)
// are the only `unsafe` code, and the macro allows it for its own module.
#![deny(unsafe_code)]

pub mod fmu;

pub use fmu::DafcFmu;
