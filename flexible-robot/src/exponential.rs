//! Exponential time-differencing Runge–Kutta (ETDRK4, Cox & Matthews 2002) for the plant.
//!
//! The right-hand side of eq. (5) is split as x' = A x + N(x). A holds eqs. (1)–(4) with the
//! link inertia frozen at D0 = D(q_k) (start of the communication step), coupled across all
//! joints:
//!
//! ```text
//! q''   = D0⁻¹ K (r θm − q)                              (1), D⁻¹ → D0⁻¹
//! θm''  = (Km Ia − B θm' − r K (r θm − q)) / J           (2)+(4)
//! Ia'   = (−R Ia − Kb θm') / L                           (3) without v − φ
//! ```
//!
//! The link part is the symmetric-definite pencil K v = μ D0 v: with the orthogonal
//! eigenvectors W of S = K^½ D0⁻¹ K^½ = W M Wᵀ, the modal coordinates
//! y = Wᵀ K^½ q, z = Wᵀ K^½ r θm, e = Wᵀ K^½ r Ia (and their derivatives) make the link block
//! exactly diagonal: y_k'' = μ_k (z_k − y_k), for any K. The motor rows in these coordinates
//! carry the matrices Wᵀ diag(p) W of the per-joint ratios p = r²K/J, B/J, Km/J, R/L, Kb/L;
//! their diagonals go into A, mode by mode (a 5×5 block per mode: the per-joint block of the
//! paper's decentralised view, eqs. (9)–(12), in modal form), and their off-diagonal parts,
//! which vanish when all motors are equal, into N. So the stiff link-on-spring modes are
//! exact across every joint, including the inertial coupling between joints with different
//! springs (the Puma 560's arm and wrist), and only the motor-side mixing of modes, whose
//! rates are those of the motors (r²K/J: hundreds of s⁻¹ against μ of 10⁷), stays explicit.
//!
//! N has three non-zero entries per mode, in the rows of y'', z'' and e':
//! N = T f(x) − A y with T the modal transform: C q', g, D(q) − D0 over the step, v − φ
//! and the off-diagonal motor mixing. μ_k and the diagonal ratios are rounded to a relative
//! grid (fine for modes that are fast at this step, coarse for slow ones; the rounding also
//! goes into N), so that the φ-functions of each mode are recomputed only when the rounded
//! values or the step change. The eigen-decomposition (cyclic Jacobi) and the rounding are
//! deterministic functions of the state, so a cache hit gives exactly the coefficients a
//! recomputation would: restored plants replay bit for bit.
//!
//! An internal step dt that does not resolve the robot's fastest mode (ω dt > 0.7, e.g. the
//! SCARA at its 1 ms default) gets the midpoint treatment ([`Midpoint`]): the modes are made
//! at every internal step from D at its predicted midpoint instead of D0, and the modes with
//! ω dt > 0.7 get their deflection acceleration solved with that inertia and the Coriolis
//! damping of their modal mass in their blocks: the terms of N that are linear in their fast
//! motion, which ETDRK4's polynomial treatment of N in time cannot follow.
//!
//! Any A gives the same f; the choice only moves error (INTEGRATOR.md has the measurements).
//!
//! Nothing here allocates after [`ExponentialRk4::new`].

use nalgebra::SMatrix;
use nalgebra::linalg::balancing::{balance_parlett_reinsch, unbalance};

use crate::Robot;

type Matrix5 = SMatrix<f64, 5, 5>;

/// Index of each function in a joint's coefficient set.
const E_HALF: usize = 0; // e^{hA/2}
const PHI1_HALF: usize = 1; // h/2 φ1(hA/2)
const E_FULL: usize = 2; // e^{hA}
const W_N0: usize = 3; // h (φ1 − 3φ2 + 4φ3)(hA)
const W_NAB: usize = 4; // h (φ2 − 2φ3)(hA)   (applied to 2 (N_a + N_b))
const W_NC: usize = 5; // h (4φ3 − φ2)(hA)

/// Modes with ω h = √μ h above this (h: communication step) are "fast": μ is rounded to a
/// relative grid of 2^-FINE_GRID_BITS (spacing 1.5e-8). The rounding goes into N, where for a
/// fast mode it is a small resonant forcing: at 2^-22 it was the SCARA's largest error at the
/// default step (INTEGRATOR.md). The slow ones (ω h ≤ 0.05, whose μ varies by O(1) with the
/// configuration but whose blocks hardly need to be exact) use a grid of 2^-COARSE_GRID_BITS
/// (4 %), so their coefficients are seldom recomputed. The motor ratios' diagonals, where the
/// motors differ, use the fine grid.
const FAST_MODE_THRESHOLD: f64 = 0.05;

/// Modes with ω dt above this (dt: the internal step) are not resolved by the step: for them
/// ETDRK4's polynomial treatment of N in time misses the change of the link inertia over the
/// step and the Coriolis forces' action on the mode's own velocity, both resonant. Such modes
/// are frozen at the inertia of the step's predicted midpoint (whose factor stages a and b
/// also solve with), their deflection acceleration at the other stages is solved with that
/// inertia, and their block carries the modal-mass damping c (see [`Midpoint`]).
const MIDPOINT_THRESHOLD: f64 = 0.7;
/// The damping c is rounded so that c dt is a multiple of 2^-DAMPING_GRID_BITS (an absolute
/// grid: c is small, about 1e-7 to 1e-6 s⁻¹ on the SCARA, and crosses zero with the joint
/// speeds, where a relative grid would be dense), so that its block's coefficients are seldom
/// recomputed; the rounding goes into N (any A gives the same f). Measured on the SCARA at
/// 1 ms (INTEGRATOR.md): 2^-28 (every c rounded to zero) misses the halving criterion, 2^-30
/// and 2^-32 meet it.
const DAMPING_GRID_BITS: i32 = 32;
const FINE_GRID_BITS: i32 = 26;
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
    // Z has the generator's zeros (the only matrix this is called with): its products skip
    // them. That changes at most the sign of exact zeros, which `combine` (the only user of
    // the functions, whose sums start at +0) cannot see; on a non-finite result the full
    // products are redone, so the NaN or infinity is the one they give.
    if GENERATOR_ZEROS.iter().all(|&(i, k)| z[(i, k)] == 0.0) {
        let phi = phi_functions_taylor(z, mul_generator);
        if phi.iter().all(|m| m.iter().all(|x| x.is_finite())) {
            return phi;
        }
    }
    phi_functions_taylor(z, |z, p| z * p)
}

