//! The FMU wrapper through the FMI layer's safe [`Instance`](fmi_export::Instance): variable
//! table, defaults from the robot, parameter errors, and outputs identical to the bare
//! controller's.

use controllers::mfpic::FALLBACK_GAINS;
use fmi_export::Status;
use fmi_export::description::{Causality, Initial};
use fmi_export::testing::{
    NamedInstance, assert_descriptions_and_units, assert_rejected, real_start_and_unit, variable,
};

use super::*;

fn scara() -> RobotDescription {
    MfpicFmu::configure(None).unwrap()
}

fn start_and_unit(robot: &RobotDescription, name: &str) -> (Option<f64>, Option<String>) {
    real_start_and_unit::<MfpicFmu>(robot, name)
}

#[test]
fn interface_declares_direct_dependencies_of_v_only() {
    let robot = scara();
    let description = fmi_export::model_description::<MfpicFmu>(&robot);
    description.check().unwrap();
    let list = &description.variables;
    let index = |name: &str| list.iter().position(|v| v.name == name).unwrap();
    for i in 1..=4 {
        let mut want = vec![
            index(&format!("tau_s[{i}]")),
            index(&format!("dtheta_m[{i}]")),
        ];
        want.sort_unstable();
        assert_eq!(list[index(&format!("v[{i}]"))].depends_on, want);
        assert!(list[index(&format!("tau_d[{i}]"))].depends_on.is_empty());
    }
    for i in 1..=4 {
        let bound = variable(&description, &format!("tau_d_rate_max[{i}]"));
        assert_eq!(bound.causality, Causality::CalculatedParameter);
        assert_eq!(bound.effective_initial(), Some(Initial::Calculated));
    }
    assert_descriptions_and_units(&description);
    // 6·4 inputs, 2·4 outputs, 10·4 + 3 parameters, 4 calculated parameters.
    assert_eq!(list.len(), 24 + 8 + 43 + 4);
}

#[test]
fn defaults_are_table_4_and_the_robots_motors_with_honest_units() {
    let robot = scara();
    for (i, (ki, kp)) in [(1.5, 0.5), (1.5, 0.25), (0.02, 0.4), (0.04, 0.05)]
        .iter()
        .enumerate()
    {
        let n = i + 1;
        assert_eq!(start_and_unit(&robot, &format!("ki[{n}]")).0, Some(*ki));
        assert_eq!(start_and_unit(&robot, &format!("kp[{n}]")).0, Some(*kp));
        assert_eq!(start_and_unit(&robot, &format!("R[{n}]")).0, Some(1.6));
        assert_eq!(start_and_unit(&robot, &format!("Km[{n}]")).0, Some(0.26));
        assert_eq!(start_and_unit(&robot, &format!("Kb[{n}]")).0, Some(0.26));
        assert_eq!(start_and_unit(&robot, &format!("r[{n}]")).0, Some(0.01));
        assert_eq!(start_and_unit(&robot, &format!("v_max[{n}]")).0, Some(42.0));
        assert_eq!(start_and_unit(&robot, &format!("tau_d0[{n}]")).0, Some(0.0));
    }
    assert_eq!(start_and_unit(&robot, "G0").0, Some(1.0));
    assert_eq!(start_and_unit(&robot, "beta").0, Some(0.5));
    assert_eq!(start_and_unit(&robot, "k_tau").0, Some(1.0));
    // Revolute joint 1 and prismatic joint 3, in Modelica's unit grammar.
    for (name, unit) in [
        ("tau_s[3]", Some("N")),
        ("tau_d[1]", Some("N.m")),
        ("ki[1]", Some("N.m/(rad.s)")),
        ("ki[3]", Some("N/(m.s)")),
        ("tau_d_rate_max[1]", Some("N.m/s")),
        ("tau_d_rate_max[3]", Some("N/s")),
        ("kp[3]", Some("N/m")),
        ("r[3]", Some("m/rad")),
        ("r[1]", None),
    ] {
        assert_eq!(start_and_unit(&robot, name).1.as_deref(), unit, "{name}");
    }

    // Another robot: its motors' constants, joint-1 gains of Table 4 everywhere.
    let mut two = robot.clone();
    two.joints.truncate(2);
    two.joints[1].motor.armature_resistance = 2.5;
    assert_eq!(start_and_unit(&two, "R[2]").0, Some(2.5));
    assert_eq!(start_and_unit(&two, "ki[2]").0, Some(FALLBACK_GAINS.0));
    assert_eq!(start_and_unit(&two, "kp[2]").0, Some(FALLBACK_GAINS.1));
}

