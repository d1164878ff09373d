//! The MFPIC as an FMI 2.0 co-simulation FMU (model identifier `Mfpic`, docs/MODEL.md §4 and
//! §7): the variable table, and the mapping between FMI values and the [`Mfpic`] controller of
//! the `controllers` crate. All the controller's mathematics lives there; this file only moves
//! numbers.
//!
//! The joint count, the joint kinds (units) and the motor constants' defaults come from the
//! robot description in the FMU's resources (the paper's SCARA by default).

use std::path::Path;

use controllers::mfpic::{
    Error, Mfpic, MfpicInputs, MfpicJointParams, MfpicParams, MfpicState, default_gains,
};
use flexible_robot::{JointKind, Robot, RobotDescription, gravity_vector};
use fmi_export::{
    Built, DefaultExperiment, Interface, Model, ModelError, RealRef, RealVector, Role, Values,
    VariableRef, Variables,
};
use serde::{Deserialize, Serialize};

/// The variables, in the order they are declared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Layout {
    joints: usize,
    ki: RealVector,
    kp: RealVector,
    s_e: RealVector,
    s_r: RealVector,
    g0: RealRef,
    beta: RealRef,
    k_tau: RealRef,
    r: RealVector,
    resistance: RealVector,
    km: RealVector,
    kb: RealVector,
    v_max: RealVector,
    tau_d0: RealVector,
    q_ref: RealVector,
    dq_ref: RealVector,
    q: RealVector,
    dq: RealVector,
    tau_s: RealVector,
    dtheta_m: RealVector,
    v: RealVector,
    tau_d: RealVector,
    tau_d_rate_max: RealVector,
}

/// Units that depend on the joint kind (Modelica unit grammar).
struct JointUnits {
    position: &'static str,
    velocity: &'static str,
    /// Joint torque (revolute) or force (prismatic).
    torque: &'static str,
    /// Its rate, the unit of dtau_d/dt.
    torque_rate: &'static str,
    /// kp: torque rate per unit error rate, (N.m/s) / (rad/s).
    kp: &'static str,
    /// ki: torque rate per unit error, (N.m/s) / rad.
    ki: &'static str,
    /// r: link motion per rotor radian (`None`: rad/rad, dimensionless).
    gear: Option<&'static str>,
}

fn units(kind: JointKind) -> JointUnits {
    match kind {
        JointKind::Revolute => JointUnits {
            position: "rad",
            velocity: "rad/s",
            torque: "N.m",
            torque_rate: "N.m/s",
            kp: "N.m/rad",
            ki: "N.m/(rad.s)",
            gear: None,
        },
        JointKind::Prismatic => JointUnits {
            position: "m",
            velocity: "m/s",
            torque: "N",
            torque_rate: "N/s",
            kp: "N/m",
            ki: "N/(m.s)",
            gear: Some("m/rad"),
        },
    }
}

/// The default parameters of `robot`: the controller's defaults for its joint count, with the
/// motor constants of its description.
fn defaults(robot: &RobotDescription) -> MfpicParams {
    let mut params = MfpicParams::defaults(robot.joints.len());
    for (jp, joint) in params.joints.iter_mut().zip(&robot.joints) {
        let motor = &joint.motor;
        jp.r = motor.gear_ratio;
        jp.resistance = motor.armature_resistance;
        jp.km = motor.torque_constant;
        jp.kb = motor.back_emf_constant;
        jp.v_max = motor.v_max;
    }
    params
}

/// The interpretation's section, cited by the variables it defines.
const SECTION: &str = "[docs/MODEL.md §4]";

