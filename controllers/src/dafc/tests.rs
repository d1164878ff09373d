//! Unit tests of the DAFC (docs/MODEL.md §2). Each test compares against an independent transcription
//! or an analytic result, so that a wrong implementation fails it.

use approx::assert_relative_eq;
use nalgebra::{Matrix2, Matrix4, Vector4};

use super::*;
use crate::joint::Error as JointError;

/// Eq. (18) for μ_P transcribed by explicit intervals, with the upper piece expanded
/// (1 − 2(x − 1)² = −2x² + 4x − 1).
fn paper_mu_p(x: f64) -> f64 {
    match x {
        x if x < 0.0 => 0.0,
        x if (0.0..0.5).contains(&x) => 2.0 * x.powi(2),
        x if (0.5..1.0).contains(&x) => -2.0 * x.powi(2) + 4.0 * x - 1.0,
        _ => 1.0,
    }
}

/// Eq. (18) for μ_N transcribed from the paper's own cases (not as a mirror), expanded
/// (1 − 2(x + 1)² = −2x² − 4x − 1).
fn paper_mu_n(x: f64) -> f64 {
    match x {
        x if x <= -1.0 => 1.0,
        x if (-1.0..-0.5).contains(&x) => -2.0 * x.powi(2) - 4.0 * x - 1.0,
        x if (-0.5..0.0).contains(&x) => 2.0 * x.powi(2),
        _ => 0.0,
    }
}

/// Eq. (18) for μ_Z written as exp(−½ (x/σ)²).
fn paper_mu_z(x: f64, sigma: f64) -> f64 {
    (-0.5 * (x / sigma).powi(2)).exp()
}

/// Eq. (21) with the nine-term denominator written out (no factorisation).
fn paper_psi(x1: f64, x2: f64, sigma: f64) -> [f64; 9] {
    let set = |s: usize, x: f64| match s {
        1 => paper_mu_n(x),
        2 => paper_mu_z(x, sigma),
        3 => paper_mu_p(x),
        _ => unreachable!(),
    };
    let mut num = [0.0; 9];
    for a in 1..=3 {
        for b in 1..=3 {
            let l = 3 * (a - 1) + b; // docs/MODEL.md §2
            num[l - 1] = set(a, x1) * set(b, x2);
        }
    }
    let den: f64 = num.iter().sum();
    num.map(|n| n / den)
}

fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
}

const BREAKPOINTS: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];

#[test]
fn membership_functions_match_eq_18() {
    for x in grid(-3.0, 3.0, 6000).chain(BREAKPOINTS) {
        assert_relative_eq!(mu_positive(x), paper_mu_p(x), epsilon = 1e-14);
        assert_relative_eq!(mu_negative(x), paper_mu_n(x), epsilon = 1e-14);
        for sigma in [0.3, 0.1, 1.7] {
            assert_relative_eq!(
                mu_zero(x, sigma),
                paper_mu_z(x, sigma),
                epsilon = 1e-15,
                max_relative = 1e-14
            );
        }
        let [n, z, p] = memberships(x, 0.3);
        assert_eq!((n, z, p), (mu_negative(x), mu_zero(x, 0.3), mu_positive(x)));
    }
    // A few values by hand.
    assert_eq!(mu_positive(0.25), 0.125);
    assert_eq!(mu_positive(0.75), 0.875);
    assert_eq!(mu_negative(-0.25), 0.125);
    assert_eq!(mu_negative(-0.75), 0.875);
    assert_eq!(mu_positive(0.5), 0.5);
    assert_relative_eq!(mu_zero(0.3, 0.3), (-0.5f64).exp(), max_relative = 1e-15);
    assert!(mu_positive(f64::NAN).is_nan());
    assert_eq!(mu_positive(f64::INFINITY), 1.0);
    assert_eq!(mu_negative(f64::NEG_INFINITY), 1.0);
}

