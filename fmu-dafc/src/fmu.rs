//! The DAFC as an FMI 2.0 co-simulation FMU (model identifier `Dafc`, docs/MODEL.md §2 and §7):
//! the variable table, and the mapping between FMI values and the [`Dafc`] controller of the
//! `controllers` crate. All the controller's mathematics lives there; this file only moves
//! numbers.
//!
//! The joint count and the joint kinds (units rad or m) come from the robot description in the
//! FMU's resources (the paper's SCARA by default).

use std::path::Path;

use controllers::dafc::{
    Dafc, DafcInputs, DafcJointParams, DafcParams, DafcState, RULES, Symmetric2,
};
use flexible_robot::{JointKind, RobotDescription};
use fmi_export::{
    Built, DefaultExperiment, Interface, Model, ModelError, RealRef, RealVector, Role, Values,
    VariableRef, Variables,
};
use serde::{Deserialize, Serialize};

/// The variables, in the order they are declared. The matrices `yhat0[i,l]` and `yhat[i,l]` are
/// vectors of 9n, row-major (joint i, then rule l).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Layout {
    joints: usize,
    kp: RealRef,
    kd: RealRef,
    k1: RealRef,
    sigma: RealRef,
    v_max: RealRef,
    /// Q[1,1], Q[1,2], Q[2,2].
    weight_q: [RealRef; 3],
    alpha: RealVector,
    yhat0: RealVector,
    /// P[1,1], P[1,2], P[2,2].
    lyapunov_p: [RealRef; 3],
    q_ref: RealVector,
    dq_ref: RealVector,
    q: RealVector,
    dq: RealVector,
    v: RealVector,
    e: RealVector,
    yhat: RealVector,
    int_e: RealVector,
    de: RealVector,
}

/// Units of position, velocity and time-integrated position for a joint kind.
fn units(kind: JointKind) -> [&'static str; 3] {
    match kind {
        JointKind::Revolute => ["rad", "rad/s", "rad.s"],
        JointKind::Prismatic => ["m", "m/s", "m.s"],
    }
}

fn position(kind: JointKind) -> Option<&'static str> {
    Some(units(kind)[0])
}

fn velocity(kind: JointKind) -> Option<&'static str> {
    Some(units(kind)[1])
}

/// The rule numbering of `yhat0[i,l]` and `yhat[i,l]`.
const RULE_NUMBERING: &str = "rule l = 3(a-1) + b for x1 in set a and x2 in set b, sets 1 = N, \
                              2 = Z, 3 = P";

