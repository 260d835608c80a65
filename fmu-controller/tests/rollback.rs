//! A failed fmi2DoStep keeps the state from before the step: the controller keeps only
//! the fields a step changes (`step_or_keep`), so check that nothing else changes, against
//! the whole-model copy the other FMUs use.

use fmi2::model::{Events, Model};
use fmu_controller::AnftsmcController;

fn running() -> AnftsmcController {
    let mut m = fmi2::values::start_model::<AnftsmcController>();
    m.theta_ref = 0.35;
    m.validate().unwrap();
    m.initialize().unwrap();
    let mut ev = Events::default();
    for k in 0..300 {
        m.theta_meas = 0.3 * (k as f64 * 0.01).sin();
        m.step_or_keep(k as f64 * 0.005, 0.005, &mut ev).unwrap();
    }
    m
}

#[test]
fn a_failed_step_leaves_the_model_as_it_was() {
    for (what, meas) in [
        ("overflow", 1e300),
        ("NaN", f64::NAN),
        ("infinite", f64::INFINITY),
    ] {
        let mut m = running();
        m.theta_meas = meas;
        let before = m;
        let mut ev = Events::default();
        // several samples in one call: the failure comes after the state has moved
        let r = m.step_or_keep(1.5, 0.02, &mut ev);
        assert!(r.is_err(), "{what}: the step should fail, got {r:?}");
        // bit for bit (PartialEq would take NaN != NaN)
        assert_eq!(format!("{m:?}"), format!("{before:?}"), "{what}");
        // and what the whole copy would keep: do_step alone did change the state
        let mut moved = before;
        assert!(moved.do_step(1.5, 0.02, &mut ev).is_err());
        assert_ne!(
            format!("{moved:?}"),
            format!("{before:?}"),
            "{what}: nothing to keep"
        );
    }
}

#[test]
fn a_good_step_is_the_same_through_either_path() {
    let mut a = running();
    let mut b = a;
    let mut ev = Events::default();
    a.theta_meas = 0.1;
    b.theta_meas = 0.1;
    a.step_or_keep(1.5, 0.01, &mut ev).unwrap();
    b.do_step(1.5, 0.01, &mut ev).unwrap();
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}
