//! The nominal model identified on the plant's own identification run reproduces the
//! published coefficients.

use identify::nominal::{identify, Options};
use identify::plant::{Plant, TS};
use identify::synth::{identification_run, Encoder};

/// a0, a1, a2, a3, ĝ_n as published for this plant (identified on the run below), with
/// the place of each one's last printed digit (7 significant figures).
const TABLE: [f64; 5] = [-3.136569, -0.3705965, -2.294459, -0.1393240, 72.57526];
const LAST_DIGIT: [f64; 5] = [1e-6, 1e-7, 1e-6, 1e-7, 1e-5];

#[test]
fn reproduces_the_published_coefficients() {
    // u = 0.2 − 0.2·cos(2πt/40) A at t_k, held; 80 s at 5 ms from rest, default parameters.
    let rec = identification_run(&Plant::new(), 40.0, 80.0, TS, Encoder::EXACT, 0).unwrap();
    assert_eq!(rec.len(), 16001);
    let m = identify(&rec, &Options::default()).unwrap();
    assert_eq!(m.first_regression_sample, 400);
    assert_eq!(m.regression_samples, 16001 - 400);
    let names = ["a0", "a1", "a2", "a3", "g_hat"];
    for (((name, got), want), digit) in names
        .iter()
        .zip(m.coefficients())
        .zip(TABLE)
        .zip(LAST_DIGIT)
    {
        let rel = (got - want) / want;
        eprintln!("{name}: {got:.9} published {want} relative {rel:+.2e}");
        // every printed digit: the published value is the identified one, rounded
        // (at most 2.2e-7 relative, what the README claims)
        assert!(
            (got - want).abs() <= 0.5 * digit * (1.0 + 1e-9),
            "{name} = {got}, published {want}: not the same to the last printed digit"
        );
        assert!(rel.abs() <= 2.2e-7, "{name}: relative {rel:e}");
    }
    // Published poles: 0.011 ± 1.516j and −0.161 (rounded to 3 decimals).
    let p = &m.poles;
    assert_eq!(p.len(), 3);
    assert!(
        (p[0].re - 0.011).abs() < 5e-4 && (p[0].im - 1.516).abs() < 5e-4,
        "{p:?}"
    );
    assert!(
        (p[1].re - 0.011).abs() < 5e-4 && (p[1].im + 1.516).abs() < 5e-4,
        "{p:?}"
    );
    assert!((p[2].re + 0.161).abs() < 5e-4 && p[2].im == 0.0, "{p:?}");
    // The model is marginally unstable, so its open-loop response drifts from the plant.
    eprintln!(
        "residual RMS {} deg/s^3, open-loop RMSE {} deg",
        m.regression_residual_rms, m.simulation_rmse
    );
    assert!(m.simulation_rmse.is_finite() && m.simulation_rmse > 0.0);
}

#[test]
fn coefficients_are_close_with_encoder_noise() {
    // The same run through a 0.05 deg RMS, 0.1 deg encoder: the filters average the noise.
    let rec = identification_run(&Plant::new(), 40.0, 80.0, TS, Encoder::RIG, 1).unwrap();
    let m = identify(&rec, &Options::default()).unwrap();
    for (got, want) in m.coefficients().iter().zip(TABLE) {
        assert!(((got - want) / want).abs() < 0.05, "{got} vs {want}");
    }
}
