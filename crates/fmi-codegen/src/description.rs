//! The model description, typed: [`Description::parse`] reads a `modelDescription.xml`
//! (the `.in` template or the packaged file) into plain data, refusing what is
//! malformed; the consistency rules importers enforce are methods (see `check.rs`).
//!
//! It reads what these FMUs declare: Co-Simulation (and Model Exchange beside it), Real,
//! Integer and Enumeration variables. Elements it does not use (BaseUnit, DisplayUnit, Annotations, ...) are
//! skipped; Boolean and String variables are refused, since the layer cannot serve them.

use std::collections::BTreeMap;
use std::fmt;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::guid;

/// Why a description was refused: a message naming the element or variable, with the
/// line for errors found while reading.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error(pub String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

/// Stamps out an enumeration of an XML attribute's values with its two spellings.
macro_rules! xml_enum {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident = $xml:literal,)+ }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum $name {
            $($(#[$vdoc])* $variant,)+
        }

        impl $name {
            /// The value from its XML spelling (`None` for anything else).
            pub fn from_xml(s: &str) -> Option<Self> {
                match s {
                    $($xml => Some(Self::$variant),)+
                    _ => None,
                }
            }

            /// The XML spelling.
            pub fn as_xml(self) -> &'static str {
                match self {
                    $(Self::$variant => $xml,)+
                }
            }
        }
    };
}

// The variant names are fmi-layer's (`fmi_layer::vars`): the generator writes them as
// they are.
xml_enum!(
    /// FMI 2.0 causality (default `local`).
    Causality {
        /// Set by the importer before initialization.
        Parameter = "parameter",
        /// Computed by the FMU from parameters during initialization.
        CalculatedParameter = "calculatedParameter",
        /// Set by the importer at any communication point.
        Input = "input",
        /// Computed by the FMU.
        Output = "output",
        /// Internal, readable only.
        Local = "local",
        /// The independent variable (time).
        Independent = "independent",
    }
);

xml_enum!(
    /// FMI 2.0 variability (default `continuous`).
    Variability {
        /// Never changes.
        Constant = "constant",
        /// Fixed after initialization.
        Fixed = "fixed",
        /// May change at event instants.
        Tunable = "tunable",
        /// Changes only at events.
        Discrete = "discrete",
        /// Changes continuously in time.
        Continuous = "continuous",
    }
);

xml_enum!(
    /// FMI 2.0 `initial`: how a variable gets its initial value.
    Initial {
        /// The start value is the initial value.
        Exact = "exact",
        /// The start value is a guess the FMU may change.
        Approx = "approx",
        /// Computed by the FMU; no start value.
        Calculated = "calculated",
    }
);

xml_enum!(
    /// The type element of a variable or a type definition (the ones these FMUs serve).
    BaseType {
        /// `<Real>`: fmi2Real.
        Real = "Real",
        /// `<Integer>`: fmi2Integer.
        Integer = "Integer",
        /// `<Enumeration>`: accessed as fmi2Integer, its values the items of its type.
        Enumeration = "Enumeration",
    }
);

xml_enum!(
    /// `dependenciesKind` of a ModelStructure dependency.
    DependencyKind {
        /// Any dependency.
        Dependent = "dependent",
        /// A constant factor.
        Constant = "constant",
        /// A factor fixed after initialization.
        Fixed = "fixed",
        /// A factor that changes at events only.
        Tunable = "tunable",
        /// A factor that may change at events.
        Discrete = "discrete",
    }
);

impl BaseType {
    /// How the FMI functions access it: an Enumeration is an Integer.
    pub fn access(self) -> BaseType {
        match self {
            BaseType::Enumeration => BaseType::Integer,
            t => t,
        }
    }
}

/// A `start`, `min` or `max` attribute: its value, and its text as written, so the
/// documentation shows the author's `5e-4` rather than `0.0005`. For Integer and
/// Enumeration variables the value is a whole number in the range of `i32`.
#[derive(Clone, Debug, PartialEq)]
pub struct Number {
    /// The value.
    pub value: f64,
    /// The attribute's text.
    pub text: String,
}

/// The CoSimulation capability flags the FMI layer honours (each `false` or 0 when
/// absent, as the standard defaults them).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Capabilities {
    /// `canInterpolateInputs`.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
}

