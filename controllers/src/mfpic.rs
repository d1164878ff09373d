//! The modified fuzzy PI controller (MFPIC) of the paper's Simulation 2, in the interpretation
//! fixed by docs/MODEL.md §4.
//!
//! **This is the project's interpretation, not the paper's text.** The paper cites Tang, Chen and
//! Lu (2001) and states only: two inputs (tracking error and its derivative), three membership
//! functions per input, six rules, a PI structure with an automatic output gain, feedback of joint
//! position and velocity, motor position and torque, and Table 4 (ki, kp). docs/MODEL.md §4 fills in the
//! rest as follows, and this module implements exactly that, one independent controller per joint:
//!
//! ```text
//! e = q_ref − q,  e' = dq_ref − dq,  E = e / s_e,  R = e' / s_r
//! F_E = bank(E),  F_R = bank(R)                                  two three-rule banks (6 rules)
//! G_k = G0 (β + (1 − β) min(|E_k|, 1))                           automatic gain
//! u_{k+1} = u_k + h G_k (kp s_r F_R + ki s_e F_E),  u_0 = τ_d0 (default 0)
//! τ_d = u                                                        desired joint torque
//! τ_m* = r (τ_d + k_τ (τ_d − τ_s))                               inner torque loop
//! v = sat_umax( R τ_m* / Km + Kb θm' )
//! ```
//!
//! Each bank is "IF x is N THEN F = −1; IF x is Z THEN F = 0; IF x is P THEN F = +1" with
//! singleton consequents and weighted-average defuzzification,
//! F = (−μ_N + 0·μ_Z + μ_P) / (μ_N + μ_Z + μ_P). The triangular sets, as this project defines them
//! (docs/MODEL.md §4 says only "Z = triangle(−1, 0, 1), N and P the shoulders"):
//!
//! - μ_Z(x) = max(0, 1 − |x|): the triangle with feet at −1 and +1 and apex at 0;
//! - μ_N(x) = 1 for x ≤ −1, falling linearly to 0 at x = 0, 0 for x ≥ 0, i.e. clamp(−x, 0, 1);
//! - μ_P(x) = μ_N(−x) = clamp(x, 0, 1), its mirror.
//!
//! The three sum to 1 everywhere, so F = clamp(x, −1, 1): the bank is linear on [−1, 1] and
//! saturates outside. With s_e = s_r = 1 (the default) the banks therefore saturate at
//! |e| = 1 rad (m) and |e'| = 1 rad/s (m/s), and |du/dt| ≤ G0 (kp s_r + ki s_e).
//!
//! Sampling (docs/MODEL.md §4, like the DAFC): at communication point t_k the outputs come from the state
//! u_k and the inputs set at t_k (τ_d,k = u_k; v_k from τ_d,k, τ_s,k and θm'_k, so v has direct
//! feedthrough from those inputs), and [`Mfpic::advance`] then updates u with E_k, R_k. Reading
//! the outputs never changes the state; nothing allocates after [`Mfpic::new`].

use serde::{Deserialize, Serialize};

use crate::joint::{self, JointInputs, JointState, JointStates};

mod error;
pub use error::Error;

// ---------------------------------------------------------------------------------------------
// Rule banks
// ---------------------------------------------------------------------------------------------

/// μ_N: 1 for x ≤ −1, linear down to 0 at x = 0, 0 for x ≥ 0 (this project's shoulder, docs/MODEL.md §4).
pub fn triangle_negative(x: f64) -> f64 {
    (-x).clamp(0.0, 1.0)
}

/// μ_Z: triangle(−1, 0, 1) = max(0, 1 − |x|) (docs/MODEL.md §4). NaN gives NaN.
pub fn triangle_zero(x: f64) -> f64 {
    if x.is_nan() {
        f64::NAN
    } else {
        (1.0 - x.abs()).max(0.0)
    }
}

/// μ_P: the mirror of μ_N, 0 for x ≤ 0, linear up to 1 at x = 1, 1 for x ≥ 1 (docs/MODEL.md §4).
pub fn triangle_positive(x: f64) -> f64 {
    x.clamp(0.0, 1.0)
}

/// One three-rule bank (docs/MODEL.md §4): IF x is N/Z/P THEN F = −1/0/+1, singleton consequents,
/// weighted-average defuzzification. Equals clamp(x, −1, 1) for this project's sets.
pub fn rule_bank(x: f64) -> f64 {
    let (n, z, p) = (triangle_negative(x), triangle_zero(x), triangle_positive(x));
    (-n + 0.0 * z + p) / (n + z + p)
}

