//! The documentation a tool's user sees inside each FMU, generated from its model description:
//! `documentation/index.html` (what the model is, its equations and conventions as the model
//! crate states them, a table of every variable with causality, unit, start, min and max and
//! description, and a figure of a reference result) and `model.png` (FMI 2.0 §2.3: an icon at the
//! root of the archive).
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
    #[serde(rename = "ScalarVariable", default)]
    list: Vec<Variable>,
}

#[derive(Deserialize)]
struct Variable {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@causality", default)]
    causality: Option<String>,
    #[serde(rename = "@variability", default)]
    variability: Option<String>,
    #[serde(rename = "@description", default)]
    description: String,
    #[serde(rename = "Real")]
    real: Option<TypeAttributes>,
    #[serde(rename = "Integer")]
    integer: Option<TypeAttributes>,
    #[serde(rename = "Boolean")]
    boolean: Option<TypeAttributes>,
}

#[derive(Deserialize, Default)]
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

/// The page for `model_description`, with the describe tool's text and whether a reference
/// figure `reference.png` sits beside it.
pub fn page(
    model_description: &str,
    equations: Option<&str>,
    figure: bool,
) -> Result<String, Error> {
    let md: Md = quick_xml::de::from_str(model_description)
        .map_err(|e| Error::ModelDescription(e.to_string()))?;
    let name = escape(&md.model_name);
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{name}</title>\n\
         <style>body{{font-family:sans-serif;max-width:72em;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse;font-size:90%}}td,th{{border:1px solid #ccc;padding:2px 6px;vertical-align:top}}\
         th{{background:#eee}}pre{{background:#f6f6f6;padding:1em;overflow-x:auto}}</style></head>\n<body>\n\
         <h1><img src=\"../model.png\" alt=\"\" width=\"48\" height=\"48\" style=\"vertical-align:middle\"> {name}</h1>\n\
         <p>{}</p>\n<p>Version {}, {}. Author: {}. License: {} (LICENSE-MIT, LICENSE-APACHE of the source).</p>\n",
        escape(&md.description),
        escape(&md.version),
        escape(&md.copyright),
        escape(&md.author),
        escape(&md.license),
    );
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
    for v in &md.variables.list {
        let (kind, attrs) = match (&v.real, &v.integer, &v.boolean) {
            (Some(a), _, _) => ("Real", a),
            (_, Some(a), _) => ("Integer", a),
            (_, _, Some(a)) => ("Boolean", a),
            _ => ("", &TypeAttributes::default()),
        };
        let cell = |x: &Option<String>| x.as_deref().map(escape).unwrap_or_default();
        let unit = match (&attrs.unit, &attrs.display_unit) {
            (Some(u), Some(d)) if d != u => format!("{} (display {})", escape(u), escape(d)),
            (u, _) => cell(u),
        };
        html += &format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{kind}</td><td>{unit}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&v.name),
            cell(&v.causality),
            cell(&v.variability),
            cell(&attrs.start),
            cell(&attrs.min),
            cell(&attrs.max),
            escape(&v.description),
        );
    }
    html += "</table>\n</body></html>\n";
    Ok(html)
}

/// Writes `stage/documentation/index.html` (replacing the describe tool's plain page, whose text
/// it keeps as the equations), `stage/documentation/reference.png` when `reference_figure` is
/// given, and `stage/model.png`.
pub fn write(
    stage: &Path,
    model_identifier: &str,
    reference_figure: Option<&Path>,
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
    let html = page(&model_description, model_text(&old), figure)?;
    fs::write(&index, html).map_err(io(&index))?;
    let icon = stage.join("model.png");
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
        let html = page(MD, Some("x' = f(x) (1)"), false).unwrap();
        assert!(html.contains("<h1>"));
        assert!(html.contains("A &lt;robot&gt;"));
        assert!(html.contains("License: MIT OR Apache-2.0"));
        assert!(html.contains("<pre>x' = f(x) (1)</pre>"));
        assert!(html.contains("<tr><td><code>q[1]</code></td><td>output</td><td>continuous</td><td>Real</td><td>rad (display deg)</td>"));
        assert!(html.contains("<td>kg</td><td>2.5</td><td>0</td><td></td><td>link mass</td>"));
        assert!(html.contains("<td>Boolean</td><td></td><td>false</td>"));
        assert_eq!(html.matches("<tr><td>").count(), 3);
        assert!(html.contains("No reference figure"));
        assert!(page(MD, None, true).unwrap().contains("reference.png"));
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
