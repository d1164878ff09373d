//! Tests written for mutants that survived the layer's other tests (scripts/mutants.sh rust;
//! README.md, "Mutation testing"), each against the FMI 2.0.4 rules: the state machine's table
//! of allowed calls (§4.2.4), the fixed answers of fmi2GetTypesPlatform and fmi2GetVersion
//! (§2.1.4), min ≤ value ≤ max for a settable variable and for a restored FMU state (§2.2.7),
//! and the length of a declared vector.

use std::ffi::CStr;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::fsm::{self, Mask, State};
use crate::model::{Interface, Model, RealRef, Role, Variables};
use crate::values::Values;
use crate::{FmuType, Instance, Log, Status};

/// The FMI 2.0.4 co-simulation table of §4.2.4, transcribed by state name (this layer's states;
/// `stepInProgress` and `stepCanceled` never occur: no asynchronous steps). Two deliberate
/// extensions, documented in fsm.rs: fmi2Terminate also from Error, fmi2FreeInstance and
/// fmi2FreeFMUstate also after Fatal.
const TABLE: [(&str, Mask, &[State]); 17] = {
    use State::*;
    const ALIVE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    [
        ("fmi2SetDebugLogging", fsm::SET_DEBUG_LOGGING, ALIVE),
        (
            "fmi2SetupExperiment",
            fsm::SETUP_EXPERIMENT,
            &[Instantiated],
        ),
        (
            "fmi2EnterInitializationMode",
            fsm::ENTER_INITIALIZATION_MODE,
            &[Instantiated],
        ),
        (
            "fmi2ExitInitializationMode",
            fsm::EXIT_INITIALIZATION_MODE,
            &[InitializationMode],
        ),
        (
            "fmi2Terminate",
            fsm::TERMINATE,
            &[StepComplete, StepFailed, Error],
        ),
        ("fmi2Reset", fsm::RESET, ALIVE),
        (
            "fmi2FreeInstance",
            fsm::FREE_INSTANCE,
            &[
                Instantiated,
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
                Fatal,
            ],
        ),
        (
            "fmi2GetReal",
            fsm::GET,
            &[
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
        ),
        (
            "fmi2SetReal",
            fsm::SET,
            &[Instantiated, InitializationMode, StepComplete],
        ),
        ("fmi2GetFMUstate", fsm::FMU_STATE, ALIVE),
        (
            "fmi2FreeFMUstate",
            fsm::FREE_FMU_STATE,
            &[
                Instantiated,
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
                Fatal,
            ],
        ),
        (
            "fmi2GetDirectionalDerivative",
            fsm::DIRECTIONAL_DERIVATIVE,
            &[
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
        ),
        (
            "fmi2SetRealInputDerivatives",
            fsm::INPUT_DERIVATIVES,
            &[Instantiated, InitializationMode, StepComplete],
        ),
        (
            "fmi2GetRealOutputDerivatives",
            fsm::OUTPUT_DERIVATIVES,
            &[StepComplete, StepFailed, Terminated, Error],
        ),
        ("fmi2DoStep", fsm::DO_STEP, &[StepComplete]),
        ("fmi2CancelStep", fsm::CANCEL_STEP, &[]),
        (
            "fmi2GetStatus",
            fsm::GET_STATUS,
            &[StepComplete, StepFailed, Terminated],
        ),
    ]
};

const STATES: [State; 7] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepFailed,
    State::Terminated,
    State::Error,
    State::Fatal,
];

#[test]
fn every_call_is_allowed_exactly_in_the_states_of_the_fmi_table() {
    for (function, mask, allowed) in TABLE {
        for state in STATES {
            assert_eq!(
                fsm::allows(mask, state),
                allowed.contains(&state),
                "{function} in {state:?}"
            );
        }
    }
}

#[test]
fn types_platform_is_default_and_version_is_2_0() {
    for (function, text, want) in [
        (
            "fmi2GetTypesPlatform",
            crate::ffi::types_platform(),
            "default",
        ),
        ("fmi2GetVersion", crate::ffi::version(), "2.0"),
    ] {
        assert!(!text.is_null(), "{function} returned NULL");
        // SAFETY: non-null, and both point to 'static C string literals.
        let got = unsafe { CStr::from_ptr(text) }.to_str().unwrap();
        assert_eq!(got, want, "{function}");
    }
}

/// y = u, with the input u bounded to [-1, 1].
#[derive(Clone, Serialize, Deserialize)]
struct Bounded;

const U: RealRef = RealRef(0);
const Y: RealRef = RealRef(1);
const LIMIT: f64 = 1.0;
const N: crate::model::IntegerRef = crate::model::IntegerRef(0);

impl Model for Bounded {
    const MODEL_IDENTIFIER: &'static str = "Bounded";
    type Config = ();

    fn configure(_: Option<&Path>) -> Result<(), crate::ModelError> {
        Ok(())
    }

    fn interface(_: &()) -> Interface {
        let mut variables = Variables::new();
        let bounds = Some((-LIMIT, LIMIT));
        assert_eq!(
            variables.real_bounded("u", None, Role::Input(0.0), bounds, "input"),
            U
        );
        assert_eq!(variables.real("y", None, Role::Output, "y = u"), Y);
        assert_eq!(variables.integer_parameter("n", 2, (0, 5), "a count"), N);
        variables.depends_on(Y, &[U]);
        Interface {
            model_name: "Bounded".into(),
            description: "test model with a bounded input".into(),
            default_experiment: crate::DefaultExperiment {
                start_time: 0.0,
                stop_time: 1.0,
                tolerance: None,
                step_size: 0.1,
            },
            variables,
        }
    }

    fn new(_: &()) -> Self {
        Bounded
    }

    fn initialize(&mut self, values: &mut Values, _: f64) -> Result<(), crate::ModelError> {
        self.calculate(values)
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), crate::ModelError> {
        values.set_real(Y, values.real(U));
        Ok(())
    }

    fn check_restored(&self, _: &(), _: &Values, _: bool) -> Result<(), crate::ModelError> {
        Ok(())
    }

    fn do_step(&mut self, _: f64, _: f64, values: &mut Values) -> Result<(), crate::ModelError> {
        self.calculate(values)
    }
}

struct Quiet;

impl Log for Quiet {
    fn log(&self, _: Status, _: &str, _: &str) {}
}

fn instantiated() -> Instance<Bounded> {
    let guid = crate::model_description::<Bounded>(&()).guid().unwrap();
    Instance::instantiate(
        "b",
        FmuType::CoSimulation,
        &guid,
        None,
        false,
        Box::new(Quiet),
    )
    .unwrap_or_else(|e| panic!("instantiate failed: {e}"))
}

fn running() -> Instance<Bounded> {
    let mut i = instantiated();
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i
}

#[test]
fn a_value_on_its_bounds_is_accepted_and_one_beyond_refused() {
    for value in [-LIMIT, LIMIT, 0.5] {
        let mut i = running();
        assert_eq!(i.set_real(&[U.0], &[value]), Status::Ok, "u = {value}");
    }
    for value in [-LIMIT - 1e-12, LIMIT + 1e-12, 7.0] {
        let mut i = running();
        assert_eq!(i.set_real(&[U.0], &[value]), Status::Error, "u = {value}");
    }
}

#[test]
fn a_state_holding_a_value_on_its_bound_restores_and_one_beyond_is_refused() {
    for value in [LIMIT, -LIMIT] {
        let mut i = running();
        assert_eq!(i.set_real(&[U.0], &[value]), Status::Ok);
        let mut saved = None;
        assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
        assert_eq!(
            i.set_fmu_state(saved.as_ref().unwrap()),
            Status::Ok,
            "u = {value}"
        );
    }
    for value in [LIMIT + 0.5, -LIMIT - 0.5] {
        let mut i = running();
        let mut saved = None;
        assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
        let mut crafted = saved.unwrap();
        crafted.values.real[U.0 as usize] = value;
        assert_eq!(i.set_fmu_state(&crafted), Status::Error, "u = {value}");
    }
}

#[test]
fn a_declared_vector_has_the_length_it_was_declared_with() {
    let mut variables = Variables::new();
    let w = variables.real_vector("w", 3, |_| None, |_| Role::Input(0.0), None, "w {i}");
    assert_eq!(w.len(), 3);
    assert!(!w.is_empty());
    assert_eq!(w.refs().count(), 3);
    assert_eq!(w.slice(1, 2).len(), 2);
    // The FMI 3.0 array declaration of the same vector: one dimension of 3, from its first element.
    let arrays = variables.arrays();
    assert_eq!(arrays.len(), 1);
    assert_eq!(
        (
            arrays[0].name.as_str(),
            arrays[0].first,
            &arrays[0].dimensions[..]
        ),
        ("w", 0, &[3][..])
    );
}

#[test]
fn a_serialized_state_with_bytes_after_it_is_refused_naming_how_many() {
    let mut i = running();
    let mut saved = None;
    assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
    let guid = crate::model_description::<Bounded>(&()).guid().unwrap();
    let mut bytes =
        crate::snapshot::serialize(saved.as_ref().unwrap(), i.model_identifier(), &guid).unwrap();
    let shape = Bounded::interface(&()).variables.start_values();
    assert!(
        crate::snapshot::deserialize::<Bounded>(&bytes, i.model_identifier(), &guid, &shape)
            .is_ok()
    );
    bytes.extend_from_slice(&[0, 1, 2]);
    assert_eq!(
        crate::snapshot::deserialize::<Bounded>(&bytes, i.model_identifier(), &guid, &shape).err(),
        Some(crate::snapshot::SnapshotError::Trailing(3))
    );
}

#[test]
fn vector_values_are_written_and_read_in_place() {
    let mut variables = Variables::new();
    let a = variables.real("a", None, Role::Input(0.0), "before");
    let w = variables.real_vector("w", 3, |_| None, |_| Role::Input(0.0), None, "w {i}");
    let mut values = variables.start_values();
    assert_eq!(values.real_count(), 4);
    values.vector_mut(w).copy_from_slice(&[1.0, 2.0, 3.0]);
    assert_eq!(values.vector(w), &[1.0, 2.0, 3.0]);
    values.reals_mut(w.at(1), 2)[1] = 9.0;
    assert_eq!(values.vector(w), &[1.0, 2.0, 9.0]);
    assert_eq!(
        values.real(a),
        0.0,
        "the variable before the vector is untouched"
    );
}

/// A part that is saved as itself.
struct Counter;

impl crate::Rebuild for Counter {
    type Part = Vec<u32>;
    type Saved = Vec<u32>;

    fn save(part: &Vec<u32>) -> Vec<u32> {
        part.clone()
    }

    fn rebuild(saved: Vec<u32>) -> Result<Vec<u32>, crate::ModelError> {
        Ok(saved)
    }
}

/// An FMU state holds a clone of the model: a built part must be cloned with it, not reset to
/// "not built" (which a restored state would then be refused for).
#[test]
fn a_cloned_built_part_is_the_same_part() {
    let mut built = crate::Built::<Counter>::none();
    built.set(vec![3, 1, 4]);
    let copy = built.clone();
    assert_eq!(copy.get().unwrap(), &vec![3, 1, 4]);
    assert_eq!(copy.as_ref(), Some(&vec![3, 1, 4]));
    assert!(crate::Built::<Counter>::none().clone().as_ref().is_none());
}

#[test]
fn an_instance_keeps_its_name() {
    assert_eq!(running().name(), "b");
}

#[test]
fn an_integer_on_its_bounds_is_accepted_and_one_beyond_refused() {
    for value in [0, 5, 3] {
        let mut i = instantiated();
        assert_eq!(i.set_integer(&[N.0], &[value]), Status::Ok, "n = {value}");
    }
    for value in [-1, 6, 100] {
        let mut i = instantiated();
        assert_eq!(
            i.set_integer(&[N.0], &[value]),
            Status::Error,
            "n = {value}"
        );
    }
}

/// A restored state's integers obey their bounds as the setter does: on the bound accepted,
/// beyond refused.
#[test]
fn a_state_holding_an_integer_on_its_bound_restores_and_one_beyond_is_refused() {
    for (value, want) in [
        (0, Status::Ok),
        (5, Status::Ok),
        (-1, Status::Error),
        (6, Status::Error),
    ] {
        let mut i = running();
        let mut saved = None;
        assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
        let mut crafted = saved.unwrap();
        crafted.values.integer[N.0 as usize] = value;
        assert_eq!(i.set_fmu_state(&crafted), want, "n = {value}");
    }
}

/// "Before its start time" allows the layer's relative time tolerance (1e-9 of the time, at
/// least 1e-9 s): at a start time of 1e6 s, a state 1e-4 s before it (within 1e-3 s) is the
/// same instant, one 1 s before it is refused.
#[test]
fn a_state_time_is_compared_with_its_start_time_within_a_relative_tolerance() {
    let start = 1e6;
    for (before, want) in [(1e-4, Status::Ok), (1.0, Status::Error)] {
        let mut i = instantiated();
        assert_eq!(i.setup_experiment(None, start, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        let mut saved = None;
        assert_eq!(i.get_fmu_state(&mut saved), Status::Ok);
        let mut crafted = saved.unwrap();
        crafted.time = start - before;
        assert_eq!(
            i.set_fmu_state(&crafted),
            want,
            "{before} s before the start"
        );
    }
}

/// Element k of an initial unknown vector is computed from element k of each of its own vectors
/// and from every shared known (the InitialUnknowns `dependencies`, as 0-based indices into the
/// variable list).
#[test]
fn initial_dependencies_are_declared_element_by_element() {
    let mut variables = Variables::new();
    let gain = variables.real("gain", None, Role::Parameter(1.0), "shared");
    let x = variables.real_vector("x", 2, |_| None, |_| Role::Parameter(0.0), None, "own {i}");
    let y = variables.real_vector("y", 2, |_| None, |_| Role::Output, None, "unknown {i}");
    variables.initial_depends_elementwise(y, &[x], &[gain.into()]);
    let list = variables.list();
    let index = |name: &str| list.iter().position(|v| v.name == name).unwrap();
    for k in 1..=2 {
        let mut want = [index("gain"), index(&format!("x[{k}]"))];
        want.sort_unstable();
        assert_eq!(
            list[index(&format!("y[{k}]"))]
                .initial_depends_on
                .as_deref(),
            Some(&want[..]),
            "y[{k}]"
        );
    }
}

#[test]
fn start_values_hold_every_type_s_start() {
    let mut variables = Variables::new();
    let r = variables.real("r", None, Role::Parameter(2.5), "a Real");
    let n = variables.integer_parameter("n", 4, (0, 9), "an Integer");
    variables.boolean_parameter("b", true, "a Boolean");
    let off = variables.boolean_parameter("off", false, "another Boolean");
    let values = variables.start_values();
    assert_eq!(values.real(r), 2.5);
    assert_eq!(values.integer(n), 4);
    assert_eq!(values.boolean, vec![true, false]);
    assert!(!values.boolean(off));
}

/// Bounded under another model identifier (the handle tag hashes the identifier).
#[derive(Clone, Serialize, Deserialize)]
struct Named<const K: usize>;

const IDS: [&str; 8] = [
    "Plant",
    "Dafc",
    "Mfpic",
    "Trajectory",
    "M4",
    "M5",
    "M6",
    "M7",
];

impl<const K: usize> Model for Named<K> {
    const MODEL_IDENTIFIER: &'static str = IDS[K];
    type Config = ();

    fn configure(_: Option<&Path>) -> Result<(), crate::ModelError> {
        Ok(())
    }

    fn interface(_: &()) -> Interface {
        Bounded::interface(&())
    }

    fn new(_: &()) -> Self {
        Named
    }

    fn initialize(&mut self, values: &mut Values, t: f64) -> Result<(), crate::ModelError> {
        Bounded.initialize(values, t)
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), crate::ModelError> {
        Bounded.calculate(values)
    }

    fn check_restored(&self, _: &(), _: &Values, _: bool) -> Result<(), crate::ModelError> {
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, values: &mut Values) -> Result<(), crate::ModelError> {
        Bounded.do_step(t, h, values)
    }
}

/// A component instantiated through the C API of model `M`, initialized.
unsafe fn component<M: Model<Config = ()>>() -> crate::ffi::Fmi2Component {
    use crate::ffi;
    let guid = std::ffi::CString::new(crate::model_description::<M>(&()).guid().unwrap()).unwrap();
    let functions = ffi::Fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    unsafe {
        let c = ffi::instantiate::<M>(
            c"c".as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(ffi::enter_initialization_mode::<M>(c), 0);
        assert_eq!(ffi::exit_initialization_mode::<M>(c), 0);
        c
    }
}

/// Several FMUs live in one importer process: a component handed to another model's library
/// (same layer, same variables, another model identifier) is refused, for every pair of eight
/// identifiers — the handle tags of distinct models must all differ.
#[test]
fn a_component_is_refused_by_every_other_model() {
    macro_rules! each {
        ($f:ident) => {
            [
                $f::<Named<0>>,
                $f::<Named<1>>,
                $f::<Named<2>>,
                $f::<Named<3>>,
                $f::<Named<4>>,
                $f::<Named<5>>,
                $f::<Named<6>>,
                $f::<Named<7>>,
            ]
        };
    }
    unsafe {
        let components: Vec<crate::ffi::Fmi2Component> =
            each!(component).iter().map(|make| make()).collect();
        let readers: [unsafe fn(crate::ffi::Fmi2Component) -> crate::ffi::Fmi2Status; 8] =
            each!(reader_of);
        for (a, &c) in components.iter().enumerate() {
            for (b, read) in readers.iter().enumerate() {
                let want = if a == b { Status::Ok } else { Status::Error };
                assert_eq!(
                    read(c),
                    want as crate::ffi::Fmi2Status,
                    "component of {} read by {}",
                    IDS[a],
                    IDS[b]
                );
            }
        }
        let frees: [unsafe fn(crate::ffi::Fmi2Component); 8] = each!(free_of);
        for (free, c) in frees.iter().zip(components) {
            free(c);
        }
    }
}

unsafe fn reader_of<B: Model>(c: crate::ffi::Fmi2Component) -> crate::ffi::Fmi2Status {
    let mut y = 0.0;
    unsafe { crate::ffi::get_real::<B>(c, &Y.0, 1, &mut y) }
}

unsafe fn free_of<M: Model>(c: crate::ffi::Fmi2Component) {
    unsafe { crate::ffi::free_instance::<M>(c) }
}

/// Fatal is final (FMI 2.0.4 §2.1.3): a later refused call logs an error but does not move a
/// fatal instance back to Error, from which fmi2Reset would be allowed.
#[test]
fn a_fatal_instance_stays_fatal_after_a_refused_call() {
    let mut i = running();
    i.panicked("fmi2DoStep", "a panic in the model");
    assert_eq!(i.state(), State::Fatal);
    assert_ne!(i.do_step(0.0, 0.1), Status::Ok);
    assert_eq!(i.state(), State::Fatal);
    assert_ne!(i.reset(), Status::Ok, "no reset after Fatal");
    assert_eq!(i.state(), State::Fatal);
}

/// The communication point must match the FMU's time to 1e-9 relative (at least 1e-9 s): at
/// t = 1e6 s, 1e-4 s of rounding is the same instant; 1 s is another.
#[test]
fn the_communication_point_is_compared_with_a_relative_tolerance() {
    let start = 1e6;
    for (offset, want) in [
        (1e-4, Status::Ok),
        (-1e-4, Status::Ok),
        (1.0, Status::Error),
    ] {
        let mut i = instantiated();
        assert_eq!(i.setup_experiment(None, start, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        assert_eq!(i.do_step(start + offset, 0.1), want, "offset {offset}");
    }
}

/// fmi3FreeInstance frees the FMU states the importer still holds with the instance (FMI 3.0
/// §2.2.11), as fmi2FreeInstance does: after three states and a free, no byte is left.
#[test]
fn fmi3_free_instance_frees_the_states_left() {
    use crate::fmi3::ffi;
    let token =
        std::ffi::CString::new(crate::fmi3::layout_and_token::<Bounded>(&()).unwrap().1).unwrap();
    unsafe {
        let before = crate::testing::live_bytes();
        let c = ffi::instantiate::<Bounded>(
            c"x".as_ptr(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
        );
        assert!(!c.is_null());
        assert_eq!(
            ffi::enter_initialization_mode::<Bounded>(c, false, 0.0, 0.0, false, 0.0),
            0
        );
        assert_eq!(ffi::exit_initialization_mode::<Bounded>(c), 0);
        for _ in 0..3 {
            let mut state = std::ptr::null_mut();
            assert_eq!(ffi::get_fmu_state::<Bounded>(c, &mut state), 0);
            assert!(!state.is_null());
        }
        ffi::free_instance::<Bounded>(c);
        assert_eq!(
            crate::testing::live_bytes(),
            before,
            "bytes left after fmi3FreeInstance"
        );
    }
}

/// The FMI 3.0 co-simulation table (FMI 3.0 §4.2, without event mode, clocks or configuration
/// mode), transcribed by state name for the states this layer reaches; Step Mode is the core's
/// `StepComplete`. The same extensions as for FMI 2.0: fmi3Terminate also from Error, values and
/// derivatives readable after an error for diagnosis, fmi3FreeInstance also after Fatal.
const TABLE3: [(&str, Mask, &[State]); 20] = {
    use State::*;
    const ALIVE: &[State] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    use crate::fmi3::fsm as f;
    [
        ("fmi3SetDebugLogging", f::SET_DEBUG_LOGGING, ALIVE),
        (
            "fmi3FreeInstance",
            f::FREE_INSTANCE,
            &[
                Instantiated,
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
                Fatal,
            ],
        ),
        (
            "fmi3EnterInitializationMode",
            f::ENTER_INITIALIZATION_MODE,
            &[Instantiated],
        ),
        (
            "fmi3ExitInitializationMode",
            f::EXIT_INITIALIZATION_MODE,
            &[InitializationMode],
        ),
        ("fmi3EnterEventMode", f::ENTER_EVENT_MODE, &[]),
        ("fmi3EnterStepMode", f::ENTER_STEP_MODE, &[]),
        (
            "fmi3Terminate",
            f::TERMINATE,
            &[StepComplete, StepFailed, Error],
        ),
        ("fmi3Reset", f::RESET, ALIVE),
        (
            "fmi3GetFloat64",
            f::GET,
            &[
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
        ),
        (
            "fmi3SetFloat64",
            f::SET,
            &[Instantiated, InitializationMode, StepComplete],
        ),
        ("fmi3GetFMUState", f::FMU_STATE, ALIVE),
        ("fmi3DoStep", f::DO_STEP, &[StepComplete]),
        (
            "fmi3GetDirectionalDerivative",
            f::DERIVATIVES,
            &[InitializationMode, StepComplete, Terminated, Error],
        ),
        (
            "fmi3GetOutputDerivatives",
            f::OUTPUT_DERIVATIVES,
            &[StepComplete, Terminated, Error],
        ),
        ("fmi3EnterConfigurationMode", f::CONFIGURATION_MODE, &[]),
        ("fmi3GetIntervalDecimal", f::CLOCKS, &[]),
        ("fmi3UpdateDiscreteStates", f::DISCRETE_STATES, &[]),
        ("fmi3GetContinuousStates", f::MODEL_EXCHANGE, &[]),
        (
            "fmi3GetVariableDependencies",
            f::DEPENDENCIES,
            &[InitializationMode, StepComplete, Terminated, Error],
        ),
        ("(every state but Fatal)", f::ALIVE, ALIVE),
    ]
};

#[test]
fn every_fmi3_call_is_allowed_exactly_in_the_states_of_the_fmi3_table() {
    for (function, mask, allowed) in TABLE3 {
        for state in STATES {
            assert_eq!(
                crate::fmi3::fsm::allows(mask, state),
                allowed.contains(&state),
                "{function} in {state:?}"
            );
        }
    }
}
