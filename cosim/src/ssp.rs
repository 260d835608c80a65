//! SSP 1.0 system files: the SystemStructureDescription (SSD) and parameter sets (SSV),
//! as typed serde structs read and written with quick-xml. Reading matches local names,
//! so any namespace prefix is accepted; writing uses the standard prefixes (ssd, ssc,
//! ssv, and osp for the Open Simulation Platform's step-size annotations, which libcosim
//! reads and other tools ignore).

use serde::{Deserialize, Serialize};

pub const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
pub const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
/// The annotation type under which libcosim looks for step sizes.
pub const OSP_ANNOTATION: &str = "com.opensimulationplatform";

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
#[serde(rename(serialize = "ssd:SystemStructureDescription"))]
pub struct Ssd {
    #[serde(
        rename = "@xmlns:ssc",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub xmlns_ssc: Option<String>,
    #[serde(
        rename = "@xmlns:ssd",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub xmlns_ssd: Option<String>,
    #[serde(
        rename = "@xmlns:ssv",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub xmlns_ssv: Option<String>,
    #[serde(
        rename = "@xmlns:osp",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub xmlns_osp: Option<String>,
    #[serde(rename = "@version")]
    pub version: String,
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename(serialize = "ssd:System", deserialize = "System"))]
    pub system: System,
    #[serde(
        rename(serialize = "ssd:DefaultExperiment", deserialize = "DefaultExperiment"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<DefaultExperiment>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct System {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename(serialize = "ssd:Connectors", deserialize = "Connectors"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub connectors: Option<Connectors>,
    #[serde(
        rename(serialize = "ssd:ParameterBindings", deserialize = "ParameterBindings"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub parameter_bindings: Option<ParameterBindings>,
    #[serde(
        rename(serialize = "ssd:Elements", deserialize = "Elements"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub elements: Option<Elements>,
    #[serde(
        rename(serialize = "ssd:Connections", deserialize = "Connections"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub connections: Option<Connections>,
    #[serde(
        rename(
            serialize = "ssd:SignalDictionaries",
            deserialize = "SignalDictionaries"
        ),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub signal_dictionaries: Option<SignalDictionaries>,
    #[serde(
        rename(serialize = "ssd:Annotations", deserialize = "Annotations"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub annotations: Option<Annotations>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Elements {
    #[serde(
        rename(serialize = "ssd:Component", deserialize = "Component"),
        default
    )]
    pub components: Vec<Component>,
    /// Nested systems are not supported by this master; their presence is reported.
    #[serde(
        rename(serialize = "ssd:System", deserialize = "System"),
        default,
        skip_serializing
    )]
    pub systems: Vec<NestedName>,
    #[serde(
        rename(
            serialize = "ssd:SignalDictionaryReference",
            deserialize = "SignalDictionaryReference"
        ),
        default,
        skip_serializing_if = "Vec::is_empty"
    )]
    pub dictionary_refs: Vec<DictionaryRef>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct NestedName {
    #[serde(rename = "@name", default)]
    pub name: String,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Component {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@type", default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    #[serde(rename = "@source")]
    pub source: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename(serialize = "ssd:Connectors", deserialize = "Connectors"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub connectors: Option<Connectors>,
    #[serde(
        rename(serialize = "ssd:ParameterBindings", deserialize = "ParameterBindings"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub parameter_bindings: Option<ParameterBindings>,
    #[serde(
        rename(serialize = "ssd:Annotations", deserialize = "Annotations"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub annotations: Option<Annotations>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Connectors {
    #[serde(
        rename(serialize = "ssd:Connector", deserialize = "Connector"),
        default
    )]
    pub connectors: Vec<Connector>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Connector {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@kind")]
    pub kind: String,
    #[serde(
        rename(serialize = "ssc:Real", deserialize = "Real"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub real: Option<RealType>,
    #[serde(
        rename(serialize = "ssc:Integer", deserialize = "Integer"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub integer: Option<Empty>,
    #[serde(
        rename(serialize = "ssc:Boolean", deserialize = "Boolean"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub boolean: Option<Empty>,
    #[serde(
        rename(serialize = "ssc:String", deserialize = "String"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub string: Option<Empty>,
}

/// `<ssd:SignalDictionaries>`: named sets of signals that components write and read
/// through `SignalDictionaryReference` elements.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct SignalDictionaries {
    #[serde(
        rename(serialize = "ssd:SignalDictionary", deserialize = "SignalDictionary"),
        default
    )]
    pub dictionaries: Vec<SignalDictionaryDef>,
}

/// One dictionary: an .ssb file (`source`) or inline.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct SignalDictionaryDef {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@source", default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    #[serde(
        rename(serialize = "ssb:SignalDictionary", deserialize = "SignalDictionary"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub inline: Option<SignalDictionary>,
}

/// An SSB signal dictionary.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct SignalDictionary {
    #[serde(rename = "@version", default)]
    pub version: String,
    #[serde(
        rename(serialize = "ssb:DictionaryEntry", deserialize = "DictionaryEntry"),
        default
    )]
    pub entries: Vec<DictionaryEntry>,
}

/// A signal of a dictionary, by name: its type element (checked by `ssp_check`) is not a
/// step of its own, the value passes from the writer's unit to the reader's.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct DictionaryEntry {
    #[serde(rename = "@name")]
    pub name: String,
}

impl SignalDictionary {
    pub fn parse(xml: &str, what: &str) -> Result<SignalDictionary, String> {
        crate::ssp_check::check(xml, what, crate::ssp_check::Kind::Ssb)?;
        quick_xml::de::from_str(xml).map_err(|e| format!("{what}: {e}"))
    }
}

/// `<ssd:SignalDictionaryReference name="..." dictionary="...">` among the elements.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct DictionaryRef {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@dictionary")]
    pub dictionary: String,
    #[serde(
        rename(serialize = "ssd:Connectors", deserialize = "Connectors"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub connectors: Option<Connectors>,
}

/// `<ssc:Real unit="...">` of a connector: the unit the connector's value is in.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct RealType {
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
}

impl Connector {
    /// The unit a Real connector declares.
    pub fn unit(&self) -> Option<&str> {
        self.real.as_ref().and_then(|r| r.unit.as_deref())
    }

    /// The connector's declared type, if it declares one.
    pub fn ty(&self) -> Option<&'static str> {
        if self.real.is_some() {
            Some("Real")
        } else if self.integer.is_some() {
            Some("Integer")
        } else if self.boolean.is_some() {
            Some("Boolean")
        } else if self.string.is_some() {
            Some("String")
        } else {
            None
        }
    }

    pub fn typed(name: &str, kind: &str, ty: &str) -> Self {
        let mut c = Connector {
            name: name.into(),
            kind: kind.into(),
            ..Default::default()
        };
        match ty {
            "Real" => c.real = Some(RealType::default()),
            "Integer" => c.integer = Some(Empty {}),
            "Boolean" => c.boolean = Some(Empty {}),
            _ => c.string = Some(Empty {}),
        }
        c
    }
}

/// An element that carries no content (e.g. `<ssc:Real/>`).
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Empty {}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct ParameterBindings {
    #[serde(
        rename(serialize = "ssd:ParameterBinding", deserialize = "ParameterBinding"),
        default
    )]
    pub bindings: Vec<ParameterBinding>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct ParameterBinding {
    #[serde(rename = "@source", default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    #[serde(rename = "@prefix", default, skip_serializing_if = "Option::is_none")]
    pub prefix: Option<String>,
    #[serde(
        rename(serialize = "ssd:ParameterValues", deserialize = "ParameterValues"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub values: Option<ParameterValues>,
    #[serde(
        rename(serialize = "ssd:ParameterMapping", deserialize = "ParameterMapping"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub mapping: Option<ParameterMappingRef>,
}

/// `<ssd:ParameterMapping source="...">` (an .ssm file) or with the mapping inline.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct ParameterMappingRef {
    #[serde(rename = "@source", default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    #[serde(
        rename(serialize = "ssm:ParameterMapping", deserialize = "ParameterMapping"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub inline: Option<ParameterMapping>,
}

/// An SSM parameter mapping: which parameter of the source goes to which target, and how
/// its value is transformed on the way.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct ParameterMapping {
    #[serde(rename = "@version", default)]
    pub version: String,
    #[serde(
        rename(serialize = "ssm:MappingEntry", deserialize = "MappingEntry"),
        default
    )]
    pub entries: Vec<MappingEntry>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct MappingEntry {
    #[serde(rename = "@source")]
    pub source: String,
    #[serde(rename = "@target")]
    pub target: String,
    #[serde(
        rename = "@suppressUnitConversion",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub suppress_unit_conversion: Option<bool>,
    #[serde(
        rename(
            serialize = "ssc:LinearTransformation",
            deserialize = "LinearTransformation"
        ),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub linear: Option<LinearTransformation>,
    #[serde(
        rename(
            serialize = "ssc:BooleanMappingTransformation",
            deserialize = "BooleanMappingTransformation"
        ),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub boolean_map: Option<MapEntries>,
    #[serde(
        rename(
            serialize = "ssc:IntegerMappingTransformation",
            deserialize = "IntegerMappingTransformation"
        ),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub integer_map: Option<MapEntries>,
    #[serde(
        rename(
            serialize = "ssc:EnumerationMappingTransformation",
            deserialize = "EnumerationMappingTransformation"
        ),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub enumeration_map: Option<MapEntries>,
}

