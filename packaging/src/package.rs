//! `smafmu build`: compile the cdylibs, ask each binary for its own modelDescription,
//! and zip a reproducible .fmu (sorted entries, fixed timestamps, fixed permissions).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::zipping::zip_entries;

/// Every FMU of the project, by crate: the next FMU is a model crate plus one line here.
/// Each crate's library is `lib<crate with _>.so` and its hand-written documentation
/// intro is `<crate>/doc/intro.html`.
pub const FMUS: &[&str] = &[
    "fmu-plant",
    "fmu-controller",
    "fmu-grasp-object",
    "fmu-hand-command",
    "fmu-wire-actuator",
];

/// The shared library cargo builds for an FMU crate.
pub fn lib_file(package: &str) -> String {
    let (_, ext) = cosim::importer::platform();
    let prefix = if ext == "dll" { "" } else { "lib" };
    format!("{prefix}{}.{ext}", package.replace('-', "_"))
}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("packaging/ is inside the workspace")
        .to_path_buf()
}

pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
}

/// The modelDescription.xml a built library carries (see `fmi2::export_fmu!`).
pub fn description_of(lib: &Path) -> Result<String, String> {
    // SAFETY: our own cdylib; loading it runs no initialisers with side effects.
    unsafe {
        let l = libloading::Library::new(lib)
            .map_err(|e| format!("cannot load {}: {e}", lib.display()))?;
        let f: libloading::Symbol<unsafe extern "C" fn() -> *const std::ffi::c_char> = l
            .get(b"smafmu_model_description")
            .map_err(|e| format!("{}: {e}", lib.display()))?;
        let p = f();
        if p.is_null() {
            return Err(format!(
                "{}: the library could not produce its modelDescription",
                lib.display()
            ));
        }
        let xml = std::ffi::CStr::from_ptr(p)
            .to_str()
            .map_err(|e| e.to_string())?
            .to_owned();
        Ok(xml)
    }
}

fn cargo_build(release: bool) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(workspace_root()).arg("build");
    if release {
        cmd.arg("--release");
    }
    for f in FMUS {
        cmd.args(["-p", f]);
    }
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    status
        .success()
        .then_some(())
        .ok_or_else(|| "cargo build of the FMU crates failed".into())
}

/// Build and package every FMU into `out`, then every system of `systems::all()` whose
/// FMUs are all there (ours, plus `extra` FMUs of other tools that are shipped inside a
/// system only); returns the written paths.
pub fn build_all(out: &Path, extra: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    cargo_build(true)?;
    fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut written = Vec::new();
    for package in FMUS {
        let lib = target_dir().join("release").join(lib_file(package));
        let xml = description_of(&lib)?;
        let md = model_description::parse(&xml)
            .map_err(|e| format!("{package}: modelDescription does not parse: {e}"))?;
        let id = md.co_simulation.model_identifier.clone();
        let intro_path = workspace_root().join(package).join("doc/intro.html");
        let intro = fs::read_to_string(&intro_path)
            .map_err(|e| format!("{}: {e}", intro_path.display()))?;
        let html = model_description::doc::html(&md, &intro);
        let so = fs::read(&lib).map_err(|e| format!("{}: {e}", lib.display()))?;
        let (folder, ext) = cosim::importer::platform();
        let mut entries: Vec<(String, Vec<u8>)> = vec![
            ("modelDescription.xml".into(), xml.into_bytes()),
            (format!("binaries/{folder}/{id}.{ext}"), so),
            ("documentation/index.html".into(), html.into_bytes()),
        ];
        let dest = out.join(format!("{id}.fmu"));
        fs::write(&dest, zip_entries(&mut entries)?)
            .map_err(|e| format!("{}: {e}", dest.display()))?;
        println!("wrote {} ({})", dest.display(), md.guid);
        written.push(dest);
    }
    let mut fmus = written.clone();
    fmus.extend(extra.iter().cloned());
    let mut models = Vec::new();
    for f in &fmus {
        models.push(cosim::system::model_description(f)?.model_name);
    }
    for sys in crate::systems::all() {
        if let Some(p) = sys
            .parts
            .iter()
            .find(|p| !models.iter().any(|m| m == p.model))
        {
            println!(
                "skipped {}.ssp: it needs {}.fmu (give it with --extra-fmu)",
                sys.name, p.model
            );
            continue;
        }
        written.push(crate::ssp::write(out, &sys, &fmus, sma_physics::TS)?);
    }
    Ok(written)
}
