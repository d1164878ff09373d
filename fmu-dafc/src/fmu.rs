//! The DAFC as an FMI 2.0 co-simulation FMU (model identifier `Dafc`, SPEC.md §2 and §7): the
//! variable table, and the mapping between FMI values and the [`Dafc`] controller. All the
//! controller's mathematics lives in [`crate::controller`]; this file only moves numbers.
//!
//! The joint count and the joint kinds (units rad or m) come from the robot description in the
//! FMU's resources (the paper's SCARA by default).

use std::path::Path;

use flexible_robot::{JointKind, RobotDescription};
use fmi_export::{
    Built, DefaultExperiment, Interface, Model, ModelError, RealRef, RealVector, Rebuild, Role,
    Values, Variables,
};
use serde::{Deserialize, Serialize};

use crate::controller::{
    Dafc, DafcInputs, DafcJointParams, DafcParams, DafcState, RULES, Symmetric2,
};

/// α for every joint when the robot does not have four joints: the paper gives α only for its
/// 4-joint SCARA, (200, 600, 500, 400); for any other joint count each joint gets the smallest
/// of those, 200 (a placeholder to be tuned, SPEC §6, not a recommendation).
pub const FALLBACK_ALPHA: f64 = 200.0;

/// The default adaptation gains α for `n` joints: the paper's (200, 600, 500, 400) for n = 4
/// (SPEC §2), [`FALLBACK_ALPHA`] for every joint otherwise.
pub fn default_alpha(n: usize) -> Vec<f64> {
    if n == DafcParams::SCARA_ALPHA.len() {
        DafcParams::SCARA_ALPHA.to_vec()
    } else {
        vec![FALLBACK_ALPHA; n]
    }
}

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
    q11: RealRef,
    q12: RealRef,
    q22: RealRef,
    alpha: RealVector,
    yhat0: RealVector,
    p11: RealRef,
    p12: RealRef,
    p22: RealRef,
    q_ref: RealVector,
    dq_ref: RealVector,
    q: RealVector,
    dq: RealVector,
    v: RealVector,
    e: RealVector,
    yhat: RealVector,
}

/// Units of position and velocity for a joint kind.
fn units(kind: JointKind) -> [&'static str; 2] {
    match kind {
        JointKind::Revolute => ["rad", "rad/s"],
        JointKind::Prismatic => ["m", "m/s"],
    }
}

/// Declares `name[i,l]` for joints i = 1..n and rules l = 1..9, in V, row-major.
fn per_rule(v: &mut Variables, n: usize, name: &str, role: Role, what: &str) -> RealVector {
    let mut first = None;
    for i in 1..=n {
        for l in 1..=RULES {
            let r = v.real(
                &format!("{name}[{i},{l}]"),
                Some("V"),
                role,
                &format!(
                    "{what} (joint {i}, rule l = {l}; l = 3(a-1) + b for x1 in set a, x2 in set b, \
                     sets 1 = N, 2 = Z, 3 = P)"
                ),
            );
            first.get_or_insert(r);
        }
    }
    RealVector {
        first: first.expect("a robot has at least one joint"),
        len: n * RULES,
    }
}

fn position(kind: JointKind) -> Option<&'static str> {
    Some(units(kind)[0])
}

fn velocity(kind: JointKind) -> Option<&'static str> {
    Some(units(kind)[1])
}