/// The `ModelExchange` element: the interface beside Co-Simulation, in the same binary.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ModelExchange {
    /// `modelIdentifier` (must equal CoSimulation's: one binary).
    pub model_identifier: String,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
    /// `completedIntegratorStepNotNeeded`.
    pub completed_integrator_step_not_needed: bool,
}

/// `DefaultExperiment`; each attribute `None` when absent (all of them without the element).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime` \[s\].
    pub start_time: Option<f64>,
    /// `stopTime` \[s\].
    pub stop_time: Option<f64>,
    /// `tolerance` (relative).
    pub tolerance: Option<f64>,
    /// `stepSize` \[s\].
    pub step_size: Option<f64>,
}

/// A `LogCategories/Category`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Category {
    /// `name`.
    pub name: String,
    /// `description` ("" when absent).
    pub description: String,
}

/// A `TypeDefinitions/SimpleType`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimpleType {
    /// `name`, what a variable's `declaredType` refers to.
    pub name: String,
    /// `description` ("" when absent).
    pub description: String,
    /// Its type element.
    pub base_type: BaseType,
    /// The items of an Enumeration type, in declaration order; empty for other types.
    pub items: Vec<Item>,
}

/// An item of an Enumeration type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Item {
    /// `name`.
    pub name: String,
    /// `value`.
    pub value: i32,
    /// `description` ("" when absent).
    pub description: String,
}

/// A `ModelVariables/ScalarVariable` with its type element.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// 1-based position in ModelVariables, what ModelStructure's `index` refers to.
    pub index: usize,
    /// `name`.
    pub name: String,
    /// `valueReference`.
    pub value_reference: u32,
    /// `description` ("" when absent).
    pub description: String,
    /// `causality`.
    pub causality: Causality,
    /// `variability`.
    pub variability: Variability,
    /// `initial` as written (see [`Variable::effective_initial`] for the default).
    pub initial: Option<Initial>,
    /// The type element.
    pub base_type: BaseType,
    /// `declaredType`, the name of a [`SimpleType`].
    pub declared_type: Option<String>,
    /// `unit`.
    pub unit: Option<String>,
    /// `displayUnit`.
    pub display_unit: Option<String>,
    /// `start`.
    pub start: Option<Number>,
    /// `min`.
    pub min: Option<Number>,
    /// `max`.
    pub max: Option<Number>,
    /// `derivative` of a Real: the index of the state this variable is the derivative of.
    pub derivative: Option<usize>,
}

impl Variable {
    /// `initial`, or the standard's default for the causality and variability when it
    /// is not written (FMI 2.0 table of section 2.2.7); `None` where `initial` is not
    /// allowed (inputs, the independent variable).
    pub fn effective_initial(&self) -> Option<Initial> {
        self.initial.or(match self.causality {
            Causality::Parameter => Some(Initial::Exact),
            Causality::CalculatedParameter => Some(Initial::Calculated),
            Causality::Output | Causality::Local if self.variability == Variability::Constant => {
                Some(Initial::Exact)
            }
            Causality::Output | Causality::Local => Some(Initial::Calculated),
            Causality::Input | Causality::Independent => None,
        })
    }
}

/// An `Unknown` of ModelStructure.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Unknown {
    /// The variable's [`Variable::index`].
    pub index: usize,
    /// `dependencies`: `None` when absent (depends on everything), else the indices.
    pub dependencies: Option<Vec<usize>>,
    /// `dependenciesKind`, one per dependency (`None` when absent).
    pub dependencies_kind: Option<Vec<DependencyKind>>,
}

/// `ModelStructure`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ModelStructure {
    /// `Outputs`.
    pub outputs: Vec<Unknown>,
    /// `Derivatives`.
    pub derivatives: Vec<Unknown>,
    /// `InitialUnknowns`.
    pub initial_unknowns: Vec<Unknown>,
}

