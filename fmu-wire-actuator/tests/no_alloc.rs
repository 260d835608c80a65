//! The master's per-step path through the exported C functions (fmi2SetReal of the
//! inputs, fmi2DoStep, fmi2GetReal of the outputs) performs no heap allocation, the
//! steps that log warnings included. One test in this binary, so no other thread
//! allocates meanwhile.

use fmi2::Model;
use fmi2_testkit::alloc_count::CountingAlloc;
use fmi2_testkit::vrs;
use fmu_wire_actuator::SmaWireActuator;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new();

/// The inputs pass every warning the actuator has: a negative current, a current above
/// i_max (0.4 A, which also heats the wire past T_limit) and a tendon stroke beyond 10 %
/// of L0 = 0.34 m; the slack state comes with the stroke's other sign.
#[test]
fn step_path_does_not_allocate() {
    let api = fmi2_testkit::api!(fmu_wire_actuator);
    let inputs = |k: usize| {
        let current = match (k / 250) % 4 {
            0 => 0.45,
            1 => -0.05,
            2 => 0.3,
            _ => 0.0,
        };
        let w = 2.0 * std::f64::consts::PI / 2.0;
        let t = k as f64 * 0.005;
        vec![current, 0.04 * (w * t).sin(), 0.04 * w * (w * t).cos()]
    };
    // SAFETY: the actuator's own exported functions; three inputs as declared.
    let (n, warnings) = unsafe {
        fmi2_testkit::fuzz::step_path_allocations(
            &api,
            &vrs(
                SmaWireActuator::variables(),
                &["current", "x_tendon", "v_tendon"],
            ),
            inputs,
            &vrs(
                SmaWireActuator::variables(),
                &["F_wire", "T_wire", "R_m", "sigma"],
            ),
            2000,
            || ALLOC.count(),
        )
    };
    assert_eq!(n, 0, "{n} heap allocations in 2000 steps");
    assert!(
        warnings >= 4,
        "{warnings} steps with warnings: the path must log several"
    );
    let probe = ALLOC.count();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(
        ALLOC.count() > probe,
        "the counting allocator must see allocations"
    );
}
