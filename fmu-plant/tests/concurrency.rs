//! Five fingers: instances on separate threads, stepped concurrently through the exported
//! C functions, give bit for bit the results of running them one after another.

use fmu_plant::fmi2_exports::api;

fn finger(i: usize) -> Vec<f64> {
    let api = api();
    // different heat transfer and load per finger; current pulses of different periods
    let params = [(106u32, 120.0 + 20.0 * i as f64)];
    let inputs = move |k: usize| {
        let on = (k / (150 + 40 * i)).is_multiple_of(2);
        vec![
            if on { 0.3 } else { 0.05 },
            0.01 * i as f64,
            if k % 1000 < 40 { 0.1 } else { 0.0 },
        ]
    };
    // SAFETY: api() is this FMU's exported functions.
    unsafe {
        fmi2::fuzz::drive(
            &api,
            &format!("finger{i}"),
            &params,
            &[10, 11, 12],
            inputs,
            &[0, 1, 2, 3, 4],
            4000,
            0.005,
        )
    }
}

#[test]
fn concurrent_instances_equal_sequential_ones() {
    fmi2::fuzz::assert_concurrent_equals_sequential(5, finger);
}
