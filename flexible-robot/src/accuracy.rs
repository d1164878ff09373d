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
    let (plant, v) = scenario(robot, settings)?;
    advance_scenario(plant, &v, steps)
}

/// The outputs of a scenario's plant over `steps` communication steps under the held `v`.
fn advance_scenario(
    mut plant: FlexibleJointPlant,
    v: &[f64],
    steps: usize,
) -> Result<Vec<f64>, Error> {
    let phi = vec![0.0; v.len()];
    let mut out = Vec::with_capacity(steps * 5 * v.len());
    for _ in 0..steps {
        plant.advance(COMMUNICATION_STEP, v, &phi)?;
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

/// The change on halving one internal step over a robot's scenario (the convergence criterion
/// of INTEGRATOR.md).
#[derive(Debug, Clone, PartialEq)]
pub struct HalvingCheck {
    /// The internal step checked (s).
    pub internal_step: f64,
    /// The largest relative change of an output (infinite if a run failed, e.g. diverged).
    pub change: f64,
    /// That output's name (e.g. `dq[4]`), or the failed run's error.
    pub output: String,
}

impl HalvingCheck {
    /// Whether the change is within [`HALVING_BUDGET`].
    pub fn converged(&self) -> bool {
        self.change <= HALVING_BUDGET
    }
}

/// Runs `robot`'s scenario with ETDRK4 at `internal_step` and at half of it. Errors if the
/// scenario cannot be set up (e.g. no holding voltage: a zero torque constant); a run that
/// fails on the way (a step so large that the integration diverges) counts as not converged.
pub fn halving_check(robot: &RobotDescription, internal_step: f64) -> Result<HalvingCheck, Error> {
    let settings = |step: f64| IntegratorSettings {
        max_internal_step: step,
        ..IntegratorSettings::default()
    };
    // Set-up errors are the caller's; a failure while advancing is the verdict "not converged".
    let (plant, v) = scenario(robot.clone(), settings(internal_step))?;
    let (halved, _) = scenario(robot.clone(), settings(internal_step / 2.0))?;
    let n = robot.joint_count();
    let runs = advance_scenario(plant, &v, STEPS)
        .and_then(|a| Ok((a, advance_scenario(halved, &v, STEPS)?)));
    Ok(match runs {
        Ok((a, b)) => {
            let (change, c) = relative_error(&a, &b, 5 * n);
            HalvingCheck {
                internal_step,
                change,
                output: output_name(c, n),
            }
        }
        Err(e) => HalvingCheck {
            internal_step,
            change: f64::INFINITY,
            output: e.to_string(),
        },
    })
}

/// Internal steps per 1 ms communication step that [`suggest_step`] chooses from.
pub const STEPS_PER_MS: [u32; 15] = [1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50];

/// A converged internal step for `robot` when `failed` (a [`halving_check`] that did not
/// converge) is not: the method being fourth order, the change scales as the step's fourth
/// power, which predicts the step 1 ms / k of [`STEPS_PER_MS`] to try first; that and at most
/// two finer ones are checked. `None` if none of them converges (or the prediction is beyond
/// 50 steps per ms).
pub fn suggest_step(
    robot: &RobotDescription,
    failed: &HalvingCheck,
) -> Result<Option<HalvingCheck>, Error> {
    let predicted = if failed.change.is_finite() && failed.change > 0.0 {
        failed.internal_step * (HALVING_BUDGET / failed.change).powf(0.25)
    } else {
        failed.internal_step / 4.0
    };
    let candidates = STEPS_PER_MS
        .iter()
        .map(|&k| COMMUNICATION_STEP / f64::from(k))
        .filter(|&step| step <= predicted && step < failed.internal_step)
        .take(3);
    for step in candidates {
        let check = halving_check(robot, step)?;
        if check.converged() {
            return Ok(Some(check));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 12-joint chain at a 0.5 ms internal step is not converged (9.1e-7, INTEGRATOR.md);
    /// the fourth-order prediction gives 0.19 ms, so 1/6 ms is tried first, and converges.
    #[test]
    #[cfg_attr(
        debug_assertions,
        ignore = "long in debug; cargo test --release runs it (test.sh does)"
    )]
    fn the_chains_half_ms_step_is_refused_and_a_sixth_suggested() {
        let chain = RobotDescription::chain12();
        let coarse = halving_check(&chain, 5e-4).unwrap();
        assert!(!coarse.converged(), "{coarse:?}");
        assert_eq!(coarse.output, "dq[12]");
        let suggested = suggest_step(&chain, &coarse).unwrap().unwrap();
        assert_eq!(suggested.internal_step, 1e-3 / 6.0);
        assert!(suggested.converged(), "{suggested:?}");
    }

    /// A robot without a holding voltage (Km = 0) has no scenario: an error, not a verdict.
    #[test]
    fn a_robot_without_a_scenario_is_an_error() {
        let mut robot = RobotDescription::puma560();
        robot.joints[0].motor.torque_constant = 0.0;
        assert!(halving_check(&robot, 5e-4).is_err());
    }
}
