//! The documentation a tool's user sees inside each FMU, generated from its model description:
//! `documentation/index.html` (what the model is, its equations and conventions as the model
//! crate states them, a table of every variable with causality, unit, start, min and max and
//! description, and a figure of a reference result) and the icon (FMI 2.0 §2.3 `model.png` at the
//! root of the archive, FMI 3.0 §2.5 `terminalsAndIcons/icon.png`). The FMI 3.0 page says which
//! variables are arrays and how they are read and written (fmi3GetFloat64 with nValues).
//!
//! The equations are the text the model's describe tool wrote (`Model::documentation`, the same
//! code the binary runs); the table is read from the staged `modelDescription.xml`. The reference
//! figure is the tracking errors of the paper's closed loop with the `stable` preset over 15 s
//! (`docs/s1-stable-errors.png`, from `fjrobot report`), shipped only in FMUs built for the
//! paper's SCARA: for another robot the page says how to make one.

use std::fs;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why the documentation could not be written.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("the model description: {0}")]
    ModelDescription(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_owned(),
        source,
    }
}

#[derive(Deserialize)]
struct Md {
    #[serde(rename = "@fmiVersion", default)]
    fmi_version: String,
    #[serde(rename = "@modelName")]
    model_name: String,
    #[serde(rename = "@description", default)]
    description: String,
    #[serde(rename = "@author", default)]
    author: String,
    #[serde(rename = "@copyright", default)]
    copyright: String,
    #[serde(rename = "@license", default)]
    license: String,
    #[serde(rename = "@version", default)]
    version: String,
    #[serde(rename = "ModelVariables")]
    variables: Variables,
}

#[derive(Deserialize)]
struct Variables {
    #[serde(rename = "$value", default)]
    list: Vec<Entry>,
}

/// A variable of `ModelVariables`: FMI 2.0 `ScalarVariable` (the type an element inside), FMI 3.0
/// one element per type (the attributes on it, `Dimension`s inside for an array).
#[derive(Deserialize)]
enum Entry {
    ScalarVariable(Box<Variable>),
    Float64(Variable3),
    Int32(Variable3),
    Boolean(Variable3),
}

/// What every variable declares, in both standards.
#[derive(Deserialize)]
struct Common {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@causality", default)]
    causality: Option<String>,
    #[serde(rename = "@variability", default)]
    variability: Option<String>,
    #[serde(rename = "@description", default)]
    description: String,
}

#[derive(Deserialize)]
struct Variable3 {
    #[serde(flatten)]
    common: Common,
    #[serde(flatten)]
    attributes: TypeAttributes,
    #[serde(rename = "Dimension", default)]
    dimensions: Vec<Dimension>,
}

#[derive(Deserialize)]
struct Dimension {
    #[serde(rename = "@start")]
    start: String,
}

/// One row of the table, from either standard: the name with an array's extents.
struct Row<'a> {
    name: String,
    common: &'a Common,
    kind: &'static str,
    attributes: &'a TypeAttributes,
}

impl Entry {
    fn row(&self) -> Row<'_> {
        let (kind, v) = match self {
            Entry::ScalarVariable(v) => {
                let (kind, attributes) = match (&v.real, &v.integer, &v.boolean) {
                    (Some(a), _, _) => ("Real", a),
                    (_, Some(a), _) => ("Integer", a),
                    (_, _, Some(a)) => ("Boolean", a),
                    _ => ("", &NO_ATTRIBUTES),
                };
                return Row {
                    name: v.common.name.clone(),
                    common: &v.common,
                    kind,
                    attributes,
                };
            }
            Entry::Float64(v) => ("Float64", v),
            Entry::Int32(v) => ("Int32", v),
            Entry::Boolean(v) => ("Boolean", v),
        };
        let extents: Vec<&str> = v.dimensions.iter().map(|d| d.start.as_str()).collect();
        Row {
            name: if extents.is_empty() {
                v.common.name.clone()
            } else {
                format!("{}[{}]", v.common.name, extents.join(","))
            },
            common: &v.common,
            kind,
            attributes: &v.attributes,
        }
    }

    fn is_array(&self) -> bool {
        matches!(self, Entry::Float64(v) | Entry::Int32(v) | Entry::Boolean(v) if !v.dimensions.is_empty())
    }
}

const NO_ATTRIBUTES: TypeAttributes = TypeAttributes {
    unit: None,
    display_unit: None,
    start: None,
    min: None,
    max: None,
};

#[derive(Deserialize)]
struct Variable {
    #[serde(flatten)]
    common: Common,
    #[serde(rename = "Real")]
    real: Option<TypeAttributes>,
    #[serde(rename = "Integer")]
    integer: Option<TypeAttributes>,
    #[serde(rename = "Boolean")]
    boolean: Option<TypeAttributes>,
}

