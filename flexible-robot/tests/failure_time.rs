//! The time a failed step reports, written for a mutant that survived the unit tests
//! (scripts/mutants.sh rust; README.md, "Mutation testing"): `Error::NonFiniteState` names the
//! simulation time at the end of the internal step where the state became non-finite, which the
//! plant FMU logs for the user. It must lie inside the communication step [t, t + h] and on the
//! internal-step grid, for either integration method.

use flexible_robot::{Error, FlexibleJointPlant, IntegrationMethod, IntegratorSettings, Robot};

#[test]
fn a_non_finite_state_is_reported_at_the_end_of_its_internal_step() {
    let h = 1e-3;
    for method in [IntegrationMethod::ExponentialRk4, IntegrationMethod::Rk4] {
        let settings = IntegratorSettings {
            method,
            max_internal_step: 2.5e-4,
        };
        let dt = h / settings.internal_steps(h) as f64;
        let mut plant = FlexibleJointPlant::new(Robot::scara(), settings).unwrap();
        for _ in 0..3 {
            plant.advance(h, &[1.0; 4], &[0.0; 4]).unwrap();
        }
        let t0 = plant.time();
        assert!((t0 - 3.0 * h).abs() < 1e-15);
        // An absurd rotor speed on joint 2 overflows within the step.
        let mut x = plant.state().x.as_slice().to_vec();
        x[3 * 4 + 1] = 1e300;
        plant.set_state_vector(&x).unwrap();
        match plant.advance(h, &[1.0; 4], &[0.0; 4]) {
            Err(Error::NonFiniteState { time, .. }) => {
                let k = (time - t0) / dt;
                assert!(
                    time > t0 && time <= t0 + h * (1.0 + 1e-12),
                    "{method:?}: failure reported at t = {time}, outside the step [{t0}, {}]",
                    t0 + h
                );
                assert!(
                    (k - k.round()).abs() < 1e-9,
                    "{method:?}: t = {time} is not the end of an internal step of {dt} s"
                );
            }
            other => panic!("{method:?}: expected NonFiniteState, got {other:?}"),
        }
    }
}
