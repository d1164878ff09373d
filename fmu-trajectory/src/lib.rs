//! The reference trajectory FMU (docs/MODEL.md §3): per joint a rest-to-rest cubic, eqs. (41)–(42),
//!
//! q_ref(t) = q_start + (q_end − q_start)(3τ² − 2τ³),  τ = clamp(t / t_f, 0, 1),
//!
//! with dq_ref and ddq_ref its derivatives. The joint count and joint kinds (units rad or m) come
//! from the robot description in the FMU's resources (the paper's SCARA by default).
#![deny(unsafe_code)]

use std::f64::consts::PI;
use std::path::Path;

use flexible_robot::{JointKind, RobotDescription};
use fmi_export::{
    DefaultExperiment, Interface, Model, ModelError, RealRef, RealVector, Role, Values, Variables,
};
use serde::{Deserialize, Serialize};

/// Position, velocity and acceleration of the cubic at time `t` (docs/MODEL.md §3).
pub fn cubic(q_start: f64, q_end: f64, t_f: f64, t: f64) -> (f64, f64, f64) {
    let delta = q_end - q_start;
    let tau = (t / t_f).clamp(0.0, 1.0);
    let position = q_start + delta * (3.0 * tau * tau - 2.0 * tau.powi(3));
    if (0.0..=t_f).contains(&t) {
        let velocity = delta * (6.0 * tau - 6.0 * tau * tau) / t_f;
        let acceleration = delta * (6.0 - 12.0 * tau) / (t_f * t_f);
        (position, velocity, acceleration)
    } else {
        (position, 0.0, 0.0)
    }
}

/// The paper's end point: π/2 rad for revolute joints, 0.1π m for prismatic ones (eqs. (41)–(42)).
pub fn paper_end(kind: JointKind) -> f64 {
    match kind {
        JointKind::Revolute => PI / 2.0,
        JointKind::Prismatic => 0.1 * PI,
    }
}

/// The declared range of `t_f` (s): long enough that the acceleration 6 Δq / t_f² of any finite
/// motion of a robot stays representable, short enough to be a motion at all.
pub const T_F_RANGE: (f64, f64) = (1e-3, 1e6);

/// Value references of the variables, in the order they are declared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Layout {
    joints: usize,
    t_f: RealRef,
    q_start: RealVector,
    q_end: RealVector,
    q_ref: RealVector,
    dq_ref: RealVector,
    ddq_ref: RealVector,
}

fn units(kind: JointKind) -> [&'static str; 3] {
    match kind {
        JointKind::Revolute => ["rad", "rad/s", "rad/s2"],
        JointKind::Prismatic => ["m", "m/s", "m/s2"],
    }
}

fn declare(kinds: &[JointKind]) -> (Layout, Variables) {
    let mut v = Variables::new();
    let t_f = v.real_bounded(
        "t_f",
        Some("s"),
        Role::Parameter(15.0),
        Some(T_F_RANGE),
        "Duration of the rest-to-rest motion (1 ms to about 11.6 days)",
    );
    let position = |kind| Some(units(kind)[0]);
    let output = |_| Role::Output;
    let q_start = v.per_joint(
        "q_start",
        kinds,
        position,
        |_| Role::Parameter(0.0),
        "Start position of joint {i} [eqs. 41-42]",
    );
    let q_end = v.per_joint(
        "q_end",
        kinds,
        position,
        |i| Role::Parameter(paper_end(kinds[i])),
        "End position of joint {i} [eqs. 41-42]",
    );
    let q_ref = v.per_joint(
        "q_ref",
        kinds,
        position,
        output,
        "Reference position q_d of joint {i} [eqs. 41-42]",
    );
    let dq_ref = v.per_joint(
        "dq_ref",
        kinds,
        |kind| Some(units(kind)[1]),
        output,
        "Reference velocity dq_d/dt of joint {i}",
    );
    let ddq_ref = v.per_joint(
        "ddq_ref",
        kinds,
        |kind| Some(units(kind)[2]),
        output,
        "Reference acceleration d2q_d/dt2 of joint {i}",
    );
    // At t = 0 the references follow from the end points and the duration alone.
    for reference in [q_ref, dq_ref, ddq_ref] {
        v.initial_depends_elementwise(reference, &[q_start, q_end], &[t_f.into()]);
    }
    let layout = Layout {
        joints: kinds.len(),
        t_f,
        q_start,
        q_end,
        q_ref,
        dq_ref,
        ddq_ref,
    };
    (layout, v)
}

/// The Trajectory model: stateless apart from the time it was last evaluated at.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Trajectory {
    layout: Layout,
    time: f64,
}

