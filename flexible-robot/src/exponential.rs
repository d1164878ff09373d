//! Exponential time-differencing Runge–Kutta (ETDRK4, Cox & Matthews 2002) for the plant.
//!
//! The right-hand side of eq. (5) is split as x' = A x + N(x), with A block-diagonal: one
//! 5×5 block per joint i on (q_i, q_i', θm_i, θm_i', Ia_i) holding eqs. (1)–(4) of that joint
//! alone, with the link's inertia replaced by the constant 1/c_i:
//!
//! ```text
//! q''  = c_i K (r θm − q)                              (1), D⁻¹ → c_i
//! θm'' = (Km Ia − B θm' − r K (r θm − q)) / J          (2)+(4), exact
//! Ia'  = (−R Ia − Kb θm') / L                          (3) without v − φ, exact
//! ```
//!
//! so N has two non-zero entries per joint: N_q' = q'' − c_i τs_i (all coupling between
//! joints, C q', g, and the difference D⁻¹ − c) and N_Ia = (v − φ)/L (held constant).
//! c_i is (D⁻¹)_ii at the start of the communication step, rounded to a relative grid
//! (fine for joints whose link-on-spring mode is fast at this step, coarse for slow ones),
//! so that the φ-functions of each block are recomputed only when the rounded value or the
//! step changes. The rounding is a deterministic function of the state, so a cache hit gives
//! exactly the coefficients a recomputation would: restored plants replay bit for bit.
//!
//! With this A, the stiff parts — the SCARA's 4176 rad/s joint-4 mode including its coupling
//! to the rotor, and the −1350 s⁻¹ armature poles (SPEC §1) — are integrated exactly, and
//! the step is set by how smooth N is. Any A gives the same f; the choice only moves error.
//!
//! Nothing here allocates after [`ExponentialRk4::new`].

use nalgebra::linalg::balancing::{balance_parlett_reinsch, unbalance};
use nalgebra::{DVector, SMatrix, SVector};

use crate::Robot;

type Matrix5 = SMatrix<f64, 5, 5>;
type Vector5 = SVector<f64, 5>;

/// Index of each function in a joint's coefficient set.
const E_HALF: usize = 0; // e^{hA/2}
const PHI1_HALF: usize = 1; // h/2 φ1(hA/2)
const E_FULL: usize = 2; // e^{hA}
const W_N0: usize = 3; // h (φ1 − 3φ2 + 4φ3)(hA)
const W_NAB: usize = 4; // h (φ2 − 2φ3)(hA)   (applied to 2 (N_a + N_b))
const W_NC: usize = 5; // h (4φ3 − φ2)(hA)

/// Joints whose link-on-spring mode has ω h above this (h: communication step) are "fast":
/// c_i is rounded to a relative grid of 2^-FINE_GRID_BITS (spacing 2.4e-7; on the SCARA the
/// joint-4 value then changes a handful of times in 15 s). The slow ones (ω h ≤ 0.05, whose
/// c varies by O(1) with the configuration but whose blocks hardly need to be exact) use a
/// grid of 2^-COARSE_GRID_BITS (4 %), so their coefficients are seldom recomputed.
const FAST_MODE_THRESHOLD: f64 = 0.05;
const FINE_GRID_BITS: i32 = 22;
const COARSE_GRID_BITS: i32 = 4;

/// e^Z, φ1(Z), φ2(Z), φ3(Z) with φ_k(Z) = Σ_j Z^j/(j+k)!: Taylor series of degree 16 on
/// Z/2^s with ‖Z/2^s‖₁ ≤ 1/2, then s doublings e(2Z) = e(Z)², φ1(2Z) = (e + I) φ1 / 2,
/// φ2(2Z) = (φ1² + 2 φ2)/4, φ3(2Z) = (φ1 φ2 + φ2 + 2 φ3)/8 (Skaflestad & Wright 2009).
fn phi_functions(z: &Matrix5) -> [Matrix5; 4] {
    // Balance first (exact power-of-two diagonal similarity; φ(D⁻¹ZD) = D⁻¹ φ(Z) D): the
    // blocks mix entries from 1e-4 to 1e4, and balancing keeps rounding relative to each
    // entry instead of to the largest one.
    if !z.iter().all(|x| x.is_finite()) {
        // Balancing (nalgebra's Parlett-Reinsch loop) and scaling never end on an infinite or
        // NaN matrix (absurd constants): the result is NaN, which the integrator reports.
        return [Matrix5::from_element(f64::NAN); 4];
    }
    let mut balanced = *z;
    let scaling = balance_parlett_reinsch(&mut balanced);
    let mut phi = phi_functions_balanced(&balanced);
    for phi_k in &mut phi {
        unbalance(phi_k, &scaling);
    }
    phi
}

