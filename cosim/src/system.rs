//! A system of FMUs read from an SSP file: its components, connections, parameter
//! bindings and default experiment, with every problem reported by the element it is in.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::ssp::{
    Literal, MapEntries, MappingEntry, ParameterBinding, ParameterMapping, ParameterSet,
    SignalDictionary, Ssd,
};
use std::collections::{BTreeMap, HashMap};

/// One component: an FMU instance of the system.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDef {
    pub name: String,
    /// The .fmu file, as found in the system's directory.
    pub fmu: PathBuf,
    /// The source as written in the SSD (for messages).
    pub source: String,
    /// An OSP StepSizeHint: the component's own communication step.
    pub step_hint: Option<f64>,
    /// Connectors declared in the SSD: (name, kind, type, unit of a Real).
    pub connectors: Vec<(String, String, Option<&'static str>, Option<String>)>,
}

/// An output of one component wired to an input of another.
#[derive(Clone, Debug, PartialEq)]
pub struct ConnectionDef {
    pub from: (String, String),
    pub to: (String, String),
    /// A LinearTransformation: the input gets factor·x + offset.
    pub linear: Option<(f64, f64)>,
    /// suppressUnitConversion="true": the value passes unchanged whatever the units.
    pub suppress_unit_conversion: bool,
}

/// A parameter (or input start value) from a parameter binding.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    pub component: String,
    pub variable: String,
    pub value: Literal,
    /// The `unit` of a Real value in the SSV (converted into the variable's unit).
    pub unit: Option<String>,
    /// Where it came from, for messages.
    pub origin: String,
}

#[derive(Debug)]
pub struct System {
    pub name: String,
    /// The directory the SSD's relative paths are resolved against.
    pub root: PathBuf,
    pub components: Vec<ComponentDef>,
    pub connections: Vec<ConnectionDef>,
    pub bindings: Vec<Binding>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The OSP FixedStepAlgorithm base step, if the SSD gives one.
    pub base_step: Option<f64>,
    _tmp: Option<TempDir>,
}

