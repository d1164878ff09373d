//! The plant FMU (docs/MODEL.md §1, §7): an electrically driven flexible-joint serial robot,
//! eqs. (1)–(6), with motor voltages `v[i]` and voltage disturbances `phi[i]` as inputs.
//!
//! The robot (joint count, joint kinds, default parameters) comes from `resources/robot.toml`
//! (the paper's SCARA when there is none). Every per-joint constant of the description is a
//! parameter, declared from `flexible-robot`'s parameter table
//! ([`JOINT_PARAMETERS`](flexible_robot::JOINT_PARAMETERS)): name, unit, description and the
//! rule as `min`. At initialization the parameters are assembled into a robot description again
//! and validated, so what a bound cannot express (an inertia tensor no rigid body has) is
//! rejected naming its FMI variables. The dynamics and the integrator are those of the
//! `flexible-robot` crate ([`FlexibleJointPlant`]); this crate only maps them onto FMI variables.
#![deny(unsafe_code)]

use std::path::Path;

use flexible_robot::description::Unit;
use flexible_robot::naming;
use flexible_robot::{
    Error as RobotError, FieldPath, FlexibleJointPlant, IntegrationMethod, IntegratorSettings,
    JOINT_PARAMETERS, JointKind, JointParameter, PlantState, Robot, RobotDescription,
};
use fmi_export::{
    BooleanRef, Built, DefaultExperiment, IntegerRef, Interface, Model, ModelError, RealRef,
    RealVector, Rebuild, Role, Values, VariableRef, Variables,
};
use serde::{Deserialize, Serialize};

/// The FMI name of a per-joint parameter of joint `joint` (from 1): `K[2]`, `com[2,3]`.
pub fn parameter_name(parameter: &JointParameter, joint: usize) -> String {
    match parameter.key.element {
        None => format!("{}[{joint}]", parameter.symbol),
        Some(k) => format!("{}[{joint},{}]", parameter.symbol, k + 1),
    }
}

/// The description of a per-joint parameter: its physical meaning, then where it enters the
/// model in brackets.
fn parameter_description(parameter: &JointParameter, joint: usize) -> String {
    let meaning = parameter.meaning(joint);
    match parameter.equation {
        "" => meaning,
        equation => format!("{meaning} [{equation}]"),
    }
}

/// The FMI variables a description error is about (`K[2]`; every `I_..[2]` for the tensor).
fn variables_of(field: &FieldPath) -> Vec<String> {
    let Some(joint) = field.joint else {
        return match (field.key.as_str(), field.element) {
            ("gravity", Some(k)) => vec![format!("g[{}]", k + 1)],
            ("gravity", None) => (1..=3).map(|k| format!("g[{k}]")).collect(),
            _ => vec![],
        };
    };
    JOINT_PARAMETERS
        .iter()
        .filter(|p| {
            let path = p.key.path();
            let inside = path == field.key || path.starts_with(&format!("{}.", field.key));
            inside && (field.element.is_none() || field.element == p.key.element)
        })
        .map(|p| parameter_name(p, joint))
        .collect()
}

/// A robot-description error in FMI terms: `K[2] (joint 2 motor.K) must be positive (got -1)`.
fn fmi_error(error: &RobotError) -> String {
    match error {
        RobotError::Field { field, problem } => match variables_of(field).as_slice() {
            [] => error.to_string(),
            names => format!("{} ({field}) {problem}", names.join(", ")),
        },
        other => other.to_string(),
    }
}

/// A per-joint vector variable of the inputs, the state or the outputs: name, unit and
/// description (`{i}` is the joint number).
struct JointVector {
    name: &'static str,
    unit: Unit,
    description: &'static str,
}

const STATE_UNITS: [Unit; 5] = [
    Unit::ByKind("rad", "m"),
    Unit::ByKind("rad/s", "m/s"),
    Unit::Same("rad"),
    Unit::Same("rad/s"),
    Unit::Same("A"),
];

const INPUTS: [JointVector; 2] = [
    JointVector {
        name: "v",
        unit: Unit::Same("V"),
        description: "Motor voltage v of joint {i} [eq. 3]",
    },
    JointVector {
        name: "phi",
        unit: Unit::Same("V"),
        description: "Voltage disturbance phi of joint {i} [eq. 3]",
    },
];

const OUTPUTS: [JointVector; 7] = [
    JointVector {
        name: "q",
        unit: STATE_UNITS[0],
        description: "Joint position q of joint {i}, link side [eq. 1]",
    },
    JointVector {
        name: "dq",
        unit: STATE_UNITS[1],
        description: "Joint velocity q' of joint {i} [eq. 1]",
    },
    JointVector {
        name: "theta_m",
        unit: STATE_UNITS[2],
        description: "Rotor angle theta_m of motor {i}, motor side [eq. 2]",
    },
    JointVector {
        name: "dtheta_m",
        unit: STATE_UNITS[3],
        description: "Rotor velocity theta_m' of motor {i} [eq. 2]",
    },
    JointVector {
        name: "i_a",
        unit: STATE_UNITS[4],
        description: "Armature current Ia of motor {i} [eq. 3]",
    },
    JointVector {
        name: "tau_s",
        unit: Unit::ByKind("N.m", "N"),
        description: "Spring torque K (r theta_m - q) of joint {i} [eq. 1]",
    },
    JointVector {
        name: "ddq",
        unit: Unit::ByKind("rad/s2", "m/s2"),
        description: "Joint acceleration q'' of joint {i} [eq. 1]",
    },
];

