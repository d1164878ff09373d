//! Named parameter sets of a closed loop, shipped inside its `.ssp` as SSP 1.0 parameter values
//! (`resources/<name>.ssv`, schema `SystemStructureParameterValues`) and bound to the controller
//! by one `ssd:ParameterBinding` each, in this order:
//!
//! - `paper`: every Real parameter of the controller at its model-description start value (the
//!   paper's values, which stay the FMUs' defaults), at the controller's default step.
//! - `stable` (DAFC only): as `paper`, with the adaptation gains `alpha[i]` replaced by the design
//!   of the linear stability analysis (docs/MODEL.md §6), run by this build on the robot being
//!   built, at the default step.
//! - `stable-0.2ms` (DAFC only): the same analysis and design at h = 0.2 ms, the step at which it
//!   can find a strictly stable loop for the paper's SCARA; the loop must run at that step.
//!
//! The communication step a preset is designed for is stated in the `.ssv` as an annotation
//! (`org.fjrobot.preset`, `<fjr:Experiment stepSize=".."/>`): SSP has no parameter for the
//! master's step. A preset the analysis cannot design (no stable window for this robot) is left
//! out with a message on stderr; the others are still written.
//!
//! libcosim applies the first binding of a component (here `paper`, the defaults) and names the
//! sets after the `.ssv`'s `name`; ecos offers each as a parameter set by that name; the Python
//! masters read the chosen `.ssv` from the package (python/fjrobot/presets.py).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

pub const SSV_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
pub const SSC_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// This project's annotation of a preset's communication step.
pub const PRESET_ANNOTATION_TYPE: &str = "org.fjrobot.preset";
pub const PRESET_NAMESPACE: &str = "urn:fjrobot:preset";
/// The step of the `stable-0.2ms` preset (s).
pub const FINE_STEP: f64 = 2e-4;

/// Why the presets could not be made.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("the controller's model description: {0}")]
    ModelDescription(String),
    #[error("the controller's model description has no DefaultExperiment stepSize")]
    NoStep,
    #[error("could not run {program}: {source}")]
    Spawn {
        program: String,
        source: std::io::Error,
    },
    #[error("`{command}` failed: {message}")]
    Stability { command: String, message: String },
    #[error("{path}: {message}")]
    Json { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// One named parameter set of the controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Preset {
    pub name: String,
    pub description: String,
    /// The communication step the set is meant for (s).
    pub step: f64,
    /// (variable name, value), in model-description order.
    pub values: Vec<(String, f64)>,
}

