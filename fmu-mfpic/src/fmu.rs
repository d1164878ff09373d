//! The MFPIC as an FMI 2.0 co-simulation FMU (model identifier `Mfpic`, SPEC.md §4 and §7): the
//! variable table, and the mapping between FMI values and the [`Mfpic`] controller. All the
//! controller's mathematics lives in [`crate::controller`]; this file only moves numbers.
//!
//! The joint count, the joint kinds (units) and the motor constants' defaults come from the
//! robot description in the FMU's resources (the paper's SCARA by default).

use std::path::Path;

use flexible_robot::{JointKind, Robot, RobotDescription, gravity_vector};
use fmi_export::{
    Built, DefaultExperiment, Interface, Model, ModelError, RealRef, RealVector, Rebuild, Role,
    Values, Variables,
};
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::controller::{Mfpic, MfpicInputs, MfpicJointParams, MfpicParams, MfpicState};

/// (k_i, k_p) for every joint when the robot does not have four joints: Table 4 gives gains
/// only for the paper's 4-joint SCARA; any other robot gets Table 4's joint-1 gains on every
/// joint (a placeholder to tune, not a recommendation).
pub const FALLBACK_GAINS: (f64, f64) = (1.5, 0.5);

/// The default (k_i, k_p) of `n` joints: Table 4 for n = 4, [`FALLBACK_GAINS`] otherwise.
pub fn default_gains(n: usize) -> Vec<(f64, f64)> {
    if n == MfpicParams::SCARA_K_I.len() {
        MfpicParams::SCARA_K_I
            .iter()
            .copied()
            .zip(MfpicParams::SCARA_K_P)
            .collect()
    } else {
        vec![FALLBACK_GAINS; n]
    }
}

/// Shared defaults of SPEC §4 (`G0`, `beta`, `k_tau`, `s_e`, `s_r`, `tau_d0`), from the
/// controller's own defaults.
const SPEC_DEFAULTS: MfpicJointParams = MfpicJointParams::new(0.0, 0.0);

/// Value references of the variables, in the order they are declared. Vector variables occupy
/// n consecutive references from the one stored here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Layout {
    joints: usize,
    k_i: RealVector,
    k_p: RealVector,
    s_e: RealVector,
    s_r: RealVector,
    g0: RealRef,
    beta: RealRef,
    k_tau: RealRef,
    r: RealVector,
    resistance: RealVector,
    km: RealVector,
    kb: RealVector,
    u_max: RealVector,
    tau_d0: RealVector,
    q_ref: RealVector,
    dq_ref: RealVector,
    q: RealVector,
    dq: RealVector,
    tau_s: RealVector,
    dtheta_m: RealVector,
    v: RealVector,
    tau_d: RealVector,
}

/// Units that depend on the joint kind.
struct JointUnits {
    position: &'static str,
    velocity: &'static str,
    /// Joint torque (revolute) or force (prismatic).
    torque: &'static str,
    /// k_p: torque per unit of e' scaled... i.e. torque rate per unit error rate.
    k_p: &'static str,
    /// k_i: torque rate per unit error.
    k_i: &'static str,
    /// r: link motion per rotor radian (`None`: rad/rad, dimensionless).
    gear: Option<&'static str>,
}

fn units(kind: JointKind) -> JointUnits {
    match kind {
        JointKind::Revolute => JointUnits {
            position: "rad",
            velocity: "rad/s",
            torque: "N.m",
            k_p: "N.m/rad",
            k_i: "N.m/rad.s",
            gear: None,
        },
        JointKind::Prismatic => JointUnits {
            position: "m",
            velocity: "m/s",
            torque: "N",
            k_p: "N/m",
            k_i: "N/m.s",
            gear: Some("m/rad"),
        },
    }
}

