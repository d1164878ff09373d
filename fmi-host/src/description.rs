//! What a master reads from `modelDescription.xml` before it can call an FMU: the FMI version,
//! the GUID, the co-simulation model identifier (the library's file name) and the value reference
//! of each variable by name. Read with its own small serde types, independent of the writer in
//! `model-description`, so that the host sees only what the package says.

use std::collections::HashMap;

use serde::Deserialize;

#[derive(Deserialize)]
struct Root {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
    #[serde(rename = "@guid")]
    guid: String,
    #[serde(rename = "CoSimulation")]
    co_simulation: Option<CoSimulation>,
    #[serde(rename = "ModelVariables", default)]
    variables: ModelVariables,
}

#[derive(Deserialize)]
struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
}

#[derive(Deserialize, Default)]
struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    list: Vec<ScalarVariable>,
}

#[derive(Deserialize)]
struct ScalarVariable {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "Real")]
    real: Option<serde::de::IgnoredAny>,
}

/// One scalar variable: its value reference and whether it is a Real.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variable {
    pub value_reference: u32,
    pub is_real: bool,
}

/// The facts of an FMI 2.0 co-simulation model description that the host uses.
#[derive(Debug)]
pub struct Description {
    pub guid: String,
    pub model_identifier: String,
    pub variables: HashMap<String, Variable>,
}

impl Description {
    /// Parses `modelDescription.xml`; an error says what is missing.
    pub fn parse(xml: &str) -> Result<Self, String> {
        let root: Root =
            quick_xml::de::from_str(xml).map_err(|e| format!("modelDescription.xml: {e}"))?;
        if root.fmi_version != "2.0" {
            return Err(format!(
                "fmiVersion is \"{}\", this host reads FMI 2.0 only",
                root.fmi_version
            ));
        }
        let co_simulation = root
            .co_simulation
            .ok_or("the model description offers no CoSimulation interface")?;
        let variables = root
            .variables
            .list
            .into_iter()
            .map(|v| {
                let variable = Variable {
                    value_reference: v.value_reference,
                    is_real: v.real.is_some(),
                };
                (v.name, variable)
            })
            .collect();
        Ok(Self {
            guid: root.guid,
            model_identifier: co_simulation.model_identifier,
            variables,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{abc}">
  <CoSimulation modelIdentifier="M" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="s"/></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="x[1]" valueReference="7" causality="output"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="3" causality="parameter"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_guid_identifier_and_variables() {
        let d = Description::parse(XML).unwrap();
        assert_eq!(d.guid, "{abc}");
        assert_eq!(d.model_identifier, "M");
        assert_eq!(
            d.variables["x[1]"],
            Variable {
                value_reference: 7,
                is_real: true
            }
        );
        assert!(!d.variables["on"].is_real);
        assert_eq!(d.variables.len(), 2);
    }

    #[test]
    fn refuses_what_it_cannot_drive() {
        let fmi3 = XML.replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\"");
        assert!(
            Description::parse(&fmi3)
                .unwrap_err()
                .contains("FMI 2.0 only")
        );
        let me_only = XML.replace("CoSimulation", "ModelExchange");
        assert!(
            Description::parse(&me_only)
                .unwrap_err()
                .contains("no CoSimulation")
        );
        assert!(Description::parse("not xml").is_err());
    }
}
