//! Support for the model crates' own tests: an instance driven through the same calls a master
//! makes (set inputs, step, get outputs), with no C in between, either by variable name
//! ([`NamedInstance`]) or in a loop over every input and output ([`StepLoop`]).

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use model_description::{Causality, Kind, ModelDescription, ScalarVariable};

use crate::{FmuType, Instance, Log, Model, Status};

/// Collects every logged message, for tests of what a model reports.
#[derive(Clone, Default)]
pub struct LogCollector(Rc<RefCell<Vec<String>>>);

impl Log for LogCollector {
    fn log(&self, _: Status, _: &str, message: &str) {
        self.0.borrow_mut().push(message.into());
    }
}

impl LogCollector {
    /// Every message so far, one a line.
    pub fn text(&self) -> String {
        self.0.borrow().join("\n")
    }
}

/// The variable `name` of a model description; panics naming it when there is none.
pub fn variable<'a>(description: &'a ModelDescription, name: &str) -> &'a ScalarVariable {
    description
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
}

/// Checks what a tool's user reads in a model description: every variable has a description,
/// none cites "SPEC", and every unit is one the unit grammar accepts (Modelica's).
pub fn assert_descriptions_and_units(description: &ModelDescription) {
    for v in &description.variables {
        assert!(
            !v.description.trim().is_empty(),
            "{}: no description",
            v.name
        );
        assert!(
            !v.description.contains("SPEC"),
            "{}: {}",
            v.name,
            v.description
        );
        if let Kind::Real {
            unit: Some(unit), ..
        } = &v.kind
        {
            assert!(
                model_description::base_unit(unit).is_some(),
                "{}: unit `{unit}` is not in Modelica's unit grammar",
                v.name
            );
        }
    }
}

/// The start value and unit of the Real variable `name` of `M` with configuration `config`.
pub fn real_start_and_unit<M: Model>(
    config: &M::Config,
    name: &str,
) -> (Option<f64>, Option<String>) {
    let description = crate::model_description::<M>(config);
    match &variable(&description, name).kind {
        Kind::Real { start, unit, .. } => (*start, unit.clone()),
        _ => panic!("{name} is not a Real variable"),
    }
}

/// A fresh instance of `M` with its default configuration and the model description it was
/// checked against, logging to `log`.
fn instantiate<M: Model>(log: Box<dyn Log>) -> (Instance<M>, ModelDescription) {
    let config = M::configure(None).expect("default configuration");
    let description = crate::model_description::<M>(&config);
    let guid = description.guid().expect("guid");
    let instance =
        Instance::<M>::instantiate("test", FmuType::CoSimulation, &guid, None, false, log)
            .unwrap_or_else(|e| panic!("instantiate: {e}"));
    (instance, description)
}

/// An instance of `M` with its default configuration, in initialization mode (experiment set up
/// from t = 0), whose Real variables are read and written by name; every call that should
/// succeed is asserted to. The messages it logs are in [`NamedInstance::log`].
pub struct NamedInstance<M: Model> {
    pub instance: Instance<M>,
    pub log: LogCollector,
    refs: HashMap<String, u32>,
}