#[inline(always)]
fn phi_functions_taylor(z: &Matrix5, mul: impl Fn(&Matrix5, &Matrix5) -> Matrix5) -> [Matrix5; 4] {
    let norm = z.abs().row_sum().max();
    let squarings = if norm > 0.5 {
        libm::ceil(libm::log2(norm / 0.5)) as i32
    } else {
        0
    };
    let scaled = z / 2f64.powi(squarings);
    // φ3 = Σ_{j=0}^{16} Z^j/(j+3)! by Horner, then φ_k = I/k! + Z φ_{k+1} down to φ0 = e^Z.
    // The first Horner step, Z · 0 + I/19!, is written as I/19!: a product by the zero matrix
    // changes at most the sign of zeros (which `combine` cannot see) or, for a non-finite Z,
    // gives the NaN the next products give anyway.
    let mut phi3 = Matrix5::identity() * INVERSE_FACTORIAL[16 + 3];
    for j in (0..16).rev() {
        phi3 = mul(&scaled, &phi3);
        for d in 0..5 {
            phi3[(d, d)] += INVERSE_FACTORIAL[j + 3];
        }
    }
    let lower = |next: &Matrix5, k: usize| {
        let mut phi = mul(&scaled, next);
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

/// The entries (row, column) of a mode's generator (`ModeRates::generator`) that are zero
/// whatever the rates: 14 of the 25, and they stay zero under balancing and scaling.
const GENERATOR_ZEROS: [(usize, usize); 14] = [
    (0, 0),
    (0, 2),
    (0, 3),
    (0, 4),
    (1, 3),
    (1, 4),
    (2, 0),
    (2, 1),
    (2, 2),
    (2, 4),
    (3, 1),
    (4, 0),
    (4, 1),
    (4, 2),
];

/// z p for z with the generator's zeros (`GENERATOR_ZEROS`): the products by those zeros are
/// left out of nalgebra's sums Σ_k z_ik p_kj (k in increasing order, the same operands in the
/// same order otherwise). Adding a product z_ik p_kj = ±0 (p finite) to a partial sum leaves a
/// non-zero sum unchanged and a zero one zero, so every entry has the bits of the full product
/// except possibly the sign of an exact zero (and finite entries stay finite: a non-finite p
/// is caught by the caller). 11 products per column instead of 25.
#[inline(always)]
fn mul_generator(z: &Matrix5, p: &Matrix5) -> Matrix5 {
    let z = |i: usize, k: usize| z[(i, k)];
    let mut c = [[0.0; 5]; 5];
    for (c, p) in c.iter_mut().zip(&p.data.0) {
        c[0] = z(0, 1) * p[1];
        let c1 = z(1, 1) * p[1] + z(1, 0) * p[0];
        c[1] = z(1, 2) * p[2] + c1;
        c[2] = z(2, 3) * p[3];
        let c3 = z(3, 2) * p[2] + z(3, 0) * p[0];
        let c3 = z(3, 3) * p[3] + c3;
        c[3] = z(3, 4) * p[4] + c3;
        c[4] = z(4, 4) * p[4] + z(4, 3) * p[3];
    }
    Matrix5::from_data(nalgebra::ArrayStorage(c))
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
    // Zero (no damping, no motor constant) stays zero; so does a NaN (the integrator
    // reports non-finite states).
    if c.is_nan() || c <= 0.0 {
        return c;
    }
    let scale = 2f64.powi(bits);
    libm::exp2(libm::round(libm::log2(c) * scale) / scale)
}

/// As [`round_to_grid`], on the grid of `bits` bits of mantissa (round half up): spacing
/// 2^-bits of the binade, between 2^-(bits+1) and 2^-bits of c. Integer operations on the
/// representation only (`round_to_grid` takes log2 and exp2, about 140 instructions): the
/// midpoint treatment, which rounds every mode's rates at every internal step, uses it. A
/// carry into the exponent gives the next power of two; an infinity stays infinite.
fn round_mantissa(c: f64, bits: i32) -> f64 {
    if c.is_nan() || c <= 0.0 {
        return c;
    }
    let dropped = (52 - bits) as u32;
    let half = 1u64 << (dropped - 1);
    let mask = !((1u64 << dropped) - 1);
    f64::from_bits((c.to_bits() + half) & mask)
}

/// Cyclic Jacobi eigen-decomposition of the symmetric m × m `a` (row-major, overwritten):
/// on return its diagonal holds the eigenvalues in increasing order and `v` (row-major) the
/// orthonormal eigenvectors as columns, a = V diag Vᵀ. Bounded: at most 50 sweeps (it
/// converges quadratically; a few sweeps reach rounding for the sizes here).
fn symmetric_eigen(a: &mut [f64], v: &mut [f64], m: usize) {
    // The shipped robots' sizes get a copy with the size known to the compiler.
    match m {
        4 => symmetric_eigen_impl(a, v, 4),
        6 => symmetric_eigen_impl(a, v, 6),
        12 => symmetric_eigen_impl(a, v, 12),
        _ => symmetric_eigen_impl(a, v, m),
    }
}

/// a ← Jᵀ a J and Vᵀ ← Jᵀ Vᵀ for the rotation J of (p, q) with cosine c (`times_c` multiplies
/// by it) and sine s.
#[inline(always)]
fn rotate(
    a: &mut [f64],
    v: &mut [f64],
    m: usize,
    p: usize,
    q: usize,
    times_c: impl Fn(f64) -> f64,
    s: f64,
) {
    for k in 0..m {
        let (akp, akq) = (a[k * m + p], a[k * m + q]);
        a[k * m + p] = times_c(akp) - s * akq;
        a[k * m + q] = s * akp + times_c(akq);
    }
    for k in 0..m {
        let (apk, aqk) = (a[p * m + k], a[q * m + k]);
        a[p * m + k] = times_c(apk) - s * aqk;
        a[q * m + k] = s * apk + times_c(aqk);
    }
    // v holds Vᵀ until the end (rows p, q: contiguous, as for a's rows).
    for k in 0..m {
        let (vkp, vkq) = (v[p * m + k], v[q * m + k]);
        v[p * m + k] = times_c(vkp) - s * vkq;
        v[q * m + k] = s * vkp + times_c(vkq);
    }
}

#[inline(always)]
fn symmetric_eigen_impl(a: &mut [f64], v: &mut [f64], m: usize) {
    let (a, v) = (&mut a[..m * m], &mut v[..m * m]);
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
                // Near convergence t² is below rounding and c is exactly 1: 1 · x = x, so
                // the products by c are left out (the same bits).
                if c == 1.0 {
                    rotate(a, v, m, p, q, |x| x, s);
                } else {
                    rotate(a, v, m, p, q, |x| c * x, s);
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
                v.swap(k * m + r, best * m + r);
            }
        }
    }
    // Vᵀ → V.
    for r in 0..m {
        for k in r + 1..m {
            v.swap(r * m + k, k * m + r);
        }
    }
}

/// A mode's diagonal rates (the 5×5 block's entries besides the unit couplings).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ModeRates {
    /// μ: y'' = μ (z − y).
    mu: f64,
    /// r²K/J: z'' = a (y − z) − b z' + km e.
    a: f64,
    /// B/J.
    b: f64,
    /// Km/J.
    km: f64,
    /// R/L: e' = −rho e − kb z'.
    rho: f64,
    /// Kb/L.
    kb: f64,
    /// The modal-mass damping of a mode the step does not resolve: y'' = μ (z − y) − c y'
    /// (zero for the others).
    c: f64,
}

impl ModeRates {
    const NAN: Self = Self {
        mu: f64::NAN,
        a: f64::NAN,
        b: f64::NAN,
        km: f64::NAN,
        rho: f64::NAN,
        kb: f64::NAN,
        c: f64::NAN,
    };

    fn bits(&self) -> [u64; 7] {
        [self.mu, self.a, self.b, self.km, self.rho, self.kb, self.c].map(f64::to_bits)
    }

