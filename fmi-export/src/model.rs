//! What a model supplies: its identity, its variable table, and how it initializes and steps.

use std::path::Path;

use model_description::{Causality, Initial, Kind, ScalarVariable, Variability};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::ModelError;
use crate::values::Values;

/// A co-simulation model: a plain Rust type. The FMI layer owns the variable values ([`Values`]);
/// the model owns its state (which must serialize, for `fmi2GetFMUstate` and friends) and computes
/// outputs from parameters, inputs and state.
pub trait Model: Clone + Serialize + DeserializeOwned + 'static {
    /// `modelIdentifier`: the name of the shared library and of the FMU, unless the configuration
    /// names it ([`Model::model_identifier`]). Also what the layer's handle tags are keyed by: one
    /// compiled model, whatever the name it is packaged under.
    const MODEL_IDENTIFIER: &'static str;
    /// Version of the serialized state of this model; bump it whenever the state's layout changes.
    const STATE_VERSION: u32 = 1;

    /// What fixes the interface (for instance a robot description), read from the FMU's
    /// `resources` folder, or the model's default when there is none.
    type Config: Clone + 'static;

    /// The `modelIdentifier` of the FMU this configuration is packaged as (the plant FMU is named
    /// after its robot): what the model description declares, the FMU state records and the
    /// messages name. Default: [`Model::MODEL_IDENTIFIER`].
    fn model_identifier(_config: &Self::Config) -> &str {
        Self::MODEL_IDENTIFIER
    }

    /// Reads the configuration from the `resources` folder (`None`: the importer gave none).
    fn configure(resources: Option<&Path>) -> Result<Self::Config, ModelError>;

    /// The interface: name, description, default experiment and the variable table.
    fn interface(config: &Self::Config) -> Interface;

    /// A model before initialization.
    fn new(config: &Self::Config) -> Self;

    /// Builds the state from the parameters and start values as they stand (called at
    /// `fmi2ExitInitializationMode`, and when outputs are read during initialization mode, each
    /// time on a fresh [`Model::new`]) and computes the outputs at `start_time`. Rejects
    /// parameters the model cannot work with, with a message naming them.
    fn initialize(&mut self, values: &mut Values, start_time: f64) -> Result<(), ModelError>;

    /// Recomputes the outputs at the current communication point from the state and the inputs as
    /// they are set now (direct feedthrough). Must not change the state.
    fn calculate(&mut self, values: &mut Values) -> Result<(), ModelError>;

    /// Advances the state from `time` over `step` with the inputs as set at `time`, then computes
    /// the outputs at `time + step`.
    fn do_step(&mut self, time: f64, step: f64, values: &mut Values) -> Result<(), ModelError>;

    /// Checks a model state restored from an FMU state (`fmi2SetFMUstate`,
    /// `fmi2DeSerializeFMUstate`) before it is used, by the rules the setters and
    /// [`Model::initialize`] apply: sizes that fit the variables, finite numbers, settings within
    /// their declared ranges, agreement with the instance's configuration and with the parameter
    /// values in `values`. The layer has already checked `values` themselves (finite, within the
    /// declared ranges) and that initialization accepts them. `initialized`: the state is from
    /// after `fmi2ExitInitializationMode`.
    fn check_restored(
        &self,
        _config: &Self::Config,
        _values: &Values,
        _initialized: bool,
    ) -> Result<(), ModelError> {
        Ok(())
    }

    /// Plain-text documentation for the FMU's `documentation/` folder.
    fn documentation(_config: &Self::Config) -> Option<String> {
        None
    }
}

/// The interface of a model, from which the layer writes `modelDescription.xml`.
#[derive(Debug, Clone)]
pub struct Interface {
    pub model_name: String,
    pub description: String,
    pub default_experiment: model_description::DefaultExperiment,
    pub variables: Variables,
}

/// A value reference into the Real values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RealRef(pub u32);
/// `len` consecutive Real variables `name[1]` .. `name[len]` (a per-joint vector such as `q`, or
/// a matrix stored row-major), declared by [`Variables::real_vector`] or
/// [`Variables::per_joint`]. Element `k` (0-based) is [`RealVector::at`]`(k)`; the values are
/// [`Values::vector`](crate::Values::vector).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RealVector {
    pub first: RealRef,
    pub len: usize,
}