fn declare(robot: &RobotDescription) -> (Layout, Variables) {
    let kinds: Vec<JointKind> = robot.joints.iter().map(|j| j.kind).collect();
    let kinds = &kinds[..];
    let motor = |i: usize| &robot.joints[i].motor;
    let gains = default_gains(kinds.len());
    let d = SPEC_DEFAULTS;
    let mut v = Variables::new();
    let k_i = v.per_joint(
        "k_i",
        kinds,
        |k| Some(units(k).k_i),
        |i| Role::Parameter(gains[i].0),
        "Integral gain k_i (Table 4) of u' = G (k_p s_r F_R + k_i s_e F_E); non-negative",
    );
    let k_p = v.per_joint(
        "k_p",
        kinds,
        |k| Some(units(k).k_p),
        |i| Role::Parameter(gains[i].1),
        "Proportional gain k_p (Table 4) of u' = G (k_p s_r F_R + k_i s_e F_E); non-negative",
    );
    let s_e = v.per_joint(
        "s_e",
        kinds,
        |k| Some(units(k).position),
        |_| Role::Parameter(d.s_e),
        "Error scaling s_e, E = e / s_e (SPEC 4 interpretation); positive",
    );
    let s_r = v.per_joint(
        "s_r",
        kinds,
        |k| Some(units(k).velocity),
        |_| Role::Parameter(d.s_r),
        "Error-rate scaling s_r, R = e' / s_r (SPEC 4 interpretation); positive",
    );
    let g0 = v.real(
        "G0",
        None,
        Role::Parameter(d.g0),
        "Level G0 of the automatic gain G = G0 (beta + (1 - beta) min(|E|, 1)) (SPEC 4 interpretation); positive",
    );
    let beta = v.real(
        "beta",
        None,
        Role::Parameter(d.beta),
        "Floor beta of the automatic gain, G in [G0 beta, G0] (SPEC 4 interpretation); in [0, 1]",
    );
    let k_tau = v.real(
        "k_tau",
        None,
        Role::Parameter(d.k_tau),
        "Inner torque-loop gain: tau_m* = r (tau_d + k_tau (tau_d - tau_s)) (SPEC 4 interpretation); non-negative",
    );
    let r = v.per_joint(
        "r",
        kinds,
        |k| units(k).gear,
        |i| Role::Parameter(motor(i).gear_ratio),
        "Gear ratio r of the inner loop (default: the robot description's motor)",
    );
    let resistance = v.per_joint(
        "R",
        kinds,
        |_| Some("Ohm"),
        |i| Role::Parameter(motor(i).armature_resistance),
        "Armature resistance R of v = R tau_m* / Km + Kb dtheta_m (default: the robot's motor)",
    );
    let km = v.per_joint(
        "Km",
        kinds,
        |_| Some("N.m/A"),
        |i| Role::Parameter(motor(i).torque_constant),
        "Torque constant Km of v = R tau_m* / Km + Kb dtheta_m (default: the robot's motor)",
    );
    let kb = v.per_joint(
        "Kb",
        kinds,
        |_| Some("V.s/rad"),
        |i| Role::Parameter(motor(i).back_emf_constant),
        "Back-emf constant Kb of v = R tau_m* / Km + Kb dtheta_m (default: the robot's motor)",
    );
    let u_max = v.per_joint(
        "u_max",
        kinds,
        |_| Some("V"),
        |i| Role::Parameter(motor(i).u_max),
        "Voltage limit: v is saturated to [-u_max, u_max] (default: the robot's motor, Table 3)",
    );
    let tau_d0 = v.per_joint(
        "tau_d0",
        kinds,
        |k| Some(units(k).torque),
        |_| Role::Parameter(d.tau_d0),
        "Initial torque command u_0 = tau_d(0) (SPEC 4: 0)",
    );
    let input = |_| Role::Input(0.0);
    let q_ref = v.per_joint(
        "q_ref",
        kinds,
        |k| Some(units(k).position),
        input,
        "Desired position q_d",
    );
    let dq_ref = v.per_joint(
        "dq_ref",
        kinds,
        |k| Some(units(k).velocity),
        input,
        "Desired velocity q_d'",
    );
    let q = v.per_joint(
        "q",
        kinds,
        |k| Some(units(k).position),
        input,
        "Measured position q",
    );
    let dq = v.per_joint(
        "dq",
        kinds,
        |k| Some(units(k).velocity),
        input,
        "Measured velocity q'",
    );
    let tau_s = v.per_joint(
        "tau_s",
        kinds,
        |k| Some(units(k).torque),
        input,
        "Measured spring torque (force) tau_s = K (r theta_m - q)",
    );
    let dtheta_m = v.per_joint(
        "dtheta_m",
        kinds,
        |_| Some("rad/s"),
        input,
        "Measured rotor velocity theta_m'",
    );
    let output = |_| Role::Output;
    let volts = v.per_joint(
        "v",
        kinds,
        |_| Some("V"),
        output,
        "Motor voltage v = sat_umax(R tau_m* / Km + Kb dtheta_m), tau_m* = r (tau_d + k_tau (tau_d - tau_s))",
    );
    let tau_d = v.per_joint(
        "tau_d",
        kinds,
        |k| Some(units(k).torque),
        output,
        "Desired joint torque (force) tau_d = u_k of the incremental fuzzy PI (state; no direct feedthrough)",
    );
    // v_k = f(u_k, tau_s,k, dtheta_m,k): the only inputs v sees at t_k (SPEC §4). τ_d = u_k is
    // state and depends on no input.
    v.depends_elementwise(volts, &[tau_s, dtheta_m]);
    let layout = Layout {
        joints: kinds.len(),
        k_i,
        k_p,
        s_e,
        s_r,
        g0,
        beta,
        k_tau,
        r,
        resistance,
        km,
        kb,
        u_max,
        tau_d0,
        q_ref,
        dq_ref,
        q,
        dq,
        tau_s,
        dtheta_m,
        v: volts,
        tau_d,
    };
    (layout, v)
}

