//! Plant parameters fitted to a recording. The model is the plant FMU's own code, run
//! through its variable table: the recording's current drives it (held over each
//! sample, from rest), and the fit minimises the sum of squared angle errors (deg) over
//! every sample, by Levenberg–Marquardt inside bounds ([`crate::lm`]).
//!
//! Any Real parameter of the plant can be fitted, by its FMU name and in the FMU's
//! units (SI; temperatures in K, angles in rad). Default bounds, intersected with the
//! variable's own declared range:
//!
//! | parameter | default bounds |
//! |---|---|
//! | `h` | [20, 500] W/(m²·K) |
//! | `cp` | [300, 2000] J/(kg·K) |
//! | temperatures `Ta`, `Ms`, `Mf`, `As`, `Af` | start ± 30 K |
//! | `theta0` | [−10°, 30°] in rad |
//! | `Omega` (negative) | [4·start, start/4] |
//! | `k_s`, `Theta` (may be 0) | [0, 4·start] |
//! | any other (positive) | [start/4, 4·start] |
//!
//! Every proposed set goes through the plant's own validity check first; a set it
//! refuses is never run, and counts as a failed step. The plant starts from rest at
//! its `theta0` (0 by default): a recording that does not start at rest at that angle
//! needs `theta0` fitted too, or trimming.
//!
//! The standard errors take the recorded current as exact: a measured current's own
//! noise (1 mA RMS puts the truth some 17 standard errors from h) is not in them. The
//! report says so beside every interval, with the noise [`current_noise`] sees, and
//! [`Setup::bootstrap`] refits propagate it. The fit keeps to a budget of plant runs and
//! seconds ([`lm::Options`]) and reports its progress.

use std::time::Instant;

use serde::Serialize;

use crate::data::Recording;
use crate::lm;
use crate::plant::{real_parameter, Plant};

/// One fitted parameter: name, start and bounds (FMU units).
#[derive(Clone, Debug, PartialEq)]
pub struct Free {
    pub name: String,
    pub start: f64,
    pub lo: f64,
    pub hi: f64,
}

/// Default bounds for a parameter with start value `start`.
pub fn default_bounds(name: &str, start: f64) -> (f64, f64) {
    match name {
        "h" => (20.0, 500.0),
        "cp" => (300.0, 2000.0),
        "Ta" | "Ms" | "Mf" | "As" | "Af" => (start - 30.0, start + 30.0),
        "theta0" => ((-10.0f64).to_radians(), 30.0f64.to_radians()),
        "k_s" | "Theta" => (0.0, 4.0 * start.abs().max(f64::MIN_POSITIVE)),
        _ if start < 0.0 => (4.0 * start, start / 4.0),
        _ => (start / 4.0, 4.0 * start),
    }
}

/// What to fit: the free parameters and the plant they sit in (its other parameters
/// fixed at their present values).
#[derive(Clone)]
pub struct Setup {
    pub plant: Plant,
    pub free: Vec<Free>,
    pub lm: lm::Options,
    /// Refits for the errors-in-variables bootstrap (0: none), see [`calibrate`].
    pub bootstrap: usize,
}

