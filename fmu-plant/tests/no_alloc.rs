//! The master's per-step path through the exported C functions (fmi2SetReal of the
//! inputs, fmi2DoStep, fmi2GetReal of the outputs) performs no heap allocation.
//! One test in this binary, so no other thread allocates meanwhile.

use fmi2::Model;
use fmi2_testkit::alloc_count::CountingAlloc;
use fmi2_testkit::vrs;
use fmu_plant::SmaFingerPlant;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new();

/// The inputs overheat the wire past T_limit and back, so the path includes the steps
/// that log warnings.
#[test]
fn step_path_does_not_allocate() {
    let api = fmi2_testkit::api!(fmu_plant);
    let inputs = |k: usize| {
        vec![
            if (k / 200).is_multiple_of(2) {
                0.3
            } else {
                0.0
            },
            0.05,
            if k > 1500 { 0.1 } else { 0.0 },
        ]
    };
    // SAFETY: the plant's own exported functions; three inputs as declared.
    let (n, warnings) = unsafe {
        fmi2_testkit::fuzz::step_path_allocations(
            &api,
            &vrs(
                SmaFingerPlant::variables(),
                &["current", "load_mass", "slack"],
            ),
            inputs,
            &vrs(
                SmaFingerPlant::variables(),
                &["theta", "omega", "T_wire", "R_m", "sigma"],
            ),
            2000,
            || ALLOC.count(),
        )
    };
    assert_eq!(n, 0, "{n} heap allocations in 2000 steps");
    // 0.3 A passes T_limit and clips nothing: each heating phase gives one warning
    assert!(
        warnings >= 2,
        "{warnings} steps with warnings: the path must log some"
    );
    let probe = ALLOC.count();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(
        ALLOC.count() > probe,
        "the counting allocator must see allocations"
    );
}
