//! One FMU instance: the FMI 2.0 co-simulation semantics in safe Rust. The C functions in
//! [`crate::ffi`] only convert arguments and call these methods.

use std::path::Path;

use model_description::xml::number;
use model_description::{Causality, Kind, ScalarVariable};

use crate::fsm::{self, Mask, State};
use crate::model::{Model, Variables, settable};
use crate::snapshot::{self, Snapshot};
use crate::values::Values;
use crate::{Status, model_description};

/// Log categories this layer understands (declared in every model description).
pub const LOG_CATEGORIES: [(&str, &str); 6] = [
    (
        "logEvents",
        "Lifecycle: instantiation, initialization, reset, termination",
    ),
    ("logStatusWarning", "Calls that returned fmi2Warning"),
    ("logStatusDiscard", "Calls that returned fmi2Discard"),
    (
        "logStatusError",
        "Calls that returned fmi2Error (always logged)",
    ),
    (
        "logStatusFatal",
        "Calls that returned fmi2Fatal (always logged)",
    ),
    ("logAll", "Everything above"),
];

/// Where messages go: the importer's logger (see `ffi`) or a test's collector.
pub trait Log {
    fn log(&self, status: Status, category: &str, message: &str);
}

/// `fmi2Type`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmuType {
    ModelExchange,
    CoSimulation,
}

/// `fmi2StatusKind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
    Unknown(i32),
}

/// An error of one call: the status it returns and the message it logs.
struct Failure {
    status: Status,
    message: String,
}

fn error(message: impl Into<String>) -> Failure {
    Failure {
        status: Status::Error,
        message: message.into(),
    }
}

fn discard(message: impl Into<String>) -> Failure {
    Failure {
        status: Status::Discard,
        message: message.into(),
    }
}

type Outcome<T = ()> = Result<T, Failure>;

/// Relative tolerance on `currentCommunicationPoint` (masters accumulate steps in floating point).
const TIME_TOLERANCE: f64 = 1e-9;

pub struct Instance<M: Model> {
    name: String,
    logger: Box<dyn Log>,
    logging_on: bool,
    categories: [bool; LOG_CATEGORIES.len()],
    config: M::Config,
    variables: Variables,
    /// Value references of the Real outputs, checked for finiteness after every step.
    real_outputs: Vec<(u32, String)>,
    guid: String,
    start_values: Values,
    state: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    values: Values,
    /// Inputs or parameters changed since the outputs were last computed.
    dirty: bool,
    model: M,
}

impl<M: Model> Instance<M> {
    /// The checks of `fmi2Instantiate`; the configuration when they pass.
    fn check_instantiation(
        name: &str,
        fmu_type: FmuType,
        guid: &str,
        resources: Option<&Path>,
    ) -> Result<M::Config, String> {
        if name.is_empty() {
            return Err("the instance name is empty".into());
        }
        if fmu_type != FmuType::CoSimulation {
            // Checked before the resources are read, so the FMU is not named here: a renamed plant
            // (`resources/model_identifier.txt`) would be named after its compiled identifier.
            return Err(
                "this FMU supports co-simulation only; model exchange was requested".into(),
            );
        }
        let config = M::configure(resources)
            .map_err(|message| format!("configuration from the resources failed: {message}"))?;
        let description = model_description::<M>(&config);
        let own_guid = description
            .check()
            .and_then(|()| description.guid())
            .map_err(|e| format!("the model description does not check out: {e}"))?;
        if guid != own_guid {
            return Err(format!(
                "GUID `{guid}` does not match this FMU's `{own_guid}` (was the FMU built from \
                 another model description or robot?)"
            ));
        }
        Ok(config)
    }