/// The `<ssc:MapEntry source="..." target="..."/>` of a mapping transformation.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct MapEntries {
    #[serde(rename(serialize = "ssc:MapEntry", deserialize = "MapEntry"), default)]
    pub entries: Vec<MapEntry>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct MapEntry {
    #[serde(rename = "@source")]
    pub source: String,
    #[serde(rename = "@target")]
    pub target: String,
}

impl ParameterMapping {
    pub fn parse(xml: &str, what: &str) -> Result<ParameterMapping, String> {
        crate::ssp_check::check_mapping(xml, what)?;
        quick_xml::de::from_str(xml).map_err(|e| format!("{what}: {e}"))
    }
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct ParameterValues {
    #[serde(rename(serialize = "ssv:ParameterSet", deserialize = "ParameterSet"))]
    pub set: ParameterSet,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Connections {
    #[serde(
        rename(serialize = "ssd:Connection", deserialize = "Connection"),
        default
    )]
    pub connections: Vec<Connection>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Connection {
    #[serde(
        rename = "@startElement",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_element: Option<String>,
    #[serde(rename = "@startConnector")]
    pub start_connector: String,
    #[serde(
        rename = "@endElement",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub end_element: Option<String>,
    #[serde(rename = "@endConnector")]
    pub end_connector: String,
    #[serde(
        rename = "@suppressUnitConversion",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub suppress_unit_conversion: Option<bool>,
    #[serde(
        rename(
            serialize = "ssc:LinearTransformation",
            deserialize = "LinearTransformation"
        ),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub linear: Option<LinearTransformation>,
}

/// `<ssc:LinearTransformation factor="..." offset="..."/>` on a connection: the end
/// connector gets factor·x + offset of the start connector's x (SSP 1.0 defaults 1 and 0).
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct LinearTransformation {
    #[serde(rename = "@factor", default = "one", serialize_with = "ser_f64")]
    pub factor: f64,
    #[serde(rename = "@offset", default, serialize_with = "ser_f64")]
    pub offset: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct DefaultExperiment {
    #[serde(
        rename = "@startTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_time: Option<f64>,
    #[serde(rename = "@stopTime", default, skip_serializing_if = "Option::is_none")]
    pub stop_time: Option<f64>,
    #[serde(
        rename(serialize = "ssd:Annotations", deserialize = "Annotations"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub annotations: Option<Annotations>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Annotations {
    #[serde(
        rename(serialize = "ssc:Annotation", deserialize = "Annotation"),
        default
    )]
    pub annotations: Vec<Annotation>,
}

/// An annotation; only the OSP step sizes are read, everything else is ignored.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Annotation {
    #[serde(rename = "@type")]
    pub kind: String,
    #[serde(
        rename(serialize = "osp:StepSizeHint", deserialize = "StepSizeHint"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub step_size_hint: Option<ValueAttr>,
    #[serde(
        rename(serialize = "osp:Algorithm", deserialize = "Algorithm"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub algorithm: Option<Algorithm>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct ValueAttr {
    #[serde(rename = "@value")]
    pub value: f64,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Algorithm {
    #[serde(rename(
        serialize = "osp:FixedStepAlgorithm",
        deserialize = "FixedStepAlgorithm"
    ))]
    pub fixed_step: FixedStep,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct FixedStep {
    #[serde(rename = "@baseStepSize")]
    pub base_step_size: f64,
}

impl Annotations {
    /// OSP annotations: a component step-size hint.
    pub fn step_hint(&self) -> Option<f64> {
        self.annotations
            .iter()
            .filter(|a| a.kind == OSP_ANNOTATION)
            .find_map(|a| a.step_size_hint.as_ref().map(|v| v.value))
    }
    /// OSP annotations: the fixed-step algorithm's base step.
    pub fn base_step(&self) -> Option<f64> {
        self.annotations
            .iter()
            .filter(|a| a.kind == OSP_ANNOTATION)
            .find_map(|a| a.algorithm.as_ref().map(|x| x.fixed_step.base_step_size))
    }
    pub fn osp_step_hint(h: f64) -> Self {
        Annotations {
            annotations: vec![Annotation {
                kind: OSP_ANNOTATION.into(),
                step_size_hint: Some(ValueAttr { value: h }),
                algorithm: None,
            }],
        }
    }
    pub fn osp_base_step(h: f64) -> Self {
        Annotations {
            annotations: vec![Annotation {
                kind: OSP_ANNOTATION.into(),
                step_size_hint: None,
                algorithm: Some(Algorithm {
                    fixed_step: FixedStep { base_step_size: h },
                }),
            }],
        }
    }
}

/// An SSV parameter set.
#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
#[serde(rename(serialize = "ssv:ParameterSet"))]
pub struct ParameterSet {
    #[serde(
        rename = "@xmlns:ssv",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub xmlns_ssv: Option<String>,
    #[serde(rename = "@version")]
    pub version: String,
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename(serialize = "ssv:Parameters", deserialize = "Parameters"),
        default
    )]
    pub parameters: Parameters,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    #[serde(
        rename(serialize = "ssv:Parameter", deserialize = "Parameter"),
        default
    )]
    pub parameters: Vec<Parameter>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Parameter {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename(serialize = "ssv:Real", deserialize = "Real"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub real: Option<RealValue>,
    #[serde(
        rename(serialize = "ssv:Integer", deserialize = "Integer"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub integer: Option<IntValue>,
    #[serde(
        rename(serialize = "ssv:Boolean", deserialize = "Boolean"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub boolean: Option<BoolValue>,
    #[serde(
        rename(serialize = "ssv:String", deserialize = "String"),
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub string: Option<StringValue>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct RealValue {
    #[serde(rename = "@value", serialize_with = "ser_f64")]
    pub value: f64,
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
}

fn ser_f64<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&model_description::xml::fmt_real(*v))
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct IntValue {
    #[serde(rename = "@value")]
    pub value: i64,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct BoolValue {
    #[serde(rename = "@value")]
    pub value: bool,
}

#[derive(Serialize, Deserialize, Debug, Clone, Default, PartialEq)]
pub struct StringValue {
    #[serde(rename = "@value")]
    pub value: String,
}

/// A parameter value as written in an SSV file.
#[derive(Clone, Debug, PartialEq)]
pub enum Literal {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
}

impl std::fmt::Display for Literal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Literal::Real(x) => write!(f, "{}", model_description::xml::fmt_real(*x)),
            Literal::Integer(i) => write!(f, "{i}"),
            Literal::Boolean(b) => write!(f, "{b}"),
            Literal::String(s) => write!(f, "{s:?}"),
        }
    }
}

impl Parameter {
    pub fn literal(&self) -> Option<Literal> {
        if let Some(r) = &self.real {
            Some(Literal::Real(r.value))
        } else if let Some(i) = &self.integer {
            Some(Literal::Integer(i.value))
        } else if let Some(b) = &self.boolean {
            Some(Literal::Boolean(b.value))
        } else {
            self.string
                .as_ref()
                .map(|s| Literal::String(s.value.clone()))
        }
    }

    pub fn new(name: &str, value: &Literal) -> Self {
        let mut p = Parameter {
            name: name.into(),
            ..Default::default()
        };
        match value {
            Literal::Real(x) => {
                p.real = Some(RealValue {
                    value: *x,
                    unit: None,
                })
            }
            Literal::Integer(i) => p.integer = Some(IntValue { value: *i }),
            Literal::Boolean(b) => p.boolean = Some(BoolValue { value: *b }),
            Literal::String(s) => p.string = Some(StringValue { value: s.clone() }),
        }
        p
    }
}

impl ParameterSet {
    pub fn new(name: &str, values: &[(String, Literal)]) -> Self {
        ParameterSet {
            xmlns_ssv: Some(NS_SSV.into()),
            version: "1.0".into(),
            name: name.into(),
            parameters: Parameters {
                parameters: values.iter().map(|(n, v)| Parameter::new(n, v)).collect(),
            },
        }
    }
}

fn to_xml<T: Serialize>(v: &T) -> String {
    let mut body = String::new();
    let mut ser = quick_xml::se::Serializer::new(&mut body);
    ser.indent(' ', 2);
    v.serialize(ser).expect("SSP types serialize");
    format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n")
}

impl Ssd {
    pub fn to_xml(&self) -> String {
        to_xml(self)
    }
    pub fn parse(xml: &str) -> Result<Ssd, String> {
        crate::ssp_check::check(xml, "SystemStructure.ssd", crate::ssp_check::Kind::Ssd)?;
        quick_xml::de::from_str(xml).map_err(|e| format!("SystemStructure.ssd: {e}"))
    }
}

impl ParameterSet {
    pub fn to_xml(&self) -> String {
        to_xml(self)
    }
    pub fn parse(xml: &str, what: &str) -> Result<ParameterSet, String> {
        crate::ssp_check::check(xml, what, crate::ssp_check::Kind::Ssv)?;
        quick_xml::de::from_str(xml).map_err(|e| format!("{what}: {e}"))
    }
}
