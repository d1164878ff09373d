//! The reference trajectory FMU (SPEC.md §3): per joint a rest-to-rest cubic, eqs. (41)–(42),
//!
//! q_ref(t) = q_start + (q_end − q_start)(3τ² − 2τ³),  τ = clamp(t / t_f, 0, 1),
//!
//! with dq_ref and ddq_ref its derivatives. The joint count and joint kinds (units rad or m) come
//! from the robot description in the FMU's resources (the paper's SCARA by default).
#![deny(unsafe_code)]

use std::f64::consts::PI;
use std::path::Path;

use flexible_robot::{JointKind, RobotDescription};
use fmi_export::{DefaultExperiment, Interface, Model, RealRef, Role, Values, Variables};
use serde::{Deserialize, Serialize};

/// Position, velocity and acceleration of the cubic at time `t` (SPEC §3).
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
    q_start: RealRef,
    q_end: RealRef,
    q_ref: RealRef,
    dq_ref: RealRef,
    ddq_ref: RealRef,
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
    let mut vector = |name: &str, unit: usize, role: &dyn Fn(JointKind) -> Role, what: &str| {
        let refs: Vec<RealRef> = kinds
            .iter()
            .enumerate()
            .map(|(i, &kind)| {
                let description = format!("{what} of joint {}", i + 1);
                v.real(
                    &format!("{name}[{}]", i + 1),
                    Some(units(kind)[unit]),
                    role(kind),
                    &description,
                )
            })
            .collect();
        refs[0]
    };
    let q_start = vector("q_start", 0, &|_| Role::Parameter(0.0), "Start position");
    let q_end = vector(
        "q_end",
        0,
        &|k| Role::Parameter(paper_end(k)),
        "End position",
    );
    let q_ref = vector("q_ref", 0, &|_| Role::Output, "Reference position q_d");
    let dq_ref = vector("dq_ref", 1, &|_| Role::Output, "Reference velocity dq_d");
    let ddq_ref = vector(
        "ddq_ref",
        2,
        &|_| Role::Output,
        "Reference acceleration ddq_d",
    );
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
        for i in 0..n {
            let at = |r: RealRef| RealRef(r.0 + i as u32);
            let (q, dq, ddq) = cubic(
                values.real(at(self.layout.q_start)),
                values.real(at(self.layout.q_end)),
                t_f,
                self.time,
            );
            values.set_real(at(self.layout.q_ref), q);
            values.set_real(at(self.layout.dq_ref), dq);
            values.set_real(at(self.layout.ddq_ref), ddq);
        }
    }
}

impl Model for Trajectory {
    const MODEL_IDENTIFIER: &'static str = "Trajectory";
    type Config = Vec<JointKind>;

    fn configure(resources: Option<&Path>) -> Result<Self::Config, String> {
        let robot = RobotDescription::from_resources(resources)?;
        Ok(robot.joints.iter().map(|j| j.kind).collect())
    }

    fn interface(kinds: &Self::Config) -> Interface {
        Interface {
            model_name: "Trajectory".into(),
            description: format!(
                "Rest-to-rest cubic reference trajectory (eqs. (41)-(42)) for {} joints",
                kinds.len()
            ),
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: 15.0,
                tolerance: None,
                step_size: 1e-3,
            },
            variables: declare(kinds).1,
        }
    }

    fn new(kinds: &Self::Config) -> Self {
        Trajectory {
            layout: declare(kinds).0,
            time: 0.0,
        }
    }

    fn initialize(&mut self, values: &mut Values, start_time: f64) -> Result<(), String> {
        self.time = start_time;
        self.evaluate(values);
        Ok(())
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), String> {
        self.evaluate(values);
        Ok(())
    }

    fn check_restored(&self, values: &Values, _initialized: bool) -> Result<(), String> {
        // The layout must be the one of a trajectory of as many joints as the FMU has
        // (`joints` is bounded first, so that a crafted count allocates nothing large).
        let fits = |joints: usize| {
            let (layout, variables) = declare(&vec![JointKind::Revolute; joints]);
            layout == self.layout && variables.start_values().same_shape(values)
        };
        let joints = self.layout.joints;
        if joints == 0 || joints > values.real_count() || !fits(joints) {
            return Err(format!(
                "its trajectory layout ({joints} joints) does not match this FMU's variables"
            ));
        }
        if !self.time.is_finite() {
            return Err(format!("its trajectory time is {}", self.time));
        }
        Ok(())
    }

    fn do_step(&mut self, time: f64, step: f64, values: &mut Values) -> Result<(), String> {
        self.time = time + step;
        self.evaluate(values);
        Ok(())
    }

    fn documentation(kinds: &Self::Config) -> Option<String> {
        Some(format!(
            "Trajectory FMU: q_ref(t) = q_start + (q_end - q_start)(3 tau^2 - 2 tau^3), \
             tau = clamp(t / t_f, 0, 1), for {} joints (SPEC.md section 3, eqs. (41)-(42)).",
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