impl Setup {
    /// The parameters `names` free, starting from the plant's present values, with the
    /// default bounds replaced by `bounds` where given. Refuses unknown names, repeated
    /// names, bounds for parameters that are not fitted, and a start outside its bounds.
    pub fn new(
        plant: Plant,
        names: &[&str],
        bounds: &[(String, f64, f64)],
    ) -> Result<Setup, String> {
        if names.is_empty() {
            return Err("name at least one parameter to fit".into());
        }
        let mut free: Vec<Free> = Vec::new();
        // `--fit "h, cp"` splits into "h" and " cp".
        for name in names.iter().map(|n| n.trim()).filter(|n| !n.is_empty()) {
            let v = real_parameter(name)?;
            if free.iter().any(|f| f.name == name) {
                return Err(format!("{name} is named twice in the parameters to fit"));
            }
            let start = plant.get(name)?;
            let (mut lo, mut hi) = default_bounds(name, start);
            if let Some(m) = v.meta.min {
                lo = lo.max(m);
            }
            if let Some(m) = v.meta.max {
                hi = hi.min(m);
            }
            free.push(Free {
                name: name.to_owned(),
                start,
                lo,
                hi,
            });
        }
        for (name, lo, hi) in bounds {
            let f = free.iter_mut().find(|f| &f.name == name).ok_or_else(|| {
                format!("bounds for {name}, which is not among the parameters to fit")
            })?;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(format!(
                    "bounds {name} = {lo}:{hi}: need finite lower < upper"
                ));
            }
            f.lo = *lo;
            f.hi = *hi;
        }
        for f in &free {
            if !(f.lo..=f.hi).contains(&f.start) {
                let unit = real_parameter(&f.name)?.meta.unit.unwrap_or("-");
                return Err(format!(
                    "the start value {} {unit} of {} lies outside its bounds [{}, {}] (bounds are in the FMU's units, {unit})",
                    f.start, f.name, f.lo, f.hi
                ));
            }
        }
        plant
            .check()
            .map_err(|e| format!("the plant's start parameters are refused: {e}"))?;
        Ok(Setup {
            plant,
            free,
            lm: lm::Options::default(),
            bootstrap: 0,
        })
    }

    /// The plant with the free parameters at `p`, or the plant's refusal.
    pub fn plant_at(&self, p: &[f64]) -> Result<Plant, String> {
        let mut m = self.plant;
        for (f, &x) in self.free.iter().zip(p) {
            m.set(&f.name, x)?;
        }
        m.check()?;
        Ok(m)
    }
}

/// One fitted parameter in the report.
#[derive(Clone, Debug, Serialize)]
pub struct Fitted {
    pub name: String,
    pub unit: String,
    pub start: f64,
    pub value: f64,
    /// Standard error from the Jacobian at the optimum: σ²·(JᵀJ)⁻¹, σ² = SSR/(n − p).
    pub std_error: f64,
    /// The further uncertainty from the plant's piecewise-smooth output (see `lm`), not
    /// in `std_error`: an estimate, from the spread of the smoothing step's targets.
    pub roughness_error: f64,
    /// Both together: sqrt(std_error² + roughness_error²). Like `std_error`, it takes
    /// the recorded current as exact.
    pub total_error: f64,
    /// With a bootstrap: the spread of the refits with the current's estimated noise
    /// and the angle's residual noise laid on again (None without one).
    pub bootstrap_error: Option<f64>,
    pub lower: f64,
    pub upper: f64,
    pub at_bound: bool,
}

/// The calibration and how well it fits.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    pub parameters: Vec<Fitted>,
    /// Correlation matrix of the estimates, in the order of `parameters`.
    pub correlations: Vec<Vec<f64>>,
    /// RMS of the angle error at the optimum (deg).
    pub residual_rms_deg: f64,
    /// RMS of the angle error with the start values (deg).
    pub start_rms_deg: f64,
    pub samples: usize,
    pub degrees_of_freedom: usize,
    pub iterations: usize,
    /// Plant runs, refused proposals included.
    pub evaluations: usize,
    /// Proposed sets the plant's validity check refused.
    pub refused: usize,
    pub stop: String,
    /// What the final smoothing step did (see `lm`).
    pub smoothing: String,
    /// Where Levenberg–Marquardt itself stopped, before the smoothing step.
    pub lm_values: Vec<f64>,
    pub fit_time_s: f64,
    /// Relative step of the finite-difference Jacobian.
    pub fd_step: f64,
    /// The fit stopped on its budget (model runs or seconds), not on convergence.
    pub out_of_budget: bool,
    /// The current's own noise (A RMS), estimated from its second differences.
    pub current_noise_a: f64,
    /// What the intervals assume about the current (printed beside each one).
    pub uncertainty_assumes: String,
    /// Refits in the bootstrap (0: none).
    pub bootstrap_refits: usize,
    /// The fitted plant's angle at every sample (deg); not in the JSON.
    #[serde(skip)]
    pub fitted_angle: Vec<f64>,
}

impl Calibration {
    pub fn value(&self, name: &str) -> Option<&Fitted> {
        self.parameters.iter().find(|p| p.name == name)
    }
}

/// Fit the free parameters to the recording.
pub fn calibrate(rec: &Recording, setup: &Setup) -> Result<Calibration, String> {
    calibrate_with_progress(rec, setup, &mut |_| {})
}

/// The current's white noise (A RMS) from its second differences, robustly (the MAD, so
/// steps of the excitation do not count): var(Δ²e) = 6σ² for white e, and a smooth
/// excitation's Δ² is far below a sensor's noise at a few ms.
pub fn current_noise(u: &[f64]) -> f64 {
    let mut d: Vec<f64> = u
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    1.4826 * d[d.len() / 2] / 6f64.sqrt()
}