fn phi_functions_balanced(z: &Matrix5) -> [Matrix5; 4] {
    let norm = z.abs().row_sum().max();
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = z / 2f64.powi(squarings);
    // φ3 = Σ_{j=0}^{16} Z^j/(j+3)! by Horner, then φ_k = I/k! + Z φ_{k+1} down to φ0 = e^Z.
    let mut phi3 = Matrix5::zeros();
    for j in (0..=16).rev() {
        phi3 = scaled * phi3;
        for d in 0..5 {
            phi3[(d, d)] += INVERSE_FACTORIAL[j + 3];
        }
    }
    let lower = |next: &Matrix5, k: usize| {
        let mut phi = scaled * next;
        for d in 0..5 {
            phi[(d, d)] += INVERSE_FACTORIAL[k];
        }
        phi
    };
    let phi2 = lower(&phi3, 2);
    let phi1 = lower(&phi2, 1);
    let e = lower(&phi1, 0);
    let mut phi = [e, phi1, phi2, phi3];
    for _ in 0..squarings {
        phi = double(&phi);
    }
    phi
}

/// [e, φ1, φ2, φ3](2Z) from [e, φ1, φ2, φ3](Z).
fn double(phi: &[Matrix5; 4]) -> [Matrix5; 4] {
    let [e, p1, p2, p3] = phi;
    [
        e * e,
        (e + Matrix5::identity()) * p1 * 0.5,
        (p1 * p1 + p2 * 2.0) * 0.25,
        (p1 * p2 + p2 + p3 * 2.0) * 0.125,
    ]
}

/// 1/k! for k = 0..23.
const INVERSE_FACTORIAL: [f64; 24] = {
    let mut t = [1.0; 24];
    let mut k = 1;
    while k < 24 {
        t[k] = t[k - 1] / k as f64;
        k += 1;
    }
    t
};

/// Rounds c > 0 to the relative grid 2^(m / 2^bits), m integer.
fn round_to_grid(c: f64, bits: i32) -> f64 {
    let scale = 2f64.powi(bits);
    ((c.log2() * scale).round() / scale).exp2()
}

/// One joint's constants of the linear block (everything but c).
#[derive(Debug, Clone, Copy)]
struct JointConstants {
    k: f64,
    r: f64,
    j: f64,
    b: f64,
    l: f64,
    res: f64,
    kb: f64,
    km: f64,
}

impl JointConstants {
    /// A_i(c) on (q, q', θm, θm', Ia).
    fn generator(&self, c: f64) -> Matrix5 {
        let Self {
            k,
            r,
            j,
            b,
            l,
            res,
            kb,
            km,
        } = *self;
        #[rustfmt::skip]
        let a = Matrix5::new(
            0.0, 1.0, 0.0, 0.0, 0.0,
            -c * k, 0.0, c * k * r, 0.0, 0.0,
            0.0, 0.0, 0.0, 1.0, 0.0,
            r * k / j, 0.0, -r * r * k / j, -b / j, km / j,
            0.0, 0.0, 0.0, -kb / l, -res / l,
        );
        a
    }
}

/// A joint's cached coefficients and the (rounded c, dt) they were computed for.
#[derive(Debug, Clone)]
struct JointCoefficients {
    c: f64,
    dt: f64,
    functions: [Matrix5; 6],
}

/// Precomputed ETDRK4 coefficients and scratch for one robot.
#[derive(Debug, Clone)]
pub(crate) struct ExponentialRk4 {
    n: usize,
    constants: Vec<JointConstants>,
    coefficients: Vec<JointCoefficients>,
    /// Number of coefficient recomputations (diagnostics for the benchmarks).
    recomputations: u64,
    /// Stage values (5n each).
    a: DVector<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
    /// Non-zero parts of N at the four stages: the q' entries (n each) ...
    nq: [DVector<f64>; 4],
    /// ... and the Ia entries (n each).
    ni: DVector<f64>,
    /// Scratch for the stage combination 2 N(b) − N(x) and 2 (N(a) + N(b)).
    combo: DVector<f64>,
}

