//! Unit tests of the MFPIC (docs/MODEL.md §4). Each compares against an independent transcription or an
//! analytic result, so that a wrong implementation fails it.

use approx::assert_relative_eq;

use super::*;
use crate::joint::Error as JointError;

fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
}

/// The sets as the doc comment defines them, by explicit intervals.
fn sets_by_interval(x: f64) -> (f64, f64, f64) {
    if x <= -1.0 {
        (1.0, 0.0, 0.0)
    } else if x < 0.0 {
        (-x, 1.0 + x, 0.0)
    } else if x < 1.0 {
        (0.0, 1.0 - x, x)
    } else {
        (0.0, 0.0, 1.0)
    }
}

fn inputs(q_ref: f64, dq_ref: f64, q: f64, dq: f64, tau_s: f64, dtheta_m: f64) -> MfpicInputs {
    MfpicInputs {
        q_ref,
        dq_ref,
        q,
        dq,
        tau_s,
        dtheta_m,
    }
}

#[test]
fn triangular_sets_and_banks() {
    for x in grid(-3.0, 3.0, 6000).chain([-1.0, 0.0, 1.0]) {
        let (n, z, p) = sets_by_interval(x);
        assert_relative_eq!(triangle_negative(x), n, epsilon = 1e-15);
        assert_relative_eq!(triangle_zero(x), z, epsilon = 1e-15);
        assert_relative_eq!(triangle_positive(x), p, epsilon = 1e-15);
        assert_relative_eq!(
            triangle_negative(x) + triangle_zero(x) + triangle_positive(x),
            1.0,
            epsilon = 1e-15
        );
        // Singleton consequents −1/0/+1, weighted average: (−n + p)/(n + z + p).
        let f = (-n + p) / (n + z + p);
        assert_relative_eq!(rule_bank(x), f, epsilon = 1e-15);
        // Analytic: linear on [−1, 1], saturated outside.
        assert_relative_eq!(rule_bank(x), x.clamp(-1.0, 1.0), epsilon = 1e-15);
    }
    assert_eq!(triangle_negative(-0.25), 0.25);
    assert_eq!(triangle_zero(-0.25), 0.75);
    assert_eq!(triangle_positive(-0.25), 0.0);
    assert_eq!(rule_bank(0.0), 0.0);
    assert_eq!(rule_bank(-7.0), -1.0);
    assert_eq!(rule_bank(7.0), 1.0);
    assert!(rule_bank(f64::NAN).is_nan());
}

#[test]
fn automatic_gain_levels() {
    assert_eq!(automatic_gain(1.0, 0.5, 0.0), 0.5);
    assert_eq!(automatic_gain(1.0, 0.5, 0.5), 0.75);
    assert_eq!(automatic_gain(1.0, 0.5, -0.5), 0.75);
    assert_eq!(automatic_gain(2.0, 0.5, 3.0), 2.0);
    assert_eq!(automatic_gain(2.0, 0.25, -1.0), 2.0);
    assert_eq!(automatic_gain(3.0, 1.0, 0.123), 3.0);
    assert_eq!(automatic_gain(3.0, 0.0, 0.0), 0.0);
}

#[test]
fn defaults_are_table_4_and_spec_1() {
    let p = MfpicParams::default();
    assert_eq!(p.joints.len(), 4);
    let ki: Vec<f64> = p.joints.iter().map(|j| j.ki).collect();
    let kp: Vec<f64> = p.joints.iter().map(|j| j.kp).collect();
    assert_eq!(ki, [1.5, 1.5, 0.02, 0.04]);
    assert_eq!(kp, [0.5, 0.25, 0.4, 0.05]);
    for j in &p.joints {
        assert_eq!(
            (j.r, j.resistance, j.km, j.kb, j.v_max),
            (0.01, 1.6, 0.26, 0.26, 42.0)
        );
        assert_eq!(
            (j.g0, j.beta, j.s_e, j.s_r, j.k_tau, j.tau_d0),
            (1.0, 0.5, 1.0, 1.0, 1.0, 0.0)
        );
    }
    let c = Mfpic::new(p).unwrap();
    assert!(c.state().joints().iter().all(|j| j.tau_d == 0.0));
}

