//! dist/<system>.ssp from a [`SystemDef`] and the packaged FMUs, written with cosim's
//! typed SSD/SSV structs. What each tool reads from it:
//!
//! * every component gets a component-level parameter binding (libcosim and `smafmu
//!   simulate` apply those) and the system gets one system-level set with the same values
//!   under `component.variable` names (for FMPy, which applies only the `parameter_set`
//!   passed to `simulate_ssp`: read it with `fmpy.ssp.ssd.read_ssd`);
//! * the values are the system's own settings (some may equal an FMU's start value, e.g.
//!   the index finger's inertia), and no Boolean `false` (FMPy 0.3.32 reads that literal
//!   as true);
//! * connectors are declared, typed, for connected variables only (libcosim needs the
//!   types; FMPy mis-wires a declared input that has no connection), so an unconnected
//!   input keeps the start value its binding gives it in every tool;
//! * the OSP annotations carry the base step (5 ms) and any component step, which libcosim
//!   reads (it crashes on a system without a base step unless given one) and the others
//!   ignore.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cosim::ssp::{
    self, Annotations, Component, Connection, Connections, Connector, Connectors,
    DefaultExperiment, Elements, ParameterBinding, ParameterBindings, ParameterSet, Ssd,
};
use cosim::Literal;
use model_description::FmiModelDescription;

use crate::systems::SystemDef;

fn var_type(md: &FmiModelDescription, name: &str) -> Option<&'static str> {
    md.model_variables
        .variables
        .iter()
        .find(|v| v.name == name)
        .map(|v| {
            if v.real.is_some() {
                "Real"
            } else if v.integer.is_some() {
                "Integer"
            } else {
                "Boolean"
            }
        })
}

fn check_values(sys: &SystemDef) -> Result<(), String> {
    for p in &sys.parts {
        for (n, v) in &p.values {
            if *v == Literal::Boolean(false) {
                return Err(format!(
                    "{}: {}.{n} = false: FMPy reads the SSV literal false as true; make it the FMU's start value instead",
                    sys.name, p.name
                ));
            }
        }
    }
    Ok(())
}

