//! Random FMI call sequences through the exported C functions, checked against the
//! FMI 2.0 Co-Simulation state machine (fmi2::fuzz). About 60 s by default;
//! SMAFMU_FUZZ_SECONDS sets the budget.

#[test]
fn call_sequences_agree_with_the_state_machine() {
    let target = fmi2::fuzz::Target {
        name: "AnftsmcController",
        api: fmu_controller::fmi2_exports::api(),
        vars: fmu_controller::VARIABLES.iter().map(|v| v.meta).collect(),
        // only whole multiples of Ts are steps of a 200 Hz controller
        good_steps: vec![0.005, 0.01, 0.015],
        bad_steps: vec![0.003, 0.0075, 1e-12],
    };
    fmi2::fuzz::fuzz_test(target, concat!(env!("CARGO_MANIFEST_DIR"), "/../target"));
}
