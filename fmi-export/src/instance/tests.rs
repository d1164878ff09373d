//! The layer's semantics through a small test model: y = gain·x + u, x' = u.

use std::cell::RefCell;
use std::rc::Rc;

use super::*;
use crate::test_model::{GAIN, Integrator, U, Y};

#[derive(Clone, Default)]
struct Collector(Rc<RefCell<Vec<(Status, String, String)>>>);

impl Log for Collector {
    fn log(&self, status: Status, category: &str, message: &str) {
        self.0
            .borrow_mut()
            .push((status, category.into(), message.into()));
    }
}

impl Collector {
    fn last(&self) -> String {
        self.0
            .borrow()
            .last()
            .map(|m| m.2.clone())
            .unwrap_or_default()
    }
}

fn guid() -> String {
    crate::model_description::<Integrator>(&()).guid().unwrap()
}

fn instance(log: &Collector) -> Instance<Integrator> {
    Instance::instantiate(
        "a",
        FmuType::CoSimulation,
        &guid(),
        None,
        false,
        Box::new(log.clone()),
    )
    .unwrap_or_else(|e| panic!("instantiate failed: {e}"))
}

fn running(log: &Collector) -> Instance<Integrator> {
    let mut i = instance(log);
    assert_eq!(i.setup_experiment(None, 0.0, Some(1.0)), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i
}

fn y(i: &mut Instance<Integrator>) -> f64 {
    let mut out = [0.0];
    assert_eq!(i.get_real(&[Y.0], &mut out), Status::Ok);
    out[0]
}

#[test]
fn instantiate_checks_name_type_and_guid() {
    let log = Collector::default();
    let make = |name: &str, t: FmuType, g: &str| {
        Instance::<Integrator>::instantiate(name, t, g, None, false, Box::new(log.clone())).is_ok()
    };
    assert!(make("a", FmuType::CoSimulation, &guid()));
    assert!(!make("", FmuType::CoSimulation, &guid()));
    assert!(log.last().contains("name is empty"));
    assert!(!make("a", FmuType::ModelExchange, &guid()));
    assert!(log.last().contains("co-simulation only"));
    assert!(!make(
        "a",
        FmuType::CoSimulation,
        "{00000000-0000-0000-0000-000000000000}"
    ));
    assert!(log.last().contains("does not match"));
}

#[test]
fn outputs_follow_inputs_directly_and_state_advances_in_do_step() {
    let log = Collector::default();
    let mut i = running(&log);
    assert_eq!(i.set_real(&[U.0], &[3.0]), Status::Ok);
    assert_eq!(
        y(&mut i),
        3.0,
        "direct feedthrough at the communication point"
    );
    assert_eq!(i.do_step(0.0, 0.1,), Status::Ok);
    assert!((y(&mut i) - (2.0 * 0.3 + 3.0)).abs() < 1e-15);
    assert_eq!(i.time(), 0.1);
}

#[test]
fn outputs_are_readable_during_initialization() {
    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.set_real(&[U.0], &[1.5]), Status::Ok);
    assert_eq!(y(&mut i), 1.5);
}

#[test]
fn calls_out_of_sequence_are_errors() {
    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.do_step(0.0, 0.1), Status::Error);
    assert!(
        log.last().contains("Illegal call sequence"),
        "{}",
        log.last()
    );
    assert_eq!(i.state(), State::Error);

    let mut i = instance(&log);
    assert_eq!(
        i.get_real(&[Y.0], &mut [0.0]),
        Status::Error,
        "no outputs before initialization"
    );
    let mut i = instance(&log);
    assert_eq!(i.exit_initialization_mode(), Status::Error);
    let mut i = running(&log);
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Error);
    let mut i = running(&log);
    assert_eq!(i.enter_initialization_mode(), Status::Error);
    let mut i = running(&log);
    assert_eq!(i.terminate(), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.1), Status::Error);
    let mut i = running(&log);
    assert_eq!(i.cancel_step(), Status::Error);
}

#[test]
fn setters_enforce_causality_and_variability() {
    let log = Collector::default();
    let mut i = running(&log);
    assert_eq!(i.set_real(&[Y.0], &[1.0]), Status::Error);
    assert!(log.last().contains("is an output"));
    let mut i = running(&log);
    assert_eq!(i.set_real(&[GAIN.0], &[1.0]), Status::Error);
    assert!(log.last().contains("fixed parameter"));
    let mut i = running(&log);
    assert_eq!(i.set_real(&[99], &[1.0]), Status::Error);
    assert!(log.last().contains("value reference 99"));
    let mut i = running(&log);
    assert_eq!(i.set_real(&[U.0], &[f64::NAN]), Status::Error);
    assert!(log.last().contains("not finite"));
    let mut i = running(&log);
    assert_eq!(
        i.set_boolean(&[0], &[true]),
        Status::Error,
        "no Boolean variables"
    );
    let mut i = running(&log);
    assert_eq!(
        i.set_integer(&[0], &[1]),
        Status::Error,
        "no Integer variables"
    );
    let mut i = running(&log);
    assert_eq!(i.get_string(&[0]), Status::Error, "no String variables");
}

