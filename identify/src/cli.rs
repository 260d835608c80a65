//! The two commands as functions: each reads a CSV recording, writes its outputs into a
//! folder and returns a short text summary (`smafmu identify` and `smafmu calibrate`).

use std::fmt::Write as _;
use std::path::Path;

use crate::calibrate::{self, Setup};
use crate::data::{Checks, Recording};
use crate::first_guess;
use crate::nominal::{self, Options};
use crate::plant::Plant;
use crate::plot::{self, Curve, Panel};

/// How to read a recording, beyond the defaults.
#[derive(Clone, Copy, Debug, Default)]
pub struct Reading {
    /// Set negative currents down to −clip_negative A to 0 (0: refuse them).
    pub clip_negative: f64,
    /// Resample timestamp jitter onto the uniform grid.
    pub resample: bool,
}

fn checks(plant: &Plant, r: &Reading) -> Result<Checks, String> {
    if !(r.clip_negative.is_finite() && (0.0..=0.05).contains(&r.clip_negative)) {
        return Err(format!(
            "--clip-negative {}: give a tolerance in A between 0 and 0.05 (a sensor's offset, not a signal)",
            r.clip_negative
        ));
    }
    Ok(Checks {
        i_max: plant.get("i_max")?,
        clip_negative: r.clip_negative,
        resample: r.resample,
        ..Checks::default()
    })
}

fn notes(s: &mut String, rec: &Recording) {
    for n in &rec.notes {
        let _ = writeln!(s, "  note: {n}");
    }
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn mkdir(out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))
}

/// The nominal model of a recording: writes `nominal_model.json` and `nominal_model.png`.
pub fn identify(csv: &Path, out_dir: &Path, lambda: f64, discard: f64) -> Result<String, String> {
    identify_with(csv, out_dir, lambda, discard, &Reading::default())
}

/// [`identify`] with the reading options.
pub fn identify_with(
    csv: &Path,
    out_dir: &Path,
    lambda: f64,
    discard: f64,
    reading: &Reading,
) -> Result<String, String> {
    let rec = Recording::load(csv, &checks(&Plant::new(), reading)?)?;
    let opt = Options { lambda, discard };
    let m = nominal::identify(&rec, &opt)?;
    mkdir(out_dir)?;
    let mut json = serde_json::to_value(&m).map_err(|e| e.to_string())?;
    json["model"] = "d3theta/dt3 = a0 + a1*theta + a2*dtheta/dt + a3*d2theta/dt2 + g_hat*u, theta in deg, u in A".into();
    json["source"] = csv.display().to_string().into();
    json["reading_notes"] = rec.notes.clone().into();
    // the controller's starting set for `smafmu tune` (docs/tuning.md)
    let guess = first_guess::first_guess(&m, &opt);
    let guess_file = out_dir.join("first_guess.ssv");
    match &guess {
        Ok(g) => {
            json["first_guess"] = serde_json::to_value(g).map_err(|e| e.to_string())?;
            write(&guess_file, &first_guess::to_ssv(g, "first_guess"))?;
        }
        Err(e) => {
            json["first_guess"] = serde_json::Value::Null;
            json["first_guess_refused"] = e.clone().into();
            // a set from an earlier identification must not pass for this one's
            if guess_file.exists() {
                std::fs::remove_file(&guess_file)
                    .map_err(|e| format!("{}: {e}", guess_file.display()))?;
            }
        }
    }
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())? + "\n";
    write(&out_dir.join("nominal_model.json"), &text)?;
    let err: Vec<f64> = m
        .simulated
        .iter()
        .zip(&rec.angle)
        .map(|(s, a)| s - a)
        .collect();
    plot::panels(
        &out_dir.join("nominal_model.png"),
        &format!("Nominal model, open loop, against {}", file_name(csv)),
        &rec.time,
        &[
            Panel {
                title: format!(
                    "angle: open-loop RMSE {:.3} deg (the model is simulated from the first angle, with the recorded current)",
                    m.simulation_rmse
                ),
                y_desc: "angle (deg)",
                curves: vec![
                    Curve::line("recorded", &rec.angle, None),
                    Curve::line("nominal model", &m.simulated, Some(0)),
                ],
            },
            Panel {
                title: "model - recorded".into(),
                y_desc: "error (deg)",
                curves: vec![Curve::dots("model - recorded", &err, 1)],
            },
            Panel {
                title: "current".into(),
                y_desc: "current (A)",
                curves: vec![Curve::line("current", &rec.current, Some(2))],
            },
        ],
    )?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} samples, Ts = {} s; lambda = {lambda} rad/s, first {discard} s discarded ({} samples regressed)",
        csv.display(),
        rec.len(),
        rec.ts,
        m.regression_samples
    );
    notes(&mut s, &rec);
    let _ = writeln!(
        s,
        "  a0 = {:.7}  a1 = {:.7}  a2 = {:.7}  a3 = {:.7}  g_hat = {:.7}",
        m.a0, m.a1, m.a2, m.a3, m.g_hat
    );
    let poles: Vec<String> = m
        .poles
        .iter()
        .map(|p| {
            if p.im == 0.0 {
                format!("{:.4}", p.re)
            } else {
                format!("{:.4}{:+.4}j", p.re, p.im)
            }
        })
        .collect();
    let _ = writeln!(s, "  poles: {}", poles.join(", "));
    let _ = writeln!(
        s,
        "  regression residual RMS {:.4} deg/s^3; open-loop simulation RMSE {:.4} deg",
        m.regression_residual_rms, m.simulation_rmse
    );
    for w in &m.warnings {
        let _ = writeln!(s, "  WARNING: {w}");
    }
    match &guess {
        Ok(g) => {
            let _ = writeln!(
                s,
                "  first guess for the controller (gain x{:.4}, speed x{:.4} the project's finger): \
                 g_hat = {:.6}  omega_r = {:.6}  eps_a = {:.6}",
                g.gain_ratio, g.speed_ratio, g.g_hat, g.omega_r, g.eps_a
            );
            let _ = writeln!(s, "  wrote {}", guess_file.display());
        }
        Err(e) => {
            let _ = writeln!(s, "  WARNING: {e}");
        }
    }
    let _ = write!(
        s,
        "  wrote {}",
        out_dir.join("nominal_model.json").display()
    );
    Ok(s)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Fit the plant parameters `fit` to a recording: writes `calibrated.ssv`,
