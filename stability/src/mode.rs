//! One mode of a linear system, as the report shows it.

use serde::Serialize;

use crate::eigen::{Complex64, Eigensystem};

/// A complex number in the JSON report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ComplexValue {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl From<Complex64> for ComplexValue {
    fn from(c: Complex64) -> Self {
        Self { re: c.re, im: c.im }
    }
}

/// A mode: its eigenvalue (discrete z and/or continuous s), what it means physically, and the
/// joint whose states take part in it most.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mode {
    /// Discrete eigenvalue λ of Φ (absent for a continuous-time system).
    pub z: Option<ComplexValue>,
    /// |λ| (discrete); `null` for a continuous-time system.
    pub modulus: Option<f64>,
    /// Continuous eigenvalue s; for a discrete mode the equivalent s = ln(λ)/h (principal
    /// branch: a mode faster than the Nyquist frequency π/h shows aliased).
    pub s: ComplexValue,
    /// ωn = |s| (rad/s).
    pub natural_frequency: f64,
    /// ωd = |Im s| (rad/s).
    pub damped_frequency: f64,
    /// ζ = −Re s / |s| (`null` for s = 0).
    pub damping_ratio: Option<f64>,
    /// The 1-based joint with the largest summed participation.
    pub joint: usize,
    /// Summed participation of each joint's states (sums to 1).
    pub joint_participation: Vec<f64>,
    /// The single state with the largest participation (e.g. `theta_m[1]`).
    pub dominant_state: String,
    /// Size of the eigenvalue cluster the mode belongs to (1: simple); the participation of
    /// a cluster is shared by its members.
    pub multiplicity: usize,
}

impl Mode {
    fn build(
        z: Option<Complex64>,
        s: Complex64,
        participation: &[f64],
        multiplicity: usize,
        names: &[String],
        n: usize,
    ) -> Self {
        let mut joint_participation = vec![0.0; n];
        for (i, p) in participation.iter().enumerate() {
            // Every block of the state holds n entries, joint i % n.
            joint_participation[i % n] += p;
        }
        let joint = argmax(&joint_participation) + 1;
        let dominant_state = names[argmax(participation)].clone();
        // |s| below 1e-9 1/s (a period of 200 years) is a numerical zero: no damping ratio.
        let s = if is_numerical_zero(s) {
            Complex64::new(0.0, 0.0)
        } else {
            s
        };
        let wn = s.norm();
        Self {
            z: z.map(ComplexValue::from),
            modulus: z.map(|z| z.norm()),
            s: s.into(),
            natural_frequency: wn,
            damped_frequency: s.im.abs(),
            damping_ratio: (wn > 0.0).then(|| -s.re / wn),
            joint,
            joint_participation,
            dominant_state,
            multiplicity,
        }
    }

    /// The modes of a discrete system (Φ with step h), sorted by |λ| descending; of each
    /// complex-conjugate pair only the member with Im λ ≥ 0 is kept. A numerical zero s
    /// (λ ≈ 1) is kept whatever the sign of its rounding-level imaginary part: a multiple zero
    /// eigenvalue may come out as a pair ±ε i, and both members are modes.
    pub fn discrete(es: &Eigensystem, h: f64, names: &[String], n: usize) -> Vec<Self> {
        let mut modes: Vec<Self> = es
            .values
            .iter()
            .zip(es.participation.iter().zip(&es.multiplicity))
            .filter(|(l, _)| l.im >= 0.0 || is_numerical_zero(l.ln() / h))
            .map(|(&l, (p, &m))| Self::build(Some(l), l.ln() / h, p, m, names, n))
            .collect();
        modes.sort_by(|a, b| b.modulus.unwrap().total_cmp(&a.modulus.unwrap()));
        modes
    }

    /// The modes of a continuous system, sorted by Re s descending (slowest/least stable first);
    /// of each pair only Im s ≥ 0, and every numerical zero (as in [`discrete`](Self::discrete)).
    pub fn continuous(es: &Eigensystem, names: &[String], n: usize) -> Vec<Self> {
        let mut modes: Vec<Self> = es
            .values
            .iter()
            .zip(es.participation.iter().zip(&es.multiplicity))
            .filter(|(l, _)| l.im >= 0.0 || is_numerical_zero(**l))
            .map(|(&s, (p, &m))| Self::build(None, s, p, m, names, n))
            .collect();
        modes.sort_by(|a, b| b.s.re.total_cmp(&a.s.re));
        modes
    }
}

/// |s| below 1e-9 1/s (a period of 200 years): a numerical zero, no damping ratio.
fn is_numerical_zero(s: Complex64) -> bool {
    s.norm() < 1e-9
}

fn argmax(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, &x)| {
            if x > bv { (i, x) } else { (bi, bv) }
        })
        .0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fourfold zero that the QR iteration returns as two reals and a ±2e-14 i pair keeps all
    /// four members; of a genuine pair only the member with Im ≥ 0 is kept (continuous and, with
    /// λ = e^{s h}, discrete).
    #[test]
    fn a_numerical_zero_is_a_mode_whatever_its_imaginary_sign() {
        let values = [
            Complex64::new(0.0, 0.0),
            Complex64::new(1e-16, 0.0),
            Complex64::new(0.0, 2e-14),
            Complex64::new(0.0, -2e-14),
            Complex64::new(-1.0, 3.0),
            Complex64::new(-1.0, -3.0),
        ];
        let names: Vec<String> = (0..6).map(|i| format!("x[{}]", i + 1)).collect();
        let continuous = Eigensystem {
            values: values.to_vec(),
            participation: vec![vec![1.0 / 6.0; 6]; 6],
            multiplicity: vec![4, 4, 4, 4, 1, 1],
        };
        let modes = Mode::continuous(&continuous, &names, 1);
        assert_eq!(modes.len(), 5, "{modes:?}");
        assert_eq!(
            modes.iter().filter(|m| m.natural_frequency == 0.0).count(),
            4
        );
        let h = 1e-3;
        let discrete = Eigensystem {
            values: values.iter().map(|s| (*s * h).exp()).collect(),
            ..continuous
        };
        assert_eq!(Mode::discrete(&discrete, h, &names, 1).len(), 5);
    }
}
