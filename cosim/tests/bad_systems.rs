//! A bad system file gets a message naming the element: a missing FMU, an unknown
//! connector or component, mismatched types, an input with two sources, a step size a
//! component refuses, a declared connector that contradicts the FMU.

use std::path::{Path, PathBuf};

use cosim::{simulate, RunSpec, Shape, Stimulus, System};

fn dist() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist")
}

/// A system folder with the plant and the controller FMUs and `body` as its components
/// and connections.
fn system(name: &str, components: &str, connections: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smafmu-bad-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("resources")).unwrap();
    for f in ["SmaFingerPlant", "AnftsmcController"] {
        std::fs::copy(
            dist().join(format!("{f}.fmu")),
            dir.join(format!("resources/{f}.fmu")),
        )
        .expect("dist/ holds the FMUs: run `smafmu build` first");
    }
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="{name}">
  <ssd:System name="{name}">
    <ssd:Elements>{components}</ssd:Elements>
    <ssd:Connections>{connections}</ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.1"/>
</ssd:SystemStructureDescription>"#
    );
    std::fs::write(dir.join("SystemStructure.ssd"), ssd).unwrap();
    dir
}

const PLANT: &str = r#"<ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="resources/SmaFingerPlant.fmu"/>"#;
const CTRL: &str = r#"<ssd:Component name="controller" type="application/x-fmu-sharedlibrary" source="resources/AnftsmcController.fmu"/>"#;
const LOOP: &str = r#"<ssd:Connection startElement="plant" startConnector="theta" endElement="controller" endConnector="theta_meas"/>
<ssd:Connection startElement="controller" startConnector="current" endElement="plant" endConnector="current"/>"#;

fn refusal(dir: &Path, spec: RunSpec) -> String {
    let e = match System::load(dir) {
        Err(e) => e,
        Ok(sys) => simulate(&sys, &spec).expect_err("a bad system must be refused"),
    };
    let _ = std::fs::remove_dir_all(dir);
    println!("{e}");
    e
}

