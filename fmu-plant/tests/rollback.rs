//! A failed fmi2DoStep keeps the state from before the step: the plant keeps only its
//! hidden state (`step_or_keep`), so check that nothing else changes.

use fmi2::model::{Events, Model};
use fmi2_testkit::rollback::{assert_failed_step_keeps_the_model, assert_good_step_is_do_step};
use fmu_plant::SmaFingerPlant;

fn running() -> SmaFingerPlant {
    let mut m = fmi2::values::start_model::<SmaFingerPlant>();
    m.validate().unwrap();
    m.initialize().unwrap();
    let mut ev = Events::default();
    for k in 0..400 {
        m.current = if k < 200 { 0.25 } else { 0.05 };
        m.step_or_keep(k as f64 * 0.005, 0.005, &mut ev).unwrap();
    }
    m
}

#[test]
fn a_failed_step_leaves_the_model_as_it_was() {
    // an external torque the joint cannot integrate: the state overflows within the step
    for (what, tau) in [("overflow", 1e308), ("NaN", f64::NAN)] {
        let mut m = running();
        m.tau_ext = tau;
        assert_failed_step_keeps_the_model(m, 2.0, 0.005, what);
    }
}

#[test]
fn a_good_step_is_the_same_through_either_path() {
    assert_good_step_is_do_step(running(), 2.0, 0.01);
}
