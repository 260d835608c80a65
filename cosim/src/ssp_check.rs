//! What this master reads of an SSP file, element by element and attribute by attribute.
//! The typed reader (`ssp.rs`) skips what it has no field for, which would run a system
//! with a `LinearTransformation` on a connection as if it had none, or apply a parameter
//! mapping's targets to nothing. So every file is first walked here: an element or
//! attribute that is not in the tables below is refused, naming it, its parent and its
//! line, before anything runs. Kept aside: annotations of other tools (SSP lets a reader
//! skip those), geometry and graphical elements (layout only), descriptive attributes
//! (`description`, `id`, authorship and dates) and the XML namespace declarations.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::ssp::OSP_ANNOTATION;

/// (element, its allowed parents, its allowed attributes). Local names: any namespace
/// prefix is accepted, as the reader does.
type Rule = (
    &'static str,
    &'static [&'static str],
    &'static [&'static str],
);

const SSD: &[Rule] = &[
    ("SystemStructureDescription", &[""], &["version", "name"]),
    (
        "System",
        &["SystemStructureDescription", "Elements"],
        &["name"],
    ),
    ("Elements", &["System"], &[]),
    (
        "Component",
        &["Elements"],
        &["name", "type", "source", "implementation"],
    ),
    (
        "Connectors",
        &["System", "Component", "SignalDictionaryReference"],
        &[],
    ),
    ("SignalDictionaries", &["System"], &[]),
    (
        "SignalDictionaryReference",
        &["Elements"],
        &["name", "dictionary"],
    ),
    ("Connector", &["Connectors"], &["name", "kind"]),
    ("Real", &["Connector"], &["unit"]),
    ("Integer", &["Connector"], &[]),
    ("Boolean", &["Connector"], &[]),
    ("String", &["Connector"], &[]),
    ("ParameterBindings", &["System", "Component"], &[]),
    (
        "ParameterBinding",
        &["ParameterBindings"],
        &["source", "prefix", "type"],
    ),
    ("ParameterValues", &["ParameterBinding"], &[]),
    (
        "ParameterMapping",
        &["ParameterBinding"],
        &["source", "type"],
    ),
    ("Connections", &["System"], &[]),
    (
        "Connection",
        &["Connections"],
        &[
            "startElement",
            "startConnector",
            "endElement",
            "endConnector",
            "suppressUnitConversion",
        ],
    ),
    (
        "LinearTransformation",
        &["Connection"],
        &["factor", "offset"],
    ),
    (
        "DefaultExperiment",
        &["SystemStructureDescription"],
        &["startTime", "stopTime"],
    ),
    (
        "Annotations",
        &[
            "SystemStructureDescription",
            "System",
            "Component",
            "DefaultExperiment",
        ],
        &[],
    ),
    ("Annotation", &["Annotations"], &["type"]),
];

const SSV: &[Rule] = &[
    (
        "ParameterSet",
        &["", "ParameterValues"],
        &["version", "name"],
    ),
    ("Parameters", &["ParameterSet"], &[]),
    ("Parameter", &["Parameters"], &["name"]),
    ("Real", &["Parameter"], &["value", "unit"]),
    ("Integer", &["Parameter"], &["value"]),
    ("Boolean", &["Parameter"], &["value"]),
    ("String", &["Parameter"], &["value"]),
    ("Annotations", &["ParameterSet"], &[]),
    ("Annotation", &["Annotations"], &["type"]),
];

/// Signal dictionaries: inside `<ssd:SignalDictionaries>` and in .ssb files.
const SSB: &[Rule] = &[
    (
        "SignalDictionary",
        &["", "SignalDictionaries", "SignalDictionary"],
        &["name", "source", "type", "version"],
    ),
    ("DictionaryEntry", &["SignalDictionary"], &["name"]),
    ("Real", &["DictionaryEntry"], &["unit"]),
    ("Integer", &["DictionaryEntry"], &[]),
    ("Boolean", &["DictionaryEntry"], &[]),
    ("Annotations", &["SignalDictionary", "DictionaryEntry"], &[]),
    ("Annotation", &["Annotations"], &["type"]),
];

