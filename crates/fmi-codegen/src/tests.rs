//! The parser's typed fields, each refusal with its message, and the generator's items.

use crate::guid::guid_of_template;
use crate::*;

/// A small description with one variable of each kind the models use. One element per
/// line, so the refusals' line numbers can be read off.
const MINI: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Mini" guid="{{GUID}}">
  <CoSimulation modelIdentifier="Mini" canInterpolateInputs="true" maxOutputDerivativeOrder="1"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode" description="how">
      <Enumeration>
        <Item name="fast" value="1"/>
        <Item name="slow" value="2" description="carefully"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logAll" description="everything"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="1" causality="input" description="in">
      <Real unit="m" displayUnit="mm" start="5e-4"/>
    </ScalarVariable>
    <ScalarVariable name="p" valueReference="2" causality="parameter" variability="fixed" initial="exact">
      <Real start="2" min="0" max="1e6"/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="3" causality="parameter" variability="fixed">
      <Enumeration declaredType="Mode" start="2"/>
    </ScalarVariable>
    <ScalarVariable name="q" valueReference="4" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="5" causality="output">
      <Real unit="m"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;

/// MINI with `from` replaced by `to` (which must occur).
fn edited(from: &str, to: &str) -> String {
    assert!(MINI.contains(from), "{from}");
    MINI.replacen(from, to, 1)
}

/// The message with which reading refuses `text`.
fn parse_refusal(text: &str) -> String {
    Description::parse(text).expect_err("refused").to_string()
}

/// The message with which the checks refuse `text`, which must read.
fn check_refusal(text: &str) -> String {
    Description::parse(text)
        .unwrap()
        .check()
        .expect_err("refused")
        .to_string()
}

#[test]
fn typed_fields() {
    let d = Description::parse(MINI).unwrap();
    d.check().unwrap();
    assert_eq!(d.model_name, "Mini");
    assert_eq!(d.model_identifier, "Mini");
    assert_eq!(d.guid, guid_of_template(MINI));
    assert_eq!(
        d.capabilities,
        Capabilities {
            can_interpolate_inputs: true,
            max_output_derivative_order: 1,
            provides_directional_derivative: false,
        }
    );
    assert_eq!(
        d.default_experiment,
        DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(10.0),
            tolerance: None,
            step_size: Some(0.01),
        }
    );
    assert_eq!(d.units, ["m"]);
    assert_eq!(d.log_categories[0].name, "logAll");
    assert_eq!(d.log_categories[0].description, "everything");
    let mode = d.simple_type("Mode").unwrap();
    assert_eq!(
        (mode.base_type, mode.description.as_str()),
        (BaseType::Enumeration, "how")
    );
    assert_eq!(
        mode.items,
        [
            Item {
                name: "fast".into(),
                value: 1,
                description: String::new()
            },
            Item {
                name: "slow".into(),
                value: 2,
                description: "carefully".into()
            },
        ]
    );

    let u = d.variable("u").unwrap();
    assert_eq!(
        (u.index, u.value_reference, u.description.as_str()),
        (1, 1, "in")
    );
    assert_eq!(
        (u.causality, u.variability, u.initial),
        (Causality::Input, Variability::Continuous, None)
    );
    assert_eq!(
        (u.unit.as_deref(), u.display_unit.as_deref()),
        (Some("m"), Some("mm"))
    );
    // The value for the code, the author's text for the documentation.
    assert_eq!(
        u.start,
        Some(Number {
            value: 5e-4,
            text: "5e-4".into()
        })
    );
    assert_eq!(u.effective_initial(), None);

    let p = d.variable("p").unwrap();
    assert_eq!(
        (p.causality, p.variability, p.initial),
        (
            Causality::Parameter,
            Variability::Fixed,
            Some(Initial::Exact)
        )
    );
    assert_eq!(p.max.as_ref().map(|n| n.value), Some(1e6));

    let m = d.variable("mode").unwrap();
    assert_eq!(
        (m.base_type, m.declared_type.as_deref()),
        (BaseType::Enumeration, Some("Mode"))
    );
    assert_eq!(m.base_type.access(), BaseType::Integer);
    assert_eq!(m.start.as_ref().map(|n| n.value), Some(2.0));
    assert_eq!(
        m.effective_initial(),
        Some(Initial::Exact),
        "a parameter's default"
    );
    assert_eq!(d.items(m).len(), 2);
    assert!(d.items(u).is_empty());

    let y = d.by_index(5);
    assert_eq!(
        (y.name.as_str(), y.causality, y.initial),
        ("y", Causality::Output, None)
    );
    assert_eq!(
        y.effective_initial(),
        Some(Initial::Calculated),
        "an output's default"
    );

    let s = &d.model_structure;
    assert_eq!(
        s.outputs,
        [Unknown {
            index: 5,
            dependencies: Some(vec![1]),
            dependencies_kind: Some(vec![DependencyKind::Dependent]),
        }]
    );
    assert!(s.derivatives.is_empty());
    let initial: Vec<_> = s
        .initial_unknowns
        .iter()
        .map(|u| (u.index, u.dependencies.clone()))
        .collect();
    assert_eq!(initial, [(4, None), (5, None)]);
}