#[test]
fn do_step_checks_time_and_step() {
    let log = Collector::default();
    for (t, h, why) in [
        (0.0, 0.0, "positive"),
        (0.0, -0.1, "positive"),
        (0.0, f64::NAN, "positive"),
        (0.05, 0.1, "does not match"),
        (f64::INFINITY, 0.1, "not finite"),
        (0.0, 1.5, "beyond the stop time"),
    ] {
        let mut i = running(&log);
        assert_eq!(i.do_step(t, h), Status::Error, "t={t} h={h}");
        assert!(log.last().contains(why), "{}", log.last());
    }
    let mut i = running(&log);
    assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
    assert_eq!(
        i.do_step(0.099_999_999_999_999_98, 0.1),
        Status::Ok,
        "relative tolerance on t"
    );
}

#[test]
fn setup_rejects_stop_before_start_and_initialization_rejects_bad_parameters() {
    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.setup_experiment(None, 1.0, Some(0.5)), Status::Error);
    assert!(log.last().contains("before the start time"));
    let mut i = instance(&log);
    assert_eq!(i.set_real(&[GAIN.0], &[-1.0]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Error);
    assert!(log.last().contains("gain must not be negative"));
}

#[test]
fn non_finite_outputs_are_errors() {
    let log = Collector::default();
    let mut i = running(&log);
    assert_eq!(i.set_real(&[U.0], &[1e308]), Status::Ok);
    assert_eq!(
        i.do_step(0.0, 0.1),
        Status::Ok,
        "y = 2e307 + 1e308 is finite"
    );
    assert_eq!(
        i.do_step(0.1, 0.9),
        Status::Error,
        "y = 2·(1e307 + 9e307) + 1e308 overflows"
    );
    assert!(log.last().contains("output `y`"), "{}", log.last());
}

#[test]
fn reset_restores_start_values() {
    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.set_real(&[GAIN.0], &[5.0]), Status::Ok);
    assert_eq!(i.reset(), Status::Ok);
    assert_eq!(i.state(), State::Instantiated);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    assert_eq!(i.set_real(&[U.0], &[1.0]), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.5), Status::Ok);
    assert_eq!(
        y(&mut i),
        2.0 * 0.5 + 1.0,
        "gain is back at its start value 2"
    );
}

#[test]
fn fmu_state_round_trips_through_bytes() {
    let log = Collector::default();
    let mut i = running(&log);
    assert_eq!(i.set_real(&[U.0], &[1.0]), Status::Ok);
    assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
    let mut saved = None;
    assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
    assert_eq!(i.do_step(0.1, 0.1), Status::Ok);
    let after = y(&mut i);
    let mut bytes = Vec::new();
    assert_eq!(
        i.serialize_fmu_state(saved.as_ref().unwrap(), &mut bytes),
        Status::Ok
    );

    let mut other = running(&log);
    let mut restored = None;
    assert_eq!(
        other.deserialize_fmu_state(&bytes, &mut restored),
        Status::Ok
    );
    assert_eq!(other.set_fmu_state(restored.as_ref().unwrap()), Status::Ok);
    assert_eq!(other.time(), 0.1);
    assert_eq!(other.do_step(0.1, 0.1), Status::Ok);
    assert_eq!(y(&mut other).to_bits(), after.to_bits());

    for (name, bad) in [
        ("truncated", bytes[..bytes.len() - 3].to_vec()),
        ("corrupted", {
            let mut b = bytes.clone();
            let k = b.len() - 12;
            b[k] ^= 0x40;
            b
        }),
        ("magic", {
            let mut b = bytes.clone();
            b[0] = b'X';
            b
        }),
        ("empty", vec![]),
    ] {
        let mut i = running(&log);
        let mut out = None;
        assert_eq!(
            i.deserialize_fmu_state(&bad, &mut out),
            Status::Error,
            "{name}"
        );
        assert!(out.is_none());
    }
}