// ---- the SSD side: `ssd:ParameterBindings` of a component --------------------------------------

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterBindings {
    #[serde(rename(serialize = "ssd:ParameterBinding", deserialize = "ParameterBinding"))]
    pub bindings: Vec<ParameterBinding>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterBinding {
    /// `resources/<name>.ssv`, relative to the `.ssd` (SSP's default `sourceBase="SSD"`).
    #[serde(rename = "@source")]
    pub source: String,
}

/// The `.ssv` file of `preset` inside the package (under `resources/`).
pub fn file_name(preset: &Preset) -> String {
    format!("{}.ssv", preset.name)
}

/// One binding per preset, in order.
pub fn bindings(presets: &[Preset]) -> Option<ParameterBindings> {
    (!presets.is_empty()).then(|| ParameterBindings {
        bindings: presets
            .iter()
            .map(|p| ParameterBinding {
                source: format!("resources/{}", file_name(p)),
            })
            .collect(),
    })
}

// ---- the controller's parameters, from its model description --------------------------------

#[derive(Deserialize)]
struct Md {
    #[serde(rename = "ModelVariables")]
    variables: MdVariables,
    #[serde(rename = "DefaultExperiment")]
    experiment: Option<MdExperiment>,
}

#[derive(Deserialize)]
struct MdVariables {
    #[serde(rename = "ScalarVariable", default)]
    list: Vec<MdVariable>,
}

#[derive(Deserialize)]
struct MdVariable {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@causality")]
    causality: Option<String>,
    #[serde(rename = "Real")]
    real: Option<MdReal>,
}

#[derive(Deserialize)]
struct MdReal {
    #[serde(rename = "@start")]
    start: Option<f64>,
}

#[derive(Deserialize)]
struct MdExperiment {
    #[serde(rename = "@stepSize")]
    step: Option<f64>,
}

/// Every Real `parameter` with a start value, and the default step.
fn parameters(model_description: &str) -> Result<(Vec<(String, f64)>, f64), Error> {
    let md: Md = quick_xml::de::from_str(model_description)
        .map_err(|e| Error::ModelDescription(e.to_string()))?;
    let step = md.experiment.and_then(|e| e.step).ok_or(Error::NoStep)?;
    let values = md
        .variables
        .list
        .into_iter()
        .filter(|v| v.causality.as_deref() == Some("parameter"))
        .filter_map(|v| Some((v.name, v.real?.start?)))
        .collect();
    Ok((values, step))
}

/// `alpha[i]` -> `Some(i)`.
fn alpha_index(name: &str) -> Option<usize> {
    name.strip_prefix("alpha[")?.strip_suffix(']')?.parse().ok()
}

// ---- the stability analysis ------------------------------------------------------------------

#[derive(Deserialize)]
struct StabilityJson {
    design: Option<StabilityDesign>,
    design_error: Option<String>,
}

#[derive(Deserialize)]
struct StabilityDesign {
    alpha: Vec<f64>,
    strictly_stable: bool,
    criterion: String,
}

/// Where the stability analysis is run: its binary and the robot file it is given.
pub struct Analysis<'a> {
    /// The workspace root (for `cargo build -p stability`).
    pub root: &'a Path,
    /// The target folder (`<target>/release/stability`, scratch files under `<target>/presets`).
    pub target: &'a Path,
    /// The robot description file; `None`: the paper's SCARA.
    pub robot: Option<&'a Path>,
}

impl Analysis<'_> {
    fn build(&self) -> Result<PathBuf, Error> {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut command = Command::new(&cargo);
        command
            .current_dir(self.root)
            .args(["build", "--release", "--quiet", "-p", "stability"]);
        let status = command.status().map_err(|source| Error::Spawn {
            program: cargo.clone(),
            source,
        })?;
        if !status.success() {
            return Err(Error::Stability {
                command: format!("{cargo} build --release -p stability"),
                message: status.to_string(),
            });
        }
        Ok(self.target.join("release").join("stability"))
    }

    /// The design alpha at `step` for the nominal gains `alpha`, or why there is none.
    fn design(
        &self,
        bin: &Path,
        alpha: &[f64],
        step: f64,
    ) -> Result<Result<StabilityDesign, String>, Error> {
        let scratch = self.target.join("presets");
        std::fs::create_dir_all(&scratch).map_err(|source| Error::Io {
            path: scratch.clone(),
            source,
        })?;
        let json = scratch.join(format!("stability-{step}-{}.json", std::process::id()));
        let mut command = Command::new(bin);
        let alpha_arg = alpha
            .iter()
            .map(f64::to_string)
            .collect::<Vec<_>>()
            .join(",");
        command
            .arg("--json")
            .arg(&json)
            .arg("--step")
            .arg(step.to_string())
            .arg("--alpha")
            .arg(&alpha_arg)
            .arg("--no-step-sensitivity");
        if let Some(robot) = self.robot {
            command.arg("--robot").arg(robot);
        }
        let shown = format!("{command:?}");
        let output = command.output().map_err(|source| Error::Spawn {
            program: bin.display().to_string(),
            source,
        })?;
        if !output.status.success() {
            return Err(Error::Stability {
                command: shown,
                message: String::from_utf8_lossy(&output.stderr).trim().to_owned(),
            });
        }
        let text = std::fs::read_to_string(&json).map_err(|source| Error::Io {
            path: json.clone(),
            source,
        })?;
        let _ = std::fs::remove_file(&json);
        let doc: StabilityJson = serde_json::from_str(&text).map_err(|e| Error::Json {
            path: json.clone(),
            message: e.to_string(),
        })?;
        Ok(match doc.design {
            Some(d) if d.alpha.len() == alpha.len() => Ok(d),
            Some(d) => Err(format!(
                "the design has {} gains for {} joints",
                d.alpha.len(),
                alpha.len()
            )),
            None => Err(doc
                .design_error
                .unwrap_or_else(|| "no design and no reason given".into())),
        })
    }
}

