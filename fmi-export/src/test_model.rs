//! A small model for the layer's own tests: y = gain·x + u, x' = u.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::model::{Interface, Model, RealRef, Role, Variables};
use crate::values::Values;

#[derive(Clone, Serialize, Deserialize)]
pub struct Integrator {
    pub x: f64,
}

pub const GAIN: RealRef = RealRef(0);
pub const U: RealRef = RealRef(1);
pub const Y: RealRef = RealRef(2);

impl Model for Integrator {
    const MODEL_IDENTIFIER: &'static str = "Integrator";
    type Config = ();

    fn configure(_: Option<&Path>) -> Result<(), crate::ModelError> {
        Ok(())
    }

    fn interface(_: &()) -> Interface {
        let mut variables = Variables::new();
        assert_eq!(
            variables.real("gain", None, Role::Parameter(2.0), "output gain"),
            GAIN
        );
        assert_eq!(
            variables.real("u", Some("rad"), Role::Input(0.0), "rate"),
            U
        );
        assert_eq!(
            variables.real("y", Some("rad"), Role::Output, "gain·x + u"),
            Y
        );
        variables.depends_on(Y, &[U]);
        Interface {
            model_name: "Integrator".into(),
            description: "test model".into(),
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
        Integrator { x: 0.0 }
    }

    fn initialize(&mut self, values: &mut Values, _: f64) -> Result<(), crate::ModelError> {
        if values.real(GAIN) < 0.0 {
            return Err("gain must not be negative".into());
        }
        self.calculate(values)
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), crate::ModelError> {
        values.set_real(Y, values.real(GAIN) * self.x + values.real(U));
        Ok(())
    }

    fn check_restored(&self, _: &(), _: &Values, _: bool) -> Result<(), crate::ModelError> {
        if !self.x.is_finite() {
            return Err(format!("the integrator state x is {}", self.x).into());
        }
        Ok(())
    }

    fn do_step(&mut self, _: f64, step: f64, values: &mut Values) -> Result<(), crate::ModelError> {
        self.x += step * values.real(U);
        self.calculate(values)
    }
}