impl RealVector {
    /// Element `k` (0-based). Panics when `k` is out of range (a bug of the model).
    pub fn at(self, k: usize) -> RealRef {
        assert!(k < self.len, "element {k} of a vector of {}", self.len);
        RealRef(self.first.0 + k as u32)
    }

    /// The `len` elements from `start` (0-based), e.g. row i of a row-major matrix.
    pub fn slice(self, start: usize, len: usize) -> RealVector {
        assert!(
            start + len <= self.len,
            "elements {start}..{} of a vector of {}",
            start + len,
            self.len
        );
        RealVector {
            first: RealRef(self.first.0 + start as u32),
            len,
        }
    }

    pub fn len(self) -> usize {
        self.len
    }

    pub fn is_empty(self) -> bool {
        self.len == 0
    }

    /// The references of the elements, in order.
    pub fn refs(self) -> impl Iterator<Item = RealRef> {
        (0..self.len as u32).map(move |k| RealRef(self.first.0 + k))
    }
}

/// A value reference into the Integer values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct IntegerRef(pub u32);
/// A value reference into the Boolean values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BooleanRef(pub u32);

/// A variable of any type, for [`Variables::initial_depends_on`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableRef {
    Real(RealRef),
    Integer(IntegerRef),
    Boolean(BooleanRef),
}

impl From<RealRef> for VariableRef {
    fn from(r: RealRef) -> Self {
        VariableRef::Real(r)
    }
}

impl From<IntegerRef> for VariableRef {
    fn from(r: IntegerRef) -> Self {
        VariableRef::Integer(r)
    }
}

impl From<BooleanRef> for VariableRef {
    fn from(r: BooleanRef) -> Self {
        VariableRef::Boolean(r)
    }
}

/// The variable table, built in order; value references are assigned per type, from 0.
#[derive(Debug, Clone, Default)]
pub struct Variables {
    pub(crate) list: Vec<ScalarVariable>,
    counts: [u32; 4],
    real_index: Vec<usize>,
    integer_index: Vec<usize>,
    boolean_index: Vec<usize>,
    arrays: Vec<model_description::fmi3::ArrayDecl>,
}

/// How a Real variable is declared.
#[derive(Debug, Clone, Copy)]
pub enum Role {
    /// A fixed parameter (set before initialization only), with its start value.
    Parameter(f64),
    /// A tunable parameter (may also be set between steps), with its start value.
    TunableParameter(f64),
    /// A continuous input, with its start value.
    Input(f64),
    /// A calculated output.
    Output,
    /// A calculated parameter (`causality="calculatedParameter"`, `variability="fixed"`,
    /// `initial="calculated"`): computed by the model from the parameters in
    /// [`Model::initialize`], readable from initialization mode on, never settable, and listed
    /// in `InitialUnknowns`.
    CalculatedParameter,
}

impl Variables {
    pub fn new() -> Self {
        Self::default()
    }

    fn push(&mut self, slot: usize, mut variable: ScalarVariable) -> u32 {
        let vr = self.counts[slot];
        self.counts[slot] += 1;
        variable.value_reference = vr;
        self.list.push(variable);
        vr
    }

    /// A Real variable with a unit (`None`: dimensionless without declared unit). An angle
    /// (`rad`, `rad/s`, `rad/s2`) is shown to a tool's user in degrees: the model description gives
    /// it the display unit `deg` (`deg/s`, `deg/s2`) from the unit alone.
    pub fn real(
        &mut self,
        name: &str,
        unit: Option<&str>,
        role: Role,
        description: &str,
    ) -> RealRef {
        self.real_bounded(name, unit, role, None, description)
    }

