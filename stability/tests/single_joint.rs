//! One decoupled joint (a 1-joint robot written here): the closed-loop matrix Φ against a
//! hand-derived transfer-function check, and its blocks against the plant and controller code
//! the FMUs run.

use approx::assert_relative_eq;
use controllers::dafc::{Dafc, DafcInputs, DafcParams, Symmetric2, solve_lyapunov};
use flexible_robot::{FlexibleJointPlant, IntegratorSettings, Robot, RobotDescription};
use nalgebra::{Complex, DMatrix};
mod common;
use common::ONE_JOINT;
use stability::{
    AnalysisConfig, Criterion, DafcGains, OperatingPoint, SampledLoop, ScanSettings,
    StabilityAnalysis,
};

type C = Complex<f64>;

const I_LINK: f64 = 0.05;
const J: f64 = 0.0002;
const B: f64 = 0.001;
const R_GEAR: f64 = 0.01;
const K: f64 = 750.0;
const RES: f64 = 1.6;
const L: f64 = 0.001;
const KB: f64 = 0.26;
const KM: f64 = 0.26;
const H: f64 = 1e-3;
const ALPHA: f64 = 20.0;
const K1: f64 = 0.4;

fn description() -> RobotDescription {
    RobotDescription::from_toml_str(ONE_JOINT).unwrap()
}

fn gains() -> DafcGains {
    DafcGains::new(1.0, 1.0, K1, Symmetric2::IDENTITY, &[ALPHA]).unwrap()
}

fn closed_loop() -> SampledLoop {
    let op = OperatingPoint::equilibrium(Robot::new(description()).unwrap(), &[0.0]).unwrap();
    SampledLoop::new(&op, H, gains()).unwrap()
}

// ---- polynomials, coefficients lowest power first ----------------------------------------

fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut c = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            c[i + j] += x * y;
        }
    }
    c
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    (0..a.len().max(b.len()))
        .map(|i| a.get(i).unwrap_or(&0.0) + b.get(i).unwrap_or(&0.0))
        .collect()
}

fn eval(p: &[f64], s: C) -> C {
    p.iter().rev().fold(C::new(0.0, 0.0), |acc, &c| acc * s + c)
}

fn derivative(p: &[f64]) -> Vec<f64> {
    p.iter()
        .enumerate()
        .skip(1)
        .map(|(k, c)| k as f64 * c)
        .collect()
}

/// The hand derivation. From (1)–(3) for one joint with D = I (Laplace, zero initial state):
///
/// ```text
/// (I s² + K) Q = K r Θ                                 link, (1)
/// (J s² + B s + r²K) Θ − r K Q = Km Ia                 rotor, (2)+(4)
/// (L s + R) Ia = V − Kb s Θ                            armature, (3)
/// ⇒ Q/V = Km K r / D(s),
///   D(s) = (L s + R)[(J s² + B s + r²K)(I s² + K) − r²K²] + Km Kb s (I s² + K)
/// ```
///
/// D(0) = 0 (the position integrator), so D(s) = s D'(s) with D' of degree 4.
fn plant_polynomial() -> (f64, Vec<f64>) {
    let link = [K, 0.0, I_LINK];
    let rotor = [R_GEAR * R_GEAR * K, B, J];
    let inner = add(&mul(&rotor, &link), &[-R_GEAR * R_GEAR * K * K]);
    let d = add(&mul(&[RES, L], &inner), &mul(&[0.0, KM * KB], &link));
    assert!(d[0].abs() < 1e-9 * d[1].abs(), "D(0) = {}", d[0]);
    (KM * K * R_GEAR, d[1..].to_vec())
}

