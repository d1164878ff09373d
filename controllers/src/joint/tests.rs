//! The shared per-joint bookkeeping (docs/MODEL.md §2, §4), through both controllers: index and
//! finiteness checks, restore (also of crafted states), reset, determinism.

use serde::{Deserialize, Serialize};

use super::*;
use crate::dafc::{self, Dafc, DafcInputs, DafcParams};
use crate::mfpic::{self, Mfpic, MfpicInputs, MfpicParams};

/// Joint j's inputs at step k of a recorded run: (q_ref, dq_ref, q, dq, τ_s, θm').
fn recorded(k: usize, j: usize) -> [f64; 6] {
    let (t, s) = (k as f64 * 1e-3, 1.0 + j as f64);
    [
        0.5 * t * s,
        0.5 * s,
        0.2 * t * t,
        0.4 * t,
        3.0 * t,
        20.0 * t,
    ]
}

/// A controller at its defaults that takes one joint's recorded inputs and steps 1 ms.
trait Recorded: Sized + Clone + PartialEq + std::fmt::Debug {
    type Joint: JointState + PartialEq + std::fmt::Debug + Serialize + for<'de> Deserialize<'de>;
    fn fresh() -> Self;
    fn feed(&mut self, joint: usize, u: [f64; 6]);
    fn step(&mut self);
    fn states(&self) -> &JointStates<Self::Joint>;
    fn restore(&mut self, saved: &JointStates<Self::Joint>) -> Result<(), String>;
    fn reset(&mut self);
    fn voltage(&self, joint: usize) -> f64;

    /// `steps` steps on the recorded inputs.
    fn run(steps: usize) -> Self {
        let mut c = Self::fresh();
        for k in 0..steps {
            (0..4).for_each(|j| c.feed(j, recorded(k, j)));
            c.step();
        }
        c
    }
}

/// The [`Recorded`] methods both controllers answer with inherent methods of the same names.
macro_rules! same_names {
    ($controller:ty, $joint:ty) => {
        type Joint = $joint;
        fn fresh() -> Self {
            <$controller>::new(Default::default()).unwrap()
        }
        fn step(&mut self) {
            self.advance(1e-3).unwrap();
        }
        fn states(&self) -> &JointStates<Self::Joint> {
            self.state()
        }
        fn restore(&mut self, saved: &JointStates<Self::Joint>) -> Result<(), String> {
            <$controller>::restore(self, saved).map_err(|e| e.to_string())
        }
        fn reset(&mut self) {
            <$controller>::reset(self)
        }
        fn voltage(&self, joint: usize) -> f64 {
            self.output(joint).unwrap().v
        }
    };
}

impl Recorded for Dafc {
    same_names!(Dafc, dafc::DafcJointState);
    fn feed(&mut self, joint: usize, [q_ref, dq_ref, q, dq, ..]: [f64; 6]) {
        let u = DafcInputs {
            q_ref,
            dq_ref,
            q,
            dq,
        };
        self.set_inputs(joint, u).unwrap();
    }
}

impl Recorded for Mfpic {
    same_names!(Mfpic, mfpic::MfpicJointState);
    fn feed(&mut self, joint: usize, [q_ref, dq_ref, q, dq, tau_s, dtheta_m]: [f64; 6]) {
        let u = MfpicInputs {
            q_ref,
            dq_ref,
            q,
            dq,
            tau_s,
            dtheta_m,
        };
        self.set_inputs(joint, u).unwrap();
    }
}

fn dafc_run(steps: usize) -> Dafc {
    Dafc::run(steps)
}

fn mfpic_run(steps: usize) -> Mfpic {
    Mfpic::run(steps)
}

#[test]
fn a_restored_dafc_state_with_a_non_finite_integrator_or_centre_is_refused_by_name() {
    let good = dafc_run(30);
    type Craft = fn(&mut dafc::DafcState);
    let cases: [(Craft, &str); 4] = [
        (|s| s.joints[1].yhat[4] = f64::NAN, "`yhat[2,5]`"),
        (|s| s.joints[3].yhat[8] = f64::NEG_INFINITY, "`yhat[4,9]`"),
        (|s| s.joints[0].integral_error = f64::INFINITY, "`int_e[1]`"),
        (|s| s.joints[2].inputs.dq = f64::NAN, "`dq[3]`"),
    ];
    for (craft, name) in cases {
        let mut state = good.state().clone();
        craft(&mut state);
        let mut c = good.clone();
        let err = c.restore(&state).unwrap_err();
        assert!(matches!(err, dafc::Error::Joint(_)), "{err:?}");
        assert!(err.to_string().contains(name), "{name}: {err}");
        assert_eq!(c, good, "a refused restore changes nothing");
        let rebuilt = Dafc::restored(DafcParams::default(), &state).unwrap_err();
        assert_eq!(rebuilt.to_string(), err.to_string());
    }
    let mut state = good.state().clone();
    state.joints[1].yhat[4] = f64::NAN;
    assert!(matches!(
        good.clone().restore(&state),
        Err(dafc::Error::Joint(Error::NonFiniteState {
            joint: 1,
            field: "yhat",
            element: Some(5),
            value,
        })) if value.is_nan()
    ));
}

#[test]
fn a_restored_mfpic_state_with_a_non_finite_torque_command_is_refused_by_name() {
    let good = mfpic_run(30);
    type Craft = fn(&mut mfpic::MfpicState);
    let cases: [(Craft, &str); 3] = [
        (|s| s.joints[2].tau_d = f64::NAN, "`tau_d[3]`"),
        (|s| s.joints[0].tau_d = f64::INFINITY, "`tau_d[1]`"),
        (|s| s.joints[3].inputs.dtheta_m = f64::NAN, "`dtheta_m[4]`"),
    ];
    for (craft, name) in cases {
        let mut state = good.state().clone();
        craft(&mut state);
        let mut c = good.clone();
        let err = c.restore(&state).unwrap_err();
        assert!(err.to_string().contains(name), "{name}: {err}");
        assert_eq!(c, good, "a refused restore changes nothing");
        let rebuilt = Mfpic::restored(MfpicParams::default(), &state).unwrap_err();
        assert_eq!(rebuilt.to_string(), err.to_string());
    }
}