impl<M: Model> NamedInstance<M> {
    pub fn new() -> Self {
        let log = LogCollector::default();
        let (mut instance, description) = instantiate::<M>(Box::new(log.clone()));
        assert_eq!(instance.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(instance.enter_initialization_mode(), Status::Ok);
        let refs = description
            .variables
            .iter()
            .filter(|v| matches!(v.kind, Kind::Real { .. }))
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        NamedInstance {
            instance,
            log,
            refs,
        }
    }

    /// The value reference of the Real variable `name`.
    pub fn vr(&self, name: &str) -> u32 {
        *self
            .refs
            .get(name)
            .unwrap_or_else(|| panic!("no Real variable {name}"))
    }

    /// The value of `name` (asserting `fmi2OK`).
    pub fn get(&mut self, name: &str) -> f64 {
        let mut out = [0.0];
        let vr = self.vr(name);
        assert_eq!(
            self.instance.get_real(&[vr], &mut out),
            Status::Ok,
            "get {name}"
        );
        out[0]
    }

    /// Sets `name` and returns the status.
    pub fn try_set(&mut self, name: &str, value: f64) -> Status {
        let vr = self.vr(name);
        self.instance.set_real(&[vr], &[value])
    }

    /// Sets `name` (asserting `fmi2OK`).
    pub fn set(&mut self, name: &str, value: f64) {
        assert_eq!(self.try_set(name, value), Status::Ok, "set {name}");
    }

    /// Sets each `(name, value)`, in order (asserting `fmi2OK`).
    pub fn set_all(&mut self, values: &[(&str, f64)]) {
        for &(name, value) in values {
            self.set(name, value);
        }
    }
}

impl<M: Model> Default for NamedInstance<M> {
    fn default() -> Self {
        Self::new()
    }
}

/// Sets each `(name, value)` on a fresh [`NamedInstance`] of `M` and checks that
/// `fmi2ExitInitializationMode` then fails with a logged message that names the call and
/// contains `says`.
pub fn assert_rejected<M: Model>(cases: &[(&str, f64, &str)]) {
    for &(name, value, says) in cases {
        let mut fmu = NamedInstance::<M>::new();
        fmu.set(name, value);
        assert_eq!(
            fmu.instance.exit_initialization_mode(),
            Status::Error,
            "{name} = {value} should be rejected"
        );
        let messages = fmu.log.text();
        assert!(
            messages.contains("fmi2ExitInitializationMode") && messages.contains(says),
            "{name}: {messages}"
        );
    }
}

/// The FMU state of `instance`, serialized, with the last occurrence of the number `old` in its
/// payload replaced by `new` and the checksum written again: a state crafted as an attacker (or
/// a buggy importer) would, for tests that a restored state is checked. The model is the last
/// part of the payload, so the last occurrence is in the model's own state when `old` is one
/// of its values (and, say, also an output).
pub fn crafted_state<M: Model>(instance: &mut Instance<M>, old: f64, new: f64) -> Vec<u8> {
    let mut saved = None;
    assert_eq!(instance.get_fmu_state(&mut saved), Status::Ok);
    let mut bytes = Vec::new();
    let snapshot = saved.expect("a state");
    assert_eq!(
        instance.serialize_fmu_state(&snapshot, &mut bytes),
        Status::Ok
    );
    let body = bytes.len() - 8;
    let at = bytes[..body]
        .windows(8)
        .rposition(|w| w == old.to_le_bytes())
        .unwrap_or_else(|| panic!("{old} is not in the serialized state"));
    bytes[at..at + 8].copy_from_slice(&new.to_le_bytes());
    let checksum = crate::snapshot::fnv1a(&bytes[..body]);
    bytes[body..].copy_from_slice(&checksum.to_le_bytes());
    bytes
}

/// For each case `(name, new, says)`: an instance of `M` with `inputs` set, initialized and
/// stepped 5 times at 1 ms, has its FMU state crafted by [`crafted_state`] so that the model's
/// own copy of the Real `name`'s current value (the last occurrence of it in the payload)
/// becomes `new`; `fmi2DeSerializeFMUstate` must refuse it with `fmi2Error` and a logged message
/// that contains "refused" and `says`. The same state with the value left as it was must be
/// accepted (so the case tests the value, not the helper).
pub fn assert_crafted_states_refused<M: Model>(
    inputs: &[(&str, f64)],
    cases: &[(&str, f64, &str)],
) {
    for &(name, new, says) in cases {
        let mut fmu = NamedInstance::<M>::new();
        fmu.set_all(inputs);
        assert_eq!(fmu.instance.exit_initialization_mode(), Status::Ok);
        for k in 0..5 {
            assert_eq!(fmu.instance.do_step(k as f64 * 1e-3, 1e-3), Status::Ok);
        }
        let old = fmu.get(name);
        let mut out = None;
        let same = crafted_state(&mut fmu.instance, old, old);
        assert_eq!(
            fmu.instance.deserialize_fmu_state(&same, &mut out),
            Status::Ok
        );
        let crafted = crafted_state(&mut fmu.instance, old, new);
        let mut out = None;
        assert_eq!(
            fmu.instance.deserialize_fmu_state(&crafted, &mut out),
            Status::Error,
            "{name} = {new} in the model's state should be refused"
        );
        assert!(out.is_none());
        let log = fmu.log.text();
        let last = log.lines().last().unwrap_or_default();
        assert!(
            last.contains("refused") && last.contains(says),
            "{name}: {log}"
        );
    }
}

/// Fails the test on any logged message.
struct PanicOnLog;

impl Log for PanicOnLog {
    fn log(&self, status: Status, category: &str, message: &str) {
        panic!("unexpected {status:?} message ({category}): {message}");
    }
}

/// An initialized instance of `M` (default configuration and parameters) with the value
/// references of its Real inputs and outputs, and buffers for them allocated once.
pub struct StepLoop<M: Model> {
    instance: Instance<M>,
    inputs: Vec<u32>,
    outputs: Vec<u32>,
    input_values: Vec<f64>,
    /// The outputs after the last step.
    pub output_values: Vec<f64>,
    steps: usize,
    step_size: f64,
}

impl<M: Model> StepLoop<M> {
    /// Instantiates and initializes `M` with its defaults.
    pub fn new(step_size: f64) -> Self {
        let (mut instance, description) = instantiate::<M>(Box::new(PanicOnLog));
        let reals = |causality| -> Vec<u32> {
            description
                .variables
                .iter()
                .filter(|v| v.causality == causality && matches!(v.kind, Kind::Real { .. }))
                .map(|v| v.value_reference)
                .collect()
        };
        let (inputs, outputs) = (reals(Causality::Input), reals(Causality::Output));
        assert_eq!(instance.enter_initialization_mode(), Status::Ok);
        assert_eq!(instance.exit_initialization_mode(), Status::Ok);
        StepLoop {
            input_values: vec![0.0; inputs.len()],
            output_values: vec![0.0; outputs.len()],
            instance,
            inputs,
            outputs,
            steps: 0,
            step_size,
        }
    }

