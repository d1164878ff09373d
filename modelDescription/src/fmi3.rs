//! FMI 3.0 `modelDescription.xml` for co-simulation, from the same [`ModelDescription`] the
//! FMI 2.0 one is written from, plus the model's array declarations ([`ArrayDecl`]).
//!
//! - A declared vector or matrix whose elements agree in type, causality, variability, initial,
//!   unit and bounds becomes one `Float64` array variable with `<Dimension start="n"/>` (two for
//!   a matrix, row-major as FMI 3.0 serializes arrays); its start values are listed in order.
//!   One whose elements differ (a robot with revolute and prismatic joints gives `q` the units
//!   rad and m) stays a set of scalar variables with the FMI 2.0 names.
//! - Value references are unique over all variables (FMI 3.0 §2.4.7): 0 is the independent
//!   variable `time`, then 1, 2, ... in declaration order. The [`Layout`] that assigns them is what
//!   the FMI 3.0 entry points use to map value references and `nValues` onto the model's values.
//! - `ModelStructure`: an `Output` per output (its `dependencies` the inputs any element depends
//!   on), an `InitialUnknown` per output and calculated parameter.
//! - The instantiation token is a UUID v5 of the description written with an empty token, like
//!   the FMI 2.0 GUID.

use std::fmt::Write as _;

use quick_xml::escape::escape;

use crate::xml::number;
use crate::{Causality, Error, Initial, Kind, ModelDescription, ScalarVariable, Variability};

/// A vector or matrix a model declared: its scalar elements are `len` consecutive entries of
/// [`ModelDescription::variables`] from `first`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayDecl {
    /// The array's name (the elements are `name[1]`, ... or `name[1,1]`, ...).
    pub name: String,
    /// The description of the whole array (the element descriptions with `{i}` read as `i`).
    pub description: String,
    /// Index of the first element in the variable list.
    pub first: usize,
    /// The extent of each dimension (one for a vector, rows and columns for a matrix).
    pub dimensions: Vec<usize>,
}

impl ArrayDecl {
    pub fn len(&self) -> usize {
        self.dimensions.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The value type of an FMI 3.0 variable of this exporter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type3 {
    Float64,
    Int32,
    Boolean,
}

/// One FMI 3.0 variable: the independent `time`, a scalar, or an array of scalars.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable3 {
    pub value_reference: u32,
    pub name: String,
    pub description: String,
    pub r#type: Type3,
    /// Indices into [`ModelDescription::variables`] of the elements, in (row-major) order; empty
    /// for `time`.
    pub elements: Vec<usize>,
    /// Empty for a scalar.
    pub dimensions: Vec<usize>,
}

impl Variable3 {
    pub fn is_time(&self) -> bool {
        self.elements.is_empty()
    }

    /// The number of values (1 for a scalar and for `time`).
    pub fn len(&self) -> usize {
        self.elements.len().max(1)
    }

    pub fn is_empty(&self) -> bool {
        false
    }
}

/// The FMI 3.0 variables of a model, indexed by value reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub variables: Vec<Variable3>,
    /// For every entry of [`ModelDescription::variables`], the FMI 3.0 variable holding it.
    pub owner: Vec<u32>,
}

/// The value reference of the independent variable `time`.
pub const TIME_VALUE_REFERENCE: u32 = 0;

/// Whether the elements of `array` can be one FMI 3.0 array variable.
fn uniform(variables: &[ScalarVariable], array: &ArrayDecl) -> bool {
    let Some(elements) = variables.get(array.first..array.first + array.len()) else {
        return false;
    };
    let first = &elements[0];
    let Kind::Real {
        unit,
        min,
        max,
        start,
        ..
    } = &first.kind
    else {
        return false;
    };
    elements.iter().all(|v| {
        matches!(&v.kind, Kind::Real { unit: u, min: lo, max: hi, start: s }
            if u == unit && lo == min && hi == max && s.is_some() == start.is_some())
            && v.causality == first.causality
            && v.variability == first.variability
            && v.initial == first.initial
    })
}

