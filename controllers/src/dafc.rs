//! The decentralized direct adaptive fuzzy controller (DAFC) of the paper's section 3, as fixed by
//! docs/MODEL.md §2: one independent controller per joint, nine rules, a voltage output.
//!
//! Per joint, at communication point t_k with inputs q_ref, dq_ref, q, dq:
//!
//! ```text
//! e  = q_ref − q,  e' = dq_ref − dq                              (16), docs/MODEL.md §2
//! x1 = e + k1 ∫e                                                 (14)
//! x2 = e' + k1 e                                                 (15)
//! v  = sat_vmax( ŷᵀ ψ(x1, x2) )                                  (20), (36)
//! ```
//!
//! and a step of size h ([`Dafc::advance`]) integrates, by forward Euler at the t_k values,
//!
//! ```text
//! ∫e ← ∫e + h e_k
//! ŷ  ← ŷ + h α (Xᵀ P2) ψ(x1_k, x2_k),  X = (x1, x2)            (31), (35)
//! ```
//!
//! with P2 the second column of the solution P of AᵀP + PA = −Q (28), A = [[0, 1], [−kp, −kd]].
//!
//! The outputs ([`Dafc::output`]) are a pure function of the state (∫e, ŷ) and of the inputs last
//! set ([`Dafc::set_inputs`]); reading them never changes the state. This is the direct
//! feedthrough docs/MODEL.md §2 declares for the FMU. Nothing here allocates after [`Dafc::new`].

use serde::{Deserialize, Serialize};

use crate::joint::{self, JointInputs, JointState, JointStates};

mod error;
pub use error::Error;

/// Number of fuzzy rules (three sets for each of the two inputs), eq. (17).
pub const RULES: usize = 9;

/// Index (0-based, into ψ and ŷ) of the Z–Z rule, the paper's rule l = 5 (docs/MODEL.md §2).
pub const ZZ_RULE: usize = 4;

// ---------------------------------------------------------------------------------------------
// Membership functions, eq. (18)
// ---------------------------------------------------------------------------------------------

/// μ_P of eq. (18): the S-shaped quadratic spline rising from 0 at x = 0 to 1 at x = 1
/// (2x² on [0, 0.5], 1 − 2(x − 1)² on [0.5, 1]); 0 below, 1 above. NaN gives NaN.
pub fn mu_positive(x: f64) -> f64 {
    if x.is_nan() {
        f64::NAN
    } else if x <= 0.0 {
        0.0
    } else if x <= 0.5 {
        2.0 * x * x
    } else if x < 1.0 {
        let d = x - 1.0;
        1.0 - 2.0 * d * d
    } else {
        1.0
    }
}

/// μ_N of eq. (18): the mirror image of μ_P, μ_N(x) = μ_P(−x), falling from 1 at x = −1 to 0 at
/// x = 0.
pub fn mu_negative(x: f64) -> f64 {
    mu_positive(-x)
}

/// μ_Z of eq. (18): the Gaussian exp(−x² / (2σ²)); the paper uses σ = 0.3 (docs/MODEL.md §2).
pub fn mu_zero(x: f64, sigma: f64) -> f64 {
    libm::exp(-(x * x) / (2.0 * sigma * sigma))
}

/// The three memberships of one input, in the order of docs/MODEL.md §2's set numbers: `[N, Z, P]`
/// (set a = 1, 2, 3 is array index a − 1).
pub fn memberships(x: f64, sigma: f64) -> [f64; 3] {
    [mu_negative(x), mu_zero(x, sigma), mu_positive(x)]
}

