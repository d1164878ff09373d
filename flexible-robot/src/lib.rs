//! Electrically driven flexible-joint serial robots, after "Decentralized Direct Adaptive
//! Fuzzy Control for Flexible-Joint Robots" (eqs. (1)–(6)), with the conventions of docs/MODEL.md §1.
//!
//! * [`RobotDescription`]: the TOML robot description (DH table, link inertias, motors),
//!   validated with field-naming errors; [`RobotDescription::scara`] is the paper's robot.
//! * [`Robot`] + [`Workspace`] and the free functions of [`dynamics`] ([`rnea`], [`crba`],
//!   [`forward_dynamics`], …): rigid-body dynamics of any serial revolute/prismatic DH chain,
//!   allocation-free on the hot path (Pinocchio's model/data split).
//! * [`FlexibleJointPlant`]: the 5n-state plant x = (q, q', θm, θm', Ia) of eq. (6) with
//!   voltage inputs held over a communication step, its integrator (see `INTEGRATOR.md`),
//!   serialisable [`PlantState`] for save/restore, energy and analytic linearisation.
//!
//! * [`accuracy`]: the integrator's accuracy scenarios and error measure (INTEGRATOR.md).
//!
//! No FMI code lives here; the plant FMU wraps [`FlexibleJointPlant`].
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// The numerical kernels index several parallel per-joint arrays with one joint index i, as
// the equations do; iterator chains over five zipped slices would read worse.
#![allow(clippy::needless_range_loop)]

pub mod accuracy;
pub mod description;
pub mod dynamics;
mod error;
mod exponential;
mod integrator;
pub mod naming;
mod plant;
mod resources;
mod robot;
#[cfg(test)]
mod test_robots;

pub use description::{
    FieldPath, InertiaDescription, JOINT_PARAMETERS, JointDescription, JointKind, JointParameter,
    LinkDescription, MotorDescription, Problem, RobotDescription, Rule,
};
pub use dynamics::{
    RneaDerivatives, Workspace, coriolis_vector, crba, forward_dynamics, gravity_vector,
    kinetic_energy, nonlinear_effects, potential_energy, rnea, rnea_derivatives, rnea_tangent,
};
pub use error::Error;
pub use integrator::{IntegrationMethod, IntegratorSettings};
pub use plant::{EnergyBreakdown, FlexibleJointPlant, Linearization, PlantState, StateBlock};
pub use resources::RESOURCE_FILE;
pub use robot::{MotorParameters, Robot};