    /// The block's generator on (y, y', z, z', e).
    fn generator(&self) -> Matrix5 {
        let Self {
            mu,
            a,
            b,
            km,
            rho,
            kb,
            c,
        } = *self;
        #[rustfmt::skip]
        let g = Matrix5::new(
            0.0, 1.0, 0.0, 0.0, 0.0,
            -mu, -c, mu, 0.0, 0.0,
            0.0, 0.0, 0.0, 1.0, 0.0,
            a, 0.0, -a, -b, km,
            0.0, 0.0, 0.0, -kb, -rho,
        );
        g
    }
}

/// Per-joint ratios of the motor rows and the modal scalings.
#[derive(Debug, Clone)]
struct JointRatios {
    /// K^½ (q, q' scaling) and K^½ r (θm, θm', Ia scaling).
    link_scale: Vec<f64>,
    motor_scale: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    km: Vec<f64>,
    rho: Vec<f64>,
    kb: Vec<f64>,
    /// 1/L (for the input (v − φ)/L).
    inv_l: Vec<f64>,
    /// Whether every joint has the same r²K/J, B/J, Km/J, R/L, Kb/L and L: then the motor
    /// rows are diagonal in modal coordinates and their N is the input T (v − φ)/L alone.
    equal_motors: bool,
    k: Vec<f64>,
    r: Vec<f64>,
    j: Vec<f64>,
}

/// The midpoint treatment of the modes an internal step does not resolve
/// (`MIDPOINT_THRESHOLD`). Per internal step, from D_n = D(q_n) and q''_n at its start:
/// D_mid = D(q_n + dt/2 q'_n + dt²/8 q''_n) gives the modes; a treated mode k's deflection
/// acceleration at a stage with inertia D(q) is solved with D_mid: with u = D(q)⁻¹(τs − C q'
/// − g), v = u − r θm'' and v_f = T⁻¹ P T v (P the projector on the treated modes) the stage
/// uses u − v_f + D_mid⁻¹ D(q) v_f; and its block gets y_k'' = μ_k (z_k − y_k) − c_k y_k'
/// with c_k = (T D_mid⁻¹ ∂(C q')/∂q' T⁻¹)_kk, the linearised Coriolis force along the mode.
/// Since ∂(C q')/∂q' = 2 C (Christoffel form) and φᵀ C φ = ½ φᵀ D' φ (D' − 2C skew), with
/// the mode shape φ_k = T⁻¹ e_k (φ_kᵀ D_mid φ_k = 1/μ_k): c_k = μ_k φ_kᵀ D' φ_k, the rate of
/// change of the mode's modal mass, with D' ≈ (D_mid − D_n) / (dt/2).
#[derive(Debug, Clone)]
struct Midpoint {
    /// Whether the current `prepare_midpoint` holds (else the modes are D0's).
    active: bool,
    /// The treated modes (ω dt > MIDPOINT_THRESHOLD): the first `treated_count` entries.
    treated: Vec<usize>,
    treated_count: usize,
    /// D_mid⁻¹ (n × n).
    inverse: Vec<f64>,
    /// D at the internal step's start and at its stage c (n × n, symmetric).
    start_mass: Vec<f64>,
    stage_mass: Vec<f64>,
    /// Scratch for the correction (3n).
    scratch: Vec<f64>,
}

/// A mode's cached coefficients and the (rounded rates, dt) they were computed for.
#[derive(Debug, Clone)]
struct ModeCoefficients {
    rates: ModeRates,
    dt: f64,
    functions: [Matrix5; 6],
}

/// Precomputed ETDRK4 coefficients and scratch for one robot.
#[derive(Debug, Clone)]
pub(crate) struct ExponentialRk4 {
    n: usize,
    ratios: JointRatios,
    /// Per mode, its block's coefficients (for the rounded rates).
    coefficients: Vec<ModeCoefficients>,
    /// Number of coefficient recomputations (diagnostics for the benchmarks).
    recomputations: u64,
    /// Stage values in modal coordinates (5n each).
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    /// N at the four stages, in modal coordinates: the y'', z'' and e' rows (3n each).
    nonlinear: [Vec<f64>; 4],
    /// Scratch for the stage combinations (3n), the step's input rows (n, after n of
    /// scratch), the motor rows' right-hand sides in joint coordinates (2n) and q'' (n).
    combo: Vec<f64>,
    motor_rhs: Vec<f64>,
    scratch_rhs: Vec<f64>,
    ddq: Vec<f64>,
    /// The step's state in modal coordinates (5n) and a stage in joint coordinates (5n).
    modal: Vec<f64>,
    physical: Vec<f64>,
    /// Jacobi scratch (n × n) and eigenvectors W (row-major, W[i n + k]: joint i, mode k).
    jacobi: Vec<f64>,
    w: Vec<f64>,
    /// Modal transforms, row-major n × n: `to_link[k n + i]` = W_ik K_i^½ (y = T_link q),
    /// `to_motor[k n + i]` = W_ik K_i^½ r_i, and their inverses `from_link[i n + k]` =
    /// W_ik / K_i^½, `from_motor[i n + k]` = W_ik / (K_i^½ r_i).
    to_link: Vec<f64>,
    to_motor: Vec<f64>,
    from_link: Vec<f64>,
    from_motor: Vec<f64>,
    midpoint: Midpoint,
    /// The fastest mode's ω = √μ_max (rad/s) at the reference configuration q = 0, which
    /// decides whether an internal step gets the midpoint treatment (a constant of the
    /// robot, so the choice is the same whatever the state: restored plants replay exactly).
    reference_rate: f64,
}

impl ExponentialRk4 {
    pub(crate) fn new(robot: &Robot) -> Self {
        let n = robot.joint_count();
        let m = &robot.motors;
        let per_joint = |f: &dyn Fn(usize) -> f64| (0..n).map(f).collect::<Vec<f64>>();
        let ratios = JointRatios {
            link_scale: per_joint(&|i| libm::sqrt(m.joint_stiffness[i])),
            motor_scale: per_joint(&|i| libm::sqrt(m.joint_stiffness[i]) * m.gear_ratio[i]),
            a: per_joint(&|i| {
                m.gear_ratio[i] * m.gear_ratio[i] * m.joint_stiffness[i] / m.rotor_inertia[i]
            }),
            b: per_joint(&|i| m.rotor_damping[i] / m.rotor_inertia[i]),
            km: per_joint(&|i| m.torque_constant[i] / m.rotor_inertia[i]),
            rho: per_joint(&|i| m.armature_resistance[i] / m.armature_inductance[i]),
            kb: per_joint(&|i| m.back_emf_constant[i] / m.armature_inductance[i]),
            inv_l: per_joint(&|i| 1.0 / m.armature_inductance[i]),
            equal_motors: false,
            k: m.joint_stiffness.iter().copied().collect(),
            r: m.gear_ratio.iter().copied().collect(),
            j: m.rotor_inertia.iter().copied().collect(),
        };
        let ratios = JointRatios {
            equal_motors: [
                &ratios.a,
                &ratios.b,
                &ratios.km,
                &ratios.rho,
                &ratios.kb,
                &ratios.inv_l,
            ]
            .iter()
            .all(|p| p.iter().all(|v| v.to_bits() == p[0].to_bits())),
            ..ratios
        };
        let empty = ModeCoefficients {
            rates: ModeRates::NAN,
            dt: f64::NAN,
            functions: [Matrix5::zeros(); 6],
        };
        let zeros = |len: usize| vec![0.0; len];
        let reference_rate = fastest_rate_at_rest(robot, &ratios.link_scale);
        Self {
            n,
            reference_rate,
            ratios,
            coefficients: vec![empty; n],
            recomputations: 0,
            a: zeros(5 * n),
            b: zeros(5 * n),
            c: zeros(5 * n),
            nonlinear: std::array::from_fn(|_| zeros(3 * n)),
            combo: zeros(3 * n),
            motor_rhs: zeros(2 * n),
            scratch_rhs: zeros(2 * n),
            ddq: zeros(n),
            modal: zeros(5 * n),
            physical: zeros(5 * n),
            jacobi: zeros(n * n),
            w: zeros(n * n),
            to_link: zeros(n * n),
            to_motor: zeros(n * n),
            from_link: zeros(n * n),
            from_motor: zeros(n * n),
            midpoint: Midpoint {
                active: false,
                treated: vec![0; n],
                treated_count: 0,
                inverse: zeros(n * n),
                start_mass: zeros(n * n),
                stage_mass: zeros(n * n),
                scratch: zeros(3 * n),
            },
        }
    }

