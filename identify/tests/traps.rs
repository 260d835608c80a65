//! Traps a new user fell into (issue 25): each is now refused or warned about, and the
//! ways out (clipping, resampling, --fix/--start, a budget, a bootstrap) are reported.

use identify::calibrate::{calibrate, calibrate_with_progress, current_noise, Setup};
use identify::cli::{self, Calibrating};
use identify::data::{Checks, Recording};
use identify::nominal::{self, identify, Options, POOR_FIT};
use identify::plant::{identification_current, Plant, TS};
use identify::synth::{identification_run, record, Encoder, Rng};

fn run(duration: f64, seed: u64) -> Recording {
    identification_run(&Plant::new(), 40.0, duration, TS, Encoder::RIG, seed).unwrap()
}

/// The recording as CSV with the time column written by `time(t)` under `header`.
fn csv(r: &Recording, header: &str, time: impl Fn(usize, f64) -> f64) -> String {
    let mut s = format!("{header}\n");
    for k in 0..r.len() {
        s += &format!("{},{},{}\n", time(k, r.time[k]), r.current[k], r.angle[k]);
    }
    s
}

fn parse(text: &str, checks: &Checks) -> Result<Recording, String> {
    Recording::parse(text, "rig.csv", checks)
}

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("identify-traps-{}-{name}", std::process::id()))
}

fn sd(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

// ---- 1. time in ms under a `time` header ----

#[test]
fn time_in_milliseconds_under_a_seconds_header_is_refused() {
    let r = run(20.0, 3);
    let text = csv(&r, "time,current,angle", |_, t| t * 1000.0);
    let e = parse(&text, &Checks::default()).unwrap_err();
    eprintln!("{e}");
    let ms = 1000.0 * TS;
    assert!(e.contains("rig.csv, line 3"), "{e}");
    assert!(e.contains(&format!("Ts = {ms} s")), "{e}");
    assert!(e.contains("milliseconds") && e.contains("time_ms"), "{e}");
    // The way out the message names: the same numbers under time_ms.
    let q = parse(
        &csv(&r, "time_ms,current,angle", |_, t| t * 1000.0),
        &Checks::default(),
    )
    .unwrap();
    assert!((q.ts - TS).abs() < 1e-12 * TS, "{}", q.ts);
    // The command refuses it too, and writes nothing.
    let p = tmp("ms.csv");
    std::fs::write(&p, &text).unwrap();
    let out = tmp("ms-out");
    assert!(cli::identify(&p, &out, 10.0, 2.0).is_err());
    assert!(cli::calibrate(&p, &out, &["h"], &[]).is_err());
    assert!(!out.exists());
    let _ = std::fs::remove_file(&p);
}

#[test]
fn a_filter_too_fast_for_the_sampling_is_refused() {
    // A recording built in memory (no CSV checks) with Ts = 5 s: lambda·Ts = 50.
    let r = run(20.0, 3);
    let slow = Recording::from_columns(
        "rig.csv",
        r.time.iter().map(|t| t * 1000.0).collect(),
        r.current.clone(),
        r.angle.clone(),
    );
    let e = identify(&slow, &Options::default()).unwrap_err();
    eprintln!("{e}");
    assert!(e.contains("Nyquist") && e.contains("Ts = 5 s"), "{e}");
}

#[test]
fn an_identification_that_finds_nothing_is_refused() {
    // The angle never moves (an unplugged encoder): every coefficient comes out 0.
    let r = run(20.0, 3);
    let flat = Recording::from_columns(
        "rig.csv",
        r.time.clone(),
        r.current.clone(),
        vec![5.0; r.len()],
    );
    let e = identify(&flat, &Options::default()).unwrap_err();
    eprintln!("{e}");
    assert!(e.contains("the angle does not move"), "{e}");
}

#[test]
fn a_fit_worse_than_the_data_variance_is_flagged() {
    // An angle that is noise, unrelated to the current.
    let r = run(30.0, 3);
    let mut rng = Rng::new(7);
    let noise: Vec<f64> = (0..r.len()).map(|_| rng.normal()).collect();
    let rec = Recording::from_columns("rig.csv", r.time.clone(), r.current.clone(), noise);
    let m = identify(&rec, &Options::default()).unwrap();
    let s = sd(&rec.angle);
    eprintln!(
        "open-loop RMSE {} deg, angle sd {s} deg: {:?}",
        m.simulation_rmse, m.warnings
    );
    assert!(
        m.simulation_rmse.is_nan() || m.simulation_rmse >= s,
        "the trap: the model is worse than the mean"
    );
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("worse than the data's own variance")),
        "{:?}",
        m.warnings
    );
}