const INITIAL_STATE: [JointVector; 5] = [
    JointVector {
        name: "q0",
        unit: STATE_UNITS[0],
        description: "Initial joint position of joint {i}",
    },
    JointVector {
        name: "dq0",
        unit: STATE_UNITS[1],
        description: "Initial joint velocity of joint {i} (ignored at an equilibrium start)",
    },
    JointVector {
        name: "theta_m0",
        unit: STATE_UNITS[2],
        description: "Initial rotor angle of motor {i} (ignored at an equilibrium start)",
    },
    JointVector {
        name: "dtheta_m0",
        unit: STATE_UNITS[3],
        description: "Initial rotor velocity of motor {i} (ignored at an equilibrium start)",
    },
    JointVector {
        name: "i_a0",
        unit: STATE_UNITS[4],
        description: "Initial armature current of motor {i} (ignored at an equilibrium start)",
    },
];

/// The declared range of `max_internal_step` (s): below 1 µs no robot of sane constants needs
/// to go; above 1 s a step resolves no dynamics.
const MAX_INTERNAL_STEP_RANGE: (f64, f64) = (1e-6, 1.0);

/// Default of `max_internal_steps`, the most internal steps one doStep may take: 100 s of
/// communication step at the SCARA's default 1 ms, about 0.4 s of computing (4 µs each).
const DEFAULT_MAX_INTERNAL_STEPS: i32 = 100_000;

/// How far outside the motor's rating an input or a state counts as a divergence, not a
/// motion: a voltage |v|, |phi| above `VOLTAGE_FACTOR` v_max; a current above
/// `STATE_FACTOR` v_max / R, a rotor speed above `STATE_FACTOR` v_max / Kb (the no-load speed),
/// a joint speed above `STATE_FACTOR` r v_max / Kb. (A motor driven at k v_max settles at k
/// times the no-load speed, with transients of about twice that.)
const VOLTAGE_FACTOR: f64 = 100.0;
const STATE_FACTOR: f64 = 1000.0;

/// The variables' handles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Layout {
    /// v, phi.
    inputs: [RealVector; 2],
    /// q, dq, theta_m, dtheta_m, i_a, tau_s, ddq.
    outputs: [RealVector; 7],
    /// Per entry of [`JOINT_PARAMETERS`], its variable of each joint.
    joint_parameters: Vec<Vec<RealRef>>,
    gravity: RealVector,
    /// q0, dq0, theta_m0, dtheta_m0, i_a0.
    initial_state: [RealVector; 5],
    start_at_equilibrium: BooleanRef,
    max_internal_step: RealRef,
    /// The bound on the work of one doStep.
    max_internal_steps: IntegerRef,
    integration_method: IntegerRef,
    /// The holding voltage at q0 (calculated parameter).
    v_hold: RealVector,
}

/// The holding voltage of `robot` at `q0` with φ = 0 ([`FlexibleJointPlant::holding_voltage`],
/// docs/MODEL.md §1.3); `None` for a description the plant cannot be built from (refused at
/// initialization, naming the field).
fn holding_voltage(robot: &RobotDescription, q0: &[f64]) -> Option<Vec<f64>> {
    let robot = Robot::new(robot.clone()).ok()?;
    let mut plant = FlexibleJointPlant::new(robot, IntegratorSettings::default()).ok()?;
    Some(plant.holding_voltage(q0).ok()?.as_slice().to_vec())
}