    /// Whether an internal step dt leaves the robot's fastest mode unresolved (ω dt >
    /// MIDPOINT_THRESHOLD at q = 0): then every internal step is prepared with
    /// [`prepare_midpoint`](Self::prepare_midpoint), else with [`prepare`](Self::prepare).
    pub(crate) fn needs_midpoint(&self, dt: f64) -> bool {
        self.reference_rate * dt > MIDPOINT_THRESHOLD
    }

    /// D at the current internal step's start, to be written before
    /// [`prepare_midpoint`](Self::prepare_midpoint) (n × n).
    pub(crate) fn start_mass_mut(&mut self) -> &mut [f64] {
        &mut self.midpoint.start_mass
    }

    /// D_mid⁻¹, to be written before [`prepare_midpoint`](Self::prepare_midpoint) (n × n).
    pub(crate) fn mid_inverse_mut(&mut self) -> &mut [f64] {
        &mut self.midpoint.inverse
    }

    /// The start inertia of the next internal step: that of the last step's stage c, whose
    /// time it is at (its factor solves the step's first stage, as for stage b).
    pub(crate) fn start_from_stage_c(&mut self) {
        let m = &mut self.midpoint;
        m.start_mass.copy_from_slice(&m.stage_mass);
    }

    /// The modes the last [`prepare_midpoint`](Self::prepare_midpoint) treated: per mode its
    /// index, μ (exact), damping c (rounded) and shape φ = T⁻¹ e_k (tests only).
    #[cfg(test)]
    pub(crate) fn treated_modes(&self) -> Vec<(usize, f64, f64, Vec<f64>)> {
        let n = self.n;
        let m = &self.midpoint;
        m.treated[..m.treated_count]
            .iter()
            .map(|&k| {
                let shape = (0..n).map(|i| self.from_link[i * n + k]).collect();
                (
                    k,
                    self.jacobi[k * n + k],
                    self.coefficients[k].rates.c,
                    shape,
                )
            })
            .collect()
    }

    /// How many times block coefficients were (re)computed.
    pub(crate) fn recomputations(&self) -> u64 {
        self.recomputations
    }

    /// Diagonalises K^½ D0⁻¹ K^½ at the start of a communication step of length
    /// `communication_step` (`inverse_mass`: D0⁻¹, n × n) and makes the coefficients of every
    /// mode for internal step dt current (recomputing only what changed).
    pub(crate) fn prepare(&mut self, inverse_mass: &[f64], communication_step: f64, dt: f64) {
        self.midpoint.active = false;
        self.decompose(inverse_mass);
        self.update_modes(communication_step, dt, None);
    }

    /// As [`prepare`](Self::prepare) for one internal step dt in the midpoint treatment
    /// ([`Midpoint`]): `mid_mass` is D_mid (n × n), with
    /// [`start_mass_mut`](Self::start_mass_mut) holding D_n and
    /// [`mid_inverse_mut`](Self::mid_inverse_mut) D_mid⁻¹; the factor of D_mid must be the
    /// one the step's `ddq` solves with when asked to reuse (stages a and b).
    pub(crate) fn prepare_midpoint(&mut self, mid_mass: &[f64], communication_step: f64, dt: f64) {
        self.midpoint.active = true;
        let inverse = std::mem::take(&mut self.midpoint.inverse);
        self.decompose(&inverse);
        self.midpoint.inverse = inverse;
        self.update_modes(communication_step, dt, Some(mid_mass));
    }

    /// The modes of K^½ D⁻¹ K^½ (`inverse_mass` D⁻¹) and the modal transforms.
    fn decompose(&mut self, inverse_mass: &[f64]) {
        let n = self.n;
        let s = &self.ratios.link_scale;
        for i in 0..n {
            for j in 0..n {
                self.jacobi[i * n + j] = s[i] * inverse_mass[i * n + j] * s[j];
            }
        }
        symmetric_eigen(&mut self.jacobi, &mut self.w, n);
        let ratios = &self.ratios;
        for i in 0..n {
            let (sl, sm) = (ratios.link_scale[i], ratios.motor_scale[i]);
            for k in 0..n {
                let w = self.w[i * n + k];
                self.to_link[k * n + i] = w * sl;
                self.to_motor[k * n + i] = w * sm;
                self.from_link[i * n + k] = w / sl;
                self.from_motor[i * n + k] = w / sm;
            }
        }
    }