impl Layout {
    /// The controller's parameters as the FMI values stand (`G0`, `beta`, `k_tau` are shared by
    /// every joint).
    fn params(&self, values: &Values) -> MfpicParams {
        let get = |vector: RealVector, i: usize| values.real(vector.at(i));
        MfpicParams {
            joints: (0..self.joints)
                .map(|i| MfpicJointParams {
                    k_i: get(self.k_i, i),
                    k_p: get(self.k_p, i),
                    s_e: get(self.s_e, i),
                    s_r: get(self.s_r, i),
                    g0: values.real(self.g0),
                    beta: values.real(self.beta),
                    k_tau: values.real(self.k_tau),
                    r: get(self.r, i),
                    resistance: get(self.resistance, i),
                    km: get(self.km, i),
                    kb: get(self.kb, i),
                    u_max: get(self.u_max, i),
                    tau_d0: get(self.tau_d0, i),
                })
                .collect(),
        }
    }

    /// Joint `i`'s inputs as the FMI values stand.
    fn inputs(&self, values: &Values, i: usize) -> MfpicInputs {
        let get = |vector: RealVector| values.real(vector.at(i));
        MfpicInputs {
            q_ref: get(self.q_ref),
            dq_ref: get(self.dq_ref),
            q: get(self.q),
            dq: get(self.dq),
            tau_s: get(self.tau_s),
            dtheta_m: get(self.dtheta_m),
        }
    }
}

/// The controller's error, with the FMI name of the shared parameters: the controller keeps
/// `G0`, `beta` and `k_tau` per joint, the FMU exposes one of each.
fn fmu_error(error: Error) -> ModelError {
    match error {
        Error::InvalidParameter {
            parameter: parameter @ ("G0" | "beta" | "k_tau"),
            value,
            requirement,
            ..
        } => ModelError::invalid(format!(
            "parameter `{parameter}` must be {requirement}, got {value}"
        )),
        other => ModelError::model(other),
    }
}

/// The `Mfpic` FMU: the variable layout and, once initialized, the controller.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MfpicFmu {
    layout: Layout,
    controller: Built<MfpicFmu>,
}

/// An FMU state stores the controller as the parameters it was built with and its state;
/// restoring rebuilds it (re-validating the parameters) and restores the state bit for bit.
impl Rebuild for MfpicFmu {
    type Part = Mfpic;
    type Saved = (MfpicParams, MfpicState);

    fn save(controller: &Mfpic) -> Self::Saved {
        (controller.params().clone(), controller.state().clone())
    }

    fn rebuild((params, state): Self::Saved) -> Result<Mfpic, ModelError> {
        let mut controller = Mfpic::new(params).map_err(fmu_error)?;
        controller.restore(&state).map_err(fmu_error)?;
        Ok(controller)
    }
}

impl MfpicFmu {
    /// Hands every joint's inputs, as the FMI values stand, to the controller.
    fn load_inputs(&mut self, values: &Values) -> Result<(), ModelError> {
        let controller = self.controller.get_mut()?;
        for i in 0..self.layout.joints {
            controller
                .set_inputs(i, self.layout.inputs(values, i))
                .map_err(fmu_error)?;
        }
        Ok(())
    }

    /// Writes `v` and `tau_d` from the controller's state and inputs.
    fn write_outputs(&self, values: &mut Values) -> Result<(), ModelError> {
        let l = &self.layout;
        let controller = self.controller.get()?;
        for i in 0..l.joints {
            let out = controller.output(i).map_err(fmu_error)?;
            values.set_real(l.v.at(i), out.v);
            values.set_real(l.tau_d.at(i), out.tau_d);
        }
        Ok(())
    }
}

impl Model for MfpicFmu {
    const MODEL_IDENTIFIER: &'static str = "Mfpic";
    type Config = RobotDescription;

    fn configure(resources: Option<&Path>) -> Result<Self::Config, ModelError> {
        Ok(RobotDescription::from_resources(resources)?)
    }

