//! The first guess from an identification (identify/src/first_guess.rs): the defaults
//! exactly on the project's own run, the stated ratios elsewhere, and a refusal where the
//! rule has nothing to scale by.

use identify::first_guess::{fastest_pole, first_guess, reference};
use identify::nominal::{identify, Options};
use identify::plant::{Plant, TS};
use identify::synth::{identification_run, Encoder};

#[test]
fn the_projects_own_run_gives_the_defaults() {
    let opt = Options::default();
    let rec = identification_run(&Plant::new(), 40.0, 80.0, TS, Encoder::EXACT, 0).unwrap();
    let g = first_guess(&identify(&rec, &opt).unwrap(), &opt).unwrap();
    assert_eq!((g.gain_ratio, g.speed_ratio), (1.0, 1.0));
    assert_eq!([g.g_hat, g.omega_r, g.eps_a], g.defaults);
    assert_eq!(g.defaults, [4000.0, 1.0, 0.1]);
}

#[test]
fn another_finger_is_scaled_by_its_gain_and_its_fastest_pole() {
    // the heavy finger of the model reference §12.2, on a slower, gentler drive
    let mut p = Plant::new();
    p.set("J0", 0.033).unwrap();
    p.set("c", 2937.8).unwrap();
    let rec = identification_run(&p, 120.0, 240.0, TS, Encoder::EXACT, 0).unwrap();
    let opt = Options::default();
    let m = identify(&rec, &opt).unwrap();
    let g = first_guess(&m, &opt).unwrap();
    let r = reference(&opt).unwrap();
    assert_eq!(g.gain_ratio, m.g_hat / r.g_hat);
    assert_eq!(g.speed_ratio, fastest_pole(&m) / fastest_pole(&r));
    assert_eq!(g.g_hat, 4000.0 * g.gain_ratio);
    assert_eq!(g.omega_r, 1.0 * g.speed_ratio);
    assert_eq!(g.eps_a, 0.1 / g.speed_ratio);
    // heavier and more damped: less gain, slower
    assert!(g.gain_ratio < 0.1 && g.speed_ratio < 0.5, "{g:?}");
}

#[test]
fn a_model_without_a_positive_gain_gives_no_guess() {
    let opt = Options::default();
    let rec = identification_run(&Plant::new(), 40.0, 80.0, TS, Encoder::EXACT, 0).unwrap();
    let mut m = identify(&rec, &opt).unwrap();
    m.g_hat = -m.g_hat;
    let e = first_guess(&m, &opt).unwrap_err();
    assert!(
        e.contains("is not positive") && e.contains("wrong sign"),
        "{e}"
    );
}