/// Declares every variable (the one table both the model description and the model use).
///
/// The inputs `v[i]` start at the holding voltage of the default initial state (q0 = 0 in static
/// equilibrium, `start_at_equilibrium = true`), so that the plant alone started there stays at
/// rest without any input; for another q0, set `v` to the calculated parameter `v_hold[i]`
/// (docs/MODEL.md §7.1).
fn declare(robot: &RobotDescription) -> (Layout, Variables) {
    let mut v = Variables::new();
    let kinds: Vec<JointKind> = robot.joints.iter().map(|j| j.kind).collect();
    let default_q0 = vec![0.0; robot.joint_count()];
    let default_hold =
        holding_voltage(robot, &default_q0).unwrap_or_else(|| vec![0.0; default_q0.len()]);
    let vector = |v: &mut Variables, spec: &JointVector, role: Role| {
        v.per_joint(
            spec.name,
            &kinds,
            |kind| Some(spec.unit.of(kind)),
            |_| role,
            spec.description,
        )
    };
    let [voltage, disturbance] = &INPUTS;
    let inputs = [
        v.per_joint(
            voltage.name,
            &kinds,
            |kind| Some(voltage.unit.of(kind)),
            |i| Role::Input(default_hold[i]),
            voltage.description,
        ),
        vector(&mut v, disturbance, Role::Input(0.0)),
    ];
    let outputs = OUTPUTS
        .each_ref()
        .map(|spec| vector(&mut v, spec, Role::Output));
    let joint_parameters: Vec<Vec<RealRef>> = JOINT_PARAMETERS
        .iter()
        .map(|parameter| {
            robot
                .joints
                .iter()
                .enumerate()
                .map(|(i, joint)| {
                    v.real_bounded(
                        &parameter_name(parameter, i + 1),
                        Some(parameter.unit.of(joint.kind)),
                        Role::Parameter((parameter.get)(joint)),
                        parameter.bounds(),
                        &parameter_description(parameter, i + 1),
                    )
                })
                .collect()
        })
        .collect();
    let gravity = v.real_vector(
        "g",
        3,
        |_| Some("m/s2"),
        |k| Role::Parameter(robot.gravity[k]),
        None,
        "Gravitational acceleration, component {i} (1 = x, 2 = y, 3 = z) in the base frame 0 \
         [eq. 1]",
    );
    let initial_state = INITIAL_STATE.each_ref().map(|spec| {
        v.per_joint(
            spec.name,
            &kinds,
            |kind| Some(spec.unit.of(kind)),
            |i| {
                Role::Parameter(if spec.name == "q0" {
                    default_q0[i]
                } else {
                    0.0
                })
            },
            spec.description,
        )
    });
    let start_at_equilibrium = v.boolean_parameter(
        "start_at_equilibrium",
        false,
        "Start at the static equilibrium at q0: theta_m(0) = (q0 + g(q0)/K)/r, \
         Ia(0) = r g(q0)/Km, velocities zero; the holding voltage is R Ia(0) [docs/MODEL.md §1]",
    );
    let max_internal_step = v.real_bounded(
        "max_internal_step",
        Some("s"),
        Role::Parameter(
            robot
                .max_internal_step
                .unwrap_or(IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP),
        ),
        Some(MAX_INTERNAL_STEP_RANGE),
        "Largest internal integration step; each communication step is split into equal steps no larger \
         (default: the robot description's max_internal_step, else 1 ms, converged for the SCARA)",
    );
    let max_internal_steps = v.integer_parameter(
        "max_internal_steps",
        DEFAULT_MAX_INTERNAL_STEPS,
        (1, i32::MAX),
        "Most internal steps one communication step may take (a bound on the time of one doStep): \
         a longer step is refused with fmi2Error; raise it, or max_internal_step, for longer steps",
    );
    let integration_method = v.integer_parameter(
        "integration_method",
        1,
        (1, 2),
        "Internal integrator: 1 = exponential RK4 (ETDRK4, exact for the stiff joint-local linear part), \
         2 = classic RK4",
    );
    let v_hold = v.per_joint(
        "v_hold",
        &kinds,
        |_| Some("V"),
        |_| Role::CalculatedParameter,
        "Voltage that holds joint {i} in the static equilibrium at q0 with phi = 0: \
         R Ia(0) = R r g(q0)/Km; 0 where Km = 0 [eq. 3]",
    );
    // At initialization the state comes from the initial-state parameters or, with
    // start_at_equilibrium, from q0 and the robot's parameters; no output feeds through an input
    // (docs/MODEL.md §1). v_hold follows from q0 and the robot alone.
    let robot_knowns: Vec<VariableRef> = joint_parameters
        .iter()
        .flatten()
        .copied()
        .chain(gravity.refs())
        .map(VariableRef::from)
        .collect();
    let mut state_knowns = robot_knowns.clone();
    state_knowns.extend(
        initial_state
            .iter()
            .flat_map(|s| s.refs())
            .map(VariableRef::from),
    );
    state_knowns.push(start_at_equilibrium.into());
    for output in &outputs {
        for r in output.refs() {
            v.initial_depends_on(r, &state_knowns);
        }
    }
    let mut hold_knowns = robot_knowns;
    hold_knowns.extend(initial_state[0].refs().map(VariableRef::from));
    for r in v_hold.refs() {
        v.initial_depends_on(r, &hold_knowns);
    }
    let layout = Layout {
        inputs,
        outputs,
        joint_parameters,
        gravity,
        initial_state,
        start_at_equilibrium,
        max_internal_step,
        max_internal_steps,
        integration_method,
        v_hold,
    };
    (layout, v)
}

/// What fixes a plant FMU's interface: the robot (`resources/robot.toml`) and the FMU's name
/// (`resources/model_identifier.txt`, see [`flexible_robot::naming`]; `Plant` without it).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// The robot the FMU simulates.
    pub robot: RobotDescription,
    /// Its `modelIdentifier`.
    pub model_identifier: String,
}

impl PlantConfig {
    /// A plant FMU of `robot` under the default name `Plant`.
    pub fn new(robot: RobotDescription) -> Self {
        PlantConfig {
            robot,
            model_identifier: naming::DEFAULT_PLANT.into(),
        }
    }
}

/// The plant FMU's model.
#[derive(Clone, Serialize, Deserialize)]
pub struct Plant {
    layout: Layout,
    /// The robot as the parameters describe it (the configuration before initialization).
    robot: RobotDescription,
    /// Built at initialization; `None` before.
    plant: Built<Plant>,
}

/// An FMU state stores the plant as the robot and integrator settings it was built from and its
/// state; restoring rebuilds it (validating again) and restores the state bit for bit.
impl Rebuild for Plant {
    type Part = FlexibleJointPlant;
    type Saved = (RobotDescription, IntegratorSettings, PlantState);

