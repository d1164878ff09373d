//! The FMU wrapper through the FMI layer's safe [`Instance`]: variable table, calculated P,
//! parameter errors, and outputs identical to the bare controller's.

use std::cell::RefCell;
use std::rc::Rc;

use fmi_export::description::{Causality, Initial};
use fmi_export::{FmuType, Instance, Log, Status};

use super::*;
use crate::controller::solve_lyapunov;

#[derive(Clone, Default)]
struct Collector(Rc<RefCell<Vec<String>>>);

impl Log for Collector {
    fn log(&self, _: Status, _: &str, message: &str) {
        self.0.borrow_mut().push(message.into());
    }
}

fn scara() -> Vec<JointKind> {
    DafcFmu::configure(None).unwrap()
}

fn vr(name: &str) -> u32 {
    thread_local! {
        static REFS: std::collections::HashMap<String, u32> = DafcFmu::interface(&scara())
            .variables
            .list()
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
    }
    REFS.with(|refs| {
        *refs
            .get(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
    })
}

fn instance(log: &Collector) -> Instance<DafcFmu> {
    let guid = fmi_export::model_description::<DafcFmu>(&scara())
        .guid()
        .unwrap();
    let mut i = Instance::instantiate(
        "dafc",
        FmuType::CoSimulation,
        &guid,
        None,
        false,
        Box::new(log.clone()),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    i
}

fn get(i: &mut Instance<DafcFmu>, name: &str) -> f64 {
    let mut out = [0.0];
    assert_eq!(i.get_real(&[vr(name)], &mut out), Status::Ok, "get {name}");
    out[0]
}

fn set(i: &mut Instance<DafcFmu>, name: &str, value: f64) {
    assert_eq!(i.set_real(&[vr(name)], &[value]), Status::Ok, "set {name}");
}

#[test]
fn interface_follows_spec_7_with_decentralized_dependencies() {
    let kinds = scara();
    let description = fmi_export::model_description::<DafcFmu>(&kinds);
    description.check().unwrap();
    let list = &description.variables;
    let index = |name: &str| list.iter().position(|v| v.name == name).unwrap();
    for i in 1..=4 {
        let own: Vec<usize> = ["q_ref", "dq_ref", "q", "dq"]
            .iter()
            .map(|b| index(&format!("{b}[{i}]")))
            .collect();
        let mut sorted = own.clone();
        sorted.sort_unstable();
        assert_eq!(list[index(&format!("v[{i}]"))].depends_on, sorted);
        assert_eq!(
            list[index(&format!("e[{i}]"))].depends_on,
            vec![own[0], own[2]]
        );
        for l in 1..=9 {
            assert!(list[index(&format!("yhat[{i},{l}]"))].depends_on.is_empty());
        }
    }
    assert_eq!(list[index("q[3]")].kind_unit(), Some("m"));
    assert_eq!(list[index("dq[3]")].kind_unit(), Some("m/s"));
    assert_eq!(list[index("e[1]")].kind_unit(), Some("rad"));
    for name in ["P[1,1]", "P[1,2]", "P[2,2]"] {
        let p = &list[index(name)];
        assert_eq!(p.causality, Causality::CalculatedParameter);
        assert_eq!(p.effective_initial(), Some(Initial::Calculated));
        assert!(description.initial_unknowns().any(|k| k == index(name)));
    }
    // 4 + 4·4 inputs, 4 + 4 + 36 outputs, 8 + 4 + 36 parameters, 3 calculated parameters.
    assert_eq!(list.len(), 16 + 44 + 48 + 3);
}

trait KindUnit {
    fn kind_unit(&self) -> Option<&str>;
}

impl KindUnit for fmi_export::description::ScalarVariable {
    fn kind_unit(&self) -> Option<&str> {
        match &self.kind {
            fmi_export::description::Kind::Real { unit, .. } => unit.as_deref(),
            _ => None,
        }
    }
}

#[test]
fn default_alpha_is_the_papers_for_four_joints_and_200_otherwise() {
    let start = |kinds: &[JointKind], name: &str| {
        DafcFmu::interface(&kinds.to_vec())
            .variables
            .list()
            .iter()
            .find(|v| v.name == name)
            .map(|v| match v.kind {
                fmi_export::description::Kind::Real { start, .. } => start.unwrap(),
                _ => unreachable!(),
            })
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
}

#[test]
fn p_is_readable_in_initialization_mode_and_solves_eq_28() {
    let log = Collector::default();
    let mut i = instance(&log);
    set(&mut i, "kp", 2.5);
    set(&mut i, "kd", 0.7);
    set(&mut i, "Q[1,1]", 3.0);
    set(&mut i, "Q[1,2]", 0.4);
    set(&mut i, "Q[2,2]", 0.5);
    let p = solve_lyapunov(2.5, 0.7, Symmetric2::new(3.0, 0.4, 0.5)).unwrap();
    assert_eq!(get(&mut i, "P[1,1]"), p.m11);
    assert_eq!(get(&mut i, "P[1,2]"), p.m12);
    assert_eq!(get(&mut i, "P[2,2]"), p.m22);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    assert_eq!(get(&mut i, "P[1,2]"), p.m12);
    // A calculated parameter cannot be set.
    assert_eq!(i.set_real(&[vr("P[1,1]")], &[1.0]), Status::Error);
}

#[test]
fn bad_parameters_fail_initialization_naming_them() {
    for (name, value, says) in [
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
    ] {
        let log = Collector::default();
        let mut i = instance(&log);
        set(&mut i, name, value);
        assert_eq!(i.exit_initialization_mode(), Status::Error, "{name}");
        let messages = log.0.borrow().join("\n");
        assert!(
            messages.contains("fmi2ExitInitializationMode") && messages.contains(says),
            "{name}: {messages}"
        );
    }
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
    let log = Collector::default();
    let mut i = instance(&log);
    set(&mut i, "yhat0[2,5]", 1.25);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    let mut params = DafcParams::default();
    params.joints[1].yhat0[4] = 1.25;
    let mut bare = Dafc::new(params).unwrap();
    let h = 1e-3;
    let mut saturated = false;
    for k in 0..500 {
        for j in 0..4 {
            let u = inputs_at(k, j);
            let n = j + 1;
            set(&mut i, &format!("q_ref[{n}]"), u.q_ref);
            set(&mut i, &format!("dq_ref[{n}]"), u.dq_ref);
            set(&mut i, &format!("q[{n}]"), u.q);
            set(&mut i, &format!("dq[{n}]"), u.dq);
            bare.set_inputs(j, u).unwrap();
        }
        for j in 0..4 {
            let n = j + 1;
            let want = bare.output(j).unwrap();
            assert_eq!(
                get(&mut i, &format!("v[{n}]")),
                want.v,
                "v[{n}] at step {k}"
            );
            assert_eq!(get(&mut i, &format!("e[{n}]")), want.e);
            for l in 0..9 {
                assert_eq!(get(&mut i, &format!("yhat[{n},{}]", l + 1)), want.yhat[l]);
            }
            saturated |= want.v.abs() == 42.0;
        }
        assert_eq!(i.do_step(k as f64 * h, h), Status::Ok);
        bare.advance(h).unwrap();
    }
    assert!(saturated, "the test inputs should drive v into saturation");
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
