//! smafmu: build and package the FMUs and systems, co-simulate systems, run experiment
//! files and write their reports. `smafmu --help` and `smafmu <command> --help` say more.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use cosim::{Literal, StartValue};
use packaging::{experiment, package, report, runner, soak};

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
        #[arg(long)]
        stop: Option<f64>,
        /// Base communication step in s (default: the system's).
        #[arg(long)]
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
        #[arg(long, default_value_t = 10.0)]
        lambda: f64,
        /// Seconds at the start left out of the regression.
        #[arg(long, default_value_t = 2.0)]
        discard: f64,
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
    },
    /// A long random closed loop (default 1 simulated hour): NaN, time, memory, digest.
    Soak {
        #[arg(long, default_value = "dist")]
        dist: PathBuf,
        #[arg(long, default_value_t = 3600.0)]
        seconds: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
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
        "running {} experiment files of {set} into {}",
        exps.len(),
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
        "  {} runs in {wall:.2} s; wrote {}",
        outcomes.iter().map(|o| o.runs.len()).sum::<usize>(),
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
        } => (|| {
            let sys = cosim::System::load(&system)?;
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
                let h: f64 = v.parse().map_err(|_| {
                    format!("--component-step {c}: the step is a number of seconds")
                })?;
                spec.component_steps.push((k.to_owned(), h));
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
        } => identify::cli::identify(&data, &out, lambda, discard).map(|s| println!("{s}")),
        Cmd::Calibrate {
            data,
            fit,
            out,
            bounds,
        } => (|| {
            let bounds = identify::calibrate::parse_bounds(bounds.as_deref().unwrap_or(""))?;
            let fit: Vec<&str> = fit.iter().map(String::as_str).collect();
            println!("{}", identify::cli::calibrate(&data, &out, &fit, &bounds)?);
            Ok(())
        })(),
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
