//! smafmu: build and package the SMA finger FMUs, and co-simulate them through their
//! FMI 2.0 C API to reproduce the paper's experiments.

use packaging::{experiments, package, soak};

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage:
  smafmu build [--out DIR]                 build both FMUs into DIR (default dist/)
  smafmu run [--dist DIR] [--experiments DIR] [--out DIR] [--no-plots]
                                           co-simulate every experiment file, write CSVs, plots, REPORT.md
  smafmu all                               build, then run (the README's main command)
  smafmu soak [--dist DIR] [--seconds S] [--seed N]
                                           long random closed loop (default 3600 s): NaN, time, memory, digest";

struct Opts {
    seconds: f64,
    seed: u64,
    dist: PathBuf,
    experiments: PathBuf,
    out: Option<PathBuf>,
    plots: bool,
}

fn parse(args: &[String]) -> Result<Opts, String> {
    let root = package::workspace_root();
    let mut o = Opts {
        seconds: 3600.0,
        seed: 1,
        dist: root.join("dist"),
        experiments: root.join("packaging/experiments"),
        out: None,
        plots: true,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = || {
            it.next()
                .map(PathBuf::from)
                .ok_or_else(|| format!("{a} needs a directory"))
        };
        match a.as_str() {
            "--dist" => o.dist = val()?,
            "--experiments" => o.experiments = val()?,
            "--out" => o.out = Some(val()?),
            "--no-plots" => o.plots = false,
            "--seconds" => {
                o.seconds = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or("--seconds needs a number")?
            }
            "--seed" => {
                o.seed = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or("--seed needs an integer")?
            }
            other => return Err(format!("unknown option {other}\n{USAGE}")),
        }
    }
    Ok(o)
}

fn run(o: &Opts) -> Result<(), String> {
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| package::workspace_root().join("results"));
    let suite = experiments::run_all(&o.dist, &o.experiments, &out, o.plots)?;
    let work = out.join(".fmu");
    let ctrl =
        experiments::parameter_table(&o.dist.join("AnftsmcController.fmu"), &work.join("params"))?;
    let plant =
        experiments::parameter_table(&o.dist.join("SmaFingerPlant.fmu"), &work.join("params"))?;
    let version = format!("smafmu {}", env!("CARGO_PKG_VERSION"));
    let report = experiments::report(&suite, &version, &ctrl, &plant);
    std::fs::write(out.join("REPORT.md"), report).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_dir_all(&work);
    println!(
        "ran {} experiments ({} closed-loop macro steps) in {:.2} s; wrote {}",
        suite.outcomes.len(),
        suite.loop_steps,
        suite.wall_s,
        out.join("REPORT.md").display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (cmd, rest) = match args.split_first() {
        Some((c, r)) => (c.as_str(), r),
        None => return fail(USAGE),
    };
    let result = parse(rest).and_then(|o| match cmd {
        "build" => package::build_all(o.out.as_deref().unwrap_or(&o.dist)).map(|_| ()),
        "run" => run(&o),
        "all" => package::build_all(&o.dist).and_then(|_| run(&o)),
        "soak" => {
            let work = std::env::temp_dir().join(format!("smafmu-soak-{}", std::process::id()));
            let r = soak::run(&o.dist, &work, o.seconds, o.seed)
                .map(|r| println!("{}", soak::to_json(&r)));
            let _ = std::fs::remove_dir_all(&work);
            r
        }
        _ => Err(USAGE.to_string()),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(&e),
    }
}

fn fail(msg: &str) -> ExitCode {
    eprintln!("smafmu: {msg}");
    ExitCode::FAILURE
}