#[test]
fn documentation_states_the_rate_limit_with_the_numbers() {
    let text = MfpicFmu::documentation(&scara()).unwrap();
    assert!(text.contains("joint 3: |dtau_d/dt| <= 0.4200 N/s, |tau_d(t)| <= 6.3000 N"));
    assert!(text.contains("gravity load |g(0)| = 26.7813 N needs at least 63.8 s"));
    assert!(text.contains("joint 1: |dtau_d/dt| <= 2.0000 N.m/s"));
    assert!(text.contains("paper's and what is ours") || text.contains("WHAT IS THE PAPER'S"));
}

#[test]
fn bad_parameters_fail_initialization_naming_them() {
    assert_rejected::<MfpicFmu>(&[
        ("ki[2]", -1.0, "`ki[2]`"),
        ("s_r[4]", 0.0, "`s_r[4]`"),
        ("G0", 0.0, "`G0` must be positive"),
        ("beta", 1.5, "`beta` must be in [0, 1]"),
        ("k_tau", -0.1, "`k_tau` must be non-negative"),
        ("Km[3]", 0.0, "`Km[3]`"),
        ("v_max[1]", -42.0, "`v_max[1]`"),
    ]);
}

#[test]
fn the_torque_rate_bound_is_g0_kp_s_r_plus_ki_s_e_and_holds() {
    let mut fmu = NamedInstance::<MfpicFmu>::new();
    fmu.set_all(&[("G0", 2.0), ("s_e[2]", 0.5), ("s_r[2]", 3.0)]);
    // Readable in initialization mode, from the parameters as they stand.
    assert_eq!(fmu.get("tau_d_rate_max[2]"), 2.0 * (0.25 * 3.0 + 1.5 * 0.5));
    assert_eq!(fmu.instance.exit_initialization_mode(), Status::Ok);
    let table_4 = [(1.5, 0.5), (1.5, 0.25), (0.02, 0.4), (0.04, 0.05)];
    let bound: Vec<f64> = (1..=4)
        .map(|i| fmu.get(&format!("tau_d_rate_max[{i}]")))
        .collect();
    for (i, (ki, kp)) in table_4.iter().enumerate() {
        let (s_e, s_r) = if i == 1 { (0.5, 3.0) } else { (1.0, 1.0) };
        assert_eq!(bound[i], 2.0 * (kp * s_r + ki * s_e), "joint {}", i + 1);
    }
    // Large errors both ways: tau_d never moves faster than the bound.
    let h = 1e-3;
    let mut previous: Vec<f64> = (1..=4).map(|i| fmu.get(&format!("tau_d[{i}]"))).collect();
    let mut fastest = [0.0f64; 4];
    for k in 0..400 {
        let sign = if (k / 100) % 2 == 0 { 1.0 } else { -1.0 };
        for i in 1..=4 {
            fmu.set(&format!("q_ref[{i}]"), sign * 5.0);
            fmu.set(&format!("dq_ref[{i}]"), sign * 9.0);
        }
        assert_eq!(fmu.instance.do_step(k as f64 * h, h), Status::Ok);
        for i in 0..4 {
            let now = fmu.get(&format!("tau_d[{}]", i + 1));
            fastest[i] = fastest[i].max((now - previous[i]).abs() / h);
            previous[i] = now;
        }
    }
    for i in 0..4 {
        assert!(
            fastest[i] <= bound[i] * (1.0 + 1e-12),
            "joint {}: {fastest:?} vs {bound:?}",
            i + 1
        );
        // With |E|, |R| >= 1 the banks saturate and G = G0: the bound is reached.
        assert!(
            fastest[i] >= bound[i] * (1.0 - 1e-9),
            "joint {}: {fastest:?} vs {bound:?}",
            i + 1
        );
    }
    // A calculated parameter cannot be set.
    assert_eq!(fmu.try_set("tau_d_rate_max[1]", 1.0), Status::Error);
}