const SSM: &[Rule] = &[
    ("ParameterMapping", &["", "ParameterMapping"], &["version"]),
    (
        "MappingEntry",
        &["ParameterMapping"],
        &["source", "target", "suppressUnitConversion"],
    ),
    (
        "LinearTransformation",
        &["MappingEntry"],
        &["factor", "offset"],
    ),
    ("BooleanMappingTransformation", &["MappingEntry"], &[]),
    ("IntegerMappingTransformation", &["MappingEntry"], &[]),
    ("EnumerationMappingTransformation", &["MappingEntry"], &[]),
    (
        "MapEntry",
        &[
            "BooleanMappingTransformation",
            "IntegerMappingTransformation",
            "EnumerationMappingTransformation",
        ],
        &["source", "target"],
    ),
    ("Annotations", &["ParameterMapping", "MappingEntry"], &[]),
    ("Annotation", &["Annotations"], &["type"]),
];

/// Inside `<ssc:Annotation type="com.opensimulationplatform">`: the step sizes.
const OSP: &[Rule] = &[
    ("StepSizeHint", &["Annotation"], &["value"]),
    ("Algorithm", &["Annotation"], &[]),
    ("FixedStepAlgorithm", &["Algorithm"], &["baseStepSize"]),
];

/// Layout only: skipped with everything inside.
const GEOMETRY: &[&str] = &[
    "ElementGeometry",
    "ConnectorGeometry",
    "ConnectionGeometry",
    "SystemGeometry",
    "GraphicalElements",
];

/// Descriptive attributes, on any element.
const DESCRIPTIVE: &[&str] = &[
    "description",
    "id",
    "author",
    "fileversion",
    "copyright",
    "license",
    "generationTool",
    "generationDateAndTime",
];

/// What the master does with some elements a file may hold, for the message.
fn why(elem: &str) -> &'static str {
    match elem {
        "BooleanMappingTransformation"
        | "IntegerMappingTransformation"
        | "EnumerationMappingTransformation" => {
            "mapping transformations are not supported (a LinearTransformation on a Real \
             connection is): the connection would pass the value untransformed"
        }
        "Units" | "Unit" | "BaseUnit" => {
            "unit definitions in system files are not supported; values with a `unit` this master \
             knows (deg, degC, mm, g, ms, MPa, ...) are converted into the FMU's unit"
        }
        "Enumerations" | "Enumeration" | "Binary" => {
            "enumeration and binary values are not supported"
        }
        "MetaData" => "metadata references are not supported",
        _ => "this master does not read it, and it would be ignored",
    }
}

fn local(name: &str) -> String {
    match name.rsplit_once(':') {
        Some((_, l)) => l.to_owned(),
        None => name.to_owned(),
    }
}

/// Refuse `xml` (the text of `file`, an SSD or an SSV) if it holds an element or attribute
/// this master does not read, with a message that names it.
/// The kind of SSP file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Ssd,
    Ssv,
    Ssm,
    Ssb,
}

/// `check` for an .ssm file.
pub fn check_mapping(xml: &str, file: &str) -> Result<(), String> {
    check(xml, file, Kind::Ssm)
}