#[test]
fn calibrate_reports_progress_and_keeps_to_its_budget() {
    let r = run(20.0, 3);
    let mut setup = Setup::new(Plant::new(), &["h", "cp"], &[]).unwrap();
    setup.lm.max_evaluations = 8;
    let mut lines = Vec::new();
    let c = calibrate_with_progress(&r, &setup, &mut |l| lines.push(l.to_owned())).unwrap();
    eprintln!("{}\n{}", lines.join("\n"), c.stop);
    assert!(lines[0].contains("one plant run") && lines[0].contains("budget 8 runs"));
    assert!(lines.iter().any(|l| l.starts_with("iteration")));
    assert!(
        c.out_of_budget && c.stop.contains("OUT OF BUDGET"),
        "{}",
        c.stop
    );
    // It stops at the first check after the budget: at most one Jacobian (2 runs per
    // parameter) and one trial beyond it.
    assert!(c.evaluations <= 8 + 2 * 2 + 1, "{}", c.evaluations);
    // And a time budget.
    let mut setup = Setup::new(Plant::new(), &["h", "cp"], &[]).unwrap();
    setup.lm.max_seconds = 1e-3;
    let c = calibrate(&r, &setup).unwrap();
    assert!(c.out_of_budget, "{}", c.stop);
}

// ---- 2. error bars that assume an exact current ----

const H: f64 = 120.0;
const CP: f64 = 900.0;

fn noisy_current_run(sigma_u: f64, seed: u64) -> Recording {
    let mut truth = Plant::new();
    truth.set("h", H).unwrap();
    truth.set("cp", CP).unwrap();
    let n = (80.0 / TS) as usize + 1;
    let u = identification_current(40.0, n, TS);
    let mut rec = record(&truth, u, TS, Encoder::RIG, seed).unwrap();
    let mut rng = Rng::new(seed + 1000);
    // What the sensor reports: the current that drove the plant, plus its noise.
    rec.current = rec
        .current
        .iter()
        .map(|u| (u + sigma_u * rng.normal()).clamp(0.0, 0.4))
        .collect();
    rec
}

#[test]
fn a_noisy_current_is_named_beside_every_interval_and_the_bootstrap_covers_the_truth() {
    let sigma_u = 1e-3;
    let rec = noisy_current_run(sigma_u, 5);
    let est = current_noise(&rec.current);
    eprintln!("current noise: estimated {est:.3e} A, true {sigma_u:e} A");
    assert!((est - sigma_u).abs() < 0.2 * sigma_u, "{est}");
    let mut setup = Setup::new(Plant::new(), &["h", "cp"], &[]).unwrap();
    let c = calibrate(&rec, &setup).unwrap();
    assert!(c.uncertainty_assumes.contains("exact current assumed"));
    let z: Vec<f64> = c
        .parameters
        .iter()
        .zip([H, CP])
        .map(|(p, t)| (p.value - t) / p.std_error)
        .collect();
    eprintln!("exact-current intervals: truth {z:?} standard errors away");
    // The trap: the truth lies well outside the exact-current intervals.
    assert!(z.iter().any(|z| z.abs() > 3.0), "{z:?}");
    setup.bootstrap = 3;
    assert!(calibrate(&rec, &setup).unwrap_err().contains("at least"));
    // The bootstrap propagates the current's noise.
    setup.bootstrap = 12;
    let b = calibrate(&rec, &setup).unwrap();
    for (p, t) in b.parameters.iter().zip([H, CP]) {
        let be = p.bootstrap_error.unwrap();
        let zb = (p.value - t) / be;
        eprintln!(
            "{}: {} ± {be:.3e} (bootstrap), truth {zb:+.2} away; exact-current ± {:.3e}",
            p.name, p.value, p.std_error
        );
        assert!(be > p.std_error);
        assert!(zb.abs() <= 3.0, "{}: {zb}", p.name);
    }
    assert!(b.uncertainty_assumes.contains("bootstrap"));
}