    /// A Real variable whose values must lie within `bounds` (declared as min and max).
    pub fn real_bounded(
        &mut self,
        name: &str,
        unit: Option<&str>,
        role: Role,
        bounds: Option<(f64, f64)>,
        description: &str,
    ) -> RealRef {
        let (causality, variability, start) = match role {
            Role::Parameter(s) => (Causality::Parameter, Variability::Fixed, Some(s)),
            Role::TunableParameter(s) => (Causality::Parameter, Variability::Tunable, Some(s)),
            Role::Input(s) => (Causality::Input, Variability::Continuous, Some(s)),
            Role::Output => (Causality::Output, Variability::Continuous, None),
            Role::CalculatedParameter => (Causality::CalculatedParameter, Variability::Fixed, None),
        };
        let initial = matches!(role, Role::CalculatedParameter).then_some(Initial::Calculated);
        let index = self.list.len();
        let vr = self.push(
            0,
            ScalarVariable {
                name: name.into(),
                value_reference: 0,
                description: description.into(),
                causality,
                variability,
                initial,
                kind: Kind::Real {
                    unit: unit.map(Into::into),
                    start,
                    min: bounds.map(|b| b.0),
                    max: bounds.map(|b| b.1),
                },
                depends_on: vec![],
                initial_depends_on: None,
            },
        );
        self.real_index.push(index);
        RealRef(vr)
    }

    /// A Real calculated parameter (`causality="calculatedParameter"`, `variability="fixed"`,
    /// `initial="calculated"`): computed by the model from the parameters in
    /// [`Model::initialize`], readable from initialization mode on, never settable, and listed
    /// in `InitialUnknowns`.
    pub fn calculated_parameter(
        &mut self,
        name: &str,
        unit: Option<&str>,
        description: &str,
    ) -> RealRef {
        self.real_bounded(name, unit, Role::CalculatedParameter, None, description)
    }