fn declare(kinds: &[JointKind]) -> (Layout, Variables) {
    let n = kinds.len();
    let mut v = Variables::new();
    let kp = v.real(
        "kp",
        Some("1/s2"),
        Role::Parameter(1.0),
        "k_p of (23)-(28): x2' + kd x2 + kp x1 = 0 is the ideal tracking dynamics (24); positive",
    );
    let kd = v.real(
        "kd",
        Some("1/s"),
        Role::Parameter(1.0),
        "k_d of (23)-(28); positive",
    );
    let k1 = v.real(
        "k1",
        Some("1/s"),
        Role::Parameter(0.4),
        "k_1 of (14)-(15): x1 = e + k1 int(e), x2 = e' + k1 e; positive",
    );
    let sigma = v.real(
        "sigma",
        None,
        Role::Parameter(0.3),
        "Width of the Gaussian Z set of (18), for x1 and x2 as numbers in SI units; positive",
    );
    let v_max = v.real(
        "v_max",
        Some("V"),
        Role::Parameter(42.0),
        "Voltage limit of Assumption 3, (36): v is saturated to [-v_max, v_max]; positive",
    );
    let q11 = v.real(
        "Q[1,1]",
        None,
        Role::Parameter(1.0),
        "Q[1,1] of the Lyapunov equation (28) A^T P + P A = -Q; Q must be positive definite",
    );
    let q12 = v.real(
        "Q[1,2]",
        None,
        Role::Parameter(0.0),
        "Q[1,2] = Q[2,1] of the Lyapunov equation (28)",
    );
    let q22 = v.real(
        "Q[2,2]",
        None,
        Role::Parameter(1.0),
        "Q[2,2] of the Lyapunov equation (28)",
    );
    let alphas = default_alpha(n);
    let alpha = v.per_joint(
        "alpha",
        kinds,
        |_| None,
        |i| Role::Parameter(alphas[i]),
        "Adaptation gain alpha of yhat' = alpha (X^T P2) psi, (31); positive. Numerical value for \
         x1 in rad (m), x2 in rad/s (m/s), yhat in V, t in s and P from (28) with Q as pure \
         numbers, so no unit is declared",
    );
    let yhat0 = per_rule(
        &mut v,
        n,
        "yhat0",
        Role::Parameter(0.0),
        "Initial output centre yhat(0) of (35)",
    );
    let p11 = v.calculated_parameter(
        "P[1,1]",
        None,
        "P[1,1] of the solution of (28) A^T P + P A = -Q, A = [[0, 1], [-kp, -kd]]",
    );
    let p12 = v.calculated_parameter(
        "P[1,2]",
        None,
        "P[1,2] = P[2,1] of the solution of (28); (P[1,2], P[2,2]) is P2 of (29)-(31)",
    );
    let p22 = v.calculated_parameter("P[2,2]", None, "P[2,2] of the solution of (28)");
    let input = |_| Role::Input(0.0);
    let q_ref = v.per_joint("q_ref", kinds, position, input, "Desired position q_d");
    let dq_ref = v.per_joint("dq_ref", kinds, velocity, input, "Desired velocity q_d'");
    let q = v.per_joint("q", kinds, position, input, "Measured position q");
    let dq = v.per_joint(
        "dq",
        kinds,
        velocity,
        input,
        "Measured velocity q'; e' = dq_ref - dq (SPEC 2)",
    );
    let output = |_| Role::Output;
    let volts = v.per_joint(
        "v",
        kinds,
        |_| Some("V"),
        output,
        "Motor voltage v = sat(yhat^T psi(x1, x2)), (20), (21), (36)",
    );
    let e = v.per_joint(
        "e",
        kinds,
        position,
        output,
        "Tracking error e = q_ref - q, (16)",
    );
    let yhat = per_rule(
        &mut v,
        n,
        "yhat",
        Role::Output,
        "Output centre yhat of (20) at the current communication point, adapted by (31), (35)",
    );
    // Decentralized (SPEC §2): joint i's voltage sees joint i's four inputs only.
    v.depends_elementwise(volts, &[q_ref, dq_ref, q, dq]);
    v.depends_elementwise(e, &[q_ref, q]);
    let layout = Layout {
        joints: n,
        kp,
        kd,
        k1,
        sigma,
        v_max,
        q11,
        q12,
        q22,
        alpha,
        yhat0,
        p11,
        p12,
        p22,
        q_ref,
        dq_ref,
        q,
        dq,
        v: volts,
        e,
        yhat,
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
                values.real(self.q11),
                values.real(self.q12),
                values.real(self.q22),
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

/// The `Dafc` FMU: the variable layout and, once initialized, the controller.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DafcFmu {
    layout: Layout,
    controller: Built<DafcFmu>,
}

/// An FMU state stores the controller as the parameters it was built with and its state;
/// restoring rebuilds it (re-validating the parameters) and restores the state bit for bit.
impl Rebuild for DafcFmu {
    type Part = Dafc;
    type Saved = (DafcParams, DafcState);

    fn save(controller: &Dafc) -> Self::Saved {
        (controller.params().clone(), controller.state().clone())
    }

    fn rebuild((params, state): Self::Saved) -> Result<Dafc, ModelError> {
        let mut controller = Dafc::new(params).map_err(ModelError::model)?;
        controller.restore(&state).map_err(ModelError::model)?;
        Ok(controller)
    }
}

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

    /// Writes `v`, `e` and `yhat` from the controller's state and inputs.
    fn write_outputs(&self, values: &mut Values) -> Result<(), ModelError> {
        let l = &self.layout;
        let controller = self.controller.get()?;
        for i in 0..l.joints {
            let out = controller.output(i).map_err(ModelError::model)?;
            values.set_real(l.v.at(i), out.v);
            values.set_real(l.e.at(i), out.e);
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
        let robot = RobotDescription::from_resources(resources)?;
        Ok(robot.joints.iter().map(|j| j.kind).collect())
    }

    fn interface(kinds: &Self::Config) -> Interface {
        Interface {
            model_name: "Dafc".into(),
            description: format!(
                "Decentralized direct adaptive fuzzy controller (DAFC, section 3, eqs. (14)-(36)) \
                 for {} joints: one nine-rule voltage controller per joint",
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

    fn new(kinds: &Self::Config) -> Self {
        DafcFmu {
            layout: declare(kinds).0,
            controller: Built::none(),
        }
    }

    fn initialize(&mut self, values: &mut Values, _start_time: f64) -> Result<(), ModelError> {
        let l = &self.layout;
        let controller = Dafc::new(l.params(values)).map_err(ModelError::model)?;
        let p = controller.lyapunov_p();
        values.set_real(l.p11, p.m11);
        values.set_real(l.p12, p.m12);
        values.set_real(l.p22, p.m22);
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
    let alpha = default_alpha(n)
        .iter()
        .map(|a| format!("{a}"))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "\
Dafc: the decentralized direct adaptive fuzzy controller (DAFC) of \"Decentralized Direct
Adaptive Fuzzy Control for Flexible-Joint Robots\", section 3, as fixed by the project's SPEC.md
section 2. This FMU has {n} joints (from the robot description in resources/robot.toml).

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

P is solved in closed form from (28) at initialization and exposed as the calculated parameters
P[1,1], P[1,2], P[2,2]. kp, kd, k1, sigma, v_max and every alpha[i] must be positive and Q
positive definite; otherwise fmi2ExitInitializationMode fails with a message naming the
parameter.

Sampling (SPEC section 2). At communication point t_k the outputs are a direct function of the
inputs set at t_k (direct feedthrough, declared in the model description):
v_k = sat(yhat_k^T psi(x1_k, x2_k)), with int(e) and yhat as they stand at t_k.
fmi2DoStep(t_k, h) then advances by forward Euler at the t_k values:
  int(e) <- int(e) + h e_k,   yhat <- yhat + h alpha (X_k^T P2) psi(x1_k, x2_k).
A master that sets the inputs, reads v and passes it to the plant before stepping both gets an
exact sample-and-hold loop with no added delay (the paper's T = 1 ms is the default step); a
master that exchanges values only between steps adds one step of delay.

Defaults (SPEC section 2): kp = kd = 1, k1 = 0.4, sigma = 0.3, v_max = 42 V, Q = I, yhat0 = 0,
alpha = ({alpha}). The paper gives alpha = (200, 600, 500, 400) for its 4-joint SCARA; for any
other joint count every joint defaults to 200, the smallest of the paper's gains (a placeholder
to tune, not a recommendation).

Units. kp is in 1/s^2, kd and k1 in 1/s (x2' + kd x2 + kp x1 = 0, eq. (24)). The paper's Q = I
adds numbers with different units (x1 in rad, x2 in rad/s), so Q, P, sigma and alpha have no
consistent SI unit: they are declared without one and are the numerical values for x1 in rad
(m), x2 in rad/s (m/s), v in V and t in s.
"
    )
}

fmi_export::export_fmu!(DafcFmu);

#[cfg(test)]
mod tests;
