//! The paper's SCARA (docs/MODEL.md §1, §2 defaults): reproducible paper-gain result, α/Q equivalence,
//! consistency of the windows, and the design at h = 1 ms.

use approx::assert_relative_eq;
use controllers::dafc::Symmetric2;
use flexible_robot::{FlexibleJointPlant, IntegratorSettings, Robot};
use nalgebra::{DMatrix, DVector};
use stability::{
    AnalysisConfig, Criterion, DafcGains, SampledLoop, ScanSettings, StabilityAnalysis,
    spectral_radius,
};

const PAPER_ALPHA: [f64; 4] = [200.0, 600.0, 500.0, 400.0];

/// The paper's configuration with a coarse scan (the tests run unoptimised).
fn config(step: f64) -> AnalysisConfig {
    let mut c = AnalysisConfig::paper();
    c.step = step;
    c.step_sensitivity.clear();
    c.k1_sensitivity.clear();
    c.scan = ScanSettings {
        points_per_decade: 4,
        relative_tolerance: 1e-5,
        ..ScanSettings::default()
    };
    c
}

#[test]
fn paper_gain_spectral_radius_is_reproducible() {
    let a = StabilityAnalysis::new(config(1e-3)).unwrap();
    let b = StabilityAnalysis::new(config(1e-3)).unwrap();
    let ra = a.loop_report(&PAPER_ALPHA).unwrap();
    let rb = b.loop_report(&PAPER_ALPHA).unwrap();
    // Bit for bit from run to run.
    assert_eq!(ra.spectral_radius.to_bits(), rb.spectral_radius.to_bits());
    // The value this model gives (docs/MODEL.md §2 defaults, h = 1 ms), recorded when the analysis was
    // written; it moves only if the plant, the controller or the sampling changes.
    assert_relative_eq!(ra.spectral_radius, 1.008_704_131, max_relative = 2e-9);
    assert!(!ra.stable);
    // The unstable modes, by joint: the flexible modes of joints 2, 3, 1 and the joint-4 link
    // resonance (aliased to 2π/h − 4176 ≈ 2107 rad/s).
    let unstable: Vec<_> = ra
        .modes
        .iter()
        .filter(|m| m.modulus.unwrap() > 1.0)
        .collect();
    assert_eq!(
        unstable.iter().map(|m| m.joint).collect::<Vec<_>>(),
        vec![2, 3, 1, 4]
    );
    for (m, wn) in unstable.iter().zip([38.80, 19.82, 7.786, 2106.8]) {
        assert_relative_eq!(m.natural_frequency, wn, max_relative = 1e-3);
        assert!(m.damping_ratio.unwrap() < 0.0);
    }
    // Independent of the state order: ρ of P Φ Pᵀ for a permutation P.
    let phi = a.closed_loop().matrix(&PAPER_ALPHA);
    let n = phi.nrows();
    let perm: Vec<usize> = (0..n).map(|i| (i * 11 + 5) % n).collect();
    let permuted = DMatrix::from_fn(n, n, |i, j| phi[(perm[i], perm[j])]);
    assert_relative_eq!(
        spectral_radius(&permuted, "permuted").unwrap(),
        ra.spectral_radius,
        max_relative = 1e-12
    );
}

/// P is linear in Q (28) and enters only as α P2 (31): (α, cQ) gives the same Φ as (cα, Q).
#[test]
fn q_scale_is_alpha_scale() {
    let a = StabilityAnalysis::new(config(1e-3)).unwrap();
    let op = a.operating_point();
    let c = 0.07;
    let q = Symmetric2::new(1.3, 0.2, 0.8);
    let scaled_q = Symmetric2::new(c * q.m11, c * q.m12, c * q.m22);
    let by_q = SampledLoop::new(
        op,
        1e-3,
        DafcGains::new(1.0, 1.0, 0.4, scaled_q, &PAPER_ALPHA).unwrap(),
    )
    .unwrap()
    .matrix(&PAPER_ALPHA);
    let alpha: Vec<f64> = PAPER_ALPHA.iter().map(|x| c * x).collect();
    let by_alpha = SampledLoop::new(op, 1e-3, DafcGains::new(1.0, 1.0, 0.4, q, &alpha).unwrap())
        .unwrap()
        .matrix(&alpha);
    for (x, y) in by_q.iter().zip(by_alpha.iter()) {
        assert!((x - y).abs() <= 1e-14 * x.abs().max(1.0), "{x} vs {y}");
    }
}