#[derive(Deserialize)]
struct TypeAttributes {
    #[serde(rename = "@unit")]
    unit: Option<String>,
    #[serde(rename = "@displayUnit")]
    display_unit: Option<String>,
    #[serde(rename = "@start")]
    start: Option<String>,
    #[serde(rename = "@min")]
    min: Option<String>,
    #[serde(rename = "@max")]
    max: Option<String>,
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The `<pre>` body the describe tool wrote (already escaped), if any.
fn model_text(index_html: &str) -> Option<&str> {
    let start = index_html.find("<pre>")? + "<pre>".len();
    let end = index_html[start..].find("</pre>")? + start;
    Some(&index_html[start..end])
}

/// What the FMI 3.0 page says about the standard: which FMU this is and how its arrays are used.
fn fmi3_note(md: &Md) -> String {
    let arrays: Vec<String> = md
        .variables
        .list
        .iter()
        .filter(|e| e.is_array())
        .map(|e| format!("<code>{}</code>", escape(&e.row().name)))
        .collect();
    let arrays = if arrays.is_empty() {
        "This model has no array variables.".to_owned()
    } else {
        format!(
            "Its array variables are {}: a per-joint vector whose elements share a unit is one \
             FMI 3.0 array (<code>v[4]</code>: elements v[1]..v[4], row-major for a matrix), read and \
             written whole with <code>fmi3GetFloat64</code> / <code>fmi3SetFloat64</code>, \
             <code>nValues</code> = the number of elements; a vector with mixed units (q of a robot \
             with revolute and prismatic joints) stays scalars q[1]..q[n].",
            arrays.join(", ")
        )
    };
    format!(
        "<p>This is the FMI 3.0 co-simulation FMU of the model (the FMI 2.0 one, with the same \
         library and scalars only, is the FMU without <code>-fmi3</code>). {arrays} Value \
         references differ from the FMI 2.0 FMU's; <code>time</code> is value reference 0.</p>\n"
    )
}

/// The page for `model_description` (FMI 2.0 or 3.0), with the describe tool's text, whether a
/// reference figure `reference.png` sits beside it, and where the icon is (relative to the page).
pub fn page(
    model_description: &str,
    equations: Option<&str>,
    figure: bool,
    icon: &str,
) -> Result<String, Error> {
    let md: Md = quick_xml::de::from_str(model_description)
        .map_err(|e| Error::ModelDescription(e.to_string()))?;
    let name = escape(&md.model_name);
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{name}</title>\n\
         <style>body{{font-family:sans-serif;max-width:72em;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse;font-size:90%}}td,th{{border:1px solid #ccc;padding:2px 6px;vertical-align:top}}\
         th{{background:#eee}}pre{{background:#f6f6f6;padding:1em;overflow-x:auto}}</style></head>\n<body>\n\
         <h1><img src=\"{icon}\" alt=\"\" width=\"48\" height=\"48\" style=\"vertical-align:middle\"> {name}</h1>\n\
         <p>{}</p>\n<p>FMI {} co-simulation. Version {}, {}. Author: {}. License: {} (LICENSE-MIT, LICENSE-APACHE of the source).</p>\n",
        escape(&md.description),
        escape(&md.fmi_version),
        escape(&md.version),
        escape(&md.copyright),
        escape(&md.author),
        escape(&md.license),
    );
    if md.fmi_version.starts_with('3') {
        html += &fmi3_note(&md);
    }
    if let Some(text) = equations {
        html += &format!("<h2>The model: equations and conventions</h2>\n<pre>{text}</pre>\n");
    }
    html += "<h2>Reference result</h2>\n";
    if figure {
        html += "<p><img src=\"reference.png\" alt=\"tracking errors of the closed loop\" style=\"max-width:100%\"></p>\n\
                 <p>Tracking errors e = q_ref - q of the closed loop Trajectory -&gt; Dafc -&gt; Plant on the paper's SCARA \
                 with the <code>stable</code> preset (the stability analysis's adaptation gains), h = 1 ms, 15 s, \
                 exact sample-and-hold coupling (<code>fjrobot simulate --controller dafc --preset stable --plot</code>).</p>\n";
    } else {
        html += "<p>No reference figure is shipped for this robot. Make one with \
                 <code>fjrobot simulate --controller dafc --preset stable --plot errors.png --fmu-dir DIR</code> \
                 on the FMUs of this build.</p>\n";
    }
    html += "<h2>Variables</h2>\n<table>\n<tr><th>name</th><th>causality</th><th>variability</th><th>type</th>\
             <th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>\n";
    for entry in &md.variables.list {
        let v = entry.row();
        let (kind, attrs) = (v.kind, v.attributes);
        let cell = |x: &Option<String>| x.as_deref().map(escape).unwrap_or_default();
        let unit = match (&attrs.unit, &attrs.display_unit) {
            (Some(u), Some(d)) if d != u => format!("{} (display {})", escape(u), escape(d)),
            (u, _) => cell(u),
        };
        html += &format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{kind}</td><td>{unit}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&v.name),
            cell(&v.common.causality),
            cell(&v.common.variability),
            cell(&attrs.start),
            cell(&attrs.min),
            cell(&attrs.max),
            escape(&v.common.description),
        );
    }
    html += "</table>\n</body></html>\n";
    Ok(html)
}

/// Writes `stage/documentation/index.html` (replacing the describe tool's plain page, whose text
/// it keeps as the equations), `stage/documentation/reference.png` when `reference_figure` is
/// given, and the icon where `version` puts it.
pub fn write(
    stage: &Path,
    model_identifier: &str,
    reference_figure: Option<&Path>,
    version: crate::fmi3::Version,
) -> Result<(), Error> {
    let md_path = stage.join("modelDescription.xml");
    let model_description = fs::read_to_string(&md_path).map_err(io(&md_path))?;
    let folder = stage.join("documentation");
    fs::create_dir_all(&folder).map_err(io(&folder))?;
    let index = folder.join("index.html");
    let old = fs::read_to_string(&index).unwrap_or_default();
    let figure = match reference_figure {
        Some(src) if src.is_file() => {
            let dst = folder.join("reference.png");
            fs::copy(src, &dst).map_err(io(&dst))?;
            true
        }
        _ => false,
    };
    let entry = version.icon_entry();
    let html = page(
        &model_description,
        model_text(&old),
        figure,
        &format!("../{entry}"),
    )?;
    fs::write(&index, html).map_err(io(&index))?;
    let icon = stage.join(entry);
    if let Some(parent) = icon.parent() {
        fs::create_dir_all(parent).map_err(io(parent))?;
    }
    fs::write(&icon, crate::icon::model_png(model_identifier)).map_err(io(&icon))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="Plant" guid="{x}" description="A &lt;robot&gt;" author="me" version="1" copyright="Copyright (c) 2026 me" license="MIT OR Apache-2.0">
  <ModelVariables>
    <ScalarVariable name="q[1]" valueReference="0" causality="output" variability="continuous" description="joint angle [eq. 1]"><Real unit="rad" displayUnit="deg"/></ScalarVariable>
    <ScalarVariable name="m[1]" valueReference="1" causality="parameter" variability="fixed" description="link mass"><Real unit="kg" start="2.5" min="0"/></ScalarVariable>
    <ScalarVariable name="start_at_equilibrium" valueReference="0" causality="parameter" variability="fixed" description="held"><Boolean start="false"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn the_page_has_the_description_the_equations_and_a_row_per_variable() {
        let html = page(MD, Some("x' = f(x) (1)"), false, "../model.png").unwrap();
        assert!(html.contains("<h1>"));
        assert!(html.contains("A &lt;robot&gt;"));
        assert!(html.contains("License: MIT OR Apache-2.0"));
        assert!(html.contains("<pre>x' = f(x) (1)</pre>"));
        assert!(html.contains("<tr><td><code>q[1]</code></td><td>output</td><td>continuous</td><td>Real</td><td>rad (display deg)</td>"));
        assert!(html.contains("<td>kg</td><td>2.5</td><td>0</td><td></td><td>link mass</td>"));
        assert!(html.contains("<td>Boolean</td><td></td><td>false</td>"));
        assert_eq!(html.matches("<tr><td>").count(), 3);
        assert!(html.contains("No reference figure"));
        assert!(
            page(MD, None, true, "../model.png")
                .unwrap()
                .contains("reference.png")
        );
        assert!(
            html.contains("<img src=\"../model.png\"") && html.contains("FMI 2.0 co-simulation")
        );
        assert!(!html.contains("FMI 3.0"));
    }

    const MD3: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="3.0" modelName="Dafc" instantiationToken="{x}" description="d">
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="t"/>
    <Float64 name="alpha" valueReference="1" causality="parameter" variability="fixed" description="gain" unit="1" start="1 2">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="yhat" valueReference="2" causality="output" variability="continuous" description="y">
      <Dimension start="2"/>
      <Dimension start="9"/>
    </Float64>
    <Int32 name="n" valueReference="3" causality="parameter" variability="fixed" description="count" start="4"/>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn the_fmi3_page_names_the_standard_and_its_arrays() {
        let html = page(MD3, None, false, "../terminalsAndIcons/icon.png").unwrap();
        assert!(html.contains("FMI 3.0 co-simulation"));
        assert!(html.contains("<img src=\"../terminalsAndIcons/icon.png\""));
        assert!(
            html.contains("<code>alpha[2]</code>, <code>yhat[2,9]</code>"),
            "{html}"
        );
        assert!(html.contains("fmi3GetFloat64"));
        assert!(html.contains("<tr><td><code>alpha[2]</code></td><td>parameter</td><td>fixed</td><td>Float64</td><td>1</td><td>1 2</td>"), "{html}");
        assert!(html.contains("<td>Int32</td><td></td><td>4</td>"), "{html}");
        assert_eq!(html.matches("<tr><td>").count(), 4);
    }

    #[test]
    fn the_describe_tools_text_is_taken_from_its_pre_block() {
        assert_eq!(
            model_text("<html><pre>a &lt; b</pre></html>"),
            Some("a &lt; b")
        );
        assert_eq!(model_text("<html></html>"), None);
    }
}
