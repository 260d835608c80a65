//! Controllers on separate threads, stepped concurrently through the exported C
//! functions, give bit for bit the results of running them one after another.

use fmu_controller::fmi2_exports::api;

fn controller(i: usize) -> Vec<f64> {
    let api = api();
    let params = [
        (116u32, 3000.0 + 500.0 * i as f64),
        (124u32, 1.0 + 0.2 * i as f64),
    ];
    let inputs = move |k: usize| {
        vec![
            0.3 * (k as f64 * 0.003 * (i + 1) as f64).sin(),
            0.2 + 0.02 * i as f64,
        ]
    };
    // SAFETY: api() is this FMU's exported functions.
    unsafe {
        fmi2::fuzz::drive(
            &api,
            &format!("ctrl{i}"),
            &params,
            &[20, 21],
            inputs,
            &[0, 1, 2, 3, 4, 5],
            4000,
            0.005,
        )
    }
}

#[test]
fn concurrent_instances_equal_sequential_ones() {
    fmi2::fuzz::assert_concurrent_equals_sequential(5, controller);
}