    fn interface(robot: &Self::Config) -> Interface {
        Interface {
            model_name: "Mfpic".into(),
            description: format!(
                "Modified fuzzy PI controller with inner torque loop (the paper's Simulation 2 \
                 comparison, in the project's interpretation of SPEC 4) for {} joints",
                robot.joints.len()
            ),
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: 15.0,
                tolerance: None,
                step_size: 1e-3,
            },
            variables: declare(robot).1,
        }
    }

    fn check_restored(
        &self,
        config: &Self::Config,
        values: &Values,
        initialized: bool,
    ) -> Result<(), ModelError> {
        let refuse = |why: &str| Err(ModelError::invalid(why));
        if self.layout != declare(config).0 {
            return refuse("its controller layout does not match this FMU's variables");
        }
        match (self.controller.as_ref(), initialized) {
            (None, false) => Ok(()),
            (None, true) => refuse("it is initialized but holds no controller"),
            (Some(_), false) => refuse("it is not initialized but holds a controller"),
            (Some(controller), true) => {
                // The controller must be the one these parameter values build.
                let mut probe = Self::new(config);
                probe.initialize(&mut values.clone(), 0.0)?;
                let built = probe.controller.get()?;
                if controller.n_joints() != self.layout.joints
                    || controller.params() != built.params()
                {
                    return refuse(
                        "its controller does not match its parameter values (a crafted state?)",
                    );
                }
                Ok(())
            }
        }
    }

    fn new(robot: &Self::Config) -> Self {
        MfpicFmu {
            layout: declare(robot).0,
            controller: Built::none(),
        }
    }

    fn initialize(&mut self, values: &mut Values, _start_time: f64) -> Result<(), ModelError> {
        let controller = Mfpic::new(self.layout.params(values)).map_err(fmu_error)?;
        self.controller.set(controller);
        self.calculate(values)
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), ModelError> {
        self.load_inputs(values)?;
        self.write_outputs(values)
    }

    fn do_step(&mut self, _time: f64, step: f64, values: &mut Values) -> Result<(), ModelError> {
        self.load_inputs(values)?;
        self.controller
            .get_mut()?
            .advance(step)
            .map_err(fmu_error)?;
        self.write_outputs(values)
    }

    fn documentation(robot: &Self::Config) -> Option<String> {
        Some(documentation(robot))
    }
}

/// The bound on |dτ_d/dt| of joint `jp`: each bank is at most 1 in magnitude and G ≤ G0, so
/// |u'| ≤ G0 (k_p s_r + k_i s_e).
pub fn torque_rate_bound(jp: &MfpicJointParams) -> f64 {
    jp.g0 * (jp.k_p * jp.s_r + jp.k_i * jp.s_e)
}

/// The rate-limit table of the documentation: per joint the bound on |dτ_d/dt| with the default
/// parameters, the most |τ_d| can reach from τ_d(0) = 0 in `horizon` seconds, the static gravity
/// load |g_i(q = 0)| of the robot, and the shortest time to reach it.
fn rate_limit_table(robot: &RobotDescription, horizon: f64) -> String {
    let gains = default_gains(robot.joints.len());
    let gravity = Robot::new(robot.clone()).ok().map(|model| {
        let mut ws = model.workspace();
        let q = vec![0.0; robot.joints.len()];
        gravity_vector(&model, &mut ws, &q).as_slice().to_vec()
    });
    let mut text = String::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        let mut jp = MfpicJointParams::new(gains[i].0, gains[i].1);
        jp.r = joint.motor.gear_ratio;
        let bound = torque_rate_bound(&jp);
        let unit = units(joint.kind).torque;
        text += &format!(
            "  joint {}: |dtau_d/dt| <= {bound:.4} {unit}/s, |tau_d(t)| <= {:.4} {unit} for t <= {horizon} s",
            i + 1,
            bound * horizon
        );
        if let Some(g) = &gravity {
            let load = g[i].abs();
            if load > 1e-9 {
                text += &format!(
                    "; gravity load |g(0)| = {load:.4} {unit} needs at least {:.1} s",
                    load / bound
                );
            } else {
                text += "; no gravity load at q = 0";
            }
        }
        text += "\n";
    }
    text
}