#[test]
fn the_shared_errors_name_the_fmi_variable() {
    let cases = [
        (
            Error::NonFiniteState {
                joint: 1,
                field: "yhat",
                element: Some(5),
                value: f64::NAN,
            },
            "the restored state `yhat[2,5]` must be finite, got NaN",
        ),
        (
            Error::NonFiniteState {
                joint: 0,
                field: "int_e",
                element: None,
                value: f64::INFINITY,
            },
            "the restored state `int_e[1]` must be finite, got inf",
        ),
        (
            Error::NonFiniteInput {
                joint: 3,
                input: "tau_s",
                value: f64::NAN,
            },
            "input `tau_s[4]` must be finite, got NaN",
        ),
    ];
    for (error, message) in cases {
        assert_eq!(error.to_string(), message);
        // Each controller's error shows it unchanged.
        assert_eq!(dafc::Error::from(error.clone()).to_string(), message);
        assert_eq!(mfpic::Error::from(error).to_string(), message);
    }
}

#[test]
fn step_sizes_must_be_positive_and_finite() {
    assert_eq!(check_step(1e-3), Ok(()));
    assert_eq!(check_step(f64::MIN_POSITIVE), Ok(()));
    for h in [0.0, -0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(check_step(h), Err(Error::StepSize { .. })), "{h}");
    }
}

#[test]
fn a_refused_input_or_index_changes_nothing_and_reset_returns_to_the_start() {
    let mut c = mfpic_run(20);
    let before = c.clone();
    assert!(c.set_inputs(4, MfpicInputs::default()).is_err());
    let bad = MfpicInputs {
        q: f64::NAN,
        ..MfpicInputs::default()
    };
    assert!(c.set_inputs(1, bad).is_err());
    assert_eq!(c, before);
    c.reset();
    assert_eq!(c, Mfpic::new(MfpicParams::default()).unwrap());
    let mut d = dafc_run(20);
    d.reset();
    assert_eq!(d, Dafc::new(DafcParams::default()).unwrap());
}

#[test]
fn runs_are_deterministic_and_a_restored_run_continues_bit_for_bit() {
    let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<_>>();
    let dafc_outputs = |c: &Dafc| bits((0..4).map(|j| c.output(j).unwrap().v).collect());
    let mfpic_outputs = |c: &Mfpic| bits((0..4).map(|j| c.output(j).unwrap().v).collect());
    assert_eq!(dafc_outputs(&dafc_run(400)), dafc_outputs(&dafc_run(400)));
    assert_eq!(
        mfpic_outputs(&mfpic_run(400)),
        mfpic_outputs(&mfpic_run(400))
    );
    // A fresh controller restored to a state mid-run is the same controller.
    let mid = dafc_run(200);
    let mut fresh = Dafc::new(DafcParams::default()).unwrap();
    fresh.restore(mid.state()).unwrap();
    assert_eq!(fresh, mid);
    let mid = mfpic_run(200);
    let mut fresh = Mfpic::new(MfpicParams::default()).unwrap();
    fresh.restore(mid.state()).unwrap();
    assert_eq!(fresh, mid);
}

/// Every input and integrated quantity of every joint, as bits, through the shared names.
fn bits<S: JointState>(states: &JointStates<S>) -> Vec<u64> {
    let joint = |s: &S| {
        let inputs: Vec<f64> = s.inputs().named().into_iter().map(|(_, v)| v).collect();
        let integrated = s.integrated().into_iter().map(|(_, _, v)| v);
        integrated
            .chain(inputs)
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    states.joints().iter().flat_map(joint).collect()
}

/// The saved state survives its byte format bit for bit; running on, restoring it and running
/// again gives the same voltages; a state of another size is refused; reset is the start.
fn state_round_trips_bit_for_bit<C: Recorded>() {
    let mut c = C::run(100);
    c.feed(3, [0.1 + 0.2, 1.0 / 3.0, -1e-300, 7.0, 1e-310, -2.5]);
    let bytes = postcard::to_stdvec(c.states()).unwrap();
    let back: JointStates<C::Joint> = postcard::from_bytes(&bytes).unwrap();
    assert_eq!(bits(&back), bits(c.states()));
    let saved = c.states().clone();
    let run = |c: &mut C| -> Vec<u64> {
        (0..20)
            .flat_map(|_| {
                c.step();
                (0..4).map(|j| c.voltage(j).to_bits()).collect::<Vec<_>>()
            })
            .collect()
    };
    let first = run(&mut c);
    c.restore(&back).unwrap();
    assert_eq!(c.states(), &saved);
    assert_eq!(run(&mut c), first);
    let other_size = JointStates {
        joints: saved.joints()[..1].to_vec(),
    };
    let before = c.clone();
    let refused = c.restore(&other_size).unwrap_err();
    assert_eq!(
        refused,
        "a state of 1 joints cannot be restored into a controller of 4 joints"
    );
    assert_eq!(c, before);
    c.reset();
    assert_eq!(c, C::fresh());
}

#[test]
fn dafc_state_round_trips_bit_for_bit() {
    state_round_trips_bit_for_bit::<Dafc>();
}

#[test]
fn mfpic_state_round_trips_bit_for_bit() {
    state_round_trips_bit_for_bit::<Mfpic>();
}