#[test]
fn membership_functions_are_continuous_and_smooth_at_breakpoints() {
    let d = 1e-9;
    for b in BREAKPOINTS {
        for f in [mu_positive as fn(f64) -> f64, mu_negative] {
            // Values: the jump over 2d is at most (max slope 2) · 2d.
            assert!(
                (f(b + d) - f(b - d)).abs() <= 4.0 * d * (1.0 + 1e-6),
                "jump at {b}"
            );
            assert!((f(b) - f(b - d)).abs() <= 2.0 * d * (1.0 + 1e-6));
            // Slopes (the S-spline is C¹): one-sided difference quotients agree.
            let h = 1e-6;
            let left = (f(b) - f(b - h)) / h;
            let right = (f(b + h) - f(b)) / h;
            assert!(
                (left - right).abs() < 1e-5,
                "kink at {b}: {left} vs {right}"
            );
        }
    }
}

#[test]
fn psi_is_a_partition_of_unity_and_matches_eq_21() {
    for sigma in [0.3, 0.05, 2.0] {
        for x1 in grid(-3.0, 3.0, 120) {
            for x2 in grid(-3.0, 3.0, 120) {
                let p = psi(x1, x2, sigma);
                let r = paper_psi(x1, x2, sigma);
                assert!(p.iter().all(|&v| v >= 0.0), "negative ψ at ({x1}, {x2})");
                assert_relative_eq!(p.iter().sum::<f64>(), 1.0, epsilon = 1e-14);
                for l in 0..9 {
                    assert_relative_eq!(p[l], r[l], epsilon = 1e-15, max_relative = 1e-13);
                }
            }
        }
    }
}

#[test]
fn psi_rule_numbering() {
    // At the origin only Z–Z (l = 5) fires, exactly.
    let p0 = psi(0.0, 0.0, 0.3);
    assert_eq!(p0[ZZ_RULE], 1.0);
    assert!(
        p0.iter()
            .enumerate()
            .all(|(l, &v)| l == ZZ_RULE || v == 0.0)
    );
    // l = 3(a − 1) + b, 1 = N, 2 = Z, 3 = P; far out, one rule dominates.
    let cases = [
        ((-5.0, -5.0), 1),
        ((-5.0, 0.0), 2),
        ((-5.0, 5.0), 3),
        ((0.0, -5.0), 4),
        ((0.0, 5.0), 6),
        ((5.0, -5.0), 7),
        ((5.0, 0.0), 8),
        ((5.0, 5.0), 9),
    ];
    for ((x1, x2), l) in cases {
        let p = psi(x1, x2, 0.3);
        assert!(p[l - 1] > 1.0 - 1e-12, "rule {l} at ({x1}, {x2}): {p:?}");
    }
}

/// Aᵀ P + P A + Q with nalgebra.
fn lyapunov_residual(kp: f64, kd: f64, q: Symmetric2, p: Symmetric2) -> Matrix2<f64> {
    let a = Matrix2::new(0.0, 1.0, -kp, -kd);
    let pm = Matrix2::new(p.m11, p.m12, p.m12, p.m22);
    let qm = Matrix2::new(q.m11, q.m12, q.m12, q.m22);
    a.transpose() * pm + pm * a + qm
}

/// Eq. (28) solved independently as a 4×4 linear system, (I ⊗ Aᵀ + Aᵀ ⊗ I) vec P = −vec Q.
fn lyapunov_kronecker(kp: f64, kd: f64, q: Symmetric2) -> Matrix2<f64> {
    let at = Matrix2::new(0.0, 1.0, -kp, -kd).transpose();
    let i = Matrix2::identity();
    let m: Matrix4<f64> = i.kronecker(&at) + at.kronecker(&i);
    let rhs = -Vector4::new(q.m11, q.m12, q.m12, q.m22); // column-major vec
    let x = m
        .lu()
        .solve(&rhs)
        .expect("A is Hurwitz, the system is regular");
    Matrix2::new(x[0], x[2], x[1], x[3])
}

const LYAPUNOV_CASES: [(f64, f64, Symmetric2); 6] = [
    (1.0, 1.0, Symmetric2::IDENTITY),
    (2.0, 3.0, Symmetric2::new(2.0, 0.5, 1.0)),
    (0.1, 5.0, Symmetric2::new(1.0, -0.9, 1.0)),
    (10.0, 0.2, Symmetric2::new(0.3, 0.1, 4.0)),
    (4.0, 4.0, Symmetric2::new(25.0, 0.0, 0.01)),
    (0.7, 1.3, Symmetric2::new(1.0, 0.999, 1.0)),
];