    fn save(plant: &FlexibleJointPlant) -> Self::Saved {
        (
            plant.robot().description().clone(),
            *plant.settings(),
            plant.state().clone(),
        )
    }

    fn rebuild((robot, settings, state): Self::Saved) -> Result<FlexibleJointPlant, ModelError> {
        let robot = Robot::new(robot).map_err(ModelError::model)?;
        let mut plant = FlexibleJointPlant::new(robot, settings).map_err(ModelError::model)?;
        plant.restore(&state).map_err(ModelError::model)?;
        Ok(plant)
    }
}

impl Plant {
    /// The robot description the parameters stand for.
    fn robot_from(&self, values: &Values) -> RobotDescription {
        let mut robot = self.robot.clone();
        for (parameter, refs) in JOINT_PARAMETERS.iter().zip(&self.layout.joint_parameters) {
            for (joint, &r) in robot.joints.iter_mut().zip(refs) {
                (parameter.set)(joint, values.real(r));
            }
        }
        robot
            .gravity
            .copy_from_slice(values.vector(self.layout.gravity));
        robot
    }

    /// A voltage far outside the motor's rating (see [`VOLTAGE_FACTOR`]) drives the plant into
    /// a divergence that shows, much later, as a symptom (an inertia matrix that is no longer
    /// positive definite, a non-finite state): refused here, where it starts, by its name.
    fn check_inputs(&self, values: &Values) -> Result<(), ModelError> {
        for i in 0..self.layout.outputs[0].len() {
            let v_max = self.robot.joints[i].motor.v_max;
            for (name, first) in [("v", self.layout.inputs[0]), ("phi", self.layout.inputs[1])] {
                let u = values.real(first.at(i));
                if u.abs() > VOLTAGE_FACTOR * v_max {
                    return Err(ModelError::invalid(format!(
                        "the input {name}[{j}] = {u} V is more than {VOLTAGE_FACTOR} times the \
                         voltage limit v_max[{j}] = {v_max} V of motor {j}: far outside the motor's \
                         rating, the plant would diverge (limit the controller's voltage)",
                        j = i + 1
                    )));
                }
            }
        }
        Ok(())
    }

    /// A state beyond [`STATE_FACTOR`] times what the motor's rating allows is not a motion but
    /// a divergence (an unstable integration, or inputs far outside the rating): named here.
    fn check_physical(&self, time: f64, values: &Values) -> Result<(), ModelError> {
        let Some(plant) = self.plant.as_ref() else {
            return Ok(());
        };
        for i in 0..self.layout.outputs[0].len() {
            let motor = &self.robot.joints[i].motor;
            let j = i + 1;
            let no_load = motor.v_max / motor.back_emf_constant;
            let checks = [
                (
                    "i_a",
                    plant.armature_current()[i],
                    motor.v_max / motor.armature_resistance,
                    "A",
                    "the stall current v_max/R",
                ),
                (
                    "dtheta_m",
                    plant.dtheta_m()[i],
                    no_load,
                    "rad/s",
                    "the no-load speed v_max/Kb",
                ),
                (
                    "dq",
                    plant.dq()[i],
                    motor.gear_ratio * no_load,
                    "(rad or m)/s",
                    "the no-load speed r v_max/Kb",
                ),
            ];
            for (name, value, rated, unit, what) in checks {
                // Kb = 0: no back-emf, so no rated speed to compare with (the bound is inf).
                if value.abs() > STATE_FACTOR * rated {
                    return Err(ModelError::invalid(format!(
                        "non-physical state at t = {time}: {name}[{j}] = {value:e} {unit} is more \
                         than {STATE_FACTOR} times {what} = {rated:e} {unit} of motor {j}: the plant \
                         diverges (an unstable integration: reduce max_internal_step or use \
                         integration_method = 1; or inputs outside the motor's rating: v[{j}] = {} V, \
                         v_max[{j}] = {} V)",
                        values.real(self.layout.inputs[0].at(i)),
                        motor.v_max
                    )));
                }
            }
        }
        Ok(())
    }

    fn write_outputs(&mut self, values: &mut Values) -> Result<(), ModelError> {
        let plant = self.plant.get_mut()?;
        let [q, dq, theta_m, dtheta_m, i_a, tau_s, ddq] = self.layout.outputs;
        values.vector_mut(q).copy_from_slice(plant.q());
        values.vector_mut(dq).copy_from_slice(plant.dq());
        values.vector_mut(theta_m).copy_from_slice(plant.theta_m());
        values
            .vector_mut(dtheta_m)
            .copy_from_slice(plant.dtheta_m());
        values
            .vector_mut(i_a)
            .copy_from_slice(plant.armature_current());
        for (i, tau) in values.vector_mut(tau_s).iter_mut().enumerate() {
            *tau = plant.spring_torque(i);
        }
        let acceleration = plant.ddq().map_err(ModelError::model)?;
        values.vector_mut(ddq).copy_from_slice(acceleration);
        Ok(())
    }
}

impl Model for Plant {
    const MODEL_IDENTIFIER: &'static str = naming::DEFAULT_PLANT;
    type Config = PlantConfig;

    fn model_identifier(config: &PlantConfig) -> &str {
        &config.model_identifier
    }