    /// `count` communication steps; before each, input j is set to `input(j, t)`.
    pub fn run(&mut self, count: usize, input: impl Fn(usize, f64) -> f64) {
        for _ in 0..count {
            let t = self.steps as f64 * self.step_size;
            for (j, value) in self.input_values.iter_mut().enumerate() {
                *value = input(j, t);
            }
            assert_eq!(
                self.instance.set_real(&self.inputs, &self.input_values),
                Status::Ok
            );
            assert_eq!(
                self.instance
                    .get_real(&self.outputs, &mut self.output_values),
                Status::Ok
            );
            assert_eq!(self.instance.do_step(t, self.step_size), Status::Ok);
            assert_eq!(
                self.instance
                    .get_real(&self.outputs, &mut self.output_values),
                Status::Ok
            );
            self.steps += 1;
        }
    }
}

/// A global allocator that counts, per thread, the allocations made and the bytes still
/// allocated: for tests that the hot path allocates nothing and that a life cycle frees all it
/// allocated. Per thread, so that neither tests running in parallel nor the test harness's own
/// main thread (which, descheduled on a loaded machine, can do its bookkeeping for a test it just
/// spawned while that test measures) disturb a count: `tests/counting_allocator.rs`.
pub struct CountingAllocator;

thread_local! {
    static COUNTS: std::cell::Cell<(usize, isize)> = const { std::cell::Cell::new((0, 0)) };
}

fn count(allocations: usize, bytes: isize) {
    // `try_with`: the thread-local may already be gone while a thread exits.
    let _ = COUNTS.try_with(|c| {
        let (a, b) = c.get();
        c.set((a + allocations, b + bytes));
    });
}

/// Allocations made on this thread through [`CountingAllocator`].
pub fn allocations() -> usize {
    COUNTS.with(|c| c.get().0)
}

/// Bytes allocated on this thread through [`CountingAllocator`] and not freed (frees of memory
/// allocated on another thread count where they happen).
pub fn live_bytes() -> isize {
    COUNTS.with(|c| c.get().1)
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
#[allow(unsafe_code)]
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        count(1, layout.size() as isize);
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        count(1, layout.size() as isize);
        unsafe { std::alloc::System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        count(1, new_size as isize - layout.size() as isize);
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        count(0, -(layout.size() as isize));
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

/// Steps `M` 1000 times at 1 ms through the layer (set inputs, get outputs, doStep, get
/// outputs) and returns how many allocations that made, after 10 steps of warm-up. Meaningful
/// only in a test binary whose global allocator is [`CountingAllocator`]
/// (see [`allocation_test!`](crate::allocation_test)).
pub fn allocations_per_1000_steps<M: Model>() -> usize {
    let mut fmu = StepLoop::<M>::new(1e-3);
    let input = |j: usize, t: f64| 0.5 * (j as f64 + 1.0) * (3.0 * t).sin() - 0.2;
    fmu.run(10, input);
    let before = allocations();
    fmu.run(1000, input);
    let count = allocations() - before;
    assert!(fmu.output_values.iter().all(|x| x.is_finite()));
    count
}

/// Bytes still allocated after `cycles` life cycles of `M` through its C functions (the same
/// calls an importer makes): fmi2Instantiate, set-up, initialization, steps, fmi2GetFMUstate
/// (a new state and one into an existing state), serialize and deserialize, fmi2SetFMUstate,
/// fmi2FreeFMUstate, terminate, fmi2FreeInstance; every second cycle also leaves one state of
/// each kind unfreed for fmi2FreeInstance to free. Two cycles of warm-up come first (one-time
/// allocations of the standard library). Meaningful only with [`CountingAllocator`] as the
/// global allocator.
pub fn live_bytes_after_life_cycles<M: Model>(cycles: usize) -> isize {
    let config = M::configure(None).expect("default configuration");
    let guid = std::ffi::CString::new(crate::model_description::<M>(&config).guid().expect("guid"))
        .expect("guid without NUL");
    let cycle = |k: usize| {
        #[allow(unsafe_code)]
        // SAFETY: the calls follow FMI 2.0 with valid pointers; the component and the states
        // are used only while alive.
        unsafe {
            life_cycle::<M>(&guid, k % 2 == 1);
        }
    };
    cycle(0);
    cycle(1);
    let before = live_bytes();
    for k in 0..cycles {
        cycle(k);
    }
    live_bytes() - before
}

/// # Safety
/// `guid` is the GUID of `M`'s default configuration.
#[allow(unsafe_code)]
unsafe fn life_cycle<M: Model>(guid: &std::ffi::CStr, leave_states: bool) {
    use crate::ffi;
    let functions = ffi::Fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    unsafe {
        let c = ffi::instantiate::<M>(
            c"leak".as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert!(!c.is_null(), "fmi2Instantiate");
        assert_eq!(ffi::setup_experiment::<M>(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(ffi::enter_initialization_mode::<M>(c), 0);
        assert_eq!(ffi::exit_initialization_mode::<M>(c), 0);
        assert_eq!(ffi::do_step::<M>(c, 0.0, 1e-3, 1), 0);
        let mut state: ffi::Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(ffi::get_fmu_state::<M>(c, &mut state), 0);
        assert_eq!(ffi::do_step::<M>(c, 1e-3, 1e-3, 1), 0);
        assert_eq!(
            ffi::get_fmu_state::<M>(c, &mut state),
            0,
            "into the existing state"
        );
        let mut size = 0;
        assert_eq!(ffi::serialized_fmu_state_size::<M>(c, state, &mut size), 0);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            ffi::serialize_fmu_state::<M>(c, state, bytes.as_mut_ptr().cast(), size),
            0
        );
        let mut copy: ffi::Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(
            ffi::deserialize_fmu_state::<M>(c, bytes.as_ptr().cast(), size, &mut copy),
            0
        );
        assert_eq!(ffi::set_fmu_state::<M>(c, copy), 0);
        if !leave_states {
            assert_eq!(ffi::free_fmu_state::<M>(c, &mut state), 0);
            assert_eq!(ffi::free_fmu_state::<M>(c, &mut copy), 0);
            assert!(state.is_null() && copy.is_null());
        }
        assert_eq!(ffi::terminate::<M>(c), 0);
        ffi::free_instance::<M>(c);
    }
}

/// A test binary proving that a model's communication step allocates nothing and that its life
/// cycles leak nothing: `fmi_export::allocation_test!(my_crate::MyModel);` in
/// `tests/no_allocation.rs`.
#[macro_export]
macro_rules! allocation_test {
    ($model:ty) => {
        #[global_allocator]
        static COUNTING: $crate::testing::CountingAllocator = $crate::testing::CountingAllocator;

        #[test]
        fn a_communication_step_allocates_nothing() {
            assert_eq!(
                $crate::testing::allocations_per_1000_steps::<$model>(),
                0,
                "allocations in 1000 steps"
            );
        }

        /// `fmi2FreeInstance` frees the instance and its FMU states, `fmi2FreeFMUstate` the
        /// state: 20 life cycles leave no byte allocated.
        #[test]
        fn life_cycles_leave_nothing_allocated() {
            assert_eq!(
                $crate::testing::live_bytes_after_life_cycles::<$model>(20),
                0,
                "bytes still allocated after 20 life cycles"
            );
        }

        /// The same through the FMI 3.0 functions of the same library.
        #[test]
        fn an_fmi3_communication_step_allocates_nothing() {
            assert_eq!(
                $crate::fmi3::testing::allocations_per_1000_steps::<$model>(),
                0,
                "allocations in 1000 FMI 3.0 steps"
            );
        }

        #[test]
        fn fmi3_life_cycles_leave_nothing_allocated() {
            assert_eq!(
                $crate::fmi3::testing::live_bytes_after_life_cycles::<$model>(20),
                0,
                "bytes still allocated after 20 FMI 3.0 life cycles"
            );
        }
    };
}
