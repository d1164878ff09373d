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

/// A global allocator that counts allocations, for tests that the hot path allocates nothing.
pub struct CountingAllocator;

/// Allocations made through [`CountingAllocator`] since the start of the process.
pub static ALLOCATIONS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
#[allow(unsafe_code)]
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

/// Steps `M` 1000 times at 1 ms through the layer (set inputs, get outputs, doStep, get
/// outputs) and returns how many allocations that made, after 10 steps of warm-up. Meaningful
/// only in a test binary whose global allocator is [`CountingAllocator`]
/// (see [`allocation_test!`](crate::allocation_test)).
pub fn allocations_per_1000_steps<M: Model>() -> usize {
    use std::sync::atomic::Ordering;
    let mut fmu = StepLoop::<M>::new(1e-3);
    let input = |j: usize, t: f64| 0.5 * (j as f64 + 1.0) * (3.0 * t).sin() - 0.2;
    fmu.run(10, input);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    fmu.run(1000, input);
    let count = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(fmu.output_values.iter().all(|x| x.is_finite()));
    count
}

/// A test binary proving that a model's communication step allocates nothing:
/// `fmi_export::allocation_test!(my_crate::MyModel);` in `tests/no_allocation.rs`.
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
    };
}
