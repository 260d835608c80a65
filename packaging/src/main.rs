//! smafmu: build and package the SMA finger FMUs (and, later, co-simulate them).

mod package;

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: smafmu build [--out DIR]   build both FMUs into DIR (default dist/)";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = package::workspace_root().join("dist");
    let mut it = args.iter().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => match it.next() {
                Some(d) => out = PathBuf::from(d),
                None => return fail("--out needs a directory"),
            },
            other => return fail(&format!("unknown option {other}\n{USAGE}")),
        }
    }
    let result = match args.first().map(String::as_str) {
        Some("build") => package::build_all(&out).map(|_| ()),
        _ => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(&e),
    }
}

fn fail(msg: &str) -> ExitCode {
    eprintln!("smafmu: {msg}");
    ExitCode::FAILURE
}
