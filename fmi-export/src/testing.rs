//! Support for the model crates' own tests: an instance driven through the same calls a master
//! makes (set inputs, step, get outputs), with no C in between.

use model_description::{Causality, Kind};

use crate::{FmuType, Instance, Log, Model, Status};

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
        let config = M::configure(None).expect("default configuration");
        let description = crate::model_description::<M>(&config);
        let guid = description.guid().expect("guid");
        let reals = |causality| -> Vec<u32> {
            description
                .variables
                .iter()
                .filter(|v| v.causality == causality && matches!(v.kind, Kind::Real { .. }))
                .map(|v| v.value_reference)
                .collect()
        };
        let (inputs, outputs) = (reals(Causality::Input), reals(Causality::Output));
        let mut instance = Instance::<M>::instantiate(
            "test",
            FmuType::CoSimulation,
            &guid,
            None,
            false,
            Box::new(PanicOnLog),
        )
        .expect("instantiate");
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
