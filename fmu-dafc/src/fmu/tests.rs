//! The FMU wrapper through the FMI layer's safe [`Instance`](fmi_export::Instance): variable
//! table, calculated P, parameter errors, and outputs identical to the bare controller's.

use controllers::dafc::{FALLBACK_ALPHA, solve_lyapunov};
use fmi_export::Status;
use fmi_export::description::{Causality, Initial};
use fmi_export::testing::{
    NamedInstance, assert_descriptions_and_units, assert_rejected, real_start_and_unit, variable,
};

use super::*;

fn scara() -> Vec<JointKind> {
    DafcFmu::configure(None).unwrap()
}

#[test]
fn interface_is_decentralized_with_the_declared_dependencies() {
    let kinds = scara();
    let description = fmi_export::model_description::<DafcFmu>(&kinds);
    description.check().unwrap();
    let list = &description.variables;
    let index = |name: &str| list.iter().position(|v| v.name == name).unwrap();
    for i in 1..=4 {
        let own = |names: &[&str]| -> Vec<usize> {
            let mut refs: Vec<usize> = names.iter().map(|b| index(&format!("{b}[{i}]"))).collect();
            refs.sort_unstable();
            refs
        };
        let depends = |name: &str| &list[index(&format!("{name}[{i}]"))].depends_on;
        assert_eq!(depends("v"), &own(&["q_ref", "dq_ref", "q", "dq"]));
        assert_eq!(depends("e"), &own(&["q_ref", "q"]));
        assert_eq!(depends("de"), &own(&["dq_ref", "dq"]));
        assert!(depends("int_e").is_empty(), "int_e is state");
        for l in 1..=9 {
            assert!(list[index(&format!("yhat[{i},{l}]"))].depends_on.is_empty());
        }
    }
    // Joint 3 of the SCARA is prismatic.
    let units = [
        ("q[3]", "m"),
        ("dq[3]", "m/s"),
        ("e[1]", "rad"),
        ("int_e[1]", "rad.s"),
        ("int_e[3]", "m.s"),
        ("de[2]", "rad/s"),
        ("de[3]", "m/s"),
    ];
    for (name, unit) in units {
        let declared = real_start_and_unit::<DafcFmu>(&kinds, name).1;
        assert_eq!(declared.as_deref(), Some(unit), "{name}");
    }
    for name in ["P[1,1]", "P[1,2]", "P[2,2]"] {
        let p = variable(&description, name);
        assert_eq!(p.causality, Causality::CalculatedParameter);
        assert_eq!(p.effective_initial(), Some(Initial::Calculated));
        assert!(description.initial_unknowns().any(|k| k == index(name)));
    }
    assert_descriptions_and_units(&description);
    assert!(
        variable(&description, "alpha[2]")
            .description
            .contains("joint 2")
    );
    // 4 + 4·4 inputs, 4 + 4 + 36 + 4 + 4 outputs, 8 + 4 + 36 parameters, 3 calculated.
    assert_eq!(list.len(), 16 + 52 + 48 + 3);
}

#[test]
fn default_alpha_is_the_papers_for_four_joints_and_200_otherwise() {
    let start = |kinds: &[JointKind], name: &str| {
        real_start_and_unit::<DafcFmu>(&kinds.to_vec(), name)
            .0
            .unwrap()
    };
    let scara = scara();
    for (i, a) in [200.0, 600.0, 500.0, 400.0].iter().enumerate() {
        assert_eq!(start(&scara, &format!("alpha[{}]", i + 1)), *a);
    }
    let six = vec![JointKind::Revolute; 6];
    for i in 1..=6 {
        assert_eq!(start(&six, &format!("alpha[{i}]")), FALLBACK_ALPHA);
    }
    assert!(
        DafcFmu::documentation(&six)
            .unwrap()
            .contains("alpha = (200, 200, 200, 200, 200, 200)")
    );
    // The shared gains come from the controller's defaults.
    let d = DafcParams::default();
    for (name, value) in [("kp", d.kp), ("kd", d.kd), ("k1", d.k1), ("sigma", d.sigma)] {
        assert_eq!(start(&scara, name), value, "{name}");
    }
    assert_eq!(start(&scara, "v_max"), d.v_max);
    assert_eq!(start(&scara, "Q[2,2]"), d.q.m22);
}

#[test]
fn p_is_readable_in_initialization_mode_and_solves_eq_28() {
    let mut fmu = NamedInstance::<DafcFmu>::new();
    fmu.set_all(&[
        ("kp", 2.5),
        ("kd", 0.7),
        ("Q[1,1]", 3.0),
        ("Q[1,2]", 0.4),
        ("Q[2,2]", 0.5),
    ]);
    let p = solve_lyapunov(2.5, 0.7, Symmetric2::new(3.0, 0.4, 0.5)).unwrap();
    assert_eq!(fmu.get("P[1,1]"), p.m11);
    assert_eq!(fmu.get("P[1,2]"), p.m12);
    assert_eq!(fmu.get("P[2,2]"), p.m22);
    assert_eq!(fmu.instance.exit_initialization_mode(), Status::Ok);
    assert_eq!(fmu.get("P[1,2]"), p.m12);
    // A calculated parameter cannot be set.
    assert_eq!(fmu.try_set("P[1,1]", 1.0), Status::Error);
}

#[test]
fn bad_parameters_fail_initialization_naming_them() {
    assert_rejected::<DafcFmu>(&[
        ("kp", 0.0, "`kp`"),
        ("kd", -1.0, "`kd`"),
        ("k1", 0.0, "`k1`"),
        ("sigma", -0.3, "`sigma`"),
        ("v_max", 0.0, "`v_max`"),
        ("alpha[3]", 0.0, "`alpha[3]`"),
        (
            "Q[1,2]",
            2.0,
            "Q = [[1, 2], [2, 1]] must be positive definite",
        ),
    ]);
}

