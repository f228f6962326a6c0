//! Turns a model's `modelDescription.xml.in`, the single source of truth for its FMU's
//! interface, into the Rust variable table (`$OUT_DIR/variables.rs`), and refuses to
//! build when the description is inconsistent (a ModelStructure that does not match the
//! variables, an undeclared unit, a duplicate value reference), so those mistakes never
//! reach an importer. Called from each model crate's `build.rs`; the generated code
//! plugs into the `fmi-layer` crate.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::PathBuf;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

pub mod guid;

#[derive(Debug, Default, Clone)]
struct Var {
    index: usize,
    name: String,
    vr: u32,
    description: String,
    causality: String,
    variability: String,
    initial: Option<String>,
    kind: String,
    declared_type: Option<String>,
    unit: Option<String>,
    start: Option<String>,
    min: Option<String>,
    max: Option<String>,
}

/// The CoSimulation capability flags that the FMI layer must honour.
#[derive(Debug, Default)]
struct Capabilities {
    can_interpolate_inputs: bool,
    max_output_derivative_order: u32,
    provides_directional_derivative: bool,
}

#[derive(Debug, Default)]
struct Unknown {
    index: usize,
    dependencies: Option<Vec<usize>>,
}

fn attrs(e: &BytesStart) -> BTreeMap<String, String> {
    e.attributes()
        .map(|a| {
            let a = a.expect("malformed attribute in modelDescription.xml.in");
            (
                String::from_utf8(a.key.as_ref().to_vec()).unwrap(),
                a.unescape_value()
                    .expect("bad attribute value")
                    .into_owned(),
            )
        })
        .collect()
}