    /// `fmi2Instantiate`: `Err` (logged) for an empty name, a model-exchange request, a wrong GUID
    /// or a configuration the model rejects.
    pub fn instantiate(
        name: &str,
        fmu_type: FmuType,
        guid: &str,
        resources: Option<&Path>,
        logging_on: bool,
        logger: Box<dyn Log>,
    ) -> Result<Self, String> {
        let checked = Self::check_instantiation(name, fmu_type, guid, resources);
        let config = match checked {
            Ok(config) => config,
            Err(message) => {
                let message = format!("fmi2Instantiate: {message}");
                logger.log(Status::Error, "logStatusError", &message);
                return Err(message);
            }
        };
        let own_guid = guid.to_owned();
        let variables = M::interface(&config).variables;
        let start_values = variables.start_values();
        let real_outputs = variables
            .list()
            .iter()
            .filter(|v| v.causality == Causality::Output && matches!(v.kind, Kind::Real { .. }))
            .map(|v| (v.value_reference, v.name.clone()))
            .collect();
        let instance = Instance {
            name: name.into(),
            logger,
            logging_on,
            categories: [true; LOG_CATEGORIES.len()],
            model: M::new(&config),
            config,
            variables,
            real_outputs,
            guid: own_guid,
            values: start_values.clone(),
            start_values,
            state: State::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            dirty: true,
        };
        instance.log_event(&format!(
            "fmi2Instantiate: instance `{name}` of {}",
            M::model_identifier(&instance.config)
        ));
        Ok(instance)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The `modelIdentifier` of this instance's FMU ([`Model::model_identifier`]).
    pub fn model_identifier(&self) -> &str {
        M::model_identifier(&self.config)
    }

    pub fn state(&self) -> State {
        self.state
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    fn category_enabled(&self, category: &str) -> bool {
        let all = self.categories[LOG_CATEGORIES.len() - 1];
        self.logging_on
            && (all
                || LOG_CATEGORIES
                    .iter()
                    .zip(self.categories)
                    .any(|((name, _), on)| on && *name == category))
    }

    fn log_event(&self, message: &str) {
        if self.category_enabled("logEvents") {
            self.logger.log(Status::Ok, "logEvents", message);
        }
    }

    /// Logs a failure (errors and fatal errors always) and moves to the error state it implies.
    fn fail(&mut self, function: &str, failure: Failure) -> Status {
        let category = match failure.status {
            Status::Warning => "logStatusWarning",
            Status::Discard => "logStatusDiscard",
            Status::Fatal => "logStatusFatal",
            _ => "logStatusError",
        };
        if failure.status >= Status::Error || self.category_enabled(category) {
            self.logger.log(
                failure.status,
                category,
                &format!("{function}: {}", failure.message),
            );
        }
        match failure.status {
            Status::Error if self.state != State::Fatal => self.state = State::Error,
            Status::Fatal => self.state = State::Fatal,
            _ => {}
        }
        failure.status
    }

    /// Runs one entry point: the state check, then the body; failures are logged.
    fn call(
        &mut self,
        function: &str,
        allowed: Mask,
        body: impl FnOnce(&mut Self) -> Outcome,
    ) -> Status {
        if !fsm::allows(allowed, self.state) {
            let state = self.state;
            return self.fail(
                function,
                error(format!(
                    "Illegal call sequence (the instance is in state {state:?})"
                )),
            );
        }
        match body(self) {
            Ok(()) => Status::Ok,
            Err(failure) => self.fail(function, failure),
        }
    }

    /// Records a panic caught at the C boundary.
    pub fn panicked(&mut self, function: &str, message: &str) -> Status {
        self.fail(
            function,
            Failure {
                status: Status::Fatal,
                message: format!("internal error (panic): {message}"),
            },
        )
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        self.call("fmi2SetDebugLogging", fsm::SET_DEBUG_LOGGING, |this| {
            let mut enabled = [categories.is_empty(); LOG_CATEGORIES.len()];
            for category in categories {
                let index = LOG_CATEGORIES
                    .iter()
                    .position(|(name, _)| name == category)
                    .ok_or_else(|| error(format!("unknown log category `{category}`")))?;
                enabled[index] = true;
            }
            this.logging_on = on;
            this.categories = enabled;
            Ok(())
        })
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        self.call("fmi2SetupExperiment", fsm::SETUP_EXPERIMENT, |this| {
            if !start.is_finite() {
                return Err(error(format!("the start time {start} is not finite")));
            }
            if let Some(tolerance) = tolerance
                && !(tolerance.is_finite() && tolerance >= 0.0)
            {
                return Err(error(format!(
                    "the tolerance {tolerance:e} is not a finite non-negative number"
                )));
            }
            if let Some(stop) = stop {
                if !stop.is_finite() {
                    return Err(error(format!("the stop time {stop} is not finite")));
                }
                if stop < start {
                    return Err(error(format!(
                        "the stop time {stop} is before the start time {start}"
                    )));
                }
            }
            this.start_time = start;
            this.time = start;
            this.stop_time = stop;
            Ok(())
        })
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        self.call(
            "fmi2EnterInitializationMode",
            fsm::ENTER_INITIALIZATION_MODE,
            |this| {
                this.state = State::InitializationMode;
                this.dirty = true;
                Ok(())
            },
        )
    }

    /// Builds a fresh model from the values as they stand.
    /// The values are committed only when initialization succeeds, so that a failed one
    /// leaves no half-computed (possibly non-finite) output behind.
    fn initialize_model(&mut self) -> Outcome {
        let mut model = M::new(&self.config);
        let mut values = self.values.clone();
        model
            .initialize(&mut values, self.start_time)
            .map_err(|m| error(format!("initialization failed: {m}")))?;
        Self::check_finite_outputs(&self.real_outputs, &values, self.time)?;
        self.model = model;
        self.values = values;
        self.dirty = false;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        self.call(
            "fmi2ExitInitializationMode",
            fsm::EXIT_INITIALIZATION_MODE,
            |this| {
                this.initialize_model()?;
                this.time = this.start_time;
                this.state = State::StepComplete;
                this.log_event("fmi2ExitInitializationMode: initialized");
                Ok(())
            },
        )
    }

    pub fn terminate(&mut self) -> Status {
        self.call("fmi2Terminate", fsm::TERMINATE, |this| {
            this.state = State::Terminated;
            this.log_event("fmi2Terminate: terminated");
            Ok(())
        })
    }

    pub fn reset(&mut self) -> Status {
        self.call("fmi2Reset", fsm::RESET, |this| {
            this.values = this.start_values.clone();
            this.model = M::new(&this.config);
            this.state = State::Instantiated;
            this.time = 0.0;
            this.start_time = 0.0;
            this.stop_time = None;
            this.dirty = true;
            this.log_event("fmi2Reset: start values restored");
            Ok(())
        })
    }

    /// Brings the outputs up to date with the inputs and parameters (lazy evaluation).
    fn refresh(&mut self) -> Outcome {
        if !self.dirty {
            return Ok(());
        }
        match self.state {
            State::InitializationMode => self.initialize_model(),
            State::StepComplete => {
                self.model
                    .calculate(&mut self.values)
                    .map_err(|m| error(format!("computing the outputs failed: {m}")))?;
                self.check_outputs()?;
                self.dirty = false;
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// A model whose outputs turned non-finite reports an error instead of handing out NaN.
    fn check_outputs(&self) -> Outcome {
        Self::check_finite_outputs(&self.real_outputs, &self.values, self.time)
    }

    fn check_finite_outputs(outputs: &[(u32, String)], values: &Values, time: f64) -> Outcome {
        for (vr, name) in outputs {
            let value = values.real[*vr as usize];
            if !value.is_finite() {
                return Err(error(format!("output `{name}` is {value} at t = {time}")));
            }
        }
        Ok(())
    }

    fn unknown(kind: &str, vr: u32) -> Failure {
        error(format!(
            "there is no {kind} variable with value reference {vr}"
        ))
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        self.call("fmi2GetReal", fsm::GET, |this| {
            this.refresh()?;
            for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
                let value = *this
                    .values
                    .real
                    .get(*vr as usize)
                    .ok_or_else(|| Self::unknown("Real", *vr))?;
                // Never handed out with fmi2OK: a non-finite value is what a failure left.
                if !value.is_finite() {
                    let name = this.variables.real_variable(*vr).map_or("?", |v| &v.name);
                    return Err(error(format!(
                        "`{name}` (value reference {vr}) is {value}, not a usable value \
                         (left by an earlier failure)"
                    )));
                }
                *slot = value;
            }
            Ok(())
        })
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        self.call("fmi2GetInteger", fsm::GET, |this| {
            this.refresh()?;
            for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
                *slot = *this
                    .values
                    .integer
                    .get(*vr as usize)
                    .ok_or_else(|| Self::unknown("Integer", *vr))?;
            }
            Ok(())
        })
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Status {
        self.call("fmi2GetBoolean", fsm::GET, |this| {
            this.refresh()?;
            for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
                *slot = *this
                    .values
                    .boolean
                    .get(*vr as usize)
                    .ok_or_else(|| Self::unknown("Boolean", *vr))?;
            }
            Ok(())
        })
    }

    /// `fmi2GetString`: the models of this project have no String variables.
    pub fn get_string(&mut self, vrs: &[u32]) -> Status {
        self.call("fmi2GetString", fsm::GET, |_| match vrs.first() {
            Some(vr) => Err(Self::unknown("String", *vr)),
            None => Ok(()),
        })
    }

    fn check_settable(&self, variable: &ScalarVariable) -> Outcome {
        let initialized = !matches!(self.state, State::Instantiated | State::InitializationMode);
        settable(variable, initialized).map_err(|why| {
            error(format!(
                "variable `{}` (value reference {}) {why}",
                variable.name, variable.value_reference
            ))
        })
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        self.call("fmi2SetReal", fsm::SET, |this| {
            for (&vr, &value) in vrs.iter().zip(values) {
                let variable = this
                    .variables
                    .real_variable(vr)
                    .ok_or_else(|| Self::unknown("Real", vr))?;
                this.check_settable(variable)?;
                if !value.is_finite() {
                    return Err(error(format!(
                        "variable `{}`: the value {value} is not finite",
                        variable.name
                    )));
                }
                if let Kind::Real { min, max, .. } = variable.kind
                    && (min.is_some_and(|min| value < min) || max.is_some_and(|max| value > max))
                {
                    return Err(error(format!(
                        "variable `{}`: the value {} is outside [{}, {}]",
                        variable.name,
                        number(value),
                        min.map_or("-inf".into(), number),
                        max.map_or("inf".into(), number)
                    )));
                }
            }
            for (&vr, &value) in vrs.iter().zip(values) {
                this.values.real[vr as usize] = value;
            }
            this.dirty = true;
            Ok(())
        })
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.call("fmi2SetInteger", fsm::SET, |this| {
            for (&vr, &value) in vrs.iter().zip(values) {
                let variable = this
                    .variables
                    .integer_variable(vr)
                    .ok_or_else(|| Self::unknown("Integer", vr))?;
                this.check_settable(variable)?;
                if let Kind::Integer { min, max, .. } = variable.kind
                    && (min.is_some_and(|min| value < min) || max.is_some_and(|max| value > max))
                {
                    return Err(error(format!(
                        "variable `{}`: the value {value} is out of range",
                        variable.name
                    )));
                }
            }
            for (&vr, &value) in vrs.iter().zip(values) {
                this.values.integer[vr as usize] = value;
            }
            this.dirty = true;
            Ok(())
        })
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Status {
        self.call("fmi2SetBoolean", fsm::SET, |this| {
            for &vr in vrs {
                let variable = this
                    .variables
                    .boolean_variable(vr)
                    .ok_or_else(|| Self::unknown("Boolean", vr))?;
                this.check_settable(variable)?;
            }
            for (&vr, &value) in vrs.iter().zip(values) {
                this.values.boolean[vr as usize] = value;
            }
            this.dirty = true;
            Ok(())
        })
    }

    pub fn set_string(&mut self, vrs: &[u32]) -> Status {
        self.call("fmi2SetString", fsm::SET, |_| match vrs.first() {
            Some(vr) => Err(Self::unknown("String", *vr)),
            None => Ok(()),
        })
    }

    pub fn do_step(&mut self, time: f64, step: f64) -> Status {
        self.call("fmi2DoStep", fsm::DO_STEP, |this| {
            if !time.is_finite() {
                return Err(error(format!(
                    "the communication point {time} is not finite"
                )));
            }
            if !(step.is_finite() && step > 0.0) {
                return Err(error(format!(
                    "the step size {step} must be positive and finite"
                )));
            }
            if (time - this.time).abs() > TIME_TOLERANCE * this.time.abs().max(1.0) {
                return Err(error(format!(
                    "the communication point {time} does not match the FMU's time {}",
                    this.time
                )));
            }
            if let Some(stop) = this.stop_time
                && time + step > stop + TIME_TOLERANCE * stop.abs().max(1.0)
            {
                return Err(error(format!(
                    "the step from {time} by {step} goes beyond the stop time {stop}"
                )));
            }
            this.model
                .do_step(time, step, &mut this.values)
                .map_err(|m| error(format!("the step from t = {time} failed: {m}")))?;
            this.time = time + step;
            this.dirty = false;
            this.check_outputs()
        })
    }

    pub fn cancel_step(&mut self) -> Status {
        self.call("fmi2CancelStep", fsm::CANCEL_STEP, |_| Ok(()))
    }

    pub fn unsupported(&mut self, function: &str, allowed: Mask, why: &str) -> Status {
        self.call(function, allowed, |_| Err(error(why.to_owned())))
    }

    /// `fmi2GetStatus`: there is never an asynchronous step, so no kind has a value.
    pub fn get_status(&mut self, kind: StatusKind) -> Status {
        self.call("fmi2GetStatus", fsm::GET_STATUS, |_| {
            Err(discard(format!(
                "status kind {kind:?}: no asynchronous step is pending (fmi2DoStep never returns fmi2Pending)"
            )))
        })
    }

    pub fn get_real_status(&mut self, kind: StatusKind) -> (Status, f64) {
        let time = self.time;
        let status = self.call("fmi2GetRealStatus", fsm::GET_STATUS, |_| match kind {
            StatusKind::LastSuccessfulTime => Ok(()),
            other => Err(discard(format!("status kind {other:?} has no Real value"))),
        });
        (status, time)
    }

    pub fn get_integer_status(&mut self, kind: StatusKind) -> Status {
        self.call("fmi2GetIntegerStatus", fsm::GET_STATUS, |_| {
            Err(discard(format!(
                "status kind {kind:?} has no Integer value"
            )))
        })
    }

    pub fn get_boolean_status(&mut self, kind: StatusKind) -> (Status, bool) {
        let status = self.call("fmi2GetBooleanStatus", fsm::GET_STATUS, |_| match kind {
            // The slave never asks to end the simulation early.
            StatusKind::Terminated => Ok(()),
            other => Err(discard(format!(
                "status kind {other:?} has no Boolean value"
            ))),
        });
        (status, false)
    }

    pub fn get_string_status(&mut self, kind: StatusKind) -> Status {
        self.call("fmi2GetStringStatus", fsm::GET_STATUS, |_| {
            Err(discard(format!(
                "status kind {kind:?} has no String value (nothing is pending)"
            )))
        })
    }

    // ---- FMU state ----------------------------------------------------------------------

    pub fn get_fmu_state(&mut self, into: &mut Option<Box<Snapshot<M>>>) -> Status {
        self.call("fmi2GetFMUstate", fsm::FMU_STATE, |this| {
            let snapshot = Snapshot {
                state: this.state,
                time: this.time,
                start_time: this.start_time,
                stop_time: this.stop_time,
                values: this.values.clone(),
                dirty: this.dirty,
                model: this.model.clone(),
            };
            match into {
                Some(existing) => **existing = snapshot,
                None => *into = Some(Box::new(snapshot)),
            }
            Ok(())
        })
    }

    pub fn set_fmu_state(&mut self, snapshot: &Snapshot<M>) -> Status {
        self.call("fmi2SetFMUstate", fsm::FMU_STATE, |this| {
            this.check_snapshot(snapshot)?;
            this.state = snapshot.state;
            this.time = snapshot.time;
            this.start_time = snapshot.start_time;
            this.stop_time = snapshot.stop_time;
            this.values.clone_from(&snapshot.values);
            this.dirty = snapshot.dirty;
            this.model.clone_from(&snapshot.model);
            Ok(())
        })
    }

    /// A state restored from bytes (or handed back by the importer) passes the rules of the
    /// setters and of initialization, or is refused with the reason: the checksum of the byte
    /// format guards against accidents, not against a crafted state.
    fn check_snapshot(&self, snapshot: &Snapshot<M>) -> Outcome {
        let refuse = |why: String| Err(error(format!("the FMU state is refused: {why}")));
        if !snapshot.values.same_shape(&self.start_values) {
            return refuse("it belongs to another interface (its variables differ)".into());
        }
        if snapshot.state == State::Fatal {
            return refuse("its instance state is Fatal, from which no call can continue".into());
        }
        for (what, t) in [("time", snapshot.time), ("start time", snapshot.start_time)] {
            if !t.is_finite() {
                return refuse(format!("its {what} {t} is not finite"));
            }
        }
        if let Some(stop) = snapshot.stop_time
            && !(stop.is_finite() && stop >= snapshot.start_time)
        {
            return refuse(format!(
                "its stop time {stop} is not a finite time after its start time {}",
                snapshot.start_time
            ));
        }
        if snapshot.time < snapshot.start_time - TIME_TOLERANCE * snapshot.start_time.abs().max(1.0)
        {
            return refuse(format!(
                "its time {} is before its start time {}",
                snapshot.time, snapshot.start_time
            ));
        }
        let values = &snapshot.values;
        for variable in self.variables.list() {
            let vr = variable.value_reference as usize;
            match variable.kind {
                Kind::Real { min, max, .. } => {
                    let value = values.real[vr];
                    if !value.is_finite() {
                        return refuse(format!("`{}` is {value}", variable.name));
                    }
                    if min.is_some_and(|min| value < min) || max.is_some_and(|max| value > max) {
                        return refuse(format!(
                            "`{}` = {value} is outside [{}, {}]",
                            variable.name,
                            min.unwrap_or(f64::NEG_INFINITY),
                            max.unwrap_or(f64::INFINITY)
                        ));
                    }
                }
                Kind::Integer { min, max, .. } => {
                    let value = values.integer[vr];
                    if min.is_some_and(|min| value < min) || max.is_some_and(|max| value > max) {
                        return refuse(format!("`{}` = {value} is out of range", variable.name));
                    }
                }
                _ => {}
            }
        }
        let initialized = !matches!(
            snapshot.state,
            State::Instantiated | State::InitializationMode
        );
        if initialized {
            // The parameters must be ones initialization accepts.
            let mut probe = M::new(&self.config);
            if let Err(why) = probe.initialize(&mut values.clone(), snapshot.start_time) {
                return refuse(format!("its parameters do not initialize: {why}"));
            }
        }
        snapshot
            .model
            .check_restored(&self.config, values, initialized)
            .or_else(|why| refuse(why.to_string()))
    }

    pub fn free_fmu_state(&mut self) -> Status {
        self.call("fmi2FreeFMUstate", fsm::FREE_FMU_STATE, |_| Ok(()))
    }

    pub fn serialize_fmu_state(&mut self, snapshot: &Snapshot<M>, out: &mut Vec<u8>) -> Status {
        self.call("fmi2SerializeFMUstate", fsm::FMU_STATE, |this| {
            *out = snapshot::serialize(snapshot, this.model_identifier(), &this.guid)
                .map_err(|e| error(e.to_string()))?;
            Ok(())
        })
    }

    pub fn deserialize_fmu_state(
        &mut self,
        bytes: &[u8],
        into: &mut Option<Box<Snapshot<M>>>,
    ) -> Status {
        self.call("fmi2DeSerializeFMUstate", fsm::FMU_STATE, |this| {
            let snapshot = snapshot::deserialize::<M>(
                bytes,
                this.model_identifier(),
                &this.guid,
                &this.start_values,
            )
            .map_err(|e| error(e.to_string()))?;
            this.check_snapshot(&snapshot)?;
            *into = Some(Box::new(snapshot));
            Ok(())
        })
    }

    /// Logs a failure found at the C boundary (NULL pointer, bad enum) for `function`.
    pub fn reject(&mut self, function: &str, message: &str) -> Status {
        self.fail(function, error(message.to_owned()))
    }
}

#[cfg(test)]
mod tests;
