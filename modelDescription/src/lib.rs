//! FMI 2.0 `modelDescription.xml` for co-simulation FMUs.
//!
//! A model states its interface once, as a [`ModelDescription`] built from the same variable table
//! its binary uses; this crate derives everything an importer checks from that one table:
//! - `ModelStructure` (`Outputs` with their direct dependencies, `InitialUnknowns`) is derived from
//!   the variables' causality, initial and `depends_on`, never written by hand;
//! - `UnitDefinitions` come from the units the variables use (each mapped to SI base units, angles
//!   with a `deg` display unit that each angle-valued variable names as its `displayUnit`);
//! - the GUID is a UUID v5 of the description's own content, so a changed interface changes it.
//!
//! The XML itself is written by quick-xml's serde serializer from the types in [`xml`].
#![forbid(unsafe_code)]

pub mod fmi3;
mod units;
pub mod xml;

pub use units::{BaseUnit, DisplayUnit, base_unit, display_unit};

/// Errors in a description that would give an invalid `modelDescription.xml`.
#[non_exhaustive]
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    #[error("variable `{name}`: {problem}")]
    Variable { name: String, problem: String },
    #[error("two variables are named `{name}`")]
    DuplicateName { name: String },
    #[error(
        "variables `{first}` and `{second}` share the {kind} value reference {value_reference}"
    )]
    DuplicateValueReference {
        first: String,
        second: String,
        kind: &'static str,
        value_reference: u32,
    },
    #[error("variable `{name}` uses the unit `{unit}`, which has no SI definition in this crate")]
    UnknownUnit { name: String, unit: String },
    #[error("writing the XML failed: {0}")]
    Xml(String),
}

/// `causality` of a scalar variable (FMI 2.0 §2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

/// `variability` of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// `initial` of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// The type of a scalar variable with its start value (`None` where FMI forbids one).
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    Real {
        unit: Option<String>,
        start: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
    },
    Integer {
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
    String {
        start: Option<String>,
    },
}

impl Kind {
    /// The name of the value-reference namespace (FMI 2.0 value references are unique per type).
    pub fn type_name(&self) -> &'static str {
        match self {
            Kind::Real { .. } => "Real",
            Kind::Integer { .. } => "Integer",
            Kind::Boolean { .. } => "Boolean",
            Kind::String { .. } => "String",
        }
    }

    fn has_start(&self) -> bool {
        match self {
            Kind::Real { start, .. } => start.is_some(),
            Kind::Integer { start, .. } => start.is_some(),
            Kind::Boolean { start } => start.is_some(),
            Kind::String { start } => start.is_some(),
        }
    }
}

/// One scalar variable of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` lets FMI's default for the causality/variability combination apply.
    pub initial: Option<Initial>,
    pub kind: Kind,
    /// For outputs: the indices (0-based, into [`ModelDescription::variables`]) of the inputs this
    /// output depends on directly at a communication point (direct feedthrough). Empty: none.
    pub depends_on: Vec<usize>,
    /// For initial unknowns (see [`ModelDescription::initial_unknowns`]): the indices of the
    /// knowns at initialization this value is computed from — inputs and variables with an
    /// `exact` or `approx` start value, i.e. parameters (FMI 2.0 §2.2.8). `Some(vec![])`: from
    /// none (a constant); `None`: undeclared, which FMI reads as "depends on every known".
    pub initial_depends_on: Option<Vec<usize>>,
}

impl ScalarVariable {
    /// The effective `initial`, with FMI 2.0's defaults (table in §2.2.7).
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        match (self.causality, self.variability) {
            (Causality::Parameter, _) => Some(Initial::Exact),
            (Causality::CalculatedParameter, _) => Some(Initial::Calculated),
            (Causality::Output | Causality::Local, Variability::Constant) => Some(Initial::Exact),
            (Causality::Output | Causality::Local, _) => Some(Initial::Calculated),
            (Causality::Input | Causality::Independent, _) => None,
        }
    }
}

/// Capability flags of the `CoSimulation` element; only what is true is declared.
#[derive(Debug, Clone, PartialEq)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub can_handle_variable_communication_step_size: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
}

/// `DefaultExperiment`.
#[derive(Debug, Clone, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: Option<f64>,
    pub step_size: f64,
}

impl DefaultExperiment {
    /// The paper's experiment (docs/MODEL.md §5): 0 to 15 s at the 1 ms sampling period.
    pub const PAPER: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: 15.0,
        tolerance: None,
        step_size: 1e-3,
    };
}

/// A logging category the FMU understands.
#[derive(Debug, Clone, PartialEq)]
pub struct LogCategory {
    pub name: String,
    pub description: String,
}

/// The whole interface of one co-simulation FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub model_name: String,
    pub description: String,
    pub author: String,
    pub version: String,
    /// FMI 2.0 `copyright`, e.g. "Copyright (c) 2026 NAME".
    pub copyright: String,
    /// FMI 2.0 `license`: the SPDX expression of the model's licence.
    pub license: String,
    pub generation_tool: String,
    pub co_simulation: CoSimulation,
    pub log_categories: Vec<LogCategory>,
    pub default_experiment: DefaultExperiment,
    pub variables: Vec<ScalarVariable>,
}