/// A directory removed when dropped.
#[derive(Debug)]
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A new directory below `parent` (the system's temporary directory when None).
    pub fn new_in(parent: Option<&Path>, what: &str) -> Result<TempDir, String> {
        static N: AtomicUsize = AtomicUsize::new(0);
        let base = parent
            .map(Path::to_path_buf)
            .unwrap_or_else(std::env::temp_dir);
        let p = base.join(format!(
            "smafmu-{what}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(TempDir(p))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The text of a file a system names (`source="resources/p.ssv"`), relative to its folder.
fn read_source(root: &Path, src: &str, what: &str) -> Result<String, String> {
    std::fs::read_to_string(root.join(src.trim_start_matches("./")))
        .map_err(|e| format!("{what}: source \"{src}\" cannot be read ({e})"))
}

fn bindings_of(
    pb: &ParameterBinding,
    root: &Path,
    where_: &str,
    component: Option<&str>,
    out: &mut Vec<Binding>,
) -> Result<(), String> {
    let (set, origin) = match (&pb.source, &pb.values) {
        (_, Some(v)) => (v.set.clone(), format!("{where_}: inline parameter values")),
        (Some(src), None) => {
            let text = read_source(root, src, &format!("{where_}: parameter binding"))?;
            (ParameterSet::parse(&text, src)?, src.clone())
        }
        (None, None) => {
            return Err(format!(
                "{where_}: a parameter binding needs a source or inline parameter values"
            ))
        }
    };
    let mapping = match &pb.mapping {
        None => None,
        Some(m) => Some(match (&m.source, &m.inline) {
            (None, Some(inline)) => inline.clone(),
            (Some(src), None) => {
                let text = read_source(root, src, &format!("{where_}: parameter mapping"))?;
                ParameterMapping::parse(&text, src)?
            }
            (Some(src), Some(_)) => {
                return Err(format!(
                    "{where_}: ssd:ParameterMapping has both a source (\"{src}\") and an inline mapping"
                ))
            }
            (None, None) => {
                return Err(format!(
                    "{where_}: ssd:ParameterMapping needs a source or an inline ssm:ParameterMapping"
                ))
            }
        }),
    };
    let mut used = vec![false; mapping.as_ref().map_or(0, |m| m.entries.len())];
    for p in &set.parameters.parameters {
        let Some(value) = p.literal() else {
            return Err(format!(
                "{origin}: parameter \"{}\" has no value element",
                p.name
            ));
        };
        // SSP 1.0: the prefix is prepended to every name in the parameter source (a set of
        // bare names bound at system level to one component with prefix "plant.")
        let name = format!("{}{}", pb.prefix.as_deref().unwrap_or(""), p.name);
        // a mapping entry renames the parameter and transforms its value; a parameter no
        // entry names is applied by its own name, as it would be without a mapping
        let mut unit = p.real.as_ref().and_then(|r| r.unit.clone());
        let (name, value) = match mapping.as_ref().and_then(|m| {
            m.entries
                .iter()
                .position(|e| e.source == name)
                .map(|i| (i, &m.entries[i]))
        }) {
            None => (name, value),
            Some((i, e)) => {
                used[i] = true;
                let what = format!("{origin}: mapping entry {} -> {}", e.source, e.target);
                if e.suppress_unit_conversion == Some(true) {
                    unit = None;
                }
                (e.target.clone(), map_value(e, value, &what)?)
            }
        };
        let (comp, var) = match component {
            Some(c) => (c.to_owned(), name),
            None => match name.split_once('.') {
                Some((c, v)) => (c.to_owned(), v.to_owned()),
                None => {
                    return Err(format!(
                    "{origin}: system-level parameter \"{name}\" must be named component.variable"
                ))
                }
            },
        };
        out.push(Binding {
            component: comp,
            variable: var,
            value,
            unit,
            origin: origin.clone(),
        });
    }
    // an entry whose source the set does not have maps nothing: a misspelt name
    if let Some(m) = &mapping {
        if let Some(i) = used.iter().position(|u| !u) {
            return Err(format!(
                "{where_}: the parameter mapping's entry {} -> {} names no parameter of {origin} \
                 (after the prefix)",
                m.entries[i].source, m.entries[i].target
            ));
        }
    }
    Ok(())
}

/// A parameter value through a mapping entry's transformation.
fn map_value(e: &MappingEntry, v: Literal, what: &str) -> Result<Literal, String> {
    let n = [
        e.linear.is_some(),
        e.boolean_map.is_some(),
        e.integer_map.is_some(),
        e.enumeration_map.is_some(),
    ]
    .iter()
    .filter(|&&x| x)
    .count();
    if n > 1 {
        return Err(format!("{what}: more than one transformation"));
    }
    let lookup = |m: &MapEntries, key: &str, ty: &str| {
        m.entries
            .iter()
            .find(|x| x.source == key)
            .map(|x| x.target.clone())
            .ok_or_else(|| format!("{what}: the {ty} mapping has no entry for {key}"))
    };
    Ok(match (v, e) {
        (v, MappingEntry { linear: None, boolean_map: None, integer_map: None, enumeration_map: None, .. }) => v,
        (Literal::Real(x), MappingEntry { linear: Some(l), .. }) => Literal::Real(l.factor * x + l.offset),
        (Literal::Integer(i), MappingEntry { linear: Some(l), .. }) => Literal::Real(l.factor * i as f64 + l.offset),
        (Literal::Boolean(b), MappingEntry { boolean_map: Some(m), .. }) => {
            let t = lookup(m, if b { "true" } else { "false" }, "Boolean")?;
            match t.as_str() {
                "true" | "1" => Literal::Boolean(true),
                "false" | "0" => Literal::Boolean(false),
                _ => return Err(format!("{what}: Boolean mapping target \"{t}\" is not a Boolean")),
            }
        }
        (Literal::Integer(i), MappingEntry { integer_map: Some(m), .. }) => {
            let t = lookup(m, &i.to_string(), "Integer")?;
            Literal::Integer(
                t.parse()
                    .map_err(|_| format!("{what}: Integer mapping target \"{t}\" is not an integer"))?,
            )
        }
        (Literal::String(s), MappingEntry { enumeration_map: Some(m), .. }) => {
            Literal::String(lookup(m, &s, "Enumeration")?)
        }
        (v, _) => {
            return Err(format!(
                "{what}: the transformation does not apply to the value {v} (LinearTransformation takes \
                 a Real or Integer, BooleanMappingTransformation a Boolean, IntegerMappingTransformation \
                 an Integer, EnumerationMappingTransformation a String)"
            ))
        }
    })
}

/// The modelDescription inside an .fmu file.
pub fn model_description(fmu: &Path) -> Result<model_description::FmiModelDescription, String> {
    let f = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut z = zip::ZipArchive::new(f).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut xml = String::new();
    z.by_name("modelDescription.xml")
        .map_err(|e| format!("{}: {e}", fmu.display()))?
        .read_to_string(&mut xml)
        .map_err(|e| e.to_string())?;
    model_description::parse(&xml).map_err(|e| format!("{}: modelDescription: {e}", fmu.display()))
}

impl System {
    /// The components whose FMU has model name `model`.
    pub fn components_of(&self, model: &str) -> Result<Vec<String>, String> {
        let mut out = Vec::new();
        for c in &self.components {
            if model_description(&c.fmu)?.model_name == model {
                out.push(c.name.clone());
            }
        }
        Ok(out)
    }

    /// Read an .ssp archive, a directory holding SystemStructure.ssd, an .ssd file, or
    /// a single .fmu (a system of one component named after the file).
    pub fn load(path: &Path) -> Result<System, String> {
        Self::load_in(path, None)
    }

    /// One FMU as a system: one component, named after the file (`SmaFingerPlant.fmu`
    /// gives `SmaFingerPlant`; a `.` or `*` in the name becomes `_`, so that
    /// `component.variable` can name it), no connections, the FMU's DefaultExperiment.
    pub fn single_fmu(path: &Path) -> Result<System, String> {
        if !path.is_file() {
            return Err(format!("{}: no such FMU", path.display()));
        }
        let md = model_description(path)?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| md.model_name.clone())
            .replace(['.', '*'], "_");
        let de = md.default_experiment.as_ref();
        Ok(System {
            name: name.clone(),
            root: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
            components: vec![ComponentDef {
                name,
                fmu: path.to_path_buf(),
                source: path.display().to_string(),
                step_hint: None,
                connectors: Vec::new(),
            }],
            connections: Vec::new(),
            bindings: Vec::new(),
            start_time: de.and_then(|d| d.start_time).unwrap_or(0.0),
            stop_time: de.and_then(|d| d.stop_time),
            base_step: None,
            _tmp: None,
        })
    }

    /// As `load`, extracting an archive below `work` instead of the temporary directory.
    pub fn load_in(path: &Path, work: Option<&Path>) -> Result<System, String> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("fmu"))
        {
            return Self::single_fmu(path);
        }
        let (root, ssd_path, tmp) = if path.is_dir() {
            (path.to_path_buf(), path.join("SystemStructure.ssd"), None)
        } else if path.extension().is_some_and(|e| e == "ssd") {
            let root = path.parent().unwrap_or(Path::new(".")).to_path_buf();
            (root, path.to_path_buf(), None)
        } else {
            if !path.exists() {
                return Err(format!("{}: no such system file", path.display()));
            }
            let tmp = TempDir::new_in(work, "ssp")?;
            crate::importer::unzip(path, &tmp.0)?;
            (tmp.0.clone(), tmp.0.join("SystemStructure.ssd"), Some(tmp))
        };
        let text = std::fs::read_to_string(&ssd_path).map_err(|e| {
            format!(
                "{}: no SystemStructure.ssd in the system ({e})",
                path.display()
            )
        })?;
        let ssd = Ssd::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut sys =
            Self::from_ssd(&ssd, &root).map_err(|e| format!("{}: {e}", path.display()))?;
        sys._tmp = tmp;
        Ok(sys)
    }

    pub fn from_ssd(ssd: &Ssd, root: &Path) -> Result<System, String> {
        let s = &ssd.system;
        let elements = s.elements.clone().unwrap_or_default();
        if let Some(n) = elements.systems.first() {
            return Err(format!(
                "ssd:System \"{}\" contains the nested system \"{}\": this master runs flat systems; put its \
                 components at the top level",
                s.name, n.name
            ));
        }
        let mut components = Vec::new();
        let mut bindings = Vec::new();
        for c in &elements.components {
            if components.iter().any(|x: &ComponentDef| x.name == c.name) {
                return Err(format!("ssd:Component \"{}\" is defined twice", c.name));
            }
            if let Some(t) = &c.kind {
                if t != "application/x-fmu-sharedlibrary" {
                    return Err(format!(
                        "ssd:Component \"{}\" has type \"{t}\": only FMUs (application/x-fmu-sharedlibrary) run here",
                        c.name
                    ));
                }
            }
            let fmu = root.join(c.source.trim_start_matches("./"));
            if !fmu.is_file() {
                return Err(format!(
                    "ssd:Component \"{}\": its FMU \"{}\" is not in the system",
                    c.name, c.source
                ));
            }
            let where_ = format!("ssd:Component \"{}\"", c.name);
            for pb in c.parameter_bindings.iter().flat_map(|p| &p.bindings) {
                bindings_of(pb, root, &where_, Some(&c.name), &mut bindings)?;
            }
            components.push(ComponentDef {
                name: c.name.clone(),
                fmu,
                source: c.source.clone(),
                step_hint: c.annotations.as_ref().and_then(|a| a.step_hint()),
                connectors: c
                    .connectors
                    .iter()
                    .flat_map(|x| &x.connectors)
                    .map(|x| {
                        (
                            x.name.clone(),
                            x.kind.clone(),
                            x.ty(),
                            x.unit().map(str::to_owned),
                        )
                    })
                    .collect(),
            });
        }
        for pb in s.parameter_bindings.iter().flat_map(|p| &p.bindings) {
            bindings_of(
                pb,
                root,
                &format!("ssd:System \"{}\"", s.name),
                None,
                &mut bindings,
            )?;
        }
        // Signal dictionaries: the entries each one has, and which element refers to which.
        let mut dictionaries: HashMap<String, Vec<String>> = HashMap::new();
        for d in s.signal_dictionaries.iter().flat_map(|d| &d.dictionaries) {
            let dict = match (&d.source, &d.inline) {
                (None, Some(inline)) => inline.clone(),
                (Some(src), None) => {
                    let what = format!("ssd:SignalDictionary \"{}\"", d.name);
                    SignalDictionary::parse(&read_source(root, src, &what)?, src)?
                }
                _ => {
                    return Err(format!(
                        "ssd:SignalDictionary \"{}\" needs either a source or an inline ssb:SignalDictionary",
                        d.name
                    ))
                }
            };
            let names = dict.entries.iter().map(|e| e.name.clone()).collect();
            if dictionaries.insert(d.name.clone(), names).is_some() {
                return Err(format!(
                    "ssd:SignalDictionary \"{}\" is defined twice",
                    d.name
                ));
            }
        }
        let mut refs: HashMap<&str, &str> = HashMap::new();
        for r in &elements.dictionary_refs {
            if components.iter().any(|x| x.name == r.name) || refs.contains_key(r.name.as_str()) {
                return Err(format!(
                    "ssd:SignalDictionaryReference \"{}\": the name is taken by another element",
                    r.name
                ));
            }
            let Some(entries) = dictionaries.get(&r.dictionary) else {
                return Err(format!(
                    "ssd:SignalDictionaryReference \"{}\": the system has no signal dictionary \"{}\"",
                    r.name, r.dictionary
                ));
            };
            for k in r.connectors.iter().flat_map(|c| &c.connectors) {
                if !entries.contains(&k.name) {
                    return Err(format!(
                        "ssd:SignalDictionaryReference \"{}\": ssd:Connector \"{}\" is not an entry of the \
                         dictionary \"{}\"",
                        r.name, k.name, r.dictionary
                    ));
                }
            }
            refs.insert(&r.name, &r.dictionary);
        }
        let mut connections = Vec::new();
        // a dictionary's signal: who writes it (one output) and who reads it
        type Leg = ((String, String), Option<(f64, f64)>, bool, String);
        let mut writers: BTreeMap<(String, String), Vec<Leg>> = BTreeMap::new();
        let mut readers: BTreeMap<(String, String), Vec<Leg>> = BTreeMap::new();
        for c in s.connections.iter().flat_map(|c| &c.connections) {
            let what = format!(
                "ssd:Connection {}.{} -> {}.{}",
                c.start_element.as_deref().unwrap_or("<system>"),
                c.start_connector,
                c.end_element.as_deref().unwrap_or("<system>"),
                c.end_connector
            );
            let (Some(a), Some(b)) = (&c.start_element, &c.end_element) else {
                return Err(format!(
                    "{what}: connections to the system's own connectors are not supported; connect components directly"
                ));
            };
            // an end at a dictionary reference is a signal of its dictionary
            let signal = |e: &str, k: &str| -> Result<Option<(String, String)>, String> {
                let Some(d) = refs.get(e) else {
                    return Ok(None);
                };
                if !dictionaries[*d].iter().any(|x| x == k) {
                    return Err(format!(
                        "{what}: \"{k}\" is not an entry of the signal dictionary \"{d}\""
                    ));
                }
                Ok(Some((d.to_string(), k.to_string())))
            };
            let (sa, sb) = (signal(a, &c.start_connector)?, signal(b, &c.end_connector)?);
            for (e, sig) in [(a, &sa), (b, &sb)] {
                if sig.is_none() && !components.iter().any(|x| &x.name == e) {
                    return Err(format!("{what}: there is no component \"{e}\""));
                }
            }
            if let Some(l) = &c.linear {
                if !(l.factor.is_finite() && l.offset.is_finite()) {
                    return Err(format!(
                        "{what}: ssc:LinearTransformation factor = {}, offset = {}: both must be finite",
                        l.factor, l.offset
                    ));
                }
            }
            let linear = c.linear.map(|l| (l.factor, l.offset));
            let suppress = c.suppress_unit_conversion == Some(true);
            match (sa, sb) {
                (None, None) => connections.push(ConnectionDef {
                    from: (a.clone(), c.start_connector.clone()),
                    to: (b.clone(), c.end_connector.clone()),
                    linear,
                    suppress_unit_conversion: suppress,
                }),
                (None, Some(sig)) => writers.entry(sig).or_default().push((
                    (a.clone(), c.start_connector.clone()),
                    linear,
                    suppress,
                    what,
                )),
                (Some(sig), None) => readers.entry(sig).or_default().push((
                    (b.clone(), c.end_connector.clone()),
                    linear,
                    suppress,
                    what,
                )),
                (Some(_), Some(_)) => {
                    return Err(format!(
                    "{what}: a connection between two signal dictionary references carries nothing"
                ))
                }
            }
        }
        // each reader of a signal gets a connection from its one writer
        for ((d, k), rs) in &readers {
            let ws = writers
                .get(&(d.clone(), k.clone()))
                .map_or(&[][..], |w| &w[..]);
            let [(from, wl, ws_, wwhat)] = ws else {
                let list: Vec<&str> = ws.iter().map(|w| w.3.as_str()).collect();
                return Err(format!(
                    "signal \"{k}\" of the dictionary \"{d}\" is read ({}) but has {} writers{}: a \
                     signal needs exactly one output connected into it",
                    rs[0].3,
                    ws.len(),
                    if list.is_empty() { String::new() } else { format!(" ({})", list.join("; ")) }
                ));
            };
            for (to, rl, rs_, rwhat) in rs {
                if wl.is_some() && rl.is_some() {
                    return Err(format!(
                        "{wwhat} and {rwhat}: both legs of signal \"{k}\" carry a LinearTransformation; \
                         put one transformation on one leg"
                    ));
                }
                connections.push(ConnectionDef {
                    from: from.clone(),
                    to: to.clone(),
                    linear: wl.or(*rl),
                    suppress_unit_conversion: *ws_ || *rs_,
                });
            }
        }
        for b in &bindings {
            if !components.iter().any(|x| x.name == b.component) {
                return Err(format!(
                    "{}: parameter \"{}.{}\" names no component of the system",
                    b.origin, b.component, b.variable
                ));
            }
        }
        let de = ssd.default_experiment.as_ref();
        let base_step = de
            .and_then(|d| d.annotations.as_ref())
            .and_then(|a| a.base_step())
            .or_else(|| s.annotations.as_ref().and_then(|a| a.base_step()));
        Ok(System {
            name: s.name.clone(),
            root: root.to_path_buf(),
            components,
            connections,
            bindings,
            start_time: de.and_then(|d| d.start_time).unwrap_or(0.0),
            stop_time: de.and_then(|d| d.stop_time),
            base_step,
            _tmp: None,
        })
    }
}
