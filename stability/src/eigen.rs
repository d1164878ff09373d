//! Eigenvalues of a real square matrix and the modal participation factors of its states.

use nalgebra::{Complex, DMatrix, Hessenberg};

use crate::Error;
use crate::balance::Balancing;
use crate::hqr::hessenberg_eigenvalues;

/// Complex eigenvalue type.
pub type Complex64 = Complex<f64>;

/// Eigenvalues and participation factors of a real square matrix M.
#[derive(Debug, Clone)]
pub struct Eigensystem {
    /// The eigenvalues, in the order the QR iteration gives them.
    pub values: Vec<Complex64>,
    /// `participation[k][i]`: participation factor of state i in mode k (Pérez-Arriaga,
    /// Verghese & Schweppe 1982): |wᵢ vᵢ| / Σⱼ |wⱼ vⱼ| with v, w the right and left
    /// eigenvectors of λₖ. It sums to 1 over the states and, unlike the eigenvector itself, does
    /// not depend on the states' units (it is invariant under diagonal scaling). For a cluster of
    /// m equal eigenvalues (e.g. the plant's n position integrators at s = 0), where single
    /// eigenvectors are not defined, it is the diagonal of the cluster's spectral projector
    /// V (WᵀV)⁻¹ Wᵀ, the same for every member.
    pub participation: Vec<Vec<f64>>,
    /// `multiplicity[k]`: size of the cluster λₖ belongs to (1: a simple eigenvalue).
    pub multiplicity: Vec<usize>,
}

impl Eigensystem {
    /// Eigenvalues of `m` (balanced, Hessenberg, QR) and, when `with_participation`, the
    /// participation factors from inverse (subspace) iteration on the balanced matrix.
    pub fn new(
        m: &DMatrix<f64>,
        what: &'static str,
        with_participation: bool,
    ) -> Result<Self, Error> {
        let values = eigenvalues(m, what)?;
        let bal = Balancing::new(m);
        let norm = bal
            .balanced
            .iter()
            .map(|x| x.abs())
            .fold(0.0, f64::max)
            .max(1.0);
        // Eigenvalues closer than this are one cluster: far below any physical splitting here
        // (the SCARA's nearest distinct pair differs by ~1e-7 relative), far above rounding.
        let tolerance = 1e-12 * norm;
        let mut cluster = vec![usize::MAX; values.len()];
        let mut clusters: Vec<Vec<usize>> = Vec::new();
        for k in 0..values.len() {
            if cluster[k] != usize::MAX {
                continue;
            }
            let members: Vec<usize> = (k..values.len())
                .filter(|&j| {
                    cluster[j] == usize::MAX && (values[j] - values[k]).norm() <= tolerance
                })
                .collect();
            for &j in &members {
                cluster[j] = clusters.len();
            }
            clusters.push(members);
        }
        let multiplicity = cluster.iter().map(|&c| clusters[c].len()).collect();
        let participation = if with_participation {
            let per_cluster: Vec<Vec<f64>> = clusters
                .iter()
                .map(|members| {
                    let centre = members.iter().map(|&j| values[j]).sum::<Complex64>()
                        / Complex64::new(members.len() as f64, 0.0);
                    participation_factors(&bal.balanced, centre, members.len(), norm)
                })
                .collect();
            cluster.iter().map(|&c| per_cluster[c].clone()).collect()
        } else {
            Vec::new()
        };
        Ok(Self {
            values,
            participation,
            multiplicity,
        })
    }
}

/// Eigenvalues of a real square matrix: exact balancing, Householder reduction to Hessenberg
/// form, then the Francis double-shift QR iteration with exceptional shifts (EISPACK `hqr`).
pub fn eigenvalues(m: &DMatrix<f64>, what: &'static str) -> Result<Vec<Complex64>, Error> {
    let n = m.nrows();
    let bal = Balancing::new(m);
    let h = Hessenberg::new(bal.balanced).unpack_h();
    hessenberg_eigenvalues(&h).ok_or(Error::EigenNoConvergence { what, dimension: n })
}

/// The largest |λ| of a real square matrix.
pub fn spectral_radius(m: &DMatrix<f64>, what: &'static str) -> Result<f64, Error> {
    Ok(eigenvalues(m, what)?
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max))
}

