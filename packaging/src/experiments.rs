//! `smafmu run`: every experiment file through the packaged FMUs, then CSVs, plots and
//! results/REPORT.md. Every number in the report comes from these runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::cosim::{self, Trace};
use crate::metrics::{max_abs_error, rmse, step_metrics, total_variation, window};
use crate::plots;
use crate::scenario::{Reference, Scenario, TS};
use ::cosim::importer::Fmu;

/// One metric for every controller of an experiment.
pub struct Metric {
    pub name: String,
    pub unit: &'static str,
    pub values: Vec<Option<f64>>,
    /// Informative metrics get no "better" verdict.
    pub compare: bool,
}

pub struct Outcome {
    pub scenario: Scenario,
    pub labels: Vec<String>,
    pub metrics: Vec<Metric>,
    pub extra: String,
}

fn m(name: &str, unit: &'static str, values: Vec<Option<f64>>) -> Metric {
    Metric {
        name: name.into(),
        unit,
        values,
        compare: true,
    }
}

/// The metrics of MODEL_SPEC §7 for one closed-loop trace.
pub fn closed_loop_metrics(
    sc: &Scenario,
    tr: &Trace,
) -> Vec<(String, &'static str, Option<f64>, bool)> {
    let y = tr.col("theta_deg");
    let r = tr.col("ref_deg");
    let u = tr.col("current_A");
    let n = tr.len();
    let mut out: Vec<(String, &'static str, Option<f64>, bool)> = Vec::new();
    match sc.metrics.as_str() {
        "multistep" => {
            let Some(Reference::Steps {
                levels_deg,
                samples_per_level,
            }) = &sc.reference
            else {
                return out;
            };
            let (mut os, mut st, mut ss, mut unsettled) = (0.0, 0.0, 0.0, 0);
            for (j, &lvl) in levels_deg.iter().enumerate() {
                let r_old = if j == 0 { 0.0 } else { levels_deg[j - 1] };
                let w = j * samples_per_level..(j + 1) * samples_per_level;
                let s = step_metrics(y, r_old, lvl, w, 2.0);
                os += s.overshoot;
                ss += s.steady_state_error;
                match s.settling_time {
                    Some(t) => st += t,
                    None => {
                        st += 10.0;
                        unsettled += 1
                    }
                }
            }
            let k = levels_deg.len() as f64;
            out.push(("mean overshoot".into(), "deg", Some(os / k), true));
            out.push((
                "mean settling time (0.5 deg band; unsettled = 10 s)".into(),
                "s",
                Some(st / k),
                true,
            ));
            out.push(("steps not settled".into(), "", Some(unsettled as f64), true));
            out.push((
                "mean steady-state error (last 2 s)".into(),
                "deg",
                Some(ss / k),
                true,
            ));
            out.push((
                "control total variation".into(),
                "A",
                Some(total_variation(u, 0..n)),
                true,
            ));
            let td = tr.col("theta_d_deg");
            out.push((
                "RMS of theta - theta_d (filtered reference, informative)".into(),
                "deg",
                Some(rmse(y, td, 0..n)),
                false,
            ));
        }
        "load" => {
            let peaks: Vec<f64> = [(10.0, 20.0), (20.0, 30.0), (30.0, 40.0), (40.0, 50.0)]
                .iter()
                .map(|&(a, b)| max_abs_error(y, r, window(a, b)))
                .collect();
            let labels = [
                "peak |e|, 50 g on (10-20 s)",
                "peak |e|, 50 g off (20-30 s)",
                "peak |e|, 150 g on (30-40 s)",
                "peak |e|, 150 g off (40-50 s)",
            ];
            for (l, p) in labels.iter().zip(&peaks) {
                out.push(((*l).into(), "deg", Some(*p), true));
            }
            out.push((
                "mean of the four load peaks".into(),
                "deg",
                Some(peaks.iter().sum::<f64>() / 4.0),
                true,
            ));
            out.push((
                "peak |e|, slack pulse (50-60 s)".into(),
                "deg",
                Some(max_abs_error(y, r, window(50.0, 60.0))),
                true,
            ));
            out.push((
                "RMS error, t >= 5 s".into(),
                "deg",
                Some(rmse(y, r, window(5.0, 1e9))),
                true,
            ));
            out.push((
                "control total variation".into(),
                "A",
                Some(total_variation(u, 0..n)),
                true,
            ));
            let smax = tr.col("sigma_MPa").iter().copied().fold(0.0, f64::max);
            out.push((
                "maximum wire stress (informative)".into(),
                "MPa",
                Some(smax),
                false,
            ));
        }
        "sinusoid" => {
            let w = window(25.0, 1e9);
            out.push((
                "steady-state max |e| (t >= 25 s)".into(),
                "deg",
                Some(max_abs_error(y, r, w.clone())),
                true,
            ));
            out.push((
                "RMSE (t >= 25 s)".into(),
                "deg",
                Some(rmse(y, r, w.clone())),
                true,
            ));
            out.push((
                "control total variation (t >= 25 s)".into(),
                "A",
                Some(total_variation(u, w)),
                true,
            ));
        }
        "step" => {
            let r_new = r[0];
            let s = step_metrics(y, sc.theta0_deg, r_new, window(0.0, 30.0), 10.0);
            out.push(("overshoot".into(), "deg", Some(s.overshoot), true));
            out.push((
                "settling time (0.5 deg band)".into(),
                "s",
                s.settling_time,
                true,
            ));
            out.push((
                "steady-state error (last 10 s)".into(),
                "deg",
                Some(s.steady_state_error),
                true,
            ));
            out.push((
                "max |e|, t >= 20 s".into(),
                "deg",
                Some(max_abs_error(y, r, window(20.0, 1e9))),
                true,
            ));
            out.push((
                "control total variation".into(),
                "A",
                Some(total_variation(u, 0..n)),
                true,
            ));
            out.push((
                "control total variation, t >= 20 s".into(),
                "A",
                Some(total_variation(u, window(20.0, 1e9))),
                true,
            ));
        }
        _ => {}
    }
    out
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

pub struct Suite {
    pub outcomes: Vec<Outcome>,
    pub wall_s: f64,
    pub loop_steps: usize,
    pub guids: Vec<(String, String)>,
}

/// Run every experiment of `dir` (sorted by file name) with the FMUs in `dist`.
pub fn run_all(dist: &Path, dir: &Path, out: &Path, plots_on: bool) -> Result<Suite, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let work = out.join(".fmu");
    let plant = Fmu::load(&dist.join("SmaFingerPlant.fmu"), &work)?;
    let ctrl = Fmu::load(&dist.join("AnftsmcController.fmu"), &work)?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let scenarios = files
        .iter()
        .map(|f| Scenario::load(f))
        .collect::<Result<Vec<_>, _>>()?;
    let total: u64 = scenarios
        .iter()
        .map(|s| match s.kind.as_str() {
            "closed_loop" => (s.steps() / 1000 + 1) as u64 * s.controllers.len() as u64,
            _ => s.observer.as_ref().map_or(0, |o| o.periods_s.len() as u64),
        })
        .sum();
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{msg:30} [{bar:40}] {pos}/{len} ({elapsed})")
            .unwrap()
            .progress_chars("=> "),
    );
    let t0 = Instant::now();
    let mut outcomes = Vec::new();
    let mut loop_steps = 0;
    let mut traces_for_plots: Vec<(Scenario, Vec<(String, Trace)>)> = Vec::new();
    for sc in scenarios {
        bar.set_message(sc.id.clone());
        if sc.kind == "observer" {
            let spec = sc.observer.clone().expect("checked");
            let mut runs = Vec::new();
            for &p in &spec.periods_s {
                let tr = cosim::observer_run(&plant, &ctrl, p, spec.periods_per_run, spec.nominal)?;
                bar.inc(1);
                runs.push((format!("P{p}"), tr));
            }
            outcomes.push(observer_outcome(&sc, &runs));
            traces_for_plots.push((sc, runs));
        } else {
            let mut runs = Vec::new();
            for kind in &sc.controllers {
                let tr = cosim::closed_loop(&plant, &ctrl, &sc, kind, || bar.inc(1))?;
                loop_steps += tr.len() - 1;
                runs.push((kind.clone(), tr));
            }
            let labels: Vec<String> = runs.iter().map(|r| r.0.clone()).collect();
            let per: Vec<_> = runs
                .iter()
                .map(|(_, tr)| closed_loop_metrics(&sc, tr))
                .collect();
            let metrics = (0..per[0].len())
                .map(|i| Metric {
                    name: per[0][i].0.clone(),
                    unit: per[0][i].1,
                    values: per.iter().map(|p| p[i].2).collect(),
                    compare: per[0][i].3,
                })
                .collect();
            outcomes.push(Outcome {
                scenario: sc.clone(),
                labels,
                metrics,
                extra: String::new(),
            });
            traces_for_plots.push((sc, runs));
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    // Outputs (outside the timed part).
    for (sc, runs) in &traces_for_plots {
        for (label, tr) in runs {
            write(&out.join(format!("{}_{label}.csv", sc.id)), &tr.to_csv())?;
        }
        if plots_on {
            if sc.kind == "observer" {
                let v: Vec<(f64, &Trace)> = sc
                    .observer
                    .as_ref()
                    .unwrap()
                    .periods_s
                    .iter()
                    .copied()
                    .zip(runs.iter().map(|r| &r.1))
                    .collect();
                plots::observers(&out.join(format!("{}.png", sc.id)), &v)?;
                let (p, tr) = v[0];
                plots::hysteresis(
                    &out.join("hysteresis.png"),
                    tr,
                    &format!("open loop, u = 0.2 - 0.2 cos(2 pi t / {p} s)"),
                )?;
            } else {
                let v: Vec<(String, &Trace)> = runs.iter().map(|(l, t)| (l.clone(), t)).collect();
                plots::closed_loop(&out.join(format!("{}.png", sc.id)), &sc.title, &v)?;
            }
        }
    }
    let guids = vec![
        (plant.md.model_name.clone(), plant.md.guid.clone()),
        (ctrl.md.model_name.clone(), ctrl.md.guid.clone()),
    ];
    drop((plant, ctrl));
    Ok(Suite {
        outcomes,
        wall_s,
        loop_steps,
        guids,
    })
}

fn observer_outcome(sc: &Scenario, runs: &[(String, Trace)]) -> Outcome {
    let labels = vec!["nominal model".to_string(), "VGESO".into(), "LESO".into()];
    let mut metrics = Vec::new();
    for (label, tr) in runs {
        let th = tr.col("theta_deg");
        let n = tr.len();
        let vals = ["nominal_deg", "vgeso_deg", "leso_deg"]
            .iter()
            .map(|c| Some(rmse(tr.col(c), th, 0..n)))
            .collect();
        let period = label.trim_start_matches('P');
        metrics.push(m(
            &format!("RMSE against the plant angle, P = {period} s"),
            "deg",
            vals,
        ));
    }
    Outcome {
        scenario: sc.clone(),
        labels,
        metrics,
        extra: String::new(),
    }
}

/// Pipes would end a markdown table cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

fn fmt(v: Option<f64>) -> String {
    match v {
        None => "not settled".into(),
        Some(x) if x.fract() == 0.0 && x.abs() < 1e6 => format!("{x:.0}"),
        Some(x) if x.abs() >= 1000.0 || x.abs() < 1e-3 => format!("{x:.3e}"),
        Some(x) => format!("{x:.4}"),
    }
}

/// Which column is lower, and by how much.
fn verdict(labels: &[String], values: &[Option<f64>]) -> String {
    let vals: Vec<(usize, f64)> = values
        .iter()
        .enumerate()
        .map(|(i, v)| (i, v.unwrap_or(f64::INFINITY)))
        .collect();
    let best = vals
        .iter()
        .copied()
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    let others: Vec<f64> = vals.iter().filter(|v| v.0 != best.0).map(|v| v.1).collect();
    let next = others.iter().copied().fold(f64::INFINITY, f64::min);
    if next == best.1 {
        return "tie".into();
    }
    if !next.is_finite() {
        return format!("{} (the other did not settle)", labels[best.0]);
    }
    if best.1 > 0.0 {
        format!("{} ({:.2}x lower)", labels[best.0], next / best.1)
    } else {
        format!("{} (lower by {})", labels[best.0], fmt(Some(next - best.1)))
    }
}

/// The paper's qualitative claims (MODEL_SPEC §7.5) and the metric that tests each.
fn claims(id: &str) -> &'static [(&'static str, &'static str)] {
    match id {
        "exp_b" => &[
            (
                "ANFTSMC converges faster than ESMC in the multi-step test",
                "mean settling time",
            ),
            ("ANFTSMC chatters less", "control total variation"),
        ],
        "exp_c" => &[
            (
                "ANFTSMC has smaller errors under load",
                "mean of the four load peaks",
            ),
            (
                "ANFTSMC has a smaller error under the slack pulse",
                "peak |e|, slack pulse",
            ),
            ("ANFTSMC chatters less", "control total variation"),
        ],
        "exp_d_sinusoid" => &[
            (
                "ANFTSMC has a smaller steady-state error on the sinusoid",
                "steady-state max |e|",
            ),
            ("ANFTSMC chatters less", "control total variation"),
        ],
        "exp_d_step" => &[
            ("ANFTSMC has a smaller step overshoot", "overshoot"),
            (
                "ANFTSMC chatters less (whole run)",
                "control total variation |",
            ),
            (
                "ANFTSMC chatters less (t >= 20 s)",
                "control total variation, t >= 20 s",
            ),
        ],
        _ => &[],
    }
}

pub fn report(suite: &Suite, tool_version: &str, ctrl_params: &str, plant_params: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Simulated experiments: ANFTSMC against ESMC\n");
    let _ = writeln!(
        s,
        "Generated by `smafmu run` ({tool_version}) from the experiment files in `packaging/experiments/`, by \
         co-simulating the packaged FMUs through their FMI 2.0 C API (Jacobi order of MODEL_SPEC §4.9, Ts = {TS} s). \
         Every number below is computed from these runs; none is typed in.\n"
    );
    let _ = writeln!(s, "| FMU | GUID |\n|---|---|");
    for (n, g) in &suite.guids {
        let _ = writeln!(s, "| {n} | `{g}` |");
    }
    let _ = writeln!(
        s,
        "\nWall time of the whole suite in the runner: **{:.2} s** for {} closed-loop macro steps ({:.0} simulated seconds of closed loop) plus Exp. a.\n",
        suite.wall_s,
        suite.loop_steps,
        suite.loop_steps as f64 * TS
    );
    let _ = writeln!(
        s,
        "The simulated plant is not expected to reproduce the rig's magnitudes (MODEL_SPEC §7.5): its hysteresis gap \
         and thermal lag are those of the model. No parameter was tuned toward the paper.\n"
    );
    for o in &suite.outcomes {
        let sc = &o.scenario;
        let _ = writeln!(s, "## {}\n", sc.title);
        let _ = write!(s, "| metric | unit |");
        for l in &o.labels {
            let _ = write!(s, " {l} |");
        }
        let _ = writeln!(s, " lower |");
        let _ = write!(s, "|---|---|");
        for _ in &o.labels {
            let _ = write!(s, "---|");
        }
        let _ = writeln!(s, "---|");
        for mt in &o.metrics {
            let _ = write!(s, "| {} | {} |", cell(&mt.name), mt.unit);
            for v in &mt.values {
                let _ = write!(s, " {} |", fmt(*v));
            }
            let v = if mt.compare {
                verdict(&o.labels, &mt.values)
            } else {
                "(informative)".into()
            };
            let _ = writeln!(s, " {v} |");
        }
        let cl = claims(&sc.id);
        if !cl.is_empty() {
            let _ = writeln!(
                s,
                "\n| the paper reports | metric | in this simulation |\n|---|---|---|"
            );
            for (claim, metric) in cl {
                // a trailing " |" asks for the metric of exactly that name
                let row = match metric.strip_suffix(" |") {
                    Some(exact) => o.metrics.iter().find(|m| m.name == exact),
                    None => o.metrics.iter().find(|m| m.name.starts_with(metric)),
                };
                let holds = row.map(|r| {
                    let a = r.values[0].unwrap_or(f64::INFINITY);
                    let b = r.values.get(1).copied().flatten().unwrap_or(f64::INFINITY);
                    if a < b {
                        "holds"
                    } else if a == b {
                        "tie"
                    } else {
                        "does not hold"
                    }
                });
                let _ = writeln!(
                    s,
                    "| {claim} | {} | {} |",
                    cell(metric.trim_end_matches(" |")),
                    holds.unwrap_or("n/a")
                );
            }
        }
        if sc.kind == "observer" {
            let _ = writeln!(
                s,
                "\nThe observers (ĝ = 4000) run on the recorded plant angle and current; θ̂1 at sample k is read before \
                 the observer step with (θ_k, u_k). The nominal model is the SVF least-squares fit of §7.1, simulated \
                 open loop by RK4: it is marginally unstable, which is why ĝ is a tuning parameter (§4.2)."
            );
        }
        let _ = writeln!(s, "\n![{}]({}.png)\n", sc.title, sc.id);
        s.push_str(&o.extra);
    }
    let _ = writeln!(s, "![hysteresis loop](hysteresis.png)\n");
    let _ = writeln!(s, "## Parameters used\n\nEvery run uses the FMUs' start values (the MODEL_SPEC defaults) except where an experiment file overrides them (θ0 = 5° in Exp. d).\n");
    let _ = writeln!(
        s,
        "### Controller\n\n{ctrl_params}\n### Plant\n\n{plant_params}"
    );
    s
}

/// A markdown table of the parameters with their start values, from a modelDescription.
pub fn parameter_table(fmu: &Path, work: &Path) -> Result<String, String> {
    let f: Rc<Fmu> = Fmu::load(fmu, work)?;
    let mut s = String::from("| parameter | start | unit | description |\n|---|---|---|---|\n");
    for v in &f.md.model_variables.variables {
        if v.causality.as_deref() != Some("parameter") {
            continue;
        }
        let (start, unit) = if let Some(r) = &v.real {
            (
                r.start
                    .map(model_description::xml::fmt_real)
                    .unwrap_or_default(),
                r.unit.clone().unwrap_or_default(),
            )
        } else if let Some(i) = &v.integer {
            (
                i.start.map(|x| x.to_string()).unwrap_or_default(),
                String::new(),
            )
        } else {
            (
                v.boolean
                    .as_ref()
                    .and_then(|b| b.start)
                    .map(|b| b.to_string())
                    .unwrap_or_default(),
                String::new(),
            )
        };
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} |",
            v.name,
            start,
            unit,
            cell(v.description.as_deref().unwrap_or(""))
        );
    }
    Ok(s)
}
