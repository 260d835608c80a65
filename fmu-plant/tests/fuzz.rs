//! Random FMI call sequences through the exported C functions, checked against the
//! FMI 2.0 Co-Simulation state machine (fmi2::fuzz). About 60 s by default;
//! SMAFMU_FUZZ_SECONDS sets the budget.

#[test]
fn call_sequences_agree_with_the_state_machine() {
    let seconds: f64 = std::env::var("SMAFMU_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let target = fmi2::fuzz::Target {
        name: "SmaFingerPlant",
        api: fmu_plant::fmi2_exports::api(),
        vars: fmu_plant::VARIABLES.iter().map(|v| v.meta).collect(),
        good_steps: vec![0.005, 0.01, 0.0025, 0.001, 0.05],
        bad_steps: vec![4000.0],
    };
    let t0 = std::time::Instant::now();
    let counts = fmi2::fuzz::run(&target, seconds, 64);
    let json = fmi2::fuzz::to_json(target.name, &counts, t0.elapsed().as_secs_f64());
    print!("{json}");
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../target/conformance");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(format!("{dir}/fuzz-{}.json", target.name), json).unwrap();
    assert_eq!(counts.fatal, 0);
    assert!(counts.calls > 1000 && counts.refused_as_expected > 100);
}