    fn configure(resources: Option<&Path>) -> Result<PlantConfig, ModelError> {
        Ok(PlantConfig {
            robot: RobotDescription::from_resources(resources)?,
            model_identifier: naming::identifier_from_resources(resources)?,
        })
    }

    fn interface(config: &PlantConfig) -> Interface {
        let robot = &config.robot;
        Interface {
            model_name: config.model_identifier.clone(),
            description: format!(
                "Electrically driven flexible-joint robot `{}` ({} joints, {} states): eqs. (1)-(6) \
                 of Decentralized Direct Adaptive Fuzzy Control for Flexible-Joint Robots",
                robot.name,
                robot.joint_count(),
                5 * robot.joint_count()
            ),
            default_experiment: DefaultExperiment::PAPER,
            variables: declare(robot).1,
        }
    }

    fn new(config: &PlantConfig) -> Self {
        Plant {
            layout: declare(&config.robot).0,
            robot: config.robot.clone(),
            plant: Built::none(),
        }
    }

    fn initialize(&mut self, values: &mut Values, start_time: f64) -> Result<(), ModelError> {
        let description = self.robot_from(values);
        let robot = Robot::new(description.clone()).map_err(|e| {
            ModelError::invalid(format!(
                "the parameters describe an invalid robot: {}",
                fmi_error(&e)
            ))
        })?;
        let method = match values.integer(self.layout.integration_method) {
            1 => IntegrationMethod::ExponentialRk4,
            2 => IntegrationMethod::Rk4,
            other => {
                return Err(ModelError::invalid(format!(
                    "integration_method must be 1 or 2 (got {other})"
                )));
            }
        };
        let settings = IntegratorSettings {
            method,
            max_internal_step: values.real(self.layout.max_internal_step),
        };
        let mut plant = FlexibleJointPlant::new(robot, settings).map_err(ModelError::model)?;
        let [q0, dq0, theta_m0, dtheta_m0, i_a0] = self.layout.initial_state;
        if values.boolean(self.layout.start_at_equilibrium) {
            plant
                .set_initial_state_at_equilibrium(values.vector(q0))
                .map_err(|e| format!("equilibrium start: {e}"))?;
        } else {
            plant
                .set_state(
                    values.vector(q0),
                    values.vector(dq0),
                    values.vector(theta_m0),
                    values.vector(dtheta_m0),
                    values.vector(i_a0),
                )
                .map_err(ModelError::model)?;
        }
        plant.set_time(start_time);
        // v_hold = R Ia(0) = R r g(q0)/Km (eq. (3) at rest); 0 where Km = 0 (no voltage holds).
        let hold = plant
            .holding_voltage(values.vector(q0))
            .map_err(ModelError::model)?;
        values
            .vector_mut(self.layout.v_hold)
            .copy_from_slice(hold.as_slice());
        self.robot = description;
        self.plant.set(plant);
        self.check_physical(start_time, values)
            .map_err(|e| ModelError::invalid(format!("the initial state: {e}")))?;
        self.write_outputs(values)
    }

    fn calculate(&mut self, _values: &mut Values) -> Result<(), ModelError> {
        // No output depends directly on the inputs: they act through the state (eq. (3)).
        Ok(())
    }

    fn do_step(&mut self, time: f64, step: f64, values: &mut Values) -> Result<(), ModelError> {
        let settings = self.plant.get()?.settings();
        let steps = settings.internal_steps(step);
        let limit = values.integer(self.layout.max_internal_steps).max(1) as usize;
        if steps > limit {
            return Err(ModelError::invalid(format!(
                "the communication step of {step} s needs {steps} internal steps of at most \
                 max_internal_step = {} s, more than max_internal_steps = {limit}: use a shorter \
                 communication step, or raise max_internal_step or max_internal_steps",
                settings.max_internal_step
            )));
        }
        self.check_inputs(values)?;
        self.plant
            .get_mut()?
            .advance(
                step,
                values.vector(self.layout.inputs[0]),
                values.vector(self.layout.inputs[1]),
            )
            .map_err(ModelError::model)?;
        self.check_physical(time + step, values)?;
        self.write_outputs(values)
    }

    fn check_restored(
        &self,
        config: &PlantConfig,
        values: &Values,
        initialized: bool,
    ) -> Result<(), ModelError> {
        let refuse = |why: String| Err(ModelError::invalid(why));
        let config = &config.robot;
        let (layout, variables) = declare(config);
        if layout != self.layout
            || self.robot.joints.len() != config.joints.len()
            || declare(&self.robot).0 != layout
            || !variables.start_values().same_shape(values)
        {
            return refuse(format!(
                "its plant layout ({} joints) does not match this FMU's variables",
                self.layout.outputs[0].len()
            ));
        }
        match (self.plant.as_ref(), initialized) {
            (None, false) => Ok(()),
            (None, true) => refuse("it is initialized but holds no plant".into()),
            (Some(_), false) => refuse("it is not initialized but holds a plant".into()),
            (Some(plant), true) => {
                if self.robot_from(values) != self.robot
                    || plant.robot().description() != &self.robot
                {
                    return refuse(
                        "its robot does not match its parameter values (a crafted state?)".into(),
                    );
                }
                let settings = plant.settings();
                let declared = values.real(self.layout.max_internal_step);
                let method = values.integer(self.layout.integration_method);
                let method_matches = matches!(
                    (method, settings.method),
                    (1, IntegrationMethod::ExponentialRk4) | (2, IntegrationMethod::Rk4)
                );
                if settings.max_internal_step.to_bits() != declared.to_bits() || !method_matches {
                    return refuse(format!(
                        "its integrator settings ({:?}, max_internal_step = {} s) do not match \
                         the parameters (integration_method = {method}, max_internal_step = \
                         {declared} s)",
                        settings.method, settings.max_internal_step
                    ));
                }
                let state = plant.state();
                if let Some(k) = state.x.iter().position(|x| !x.is_finite()) {
                    return refuse(format!("its plant state x[{}] is {}", k + 1, state.x[k]));
                }
                if !state.time.is_finite() {
                    return refuse(format!("its plant time is {}", state.time));
                }
                self.check_physical(state.time, values)
            }
        }
    }