/// The presets of the loop around the controller whose model description is
/// `controller_description`: `paper`, and for a controller with adaptation gains `alpha[i]` (the
/// DAFC) `stable` and `stable-0.2ms` from the stability analysis.
pub fn for_controller(
    controller_description: &str,
    analysis: &Analysis,
) -> Result<Vec<Preset>, Error> {
    let (values, step) = parameters(controller_description)?;
    let mut presets = vec![Preset {
        name: "paper".into(),
        description: "The paper's values: every parameter of the controller at its default".into(),
        step,
        values: values.clone(),
    }];
    let mut alpha: Vec<(usize, usize, f64)> = values
        .iter()
        .enumerate()
        .filter_map(|(k, (name, value))| Some((alpha_index(name)?, k, *value)))
        .collect();
    if alpha.is_empty() {
        return Ok(presets);
    }
    alpha.sort_by_key(|a| a.0);
    let nominal: Vec<f64> = alpha.iter().map(|a| a.2).collect();
    let bin = analysis.build()?;
    for (name, h) in [("stable", step), ("stable-0.2ms", FINE_STEP)] {
        match analysis.design(&bin, &nominal, h)? {
            Ok(design) => {
                let mut set = values.clone();
                for ((_, k, _), a) in alpha.iter().zip(&design.alpha) {
                    set[*k].1 = *a;
                }
                presets.push(Preset {
                    name: name.into(),
                    description: format!(
                        "The stability analysis's design alpha at h = {} ms ({}{}); every other parameter at its default",
                        h * 1e3,
                        design.criterion,
                        if design.strictly_stable {
                            ", strictly stable"
                        } else {
                            ", not strictly stable"
                        }
                    ),
                    step: h,
                    values: set,
                });
            }
            Err(why) => eprintln!("build-fmu: no `{name}` preset for this robot: {why}"),
        }
    }
    Ok(presets)
}

