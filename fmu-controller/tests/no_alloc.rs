//! The master's per-step path through the exported C functions (fmi2SetReal of the
//! inputs, fmi2DoStep, fmi2GetReal of the outputs) performs no heap allocation.
//! One test in this binary, so no other thread allocates meanwhile.

use fmi2_testkit::alloc_count::CountingAlloc;
use fmi2_testkit::vrs;
use fmu_controller::VARIABLES;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new();

#[test]
fn step_path_does_not_allocate() {
    let api = fmi2_testkit::api!(fmu_controller);
    let inputs = |k: usize| vec![0.001 * k as f64, 0.2, 0.0];
    // SAFETY: the controller's own exported functions; three inputs as declared.
    let (n, _) = unsafe {
        fmi2_testkit::fuzz::step_path_allocations(
            &api,
            &vrs(VARIABLES, &["theta_meas", "theta_ref", "dtheta_ref"]),
            inputs,
            &vrs(
                VARIABLES,
                &["current", "s", "theta1_hat", "theta2_hat", "u_raw"],
            ),
            2000,
            || ALLOC.count(),
        )
    };
    assert_eq!(n, 0, "{n} heap allocations in 2000 steps");
    let probe = ALLOC.count();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(
        ALLOC.count() > probe,
        "the counting allocator must see allocations"
    );
}