    fn documentation(config: &PlantConfig) -> Option<String> {
        let robot = &config.robot;
        Some(format!(
            "{id} FMU: the electrically driven flexible-joint robot `{name}` with {n} joints.\n\n\
             D(q) q'' + C(q,q') q' + g(q) = K (r theta_m - q)      (1)\n\
             J theta_m'' + B theta_m' + r K (r theta_m - q) = Km Ia (2)+(4)\n\
             L Ia' + R Ia + Kb theta_m' + phi = v                  (3)\n\n\
             Inputs v[i], phi[i] are held constant over each communication step (zero-order hold).\n\
             Outputs q, dq, theta_m, dtheta_m, i_a, tau_s = K (r theta_m - q), ddq (from eq. (1)).\n\
             Standard DH: A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); gravity g[1..3] in frame 0.\n\
             Link centres of mass com[i,k] and inertia tensors I_..[i] (about the centre of mass)\n\
             are expressed in frame i. Rotor inertia does not enter D(q).\n\
             Integrator: see max_internal_step and integration_method.\n\
             The robot description this FMU was built from is resources/robot.toml.",
            id = config.model_identifier,
            name = robot.name,
            n = robot.joint_count()
        ))
    }
}

fmi_export::export_fmu!(Plant);

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_export::description::{Causality, Kind};

    #[test]
    fn every_description_constant_is_a_parameter() {
        let robot = RobotDescription::scara();
        let (layout, variables) = declare(&robot);
        assert_eq!(layout.joint_parameters.len(), JOINT_PARAMETERS.len());
        let names: Vec<&str> = variables.list().iter().map(|v| v.name.as_str()).collect();
        for name in [
            "K[1]",
            "r[3]",
            "com[2,1]",
            "I_zz[4]",
            "dh_alpha[2]",
            "g[3]",
            "v[4]",
            "phi[1]",
            "ddq[4]",
        ] {
            assert!(names.contains(&name), "{name} missing");
        }
        let plant = Plant::new(&PlantConfig::new(robot.clone()));
        let values = variables.start_values();
        assert_eq!(
            plant.robot_from(&values),
            robot,
            "start values reproduce the description"
        );
    }

    #[test]
    fn the_internal_step_defaults_to_the_robots_own() {
        let start = |robot: &RobotDescription| {
            let (layout, variables) = declare(robot);
            variables.start_values().real(layout.max_internal_step)
        };
        assert_eq!(
            start(&RobotDescription::scara()),
            IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP
        );
        assert_eq!(start(&RobotDescription::puma560()), 1e-4);
    }

    #[test]
    fn the_holding_voltage_holds_the_equilibrium() {
        let robot = RobotDescription::scara();
        let (layout, variables) = declare(&robot);
        let mut values = variables.start_values();
        values.vector_mut(layout.initial_state[0])[1] = 0.7;
        let mut plant = Plant::new(&PlantConfig::new(robot.clone()));
        plant.initialize(&mut values, 0.0).unwrap();
        let hold = values.vector(layout.v_hold).to_vec();
        let (m3, m4) = (robot.joints[2].link.mass, robot.joints[3].link.mass);
        let motor = &robot.joints[2].motor;
        // docs/MODEL.md §1: g3 = -(m3 + m4) 9.81, Ia = r g3 / Km, v = R Ia.
        let expected = motor.armature_resistance * motor.gear_ratio * (-(m3 + m4) * 9.81)
            / motor.torque_constant;
        assert!((hold[2] - expected).abs() < 1e-12, "{hold:?} vs {expected}");
        // Zero in exact arithmetic; in floating point the SCARA's alpha = pi frame rotation
        // leaves products of sin(pi) = 1.2e-16 (4.9e-32 V here, the same bits on every platform
        // since libm computes sin), so "zero" is to a tolerance far below any voltage.
        for joint in [0, 1, 3] {
            assert!(
                hold[joint].abs() < 1e-20,
                "no gravity torque on joint {}: {hold:?}",
                joint + 1
            );
        }
    }

    use std::sync::{Arc, Mutex};

    use fmi_export::{FmuType, Instance, Log, Status};

    #[derive(Clone, Default)]
    struct Messages(Arc<Mutex<Vec<String>>>);

    impl Log for Messages {
        fn log(&self, _: Status, _: &str, message: &str) {
            self.0.lock().unwrap().push(message.into());
        }
    }

    impl Messages {
        fn last(&self) -> String {
            self.0.lock().unwrap().last().cloned().unwrap_or_default()
        }
    }

    /// A SCARA plant instance, instantiated (not initialized), and its log.
    fn instantiated() -> (Instance<Plant>, Messages) {
        let robot = RobotDescription::scara();
        let guid = fmi_export::model_description::<Plant>(&PlantConfig::new(robot))
            .guid()
            .unwrap();
        let log = Messages::default();
        let i = Instance::<Plant>::instantiate(
            "p",
            FmuType::CoSimulation,
            &guid,
            None,
            false,
            Box::new(log.clone()),
        )
        .unwrap();
        (i, log)
    }

    /// A SCARA plant instance, with `setup` applied before initialization.
    fn plant(setup: impl FnOnce(&mut Instance<Plant>, &Layout)) -> (Instance<Plant>, Messages) {
        let (mut i, log) = instantiated();
        let layout = declare(&RobotDescription::scara()).0;
        setup(&mut i, &layout);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok, "{}", log.last());
        (i, log)
    }

    #[test]
    fn the_work_of_one_do_step_is_bounded_and_the_refusal_says_what_to_change() {
        // Before: ceil(h / max_internal_step) internal steps, unbounded (about 2 h for h = 1e6).
        let (mut i, log) = plant(|_, _| {});
        assert_eq!(i.do_step(0.0, 1e6), Status::Error);
        assert!(
            log.last().contains("max_internal_steps = 100000"),
            "{}",
            log.last()
        );
        assert!(
            log.last().contains("shorter communication step"),
            "{}",
            log.last()
        );
        // At the declared minimum max_internal_step, a 1 ms step is 1000 internal steps.
        let min = MAX_INTERNAL_STEP_RANGE.0;
        let (mut i, log) = plant(|i, l| {
            assert_eq!(i.set_real(&[l.max_internal_step.0], &[min]), Status::Ok);
        });
        assert_eq!(i.do_step(0.0, 1e-3), Status::Ok, "{}", log.last());
        assert_eq!(i.do_step(1e-3, 1.0), Status::Error, "10^6 internal steps");
        // Below the minimum (before: declared down to 1e-9): refused by the setter.
        let (mut i, _) = plant(|_, _| {});
        assert_eq!(i.reset(), Status::Ok);
        assert_eq!(
            i.set_real(
                &[declare(&RobotDescription::scara()).0.max_internal_step.0],
                &[1e-9]
            ),
            Status::Error
        );
        // The bound is the parameter: 10 internal steps of the SCARA's 1 ms pass, 11 do not.
        let (mut i, log) = plant(|i, l| {
            assert_eq!(i.set_integer(&[l.max_internal_steps.0], &[10]), Status::Ok);
        });
        assert_eq!(i.do_step(0.0, 10e-3), Status::Ok, "{}", log.last());
        assert_eq!(i.do_step(10e-3, 10.5e-3), Status::Error);
        assert!(
            log.last().contains("needs 11 internal steps"),
            "{}",
            log.last()
        );
    }

    #[test]
    fn an_absurd_motor_constant_is_refused_by_the_setter_naming_it() {
        // Found by the fuzzer: with Kb[4] = DBL_MAX the exponential integrator's balancing of
        // an infinite matrix never ended (then: refused at the step). Now the table's declared
        // max refuses it at fmi2SetReal, naming it; the largest Kb the table allows still runs
        // or fails the step with a message, never hangs.
        let kb =
            fmi_export::model_description::<Plant>(&PlantConfig::new(RobotDescription::scara()))
                .variables
                .iter()
                .find(|v| v.name == "Kb[4]")
                .unwrap()
                .value_reference;
        let max = JOINT_PARAMETERS
            .iter()
            .find(|p| p.symbol == "Kb")
            .and_then(|p| p.max)
            .unwrap();
        let (mut i, refused) = instantiated();
        assert_eq!(i.set_real(&[kb], &[f64::MAX]), Status::Error);
        assert!(refused.last().contains("Kb[4]"), "{}", refused.last());
        let (mut i, log) = plant(|i, _| {
            assert_eq!(i.set_real(&[kb], &[max]), Status::Ok);
        });
        if i.do_step(0.0, 1e-3) != Status::Ok {
            assert!(!log.last().is_empty());
        }
    }

    #[test]
    fn a_voltage_far_outside_the_rating_is_named_before_the_plant_diverges() {
        // Before: fmi2OK while |dq| grew to 1e92, then "D(q) is not positive definite".
        let (mut i, log) = plant(|_, _| {});
        let v = declare(&RobotDescription::scara()).0.inputs[0];
        assert_eq!(i.set_real(&[v.at(1).0], &[1e6]), Status::Ok);
        assert_eq!(i.do_step(0.0, 1e-3), Status::Error);
        let message = log.last();
        assert!(
            message.contains("v[2] = 1000000 V") && message.contains("v_max[2]"),
            "{message}"
        );
    }

    #[test]
    fn an_unstable_integration_is_named_where_it_starts() {
        // Classic RK4 at 10 ms is unstable on the SCARA's stiff joints.
        let (mut i, log) = plant(|i, l| {
            assert_eq!(i.set_integer(&[l.integration_method.0], &[2]), Status::Ok);
            assert_eq!(i.set_real(&[l.max_internal_step.0], &[1e-2]), Status::Ok);
        });
        let layout = declare(&RobotDescription::scara()).0;
        let robot = RobotDescription::scara();
        let bound = |j: usize| {
            let m = &robot.joints[j].motor;
            STATE_FACTOR * m.gear_ratio * m.v_max / m.back_emf_constant
        };
        let mut t = 0.0;
        for _ in 0..10_000 {
            if i.do_step(t, 1e-2) != Status::Ok {
                let message = log.last();
                assert!(message.contains("non-physical state"), "{message}");
                assert!(message.contains("reduce max_internal_step"), "{message}");
                return;
            }
            t += 1e-2;
            let mut dq = [0.0; 4];
            let vrs: Vec<u32> = layout.outputs[1].refs().map(|r| r.0).collect();
            assert_eq!(i.get_real(&vrs, &mut dq), Status::Ok);
            for (j, x) in dq.iter().enumerate() {
                assert!(x.abs() <= bound(j), "dq[{}] = {x} returned with OK", j + 1);
            }
        }
        panic!("the unstable integration was not detected");
    }

    /// The model description is the table's: every per-joint parameter of every joint, with
    /// the table's name, unit, start value, rule (as min) and meaning; nothing else per joint.
    #[test]
    fn the_parameters_are_declared_from_the_table() {
        for robot in [RobotDescription::scara(), RobotDescription::puma560()] {
            let description =
                fmi_export::model_description::<Plant>(&PlantConfig::new(robot.clone()));
            let by_name: std::collections::HashMap<_, _> = description
                .variables
                .iter()
                .map(|v| (v.name.as_str(), v))
                .collect();
            let n = robot.joint_count();
            for parameter in JOINT_PARAMETERS {
                for (i, joint) in robot.joints.iter().enumerate() {
                    let name = parameter_name(parameter, i + 1);
                    let variable = by_name[name.as_str()];
                    assert_eq!(variable.causality, Causality::Parameter, "{name}");
                    let Kind::Real {
                        unit,
                        start,
                        min,
                        max,
                    } = &variable.kind
                    else {
                        panic!("{name} is not Real");
                    };
                    assert_eq!(
                        unit.as_deref(),
                        Some(parameter.unit.of(joint.kind)),
                        "{name}"
                    );
                    assert_eq!(*start, Some((parameter.get)(joint)), "{name}");
                    let bounds = parameter.bounds();
                    assert_eq!(*min, bounds.map(|b| b.0), "{name}");
                    assert_eq!(*max, bounds.map(|b| b.1), "{name}");
                    assert_eq!(*max, parameter.max.or(min.map(|_| f64::MAX)), "{name}");
                    assert!(
                        variable.description.starts_with(&parameter.meaning(i + 1)),
                        "{name}: {}",
                        variable.description
                    );
                    assert!(!variable.description.contains("SPEC"), "{name}");
                }
            }
            let parameters = description
                .variables
                .iter()
                .filter(|v| v.causality == Causality::Parameter && v.name.contains('['))
                .count();
            // Per joint: the table and the initial state q0, dq0, theta_m0, dtheta_m0, i_a0;
            // plus g[1..3].
            assert_eq!(parameters, n * (JOINT_PARAMETERS.len() + 5) + 3);
        }
    }

    #[test]
    fn description_errors_name_the_fmi_variable() {
        let robot = RobotDescription::scara();
        let error = |edit: &dyn Fn(&mut RobotDescription)| {
            let mut d = robot.clone();
            edit(&mut d);
            fmi_error(&d.validate().unwrap_err())
        };
        assert_eq!(
            error(&|d| d.joints[1].motor.joint_stiffness = -1.0),
            "K[2] (joint 2 motor.K) must be positive (got -1)"
        );
        let message = error(&|d| d.joints[0].link.inertia.xy = 10.0);
        assert!(
            message.starts_with(
                "I_xx[1], I_yy[1], I_zz[1], I_xy[1], I_xz[1], I_yz[1] (joint 1 link.inertia) is not \
                 positive semi-definite"
            ),
            "{message}"
        );
        let message = error(&|d| d.joints[3].link.com[2] = f64::NAN);
        assert_eq!(
            message,
            "com[4,3] (joint 4 link.com[3]) must be finite (got NaN)"
        );
        let message = error(&|d| d.gravity[1] = f64::INFINITY);
        assert_eq!(message, "g[2] (gravity[2]) must be finite (got inf)");

        // Through initialization: a tensor no bound can judge is refused naming its variables.
        let (layout, variables) = declare(&robot);
        let mut values = variables.start_values();
        let products = JOINT_PARAMETERS
            .iter()
            .position(|p| p.symbol == "I_xy")
            .unwrap();
        values.set_real(layout.joint_parameters[products][1], 10.0);
        let error = Plant::new(&PlantConfig::new(robot.clone()))
            .initialize(&mut values, 0.0)
            .err()
            .unwrap()
            .to_string();
        assert!(
            error.contains("I_xy[2]") && error.contains("joint 2 link.inertia"),
            "{error}"
        );
    }
}