/// With β = 1 (G = G0 = 1) and |E|, |R| < 1 (F_E = E, F_R = R), the torque command is the discrete
/// PI u_{k+1} = u_k + h (kp e' + ki e), for any scalings s_e, s_r.
#[test]
fn linear_region_is_a_discrete_pi() {
    for (s_e, s_r) in [(1.0, 1.0), (2.0, 0.5), (0.3, 4.0)] {
        let mut params = MfpicParams::default();
        for j in &mut params.joints {
            j.beta = 1.0;
            j.s_e = s_e;
            j.s_r = s_r;
        }
        let mut c = Mfpic::new(params).unwrap();
        let h = 1e-3;
        let mut u_ref = [0.0; 4];
        for k in 0..2000 {
            let t = k as f64 * h;
            for (j, u) in u_ref.iter_mut().enumerate() {
                // Keep |e| < s_e and |e'| < s_r: both banks in their linear region.
                let e = 0.9 * s_e * (3.0 * t + j as f64).sin();
                let de = 0.9 * s_r * (5.0 * t - j as f64).cos();
                c.set_inputs(j, inputs(1.0 + e, -2.0 + de, 1.0, -2.0, 0.0, 0.0))
                    .unwrap();
                assert_relative_eq!(
                    c.output(j).unwrap().tau_d,
                    *u,
                    epsilon = 1e-14,
                    max_relative = 1e-12
                );
                let (ki, kp) = (MfpicParams::SCARA_K_I[j], MfpicParams::SCARA_K_P[j]);
                *u += h * (kp * de + ki * e);
            }
            c.advance(h).unwrap();
        }
        for (j, u) in u_ref.iter().enumerate() {
            assert_relative_eq!(
                c.joint_state(j).unwrap().tau_d,
                *u,
                epsilon = 1e-14,
                max_relative = 1e-12
            );
        }
    }
}

#[test]
fn advance_uses_values_at_t_k_in_the_nonlinear_region() {
    let mut params = MfpicParams::default();
    params.joints[0].tau_d0 = 2.0;
    params.joints[0].s_e = 0.5;
    params.joints[0].s_r = 2.0;
    params.joints[0].g0 = 3.0;
    params.joints[0].beta = 0.2;
    let mut c = Mfpic::new(params).unwrap();
    // e = 0.3 ⇒ E = 0.6; e' = −5 ⇒ R = −2.5 (bank saturates at −1).
    c.set_inputs(0, inputs(9.0, 9.0, 9.0, 9.0, 9.0, 9.0))
        .unwrap();
    c.set_inputs(0, inputs(0.5, -4.0, 0.2, 1.0, 0.0, 0.0))
        .unwrap();
    let before = c.clone();
    assert_eq!(c.output(0).unwrap().tau_d, 2.0);
    assert_eq!(c, before, "reading outputs changed the state");
    let h = 0.01;
    c.advance(h).unwrap();
    let g = 3.0 * (0.2 + 0.8 * 0.6);
    // kp s_r F_R with F_R = −1 (saturated), ki s_e F_E with F_E = E = 0.6.
    let want = 2.0 + h * g * (-(0.5 * 2.0) + 1.5 * 0.5 * 0.6);
    assert_relative_eq!(c.joint_state(0).unwrap().tau_d, want, max_relative = 1e-14);
    // The output at t_{k+1} is the new u; inputs persist.
    assert_eq!(c.output(0).unwrap().tau_d, c.joint_state(0).unwrap().tau_d);
    assert_eq!(c.inputs(0).unwrap(), inputs(0.5, -4.0, 0.2, 1.0, 0.0, 0.0));
    // Other joints, with zero inputs, did not move.
    assert_eq!(c.joint_state(1).unwrap().tau_d, 0.0);
}

#[test]
fn inner_torque_loop_and_saturation() {
    let mut params = MfpicParams::default();
    params.joints[1].tau_d0 = 10.0;
    let mut c = Mfpic::new(params.clone()).unwrap();
    // Motor at rest: v = R τ_m*/Km, τ_m* = r (τ_d + k_τ (τ_d − τ_s)).
    c.set_inputs(1, inputs(0.0, 0.0, 0.0, 0.0, 4.0, 0.0))
        .unwrap();
    let o = c.output(1).unwrap();
    assert_relative_eq!(
        o.tau_m_command,
        0.01 * (10.0 + (10.0 - 4.0)),
        max_relative = 1e-15
    );
    assert_relative_eq!(o.v, 1.6 * 0.16 / 0.26, max_relative = 1e-14);
    assert_eq!(o.tau_d, 10.0);
    // Back-emf feed-forward.
    c.set_inputs(1, inputs(0.0, 0.0, 0.0, 0.0, 4.0, 50.0))
        .unwrap();
    assert_relative_eq!(
        c.output(1).unwrap().v,
        1.6 * 0.16 / 0.26 + 0.26 * 50.0,
        max_relative = 1e-14
    );
    // k_τ = 0: no torque feedback, τ_m* = r τ_d.
    let mut p0 = params.clone();
    p0.joints[1].k_tau = 0.0;
    let mut c0 = Mfpic::new(p0).unwrap();
    c0.set_inputs(1, inputs(0.0, 0.0, 0.0, 0.0, 4.0, 0.0))
        .unwrap();
    assert_relative_eq!(
        c0.output(1).unwrap().tau_m_command,
        0.1,
        max_relative = 1e-15
    );
    // Saturation at ±v_max.
    for (tau_d0, tau_s, want) in [
        (1000.0, 0.0, 42.0),
        (-1000.0, 0.0, -42.0),
        (0.0, 5000.0, -42.0),
    ] {
        let mut p = params.clone();
        p.joints[2].tau_d0 = tau_d0;
        let mut c = Mfpic::new(p).unwrap();
        c.set_inputs(2, inputs(0.0, 0.0, 0.0, 0.0, tau_s, 0.0))
            .unwrap();
        let o = c.output(2).unwrap();
        assert_eq!(o.v, want);
        assert!(o.tau_m_command.abs() * 1.6 / 0.26 > 42.0);
    }
    // Just inside the limit: no clipping. v = 41.6 V ⇔ τ_m* = 41.6 · 0.26 / 1.6.
    let mut p = params;
    p.joints[3].tau_d0 = 41.6 * 0.26 / 1.6 / 0.01 / 2.0;
    let c = Mfpic::new(p).unwrap();
    assert_relative_eq!(c.output(3).unwrap().v, 41.6, max_relative = 1e-13);
}