    /// Declares the vector `name[1]` .. `name[len]`: element k (0-based) with unit `unit(k)`, role
    /// `role(k)`, the same `bounds`, and `description` with every `{i}` replaced by k + 1.
    pub fn real_vector<'u>(
        &mut self,
        name: &str,
        len: usize,
        unit: impl Fn(usize) -> Option<&'u str>,
        role: impl Fn(usize) -> Role,
        bounds: Option<(f64, f64)>,
        description: &str,
    ) -> RealVector {
        assert!(len > 0, "the vector `{name}` has no elements");
        let first = RealRef(self.counts[0]);
        self.arrays.push(model_description::fmi3::ArrayDecl {
            name: name.into(),
            description: description.replace("{i}", "i"),
            first: self.list.len(),
            dimensions: vec![len],
        });
        for k in 0..len {
            let i = (k + 1).to_string();
            self.real_bounded(
                &format!("{name}[{i}]"),
                unit(k),
                role(k),
                bounds,
                &description.replace("{i}", &i),
            );
        }
        RealVector { first, len }
    }

    /// Declares the matrix `name[i,j]`, i = 1..`rows`, j = 1..`cols`, as one vector of
    /// `rows * cols` elements stored row-major (row i at `slice((i - 1) * cols, cols)`), each with
    /// `unit` and `role`, and `description` with `{i}` and `{j}` replaced by the indices.
    pub fn real_matrix(
        &mut self,
        name: &str,
        (rows, cols): (usize, usize),
        unit: Option<&str>,
        role: Role,
        description: &str,
    ) -> RealVector {
        assert!(rows > 0 && cols > 0, "the matrix `{name}` has no elements");
        let first = RealRef(self.counts[0]);
        self.arrays.push(model_description::fmi3::ArrayDecl {
            name: name.into(),
            description: description.replace("{i}", "i").replace("{j}", "j"),
            first: self.list.len(),
            dimensions: vec![rows, cols],
        });
        for i in 1..=rows {
            for j in 1..=cols {
                let text = description
                    .replace("{i}", &i.to_string())
                    .replace("{j}", &j.to_string());
                self.real(&format!("{name}[{i},{j}]"), unit, role, &text);
            }
        }
        RealVector {
            first,
            len: rows * cols,
        }
    }

    /// Declares one Real per joint, `name[1]` .. `name[n]` for the `n` joints of `joints`: joint
    /// k (0-based) with unit `unit(joints[k])` (a unit that depends on the joint's kind) and role
    /// `role(k)`; `{i}` in `description` is the joint number k + 1.
    pub fn per_joint<'u, K: Copy>(
        &mut self,
        name: &str,
        joints: &[K],
        unit: impl Fn(K) -> Option<&'u str>,
        role: impl Fn(usize) -> Role,
        description: &str,
    ) -> RealVector {
        self.real_vector(
            name,
            joints.len(),
            |k| unit(joints[k]),
            role,
            None,
            description,
        )
    }

    /// A fixed Integer parameter.
    pub fn integer_parameter(
        &mut self,
        name: &str,
        start: i32,
        bounds: (i32, i32),
        description: &str,
    ) -> IntegerRef {
        let index = self.list.len();
        let vr = self.push(
            1,
            ScalarVariable {
                name: name.into(),
                value_reference: 0,
                description: description.into(),
                causality: Causality::Parameter,
                variability: Variability::Fixed,
                initial: None,
                kind: Kind::Integer {
                    start: Some(start),
                    min: Some(bounds.0),
                    max: Some(bounds.1),
                },
                depends_on: vec![],
                initial_depends_on: None,
            },
        );
        self.integer_index.push(index);
        IntegerRef(vr)
    }

    /// A fixed Boolean parameter.
    pub fn boolean_parameter(&mut self, name: &str, start: bool, description: &str) -> BooleanRef {
        let index = self.list.len();
        let vr = self.push(
            2,
            ScalarVariable {
                name: name.into(),
                value_reference: 0,
                description: description.into(),
                causality: Causality::Parameter,
                variability: Variability::Fixed,
                initial: None,
                kind: Kind::Boolean { start: Some(start) },
                depends_on: vec![],
                initial_depends_on: None,
            },
        );
        self.boolean_index.push(index);
        BooleanRef(vr)
    }

    /// Declares that element k of `output` depends directly on element k of each of `inputs`, for
    /// every k (a decentralized per-joint dependency).
    pub fn depends_elementwise(&mut self, output: RealVector, inputs: &[RealVector]) {
        for k in 0..output.len {
            let own: Vec<RealRef> = inputs.iter().map(|input| input.at(k)).collect();
            self.depends_on(output.at(k), &own);
        }
    }

    /// [`initial_depends_on`](Self::initial_depends_on) element by element: element k of
    /// `unknown` is computed at initialization from element k of each of `own` and from all of
    /// `shared`.
    pub fn initial_depends_elementwise(
        &mut self,
        unknown: RealVector,
        own: &[RealVector],
        shared: &[VariableRef],
    ) {
        for k in 0..unknown.len {
            let mut knowns: Vec<VariableRef> = own.iter().map(|v| v.at(k).into()).collect();
            knowns.extend_from_slice(shared);
            self.initial_depends_on(unknown.at(k), &knowns);
        }
    }

    /// Declares that `output` depends directly on `inputs` at a communication point.
    pub fn depends_on(&mut self, output: RealRef, inputs: &[RealRef]) {
        let dependencies: Vec<usize> = inputs
            .iter()
            .map(|i| self.real_index[i.0 as usize])
            .collect();
        let variable = &mut self.list[self.real_index[output.0 as usize]];
        variable.depends_on.extend(dependencies);
        variable.depends_on.sort_unstable();
        variable.depends_on.dedup();
    }

    /// Declares what `unknown` (an output or calculated parameter, computed at initialization) is
    /// computed from: the parameters and inputs whose start values determine it; `&[]` for
    /// none. Written as the `dependencies` of its `InitialUnknowns` entry (undeclared, FMI reads
    /// "depends on every known, inputs included"). Each call adds to the list.
    pub fn initial_depends_on(&mut self, unknown: RealRef, knowns: &[VariableRef]) {
        let dependencies: Vec<usize> = knowns
            .iter()
            .map(|known| match *known {
                VariableRef::Real(r) => self.real_index[r.0 as usize],
                VariableRef::Integer(r) => self.integer_index[r.0 as usize],
                VariableRef::Boolean(r) => self.boolean_index[r.0 as usize],
            })
            .collect();
        let variable = &mut self.list[self.real_index[unknown.0 as usize]];
        let list = variable.initial_depends_on.get_or_insert_with(Vec::new);
        list.extend(dependencies);
        list.sort_unstable();
        list.dedup();
    }

    /// All variables, in declaration order.
    pub fn list(&self) -> &[ScalarVariable] {
        &self.list
    }

    /// The vectors and matrices declared with [`real_vector`](Self::real_vector),
    /// [`per_joint`](Self::per_joint) and [`real_matrix`](Self::real_matrix), which FMI 3.0
    /// describes as array variables (FMI 2.0 as their scalar elements).
    pub fn arrays(&self) -> &[model_description::fmi3::ArrayDecl] {
        &self.arrays
    }

    pub(crate) fn real_variable(&self, vr: u32) -> Option<&ScalarVariable> {
        self.real_index.get(vr as usize).map(|&i| &self.list[i])
    }

    pub(crate) fn integer_variable(&self, vr: u32) -> Option<&ScalarVariable> {
        self.integer_index.get(vr as usize).map(|&i| &self.list[i])
    }

    pub(crate) fn boolean_variable(&self, vr: u32) -> Option<&ScalarVariable> {
        self.boolean_index.get(vr as usize).map(|&i| &self.list[i])
    }

    /// The start values of every variable (0 / false where a variable has none).
    pub fn start_values(&self) -> Values {
        let real = self.real_index.iter().map(|&i| match &self.list[i].kind {
            Kind::Real { start, .. } => start.unwrap_or(0.0),
            _ => unreachable!("real_index holds Real variables"),
        });
        let integer = self
            .integer_index
            .iter()
            .map(|&i| match &self.list[i].kind {
                Kind::Integer { start, .. } => start.unwrap_or(0),
                _ => unreachable!("integer_index holds Integer variables"),
            });
        let boolean = self
            .boolean_index
            .iter()
            .map(|&i| match &self.list[i].kind {
                Kind::Boolean { start } => start.unwrap_or(false),
                _ => unreachable!("boolean_index holds Boolean variables"),
            });
        Values {
            real: real.collect(),
            integer: integer.collect(),
            boolean: boolean.collect(),
        }
    }
}