/// The fuzzy basis functions ψ_l(x1, x2) of eq. (21), l = 1..9 at array index l − 1.
///
/// Rule l = 3(a − 1) + b has x1 in set a and x2 in set b, sets 1 = N, 2 = Z, 3 = P (docs/MODEL.md §2), so
/// index 4 ([`ZZ_RULE`]) is the Z–Z rule. Because the nine rules are the full grid of the two
/// inputs' sets, the denominator of (21) factorises:
/// Σ_l μ_Al(x1) μ_Bl(x2) = (Σ_a μ_a(x1)) (Σ_b μ_b(x2)), and each factor is positive for every
/// finite input (μ_Z > 0 on (−1, 1), μ_N or μ_P = 1 outside it).
pub fn psi(x1: f64, x2: f64, sigma: f64) -> [f64; RULES] {
    let a = memberships(x1, sigma);
    let b = memberships(x2, sigma);
    let sum_a = a[0] + a[1] + a[2];
    let sum_b = b[0] + b[1] + b[2];
    let mut psi = [0.0; RULES];
    for (ia, &ma) in a.iter().enumerate() {
        let wa = ma / sum_a;
        for (ib, &mb) in b.iter().enumerate() {
            psi[3 * ia + ib] = wa * (mb / sum_b);
        }
    }
    psi
}

// ---------------------------------------------------------------------------------------------
// Symmetric 2×2 matrices and the Lyapunov equation (28)
// ---------------------------------------------------------------------------------------------

/// A symmetric 2×2 matrix [[m11, m12], [m12, m22]]: the weight Q and the solution P of eq. (28).
/// FMI parameters `Q[1,1]`, `Q[1,2]`, `Q[2,2]` (docs/MODEL.md §7) map to `m11`, `m12`, `m22`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Symmetric2 {
    pub m11: f64,
    pub m12: f64,
    pub m22: f64,
}

impl Symmetric2 {
    /// The identity, docs/MODEL.md §2's default Q.
    pub const IDENTITY: Self = Self::new(1.0, 0.0, 1.0);

    /// [[m11, m12], [m12, m22]].
    pub const fn new(m11: f64, m12: f64, m22: f64) -> Self {
        Self { m11, m12, m22 }
    }

    /// From a full 2×2 matrix (row-major), which must be exactly symmetric.
    pub fn try_from_matrix(m: [[f64; 2]; 2]) -> Result<Self, Error> {
        if m[0][1] != m[1][0] {
            return Err(Error::QNotSymmetric {
                q12: m[0][1],
                q21: m[1][0],
            });
        }
        Ok(Self::new(m[0][0], m[0][1], m[1][1]))
    }

    /// The full matrix, row-major.
    pub const fn to_matrix(self) -> [[f64; 2]; 2] {
        [[self.m11, self.m12], [self.m12, self.m22]]
    }

    /// m11 m22 − m12².
    pub fn determinant(self) -> f64 {
        self.m11 * self.m22 - self.m12 * self.m12
    }

    /// Sylvester's criterion: all entries finite, m11 > 0 and the determinant > 0.
    pub fn is_positive_definite(self) -> bool {
        self.m11.is_finite()
            && self.m12.is_finite()
            && self.m22.is_finite()
            && self.m11 > 0.0
            && self.determinant() > 0.0
    }

    /// The second column (m12, m22): P2 of eq. (29)–(31) when this is P.
    pub const fn second_column(self) -> [f64; 2] {
        [self.m12, self.m22]
    }
}