#[test]
fn bad_parameters_inputs_and_steps_are_errors() {
    type Set = fn(&mut MfpicJointParams, f64);
    let positive: [(&str, Set); 7] = [
        ("s_e", |p, v| p.s_e = v),
        ("s_r", |p, v| p.s_r = v),
        ("G0", |p, v| p.g0 = v),
        ("r", |p, v| p.r = v),
        ("R", |p, v| p.resistance = v),
        ("Km", |p, v| p.km = v),
        ("v_max", |p, v| p.v_max = v),
    ];
    let non_negative: [(&str, Set); 4] = [
        ("ki", |p, v| p.ki = v),
        ("kp", |p, v| p.kp = v),
        ("k_tau", |p, v| p.k_tau = v),
        ("Kb", |p, v| p.kb = v),
    ];
    let check = |name: &str, set: Set, value: f64, ok: bool| {
        let mut params = MfpicParams::default();
        set(&mut params.joints[2], value);
        match (Mfpic::new(params), ok) {
            (Ok(_), true) => {}
            (
                Err(Error::InvalidParameter {
                    parameter, joint, ..
                }),
                false,
            ) => {
                assert_eq!((parameter, joint), (name, 2));
            }
            (other, _) => panic!("{name} = {value}: {other:?}"),
        }
    };
    for bad in [-1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for (name, set) in positive.iter().chain(non_negative.iter()) {
            check(name, *set, bad, false);
        }
    }
    for (name, set) in positive {
        check(name, set, 0.0, false);
    }
    for (name, set) in non_negative {
        check(name, set, 0.0, true);
    }
    let beta: Set = |p, v| p.beta = v;
    for (b, ok) in [
        (0.0, true),
        (1.0, true),
        (-0.1, false),
        (1.1, false),
        (f64::NAN, false),
    ] {
        check("beta", beta, b, ok);
    }
    check("tau_d0", |p, v| p.tau_d0 = v, f64::NAN, false);
    assert_eq!(
        Mfpic::new(MfpicParams { joints: vec![] }),
        Err(Error::NoJoints)
    );
    let mut params = MfpicParams::default();
    params.joints[0].km = 0.0;
    let msg = Mfpic::new(params).unwrap_err().to_string();
    assert!(msg.contains("Km[1]") && msg.contains("positive"), "{msg}");

    let mut c = Mfpic::new(MfpicParams::default()).unwrap();
    let before = c.clone();
    assert_eq!(
        c.set_inputs(4, MfpicInputs::default()),
        Err(Error::Joint(JointError::JointOutOfRange { joint: 4, n: 4 }))
    );
    assert!(matches!(
        c.set_inputs(0, inputs(0.0, 0.0, 0.0, 0.0, f64::INFINITY, 0.0)),
        Err(Error::Joint(JointError::NonFiniteInput {
            joint: 0,
            input: "tau_s",
            ..
        }))
    ));
    for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            c.advance(h),
            Err(Error::Joint(JointError::StepSize { .. }))
        ));
    }
    assert_eq!(c, before);
    assert!(matches!(
        c.output(9),
        Err(Error::Joint(JointError::JointOutOfRange { .. }))
    ));
}

