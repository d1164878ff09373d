//! Eigenvalues of a real upper Hessenberg matrix by the Francis double-shift QR iteration with
//! exceptional shifts: EISPACK's `hqr` (Martin, Peters & Wilkinson 1970) in the form of
//! Press et al., *Numerical Recipes* §11.6.
//!
//! nalgebra's `Schur` has no exceptional shifts and stalls on some of the closed-loop matrices
//! here (clusters of eigenvalues near 1: the joints' slow integrator modes), which the window
//! scans cannot afford; this iteration is the long-proven one.
//!
//! The indices follow the reference (1-based) so it can be checked line by line, hence:
#![allow(clippy::needless_range_loop)]

use nalgebra::{Complex, DMatrix};

/// Exceptional shift every this many iterations on one eigenvalue (LAPACK `dlahqr`: KEXSH).
const EXCEPTIONAL_SHIFT_EVERY: usize = 10;

/// The eigenvalues of the upper Hessenberg matrix `h` (entries below the subdiagonal are
/// ignored), or `None` if the iterations exceed LAPACK's budget of 30 · max(10, n).
pub(crate) fn hessenberg_eigenvalues(h: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = h.nrows();
    // 1-based copy, so the code follows the reference line by line.
    let mut a = vec![vec![0.0; n + 1]; n + 1];
    for i in 1..=n {
        for j in 1..=n {
            a[i][j] = h[(i - 1, j - 1)];
        }
    }
    let mut wr = vec![0.0; n + 1];
    let mut wi = vec![0.0; n + 1];
    let mut anorm = 0.0;
    for i in 1..=n {
        for j in (i.max(2) - 1)..=n {
            anorm += a[i][j].abs();
        }
    }
    // Total iteration budget of LAPACK `dlahqr`: 30 · max(10, n).
    let mut budget = 30 * n.max(10);
    let mut nn = n;
    let mut t = 0.0;
    while nn >= 1 {
        let mut its = 0;
        loop {
            // Look for a single small subdiagonal element.
            let mut l = nn;
            while l >= 2 {
                let mut s = a[l - 1][l - 1].abs() + a[l][l].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[l][l - 1].abs() + s == s {
                    a[l][l - 1] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = a[nn][nn];
            if l == nn {
                // One root found.
                wr[nn] = x + t;
                wi[nn] = 0.0;
                nn -= 1;
            } else {
                let mut y = a[nn - 1][nn - 1];
                let mut w = a[nn][nn - 1] * a[nn - 1][nn];
                if l == nn - 1 {
                    // Two roots found.
                    let p = 0.5 * (y - x);
                    let q = p * p + w;
                    let mut z = q.abs().sqrt();
                    x += t;
                    if q >= 0.0 {
                        z = p + z.copysign(p);
                        wr[nn - 1] = x + z;
                        wr[nn] = x + z;
                        if z != 0.0 {
                            wr[nn] = x - w / z;
                        }
                        wi[nn - 1] = 0.0;
                        wi[nn] = 0.0;
                    } else {
                        wr[nn - 1] = x + p;
                        wr[nn] = x + p;
                        wi[nn - 1] = -z;
                        wi[nn] = z;
                    }
                    nn = nn.saturating_sub(2);
                } else {
                    // No roots found yet: continue iteration.
                    if budget == 0 {
                        return None;
                    }
                    budget -= 1;
                    if its > 0 && its % EXCEPTIONAL_SHIFT_EVERY == 0 {
                        // Exceptional shift.
                        t += x;
                        for (i, row) in a.iter_mut().enumerate().take(nn + 1).skip(1) {
                            row[i] -= x;
                        }
                        let s = a[nn][nn - 1].abs() + a[nn - 1][nn - 2].abs();
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    // Form the shift and look for two consecutive small subdiagonal elements.
                    let mut m = nn - 2;
                    let (mut p, mut q, mut r);
                    loop {
                        let z = a[m][m];
                        r = x - z;
                        let s = y - z;
                        p = (r * s - w) / a[m + 1][m] + a[m][m + 1];
                        q = a[m + 1][m + 1] - z - r - s;
                        r = a[m + 2][m + 1];
                        let s = p.abs() + q.abs() + r.abs();
                        p /= s;
                        q /= s;
                        r /= s;
                        if m == l {
                            break;
                        }
                        let u = a[m][m - 1].abs() * (q.abs() + r.abs());
                        let v = p.abs() * (a[m - 1][m - 1].abs() + z.abs() + a[m + 1][m + 1].abs());
                        if u + v == v {
                            break;
                        }
                        m -= 1;
                    }
                    for i in (m + 2)..=nn {
                        a[i][i - 2] = 0.0;
                        if i != m + 2 {
                            a[i][i - 3] = 0.0;
                        }
                    }
                    // Double QR step on rows l..nn and columns m..nn.
                    let mut k = m;
                    while k < nn {
                        if k != m {
                            p = a[k][k - 1];
                            q = a[k + 1][k - 1];
                            r = if k != nn - 1 { a[k + 2][k - 1] } else { 0.0 };
                            x = p.abs() + q.abs() + r.abs();
                            if x != 0.0 {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        let s = (p * p + q * q + r * r).sqrt().copysign(p);
                        if s != 0.0 {
                            if k == m {
                                if l != m {
                                    a[k][k - 1] = -a[k][k - 1];
                                }
                            } else {
                                a[k][k - 1] = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            let z = r / s;
                            q /= p;
                            r /= p;
                            for j in k..=nn {
                                let mut pj = a[k][j] + q * a[k + 1][j];
                                if k != nn - 1 {
                                    pj += r * a[k + 2][j];
                                    a[k + 2][j] -= pj * z;
                                }
                                a[k + 1][j] -= pj * y;
                                a[k][j] -= pj * x;
                            }
                            let mmin = nn.min(k + 3);
                            for row in a.iter_mut().take(mmin + 1).skip(l) {
                                let mut pi = x * row[k] + y * row[k + 1];
                                if k != nn - 1 {
                                    pi += z * row[k + 2];
                                    row[k + 2] -= pi * r;
                                }
                                row[k + 1] -= pi * q;
                                row[k] -= pi;
                            }
                        }
                        k += 1;
                    }
                }
            }
            // NR: `while (l < nn - 1)`; with nn possibly 0 after a deflation, compare safely.
            if nn == 0 || l + 1 >= nn {
                break;
            }
        }
    }
    Some((1..=n).map(|i| Complex::new(wr[i], wi[i])).collect())
}