/// A model description: everything the generator, the packaging and the bench read.
#[derive(Clone, Debug, PartialEq)]
pub struct Description {
    /// `modelName`.
    pub model_name: String,
    /// The GUID: the `guid` attribute of a packaged description, or for a template (whose
    /// attribute is the `{{GUID}}` placeholder) the hash of its text,
    /// [`guid::guid_of_template`], which packaging writes in.
    pub guid: String,
    /// CoSimulation `modelIdentifier`.
    pub model_identifier: String,
    /// CoSimulation capability flags.
    pub capabilities: Capabilities,
    /// The ModelExchange element, when the FMU has the interface.
    pub model_exchange: Option<ModelExchange>,
    /// `numberOfEventIndicators` (0 when absent).
    pub number_of_event_indicators: usize,
    /// `DefaultExperiment`.
    pub default_experiment: DefaultExperiment,
    /// Names of the units of UnitDefinitions.
    pub units: Vec<String>,
    /// TypeDefinitions, in declaration order.
    pub types: Vec<SimpleType>,
    /// LogCategories, in declaration order.
    pub log_categories: Vec<Category>,
    /// ModelVariables, in order (`variables[i].index == i + 1`).
    pub variables: Vec<Variable>,
    /// ModelStructure, its indices checked to name variables.
    pub model_structure: ModelStructure,
}

impl Description {
    /// Reads a description. Refuses malformed XML, a missing or unreadable required
    /// attribute, an unknown causality/variability/initial, a variable without (or with
    /// an unsupported) type element, an Item or Unknown out of place, a ModelStructure
    /// index that names no variable, and a description without CoSimulation.
    pub fn parse(text: &str) -> Result<Description, Error> {
        let d = Parser::new(text).run()?;
        let n = d.variables.len();
        let s = &d.model_structure;
        for u in s
            .outputs
            .iter()
            .chain(&s.derivatives)
            .chain(&s.initial_unknowns)
        {
            for &i in std::iter::once(&u.index).chain(u.dependencies.iter().flatten()) {
                if i == 0 || i > n {
                    return Err(Error(format!(
                        "ModelStructure names index {i}, but the variables are 1..={n}"
                    )));
                }
            }
        }
        for v in &d.variables {
            if let Some(i) = v.derivative.filter(|&i| i == 0 || i > n) {
                return Err(Error(format!(
                    "{}: derivative = {i} names no variable (the variables are 1..={n})",
                    v.name
                )));
            }
        }
        Ok(d)
    }

    /// The continuous states and their derivatives, in ModelStructure's Derivatives
    /// order: (state, derivative), both checked to exist by [`Description::parse`].
    pub fn states(&self) -> Vec<(&Variable, &Variable)> {
        self.model_structure
            .derivatives
            .iter()
            .filter_map(|u| {
                let der = self.by_index(u.index);
                der.derivative.map(|s| (self.by_index(s), der))
            })
            .collect()
    }

    /// The variable of ModelStructure's 1-based `index` (valid for every index the
    /// parsed ModelStructure holds).
    pub fn by_index(&self, index: usize) -> &Variable {
        &self.variables[index - 1]
    }

    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The type definition named `name`.
    pub fn simple_type(&self, name: &str) -> Option<&SimpleType> {
        self.types.iter().find(|t| t.name == name)
    }

    /// The items of an Enumeration variable's type; empty for other variables (and for an
    /// undeclared type, which [`Description::check_declared_types`] refuses).
    pub fn items(&self, v: &Variable) -> &[Item] {
        match (&v.base_type, &v.declared_type) {
            (BaseType::Enumeration, Some(t)) => {
                self.simple_type(t).map_or(&[][..], |t| &t.items[..])
            }
            _ => &[],
        }
    }
}

/// The attributes of one element, unescaped, for messages with the element's name and line.
struct Attrs {
    element: String,
    line: usize,
    map: BTreeMap<String, String>,
}

impl Attrs {
    fn error(&self, message: impl fmt::Display) -> Error {
        Error(format!("line {}: {message}", self.line))
    }

    fn get(&self, key: &str) -> Option<&str> {
        self.map.get(key).map(String::as_str)
    }

    fn required(&self, key: &str) -> Result<&str, Error> {
        self.get(key)
            .ok_or_else(|| self.error(format_args!("{} without {key}", self.element)))
    }

    /// An attribute parsed as `T`, named in the message as `what` when it does not parse.
    fn parsed<T: std::str::FromStr>(&self, key: &str, what: &str) -> Result<Option<T>, Error> {
        self.get(key)
            .map(|s| {
                s.trim()
                    .parse()
                    .map_err(|_| self.error(format_args!("{key} {s:?} of {what} is not valid")))
            })
            .transpose()
    }