impl Trajectory {
    fn evaluate(&self, values: &mut Values) {
        let n = self.layout.joints;
        let t_f = values.real(self.layout.t_f);
        let l = &self.layout;
        for i in 0..n {
            let (q, dq, ddq) = cubic(
                values.real(l.q_start.at(i)),
                values.real(l.q_end.at(i)),
                t_f,
                self.time,
            );
            values.set_real(l.q_ref.at(i), q);
            values.set_real(l.dq_ref.at(i), dq);
            values.set_real(l.ddq_ref.at(i), ddq);
        }
    }
}

impl Model for Trajectory {
    const MODEL_IDENTIFIER: &'static str = "Trajectory";
    type Config = Vec<JointKind>;

    fn configure(resources: Option<&Path>) -> Result<Self::Config, ModelError> {
        Ok(RobotDescription::joint_kinds_from_resources(resources)?)
    }

    fn interface(kinds: &Self::Config) -> Interface {
        Interface {
            model_name: "Trajectory".into(),
            description: format!(
                "Rest-to-rest cubic reference trajectory (eqs. (41)-(42)) for {} joints",
                kinds.len()
            ),
            default_experiment: DefaultExperiment::PAPER,
            variables: declare(kinds).1,
        }
    }

    fn new(kinds: &Self::Config) -> Self {
        Trajectory {
            layout: declare(kinds).0,
            time: 0.0,
        }
    }

    fn initialize(&mut self, values: &mut Values, start_time: f64) -> Result<(), ModelError> {
        self.time = start_time;
        self.evaluate(values);
        Ok(())
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), ModelError> {
        self.evaluate(values);
        Ok(())
    }

    fn check_restored(
        &self,
        kinds: &Self::Config,
        _values: &Values,
        _initialized: bool,
    ) -> Result<(), ModelError> {
        let joints = self.layout.joints;
        if self.layout != declare(kinds).0 {
            return Err(ModelError::invalid(format!(
                "its trajectory layout ({joints} joints) does not match this FMU's variables"
            )));
        }
        if !self.time.is_finite() {
            return Err(ModelError::invalid(format!(
                "its trajectory time is {}",
                self.time
            )));
        }
        Ok(())
    }

    fn do_step(&mut self, time: f64, step: f64, values: &mut Values) -> Result<(), ModelError> {
        self.time = time + step;
        self.evaluate(values);
        Ok(())
    }

    fn documentation(kinds: &Self::Config) -> Option<String> {
        Some(format!(
            "Trajectory FMU: q_ref(t) = q_start + (q_end - q_start)(3 tau^2 - 2 tau^3), \
             tau = clamp(t / t_f, 0, 1), for {} joints (docs/MODEL.md section 3, eqs. (41)-(42)).",
            kinds.len()
        ))
    }
}

fmi_export::export_fmu!(Trajectory);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_is_rest_to_rest_and_matches_eq_41_at_mid_time() {
        let (q, dq, _) = cubic(0.0, PI / 2.0, 15.0, 7.5);
        assert!((q - PI / 4.0).abs() < 1e-15);
        assert!((dq - 1.5 * (PI / 2.0) / 15.0).abs() < 1e-15);
        assert_eq!(cubic(0.0, 1.0, 15.0, 0.0).1, 0.0);
        assert!(cubic(0.0, 1.0, 15.0, 15.0).1.abs() < 1e-15);
        assert_eq!(cubic(0.0, 1.0, 15.0, 20.0), (1.0, 0.0, 0.0));
    }

    #[test]
    fn the_whole_declared_range_of_t_f_gives_finite_outputs() {
        // Before: t_f was declared down to DBL_MIN, where the acceleration overflows.
        for t_f in [T_F_RANGE.0, T_F_RANGE.1] {
            for t in [0.0, 0.25 * t_f, t_f] {
                let (q, dq, ddq) = cubic(-1e3, 1e3, t_f, t);
                assert!(
                    q.is_finite() && dq.is_finite() && ddq.is_finite(),
                    "{t_f} {t}"
                );
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for t in [0.5, 3.0, 7.0, 11.0, 14.5] {
            let (q0, dq0, ddq0) = cubic(0.2, 1.3, 15.0, t);
            let (qp, dqp, _) = cubic(0.2, 1.3, 15.0, t + h);
            let (qm, dqm, _) = cubic(0.2, 1.3, 15.0, t - h);
            assert!(((qp - qm) / (2.0 * h) - dq0).abs() < 1e-8);
            assert!(((dqp - dqm) / (2.0 * h) - ddq0).abs() < 1e-8);
            let _ = q0;
        }
    }
}