fn declare(robot: &RobotDescription) -> (Layout, Variables) {
    let kinds: Vec<JointKind> = robot.joints.iter().map(|j| j.kind).collect();
    let kinds = &kinds[..];
    let d = defaults(robot);
    let shared = d.joints[0];
    let mut v = Variables::new();
    // A per-joint parameter with unit `unit`, start `start(params of joint i)` and meaning `what`.
    let mut parameter = |name: &str,
                         unit: &dyn Fn(JointUnits) -> Option<&'static str>,
                         start: fn(&MfpicJointParams) -> f64,
                         what: &str| {
        v.per_joint(
            name,
            kinds,
            |k| unit(units(k)),
            |i| Role::Parameter(start(&d.joints[i])),
            &format!("{what} {SECTION}"),
        )
    };
    let ki = parameter(
        "ki",
        &|u| Some(u.ki),
        |p| p.ki,
        "Integral gain of joint {i} (Table 4) in u' = G (kp s_r F_R + ki s_e F_E); non-negative",
    );
    let kp = parameter(
        "kp",
        &|u| Some(u.kp),
        |p| p.kp,
        "Proportional gain of joint {i} (Table 4) in u' = G (kp s_r F_R + ki s_e F_E); \
         non-negative",
    );
    let s_e = parameter(
        "s_e",
        &|u| Some(u.position),
        |p| p.s_e,
        "Error scaling of joint {i}, E = e / s_e; positive",
    );
    let s_r = parameter(
        "s_r",
        &|u| Some(u.velocity),
        |p| p.s_r,
        "Error-rate scaling of joint {i}, R = e' / s_r; positive",
    );
    let r = parameter(
        "r",
        &|u| u.gear,
        |p| p.r,
        "Gear ratio of joint {i} in the inner torque loop (default: the robot description's motor)",
    );
    let resistance = parameter(
        "R",
        &|_| Some("Ohm"),
        |p| p.resistance,
        "Armature resistance of motor {i} in v = R tau_m* / Km + Kb dtheta_m (default: the \
         robot's motor)",
    );
    let km = parameter(
        "Km",
        &|_| Some("N.m/A"),
        |p| p.km,
        "Torque constant of motor {i} in v = R tau_m* / Km + Kb dtheta_m (default: the robot's \
         motor)",
    );
    let kb = parameter(
        "Kb",
        &|_| Some("V.s/rad"),
        |p| p.kb,
        "Back-emf constant of motor {i} in v = R tau_m* / Km + Kb dtheta_m (default: the \
         robot's motor)",
    );
    let v_max = parameter(
        "v_max",
        &|_| Some("V"),
        |p| p.v_max,
        "Voltage limit of motor {i}: v is saturated to [-v_max, v_max] (default: the robot's \
         motor, Table 3)",
    );
    let tau_d0 = parameter(
        "tau_d0",
        &|u| Some(u.torque),
        |p| p.tau_d0,
        "Initial torque (force) command of joint {i}, u_0 = tau_d(0)",
    );
    let g0 = v.real(
        "G0",
        None,
        Role::Parameter(shared.g0),
        &format!(
            "Level of the automatic gain G = G0 (beta + (1 - beta) min(|E|, 1)); positive {SECTION}"
        ),
    );
    let beta = v.real(
        "beta",
        None,
        Role::Parameter(shared.beta),
        &format!("Floor of the automatic gain, G in [G0 beta, G0]; in [0, 1] {SECTION}"),
    );
    let k_tau = v.real(
        "k_tau",
        None,
        Role::Parameter(shared.k_tau),
        &format!(
            "Inner torque-loop gain in tau_m* = r (tau_d + k_tau (tau_d - tau_s)); non-negative \
             {SECTION}"
        ),
    );
    let input = Role::Input(0.0);
    let mut signal = |name: &str, unit: fn(JointUnits) -> &'static str, role: Role, what: &str| {
        v.per_joint(name, kinds, |k| Some(unit(units(k))), |_| role, what)
    };
    let q_ref = signal(
        "q_ref",
        |u| u.position,
        input,
        "Desired position of joint {i}",
    );
    let dq_ref = signal(
        "dq_ref",
        |u| u.velocity,
        input,
        "Desired velocity of joint {i}",
    );
    let q = signal("q", |u| u.position, input, "Measured position of joint {i}");
    let dq = signal(
        "dq",
        |u| u.velocity,
        input,
        "Measured velocity of joint {i}",
    );
    let tau_s = signal(
        "tau_s",
        |u| u.torque,
        input,
        "Measured spring torque (force) of joint {i}, tau_s = K (r theta_m - q) [eq. 1]",
    );
    let dtheta_m = signal(
        "dtheta_m",
        |_| "rad/s",
        input,
        "Measured rotor velocity of motor {i}",
    );
    let output = Role::Output;
    let volts = signal(
        "v",
        |_| "V",
        output,
        &format!(
            "Motor voltage of joint {{i}}, v = sat_umax(R tau_m* / Km + Kb dtheta_m) with \
             tau_m* = r (tau_d + k_tau (tau_d - tau_s)) {SECTION}"
        ),
    );
    let tau_d = signal(
        "tau_d",
        |u| u.torque,
        output,
        &format!(
            "Desired torque (force) of joint {{i}}, tau_d = u_k of the incremental fuzzy PI \
             (state; no direct feedthrough) {SECTION}"
        ),
    );
    let tau_d_rate_max = signal(
        "tau_d_rate_max",
        |u| u.torque_rate,
        Role::CalculatedParameter,
        &format!(
            "Bound on the rate of the torque (force) command of joint {{i}}, \
             |dtau_d/dt| <= G0 (kp s_r + ki s_e) {SECTION}"
        ),
    );
    // v_k = f(u_k, tau_s,k, dtheta_m,k): the only inputs v sees at t_k (docs/MODEL.md §4).
    // tau_d = u_k is state and depends on no input.
    v.depends_elementwise(volts, &[tau_s, dtheta_m]);
    // At initialization u = tau_d0: v[i] from it, joint i's inputs tau_s, dtheta_m and its
    // parameters; tau_d_rate_max = G0 (kp s_r + ki s_e) [docs/MODEL.md §4].
    let joint_parameters = [ki, kp, s_e, s_r, r, resistance, km, kb, v_max, tau_d0];
    let mut own = vec![tau_s, dtheta_m];
    own.extend(joint_parameters);
    let shared: [VariableRef; 3] = [g0.into(), beta.into(), k_tau.into()];
    v.initial_depends_elementwise(volts, &own, &shared);
    v.initial_depends_elementwise(tau_d, &[tau_d0], &[]);
    v.initial_depends_elementwise(tau_d_rate_max, &[kp, s_r, ki, s_e], &[g0.into()]);
    let layout = Layout {
        joints: kinds.len(),
        ki,
        kp,
        s_e,
        s_r,
        g0,
        beta,
        k_tau,
        r,
        resistance,
        km,
        kb,
        v_max,
        tau_d0,
        q_ref,
        dq_ref,
        q,
        dq,
        tau_s,
        dtheta_m,
        v: volts,
        tau_d,
        tau_d_rate_max,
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
                    ki: get(self.ki, i),
                    kp: get(self.kp, i),
                    s_e: get(self.s_e, i),
                    s_r: get(self.s_r, i),
                    g0: values.real(self.g0),
                    beta: values.real(self.beta),
                    k_tau: values.real(self.k_tau),
                    r: get(self.r, i),
                    resistance: get(self.resistance, i),
                    km: get(self.km, i),
                    kb: get(self.kb, i),
                    v_max: get(self.v_max, i),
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

/// The `Mfpic` FMU: its variables and, from initialization on, the fuzzy PI with its inner
/// torque loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MfpicFmu {
    layout: Layout,
    controller: Built<MfpicFmu>,
}