    fn flag(&self, key: &str) -> Result<bool, Error> {
        match self.get(key) {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") => Ok(true),
            Some(s) => Err(self.error(format_args!("{key} {s:?} is not a boolean"))),
        }
    }

    fn text(&self, key: &str) -> String {
        self.get(key).unwrap_or_default().to_string()
    }

    /// A typed enumeration attribute, its default when absent.
    fn xml_enum<T>(
        &self,
        key: &str,
        from: fn(&str) -> Option<T>,
        what: &str,
    ) -> Result<Option<T>, Error> {
        self.get(key)
            .map(|s| {
                from(s).ok_or_else(|| self.error(format_args!("unknown {key} {s:?} of {what}")))
            })
            .transpose()
    }
}

/// The reader's state: where in the document it is and what is half read.
struct Parser<'a> {
    text: &'a str,
    reader: Reader<&'a [u8]>,
    /// Names of the open elements, outermost first: an element's meaning is its parent's.
    open: Vec<String>,
    /// A ScalarVariable whose type element has not come yet.
    variable: Option<Attrs>,
    /// A SimpleType whose type element has not come yet.
    simple_type: Option<Attrs>,
    guid: Option<String>,
    model_name: String,
    co_simulation: Option<(String, Capabilities)>,
    model_exchange: Option<ModelExchange>,
    number_of_event_indicators: usize,
    default_experiment: DefaultExperiment,
    units: Vec<String>,
    types: Vec<SimpleType>,
    log_categories: Vec<Category>,
    variables: Vec<Variable>,
    model_structure: ModelStructure,
}

impl<'a> Parser<'a> {
    fn new(text: &'a str) -> Self {
        let mut reader = Reader::from_str(text);
        reader.config_mut().trim_text(true);
        Parser {
            text,
            reader,
            open: Vec::new(),
            variable: None,
            simple_type: None,
            guid: None,
            model_name: String::new(),
            co_simulation: None,
            model_exchange: None,
            number_of_event_indicators: 0,
            default_experiment: DefaultExperiment::default(),
            units: Vec::new(),
            types: Vec::new(),
            log_categories: Vec::new(),
            variables: Vec::new(),
            model_structure: ModelStructure::default(),
        }
    }

    /// 1-based line of the first tag at or after byte `from`.
    fn line_at(&self, from: usize) -> usize {
        let at = from + self.text[from..].find('<').unwrap_or(0);
        self.text[..at].matches('\n').count() + 1
    }

    fn run(mut self) -> Result<Description, Error> {
        loop {
            let from = self.reader.buffer_position() as usize;
            let event = self
                .reader
                .read_event()
                .map_err(|e| Error(format!("line {}: malformed XML: {e}", self.line_at(from))))?;
            match event {
                Event::Start(e) => {
                    let a = self.attrs(&e, from)?;
                    self.element(a, true)?;
                }
                Event::Empty(e) => {
                    let a = self.attrs(&e, from)?;
                    self.element(a, false)?;
                }
                Event::End(_) => self.end(from)?,
                Event::Eof => break,
                _ => {}
            }
        }
        let (model_identifier, capabilities) = self.co_simulation.ok_or_else(|| {
            Error("no CoSimulation element: only Co-Simulation FMUs are described".into())
        })?;
        let guid = match self.guid {
            Some(g) if !g.contains("{{") => g,
            _ => guid::guid_of_template(self.text),
        };
        Ok(Description {
            model_name: self.model_name,
            guid,
            model_identifier,
            capabilities,
            model_exchange: self.model_exchange,
            number_of_event_indicators: self.number_of_event_indicators,
            default_experiment: self.default_experiment,
            units: self.units,
            types: self.types,
            log_categories: self.log_categories,
            variables: self.variables,
            model_structure: self.model_structure,
        })
    }