pub fn check(xml: &str, file: &str, kind: Kind) -> Result<(), String> {
    let mut reader = Reader::from_str(xml);
    let mut stack: Vec<String> = Vec::new();
    // depth at which a skipped subtree began (an annotation of another tool, geometry)
    let mut skip_from: Option<usize> = None;
    let mut osp_depth: Option<usize> = None;
    loop {
        let pos = reader.buffer_position() as usize;
        let ev = reader
            .read_event()
            .map_err(|e| format!("{file}: not well-formed XML near byte {pos}: {e}"))?;
        let (start, empty): (Option<BytesStart>, bool) = match ev {
            Event::Start(s) => (Some(s.into_owned()), false),
            Event::Empty(s) => (Some(s.into_owned()), true),
            Event::End(_) => {
                stack.pop();
                if skip_from.is_some_and(|d| stack.len() < d) {
                    skip_from = None;
                }
                if osp_depth.is_some_and(|d| stack.len() < d) {
                    osp_depth = None;
                }
                continue;
            }
            Event::Eof => return Ok(()),
            _ => continue,
        };
        let s = start.expect("a start tag");
        let name = local(s.name().as_ref());
        let parent = stack.last().cloned().unwrap_or_default();
        // the line is counted only for a message
        let at = |what: String| {
            let line = 1 + xml.as_bytes()[..pos.min(xml.len())]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            format!("{file}, line {line}: {what}")
        };
        let depth = stack.len() + 1;
        if skip_from.is_none() {
            if GEOMETRY.contains(&name.as_str()) {
                skip_from = Some(depth);
            } else {
                let table: &[Rule] = if osp_depth.is_some() {
                    OSP
                } else {
                    match kind {
                        // inline parameter sets and mappings are SSV and SSM inside the SSD
                        Kind::Ssd if stack.iter().any(|e| e == "ParameterValues") => SSV,
                        Kind::Ssd if stack.iter().any(|e| e == "ParameterMapping") => SSM,
                        Kind::Ssd if stack.iter().any(|e| e == "SignalDictionaries") => SSB,
                        Kind::Ssd => SSD,
                        Kind::Ssv => SSV,
                        Kind::Ssm => SSM,
                        Kind::Ssb => SSB,
                    }
                };
                let Some((_, _, attrs)) = table
                    .iter()
                    .find(|(e, ps, _)| *e == name && ps.contains(&parent.as_str()))
                else {
                    let inside = if parent.is_empty() {
                        "at the top of the file".to_owned()
                    } else {
                        format!("inside <{parent}>")
                    };
                    return Err(at(format!(
                        "<{}> {inside} is refused: {}",
                        s.name().as_ref() as &str,
                        why(&name)
                    )));
                };
                let mut kind = None;
                for a in s.attributes().with_checks(false) {
                    let a = a.map_err(|e| at(format!("<{name}>: a malformed attribute: {e}")))?;
                    let key: String = (a.key.as_ref() as &str).to_owned();
                    let lk = local(a.key.as_ref());
                    if key == "xmlns" || key.starts_with("xmlns:") || key.starts_with("xsi:") {
                        continue;
                    }
                    if DESCRIPTIVE.contains(&lk.as_str()) {
                        continue;
                    }
                    if !attrs.contains(&lk.as_str()) {
                        let detail = match lk.as_str() {
                            "sourceBase" => {
                                "parameter sources are resolved against the SSD's folder only"
                            }
                            _ => "this master does not read it, and it would be ignored",
                        };
                        return Err(at(format!(
                            "attribute {key}=\"{}\" of <{}> is refused: {detail}",
                            a.value,
                            s.name().as_ref() as &str
                        )));
                    }
                    let v = a.value.clone().into_owned();
                    match (name.as_str(), lk.as_str()) {
                        ("Annotation", "type") => kind = Some(v),
                        ("Component", "implementation") if v != "CoSimulation" && v != "any" => {
                            return Err(at(format!(
                                "<{name}> implementation=\"{v}\" is refused: this master runs FMUs \
                                 as Co-Simulation"
                            )))
                        }
                        ("ParameterMapping", "type")
                            if v != "application/x-ssp-parameter-mapping" =>
                        {
                            return Err(at(format!(
                                "<{name}> type=\"{v}\" is refused: only SSM parameter mappings \
                                 (application/x-ssp-parameter-mapping) are read"
                            )))
                        }
                        ("ParameterBinding", "type") if v != "application/x-ssp-parameter-set" => {
                            return Err(at(format!(
                                "<{name}> type=\"{v}\" is refused: only SSV parameter sets \
                                 (application/x-ssp-parameter-set) are read"
                            )))
                        }
                        _ => {}
                    }
                }
                if name == "Annotation" {
                    if kind.as_deref() == Some(OSP_ANNOTATION) {
                        osp_depth = Some(depth);
                    } else {
                        // another tool's annotation: SSP lets a reader skip it
                        skip_from = Some(depth);
                    }
                }
            }
        }
        if empty {
            if skip_from == Some(depth) {
                skip_from = None;
            }
            if osp_depth == Some(depth) {
                osp_depth = None;
            }
        } else {
            stack.push(name);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{check, Kind};

    const HEAD: &str =
        r#"<ssd:SystemStructureDescription xmlns:ssd="x" xmlns:ssc="y" version="1.0" name="s">"#;

    fn ssd(system: &str) -> String {
        format!(
            "{HEAD}\n<ssd:System name=\"s\">{system}</ssd:System></ssd:SystemStructureDescription>"
        )
    }

    #[test]
    fn what_is_read_passes() {
        let ok = ssd(
            r#"<ssd:Elements><ssd:Component name="a" source="a.fmu" description="d">
            <ssd:Connectors><ssd:Connector name="x" kind="output"><ssc:Real unit="rad"/></ssd:Connector></ssd:Connectors>
            <ssd:ElementGeometry x1="0"><whatever/></ssd:ElementGeometry>
            <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="Ta">
                <ssv:Real value="22" unit="degC"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>
            </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
            <ssd:Annotations><ssc:Annotation type="org.other"><foo bar="1"/></ssc:Annotation>
              <ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value="0.005"/></ssc:Annotation>
            </ssd:Annotations></ssd:Component></ssd:Elements>
            <ssd:Connections><ssd:Connection startElement="a" startConnector="x" endElement="a" endConnector="y"/></ssd:Connections>"#,
        );
        check(&ok, "f.ssd", Kind::Ssd).unwrap();
    }

    #[test]
    fn what_would_be_ignored_is_refused_by_name() {
        for (body, want) in [
            (
                r#"<ssd:Connections><ssd:Connection startElement="a" startConnector="x" endElement="b" endConnector="y">
                  <ssc:BooleanMappingTransformation/></ssd:Connection></ssd:Connections>"#,
                "line 3: <ssc:BooleanMappingTransformation> inside <Connection> is refused: mapping",
            ),
            (
                r#"<ssd:Connections><ssd:Connection startElement="a" startConnector="x" endElement="b" endConnector="y">
                  <ssc:LinearTransformation factor="0.9" scale="2"/></ssd:Connection></ssd:Connections>"#,
                "attribute scale=\"2\" of <ssc:LinearTransformation> is refused",
            ),
            (
                r#"<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm" sourceBase="component"/></ssd:ParameterBinding></ssd:ParameterBindings>"#,
                "attribute sourceBase=\"component\" of <ssd:ParameterMapping> is refused: parameter sources",
            ),
            (
                r#"<ssd:Connections><ssd:Connection startElement="a" startConnector="x" endElement="b" endConnector="y" supressUnitConversion="true"/></ssd:Connections>"#,
                "attribute supressUnitConversion=\"true\" of <ssd:Connection> is refused",
            ),
            (
                r#"<ssd:Elements><ssd:SignalDictionaryReference name="d" dictionary="x" kind="bus"/></ssd:Elements>"#,
                "attribute kind=\"bus\" of <ssd:SignalDictionaryReference> is refused",
            ),
            (
                r#"<ssd:Elements><ssd:Component name="a" source="a.fmu" implementation="ModelExchange"/></ssd:Elements>"#,
                "implementation=\"ModelExchange\" is refused",
            ),
            (
                r#"<ssd:Elements><ssd:Component name="a" source="a.fmu"><ssd:Connectors><ssd:Connector name="x" kind="output"><ssc:Enumeration name="e"/></ssd:Connector></ssd:Connectors></ssd:Component></ssd:Elements>"#,
                "<ssc:Enumeration> inside <Connector> is refused",
            ),
        ] {
            let e = check(&ssd(body), "f.ssd", Kind::Ssd).unwrap_err();
            assert!(e.contains(want), "{e}\n  wanted: {want}");
            assert!(e.starts_with("f.ssd, line "), "{e}");
        }
    }

    #[test]
    fn parameter_files_too() {
        let ssv = r#"<ssv:ParameterSet xmlns:ssv="z" version="1.0" name="p">
<ssv:Parameters><ssv:Parameter name="x"><ssv:Real value="1" unit="deg"/></ssv:Parameter></ssv:Parameters>
<ssv:Units><ssc:Unit name="deg"/></ssv:Units></ssv:ParameterSet>"#;
        let e = check(ssv, "p.ssv", Kind::Ssv).unwrap_err();
        assert!(
            e.contains(
                "p.ssv, line 3: <ssv:Units> inside <ParameterSet> is refused: unit definitions"
            ),
            "{e}"
        );
        let e = check(
            &ssv.replace("<ssv:Units><ssc:Unit name=\"deg\"/></ssv:Units>", "")
                .replace("value=\"1\"", "value=\"1\" typo=\"2\""),
            "p.ssv",
            Kind::Ssv,
        )
        .unwrap_err();
        assert!(
            e.contains("attribute typo=\"2\" of <ssv:Real> is refused"),
            "{e}"
        );
    }
}
