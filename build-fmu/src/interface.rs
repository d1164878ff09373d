//! The part of an FMU's `modelDescription.xml` a system structure needs: the model identifier,
//! every variable's name, causality and type, and the default experiment.
//!
//! Read leniently (serde via quick-xml, unknown attributes and elements ignored), so that it reads
//! any FMI 2.0 description, not only the ones this workspace writes.

use serde::Deserialize;

/// Why a model description could not be read.
#[non_exhaustive]
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    #[error("not an FMI 2.0 model description: {0}")]
    Xml(String),
    #[error("fmiVersion is `{0}`, not 2.0")]
    FmiVersion(String),
    #[error("model `{0}` has no CoSimulation interface")]
    NotCoSimulation(String),
    #[error("DefaultExperiment attribute {attribute} = `{value}` is not a number")]
    Number {
        attribute: &'static str,
        value: String,
    },
}

/// FMI 2.0 causality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    /// parameter, calculatedParameter, local, independent: never connected.
    Other,
}

/// FMI 2.0 type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VariableType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

/// One `ScalarVariable`.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub causality: Causality,
    pub variable_type: VariableType,
}

/// `DefaultExperiment` (absent attributes: `None`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Experiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub step_size: Option<f64>,
}

/// The interface of one co-simulation FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Interface {
    pub model_identifier: String,
    /// In model-description order.
    pub variables: Vec<Variable>,
    pub default_experiment: Option<Experiment>,
}

impl Interface {
    /// Reads the text of a `modelDescription.xml`.
    pub fn parse(xml: &str) -> Result<Self, Error> {
        let description: ModelDescriptionXml =
            quick_xml::de::from_str(xml).map_err(|e| Error::Xml(e.to_string()))?;
        if description.fmi_version != "2.0" {
            return Err(Error::FmiVersion(description.fmi_version));
        }
        let co_simulation = description
            .co_simulation
            .ok_or_else(|| Error::NotCoSimulation(description.model_name.clone()))?;
        let variables = description
            .model_variables
            .variables
            .into_iter()
            .filter_map(|v| {
                let variable_type = if v.real.is_some() {
                    VariableType::Real
                } else if v.integer.is_some() {
                    VariableType::Integer
                } else if v.boolean.is_some() {
                    VariableType::Boolean
                } else if v.string.is_some() {
                    VariableType::String
                } else if v.enumeration.is_some() {
                    VariableType::Enumeration
                } else {
                    return None; // no type element: invalid FMI, and nothing to connect
                };
                let causality = match v.causality.as_deref() {
                    Some("input") => Causality::Input,
                    Some("output") => Causality::Output,
                    _ => Causality::Other,
                };
                Some(Variable {
                    name: v.name,
                    causality,
                    variable_type,
                })
            })
            .collect();
        let default_experiment = description
            .default_experiment
            .map(|e| -> Result<Experiment, Error> {
                Ok(Experiment {
                    start_time: number("startTime", e.start_time)?,
                    stop_time: number("stopTime", e.stop_time)?,
                    step_size: number("stepSize", e.step_size)?,
                })
            })
            .transpose()?;
        Ok(Self {
            model_identifier: co_simulation.model_identifier,
            variables,
            default_experiment,
        })
    }

    /// The variable called `name`, if any.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Real variables of the given causality, in model-description order.
    pub fn real(&self, causality: Causality) -> impl Iterator<Item = &Variable> + '_ {
        self.variables
            .iter()
            .filter(move |v| v.causality == causality && v.variable_type == VariableType::Real)
    }
}

fn number(attribute: &'static str, text: Option<String>) -> Result<Option<f64>, Error> {
    text.map(|value| {
        value
            .trim()
            .parse::<f64>()
            .map_err(|_| Error::Number { attribute, value })
    })
    .transpose()
}

// ---- the XML, as far as it is read -------------------------------------------------------------

#[derive(Deserialize)]
struct ModelDescriptionXml {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
    #[serde(rename = "@modelName", default)]
    model_name: String,
    #[serde(rename = "CoSimulation")]
    co_simulation: Option<CoSimulationXml>,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: Option<DefaultExperimentXml>,
    #[serde(rename = "ModelVariables", default)]
    model_variables: ModelVariablesXml,
}

#[derive(Deserialize)]
struct CoSimulationXml {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
}

#[derive(Deserialize)]
struct DefaultExperimentXml {
    #[serde(rename = "@startTime")]
    start_time: Option<String>,
    #[serde(rename = "@stopTime")]
    stop_time: Option<String>,
    #[serde(rename = "@stepSize")]
    step_size: Option<String>,
}

#[derive(Deserialize, Default)]
struct ModelVariablesXml {
    #[serde(rename = "ScalarVariable", default)]
    variables: Vec<ScalarVariableXml>,
}

#[derive(Deserialize)]
struct ScalarVariableXml {
    #[serde(rename = "@name")]
    name: String,
    /// FMI 2.0 default: local.
    #[serde(rename = "@causality")]
    causality: Option<String>,
    #[serde(rename = "Real")]
    real: Option<serde::de::IgnoredAny>,
    #[serde(rename = "Integer")]
    integer: Option<serde::de::IgnoredAny>,
    #[serde(rename = "Boolean")]
    boolean: Option<serde::de::IgnoredAny>,
    #[serde(rename = "String")]
    string: Option<serde::de::IgnoredAny>,
    #[serde(rename = "Enumeration")]
    enumeration: Option<serde::de::IgnoredAny>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{x}">
  <CoSimulation modelIdentifier="Mid" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="rad"><BaseUnit rad="1"/></Unit></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="15" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="a[1]" valueReference="0" causality="input"><Real unit="rad" start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="s" valueReference="3"><Boolean/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_identifier_variables_and_experiment() {
        let i = Interface::parse(MD).unwrap();
        assert_eq!(i.model_identifier, "Mid");
        let names: Vec<_> = i.variables.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["a[1]", "k", "y", "s"]);
        assert_eq!(i.variable("a[1]").unwrap().causality, Causality::Input);
        assert_eq!(
            i.variable("k").unwrap().variable_type,
            VariableType::Integer
        );
        assert_eq!(i.variable("s").unwrap().causality, Causality::Other);
        assert_eq!(
            i.real(Causality::Output)
                .map(|v| &v.name)
                .collect::<Vec<_>>(),
            ["y"]
        );
        assert_eq!(
            i.default_experiment,
            Some(Experiment {
                start_time: Some(0.0),
                stop_time: Some(15.0),
                step_size: Some(0.001)
            })
        );
    }

    #[test]
    fn rejects_model_exchange_only_and_other_versions() {
        let me = MD.replace(
            r#"<CoSimulation modelIdentifier="Mid" canHandleVariableCommunicationStepSize="true"/>"#,
            r#"<ModelExchange modelIdentifier="Mid"/>"#,
        );
        assert_eq!(
            Interface::parse(&me),
            Err(Error::NotCoSimulation("M".into()))
        );
        let v3 = MD.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="3.0""#);
        assert_eq!(Interface::parse(&v3), Err(Error::FmiVersion("3.0".into())));
        assert!(matches!(Interface::parse("<notxml"), Err(Error::Xml(_))));
    }
}