/// The automatic output gain G = G0 (β + (1 − β) min(|E|, 1)) of docs/MODEL.md §4.
pub fn automatic_gain(g0: f64, beta: f64, scaled_error: f64) -> f64 {
    g0 * (beta + (1.0 - beta) * scaled_error.abs().min(1.0))
}

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// One joint's MFPIC constants (docs/MODEL.md §4). Every joint has its own controller and its own copy of
/// every constant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MfpicJointParams {
    /// Integral gain ki (Table 4); non-negative.
    pub ki: f64,
    /// Proportional gain kp (Table 4); non-negative.
    pub kp: f64,
    /// Error scaling s_e, E = e / s_e; positive. Default 1.
    pub s_e: f64,
    /// Error-rate scaling s_r, R = e' / s_r; positive. Default 1.
    pub s_r: f64,
    /// Automatic-gain level G0; positive. Default 1.
    pub g0: f64,
    /// Automatic-gain floor β, G ∈ [G0 β, G0]; in [0, 1]. Default 0.5.
    pub beta: f64,
    /// Inner torque-loop gain k_τ; non-negative. Default 1.
    pub k_tau: f64,
    /// Gear ratio r (docs/MODEL.md §1); positive. Default 0.01.
    pub r: f64,
    /// Armature resistance R in Ω (docs/MODEL.md §1); positive. Default 1.6.
    pub resistance: f64,
    /// Torque constant Km in N m/A (docs/MODEL.md §1); positive. Default 0.26.
    pub km: f64,
    /// Back-emf constant Kb in V s/rad (docs/MODEL.md §1); non-negative. Default 0.26.
    pub kb: f64,
    /// Voltage limit v_max in V (Table 3); positive. Default 42.
    pub v_max: f64,
    /// Initial torque command u_0 = τ_d(0) in N m (N); finite. docs/MODEL.md §4: 0.
    pub tau_d0: f64,
}

impl MfpicJointParams {
    /// A joint with Table 4 gains `ki`, `kp` and docs/MODEL.md §1/§4 defaults for everything else.
    pub const fn new(ki: f64, kp: f64) -> Self {
        Self {
            ki,
            kp,
            s_e: 1.0,
            s_r: 1.0,
            g0: 1.0,
            beta: 0.5,
            k_tau: 1.0,
            r: 0.01,
            resistance: 1.6,
            km: 0.26,
            kb: 0.26,
            v_max: 42.0,
            tau_d0: 0.0,
        }
    }

    /// The bound on |dτ_d/dt|: each bank is at most 1 in magnitude and G ≤ G0, so
    /// |u'| ≤ G0 (kp s_r + ki s_e), whatever the error (FMI `tau_d_rate_max[i]`).
    pub fn torque_rate_bound(&self) -> f64 {
        self.g0 * (self.kp * self.s_r + self.ki * self.s_e)
    }

    fn validate(&self, joint: usize) -> Result<(), Error> {
        const POSITIVE: &str = "positive and finite";
        const NON_NEGATIVE: &str = "non-negative and finite";
        let checks: [(&'static str, f64, &'static str, bool); 13] = [
            ("ki", self.ki, NON_NEGATIVE, self.ki >= 0.0),
            ("kp", self.kp, NON_NEGATIVE, self.kp >= 0.0),
            ("s_e", self.s_e, POSITIVE, self.s_e > 0.0),
            ("s_r", self.s_r, POSITIVE, self.s_r > 0.0),
            ("G0", self.g0, POSITIVE, self.g0 > 0.0),
            (
                "beta",
                self.beta,
                "in [0, 1]",
                (0.0..=1.0).contains(&self.beta),
            ),
            ("k_tau", self.k_tau, NON_NEGATIVE, self.k_tau >= 0.0),
            ("r", self.r, POSITIVE, self.r > 0.0),
            ("R", self.resistance, POSITIVE, self.resistance > 0.0),
            ("Km", self.km, POSITIVE, self.km > 0.0),
            ("Kb", self.kb, NON_NEGATIVE, self.kb >= 0.0),
            ("v_max", self.v_max, POSITIVE, self.v_max > 0.0),
            ("tau_d0", self.tau_d0, "finite", true),
        ];
        for (parameter, value, requirement, ok) in checks {
            if !(ok && value.is_finite()) {
                return Err(Error::InvalidParameter {
                    parameter,
                    joint,
                    value,
                    requirement,
                });
            }
        }
        Ok(())
    }
}

/// Parameters of an [`Mfpic`]: one [`MfpicJointParams`] per joint (n = `joints.len()`).
///
/// [`Default`] is the paper's Simulation 2 on the 4-joint SCARA: Table 4
/// ki = (1.5, 1.5, 0.02, 0.04), kp = (0.5, 0.25, 0.4, 0.05), and docs/MODEL.md §1/§4 defaults
/// (r 0.01, R 1.6 Ω, Km 0.26 N m/A, Kb 0.26 V s/rad, v_max 42 V, G0 1, β 0.5, s_e = s_r = 1,
/// k_τ 1, τ_d0 0) for every joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MfpicParams {
    /// One entry per joint.
    pub joints: Vec<MfpicJointParams>,
}

