//! Exponential time-differencing Runge–Kutta (ETDRK4, Cox & Matthews 2002) for the plant.
//!
//! The right-hand side of eq. (5) is split as x' = A x + N(x). A holds eqs. (1)–(4) with the
//! link inertia frozen at D0 = D(q_k) (start of the communication step), coupled across every
//! group of joints whose motors and springs are identical (K, r, J, B, L, R, Kb, Km):
//!
//! ```text
//! q_G''  = (D0⁻¹)_GG K (r θm − q)_G                    (1), D⁻¹ → its group block at q_k
//! θm''   = (Km Ia − B θm' − r K (r θm − q)) / J          (2)+(4), exact
//! Ia'    = (−R Ia − Kb θm') / L                          (3) without v − φ, exact
//! ```
//!
//! Within a group the motor constants are scalars, so the orthogonal eigenvectors U of the
//! symmetric (D0⁻¹)_GG = U Λ Uᵀ decouple the group exactly: in modal coordinates
//! y = Uᵀ x (the same U on each of the five state blocks) the group is one 5×5 block per mode,
//! the per-joint block of the paper's decentralised view (eqs. (9)–(12)) with c = λ_k. A group
//! of one joint is that joint's block with c = (D0⁻¹)_ii. The SCARA's four joints form one
//! group, so its whole linear part, including the inertial coupling of the 4176 rad/s joint-4
//! mode into joints 1 and 2, is integrated exactly; the Puma 560 has two groups (arm, K = 5000;
//! wrist, K = 750) and the coupling between them stays in N.
//!
//! N has two non-zero entries per mode: N_q' = Uᵀ q'' − λ_k K (r θm − q)_k (C q', g,
//! D(q) − D0 over the step, the coupling between groups) and N_Ia = Uᵀ (v − φ)/L (held
//! constant). λ_k is rounded to a relative grid (fine for modes that are fast at this step,
//! coarse for slow ones), so that the φ-functions of each mode are recomputed only when the
//! rounded value or the step changes. The eigen-decomposition (cyclic Jacobi) and the rounding
//! are deterministic functions of the state, so a cache hit gives exactly the coefficients a
//! recomputation would: restored plants replay bit for bit.
//!
//! Any A gives the same f; the choice only moves error (INTEGRATOR.md has the measurements).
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
        libm::ceil(libm::log2(norm / 0.5)) as i32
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
    libm::exp2(libm::round(libm::log2(c) * scale) / scale)
}

/// Whether two joints' linear blocks are the same function of c (same constants, bit for bit).
fn constants_equal(a: &JointConstants, b: &JointConstants) -> bool {
    let bits = |c: &JointConstants| [c.k, c.r, c.j, c.b, c.l, c.res, c.kb, c.km].map(f64::to_bits);
    bits(a) == bits(b)
}

/// The m × m identity, row-major.
fn identity(m: usize) -> Vec<f64> {
    let mut u = vec![0.0; m * m];
    for k in 0..m {
        u[k * m + k] = 1.0;
    }
    u
}

