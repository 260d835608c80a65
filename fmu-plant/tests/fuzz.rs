//! Random FMI call sequences through the exported C functions, checked against the
//! FMI 2.0 Co-Simulation state machine (fmi2::fuzz). About 60 s by default;
//! SMAFMU_FUZZ_SECONDS sets the budget.

#[test]
fn call_sequences_agree_with_the_state_machine() {
    let target = fmi2::fuzz::Target {
        name: "SmaFingerPlant",
        api: fmu_plant::fmi2_exports::api(),
        vars: fmu_plant::VARIABLES.iter().map(|v| v.meta).collect(),
        good_steps: vec![0.005, 0.01, 0.0025, 0.001, 0.05],
        bad_steps: vec![4000.0],
    };
    fmi2::fuzz::fuzz_test(target, concat!(env!("CARGO_MANIFEST_DIR"), "/../target"));
}