#[test]
fn annotations_are_skipped() {
    let annotations =
        r#"<Annotations><Tool name="t"><Unknown index="99"/><Item name="x"/></Tool></Annotations>"#;
    let text = edited(
        r#"<Real start="2" min="0" max="1e6"/>"#,
        &format!(r#"<Real start="2" min="0" max="1e6"/>{annotations}"#),
    )
    .replace(
        "</fmiModelDescription>",
        &format!("<VendorAnnotations>{annotations}</VendorAnnotations></fmiModelDescription>"),
    );
    let mut d = Description::parse(&text).unwrap();
    assert_ne!(d.guid, guid_of_template(MINI), "another text, another GUID");
    d.guid = guid_of_template(MINI);
    assert_eq!(d, Description::parse(MINI).unwrap());
}

#[test]
fn a_packaged_description_keeps_its_guid() {
    let d = Description::parse(&MINI.replace("{{GUID}}", "{1234}")).unwrap();
    assert_eq!(d.guid, "{1234}");
}

#[test]
fn every_model_of_the_workspace_reads_and_passes_the_checks() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    for (dir, id, variables) in [
        ("", "WheelsetBogie", 51),
        ("/crates/traction-drive", "TractionDrive", 17),
        ("/crates/traction-control", "TractionControl", 19),
    ] {
        let text = std::fs::read_to_string(format!("{root}{dir}/modelDescription.xml.in")).unwrap();
        let d = Description::parse(&text).unwrap();
        d.check().unwrap_or_else(|e| panic!("{id}: {e}"));
        assert_eq!(
            (d.model_identifier.as_str(), d.variables.len()),
            (id, variables)
        );
        assert_eq!(d.guid, guid_of_template(&text));
        assert!(d
            .variables
            .iter()
            .enumerate()
            .all(|(i, v)| v.index == i + 1));
    }
}