/// Makes the presets of the controller (`controller_description`), binds them to the
/// controller's component of `ssd` and writes their `.ssv` files under the analysis's target;
/// returns the (name under `resources/`, file) pairs to package.
pub fn attach(
    ssd: &mut crate::ssp::SystemStructureDescription,
    controller_description: &str,
    analysis: &Analysis,
) -> Result<Vec<(String, PathBuf)>, Error> {
    let presets = for_controller(controller_description, analysis)?;
    let component = ssd
        .system
        .elements
        .components
        .iter_mut()
        .find(|c| c.name == crate::ssp::CONTROLLER)
        .expect("the closed loop has a controller component");
    component.parameter_bindings = bindings(&presets);
    let folder =
        analysis
            .target
            .join("presets")
            .join(format!("{}-{}", ssd.name, std::process::id()));
    write(&presets, &folder)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The `.ssv` of `preset` (SSP 1.0 `ParameterSet`; prefixes `ssv:`/`ssc:` written literally, as
/// libcosim's loader matches them).
pub fn to_ssv(preset: &Preset) -> String {
    let mut out = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet xmlns:ssv=\"{SSV_NAMESPACE}\" xmlns:ssc=\"{SSC_NAMESPACE}\" version=\"1.0\" name=\"{}\" description=\"{}\">\n  <ssv:Parameters>\n",
        escape(&preset.name),
        escape(&preset.description)
    );
    for (name, value) in &preset.values {
        out += &format!(
            "    <ssv:Parameter name=\"{}\">\n      <ssv:Real value=\"{value:?}\"/>\n    </ssv:Parameter>\n",
            escape(name)
        );
    }
    out += &format!(
        "  </ssv:Parameters>\n  <ssv:Annotations>\n    <ssc:Annotation type=\"{PRESET_ANNOTATION_TYPE}\">\n      <fjr:Experiment xmlns:fjr=\"{PRESET_NAMESPACE}\" stepSize=\"{:?}\"/>\n    </ssc:Annotation>\n  </ssv:Annotations>\n</ssv:ParameterSet>\n",
        preset.step
    );
    out
}

/// Writes each preset's `.ssv` into `folder`; returns (name under `resources/`, file) pairs.
pub fn write(presets: &[Preset], folder: &Path) -> Result<Vec<(String, PathBuf)>, Error> {
    std::fs::create_dir_all(folder).map_err(|source| Error::Io {
        path: folder.to_owned(),
        source,
    })?;
    presets
        .iter()
        .map(|p| {
            let path = folder.join(file_name(p));
            std::fs::write(&path, to_ssv(p)).map_err(|source| Error::Io {
                path: path.clone(),
                source,
            })?;
            Ok((file_name(p), path))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="Dafc" guid="{x}">
  <CoSimulation modelIdentifier="Dafc"/>
  <DefaultExperiment startTime="0" stopTime="15" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="kp" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="alpha[2]" valueReference="2" causality="parameter" variability="fixed"><Real start="600"/></ScalarVariable>
    <ScalarVariable name="alpha[1]" valueReference="1" causality="parameter" variability="fixed"><Real start="200"/></ScalarVariable>
    <ScalarVariable name="P[1,1]" valueReference="3" causality="calculatedParameter" variability="fixed"><Real/></ScalarVariable>
    <ScalarVariable name="q[1]" valueReference="4" causality="input"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;

    #[test]
    fn parameters_are_the_real_parameters_with_a_start_value() {
        let (values, step) = parameters(MD).unwrap();
        assert_eq!(step, 1e-3);
        assert_eq!(
            values,
            vec![
                ("kp".to_owned(), 1.0),
                ("alpha[2]".to_owned(), 600.0),
                ("alpha[1]".to_owned(), 200.0)
            ]
        );
    }

    #[test]
    fn ssv_lists_every_value_in_shortest_round_trip_form_and_the_step() {
        let preset = Preset {
            name: "stable".into(),
            description: "a <b> & \"c\"".into(),
            step: 2e-4,
            values: vec![("alpha[1]".into(), 16.8), ("kp".into(), 1.0)],
        };
        let ssv = to_ssv(&preset);
        assert!(ssv.contains(r#"<ssv:Parameter name="alpha[1]">"#));
        assert!(ssv.contains(r#"<ssv:Real value="16.8"/>"#));
        assert!(ssv.contains(r#"<ssv:Real value="1.0"/>"#));
        assert!(ssv.contains(r#"stepSize="0.0002""#));
        assert!(ssv.contains("a &lt;b&gt; &amp; &quot;c&quot;"));
        assert_eq!(
            bindings(&[preset]).unwrap().bindings[0].source,
            "resources/stable.ssv"
        );
        assert!(bindings(&[]).is_none());
    }

    #[test]
    fn a_controller_without_alpha_gets_only_the_paper_preset() {
        let md = MD.replace("alpha[", "beta[");
        let analysis = Analysis {
            root: Path::new("/nonexistent"),
            target: Path::new("/nonexistent"),
            robot: None,
        };
        let presets = for_controller(&md, &analysis).unwrap();
        assert_eq!(presets.len(), 1);
        assert_eq!(presets[0].name, "paper");
        assert_eq!(presets[0].step, 1e-3);
    }
}