fn declare(kinds: &[JointKind]) -> (Layout, Variables) {
    let n = kinds.len();
    let d = DafcParams::paper_defaults(n);
    let mut v = Variables::new();
    let parameter = |value: f64| Role::Parameter(value);
    let kp = v.real(
        "kp",
        Some("1/s2"),
        parameter(d.kp),
        "Stiffness kp of the ideal tracking dynamics x2' + kd x2 + kp x1 = 0; positive [eqs. 23-28]",
    );
    let kd = v.real(
        "kd",
        Some("1/s"),
        parameter(d.kd),
        "Damping k_d of the ideal tracking dynamics x2' + kd x2 + kp x1 = 0; positive [eqs. 23-28]",
    );
    let k1 = v.real(
        "k1",
        Some("1/s"),
        parameter(d.k1),
        "Weight k_1 of the fuzzy inputs x1 = e + k1 int(e), x2 = e' + k1 e; positive [eqs. 14-15]",
    );
    let sigma = v.real(
        "sigma",
        None,
        parameter(d.sigma),
        "Width of the Gaussian Z set for x1 and x2 as numbers in SI units; positive [eq. 18]",
    );
    let v_max = v.real(
        "v_max",
        Some("V"),
        parameter(d.v_max),
        "Voltage limit: v is saturated to [-v_max, v_max]; positive [Assumption 3, eq. 36]",
    );
    let weight_q = [
        (
            "Q[1,1]",
            d.q.m11,
            "Weight Q[1,1] of A^T P + P A = -Q; Q positive definite [eq. 28]",
        ),
        (
            "Q[1,2]",
            d.q.m12,
            "Weight Q[1,2] = Q[2,1] of A^T P + P A = -Q [eq. 28]",
        ),
        (
            "Q[2,2]",
            d.q.m22,
            "Weight Q[2,2] of A^T P + P A = -Q [eq. 28]",
        ),
    ]
    .map(|(name, start, what)| v.real(name, None, parameter(start), what));
    let alpha = v.per_joint(
        "alpha",
        kinds,
        |_| None,
        |i| parameter(d.joints[i].alpha),
        "Adaptation gain of joint {i} in yhat' = alpha (X^T P2) psi; positive; the numerical \
         value for x1 in rad (m), x2 in rad/s (m/s), yhat in V, t in s and Q a pure number, so \
         no unit is declared [eq. 31]",
    );
    let yhat0 = v.real_matrix(
        "yhat0",
        (n, RULES),
        Some("V"),
        parameter(0.0),
        &format!(
            "Initial output centre yhat(0) of joint {{i}}, rule {{j}} ({RULE_NUMBERING}) [eq. 35]"
        ),
    );
    let lyapunov_p = [
        ("P[1,1]", "Lyapunov matrix P[1,1], the solution of A^T P + P A = -Q, A = [[0, 1], [-kp, -kd]] [eq. 28]"),
        ("P[1,2]", "Lyapunov matrix P[1,2] = P[2,1]; (P[1,2], P[2,2]) is P2 of the adaptation law [eqs. 28-31]"),
        ("P[2,2]", "Lyapunov matrix P[2,2] [eq. 28]"),
    ]
    .map(|(name, what)| v.calculated_parameter(name, None, what));
    let input = |_| Role::Input(0.0);
    let q_ref = v.per_joint(
        "q_ref",
        kinds,
        position,
        input,
        "Desired position q_d of joint {i}",
    );
    let dq_ref = v.per_joint(
        "dq_ref",
        kinds,
        velocity,
        input,
        "Desired velocity of joint {i}",
    );
    let q = v.per_joint(
        "q",
        kinds,
        position,
        input,
        "Measured position q of joint {i}",
    );
    let dq = v.per_joint(
        "dq",
        kinds,
        velocity,
        input,
        "Measured velocity of joint {i}",
    );
    let output = |_| Role::Output;
    let volts = v.per_joint(
        "v",
        kinds,
        |_| Some("V"),
        output,
        "Motor voltage of joint {i}, v = sat(yhat^T psi(x1, x2)) [eqs. 20, 21, 36]",
    );
    let e = v.per_joint(
        "e",
        kinds,
        position,
        output,
        "Tracking error of joint {i}, e = q_ref - q [eq. 16]",
    );
    let yhat = v.real_matrix(
        "yhat",
        (n, RULES),
        Some("V"),
        Role::Output,
        &format!(
            "Output centre yhat of joint {{i}}, rule {{j}} ({RULE_NUMBERING}), at the current \
             communication point [eqs. 20, 31, 35]"
        ),
    );
    let int_e = v.per_joint(
        "int_e",
        kinds,
        |kind| Some(units(kind)[2]),
        output,
        "Integral of the tracking error of joint {i}, int(e), as it stands at the current \
         communication point (state; no direct feedthrough) [eq. 14]",
    );
    let de = v.per_joint(
        "de",
        kinds,
        velocity,
        output,
        "Velocity error of joint {i}, e' = dq_ref - dq, from the measured velocity [eq. 15]",
    );
    // Decentralized (docs/MODEL.md §2): joint i's outputs see joint i's inputs only; int_e and
    // yhat are state and depend on no input.
    v.depends_elementwise(volts, &[q_ref, dq_ref, q, dq]);
    v.depends_elementwise(e, &[q_ref, q]);
    v.depends_elementwise(de, &[dq_ref, dq]);
    // At initialization: yhat = yhat0 and int(e) = 0, so v[i] = sat(yhat0[i,:]^T psi(x1, x2))
    // with x1 = e, x2 = e' + k1 e; P solves the Lyapunov equation of kp, kd and Q [eqs. 14-36].
    for i in 0..n {
        let mut knowns: Vec<VariableRef> = [q_ref, dq_ref, q, dq]
            .iter()
            .map(|s| s.at(i).into())
            .collect();
        knowns.extend(yhat0.slice(i * RULES, RULES).refs().map(VariableRef::from));
        knowns.extend([k1, sigma, v_max].map(VariableRef::from));
        v.initial_depends_on(volts.at(i), &knowns);
        for j in 0..RULES {
            v.initial_depends_on(yhat.at(i * RULES + j), &[yhat0.at(i * RULES + j).into()]);
        }
    }
    v.initial_depends_elementwise(e, &[q_ref, q], &[]);
    v.initial_depends_elementwise(de, &[dq_ref, dq], &[]);
    v.initial_depends_elementwise(int_e, &[], &[]);
    let lyapunov_knowns: Vec<VariableRef> = [kp, kd]
        .into_iter()
        .chain(weight_q)
        .map(VariableRef::from)
        .collect();
    for p in lyapunov_p {
        v.initial_depends_on(p, &lyapunov_knowns);
    }
    let layout = Layout {
        joints: n,
        kp,
        kd,
        k1,
        sigma,
        v_max,
        weight_q,
        alpha,
        yhat0,
        lyapunov_p,
        q_ref,
        dq_ref,
        q,
        dq,
        v: volts,
        e,
        yhat,
        int_e,
        de,
    };
    (layout, v)
}