#[test]
fn wheelset_bogie_in_types() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../modelDescription.xml.in"
    ))
    .unwrap();
    let d = Description::parse(&text).unwrap();
    let solver = d.variable("solver").unwrap();
    assert_eq!(
        (solver.base_type, solver.value_reference),
        (BaseType::Enumeration, 14)
    );
    let items: Vec<_> = d
        .items(solver)
        .iter()
        .map(|i| (i.name.as_str(), i.value))
        .collect();
    assert_eq!(
        items,
        [
            ("exact", 1),
            ("perturbation", 2),
            ("steadyState", 3),
            ("perturbationCorrected", 4)
        ]
    );
    assert_eq!(d.default_experiment.tolerance, Some(1e-8));
    assert_eq!(
        d.variable("omega").unwrap().causality,
        Causality::CalculatedParameter
    );
    // 11 of the paper's model, and creepage, slip_velocity, adhesion_utilization.
    assert_eq!(d.model_structure.outputs.len(), 14);
    // The calculated parameters and outputs, and the five state derivatives.
    assert_eq!(d.model_structure.initial_unknowns.len(), 24);
    let states: Vec<_> = d
        .states()
        .iter()
        .map(|(s, der)| (s.name.as_str(), der.name.as_str()))
        .collect();
    assert_eq!(
        states,
        [
            ("x1", "der(x1)"),
            ("v1", "der(v1)"),
            ("x", "der(x)"),
            ("x_dot", "der(x_dot)"),
            ("v_fund", "der(v_fund)")
        ]
    );
    let contact = d.variable("contact").unwrap();
    assert_eq!(
        (contact.base_type, contact.value_reference),
        (BaseType::Enumeration, 40)
    );
    let items: Vec<_> = d.items(contact).iter().map(|i| i.name.as_str()).collect();
    assert_eq!(items, ["pureRolling", "creep"]);
    assert_eq!(
        d.variable("e").unwrap().start.as_ref().unwrap().text,
        "5e-4"
    );
}

