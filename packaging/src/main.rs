//! smafmu: build and package the FMUs and systems, co-simulate systems, run experiment
//! files and write their reports. `smafmu --help` and `smafmu <command> --help` say more.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use cosim::{Literal, StartValue};
use packaging::{experiment, hand_drawing, package, report, runner, soak};

#[derive(Parser)]
#[command(
    name = "smafmu",
    version,
    about = "Build, package and co-simulate the SMA finger and hand FMUs"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build every FMU crate, package the .fmu files and the systems' .ssp files.
    Build {
        /// Output folder.
        #[arg(long, default_value = "dist")]
        out: PathBuf,
        /// An FMU of another tool that a system needs (shipped inside that .ssp only),
        /// e.g. the HandMechanics placeholder of SmaWireHand.ssp.
        #[arg(long = "extra-fmu", value_name = "FMU")]
        extra_fmu: Vec<PathBuf>,
        /// Only this machine's platform (quick); by default linux64, win64 and darwin64,
        /// with the tools of packaging/setup-cross.sh.
        #[arg(long)]
        host_only: bool,
    },
    /// Co-simulate a system file (.ssp) with the general master and write a CSV.
    Simulate {
        /// The system: an .ssp archive, a folder with SystemStructure.ssd, an .ssd file, or one .fmu.
        system: PathBuf,
        /// End time in s (default: the system's DefaultExperiment stopTime).
        #[arg(long, allow_negative_numbers = true, value_parser = positive_seconds)]
        stop: Option<f64>,
        /// Base communication step in s (default: the system's).
        #[arg(long, allow_negative_numbers = true, value_parser = positive_seconds)]
        step: Option<f64>,
        /// component.variable=value before initialization; the value may carry a unit
        /// ("plant.theta0=5 deg", "ctrl_*.kind=1", "controller.use_prefilter=false").
        #[arg(long = "set", value_name = "VAR=VALUE")]
        set: Vec<String>,
        /// Record these component.variable patterns (default: every output).
        #[arg(long = "record", value_name = "PATTERN")]
        record: Vec<String>,
        /// component=step in s: a component's own communication step.
        #[arg(long = "component-step", value_name = "COMP=STEP")]
        component_step: Vec<String>,
        /// CSV file to write (default: results/<system>.csv).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw the hand of a hand system (the components of SmaHand.ssp): FILE.gif, an
        /// animation at 10 frames per simulated second; FILE.png, the hand at the end of
        /// each posture window.
        #[arg(long, value_name = "FILE")]
        draw: Option<PathBuf>,
    },
    /// Run experiment files (or folders of them) and write CSVs, plots and REPORT.md.
    Run {
        /// Experiment files or folders (default: packaging/experiments/finger).
        paths: Vec<PathBuf>,
        /// Where the systems' .ssp files are.
        #[arg(long, default_value = "dist")]
        dist: PathBuf,
        /// Output folder (default: results/<name of the folder of the first experiment>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace the results of an earlier run in the output folder.
        #[arg(long)]
        overwrite: bool,
        /// Skip the plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// The README's main job: build, then run every experiment set of the paper.
    All {
        #[arg(long, default_value = "dist")]
        dist: PathBuf,
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// As for build.
        #[arg(long = "extra-fmu", value_name = "FMU")]
        extra_fmu: Vec<PathBuf>,
        /// Build only this machine's platform (quick).
        #[arg(long)]
        host_only: bool,
    },
    /// The nominal linear model of a recording (CSV with time in s, current in A, angle
    /// in deg) by state-variable-filter least squares: nominal_model.json and a plot.
    Identify {
        /// The recording: a header naming time, current and angle, then one row per sample.
        data: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "results/identify")]
        out: PathBuf,
        /// Filter bandwidth in rad/s.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = positive_rate)]
        lambda: f64,
        /// Seconds at the start left out of the regression.
        #[arg(long, default_value_t = 2.0, allow_negative_numbers = true, value_parser = non_negative_seconds)]
        discard: f64,
        /// Set negative currents down to this many A below 0 to 0 (a sensor's offset at
        /// 0 A); reported. Default: refused.
        #[arg(long, value_name = "A", default_value_t = 0.0)]
        clip_negative: f64,
        /// Resample timestamp jitter (up to a quarter step) onto the uniform grid; reported.
        #[arg(long)]
        resample: bool,
    },
    /// Fit plant parameters to a recording with the plant FMU's own model: calibrated.ssv
    /// (an SSP parameter set), calibration.json and a plot.
    Calibrate {
        /// The recording (as for identify).
        data: PathBuf,
        /// Plant parameters to fit, by their FMU names (h,cp,CA,CM,...).
        #[arg(long, value_delimiter = ',', required = true)]
        fit: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "results/calibrate")]
        out: PathBuf,
        /// Bounds replacing the defaults, in the FMU's units (temperatures in K):
        /// h=20:500,cp=300:2000.
        #[arg(long)]
        bounds: Option<String>,
        /// Plant parameters held at these values, not fitted (FMU units): Ta=295.15.
        #[arg(long)]
        fix: Option<String>,
        /// Start values of fitted parameters (FMU units): h=100.
        #[arg(long)]
        start: Option<String>,
        /// As for identify.
        #[arg(long, value_name = "A", default_value_t = 0.0)]
        clip_negative: f64,
        /// As for identify.
        #[arg(long)]
        resample: bool,
        /// Budget: stop the fit after this many plant runs (default 2000).
        #[arg(long)]
        max_evaluations: Option<usize>,
        /// Budget: stop the fit after this many seconds (default 600).
        #[arg(long)]
        max_seconds: Option<f64>,
        /// Refits of an errors-in-variables bootstrap (the current's own noise and the
        /// angle's laid on again), for intervals that do not assume an exact current; 0 or
        /// at least 10.
        #[arg(long, default_value_t = 0)]
        bootstrap: usize,
    },
    /// Tune the controller's parameters on your own system (docs/tuning.md): runs the
    /// Python package's tuner, `python -m smafmu.tune SPEC [OPTIONS]`, with $SMAFMU_PYTHON
    /// (default: the active virtual environment's python, else ./.venv's, else python3).
    #[command(disable_help_flag = true)]
    Tune {
        /// The tuning spec and the tuner's options (--workers N, --scheduler URL, --out DIR,
        /// --dist DIR, --start-from SSV, --fresh, --no-progress; --help lists them).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, required = true)]
        args: Vec<String>,
    },
    /// A long random closed loop (default 1 simulated hour): NaN, time, memory, digest.
    Soak {
        #[arg(long, default_value = "dist")]
        dist: PathBuf,
        #[arg(long, default_value_t = 3600.0, allow_negative_numbers = true, value_parser = positive_seconds)]
        seconds: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

/// A numeric option in `unit`, finite and > 0 (or >= 0 with `zero_ok`). Negative numbers
/// reach this (`allow_negative_numbers`) so that `--stop -1` is told why, not "unexpected
/// argument"; `what` names the rule ("a time must be").
fn number(s: &str, unit: &str, what: &str, zero_ok: bool) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("\"{s}\" is not a number of {unit}"))?;
    if !x.is_finite() || x < 0.0 || (x == 0.0 && !zero_ok) {
        let rule = if zero_ok { ">= 0" } else { "> 0" };
        return Err(format!("{s} {unit}: {what} finite and {rule}"));
    }
    Ok(x)
}

