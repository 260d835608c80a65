//! `smafmu run`: experiment files through the packaged FMUs with the general master,
//! then CSVs, plots and a report. Every number in the report comes from these runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use cosim::evaluate::Row;
use cosim::{simulate, Literal, Results, RunSpec, Shape, StartValue, Stimulus, System};
use indicatif::{ProgressBar, ProgressStyle};

use crate::experiment::Experiment;

/// One run of an experiment.
pub struct Run {
    pub label: String,
    pub results: Results,
    pub rows: Vec<Row>,
    pub wall_s: f64,
}

/// What one experiment produced.
pub struct Outcome {
    pub exp: Experiment,
    pub runs: Vec<Run>,
    /// Extra report text (built-in sections).
    pub extra: String,
    /// Files written for it (CSV, PNG), relative to the output folder.
    pub files: Vec<String>,
}

/// The name of a run in file names: letters, digits, '-' and '_'.
pub fn file_label(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The label of a run from the controller kinds that actually ran.
pub fn ran_kind(r: &Results) -> Option<String> {
    let kinds: Vec<f64> = r
        .names
        .iter()
        .zip(&r.cols)
        .filter(|(n, _)| n.ends_with(".kind"))
        .filter_map(|(_, c)| c.first().copied())
        .collect();
    let first = *kinds.first()?;
    if kinds.iter().any(|&k| k != first) {
        return Some("mixed controllers".into());
    }
    crate::experiment::CONTROLLER_KINDS
        .get(first as usize)
        .map(|s| s.to_string())
}

fn spec_of(exp: &Experiment, extra_start: &[StartValue]) -> RunSpec {
    let mut start = exp.start.clone();
    start.extend_from_slice(extra_start);
    let mut record = exp.record.clone();
    for m in &exp.metrics {
        record.push(m.signal.clone());
        if let Some(cosim::evaluate::Reference::Signal(s)) = &m.reference {
            record.push(s.clone());
        }
    }
    for s in &exp.stimuli {
        record.push(s.target.clone());
    }
    if exp.hand {
        record.extend(crate::hand::record());
    }
    for p in &exp.plots {
        for panel in &p.panel {
            record.extend(panel.signals.iter().cloned());
            record.extend(panel.reference.iter().cloned());
        }
    }
    RunSpec {
        stop_time: Some(exp.duration),
        step: exp.step,
        start_values: start,
        stimuli: exp.stimuli.clone(),
        record,
        component_steps: exp.component_steps.clone(),
        work: None,
    }
}

/// What every run records: the controllers' kind (for the label of what ran), every
/// output of every component, then what the experiment names.
pub fn record_list(sys: &System, named: &[String]) -> Result<Vec<String>, String> {
    let mut record: Vec<String> = sys
        .components_of(crate::systems::CONTROLLER)?
        .iter()
        .map(|c| format!("{c}.kind"))
        .collect();
    for c in &sys.components {
        let md = cosim::system::model_description(&c.fmu)?;
        for v in &md.model_variables.variables {
            if v.causality.as_deref() == Some("output") {
                record.push(format!("{}.{}", c.name, v.name));
            }
        }
    }
    record.extend(named.iter().cloned());
    Ok(record)
}

/// The metric rows of `exp` computed from one of its runs' recording.
pub fn metric_rows(exp: &Experiment, results: &Results) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for m in &exp.metrics {
        rows.extend(
            m.evaluate(results)
                .map_err(|e| format!("{}: {e}", exp.path.display()))?,
        );
    }
    Ok(rows)
}

/// The start values of run `run` (an index into `exp.runs`): the file's `[start]`, then the
/// run's own (a variant's values, or `kind` of every controller component).
fn run_start(sys: &System, exp: &Experiment, run: usize) -> Result<Vec<StartValue>, String> {
    let (_, start, kind) = exp
        .runs
        .get(run)
        .ok_or_else(|| format!("{}: no run {run}", exp.path.display()))?;
    let mut start = start.clone();
    if let Some(k) = kind {
        for c in sys.components_of(crate::systems::CONTROLLER)? {
            start.push(StartValue::new(
                &format!("{c}.kind"),
                Literal::Integer(*k),
                None,
            ));
        }
    }
    Ok(start)
}