#[test]
fn errors_are_logged_even_with_logging_off_and_events_only_when_on() {
    let log = Collector::default();
    let mut i = running(&log);
    let before = log.0.borrow().len();
    assert_eq!(i.terminate(), Status::Ok);
    assert_eq!(
        log.0.borrow().len(),
        before,
        "logging is off: no event messages"
    );
    assert_eq!(i.do_step(0.0, 0.1), Status::Error);
    assert_eq!(log.0.borrow().last().unwrap().0, Status::Error);

    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.set_debug_logging(true, &["logEvents"]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    assert!(log.0.borrow().iter().any(|m| m.1 == "logEvents"));
    assert_eq!(i.set_debug_logging(true, &["logNonsense"]), Status::Error);
    assert!(log.last().contains("unknown log category"));
}

#[test]
fn status_queries() {
    let log = Collector::default();
    let mut i = running(&log);
    assert_eq!(i.do_step(0.0, 0.25), Status::Ok);
    assert_eq!(
        i.get_real_status(StatusKind::LastSuccessfulTime),
        (Status::Ok, 0.25)
    );
    assert_eq!(
        i.get_boolean_status(StatusKind::Terminated),
        (Status::Ok, false)
    );
    assert_eq!(i.get_status(StatusKind::DoStepStatus), Status::Discard);
}

#[test]
fn numbers_in_messages_are_short_bounds_and_scientific_tolerances() {
    // A bound of f64::MIN_POSITIVE or f64::MAX used to print all of its ~310 decimal digits.
    assert_eq!(number(f64::MIN_POSITIVE), "2.2250738585072014e-308");
    assert_eq!(number(f64::MAX), "1.7976931348623157e308");
    assert_eq!(number(0.0), "0");
    assert_eq!(number(15.0), "15");
    let message = format!(
        "variable `t_f`: the value {} is outside [{}, {}]",
        number(0.0),
        number(f64::MIN_POSITIVE),
        "inf"
    );
    assert!(message.len() < 80, "{message}");

    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.setup_experiment(Some(-1e-7), 0.0, None), Status::Error);
    assert!(
        log.last().contains("the tolerance -1e-7 "),
        "{}",
        log.last()
    );
}

/// A serialized state, altered and written again with a valid checksum, as a crafted one would be.
fn crafted(i: &mut Instance<Integrator>, alter: impl FnOnce(&mut Snapshot<Integrator>)) -> Vec<u8> {
    let mut saved = None;
    assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
    let mut snapshot = *saved.unwrap();
    alter(&mut snapshot);
    snapshot::serialize(&snapshot, "Integrator", &guid()).unwrap()
}

#[test]
fn crafted_fmu_states_are_refused_with_the_reason() {
    let log = Collector::default();
    type Alter = fn(&mut Snapshot<Integrator>);
    let cases: [(&str, Alter, &str); 8] = [
        (
            "NaN value",
            |s| s.values.real[U.0 as usize] = f64::NAN,
            "`u` is NaN",
        ),
        (
            "infinite output",
            |s| s.values.real[Y.0 as usize] = f64::INFINITY,
            "`y` is inf",
        ),
        ("NaN time", |s| s.time = f64::NAN, "time NaN"),
        ("Fatal", |s| s.state = State::Fatal, "Fatal"),
        (
            "stop before start",
            |s| s.stop_time = Some(-1.0),
            "stop time",
        ),
        (
            "time before start",
            |s| s.time = -5.0,
            "before its start time",
        ),
        (
            "parameter initialization rejects",
            |s| s.values.real[GAIN.0 as usize] = -1.0,
            "do not initialize",
        ),
        ("model state", |s| s.model.x = f64::NAN, "x is NaN"),
    ];
    for (what, alter, reason) in cases {
        let mut i = running(&log);
        let bytes = crafted(&mut i, alter);
        let mut out = None;
        assert_eq!(
            i.deserialize_fmu_state(&bytes, &mut out),
            Status::Error,
            "{what}"
        );
        assert!(out.is_none(), "{what}");
        assert!(
            log.last().contains("refused") && log.last().contains(reason),
            "{what}: {}",
            log.last()
        );
        // The same state handed to fmi2SetFMUstate directly is refused too.
        let mut i = running(&log);
        let mut saved = None;
        assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
        let mut saved = saved.unwrap();
        alter(&mut saved);
        assert_eq!(i.set_fmu_state(&saved), Status::Error, "{what}");
        assert_eq!(i.time(), 0.0, "{what}: nothing restored");
    }
    let mut i = running(&log);
    let bytes = crafted(&mut i, |_| {});
    let mut out = None;
    assert_eq!(
        i.deserialize_fmu_state(&bytes, &mut out),
        Status::Ok,
        "unaltered"
    );
}

#[test]
fn no_getter_hands_out_a_non_finite_value_with_ok() {
    let log = Collector::default();
    let mut i = running(&log);
    // A value a failure left behind (here put there directly): refused, not returned with OK.
    i.values.real[Y.0 as usize] = f64::INFINITY;
    let mut out = [0.0];
    assert_eq!(i.get_real(&[Y.0], &mut out), Status::Error);
    assert!(log.last().contains("`y`"), "{}", log.last());
    assert_eq!(out[0], 0.0, "nothing written");
}

#[test]
fn a_failed_initialization_leaves_no_half_computed_output() {
    let log = Collector::default();
    let mut i = instance(&log);
    assert_eq!(i.set_real(&[U.0], &[1e308]), Status::Ok);
    assert_eq!(i.set_real(&[GAIN.0], &[1.0]), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    // y = gain·0 + u is finite; make initialization fail on the output check instead.
    i.values.real[U.0 as usize] = f64::INFINITY;
    assert_eq!(i.exit_initialization_mode(), Status::Error);
    assert_eq!(i.values.real[Y.0 as usize], 0.0, "y was not committed");
    let mut out = [0.0];
    assert_eq!(i.get_real(&[Y.0], &mut out), Status::Ok);
    assert!(out[0].is_finite());
}