/// `calibration.json` and `calibration.png`. `bounds` replace the default bounds of
/// the parameters they name (FMU units).
pub fn calibrate(
    csv: &Path,
    out_dir: &Path,
    fit: &[&str],
    bounds: &[(String, f64, f64)],
) -> Result<String, String> {
    calibrate_with(
        csv,
        out_dir,
        &Calibrating {
            fit: fit.iter().map(|s| s.to_string()).collect(),
            bounds: bounds.to_vec(),
            ..Calibrating::default()
        },
        &mut |_| {},
    )
}

/// Everything `smafmu calibrate` takes besides the recording and the folder.
#[derive(Clone, Debug, Default)]
pub struct Calibrating {
    pub fit: Vec<String>,
    pub bounds: Vec<(String, f64, f64)>,
    /// Plant parameters held at these values (not fitted), FMU units.
    pub fix: Vec<(String, f64)>,
    /// Start values of fitted parameters, FMU units.
    pub start: Vec<(String, f64)>,
    pub reading: Reading,
    /// Budget: model runs and seconds (None: the defaults of [`crate::lm::Options`]).
    pub max_evaluations: Option<usize>,
    pub max_seconds: Option<f64>,
    /// Refits of the errors-in-variables bootstrap (0: none).
    pub bootstrap: usize,
}