fn type_of(kind: &Kind) -> Result<Type3, Error> {
    match kind {
        Kind::Real { .. } => Ok(Type3::Float64),
        Kind::Integer { .. } => Ok(Type3::Int32),
        Kind::Boolean { .. } => Ok(Type3::Boolean),
        Kind::String { .. } => Err(Error::Xml(
            "String variables are not exported under FMI 3.0 by this crate".into(),
        )),
    }
}

/// Assigns the FMI 3.0 variables: `time`, then each scalar or uniform array in declaration order.
pub fn layout(description: &ModelDescription, arrays: &[ArrayDecl]) -> Result<Layout, Error> {
    let variables = &description.variables;
    let mut start_of: Vec<Option<&ArrayDecl>> = vec![None; variables.len()];
    for array in arrays {
        if array.len() > 1 && uniform(variables, array) {
            start_of[array.first] = Some(array);
        }
    }
    let mut out = vec![Variable3 {
        value_reference: TIME_VALUE_REFERENCE,
        name: "time".into(),
        description: "Simulation time".into(),
        r#type: Type3::Float64,
        elements: vec![],
        dimensions: vec![],
    }];
    let mut owner = vec![0; variables.len()];
    let mut index = 0;
    while index < variables.len() {
        let vr = out.len() as u32;
        let variable = match start_of[index] {
            Some(array) => Variable3 {
                value_reference: vr,
                name: array.name.clone(),
                description: array.description.clone(),
                r#type: Type3::Float64,
                elements: (array.first..array.first + array.len()).collect(),
                dimensions: array.dimensions.clone(),
            },
            None => Variable3 {
                value_reference: vr,
                name: variables[index].name.clone(),
                description: variables[index].description.clone(),
                r#type: type_of(&variables[index].kind)?,
                elements: vec![index],
                dimensions: vec![],
            },
        };
        for &element in &variable.elements {
            owner[element] = vr;
        }
        index += variable.elements.len();
        out.push(variable);
    }
    if out.iter().any(|v| v.name == "time" && !v.is_time()) {
        return Err(Error::DuplicateName {
            name: "time".into(),
        });
    }
    Ok(Layout {
        variables: out,
        owner,
    })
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

fn attribute(out: &mut String, name: &str, value: &str) {
    let _ = write!(out, " {name}=\"{}\"", escape(value));
}

/// The FMI 3.0 variables that element `index`'s output depends on, sorted.
fn dependencies(description: &ModelDescription, layout: &Layout, variable: &Variable3) -> String {
    let mut refs: Vec<u32> = variable
        .elements
        .iter()
        .flat_map(|&e| description.variables[e].depends_on.iter())
        .map(|&d| layout.owner[d])
        .collect();
    refs.sort_unstable();
    refs.dedup();
    refs.iter()
        .map(u32::to_string)
        .collect::<Vec<_>>()
        .join(" ")
}

fn write_variable(out: &mut String, description: &ModelDescription, variable: &Variable3) {
    let tag = match variable.r#type {
        Type3::Float64 => "Float64",
        Type3::Int32 => "Int32",
        Type3::Boolean => "Boolean",
    };
    out.push_str("    <");
    out.push_str(tag);
    attribute(out, "name", &variable.name);
    attribute(out, "valueReference", &variable.value_reference.to_string());
    attribute(out, "description", &variable.description);
    if variable.is_time() {
        attribute(out, "causality", "independent");
        attribute(out, "variability", "continuous");
        attribute(out, "unit", "s");
        out.push_str("/>\n");
        return;
    }
    let first = &description.variables[variable.elements[0]];
    attribute(out, "causality", causality(first.causality));
    attribute(out, "variability", variability(first.variability));
    if let Some(i) = first.initial {
        attribute(out, "initial", initial(i));
    }
    let elements = variable.elements.iter().map(|&e| &description.variables[e]);
    match &first.kind {
        Kind::Real { unit, min, max, .. } => {
            if let Some(unit) = unit {
                attribute(out, "unit", unit);
                if let Some(display) = crate::display_unit(unit) {
                    attribute(out, "displayUnit", &display.name);
                }
            }
            if let Some(min) = min {
                attribute(out, "min", &number(*min));
            }
            if let Some(max) = max {
                attribute(out, "max", &number(*max));
            }
            let starts: Option<Vec<String>> = elements
                .map(|v| match &v.kind {
                    Kind::Real { start, .. } => start.map(number),
                    _ => None,
                })
                .collect();
            if let Some(starts) = starts {
                attribute(out, "start", &starts.join(" "));
            }
        }
        Kind::Integer { min, max, start } => {
            if let Some(min) = min {
                attribute(out, "min", &min.to_string());
            }
            if let Some(max) = max {
                attribute(out, "max", &max.to_string());
            }
            if let Some(start) = start {
                attribute(out, "start", &start.to_string());
            }
        }
        Kind::Boolean { start } => {
            if let Some(start) = start {
                attribute(out, "start", if *start { "true" } else { "false" });
            }
        }
        Kind::String { .. } => unreachable!("the layout refuses String variables"),
    }
    if variable.dimensions.is_empty() {
        out.push_str("/>\n");
    } else {
        out.push_str(">\n");
        for extent in &variable.dimensions {
            let _ = writeln!(out, "      <Dimension start=\"{extent}\"/>");
        }
        let _ = writeln!(out, "    </{tag}>");
    }
}

