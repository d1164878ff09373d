//! Exact zero-order-hold discretisation (docs/MODEL.md §1, §2: the plant integrates each communication
//! step with the voltage held constant).

use nalgebra::DMatrix;

use crate::Error;
use crate::balance::Balancing;

/// The plant sampled with a zero-order hold over one communication step h:
/// x_{k+1} = Ad x_k + Bd v_k, exact for the linear system x' = A x + B v with v held.
#[derive(Debug, Clone)]
pub struct ZohDiscretisation {
    /// Ad = e^{A h}.
    pub ad: DMatrix<f64>,
    /// Bd = ∫₀ʰ e^{A τ} dτ B.
    pub bd: DMatrix<f64>,
    /// The step h (s).
    pub h: f64,
}

impl ZohDiscretisation {
    /// Discretises (A, B) exactly over `h` from the exponential of the augmented matrix
    ///
    /// ```text
    /// exp( [[A, B], [0, 0]] h ) = [[Ad, Bd], [0, I]]          (Van Loan 1978)
    /// ```
    ///
    /// computed by nalgebra's scaling and squaring with Padé approximants (Al-Mohy & Higham
    /// 2009) after an exact diagonal balancing (the SCARA's A has entries from 1e-3 h to 1.7e4
    /// after multiplying by h = 1 ms; balanced, its norm is about ωh ≈ 4).
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>, h: f64) -> Result<Self, Error> {
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::Step { h });
        }
        let n = a.nrows();
        let m = b.ncols();
        assert_eq!(a.ncols(), n, "A must be square");
        assert_eq!(b.nrows(), n, "B must have as many rows as A");
        let mut aug = DMatrix::zeros(n + m, n + m);
        aug.view_mut((0, 0), (n, n)).copy_from(&(a * h));
        aug.view_mut((0, n), (n, m)).copy_from(&(b * h));
        let balancing = Balancing::new(&aug);
        let e = balancing.restore(&balancing.balanced.exp());
        Ok(Self {
            ad: e.view((0, 0), (n, n)).into_owned(),
            bd: e.view((0, n), (n, m)).into_owned(),
            h,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// x' = a x + b v: Ad = e^{ah}, Bd = (e^{ah} − 1)/a · b.
    #[test]
    fn scalar_system_matches_the_analytic_discretisation() {
        for (a, b, h) in [(-3.0, 2.0, 0.1), (0.7, -1.5, 0.25), (-1350.0, 1000.0, 1e-3)] {
            let d = ZohDiscretisation::new(
                &DMatrix::from_element(1, 1, a),
                &DMatrix::from_element(1, 1, b),
                h,
            )
            .unwrap();
            let ad = (a * h).exp();
            assert_relative_eq!(d.ad[(0, 0)], ad, max_relative = 1e-13);
            assert_relative_eq!(d.bd[(0, 0)], (ad - 1.0) / a * b, max_relative = 1e-12);
        }
        // a = 0 (the plant's position integrator): Ad = 1, Bd = b h.
        let d = ZohDiscretisation::new(
            &DMatrix::from_element(1, 1, 0.0),
            &DMatrix::from_element(1, 1, 4.0),
            0.5,
        )
        .unwrap();
        assert_eq!(d.ad[(0, 0)], 1.0);
        assert_relative_eq!(d.bd[(0, 0)], 2.0, max_relative = 1e-15);
    }

    /// RK4 with 20 000 substeps of x' = A x + B v, v held, from x0; the error (≈ (ωΔt)⁴) is
    /// far below the tolerance.
    fn rk4(a: &DMatrix<f64>, b: &DMatrix<f64>, x0: &[f64], v: &[f64], h: f64) -> Vec<f64> {
        let steps = 20_000;
        let dt = h / steps as f64;
        let bv = b * nalgebra::DVector::from_column_slice(v);
        let f = |x: &nalgebra::DVector<f64>| a * x + &bv;
        let mut x = nalgebra::DVector::from_column_slice(x0);
        for _ in 0..steps {
            let k1 = f(&x);
            let k2 = f(&(&x + &k1 * (0.5 * dt)));
            let k3 = f(&(&x + &k2 * (0.5 * dt)));
            let k4 = f(&(&x + &k3 * dt));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
        x.as_slice().to_vec()
    }

    /// A lightly damped, badly scaled 2×2 oscillator (ω ≈ 4176 rad/s, the SCARA's joint-4
    /// link) against a fine-step integration, column by column of [Ad, Bd].
    #[test]
    fn stiff_2x2_system_matches_fine_step_integration() {
        let w2 = 4176.0_f64.powi(2);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w2, -2.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 3.0e3]);
        let h = 1e-3;
        let d = ZohDiscretisation::new(&a, &b, h).unwrap();
        for (col, x0) in [[1.0, 0.0], [0.0, 1.0]].iter().enumerate() {
            let x = rk4(&a, &b, x0, &[0.0], h);
            for (row, (&xr, scale)) in x.iter().zip([1.0, 4176.0]).enumerate() {
                assert!(
                    (d.ad[(row, col)] - xr).abs() < 1e-9 * scale,
                    "Ad[{row},{col}] = {} vs {xr}",
                    d.ad[(row, col)],
                );
            }
        }
        let x = rk4(&a, &b, &[0.0, 0.0], &[1.0], h);
        for (row, &xr) in x.iter().enumerate() {
            assert_relative_eq!(d.bd[(row, 0)], xr, max_relative = 1e-8);
        }
    }

    #[test]
    fn non_positive_step_is_an_error() {
        let a = DMatrix::from_element(1, 1, -1.0);
        for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                ZohDiscretisation::new(&a, &a, h),
                Err(Error::Step { .. })
            ));
        }
    }
}