/// Solves the Lyapunov equation (28), AᵀP + PA = −Q with A = [[0, 1], [−kp, −kd]], in closed
/// form.
///
/// Writing P = [[p11, p12], [p12, p22]], the three distinct entries of AᵀP + PA + Q = 0 are
///
/// ```text
/// (1,1):  −2 kp p12 + q11            = 0   ⇒  p12 = q11 / (2 kp)
/// (2,2):   2 p12 − 2 kd p22 + q22    = 0   ⇒  p22 = (q11/kp + q22) / (2 kd)
/// (1,2):   p11 − kd p12 − kp p22 + q12 = 0 ⇒  p11 = kp p22 + kd p12 − q12
/// ```
///
/// For kp, kd > 0, A is Hurwitz, so a positive definite Q gives a positive definite P; the check on
/// P still runs and catches a P that overflows or loses definiteness to rounding (extreme gains).
///
/// Errors: kp or kd not positive and finite; Q not positive definite; P not positive definite.
pub fn solve_lyapunov(kp: f64, kd: f64, q: Symmetric2) -> Result<Symmetric2, Error> {
    check_positive("kp", kp)?;
    check_positive("kd", kd)?;
    if !q.is_positive_definite() {
        return Err(Error::QNotPositiveDefinite {
            q11: q.m11,
            q12: q.m12,
            q22: q.m22,
        });
    }
    let p12 = q.m11 / (2.0 * kp);
    let p22 = (q.m11 / kp + q.m22) / (2.0 * kd);
    let p11 = kp * p22 + kd * p12 - q.m12;
    let p = Symmetric2::new(p11, p12, p22);
    if !p.is_positive_definite() {
        return Err(Error::PNotPositiveDefinite {
            p11,
            p12,
            p22,
            kp,
            kd,
        });
    }
    Ok(p)
}

fn check_positive(parameter: &'static str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::NotPositive { parameter, value })
    }
}

// ---------------------------------------------------------------------------------------------
// Linearisation about zero error (docs/MODEL.md §6)
// ---------------------------------------------------------------------------------------------

/// The DAFC linearised about zero error, as gains on e, ∫e and ∫∫e (docs/MODEL.md §6):
///
/// ```text
/// v = proportional · e + integral · ∫e + double_integral · ∫∫e
///   = α [ P22 e + (P12 + k1 P22) ∫e + k1 P12 ∫∫e ]
/// ```
///
/// i.e. the transfer function V(s)/E(s) = α (P22 s + P12)(s + k1) / s², with ŷ(0) contributing a
/// constant offset. See [`linearised_gains`] for the derivation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearisedGains {
    /// Gain on e: α P22.
    pub proportional: f64,
    /// Gain on ∫e: α (P12 + k1 P22).
    pub integral: f64,
    /// Gain on ∫∫e: α k1 P12.
    pub double_integral: f64,
}

/// The gains of the DAFC linearised about zero error (docs/MODEL.md §6), for adaptation gain `alpha`,
/// gain `k1` of (14)–(15) and the Lyapunov solution `p` of (28).
///
/// Derivation. ψ_l are even to second order at the origin: μ_P(x) = 2x² for small x > 0 (0 for
/// x < 0), μ_N likewise, μ_Z = 1 − x²/(2σ²) + …, so ψ5 = 1 + O(|X|²), ψ_l = O(|X|²) for l ≠ 5 and
/// ∇ψ_l(0) = 0 for every l. Hence, to first order in a perturbation about X = 0 and any ŷ*:
///
/// ```text
/// δv    = Σ_l ψ_l(0) δŷ_l + Σ_l ŷ*_l ∇ψ_l(0)·δX = δŷ5          (no direct feedthrough)
/// δŷ5'  = α (P12 x1 + P22 x2)                                   (31) with ψ5 = 1
///       = α [P22 e' + (P12 + k1 P22) e + k1 P12 ∫e]             by (14), (15)
/// δŷ_l' = 0 for l ≠ 5                                           (ψ_l(0) = 0)
/// ```
///
/// Integrating once (e' integrates to e) gives the gains above. The eight other centres are, at
/// first order, integrators with no input and no effect on v: they add eight zero eigenvalues
/// that neither input nor output sees. Saturation is inactive near zero error unless |ŷ*5| is at
/// v_max.
pub fn linearised_gains(alpha: f64, k1: f64, p: Symmetric2) -> LinearisedGains {
    LinearisedGains {
        proportional: alpha * p.m22,
        integral: alpha * (p.m12 + k1 * p.m22),
        double_integral: alpha * k1 * p.m12,
    }
}