/// (ki, kp) for every joint when the robot does not have four joints: Table 4 gives gains
/// only for the paper's 4-joint SCARA; any other robot gets Table 4's joint-1 gains on every
/// joint (a placeholder to tune, not a recommendation).
pub const FALLBACK_GAINS: (f64, f64) = (1.5, 0.5);

/// The default (ki, kp) of `n` joints: Table 4 for n = 4, [`FALLBACK_GAINS`] otherwise.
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

impl MfpicParams {
    /// The defaults for a robot of `n` joints: (ki, kp) from [`default_gains`], every other
    /// constant that of [`MfpicJointParams::new`]. The one home of the MFPIC's defaults.
    pub fn defaults(n: usize) -> Self {
        let (ki, kp): (Vec<f64>, Vec<f64>) = default_gains(n).into_iter().unzip();
        Self::with_gains(&ki, &kp)
    }

    /// Table 4's integral gains ki for the SCARA's joints 1–4.
    pub const SCARA_K_I: [f64; 4] = [1.5, 1.5, 0.02, 0.04];
    /// Table 4's proportional gains kp for the SCARA's joints 1–4.
    pub const SCARA_K_P: [f64; 4] = [0.5, 0.25, 0.4, 0.05];

    /// One joint per (ki, kp) pair, every other constant at its default.
    pub fn with_gains(ki: &[f64], kp: &[f64]) -> Self {
        Self {
            joints: ki
                .iter()
                .zip(kp)
                .map(|(&ki, &kp)| MfpicJointParams::new(ki, kp))
                .collect(),
        }
    }

    /// Checks every constant.
    pub fn validate(&self) -> Result<(), Error> {
        if self.joints.is_empty() {
            return Err(Error::NoJoints);
        }
        self.joints
            .iter()
            .enumerate()
            .try_for_each(|(joint, jp)| jp.validate(joint))
    }
}

impl Default for MfpicParams {
    fn default() -> Self {
        Self::defaults(Self::SCARA_K_I.len())
    }
}

// ---------------------------------------------------------------------------------------------
// Inputs, outputs, state
// ---------------------------------------------------------------------------------------------

/// One joint's inputs (docs/MODEL.md §7: `q_ref[i]`, `dq_ref[i]`, `q[i]`, `dq[i]`, `tau_s[i]`,
/// `dtheta_m[i]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MfpicInputs {
    /// Desired position q_d.
    pub q_ref: f64,
    /// Desired velocity q_d'.
    pub dq_ref: f64,
    /// Measured joint position q.
    pub q: f64,
    /// Measured joint velocity q'.
    pub dq: f64,
    /// Measured spring torque τ_s = K (r θm − q), N m (N).
    pub tau_s: f64,
    /// Measured rotor velocity θm', rad/s.
    pub dtheta_m: f64,
}

impl JointInputs for MfpicInputs {
    fn named(&self) -> impl IntoIterator<Item = (&'static str, f64)> {
        [
            ("q_ref", self.q_ref),
            ("dq_ref", self.dq_ref),
            ("q", self.q),
            ("dq", self.dq),
            ("tau_s", self.tau_s),
            ("dtheta_m", self.dtheta_m),
        ]
    }
}

/// One joint's outputs at the current communication point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MfpicOutput {
    /// Motor voltage v = sat(R τ_m*/Km + Kb θm') in V (FMI `v[i]`).
    pub v: f64,
    /// Desired joint torque τ_d = u_k in N m (N) (FMI `tau_d[i]`).
    pub tau_d: f64,
    /// Motor torque command τ_m* = r (τ_d + k_τ (τ_d − τ_s)) in N m.
    pub tau_m_command: f64,
    /// Tracking error e = q_ref − q.
    pub e: f64,
}

/// One joint's saved state: u (= τ_d) and the inputs last set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MfpicJointState {
    /// The incremental PI's output u = τ_d.
    pub tau_d: f64,
    /// The inputs as last set.
    pub inputs: MfpicInputs,
}

impl JointState for MfpicJointState {
    type Params = MfpicJointParams;
    type Inputs = MfpicInputs;

    /// u = τ_d0, inputs 0.
    fn initial(params: &MfpicJointParams) -> Self {
        Self {
            tau_d: params.tau_d0,
            inputs: MfpicInputs::default(),
        }
    }

    fn inputs(&self) -> &MfpicInputs {
        &self.inputs
    }

    fn set_inputs(&mut self, inputs: MfpicInputs) {
        self.inputs = inputs;
    }

    /// `tau_d` (u), the FMI name of the output that shows it.
    fn integrated(&self) -> impl IntoIterator<Item = (&'static str, Option<usize>, f64)> {
        [("tau_d", None, self.tau_d)]
    }
}

