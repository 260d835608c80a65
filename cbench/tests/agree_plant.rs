//! The C plant computes what the Rust plant computes: the two differ only in the last bits
//! of sin and cos (glibc's against the libm crate's), so the trajectories must agree to
//! 1e-9 relative. Run with --nocapture for the figures. A binary of its own: see agree.rs.

mod common;

use cbench::{CPlant, Status};
use common::Worst;
use fmi2::{Events, Model};
use fmu_plant::SmaFingerPlant;

const TS: f64 = 0.005;

/// The plant over 20 s of the benchmark's pulse train (0.3 A / 0 A, 2 s each), doStep by
/// doStep against the FMU's model SmaFingerPlant.
#[test]
fn plant_pulse_train() {
    let mut rs = fmi2::values::start_model::<SmaFingerPlant>();
    rs.validate().unwrap();
    rs.initialize().unwrap();
    let mut cs = CPlant::new();
    assert_eq!(cs.x(), rs.plant.x, "initial state");
    let mut ev = Events::new();
    let (mut theta, mut temp, mut rest) = (Worst::default(), Worst::default(), Worst::default());
    let mut theta_max: f64 = 0.0;
    for k in 0..4000u64 {
        let i = if (k / 400).is_multiple_of(2) {
            0.3
        } else {
            0.0
        };
        rs.current = i;
        rs.do_step(k as f64 * TS, TS, &mut ev).unwrap();
        let _ = ev.drain();
        cs.set_current(i);
        assert_ne!(cs.do_step(TS), Status::Error);
        let (x, want) = (cs.x(), rs.plant.x);
        let at = |n: &'static str| move || format!("t = {:.3} s: {n}", (k + 1) as f64 * TS);
        // θ starts at exactly 0: below 1e-3 rad (0.06°) the tolerance is absolute
        theta.check(x[1], want[1], 1e-3, &at("theta"));
        temp.check(x[0], want[0], 1.0, &at("T"));
        rest.check(x[2], want[2], 1e-3, &at("omega"));
        rest.check(x[3], want[3], 1e-3, &at("R"));
        rest.check(x[4], want[4], 1e-3, &at("delta"));
        let m = cs.memories();
        rest.check(m[0], rs.plant.mem.r_ma, 1e-3, &at("R_MA"));
        rest.check(m[1], rs.plant.mem.r_am, 1e-3, &at("R_AM"));
        theta_max = theta_max.max(want[1].abs());
    }
    // the train must have driven the wire through its bands, or the test shows little
    assert!(theta_max > 0.3, "theta only reached {theta_max} rad");
    println!("plant, 20 s pulse train: theta {theta}; T {temp}; omega, R, delta, memories {rest}");
}