#[test]
fn the_printed_report_names_the_assumption_beside_every_interval() {
    let p = tmp("noisy.csv");
    let rec = noisy_current_run(1e-3, 6);
    std::fs::write(&p, rec.to_csv(&[])).unwrap();
    let out = tmp("noisy-out");
    let s = cli::calibrate(&p, &out, &["h", "cp"], &[]).unwrap();
    eprintln!("{s}");
    for name in ["h ", "cp "] {
        let line = s
            .lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap();
        assert!(
            line.contains("exact current assumed") && line.contains("--bootstrap"),
            "{line}"
        );
    }
    let json = std::fs::read_to_string(out.join("calibration.json")).unwrap();
    assert!(json.contains("current_noise_a") && json.contains("exact current assumed"));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&p);
}

// ---- 3. rough edges ----

#[test]
fn small_negative_currents_can_be_clipped_and_are_reported() {
    let r = run(20.0, 3);
    let mut text = csv(&r, "time,current,angle", |_, t| t);
    // The sensor reads -2 mA at 0 A on two rows (lines 2 and 5).
    let mut l: Vec<String> = text.lines().map(str::to_owned).collect();
    for k in [1, 4] {
        let f: Vec<&str> = l[k].split(',').collect();
        l[k] = format!("{},-0.002,{}", f[0], f[2]);
    }
    text = l.join("\n") + "\n";
    let e = parse(&text, &Checks::default()).unwrap_err();
    eprintln!("{e}");
    assert!(
        e.contains("line 2") && e.contains("--clip-negative 0.002"),
        "{e}"
    );
    let tol = 0.005;
    let checks = Checks {
        clip_negative: tol,
        ..Checks::default()
    };
    let q = parse(&text, &checks).unwrap();
    eprintln!("{:?}", q.notes);
    assert_eq!((q.current[0], q.current[3]), (0.0, 0.0));
    assert!(
        q.notes[0].starts_with("2 negative current reading(s) set to 0 A")
            && q.notes[0].contains(&format!("tolerance {tol} A"))
    );
    // Beyond the tolerance: refused.
    let deep = text.replacen("-0.002", &format!("{}", -2.0 * tol), 1);
    assert!(parse(&deep, &checks)
        .unwrap_err()
        .contains("clipping tolerance"));
}

#[test]
fn timestamp_jitter_can_be_resampled_and_is_reported() {
    let r = run(20.0, 3);
    let mut rng = Rng::new(11);
    // ±0.1 ms (2 % of the step) of timestamp jitter, printed to 0.1 µs.
    let jit: Vec<f64> = (0..r.len())
        .map(|k| {
            if k == 0 {
                0.0
            } else {
                ((rng.uniform() - 0.5) * 2e-4 * 1e7).round() / 1e7
            }
        })
        .collect();
    let text = csv(&r, "time,current,angle", |k, t| t + jit[k]);
    let e = parse(&text, &Checks::default()).unwrap_err();
    eprintln!("{e}");
    assert!(
        e.contains("uneven sampling") && e.contains("--resample"),
        "{e}"
    );
    let checks = Checks {
        resample: true,
        ..Checks::default()
    };
    let q = parse(&text, &checks).unwrap();
    eprintln!("{:?}", q.notes);
    assert_eq!(q.len(), r.len());
    // The grid spans the first to the last timestamp, each off by at most 0.1 ms.
    assert!((q.ts - TS).abs() <= 2e-4 / (r.len() - 1) as f64, "{}", q.ts);
    assert!(
        q.notes[0].starts_with("resampled onto a uniform"),
        "{:?}",
        q.notes
    );
    // The angle interpolated back onto the grid is within a jitter's travel of the truth.
    let rate = r
        .angle
        .windows(2)
        .map(|w| (w[1] - w[0]).abs() / TS)
        .fold(0.0, f64::max);
    let worst = q
        .angle
        .iter()
        .zip(&r.angle)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // (each neighbour's jitter, and the grid's own offset, at most 0.1 ms each)
    assert!(worst <= rate * 2e-4 * 1.01, "{worst} vs {}", rate * 2e-4);
    // A dropped sample is not jitter: still refused.
    let mut l: Vec<&str> = text.lines().collect();
    l.remove(400);
    let e = parse(&(l.join("\n") + "\n"), &checks).unwrap_err();
    assert!(e.contains("dropped or repeated sample"), "{e}");
}