    fn attrs(&self, e: &BytesStart, from: usize) -> Result<Attrs, Error> {
        let line = self.line_at(from);
        let element = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let mut map = BTreeMap::new();
        for a in e.attributes() {
            let bad = |err: &dyn fmt::Display| Error(format!("line {line}: {element}: {err}"));
            let a = a.map_err(|err| bad(&err))?;
            let value = a.unescape_value().map_err(|err| bad(&err))?;
            map.insert(
                String::from_utf8_lossy(a.key.as_ref()).into_owned(),
                value.into_owned(),
            );
        }
        Ok(Attrs { element, line, map })
    }

    /// One start or empty element, read by what its parent is.
    fn element(&mut self, a: Attrs, is_start: bool) -> Result<(), Error> {
        let element = a.element.clone();
        let parent = self.open.last().cloned().unwrap_or_default();
        // Tools' annotations may hold any elements, Unknown and Item among them.
        let annotated = self
            .open
            .iter()
            .any(|e| e == "VendorAnnotations" || e == "Annotations");
        match (parent.as_str(), element.as_str()) {
            _ if annotated => {}
            ("", "fmiModelDescription") => {
                self.guid = a.get("guid").map(str::to_string);
                self.model_name = a.text("modelName");
                self.number_of_event_indicators = a
                    .parsed("numberOfEventIndicators", "fmiModelDescription")?
                    .unwrap_or(0);
            }
            ("fmiModelDescription", "ModelExchange") => {
                self.model_exchange = Some(ModelExchange {
                    model_identifier: a.required("modelIdentifier")?.to_string(),
                    provides_directional_derivative: a.flag("providesDirectionalDerivative")?,
                    completed_integrator_step_not_needed: a
                        .flag("completedIntegratorStepNotNeeded")?,
                });
            }
            ("fmiModelDescription", "CoSimulation") => {
                let id = a.required("modelIdentifier")?.to_string();
                let capabilities = Capabilities {
                    can_interpolate_inputs: a.flag("canInterpolateInputs")?,
                    max_output_derivative_order: a
                        .parsed("maxOutputDerivativeOrder", "CoSimulation")?
                        .unwrap_or(0),
                    provides_directional_derivative: a.flag("providesDirectionalDerivative")?,
                };
                self.co_simulation = Some((id, capabilities));
            }
            ("fmiModelDescription", "DefaultExperiment") => {
                let what = "DefaultExperiment";
                self.default_experiment = DefaultExperiment {
                    start_time: a.parsed("startTime", what)?,
                    stop_time: a.parsed("stopTime", what)?,
                    tolerance: a.parsed("tolerance", what)?,
                    step_size: a.parsed("stepSize", what)?,
                };
            }
            ("UnitDefinitions", "Unit") => self.units.push(a.required("name")?.to_string()),
            ("LogCategories", "Category") => self.log_categories.push(Category {
                name: a.required("name")?.to_string(),
                description: a.text("description"),
            }),
            ("TypeDefinitions", "SimpleType") => {
                a.required("name")?;
                self.simple_type = Some(a);
            }
            ("SimpleType", "Real" | "Integer" | "Boolean" | "String" | "Enumeration") => {
                let head = self.simple_type.take().ok_or_else(|| {
                    a.error(format_args!(
                        "a second type element, {}, in a SimpleType",
                        a.element
                    ))
                })?;
                let name = head.text("name");
                let base_type = BaseType::from_xml(&a.element).ok_or_else(|| {
                    a.error(format_args!(
                        "type {name}: {} types are not supported",
                        a.element
                    ))
                })?;
                self.types.push(SimpleType {
                    name,
                    description: head.text("description"),
                    base_type,
                    items: Vec::new(),
                });
            }
            ("Enumeration", "Item") => {
                let in_type =
                    self.open.len() >= 2 && self.open[self.open.len() - 2] == "SimpleType";
                let t = self
                    .types
                    .last_mut()
                    .filter(|_| in_type)
                    .ok_or_else(|| a.error("Item outside a SimpleType's Enumeration"))?;
                let name = a.required("name")?.to_string();
                let what = format!("item {name} of {}", t.name);
                let value = a
                    .parsed("value", &what)?
                    .ok_or_else(|| a.error(format_args!("{what} without value")))?;
                t.items.push(Item {
                    name,
                    value,
                    description: a.text("description"),
                });
            }
            ("ModelVariables", "ScalarVariable") => {
                let name = a.required("name")?;
                if !is_start {
                    return Err(a.error(format_args!("ScalarVariable {name} has no type element")));
                }
                self.variable = Some(a);
            }
            ("ScalarVariable", "Real" | "Integer" | "Boolean" | "String" | "Enumeration") => {
                let head = self.variable.take().ok_or_else(|| {
                    a.error(format_args!(
                        "a second type element, {}, in a ScalarVariable",
                        a.element
                    ))
                })?;
                let v = self.variable_of(head, &a)?;
                self.variables.push(v);
            }
            ("Outputs" | "Derivatives" | "InitialUnknowns", "Unknown") => {
                let u = Unknown {
                    index: a
                        .parsed("index", "Unknown")?
                        .ok_or_else(|| a.error("Unknown without index"))?,
                    dependencies: list(&a, "dependencies", |s| s.parse().ok())?,
                    dependencies_kind: list(&a, "dependenciesKind", DependencyKind::from_xml)?,
                };
                let s = &mut self.model_structure;
                match parent.as_str() {
                    "Outputs" => s.outputs.push(u),
                    "Derivatives" => s.derivatives.push(u),
                    _ => s.initial_unknowns.push(u),
                }
            }
            (_, "Unknown") => {
                return Err(a.error("Unknown outside Outputs, Derivatives or InitialUnknowns"))
            }
            (_, "Item") => return Err(a.error("Item outside a SimpleType's Enumeration")),
            _ => {}
        }
        if is_start {
            self.open.push(element);
        }
        Ok(())
    }

