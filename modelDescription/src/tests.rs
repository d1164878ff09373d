use super::*;

fn real(
    name: &str,
    causality: Causality,
    variability: Variability,
    start: Option<f64>,
) -> ScalarVariable {
    ScalarVariable {
        name: name.into(),
        value_reference: 0,
        description: format!("the variable {name}"),
        causality,
        variability,
        initial: None,
        kind: Kind::Real {
            unit: Some("rad".into()),
            start,
            min: None,
            max: None,
        },
        depends_on: vec![],
        initial_depends_on: None,
    }
}

fn example() -> ModelDescription {
    let mut variables = vec![
        real("k", Causality::Parameter, Variability::Fixed, Some(2.0)),
        real("u", Causality::Input, Variability::Continuous, Some(0.0)),
        real("y", Causality::Output, Variability::Continuous, None),
        real("x", Causality::Output, Variability::Continuous, None),
    ];
    for (i, v) in variables.iter_mut().enumerate() {
        v.value_reference = i as u32;
    }
    variables[2].depends_on = vec![1];
    ModelDescription {
        model_name: "Example".into(),
        description: "an example".into(),
        author: "test".into(),
        version: "1".into(),
        copyright: "Copyright (c) test".into(),
        license: "MIT".into(),
        generation_tool: "test".into(),
        co_simulation: CoSimulation {
            model_identifier: "Example".into(),
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
        },
        log_categories: vec![LogCategory {
            name: "logAll".into(),
            description: "everything".into(),
        }],
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            tolerance: None,
            step_size: 1e-3,
        },
        variables,
    }
}

#[test]
fn model_structure_is_derived_from_causality_and_dependencies() {
    let xml = example().to_xml().unwrap();
    let parsed = xml::parse(&xml).unwrap();
    let outputs = parsed.model_structure.outputs.unwrap().unknowns;
    assert_eq!(outputs.len(), 2, "every output appears in Outputs");
    assert_eq!(outputs[0].index, 3);
    assert_eq!(outputs[0].dependencies.as_deref(), Some("2"));
    assert_eq!(outputs[1].index, 4);
    assert_eq!(outputs[1].dependencies.as_deref(), Some(""));
    let initial: Vec<usize> = parsed
        .model_structure
        .initial_unknowns
        .unwrap()
        .unknowns
        .iter()
        .map(|u| u.index)
        .collect();
    assert_eq!(
        initial,
        vec![3, 4],
        "calculated outputs are initial unknowns"
    );
}

#[test]
fn exact_outputs_are_not_initial_unknowns() {
    let mut description = example();
    description.variables[3].initial = Some(Initial::Exact);
    description.variables[3].kind = Kind::Real {
        unit: None,
        start: Some(1.0),
        min: None,
        max: None,
    };
    let xml = description.to_xml().unwrap();
    let parsed = xml::parse(&xml).unwrap();
    let initial: Vec<usize> = parsed
        .model_structure
        .initial_unknowns
        .unwrap()
        .unknowns
        .iter()
        .map(|u| u.index)
        .collect();
    assert_eq!(initial, vec![3]);
}

#[test]
fn start_values_on_calculated_outputs_are_rejected() {
    let mut description = example();
    description.variables[2].kind = Kind::Real {
        unit: None,
        start: Some(0.0),
        min: None,
        max: None,
    };
    assert!(matches!(description.to_xml(), Err(Error::Variable { name, .. }) if name == "y"));
}

#[test]
fn inputs_and_parameters_need_start_values() {
    let mut description = example();
    description.variables[1].kind = Kind::Real {
        unit: None,
        start: None,
        min: None,
        max: None,
    };
    assert!(matches!(description.check(), Err(Error::Variable { name, .. }) if name == "u"));
    let mut description = example();
    description.variables[0].kind = Kind::Real {
        unit: None,
        start: None,
        min: None,
        max: None,
    };
    assert!(matches!(description.check(), Err(Error::Variable { name, .. }) if name == "k"));
}

#[test]
fn dependencies_must_name_inputs() {
    let mut description = example();
    description.variables[2].depends_on = vec![0];
    assert!(description.check().is_err());
}

#[test]
fn duplicate_names_and_references_are_rejected() {
    let mut description = example();
    description.variables[3].name = "y".into();
    assert!(matches!(
        description.check(),
        Err(Error::DuplicateName { .. })
    ));
    let mut description = example();
    description.variables[3].value_reference = 2;
    assert!(matches!(
        description.check(),
        Err(Error::DuplicateValueReference {
            value_reference: 2,
            ..
        })
    ));
}

#[test]
fn guid_follows_content() {
    let a = example();
    let mut b = example();
    assert_eq!(a.guid().unwrap(), b.guid().unwrap());
    b.variables[0].kind = Kind::Real {
        unit: Some("rad".into()),
        start: Some(3.0),
        min: None,
        max: None,
    };
    assert_ne!(a.guid().unwrap(), b.guid().unwrap());
    let xml = a.to_xml().unwrap();
    assert!(xml.contains(&a.guid().unwrap()));
}

