//! The contact law, the contact angles of docs/model-reference.md §3 and the parameter rules.

use fmi2::Model;
use fmu_grasp_object::object::{Contact, DEFAULT_SHAPES, FINGERS};
use fmu_grasp_object::GraspObject;

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

#[test]
fn contact_angles_are_the_check_values() {
    let c = Contact::default();
    let angle = |o: usize, i: usize| c.contact_angle(&DEFAULT_SHAPES[o], i).map(deg);
    // (object, finger, deg) from §3
    for (o, i, want) in [
        (0, 0, 21.668243),
        (0, 1, 29.940627),
        (0, 4, 29.940627),
        (1, 0, 20.000000),
        (1, 2, 28.055731),
        (2, 0, 26.387800),
        (2, 1, 31.387800),
    ] {
        let got = angle(o, i).unwrap();
        assert!(
            (got - want).abs() < 5e-7,
            "object {} finger {}: {got} vs {want}",
            o + 1,
            i + 1
        );
    }
    for i in 2..FINGERS {
        assert_eq!(angle(2, i), None, "finger {} cannot touch the ball", i + 1);
    }
}

#[test]
fn contact_law_pushes_back_and_decides_held() {
    let c = Contact::default();
    let s = &DEFAULT_SHAPES[2]; // the ball: thumb and index only
    let tc: Vec<f64> = (0..2).map(|i| c.contact_angle(s, i).unwrap()).collect();
    // thumb 0.05 rad in, index just short of its contact angle
    let theta = [tc[0] + 0.05, tc[1] - 1e-6, 1.0, 1.0, 1.0];
    let omega = [0.1, 0.0, 0.0, 0.0, 0.0];
    let r = c.react(Some(s), &theta, &omega);
    assert!(r.contact[0] && !r.contact[1]);
    let pen = theta[0] - tc[0];
    assert_eq!(r.tau[0], -(0.05 * pen + 1.0e-3 * 0.1));
    assert_eq!(r.tau[1], 0.0);
    assert!(
        r.tau[2..].iter().all(|&t| t == 0.0),
        "fingers that cannot touch get no torque"
    );
    assert!(!r.held, "the index does not grip");
    // both press in with more than tau_hold: held
    let theta = [tc[0] + 0.05, tc[1] + 0.05, 0.0, 0.0, 0.0];
    let r = c.react(Some(s), &theta, &[0.0; 5]);
    assert!(r.held && -r.tau[1] >= c.tau_hold);
    // a finger opening fast out of contact: the damper cannot pull (torque <= 0)
    let r = c.react(
        Some(s),
        &[tc[0] + 1e-4, 0.0, 0.0, 0.0, 0.0],
        &[-10.0, 0.0, 0.0, 0.0, 0.0],
    );
    assert_eq!(r.tau[0], 0.0);
    assert!(r.contact[0]);
    // nothing presented: nothing happens
    assert_eq!(c.react(None, &[1.0; 5], &[0.0; 5]).tau, [0.0; 5]);
}

#[test]
fn parameter_rules_name_what_is_wrong() {
    let ok = GraspObject::default();
    assert!(ok.validate().is_ok());
    let mut m = ok;
    m.law.k_c = -0.01;
    assert!(m.validate().unwrap_err().contains("k_c = -0.01"));
    let mut m = ok;
    m.shapes[0].radius = 0.06;
    let e = m.validate().unwrap_err();
    assert!(
        e.contains("object1_radius = 0.06") && e.contains("must be below object1_distance_1"),
        "{e}"
    );
    let mut m = ok;
    m.law.radius_scale = 2.0;
    assert!(m.validate().unwrap_err().contains("radius_scale"));
    // a finger that cannot touch an object is not checked against it
    let mut m = ok;
    m.shapes[2].distance[4] = 0.001;
    assert!(m.validate().is_ok());
    m.shapes[2].touches[4] = true;
    assert!(m.validate().is_err());
}