    fn end(&mut self, from: usize) -> Result<(), Error> {
        let closed = self.open.pop().unwrap_or_default();
        let pending = match closed.as_str() {
            "ScalarVariable" => self.variable.take(),
            "SimpleType" => self.simple_type.take(),
            _ => None,
        };
        if let Some(a) = pending {
            let line = self.line_at(from);
            return Err(Error(format!(
                "line {line}: {closed} {} has no type element",
                a.text("name")
            )));
        }
        Ok(())
    }

    /// A variable from its ScalarVariable's attributes and its type element's.
    fn variable_of(&self, head: Attrs, t: &Attrs) -> Result<Variable, Error> {
        let name = head.text("name");
        let what = format!("variable {name}");
        let base_type = BaseType::from_xml(&t.element).ok_or_else(|| {
            t.error(format_args!(
                "{what}: {} variables are not supported",
                t.element
            ))
        })?;
        let value_reference = head
            .parsed("valueReference", &what)?
            .ok_or_else(|| head.error(format_args!("{what} without valueReference")))?;
        let number = |key: &str| -> Result<Option<Number>, Error> {
            let Some(text) = t.get(key) else {
                return Ok(None);
            };
            let value = match base_type {
                BaseType::Real => t.parsed::<f64>(key, &what)?,
                BaseType::Integer | BaseType::Enumeration => {
                    t.parsed::<i32>(key, &what)?.map(f64::from)
                }
            };
            Ok(value.map(|value| Number {
                value,
                text: text.to_string(),
            }))
        };
        Ok(Variable {
            index: self.variables.len() + 1,
            value_reference,
            description: head.text("description"),
            causality: head
                .xml_enum("causality", Causality::from_xml, &what)?
                .unwrap_or(Causality::Local),
            variability: head
                .xml_enum("variability", Variability::from_xml, &what)?
                .unwrap_or(Variability::Continuous),
            initial: head.xml_enum("initial", Initial::from_xml, &what)?,
            base_type,
            declared_type: t.get("declaredType").map(str::to_string),
            unit: t.get("unit").map(str::to_string),
            display_unit: t.get("displayUnit").map(str::to_string),
            start: number("start")?,
            min: number("min")?,
            max: number("max")?,
            derivative: t.parsed("derivative", &what)?,
            name,
        })
    }
}

/// A whitespace-separated list attribute, each entry read by `item`.
fn list<T>(
    a: &Attrs,
    key: &str,
    item: impl Fn(&str) -> Option<T>,
) -> Result<Option<Vec<T>>, Error> {
    a.get(key)
        .map(|s| {
            s.split_whitespace()
                .map(|i| {
                    item(i).ok_or_else(|| a.error(format_args!("{key} entry {i:?} is not valid")))
                })
                .collect()
        })
        .transpose()
}