/// Fewer bootstrap refits give a spread too noisy to report.
pub const MIN_REFITS: usize = 10;

/// A current noise below this (A RMS) is not mentioned: a smooth excitation's own
/// curvature gives about 5e-8 A at 5 ms.
pub const NOISE_SEEN: f64 = 1e-6;

/// [`calibrate`], telling `progress` what it does (one line each: the time of one plant
/// run and the budget, every accepted step, each bootstrap refit).
///
/// The standard errors take the recorded current as exact. With `setup.bootstrap` > 0,
/// an errors-in-variables bootstrap follows: each refit fits a recording made with the
/// fitted plant from the recorded current, the angle given white noise at the residual
/// RMS and the current white noise at [`current_noise`], and the spread of the refits is
/// `bootstrap_error`.
pub fn calibrate_with_progress(
    rec: &Recording,
    setup: &Setup,
    progress: &mut dyn FnMut(&str),
) -> Result<Calibration, String> {
    if (1..MIN_REFITS).contains(&setup.bootstrap) {
        return Err(format!(
            "a bootstrap of {} refits: its spread needs at least {MIN_REFITS}",
            setup.bootstrap
        ));
    }
    let mut cal = fit_once(rec, setup, progress)?;
    let sigma_u = current_noise(&rec.current);
    cal.current_noise_a = sigma_u;
    cal.uncertainty_assumes = if setup.bootstrap > 0 {
        format!("bootstrap: current noise {:.2e} A RMS propagated", sigma_u)
    } else {
        if sigma_u > NOISE_SEEN {
            format!(
                "exact current assumed; its own noise is {sigma_u:.2e} A RMS, not in the interval: use --bootstrap"
            )
        } else {
            format!("exact current assumed; no noise seen in it (below {NOISE_SEEN:e} A RMS)")
        }
    };
    if setup.bootstrap == 0 {
        return Ok(cal);
    }
    let fitted = setup.plant_at(&cal.parameters.iter().map(|p| p.value).collect::<Vec<_>>())?;
    let mut boot = setup.clone();
    boot.bootstrap = 0;
    boot.lm.smoothing_probes = 0;
    for (f, p) in boot.free.iter_mut().zip(&cal.parameters) {
        f.start = p.value;
    }
    boot.plant = fitted;
    let mut rng = crate::synth::Rng::new(0x5eed);
    let clean = fitted.run(&rec.current, rec.ts)?;
    let mut draws: Vec<Vec<f64>> = Vec::new();
    for b in 0..setup.bootstrap {
        let mut r = rec.clone();
        r.angle = clean
            .iter()
            .map(|a| a + cal.residual_rms_deg * rng.normal())
            .collect();
        r.current = rec
            .current
            .iter()
            .map(|u| (u + sigma_u * rng.normal()).max(0.0))
            .collect();
        match fit_once(&r, &boot, &mut |_| {}) {
            Ok(c) => {
                progress(&format!(
                    "bootstrap refit {}/{}: {}",
                    b + 1,
                    setup.bootstrap,
                    c.parameters
                        .iter()
                        .map(|p| format!("{} = {:.6}", p.name, p.value))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
                draws.push(c.parameters.iter().map(|p| p.value).collect());
            }
            Err(e) => progress(&format!("bootstrap refit {}: failed: {e}", b + 1)),
        }
    }
    let m = draws.len();
    if m < 2 {
        return Err("the bootstrap failed: fewer than 2 refits succeeded".into());
    }
    cal.bootstrap_refits = m;
    for (i, p) in cal.parameters.iter_mut().enumerate() {
        // The refits' RMS distance from the value they were made with (spread and bias),
        // with the roughness, which the refits do not see (no smoothing step).
        let ms = draws.iter().map(|d| (d[i] - p.value).powi(2)).sum::<f64>() / m as f64;
        p.bootstrap_error = Some((ms + p.roughness_error.powi(2)).sqrt());
    }
    Ok(cal)
}

fn fit_once(
    rec: &Recording,
    setup: &Setup,
    progress: &mut dyn FnMut(&str),
) -> Result<Calibration, String> {
    let n = rec.len();
    let np = setup.free.len();
    if n < 10 * (np + 1) {
        return Err(format!(
            "{}, line {} (the last row): {n} samples are too few to fit {np} parameter(s) (at least {})",
            rec.source,
            rec.lines[n - 1],
            10 * (np + 1)
        ));
    }
    let t0 = Instant::now();
    let mut buf = Vec::with_capacity(n);
    let mut residuals = |p: &[f64]| -> Result<Vec<f64>, String> {
        setup
            .plant_at(p)?
            .run_into(&rec.current, rec.ts, &mut buf)?;
        Ok(buf.iter().zip(&rec.angle).map(|(s, m)| s - m).collect())
    };
    let p0: Vec<f64> = setup.free.iter().map(|f| f.start).collect();
    let lo: Vec<f64> = setup.free.iter().map(|f| f.lo).collect();
    let hi: Vec<f64> = setup.free.iter().map(|f| f.hi).collect();
    let start_ssr: f64 = residuals(&p0)?.iter().map(|r| r * r).sum();
    let one_run = t0.elapsed().as_secs_f64();
    progress(&format!(
        "one plant run of {n} samples takes {one_run:.3} s; budget {} runs or {} s (about {:.1} s at most)",
        setup.lm.max_evaluations,
        setup.lm.max_seconds,
        (one_run * setup.lm.max_evaluations as f64).min(setup.lm.max_seconds)
    ));
    let names: Vec<&str> = setup.free.iter().map(|f| f.name.as_str()).collect();
    let o = lm::fit_with_progress(&mut residuals, &p0, &lo, &hi, &setup.lm, &mut |g| {
        let vals: Vec<String> = names
            .iter()
            .zip(g.p)
            .map(|(k, v)| format!("{k} = {v:.6}"))
            .collect();
        progress(&format!(
            "iteration {:>3}: RMS {:.5} deg, {} ({} runs, {:.1} s)",
            g.iteration,
            (g.ssr / n as f64).sqrt(),
            vals.join(", "),
            g.evaluations,
            g.elapsed_s
        ))
    })?;
    let fit_time_s = t0.elapsed().as_secs_f64();
    let dof = n - np;
    // σ² = SSR/(n − p) and cov = σ²·(JᵀJ)⁻¹, J the finite-difference Jacobian at the optimum.
    let sigma2 = o.ssr / dof as f64;
    let jtj = o.jacobian.transpose() * &o.jacobian;
    let cov = jtj
        .clone()
        .try_inverse()
        .map(|m| m * sigma2)
        .ok_or("the parameters are not identifiable from this recording: the Jacobian at the optimum is singular (the angle does not depend on some of them, or two act alike)")?;
    let se: Vec<f64> = (0..np).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
    let correlations = (0..np)
        .map(|i| (0..np).map(|j| cov[(i, j)] / (se[i] * se[j])).collect())
        .collect();
    let parameters = setup
        .free
        .iter()
        .enumerate()
        .map(|(i, f)| Fitted {
            name: f.name.clone(),
            unit: real_parameter(&f.name)
                .ok()
                .and_then(|v| v.meta.unit)
                .unwrap_or("")
                .to_owned(),
            start: f.start,
            value: o.p[i],
            std_error: se[i],
            roughness_error: o.roughness[i],
            total_error: se[i].hypot(o.roughness[i]),
            bootstrap_error: None,
            lower: f.lo,
            upper: f.hi,
            at_bound: o.at_bound[i],
        })
        .collect();
    let fitted_angle = setup.plant_at(&o.p)?.run(&rec.current, rec.ts)?;
    Ok(Calibration {
        parameters,
        correlations,
        residual_rms_deg: (o.ssr / n as f64).sqrt(),
        start_rms_deg: (start_ssr / n as f64).sqrt(),
        samples: n,
        degrees_of_freedom: dof,
        iterations: o.iterations,
        evaluations: o.evaluations,
        refused: o.refused,
        stop: o.stop,
        smoothing: o.smoothing,
        lm_values: o.p_lm,
        fit_time_s,
        fd_step: setup.lm.fd_step,
        out_of_budget: o.out_of_budget,
        current_noise_a: 0.0,
        uncertainty_assumes: String::new(),
        bootstrap_refits: 0,
        fitted_angle,
    })
}

/// The fitted values as an SSP parameter set (SSV 1.0) named `name`, for the plant FMU.
pub fn to_ssv(cal: &Calibration, name: &str) -> String {
    let values: Vec<(String, cosim::Literal)> = cal
        .parameters
        .iter()
        .map(|p| (p.name.clone(), cosim::Literal::Real(p.value)))
        .collect();
    cosim::ssp::ParameterSet::new(name, &values).to_xml()
}

/// "h=20:500,cp=300:2000" as bounds.
pub fn parse_bounds(s: &str) -> Result<Vec<(String, f64, f64)>, String> {
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .map(|item| {
            let bad = || format!("bounds \"{item}\": write name=lower:upper, e.g. h=20:500");
            let (name, range) = item.split_once('=').ok_or_else(bad)?;
            let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
            let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
            let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
            Ok((name.trim().to_owned(), lo, hi))
        })
        .collect()
}

/// "Ta=295.15,k_s=200" as name-value pairs (for `--fix` and `--start`; FMU units).
pub fn parse_assignments(s: &str, what: &str) -> Result<Vec<(String, f64)>, String> {
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .map(|item| {
            let bad = || {
                format!("{what} \"{item}\": write name=value in the FMU's units, e.g. Ta=295.15")
            };
            let (name, v) = item.split_once('=').ok_or_else(bad)?;
            let v: f64 = v.trim().parse().map_err(|_| bad())?;
            Ok((name.trim().to_owned(), v))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setup_refuses_what_cannot_be_fitted() {
        let p = Plant::new();
        let e = Setup::new(p, &["hh"], &[]).err().unwrap();
        assert!(
            e.contains("\"hh\" is not a Real parameter") && e.contains("cp"),
            "{e}"
        );
        let e = Setup::new(p, &["n_sub"], &[]).err().unwrap();
        assert!(e.contains("not a Real parameter"), "{e}");
        let e = Setup::new(p, &["theta"], &[]).err().unwrap();
        assert!(e.contains("not a Real parameter"), "{e}");
        let e = Setup::new(p, &["h", "h"], &[]).err().unwrap();
        assert!(e.contains("named twice"), "{e}");
        let e = Setup::new(p, &["h"], &[("cp".into(), 1.0, 2.0)])
            .err()
            .unwrap();
        assert!(e.contains("not among the parameters to fit"), "{e}");
        let e = Setup::new(p, &["h"], &[("h".into(), 5.0, 1.0)])
            .err()
            .unwrap();
        assert!(e.contains("lower < upper"), "{e}");
        // Bounds in degC for a temperature that the FMU takes in K.
        let e = Setup::new(p, &["As"], &[("As".into(), 70.0, 80.0)])
            .err()
            .unwrap();
        assert!(
            e.contains("outside its bounds [70, 80]") && e.contains("K"),
            "{e}"
        );
    }

    #[test]
    fn default_bounds_follow_the_parameter() {
        let s = Setup::new(Plant::new(), &["h", "cp", "Mf", "Omega", "k_s", "J0"], &[]).unwrap();
        let b: Vec<(f64, f64)> = s.free.iter().map(|f| (f.lo, f.hi)).collect();
        assert_eq!(b[0], (20.0, 500.0));
        assert_eq!(b[1], (300.0, 2000.0));
        assert!((b[2].0 - (35.86 + 273.15 - 30.0)).abs() < 1e-9);
        assert_eq!(b[3], (-8.24e9, -0.515e9));
        assert_eq!(b[4], (0.0, 800.0));
        assert_eq!(b[5], (1e-5, 1.6e-4));
    }

    #[test]
    fn a_set_the_plant_refuses_is_not_run() {
        // Mf below Ta: the rest state would not be martensitic.
        let s = Setup::new(Plant::new(), &["Mf"], &[]).unwrap();
        let e = s.plant_at(&[290.0]).err().unwrap();
        assert!(e.contains("Ta") && e.contains("Mf"), "{e}");
        assert!(s.plant_at(&[310.0]).is_ok());
    }

    #[test]
    fn bounds_parse() {
        assert_eq!(
            parse_bounds("h=20:500, cp=300:2000").unwrap(),
            vec![("h".into(), 20.0, 500.0), ("cp".into(), 300.0, 2000.0)]
        );
        assert!(parse_bounds("").unwrap().is_empty());
        assert!(parse_bounds("h=20").is_err());
        assert!(parse_bounds("h:20:30").is_err());
    }
}