/// Where a variable may be set, by FMI 2.0's rules (§4.2.4, the table of allowed calls).
pub(crate) fn settable(variable: &ScalarVariable, initialized: bool) -> Result<(), &'static str> {
    match (variable.causality, variable.variability) {
        (Causality::Input, _) => Ok(()),
        (Causality::Parameter, Variability::Tunable) => Ok(()),
        (Causality::Parameter, _) if !initialized => Ok(()),
        (Causality::Parameter, _) => {
            Err("is a fixed parameter and cannot be set after initialization")
        }
        (Causality::Output, _) => Err("is an output and cannot be set"),
        _ if variable.initial == Some(Initial::Exact) && !initialized => Ok(()),
        _ => Err("cannot be set"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calculated_parameters_are_initial_unknowns_and_cannot_be_set() {
        let mut v = Variables::new();
        let k = v.real("k", None, Role::Parameter(2.0), "a parameter");
        let p = v.calculated_parameter("p", Some("s"), "computed from k");
        assert_eq!((k, p), (RealRef(0), RealRef(1)));
        let variable = v.real_variable(p.0).unwrap();
        assert_eq!(variable.causality, Causality::CalculatedParameter);
        assert_eq!(variable.effective_initial(), Some(Initial::Calculated));
        assert!(settable(variable, false).is_err());
        assert!(settable(variable, true).is_err());
        let description = model_description::ModelDescription {
            variables: v.list().to_vec(),
            ..crate::model_description::<crate::test_model::Integrator>(&())
        };
        description.check().unwrap();
        assert_eq!(description.initial_unknowns().collect::<Vec<_>>(), vec![1]);
        assert_eq!(v.start_values().reals(k, 2), &[2.0, 0.0]);
    }

    #[test]
    fn initial_dependencies_are_declared_across_types() {
        let mut v = Variables::new();
        let k = v.real("k", None, Role::Parameter(2.0), "a parameter");
        let n = v.integer_parameter("n", 3, (1, 9), "a count");
        let on = v.boolean_parameter("on", true, "a switch");
        let u = v.real("u", None, Role::Input(0.0), "an input");
        let p = v.calculated_parameter("p", None, "computed from k and n");
        let y = v.real("y", None, Role::Output, "computed from u and on");
        let z = v.real("z", None, Role::Output, "a constant zero");
        v.initial_depends_on(p, &[n.into(), k.into()]);
        v.initial_depends_on(y, &[u.into()]);
        v.initial_depends_on(y, &[on.into(), u.into()]);
        v.initial_depends_on(z, &[]);
        let list = v.list();
        // indices into the table: k 0, n 1, on 2, u 3
        assert_eq!(list[4].initial_depends_on, Some(vec![0, 1]));
        assert_eq!(list[5].initial_depends_on, Some(vec![2, 3]));
        assert_eq!(list[6].initial_depends_on, Some(vec![]));
        assert_eq!(list[0].initial_depends_on, None);
        let description = model_description::ModelDescription {
            variables: list.to_vec(),
            ..crate::model_description::<crate::test_model::Integrator>(&())
        };
        let xml = description.to_xml().unwrap();
        for unknown in [
            r#"<Unknown index="5" dependencies="1 2"/>"#,
            r#"<Unknown index="6" dependencies="3 4"/>"#,
            r#"<Unknown index="7" dependencies=""/>"#,
        ] {
            assert!(xml.contains(unknown), "{unknown} missing in {xml}");
        }
    }

    #[test]
    fn angles_declared_in_radians_are_displayed_in_degrees() {
        let mut v = Variables::new();
        v.per_joint(
            "q",
            &["rad", "m"],
            Some,
            |_| Role::Output,
            "position of joint {i}",
        );
        v.real("w", Some("rad/s"), Role::Input(0.0), "an angular velocity");
        v.real("k", Some("N.m/rad"), Role::Parameter(1.0), "a stiffness");
        let description = model_description::ModelDescription {
            variables: v.list().to_vec(),
            ..crate::model_description::<crate::test_model::Integrator>(&())
        };
        let xml = description.to_xml().unwrap();
        for expected in [
            r#"<Real unit="rad" displayUnit="deg"/>"#,
            r#"<Real unit="m"/>"#,
            r#"<Real unit="rad/s" displayUnit="deg/s" start="0"/>"#,
            r#"<Real unit="N.m/rad" start="1"/>"#,
            r#"<DisplayUnit name="deg" factor="57.29577951308232"/>"#,
            r#"<DisplayUnit name="deg/s" factor="57.29577951308232"/>"#,
        ] {
            assert!(xml.contains(expected), "{expected} missing in {xml}");
        }
    }

    #[test]
    fn vectors_and_matrices_are_consecutive_with_their_names_and_dependencies() {
        let mut v = Variables::new();
        let kinds = ["rad", "m", "rad"];
        let u = v.per_joint(
            "u",
            &kinds,
            Some,
            |k| Role::Input(k as f64),
            "input u of joint {i}",
        );
        let m = v.real_matrix("m", (2, 3), None, Role::Parameter(0.5), "entry ({i}, {j})");
        let y = v.per_joint(
            "y",
            &kinds,
            Some,
            |_| Role::Output,
            "y of joint {i} [eq. 1]",
        );
        v.depends_elementwise(y, &[u]);
        assert_eq!(
            (u.first, u.len, m.first, m.len, y.first),
            (RealRef(0), 3, RealRef(3), 6, RealRef(9))
        );
        let list = v.list();
        assert_eq!(list[1].name, "u[2]");
        assert_eq!(list[1].description, "input u of joint 2");
        assert!(
            matches!(&list[1].kind, Kind::Real { unit: Some(unit), start: Some(s), .. } if unit == "m" && *s == 1.0)
        );
        assert_eq!(list[3 + 5].name, "m[2,3]");
        assert_eq!(list[3 + 5].description, "entry (2, 3)");
        assert_eq!(m.slice(3, 3).at(0), RealRef(6));
        assert_eq!(list[10].description, "y of joint 2 [eq. 1]");
        assert_eq!(list[10].depends_on, vec![1]);
        assert_eq!(
            y.refs().collect::<Vec<_>>(),
            vec![RealRef(9), RealRef(10), RealRef(11)]
        );
        let values = v.start_values();
        assert_eq!(values.vector(u), &[0.0, 1.0, 2.0]);
        assert_eq!(values.vector(m.slice(3, 3)), &[0.5; 3]);
    }

    #[test]
    #[should_panic(expected = "element 3 of a vector of 3")]
    fn an_element_beyond_the_vector_is_a_bug() {
        let mut v = Variables::new();
        v.per_joint("u", &[(); 3], |_| None, |_| Role::Output, "u")
            .at(3);
    }
}