impl Layout {
    /// The controller's parameters as the FMI values stand.
    fn params(&self, values: &Values) -> DafcParams {
        DafcParams {
            kp: values.real(self.kp),
            kd: values.real(self.kd),
            k1: values.real(self.k1),
            sigma: values.real(self.sigma),
            v_max: values.real(self.v_max),
            q: Symmetric2::new(
                values.real(self.weight_q[0]),
                values.real(self.weight_q[1]),
                values.real(self.weight_q[2]),
            ),
            joints: (0..self.joints)
                .map(|i| {
                    let mut yhat0 = [0.0; RULES];
                    yhat0.copy_from_slice(values.vector(self.yhat0.slice(RULES * i, RULES)));
                    DafcJointParams {
                        alpha: values.real(self.alpha.at(i)),
                        yhat0,
                    }
                })
                .collect(),
        }
    }

    /// Joint `i`'s inputs as the FMI values stand.
    fn inputs(&self, values: &Values, i: usize) -> DafcInputs {
        DafcInputs {
            q_ref: values.real(self.q_ref.at(i)),
            dq_ref: values.real(self.dq_ref.at(i)),
            q: values.real(self.q.at(i)),
            dq: values.real(self.dq.at(i)),
        }
    }
}

/// The `Dafc` FMU: the variable layout and, once initialized, the n joint controllers.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DafcFmu {
    layout: Layout,
    controller: Built<DafcFmu>,
}

// An FMU state keeps the gains the DAFC was built with and its ∫e, ŷ and inputs per joint;
// restoring solves (28) again from the gains (re-validating them) and sets ∫e and ŷ bit for bit.
fmi_export::rebuild_from_params_and_state!(
    DafcFmu,
    Dafc,
    (DafcParams, DafcState),
    ModelError::model
);

impl DafcFmu {
    /// Hands every joint's inputs, as the FMI values stand, to the controller.
    fn load_inputs(&mut self, values: &Values) -> Result<(), ModelError> {
        let controller = self.controller.get_mut()?;
        for i in 0..self.layout.joints {
            controller
                .set_inputs(i, self.layout.inputs(values, i))
                .map_err(ModelError::model)?;
        }
        Ok(())
    }

    /// Writes `v`, `e`, `yhat`, `int_e` and `de` from the controller's state and inputs.
    fn write_outputs(&self, values: &mut Values) -> Result<(), ModelError> {
        let l = &self.layout;
        let controller = self.controller.get()?;
        for i in 0..l.joints {
            let out = controller.output(i).map_err(ModelError::model)?;
            values.set_real(l.v.at(i), out.v);
            values.set_real(l.e.at(i), out.e);
            values.set_real(l.de.at(i), out.de);
            values.set_real(l.int_e.at(i), out.integral_error);
            values
                .vector_mut(l.yhat.slice(RULES * i, RULES))
                .copy_from_slice(&out.yhat);
        }
        Ok(())
    }
}

impl Model for DafcFmu {
    const MODEL_IDENTIFIER: &'static str = "Dafc";
    type Config = Vec<JointKind>;

    fn configure(resources: Option<&Path>) -> Result<Self::Config, ModelError> {
        Ok(RobotDescription::joint_kinds_from_resources(resources)?)
    }

    fn interface(kinds: &Self::Config) -> Interface {
        Interface {
            model_name: "Dafc".into(),
            description: format!(
                "Decentralized direct adaptive fuzzy controller (DAFC, section 3, eqs. (14)-(36)) \
                 for {} joints: one nine-rule voltage controller per joint",
                kinds.len()
            ),
            default_experiment: DefaultExperiment::PAPER,
            variables: declare(kinds).1,
        }
    }

    fmi_export::controller_model_state!();