#[test]
fn lyapunov_solution_satisfies_eq_28() {
    for (kp, kd, q) in LYAPUNOV_CASES {
        let p = solve_lyapunov(kp, kd, q).unwrap();
        let r = lyapunov_residual(kp, kd, q, p);
        assert!(r.abs().max() < 1e-12, "residual {r} for kp {kp}, kd {kd}");
        assert!(p.is_positive_definite());
        let pk = lyapunov_kronecker(kp, kd, q);
        for (got, want) in [
            (p.m11, pk[(0, 0)]),
            (p.m12, pk[(0, 1)]),
            (p.m22, pk[(1, 1)]),
        ] {
            assert_relative_eq!(got, want, max_relative = 1e-12, epsilon = 1e-14);
        }
        assert_relative_eq!(pk[(0, 1)], pk[(1, 0)], max_relative = 1e-12);
        // P is positive definite: its eigenvalues (nalgebra) are positive.
        let eig = Matrix2::new(p.m11, p.m12, p.m12, p.m22).symmetric_eigenvalues();
        assert!(eig.iter().all(|&l| l > 0.0));
    }
    // The default by hand: kp = kd = 1, Q = I gives P = [[1.5, 0.5], [0.5, 1]].
    assert_eq!(
        solve_lyapunov(1.0, 1.0, Symmetric2::IDENTITY).unwrap(),
        Symmetric2::new(1.5, 0.5, 1.0)
    );
    assert_eq!(
        Dafc::new(DafcParams::default()).unwrap().lyapunov_p(),
        Symmetric2::new(1.5, 0.5, 1.0)
    );
}

#[test]
fn bad_q_and_p_are_errors() {
    for q in [
        Symmetric2::new(1.0, 1.0, 1.0),  // singular
        Symmetric2::new(1.0, 2.0, 1.0),  // indefinite
        Symmetric2::new(-1.0, 0.0, 1.0), // negative diagonal
        Symmetric2::new(0.0, 0.0, 1.0),  // semidefinite
        Symmetric2::new(-1.0, 0.0, -1.0),
        Symmetric2::new(f64::NAN, 0.0, 1.0),
        Symmetric2::new(1.0, 0.0, f64::INFINITY),
    ] {
        match solve_lyapunov(1.0, 1.0, q) {
            Err(Error::QNotPositiveDefinite { q11, q12, q22 }) => {
                let bits = |a: f64, b: f64| a.to_bits() == b.to_bits();
                assert!(bits(q11, q.m11) && bits(q12, q.m12) && bits(q22, q.m22));
            }
            other => panic!("{q:?}: {other:?}"),
        }
        let params = DafcParams {
            q,
            ..DafcParams::default()
        };
        assert!(matches!(
            Dafc::new(params),
            Err(Error::QNotPositiveDefinite { .. })
        ));
    }
    // A full matrix must be symmetric.
    assert_eq!(
        Symmetric2::try_from_matrix([[1.0, 0.2], [0.3, 1.0]]),
        Err(Error::QNotSymmetric { q12: 0.2, q21: 0.3 })
    );
    assert_eq!(
        Symmetric2::try_from_matrix([[1.0, 0.2], [0.2, 3.0]]),
        Ok(Symmetric2::new(1.0, 0.2, 3.0))
    );
    // Positive, finite gains whose P is not representable: kp kd underflows, P22 = ∞.
    let err = solve_lyapunov(1e-200, 1e-200, Symmetric2::IDENTITY).unwrap_err();
    assert!(
        matches!(err, Error::PNotPositiveDefinite { p22, kp, .. } if p22.is_infinite() && kp == 1e-200),
        "{err:?}"
    );
    let params = DafcParams {
        kp: 1e-200,
        kd: 1e-200,
        ..DafcParams::default()
    };
    assert!(matches!(
        Dafc::new(params),
        Err(Error::PNotPositiveDefinite { .. })
    ));
    // The definiteness test itself.
    assert!(!Symmetric2::new(1.0, 1.0, 0.5).is_positive_definite());
    assert!(!Symmetric2::new(-2.0, 0.0, -1.0).is_positive_definite());
    assert!(Symmetric2::new(2.0, -1.0, 1.0).is_positive_definite());
}

