//! The controllers of "Decentralized Direct Adaptive Fuzzy Control for Flexible-Joint Robots" as
//! plain Rust types: f64 in, f64 out, no FMI and no allocation per step.
//!
//! - [`dafc`]: the decentralized direct adaptive fuzzy controller of the paper's section 3
//!   (docs/MODEL.md §2), with its linearisation for the stability analysis.
//! - [`mfpic`]: the modified fuzzy PI controller the paper compares against in Simulation 2, in
//!   this project's stated interpretation (docs/MODEL.md §4).
//! - [`joint`]: what both keep per joint besides their equations (inputs held from the last set,
//!   their integrated quantities, the checks on both, restore and reset) and their shared errors.
//!
//! The FMU crates `fmu-dafc` and `fmu-mfpic` wrap them; the `stability` analysis uses [`dafc`].
#![deny(unsafe_code)]

pub mod dafc;
pub mod joint;
pub mod mfpic;