    fn initialize(&mut self, values: &mut Values, _start_time: f64) -> Result<(), ModelError> {
        let l = &self.layout;
        let controller = Dafc::new(l.params(values)).map_err(ModelError::model)?;
        let p = controller.lyapunov_p();
        for (r, value) in l.lyapunov_p.iter().zip([p.m11, p.m12, p.m22]) {
            values.set_real(*r, value);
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
            .map_err(ModelError::model)?;
        self.write_outputs(values)
    }

    fn documentation(kinds: &Self::Config) -> Option<String> {
        Some(documentation(kinds.len()))
    }
}

/// The text of the FMU's `documentation/index.html`.
fn documentation(n: usize) -> String {
    let d = DafcParams::paper_defaults(n);
    let alpha = d
        .joints
        .iter()
        .map(|j| format!("{}", j.alpha))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "\
Dafc: the decentralized direct adaptive fuzzy controller (DAFC) of \"Decentralized Direct
Adaptive Fuzzy Control for Flexible-Joint Robots\", section 3, as fixed by the project's
docs/MODEL.md section 2. This FMU has {n} joints (from the robot description in resources/robot.toml).

One independent controller per joint i (decentralized: v[i] depends on joint i's inputs only):

  e  = q_ref - q,  e' = dq_ref - dq   (16); e' from the measured velocity, not a difference
  x1 = e + k1 int(e)                  (14)
  x2 = e' + k1 e                      (15)
  v  = sat_vmax( yhat^T psi(x1, x2) ) (20), Assumption 3 / (36)
  psi_l = mu_Al(x1) mu_Bl(x2) / sum_j mu_Aj(x1) mu_Bj(x2)            (21)
  yhat' = alpha (X^T P2) psi,  X = (x1, x2), P2 = second column of P  (31), (35)
  A^T P + P A = -Q,  A = [[0, 1], [-kp, -kd]]                        (28)

Membership functions (18) for both inputs: P the S-shaped quadratic spline from 0 at 0 to 1 at 1,
N its mirror, Z the Gaussian exp(-x^2 / (2 sigma^2)). Rule l = 3(a-1) + b for x1 in set a and x2
in set b, sets 1 = N, 2 = Z, 3 = P (l = 5 is the Z-Z rule): yhat[i,l], yhat0[i,l].

Outputs besides v: e[i] = q_ref - q, de[i] = dq_ref - dq (both direct feedthrough), the state
int_e[i] = int(e) and yhat[i,l] as they stand at the communication point.

P is solved in closed form from (28) at initialization and exposed as the calculated parameters
P[1,1], P[1,2], P[2,2]. kp, kd, k1, sigma, v_max and every alpha[i] must be positive and Q
positive definite; otherwise fmi2ExitInitializationMode fails with a message naming the
parameter.

Sampling (docs/MODEL.md section 2). At communication point t_k the outputs are a direct
function of the inputs set at t_k (direct feedthrough, declared in the model description):
v_k = sat(yhat_k^T psi(x1_k, x2_k)), with int(e) and yhat as they stand at t_k.
fmi2DoStep(t_k, h) then advances by forward Euler at the t_k values:
  int(e) <- int(e) + h e_k,   yhat <- yhat + h alpha (X_k^T P2) psi(x1_k, x2_k).
A master that sets the inputs, reads v and passes it to the plant before stepping both gets an
exact sample-and-hold loop with no added delay (the paper's T = 1 ms is the default step); a
master that exchanges values only between steps adds one step of delay.

Defaults (docs/MODEL.md section 2): kp = {kp}, kd = {kd}, k1 = {k1}, sigma = {sigma},
v_max = {v_max} V, Q = [[{q11}, {q12}], [{q12}, {q22}]], yhat0 = 0, alpha = ({alpha}).
The paper gives alpha = (200, 600, 500, 400) for its 4-joint SCARA; for any other joint count
every joint defaults to {fallback}, the smallest of the paper's gains (a placeholder to tune, not
a recommendation).

Units. kp is in 1/s^2, kd and k1 in 1/s (x2' + kd x2 + kp x1 = 0, eq. (24)). The paper's Q = I
adds numbers with different units (x1 in rad, x2 in rad/s), so Q, P, sigma and alpha have no
consistent SI unit: they are declared without one and are the numerical values for x1 in rad
(m), x2 in rad/s (m/s), v in V and t in s.
",
        kp = d.kp,
        kd = d.kd,
        k1 = d.k1,
        sigma = d.sigma,
        v_max = d.v_max,
        q11 = d.q.m11,
        q12 = d.q.m12,
        q22 = d.q.m22,
        fallback = controllers::dafc::FALLBACK_ALPHA,
    )
}

fmi_export::export_fmu!(DafcFmu);

#[cfg(test)]
mod tests;