#[test]
fn bad_gains_are_errors() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        type Set = fn(&mut DafcParams, f64);
        let setters: [(&str, Set); 5] = [
            ("kp", |p, v| p.kp = v),
            ("kd", |p, v| p.kd = v),
            ("k1", |p, v| p.k1 = v),
            ("sigma", |p, v| p.sigma = v),
            ("v_max", |p, v| p.v_max = v),
        ];
        for (name, set) in setters {
            let mut params = DafcParams::default();
            set(&mut params, bad);
            match Dafc::new(params) {
                Err(Error::NotPositive { parameter, value }) => {
                    assert_eq!(parameter, name);
                    assert!(value.to_bits() == bad.to_bits());
                }
                other => panic!("{name} = {bad}: {other:?}"),
            }
        }
        let mut params = DafcParams::default();
        params.joints[2].alpha = bad;
        assert!(matches!(
            Dafc::new(params),
            Err(Error::AdaptationGain { joint: 2, .. })
        ));
        assert!(matches!(
            solve_lyapunov(bad, 1.0, Symmetric2::IDENTITY),
            Err(Error::NotPositive {
                parameter: "kp",
                ..
            })
        ));
    }
    let mut params = DafcParams::default();
    params.joints[1].yhat0[6] = f64::NAN;
    assert!(matches!(
        Dafc::new(params),
        Err(Error::InitialCentre {
            joint: 1,
            rule: 6,
            ..
        })
    ));
    assert_eq!(
        Dafc::new(DafcParams::with_alphas(&[])),
        Err(Error::NoJoints)
    );
    // Messages use the FMI names (1-based).
    let mut params = DafcParams::default();
    params.joints[0].alpha = -3.0;
    let msg = Dafc::new(params).unwrap_err().to_string();
    assert!(msg.contains("alpha[1]"), "{msg}");
}

fn inputs(q_ref: f64, dq_ref: f64, q: f64, dq: f64) -> DafcInputs {
    DafcInputs {
        q_ref,
        dq_ref,
        q,
        dq,
    }
}

#[test]
fn bad_inputs_indices_and_steps_are_errors() {
    let mut c = Dafc::new(DafcParams::default()).unwrap();
    assert_eq!(
        c.set_inputs(4, DafcInputs::default()),
        Err(Error::Joint(JointError::JointOutOfRange { joint: 4, n: 4 }))
    );
    assert!(matches!(
        c.output(7),
        Err(Error::Joint(JointError::JointOutOfRange { joint: 7, n: 4 }))
    ));
    let before = c.clone();
    assert!(matches!(
        c.set_inputs(1, inputs(0.0, 0.0, f64::NAN, 0.0)),
        Err(Error::Joint(JointError::NonFiniteInput {
            joint: 1,
            input: "q",
            ..
        }))
    ));
    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            c.advance(h),
            Err(Error::Joint(JointError::StepSize { .. }))
        ));
    }
    assert_eq!(c, before);
    let other = Dafc::new(DafcParams::with_alphas(&[1.0])).unwrap();
    assert_eq!(
        c.restore(other.state()),
        Err(Error::Joint(JointError::StateSize {
            expected: 4,
            found: 1
        }))
    );
}

#[test]
fn voltage_saturates_at_v_max() {
    for (centre, want) in [
        (100.0, 42.0),
        (-100.0, -42.0),
        (42.0, 42.0),
        (10.0, 10.0),
        (-41.5, -41.5),
    ] {
        let mut params = DafcParams::default();
        params.joints[0].yhat0 = [centre; 9];
        let mut c = Dafc::new(params).unwrap();
        for u in [
            inputs(0.0, 0.0, 0.0, 0.0),
            inputs(0.3, -0.1, 0.0, 0.2),
            inputs(5.0, 0.0, -2.0, 1.0),
        ] {
            c.set_inputs(0, u).unwrap();
            // Σψ = 1, so equal centres give v = centre before saturation.
            assert_relative_eq!(c.output(0).unwrap().v, want, max_relative = 1e-14);
        }
    }
    // A v_max that is not 42.
    let mut params = DafcParams {
        v_max: 12.0,
        ..DafcParams::default()
    };
    params.joints[3].yhat0 = [-30.0; 9];
    let c = Dafc::new(params).unwrap();
    assert_eq!(c.output(3).unwrap().v, -12.0);
}

