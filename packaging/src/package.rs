//! `smafmu build`: compile the cdylibs, ask each binary for its own modelDescription,
//! and zip a reproducible .fmu (sorted entries, fixed timestamps, fixed permissions).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::zipping::zip_entries;

/// Every FMU of the project: its crate, and the sections of docs/model-reference.md its
/// documentation/index.html shows (its example is packaging/experiments/examples/<model>.toml).
/// The next FMU is a model crate plus one line here.
pub const FMUS: &[(&str, &[&str])] = &[
    ("fmu-plant", &["0", "1", "6"]),
    ("fmu-controller", &["0", "2", "6"]),
    ("fmu-grasp-object", &["0", "3", "5", "6"]),
    ("fmu-hand-command", &["0", "4", "5", "6"]),
    (
        "fmu-wire-actuator",
        &["0", "8", "1.1", "1.2", "1.5", "1.6", "1.7", "1.10", "6"],
    ),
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
    for (f, _) in FMUS {
        cmd.args(["-p", f]);
    }
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    status
        .success()
        .then_some(())
        .ok_or_else(|| "cargo build of the FMU crates failed".into())
}

/// One FMU as built: its modelDescription, the archive entries but the documentation,
/// and the sections its documentation shows.
struct Built {
    md: model_description::FmiModelDescription,
    entries: Vec<(String, Vec<u8>)>,
    sections: &'static [&'static str],
}

fn write_fmu(out: &Path, b: &Built, example: Option<(&str, &[u8])>) -> Result<PathBuf, String> {
    let id = &b.md.co_simulation.model_identifier;
    let body = crate::fmu_docs::body(id, b.sections, example.map(|e| e.0))?;
    let mut entries = b.entries.clone();
    entries.push((
        "documentation/index.html".into(),
        model_description::doc::html(&b.md, &body).into_bytes(),
    ));
    if let Some((_, png)) = example {
        entries.push(("documentation/response.png".into(), png.to_vec()));
    }
    let dest = out.join(format!("{id}.fmu"));
    fs::write(&dest, zip_entries(&mut entries)?).map_err(|e| format!("{}: {e}", dest.display()))?;
    Ok(dest)
}

/// Build and package every FMU into `out`, then every system of `systems::all()` whose
/// FMUs are all there (ours, plus `extra` FMUs of other tools that are shipped inside a
/// system only); returns the written paths.
///
/// The documentation's expected-response figures are computed by running the packaged
/// FMUs, so the FMUs and systems are written twice: first without the figures, which
/// the examples then run, and again with them.
pub fn build_all(out: &Path, extra: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    cargo_build(true)?;
    fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut built = Vec::new();
    for (package, sections) in FMUS {
        let lib = target_dir().join("release").join(lib_file(package));
        let xml = description_of(&lib)?;
        let md = model_description::parse(&xml)
            .map_err(|e| format!("{package}: modelDescription does not parse: {e}"))?;
        let id = md.co_simulation.model_identifier.clone();
        let so = fs::read(&lib).map_err(|e| format!("{}: {e}", lib.display()))?;
        let (folder, ext) = cosim::importer::platform();
        let entries = vec![
            ("modelDescription.xml".into(), xml.into_bytes()),
            (format!("binaries/{folder}/{id}.{ext}"), so),
        ];
        built.push(Built {
            md,
            entries,
            sections,
        });
    }
    let mut written = Vec::new();
    for b in &built {
        written.push(write_fmu(out, b, None)?);
    }
    let systems = write_systems(out, &written, extra, false)?;
    let work = cosim::system::TempDir::new_in(None, "examples")?;
    for (b, path) in built.iter().zip(&written) {
        let id = &b.md.co_simulation.model_identifier;
        if let Some((toml, png)) = crate::fmu_docs::example(id, out, &work.0)? {
            write_fmu(out, b, Some((&toml, &png)))?;
        }
        println!("wrote {} ({})", path.display(), b.md.guid);
    }
    let again = write_systems(out, &written, extra, true)?;
    debug_assert_eq!(systems, again);
    written.extend(again);
    Ok(written)
}

fn write_systems(
    out: &Path,
    ours: &[PathBuf],
    extra: &[PathBuf],
    announce: bool,
) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    let mut fmus = ours.to_vec();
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
            if announce {
                println!(
                    "skipped {}.ssp: it needs {}.fmu (give it with --extra-fmu)",
                    sys.name, p.model
                );
            }
            continue;
        }
        let path = crate::ssp::write(out, &sys, &fmus, sma_physics::TS)?;
        if announce {
            println!("wrote {}", path.display());
        }
        written.push(path);
    }
    Ok(written)
}
