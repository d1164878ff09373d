//! Linear stability of the flexible-joint robot under n decentralised DAFCs, in the
//! sampled-data form the FMUs run (docs/MODEL.md §2, §6).
//!
//! * [`OperatingPoint`]: the plant of eqs. (1)–(6) at rest in static equilibrium at the
//!   trajectory's start, linearised by the Rust plant model (flexible-robot), the same code the
//!   Plant FMU runs.
//! * [`ZohDiscretisation`]: its exact zero-order-hold discretisation over the step h.
//! * [`SampledLoop`]: the closed loop z_{k+1} = Φ z_k with each joint's DAFC linearised about zero
//!   error (only the Z–Z rule fires: v = ŷ5, ŷ5' = α (P12 x1 + P22 x2), eq. (31)) and sampled
//!   by forward Euler as `Dafc::advance` does.
//! * [`stable_intervals`]: stability windows of a gain on a log axis, refined by bisection.
//! * [`StabilityAnalysis`]: the whole analysis (nominal gains, per-joint and uniform windows,
//!   stable design) into a [`Report`] (JSON and table).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod analysis;
mod balance;
mod closed_loop;
mod criterion;
pub mod eigen;
mod error;
mod hqr;
mod mode;
mod operating_point;
mod report;
mod windows;
mod zoh;

pub use analysis::{AnalysisConfig, DESIGN_RULE, Design, MODEL_STATEMENT, StabilityAnalysis};
pub use closed_loop::{DafcGains, SampledLoop};
pub use criterion::{Criterion, Resonance, SplitSpectrum};
pub use eigen::{Eigensystem, eigenvalues, spectral_radius};
pub use error::Error;
pub use mode::{ComplexValue, Mode};
pub use operating_point::OperatingPoint;
pub use report::{
    DesignReport, GainsReport, JointWindow, K1Point, LinearisedGainsReport, LoopReport, Margin,
    OpenLoopReport, OperatingPointReport, Report, ResonanceReport, ResonanceWindow, StepEdge,
    StepPoint, UniformWindow,
};
pub use windows::{Boundary, ScanSettings, StableInterval, bisect, round_sig, stable_intervals};
pub use zoh::ZohDiscretisation;
