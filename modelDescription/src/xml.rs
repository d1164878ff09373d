//! The XML form of `modelDescription.xml` as serde types, and the writer (quick-xml).
//!
//! Attribute fields are prefixed `@` (quick-xml's convention); the element order of each struct is
//! the order FMI 2.0's schema requires.

use serde::{Deserialize, Serialize};

use crate::{Causality, Error, Initial, Kind, ModelDescription, Variability};

#[derive(Debug, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct FmiModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
    #[serde(rename = "@description")]
    pub description: String,
    #[serde(rename = "@author")]
    pub author: String,
    #[serde(rename = "@version")]
    pub version: String,
    #[serde(rename = "@copyright", default)]
    pub copyright: String,
    #[serde(rename = "@license", default)]
    pub license: String,
    #[serde(rename = "@generationTool")]
    pub generation_tool: String,
    #[serde(rename = "@variableNamingConvention")]
    pub variable_naming_convention: String,
    #[serde(rename = "@numberOfEventIndicators")]
    pub number_of_event_indicators: u32,
    #[serde(rename = "CoSimulation")]
    pub co_simulation: CoSimulationXml,
    #[serde(rename = "UnitDefinitions", skip_serializing_if = "Option::is_none")]
    pub unit_definitions: Option<UnitDefinitions>,
    #[serde(rename = "LogCategories")]
    pub log_categories: LogCategories,
    #[serde(rename = "DefaultExperiment")]
    pub default_experiment: DefaultExperimentXml,
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct CoSimulationXml {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool")]
    pub needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    pub can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@canInterpolateInputs")]
    pub can_interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    pub max_output_derivative_order: u32,
    #[serde(rename = "@canRunAsynchronuously")]
    pub can_run_asynchronuously: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    pub can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    pub can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    pub can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    pub provides_directional_derivative: bool,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct UnitDefinitions {
    #[serde(rename = "Unit")]
    pub units: Vec<UnitXml>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct UnitXml {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnitXml>,
    #[serde(rename = "DisplayUnit", skip_serializing_if = "Option::is_none")]
    pub display_unit: Option<DisplayUnitXml>,
}

/// `value in the display unit = factor * value in the unit`.
#[derive(Debug, Serialize, Deserialize)]
pub struct DisplayUnitXml {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@factor")]
    pub factor: String,
}

/// Exponents, each omitted where zero.
#[derive(Debug, Serialize, Deserialize)]
pub struct BaseUnitXml {
    #[serde(rename = "@kg", skip_serializing_if = "Option::is_none")]
    pub kg: Option<i32>,
    #[serde(rename = "@m", skip_serializing_if = "Option::is_none")]
    pub m: Option<i32>,
    #[serde(rename = "@s", skip_serializing_if = "Option::is_none")]
    pub s: Option<i32>,
    #[serde(rename = "@A", skip_serializing_if = "Option::is_none")]
    pub a: Option<i32>,
    #[serde(rename = "@K", skip_serializing_if = "Option::is_none")]
    pub k: Option<i32>,
    #[serde(rename = "@mol", skip_serializing_if = "Option::is_none")]
    pub mol: Option<i32>,
    #[serde(rename = "@cd", skip_serializing_if = "Option::is_none")]
    pub cd: Option<i32>,
    #[serde(rename = "@rad", skip_serializing_if = "Option::is_none")]
    pub rad: Option<i32>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct LogCategories {
    #[serde(rename = "Category")]
    pub categories: Vec<CategoryXml>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct CategoryXml {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@description")]
    pub description: String,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct DefaultExperimentXml {
    #[serde(rename = "@startTime")]
    pub start_time: String,
    #[serde(rename = "@stopTime")]
    pub stop_time: String,
    #[serde(rename = "@tolerance", skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<String>,
    #[serde(rename = "@stepSize")]
    pub step_size: String,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariableXml>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct ScalarVariableXml {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(rename = "@description")]
    pub description: String,
    #[serde(rename = "@causality")]
    pub causality: String,
    #[serde(rename = "@variability")]
    pub variability: String,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    pub initial: Option<String>,
    #[serde(rename = "$value")]
    pub kind: KindXml,
}

#[derive(Debug, Serialize, Deserialize)]
pub enum KindXml {
    Real(RealXml),
    Integer(IntegerXml),
    Boolean(StartXml<bool>),
    String(StartXml<String>),
}

#[derive(Debug, Serialize, Deserialize)]
pub struct RealXml {
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(rename = "@displayUnit", skip_serializing_if = "Option::is_none")]
    pub display_unit: Option<String>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    pub min: Option<String>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    pub max: Option<String>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct IntegerXml {
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct StartXml<T> {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    pub start: Option<T>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct ModelStructure {
    #[serde(rename = "Outputs", skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Unknowns>,
    #[serde(rename = "InitialUnknowns", skip_serializing_if = "Option::is_none")]
    pub initial_unknowns: Option<Unknowns>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Unknowns {
    #[serde(rename = "Unknown")]
    pub unknowns: Vec<UnknownXml>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct UnknownXml {
    /// 1-based index into `ModelVariables`.
    #[serde(rename = "@index")]
    pub index: usize,
    /// Space-separated 1-based indices; absent means "depends on everything".
    #[serde(rename = "@dependencies", skip_serializing_if = "Option::is_none")]
    pub dependencies: Option<String>,
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

fn variability(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn initial(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

/// A Real as XML text: the shortest decimal that reads back to the same `f64`, in plain notation
/// for moderate magnitudes and in exponent notation otherwise (`1e-300`, not 300 zeros).
pub fn number(x: f64) -> String {
    let magnitude = x.abs();
    if magnitude == 0.0 || (1e-5..1e15).contains(&magnitude) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn nonzero(x: i32) -> Option<i32> {
    (x != 0).then_some(x)
}

fn unit_definitions(description: &ModelDescription) -> Option<UnitDefinitions> {
    let mut names: Vec<&str> = description
        .variables
        .iter()
        .filter_map(|v| match &v.kind {
            Kind::Real { unit: Some(u), .. } => Some(u.as_str()),
            _ => None,
        })
        .collect();
    names.sort_unstable();
    names.dedup();
    let units: Vec<UnitXml> = names
        .into_iter()
        .map(|name| {
            let base = crate::base_unit(name).unwrap_or_default();
            let dimensionless = base == crate::BaseUnit::default();
            UnitXml {
                name: name.to_owned(),
                base_unit: (!dimensionless).then_some(BaseUnitXml {
                    kg: nonzero(base.kg),
                    m: nonzero(base.m),
                    s: nonzero(base.s),
                    a: nonzero(base.a),
                    k: nonzero(base.k),
                    mol: nonzero(base.mol),
                    cd: nonzero(base.cd),
                    rad: nonzero(base.rad),
                }),
                display_unit: crate::display_unit(name).map(|d| DisplayUnitXml {
                    name: d.name,
                    factor: number(d.factor),
                }),
            }
        })
        .collect();
    (!units.is_empty()).then_some(UnitDefinitions { units })
}

/// Which dependencies an `Unknown` lists.
#[derive(Clone, Copy)]
enum Dependencies {
    /// Direct feedthrough at a communication point (`Outputs`).
    Direct,
    /// From the knowns at initialization (`InitialUnknowns`).
    Initial,
}

fn unknowns(
    description: &ModelDescription,
    indices: impl Iterator<Item = usize>,
    which: Dependencies,
) -> Option<Unknowns> {
    let list = |deps: &[usize]| {
        deps.iter()
            .map(|d| (d + 1).to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    let unknowns: Vec<UnknownXml> = indices
        .map(|index| {
            let variable = &description.variables[index];
            UnknownXml {
                index: index + 1,
                dependencies: match which {
                    Dependencies::Direct => Some(list(&variable.depends_on)),
                    Dependencies::Initial => variable.initial_depends_on.as_deref().map(list),
                },
            }
        })
        .collect();
    (!unknowns.is_empty()).then_some(Unknowns { unknowns })
}

/// Converts the description into its XML types, with the given GUID.
pub fn to_xml_types(description: &ModelDescription, guid: &str) -> FmiModelDescription {
    let cs = &description.co_simulation;
    FmiModelDescription {
        fmi_version: "2.0".into(),
        model_name: description.model_name.clone(),
        guid: guid.into(),
        description: description.description.clone(),
        author: description.author.clone(),
        version: description.version.clone(),
        copyright: description.copyright.clone(),
        license: description.license.clone(),
        generation_tool: description.generation_tool.clone(),
        variable_naming_convention: "structured".into(),
        number_of_event_indicators: 0,
        co_simulation: CoSimulationXml {
            model_identifier: cs.model_identifier.clone(),
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
            can_serialize_fmu_state: cs.can_serialize_fmu_state,
            provides_directional_derivative: false,
        },
        unit_definitions: unit_definitions(description),
        log_categories: LogCategories {
            categories: description
                .log_categories
                .iter()
                .map(|c| CategoryXml {
                    name: c.name.clone(),
                    description: c.description.clone(),
                })
                .collect(),
        },
        default_experiment: DefaultExperimentXml {
            start_time: number(description.default_experiment.start_time),
            stop_time: number(description.default_experiment.stop_time),
            tolerance: description.default_experiment.tolerance.map(number),
            step_size: number(description.default_experiment.step_size),
        },
        model_variables: ModelVariables {
            variables: description
                .variables
                .iter()
                .map(|v| ScalarVariableXml {
                    name: v.name.clone(),
                    value_reference: v.value_reference,
                    description: v.description.clone(),
                    causality: causality(v.causality).into(),
                    variability: variability(v.variability).into(),
                    initial: v.initial.map(|i| initial(i).into()),
                    kind: match &v.kind {
                        Kind::Real {
                            unit,
                            start,
                            min,
                            max,
                        } => KindXml::Real(RealXml {
                            unit: unit.clone(),
                            display_unit: unit
                                .as_deref()
                                .and_then(crate::display_unit)
                                .map(|d| d.name),
                            min: min.map(number),
                            max: max.map(number),
                            start: start.map(number),
                        }),
                        Kind::Integer { start, min, max } => KindXml::Integer(IntegerXml {
                            min: *min,
                            max: *max,
                            start: *start,
                        }),
                        Kind::Boolean { start } => KindXml::Boolean(StartXml { start: *start }),
                        Kind::String { start } => KindXml::String(StartXml {
                            start: start.clone(),
                        }),
                    },
                })
                .collect(),
        },
        model_structure: ModelStructure {
            outputs: unknowns(description, description.outputs(), Dependencies::Direct),
            initial_unknowns: unknowns(
                description,
                description.initial_unknowns(),
                Dependencies::Initial,
            ),
        },
    }
}

/// Writes the description as XML with the given GUID (no check; see `ModelDescription::to_xml`).
pub fn write(description: &ModelDescription, guid: &str) -> Result<String, Error> {
    let types = to_xml_types(description, guid);
    let mut body = String::new();
    let mut serializer = quick_xml::se::Serializer::new(&mut body);
    serializer.indent(' ', 2);
    types
        .serialize(serializer)
        .map_err(|e| Error::Xml(e.to_string()))?;
    Ok(format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n"
    ))
}

/// Parses a `modelDescription.xml` back into the XML types (for checks and tests).
pub fn parse(text: &str) -> Result<FmiModelDescription, Error> {
    quick_xml::de::from_str(text).map_err(|e| Error::Xml(e.to_string()))
}