#[test]
fn reading_refusals() {
    let cases = [
        (
            edited("</ModelVariables>", "</ModelVariable>"),
            "malformed XML",
        ),
        (
            edited(r#"name="p" valueReference="2""#, r#"name="p""#),
            "line 23: variable p without valueReference",
        ),
        (
            edited(r#"valueReference="2""#, r#"valueReference="two""#),
            r#"line 23: valueReference "two" of variable p is not valid"#,
        ),
        (
            edited(r#"causality="input""#, r#"causality="in""#),
            r#"line 20: unknown causality "in" of variable u"#,
        ),
        (
            edited(
                r#"variability="fixed" initial="exact""#,
                r#"variability="fixed" initial="exactly""#,
            ),
            r#"line 23: unknown initial "exactly" of variable p"#,
        ),
        (
            edited(r#"<Real start="2" min="0" max="1e6"/>"#, ""),
            "line 25: ScalarVariable p has no type element",
        ),
        (
            edited(
                r#"<Real start="2" min="0" max="1e6"/>"#,
                r#"<Boolean start="true"/>"#,
            ),
            "line 24: variable p: Boolean variables are not supported",
        ),
        (
            edited(
                r#"declaredType="Mode" start="2""#,
                r#"declaredType="Mode" start="1.5""#,
            ),
            r#"line 27: start "1.5" of variable mode is not valid"#,
        ),
        (
            edited(r#"<Real unit="m"/>"#, r#"<Real unit="m" min="lots"/>"#),
            r#"line 33: min "lots" of variable y is not valid"#,
        ),
        (
            edited(r#"<Item name="fast" value="1"/>"#, r#"<Item name="fast"/>"#),
            "line 10: item fast of Mode without value",
        ),
        (
            edited(
                "<LogCategories>",
                r#"<LogCategories><Item name="x" value="1"/>"#,
            ),
            "line 15: Item outside a SimpleType's Enumeration",
        ),
        (
            edited("<Outputs>", r#"<Unknown index="5"/><Outputs>"#),
            "line 37: Unknown outside Outputs, Derivatives or InitialUnknowns",
        ),
        (
            edited(r#"<Unknown index="4"/>"#, r#"<Unknown index="6"/>"#),
            "ModelStructure names index 6, but the variables are 1..=5",
        ),
        (
            edited(
                r#"dependencies="1" dependenciesKind="dependent""#,
                r#"dependencies="0""#,
            ),
            "ModelStructure names index 0, but the variables are 1..=5",
        ),
        (
            edited(
                r#"dependenciesKind="dependent""#,
                r#"dependenciesKind="loosely""#,
            ),
            r#"line 38: dependenciesKind entry "loosely" is not valid"#,
        ),
        (
            edited(
                r#"canInterpolateInputs="true""#,
                r#"canInterpolateInputs="yes""#,
            ),
            r#"line 3: canInterpolateInputs "yes" is not a boolean"#,
        ),
        (
            edited(
                r#"<CoSimulation modelIdentifier="Mini" "#,
                r#"<ModelExchange modelIdentifier="Mini" "#,
            ),
            "no CoSimulation element: only Co-Simulation FMUs are described",
        ),
    ];
    for (text, message) in cases {
        let got = parse_refusal(&text);
        assert!(got.contains(message), "{got:?} should say {message:?}");
    }
}

#[test]
fn check_refusals() {
    let cases = [
        (
            edited(r#"valueReference="4""#, r#"valueReference="2""#),
            "duplicate value reference 2 (q and p)",
        ),
        (
            edited(r#"<Real unit="m"/>"#, r#"<Real unit="km"/>"#),
            "unit km of y is not declared",
        ),
        (
            edited(r#"declaredType="Mode" "#, ""),
            "Enumeration mode needs a declaredType",
        ),
        (
            edited(r#"declaredType="Mode""#, r#"declaredType="Gear""#),
            "unknown enumeration type Gear of mode",
        ),
        (
            edited(
                r#"<Item name="fast" value="1"/>
        <Item name="slow" value="2" description="carefully"/>"#,
                "",
            ),
            "enumeration type Mode of mode has no items",
        ),
        (
            edited(
                r#"<Real unit="m" displayUnit="mm" start="5e-4"/>"#,
                r#"<Real unit="m"/>"#,
            ),
            "input u needs a start value",
        ),
        (
            edited(
                r#"causality="input""#,
                r#"causality="input" initial="exact""#,
            ),
            "input u must not have initial",
        ),
        (
            edited(r#"<Real start="2" min="0" max="1e6"/>"#, "<Real/>"),
            "parameter p needs a start value",
        ),
        (
            edited(
                r#"variability="fixed" initial="exact""#,
                r#"variability="constant" initial="exact""#,
            ),
            "parameter p is constant",
        ),
        (
            edited("<Real/>", r#"<Real start="1"/>"#),
            "calculated q must not have a start",
        ),
        // Without `initial`, an output is calculated: a start is refused all the same.
        (
            edited(r#"<Real unit="m"/>"#, r#"<Real unit="m" start="0"/>"#),
            "calculated y must not have a start",
        ),
        (
            edited(
                r#"<Unknown index="5" dependencies="1" dependenciesKind="dependent"/>"#,
                "",
            ),
            "ModelStructure/Outputs must list y",
        ),
        (
            edited(r#"<Outputs>"#, r#"<Outputs><Unknown index="4"/>"#),
            "ModelStructure/Outputs must not list q",
        ),
        (
            edited(r#"<Outputs>"#, r#"<Outputs><Unknown index="5"/>"#),
            "ModelStructure/Outputs lists y twice",
        ),
        (
            edited(
                r#"dependencies="1" dependenciesKind="dependent""#,
                r#"dependencies="2""#,
            ),
            "output y depends on p, which is neither an input nor a state",
        ),
        (
            edited(r#"<Unknown index="4"/>"#, ""),
            "ModelStructure/InitialUnknowns must list q",
        ),
        (
            edited(
                r#"<Unknown index="4"/>"#,
                r#"<Unknown index="4"/><Unknown index="1"/>"#,
            ),
            "ModelStructure/InitialUnknowns must not list u",
        ),
        // An output of initial="exact" is known before initialization: not an unknown.
        (
            edited(
                r#"causality="output">"#,
                r#"causality="output" initial="exact">"#,
            ),
            "ModelStructure/InitialUnknowns must not list y",
        ),
    ];
    for (text, message) in cases {
        assert_eq!(check_refusal(&text), message);
    }
}

#[test]
fn generated_items() {
    let d = Description::parse(MINI).unwrap();
    let code = generate(&d);
    for item in [
        "pub const MODEL_IDENTIFIER: &str = \"Mini\";",
        &format!("pub const GUID: &str = {:?};", guid_of_template(MINI)),
        "pub const CAN_INTERPOLATE_INPUTS: bool = true;",
        "pub const MAX_OUTPUT_DERIVATIVE_ORDER: u32 = 1;",
        "pub const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = false;",
        // The standard's default tolerance when the description gives none.
        "pub const DEFAULT_TOLERANCE: f64 = 1e-6_f64;",
        "pub const LOG_CATEGORIES: &[&str] = &[\"logAll\"];",
        "pub mod mode {",
        "    pub const slow: i32 = 2;",
        "    pub const ITEMS: &[(&str, i32)] = &[(\"fast\", 1), (\"slow\", 2)];",
        "VarInfo { index: 1, name: \"u\", value_reference: 1, base_type: BaseType::Real, causality: Causality::Input, variability: Variability::Continuous, start: Some(0.0005_f64), min: None, max: None, items: &[], unit: \"m\", description: \"in\", derivative_of: None },",
        // An enumeration's range is its items' when not declared.
        "base_type: BaseType::Integer, causality: Causality::Parameter, variability: Variability::Fixed, start: Some(2.0_f64), min: Some(1.0_f64), max: Some(2.0_f64), items: mode::ITEMS,",
        "causality: Causality::CalculatedParameter,",
        "    pub const y: u32 = 5;",
        "pub const OUTPUTS: &[u32] = &[5];",
        "pub const INPUTS: &[u32] = &[1];",
        "pub const DEPENDENCIES: &[(u32, u32)] = &[(5, 1)];",
        "    pub mode: i32,",
        "        mode: 2,",
        "        q: 0.0_f64,",
        // The lookup by table: the variable by value reference.
        "static INTEGER: &[Option<&VarInfo>] = &[None, None, None, Some(&VARIABLES[2])];",
        "            4 => Some(self.q),",
        "            3 => self.mode = value,",
        "        e.i32(self.mode);",
        "            p: d.f64(\"p\")?,",
        "            mode: d.i32()?,",
    ] {
        assert!(code.contains(item), "no {item:?} in\n{code}");
    }
    // Fields: reals first, then integers, the order of the serialized state.
    let p = code.find("    pub p: f64,").unwrap();
    let q = code.find("    pub q: f64,").unwrap();
    let mode = code.find("    pub mode: i32,").unwrap();
    assert!(p < q && q < mode);
}

#[test]
fn value_references_too_large_for_a_table_get_a_match() {
    let text = edited(
        r#"<ScalarVariable name="mode" valueReference="3" causality="parameter""#,
        r#"<ScalarVariable name="mode" valueReference="5000" causality="parameter""#,
    );
    let code = generate(&Description::parse(&text).unwrap());
    assert!(code.contains("(BaseType::Integer, 5000) => 2,"), "{code}");
    assert!(!code.contains("static INTEGER"), "{code}");
}

#[test]
fn a_model_without_integers_gets_empty_accessors() {
    let text = edited(
        r#"<ScalarVariable name="mode" valueReference="3" causality="parameter" variability="fixed">
      <Enumeration declaredType="Mode" start="2"/>
    </ScalarVariable>"#,
        r#"<ScalarVariable name="mode" valueReference="3" causality="parameter" variability="fixed">
      <Real start="2"/>
    </ScalarVariable>"#,
    );
    let code = generate(&Description::parse(&text).unwrap());
    assert!(
        code.contains("fn get_integer(&self, _vr: u32) -> Option<i32> { None }"),
        "{code}"
    );
}

/// MINI with a Model Exchange interface: a continuous state `s` (a local) and its
/// derivative `der(s)`, declared in ModelStructure/Derivatives, both initial unknowns.
fn mini_me() -> String {
    edited(
        r#"maxOutputDerivativeOrder="1"/>"#,
        r#"maxOutputDerivativeOrder="1"/><ModelExchange modelIdentifier="Mini" providesDirectionalDerivative="true" completedIntegratorStepNotNeeded="true"/>"#,
    )
    .replacen(
        "  </ModelVariables>",
        r#"    <ScalarVariable name="s" valueReference="6" causality="local" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="der(s)" valueReference="7" causality="local" variability="continuous" initial="calculated">
      <Real derivative="6"/>
    </ScalarVariable>
  </ModelVariables>"#,
        1,
    )
    .replacen(
        "    <InitialUnknowns>",
        r#"    <Derivatives>
      <Unknown index="7" dependencies="1 6"/>
    </Derivatives>
    <InitialUnknowns>"#,
        1,
    )
    .replacen(
        r#"      <Unknown index="5"/>
    </InitialUnknowns>"#,
        r#"      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
    </InitialUnknowns>"#,
        1,
    )
}

/// `mini_me()` with `from` replaced by `to` (which must occur).
fn me_edited(from: &str, to: &str) -> String {
    let text = mini_me();
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

#[test]
fn model_exchange_fields() {
    let text = mini_me();
    let d = Description::parse(&text).unwrap();
    d.check().unwrap();
    assert_eq!(
        d.model_exchange,
        Some(ModelExchange {
            model_identifier: "Mini".into(),
            provides_directional_derivative: true,
            completed_integrator_step_not_needed: true,
        })
    );
    assert_eq!(d.number_of_event_indicators, 0);
    let (s, der) = (d.variable("s").unwrap(), d.variable("der(s)").unwrap());
    assert_eq!((s.derivative, der.derivative), (None, Some(6)));
    assert_eq!(
        d.model_structure.derivatives,
        [Unknown {
            index: 7,
            dependencies: Some(vec![1, 6]),
            dependencies_kind: None,
        }]
    );
    let states: Vec<_> = d
        .states()
        .iter()
        .map(|(s, der)| (s.name.as_str(), der.name.as_str()))
        .collect();
    assert_eq!(states, [("s", "der(s)")]);
    // Without the element (MINI): no Model Exchange, no states.
    let cs = Description::parse(MINI).unwrap();
    assert_eq!((&cs.model_exchange, cs.states().len()), (&None, 0));
    // An explicit count of zero event indicators is read.
    let zero = me_edited(
        r#"modelName="Mini""#,
        r#"modelName="Mini" numberOfEventIndicators="0""#,
    );
    Description::parse(&zero).unwrap().check().unwrap();
}

#[test]
fn model_exchange_reading_refusals() {
    let cases = [
        (
            me_edited(r#"<Real derivative="6"/>"#, r#"<Real derivative="9"/>"#),
            "der(s): derivative = 9 names no variable (the variables are 1..=7)",
        ),
        (
            me_edited(r#"<Real derivative="6"/>"#, r#"<Real derivative="0"/>"#),
            "der(s): derivative = 0 names no variable (the variables are 1..=7)",
        ),
        (
            me_edited(r#"<Real derivative="6"/>"#, r#"<Real derivative="s"/>"#),
            r#"derivative "s" of variable der(s) is not valid"#,
        ),
        (
            me_edited(
                r#"<ModelExchange modelIdentifier="Mini" "#,
                "<ModelExchange ",
            ),
            "ModelExchange without modelIdentifier",
        ),
        (
            me_edited(
                r#"providesDirectionalDerivative="true" completed"#,
                r#"providesDirectionalDerivative="maybe" completed"#,
            ),
            r#"providesDirectionalDerivative "maybe" is not a boolean"#,
        ),
        (
            me_edited(
                r#"modelName="Mini""#,
                r#"modelName="Mini" numberOfEventIndicators="none""#,
            ),
            r#"numberOfEventIndicators "none" of fmiModelDescription is not valid"#,
        ),
    ];
    for (text, message) in cases {
        let got = parse_refusal(&text);
        assert!(got.contains(message), "{got:?} should say {message:?}");
    }
}

#[test]
fn model_exchange_check_refusals() {
    let der_unknown = r#"<Unknown index="7" dependencies="1 6"/>"#;
    let cases = [
        (
            me_edited(
                r#"<ModelExchange modelIdentifier="Mini""#,
                r#"<ModelExchange modelIdentifier="Maxi""#,
            ),
            "ModelExchange modelIdentifier Maxi differs from CoSimulation's Mini: one binary serves both",
        ),
        (
            me_edited(
                r#"modelName="Mini""#,
                r#"modelName="Mini" numberOfEventIndicators="2""#,
            ),
            "numberOfEventIndicators = 2: the FMI layer serves no event indicators",
        ),
        (
            me_edited(
                r#"<ModelExchange modelIdentifier="Mini" providesDirectionalDerivative="true" completedIntegratorStepNotNeeded="true"/>"#,
                "",
            ),
            "continuous states (derivative attributes) need a ModelExchange element",
        ),
        (
            me_edited(der_unknown, ""),
            "ModelStructure/Derivatives must list der(s)",
        ),
        (
            me_edited(der_unknown, &format!(r#"{der_unknown}<Unknown index="6"/>"#)),
            "ModelStructure/Derivatives must not list s",
        ),
        (
            me_edited(der_unknown, &format!("{der_unknown}{der_unknown}")),
            "ModelStructure/Derivatives lists der(s) twice",
        ),
        (
            me_edited(r#"dependencies="1 6""#, r#"dependencies="1 2""#),
            "derivative der(s) depends on p, which is neither a state nor an input",
        ),
        (
            me_edited(r#"name="der(s)" valueReference="7" causality="local""#, r#"name="der(s)" valueReference="7" causality="output""#)
                .replacen(
                    r#"<Outputs>"#,
                    r#"<Outputs><Unknown index="7"/>"#,
                    1,
                ),
            "derivative der(s) must be a continuous Real local",
        ),
        (
            me_edited(r#"<Real derivative="6"/>"#, r#"<Real derivative="1"/>"#),
            "der(s) is the derivative of u, which must be a continuous Real state (no input, parameter or derivative)",
        ),
        (
            me_edited(r#"<Real derivative="6"/>"#, r#"<Real derivative="7"/>"#),
            "der(s) is the derivative of der(s), which must be a continuous Real state (no input, parameter or derivative)",
        ),
        (
            me_edited(
                r#"name="s" valueReference="6" causality="local" variability="continuous" initial="calculated">
      <Real unit="m"/>"#,
                r#"name="s" valueReference="6" causality="local" variability="continuous" initial="calculated">
      <Real unit="m" derivative="6"/>"#,
            )
            .replacen(
                r#"<Derivatives>"#,
                r#"<Derivatives><Unknown index="6"/>"#,
                1,
            ),
            "s is the derivative of s, which must be a continuous Real state (no input, parameter or derivative)",
        ),
        // A second derivative of s: a state, listed in order, each valid on its own.
        (
            me_edited(
                "  </ModelVariables>",
                r#"    <ScalarVariable name="der2(s)" valueReference="8" causality="local" variability="continuous" initial="calculated">
      <Real derivative="6"/>
    </ScalarVariable>
  </ModelVariables>"#,
            )
            .replacen(der_unknown, &format!(r#"{der_unknown}<Unknown index="8"/>"#), 1)
            .replacen(
                r#"<Unknown index="7"/>
    </InitialUnknowns>"#,
                r#"<Unknown index="7"/><Unknown index="8"/>
    </InitialUnknowns>"#,
                1,
            ),
            "two derivatives of s",
        ),
        (
            me_edited(r#"      <Unknown index="6"/>
"#, ""),
            "ModelStructure/InitialUnknowns must list s",
        ),
        (
            me_edited(r#"      <Unknown index="7"/>
"#, ""),
            "ModelStructure/InitialUnknowns must list der(s)",
        ),
    ];
    for (text, message) in cases {
        assert_eq!(check_refusal(&text), message);
    }
}

/// Derivatives in another order than ModelVariables' are refused (the state vector's
/// order is ModelVariables').
#[test]
fn model_exchange_derivatives_in_order() {
    let two_states = me_edited(
        "  </ModelVariables>",
        r#"    <ScalarVariable name="r" valueReference="8" causality="local" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="der(r)" valueReference="9" causality="local" variability="continuous" initial="calculated">
      <Real derivative="8"/>
    </ScalarVariable>
  </ModelVariables>"#,
    )
    .replacen(
        r#"<Unknown index="7"/>
    </InitialUnknowns>"#,
        r#"<Unknown index="7"/><Unknown index="8"/><Unknown index="9"/>
    </InitialUnknowns>"#,
        1,
    );
    let der_s = r#"<Unknown index="7" dependencies="1 6"/>"#;
    let in_order = two_states.replacen(der_s, &format!(r#"{der_s}<Unknown index="9"/>"#), 1);
    Description::parse(&in_order).unwrap().check().unwrap();
    let reversed = two_states.replacen(der_s, &format!(r#"<Unknown index="9"/>{der_s}"#), 1);
    assert_eq!(
        check_refusal(&reversed),
        "ModelStructure/Derivatives must list the derivatives in ModelVariables order"
    );
}

#[test]
fn model_exchange_generated_items() {
    let d = Description::parse(&mini_me()).unwrap();
    let code = generate(&d);
    for item in [
        "pub const PROVIDES_MODEL_EXCHANGE: bool = true;",
        "pub const ME_PROVIDES_DIRECTIONAL_DERIVATIVE: bool = true;",
        "pub const STATES: &[u32] = &[6];",
        "pub const DERIVATIVES: &[u32] = &[7];",
        // A derivative's name as an identifier, and its position in the state vector.
        "    pub const der_s: u32 = 7;",
        "name: \"der(s)\", value_reference: 7,",
        "description: \"\", derivative_of: Some(0) },",
        "    pub s: f64,",
        "            6 => Some(self.s),",
    ] {
        assert!(code.contains(item), "no {item:?} in\n{code}");
    }
    // A derivative is computed when read: no field, no accessor, not serialized.
    for absent in ["pub der_s", "7 => Some(", "self.der_s", "d.f64(\"der(s)\")"] {
        assert!(!code.contains(absent), "{absent:?} in\n{code}");
    }
    // A Co-Simulation-only description: no states, no Model Exchange.
    let cs = generate(&Description::parse(MINI).unwrap());
    for item in [
        "pub const PROVIDES_MODEL_EXCHANGE: bool = false;",
        "pub const STATES: &[u32] = &[];",
        "pub const DERIVATIVES: &[u32] = &[];",
    ] {
        assert!(cs.contains(item), "no {item:?} in\n{cs}");
    }
}

#[test]
fn identifiers_of_names() {
    assert_eq!(generate::ident("der(x1)"), "der_x1");
    assert_eq!(generate::ident("der(x_dot)"), "der_x_dot");
    assert_eq!(generate::ident("a.b[2]"), "a_b_2");
    assert_eq!(generate::ident("plain"), "plain");
}

/// `DEPENDENCIES` follows ModelStructure/Outputs: an empty list declares none, an absent
/// attribute every input.
#[test]
fn generated_dependencies_follow_the_model_structure() {
    let declared = r#"<Unknown index="5" dependencies="1" dependenciesKind="dependent"/>"#;
    for (unknown, item) in [
        (r#"<Unknown index="5" dependencies=""/>"#, "&[];"),
        (r#"<Unknown index="5"/>"#, "&[(5, 1)];"),
    ] {
        let code = generate(&Description::parse(&edited(declared, unknown)).unwrap());
        let line = format!("pub const DEPENDENCIES: &[(u32, u32)] = {item}");
        assert!(code.contains(&line), "no {line:?} for {unknown}");
    }
}