/// Generates `$OUT_DIR/variables.rs` from the description at `path` (relative to the
/// crate being built); panics, failing the build, with a message on any inconsistency.
pub fn build(path: &str) {
    println!("cargo:rerun-if-changed={path}");
    let text = std::fs::read_to_string(path).expect("read modelDescription.xml.in");
    let guid = guid::guid_of_template(&text);

    let mut reader = Reader::from_str(&text);
    reader.config_mut().trim_text(true);

    let mut model_identifier = String::new();
    let mut capabilities = Capabilities::default();
    let mut default_tolerance = None::<String>;
    let mut units = BTreeSet::new();
    let mut categories = Vec::new();
    let mut enums: BTreeMap<String, Vec<(String, i64)>> = BTreeMap::new();
    let mut current_type: Option<String> = None;
    let mut vars: Vec<Var> = Vec::new();
    let mut current: Option<Var> = None;
    let mut outputs: Vec<Unknown> = Vec::new();
    let mut initial_unknowns: Vec<Unknown> = Vec::new();
    let mut section = String::new();
    let mut buf_flags = (false, false); // (in Outputs, in InitialUnknowns)

    loop {
        let ev = reader
            .read_event()
            .expect("malformed modelDescription.xml.in");
        let (e, is_start) = match &ev {
            Event::Start(e) => (e.clone(), true),
            Event::Empty(e) => (e.clone(), false),
            Event::End(e) => {
                match e.name().as_ref() {
                    b"ScalarVariable" => vars.push(current.take().unwrap()),
                    b"SimpleType" => current_type = None,
                    b"Outputs" => buf_flags.0 = false,
                    b"InitialUnknowns" => buf_flags.1 = false,
                    _ => {}
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
        let a = attrs(&e);
        match name.as_str() {
            "CoSimulation" => {
                model_identifier = a["modelIdentifier"].clone();
                let flag = |n: &str| a.get(n).is_some_and(|v| v == "true");
                capabilities = Capabilities {
                    can_interpolate_inputs: flag("canInterpolateInputs"),
                    max_output_derivative_order: a
                        .get("maxOutputDerivativeOrder")
                        .map_or(0, |v| v.parse().expect("maxOutputDerivativeOrder")),
                    provides_directional_derivative: flag("providesDirectionalDerivative"),
                };
            }
            "Unit" => {
                units.insert(a["name"].clone());
            }
            "Category" => categories.push(a["name"].clone()),
            "SimpleType" => {
                current_type = Some(a["name"].clone());
                enums.entry(a["name"].clone()).or_default();
            }
            "Item" => {
                let t = current_type.clone().expect("Item outside SimpleType");
                enums
                    .get_mut(&t)
                    .unwrap()
                    .push((a["name"].clone(), a["value"].parse().expect("Item value")));
            }
            "DefaultExperiment" => default_tolerance = a.get("tolerance").cloned(),
            "ScalarVariable" => {
                assert!(is_start, "ScalarVariable {} has no type element", a["name"]);
                current = Some(Var {
                    index: vars.len() + 1,
                    name: a["name"].clone(),
                    vr: a["valueReference"].parse().expect("valueReference"),
                    description: a.get("description").cloned().unwrap_or_default(),
                    causality: a.get("causality").cloned().unwrap_or("local".into()),
                    variability: a.get("variability").cloned().unwrap_or("continuous".into()),
                    initial: a.get("initial").cloned(),
                    ..Default::default()
                });
            }
            "Real" | "Integer" | "Boolean" | "String" | "Enumeration" if current.is_some() => {
                let v = current.as_mut().unwrap();
                v.kind = name.clone();
                v.declared_type = a.get("declaredType").cloned();
                v.unit = a.get("unit").cloned();
                v.start = a.get("start").cloned();
                v.min = a.get("min").cloned();
                v.max = a.get("max").cloned();
            }
            "Outputs" => {
                section = name.clone();
                buf_flags.0 = true
            }
            "InitialUnknowns" => {
                section = name.clone();
                buf_flags.1 = true
            }
            "Unknown" => {
                let u = Unknown {
                    index: a["index"].parse().expect("Unknown index"),
                    dependencies: a.get("dependencies").map(|d| {
                        d.split_whitespace()
                            .map(|i| i.parse().expect("dependency index"))
                            .collect()
                    }),
                };
                match section.as_str() {
                    "Outputs" if buf_flags.0 => outputs.push(u),
                    "InitialUnknowns" if buf_flags.1 => initial_unknowns.push(u),
                    _ => panic!("Unknown outside Outputs/InitialUnknowns"),
                }
            }
            _ => {}
        }
    }

    check(&vars, &units, &enums, &outputs, &initial_unknowns);
    let code = generate(
        &model_identifier,
        &capabilities,
        &guid,
        default_tolerance.as_deref(),
        &categories,
        &vars,
        &enums,
    );
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("variables.rs");
    std::fs::write(out, code).expect("write variables.rs");
}

/// The consistency rules that importers enforce (fmpy's validator, the compliance checker).
fn check(
    vars: &[Var],
    units: &BTreeSet<String>,
    enums: &BTreeMap<String, Vec<(String, i64)>>,
    outputs: &[Unknown],
    initial_unknowns: &[Unknown],
) {
    let mut seen = BTreeSet::new();
    for v in vars {
        assert!(
            seen.insert((base_type(&v.kind), v.vr)),
            "duplicate value reference {} ({})",
            v.vr,
            v.name
        );
        if let Some(u) = &v.unit {
            assert!(units.contains(u), "unit {u} of {} is not declared", v.name);
        }
        if v.kind == "Enumeration" {
            let t = v
                .declared_type
                .as_ref()
                .expect("Enumeration needs declaredType");
            assert!(enums.contains_key(t), "unknown type {t} of {}", v.name);
        }
        if v.causality == "input" {
            assert!(v.start.is_some(), "input {} needs a start value", v.name);
            assert!(
                v.initial.is_none(),
                "input {} must not have initial",
                v.name
            );
        }
        if v.initial.as_deref() == Some("calculated") || v.causality == "calculatedParameter" {
            assert!(
                v.start.is_none(),
                "calculated {} must not have a start",
                v.name
            );
        }
        if v.causality == "parameter" {
            assert!(
                v.start.is_some(),
                "parameter {} needs a start value",
                v.name
            );
            assert!(
                v.variability != "constant",
                "parameter {} is constant",
                v.name
            );
        }
    }
    let by_index = |i: usize| &vars[i - 1];
    let out_set: BTreeSet<usize> = outputs.iter().map(|u| u.index).collect();
    let expected: BTreeSet<usize> = vars
        .iter()
        .filter(|v| v.causality == "output")
        .map(|v| v.index)
        .collect();
    assert_eq!(
        out_set, expected,
        "ModelStructure/Outputs must list each output once"
    );
    assert_eq!(outputs.len(), expected.len(), "duplicate entry in Outputs");
    for u in outputs {
        for &d in u.dependencies.iter().flatten() {
            assert_eq!(
                by_index(d).causality,
                "input",
                "output {} depends on {}, which is not an input",
                by_index(u.index).name,
                by_index(d).name
            );
        }
    }
    let init_set: BTreeSet<usize> = initial_unknowns.iter().map(|u| u.index).collect();
    let expected: BTreeSet<usize> = vars
        .iter()
        .filter(|v| {
            (v.causality == "output"
                && matches!(
                    v.initial.as_deref(),
                    Some("calculated") | Some("approx") | None
                ))
                || v.causality == "calculatedParameter"
        })
        .map(|v| v.index)
        .collect();
    assert_eq!(
        init_set, expected,
        "ModelStructure/InitialUnknowns is not the expected set"
    );
}

fn base_type(kind: &str) -> &str {
    if kind == "Enumeration" {
        "Integer"
    } else {
        kind
    }
}

fn rust_f64(s: &str) -> String {
    let v: f64 = s.parse().expect("number");
    format!("{v:?}_f64")
}

fn opt_f64(s: &Option<String>) -> String {
    match s {
        Some(s) => format!("Some({})", rust_f64(s)),
        None => "None".into(),
    }
}

fn generate(
    model_identifier: &str,
    capabilities: &Capabilities,
    guid: &str,
    default_tolerance: Option<&str>,
    categories: &[String],
    vars: &[Var],
    enums: &BTreeMap<String, Vec<(String, i64)>>,
) -> String {
    let mut s = String::new();
    let w = &mut s;
    writeln!(
        w,
        "// Generated by fmi-codegen from modelDescription.xml.in. Do not edit."
    )
    .unwrap();
    writeln!(
        w,
        "use ::fmi_layer::vars::{{BaseType, Causality, Variability, VarInfo, VariableStore}};"
    )
    .unwrap();
    writeln!(
        w,
        "use ::fmi_layer::snapshot::{{Decoder, Encoder, DecodeError}};"
    )
    .unwrap();
    writeln!(w, "/// The modelIdentifier of the description.").unwrap();
    writeln!(
        w,
        "pub const MODEL_IDENTIFIER: &str = {model_identifier:?};"
    )
    .unwrap();
    writeln!(w, "/// CoSimulation canInterpolateInputs.").unwrap();
    writeln!(
        w,
        "pub const CAN_INTERPOLATE_INPUTS: bool = {};",
        capabilities.can_interpolate_inputs
    )
    .unwrap();
    writeln!(w, "/// CoSimulation maxOutputDerivativeOrder.").unwrap();
    writeln!(
        w,
        "pub const MAX_OUTPUT_DERIVATIVE_ORDER: u32 = {};",
        capabilities.max_output_derivative_order
    )
    .unwrap();
    writeln!(w, "/// CoSimulation providesDirectionalDerivative.").unwrap();
    writeln!(
        w,
        "pub const PROVIDES_DIRECTIONAL_DERIVATIVE: bool = {};",
        capabilities.provides_directional_derivative
    )
    .unwrap();
    writeln!(w, "/// The GUID: a hash of modelDescription.xml.in's text.").unwrap();
    writeln!(w, "pub const GUID: &str = {guid:?};").unwrap();
    writeln!(w, "/// DefaultExperiment tolerance (relative).").unwrap();
    writeln!(
        w,
        "pub const DEFAULT_TOLERANCE: f64 = {};",
        rust_f64(default_tolerance.unwrap_or("1e-6"))
    )
    .unwrap();
    writeln!(w, "/// LogCategories, in declaration order.").unwrap();
    writeln!(w, "pub const LOG_CATEGORIES: &[&str] = &{categories:?};").unwrap();

    for (name, items) in enums {
        writeln!(w, "/// Items of the enumeration type `{name}`.").unwrap();
        writeln!(w, "#[allow(non_upper_case_globals, dead_code)]").unwrap();
        writeln!(w, "pub mod {} {{", name.to_lowercase()).unwrap();
        for (item, value) in items {
            writeln!(w, "    /// Enumeration item `{item}`.").unwrap();
            writeln!(w, "    pub const {item}: i32 = {value};").unwrap();
        }
        let names: Vec<_> = items.iter().map(|(n, v)| (n.as_str(), *v as i32)).collect();
        writeln!(w, "    /// (name, value) of every item.").unwrap();
        writeln!(w, "    pub const ITEMS: &[(&str, i32)] = &{names:?};").unwrap();
        writeln!(w, "}}").unwrap();
    }

    writeln!(
        w,
        "/// Every variable of the description, in ModelVariables order."
    )
    .unwrap();
    writeln!(w, "pub static VARIABLES: &[VarInfo] = &[").unwrap();
    for v in vars {
        let items_expr = match v.declared_type.as_ref() {
            Some(t) if v.kind == "Enumeration" => format!("{}::ITEMS", t.to_lowercase()),
            _ => "&[]".to_string(),
        };
        let (min, max) = if v.kind == "Enumeration" {
            let items = &enums[v.declared_type.as_ref().unwrap()];
            let lo = items.iter().map(|i| i.1).min().unwrap();
            let hi = items.iter().map(|i| i.1).max().unwrap();
            (
                v.min.clone().or(Some(lo.to_string())),
                v.max.clone().or(Some(hi.to_string())),
            )
        } else {
            (v.min.clone(), v.max.clone())
        };
        let camel = |s: &str| {
            let mut c = s.chars();
            let f = c.next().unwrap().to_ascii_uppercase();
            f.to_string() + c.as_str()
        };
        writeln!(
            w,
            "    VarInfo {{ index: {}, name: {:?}, value_reference: {}, base_type: BaseType::{}, causality: Causality::{}, variability: Variability::{}, start: {}, min: {}, max: {}, items: {}, unit: {:?}, description: {:?} }},",
            v.index,
            v.name,
            v.vr,
            base_type(&v.kind),
            camel(&v.causality),
            camel(&v.variability),
            opt_f64(&v.start),
            opt_f64(&min),
            opt_f64(&max),
            items_expr,
            v.unit.as_deref().unwrap_or(""),
            v.description
        )
        .unwrap();
    }
    writeln!(w, "];").unwrap();

    writeln!(w, "/// Value references by variable name.").unwrap();
    writeln!(w, "#[allow(non_upper_case_globals, dead_code)]").unwrap();
    writeln!(w, "pub mod vr {{").unwrap();
    for v in vars {
        writeln!(w, "    /// `{}`: {}", v.name, v.description).unwrap();
        writeln!(w, "    pub const {}: u32 = {};", v.name, v.vr).unwrap();
    }
    writeln!(w, "}}").unwrap();
    let outputs: Vec<u32> = vars
        .iter()
        .filter(|v| v.causality == "output")
        .map(|v| v.vr)
        .collect();
    writeln!(
        w,
        "/// Value references of the outputs, in ModelVariables order."
    )
    .unwrap();
    writeln!(w, "pub const OUTPUTS: &[u32] = &{outputs:?};").unwrap();
    let inputs: Vec<u32> = vars
        .iter()
        .filter(|v| v.causality == "input" && v.kind == "Real")
        .map(|v| v.vr)
        .collect();
    writeln!(
        w,
        "/// Value references of the real inputs, in ModelVariables order."
    )
    .unwrap();
    writeln!(w, "pub const INPUTS: &[u32] = &{inputs:?};").unwrap();

    let reals: Vec<&Var> = vars.iter().filter(|v| v.kind == "Real").collect();
    let ints: Vec<&Var> = vars
        .iter()
        .filter(|v| v.kind == "Integer" || v.kind == "Enumeration")
        .collect();
    assert!(
        vars.iter()
            .all(|v| v.kind == "Real" || v.kind == "Integer" || v.kind == "Enumeration"),
        "only Real, Integer and Enumeration variables are supported by the generator"
    );

    writeln!(
        w,
        "/// The values of all variables, one field each, named as in the description."
    )
    .unwrap();
    writeln!(w, "#[derive(Clone, Copy, Debug, PartialEq)]").unwrap();
    writeln!(w, "#[allow(non_snake_case)]").unwrap();
    writeln!(w, "pub struct Variables {{").unwrap();
    for v in reals.iter().chain(ints.iter()) {
        let ty = if v.kind == "Real" { "f64" } else { "i32" };
        writeln!(
            w,
            "    /// {} [{}]",
            v.description,
            v.unit.as_deref().unwrap_or("-")
        )
        .unwrap();
        writeln!(w, "    pub {}: {ty},", v.name).unwrap();
    }
    writeln!(w, "}}").unwrap();

    writeln!(w, "impl Default for Variables {{").unwrap();
    writeln!(
        w,
        "    /// Start values; variables without one (calculated) start at zero."
    )
    .unwrap();
    writeln!(w, "    fn default() -> Self {{ Self {{").unwrap();
    for v in &reals {
        let start = v.start.as_deref().map(rust_f64).unwrap_or("0.0".into());
        writeln!(w, "        {}: {start},", v.name).unwrap();
    }
    for v in &ints {
        let start = v.start.clone().unwrap_or("0".into());
        writeln!(w, "        {}: {start},", v.name).unwrap();
    }
    writeln!(w, "    }} }}").unwrap();
    writeln!(w, "}}").unwrap();

    writeln!(w, "impl VariableStore for Variables {{").unwrap();
    writeln!(w, "    const VARIABLES: &'static [VarInfo] = VARIABLES;").unwrap();
    writeln!(w, "    const INPUTS: &'static [u32] = INPUTS;").unwrap();
    for (name, ty) in [
        ("MODEL_IDENTIFIER", "&'static str"),
        ("GUID", "&'static str"),
        ("LOG_CATEGORIES", "&'static [&'static str]"),
        ("DEFAULT_TOLERANCE", "f64"),
        ("CAN_INTERPOLATE_INPUTS", "bool"),
        ("MAX_OUTPUT_DERIVATIVE_ORDER", "u32"),
        ("PROVIDES_DIRECTIONAL_DERIVATIVE", "bool"),
    ] {
        writeln!(w, "    const {name}: {ty} = {name};").unwrap();
    }
    writeln!(
        w,
        "    fn lookup(base_type: BaseType, vr: u32) -> Option<&'static VarInfo> {{"
    )
    .unwrap();
    writeln!(w, "        let i = match (base_type, vr) {{").unwrap();
    for v in vars {
        writeln!(
            w,
            "            (BaseType::{}, {}) => {},",
            base_type(&v.kind),
            v.vr,
            v.index - 1
        )
        .unwrap();
    }
    writeln!(w, "            _ => return None,").unwrap();
    writeln!(w, "        }};").unwrap();
    writeln!(w, "        Some(&VARIABLES[i])").unwrap();
    writeln!(w, "    }}").unwrap();
    for (ty, list, rust) in [("real", &reals, "f64"), ("integer", &ints, "i32")] {
        if list.is_empty() {
            // A model without variables of this type: no match, so no unreachable code.
            writeln!(
                w,
                "    fn get_{ty}(&self, _vr: u32) -> Option<{rust}> {{ None }}"
            )
            .unwrap();
            writeln!(
                w,
                "    fn set_{ty}(&mut self, _vr: u32, _value: {rust}) -> bool {{ false }}"
            )
            .unwrap();
            continue;
        }
        writeln!(w, "    fn get_{ty}(&self, vr: u32) -> Option<{rust}> {{").unwrap();
        writeln!(w, "        match vr {{").unwrap();
        for v in list.iter() {
            writeln!(w, "            {} => Some(self.{}),", v.vr, v.name).unwrap();
        }
        writeln!(w, "            _ => None,").unwrap();
        writeln!(w, "        }}").unwrap();
        writeln!(w, "    }}").unwrap();
        writeln!(
            w,
            "    fn set_{ty}(&mut self, vr: u32, value: {rust}) -> bool {{"
        )
        .unwrap();
        writeln!(w, "        match vr {{").unwrap();
        for v in list.iter() {
            writeln!(w, "            {} => self.{} = value,", v.vr, v.name).unwrap();
        }
        writeln!(w, "            _ => return false,").unwrap();
        writeln!(w, "        }}").unwrap();
        writeln!(w, "        true").unwrap();
        writeln!(w, "    }}").unwrap();
    }
    writeln!(w, "    fn encode(&self, e: &mut Encoder) {{").unwrap();
    for v in &reals {
        writeln!(w, "        e.f64(self.{});", v.name).unwrap();
    }
    for v in &ints {
        writeln!(w, "        e.i32(self.{});", v.name).unwrap();
    }
    writeln!(w, "    }}").unwrap();
    writeln!(
        w,
        "    fn decode(d: &mut Decoder) -> Result<Self, DecodeError> {{"
    )
    .unwrap();
    writeln!(w, "        Ok(Self {{").unwrap();
    for v in &reals {
        writeln!(w, "            {}: d.f64({:?})?,", v.name, v.name).unwrap();
    }
    for v in &ints {
        writeln!(w, "            {}: d.i32()?,", v.name).unwrap();
    }
    writeln!(w, "        }})").unwrap();
    writeln!(w, "    }}").unwrap();
    writeln!(w, "}}").unwrap();
    s
}
