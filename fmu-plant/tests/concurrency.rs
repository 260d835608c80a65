//! Five fingers: instances on separate threads, stepped concurrently through the exported
//! C functions, give bit for bit the results of running them one after another.

use fmi2::Model;
use fmi2_testkit::{vr, vrs};
use fmu_plant::SmaFingerPlant;

fn finger(i: usize) -> Vec<f64> {
    let api = fmi2_testkit::api!(fmu_plant);
    // different heat transfer and load per finger; current pulses of different periods
    let params = [(
        vr(SmaFingerPlant::variables(), "h"),
        120.0 + 20.0 * i as f64,
    )];
    let inputs = move |k: usize| {
        let on = (k / (150 + 40 * i)).is_multiple_of(2);
        vec![
            if on { 0.3 } else { 0.05 },
            0.01 * i as f64,
            if k % 1000 < 40 { 0.1 } else { 0.0 },
        ]
    };
    // SAFETY: the FMU's own exported functions.
    unsafe {
        fmi2_testkit::fuzz::drive(
            &api,
            &format!("finger{i}"),
            &params,
            &vrs(
                SmaFingerPlant::variables(),
                &["current", "load_mass", "slack"],
            ),
            inputs,
            &vrs(
                SmaFingerPlant::variables(),
                &["theta", "omega", "T_wire", "R_m", "sigma"],
            ),
            4000,
            0.005,
        )
    }
}

#[test]
fn concurrent_instances_equal_sequential_ones() {
    fmi2_testkit::fuzz::assert_concurrent_equals_sequential(5, finger);
}