/// A time option: seconds, > 0.
fn positive_seconds(s: &str) -> Result<f64, String> {
    number(s, "s", "a time must be", false)
}

/// A bandwidth option: rad/s, > 0.
fn positive_rate(s: &str) -> Result<f64, String> {
    number(s, "rad/s", "a bandwidth must be", false)
}

/// A duration that may be zero (seconds left out).
fn non_negative_seconds(s: &str) -> Result<f64, String> {
    number(s, "s", "must be", true)
}

const VENV_PYTHON: &str = if cfg!(windows) {
    "Scripts/python.exe"
} else {
    "bin/python"
};

/// `smafmu tune`: the tuner is Python (it stands on the sweep engine and Dask), so this
/// runs it and passes its exit status on.
fn tune(args: &[String]) -> ExitCode {
    let python = std::env::var_os("SMAFMU_PYTHON")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("VIRTUAL_ENV").map(|v| PathBuf::from(v).join(VENV_PYTHON)))
        // the project's own .venv (tests/venv.sh, packaging/main.sh) when run from its root
        .or_else(|| Some(PathBuf::from(".venv").join(VENV_PYTHON)).filter(|p| p.is_file()))
        .unwrap_or_else(|| PathBuf::from("python3"));
    let hint = "install the Python package smafmu (bash python/tune.sh does, into .venv; \
                docs/tuning.md), or set SMAFMU_PYTHON to a python that has it";
    let can_import = std::process::Command::new(&python)
        .args(["-c", "import smafmu.tune"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status();
    match can_import {
        Ok(s) if s.success() => {}
        Ok(_) => {
            eprintln!(
                "smafmu tune: {} cannot import smafmu.tune: {hint}",
                python.display()
            );
            return ExitCode::FAILURE;
        }
        Err(e) => {
            eprintln!("smafmu tune: cannot run {}: {e}: {hint}", python.display());
            return ExitCode::FAILURE;
        }
    }
    match std::process::Command::new(&python)
        .args(["-m", "smafmu.tune"])
        .args(args)
        .status()
    {
        Ok(s) => match s.code() {
            Some(c) => ExitCode::from(u8::try_from(c).unwrap_or(1)),
            // killed by a signal (Ctrl-C reaches the whole group): as the tuner would say
            None => ExitCode::from(130),
        },
        Err(e) => {
            eprintln!("smafmu tune: cannot run {}: {e}", python.display());
            ExitCode::FAILURE
        }
    }
}

/// "1 experiment file", "2 experiment files".
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// "name=value[ unit]" as a start value.
fn parse_set(s: &str) -> Result<StartValue, String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("--set {s}: write component.variable=value"))?;
    let v = v.trim();
    let lit = match v {
        "true" => return Ok(StartValue::new(k, Literal::Boolean(true), None)),
        "false" => return Ok(StartValue::new(k, Literal::Boolean(false), None)),
        _ => v,
    };
    if let Ok(i) = lit.parse::<i64>() {
        return Ok(StartValue::new(k, Literal::Integer(i), None));
    }
    let (x, unit) = experiment::split_unit(&experiment::Quantity::Text(lit.to_owned()))
        .map_err(|e| format!("--set {s}: {e}"))?;
    Ok(StartValue::new(k, Literal::Real(x), unit.as_deref()))
}