#[test]
fn the_torque_rate_bound_is_g0_k_p_s_r_plus_k_i_s_e_and_is_reached_when_saturated() {
    let mut jp = MfpicJointParams::new(0.02, 0.4);
    assert_relative_eq!(jp.torque_rate_bound(), 0.42, max_relative = 1e-15);
    jp.g0 = 2.0;
    jp.s_e = 0.5;
    jp.s_r = 3.0;
    let bound = 2.0 * (0.4 * 3.0 + 0.02 * 0.5);
    assert_eq!(jp.torque_rate_bound(), bound);
    let mut c = Mfpic::new(MfpicParams { joints: vec![jp] }).unwrap();
    let far = MfpicInputs {
        q_ref: 10.0,
        dq_ref: 30.0,
        ..MfpicInputs::default()
    };
    c.set_inputs(0, far).unwrap();
    c.advance(1e-3).unwrap();
    assert_relative_eq!(
        c.state().joints()[0].tau_d,
        1e-3 * bound,
        max_relative = 1e-15
    );
}

#[test]
fn defaults_for_other_joint_counts_use_the_fallback_gains() {
    assert_eq!(MfpicParams::defaults(4), MfpicParams::default());
    let three = MfpicParams::defaults(3);
    assert_eq!(three.joints.len(), 3);
    for j in &three.joints {
        assert_eq!((j.ki, j.kp), FALLBACK_GAINS);
        assert_eq!((j.g0, j.beta, j.s_e), (1.0, 0.5, 1.0));
    }
    assert_eq!(default_gains(4)[2], (0.02, 0.4));
}

/// Three steps of joint 1 on a recorded input, against a computation by hand of docs/MODEL.md §4
/// with the defaults (ki = 1.5, kp = 0.5, s_e = s_r = 1, G0 = 1, β = 0.5, k_τ = 1, r = 0.01,
/// R = 1.6, Km = Kb = 0.26, v_max = 42, τ_d0 = 0, h = 1 ms). The banks are F = clamp(x, −1, 1).
#[test]
fn three_steps_on_a_recorded_input_match_a_hand_computation() {
    let mut c = Mfpic::new(MfpicParams::default()).unwrap();
    let h = 1e-3;
    let volts = |tau_m: f64, dtheta_m: f64| 1.6 * tau_m / 0.26 + 0.26 * dtheta_m;
    // Step 0: e = 0.4, e' = −0.2, τ_s = 2, θm' = 10. τ_d = 0, τ_m* = 0.01 (0 + (0 − 2)) = −0.02.
    c.set_inputs(0, inputs(0.4, 0.0, 0.0, 0.2, 2.0, 10.0))
        .unwrap();
    let o = c.output(0).unwrap();
    assert_eq!(o.tau_d, 0.0);
    assert_relative_eq!(o.tau_m_command, -0.02, max_relative = 1e-15);
    assert_relative_eq!(o.v, volts(-0.02, 10.0), max_relative = 1e-15);
    // G = 0.5 + 0.5·0.4 = 0.7; u' = 0.7 (0.5·(−0.2) + 1.5·0.4) = 0.35.
    c.advance(h).unwrap();
    let tau_d = 0.35e-3;
    assert_relative_eq!(c.joint_state(0).unwrap().tau_d, tau_d, max_relative = 1e-14);
    // Step 1: e = 2, e' = 3, both banks saturated at 1, G = G0 = 1: u' = 0.5 + 1.5 = 2.
    c.set_inputs(0, inputs(2.0, 3.0, 0.0, 0.0, 0.0, 0.0))
        .unwrap();
    let o = c.output(0).unwrap();
    assert_relative_eq!(o.tau_m_command, 0.01 * 2.0 * tau_d, max_relative = 1e-14);
    assert_relative_eq!(o.v, volts(0.02 * tau_d, 0.0), max_relative = 1e-14);
    assert_eq!(o.e, 2.0);
    c.advance(h).unwrap();
    let tau_d = tau_d + 2e-3;
    assert_relative_eq!(c.joint_state(0).unwrap().tau_d, tau_d, max_relative = 1e-14);
    // Step 2: τ_s = −1e4 drives τ_m* ≈ 100 N m and v ≈ 615 V, saturated at v_max = 42 V.
    c.set_inputs(0, inputs(0.0, 0.0, 0.0, 0.0, -1e4, 0.0))
        .unwrap();
    let o = c.output(0).unwrap();
    assert_relative_eq!(
        o.tau_m_command,
        0.01 * (2.0 * tau_d + 1e4),
        max_relative = 1e-14
    );
    assert_eq!(o.v, 42.0);
    // Zero error: F_E = F_R = 0, u stays.
    c.advance(h).unwrap();
    assert_relative_eq!(c.joint_state(0).unwrap().tau_d, tau_d, max_relative = 1e-14);
    for j in 1..4 {
        assert_eq!(c.joint_state(j).unwrap().tau_d, 0.0);
    }
}