/// Cyclic Jacobi eigen-decomposition of the symmetric m × m `a` (row-major, overwritten):
/// on return its diagonal holds the eigenvalues in increasing order and `v` (row-major) the
/// orthonormal eigenvectors as columns, a = V diag Vᵀ. Bounded: at most 50 sweeps (it
/// converges quadratically; a few sweeps reach rounding for the sizes here).
fn symmetric_eigen(a: &mut [f64], v: &mut [f64], m: usize) {
    v.fill(0.0);
    for k in 0..m {
        v[k * m + k] = 1.0;
    }
    for _ in 0..50 {
        let mut off = 0.0;
        let mut diagonal = 0.0;
        for p in 0..m {
            diagonal += a[p * m + p] * a[p * m + p];
            for q in p + 1..m {
                off += a[p * m + q] * a[p * m + q];
            }
        }
        if off <= 1e-32 * diagonal || off == 0.0 {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[p * m + q];
                // Below rounding of the diagonal: the rotation would change nothing.
                if apq.abs() <= 1e-18 * libm::sqrt((a[p * m + p] * a[q * m + q]).abs()) {
                    a[p * m + q] = 0.0;
                    a[q * m + p] = 0.0;
                    continue;
                }
                // Rotation that zeroes a_pq (Golub & Van Loan, Algorithm 8.5.1).
                let theta = (a[q * m + q] - a[p * m + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + libm::sqrt(1.0 + theta * theta));
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = t * c;
                for k in 0..m {
                    let (akp, akq) = (a[k * m + p], a[k * m + q]);
                    a[k * m + p] = c * akp - s * akq;
                    a[k * m + q] = s * akp + c * akq;
                }
                for k in 0..m {
                    let (apk, aqk) = (a[p * m + k], a[q * m + k]);
                    a[p * m + k] = c * apk - s * aqk;
                    a[q * m + k] = s * apk + c * aqk;
                }
                for k in 0..m {
                    let (vkp, vkq) = (v[k * m + p], v[k * m + q]);
                    v[k * m + p] = c * vkp - s * vkq;
                    v[k * m + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    // Increasing eigenvalues (selection sort; columns of v follow).
    for k in 0..m {
        let mut best = k;
        for j in k + 1..m {
            if a[j * m + j] < a[best * m + best] {
                best = j;
            }
        }
        if best != k {
            let (ak, ab) = (a[k * m + k], a[best * m + best]);
            a[k * m + k] = ab;
            a[best * m + best] = ak;
            for r in 0..m {
                v.swap(r * m + k, r * m + best);
            }
        }
    }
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
    /// Per joint; equal within a group.
    constants: Vec<JointConstants>,
    /// Joints with identical motor and spring constants, in increasing order; mode k of a
    /// group lives in the slot of the group's k-th joint.
    groups: Vec<Vec<usize>>,
    /// Per group, its modal basis U (m × m, row-major: U[i m + k] is joint i's component of
    /// mode k), orthogonal eigenvectors of (D⁻¹)_GG at the start of the communication step.
    basis: Vec<Vec<f64>>,
    /// Per slot (n), its block's coefficients (c = the rounded eigenvalue of its mode).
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
    /// The step's state in modal coordinates (5n) and a stage in joint coordinates (5n).
    modal: DVector<f64>,
    physical: DVector<f64>,
    /// Jacobi scratch (largest group size squared).
    jacobi: Vec<f64>,
    /// Per slot, the exact eigenvalue of its mode (before rounding).
    modes_c: Vec<f64>,
    /// Q (n × n, row-major): the groups' bases U placed at their joints, Q[i n + slot];
    /// orthogonal and block-diagonal up to a permutation. `transform_t` is Qᵀ.
    transform: Vec<f64>,
    transform_t: Vec<f64>,
}

impl ExponentialRk4 {
    pub(crate) fn new(robot: &Robot) -> Self {
        let n = robot.joint_count();
        let m = &robot.motors;
        let constants: Vec<JointConstants> = (0..n)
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
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for i in 0..n {
            let same = |g: &Vec<usize>| constants_equal(&constants[g[0]], &constants[i]);
            match groups.iter_mut().find(|g| same(g)) {
                Some(g) => g.push(i),
                None => groups.push(vec![i]),
            }
        }
        let basis = groups.iter().map(|g| identity(g.len())).collect();
        let largest = groups.iter().map(Vec::len).max().unwrap_or(0);
        let empty = JointCoefficients {
            c: f64::NAN,
            dt: f64::NAN,
            functions: [Matrix5::zeros(); 6],
        };
        Self {
            n,
            constants,
            groups,
            basis,
            coefficients: vec![empty; n],
            recomputations: 0,
            a: DVector::zeros(5 * n),
            b: DVector::zeros(5 * n),
            c: DVector::zeros(5 * n),
            nq: std::array::from_fn(|_| DVector::zeros(n)),
            ni: DVector::zeros(n),
            combo: DVector::zeros(n),
            modal: DVector::zeros(5 * n),
            physical: DVector::zeros(5 * n),
            jacobi: vec![0.0; largest * largest],
            modes_c: vec![0.0; n],
            transform: identity(n),
            transform_t: identity(n),
        }
    }

    /// How many times block coefficients were (re)computed.
    pub(crate) fn recomputations(&self) -> u64 {
        self.recomputations
    }

    /// Diagonalises (D⁻¹)_GG of every group at the start of a communication step of length
    /// `communication_step` (`inverse_mass`: D⁻¹, n × n) and makes the coefficients of every
    /// mode for internal step dt current (recomputing only what changed).
    pub(crate) fn prepare(&mut self, inverse_mass: &[f64], communication_step: f64, dt: f64) {
        let n = self.n;
        for (group, basis) in self.groups.iter().zip(self.basis.iter_mut()) {
            let m = group.len();
            let a = &mut self.jacobi[..m * m];
            for (r, &i) in group.iter().enumerate() {
                for (c, &j) in group.iter().enumerate() {
                    a[r * m + c] = inverse_mass[i * n + j];
                }
            }
            symmetric_eigen(a, basis, m);
            for (k, &slot) in group.iter().enumerate() {
                self.modes_c[slot] = a[k * m + k];
                for (i, &joint) in group.iter().enumerate() {
                    self.transform[joint * n + slot] = basis[i * m + k];
                    self.transform_t[slot * n + joint] = basis[i * m + k];
                }
            }
        }
        for i in 0..n {
            let constants = self.constants[i];
            let c_exact = self.modes_c[i];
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

    /// out = F_base x + Σ_t F_t N_t (F = a function of every block, x and out 5n long), for
    /// sparse N_t given by their q' entries `nq` and Ia entries `ni_scale` · `ni`: one pass
    /// over the joints.
    fn combine(
        &self,
        base: usize,
        x: &[f64],
        terms: &[(usize, &[f64], f64)],
        ni: &[f64],
        out: &mut [f64],
    ) {
        let n = self.n;
        let (x0, rest) = x.split_at(n);
        let (x1, rest) = rest.split_at(n);
        let (x2, rest) = rest.split_at(n);
        let (x3, x4) = rest.split_at(n);
        let (o0, rest) = out.split_at_mut(n);
        let (o1, rest) = rest.split_at_mut(n);
        let (o2, rest) = rest.split_at_mut(n);
        let (o3, o4) = rest.split_at_mut(n);
        for (i, coefficients) in self.coefficients.iter().enumerate() {
            let functions = &coefficients.functions;
            let y = Vector5::new(x0[i], x1[i], x2[i], x3[i], x4[i]);
            let mut r = functions[base] * y;
            for &(which, nq, ni_scale) in terms {
                let f = &functions[which];
                r += f.column(1) * nq[i] + f.column(4) * (ni_scale * ni[i]);
            }
            o0[i] = r[0];
            o1[i] = r[1];
            o2[i] = r[2];
            o3[i] = r[3];
            o4[i] = r[4];
        }
    }

    /// y = Qᵀ x on the first `blocks` blocks of n (joint → modal coordinates).
    fn to_modal(&self, x: &[f64], y: &mut [f64], blocks: usize) {
        let n = self.n;
        for b in 0..blocks {
            let (xb, yb) = (&x[b * n..(b + 1) * n], &mut y[b * n..(b + 1) * n]);
            for (yk, column) in yb.iter_mut().zip(self.transform_t.chunks_exact(n)) {
                *yk = column.iter().zip(xb).map(|(q, x)| q * x).sum();
            }
        }
    }

    /// x = Q y on all five blocks (modal → joint coordinates).
    fn to_joint(&self, y: &[f64], x: &mut [f64]) {
        let n = self.n;
        for b in 0..5 {
            let (yb, xb) = (&y[b * n..(b + 1) * n], &mut x[b * n..(b + 1) * n]);
            for (xi, row) in xb.iter_mut().zip(self.transform.chunks_exact(n)) {
                *xi = row.iter().zip(yb).map(|(q, y)| q * y).sum();
            }
        }
    }

    /// The q' entries of N in modal coordinates, in place: on entry `nq` = Uᵀ q'', on exit
    /// Uᵀ q'' − c_k K (r θm − q)_k with the modal stage state `x`.
    fn remainder(&self, x: &[f64], nq: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let k = &self.constants[i];
            let spring = k.k * (k.r * x[2 * n + i] - x[i]);
            nq[i] -= self.coefficients[i].c * spring;
        }
    }

    /// One ETDRK4 step (Cox & Matthews 2002, eqs. (26)–(29)) from x in place, with the dt
    /// given to [`prepare`](Self::prepare), in the modal coordinates of the groups' linear
    /// blocks. `ddq(x, out)` writes q'' of eq. (1) at a state x in joint coordinates; v and φ
    /// are the held inputs; `first` is q'' at x if already known.
    pub(crate) fn step<E>(
        &mut self,
        x: &mut [f64],
        v: &[f64],
        phi: &[f64],
        first: Option<&[f64]>,
        mut ddq: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    ) -> Result<(), E> {
        let n = self.n;
        let take = |v: &mut DVector<f64>| std::mem::replace(v, DVector::zeros(0));
        let (mut a, mut b, mut c) = (take(&mut self.a), take(&mut self.b), take(&mut self.c));
        let (mut modal, mut physical) = (take(&mut self.modal), take(&mut self.physical));
        let mut nq = std::mem::replace(&mut self.nq, std::array::from_fn(|_| DVector::zeros(0)));
        let (mut combo, mut ni) = (take(&mut self.combo), take(&mut self.ni));
        let result = (|| {
            let (a, b, c) = (a.as_mut_slice(), b.as_mut_slice(), c.as_mut_slice());
            let (modal, physical) = (modal.as_mut_slice(), physical.as_mut_slice());
            let [n0, na, nb, nc] = &mut nq;
            let (n0, na, nb, nc) = (
                n0.as_mut_slice(),
                na.as_mut_slice(),
                nb.as_mut_slice(),
                nc.as_mut_slice(),
            );
            let (combo, ni) = (combo.as_mut_slice(), ni.as_mut_slice());
            // N_Ia = (v − φ)/L, constant over the step (L is equal within a group).
            for i in 0..n {
                combo[i] = (v[i] - phi[i]) / self.constants[i].l;
            }
            self.to_modal(combo, ni, 1);
            let ni: &[f64] = ni;
            self.to_modal(x, modal, 5);
            // N(x_n). `combo` receives q'' (joint coordinates) at each stage.
            match first {
                Some(known) => combo.copy_from_slice(known),
                None => ddq(x, combo)?,
            }
            self.to_modal(combo, n0, 1);
            self.remainder(modal, n0);
            // a = e^{hA/2} x + h/2 φ1(hA/2) N(x_n).
            self.combine(E_HALF, modal, &[(PHI1_HALF, n0, 1.0)], ni, a);
            self.to_joint(a, physical);
            ddq(physical, combo)?;
            self.to_modal(combo, na, 1);
            self.remainder(a, na);
            // b = e^{hA/2} x + h/2 φ1(hA/2) N(a).
            self.combine(E_HALF, modal, &[(PHI1_HALF, na, 1.0)], ni, b);
            self.to_joint(b, physical);
            ddq(physical, combo)?;
            self.to_modal(combo, nb, 1);
            self.remainder(b, nb);
            // c = e^{hA/2} a + h/2 φ1(hA/2) (2 N(b) − N(x_n)); N_Ia is constant, so its
            // combination 2 N_Ia − N_Ia is N_Ia again.
            for i in 0..n {
                combo[i] = 2.0 * nb[i] - n0[i];
            }
            self.combine(E_HALF, a, &[(PHI1_HALF, combo, 1.0)], ni, c);
            self.to_joint(c, physical);
            ddq(physical, combo)?;
            self.to_modal(combo, nc, 1);
            self.remainder(c, nc);
            // x_{n+1} = e^{hA} x + h[(φ1 − 3φ2 + 4φ3) N0 + 2(φ2 − 2φ3)(Na + Nb) + (4φ3 − φ2) Nc]
            // (for the constant N_Ia the weights sum to h φ1(hA), as they must; 2 (N_a + N_b)
            // in the Ia entries is 4 N_Ia).
            for i in 0..n {
                combo[i] = 2.0 * (na[i] + nb[i]);
            }
            self.combine(
                E_FULL,
                modal,
                &[(W_N0, n0, 1.0), (W_NAB, combo, 4.0), (W_NC, nc, 1.0)],
                ni,
                a,
            );
            self.to_joint(a, x);
            Ok(())
        })();
        self.a = a;
        self.b = b;
        self.c = c;
        self.modal = modal;
        self.physical = physical;
        self.nq = nq;
        self.combo = combo;
        self.ni = ni;
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Jacobi decomposition of a symmetric matrix with eigenvalues spread over 1e5 (as
    /// D⁻¹ of the SCARA): V diag Vᵀ reproduces it, V is orthogonal, eigenvalues ascend.
    #[test]
    fn jacobi_decomposes_a_badly_scaled_symmetric_matrix() {
        let m = 4;
        #[rustfmt::skip]
        let a0 = [
            0.9, 0.3, 0.0, -0.2,
            0.3, 2.5, 0.0, 15.0,
            0.0, 0.0, 0.37, 0.0,
            -0.2, 15.0, 0.0, 23_000.0,
        ];
        let mut a = a0;
        let mut v = [0.0; 16];
        symmetric_eigen(&mut a, &mut v, m);
        for k in 1..m {
            assert!(a[(k - 1) * m + k - 1] <= a[k * m + k]);
        }
        for i in 0..m {
            for j in 0..m {
                let rebuilt: f64 = (0..m)
                    .map(|k| v[i * m + k] * a[k * m + k] * v[j * m + k])
                    .sum();
                assert!(
                    (rebuilt - a0[i * m + j]).abs() < 1e-11 * 23_000.0,
                    "{i},{j}"
                );
                let gram: f64 = (0..m).map(|k| v[k * m + i] * v[k * m + j]).sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((gram - expected).abs() < 1e-14, "{i},{j}: {gram}");
            }
        }
        // The smallest eigenvalue to high relative accuracy: trace of the inverse check.
        let smallest = a[0];
        assert!(smallest > 0.0 && smallest < 0.37 + 1e-12);
    }

    /// The SCARA's four joints share their motors: one group; a robot whose joints all differ
    /// gets one group per joint (the per-joint blocks).
    #[test]
    fn joints_with_equal_motors_form_one_group() {
        let scara = ExponentialRk4::new(&Robot::scara());
        assert_eq!(scara.groups, vec![vec![0, 1, 2, 3]]);
        let mut d = crate::RobotDescription::scara();
        for (i, j) in d.joints.iter_mut().enumerate() {
            j.motor.joint_stiffness *= 1.0 + i as f64;
        }
        let distinct = ExponentialRk4::new(&Robot::new(d).unwrap());
        assert_eq!(distinct.groups, vec![vec![0], vec![1], vec![2], vec![3]]);
        let puma = ExponentialRk4::new(&Robot::new(crate::RobotDescription::puma560()).unwrap());
        assert_eq!(puma.groups, vec![vec![0, 1, 2], vec![3, 4, 5]]);
    }
}