/// χ(z) = det(zI − Φ) by the return-difference identity for the one-input loop:
/// χ(z) = (z − 1)² · (z − 1) ∏(z − e^{p_i h}) · (1 + L(z)), with the ZOH transfer functions
/// of q and q' from the partial fractions of G(s)/s = N0/(s² D'(s)):
///
/// ```text
/// G(s)/s = a/s² + b/s + Σ c_i/(s − p_i),   a = N0/D'(0),  b = −N0 D'₁/D'(0)²,
///          c_i = N0/(p_i² dD'/ds(p_i))
/// G_q(z)  = a h/(z − 1) + b + Σ c_i (z − 1)/(z − e^{p_i h})
/// G_dq(z) = a + Σ c_i p_i (z − 1)/(z − e^{p_i h})
/// ```
///
/// and the forward-Euler DAFC of docs/MODEL.md §2 (I = h E/(z − 1), V = Ŷ5 with
/// Ŷ5 = h α/(z − 1) [(P12 + k1 P22) E + P22 E' + k1 P12 I], E = −Q, E' = −Q'):
///
/// ```text
/// L(z) = h α/(z − 1) [ (P12 + k1 P22 + k1 P12 h/(z − 1)) G_q(z) + P22 G_dq(z) ]
/// ```
fn characteristic_by_hand(z: C) -> C {
    let (n0, dp) = plant_polynomial();
    // Roots of D' (degree 4) from its companion matrix (nalgebra's own Schur, not ours).
    let lead = dp[4];
    let companion = DMatrix::from_fn(4, 4, |i, j| {
        if i == 3 {
            -dp[j] / lead
        } else if j == i + 1 {
            1.0
        } else {
            0.0
        }
    });
    let poles: Vec<C> = companion.complex_eigenvalues().iter().copied().collect();
    let ddp = derivative(&dp);
    let a = n0 / dp[0];
    let b = -n0 * dp[1] / (dp[0] * dp[0]);
    let one = C::new(1.0, 0.0);
    let mut g_q = C::new(a * H, 0.0) / (z - one) + b;
    let mut g_dq = C::new(a, 0.0);
    let mut open = (z - one).powi(3);
    for &p in &poles {
        let c = C::new(n0, 0.0) / (p * p * eval(&ddp, p));
        let zp = (p * H).exp();
        g_q += c * (z - one) / (z - zp);
        g_dq += c * p * (z - one) / (z - zp);
        open *= z - zp;
    }
    let pm = solve_lyapunov(1.0, 1.0, Symmetric2::IDENTITY).unwrap();
    let loop_gain = C::new(H * ALPHA, 0.0) / (z - one)
        * ((C::new(pm.m12 + K1 * pm.m22, 0.0) + C::new(K1 * pm.m12 * H, 0.0) / (z - one)) * g_q
            + g_dq * pm.m22);
    open * (one + loop_gain)
}

fn det_z_minus(phi: &DMatrix<f64>, z: C) -> C {
    let n = phi.nrows();
    let m = DMatrix::from_fn(n, n, |i, j| {
        let diagonal = if i == j { z } else { C::new(0.0, 0.0) };
        diagonal - phi[(i, j)]
    });
    m.lu().determinant()
}

#[test]
fn closed_loop_matrix_matches_the_hand_derived_characteristic_polynomial() {
    let phi = closed_loop().matrix(&[ALPHA]);
    assert_eq!(phi.nrows(), 7);
    for z in [
        C::new(0.5, 0.5),
        C::new(1.2, 0.0),
        C::new(-0.3, 0.8),
        C::new(0.99, 0.05),
        C::new(0.9995, 0.0007),
    ] {
        let by_matrix = det_z_minus(&phi, z);
        let by_hand = characteristic_by_hand(z);
        let err = (by_matrix - by_hand).norm() / by_hand.norm();
        assert!(
            err < 1e-7,
            "z = {z}: det(zI - Phi) = {by_matrix}, by hand {by_hand}, rel. err {err:e}"
        );
    }
}

#[test]
fn linearised_plant_matches_the_hand_written_state_equations() {
    let op = OperatingPoint::equilibrium(Robot::new(description()).unwrap(), &[0.0]).unwrap();
    // x = (q, q', θm, θm', Ia), eqs. (1)–(3) with D = I, g = 0.
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(5, 5, &[
        0.0, 1.0, 0.0, 0.0, 0.0,
        -K / I_LINK, 0.0, K * R_GEAR / I_LINK, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0, 0.0,
        R_GEAR * K / J, 0.0, -R_GEAR * R_GEAR * K / J, -B / J, KM / J,
        0.0, 0.0, 0.0, -KB / L, -RES / L,
    ]);
    for i in 0..5 {
        for j in 0..5 {
            assert!(
                (op.a[(i, j)] - a[(i, j)]).abs() <= 1e-6 * a[(i, j)].abs().max(1.0),
                "A[{i},{j}] = {} vs {}",
                op.a[(i, j)],
                a[(i, j)]
            );
        }
    }
    assert_relative_eq!(op.b[(4, 0)], 1.0 / L, max_relative = 1e-9);
    assert_eq!(op.v0, vec![0.0]);
}