/// A controller part-way through a run, with non-trivial ∫e and ŷ.
fn warmed_up() -> Dafc {
    let mut c = Dafc::new(DafcParams::default()).unwrap();
    for k in 0..50 {
        let t = k as f64 * 0.01;
        for j in 0..4 {
            let s = (j + 1) as f64;
            c.set_inputs(j, inputs(0.5 * t, 0.5, 0.3 * t * t * s, 0.6 * t * s))
                .unwrap();
        }
        c.advance(0.01).unwrap();
    }
    c
}

#[test]
fn outputs_do_not_change_state() {
    let mut c = warmed_up();
    c.set_inputs(2, inputs(0.2, 0.1, -0.1, 0.05)).unwrap();
    let before = c.clone();
    let first: Vec<_> = (0..4).map(|j| c.output(j).unwrap()).collect();
    for _ in 0..3 {
        for (j, o) in first.iter().enumerate() {
            assert_eq!(c.output(j).unwrap(), *o);
        }
    }
    assert_eq!(c, before);
    // Setting inputs changes the outputs but not ∫e or ŷ.
    let state_before = *c.joint_state(2).unwrap();
    c.set_inputs(2, inputs(-0.4, 0.0, 0.3, -0.2)).unwrap();
    let after = c.joint_state(2).unwrap();
    assert_eq!(after.integral_error, state_before.integral_error);
    assert_eq!(after.yhat, state_before.yhat);
    assert_eq!(c.output(2).unwrap().e, -0.7);
}

#[test]
fn advance_uses_values_at_t_k() {
    let mut c = warmed_up();
    let h = 0.1; // large, so that using updated ∫e in x1 would show
    let u = inputs(0.7, 0.2, 0.1, -0.3);
    // Inputs set earlier in the step are overwritten: only the last set counts.
    c.set_inputs(1, inputs(9.0, 9.0, 9.0, 9.0)).unwrap();
    c.set_inputs(1, u).unwrap();
    let old = *c.joint_state(1).unwrap();
    let out_k = c.output(1).unwrap();
    let p = c.lyapunov_p();
    let (k1, alpha, sigma) = (0.4, 600.0, 0.3);
    // By hand, eq. (14)-(16), (21), (31), forward Euler at t_k.
    let e = 0.7 - 0.1;
    let de = 0.2 - -0.3;
    let x1 = e + k1 * old.integral_error;
    let x2 = de + k1 * e;
    assert_relative_eq!(out_k.x1, x1, max_relative = 1e-15);
    assert_relative_eq!(out_k.x2, x2, max_relative = 1e-15);
    let ps = paper_psi(x1, x2, sigma);
    let v_k: f64 = (0..9).map(|l| old.yhat[l] * ps[l]).sum();
    assert_relative_eq!(out_k.v, v_k.clamp(-42.0, 42.0), max_relative = 1e-13);
    c.advance(h).unwrap();
    let new = c.joint_state(1).unwrap();
    assert_relative_eq!(
        new.integral_error,
        old.integral_error + h * e,
        max_relative = 1e-15
    );
    let rate = alpha * (x1 * p.m12 + x2 * p.m22);
    for ((y_new, y_old), p_l) in new.yhat.iter().zip(&old.yhat).zip(&ps) {
        assert_relative_eq!(
            *y_new,
            y_old + h * rate * p_l,
            max_relative = 1e-13,
            epsilon = 1e-15
        );
    }
    // The inputs persist across the step; the new output uses the new state.
    assert_eq!(new.inputs, u);
    let out_k1 = c.output(1).unwrap();
    assert_relative_eq!(
        out_k1.x1,
        e + k1 * (old.integral_error + h * e),
        max_relative = 1e-15
    );
    // The other joints advanced with their own inputs only.
    let j0_before = warmed_up();
    let mut j0_after = j0_before.clone();
    j0_after.set_inputs(1, u).unwrap();
    j0_after.advance(h).unwrap();
    let mut alone = j0_before.clone();
    alone.advance(h).unwrap();
    assert_eq!(j0_after.joint_state(0), alone.joint_state(0));
}

#[test]
fn zero_error_keeps_state() {
    let mut params = DafcParams::default();
    params.joints[0].yhat0 = [3.0; 9];
    let mut c = Dafc::new(params).unwrap();
    c.set_inputs(0, inputs(0.3, 0.1, 0.3, 0.1)).unwrap();
    let before = c.clone();
    for _ in 0..100 {
        c.advance(1e-3).unwrap();
    }
    assert_eq!(c, before);
    assert_eq!(c.output(0).unwrap().v, 3.0);
}

