//! A failed fmi2DoStep keeps the state from before the step: the controller keeps only
//! the fields a step changes (`step_or_keep`), so check that nothing else changes.

use fmi2::model::{Events, Model};
use fmi2_testkit::rollback::{assert_failed_step_keeps_the_model, assert_good_step_is_do_step};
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
        // several samples in one call: the failure comes after the state has moved
        assert_failed_step_keeps_the_model(m, 1.5, 0.02, what);
    }
}

#[test]
fn a_good_step_is_the_same_through_either_path() {
    let mut m = running();
    m.theta_meas = 0.1;
    assert_good_step_is_do_step(m, 1.5, 0.01);
}