/// Writes the FMI 3.0 description with the given instantiation token (no check; see [`to_xml`]).
pub fn write(
    description: &ModelDescription,
    layout: &Layout,
    token: &str,
) -> Result<String, Error> {
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription");
    attribute(&mut out, "fmiVersion", "3.0");
    attribute(&mut out, "modelName", &description.model_name);
    attribute(&mut out, "instantiationToken", token);
    attribute(&mut out, "description", &description.description);
    attribute(&mut out, "author", &description.author);
    attribute(&mut out, "version", &description.version);
    attribute(&mut out, "generationTool", &description.generation_tool);
    attribute(&mut out, "variableNamingConvention", "structured");
    out.push_str(">\n  <CoSimulation");
    let cs = &description.co_simulation;
    let flag = |b: bool| if b { "true" } else { "false" };
    attribute(&mut out, "modelIdentifier", &cs.model_identifier);
    attribute(
        &mut out,
        "canGetAndSetFMUState",
        flag(cs.can_get_and_set_fmu_state),
    );
    attribute(
        &mut out,
        "canSerializeFMUState",
        flag(cs.can_serialize_fmu_state),
    );
    attribute(
        &mut out,
        "canHandleVariableCommunicationStepSize",
        flag(cs.can_handle_variable_communication_step_size),
    );
    // Declared explicitly although they are the defaults: no event mode, no early return, no
    // intermediate update.
    attribute(&mut out, "hasEventMode", "false");
    attribute(&mut out, "mightReturnEarlyFromDoStep", "false");
    attribute(&mut out, "canReturnEarlyAfterIntermediateUpdate", "false");
    attribute(&mut out, "providesIntermediateUpdate", "false");
    out.push_str("/>\n");

    let mut units: Vec<&str> = description
        .variables
        .iter()
        .filter_map(|v| match &v.kind {
            Kind::Real { unit: Some(u), .. } => Some(u.as_str()),
            _ => None,
        })
        .chain(["s"])
        .collect();
    units.sort_unstable();
    units.dedup();
    out.push_str("  <UnitDefinitions>\n");
    for name in units {
        let base = crate::base_unit(name).ok_or_else(|| Error::UnknownUnit {
            name: "time".into(),
            unit: name.into(),
        })?;
        let _ = write!(out, "    <Unit name=\"{}\"", escape(name));
        if base == crate::BaseUnit::default() {
            out.push_str("/>\n");
            continue;
        }
        out.push_str(">\n      <BaseUnit");
        for (symbol, exponent) in [
            ("kg", base.kg),
            ("m", base.m),
            ("s", base.s),
            ("A", base.a),
            ("K", base.k),
            ("mol", base.mol),
            ("cd", base.cd),
            ("rad", base.rad),
        ] {
            if exponent != 0 {
                let _ = write!(out, " {symbol}=\"{exponent}\"");
            }
        }
        out.push_str("/>\n");
        if let Some(display) = crate::display_unit(name) {
            out.push_str("      <DisplayUnit");
            attribute(&mut out, "name", &display.name);
            attribute(&mut out, "factor", &number(display.factor));
            out.push_str("/>\n");
        }
        out.push_str("    </Unit>\n");
    }
    out.push_str("  </UnitDefinitions>\n  <LogCategories>\n");
    for category in &description.log_categories {
        out.push_str("    <Category");
        attribute(&mut out, "name", &category.name);
        attribute(&mut out, "description", &category.description);
        out.push_str("/>\n");
    }
    out.push_str("  </LogCategories>\n  <DefaultExperiment");
    let experiment = &description.default_experiment;
    attribute(&mut out, "startTime", &number(experiment.start_time));
    attribute(&mut out, "stopTime", &number(experiment.stop_time));
    if let Some(tolerance) = experiment.tolerance {
        attribute(&mut out, "tolerance", &number(tolerance));
    }
    attribute(&mut out, "stepSize", &number(experiment.step_size));
    out.push_str("/>\n  <ModelVariables>\n");
    for variable in &layout.variables {
        write_variable(&mut out, description, variable);
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let first_of = |v: &Variable3| v.elements.first().map(|&e| &description.variables[e]);
    for variable in &layout.variables {
        if first_of(variable).is_some_and(|v| v.causality == Causality::Output) {
            let _ = writeln!(
                out,
                "    <Output valueReference=\"{}\" dependencies=\"{}\"/>",
                variable.value_reference,
                dependencies(description, layout, variable)
            );
        }
    }
    let initial_unknowns: std::collections::HashSet<usize> =
        description.initial_unknowns().collect();
    for variable in &layout.variables {
        if variable
            .elements
            .first()
            .is_some_and(|e| initial_unknowns.contains(e))
        {
            // No `dependencies`: an initial unknown may depend on every parameter and input.
            let _ = writeln!(
                out,
                "    <InitialUnknown valueReference=\"{}\"/>",
                variable.value_reference
            );
        }
    }
    out.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    Ok(out)
}

/// The instantiation token: a UUID v5 of the FMI 3.0 description written with an empty token.
pub fn instantiation_token(
    description: &ModelDescription,
    layout: &Layout,
) -> Result<String, Error> {
    let content = write(description, layout, "")?;
    let uuid = uuid::Uuid::new_v5(&crate::GUID_NAMESPACE, content.as_bytes());
    Ok(format!("{{{uuid}}}"))
}

/// The complete FMI 3.0 `modelDescription.xml`, after the checks of
/// [`ModelDescription::check`].
pub fn to_xml(description: &ModelDescription, arrays: &[ArrayDecl]) -> Result<String, Error> {
    description.check()?;
    let layout = layout(description, arrays)?;
    let token = instantiation_token(description, &layout)?;
    write(description, &layout, &token)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CoSimulation, DefaultExperiment};

    fn real(
        name: &str,
        vr: u32,
        causality: Causality,
        unit: &str,
        start: Option<f64>,
    ) -> ScalarVariable {
        ScalarVariable {
            name: name.into(),
            value_reference: vr,
            description: format!("{name} [eq. 1]"),
            causality,
            variability: if causality == Causality::Parameter {
                Variability::Fixed
            } else {
                Variability::Continuous
            },
            initial: None,
            kind: Kind::Real {
                unit: Some(unit.into()),
                start,
                min: None,
                max: None,
            },
            depends_on: vec![],
            initial_depends_on: None,
        }
    }

    fn description() -> (ModelDescription, Vec<ArrayDecl>) {
        let mut variables = vec![
            real("u[1]", 0, Causality::Input, "V", Some(1.0)),
            real("u[2]", 1, Causality::Input, "V", Some(2.5)),
            real("y[1]", 2, Causality::Output, "rad", None),
            real("y[2]", 3, Causality::Output, "m", None),
            real("k", 4, Causality::Parameter, "1", Some(3.0)),
        ];
        variables[2].depends_on = vec![0];
        variables[3].depends_on = vec![1];
        let md = ModelDescription {
            model_name: "T".into(),
            description: "test & <check>".into(),
            author: "a".into(),
            version: "1".into(),
            copyright: "c".into(),
            license: "MIT".into(),
            generation_tool: "g".into(),
            co_simulation: CoSimulation {
                model_identifier: "T".into(),
                can_handle_variable_communication_step_size: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
            },
            log_categories: vec![],
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: 1.0,
                tolerance: None,
                step_size: 1e-3,
            },
            variables,
        };
        let arrays = vec![
            ArrayDecl {
                name: "u".into(),
                description: "input u of joint i".into(),
                first: 0,
                dimensions: vec![2],
            },
            ArrayDecl {
                name: "y".into(),
                description: "output y of joint i".into(),
                first: 2,
                dimensions: vec![2],
            },
        ];
        (md, arrays)
    }

    #[test]
    fn uniform_vectors_become_arrays_and_mixed_units_stay_scalars() {
        let (md, arrays) = description();
        let layout = layout(&md, &arrays).unwrap();
        let names: Vec<&str> = layout.variables.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["time", "u", "y[1]", "y[2]", "k"]);
        assert_eq!(layout.variables[1].elements, [0, 1]);
        assert_eq!(layout.owner, [1, 1, 2, 3, 4]);
        let xml = to_xml(&md, &arrays).unwrap();
        assert!(xml.contains("name=\"u\" valueReference=\"1\""), "{xml}");
        assert!(
            xml.contains("start=\"1 2.5\">\n      <Dimension start=\"2\"/>"),
            "{xml}"
        );
        assert!(xml.contains("<Output valueReference=\"2\" dependencies=\"1\"/>"));
        assert!(xml.contains("<InitialUnknown valueReference=\"3\"/>"));
        assert!(xml.contains("description=\"test &amp; &lt;check&gt;\""));
        assert!(xml.contains("causality=\"independent\""));
    }

    #[test]
    fn angles_are_displayed_in_degrees() {
        let (md, arrays) = description();
        let xml = to_xml(&md, &arrays).unwrap();
        assert!(
            xml.contains(
                "<Unit name=\"rad\">\n      <BaseUnit rad=\"1\"/>\n      \
                 <DisplayUnit name=\"deg\" factor=\"57.29577951308232\"/>\n    </Unit>"
            ),
            "{xml}"
        );
        assert!(
            xml.contains(
                "name=\"y[1]\" valueReference=\"2\" description=\"y[1] [eq. 1]\" \
                 causality=\"output\" variability=\"continuous\" unit=\"rad\" displayUnit=\"deg\""
            ),
            "{xml}"
        );
        assert_eq!(xml.matches("displayUnit=").count(), 1, "{xml}");
    }

    #[test]
    fn the_token_follows_the_content() {
        let (md, arrays) = description();
        let a = instantiation_token(&md, &layout(&md, &arrays).unwrap()).unwrap();
        let mut other = md.clone();
        other.variables[4].description = "another meaning".into();
        let b = instantiation_token(&other, &layout(&other, &arrays).unwrap()).unwrap();
        assert_ne!(a, b);
        assert_ne!(a, md.guid().unwrap(), "FMI 2.0 and 3.0 descriptions differ");
        assert_eq!(a.len(), 38);
    }
}
