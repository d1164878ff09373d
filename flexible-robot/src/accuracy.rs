//! The integrator's accuracy scenarios and error measure (INTEGRATOR.md, "Scenario and error
//! measure"): one home for `examples/accuracy.rs`, which measures every robot against a
//! fine-step reference, and for the test that every shipped robot's internal step is converged.
//!
//! Scenarios: 1 ms communication steps, 15 s, the outputs x = (q, q', θm, θm', Ia) after every
//! step. The paper's SCARA starts at rest under v = (2, 2, −1, 0.1) V (a voltage step that
//! excites its 4176 rad/s link mode); any other robot starts in static equilibrium at q0 = 0.2
//! (rad or m) on every joint under its holding voltage plus ±0.5 V alternating by joint (a
//! moderate motion about the hold, not a fall under gravity).

use crate::{Error, FlexibleJointPlant, IntegratorSettings, Robot, RobotDescription};

/// The communication step of the scenarios (s).
pub const COMMUNICATION_STEP: f64 = 1e-3;
/// The scenarios' number of communication steps (15 s).
pub const STEPS: usize = 15_000;
/// The error budget of INTEGRATOR.md (largest relative error over the outputs).
pub const ERROR_BUDGET: f64 = 1e-7;
/// The convergence criterion: the change on halving the internal step, 1/5 of the budget.
pub const HALVING_BUDGET: f64 = ERROR_BUDGET / 5.0;

/// The plant of `robot`'s scenario, at its initial state, and the held voltages.
pub fn scenario(
    robot: RobotDescription,
    settings: IntegratorSettings,
) -> Result<(FlexibleJointPlant, Vec<f64>), Error> {
    let n = robot.joint_count();
    let paper = robot == RobotDescription::scara();
    let mut plant = FlexibleJointPlant::new(Robot::new(robot)?, settings)?;
    if paper {
        return Ok((plant, vec![2.0, 2.0, -1.0, 0.1]));
    }
    let q0 = vec![0.2; n];
    plant.set_initial_state_at_equilibrium(&q0)?;
    let hold = plant.holding_voltage(&q0)?;
    let v = (0..n)
        .map(|i| hold[i] + if i % 2 == 0 { 0.5 } else { -0.5 })
        .collect();
    Ok((plant, v))
}

/// Runs `robot`'s scenario for `steps` communication steps: the outputs after every step, row
/// by row (5n values each).
pub fn run(
    robot: RobotDescription,
    settings: IntegratorSettings,
    steps: usize,
) -> Result<Vec<f64>, Error> {
    let (mut plant, v) = scenario(robot, settings)?;
    let phi = vec![0.0; v.len()];
    let mut out = Vec::with_capacity(steps * 5 * v.len());
    for _ in 0..steps {
        plant.advance(COMMUNICATION_STEP, &v, &phi)?;
        out.extend_from_slice(plant.state().x.as_slice());
    }
    Ok(out)
}

/// Per output c of rows `width` wide: max_t |a − b| / max(max_t |b|, 1e-12).
pub fn output_errors(a: &[f64], b: &[f64], width: usize) -> Vec<f64> {
    (0..width)
        .map(|c| {
            let scale = b
                .iter()
                .skip(c)
                .step_by(width)
                .fold(0.0f64, |m, v| m.max(v.abs()))
                .max(1e-12);
            let diff = a
                .iter()
                .zip(b)
                .skip(c)
                .step_by(width)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            diff / scale
        })
        .collect()
}

/// The largest of [`output_errors`] and its output's index.
pub fn relative_error(a: &[f64], b: &[f64], width: usize) -> (f64, usize) {
    output_errors(a, b, width)
        .into_iter()
        .enumerate()
        .fold(
            (0.0, 0),
            |worst, (c, e)| if e > worst.0 { (e, c) } else { worst },
        )
}

/// The name of output `c` of a 5n-wide row, e.g. `dq[4]`.
pub fn output_name(c: usize, n: usize) -> String {
    let names = ["q", "dq", "theta_m", "dtheta_m", "i_a"];
    format!("{}[{}]", names[c / n], c % n + 1)
}
