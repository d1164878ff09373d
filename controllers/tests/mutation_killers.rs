//! Tests written for mutants that survived the unit tests (scripts/mutants.sh rust; README.md,
//! "Mutation testing"). Each checks behaviour against an independent closed form, through the
//! public API only (docs/MODEL.md §2, §6).

use controllers::dafc::{Dafc, DafcJointParams, DafcParams, LinearisedStateSpace, Symmetric2};

/// `Symmetric2::to_matrix` is the row-major [[m11, m12], [m12, m22]], the inverse of
/// `try_from_matrix` (kills the constant-matrix mutants of `to_matrix`).
#[test]
fn symmetric2_to_matrix_is_row_major_and_round_trips() {
    let s = Symmetric2::new(2.0, -0.5, 3.0);
    assert_eq!(s.to_matrix(), [[2.0, -0.5], [-0.5, 3.0]]);
    assert_eq!(Symmetric2::try_from_matrix(s.to_matrix()).unwrap(), s);
}

/// Forward Euler of a general 2×2 system is (I + h A, h B) entry by entry (closed form), on a
/// system with every entry non-zero and distinct, so no entry can be mistaken for another or for
/// a zero of the DAFC's own linearisation (kills `+` → `*` and `*` → `/` in `forward_euler`).
#[test]
fn forward_euler_is_identity_plus_h_a_and_h_b() {
    let ss = LinearisedStateSpace {
        a: [[0.3, -1.7], [2.9, -4.1]],
        b: [[5.3, -6.7], [7.1, 8.3]],
        c: [0.0, 1.0],
        d: [0.0, 0.0],
    };
    let h = 0.02;
    let (ad, bd) = ss.forward_euler(h);
    for i in 0..2 {
        for j in 0..2 {
            let eye = if i == j { 1.0 } else { 0.0 };
            assert!(
                (ad[i][j] - (eye + h * ss.a[i][j])).abs() < 1e-15,
                "a_d[{i}][{j}]"
            );
            assert!((bd[i][j] - h * ss.b[i][j]).abs() < 1e-15, "b_d[{i}][{j}]");
        }
    }
}

/// The DAFC's sampled linearisation applied to (∫e, ŷ5) and the inputs (e, ė) reproduces one
/// step of the controller itself in the linear regime (only the Z–Z rule moves), every entry of
/// the state: z_{k+1} = a_d z_k + b_d w_k.
#[test]
fn sampled_linearisation_reproduces_one_controller_step() {
    let mut params = DafcParams::with_alphas(&[300.0]);
    params.joints[0].yhat0 = [0.75; 9];
    let mut c = Dafc::new(params).unwrap();
    let h = 1e-3;
    let ss = c.linearised_state_space(0).unwrap();
    let (ad, bd) = ss.forward_euler(h);
    // a few steps of tiny errors, so the state (∫e, ŷ5) is non-zero when checked
    let errs = [(2e-7, -1e-6), (-1e-7, 3e-6), (4e-7, 1e-6)];
    for &(e, de) in &errs {
        let js = c.joint_state(0).unwrap();
        let z = [js.integral_error, js.yhat[4]];
        let inputs = controllers::dafc::DafcInputs {
            q_ref: e,
            dq_ref: de,
            q: 0.0,
            dq: 0.0,
        };
        c.set_inputs(0, inputs).unwrap();
        c.advance(h).unwrap();
        let next = c.joint_state(0).unwrap();
        let want = [
            ad[0][0] * z[0] + ad[0][1] * z[1] + bd[0][0] * e + bd[0][1] * de,
            ad[1][0] * z[0] + ad[1][1] * z[1] + bd[1][0] * e + bd[1][1] * de,
        ];
        assert!(
            (next.integral_error - want[0]).abs() < 1e-18,
            "∫e: {} vs {}",
            next.integral_error,
            want[0]
        );
        assert!(
            (next.yhat[4] - want[1]).abs() < 1e-12,
            "ŷ5: {} vs {}",
            next.yhat[4],
            want[1]
        );
    }
}

/// `Dafc::params` returns the parameters the controller was built with, not defaults.
#[test]
fn params_are_the_ones_given() {
    let mut params = DafcParams::with_alphas(&[11.0, 22.0]);
    params.k1 = 0.25;
    params.joints[1] = DafcJointParams::new(33.0);
    let c = Dafc::new(params.clone()).unwrap();
    assert_eq!(c.params(), &params);
}

/// The MFPIC's reported tracking error is e = q_ref − q (docs/MODEL.md §4), as the DAFC's.
#[test]
fn mfpic_reports_the_tracking_error_q_ref_minus_q() {
    use controllers::mfpic::{Mfpic, MfpicInputs, MfpicParams};
    let mut c = Mfpic::new(MfpicParams::default()).unwrap();
    let inputs = MfpicInputs {
        q_ref: 0.25,
        dq_ref: 0.0,
        q: 1.0,
        dq: 0.0,
        tau_s: 0.0,
        dtheta_m: 0.0,
    };
    c.set_inputs(1, inputs).unwrap();
    assert_eq!(c.output(1).unwrap().e, -0.75);
}