/// Participation factors of the cluster of `size` eigenvalues at `lambda` of `m` (max |entry|
/// `norm`): right and left invariant subspaces V, W by three steps of inverse subspace
/// iteration with a shift a hair off λ, then the diagonal of V (WᵀV)⁻¹ Wᵀ.
fn participation_factors(m: &DMatrix<f64>, lambda: Complex64, size: usize, norm: f64) -> Vec<f64> {
    let n = m.nrows();
    let shift = lambda + Complex64::new(1e-11, 1e-11) * norm;
    let shifted = |t: bool| {
        DMatrix::from_fn(n, n, |i, j| {
            let x = if t { m[(j, i)] } else { m[(i, j)] };
            Complex64::new(x, 0.0)
                - if i == j {
                    shift
                } else {
                    Complex64::new(0.0, 0.0)
                }
        })
    };
    let iterate = |a: DMatrix<Complex64>| -> Option<DMatrix<Complex64>> {
        let lu = a.lu();
        // Start vectors with no special structure (all-ones can be orthogonal to a mode).
        let mut x = DMatrix::from_fn(n, size, |i, j| {
            Complex64::new(
                1.0 + 0.1 * i as f64 + 0.37 * (i * j) as f64 % 1.0,
                0.05 * (i + j) as f64,
            )
        });
        for _ in 0..3 {
            x = lu.solve(&x)?;
            if !x.iter().all(|c| c.re.is_finite() && c.im.is_finite()) {
                return None;
            }
            x = x.qr().q();
        }
        Some(x)
    };
    let nan = || vec![f64::NAN; n];
    let (Some(v), Some(w)) = (iterate(shifted(false)), iterate(shifted(true))) else {
        return nan();
    };
    // Wᵀ (plain transpose: left eigenvectors satisfy wᵀ M = λ wᵀ).
    let wt = w.transpose();
    let Some(inner) = (&wt * &v).try_inverse() else {
        return nan();
    };
    let vi = &v * inner;
    let p: Vec<f64> = (0..n)
        .map(|i| (vi.row(i) * wt.column(i))[(0, 0)].norm())
        .collect();
    let total: f64 = p.iter().sum();
    p.into_iter().map(|x| x / total).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::DVector;

    #[test]
    fn eigenvalues_of_a_known_matrix() {
        // Block diagonal: rotation-scaling with λ = 0.9 ± 0.3i, and 0.5, on badly scaled states.
        let t = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 1e4, 1e-3]));
        let core = DMatrix::from_row_slice(3, 3, &[0.9, -0.3, 0.0, 0.3, 0.9, 0.0, 0.0, 0.0, 0.5]);
        let m = &t * core * t.clone().try_inverse().unwrap();
        let mut ev = eigenvalues(&m, "test").unwrap();
        ev.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        assert_relative_eq!(ev[0].re, 0.5, epsilon = 1e-14);
        assert_relative_eq!(ev[1].re, 0.9, epsilon = 1e-14);
        assert_relative_eq!(ev[1].im.abs(), 0.3, epsilon = 1e-14);
        assert_relative_eq!(
            spectral_radius(&m, "test").unwrap(),
            0.9_f64.hypot(0.3),
            epsilon = 1e-14
        );
    }

    /// A tight cluster near 1 (the kind of spectrum the closed loop has: slow integrator modes
    /// and lightly damped pairs within 1e-3 of 1), hidden by a dense similarity.
    #[test]
    fn clustered_spectrum_near_one_converges_accurately() {
        let n = 24;
        let mut core = DMatrix::<f64>::zeros(n, n);
        let mut want = Vec::new();
        for k in 0..n / 2 {
            let (re, im) = (1.0 - 1e-4 * (k as f64 + 1.0), 1e-4 * (k % 3) as f64);
            let (i, j) = (2 * k, 2 * k + 1);
            core[(i, i)] = re;
            core[(j, j)] = re;
            core[(i, j)] = -im;
            core[(j, i)] = im;
            // Couple each block weakly to the next, upper-triangularly (eigenvalues unchanged;
            // a strong coupling would make them ill-conditioned, (coupling / gap)^k).
            if j + 1 < n {
                core[(j, j + 1)] = 1e-5;
            }
            want.push(Complex64::new(re, im));
            want.push(Complex64::new(re, -im));
        }
        let t = DMatrix::from_fn(n, n, |i, j| {
            let x = ((i * 37 + j * 11) % 17) as f64 / 17.0 - 0.5;
            if i == j { 2.0 + x } else { 0.2 * x }
        });
        let m = &t * core * t.clone().try_inverse().unwrap();
        let got = eigenvalues(&m, "test").unwrap();
        for w in &want {
            let d = got
                .iter()
                .map(|g| (g - w).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(d < 1e-11, "{w} missing (nearest {d:e})");
        }
    }

    #[test]
    fn participation_picks_the_states_of_each_mode() {
        // Two weakly coupled subsystems: states 0–1 (λ ≈ 0.9 ± 0.3i), state 2 (λ ≈ 0.5).
        let m = DMatrix::from_row_slice(3, 3, &[0.9, -0.3, 1e-4, 0.3, 0.9, 0.0, 1e-4, 0.0, 0.5]);
        let es = Eigensystem::new(&m, "test", true).unwrap();
        for (l, p) in es.values.iter().zip(&es.participation) {
            assert_relative_eq!(p.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            if (l.re - 0.5).abs() < 1e-3 {
                assert!(p[2] > 0.999, "{p:?}");
            } else {
                assert_relative_eq!(p[0], 0.5, epsilon = 1e-3);
                assert_relative_eq!(p[1], 0.5, epsilon = 1e-3);
            }
        }
    }
}