    /// Every mode's rates and, where they changed, coefficients; with `mid_mass` (D_mid) the
    /// treated modes and their damping c_k ([`Midpoint`]).
    fn update_modes(&mut self, communication_step: f64, dt: f64, mid_mass: Option<&[f64]>) {
        let n = self.n;
        let ratios = &self.ratios;
        // The rates' grid: the midpoint treatment rounds at every internal step, with the
        // cheaper mantissa grid; the modes made once per communication step keep the
        // logarithmic one (their measured figures in INTEGRATOR.md are with it).
        let round = if mid_mass.is_some() {
            round_mantissa
        } else {
            round_to_grid
        };
        self.midpoint.treated_count = 0;
        for k in 0..n {
            let mu_exact = self.jacobi[k * n + k];
            let treated =
                mid_mass.is_some() && libm::sqrt(mu_exact.max(0.0)) * dt > MIDPOINT_THRESHOLD;
            if treated {
                let m = &mut self.midpoint;
                m.treated[m.treated_count] = k;
                m.treated_count += 1;
            }
            // c_k = μ_k φ_kᵀ D' φ_k with D' ≈ (D_mid − D_n) / (dt/2), φ_k = T⁻¹ e_k.
            let damping = match mid_mass {
                Some(mid) if treated => {
                    let start = &self.midpoint.start_mass;
                    let mut quadratic = 0.0;
                    for i in 0..n {
                        let mut row = 0.0;
                        for j in 0..n {
                            row += (mid[i * n + j] - start[i * n + j]) * self.from_link[j * n + k];
                        }
                        quadratic += self.from_link[i * n + k] * row;
                    }
                    let c = mu_exact * quadratic * 2.0 / dt;
                    let scale = 2f64.powi(DAMPING_GRID_BITS);
                    libm::round(c * dt * scale) / (scale * dt)
                }
                _ => 0.0,
            };
            let omega_h = libm::sqrt(mu_exact.max(0.0)) * communication_step;
            let bits = if omega_h > FAST_MODE_THRESHOLD {
                FINE_GRID_BITS
            } else {
                COARSE_GRID_BITS
            };
            // (Wᵀ diag(p) W)_kk = Σ_i W_ik² p_i = p_1 + Σ_i W_ik² (p_i − p_1) (Σ_i W_ik² = 1):
            // exactly p_1 when every joint has the same ratio (the SCARA, the chain), else
            // rounded to the fine grid so that the coefficients are seldom recomputed.
            let diagonal = |p: &[f64]| -> f64 {
                if ratios.equal_motors {
                    return p[0];
                }
                let mut sum = 0.0;
                for i in 0..n {
                    let w = self.w[i * n + k];
                    sum += w * w * (p[i] - p[0]);
                }
                if sum == 0.0 {
                    p[0]
                } else {
                    round(p[0] + sum, FINE_GRID_BITS)
                }
            };
            let rates = ModeRates {
                mu: round(mu_exact, bits),
                a: diagonal(&ratios.a),
                b: diagonal(&ratios.b),
                km: diagonal(&ratios.km),
                rho: diagonal(&ratios.rho),
                kb: diagonal(&ratios.kb),
                c: damping,
            };
            let cached = &mut self.coefficients[k];
            if cached.rates.bits() == rates.bits() && cached.dt.to_bits() == dt.to_bits() {
                continue;
            }
            let half = phi_functions(&(rates.generator() * (0.5 * dt)));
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
            cached.rates = rates;
            cached.dt = dt;
            self.recomputations += 1;
        }
    }

    /// out = F_base y + Σ_t F_t N_t (F = a function of every block, y and out 5n long) for
    /// N_t given by its y'', z'' and e' rows (3n; the other rows are zero): one pass over the
    /// modes.
    fn combine(&self, base: usize, y: &[f64], terms: &[(usize, &[f64])], out: &mut [f64]) {
        // The shipped robots' sizes get a copy with the size known to the compiler (the
        // same loops: the same bits).
        match self.n {
            4 => self.combine_sized(base, y, terms, out, 4),
            6 => self.combine_sized(base, y, terms, out, 6),
            12 => self.combine_sized(base, y, terms, out, 12),
            n => self.combine_sized(base, y, terms, out, n),
        }
    }

    #[inline(always)]
    fn combine_sized(
        &self,
        base: usize,
        y: &[f64],
        terms: &[(usize, &[f64])],
        out: &mut [f64],
        n: usize,
    ) {
        let (y, out) = (&y[..5 * n], &mut out[..5 * n]);
        for (k, coefficients) in self.coefficients[..n].iter().enumerate() {
            let functions = &coefficients.functions;
            let state = [y[k], y[n + k], y[2 * n + k], y[3 * n + k], y[4 * n + k]];
            // Column-major 5 × 5: entry (row, column) at column * 5 + row.
            let f = functions[base].as_slice();
            let mut r = [0.0; 5];
            for (column, value) in state.iter().enumerate() {
                for row in 0..5 {
                    r[row] += f[column * 5 + row] * value;
                }
            }
            for &(which, nonlinear) in terms {
                let nonlinear = &nonlinear[..3 * n];
                let f = functions[which].as_slice();
                let (n1, n3, n4) = (nonlinear[k], nonlinear[n + k], nonlinear[2 * n + k]);
                for row in 0..5 {
                    r[row] += f[5 + row] * n1 + f[15 + row] * n3 + f[20 + row] * n4;
                }
            }
            for (row, value) in r.iter().enumerate() {
                out[row * n + k] = *value;
            }
        }
    }

    /// The treated modes' deflection acceleration solved with D_mid ([`Midpoint`]): u (q'' at
    /// the joint state x, solved with the stage's inertia `mass`) ← u − v_f + D_mid⁻¹ mass v_f.
    fn correct_treated(&self, x: &[f64], u: &mut [f64], mass: &[f64], scratch: &mut [f64]) {
        // The shipped robots' sizes get a copy with the size known to the compiler.
        match self.n {
            4 => self.correct_treated_sized(x, u, mass, scratch, 4),
            6 => self.correct_treated_sized(x, u, mass, scratch, 6),
            12 => self.correct_treated_sized(x, u, mass, scratch, 12),
            n => self.correct_treated_sized(x, u, mass, scratch, n),
        }
    }

    #[inline(always)]
    fn correct_treated_sized(
        &self,
        x: &[f64],
        u: &mut [f64],
        mass: &[f64],
        scratch: &mut [f64],
        n: usize,
    ) {
        let p = &self.ratios;
        let (x, u, mass) = (&x[..5 * n], &mut u[..n], &mass[..n * n]);
        let (k, r, j, km, b) = (&p.k[..n], &p.r[..n], &p.j[..n], &p.km[..n], &p.b[..n]);
        let (deflection, rest) = scratch[..3 * n].split_at_mut(n);
        let (part, product) = rest.split_at_mut(n);
        // v = u − r θm'' (eqs. (2)+(4) for θm'').
        for i in 0..n {
            let (q, theta, dtheta, ia) = (x[i], x[2 * n + i], x[3 * n + i], x[4 * n + i]);
            let spring = k[i] * (r[i] * theta - q);
            let theta_dd = km[i] * ia - b[i] * dtheta - r[i] * spring / j[i];
            deflection[i] = u[i] - r[i] * theta_dd;
        }
        // v_f = T⁻¹ P T v.
        part.fill(0.0);
        let m = &self.midpoint;
        for &mode in &m.treated[..m.treated_count] {
            let row = &self.to_link[mode * n..(mode + 1) * n];
            let amplitude: f64 = row.iter().zip(&*deflection).map(|(t, v)| t * v).sum();
            for (i, part) in part.iter_mut().enumerate() {
                *part += self.from_link[i * n + mode] * amplitude;
            }
        }
        for (i, product) in product.iter_mut().enumerate() {
            let row = &mass[i * n..(i + 1) * n];
            *product = row.iter().zip(&*part).map(|(d, v)| d * v).sum();
        }
        let inverse = &m.inverse[..n * n];
        for i in 0..n {
            let row = &inverse[i * n..(i + 1) * n];
            let solved: f64 = row.iter().zip(&*product).map(|(d, v)| d * v).sum();
            u[i] += solved - part[i];
        }
    }

    /// The joint state of the modal stage state `y` into `x` (all five blocks).
    fn to_joint(&self, y: &[f64], x: &mut [f64]) {
        transform_blocks(&self.from_link, &self.from_motor, y, x, self.n);
    }

    /// The modal state of the joint state `x` into `y` (all five blocks).
    fn to_modal(&self, x: &[f64], y: &mut [f64]) {
        transform_blocks(&self.to_link, &self.to_motor, x, y, self.n);
    }