/// A deterministic input sequence with large errors (both banks saturated at times).
fn inputs_at(k: usize, joint: usize) -> DafcInputs {
    let t = k as f64 * 1e-3;
    let j = joint as f64;
    DafcInputs {
        q_ref: 0.5 * (t * (1.0 + j)).sin(),
        dq_ref: 0.5 * (1.0 + j) * (t * (1.0 + j)).cos(),
        q: 1.5 * (3.0 * t + j).sin(),
        dq: 4.0 * (7.0 * t - j).cos(),
    }
}

#[test]
fn fmu_outputs_equal_the_bare_controller_bit_for_bit() {
    let mut fmu = NamedInstance::<DafcFmu>::new();
    fmu.set("yhat0[2,5]", 1.25);
    assert_eq!(fmu.instance.exit_initialization_mode(), Status::Ok);
    let mut params = DafcParams::default();
    params.joints[1].yhat0[4] = 1.25;
    let mut bare = Dafc::new(params).unwrap();
    let h = 1e-3;
    let mut saturated = false;
    // ∫e from the tracking errors the FMU reports, by the same forward Euler (docs/MODEL.md §2).
    let mut integral = [0.0f64; 4];
    for k in 0..500 {
        for j in 0..4 {
            let u = inputs_at(k, j);
            let n = j + 1;
            fmu.set(&format!("q_ref[{n}]"), u.q_ref);
            fmu.set(&format!("dq_ref[{n}]"), u.dq_ref);
            fmu.set(&format!("q[{n}]"), u.q);
            fmu.set(&format!("dq[{n}]"), u.dq);
            bare.set_inputs(j, u).unwrap();
        }
        for (j, integral) in integral.iter_mut().enumerate() {
            let n = j + 1;
            let want = bare.output(j).unwrap();
            let u = inputs_at(k, j);
            assert_eq!(fmu.get(&format!("v[{n}]")), want.v, "v[{n}] at step {k}");
            assert_eq!(fmu.get(&format!("e[{n}]")), want.e);
            assert_eq!(fmu.get(&format!("de[{n}]")), u.dq_ref - u.dq, "de[{n}]");
            assert_eq!(fmu.get(&format!("int_e[{n}]")), *integral, "int_e[{n}]");
            assert_eq!(
                fmu.get(&format!("int_e[{n}]")),
                bare.state().joints()[j].integral_error
            );
            for l in 0..9 {
                assert_eq!(fmu.get(&format!("yhat[{n},{}]", l + 1)), want.yhat[l]);
            }
            saturated |= want.v.abs() == 42.0;
            *integral += h * want.e;
        }
        assert_eq!(fmu.instance.do_step(k as f64 * h, h), Status::Ok);
        bare.advance(h).unwrap();
    }
    assert!(saturated, "the test inputs should drive v into saturation");
    assert!(integral.iter().all(|x| x.abs() > 1e-3), "{integral:?}");
}

#[test]
fn serialized_state_restores_bit_for_bit() {
    let kinds = scara();
    let mut fmu = DafcFmu::new(&kinds);
    let variables = DafcFmu::interface(&kinds).variables;
    let mut values = variables.start_values();
    fmu.initialize(&mut values, 0.0).unwrap();
    for k in 0..50 {
        for j in 0..4 {
            let u = inputs_at(k, j);
            values.set_real(fmu.layout.q_ref.at(j), u.q_ref);
            values.set_real(fmu.layout.q.at(j), u.q);
            values.set_real(fmu.layout.dq.at(j), u.dq);
        }
        fmu.do_step(k as f64 * 1e-3, 1e-3, &mut values).unwrap();
    }
    let bytes = postcard::to_stdvec(&fmu).unwrap();
    let mut restored: DafcFmu = postcard::from_bytes(&bytes).unwrap();
    let (mut a, mut b) = (values.clone(), values.clone());
    fmu.do_step(0.05, 1e-3, &mut a).unwrap();
    restored.do_step(0.05, 1e-3, &mut b).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        fmu.controller.get().unwrap().state(),
        restored.controller.get().unwrap().state()
    );
    // An uninitialized model round-trips too.
    let fresh: DafcFmu =
        postcard::from_bytes(&postcard::to_stdvec(&DafcFmu::new(&kinds)).unwrap()).unwrap();
    assert!(fresh.controller.as_ref().is_none());
}

/// A crafted FMU state whose controller holds a non-finite ∫e or ŷ (the outputs, checked by the
/// layer, left finite) is refused by `fmi2DeSerializeFMUstate`, naming the value; before, it was
/// accepted with fmi2OK.
#[test]
fn a_state_with_a_non_finite_integrator_or_centre_is_refused_by_name() {
    let inputs = [("q_ref[1]", 0.3), ("q_ref[2]", -0.2), ("dq_ref[4]", 0.5)];
    fmi_export::testing::assert_crafted_states_refused::<DafcFmu>(
        &inputs,
        &[
            ("yhat[2,5]", f64::NAN, "`yhat[2,5]` must be finite, got NaN"),
            (
                "yhat[1,6]",
                f64::INFINITY,
                "`yhat[1,6]` must be finite, got inf",
            ),
            (
                "int_e[1]",
                f64::NEG_INFINITY,
                "`int_e[1]` must be finite, got -inf",
            ),
        ],
    );
}