/// Φ's plant block against the Plant FMU's integrator (flexible-robot's advance) from a small
/// perturbation of the SCARA's equilibrium start, with the holding voltage plus a small step.
#[test]
fn plant_block_matches_the_plant_integrator_on_the_scara() {
    let a = StabilityAnalysis::new(config(1e-3)).unwrap();
    let op = a.operating_point();
    let mut plant = FlexibleJointPlant::new(Robot::scara(), IntegratorSettings::default()).unwrap();
    let eps = 1e-7;
    let dx: Vec<f64> = (0..20)
        .map(|i| eps * [1.0, -0.5, 2.0, 0.3, -1.0][i / 4] * (1.0 + 0.1 * (i % 4) as f64))
        .collect();
    let dv = [eps, -eps, 2.0 * eps, 0.5 * eps];
    let x: Vec<f64> = op.x0.iter().zip(&dx).map(|(a, b)| a + b).collect();
    let v: Vec<f64> = op.v0.iter().zip(&dv).map(|(a, b)| a + b).collect();
    plant.set_state_vector(&x).unwrap();
    plant.advance(1e-3, &v, &[0.0; 4]).unwrap();
    let got = DVector::from_iterator(20, plant.state().x.iter().zip(&op.x0).map(|(a, b)| a - b));
    let zoh = a.closed_loop().plant();
    let want =
        &zoh.ad * DVector::from_column_slice(&dx) + &zoh.bd * DVector::from_column_slice(&dv);
    // Per block (q, q', θm, θm', Ia have their own scales).
    for block in 0..5 {
        let scale = (0..4)
            .map(|j| want[4 * block + j].abs())
            .fold(0.0, f64::max);
        for j in 0..4 {
            let i = 4 * block + j;
            assert!(
                (got[i] - want[i]).abs() < 1e-5 * scale,
                "x[{i}]: plant {:e} vs ZOH {:e}",
                got[i],
                want[i]
            );
        }
    }
}

/// At h = 0.2 ms the loop is strictly stabilisable: every boundary of every joint's window
/// (others at a stable design) separates stable from unstable, 0.1 % either side.
#[test]
fn strict_windows_are_consistent() {
    let a = StabilityAnalysis::new(config(2e-4)).unwrap();
    assert!(a.resonances().is_empty());
    let alpha = [16.8, 16.9, 16.6, 31.5];
    let cl = a.closed_loop();
    assert!(cl.spectral_radius(&alpha).unwrap() < 1.0);
    for j in 0..4 {
        let w = a.joint_window(&alpha, j, &Criterion::Strict).unwrap();
        assert!(w.stable_at_nominal);
        assert_eq!(w.intervals.len(), 1, "joint {}: {:?}", j + 1, w.intervals);
        let iv = w.intervals[0];
        let rho = |x: f64| {
            let mut t = alpha;
            t[j] = x;
            cl.spectral_radius(&t).unwrap()
        };
        let lo = iv.lower.expect("a lower bound").value;
        assert!(
            rho(lo * 1.001) < 1.0 && rho(lo / 1.001) > 1.0,
            "joint {} lower {lo}",
            j + 1
        );
        // The low-gain edge (Routh on the triple integrator of plant position, ∫e and ŷ5): the
        // same motor on every joint gives about the same bound, ≈ 5.9.
        assert!((5.8..6.3).contains(&lo), "joint {} lower {lo}", j + 1);
        if let Some(hi) = iv.upper {
            let hi = hi.value;
            assert!(
                rho(hi / 1.001) < 1.0 && rho(hi * 1.001) > 1.0,
                "joint {} upper {hi}",
                j + 1
            );
        }
    }
}

