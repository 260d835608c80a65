//! `Model::step_or_keep` of a model that keeps only part of itself: a failed step must
//! leave the whole model as it was, and a good step must equal `do_step`'s.

use fmi2::model::{Events, Model};

/// Bit for bit, through Debug (PartialEq would take NaN != NaN).
fn same<M: std::fmt::Debug>(a: &M, b: &M) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// `failing` must fail a step from `t` of length `h` (`what` names the case).
pub fn assert_failed_step_keeps_the_model<M: Model + std::fmt::Debug>(
    failing: M,
    t: f64,
    h: f64,
    what: &str,
) {
    let mut m = failing;
    let mut ev = Events::default();
    let r = m.step_or_keep(t, h, &mut ev);
    assert!(r.is_err(), "{what}: the step should fail, got {r:?}");
    assert!(
        same(&m, &failing),
        "{what}: the failed step changed the model"
    );
    // and do_step alone does move the state, so there was something to keep
    let mut moved = failing;
    assert!(moved.do_step(t, h, &mut ev).is_err());
    assert!(!same(&moved, &failing), "{what}: nothing to keep");
}

/// A good step of `m` gives the same model through `step_or_keep` as through `do_step`.
pub fn assert_good_step_is_do_step<M: Model + std::fmt::Debug>(m: M, t: f64, h: f64) {
    let (mut a, mut b) = (m, m);
    let mut ev = Events::default();
    a.step_or_keep(t, h, &mut ev).unwrap();
    b.do_step(t, h, &mut ev).unwrap();
    assert!(same(&a, &b), "step_or_keep and do_step differ");
}
