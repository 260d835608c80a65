//! Close until touch, then squeeze; latches cleared on a posture change; the rules.

use fmi2::Model;
use fmu_hand_command::command::{Command, FINGERS};
use fmu_hand_command::HandCommand;

#[test]
fn seek_latch_squeeze_and_clear() {
    let mut c = Command::default();
    let theta = [0.1; FINGERS];
    let none = [false; FINGERS];
    c.init(3, &theta, &none); // cylindrical grip: everyone seeks
    assert!(c.refs.iter().all(|&r| r == c.theta_close));
    let mut touch = none;
    touch[1] = true;
    let theta = [0.2, 0.5, 0.3, 0.3, 0.3];
    let (changed, latches) = c.sample(3, &theta, &touch);
    assert!(!changed && latches[1] == Some(0.5) && latches[0].is_none());
    assert_eq!(c.refs[1], 0.5 + c.press);
    assert_eq!(c.refs[0], c.theta_close);
    // the latch holds its angle while the finger moves on, and contact flickering off
    let (_, latches) = c.sample(3, &[0.2, 0.7, 0.3, 0.3, 0.3], &none);
    assert!(latches.iter().all(|l| l.is_none()));
    assert_eq!(c.refs[1], 0.5 + c.press);
    // a posture change clears every latch: pointing has fixed targets
    let (changed, _) = c.sample(1, &theta, &touch);
    assert!(changed && c.latched.iter().all(|&l| !l));
    assert_eq!(c.refs, c.postures.target[1]);
    // back to a grip: seeking again from theta_close, latching anew
    let (_, latches) = c.sample(3, &theta, &none);
    assert!(latches.iter().all(|l| l.is_none()) && c.refs[1] == c.theta_close);
}

#[test]
fn precision_grip_seeks_with_thumb_and_index_only() {
    let mut c = Command::default();
    c.init(5, &[0.0; FINGERS], &[false; FINGERS]);
    assert_eq!(c.refs[0], c.theta_close);
    assert_eq!(c.refs[1], c.theta_close);
    for i in 2..FINGERS {
        assert!((c.refs[i].to_degrees() - 35.0).abs() < 1e-12);
    }
}

#[test]
fn parameter_rules_name_what_is_wrong() {
    let ok = HandCommand::default();
    assert!(ok.validate().is_ok());
    let mut m = ok;
    m.cmd.press = -0.1;
    assert!(m.validate().unwrap_err().contains("press = -0.1"));
    let mut m = ok;
    m.cmd.postures.target[2][1] = 3.0;
    assert!(m.validate().unwrap_err().contains("posture2_target_2"));
    let mut m = ok;
    m.cmd.theta_close = 0.0;
    assert!(m.validate().unwrap_err().contains("theta_close"));
}