/// Φ's plant block against the Plant FMU's own integrator (flexible-robot's advance) over one
/// step from a small perturbation of the equilibrium.
#[test]
fn plant_block_matches_the_plant_integrator() {
    let cl = closed_loop();
    let mut plant = FlexibleJointPlant::new(
        Robot::new(description()).unwrap(),
        IntegratorSettings::default(),
    )
    .unwrap();
    let dx = [1e-6, -2e-5, 3e-4, 1e-3, -1e-4];
    let dv = 2e-3;
    plant.set_state_vector(&dx).unwrap();
    plant.advance(H, &[dv], &[0.0]).unwrap();
    let got = plant.state().x.clone();
    let zoh = cl.plant();
    let want = &zoh.ad * nalgebra::DVector::from_column_slice(&dx) + zoh.bd.column(0) * dv;
    for i in 0..5 {
        let scale = want.amax();
        assert!(
            (got[i] - want[i]).abs() < 1e-8 * scale,
            "x[{i}]: plant {} vs ZOH {}",
            got[i],
            want[i]
        );
    }
}

/// Φ's controller rows against the DAFC FMU's own controller (fmu-dafc's Dafc) stepped twice
/// from a small error (the second step exercises the ∫e term).
#[test]
fn controller_block_matches_the_dafc() {
    let cl = closed_loop();
    let phi = cl.matrix(&[ALPHA]);
    let mut dafc = Dafc::new(DafcParams {
        k1: K1,
        ..DafcParams::with_alphas(&[ALPHA])
    })
    .unwrap();
    let (dq, ddq) = (1e-5, -3e-5);
    let mut z = nalgebra::DVector::<f64>::zeros(7);
    z[0] = dq;
    z[1] = ddq;
    for step in 0..2 {
        let inputs = DafcInputs {
            q_ref: 0.0,
            dq_ref: 0.0,
            q: dq,
            dq: ddq,
        };
        dafc.set_inputs(0, inputs).unwrap();
        // v_k = ŷ5_k to first order (direct: read before the step).
        let v = dafc.output(0).unwrap().v;
        assert!(
            (v - z[6]).abs() < 1e-12 + 1e-6 * z[6].abs(),
            "step {step}: v {v} vs {}",
            z[6]
        );
        dafc.advance(H).unwrap();
        // Advance only the controller rows of Φ with the plant held at (dq, ddq).
        let next = &phi * &z;
        z[5] = next[5];
        z[6] = next[6];
        let js = dafc.joint_state(0).unwrap();
        assert_relative_eq!(js.integral_error, z[5], max_relative = 1e-12);
        assert_relative_eq!(js.yhat[4], z[6], max_relative = 1e-6);
    }
}

#[test]
fn single_joint_window_is_consistent() {
    let mut config = AnalysisConfig::paper();
    config.robot = description();
    config.q0 = vec![0.0];
    config.alpha = vec![ALPHA];
    config.step_sensitivity.clear();
    config.k1_sensitivity.clear();
    config.scan = ScanSettings {
        points_per_decade: 5,
        ..ScanSettings::default()
    };
    let analysis = StabilityAnalysis::new(config).unwrap();
    assert!(analysis.resonances().is_empty());
    let w = analysis
        .joint_window(&[ALPHA], 0, &Criterion::Strict)
        .unwrap();
    assert_eq!(w.intervals.len(), 1, "{:?}", w.intervals);
    let iv = w.intervals[0];
    let (lo, hi) = (iv.lower.unwrap().value, iv.upper.unwrap().value);
    assert!(lo < ALPHA && ALPHA < hi, "window [{lo}, {hi}]");
    let rho = |a: f64| analysis.closed_loop().spectral_radius(&[a]).unwrap();
    assert!(rho(lo * 1.001) < 1.0 && rho(lo / 1.001) > 1.0);
    assert!(rho(hi / 1.001) < 1.0 && rho(hi * 1.001) > 1.0);
    // The low-gain edge of the triple integrator (plant position, ∫e, ŷ5) by Routh on the
    // continuous approximation s³ + c α P22 s² + c α (P12 + k1 P22) s + c α k1 P12 with the
    // motor's static velocity gain c = r Km/(R B + Km Kb): α > k1 P12 / (c P22 (P12 + k1 P22)).
    let c = R_GEAR * KM / (RES * B + KM * KB);
    let routh = K1 * 0.5 / (c * 1.0 * (0.5 + K1 * 1.0));
    assert_relative_eq!(lo, routh, max_relative = 0.02);
}
