//! Controllers on separate threads, stepped concurrently through the exported C
//! functions, give bit for bit the results of running them one after another.

use fmi2_testkit::{vr, vrs};
use fmu_controller::VARIABLES;

fn controller(i: usize) -> Vec<f64> {
    let api = fmi2_testkit::api!(fmu_controller);
    let params = [
        (vr(VARIABLES, "g_hat"), 3000.0 + 500.0 * i as f64),
        (vr(VARIABLES, "l2"), 1.0 + 0.2 * i as f64),
    ];
    let inputs = move |k: usize| {
        vec![
            0.3 * (k as f64 * 0.003 * (i + 1) as f64).sin(),
            0.2 + 0.02 * i as f64,
        ]
    };
    let outputs = [
        "current",
        "s",
        "theta1_hat",
        "theta2_hat",
        "theta3_hat",
        "theta4_hat",
    ];
    // SAFETY: the FMU's own exported functions.
    unsafe {
        fmi2_testkit::fuzz::drive(
            &api,
            &format!("ctrl{i}"),
            &params,
            &vrs(VARIABLES, &["theta_meas", "theta_ref"]),
            inputs,
            &vrs(VARIABLES, &outputs),
            4000,
            0.005,
        )
    }
}

#[test]
fn concurrent_instances_equal_sequential_ones() {
    fmi2_testkit::fuzz::assert_concurrent_equals_sequential(5, controller);
}