#[test]
fn a_good_system_runs() {
    let dir = system("good", &format!("{PLANT}{CTRL}"), LOOP);
    let r = simulate(&System::load(&dir).unwrap(), &RunSpec::default()).unwrap();
    assert_eq!(r.len(), 21);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_fmu_is_named() {
    let c = CTRL.replace("AnftsmcController.fmu", "Nowhere.fmu");
    let e = refusal(
        &system("missing", &format!("{PLANT}{c}"), LOOP),
        RunSpec::default(),
    );
    assert!(
        e.contains("ssd:Component \"controller\"") && e.contains("resources/Nowhere.fmu"),
        "{e}"
    );
}

#[test]
fn an_unknown_connector_or_component_is_named() {
    let bad = LOOP.replace(r#"startConnector="theta""#, r#"startConnector="thetta""#);
    let e = refusal(
        &system("connector", &format!("{PLANT}{CTRL}"), &bad),
        RunSpec::default(),
    );
    assert!(
        e.contains("plant.thetta") && e.contains("has no variable \"thetta\""),
        "{e}"
    );
    let bad = LOOP.replace(r#"endElement="controller""#, r#"endElement="ctrl""#);
    let e = refusal(
        &system("component", &format!("{PLANT}{CTRL}"), &bad),
        RunSpec::default(),
    );
    assert!(e.contains("there is no component \"ctrl\""), "{e}");
}

#[test]
fn mismatched_types_are_refused() {
    let bad = LOOP.replace(r#"startConnector="theta""#, r#"startConnector="taut""#);
    let e = refusal(
        &system("types", &format!("{PLANT}{CTRL}"), &bad),
        RunSpec::default(),
    );
    assert!(
        e.contains("types differ") && e.contains("taut is Boolean"),
        "{e}"
    );
}

#[test]
fn an_input_with_two_sources_is_refused() {
    let two = format!(
        r#"{LOOP}<ssd:Connection startElement="plant" startConnector="theta" endElement="controller" endConnector="theta_meas"/>"#
    );
    let e = refusal(
        &system("two", &format!("{PLANT}{CTRL}"), &two),
        RunSpec::default(),
    );
    assert!(e.contains("controller.theta_meas has two sources"), "{e}");
    // a stimulus on a connected input is a second source too
    let spec = RunSpec {
        stimuli: vec![Stimulus::new("plant.current", Shape::Constant(0.1), None)],
        ..Default::default()
    };
    let e = refusal(&system("stim", &format!("{PLANT}{CTRL}"), LOOP), spec);
    assert!(
        e.contains("plant.current") && e.contains("two sources"),
        "{e}"
    );
}

#[test]
fn a_step_a_component_refuses_is_named_with_its_reason() {
    let spec = RunSpec {
        step: Some(0.001),
        component_steps: vec![("controller".into(), 0.003)],
        ..Default::default()
    };
    let e = refusal(&system("step", &format!("{PLANT}{CTRL}"), LOOP), spec);
    assert!(
        e.contains("ssd:Component \"controller\" refused its communication step of 0.003")
            && e.contains("whole multiple of Ts"),
        "{e}"
    );
    let spec = RunSpec {
        component_steps: vec![("plant".into(), 0.0075)],
        ..Default::default()
    };
    let e = refusal(&system("multiple", &format!("{PLANT}{CTRL}"), LOOP), spec);
    assert!(e.contains("not a whole multiple of the base step"), "{e}");
}

#[test]
fn a_declared_connector_must_match_the_fmu() {
    let p = PLANT.replace(
        "/>",
        r#"><ssd:Connectors><ssd:Connector name="theta" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors></ssd:Component>"#,
    );
    let e = refusal(
        &system("kind", &format!("{p}{CTRL}"), LOOP),
        RunSpec::default(),
    );
    assert!(
        e.contains("ssd:Connector \"theta\" has kind \"input\""),
        "{e}"
    );
}

#[test]
fn a_parameter_binding_to_nothing_is_named() {
    let dir = system("binding", &format!("{PLANT}{CTRL}"), LOOP);
    let ssv = r#"<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="x"><ssv:Parameters><ssv:Parameter name="hh"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>"#;
    std::fs::write(dir.join("resources/p.ssv"), ssv).unwrap();
    let ssd = std::fs::read_to_string(dir.join("SystemStructure.ssd")).unwrap().replace(
        r#"source="resources/SmaFingerPlant.fmu"/>"#,
        r#"source="resources/SmaFingerPlant.fmu"><ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv"/></ssd:ParameterBindings></ssd:Component>"#,
    );
    std::fs::write(dir.join("SystemStructure.ssd"), ssd).unwrap();
    let e = refusal(&dir, RunSpec::default());
    assert!(
        e.contains("resources/p.ssv") && e.contains("no variable \"hh\""),
        "{e}"
    );
}

#[test]
fn a_connection_between_different_units_is_refused() {
    // rad/s into an input in rad: the master would pass the number unchanged
    let wrong = r#"<ssd:Connection startElement="plant" startConnector="omega" endElement="controller" endConnector="theta_meas"/>
<ssd:Connection startElement="controller" startConnector="current" endElement="plant" endConnector="current"/>"#;
    let e = refusal(
        &system("units", &format!("{PLANT}{CTRL}"), wrong),
        RunSpec::default(),
    );
    assert!(
        e.contains("plant.omega -> controller.theta_meas: the units \"rad/s\" and \"rad\" have different base units"),
        "{e}"
    );
    // a connector that declares another unit than its FMU's variable
    let plant = PLANT.replace(
        "/>",
        r#"><ssd:Connectors><ssd:Connector name="theta" kind="output"><ssc:Real unit="deg"/></ssd:Connector></ssd:Connectors></ssd:Component>"#,
    );
    let e = refusal(
        &system("conn-unit", &format!("{plant}{CTRL}"), LOOP),
        RunSpec::default(),
    );
    assert!(
        e.contains("ssd:Connector \"theta\" declares the unit \"deg\"") && e.contains("\"rad\""),
        "{e}"
    );
}

#[test]
fn what_this_master_would_ignore_is_refused_with_its_name() {
    let mapped = LOOP.replacen(
        "endConnector=\"theta_meas\"/>",
        "endConnector=\"theta_meas\"><ssc:IntegerMappingTransformation/></ssd:Connection>",
        1,
    );
    let e = refusal(
        &system("imt", &format!("{PLANT}{CTRL}"), &mapped),
        RunSpec::default(),
    );
    assert!(
        e.contains("<ssc:IntegerMappingTransformation> inside <Connection> is refused"),
        "{e}"
    );
    let dict = r#"<ssd:SignalDictionaryReference name="d" dictionary="signals"/>"#;
    let e = refusal(
        &system("dict", &format!("{PLANT}{CTRL}{dict}"), LOOP),
        RunSpec::default(),
    );
    assert!(
        e.contains(
            "ssd:SignalDictionaryReference \"d\": the system has no signal dictionary \"signals\""
        ),
        "{e}"
    );
}

/// A parameter value with a unit is converted into the FMU's unit: 22 degC is 295.15 K,
/// not a 22 K room.
#[test]
fn a_parameter_value_in_degc_is_converted() {
    let run = |value: &str| {
        let plant = PLANT.replace(
            "/>",
            &format!(
                r#"><ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="Ta">{value}</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>"#
            ),
        );
        let dir = system("degc", &format!("{plant}{CTRL}"), LOOP);
        let spec = RunSpec {
            record: vec!["plant.T_wire".into()],
            ..Default::default()
        };
        let r = System::load(&dir).and_then(|s| simulate(&s, &spec));
        let _ = std::fs::remove_dir_all(&dir);
        r
    };
    let t = |r: cosim::Results| r.col("plant.T_wire").unwrap()[0];
    let celsius = t(run(r#"<ssv:Real value="22" unit="degC"/>"#).unwrap());
    let kelvin = t(run(r#"<ssv:Real value="295.15"/>"#).unwrap());
    assert_eq!(celsius.to_bits(), kelvin.to_bits());
    assert!((celsius - 295.15).abs() < 1e-9, "{celsius}");
    let e = run(r#"<ssv:Real value="22" unit="furlong"/>"#).unwrap_err();
    assert!(
        e.contains("parameter \"plant.Ta\"") && e.contains("\"furlong\""),
        "{e}"
    );
}

/// A LinearTransformation on a connection: the input gets factor·x + offset of the
/// output, bit for bit as the same operations by hand.
#[test]
fn a_linear_transformation_scales_the_connection() {
    let (f, o) = (0.9, 0.01);
    let scaled = LOOP.replacen(
        "endConnector=\"theta_meas\"/>",
        &format!("endConnector=\"theta_meas\"><ssc:LinearTransformation factor=\"{f}\" offset=\"{o}\"/></ssd:Connection>"),
        1,
    );
    let dir = system("lt", &format!("{PLANT}{CTRL}"), &scaled);
    let spec = RunSpec {
        stop_time: Some(6.0),
        record: vec!["plant.theta".into(), "controller.theta_meas".into()],
        start_values: vec![cosim::StartValue::new(
            "controller.theta_ref",
            cosim::Literal::Real(0.35),
            None,
        )],
        ..Default::default()
    };
    let r = simulate(&System::load(&dir).unwrap(), &spec).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let (theta, meas) = (
        r.col("plant.theta").unwrap(),
        r.col("controller.theta_meas").unwrap(),
    );
    assert!(
        theta.iter().any(|&x| x.abs() > 1e-2),
        "the finger did not move: {:?} / {:?}",
        &theta[theta.len() - 3..],
        &meas[meas.len() - 3..]
    );
    for (k, (&t, &m)) in theta.iter().zip(meas).enumerate() {
        assert_eq!(
            m.to_bits(),
            (f * t + o).to_bits(),
            "row {k}: {m} against {f}*{t}+{o}"
        );
    }
    // not the untransformed loop
    let plain = system("plain", &format!("{PLANT}{CTRL}"), LOOP);
    let p = simulate(&System::load(&plain).unwrap(), &spec).unwrap();
    let _ = std::fs::remove_dir_all(&plain);
    assert_ne!(p.col("plant.theta").unwrap(), theta);
    // a transformation on a Boolean connection is refused
    let wrong = r#"<ssd:Connection startElement="plant" startConnector="over_temperature" endElement="controller" endConnector="use_current_input"><ssc:LinearTransformation factor="2"/></ssd:Connection>"#;
    let e = refusal(
        &system("ltb", &format!("{PLANT}{CTRL}"), &format!("{LOOP}{wrong}")),
        RunSpec::default(),
    );
    assert!(
        e.contains("a LinearTransformation applies to Real connections"),
        "{e}"
    );
}

/// The controller FMU with its theta_meas declared in deg (a unit its UnitDefinitions
/// has, BaseUnit rad factor pi/180): what another exporter's FMU in degrees looks like.
fn controller_in_degrees(dir: &Path) {
    use std::io::{Read, Write};
    let src = dist().join("AnftsmcController.fmu");
    let mut z = zip::ZipArchive::new(std::fs::File::open(src).unwrap()).unwrap();
    let out = std::fs::File::create(dir.join("resources/AnftsmcController.fmu")).unwrap();
    let mut w = zip::ZipWriter::new(out);
    for i in 0..z.len() {
        let mut f = z.by_index(i).unwrap();
        let name = f.name().unwrap().into_owned();
        let mut data = Vec::new();
        f.read_to_end(&mut data).unwrap();
        if name == "modelDescription.xml" {
            let md = String::from_utf8(data).unwrap();
            let at = md.find("name=\"theta_meas\"").unwrap();
            let u = at + md[at..].find("unit=\"rad\"").unwrap();
            data = format!("{}unit=\"deg\"{}", &md[..u], &md[u + 10..]).into_bytes();
        }
        w.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        w.write_all(&data).unwrap();
    }
    w.finish().unwrap();
}

/// rad into deg: the master converts through the two FMUs' unit definitions, and
/// suppressUnitConversion passes the number unchanged.
#[test]
fn a_connection_from_rad_to_deg_is_converted() {
    let run = |conn: &str| {
        let dir = system("deg", &format!("{PLANT}{CTRL}"), conn);
        controller_in_degrees(&dir);
        let spec = RunSpec {
            stop_time: Some(4.0),
            record: vec!["plant.theta".into(), "controller.theta_meas".into()],
            // open loop (the FMU still computes in rad, so its law is meaningless here), and
            // within its theta_meas bound of 10 (now degrees): 0.15 A for 4 s, about 7 deg
            stimuli: vec![Stimulus::new("plant.current", Shape::Constant(0.15), None)],
            ..Default::default()
        };
        let r = simulate(&System::load(&dir).unwrap(), &spec);
        let _ = std::fs::remove_dir_all(&dir);
        r.unwrap()
    };
    let meas_only = r#"<ssd:Connection startElement="plant" startConnector="theta" endElement="controller" endConnector="theta_meas"/>"#;
    let r = run(meas_only);
    let (theta, meas) = (
        r.col("plant.theta").unwrap(),
        r.col("controller.theta_meas").unwrap(),
    );
    let top = theta.iter().cloned().fold(0.0, f64::max);
    assert!(top > 0.02, "the finger did not move: {top} rad");
    let f = 1.0 / 0.017453292519943295;
    for (k, (&t, &m)) in theta.iter().zip(meas).enumerate() {
        assert_eq!(
            m.to_bits(),
            (f * t + 0.0).to_bits(),
            "row {k}: {m} deg against {t} rad"
        );
    }
    let suppressed = meas_only.replacen(
        "endConnector=\"theta_meas\"/>",
        "endConnector=\"theta_meas\" suppressUnitConversion=\"true\"/>",
        1,
    );
    let r = run(&suppressed);
    let (theta, meas) = (
        r.col("plant.theta").unwrap(),
        r.col("controller.theta_meas").unwrap(),
    );
    assert_eq!(
        theta, meas,
        "suppressUnitConversion passes the value unchanged"
    );
}

/// SSP's `prefix` is prepended to the names of the set: a component's set of bare names
/// bound at system level with prefix "plant." reaches plant.Ta.
#[test]
fn a_binding_prefix_is_prepended() {
    let set = |names: &str| {
        format!(
            r#"<ssd:ParameterBindings><ssd:ParameterBinding prefix="plant."><ssd:ParameterValues><ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="{names}"><ssv:Real value="300"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"#
        )
    };
    let run = |bindings: String| {
        let dir = system("prefix", &format!("{PLANT}{CTRL}"), LOOP);
        let ssd = dir.join("SystemStructure.ssd");
        let text = std::fs::read_to_string(&ssd).unwrap();
        let text = text.replacen("<ssd:Elements>", &format!("{bindings}<ssd:Elements>"), 1);
        std::fs::write(&ssd, text).unwrap();
        let spec = RunSpec {
            record: vec!["plant.T_wire".into()],
            ..Default::default()
        };
        let r = System::load(&dir).and_then(|s| simulate(&s, &spec));
        let _ = std::fs::remove_dir_all(&dir);
        r
    };
    let t = run(set("Ta")).unwrap().col("plant.T_wire").unwrap()[0];
    assert_eq!(t, 300.0, "Ta = 300 K through the prefix");
    // the prefix is not stripped from a name that already has it
    let e = run(set("plant.Ta")).unwrap_err();
    assert!(
        e.contains("plant.plant.Ta") || e.contains("\"plant.Ta\""),
        "{e}"
    );
}

/// A parameter mapping (SSM): inline or from a file, renaming the source's parameters and
/// transforming their values; an entry that maps nothing and a mapping that does not
/// apply are refused.
#[test]
fn a_parameter_mapping_renames_and_transforms() {
    const SSV_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
    const SSM_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping";
    let run = |params: &str, mapping: &str, ssm_file: Option<&str>| {
        let plant = PLANT.replace(
            "/>",
            &format!(
                r#"><ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet xmlns:ssv="{SSV_NS}" version="1.0" name="p"><ssv:Parameters>{params}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>{mapping}</ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>"#
            ),
        );
        let dir = system("ssm", &format!("{plant}{CTRL}"), LOOP);
        if let Some(text) = ssm_file {
            std::fs::write(dir.join("resources/m.ssm"), text).unwrap();
        }
        let spec = RunSpec {
            record: vec!["plant.T_wire".into()],
            ..Default::default()
        };
        let r = System::load(&dir).and_then(|s| simulate(&s, &spec));
        let _ = std::fs::remove_dir_all(&dir);
        r.map(|r| r.col("plant.T_wire").unwrap()[0])
    };
    let entries = |body: &str| {
        format!(
            r#"<ssm:ParameterMapping xmlns:ssm="{SSM_NS}" xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">{body}</ssm:ParameterMapping>"#
        )
    };
    // renamed, with the value's unit converted: 22 degC
    let inline = format!(
        "<ssd:ParameterMapping>{}</ssd:ParameterMapping>",
        entries(r#"<ssm:MappingEntry source="ambient" target="Ta"/>"#)
    );
    let t = run(
        r#"<ssv:Parameter name="ambient"><ssv:Real value="22" unit="degC"/></ssv:Parameter>"#,
        &inline,
        None,
    )
    .unwrap();
    assert_eq!(t.to_bits(), (22.0 + 273.15f64).to_bits());
    // from a file, through a LinearTransformation: 71.6 degF
    let (f, o): (f64, f64) = (5.0 / 9.0, 255.372_222_222_222_2);
    let file = entries(&format!(
        r#"<ssm:MappingEntry source="ambient_F" target="Ta"><ssc:LinearTransformation factor="{f:?}" offset="{o:?}"/></ssm:MappingEntry>"#
    ));
    let t = run(
        r#"<ssv:Parameter name="ambient_F"><ssv:Real value="71.6"/></ssv:Parameter>"#,
        r#"<ssd:ParameterMapping source="resources/m.ssm"/>"#,
        Some(&file),
    )
    .unwrap();
    assert_eq!(t.to_bits(), (f * 71.6 + o).to_bits());
    // an entry whose source the set lacks (a typo) maps nothing: refused
    let e = run(
        r#"<ssv:Parameter name="ambient"><ssv:Real value="295"/></ssv:Parameter>"#,
        &format!(
            "<ssd:ParameterMapping>{}</ssd:ParameterMapping>",
            entries(r#"<ssm:MappingEntry source="ambiant" target="Ta"/>"#)
        ),
        None,
    )
    .unwrap_err();
    assert!(e.contains("entry ambiant -> Ta names no parameter"), "{e}");
    // a Boolean mapping on a Real value does not apply
    let e = run(
        r#"<ssv:Parameter name="ambient"><ssv:Real value="295"/></ssv:Parameter>"#,
        &format!(
            "<ssd:ParameterMapping>{}</ssd:ParameterMapping>",
            entries(r#"<ssm:MappingEntry source="ambient" target="Ta"><ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation></ssm:MappingEntry>"#)
        ),
        None,
    )
    .unwrap_err();
    assert!(
        e.contains("the transformation does not apply to the value 295"),
        "{e}"
    );
}

/// Signal dictionaries: the loop wired through a dictionary (one output writes a signal,
/// the inputs connected out of it read it), from two references, gives the bits of the
/// directly wired loop; a signal read but not written, written twice, or not in the
/// dictionary is refused.
#[test]
fn a_signal_dictionary_carries_the_loop() {
    const DICT: &str = r#"</ssd:Connections><ssd:SignalDictionaries><ssd:SignalDictionary name="bus"><ssb:SignalDictionary xmlns:ssb="http://ssp-standard.org/SSP1/SystemStructureSignalDictionary" version="1.0"><ssb:DictionaryEntry name="angle"><ssc:Real unit="rad"/></ssb:DictionaryEntry><ssb:DictionaryEntry name="cmd"><ssc:Real unit="A"/></ssb:DictionaryEntry></ssb:SignalDictionary></ssd:SignalDictionary></ssd:SignalDictionaries>"#;
    let refs = r#"<ssd:SignalDictionaryReference name="sensors" dictionary="bus"/><ssd:SignalDictionaryReference name="drives" dictionary="bus"/>"#;
    let run = |connections: &str| {
        let dir = system("ssb", &format!("{PLANT}{CTRL}{refs}"), connections);
        let ssd = dir.join("SystemStructure.ssd");
        let text = std::fs::read_to_string(&ssd)
            .unwrap()
            .replacen("</ssd:Connections>", DICT, 1);
        std::fs::write(&ssd, text).unwrap();
        let spec = RunSpec {
            stop_time: Some(6.0),
            record: vec!["plant.theta".into(), "controller.current".into()],
            start_values: vec![cosim::StartValue::new(
                "controller.theta_ref",
                cosim::Literal::Real(0.35),
                None,
            )],
            ..Default::default()
        };
        let r = System::load(&dir).and_then(|s| simulate(&s, &spec));
        let _ = std::fs::remove_dir_all(&dir);
        (r, spec)
    };
    let conn = |a: &str, b: &str, c: &str, d: &str| {
        format!(
            r#"<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>"#
        )
    };
    let bus = [
        conn("plant", "theta", "sensors", "angle"),
        conn("sensors", "angle", "controller", "theta_meas"),
        conn("controller", "current", "drives", "cmd"),
        conn("drives", "cmd", "plant", "current"),
    ]
    .concat();
    let (r, spec) = run(&bus);
    let r = r.unwrap();
    let dir = system("direct", &format!("{PLANT}{CTRL}"), LOOP);
    let direct = simulate(&System::load(&dir).unwrap(), &spec).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    for col in ["plant.theta", "controller.current"] {
        let (a, b) = (r.col(col).unwrap(), direct.col(col).unwrap());
        assert!(
            a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{col}"
        );
    }
    assert!(r.col("plant.theta").unwrap().iter().any(|&x| x > 0.01));
    // read, never written
    let e = run(&[
        conn("sensors", "angle", "controller", "theta_meas"),
        conn("controller", "current", "plant", "current"),
    ]
    .concat())
    .0
    .unwrap_err();
    assert!(
        e.contains("signal \"angle\" of the dictionary \"bus\" is read") && e.contains("0 writers"),
        "{e}"
    );
    // two writers
    let e = run(&format!(
        "{bus}{}",
        conn("plant", "omega", "drives", "angle")
    ))
    .0
    .unwrap_err();
    assert!(e.contains("has 2 writers"), "{e}");
    // not an entry
    let e = run(&bus.replacen("endConnector=\"angle\"", "endConnector=\"angel\"", 1))
        .0
        .unwrap_err();
    assert!(
        e.contains("\"angel\" is not an entry of the signal dictionary \"bus\""),
        "{e}"
    );
}
