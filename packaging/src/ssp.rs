//! dist/SmaFingerLoop.ssp: the closed loop as an SSP 1.0 system (both FMUs, the
//! connections of MODEL_SPEC §4.9, and a parameter set with every parameter's start
//! value and a 20 deg set point), for SSP-capable tools (FMPy, OMSimulator, libcosim, ecos).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use model_description::xml::fmt_real;
use model_description::FmiModelDescription;

pub const NAME: &str = "SmaFingerLoop";

/// (from element, from connector, to element, to connector): the loop of §4.9. Only
/// component-to-component connections: libcosim does not take system-level connectors.
const CONNECTIONS: &[(&str, &str, &str, &str)] = &[
    ("plant", "theta", "controller", "theta_meas"),
    ("controller", "current", "plant", "current"),
];

/// The set point held by the controller's unconnected theta_ref input (20 deg, as in Exp. c).
pub const SET_POINT_DEG: f64 = 20.0;

/// Every output (for observation) and the connected inputs: an unconnected input keeps
/// the start value the parameter set gives it (a master must not overwrite it with 0).
fn connectors(element: &str, md: &FmiModelDescription) -> String {
    let mut s = String::new();
    for v in &md.model_variables.variables {
        let connected = CONNECTIONS.iter().any(|c| c.2 == element && c.3 == v.name);
        let kind = match v.causality.as_deref() {
            Some("input") if connected => "input",
            Some("output") => "output",
            _ => continue,
        };
        // libcosim needs the connector type spelled out
        let ty = if v.real.is_some() {
            "Real"
        } else if v.integer.is_some() {
            "Integer"
        } else {
            "Boolean"
        };
        let _ = writeln!(
            s,
            "          <ssd:Connector name=\"{}\" kind=\"{kind}\"><ssc:{ty}/></ssd:Connector>",
            v.name
        );
    }
    s
}

/// A component's SSV parameter set: every parameter with its start value, by the FMU's
/// own variable names (component-level binding, which libcosim and FMPy both read).
pub fn ssv(element: &str, md: &FmiModelDescription) -> String {
    let mut s = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"{element}-spec-defaults\">\n  <ssv:Parameters>\n",
    );
    {
        for v in &md.model_variables.variables {
            if v.causality.as_deref() != Some("parameter") {
                continue;
            }
            let value = if let Some(r) = &v.real {
                format!("<ssv:Real value=\"{}\"/>", fmt_real(r.start.unwrap_or(0.0)))
            } else if let Some(i) = &v.integer {
                format!("<ssv:Integer value=\"{}\"/>", i.start.unwrap_or(0))
            } else {
                format!(
                    "<ssv:Boolean value=\"{}\"/>",
                    v.boolean.as_ref().and_then(|b| b.start).unwrap_or(false)
                )
            };
            let _ = writeln!(
                s,
                "    <ssv:Parameter name=\"{}\">{value}</ssv:Parameter>",
                v.name
            );
        }
    }
    if element == "controller" {
        let _ = writeln!(
            s,
            "    <ssv:Parameter name=\"theta_ref\"><ssv:Real value=\"{}\"/></ssv:Parameter>",
            fmt_real(SET_POINT_DEG.to_radians())
        );
    }
    s.push_str("  </ssv:Parameters>\n</ssv:ParameterSet>\n");
    s
}

pub fn ssd(plant: &FmiModelDescription, ctrl: &FmiModelDescription) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        s,
        "<ssd:SystemStructureDescription xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" \
         xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" version=\"1.0\" name=\"{NAME}\">"
    );
    let _ = writeln!(s, "  <ssd:System name=\"{NAME}\" description=\"SMA finger plant with its ANFTSMC/ESMC controller, Jacobi loop of MODEL_SPEC 4.9\">");
    let _ = writeln!(s, "    <ssd:Elements>");
    for (name, md) in [("plant", plant), ("controller", ctrl)] {
        let _ = writeln!(
            s,
            "      <ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" source=\"resources/{}.fmu\">",
            md.co_simulation.model_identifier
        );
        let _ = writeln!(
            s,
            "        <ssd:Connectors>\n{}        </ssd:Connectors>",
            connectors(name, md)
        );
        let _ = writeln!(
            s,
            "        <ssd:ParameterBindings>\n          <ssd:ParameterBinding source=\"resources/{name}.ssv\"/>\n        </ssd:ParameterBindings>"
        );
        let _ = writeln!(s, "      </ssd:Component>");
    }
    let _ = writeln!(s, "    </ssd:Elements>\n    <ssd:Connections>");
    for (a, ac, b, bc) in CONNECTIONS {
        let _ = writeln!(
            s,
            "      <ssd:Connection startElement=\"{a}\" startConnector=\"{ac}\" endElement=\"{b}\" endConnector=\"{bc}\"/>"
        );
    }
    let _ = writeln!(s, "    </ssd:Connections>\n  </ssd:System>");
    let _ = writeln!(
        s,
        "  <ssd:DefaultExperiment startTime=\"0\" stopTime=\"60\"/>"
    );
    let _ = writeln!(s, "</ssd:SystemStructureDescription>");
    s
}

/// Write dist/SmaFingerLoop.ssp from the two packaged FMUs.
pub fn write(dist: &Path, fmus: &[PathBuf]) -> Result<PathBuf, String> {
    let mut mds = Vec::new();
    let mut entries: Vec<(String, Vec<u8>)> = Vec::new();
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
        entries.push((
            format!("resources/{}.fmu", md.co_simulation.model_identifier),
            bytes,
        ));
        mds.push(md);
    }
    let plant = mds
        .iter()
        .find(|m| m.model_name == "SmaFingerPlant")
        .ok_or("no plant FMU")?;
    let ctrl = mds
        .iter()
        .find(|m| m.model_name == "AnftsmcController")
        .ok_or("no controller FMU")?;
    entries.push(("SystemStructure.ssd".into(), ssd(plant, ctrl).into_bytes()));
    entries.push((
        "resources/plant.ssv".into(),
        ssv("plant", plant).into_bytes(),
    ));
    entries.push((
        "resources/controller.ssv".into(),
        ssv("controller", ctrl).into_bytes(),
    ));
    let dest = dist.join(format!("{NAME}.ssp"));
    let zipped = crate::zipping::zip_entries(&mut entries)?;
    std::fs::write(&dest, zipped).map_err(|e| format!("{}: {e}", dest.display()))?;
    println!("wrote {}", dest.display());
    Ok(dest)
}