#[test]
fn linearised_gains_formula() {
    let c = Dafc::new(DafcParams::default()).unwrap();
    // P = [[1.5, 0.5], [0.5, 1]], k1 = 0.4: α (1, 0.9, 0.2).
    for (j, alpha) in DafcParams::SCARA_ALPHA.iter().enumerate() {
        let g = c.linearised_gains(j).unwrap();
        assert_relative_eq!(g.proportional, alpha * 1.0, max_relative = 1e-15);
        assert_relative_eq!(g.integral, alpha * 0.9, max_relative = 1e-15);
        assert_relative_eq!(g.double_integral, alpha * 0.2, max_relative = 1e-15);
    }
    // Transfer function α (P22 s + P12)(s + k1)/s² at an arbitrary s.
    let (alpha, k1, p) = (3.0, 0.7, Symmetric2::new(2.0, 0.3, 1.1));
    let g = linearised_gains(alpha, k1, p);
    let s = 1.9;
    assert_relative_eq!(
        g.proportional + g.integral / s + g.double_integral / (s * s),
        alpha * (p.m22 * s + p.m12) * (s + k1) / (s * s),
        max_relative = 1e-14
    );
}

/// Central finite differences of the real controller about X = 0 (with arbitrary ŷ*) against
/// the linearised state-space model.
#[test]
fn linearisation_matches_finite_differences() {
    let q = Symmetric2::new(2.0, 0.4, 0.5);
    let mut params = DafcParams {
        kp: 1.7,
        kd: 0.8,
        k1: 0.6,
        q,
        ..DafcParams::default()
    };
    // Arbitrary centres: the linearisation must not depend on them.
    params.joints[1].yhat0 = [3.0, -2.0, 1.5, 0.5, 4.0, -1.0, 2.5, -3.5, 0.25];
    let base = Dafc::new(params).unwrap();
    let j = 1;
    let lin = base.linearised_state_space(j).unwrap();
    // Rates (∫e', ŷ'), all nine ŷ, and v, as functions of (∫e, ŷ5, e, e').
    let eval = |z: [f64; 2], w: [f64; 2]| -> ([f64; 2], [f64; 9], f64) {
        let mut c = base.clone();
        let mut st = c.state().clone();
        st.joints[j].integral_error = z[0];
        st.joints[j].yhat[ZZ_RULE] += z[1];
        c.restore(&st).unwrap();
        c.set_inputs(j, inputs(w[0], w[1], 0.0, 0.0)).unwrap(); // e = w0, e' = w1
        let v = c.output(j).unwrap().v;
        let y0 = c.joint_state(j).unwrap().yhat;
        let i0 = c.joint_state(j).unwrap().integral_error;
        c.advance(1.0).unwrap();
        let js = c.joint_state(j).unwrap();
        let mut ydot = [0.0; 9];
        for l in 0..9 {
            ydot[l] = js.yhat[l] - y0[l];
        }
        ([js.integral_error - i0, ydot[ZZ_RULE]], ydot, v)
    };
    let d = 1e-6;
    for k in 0..4 {
        let mut plus = [0.0; 4];
        let mut minus = [0.0; 4];
        plus[k] = d;
        minus[k] = -d;
        let (fp, yp, vp) = eval([plus[0], plus[1]], [plus[2], plus[3]]);
        let (fm, ym, vm) = eval([minus[0], minus[1]], [minus[2], minus[3]]);
        let col = |i: usize| if k < 2 { lin.a[i][k] } else { lin.b[i][k - 2] };
        for i in 0..2 {
            let fd = (fp[i] - fm[i]) / (2.0 * d);
            assert_relative_eq!(fd, col(i), epsilon = 1e-6, max_relative = 1e-6);
        }
        let fd_v = (vp - vm) / (2.0 * d);
        let want_v = if k < 2 { lin.c[k] } else { lin.d[k - 2] };
        assert_relative_eq!(fd_v, want_v, epsilon = 1e-4);
        for l in (0..9).filter(|&l| l != ZZ_RULE) {
            assert!(((yp[l] - ym[l]) / (2.0 * d)).abs() < 1e-4, "rule {l}");
        }
    }
    // Sampled form: the Euler matrices applied to (∫e, ŷ5) reproduce one step.
    let (ad, bd) = lin.forward_euler(1e-3);
    assert_eq!(ad[0], [1.0, 0.0]);
    assert_relative_eq!(ad[1][0], 1e-3 * lin.a[1][0], max_relative = 1e-15);
    assert_relative_eq!(bd[1][1], 1e-3 * lin.b[1][1], max_relative = 1e-15);
}