/// [`calibrate`] with every option; `progress` gets a line per step of the fit.
pub fn calibrate_with(
    csv: &Path,
    out_dir: &Path,
    opt: &Calibrating,
    progress: &mut dyn FnMut(&str),
) -> Result<String, String> {
    let fit: Vec<&str> = opt
        .fit
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    let bounds = &opt.bounds;
    let mut plant = Plant::new();
    for (name, v) in &opt.fix {
        if fit.contains(&name.as_str()) {
            return Err(format!(
                "--fix {name}={v}: {name} is also among the parameters to fit (--start sets where its fit begins)"
            ));
        }
        crate::plant::real_parameter(name)?;
        plant
            .set(name, *v)
            .map_err(|e| format!("--fix {name}={v}: {e}"))?;
    }
    for (name, v) in &opt.start {
        if !fit.contains(&name.as_str()) {
            return Err(format!(
                "--start {name}={v}: {name} is not among the parameters to fit (--fix holds a parameter at a value)"
            ));
        }
        plant
            .set(name, *v)
            .map_err(|e| format!("--start {name}={v}: {e}"))?;
    }
    let mut setup = Setup::new(plant, &fit, bounds)?;
    if let Some(e) = opt.max_evaluations {
        setup.lm.max_evaluations = e;
    }
    if let Some(t) = opt.max_seconds {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!(
                "--max-seconds {t}: must be a positive number of seconds"
            ));
        }
        setup.lm.max_seconds = t;
    }
    setup.bootstrap = opt.bootstrap;
    let rec = Recording::load(csv, &checks(&plant, &opt.reading)?)?;
    for n in &rec.notes {
        progress(&format!("note: {n}"));
    }
    let cal = calibrate::calibrate_with_progress(&rec, &setup, progress)?;
    mkdir(out_dir)?;
    write(
        &out_dir.join("calibrated.ssv"),
        &calibrate::to_ssv(&cal, "calibrated"),
    )?;
    let mut json = serde_json::to_value(&cal).map_err(|e| e.to_string())?;
    json["source"] = csv.display().to_string().into();
    json["reading_notes"] = rec.notes.clone().into();
    json["fixed"] = serde_json::to_value(&opt.fix).map_err(|e| e.to_string())?;
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())? + "\n";
    write(&out_dir.join("calibration.json"), &text)?;
    let err: Vec<f64> = cal
        .fitted_angle
        .iter()
        .zip(&rec.angle)
        .map(|(s, a)| s - a)
        .collect();
    let starts: Vec<f64> = setup.free.iter().map(|f| f.start).collect();
    let at_start = setup.plant_at(&starts)?.run(&rec.current, rec.ts)?;
    let fitted: Vec<String> = cal
        .parameters
        .iter()
        .map(|p| match p.bootstrap_error {
            Some(b) => format!("{} = {:.6} ± {:.2e} (bootstrap)", p.name, p.value, b),
            None => format!(
                "{} = {:.6} ± {:.2e} (exact current assumed)",
                p.name, p.value, p.std_error
            ),
        })
        .collect();
    plot::panels(
        &out_dir.join("calibration.png"),
        &format!(
            "Calibrated plant against {}: {}",
            file_name(csv),
            fitted.join(", ")
        ),
        &rec.time,
        &[
            Panel {
                title: format!("angle: residual RMS {:.4} deg", cal.residual_rms_deg),
                y_desc: "angle (deg)",
                curves: vec![
                    Curve::line("measured", &rec.angle, None),
                    Curve::line("plant with the start values", &at_start, Some(1)),
                    Curve::line("calibrated plant", &cal.fitted_angle, Some(0)),
                ],
            },
            Panel {
                title: "calibrated - measured".into(),
                y_desc: "error (deg)",
                curves: vec![Curve::dots("calibrated - measured", &err, 1)],
            },
            Panel {
                title: "current".into(),
                y_desc: "current (A)",
                curves: vec![Curve::line("current", &rec.current, Some(2))],
            },
        ],
    )?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} samples, Ts = {} s; fitted {} in {:.2} s ({} iterations, {} plant runs, {} proposals refused by the plant's check; {})",
        csv.display(),
        rec.len(),
        rec.ts,
        fit.join(", "),
        cal.fit_time_s,
        cal.iterations,
        cal.evaluations,
        cal.refused,
        cal.stop
    );
    notes(&mut s, &rec);
    if cal.out_of_budget {
        let _ = writeln!(
            s,
            "  WARNING: the fit ran out of its budget and did not converge (raise --max-evaluations or --max-seconds)"
        );
    }
    for p in &cal.parameters {
        let boot = p
            .bootstrap_error
            .map(|b| format!(", bootstrap ± {b:.1e}"))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "  {:<10} {:>14.6} ± {:<10.3e} {:<10} (roughness ± {:.1e}, together ± {:.1e}{boot}; {}; start {}, bounds [{}, {}]{})",
            p.name,
            p.value,
            p.std_error,
            p.unit,
            p.roughness_error,
            p.total_error,
            cal.uncertainty_assumes,
            p.start,
            p.lower,
            p.upper,
            if p.at_bound {
                ", AT A BOUND: the standard error does not hold"
            } else {
                ""
            }
        );
    }
    if cal.parameters.len() > 1 {
        let _ = writeln!(s, "  correlations:");
        for (p, row) in cal.parameters.iter().zip(&cal.correlations) {
            let r: Vec<String> = row.iter().map(|c| format!("{c:+.3}")).collect();
            let _ = writeln!(s, "    {:<10} {}", p.name, r.join("  "));
        }
    }
    let _ = writeln!(
        s,
        "  residual RMS {:.4} deg (start values: {:.4} deg); final smoothing step: {}",
        cal.residual_rms_deg, cal.start_rms_deg, cal.smoothing
    );
    let _ = write!(s, "  wrote {}", out_dir.join("calibrated.ssv").display());
    Ok(s)
}