/// The start values of every run of `exp` on `sys` (see `trial_spec`).
pub fn run_starts(sys: &System, exp: &Experiment) -> Result<Vec<Vec<StartValue>>, String> {
    (0..exp.runs.len())
        .map(|i| run_start(sys, exp, i))
        .collect()
}

/// A run of `exp` (`run_start`: its entry of `run_starts`) with `extra` start values
/// applied after all of the file's (what a sweep varies), recording only what its
/// metrics, stimuli and plots name: the run a parameter study repeats. The same start
/// values, stimuli and steps as `smafmu run`, so its metric rows are the same.
pub fn trial_spec(exp: &Experiment, run_start: &[StartValue], extra: &[StartValue]) -> RunSpec {
    let mut start = run_start.to_vec();
    start.extend_from_slice(extra);
    spec_of(exp, &start)
}

/// One run; the FMUs are unpacked below `work` (inside the output folder).
fn run_one(
    sys: &System,
    exp: &Experiment,
    label: &str,
    mut spec: RunSpec,
    work: &Path,
) -> Result<Run, String> {
    let t0 = Instant::now();
    spec.record = record_list(sys, &spec.record)?;
    spec.work = Some(work.to_path_buf());
    let results =
        simulate(sys, &spec).map_err(|e| format!("{} ({label}): {e}", exp.path.display()))?;
    let rows = metric_rows(exp, &results)?;
    let label = match (label.is_empty(), ran_kind(&results)) {
        (true, Some(k)) => k,
        (true, None) => "run".into(),
        (false, _) => label.to_owned(),
    };
    Ok(Run {
        label,
        results,
        rows,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The identification run of an observers experiment: the plant driven by u with period
/// `p` for `duration`, and the nominal model identified from its current and angle by the
/// SVF least squares of `smafmu identify`, tabulated beside the file's `nominal`.
fn identification(
    sys: &System,
    exp: &Experiment,
    p: f64,
    duration: f64,
    ts: f64,
    nominal: [f64; 5],
    work: &Path,
) -> Result<(Run, String), String> {
    let n = (duration / ts).round() as usize;
    let u: Vec<f64> = (0..=n)
        .map(|k| identify::plant::excitation(p, k, ts))
        .collect();
    let mut spec = spec_of(exp, &[]);
    spec.stop_time = Some(n as f64 * ts);
    spec.stimuli = [
        "plant.current",
        "vgeso.current_applied",
        "leso.current_applied",
    ]
    .map(|t| Stimulus::new(t, Shape::Samples(u.clone()), None))
    .to_vec();
    spec.record
        .extend(["plant.current", "plant.theta"].map(String::from));
    let mut run = run_one(sys, exp, &format!("identification P{p}"), spec, work)?;
    // like the other runs, with the file's nominal model beside the plant
    let th: Vec<f64> = run
        .results
        .need("plant.theta")?
        .iter()
        .map(|x| x.to_degrees())
        .collect();
    let nom = identify::nominal::simulate(th[0], &u, nominal, ts);
    run.results.names.push("nominal_model_theta".into());
    run.results
        .units
        .push((Some("rad".into()), Some("deg".into())));
    run.results
        .cols
        .push(nom.iter().map(|x| x.to_radians()).collect());
    let r = &run.results;
    let rec = identify::data::Recording::from_columns(
        &format!("{} identification run", exp.id),
        r.time().to_vec(),
        r.need("plant.current")?.to_vec(),
        th,
    );
    let m = identify::nominal::identify(&rec, &identify::nominal::Options::default())?;
    let mut s = format!(
        "\nThe nominal model identified from this experiment's identification run (u with P = {p} s, {duration} s, \
         the plant FMU's current and angle; SVF least squares with λ = {} rad/s after the first {} s, as \
         `smafmu identify` does), beside the coefficients the file gives:\n\n\
         | coefficient | in the file | identified here | relative difference |\n|---|---|---|---|\n",
        m.lambda, m.discard_s
    );
    for ((name, given), got) in ["a0", "a1", "a2", "a3", "g_hat"]
        .iter()
        .zip(nominal)
        .zip(m.coefficients())
    {
        let _ = writeln!(
            s,
            "| {name} | {given} | {got:.7} | {} |",
            if given != 0.0 {
                format!("{:+.1e}", (got - given) / given)
            } else {
                format!("{:+.1e} (absolute)", got - given)
            }
        );
    }
    let poles: Vec<String> = m
        .poles
        .iter()
        .map(|q| {
            if q.im == 0.0 {
                format!("{:.4}", q.re)
            } else {
                format!(
                    "{:.4} {} {:.4}j",
                    q.re,
                    if q.im < 0.0 { "−" } else { "+" },
                    q.im.abs()
                )
            }
        })
        .collect();
    let _ = writeln!(
        s,
        "\nPoles {}; regression residual RMS {:.3} deg/s³.",
        poles.join(", "),
        m.regression_residual_rms
    );
    Ok((run, s))
}

/// Run every experiment, writing CSVs (and plots) into `out`, with a progress bar.
pub fn run_all(exps: Vec<Experiment>, out: &Path, plots: bool) -> Result<Vec<Outcome>, String> {
    let total: u64 = exps
        .iter()
        .map(|e| {
            e.observers
                .as_ref()
                .map_or(e.runs.len(), |o| o.0.len() + o.3.is_some() as usize) as u64
        })
        .sum();
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("  {msg:28} [{bar:30}] {pos}/{len} runs ({elapsed})")
            .unwrap()
            .progress_chars("=> "),
    );
    run_with(exps, out, plots, bar)
}

/// As `run_all` with plots, without a progress bar (the FMUs' documentation examples).
pub fn run_all_quiet(exps: Vec<Experiment>, out: &Path) -> Result<Vec<Outcome>, String> {
    run_with(exps, out, true, ProgressBar::hidden())
}

fn run_with(
    exps: Vec<Experiment>,
    out: &Path,
    plots: bool,
    bar: ProgressBar,
) -> Result<Vec<Outcome>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    // FMUs and systems are unpacked inside the output folder, and removed after
    let work = cosim::system::TempDir::new_in(Some(out), ".work")?;
    let mut outcomes = Vec::new();
    for exp in exps {
        bar.set_message(exp.id.clone());
        let sys = System::load_in(&exp.system, Some(&work.0))
            .map_err(|e| format!("{}: {e}", exp.path.display()))?;
        let mut runs = Vec::new();
        let mut extra = String::new();
        if let Some((periods, per_run, nominal, identify)) = exp.observers.clone() {
            let ts = exp.step.unwrap_or(sma_physics::TS);
            let mut table = Vec::new();
            for p in periods {
                let n = (per_run * p / ts).round() as usize;
                let u: Vec<f64> = (0..=n)
                    .map(|k| identify::plant::excitation(p, k, ts))
                    .collect();
                let stim = |target: &str| Stimulus::new(target, Shape::Samples(u.clone()), None);
                let mut spec = spec_of(&exp, &[]);
                spec.stop_time = Some(n as f64 * ts);
                spec.stimuli = vec![
                    stim("plant.current"),
                    stim("vgeso.current_applied"),
                    stim("leso.current_applied"),
                ];
                spec.record.extend(
                    [
                        "plant.current",
                        "plant.theta",
                        "plant.T_wire",
                        "plant.R_m",
                        "vgeso.theta1_hat",
                        "leso.theta1_hat",
                    ]
                    .map(String::from),
                );
                let mut run = run_one(&sys, &exp, &format!("P{p}"), spec, &work.0)?;
                let th: Vec<f64> = run
                    .results
                    .need("plant.theta")?
                    .iter()
                    .map(|x| x.to_degrees())
                    .collect();
                let nom = identify::nominal::simulate(th[0], &u, nominal, ts);
                let rm = |c: &str| -> Result<f64, String> {
                    let est: Vec<f64> = run
                        .results
                        .need(c)?
                        .iter()
                        .map(|x| x.to_degrees())
                        .collect();
                    Ok(cosim::metrics::rmse(&est, &th, 0..th.len()))
                };
                let vals = [
                    cosim::metrics::rmse(&nom, &th, 0..th.len()),
                    rm("vgeso.theta1_hat")?,
                    rm("leso.theta1_hat")?,
                ];
                table.push((p, vals));
                run.results.names.push("nominal_model_theta".into());
                run.results
                    .units
                    .push((Some("rad".into()), Some("deg".into())));
                run.results
                    .cols
                    .push(nom.iter().map(|x| x.to_radians()).collect());
                runs.push(run);
                bar.inc(1);
            }
            extra = crate::report::observer_table(&table);
            if let Some((p, duration)) = identify {
                let (run, text) = identification(&sys, &exp, p, duration, ts, nominal, &work.0)?;
                runs.push(run);
                bar.inc(1);
                extra.push_str(&text);
            }
        } else {
            for (i, (label, _, _)) in exp.runs.iter().enumerate() {
                let mut spec = spec_of(&exp, &run_start(&sys, &exp, i)?);
                if exp.draw_figure || exp.draw_animation {
                    spec.record.extend(crate::hand_drawing::record());
                }
                runs.push(run_one(&sys, &exp, label, spec, &work.0)?);
                bar.inc(1);
            }
        }
        let mut files = Vec::new();
        for r in &runs {
            let name = format!("{}_{}.csv", exp.id, file_label(&r.label));
            let path = out.join(&name);
            std::fs::write(&path, r.results.to_csv())
                .map_err(|e| format!("{}: {e}", path.display()))?;
            files.push(name);
        }
        if plots {
            files.extend(crate::plots::experiment(out, &exp, &runs)?);
        }
        if exp.hand {
            let (text, pngs) = crate::hand::section(out, &exp, &runs, plots)?;
            extra.push_str(&text);
            files.extend(pngs);
        }
        if plots {
            let recs = || {
                runs.iter()
                    .map(|r| crate::hand_drawing::Recording::of(&r.label, &r.results))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| format!("{}: the hand drawing: {e}", exp.path.display()))
            };
            let mut notes = Vec::new();
            if exp.draw_figure && !exp.hand {
                let file = format!("{}_hand.png", exp.id);
                let d = crate::hand_drawing::figure(&out.join(&file), &exp.title, &recs()?)?;
                notes.push(d.note());
                files.push(file);
            }
            if exp.draw_animation {
                let file = format!("{}.gif", exp.id);
                let d = crate::hand_drawing::animation(&out.join(&file), &recs()?)?;
                notes.push(d.note());
                files.push(file);
            }
            if !notes.is_empty() {
                let _ = writeln!(
                    extra,
                    "\nDrawings of the hand (docs/model-reference.md §5.1): {}.",
                    notes.join("; ")
                );
            }
        }
        outcomes.push(Outcome {
            exp,
            runs,
            extra,
            files,
        });
    }
    bar.finish_and_clear();
    Ok(outcomes)
}

/// Experiment files from paths: files as given, directories' *.toml sorted by name.
pub fn collect(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect();
            v.sort();
            if v.is_empty() {
                return Err(format!("{}: no experiment files (*.toml)", p.display()));
            }
            out.extend(v);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            return Err(format!("{}: no such file or directory", p.display()));
        }
    }
    Ok(out)
}