/// At h = 1 ms no α is strictly stable, because of the joint-4 link resonance; the design is
/// taken by the resolved-band criterion, where everything else decays.
#[test]
fn design_at_the_paper_step_leaves_only_the_joint4_resonance_growing() {
    let a = StabilityAnalysis::new(config(1e-3)).unwrap();
    let res = a.resonances();
    assert_eq!(res.len(), 1);
    assert_eq!(res[0].joint, 4);
    assert_relative_eq!(res[0].natural_frequency, 4176.5, max_relative = 1e-4);
    // No uniform scale is strictly stable.
    let strict = a.uniform_window(&PAPER_ALPHA, &Criterion::Strict).unwrap();
    assert!(strict.intervals.is_empty());
    let d = a.design(&PAPER_ALPHA).unwrap();
    assert!(matches!(d.criterion, Criterion::ResolvedBand { .. }));
    let r = a.loop_report(&d.alpha).unwrap();
    assert!(!r.stable);
    assert!(r.resolved_spectral_radius < 1.0);
    assert_eq!(r.resonances.len(), 1);
    assert_eq!(r.spectral_radius, r.resonances[0].modulus);
    assert!(r.resonances[0].amplification_over_horizon <= 2.0);
    // Each α_j at the geometric centre of its window, and the window consistent.
    let band = a.resolved_band();
    for (j, w) in d.windows.iter().enumerate() {
        let iv = w
            .intervals
            .iter()
            .find(|iv| iv.contains(d.alpha[j], &a.config().scan))
            .unwrap();
        let (lo, hi) = (iv.lower.unwrap().value, iv.upper.unwrap().value);
        assert_relative_eq!(d.alpha[j], (lo * hi).sqrt(), max_relative = 1e-3);
        let value = |x: f64| {
            let mut t = d.alpha.clone();
            t[j] = x;
            a.closed_loop().criterion_value(&t, &band).unwrap()
        };
        assert!(value(lo * 1.001) < 1.0 && value(lo / 1.001) > 1.0);
        assert!(value(hi / 1.001) < 1.0 && value(hi * 1.001) > 1.0);
    }
    // The impossibility: the resonance decays only below an α4 where joint 4's own loop is
    // unstable (below its lower bound).
    let rw = a.resonance_window(&d.alpha, 0).unwrap();
    let resonance_limit = rw.intervals[0].upper.unwrap().value;
    let joint4_lower = d.windows[3].intervals[0].lower.unwrap().value;
    assert!(
        resonance_limit < joint4_lower,
        "{resonance_limit} vs {joint4_lower}"
    );
}

/// The edge of the strictly stable range in h, by bisection between two step points that
/// bracket it (an independent eigenvalue scan puts it at 0.485 ms).
#[test]
fn strict_step_edge_is_found_by_bisection() {
    let mut c = config(1e-3);
    c.step_sensitivity = vec![4.5e-4, 5e-4];
    let analysis = StabilityAnalysis::new(c).unwrap();
    let points = analysis.step_sensitivity().unwrap();
    assert!(!points[0].intervals.is_empty() && points[1].intervals.is_empty());
    let edge = analysis.strict_step_edge(&points).unwrap().unwrap();
    assert!(edge.stable_step < edge.unstable_step);
    assert!(edge.unstable_step / edge.stable_step <= 1.0 + 1e-4 + 1e-12);
    assert!(
        (4.83e-4..4.87e-4).contains(&edge.step),
        "edge at {} ms",
        edge.step * 1e3
    );
    assert!(!edge.intervals_at_stable_step.is_empty());
    // No bracket among the points: no edge.
    assert!(analysis.strict_step_edge(&points[..1]).unwrap().is_none());
}

/// At 1 ms the joint-4 resonance decays only for α4 below ≈ 1.28 whatever k1, while the lower
/// bound of joint 4's own loop rises with k1: with the other joints at the 1 ms design, a
/// narrow strictly stable α4 window exists at k1 = 0.05 (independent check: [1.214, 1.276])
/// and none at the paper's k1 = 0.4.
#[test]
fn joint4_window_depends_on_k1() {
    let mut c = config(1e-3);
    c.k1_sensitivity = vec![0.05, 0.4];
    let analysis = StabilityAnalysis::new(c).unwrap();
    let points = analysis.k1_sensitivity(&[16.8, 16.9, 16.6, 31.5]).unwrap();
    assert_eq!(points[0].joint, 4);
    let strict = &points[0].strict_intervals;
    assert_eq!(strict.len(), 1, "{strict:?}");
    let (lo, hi) = (
        strict[0].lower.unwrap().value,
        strict[0].upper.unwrap().value,
    );
    assert!(
        (1.20..1.23).contains(&lo) && (1.26..1.29).contains(&hi),
        "[{lo}, {hi}]"
    );
    assert!(points[1].strict_intervals.is_empty());
    let own_lower = |p: &stability::K1Point| p.resolved_intervals[0].lower.unwrap().value;
    assert!(own_lower(&points[1]) > 4.0 * own_lower(&points[0]));
}