/// The SSD and the SSV files (path, text) of a system.
pub fn files(
    sys: &SystemDef,
    mds: &HashMap<String, FmiModelDescription>,
    base_step: f64,
) -> Result<(String, Vec<(String, String)>), String> {
    check_values(sys)?;
    let mut ssvs = Vec::new();
    let mut elements = Vec::new();
    let mut all_values = Vec::new();
    for p in &sys.parts {
        let md = mds.get(p.model).ok_or_else(|| {
            format!(
                "{}: component {} needs the FMU {}, which was not built",
                sys.name, p.name, p.model
            )
        })?;
        let mut connectors = Vec::new();
        for v in &md.model_variables.variables {
            let as_from = sys
                .connections
                .iter()
                .any(|c| c.0 == p.name && c.1 == v.name);
            let as_to = sys
                .connections
                .iter()
                .any(|c| c.2 == p.name && c.3 == v.name);
            if !(as_from || as_to) {
                continue;
            }
            let kind = if as_to { "input" } else { "output" };
            connectors.push(Connector::typed(
                &v.name,
                kind,
                var_type(md, &v.name).unwrap(),
            ));
        }
        for c in &sys.connections {
            for (comp, var) in [(&c.0, &c.1), (&c.2, &c.3)] {
                if comp == &p.name && var_type(md, var).is_none() {
                    return Err(format!("{}: {} has no variable {var}", sys.name, p.model));
                }
            }
        }
        let parameter_bindings = (!p.values.is_empty()).then(|| {
            let file = format!("resources/{}.ssv", p.name);
            ssvs.push((file.clone(), ParameterSet::new(&p.name, &p.values).to_xml()));
            ParameterBindings {
                bindings: vec![ParameterBinding {
                    source: Some(file),
                    prefix: None,
                    mapping: None,
                    values: None,
                }],
            }
        });
        all_values.extend(
            p.values
                .iter()
                .map(|(n, v)| (format!("{}.{n}", p.name), v.clone())),
        );
        elements.push(Component {
            name: p.name.clone(),
            kind: Some("application/x-fmu-sharedlibrary".into()),
            source: format!("resources/{}.fmu", md.co_simulation.model_identifier),
            description: None,
            connectors: Some(Connectors { connectors }),
            parameter_bindings,
            annotations: p.step.map(Annotations::osp_step_hint),
        });
    }
    let system_file = format!("resources/{}.ssv", sys.name);
    ssvs.push((
        system_file.clone(),
        ParameterSet::new(sys.name, &all_values).to_xml(),
    ));
    let ssd = Ssd {
        xmlns_ssc: Some(ssp::NS_SSC.into()),
        xmlns_ssd: Some(ssp::NS_SSD.into()),
        xmlns_ssv: None,
        xmlns_osp: Some(ssp::NS_OSP.into()),
        version: "1.0".into(),
        name: sys.name.into(),
        system: ssp::System {
            name: sys.name.into(),
            description: Some(sys.description.into()),
            connectors: None,
            parameter_bindings: Some(ParameterBindings {
                bindings: vec![ParameterBinding {
                    source: Some(system_file),
                    prefix: None,
                    mapping: None,
                    values: None,
                }],
            }),
            elements: Some(Elements {
                components: elements,
                systems: vec![],
                dictionary_refs: vec![],
            }),
            connections: Some(Connections {
                connections: sys
                    .connections
                    .iter()
                    .map(|c| Connection {
                        start_element: Some(c.0.clone()),
                        start_connector: c.1.clone(),
                        end_element: Some(c.2.clone()),
                        end_connector: c.3.clone(),
                        suppress_unit_conversion: None,
                        linear: None,
                    })
                    .collect(),
            }),
            signal_dictionaries: None,
            annotations: None,
        },
        default_experiment: Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(sys.stop_time),
            annotations: Some(Annotations::osp_base_step(base_step)),
        }),
    };
    Ok((ssd.to_xml(), ssvs))
}

/// Write dist/<name>.ssp for `sys`, with copies of the FMUs it uses.
pub fn write(
    dist: &Path,
    sys: &SystemDef,
    fmus: &[PathBuf],
    base_step: f64,
) -> Result<PathBuf, String> {
    let mut mds = HashMap::new();
    let mut bytes_of = HashMap::new();
    for f in fmus {
        let bytes = std::fs::read(f).map_err(|e| format!("{}: {e}", f.display()))?;
        let mut z =
            zip::ZipArchive::new(std::io::Cursor::new(&bytes)).map_err(|e| e.to_string())?;
        let mut xml = String::new();
        std::io::Read::read_to_string(
            &mut z
                .by_name("modelDescription.xml")
                .map_err(|e| e.to_string())?,
            &mut xml,
        )
        .map_err(|e| e.to_string())?;
        let md = model_description::parse(&xml).map_err(|e| e.to_string())?;
        bytes_of.insert(md.co_simulation.model_identifier.clone(), bytes);
        mds.insert(md.model_name.clone(), md);
    }
    let (ssd, ssvs) = files(sys, &mds, base_step)?;
    let mut entries: Vec<(String, Vec<u8>)> =
        vec![("SystemStructure.ssd".into(), ssd.into_bytes())];
    let mut used: Vec<&str> = sys.parts.iter().map(|p| p.model).collect();
    used.sort();
    used.dedup();
    for m in used {
        let id = &mds[m].co_simulation.model_identifier;
        entries.push((format!("resources/{id}.fmu"), bytes_of[id].clone()));
    }
    entries.extend(ssvs.into_iter().map(|(n, t)| (n, t.into_bytes())));
    let dest = dist.join(format!("{}.ssp", sys.name));
    let zipped = crate::zipping::zip_entries(&mut entries)?;
    std::fs::write(&dest, zipped).map_err(|e| format!("{}: {e}", dest.display()))?;
    Ok(dest)
}