// An FMU state keeps the MFPIC's constants and, per joint, the torque command tau_d = u_k with
// the inputs last set; restoring checks the constants again.
fmi_export::rebuild_from_params_and_state!(MfpicFmu, Mfpic, (MfpicParams, MfpicState), fmu_error);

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
                 comparison, in the project's interpretation, docs/MODEL.md §4) for {} joints",
                robot.joints.len()
            ),
            default_experiment: DefaultExperiment::PAPER,
            variables: declare(robot).1,
        }
    }

    fmi_export::controller_model_state!();

    fn initialize(&mut self, values: &mut Values, _start_time: f64) -> Result<(), ModelError> {
        let controller = Mfpic::new(self.layout.params(values)).map_err(fmu_error)?;
        for (i, jp) in controller.params().joints.iter().enumerate() {
            values.set_real(self.layout.tau_d_rate_max.at(i), jp.torque_rate_bound());
        }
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

/// The rate-limit table of the documentation: per joint the bound on |dτ_d/dt| with the default
/// parameters, the most |τ_d| can reach from τ_d(0) = 0 in `horizon` seconds, the static gravity
/// load |g_i(q = 0)| of the robot, and the shortest time to reach it.
fn rate_limit_table(robot: &RobotDescription, horizon: f64) -> String {
    let params = defaults(robot);
    let gravity = Robot::new(robot.clone()).ok().map(|model| {
        let mut ws = model.workspace();
        let q = vec![0.0; robot.joints.len()];
        gravity_vector(&model, &mut ws, &q).as_slice().to_vec()
    });
    let mut text = String::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        let bound = params.joints[i].torque_rate_bound();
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
by the project's docs/MODEL.md section 4. This FMU has {n} joints (robot: {name}).

WHAT IS THE PAPER'S. The paper cites Tang, Chen and Lu (2001) and states only: two inputs
(tracking error and its derivative), three membership functions per input, six rules, a PI
structure with an automatic output gain, feedback of joint position and velocity, motor
position and torque, and Table 4: ki = (1.5, 1.5, 0.02, 0.04), kp = (0.5, 0.25, 0.4, 0.05).

WHAT IS THIS PROJECT'S INTERPRETATION (docs/MODEL.md section 4). The cited source is not
available, so every missing piece is a stated choice, exposed as a parameter:
  e = q_ref - q, e' = dq_ref - dq, E = e / s_e, R = e' / s_r          (s_e = s_r = 1)
  two banks of three rules (six in all): IF E is N/Z/P THEN F_E = -1/0/+1, and likewise
  F_R for R; triangular sets Z = triangle(-1, 0, 1), N and P the shoulders; singleton
  consequents, weighted-average defuzzification (so F = clamp(x, -1, 1))
  u_(k+1) = u_k + h G_k (kp s_r F_R + ki s_e F_E),  u_0 = tau_d0 = 0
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
(a static torque loop that cancels the back-emf; R, Km, Kb, r, v_max default to the robot
description's motors).

Defaults: (ki, kp) per joint =
  {gains}
(Table 4 for a 4-joint robot; for any other joint count every joint gets Table 4's joint-1
gains (1.5, 0.5), a placeholder to tune).

SAMPLING (docs/MODEL.md section 4, like the DAFC). At communication point t_k the outputs come from the
state u_k and the inputs set at t_k: tau_d,k = u_k (no direct feedthrough) and v_k from
tau_d,k, tau_s,k and dtheta_m,k (direct feedthrough from tau_s[i] and dtheta_m[i] only,
declared in the model description). fmi2DoStep(t_k, h) then advances u with E_k, R_k.

A PROPERTY OF THIS INTERPRETATION: THE TORQUE COMMAND IS RATE-LIMITED. |F_E|, |F_R| <= 1 and
G <= G0, so |dtau_d/dt| <= G0 (kp s_r + ki s_e), whatever the error (the calculated
parameter tau_d_rate_max[i]). With the default parameters, starting from tau_d(0) = 0:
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