/// The same linearisation as a state-space model, for a closed-loop analysis that has e' as a
/// measured signal (docs/MODEL.md §2: e' = dq_ref − dq, not a derivative of e):
///
/// ```text
/// z = (∫e, ŷ5),  w = (e, e')
/// z' = a z + b w,   v = c z + d w
/// a = [[0, 0], [α k1 P12, 0]],  b = [[1, 0], [α (P12 + k1 P22), α P22]],  c = [0, 1],  d = [0, 0]
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearisedStateSpace {
    pub a: [[f64; 2]; 2],
    pub b: [[f64; 2]; 2],
    pub c: [f64; 2],
    pub d: [f64; 2],
}

impl LinearisedStateSpace {
    /// The state-space form of the linearisation; see [`linearised_gains`] for the derivation.
    pub fn new(alpha: f64, k1: f64, p: Symmetric2) -> Self {
        Self {
            a: [[0.0, 0.0], [alpha * k1 * p.m12, 0.0]],
            b: [[1.0, 0.0], [alpha * (p.m12 + k1 * p.m22), alpha * p.m22]],
            c: [0.0, 1.0],
            d: [0.0, 0.0],
        }
    }

    /// The sampled controller exactly as [`Dafc::advance`] runs it (forward Euler at t_k):
    /// z_{k+1} = (I + h a) z_k + h b w_k, v_k = c z_k + d w_k. Returns (a_d, b_d); c and d are
    /// unchanged.
    pub fn forward_euler(&self, h: f64) -> ([[f64; 2]; 2], [[f64; 2]; 2]) {
        let [[a11, a12], [a21, a22]] = self.a;
        let [[b11, b12], [b21, b22]] = self.b;
        (
            [[1.0 + h * a11, h * a12], [h * a21, 1.0 + h * a22]],
            [[h * b11, h * b12], [h * b21, h * b22]],
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Per-joint parameters (docs/MODEL.md §2, §7: `alpha[i]`, `yhat0[i,l]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DafcJointParams {
    /// Adaptation gain α of (27) and (31); positive.
    pub alpha: f64,
    /// Initial output centres ŷ(0) of (35), rule l at index l − 1; default 0.
    pub yhat0: [f64; RULES],
}

impl DafcJointParams {
    /// A joint with adaptation gain `alpha` and ŷ(0) = 0.
    pub const fn new(alpha: f64) -> Self {
        Self {
            alpha,
            yhat0: [0.0; RULES],
        }
    }
}

/// Parameters of a [`Dafc`]: gains shared by all joints and one [`DafcJointParams`] per joint
/// (the number of joints n is `joints.len()`).
///
/// [`Default`] is the paper's Simulation 1 on the 4-joint SCARA (docs/MODEL.md §2): kp = kd = 1,
/// k1 = 0.4, σ = 0.3, v_max = 42 V, Q = I, α = (200, 600, 500, 400), ŷ(0) = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DafcParams {
    /// kp of (23)–(28); positive.
    pub kp: f64,
    /// k_d of (23)–(28); positive.
    pub kd: f64,
    /// k_1 of (14)–(15); positive.
    pub k1: f64,
    /// Width σ of the Gaussian μ_Z of (18); positive.
    pub sigma: f64,
    /// Voltage limit v_max of Assumption 3, (36), in V; positive.
    pub v_max: f64,
    /// Weight Q of the Lyapunov equation (28); symmetric positive definite.
    pub q: Symmetric2,
    /// One entry per joint.
    pub joints: Vec<DafcJointParams>,
}

/// α for every joint when the robot does not have four joints: the paper gives α only for its
/// 4-joint SCARA, (200, 600, 500, 400); for any other joint count each joint gets the smallest
/// of those, 200 (a placeholder to be tuned, docs/MODEL.md §6, not a recommendation).
pub const FALLBACK_ALPHA: f64 = 200.0;

/// The default adaptation gains α for `n` joints: the paper's (200, 600, 500, 400) for n = 4,
/// [`FALLBACK_ALPHA`] for every joint otherwise.
pub fn default_alpha(n: usize) -> Vec<f64> {
    if n == DafcParams::SCARA_ALPHA.len() {
        DafcParams::SCARA_ALPHA.to_vec()
    } else {
        vec![FALLBACK_ALPHA; n]
    }
}

impl DafcParams {
    /// The paper's adaptation gains for the SCARA's joints 1–4 (Simulation 1).
    pub const SCARA_ALPHA: [f64; 4] = [200.0, 600.0, 500.0, 400.0];

    /// The paper's Simulation 1 gains shared by every joint (docs/MODEL.md §2) with one joint per
    /// entry of `alphas` (ŷ(0) = 0): kp = kd = 1, k1 = 0.4, σ = 0.3, v_max = 42 V, Q = I. The one
    /// home of the DAFC's defaults.
    pub fn with_alphas(alphas: &[f64]) -> Self {
        Self {
            kp: 1.0,
            kd: 1.0,
            k1: 0.4,
            sigma: 0.3,
            v_max: 42.0,
            q: Symmetric2::IDENTITY,
            joints: alphas.iter().map(|&a| DafcJointParams::new(a)).collect(),
        }
    }

    /// The defaults for a robot of `n` joints: the shared gains of [`DafcParams::with_alphas`]
    /// and α from [`default_alpha`].
    pub fn paper_defaults(n: usize) -> Self {
        Self::with_alphas(&default_alpha(n))
    }

    /// Checks every parameter and solves (28); returns P.
    pub fn validate(&self) -> Result<Symmetric2, Error> {
        check_positive("kp", self.kp)?;
        check_positive("kd", self.kd)?;
        check_positive("k1", self.k1)?;
        check_positive("sigma", self.sigma)?;
        check_positive("v_max", self.v_max)?;
        if self.joints.is_empty() {
            return Err(Error::NoJoints);
        }
        for (joint, jp) in self.joints.iter().enumerate() {
            if !(jp.alpha.is_finite() && jp.alpha > 0.0) {
                return Err(Error::AdaptationGain {
                    joint,
                    value: jp.alpha,
                });
            }
            if let Some((rule, &value)) = jp.yhat0.iter().enumerate().find(|(_, y)| !y.is_finite())
            {
                return Err(Error::InitialCentre { joint, rule, value });
            }
        }
        solve_lyapunov(self.kp, self.kd, self.q)
    }
}

impl Default for DafcParams {
    fn default() -> Self {
        Self::paper_defaults(Self::SCARA_ALPHA.len())
    }
}

// ---------------------------------------------------------------------------------------------
// Inputs, outputs, state
// ---------------------------------------------------------------------------------------------

/// One joint's inputs (docs/MODEL.md §7: `q_ref[i]`, `dq_ref[i]`, `q[i]`, `dq[i]`), in rad or m and their
/// rates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DafcInputs {
    /// Desired position q_d.
    pub q_ref: f64,
    /// Desired velocity q_d'.
    pub dq_ref: f64,
    /// Measured joint position q.
    pub q: f64,
    /// Measured joint velocity q' (used for e' directly, docs/MODEL.md §2).
    pub dq: f64,
}

impl JointInputs for DafcInputs {
    fn named(&self) -> impl IntoIterator<Item = (&'static str, f64)> {
        [
            ("q_ref", self.q_ref),
            ("dq_ref", self.dq_ref),
            ("q", self.q),
            ("dq", self.dq),
        ]
    }
}

/// One joint's outputs at the current communication point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DafcOutput {
    /// Motor voltage v = sat_vmax(ŷᵀψ), (20) and (36), in V (FMI `v[i]`).
    pub v: f64,
    /// Tracking error e = q_ref − q, (16) (FMI `e[i]`).
    pub e: f64,
    /// Velocity error e' = dq_ref − dq, from the measured velocity (FMI `de[i]`).
    pub de: f64,
    /// ∫e as it stands at this communication point, the state of (14) (FMI `int_e[i]`).
    pub integral_error: f64,
    /// Fuzzy input x1 = e + k1 ∫e, (14).
    pub x1: f64,
    /// Fuzzy input x2 = e' + k1 e, (15).
    pub x2: f64,
    /// Output centres ŷ as they stand (FMI `yhat[i,l]`).
    pub yhat: [f64; RULES],
}

/// One joint's saved state: the two integrated quantities and the inputs last set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DafcJointState {
    /// ∫e of (14).
    pub integral_error: f64,
    /// ŷ of (20), (35).
    pub yhat: [f64; RULES],
    /// The inputs as last set.
    pub inputs: DafcInputs,
}

impl JointState for DafcJointState {
    type Params = DafcJointParams;
    type Inputs = DafcInputs;

    /// ∫e = 0, ŷ = ŷ(0), inputs 0.
    fn initial(params: &DafcJointParams) -> Self {
        Self {
            integral_error: 0.0,
            yhat: params.yhat0,
            inputs: DafcInputs::default(),
        }
    }

    fn inputs(&self) -> &DafcInputs {
        &self.inputs
    }

    fn set_inputs(&mut self, inputs: DafcInputs) {
        self.inputs = inputs;
    }

    /// `int_e` (∫e) and `yhat[l]`, the FMI names of the outputs that show them.
    fn integrated(&self) -> impl IntoIterator<Item = (&'static str, Option<usize>, f64)> {
        let yhat = self.yhat.iter().enumerate();
        std::iter::once(("int_e", None, self.integral_error))
            .chain(yhat.map(|(l, &y)| ("yhat", Some(l + 1), y)))
    }
}

/// Everything an FMU must save to restore a [`Dafc`] bit for bit (`fmi2GetFMUstate`): per joint
/// ∫e, ŷ and the inputs last set. Parameters are not part of it.
pub type DafcState = JointStates<DafcJointState>;

// ---------------------------------------------------------------------------------------------
// The controller
// ---------------------------------------------------------------------------------------------

/// n independent DAFCs, one per joint (docs/MODEL.md §2), sharing kp, kd, k1, σ, v_max and Q.
#[derive(Clone, Debug, PartialEq)]
pub struct Dafc {
    pub(crate) params: DafcParams,
    /// P of (28).
    pub(crate) p: Symmetric2,
    pub(crate) state: DafcState,
}

/// (e, e', x1, x2) of (16), (14), (15) from a joint's state and inputs.
fn fuzzy_inputs(k1: f64, js: &DafcJointState) -> (f64, f64, f64, f64) {
    let u = &js.inputs;
    let e = u.q_ref - u.q; // (16)
    let de = u.dq_ref - u.dq; // docs/MODEL.md §2: measured velocity
    let x1 = e + k1 * js.integral_error; // (14)
    let x2 = de + k1 * e; // (15)
    (e, de, x1, x2)
}

impl Dafc {
    /// Validates `params`, solves (28) and sets ∫e = 0, ŷ = ŷ(0) and all inputs to 0.
    pub fn new(params: DafcParams) -> Result<Self, Error> {
        let p = params.validate()?;
        let state = DafcState::new(&params.joints);
        Ok(Self { params, p, state })
    }

    /// Number of joints n.
    pub fn n_joints(&self) -> usize {
        self.state.n_joints()
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &DafcParams {
        &self.params
    }

    /// P, the solution of (28).
    pub fn lyapunov_p(&self) -> Symmetric2 {
        self.p
    }

    /// Sets joint `joint`'s inputs for the current communication point. Does not change ∫e or ŷ.
    pub fn set_inputs(&mut self, joint: usize, inputs: DafcInputs) -> Result<(), Error> {
        Ok(self.state.set_inputs(joint, inputs)?)
    }

    /// Joint `joint`'s inputs as last set.
    pub fn inputs(&self, joint: usize) -> Result<DafcInputs, Error> {
        Ok(self.joint_state(joint)?.inputs)
    }

    /// Joint `joint`'s state.
    pub fn joint_state(&self, joint: usize) -> Result<&DafcJointState, Error> {
        Ok(self.state.joint(joint)?)
    }

    /// Joint `joint`'s outputs from the current state and inputs; changes nothing.
    pub fn output(&self, joint: usize) -> Result<DafcOutput, Error> {
        let js = self.joint_state(joint)?;
        let (e, de, x1, x2) = fuzzy_inputs(self.params.k1, js);
        let psi = psi(x1, x2, self.params.sigma);
        // (20): v = ŷᵀψ, then Assumption 3 / (36): |v| ≤ v_max.
        let v: f64 = js.yhat.iter().zip(psi.iter()).map(|(y, p)| y * p).sum();
        Ok(DafcOutput {
            v: v.clamp(-self.params.v_max, self.params.v_max),
            e,
            de,
            integral_error: js.integral_error,
            x1,
            x2,
            yhat: js.yhat,
        })
    }

    /// Advances every joint from t_k to t_k + h by forward Euler at the t_k values (docs/MODEL.md §2):
    /// ∫e ← ∫e + h e_k and ŷ ← ŷ + h α (Xᵀ P2) ψ(x1_k, x2_k), (31)/(35), with the inputs as last
    /// set. Fails, changing nothing, if h is not positive and finite.
    pub fn advance(&mut self, h: f64) -> Result<(), Error> {
        joint::check_step(h)?;
        let [p12, p22] = self.p.second_column();
        let sigma = self.params.sigma;
        for (js, jp) in self.state.joints_mut().iter_mut().zip(&self.params.joints) {
            let (e, _, x1, x2) = fuzzy_inputs(self.params.k1, js);
            let psi = psi(x1, x2, sigma);
            // (31): ŷ' = α (Xᵀ P2) ψ
            let rate = jp.alpha * (x1 * p12 + x2 * p22);
            for (y, p) in js.yhat.iter_mut().zip(psi.iter()) {
                *y += h * rate * p;
            }
            js.integral_error += h * e;
        }
        Ok(())
    }

    /// A controller built from `params` and set to a saved `state` (an FMU state being
    /// restored): [`Dafc::new`] then [`Dafc::restore`].
    pub fn restored(params: DafcParams, state: &DafcState) -> Result<Self, Error> {
        let mut controller = Self::new(params)?;
        controller.restore(state)?;
        Ok(controller)
    }

    /// The state to save (`fmi2GetFMUstate`).
    pub fn state(&self) -> &DafcState {
        &self.state
    }

    /// Restores a saved state (`fmi2SetFMUstate`), bit for bit; no allocation. `state` must have
    /// this controller's number of joints and only finite inputs, ∫e and ŷ.
    pub fn restore(&mut self, state: &DafcState) -> Result<(), Error> {
        Ok(self.state.restore(state)?)
    }

    /// Back to the initial state: ∫e = 0, ŷ = ŷ(0), inputs 0 (`fmi2Reset`).
    pub fn reset(&mut self) {
        self.state.reset(&self.params.joints);
    }

    /// Joint `joint`'s controller linearised about zero error, as gains on e, ∫e, ∫∫e
    /// (see [`linearised_gains`]).
    pub fn linearised_gains(&self, joint: usize) -> Result<LinearisedGains, Error> {
        let alpha = self.joint_alpha(joint)?;
        Ok(linearised_gains(alpha, self.params.k1, self.p))
    }

    /// Joint `joint`'s controller linearised about zero error, in state-space form
    /// (see [`LinearisedStateSpace`]).
    pub fn linearised_state_space(&self, joint: usize) -> Result<LinearisedStateSpace, Error> {
        let alpha = self.joint_alpha(joint)?;
        Ok(LinearisedStateSpace::new(alpha, self.params.k1, self.p))
    }

    fn joint_alpha(&self, joint: usize) -> Result<f64, Error> {
        self.state.joint(joint)?;
        Ok(self.params.joints[joint].alpha)
    }
}

#[cfg(test)]
mod tests;