/// In the linear regime and with e'_k = (e_{k+1} − e_k)/h, the sampled controller gives exactly
/// v_K = ŷ5(0) + gains · (e_K − e_0, Σ h e_k, Σ h ∫e_k): the gain form holds step for step.
#[test]
fn linearised_gains_match_a_small_signal_run() {
    let mut params = DafcParams::default();
    params.joints[0].yhat0 = [1.25; 9];
    let mut c = Dafc::new(params).unwrap();
    let g = c.linearised_gains(0).unwrap();
    let (h, eps) = (1e-3, 1e-7);
    let err = |k: usize| eps * ((k as f64 * h * 3.0).sin() + 0.5 * (k as f64 * h * 7.0).cos());
    let (mut ie, mut iie) = (0.0, 0.0);
    for k in 0..3000 {
        let e = err(k);
        let de = (err(k + 1) - e) / h;
        c.set_inputs(0, inputs(e, de, 0.0, 0.0)).unwrap();
        let want = 1.25 + g.proportional * (e - err(0)) + g.integral * ie + g.double_integral * iie;
        let v = c.output(0).unwrap().v;
        assert!(
            (v - want).abs() < 1e-6 * eps * g.proportional,
            "step {k}: v {v}, linear {want}"
        );
        c.advance(h).unwrap();
        iie += h * ie;
        ie += h * e;
    }
}

#[test]
fn outputs_report_the_velocity_error_and_the_integral_as_it_stands() {
    let mut c = Dafc::new(DafcParams::default()).unwrap();
    let h = 1e-3;
    let mut integral = 0.0;
    for k in 0..200 {
        let t = k as f64 * h;
        let u = inputs(0.4 * t.sin(), 0.4 * t.cos(), 0.1 * t, -0.3);
        c.set_inputs(1, u).unwrap();
        let out = c.output(1).unwrap();
        assert_eq!(out.de, u.dq_ref - u.dq);
        // ∫e before this step's increment, forward Euler of e (docs/MODEL.md §2).
        assert_eq!(out.integral_error, integral);
        assert_eq!(out.x1, out.e + 0.4 * integral);
        integral += h * (u.q_ref - u.q);
        c.advance(h).unwrap();
    }
    assert!(integral.abs() > 1e-3);
}

#[test]
fn defaults_are_the_papers_and_alpha_falls_back_for_other_robots() {
    let d = DafcParams::default();
    assert_eq!(
        (d.kp, d.kd, d.k1, d.sigma, d.v_max),
        (1.0, 1.0, 0.4, 0.3, 42.0)
    );
    assert_eq!(d.q, Symmetric2::IDENTITY);
    let alpha: Vec<f64> = d.joints.iter().map(|j| j.alpha).collect();
    assert_eq!(alpha, [200.0, 600.0, 500.0, 400.0]);
    assert_eq!(default_alpha(6), vec![FALLBACK_ALPHA; 6]);
    let two = DafcParams::paper_defaults(2);
    assert_eq!((two.kp, two.k1, two.joints.len()), (d.kp, d.k1, 2));
    assert!(
        two.joints
            .iter()
            .all(|j| j.alpha == FALLBACK_ALPHA && j.yhat0 == [0.0; RULES])
    );
}