fn platforms(host_only: bool) -> package::Platforms {
    if host_only {
        package::Platforms::Host
    } else {
        package::Platforms::All
    }
}

fn root_rel(p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    }
}

/// A path below the working directory as relative to it, so that reports name the
/// shipped experiment files as a reader of the checkout sees them.
fn near(p: &Path) -> PathBuf {
    std::env::current_dir()
        .ok()
        .and_then(|cwd| p.strip_prefix(cwd).ok().map(Path::to_path_buf))
        .unwrap_or_else(|| p.to_path_buf())
}

/// A marker file that says the folder holds a run of ours.
const MARKER: &str = ".smafmu-results";

/// Prepare an output folder: refuse to replace an earlier run unless asked, and never
/// clear a folder that does not hold one.
fn prepare_out(out: &Path, overwrite: bool) -> Result<(), String> {
    if out.exists()
        && std::fs::read_dir(out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false)
    {
        if !out.join(MARKER).exists() {
            return Err(format!(
                "{} exists and does not hold results of smafmu run: choose another --out",
                out.display()
            ));
        }
        if !overwrite {
            return Err(format!(
                "{} holds the results of an earlier run: pass --overwrite to replace them, or choose another --out",
                out.display()
            ));
        }
        println!("replacing the earlier results in {}", out.display());
        std::fs::remove_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    std::fs::write(out.join(MARKER), "results of smafmu run\n").map_err(|e| e.to_string())
}

fn run_set(
    paths: &[PathBuf],
    dist: &Path,
    out: Option<PathBuf>,
    overwrite: bool,
    plots: bool,
) -> Result<PathBuf, String> {
    let files = runner::collect(paths)?;
    let set = paths
        .first()
        .map(|p| {
            if p.is_dir() {
                p.clone()
            } else {
                p.parent().map(Path::to_path_buf).unwrap_or_default()
            }
        })
        .and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "experiments".into());
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&set));
    let exps = files
        .iter()
        .map(|f| experiment::Experiment::load(f, dist))
        .collect::<Result<Vec<_>, _>>()?;
    prepare_out(&out, overwrite)?;
    println!(
        "running {} of {set} into {}",
        count(exps.len(), "experiment file"),
        out.display()
    );
    let t0 = std::time::Instant::now();
    let outcomes = runner::run_all(exps, &out, plots)?;
    let wall = t0.elapsed().as_secs_f64();
    report::write(
        &out,
        &set,
        &outcomes,
        &format!("smafmu {}", env!("CARGO_PKG_VERSION")),
        wall,
    )?;
    println!(
        "  {} in {wall:.2} s; wrote {}",
        count(outcomes.iter().map(|o| o.runs.len()).sum::<usize>(), "run"),
        out.join("REPORT.md").display()
    );
    Ok(out)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let root = package::workspace_root();
    let result = match cli.cmd {
        Cmd::Build {
            out,
            extra_fmu,
            host_only,
        } => package::build_all(&root_rel(&out), platforms(host_only), &extra_fmu).map(|_| ()),
        Cmd::Simulate {
            system,
            stop,
            step,
            set,
            record,
            component_step,
            out,
            draw,
        } => (|| {
            let sys = cosim::System::load(&system)?;
            let gif = match &draw {
                None => false,
                Some(d) => {
                    let gif = match d.extension().and_then(|x| x.to_str()) {
                        Some("gif") => true,
                        Some("png") => false,
                        _ => {
                            return Err(format!(
                                "--draw {}: name a .gif (an animation of the run) or a .png (the hand at the end of each posture window)",
                                d.display()
                            ))
                        }
                    };
                    let comps = sys
                        .components
                        .iter()
                        .map(|c| {
                            cosim::system::model_description(&c.fmu)
                                .map(|md| (c.name.clone(), md.model_name))
                        })
                        .collect::<Result<Vec<_>, String>>()?;
                    let missing = hand_drawing::missing(&comps);
                    if !missing.is_empty() {
                        return Err(format!(
                            "--draw {}: the hand drawing needs a hand system (the components of SmaHand.ssp); {} has no {}",
                            d.display(),
                            sys.name,
                            missing.join(", ")
                        ));
                    }
                    gif
                }
            };
            let mut spec = cosim::RunSpec {
                stop_time: stop,
                step,
                record,
                ..Default::default()
            };
            for s in &set {
                spec.start_values.push(parse_set(s)?);
            }
            for c in &component_step {
                let (k, v) = c
                    .split_once('=')
                    .ok_or_else(|| format!("--component-step {c}: write component=step"))?;
                let h = positive_seconds(v).map_err(|e| format!("--component-step {c}: {e}"))?;
                spec.component_steps.push((k.to_owned(), h));
            }
            if draw.is_some() {
                // what was asked (by default every output), and what the drawing needs
                let mut need = hand_drawing::needs();
                need.extend(
                    sys.components_of(packaging::systems::CONTROLLER)?
                        .iter()
                        .map(|c| format!("{c}.kind")),
                );
                if spec.record.is_empty() {
                    spec.record = runner::record_list(&sys, &need)?;
                } else {
                    spec.record.extend(need);
                }
            }
            let t0 = std::time::Instant::now();
            let r = cosim::simulate(&sys, &spec)?;
            let wall = t0.elapsed().as_secs_f64();
            for w in &r.warnings {
                eprintln!("warning: {w}");
            }
            let out = out.unwrap_or_else(|| {
                PathBuf::from("results").join(format!(
                    "{}.csv",
                    system.file_stem().unwrap_or_default().to_string_lossy()
                ))
            });
            if let Some(p) = out.parent() {
                std::fs::create_dir_all(p).map_err(|e| e.to_string())?;
            }
            std::fs::write(&out, r.to_csv()).map_err(|e| format!("{}: {e}", out.display()))?;
            println!(
                "{}: {} samples of {} variables in {wall:.3} s; wrote {}",
                sys.name,
                r.len(),
                r.names.len() - 1,
                out.display()
            );
            if let Some(d) = &draw {
                if let Some(p) = d.parent() {
                    std::fs::create_dir_all(p).map_err(|e| format!("{}: {e}", p.display()))?;
                }
                let label = runner::ran_kind(&r).unwrap_or_else(|| sys.name.clone());
                let rec = hand_drawing::Recording::of(&label, &r)?;
                let drawn = if gif {
                    hand_drawing::animation(d, &[rec])?
                } else {
                    hand_drawing::figure(d, &sys.name, &[rec])?
                };
                println!("drew {}", drawn.note().replace('`', ""));
            }
            Ok(())
        })(),
        Cmd::Run {
            paths,
            dist,
            out,
            overwrite,
            no_plots,
        } => {
            let paths = if paths.is_empty() {
                vec![near(&root.join("packaging/experiments/finger"))]
            } else {
                paths
            };
            run_set(&paths, &dist, out, overwrite, !no_plots).map(|_| ())
        }
        Cmd::All {
            dist,
            out,
            extra_fmu,
            host_only,
        } => (|| {
            println!("==> building the FMUs and systems into {}", dist.display());
            package::build_all(&root_rel(&dist), platforms(host_only), &extra_fmu)?;
            for set in ["finger", "hand"] {
                println!("==> experiments: {set}");
                run_set(
                    &[near(&root.join("packaging/experiments").join(set))],
                    &dist,
                    Some(out.join(set)),
                    true,
                    true,
                )?;
            }
            report::index(&out, &["finger", "hand"])?;
            println!("wrote {}", out.join("REPORT.md").display());
            Ok(())
        })(),
        Cmd::Identify {
            data,
            out,
            lambda,
            discard,
            clip_negative,
            resample,
        } => identify::cli::identify_with(
            &data,
            &out,
            lambda,
            discard,
            &identify::cli::Reading {
                clip_negative,
                resample,
            },
        )
        .map(|s| println!("{s}")),
        Cmd::Calibrate {
            data,
            fit,
            out,
            bounds,
            fix,
            start,
            clip_negative,
            resample,
            max_evaluations,
            max_seconds,
            bootstrap,
        } => (|| {
            let assign = |s: &Option<String>, what| {
                identify::calibrate::parse_assignments(s.as_deref().unwrap_or(""), what)
            };
            let opt = identify::cli::Calibrating {
                fit,
                bounds: identify::calibrate::parse_bounds(bounds.as_deref().unwrap_or(""))?,
                fix: assign(&fix, "--fix")?,
                start: assign(&start, "--start")?,
                reading: identify::cli::Reading {
                    clip_negative,
                    resample,
                },
                max_evaluations,
                max_seconds,
                bootstrap,
            };
            // Progress on stderr, so that stdout keeps only the report.
            let s = identify::cli::calibrate_with(&data, &out, &opt, &mut |l| eprintln!("{l}"))?;
            println!("{s}");
            Ok(())
        })(),
        Cmd::Tune { args } => return tune(&args),
        Cmd::Soak {
            dist,
            seconds,
            seed,
        } => {
            let work = std::env::temp_dir().join(format!("smafmu-soak-{}", std::process::id()));
            let r =
                soak::run(&dist, &work, seconds, seed).map(|r| println!("{}", soak::to_json(&r)));
            let _ = std::fs::remove_dir_all(&work);
            r
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smafmu: {e}");
            ExitCode::FAILURE
        }
    }
}