fn inputs_at(k: usize, joint: usize) -> MfpicInputs {
    let t = k as f64 * 1e-3;
    let j = joint as f64;
    MfpicInputs {
        q_ref: 0.5 * (t * (1.0 + j)).sin(),
        dq_ref: 0.5 * (1.0 + j) * (t * (1.0 + j)).cos(),
        q: 1.5 * (3.0 * t + j).sin(),
        dq: 4.0 * (7.0 * t - j).cos(),
        tau_s: 600.0 * (5.0 * t + j).sin(),
        dtheta_m: 80.0 * (2.0 * t - j).cos(),
    }
}

#[test]
fn fmu_outputs_equal_the_bare_controller_bit_for_bit() {
    let mut fmu = NamedInstance::<MfpicFmu>::new();
    fmu.set("tau_d0[3]", -2.0);
    fmu.set("G0", 3.0);
    assert_eq!(fmu.instance.exit_initialization_mode(), Status::Ok);
    let mut params = MfpicParams::default();
    params.joints[2].tau_d0 = -2.0;
    for jp in &mut params.joints {
        jp.g0 = 3.0;
    }
    let mut bare = Mfpic::new(params).unwrap();
    let names = ["q_ref", "dq_ref", "q", "dq", "tau_s", "dtheta_m"];
    let mut saturated = false;
    for k in 0..500 {
        for j in 0..4 {
            let u = inputs_at(k, j);
            let vals = [u.q_ref, u.dq_ref, u.q, u.dq, u.tau_s, u.dtheta_m];
            for (name, value) in names.iter().zip(vals) {
                fmu.set(&format!("{name}[{}]", j + 1), value);
            }
            bare.set_inputs(j, u).unwrap();
        }
        for j in 0..4 {
            let want = bare.output(j).unwrap();
            assert_eq!(fmu.get(&format!("v[{}]", j + 1)), want.v, "step {k}");
            assert_eq!(fmu.get(&format!("tau_d[{}]", j + 1)), want.tau_d);
            saturated |= want.v.abs() == 42.0;
        }
        assert_eq!(fmu.instance.do_step(k as f64 * 1e-3, 1e-3), Status::Ok);
        bare.advance(1e-3).unwrap();
    }
    assert!(saturated);
}

#[test]
fn serialized_state_restores_bit_for_bit() {
    let robot = scara();
    let mut fmu = MfpicFmu::new(&robot);
    let mut values = MfpicFmu::interface(&robot).variables.start_values();
    fmu.initialize(&mut values, 0.0).unwrap();
    for k in 0..50 {
        for j in 0..4 {
            let u = inputs_at(k, j);
            values.set_real(fmu.layout.q_ref.at(j), u.q_ref);
            values.set_real(fmu.layout.tau_s.at(j), u.tau_s);
        }
        fmu.do_step(k as f64 * 1e-3, 1e-3, &mut values).unwrap();
    }
    let mut restored: MfpicFmu = postcard::from_bytes(&postcard::to_stdvec(&fmu).unwrap()).unwrap();
    let (mut a, mut b) = (values.clone(), values.clone());
    fmu.do_step(0.05, 1e-3, &mut a).unwrap();
    restored.do_step(0.05, 1e-3, &mut b).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        fmu.controller.get().unwrap().state(),
        restored.controller.get().unwrap().state()
    );
}

/// A crafted FMU state whose controller holds a non-finite torque command u = τ_d (the outputs,
/// checked by the layer, left finite) is refused by `fmi2DeSerializeFMUstate`, naming it; before,
/// it was accepted with fmi2OK.
#[test]
fn a_state_with_a_non_finite_torque_command_is_refused_by_name() {
    let inputs = [("q_ref[1]", 0.3), ("q_ref[3]", -0.2)];
    fmi_export::testing::assert_crafted_states_refused::<MfpicFmu>(
        &inputs,
        &[
            ("tau_d[1]", f64::NAN, "`tau_d[1]` must be finite, got NaN"),
            (
                "tau_d[3]",
                f64::INFINITY,
                "`tau_d[3]` must be finite, got inf",
            ),
        ],
    );
}
