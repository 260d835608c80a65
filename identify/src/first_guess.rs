//! From an identified nominal model to a first controller parameter set for other hardware
//! (docs/tuning.md, "A first guess from the identification").
//!
//! The controller's defaults were chosen for this project's finger, whose nominal model
//! is the one identified on its own identification run (the model reference §10, Exp. a:
//! u = 0.2 − 0.2·cos(2πt/40) A for 80 s). The rule keeps the ratios the defaults have to
//! that model and carries them over to the identified one:
//!
//! * ĝ scales with the identified input gain: ĝ₀ = ĝ_default · g_n / g_n,ref;
//! * the reference filter ω_r scales with the fastest identified pole (the bandwidth the
//!   finger can follow): ω_r,0 = ω_r,default · |p|max / |p|max,ref;
//! * the observer's bandwidth (its poles sit at multiples of 1/εa) scales the same way:
//!   εa,0 = εa,default · |p|max,ref / |p|max.
//!
//! The reference model is identified afresh from the reference run, with the same settings
//! as the user's, so the rule gives exactly the defaults on the project's own run. It is a
//! starting point for `smafmu tune`, not a tuned set: the plant is far from linear.

use serde::Serialize;

use crate::nominal::{identify, Nominal, Options};
use crate::plant::{Plant, TS};
use crate::synth::{identification_run, Encoder};

use sma_physics::controller_defaults as defaults;

/// The controller parameters the rule sets, and their defaults (the controller's start
/// values come from the same constants).
pub const PARAMETERS: [&str; 3] = ["g_hat", "omega_r", "eps_a"];
pub const DEFAULTS: [f64; 3] = [defaults::G_HAT, defaults::OMEGA_R, defaults::EPS_A];

/// The first guess and how it was derived.
#[derive(Clone, Debug, Serialize)]
pub struct FirstGuess {
    pub g_hat: f64,
    pub omega_r: f64,
    pub eps_a: f64,
    /// g_n / g_n,ref
    pub gain_ratio: f64,
    /// |p|max / |p|max,ref
    pub speed_ratio: f64,
    pub reference_g_n: f64,
    pub reference_fastest_pole: f64,
    pub fastest_pole: f64,
    pub defaults: [f64; 3],
    pub rule: &'static str,
}

pub const RULE: &str = "g_hat = g_hat_default * g_n / g_n_ref; omega_r = omega_r_default * |p|max / |p|max_ref; \
eps_a = eps_a_default * |p|max_ref / |p|max; ref: the model identified with the same settings on this project's \
finger (its identification run, Exp. a)";

/// The largest pole magnitude of a model.
pub fn fastest_pole(m: &Nominal) -> f64 {
    m.poles.iter().map(|p| p.re.hypot(p.im)).fold(0.0, f64::max)
}

/// The reference model: the project's finger identified on its identification run with
/// these settings.
pub fn reference(opt: &Options) -> Result<Nominal, String> {
    let rec = identification_run(&Plant::new(), 40.0, 80.0, TS, Encoder::EXACT, 0)?;
    identify(&rec, opt)
}

/// The first guess for the identified model `m` (identified with `opt`). Refused when
/// the model has no positive input gain or no pole away from 0: the rule then has nothing
/// to scale by.
pub fn first_guess(m: &Nominal, opt: &Options) -> Result<FirstGuess, String> {
    if !(m.g_hat.is_finite() && m.g_hat > 0.0) {
        return Err(format!(
            "the identified input gain g_hat = {} is not positive: more current should flex \
             the finger (a current or angle column with the wrong sign?); no first guess",
            m.g_hat
        ));
    }
    let p = fastest_pole(m);
    if !(p.is_finite() && p > 0.0) {
        return Err("the identified model has no pole away from 0; no first guess".into());
    }
    let r = reference(opt)?;
    let pr = fastest_pole(&r);
    let d = DEFAULTS;
    let gain_ratio = m.g_hat / r.g_hat;
    let speed_ratio = p / pr;
    Ok(FirstGuess {
        g_hat: d[0] * gain_ratio,
        omega_r: d[1] * speed_ratio,
        eps_a: d[2] / speed_ratio,
        gain_ratio,
        speed_ratio,
        reference_g_n: r.g_hat,
        reference_fastest_pole: pr,
        fastest_pole: p,
        defaults: d,
        rule: RULE,
    })
}

/// The first guess as an SSP parameter set for the controller component.
pub fn to_ssv(g: &FirstGuess, name: &str) -> String {
    let values: Vec<(String, cosim::Literal)> = PARAMETERS
        .iter()
        .zip([g.g_hat, g.omega_r, g.eps_a])
        .map(|(n, v)| (n.to_string(), cosim::Literal::Real(v)))
        .collect();
    cosim::ssp::ParameterSet::new(name, &values).to_xml()
}
