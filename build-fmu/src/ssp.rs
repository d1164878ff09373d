//! The closed loop Trajectory -> controller -> Plant as an SSP 1.0 system structure
//! (`SystemStructure.ssd`), derived from the three FMUs' model descriptions, and the `.ssp`
//! package (a zip with the `.ssd` at the root and the FMUs under `resources/`).
//!
//! Connections by name, exactly as the Python masters wire the loop (python/fjrobot/wiring.py,
//! docs/MODEL.md §7):
//!
//! ```text
//! controller input X  <- trajectory output X if the trajectory has one, else plant output X
//! plant input v[i]    <- controller output v[i]           (i = 1..n, sorted by i)
//! ```
//!
//! so an n-joint robot gets n connections per signal. Each component declares only the
//! connectors used by a connection (the plant's `phi[i]` and the outputs nobody reads are left
//! out), with their kind and `ssc:Real`.
//!
//! The `.ssd` is written for libcosim's SSP loader as well as for the standard: the prefixes
//! `ssd:`, `ssc:` and `osp:` are used literally (libcosim matches element names with their
//! prefix), the root has `name` and `version="1.0"` (both required by libcosim), and the
//! `DefaultExperiment` carries the OSP annotation that gives libcosim its fixed-step algorithm
//! (`osp:FixedStepAlgorithm baseStepSize`; without it libcosim's `cosim_ssp_execution_create`
//! has no algorithm). Start, stop and step come from the FMUs' own `DefaultExperiment`.
//!
//! For OMSimulator: the SSD, the system and the components are named by identifiers
//! (`^[a-zA-Z][a-zA-Z0-9_]*$`, [`identifier`]; OMSimulator refuses other names), and the system
//! carries OMSimulator's vendor annotation (`org.openmodelica`, `oms:FixedStepMaster` with the
//! same step), without which it does not run the system at a fixed step. Vendor annotations are
//! `ssc:Annotation` elements of their own `type`, which SSP 1.0 lets every other tool ignore.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::interface::{Causality, Experiment, Interface, VariableType};

pub const SSD_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const SSC_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// The Open Simulation Platform's SSP annotations (libcosim).
pub const OSP_NAMESPACE: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
pub const OSP_ANNOTATION_TYPE: &str = "com.opensimulationplatform";
/// OMSimulator's annotations (the namespace OMSimulator writes itself).
pub const OMS_NAMESPACE: &str =
    "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";
pub const OMS_ANNOTATION_TYPE: &str = "org.openmodelica";
/// OMSimulator's fixed-step master.
pub const OMS_FIXED_STEP_MASTER: &str = "oms-ma";
pub const FMU_COMPONENT_TYPE: &str = "application/x-fmu-sharedlibrary";
pub const SSD_FILE: &str = "SystemStructure.ssd";

/// Element names of the three components: the roles the Python masters use
/// (`fjrobot.wiring.ROLES`), so results read the same (`plant.q[1]`).
pub const TRAJECTORY: &str = "trajectory";
pub const CONTROLLER: &str = "controller";
pub const PLANT: &str = "plant";

/// Why the closed loop could not be derived or written.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("the controller has non-Real inputs, which the loop cannot connect: {names:?}")]
    NonRealControllerInputs { names: Vec<String> },
    #[error("`{name}` is an output of both the trajectory and the plant")]
    TwoSources { name: String },
    #[error("controller inputs with no trajectory or plant output of that name: {names:?}")]
    Unwired { names: Vec<String> },
    #[error("the plant has no Real inputs v[i]")]
    NoPlantVoltage,
    #[error("the controller lacks Real outputs for the plant's inputs: {names:?}")]
    MissingControllerOutputs { names: Vec<String> },
    #[error(
        "the FMUs' DefaultExperiments disagree ({model}: {theirs:?}, controller: {controller:?})"
    )]
    ExperimentMismatch {
        model: String,
        theirs: Experiment,
        controller: Experiment,
    },
    #[error(
        "no complete DefaultExperiment (startTime, stopTime, stepSize) in the controller's model description"
    )]
    NoExperiment,
    #[error("`{0}` is not an identifier (a letter, then letters, digits or `_`)")]
    NotIdentifier(String),
    #[error("writing the XML failed: {0}")]
    Xml(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing {path}: {source}")]
    Zip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
}