    /// The input rows of N, T (v − φ)/L (e' rows), held over the step; used by
    /// [`nonlinear`](Self::nonlinear) when the motors are equal.
    fn input(&self, v: &[f64], phi: &[f64], scratch: &mut [f64], out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            scratch[i] = self.ratios.inv_l[i] * (v[i] - phi[i]);
        }
        mat_vec(&self.to_motor, &scratch[..n], out, n);
    }

    /// N at a stage: `x` the joint state, `y` the same state in modal coordinates, `ddq`
    /// its q'' (eq. (1)); v − φ held, `input` = T (v − φ)/L. Writes the y'', z'' and e'
    /// rows into `out` (3n).
    #[allow(clippy::too_many_arguments)]
    fn nonlinear(
        &self,
        x: &[f64],
        y: &[f64],
        ddq: &[f64],
        v: &[f64],
        phi: &[f64],
        input: &[f64],
        motor_rhs: &mut [f64],
        out: &mut [f64],
    ) {
        // The shipped robots' sizes get a copy with the size known to the compiler (the
        // same loops: the same bits).
        match self.n {
            4 => self.nonlinear_sized(x, y, ddq, v, phi, input, motor_rhs, out, 4),
            6 => self.nonlinear_sized(x, y, ddq, v, phi, input, motor_rhs, out, 6),
            12 => self.nonlinear_sized(x, y, ddq, v, phi, input, motor_rhs, out, 12),
            n => self.nonlinear_sized(x, y, ddq, v, phi, input, motor_rhs, out, n),
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn nonlinear_sized(
        &self,
        x: &[f64],
        y: &[f64],
        ddq: &[f64],
        v: &[f64],
        phi: &[f64],
        input: &[f64],
        motor_rhs: &mut [f64],
        out: &mut [f64],
        n: usize,
    ) {
        let p = &self.ratios;
        let (x, y, v, phi) = (&x[..5 * n], &y[..5 * n], &v[..n], &phi[..n]);
        let coefficients = &self.coefficients[..n];
        let (n_link, rest) = out[..3 * n].split_at_mut(n);
        let (n_motor, n_current) = rest.split_at_mut(n);
        mat_vec_sized(&self.to_link, ddq, n_link, n);
        for (k, coefficients) in coefficients.iter().enumerate() {
            let rates = &coefficients.rates;
            n_link[k] -= rates.mu * (y[2 * n + k] - y[k]) - rates.c * y[n + k];
        }
        if p.equal_motors {
            // Wᵀ diag(p) W = p I: the motor rows of A are exact, N holds only the input.
            n_motor.fill(0.0);
            n_current.copy_from_slice(&input[..n]);
            return;
        }
        // θm'' and Ia' of eqs. (2)–(4) in joint coordinates.
        let (theta_dd, current_d) = motor_rhs[..2 * n].split_at_mut(n);
        let (k, r, j, km, b) = (&p.k[..n], &p.r[..n], &p.j[..n], &p.km[..n], &p.b[..n]);
        let (inv_l, rho, kb) = (&p.inv_l[..n], &p.rho[..n], &p.kb[..n]);
        for i in 0..n {
            let (q, theta, dtheta, ia) = (x[i], x[2 * n + i], x[3 * n + i], x[4 * n + i]);
            let spring = k[i] * (r[i] * theta - q);
            theta_dd[i] = km[i] * ia - b[i] * dtheta - r[i] * spring / j[i];
            current_d[i] = inv_l[i] * (v[i] - phi[i]) - rho[i] * ia - kb[i] * dtheta;
        }
        mat_vec_sized(&self.to_motor, theta_dd, n_motor, n);
        mat_vec_sized(&self.to_motor, current_d, n_current, n);
        for (k, coefficients) in coefficients.iter().enumerate() {
            let r = &coefficients.rates;
            let (yk, zk, dzk, ek) = (y[k], y[2 * n + k], y[3 * n + k], y[4 * n + k]);
            n_motor[k] -= r.a * (yk - zk) - r.b * dzk + r.km * ek;
            n_current[k] -= -r.rho * ek - r.kb * dzk;
        }
    }

    /// One ETDRK4 step (Cox & Matthews 2002, eqs. (26)–(29)) from x in place, with the dt
    /// given to [`prepare`](Self::prepare), in the modal coordinates of the linear part.
    /// `ddq(x, out, reuse)` writes q'' of eq. (1) at a state x in joint coordinates, with
    /// `reuse` = solve with the factor of D of its previous call instead of D(q) (stage b,
    /// whose q differs from stage a's by O(h³)); v and φ are the held inputs; `first` is q''
    /// at x if already known, else x must be the end of the previous step (whose last call,
    /// stage c, was at the same time: its factor serves too).
    pub(crate) fn step<E>(
        &mut self,
        x: &mut [f64],
        v: &[f64],
        phi: &[f64],
        first: Option<&[f64]>,
        mut ddq: impl FnMut(&[f64], &mut [f64], bool, Option<&mut [f64]>) -> Result<(), E>,
    ) -> Result<(), E> {
        let n = self.n;
        let take = std::mem::take::<Vec<f64>>;
        let midpoint = self.midpoint.active;
        let mut correction = take(&mut self.midpoint.scratch);
        let mut stage_mass = take(&mut self.midpoint.stage_mass);
        let (mut a, mut b, mut c) = (take(&mut self.a), take(&mut self.b), take(&mut self.c));
        let (mut modal, mut physical) = (take(&mut self.modal), take(&mut self.physical));
        let (mut combo, mut motor_rhs) = (take(&mut self.combo), take(&mut self.motor_rhs));
        let mut scratch_rhs = take(&mut self.scratch_rhs);
        let mut acceleration = take(&mut self.ddq);
        let mut nonlinear = std::mem::replace(&mut self.nonlinear, std::array::from_fn(|_| vec![]));
        let result = (|| {
            let [n0, na, nb, nc] = &mut nonlinear;
            self.to_modal(x, &mut modal);
            let (scratch, input) = motor_rhs.split_at_mut(n);
            self.input(v, phi, scratch, input);
            let input: &[f64] = input;
            // N(x_n).
            match first {
                Some(known) => acceleration.copy_from_slice(known),
                // x is the end of the previous internal step, at the time of its stage c:
                // that stage's factor of D serves, as for stage b.
                None => ddq(x, &mut acceleration, true, None)?,
            }
            if midpoint {
                let start = &self.midpoint.start_mass;
                self.correct_treated(x, &mut acceleration, start, &mut correction);
            }
            self.nonlinear(
                x,
                &modal,
                &acceleration,
                v,
                phi,
                input,
                &mut scratch_rhs,
                n0,
            );
            // a = e^{hA/2} x + h/2 φ1(hA/2) N(x_n).
            self.combine(E_HALF, &modal, &[(PHI1_HALF, n0)], &mut a);
            self.to_joint(&a, &mut physical);
            // In the midpoint treatment a is at the time of D_mid, and q_a − q_mid = O(h³):
            // D_mid's factor serves (and the correction is the identity).
            ddq(&physical, &mut acceleration, midpoint, None)?;
            self.nonlinear(
                &physical,
                &a,
                &acceleration,
                v,
                phi,
                input,
                &mut scratch_rhs,
                na,
            );
            // b = e^{hA/2} x + h/2 φ1(hA/2) N(a).
            self.combine(E_HALF, &modal, &[(PHI1_HALF, na)], &mut b);
            self.to_joint(&b, &mut physical);
            // b is at the same time as a, and q_b − q_a = O(h³): D(q_a)'s factor serves
            // (INTEGRATOR.md measures what it costs in accuracy: little).
            ddq(&physical, &mut acceleration, true, None)?;
            self.nonlinear(
                &physical,
                &b,
                &acceleration,
                v,
                phi,
                input,
                &mut scratch_rhs,
                nb,
            );
            // c = e^{hA/2} a + h/2 φ1(hA/2) (2 N(b) − N(x_n)).
            for i in 0..3 * n {
                combo[i] = 2.0 * nb[i] - n0[i];
            }
            self.combine(E_HALF, &a, &[(PHI1_HALF, &combo)], &mut c);
            self.to_joint(&c, &mut physical);
            if midpoint {
                ddq(&physical, &mut acceleration, false, Some(&mut stage_mass))?;
                self.correct_treated(&physical, &mut acceleration, &stage_mass, &mut correction);
            } else {
                ddq(&physical, &mut acceleration, false, None)?;
            }
            self.nonlinear(
                &physical,
                &c,
                &acceleration,
                v,
                phi,
                input,
                &mut scratch_rhs,
                nc,
            );
            // x_{n+1} = e^{hA} x + h[(φ1 − 3φ2 + 4φ3) N0 + 2(φ2 − 2φ3)(Na + Nb) + (4φ3 − φ2) Nc].
            for i in 0..3 * n {
                combo[i] = 2.0 * (na[i] + nb[i]);
            }
            self.combine(
                E_FULL,
                &modal,
                &[(W_N0, n0), (W_NAB, &combo), (W_NC, nc)],
                &mut a,
            );
            self.to_joint(&a, x);
            Ok(())
        })();
        self.a = a;
        self.b = b;
        self.c = c;
        self.modal = modal;
        self.physical = physical;
        self.nonlinear = nonlinear;
        self.combo = combo;
        self.motor_rhs = motor_rhs;
        self.scratch_rhs = scratch_rhs;
        self.ddq = acceleration;
        self.midpoint.scratch = correction;
        self.midpoint.stage_mass = stage_mass;
        result
    }
}

/// √μ_max of K^½ D(0)⁻¹ K^½ (`link_scale` = K^½), or 0 if D(0) is not positive definite
/// (the evaluations then report it).
fn fastest_rate_at_rest(robot: &Robot, link_scale: &[f64]) -> f64 {
    let n = robot.joint_count();
    let mut ws = robot.workspace();
    let mass = crate::dynamics::crba(robot, &mut ws, &vec![0.0; n]).clone();
    let Some(cholesky) = mass.cholesky() else {
        return 0.0;
    };
    let inverse = cholesky.inverse();
    let s =
        nalgebra::DMatrix::from_fn(n, n, |i, j| link_scale[i] * inverse[(i, j)] * link_scale[j]);
    let largest = s.symmetric_eigenvalues().max();
    if largest.is_finite() && largest > 0.0 {
        libm::sqrt(largest)
    } else {
        0.0
    }
}

/// out_b = L in_b for the two link blocks b = 0, 1 and out_b = M in_b for the three motor
/// blocks (L, M row-major n × n; in and out 5n): one pass over L and M, five sums at a time.
/// The shipped robots' sizes get loops the compiler unrolls (the joint count is only known
/// at run time).
fn transform_blocks(link: &[f64], motor: &[f64], input: &[f64], out: &mut [f64], n: usize) {
    match n {
        4 => transform_blocks_sized::<4>(link, motor, input, out),
        6 => transform_blocks_sized::<6>(link, motor, input, out),
        12 => transform_blocks_sized::<12>(link, motor, input, out),
        _ => transform_blocks_any(link, motor, input, out, n),
    }
}

fn transform_blocks_sized<const N: usize>(
    link: &[f64],
    motor: &[f64],
    input: &[f64],
    out: &mut [f64],
) {
    let (link, motor) = (&link[..N * N], &motor[..N * N]);
    let input = &input[..5 * N];
    let out = &mut out[..5 * N];
    for r in 0..N {
        let mut s = [0.0; 5];
        for c in 0..N {
            let (l, m) = (link[r * N + c], motor[r * N + c]);
            s[0] += l * input[c];
            s[1] += l * input[N + c];
            s[2] += m * input[2 * N + c];
            s[3] += m * input[3 * N + c];
            s[4] += m * input[4 * N + c];
        }
        for (b, value) in s.iter().enumerate() {
            out[b * N + r] = *value;
        }
    }
}

fn transform_blocks_any(link: &[f64], motor: &[f64], input: &[f64], out: &mut [f64], n: usize) {
    let (link, motor) = (&link[..n * n], &motor[..n * n]);
    let (i0, rest) = input[..5 * n].split_at(n);
    let (i1, rest) = rest.split_at(n);
    let (i2, rest) = rest.split_at(n);
    let (i3, i4) = rest.split_at(n);
    for r in 0..n {
        let (lr, mr) = (&link[r * n..(r + 1) * n], &motor[r * n..(r + 1) * n]);
        let mut s = [0.0; 5];
        for c in 0..n {
            let (l, m) = (lr[c], mr[c]);
            s[0] += l * i0[c];
            s[1] += l * i1[c];
            s[2] += m * i2[c];
            s[3] += m * i3[c];
            s[4] += m * i4[c];
        }
        for (b, value) in s.iter().enumerate() {
            out[b * n + r] = *value;
        }
    }
}

/// out = T x for the row-major n × n T.
#[inline]
fn mat_vec(t: &[f64], x: &[f64], out: &mut [f64], n: usize) {
    // The shipped robots' sizes get a copy with the size known to the compiler.
    match n {
        4 => mat_vec_sized(t, x, out, 4),
        6 => mat_vec_sized(t, x, out, 6),
        12 => mat_vec_sized(t, x, out, 12),
        n => mat_vec_sized(t, x, out, n),
    }
}

#[inline(always)]
fn mat_vec_sized(t: &[f64], x: &[f64], out: &mut [f64], n: usize) {
    let (t, x, out) = (&t[..n * n], &x[..n], &mut out[..n]);
    for (row, o) in t.chunks_exact(n).zip(out.iter_mut()) {
        let mut sum = 0.0;
        for j in 0..n {
            sum += row[j] * x[j];
        }
        *o = sum;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The φ-functions with the generator's zeros skipped are those of the full products bit
    /// for bit, but for the sign of exact zeros: over the shipped robots' kinds of rates
    /// (μ from 1 to 1e8, a motor ratio of 0 in turn, a damping c of either sign) and internal
    /// steps of 0.1 ms to 10 ms.
    #[test]
    fn skipping_the_generator_zeros_keeps_the_bits() {
        let base = ModeRates {
            mu: 1.7e7,
            a: 280.0,
            b: 3.1,
            km: 95.0,
            rho: 1200.0,
            kb: 48.0,
            c: 0.0,
        };
        let mut cases = 0;
        for mu in [1.0, 3.3e2, 4.1e4, 1.7e7, 1e8] {
            for zeroed in 0..8 {
                for dt in [1e-4, 5e-4, 1e-3, 1e-2] {
                    let mut rates = ModeRates { mu, ..base };
                    match zeroed {
                        1 => rates.a = 0.0,
                        2 => rates.b = 0.0,
                        3 => rates.km = 0.0,
                        4 => rates.rho = 0.0,
                        5 => rates.kb = 0.0,
                        // A treated mode's damping, of either sign.
                        6 => rates.c = 0.8,
                        7 => rates.c = -0.8,
                        _ => {}
                    }
                    let mut z = rates.generator() * (0.5 * dt);
                    let scaling = balance_parlett_reinsch(&mut z);
                    assert!(scaling.iter().all(|f| *f > 0.0));
                    let fast = phi_functions_balanced(&z);
                    let full = phi_functions_taylor(&z, |z, p| z * p);
                    for (f, g) in fast.iter().zip(&full) {
                        for (x, y) in f.iter().zip(g.iter()) {
                            assert!(x.is_finite());
                            let same = x.to_bits() == y.to_bits() || (*x == 0.0 && *y == 0.0);
                            assert!(same, "mu {mu}, rate {zeroed} zero, dt {dt}: {x:e} vs {y:e}");
                        }
                    }
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, 160);
    }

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

    /// The modal split of a robot whose springs differ joint to joint (the Puma 560: arm and
    /// wrist): the transforms invert each other, the link rows of A are exact (N keeps only
    /// the grid rounding of μ), and N's motor rows are exactly the mixing Wᵀ diag(p) W
    /// leaves off the diagonal.
    #[test]
    fn modal_split_reproduces_the_linear_part() {
        let robot = Robot::new(crate::RobotDescription::puma560()).unwrap();
        let n = robot.joint_count();
        let mut e = ExponentialRk4::new(&robot);
        let mut ws = crate::dynamics::Workspace::new(&robot);
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let d = crate::dynamics::crba(&robot, &mut ws, &q).clone();
        let inv = d.clone().try_inverse().unwrap();
        let inv_rows: Vec<f64> = (0..n * n).map(|k| inv[(k / n, k % n)]).collect();
        e.prepare(&inv_rows, 1e-3, 5e-4);
        // A state and its joint-coordinate linear derivative with D frozen (no C, g, input).
        let x: Vec<f64> = (0..5 * n)
            .map(|k| ((k * 7 % 11) as f64 - 5.0) * 0.01)
            .collect();
        let m = &robot.motors;
        let mut spring = vec![0.0; n];
        for i in 0..n {
            spring[i] = m.joint_stiffness[i] * (m.gear_ratio[i] * x[2 * n + i] - x[i]);
        }
        let ddq: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| inv[(i, j)] * spring[j]).sum())
            .collect();
        let mut y = vec![0.0; 5 * n];
        e.to_modal(&x, &mut y);
        let mut back = vec![0.0; 5 * n];
        e.to_joint(&y, &mut back);
        for k in 0..5 * n {
            assert!((back[k] - x[k]).abs() < 1e-14, "round trip {k}");
        }
        let mut motor = vec![0.0; 2 * n];
        let mut out = vec![0.0; 3 * n];
        let zero = vec![0.0; n];
        let mut input = vec![0.0; n];
        e.input(&zero, &zero, &mut motor, &mut input);
        e.nonlinear(&x, &y, &ddq, &zero, &zero, &input, &mut motor, &mut out);
        // The link rows are exact: N_y'' holds only the rounding of μ_k to its grid,
        // (μ_exact − μ̄) (z − y) (the coarse 4 % grid for the slow modes).
        for k in 0..n {
            let (mu_exact, mu) = (e.jacobi[k * n + k], e.coefficients[k].rates.mu);
            let expected = (mu_exact - mu) * (y[2 * n + k] - y[k]);
            let tolerance = 1e-9 * mu_exact * (y[2 * n + k].abs() + y[k].abs());
            assert!(
                (out[k] - expected).abs() < tolerance,
                "link row {k}: {} vs {expected}",
                out[k]
            );
        }
        // The motors differ (arm K = 5000, wrist K = 750), so r²K/J mixes the modes on the
        // motor side: N_z'' is the off-diagonal part of Wᵀ diag(r²K/J) W (plus the rounding
        // of its diagonal) applied to y − z; B/J and Km/J are equal on every joint.
        let a: Vec<f64> = (0..n)
            .map(|i| m.gear_ratio[i].powi(2) * m.joint_stiffness[i] / m.rotor_inertia[i])
            .collect();
        let mut largest: f64 = 0.0;
        for k in 0..n {
            let mixed: f64 = (0..n)
                .map(|j| {
                    let akj: f64 = (0..n).map(|i| e.w[i * n + k] * a[i] * e.w[i * n + j]).sum();
                    akj * (y[j] - y[2 * n + j])
                })
                .sum();
            let expected = mixed - e.coefficients[k].rates.a * (y[k] - y[2 * n + k]);
            let size = a[0] * y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                (out[n + k] - expected).abs() < 1e-12 * size,
                "motor row {k}: {} vs {expected}",
                out[n + k]
            );
            largest = largest.max(expected.abs());
        }
        assert!(largest > 1e-3, "the motor rows must mix: {largest}");
    }

    /// With all motors equal (the SCARA) the motor rows are diagonal too: N holds only
    /// rounding (of the stiff terms, and of the rates to their grid).
    #[test]
    fn equal_motors_leave_no_linear_part_in_n() {
        let robot = Robot::scara();
        let n = 4;
        let mut e = ExponentialRk4::new(&robot);
        let mut ws = crate::dynamics::Workspace::new(&robot);
        let q = [0.3, -0.5, 0.1, 0.7];
        let d = crate::dynamics::crba(&robot, &mut ws, &q).clone();
        let inv = d.clone().try_inverse().unwrap();
        let inv_rows: Vec<f64> = (0..n * n).map(|k| inv[(k / n, k % n)]).collect();
        e.prepare(&inv_rows, 1e-3, 5e-4);
        let x: Vec<f64> = (0..5 * n)
            .map(|k| ((k * 7 % 11) as f64 - 5.0) * 0.01)
            .collect();
        let mut y = vec![0.0; 5 * n];
        e.to_modal(&x, &mut y);
        let spring: Vec<f64> = (0..n)
            .map(|i| 750.0 * (0.01 * x[2 * n + i] - x[i]))
            .collect();
        let ddq: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| inv[(i, j)] * spring[j]).sum())
            .collect();
        let mut motor = vec![0.0; 2 * n];
        let mut out = vec![0.0; 3 * n];
        let mut input = vec![0.0; n];
        e.input(&[0.0; 4], &[0.0; 4], &mut motor, &mut input);
        e.ratios.equal_motors = false; // the general path, which must find N ≈ 0 itself
        e.nonlinear(
            &x, &y, &ddq, &[0.0; 4], &[0.0; 4], &input, &mut motor, &mut out,
        );
        let size = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, v) in out.iter().enumerate() {
            // μ up to 1.7e7, the rates' grid 2.4e-7 relative: |N| ≲ 1e-6 μ |y|.
            assert!(v.abs() < 2e-6 * 1.7e7 * size, "{k}: {v}");
        }
    }
}