/// Namespace of the content-derived GUIDs (a fixed, random UUID of this project).
pub(crate) const GUID_NAMESPACE: uuid::Uuid = uuid::uuid!("4c1d6a52-9f0e-4f6b-9a57-1f3c2b7d8e10");

impl ModelDescription {
    /// Checks the rules of FMI 2.0 §2.2.7 that a generated description can break.
    pub fn check(&self) -> Result<(), Error> {
        let mut names = std::collections::HashSet::new();
        let mut references = std::collections::HashMap::new();
        for (index, variable) in self.variables.iter().enumerate() {
            let bad = |problem: &str| Error::Variable {
                name: variable.name.clone(),
                problem: problem.to_owned(),
            };
            if !names.insert(variable.name.as_str()) {
                return Err(Error::DuplicateName {
                    name: variable.name.clone(),
                });
            }
            let key = (variable.kind.type_name(), variable.value_reference);
            if let Some(first) = references.insert(key, index) {
                return Err(Error::DuplicateValueReference {
                    first: self.variables[first].name.clone(),
                    second: variable.name.clone(),
                    kind: key.0,
                    value_reference: key.1,
                });
            }
            if variable.description.is_empty() {
                return Err(bad("has no description"));
            }
            let initial = variable.effective_initial();
            match variable.causality {
                Causality::Input if variable.initial.is_some() => {
                    return Err(bad("an input must not declare `initial`"));
                }
                Causality::Parameter
                    if !matches!(
                        variable.variability,
                        Variability::Fixed | Variability::Tunable
                    ) =>
                {
                    return Err(bad("a parameter must be fixed or tunable"));
                }
                Causality::Parameter if initial != Some(Initial::Exact) => {
                    return Err(bad("a parameter must have initial=\"exact\""));
                }
                _ => {}
            }
            let needs_start = matches!(variable.causality, Causality::Input)
                || matches!(initial, Some(Initial::Exact | Initial::Approx));
            let forbids_start = matches!(initial, Some(Initial::Calculated));
            if needs_start && !variable.kind.has_start() {
                return Err(bad("needs a start value"));
            }
            if forbids_start && variable.kind.has_start() {
                return Err(bad("is calculated and must not have a start value"));
            }
            if variable.variability == Variability::Continuous
                && !matches!(variable.kind, Kind::Real { .. })
            {
                return Err(bad("only Real variables can be continuous"));
            }
            if !variable.depends_on.is_empty() && variable.causality != Causality::Output {
                return Err(bad("only outputs declare direct dependencies"));
            }
            for &dependency in &variable.depends_on {
                match self.variables.get(dependency) {
                    Some(input) if input.causality == Causality::Input => {}
                    _ => return Err(bad("depends on something that is not an input")),
                }
            }
            if let Some(knowns) = &variable.initial_depends_on {
                if !self.is_initial_unknown(variable) {
                    return Err(bad(
                        "only initial unknowns declare dependencies at initialization",
                    ));
                }
                for &known in knowns {
                    match self.variables.get(known) {
                        Some(k)
                            if k.causality == Causality::Input
                                || (k.causality != Causality::Independent
                                    && matches!(
                                        k.effective_initial(),
                                        Some(Initial::Exact | Initial::Approx)
                                    )) => {}
                        _ => {
                            return Err(bad(
                                "depends at initialization on something that is neither an input nor a start value",
                            ));
                        }
                    }
                }
            }
            if let Kind::Real {
                unit: Some(unit), ..
            } = &variable.kind
                && base_unit(unit).is_none()
            {
                return Err(Error::UnknownUnit {
                    name: variable.name.clone(),
                    unit: unit.clone(),
                });
            }
        }
        Ok(())
    }

    /// The GUID: a UUID v5 of the description written with an empty GUID, in braces.
    pub fn guid(&self) -> Result<String, Error> {
        let content = xml::write(self, "")?;
        let uuid = uuid::Uuid::new_v5(&GUID_NAMESPACE, content.as_bytes());
        Ok(format!("{{{uuid}}}"))
    }

    /// The complete `modelDescription.xml`, after [`check`](Self::check).
    pub fn to_xml(&self) -> Result<String, Error> {
        self.check()?;
        xml::write(self, &self.guid()?)
    }

    /// Indices of the outputs (for `ModelStructure/Outputs`), in variable order.
    pub fn outputs(&self) -> impl Iterator<Item = usize> + '_ {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Output)
            .map(|(i, _)| i)
    }

    /// Indices of the initial unknowns: outputs and calculated parameters whose initial is
    /// `calculated` or `approx` (FMI 2.0 §2.2.8; co-simulation FMUs have no states).
    pub fn initial_unknowns(&self) -> impl Iterator<Item = usize> + '_ {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| self.is_initial_unknown(v))
            .map(|(i, _)| i)
    }

    fn is_initial_unknown(&self, variable: &ScalarVariable) -> bool {
        matches!(
            variable.causality,
            Causality::Output | Causality::CalculatedParameter
        ) && matches!(
            variable.effective_initial(),
            Some(Initial::Calculated | Initial::Approx)
        )
    }
}

#[cfg(test)]
mod tests;
