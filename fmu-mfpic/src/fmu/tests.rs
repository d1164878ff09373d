//! The FMU wrapper through the FMI layer's safe [`Instance`]: variable table, defaults from the
//! robot, parameter errors, and outputs identical to the bare controller's.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use fmi_export::description::Kind;
use fmi_export::{FmuType, Instance, Log, Status};

use super::*;

#[derive(Clone, Default)]
struct Collector(Rc<RefCell<Vec<String>>>);

impl Log for Collector {
    fn log(&self, _: Status, _: &str, message: &str) {
        self.0.borrow_mut().push(message.into());
    }
}

fn scara() -> RobotDescription {
    MfpicFmu::configure(None).unwrap()
}

fn vr(name: &str) -> u32 {
    thread_local! {
        static REFS: HashMap<String, u32> = MfpicFmu::interface(&scara())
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

fn start_and_unit(robot: &RobotDescription, name: &str) -> (Option<f64>, Option<String>) {
    let list = MfpicFmu::interface(robot).variables;
    let v = list.list().iter().find(|v| v.name == name).unwrap();
    match &v.kind {
        Kind::Real { start, unit, .. } => (*start, unit.clone()),
        _ => unreachable!(),
    }
}

fn instance(log: &Collector) -> Instance<MfpicFmu> {
    let guid = fmi_export::model_description::<MfpicFmu>(&scara())
        .guid()
        .unwrap();
    let mut i = Instance::instantiate(
        "mfpic",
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

fn get(i: &mut Instance<MfpicFmu>, name: &str) -> f64 {
    let mut out = [0.0];
    assert_eq!(i.get_real(&[vr(name)], &mut out), Status::Ok, "get {name}");
    out[0]
}

fn set(i: &mut Instance<MfpicFmu>, name: &str, value: f64) {
    assert_eq!(i.set_real(&[vr(name)], &[value]), Status::Ok, "set {name}");
}

#[test]
fn interface_follows_spec_7_with_direct_dependencies_of_v_only() {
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
    // 6·4 inputs, 2·4 outputs, 10·4 + 3 parameters.
    assert_eq!(list.len(), 24 + 8 + 43);
}

#[test]
fn defaults_are_table_4_and_the_robots_motors_with_honest_units() {
    let robot = scara();
    for (i, (ki, kp)) in [(1.5, 0.5), (1.5, 0.25), (0.02, 0.4), (0.04, 0.05)]
        .iter()
        .enumerate()
    {
        let n = i + 1;
        assert_eq!(start_and_unit(&robot, &format!("k_i[{n}]")).0, Some(*ki));
        assert_eq!(start_and_unit(&robot, &format!("k_p[{n}]")).0, Some(*kp));
        assert_eq!(start_and_unit(&robot, &format!("R[{n}]")).0, Some(1.6));
        assert_eq!(start_and_unit(&robot, &format!("Km[{n}]")).0, Some(0.26));
        assert_eq!(start_and_unit(&robot, &format!("Kb[{n}]")).0, Some(0.26));
        assert_eq!(start_and_unit(&robot, &format!("r[{n}]")).0, Some(0.01));
        assert_eq!(start_and_unit(&robot, &format!("u_max[{n}]")).0, Some(42.0));
        assert_eq!(start_and_unit(&robot, &format!("tau_d0[{n}]")).0, Some(0.0));
    }
    assert_eq!(start_and_unit(&robot, "G0").0, Some(1.0));
    assert_eq!(start_and_unit(&robot, "beta").0, Some(0.5));
    assert_eq!(start_and_unit(&robot, "k_tau").0, Some(1.0));
    let unit = |name: &str| start_and_unit(&robot, name).1;
    assert_eq!(unit("tau_s[3]").as_deref(), Some("N"));
    assert_eq!(unit("tau_d[1]").as_deref(), Some("N.m"));
    assert_eq!(unit("k_i[1]").as_deref(), Some("N.m/rad.s"));
    assert_eq!(unit("k_p[3]").as_deref(), Some("N/m"));
    assert_eq!(unit("r[3]").as_deref(), Some("m/rad"));
    assert_eq!(unit("r[1]"), None);

    // Another robot: its motors' constants, joint-1 gains of Table 4 everywhere.
    let mut two = robot.clone();
    two.joints.truncate(2);
    two.joints[1].motor.armature_resistance = 2.5;
    assert_eq!(start_and_unit(&two, "R[2]").0, Some(2.5));
    assert_eq!(start_and_unit(&two, "k_i[2]").0, Some(FALLBACK_GAINS.0));
    assert_eq!(start_and_unit(&two, "k_p[2]").0, Some(FALLBACK_GAINS.1));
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
    for (name, value, says) in [
        ("k_i[2]", -1.0, "`k_i[2]`"),
        ("s_r[4]", 0.0, "`s_r[4]`"),
        ("G0", 0.0, "`G0` must be positive"),
        ("beta", 1.5, "`beta` must be in [0, 1]"),
        ("k_tau", -0.1, "`k_tau` must be non-negative"),
        ("Km[3]", 0.0, "`Km[3]`"),
        ("u_max[1]", -42.0, "`u_max[1]`"),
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
    let log = Collector::default();
    let mut i = instance(&log);
    set(&mut i, "tau_d0[3]", -2.0);
    set(&mut i, "G0", 3.0);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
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
                set(&mut i, &format!("{name}[{}]", j + 1), value);
            }
            bare.set_inputs(j, u).unwrap();
        }
        for j in 0..4 {
            let want = bare.output(j).unwrap();
            assert_eq!(get(&mut i, &format!("v[{}]", j + 1)), want.v, "step {k}");
            assert_eq!(get(&mut i, &format!("tau_d[{}]", j + 1)), want.tau_d);
            saturated |= want.v.abs() == 42.0;
        }
        assert_eq!(i.do_step(k as f64 * 1e-3, 1e-3), Status::Ok);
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