#[test]
fn units_are_declared_and_text_is_escaped() {
    let mut description = example();
    description.description = "a < b & \"c\"".into();
    let xml = description.to_xml().unwrap();
    assert!(xml.contains("<Unit name=\"rad\">"), "{xml}");
    assert!(xml.contains("rad=\"1\""));
    let parsed = xml::parse(&xml).unwrap();
    assert_eq!(parsed.description, "a < b & \"c\"");
    assert_eq!(parsed.model_variables.variables.len(), 4);
}

#[test]
fn angles_are_displayed_in_degrees() {
    let xml = example().to_xml().unwrap();
    let parsed = xml::parse(&xml).unwrap();
    let units = parsed.unit_definitions.unwrap().units;
    let rad = units.iter().find(|u| u.name == "rad").unwrap();
    let display = rad.display_unit.as_ref().unwrap();
    assert_eq!(display.name, "deg");
    assert_eq!(
        display.factor.parse::<f64>().unwrap(),
        180.0 / std::f64::consts::PI
    );
    let xml::KindXml::Real(angle) = &parsed.model_variables.variables[0].kind else {
        panic!("variable 0 is a Real");
    };
    assert_eq!(angle.unit.as_deref(), Some("rad"));
    assert_eq!(angle.display_unit.as_deref(), Some("deg"));
    // A unit other than an angle has no display unit, on the unit or on the variable.
    let mut description = example();
    for variable in &mut description.variables {
        if let Kind::Real { unit, .. } = &mut variable.kind {
            *unit = Some("N.m/rad".into());
        }
    }
    let xml = description.to_xml().unwrap();
    assert!(
        !xml.contains("DisplayUnit") && !xml.contains("displayUnit"),
        "{xml}"
    );
}

#[test]
fn unknown_units_are_rejected() {
    let mut description = example();
    description.variables[0].kind = Kind::Real {
        unit: Some("parsec".into()),
        start: Some(1.0),
        min: None,
        max: None,
    };
    assert!(matches!(
        description.check(),
        Err(Error::UnknownUnit { .. })
    ));
}

#[test]
fn reals_are_written_compactly_and_exactly() {
    for x in [
        0.0,
        1.0,
        -2.5,
        0.001,
        4.3e-5,
        1e-300,
        f64::MAX,
        f64::MIN_POSITIVE,
        0.1 + 0.2,
        123456.789,
    ] {
        let text = xml::number(x);
        assert!(text.len() <= 24, "{text}");
        assert_eq!(
            text.parse::<f64>().unwrap().to_bits(),
            x.to_bits(),
            "{text}"
        );
    }
    assert_eq!(xml::number(0.001), "0.001");
    assert_eq!(xml::number(1e-300), "1e-300");
}

fn initial_dependencies(description: &ModelDescription) -> Vec<(usize, Option<String>)> {
    let xml = description.to_xml().unwrap();
    xml::parse(&xml)
        .unwrap()
        .model_structure
        .initial_unknowns
        .unwrap()
        .unknowns
        .into_iter()
        .map(|u| (u.index, u.dependencies))
        .collect()
}

#[test]
fn initial_unknowns_list_their_declared_dependencies() {
    let mut description = example();
    // y = k u at initialization; x is a constant computed from nothing.
    description.variables[2].initial_depends_on = Some(vec![0, 1]);
    description.variables[3].initial_depends_on = Some(vec![]);
    assert_eq!(
        initial_dependencies(&description),
        vec![(3, Some("1 2".into())), (4, Some(String::new()))]
    );
    let xml = description.to_xml().unwrap();
    assert!(
        xml.contains(r#"<Unknown index="4" dependencies=""/>"#),
        "{xml}"
    );
}

#[test]
fn undeclared_initial_dependencies_are_left_to_the_fmi_default() {
    assert_eq!(
        initial_dependencies(&example()),
        vec![(3, None), (4, None)],
        "no attribute: FMI reads `depends on every known`"
    );
}

#[test]
fn initial_dependencies_must_be_knowns_and_only_on_initial_unknowns() {
    let mut description = example();
    // x depends on y, which is itself an unknown at initialization
    description.variables[3].initial_depends_on = Some(vec![2]);
    assert!(matches!(description.check(), Err(Error::Variable { name, .. }) if name == "x"));
    let mut description = example();
    description.variables[3].initial_depends_on = Some(vec![99]);
    assert!(matches!(description.check(), Err(Error::Variable { name, .. }) if name == "x"));
    // a parameter is a known, not an initial unknown
    let mut description = example();
    description.variables[0].initial_depends_on = Some(vec![1]);
    assert!(matches!(description.check(), Err(Error::Variable { name, .. }) if name == "k"));
    // an exact output (a start value) is not an initial unknown either
    let mut description = example();
    description.variables[3].initial = Some(Initial::Exact);
    description.variables[3].kind = Kind::Real {
        unit: None,
        start: Some(1.0),
        min: None,
        max: None,
    };
    description.variables[3].initial_depends_on = Some(vec![]);
    assert!(matches!(description.check(), Err(Error::Variable { name, .. }) if name == "x"));
}