#[test]
fn calibrate_takes_fix_start_and_a_spaced_fit_list() {
    let p = tmp("fix.csv");
    std::fs::write(&p, run(20.0, 3).to_csv(&[])).unwrap();
    let out = tmp("fix-out");
    let ta = 296.15;
    let opt = Calibrating {
        fit: vec!["h".into(), " cp".into()],
        fix: vec![("Ta".into(), ta)],
        start: vec![("h".into(), 130.0)],
        ..Calibrating::default()
    };
    let mut lines = 0;
    let s = cli::calibrate_with(&p, &out, &opt, &mut |_| lines += 1).unwrap();
    eprintln!("{s}");
    assert!(lines > 2);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    assert_eq!(json["parameters"][0]["start"].as_f64(), Some(130.0));
    assert_eq!(json["parameters"][1]["name"].as_str(), Some("cp"));
    assert_eq!(json["fixed"][0][1].as_f64(), Some(ta));
    let bad = Calibrating {
        fix: vec![("h".into(), 100.0)],
        ..opt.clone()
    };
    assert!(cli::calibrate_with(&p, &out, &bad, &mut |_| {})
        .unwrap_err()
        .contains("also among the parameters to fit"));
    let bad = Calibrating {
        start: vec![("Ta".into(), 300.0)],
        ..opt.clone()
    };
    assert!(cli::calibrate_with(&p, &out, &bad, &mut |_| {})
        .unwrap_err()
        .contains("not among the parameters to fit"));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&p);
}

#[test]
fn identify_warns_on_unstable_poles_and_a_poor_open_loop_fit() {
    // The plant's own identification run: its model has a pole pair just right of the
    // imaginary axis and drifts open loop.
    let r = identification_run(&Plant::new(), 40.0, 80.0, TS, Encoder::EXACT, 0).unwrap();
    let m = identify(&r, &Options::default()).unwrap();
    let s = sd(&r.angle);
    eprintln!(
        "open-loop RMSE {} deg, angle sd {s}: {:#?}",
        m.simulation_rmse, m.warnings
    );
    assert!(m.poles.iter().any(|p| p.re > 0.0));
    assert!(
        m.warnings.iter().any(|w| w.contains("unstable")),
        "{:?}",
        m.warnings
    );
    if m.simulation_rmse > POOR_FIT * s {
        assert!(
            m.warnings.iter().any(|w| w.contains("open-loop fit")),
            "{:?}",
            m.warnings
        );
    }
    // A stable third-order system that the model describes exactly: no warning.
    let coef = [1.0, -2.0, -5.0, -4.0, 60.0];
    let u = identification_current(8.0, 4001, TS);
    let th = nominal::simulate(0.0, &u, coef, TS);
    let time = (0..u.len()).map(|k| k as f64 * TS).collect();
    let m = identify(
        &Recording::from_columns("lin", time, u, th),
        &Options::default(),
    )
    .unwrap();
    eprintln!("linear: RMSE {} deg, {:?}", m.simulation_rmse, m.warnings);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}
