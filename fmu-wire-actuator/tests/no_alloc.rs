//! The master's per-step path through the exported C functions (fmi2SetReal of the
//! inputs, fmi2DoStep, fmi2GetReal of the outputs) performs no heap allocation, the
//! steps that log each kind of warning included. One test in this binary, so no other
//! thread allocates meanwhile.

use fmi2::Model;
use fmi2_testkit::alloc_count::CountingAlloc;
use fmi2_testkit::vrs;
use fmu_wire_actuator::SmaWireActuator;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new();

/// 2000 rounds of (current, x_tendon, v_tendon): the heap allocations and the steps that
/// returned fmi2Warning.
fn rounds(inputs: impl Fn(usize) -> [f64; 3]) -> (usize, usize) {
    let api = fmi2_testkit::api!(fmu_wire_actuator);
    let vars = SmaWireActuator::variables();
    // SAFETY: the actuator's own exported functions; three inputs as declared.
    unsafe {
        fmi2_testkit::fuzz::step_path_allocations(
            &api,
            &vrs(vars, &["current", "x_tendon", "v_tendon"]),
            |k| inputs(k).to_vec(),
            &vrs(vars, &["F_wire", "T_wire", "R_m", "sigma"]),
            2000,
            || ALLOC.count(),
        )
    }
}

#[test]
fn step_path_does_not_allocate() {
    // the current clipped: four times above i_max = 0.4 A, four times negative
    let clipped = rounds(|k| {
        let current = match k % 500 {
            0..100 => 0.45,
            250..350 => -0.05,
            _ => 0.0,
        };
        [current, 0.0, 0.0]
    });
    // the wire passing T_limit = 150 degC once under a held 0.3 A (it settles far above),
    // and sigma_limit
    let hot = rounds(|_| [0.3, 0.0, 0.0]);
    // the tendon beyond 10 % of L0 = 0.34 m in each of ten half-periods of 0.04 sin(pi t)
    let w = std::f64::consts::PI;
    let stroke = rounds(|k| {
        let t = k as f64 * 0.005;
        [0.0, 0.04 * (w * t).sin(), 0.04 * w * (w * t).cos()]
    });
    for (what, (n, warnings), least) in [
        ("clipped current", clipped, 8),
        ("T_limit", hot, 2),
        ("tendon stroke", stroke, 10),
    ] {
        assert_eq!(n, 0, "{what}: {n} heap allocations in 2000 steps");
        assert!(
            warnings >= least,
            "{what}: {warnings} steps with warnings, expected at least {least}"
        );
    }
    // held isometric (x = 0), the heated wire also passes sigma_limit = 600 MPa, on a step
    // of its own; the stroke stretches the wire past it in each of its five negative halves
    assert_eq!(
        hot.1, 2,
        "one excursion past T_limit and one past sigma_limit"
    );
    assert_eq!(
        stroke.1, 15,
        "one warning per excursion of the tendon, and one per excursion past sigma_limit"
    );
    let probe = ALLOC.count();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(
        ALLOC.count() > probe,
        "the counting allocator must see allocations"
    );
}
