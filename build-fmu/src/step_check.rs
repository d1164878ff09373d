//! The plant's default internal step checked for convergence before it is built: the robot's
//! accuracy scenario (`flexible_robot::accuracy`, INTEGRATOR.md) at the step the FMU will take
//! by default (the robot file's `max_internal_step`, else the integrator's default) and at half
//! of it. A change above 2e-8 is a warning naming the output and a step that does converge
//! (found by the fourth-order prediction and checked), for the robot file's `max_internal_step`:
//! a plant built for a new robot should not run unconverged without a word. `--no-step-check`
//! skips it.

use flexible_robot::accuracy::{self, HalvingCheck};
use flexible_robot::{IntegratorSettings, RobotDescription};

/// Checks `robot`'s default internal step and reports on stderr (never fails the build).
pub(crate) fn report(robot: &RobotDescription, plant: &str) {
    let step = robot
        .max_internal_step
        .unwrap_or(IntegratorSettings::default().max_internal_step);
    match accuracy::halving_check(robot, step) {
        Err(e) => eprintln!(
            "build-fmu: warning: {plant}: the default internal step could not be checked for \
             convergence: {e}"
        ),
        Ok(check) if check.converged() => eprintln!("build-fmu: {}", converged(plant, &check)),
        Ok(check) => {
            let suggestion = accuracy::suggest_step(robot, &check);
            eprintln!(
                "build-fmu: warning: {}",
                not_converged(plant, &check, &suggestion)
            );
        }
    }
}

fn ms(step: f64) -> String {
    let per_ms = accuracy::COMMUNICATION_STEP / step;
    if (per_ms - per_ms.round()).abs() < 1e-9 && per_ms.round() > 1.0 {
        format!("1/{} ms", per_ms.round())
    } else {
        format!("{} ms", step * 1e3)
    }
}

fn converged(plant: &str, check: &HalvingCheck) -> String {
    format!(
        "{plant}: default internal step {} converged (halving it changes {} by {:.1e} over the \
         15 s accuracy scenario; criterion {:.0e})",
        ms(check.internal_step),
        check.output,
        check.change,
        accuracy::HALVING_BUDGET
    )
}

fn not_converged(
    plant: &str,
    check: &HalvingCheck,
    suggestion: &Result<Option<HalvingCheck>, flexible_robot::Error>,
) -> String {
    let what = if check.change.is_finite() {
        format!(
            "halving it changes {} by {:.1e}",
            check.output, check.change
        )
    } else {
        format!("a run failed: {}", check.output)
    };
    let advice = match suggestion {
        Ok(Some(s)) => format!(
            "{} converges (change {:.1e}): set max_internal_step = {:e} in the robot file",
            ms(s.internal_step),
            s.change,
            s.internal_step
        ),
        Ok(None) => "no step down to 1/50 ms that was tried converges: set a smaller \
                     max_internal_step in the robot file and check it"
            .to_owned(),
        Err(e) => format!("no step could be suggested: {e}"),
    };
    format!(
        "{plant}: the default internal step {} is not converged: {what} over the 15 s accuracy \
         scenario (criterion {:.0e}, flexible-robot/INTEGRATOR.md); {advice}",
        ms(check.internal_step),
        accuracy::HALVING_BUDGET
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(internal_step: f64, change: f64, output: &str) -> HalvingCheck {
        HalvingCheck {
            internal_step,
            change,
            output: output.to_owned(),
        }
    }

    #[test]
    fn the_warning_names_the_output_and_a_converged_step() {
        let text = not_converged(
            "UR5",
            &check(1e-3, 1.02e-2, "i_a[4]"),
            &Ok(Some(check(1e-3 / 30.0, 1.35e-8, "dq[6]"))),
        );
        assert_eq!(
            text,
            "UR5: the default internal step 1 ms is not converged: halving it changes i_a[4] \
             by 1.0e-2 over the 15 s accuracy scenario (criterion 2e-8, \
             flexible-robot/INTEGRATOR.md); 1/30 ms converges (change 1.4e-8): set \
             max_internal_step = 3.3333333333333335e-5 in the robot file"
        );
        let failed = not_converged("X", &check(1e-3, f64::INFINITY, "q[1] is NaN"), &Ok(None));
        assert!(failed.contains("a run failed: q[1] is NaN"), "{failed}");
        assert!(failed.contains("no step down to 1/50 ms"), "{failed}");
    }

    #[test]
    fn steps_read_as_fractions_of_the_communication_step() {
        assert_eq!(ms(5e-4), "1/2 ms");
        assert_eq!(ms(1e-4), "1/10 ms");
        assert_eq!(ms(1e-3), "1 ms");
        assert_eq!(ms(3e-4), "0.3 ms");
    }

    /// The shipped SCARA's default step converges: the build says so in one line.
    #[test]
    #[cfg_attr(
        debug_assertions,
        ignore = "long in debug; cargo test --release runs it (test.sh does)"
    )]
    fn the_scaras_default_step_is_reported_converged() {
        let scara = RobotDescription::scara();
        let c =
            accuracy::halving_check(&scara, IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP).unwrap();
        assert!(c.converged(), "{c:?}");
        assert!(converged("Plant", &c).starts_with("Plant: default internal step 1 ms converged"));
    }
}
