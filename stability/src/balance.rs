//! Diagonal balancing of a square matrix (Parlett & Reinsch 1969; LAPACK `dgebal` without
//! permutations).
//!
//! The linearised plant mixes states of very different scales (θm ≈ q / r, the joint-4 link's
//! K/D₄₄ ≈ 1.7e7 s⁻² next to entries of order 1), so its matrices are badly balanced. A
//! similarity D⁻¹ M D with D a diagonal of powers of two changes no eigenvalue, is exact in
//! floating point, and makes row and column norms comparable, which is what the Schur iteration
//! and the scaling-and-squaring exponential need to be accurate.

use nalgebra::DMatrix;

/// A diagonal similarity D⁻¹ M D that balances M.
#[derive(Debug, Clone)]
pub(crate) struct Balancing {
    /// The diagonal of D (powers of two).
    pub(crate) scale: Vec<f64>,
    /// D⁻¹ M D.
    pub(crate) balanced: DMatrix<f64>,
}

impl Balancing {
    /// Balances `m` (square): rows and columns i are scaled by 1/dᵢ and dᵢ until the
    /// off-diagonal 1-norms of row i and column i agree within a factor of 2.
    pub(crate) fn new(m: &DMatrix<f64>) -> Self {
        const RADIX: f64 = 2.0;
        let n = m.nrows();
        assert_eq!(n, m.ncols(), "balancing needs a square matrix");
        let mut b = m.clone();
        let mut scale = vec![1.0; n];
        // Sweeps until no scaling changes the row + column norm by 5 % (LAPACK's factor 0.95);
        // each sweep only multiplies by powers of two, so it is exact and it terminates.
        for _sweep in 0..100 {
            let mut converged = true;
            for i in 0..n {
                let (mut c, mut r) = (0.0, 0.0);
                for j in 0..n {
                    if j != i {
                        c += b[(j, i)].abs();
                        r += b[(i, j)].abs();
                    }
                }
                if c == 0.0 || r == 0.0 {
                    continue;
                }
                let s = c + r;
                let mut f = 1.0;
                let mut cc = c;
                let mut rr = r;
                while cc < rr / RADIX {
                    f *= RADIX;
                    cc *= RADIX;
                    rr /= RADIX;
                }
                while cc > rr * RADIX {
                    f /= RADIX;
                    cc /= RADIX;
                    rr *= RADIX;
                }
                if cc + rr < 0.95 * s {
                    converged = false;
                    scale[i] *= f;
                    for j in 0..n {
                        b[(i, j)] /= f;
                        b[(j, i)] *= f;
                    }
                }
            }
            if converged {
                break;
            }
        }
        Self { scale, balanced: b }
    }

    /// Undoes the similarity on a matrix function F of the balanced matrix:
    /// F(M) = D F(D⁻¹ M D) D⁻¹.
    pub(crate) fn restore(&self, f_of_balanced: &DMatrix<f64>) -> DMatrix<f64> {
        let d = &self.scale;
        DMatrix::from_fn(f_of_balanced.nrows(), f_of_balanced.ncols(), |i, j| {
            d[i] * f_of_balanced[(i, j)] / d[j]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn balancing_is_a_similarity_that_evens_the_norms() {
        // A stiff oscillator block: x'' = -1.7e7 x with a tiny coupling, like the joint-4 link.
        let m = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, -1.7e7, -0.1, 3.0, 1e-4, 0.0, -5.0]);
        let b = Balancing::new(&m);
        // Scales are powers of two.
        for d in &b.scale {
            assert_eq!(d.log2().fract(), 0.0);
        }
        // D⁻¹ M D reproduced entry by entry, and back.
        let back = b.restore(&b.balanced);
        for (x, y) in back.iter().zip(m.iter()) {
            assert_relative_eq!(*x, *y, max_relative = 1e-15);
        }
        // Row/column norms of the oscillator now within a factor 4 (they were 1.7e7 apart).
        let ratio = b.balanced[(1, 0)].abs() / b.balanced[(0, 1)].abs();
        assert!((0.25..=4.0).contains(&ratio), "ratio {ratio}");
    }
}