impl ExponentialRk4 {
    pub(crate) fn new(robot: &Robot) -> Self {
        let n = robot.joint_count();
        let m = &robot.motors;
        let constants = (0..n)
            .map(|i| JointConstants {
                k: m.joint_stiffness[i],
                r: m.gear_ratio[i],
                j: m.rotor_inertia[i],
                b: m.rotor_damping[i],
                l: m.armature_inductance[i],
                res: m.armature_resistance[i],
                kb: m.back_emf_constant[i],
                km: m.torque_constant[i],
            })
            .collect();
        let empty = JointCoefficients {
            c: f64::NAN,
            dt: f64::NAN,
            functions: [Matrix5::zeros(); 6],
        };
        Self {
            n,
            constants,
            coefficients: vec![empty; n],
            recomputations: 0,
            a: DVector::zeros(5 * n),
            b: DVector::zeros(5 * n),
            c: DVector::zeros(5 * n),
            nq: std::array::from_fn(|_| DVector::zeros(n)),
            ni: DVector::zeros(n),
            combo: DVector::zeros(n),
        }
    }

    /// How many times block coefficients were (re)computed.
    pub(crate) fn recomputations(&self) -> u64 {
        self.recomputations
    }

    /// Chooses c_i from (D⁻¹)_ii at the start of a communication step of length
    /// `communication_step` and makes the coefficients for internal step dt current
    /// (recomputing only what changed).
    pub(crate) fn prepare(
        &mut self,
        inverse_mass_diagonal: &[f64],
        communication_step: f64,
        dt: f64,
    ) {
        for i in 0..self.n {
            let constants = self.constants[i];
            let c_exact = inverse_mass_diagonal[i];
            let omega_h = (c_exact * constants.k).sqrt() * communication_step;
            let bits = if omega_h > FAST_MODE_THRESHOLD {
                FINE_GRID_BITS
            } else {
                COARSE_GRID_BITS
            };
            let c = round_to_grid(c_exact, bits);
            let cached = &mut self.coefficients[i];
            if cached.c.to_bits() == c.to_bits() && cached.dt.to_bits() == dt.to_bits() {
                continue;
            }
            let generator = constants.generator(c);
            let half = phi_functions(&(generator * (0.5 * dt)));
            let [e_half, phi1_half, _, _] = half;
            let [e, phi1, phi2, phi3] = double(&half);
            cached.functions = [
                e_half,
                phi1_half * (0.5 * dt),
                e,
                (phi1 - phi2 * 3.0 + phi3 * 4.0) * dt,
                (phi2 - phi3 * 2.0) * dt,
                (phi3 * 4.0 - phi2) * dt,
            ];
            cached.c = c;
            cached.dt = dt;
            self.recomputations += 1;
        }
    }