// ---- the .ssd as serde types (attributes prefixed `@`, element order as SSP 1.0's schema) -------
//
// Elements are written with their prefix; quick-xml's deserializer matches local names, hence
// `rename(serialize = "ssd:X", deserialize = "X")`.

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "ssd:SystemStructureDescription")]
pub struct SystemStructureDescription {
    #[serde(rename = "@xmlns:ssd")]
    pub xmlns_ssd: String,
    #[serde(rename = "@xmlns:ssc")]
    pub xmlns_ssc: String,
    #[serde(rename = "@xmlns:osp")]
    pub xmlns_osp: String,
    #[serde(rename = "@xmlns:oms")]
    pub xmlns_oms: String,
    #[serde(rename = "@version")]
    pub version: String,
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@generationTool")]
    pub generation_tool: String,
    #[serde(rename(serialize = "ssd:System", deserialize = "System"))]
    pub system: System,
    #[serde(rename(serialize = "ssd:DefaultExperiment", deserialize = "DefaultExperiment"))]
    pub default_experiment: DefaultExperiment,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct System {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@description")]
    pub description: String,
    #[serde(rename(serialize = "ssd:Elements", deserialize = "Elements"))]
    pub elements: Elements,
    #[serde(rename(serialize = "ssd:Connections", deserialize = "Connections"))]
    pub connections: Connections,
    #[serde(rename(serialize = "ssd:Annotations", deserialize = "Annotations"))]
    pub annotations: SystemAnnotations,
}

/// The system's vendor annotations: OMSimulator's master.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SystemAnnotations {
    #[serde(rename(serialize = "ssc:Annotation", deserialize = "Annotation"))]
    pub annotation: OmsAnnotation,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OmsAnnotation {
    /// [`OMS_ANNOTATION_TYPE`].
    #[serde(rename = "@type")]
    pub annotation_type: String,
    #[serde(rename(serialize = "oms:Annotations", deserialize = "Annotations"))]
    pub annotations: OmsAnnotations,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OmsAnnotations {
    #[serde(rename(
        serialize = "oms:SimulationInformation",
        deserialize = "SimulationInformation"
    ))]
    pub simulation_information: OmsSimulationInformation,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OmsSimulationInformation {
    #[serde(rename(serialize = "oms:FixedStepMaster", deserialize = "FixedStepMaster"))]
    pub fixed_step_master: OmsFixedStepMaster,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OmsFixedStepMaster {
    /// [`OMS_FIXED_STEP_MASTER`].
    #[serde(rename = "@description")]
    pub description: String,
    /// Seconds.
    #[serde(rename = "@stepSize")]
    pub step_size: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Elements {
    #[serde(rename(serialize = "ssd:Component", deserialize = "Component"))]
    pub components: Vec<Component>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Component {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@type")]
    pub component_type: String,
    #[serde(rename = "@source")]
    pub source: String,
    #[serde(rename = "@implementation")]
    pub implementation: String,
    #[serde(rename(serialize = "ssd:Connectors", deserialize = "Connectors"))]
    pub connectors: Connectors,
    /// The named parameter sets of the component (`crate::presets`).
    #[serde(
        rename(serialize = "ssd:ParameterBindings", deserialize = "ParameterBindings"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub parameter_bindings: Option<crate::presets::ParameterBindings>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connectors {
    #[serde(rename(serialize = "ssd:Connector", deserialize = "Connector"))]
    pub connectors: Vec<Connector>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connector {
    #[serde(rename = "@name")]
    pub name: String,
    /// "input" or "output".
    #[serde(rename = "@kind")]
    pub kind: String,
    #[serde(rename(serialize = "ssc:Real", deserialize = "Real"))]
    pub real: RealType,
}

/// `<ssc:Real/>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RealType {}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connections {
    #[serde(rename(serialize = "ssd:Connection", deserialize = "Connection"))]
    pub connections: Vec<Connection>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Connection {
    #[serde(rename = "@startElement")]
    pub start_element: String,
    #[serde(rename = "@startConnector")]
    pub start_connector: String,
    #[serde(rename = "@endElement")]
    pub end_element: String,
    #[serde(rename = "@endConnector")]
    pub end_connector: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DefaultExperiment {
    #[serde(rename = "@startTime")]
    pub start_time: f64,
    #[serde(rename = "@stopTime")]
    pub stop_time: f64,
    #[serde(rename(serialize = "ssd:Annotations", deserialize = "Annotations"))]
    pub annotations: Annotations,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Annotations {
    #[serde(rename(serialize = "ssc:Annotation", deserialize = "Annotation"))]
    pub annotation: OspAnnotation,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OspAnnotation {
    /// [`OSP_ANNOTATION_TYPE`].
    #[serde(rename = "@type")]
    pub annotation_type: String,
    #[serde(rename(serialize = "osp:Algorithm", deserialize = "Algorithm"))]
    pub algorithm: OspAlgorithm,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OspAlgorithm {
    #[serde(rename(
        serialize = "osp:FixedStepAlgorithm",
        deserialize = "FixedStepAlgorithm"
    ))]
    pub fixed_step: FixedStepAlgorithm,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FixedStepAlgorithm {
    /// Seconds.
    #[serde(rename = "@baseStepSize")]
    pub base_step_size: f64,
}

// ---- the closed loop -----------------------------------------------------------------------------

/// `base[i]` -> `Some(i)`.
fn index_of(name: &str, base: &str) -> Option<u32> {
    name.strip_prefix(base)?
        .strip_prefix('[')?
        .strip_suffix(']')?
        .parse()
        .ok()
}

/// The connections of the loop, in the Python masters' order: the controller's inputs in
/// model-description order, then the plant's v[i] sorted by i.
pub fn connections(
    trajectory: &Interface,
    controller: &Interface,
    plant: &Interface,
) -> Result<Vec<Connection>, Error> {
    let non_real: Vec<String> = controller
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Input && v.variable_type != VariableType::Real)
        .map(|v| v.name.clone())
        .collect();
    if !non_real.is_empty() {
        return Err(Error::NonRealControllerInputs { names: non_real });
    }
    let is_real_output = |fmu: &Interface, name: &str| {
        fmu.variable(name).is_some_and(|v| {
            v.causality == Causality::Output && v.variable_type == VariableType::Real
        })
    };
    let connect = |from: &str, to: &str, name: &str| Connection {
        start_element: from.into(),
        start_connector: name.into(),
        end_element: to.into(),
        end_connector: name.into(),
    };
    let mut out = Vec::new();
    let mut unwired = Vec::new();
    for input in controller.real(Causality::Input) {
        let name = input.name.as_str();
        match (
            is_real_output(trajectory, name),
            is_real_output(plant, name),
        ) {
            (true, true) => return Err(Error::TwoSources { name: name.into() }),
            (true, false) => out.push(connect(TRAJECTORY, CONTROLLER, name)),
            (false, true) => out.push(connect(PLANT, CONTROLLER, name)),
            (false, false) => unwired.push(name.to_owned()),
        }
    }
    if !unwired.is_empty() {
        return Err(Error::Unwired { names: unwired });
    }
    let mut voltages: Vec<(u32, &str)> = plant
        .real(Causality::Input)
        .filter_map(|v| Some((index_of(&v.name, "v")?, v.name.as_str())))
        .collect();
    voltages.sort();
    if voltages.is_empty() {
        return Err(Error::NoPlantVoltage);
    }
    let missing: Vec<String> = voltages
        .iter()
        .filter(|(_, name)| !is_real_output(controller, name))
        .map(|(_, name)| (*name).to_owned())
        .collect();
    if !missing.is_empty() {
        return Err(Error::MissingControllerOutputs { names: missing });
    }
    out.extend(
        voltages
            .iter()
            .map(|(_, name)| connect(CONTROLLER, PLANT, name)),
    );
    Ok(out)
}

/// The component `element` for `fmu`, with the connectors the connections use, in
/// model-description order.
fn component(element: &str, fmu: &Interface, connections: &[Connection]) -> Component {
    let used = |name: &str| {
        connections.iter().any(|c| {
            (c.start_element == element && c.start_connector == name)
                || (c.end_element == element && c.end_connector == name)
        })
    };
    let connectors = fmu
        .variables
        .iter()
        .filter(|v| v.variable_type == VariableType::Real && used(&v.name))
        .filter_map(|v| {
            let kind = match v.causality {
                Causality::Input => "input",
                Causality::Output => "output",
                Causality::Other => return None,
            };
            Some(Connector {
                name: v.name.clone(),
                kind: kind.into(),
                real: RealType {},
            })
        })
        .collect();
    Component {
        name: element.into(),
        component_type: FMU_COMPONENT_TYPE.into(),
        source: format!("resources/{}.fmu", fmu.model_identifier),
        implementation: "CoSimulation".into(),
        connectors: Connectors { connectors },
        parameter_bindings: None,
    }
}

/// The loop's experiment: the controller's DefaultExperiment (it samples the loop), which the
/// trajectory's and the plant's must not contradict.
fn experiment(
    trajectory: &Interface,
    controller: &Interface,
    plant: &Interface,
) -> Result<(f64, f64, f64), Error> {
    let ours = controller.default_experiment.ok_or(Error::NoExperiment)?;
    let (Some(start), Some(stop), Some(step)) = (ours.start_time, ours.stop_time, ours.step_size)
    else {
        return Err(Error::NoExperiment);
    };
    for other in [trajectory, plant] {
        if let Some(theirs) = other.default_experiment {
            let agrees = |a: Option<f64>, b: f64| a.is_none_or(|a| a == b);
            if !(agrees(theirs.start_time, start)
                && agrees(theirs.stop_time, stop)
                && agrees(theirs.step_size, step))
            {
                return Err(Error::ExperimentMismatch {
                    model: other.model_identifier.clone(),
                    theirs,
                    controller: ours,
                });
            }
        }
    }
    Ok((start, stop, step))
}

/// Whether `name` matches `^[a-zA-Z][a-zA-Z0-9_]*$` (OMSimulator's names).
pub fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The system structure `name` (an identifier) of the closed loop of these three FMUs.
pub fn closed_loop(
    name: &str,
    trajectory: &Interface,
    controller: &Interface,
    plant: &Interface,
) -> Result<SystemStructureDescription, Error> {
    if !is_identifier(name) {
        return Err(Error::NotIdentifier(name.into()));
    }
    let connections = connections(trajectory, controller, plant)?;
    let (start_time, stop_time, step) = experiment(trajectory, controller, plant)?;
    let components = vec![
        component(TRAJECTORY, trajectory, &connections),
        component(CONTROLLER, controller, &connections),
        component(PLANT, plant, &connections),
    ];
    Ok(SystemStructureDescription {
        xmlns_ssd: SSD_NAMESPACE.into(),
        xmlns_ssc: SSC_NAMESPACE.into(),
        xmlns_osp: OSP_NAMESPACE.into(),
        xmlns_oms: OMS_NAMESPACE.into(),
        version: "1.0".into(),
        name: name.into(),
        generation_tool: concat!("build-fmu ", env!("CARGO_PKG_VERSION")).into(),
        system: System {
            name: name.into(),
            description: format!(
                "Closed loop {} -> {} -> {} (docs/MODEL.md §7 names; {} connections)",
                trajectory.model_identifier,
                controller.model_identifier,
                plant.model_identifier,
                connections.len()
            ),
            elements: Elements { components },
            connections: Connections { connections },
            annotations: SystemAnnotations {
                annotation: OmsAnnotation {
                    annotation_type: OMS_ANNOTATION_TYPE.into(),
                    annotations: OmsAnnotations {
                        simulation_information: OmsSimulationInformation {
                            fixed_step_master: OmsFixedStepMaster {
                                description: OMS_FIXED_STEP_MASTER.into(),
                                step_size: step,
                            },
                        },
                    },
                },
            },
        },
        default_experiment: DefaultExperiment {
            start_time,
            stop_time,
            annotations: Annotations {
                annotation: OspAnnotation {
                    annotation_type: OSP_ANNOTATION_TYPE.into(),
                    algorithm: OspAlgorithm {
                        fixed_step: FixedStepAlgorithm {
                            base_step_size: step,
                        },
                    },
                },
            },
        },
    })
}

impl SystemStructureDescription {
    /// `SystemStructure.ssd` as text (UTF-8, indented).
    pub fn to_xml(&self) -> Result<String, Error> {
        let mut body = String::new();
        let mut serializer = quick_xml::se::Serializer::new(&mut body);
        serializer.indent(' ', 2);
        self.serialize(serializer)
            .map_err(|e| Error::Xml(e.to_string()))?;
        Ok(format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n"
        ))
    }

    /// Parses a `.ssd` written by [`Self::to_xml`] back.
    #[cfg(test)]
    pub fn from_xml(text: &str) -> Result<Self, Error> {
        quick_xml::de::from_str(text).map_err(|e| Error::Xml(e.to_string()))
    }
}

// ---- the .ssp ------------------------------------------------------------------------------------

/// Writes `ssp_path`: `SystemStructure.ssd` at the root and each `(name in resources/, file)`
/// under `resources/`, every entry deflated; written beside the target and renamed at the end.
pub fn write_ssp(ssp_path: &Path, ssd: &str, resources: &[(String, PathBuf)]) -> Result<(), Error> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| Error::Io { path, source }
    };
    let zip_error = |source| Error::Zip {
        path: ssp_path.to_owned(),
        source,
    };
    let folder = ssp_path.parent().unwrap_or(Path::new("."));
    let file_name = ssp_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let partial = folder.join(format!(".{file_name}.{}", std::process::id()));
    let file = fs::File::create(&partial).map_err(io(&partial))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    zip.start_file(SSD_FILE, options).map_err(zip_error)?;
    zip.write_all(ssd.as_bytes()).map_err(io(ssp_path))?;
    for (name, path) in resources {
        let bytes = fs::read(path).map_err(io(path))?;
        zip.start_file(format!("resources/{name}"), options)
            .map_err(zip_error)?;
        zip.write_all(&bytes).map_err(io(ssp_path))?;
    }
    zip.finish().map_err(zip_error)?;
    fs::rename(&partial, ssp_path).map_err(io(ssp_path))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use quick_xml::events::Event;
    use quick_xml::name::ResolveResult;

    /// A minimal FMI 2.0 description with the given Real variables `(name, causality)`.
    fn description(identifier: &str, variables: &[(String, &str)]) -> Interface {
        let mut xml = format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{{0}}">
  <CoSimulation modelIdentifier="{identifier}"/>
  <DefaultExperiment startTime="0" stopTime="15" stepSize="0.001"/>
  <ModelVariables>
"#
        );
        for (vr, (name, causality)) in variables.iter().enumerate() {
            xml += &format!(
                "    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" causality=\"{causality}\"><Real/></ScalarVariable>\n"
            );
        }
        xml += "  </ModelVariables>\n</fmiModelDescription>\n";
        Interface::parse(&xml).unwrap()
    }

    fn vector(base: &str, n: usize, causality: &'static str) -> Vec<(String, &'static str)> {
        (1..=n)
            .map(|i| (format!("{base}[{i}]"), causality))
            .collect()
    }

    fn trajectory(n: usize) -> Interface {
        let mut v = vec![("t_f".to_owned(), "parameter")];
        for base in ["q_ref", "dq_ref", "ddq_ref"] {
            v.extend(vector(base, n, "output"));
        }
        description("Trajectory", &v)
    }

    fn plant(n: usize) -> Interface {
        let mut v = vector("K", n, "parameter");
        // v listed out of index order on purpose: connections are sorted by i
        v.extend(vector("v", n, "input").into_iter().rev());
        v.extend(vector("phi", n, "input"));
        for base in ["q", "dq", "theta_m", "dtheta_m", "i_a", "tau_s", "ddq"] {
            v.extend(vector(base, n, "output"));
        }
        description("Plant", &v)
    }

    fn dafc(n: usize) -> Interface {
        let mut v = vec![("kp".to_owned(), "parameter")];
        for base in ["q_ref", "dq_ref", "q", "dq"] {
            v.extend(vector(base, n, "input"));
        }
        v.extend(vector("v", n, "output"));
        v.extend(vector("e", n, "output"));
        description("Dafc", &v)
    }

    fn mfpic(n: usize) -> Interface {
        let mut v = Vec::new();
        for base in ["q_ref", "dq_ref", "q", "dq", "tau_s", "dtheta_m"] {
            v.extend(vector(base, n, "input"));
        }
        v.extend(vector("v", n, "output"));
        v.extend(vector("tau_d", n, "output"));
        description("Mfpic", &v)
    }

    fn triples(ssd: &SystemStructureDescription) -> Vec<(String, String, String)> {
        ssd.system
            .connections
            .connections
            .iter()
            .map(|c| {
                assert_eq!(c.start_connector, c.end_connector);
                (
                    c.start_element.clone(),
                    c.end_element.clone(),
                    c.start_connector.clone(),
                )
            })
            .collect()
    }

    fn expected(n: usize, signals: &[(&str, &str)]) -> Vec<(String, String, String)> {
        let mut out = Vec::new();
        for (from, base) in signals {
            for i in 1..=n {
                out.push((from.to_string(), CONTROLLER.into(), format!("{base}[{i}]")));
            }
        }
        for i in 1..=n {
            out.push((CONTROLLER.into(), PLANT.into(), format!("v[{i}]")));
        }
        out
    }

    const DAFC_SIGNALS: [(&str, &str); 4] = [
        (TRAJECTORY, "q_ref"),
        (TRAJECTORY, "dq_ref"),
        (PLANT, "q"),
        (PLANT, "dq"),
    ];

    #[test]
    fn dafc_loop_has_n_connections_per_signal() {
        for n in [4, 2] {
            let ssd = closed_loop("L", &trajectory(n), &dafc(n), &plant(n)).unwrap();
            assert_eq!(triples(&ssd), expected(n, &DAFC_SIGNALS), "n = {n}");
            assert_eq!(ssd.system.connections.connections.len(), 5 * n);
        }
    }

    #[test]
    fn mfpic_loop_also_feeds_back_spring_torque_and_rotor_speed() {
        for n in [4, 2] {
            let ssd = closed_loop("L", &trajectory(n), &mfpic(n), &plant(n)).unwrap();
            let mut signals = DAFC_SIGNALS.to_vec();
            signals.extend([(PLANT, "tau_s"), (PLANT, "dtheta_m")]);
            assert_eq!(triples(&ssd), expected(n, &signals), "n = {n}");
        }
    }

    #[test]
    fn components_declare_exactly_the_connectors_used() {
        let n = 2;
        let ssd = closed_loop("L", &trajectory(n), &dafc(n), &plant(n)).unwrap();
        let components = &ssd.system.elements.components;
        let names: Vec<_> = components.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, [TRAJECTORY, CONTROLLER, PLANT]);
        let connectors = |i: usize| -> Vec<(String, String)> {
            components[i]
                .connectors
                .connectors
                .iter()
                .map(|c| (c.name.clone(), c.kind.clone()))
                .collect()
        };
        let pairs = |names: &[&str], kind: &str| -> Vec<(String, String)> {
            names
                .iter()
                .map(|n| (n.to_string(), kind.to_owned()))
                .collect()
        };
        // no ddq_ref (unused), no t_f (parameter)
        assert_eq!(
            connectors(0),
            pairs(
                &["q_ref[1]", "q_ref[2]", "dq_ref[1]", "dq_ref[2]"],
                "output"
            )
        );
        let mut ctrl = pairs(
            &[
                "q_ref[1]",
                "q_ref[2]",
                "dq_ref[1]",
                "dq_ref[2]",
                "q[1]",
                "q[2]",
                "dq[1]",
                "dq[2]",
            ],
            "input",
        );
        ctrl.extend(pairs(&["v[1]", "v[2]"], "output")); // no e[i]
        assert_eq!(connectors(1), ctrl);
        // model-description order (v[2] before v[1]); no phi, no theta_m, i_a, ...
        let mut pl = pairs(&["v[2]", "v[1]"], "input");
        pl.extend(pairs(&["q[1]", "q[2]", "dq[1]", "dq[2]"], "output"));
        assert_eq!(connectors(2), pl);
        for (c, fmu) in components.iter().zip(["Trajectory", "Dafc", "Plant"]) {
            assert_eq!(c.component_type, FMU_COMPONENT_TYPE);
            assert_eq!(c.source, format!("resources/{fmu}.fmu"));
        }
        let experiment = &ssd.default_experiment;
        assert_eq!((experiment.start_time, experiment.stop_time), (0.0, 15.0));
        assert_eq!(
            experiment
                .annotations
                .annotation
                .algorithm
                .fixed_step
                .base_step_size,
            0.001
        );
    }

    #[test]
    fn xml_parses_back_with_the_ssp_namespaces() {
        let ssd = closed_loop("ClosedLoop_Mfpic", &trajectory(4), &mfpic(4), &plant(4)).unwrap();
        let xml = ssd.to_xml().unwrap();
        assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"));
        assert_eq!(SystemStructureDescription::from_xml(&xml).unwrap(), ssd);

        // every element resolves to the SSD, SSC, OSP or OMS namespace; count what matters
        let mut reader = quick_xml::reader::NsReader::from_str(&xml);
        let (mut components, mut connectors, mut connections, mut reals) = (0, 0, 0, 0);
        let mut root = None;
        loop {
            let (ns, event) = reader.read_resolved_event().unwrap();
            let (ns, local) = match &event {
                Event::Start(e) | Event::Empty(e) => {
                    let ns = match ns {
                        ResolveResult::Bound(ns) => ns.0.to_string(),
                        other => panic!("element {:?} not in a namespace: {other:?}", e.name()),
                    };
                    (ns, e.local_name().as_ref().to_string())
                }
                Event::Eof => break,
                _ => continue,
            };
            assert!(
                [SSD_NAMESPACE, SSC_NAMESPACE, OSP_NAMESPACE, OMS_NAMESPACE].contains(&ns.as_str()),
                "{local} in {ns}"
            );
            root.get_or_insert((ns.clone(), local.clone()));
            match (ns.as_str(), local.as_str()) {
                (SSD_NAMESPACE, "Component") => components += 1,
                (SSD_NAMESPACE, "Connector") => connectors += 1,
                (SSD_NAMESPACE, "Connection") => connections += 1,
                (SSC_NAMESPACE, "Real") => reals += 1,
                (SSC_NAMESPACE, "Annotation") | (OSP_NAMESPACE, "FixedStepAlgorithm") => {}
                (SSD_NAMESPACE, _) | (OSP_NAMESPACE, "Algorithm") => {}
                (OMS_NAMESPACE, "Annotations" | "SimulationInformation" | "FixedStepMaster") => {}
                other => panic!("unexpected element {other:?}"),
            }
        }
        assert_eq!(
            root,
            Some((SSD_NAMESPACE.into(), "SystemStructureDescription".into()))
        );
        assert_eq!(components, 3);
        assert_eq!(connections, 7 * 4);
        // trajectory 8 + controller 24 inputs and 4 outputs + plant 4 inputs and 16 outputs
        assert_eq!(connectors, 8 + 28 + 20);
        assert_eq!(reals, connectors);
        // libcosim matches names with their prefix and needs these attributes
        for needle in [
            "<ssd:SystemStructureDescription ",
            " version=\"1.0\"",
            " name=\"ClosedLoop_Mfpic\"",
            "<ssd:DefaultExperiment startTime=\"0\" stopTime=\"15\">",
            "<ssc:Annotation type=\"com.opensimulationplatform\">",
            "<osp:FixedStepAlgorithm baseStepSize=\"0.001\"/>",
            "<ssc:Annotation type=\"org.openmodelica\">",
            "<oms:FixedStepMaster description=\"oms-ma\" stepSize=\"0.001\"/>",
            "<ssd:Connector name=\"tau_s[4]\" kind=\"input\">",
        ] {
            assert!(xml.contains(needle), "{needle} missing in\n{xml}");
        }
    }

    #[test]
    fn names_are_identifiers() {
        for good in ["L", "ClosedLoop_Dafc", "a1_B2"] {
            assert!(is_identifier(good), "{good}");
        }
        for bad in ["", "ClosedLoop-Dafc", "1loop", "_x", "a b", "Schleife_ä"] {
            assert!(!is_identifier(bad), "{bad}");
        }
        assert!(matches!(
            closed_loop("ClosedLoop-Dafc", &trajectory(2), &dafc(2), &plant(2)),
            Err(Error::NotIdentifier(name)) if name == "ClosedLoop-Dafc"
        ));
        let ssd = closed_loop("ClosedLoop_Dafc", &trajectory(2), &dafc(2), &plant(2)).unwrap();
        assert!(is_identifier(&ssd.name) && is_identifier(&ssd.system.name));
        for component in &ssd.system.elements.components {
            assert!(is_identifier(&component.name), "{}", component.name);
        }
        let master = &ssd.system.annotations.annotation;
        assert_eq!(master.annotation_type, OMS_ANNOTATION_TYPE);
        let fixed = &master.annotations.simulation_information.fixed_step_master;
        assert_eq!(fixed.description, OMS_FIXED_STEP_MASTER);
        assert_eq!(
            fixed.step_size,
            ssd.default_experiment
                .annotations
                .annotation
                .algorithm
                .fixed_step
                .base_step_size
        );
    }

    #[test]
    fn wiring_errors_name_the_problem() {
        let unwired = closed_loop("L", &trajectory(2), &mfpic(2), &description("P", &[]));
        assert!(
            matches!(&unwired, Err(Error::Unwired { names }) if names.len() == 8 && names[0] == "q[1]"),
            "{unwired:?}"
        );
        // a 4-joint plant behind a 2-joint controller: v[3], v[4] have no source
        let short = closed_loop("L", &trajectory(4), &dafc(2), &plant(4));
        assert!(
            matches!(&short, Err(Error::MissingControllerOutputs { names }) if names == &["v[3]", "v[4]"]),
            "{short:?}"
        );
        let mut both = plant(2);
        both.variables.extend(trajectory(2).variables);
        assert!(matches!(
            closed_loop("L", &trajectory(2), &dafc(2), &both),
            Err(Error::TwoSources { name }) if name == "q_ref[1]"
        ));
        let mut late = plant(2);
        late.default_experiment.as_mut().unwrap().step_size = Some(0.002);
        assert!(matches!(
            closed_loop("L", &trajectory(2), &dafc(2), &late),
            Err(Error::ExperimentMismatch { model, .. }) if model == "Plant"
        ));
    }

    #[test]
    fn ssp_zip_holds_the_ssd_and_the_fmus() {
        let dir = std::env::temp_dir().join(format!("build-fmu-ssp-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let fmu = dir.join("A.fmu");
        fs::write(&fmu, b"not really a zip").unwrap();
        let ssp = dir.join("L.ssp");
        write_ssp(&ssp, "<ssd/>", &[("A.fmu".into(), fmu.clone())]).unwrap();
        let mut archive = zip::ZipArchive::new(fs::File::open(&ssp).unwrap()).unwrap();
        let names: Vec<_> = archive
            .file_names()
            .map(|n| n.unwrap().into_owned())
            .collect();
        assert_eq!(names, [SSD_FILE, "resources/A.fmu"]);
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut archive.by_name("resources/A.fmu").unwrap(), &mut bytes)
            .unwrap();
        assert_eq!(bytes, b"not really a zip");
        // Windows cannot remove a folder holding an open file.
        drop(archive);
        fs::remove_dir_all(&dir).unwrap();
    }
}