/// Four steps of joint 1 on a recorded input, against a computation by hand of (14)–(21), (31)
/// and (36) with the paper's defaults (kp = kd = 1, Q = I: P12 = 0.5, P22 = 1; k1 = 0.4,
/// σ = 0.3, α1 = 200, h = 1 ms, ŷ(0) = 0). Inputs chosen so that only a few memberships are not
/// zero: at x = 0 only μ_Z = 1; for 0 < x < 1, μ_N = 0, μ_Z = exp(−x²/0.18) and μ_P = 2x² up to
/// x = 0.5, 1 − 2(x − 1)² above.
#[test]
fn four_steps_on_a_recorded_input_match_a_hand_computation() {
    let mut c = Dafc::new(DafcParams::default()).unwrap();
    let h = 1e-3;
    let z = |x: f64| libm::exp(-x * x / 0.18);
    // Steps 0 and 1: e = 0, e' = 0.5, so x1 = 0 and x2 = 0.5. Rules Z–Z (index 4) and Z–P (5):
    // ψ4 = z(0.5) / (z(0.5) + 0.5), ψ5 = 0.5 / (z(0.5) + 0.5); ŷ' = α (0.5·0 + 1·0.5) ψ = 100 ψ.
    let (psi4, psi5) = (z(0.5) / (z(0.5) + 0.5), 0.5 / (z(0.5) + 0.5));
    let u01 = inputs(0.2, 0.5, 0.2, 0.0);
    c.set_inputs(0, u01).unwrap();
    let o = c.output(0).unwrap();
    assert_eq!((o.e, o.de, o.x1, o.x2, o.v), (0.0, 0.5, 0.0, 0.5, 0.0));
    c.advance(h).unwrap();
    let o = c.output(0).unwrap();
    let (y4, y5) = (0.1 * psi4, 0.1 * psi5);
    assert_relative_eq!(o.yhat[4], y4, max_relative = 1e-14);
    assert_relative_eq!(o.yhat[5], y5, max_relative = 1e-14);
    assert_eq!(o.integral_error, 0.0);
    assert_relative_eq!(o.v, y4 * psi4 + y5 * psi5, max_relative = 1e-14);
    c.advance(h).unwrap();
    let (y4, y5) = (2.0 * y4, 2.0 * y5);
    // Steps 2 and 3: e = 0.5, e' = 0: x2 = 0.4·0.5 = 0.2; x1 = 0.5, then 0.5 + 0.4 ∫e. Rules
    // Z–Z, Z–P, P–Z, P–P (indices 4, 5, 7, 8) with weights μ(x1) μ(x2) / (Σμ(x1) Σμ(x2)).
    let p = |x: f64| {
        if x <= 0.5 {
            2.0 * x * x
        } else {
            1.0 - 2.0 * (x - 1.0) * (x - 1.0)
        }
    };
    let weights = |x1: f64, x2: f64| {
        let (a, b) = ([z(x1), p(x1)], [z(x2), p(x2)]);
        let s = (a[0] + a[1]) * (b[0] + b[1]);
        [
            a[0] * b[0] / s,
            a[0] * b[1] / s,
            a[1] * b[0] / s,
            a[1] * b[1] / s,
        ]
    };
    c.set_inputs(0, inputs(0.5, 0.0, 0.0, 0.0)).unwrap();
    let w = weights(0.5, 0.2);
    let o = c.output(0).unwrap();
    assert_relative_eq!(o.x1, 0.5);
    assert_relative_eq!(o.x2, 0.2, max_relative = 1e-15);
    assert_relative_eq!(o.v, y4 * w[0] + y5 * w[1], max_relative = 1e-13);
    c.advance(h).unwrap();
    // ∫e = h·0.5; ŷ' = α (0.5·0.5 + 1·0.2) ψ = 90 ψ.
    let y = [y4 + 0.09 * w[0], y5 + 0.09 * w[1], 0.09 * w[2], 0.09 * w[3]];
    let o = c.output(0).unwrap();
    assert_relative_eq!(o.integral_error, 5e-4, max_relative = 1e-15);
    for (l, want) in [4, 5, 7, 8].into_iter().zip(y) {
        assert_relative_eq!(o.yhat[l], want, max_relative = 1e-13);
    }
    for l in [0, 1, 2, 3, 6] {
        assert_eq!(o.yhat[l], 0.0, "rule {}", l + 1);
    }
    let x1 = 0.5 + 0.4 * 5e-4; // just above 0.5: the upper piece of μ_P
    assert_relative_eq!(o.x1, x1, max_relative = 1e-15);
    let w = weights(x1, 0.2);
    let v: f64 = y.iter().zip(w).map(|(y, w)| y * w).sum();
    assert_relative_eq!(o.v, v, max_relative = 1e-13);
    // The other joints, with inputs 0, stayed at rest.
    for j in 1..4 {
        assert_eq!(
            c.joint_state(j).unwrap(),
            &Dafc::new(DafcParams::default()).unwrap().state().joints()[j]
        );
    }
}