/// Everything an FMU must save to restore an [`Mfpic`] bit for bit (`fmi2GetFMUstate`): per
/// joint u and the inputs last set. Parameters are not part of it.
pub type MfpicState = JointStates<MfpicJointState>;

// ---------------------------------------------------------------------------------------------
// The controller
// ---------------------------------------------------------------------------------------------

/// n independent MFPICs, one per joint (docs/MODEL.md §4).
#[derive(Clone, Debug, PartialEq)]
pub struct Mfpic {
    pub(crate) params: MfpicParams,
    pub(crate) state: MfpicState,
}

impl Mfpic {
    /// Validates `params` and sets u = τ_d0 and all inputs to 0.
    pub fn new(params: MfpicParams) -> Result<Self, Error> {
        params.validate()?;
        let state = MfpicState::new(&params.joints);
        Ok(Self { params, state })
    }

    /// Number of joints n.
    pub fn n_joints(&self) -> usize {
        self.state.n_joints()
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &MfpicParams {
        &self.params
    }

    /// Sets joint `joint`'s inputs for the current communication point. Does not change u.
    pub fn set_inputs(&mut self, joint: usize, inputs: MfpicInputs) -> Result<(), Error> {
        Ok(self.state.set_inputs(joint, inputs)?)
    }

    /// Joint `joint`'s inputs as last set.
    pub fn inputs(&self, joint: usize) -> Result<MfpicInputs, Error> {
        Ok(self.joint_state(joint)?.inputs)
    }

    /// Joint `joint`'s state.
    pub fn joint_state(&self, joint: usize) -> Result<&MfpicJointState, Error> {
        Ok(self.state.joint(joint)?)
    }

    /// Joint `joint`'s outputs from u_k and the current inputs; changes nothing.
    pub fn output(&self, joint: usize) -> Result<MfpicOutput, Error> {
        let js = self.joint_state(joint)?;
        let jp = &self.params.joints[joint];
        let u = &js.inputs;
        let tau_d = js.tau_d;
        // Inner torque loop, docs/MODEL.md §4.
        let tau_m_command = jp.r * (tau_d + jp.k_tau * (tau_d - u.tau_s));
        let v = jp.resistance * tau_m_command / jp.km + jp.kb * u.dtheta_m;
        Ok(MfpicOutput {
            v: v.clamp(-jp.v_max, jp.v_max),
            tau_d,
            tau_m_command,
            e: u.q_ref - u.q,
        })
    }

    /// du/dt of the incremental fuzzy PI, G (kp s_r F_R + ki s_e F_E), for one joint's inputs.
    fn torque_rate(jp: &MfpicJointParams, u: &MfpicInputs) -> f64 {
        let big_e = (u.q_ref - u.q) / jp.s_e; // E = e / s_e
        let big_r = (u.dq_ref - u.dq) / jp.s_r; // R = e' / s_r
        let gain = automatic_gain(jp.g0, jp.beta, big_e);
        gain * (jp.kp * jp.s_r * rule_bank(big_r) + jp.ki * jp.s_e * rule_bank(big_e))
    }

    /// Advances every joint from t_k to t_k + h (docs/MODEL.md §4):
    /// u_{k+1} = u_k + h G_k (kp s_r F_R + ki s_e F_E) with E_k, R_k from the inputs as last set.
    /// Fails, changing nothing, if h is not positive and finite.
    pub fn advance(&mut self, h: f64) -> Result<(), Error> {
        joint::check_step(h)?;
        for (js, jp) in self.state.joints_mut().iter_mut().zip(&self.params.joints) {
            js.tau_d += h * Self::torque_rate(jp, &js.inputs);
        }
        Ok(())
    }

    /// A controller built from `params` and set to a saved `state` (an FMU state being
    /// restored): [`Mfpic::new`] then [`Mfpic::restore`].
    pub fn restored(params: MfpicParams, state: &MfpicState) -> Result<Self, Error> {
        let mut controller = Self::new(params)?;
        controller.restore(state)?;
        Ok(controller)
    }

    /// The state to save (`fmi2GetFMUstate`).
    pub fn state(&self) -> &MfpicState {
        &self.state
    }

    /// Restores a saved state (`fmi2SetFMUstate`), bit for bit; no allocation. `state` must have
    /// this controller's number of joints and only finite inputs and u.
    pub fn restore(&mut self, state: &MfpicState) -> Result<(), Error> {
        Ok(self.state.restore(state)?)
    }

    /// Back to the initial state: u = τ_d0, inputs 0 (`fmi2Reset`).
    pub fn reset(&mut self) {
        self.state.reset(&self.params.joints);
    }
}

#[cfg(test)]
mod tests;
