//! The sampled-data closed loop of docs/MODEL.md §2, linearised: plant (exact ZOH) + n decentralised
//! DAFCs (forward Euler), z_{k+1} = Φ z_k.

use controllers::dafc::{DafcParams, LinearisedStateSpace, Symmetric2};
use nalgebra::DMatrix;

use crate::eigen::spectral_radius;
use crate::{Error, OperatingPoint, ZohDiscretisation};

/// The gains shared by every joint's DAFC (docs/MODEL.md §2): kp, kd of (23)–(28), k1 of (14)–(15),
/// Q and the Lyapunov solution P of (28).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DafcGains {
    /// kp.
    pub kp: f64,
    /// k_d.
    pub kd: f64,
    /// k_1.
    pub k1: f64,
    /// Q of (28).
    pub q: Symmetric2,
    /// P solved from (28).
    pub p: Symmetric2,
}

impl DafcGains {
    /// Validates the gains and the adaptation gains α (one per joint) with the controller
    /// crate's own checks ([`DafcParams::validate`]: kp, kd, k1, α positive and finite, Q and P
    /// positive definite) and solves (28).
    pub fn new(kp: f64, kd: f64, k1: f64, q: Symmetric2, alpha: &[f64]) -> Result<Self, Error> {
        let mut params = DafcParams::with_alphas(alpha);
        params.kp = kp;
        params.kd = kd;
        params.k1 = k1;
        params.q = q;
        let p = params.validate()?;
        Ok(Self { kp, kd, k1, q, p })
    }
}

/// The linearised sampled-data loop of docs/MODEL.md §2 about an [`OperatingPoint`].
///
/// State z (7n), blocks of n in this order:
/// `δq, δq', δθm, δθm', δIa` (the plant, eq. (6)), `∫e` and `δŷ5` (each joint's DAFC).
///
/// At t_k the DAFC output is v_k = ŷ5_k (+ the holding voltage, absorbed in the operating
/// point); the plant advances with v_k held (exact ZOH) and each DAFC advances by forward Euler
/// at the t_k values with e_k = −δq_k, e'_k = −δq'_k (q_ref, dq_ref are inputs, not states):
///
/// ```text
/// x_{k+1}    = Ad x_k + Bd ŷ5_k
/// ∫e_{k+1}   = ∫e_k + h e_k                                             docs/MODEL.md §2
/// ŷ5_{k+1}   = ŷ5_k + h α [P22 e'_k + (P12 + k1 P22) e_k + k1 P12 ∫e_k]  (31) with ψ5 = 1
/// ```
///
/// The eight other centres ŷ_l (l ≠ 5) of each joint are, to first order about zero error,
/// integrators with no input and no effect on v (ψ_l(0) = 0, ∇ψ_l(0) = 0): eigenvalues exactly 1
/// that neither the plant nor the other states see. They are left out; Φ holds the 7n modes that
/// decide stability.
#[derive(Debug, Clone)]
pub struct SampledLoop {
    n: usize,
    zoh: ZohDiscretisation,
    gains: DafcGains,
}

impl SampledLoop {
    /// Discretises the linearised plant exactly over the communication step `h`.
    pub fn new(op: &OperatingPoint, h: f64, gains: DafcGains) -> Result<Self, Error> {
        let zoh = ZohDiscretisation::new(&op.a, &op.b, h)?;
        Ok(Self {
            n: op.joint_count(),
            zoh,
            gains,
        })
    }

    /// Number of joints n.
    pub fn joint_count(&self) -> usize {
        self.n
    }

    /// The communication step h (s).
    pub fn step(&self) -> f64 {
        self.zoh.h
    }

    /// The shared DAFC gains.
    pub fn gains(&self) -> &DafcGains {
        &self.gains
    }

    /// The ZOH-discretised plant.
    pub fn plant(&self) -> &ZohDiscretisation {
        &self.zoh
    }

    /// Φ for adaptation gains `alpha` (one per joint, positive).
    pub fn matrix(&self, alpha: &[f64]) -> DMatrix<f64> {
        let n = self.n;
        assert_eq!(alpha.len(), n, "one adaptation gain per joint");
        let h = self.zoh.h;
        let (ie, y5) = (5 * n, 6 * n);
        let mut phi = DMatrix::zeros(7 * n, 7 * n);
        phi.view_mut((0, 0), (5 * n, 5 * n)).copy_from(&self.zoh.ad);
        for (j, &a) in alpha.iter().enumerate() {
            // The controller crate's own linearisation and its forward-Euler sampling, the
            // update Dafc::advance runs (docs/MODEL.md §2): z = (∫e, ŷ5), w = (e, e').
            let ss = LinearisedStateSpace::new(a, self.gains.k1, self.gains.p);
            let (ad, bd) = ss.forward_euler(h);
            let (q, dq) = (j, n + j);
            let rows = [ie + j, y5 + j];
            for (r, &row) in rows.iter().enumerate() {
                phi[(row, ie + j)] = ad[r][0];
                phi[(row, y5 + j)] = ad[r][1];
                // w = (e, e') = (−δq, −δq') about q_ref = q0, dq_ref = 0.
                phi[(row, q)] -= bd[r][0];
                phi[(row, dq)] -= bd[r][1];
            }
            // v_j = c z + d w (d = 0 at first order: no direct feedthrough of the deviation).
            for i in 0..5 * n {
                let b = self.zoh.bd[(i, j)];
                phi[(i, ie + j)] += b * ss.c[0];
                phi[(i, y5 + j)] += b * ss.c[1];
                phi[(i, q)] -= b * ss.d[0];
                phi[(i, dq)] -= b * ss.d[1];
            }
        }
        phi
    }

    /// Spectral radius of Φ(α); the loop is stable iff it is below 1.
    pub fn spectral_radius(&self, alpha: &[f64]) -> Result<f64, Error> {
        spectral_radius(&self.matrix(alpha), "closed-loop matrix")
    }

    /// Names of the 7n states of Φ, 1-based joints: `q[1]`…, `dq[1]`…, `theta_m[1]`…,
    /// `dtheta_m[1]`…, `i_a[1]`…, `int_e[1]`…, `yhat[1,5]`….
    pub fn state_names(n: usize) -> Vec<String> {
        let blocks = ["q", "dq", "theta_m", "dtheta_m", "i_a", "int_e"];
        let mut names = Vec::with_capacity(7 * n);
        for b in blocks {
            names.extend((1..=n).map(|j| format!("{b}[{j}]")));
        }
        names.extend((1..=n).map(|j| format!("yhat[{j},5]")));
        names
    }
}