/// The text of the FMU's `documentation/index.html` (the same content as the crate README's
/// "What is the paper's and what is ours" section).
fn documentation(robot: &RobotDescription) -> String {
    let n = robot.joints.len();
    let gains = default_gains(n)
        .iter()
        .map(|(ki, kp)| format!("({ki}, {kp})"))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "\
Mfpic: the modified fuzzy PI controller (MFPIC) that \"Decentralized Direct Adaptive Fuzzy
Control for Flexible-Joint Robots\" compares its DAFC against in Simulation 2, as interpreted
by the project's SPEC.md section 4. This FMU has {n} joints (robot: {name}).

WHAT IS THE PAPER'S. The paper cites Tang, Chen and Lu (2001) and states only: two inputs
(tracking error and its derivative), three membership functions per input, six rules, a PI
structure with an automatic output gain, feedback of joint position and velocity, motor
position and torque, and Table 4: k_i = (1.5, 1.5, 0.02, 0.04), k_p = (0.5, 0.25, 0.4, 0.05).

WHAT IS THIS PROJECT'S INTERPRETATION (SPEC section 4). The cited source is not available, so
every missing piece is a stated choice, exposed as a parameter:
  e = q_ref - q, e' = dq_ref - dq, E = e / s_e, R = e' / s_r          (s_e = s_r = 1)
  two banks of three rules (six in all): IF E is N/Z/P THEN F_E = -1/0/+1, and likewise
  F_R for R; triangular sets Z = triangle(-1, 0, 1), N and P the shoulders; singleton
  consequents, weighted-average defuzzification (so F = clamp(x, -1, 1))
  u_(k+1) = u_k + h G_k (k_p s_r F_R + k_i s_e F_E),  u_0 = tau_d0 = 0
  G_k = G0 (beta + (1 - beta) min(|E_k|, 1))                        (G0 = 1, beta = 0.5)
  tau_d = u                                                          desired joint torque
Why: a PI on (E, R) in incremental form is the usual fuzzy-PI structure (two inputs, three
sets each, six rules: two independent three-rule banks); the automatic gain, larger for larger
errors, is the 'modified' part; the output is a torque because the paper reports the MFPIC's
control efforts as torques (Fig. 11, joint 4 up to 615 N m) and contrasts the DAFC's single
voltage loop with the two loops of torque-based designs. The inner torque loop (that second
loop; the paper's feedback of motor position and torque) turns tau_d into a voltage:
  tau_m* = r (tau_d + k_tau (tau_d - tau_s)),  tau_s = K (r theta_m - q)  (k_tau = 1)
  v = sat_umax( R tau_m* / Km + Kb dtheta_m )
(a static torque loop that cancels the back-emf; R, Km, Kb, r, u_max default to the robot
description's motors).

Defaults: (k_i, k_p) per joint =
  {gains}
(Table 4 for a 4-joint robot; for any other joint count every joint gets Table 4's joint-1
gains (1.5, 0.5), a placeholder to tune).

SAMPLING (SPEC section 4, like the DAFC). At communication point t_k the outputs come from the
state u_k and the inputs set at t_k: tau_d,k = u_k (no direct feedthrough) and v_k from
tau_d,k, tau_s,k and dtheta_m,k (direct feedthrough from tau_s[i] and dtheta_m[i] only,
declared in the model description). fmi2DoStep(t_k, h) then advances u with E_k, R_k.

A PROPERTY OF THIS INTERPRETATION: THE TORQUE COMMAND IS RATE-LIMITED. |F_E|, |F_R| <= 1 and
G <= G0, so |dtau_d/dt| <= G0 (k_p s_r + k_i s_e), whatever the error. With the default
parameters, starting from tau_d(0) = 0:
{table}For the paper's SCARA (the default robot) with Table 4, joint 3 (prismatic, vertical)
carries (m3 + m4) 9.81 = (2.35 + 0.38) 9.81 = 26.78 N; its bound is 1 (0.4 + 0.02) = 0.42 N/s,
so within the 15 s of
the trajectory |tau_d3| stays below 6.3 N (about 23 % of the load) and needs at least 63.8 s to
reach it: in this interpretation, with Table 4 gains, joint 3 cannot hold itself up during the
experiment (holding it statically needs tau_s = tau_d = g3, since the inner loop's fixed point
is tau_s = tau_d). Likewise joint 4's |tau_d4| stays below 0.09 * 15 = 1.35 N m, far from the
615 N m of the paper's Fig. 11, so the paper's MFPIC was not this controller with these
constants. With the default beta = 0.5 the gain near zero error is G0 beta, half the bound.
This is a property of the interpretation above together with Table 4, not a statement about
Tang, Chen and Lu's controller; s_e, s_r and G0 are parameters so that a study can lift it.
",
        name = robot.name,
        table = rate_limit_table(robot, 15.0),
    )
}

fmi_export::export_fmu!(MfpicFmu);

#[cfg(test)]
mod tests;