    /// out = F x (F = function `which` of every block), x and out 5n long.
    fn apply_full(&self, which: usize, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let y = Vector5::new(x[i], x[n + i], x[2 * n + i], x[3 * n + i], x[4 * n + i]);
            let r = self.coefficients[i].functions[which] * y;
            for (k, value) in r.iter().enumerate() {
                out[k * n + i] = *value;
            }
        }
    }

    /// out += F N for a sparse N given by its q' entries `nq` and Ia entries `ni`.
    fn apply_sparse(&self, which: usize, nq: &[f64], ni: &[f64], out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let f = &self.coefficients[i].functions[which];
            for k in 0..5 {
                out[k * n + i] += f[(k, 1)] * nq[i] + f[(k, 4)] * ni[i];
            }
        }
    }

    /// The q' entries of N: q'' − c_i τs_i, with q'' from `ddq` and τs from x.
    fn remainder(&self, x: &[f64], ddq: &[f64], nq: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let k = &self.constants[i];
            let spring = k.k * (k.r * x[2 * n + i] - x[i]);
            nq[i] = ddq[i] - self.coefficients[i].c * spring;
        }
    }

    /// One ETDRK4 step (Cox & Matthews 2002, eqs. (26)–(29)) from x in place, with the dt
    /// given to [`prepare`](Self::prepare). `ddq(x, out)` writes q'' of eq. (1) at x; v and φ
    /// are the held inputs.
    pub(crate) fn step<E>(
        &mut self,
        x: &mut [f64],
        v: &[f64],
        phi: &[f64],
        mut ddq: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    ) -> Result<(), E> {
        let n = self.n;
        // N_Ia = (v − φ)/L, constant over the step.
        for i in 0..n {
            self.ni[i] = (v[i] - phi[i]) / self.constants[i].l;
        }
        let mut a = std::mem::replace(&mut self.a, DVector::zeros(0));
        let mut b = std::mem::replace(&mut self.b, DVector::zeros(0));
        let mut c = std::mem::replace(&mut self.c, DVector::zeros(0));
        let mut nq = std::mem::replace(&mut self.nq, std::array::from_fn(|_| DVector::zeros(0)));
        let mut combo = std::mem::replace(&mut self.combo, DVector::zeros(0));
        let ni = std::mem::replace(&mut self.ni, DVector::zeros(0));
        let result = (|| {
            let (a, b, c) = (a.as_mut_slice(), b.as_mut_slice(), c.as_mut_slice());
            let [n0, na, nb, nc] = &mut nq;
            let (n0, na, nb, nc) = (
                n0.as_mut_slice(),
                na.as_mut_slice(),
                nb.as_mut_slice(),
                nc.as_mut_slice(),
            );
            let combo = combo.as_mut_slice();
            let ni = ni.as_slice();
            // N(x_n). `combo` receives q'' first.
            ddq(x, combo)?;
            self.remainder(x, combo, n0);
            // a = e^{hA/2} x + h/2 φ1(hA/2) N(x_n); b starts from the same e^{hA/2} x.
            self.apply_full(E_HALF, x, a);
            b.copy_from_slice(a);
            self.apply_sparse(PHI1_HALF, n0, ni, a);
            ddq(a, combo)?;
            self.remainder(a, combo, na);
            // b = e^{hA/2} x + h/2 φ1(hA/2) N(a).
            self.apply_sparse(PHI1_HALF, na, ni, b);
            ddq(b, combo)?;
            self.remainder(b, combo, nb);
            // c = e^{hA/2} a + h/2 φ1(hA/2) (2 N(b) − N(x_n)); N_Ia is constant, so its
            // combination 2 N_Ia − N_Ia is N_Ia again.
            for i in 0..n {
                combo[i] = 2.0 * nb[i] - n0[i];
            }
            self.apply_full(E_HALF, a, c);
            self.apply_sparse(PHI1_HALF, combo, ni, c);
            ddq(c, combo)?;
            self.remainder(c, combo, nc);
            // x_{n+1} = e^{hA} x + h[(φ1 − 3φ2 + 4φ3) N0 + 2(φ2 − 2φ3)(Na + Nb) + (4φ3 − φ2) Nc]
            // (for the constant N_Ia the weights sum to h φ1(hA), as they must).
            self.apply_full(E_FULL, x, a);
            self.apply_sparse(W_N0, n0, ni, a);
            for i in 0..n {
                combo[i] = 2.0 * (na[i] + nb[i]);
            }
            // 2 (N_a + N_b) in the Ia entries is 4 N_Ia.
            self.apply_sparse_scaled(W_NAB, combo, ni, 4.0, a);
            self.apply_sparse(W_NC, nc, ni, a);
            x.copy_from_slice(a);
            Ok(())
        })();
        self.a = a;
        self.b = b;
        self.c = c;
        self.nq = nq;
        self.combo = combo;
        self.ni = ni;
        result
    }

    /// out += F N with N's Ia entries scaled by `ni_scale`.
    fn apply_sparse_scaled(
        &self,
        which: usize,
        nq: &[f64],
        ni: &[f64],
        ni_scale: f64,
        out: &mut [f64],
    ) {
        let n = self.n;
        for i in 0..n {
            let f = &self.coefficients[i].functions[which];
            let nii = ni_scale * ni[i];
            for k in 0..5 {
                out[k * n + i] += f[(k, 1)] * nq[i] + f[(k, 4)] * nii;
            }
        }
    }
}
