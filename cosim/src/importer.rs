//! A small FMI 2.0 Co-Simulation importer: unzip a .fmu, read its modelDescription,
//! load its shared library, and call the C API the way an FMI tool does. Variables are
//! found by name in the modelDescription, never by hard-coded value reference; every
//! instance records what it logs, so a failure can be reported with the FMU's reason.
//!
//! Why not the `fmi` crate: its FMI 2 import pulls generated bindings, a schema crate
//! and URL handling for what is here about fifteen function pointers; and an importer
//! that shares nothing with our export side but the C type definitions is a better
//! check of the exported ABI.

use std::cell::RefCell;
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use fmi2::types::{CallbackFunctions, LoggerFn, FMI2_CO_SIMULATION};
use model_description::FmiModelDescription;

type Component = *mut c_void;
type FnInstantiate = unsafe extern "C" fn(
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const CallbackFunctions,
    c_int,
    c_int,
) -> Component;
type FnFree = unsafe extern "C" fn(Component);
type FnSetup = unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> c_int;
type FnPlain = unsafe extern "C" fn(Component) -> c_int;
type FnGetReal = unsafe extern "C" fn(Component, *const u32, usize, *mut f64) -> c_int;
type FnSetReal = unsafe extern "C" fn(Component, *const u32, usize, *const f64) -> c_int;
type FnGetInt = unsafe extern "C" fn(Component, *const u32, usize, *mut c_int) -> c_int;
type FnSetInt = unsafe extern "C" fn(Component, *const u32, usize, *const c_int) -> c_int;
type FnDoStep = unsafe extern "C" fn(Component, f64, f64, c_int) -> c_int;
type FnRealStatus = unsafe extern "C" fn(Component, c_int, *mut f64) -> c_int;

struct Api {
    instantiate: FnInstantiate,
    free: FnFree,
    setup: FnSetup,
    enter_init: FnPlain,
    exit_init: FnPlain,
    terminate: FnPlain,
    reset: FnPlain,
    get_real: FnGetReal,
    set_real: FnSetReal,
    get_integer: FnGetInt,
    set_integer: FnSetInt,
    get_boolean: FnGetInt,
    set_boolean: FnSetInt,
    do_step: FnDoStep,
    get_real_status: FnRealStatus,
}

/// Where a variable lives: its value reference and FMI type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarRef {
    Real(u32),
    Integer(u32),
    Boolean(u32),
}

/// A loaded FMU (one shared library, any number of instances).
pub struct Fmu {
    pub md: FmiModelDescription,
    pub dir: PathBuf,
    vars: HashMap<String, VarRef>,
    api: Api,
    _lib: libloading::Library,
}

/// What one instance logged: (status, category, message), the newest last, at most
/// `MessageLog::KEEP` of them (older ones are counted, not kept).
#[derive(Default, Debug)]
pub struct MessageLog {
    pub entries: Vec<(c_int, String, String)>,
    pub dropped: usize,
}

impl MessageLog {
    pub const KEEP: usize = 64;

    fn push(&mut self, status: c_int, category: String, message: String) {
        if self.entries.len() == Self::KEEP {
            self.entries.remove(0);
            self.dropped += 1;
        }
        self.entries.push((status, category, message));
    }

    /// The newest message with at least `status` (2 = discard, 3 = error).
    pub fn last_at_least(&self, status: c_int) -> Option<&str> {
        self.entries
            .iter()
            .rev()
            .find(|e| e.0 >= status)
            .map(|e| e.2.as_str())
    }
}

/// The logger every instance gets: it records into the instance's MessageLog.
///
/// The FMI logger is C-variadic; Rust cannot define one, but our fixed five arguments
/// are passed identically on the platforms we target, and the FMUs of this project send
/// no variadic arguments (their messages are pre-formatted with `%` escaped). For other
/// FMUs the message is recorded as the format string it is.
unsafe extern "C" fn logger(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let s = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            CStr::from_ptr(p).to_string_lossy().replace("%%", "%")
        }
    };
    if env.is_null() {
        return;
    }
    // SAFETY: env is the Slave's boxed RefCell, alive as long as the instance.
    let log = &*(env as *const RefCell<MessageLog>);
    if let Ok(mut l) = log.try_borrow_mut() {
        l.push(status, s(category), s(message));
    }
}

/// FMI 2.0 requires both memory callbacks, and FMUs of other exporters call them without
/// checking (a NULL here crashes the host). calloc gives the zeroed memory the standard asks for.
unsafe extern "C" fn allocate_memory(nobj: usize, size: usize) -> *mut c_void {
    // SAFETY: plain C allocation; calloc checks nobj * size for overflow itself.
    unsafe { libc::calloc(nobj, size) }
}

unsafe extern "C" fn free_memory(obj: *mut c_void) {
    // SAFETY: obj came from allocate_memory (calloc), or is NULL, which free accepts.
    unsafe { libc::free(obj) }
}

fn callbacks(env: *mut c_void) -> CallbackFunctions {
    // SAFETY: see `logger`: same fixed arguments, no variadic part is read.
    let l: LoggerFn = unsafe { std::mem::transmute::<*const (), LoggerFn>(logger as *const ()) };
    CallbackFunctions {
        logger: Some(l),
        allocate_memory: Some(allocate_memory),
        free_memory: Some(free_memory),
        step_finished: None,
        component_environment: env,
    }
}

/// A directory as a file URI (RFC 8089), what fmi2Instantiate's fmuResourceLocation is:
/// `file:///home/a%20b/res` on Unix, `file:///C:/Users/a%20b/res` on Windows (backslashes
/// as slashes, the verbatim `\\?\` prefix dropped). Every byte outside RFC 3986's
/// unreserved set, `/` and the drive's `:` is percent-encoded, so a space, `%` or `#` in a
/// temporary folder's name reaches the FMU intact.
pub fn file_uri(dir: &Path) -> String {
    let s = dir.to_string_lossy();
    let mut p = s.replace('\\', "/");
    for prefix in ["//?/UNC/", "//?/"] {
        if let Some(rest) = p.strip_prefix(prefix) {
            p = if prefix.contains("UNC") {
                format!("//{rest}")
            } else {
                rest.to_owned()
            };
        }
    }
    // a drive path (C:/x) gets the empty authority and a leading slash: file:///C:/x
    let drive = p.len() >= 2 && p.as_bytes()[1] == b':' && p.as_bytes()[0].is_ascii_alphabetic();
    let mut uri = String::from(if drive { "file:///" } else { "file://" });
    for (i, b) in p.bytes().enumerate() {
        let keep = b.is_ascii_alphanumeric()
            || matches!(b, b'-' | b'.' | b'_' | b'~' | b'/')
            || (drive && i == 1 && b == b':');
        if keep {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

/// The binaries folder and library suffix of this platform (FMI 2.0 §2.1).
pub fn platform() -> (&'static str, &'static str) {
    if cfg!(target_os = "windows") {
        ("win64", "dll")
    } else if cfg!(target_os = "macos") {
        ("darwin64", "dylib")
    } else {
        ("linux64", "so")
    }
}

pub fn unzip(fmu: &Path, into: &Path) -> Result<(), String> {
    let f = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut z = zip::ZipArchive::new(f)
        .map_err(|e| format!("{}: not a zip archive: {e}", fmu.display()))?;
    for i in 0..z.len() {
        let mut e = z.by_index(i).map_err(|e| e.to_string())?;
        let Some(rel) = e.enclosed_name() else {
            continue;
        };
        let dest = into.join(rel);
        if e.is_dir() {
            std::fs::create_dir_all(&dest).map_err(|e| e.to_string())?;
            continue;
        }
        if let Some(p) = dest.parent() {
            std::fs::create_dir_all(p).map_err(|e| e.to_string())?;
        }
        let mut buf = Vec::new();
        e.read_to_end(&mut buf).map_err(|e| e.to_string())?;
        std::fs::write(&dest, buf).map_err(|e| format!("{}: {e}", dest.display()))?;
    }
    Ok(())
}

impl Fmu {
    /// Unzip `fmu` below `work` and load it.
    pub fn load(fmu: &Path, work: &Path) -> Result<Rc<Fmu>, String> {
        let stem = fmu.file_stem().and_then(|s| s.to_str()).unwrap_or("fmu");
        let dir = work.join(stem);
        let _ = std::fs::remove_dir_all(&dir);
        unzip(fmu, &dir)?;
        let xml =
            std::fs::read_to_string(dir.join("modelDescription.xml")).map_err(|e| e.to_string())?;
        let md = model_description::parse(&xml).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let mut vars = HashMap::new();
        for v in &md.model_variables.variables {
            let r = if v.real.is_some() {
                VarRef::Real(v.value_reference)
            } else if v.integer.is_some() {
                VarRef::Integer(v.value_reference)
            } else {
                VarRef::Boolean(v.value_reference)
            };
            vars.insert(v.name.clone(), r);
        }
        let id = &md.co_simulation.model_identifier;
        let (folder, ext) = platform();
        let so = dir
            .join("binaries")
            .join(folder)
            .join(format!("{id}.{ext}"));
        if !so.exists() {
            return Err(format!(
                "{}: no binary for this platform (binaries/{folder}/{id}.{ext})",
                fmu.display()
            ));
        }
        // SAFETY: loading an FMU's library is what an importer does; its symbols are
        // the FMI 2.0 functions with the standard signatures.
        unsafe {
            let lib = libloading::Library::new(&so).map_err(|e| {
                let hint = if md.co_simulation.needs_execution_tool {
                    " (the FMU declares needsExecutionTool: it needs its tool in this process, e.g. a \
                     PythonFMU needs a Python host: run it from FMPy or the smafmu Python package, or \
                     preload libpython with LD_PRELOAD and put pythonfmu on PYTHONPATH)"
                } else {
                    ""
                };
                format!("{}: {e}{hint}", so.display())
            })?;
            macro_rules! sym {
                ($n:literal) => {
                    *lib.get(concat!($n, "\0").as_bytes())
                        .map_err(|e| format!("{}: {e}", $n))?
                };
            }
            let api = Api {
                instantiate: sym!("fmi2Instantiate"),
                free: sym!("fmi2FreeInstance"),
                setup: sym!("fmi2SetupExperiment"),
                enter_init: sym!("fmi2EnterInitializationMode"),
                exit_init: sym!("fmi2ExitInitializationMode"),
                terminate: sym!("fmi2Terminate"),
                reset: sym!("fmi2Reset"),
                get_real: sym!("fmi2GetReal"),
                set_real: sym!("fmi2SetReal"),
                get_integer: sym!("fmi2GetInteger"),
                set_integer: sym!("fmi2SetInteger"),
                get_boolean: sym!("fmi2GetBoolean"),
                set_boolean: sym!("fmi2SetBoolean"),
                do_step: sym!("fmi2DoStep"),
                get_real_status: sym!("fmi2GetRealStatus"),
            };
            Ok(Rc::new(Fmu {
                md,
                dir,
                vars,
                api,
                _lib: lib,
            }))
        }
    }

    pub fn var(&self, name: &str) -> Result<VarRef, String> {
        self.vars
            .get(name)
            .copied()
            .ok_or_else(|| format!("{} has no variable {name}", self.md.model_name))
    }

    pub fn boolean(&self, name: &str) -> Result<u32, String> {
        match self.var(name)? {
            VarRef::Boolean(vr) => Ok(vr),
            _ => Err(format!("{name} is not a Boolean")),
        }
    }

    pub fn real(&self, name: &str) -> Result<u32, String> {
        match self.var(name)? {
            VarRef::Real(vr) => Ok(vr),
            _ => Err(format!("{name} is not a Real")),
        }
    }

    pub fn guid(&self) -> &str {
        &self.md.guid
    }
}

/// One FMU instance.
pub struct Slave {
    pub fmu: Rc<Fmu>,
    pub name: String,
    c: Component,
    _callbacks: Box<CallbackFunctions>,
    log: Box<RefCell<MessageLog>>,
}

pub fn status_name(status: c_int) -> &'static str {
    use fmi2::types::Status;
    [
        Status::Ok,
        Status::Warning,
        Status::Discard,
        Status::Error,
        Status::Fatal,
        Status::Pending,
    ]
    .into_iter()
    .find(|s| *s as c_int == status)
    .map_or("an unknown status", Status::name)
}

impl Slave {
    pub fn new(fmu: &Rc<Fmu>, name: &str) -> Result<Slave, String> {
        let log = Box::new(RefCell::new(MessageLog::default()));
        let cb = Box::new(callbacks(
            &*log as *const RefCell<MessageLog> as *mut c_void,
        ));
        let cname = CString::new(name).map_err(|e| e.to_string())?;
        let guid = CString::new(fmu.guid()).map_err(|e| e.to_string())?;
        let dir = std::path::absolute(&fmu.dir).unwrap_or_else(|_| fmu.dir.clone());
        let uri = CString::new(file_uri(&dir.join("resources"))).map_err(|e| e.to_string())?;
        // SAFETY: all pointers are valid C strings / the callbacks outlive the instance.
        let c = unsafe {
            (fmu.api.instantiate)(
                cname.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                uri.as_ptr(),
                &*cb,
                0,
                0,
            )
        };
        if c.is_null() {
            let why = log.borrow().last_at_least(2).unwrap_or("").to_owned();
            return Err(format!(
                "{name}: fmi2Instantiate of {} failed {why}",
                fmu.md.model_name
            ));
        }
        Ok(Slave {
            fmu: fmu.clone(),
            name: name.to_owned(),
            c,
            _callbacks: cb,
            log,
        })
    }

    /// What this instance logged so far.
    pub fn messages(&self) -> std::cell::Ref<'_, MessageLog> {
        self.log.borrow()
    }

    /// Take the recorded warnings (status 1), oldest first.
    pub fn take_warnings(&self) -> Vec<String> {
        let mut l = self.log.borrow_mut();
        let (w, rest): (Vec<_>, Vec<_>) = l.entries.drain(..).partition(|e| e.0 == 1);
        l.entries = rest;
        w.into_iter().map(|e| e.2).collect()
    }

    /// fmi2OK and fmi2Warning pass; a failure names the instance, the call and the FMU's
    /// own last message. `what` is only formatted on failure.
    fn check_with(&self, status: c_int, what: impl FnOnce() -> String) -> Result<(), String> {
        if status <= 1 {
            return Ok(());
        }
        let why = self
            .log
            .borrow()
            .last_at_least(2)
            .map(|m| format!(": {m}"))
            .unwrap_or_default();
        Err(format!(
            "{}: {} returned {}{why}",
            self.name,
            what(),
            status_name(status)
        ))
    }

    fn check(&self, what: &str, status: c_int) -> Result<(), String> {
        self.check_with(status, || what.to_owned())
    }

    pub fn setup(&mut self, start: f64) -> Result<(), String> {
        let st = unsafe { (self.fmu.api.setup)(self.c, 0, 0.0, start, 0, 0.0) };
        self.check("fmi2SetupExperiment", st)
    }
    pub fn enter_init(&mut self) -> Result<(), String> {
        let st = unsafe { (self.fmu.api.enter_init)(self.c) };
        self.check("fmi2EnterInitializationMode", st)
    }
    pub fn exit_init(&mut self) -> Result<(), String> {
        let st = unsafe { (self.fmu.api.exit_init)(self.c) };
        self.check("fmi2ExitInitializationMode", st)
    }
    pub fn terminate(&mut self) -> Result<(), String> {
        let st = unsafe { (self.fmu.api.terminate)(self.c) };
        self.check("fmi2Terminate", st)
    }
    pub fn reset(&mut self) -> Result<(), String> {
        let st = unsafe { (self.fmu.api.reset)(self.c) };
        self.check("fmi2Reset", st)
    }

    /// Set a parameter or input by name; integers and booleans take the rounded value.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), String> {
        // SAFETY: one-element arrays on the stack.
        let st = unsafe {
            match self.fmu.var(name)? {
                VarRef::Real(vr) => (self.fmu.api.set_real)(self.c, &vr, 1, &value),
                VarRef::Integer(vr) => {
                    (self.fmu.api.set_integer)(self.c, &vr, 1, &(value.round() as c_int))
                }
                VarRef::Boolean(vr) => {
                    (self.fmu.api.set_boolean)(self.c, &vr, 1, &((value != 0.0) as c_int))
                }
            }
        };
        self.check_with(st, || format!("setting {name} = {value}"))
    }

    pub fn get(&self, name: &str) -> Result<f64, String> {
        let mut out = 0.0;
        let mut i: c_int = 0;
        // SAFETY: one-element out-parameters on the stack.
        let st = unsafe {
            match self.fmu.var(name)? {
                VarRef::Real(vr) => (self.fmu.api.get_real)(self.c, &vr, 1, &mut out),
                VarRef::Integer(vr) => {
                    let s = (self.fmu.api.get_integer)(self.c, &vr, 1, &mut i);
                    out = i as f64;
                    s
                }
                VarRef::Boolean(vr) => {
                    let s = (self.fmu.api.get_boolean)(self.c, &vr, 1, &mut i);
                    out = i as f64;
                    s
                }
            }
        };
        self.check_with(st, || format!("getting {name}"))?;
        Ok(out)
    }

    /// Hot-path access by value reference (resolved once by name with `Fmu::real`).
    #[inline]
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        debug_assert_eq!(vrs.len(), values.len());
        let st =
            unsafe { (self.fmu.api.set_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetReal", st)
    }
    #[inline]
    pub fn get_reals(&self, vrs: &[u32], out: &mut [f64]) -> Result<(), String> {
        debug_assert_eq!(vrs.len(), out.len());
        let st =
            unsafe { (self.fmu.api.get_real)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetReal", st)
    }
    #[inline]
    pub fn set_integers(&mut self, vrs: &[u32], values: &[c_int]) -> Result<(), String> {
        let st =
            unsafe { (self.fmu.api.set_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetInteger", st)
    }
    #[inline]
    pub fn get_integers(&self, vrs: &[u32], out: &mut [c_int]) -> Result<(), String> {
        let st = unsafe {
            (self.fmu.api.get_integer)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetInteger", st)
    }
    /// Booleans as fmi2Boolean (0 or 1).
    #[inline]
    pub fn set_booleans(&mut self, vrs: &[u32], values: &[c_int]) -> Result<(), String> {
        let st =
            unsafe { (self.fmu.api.set_boolean)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetBoolean", st)
    }
    #[inline]
    pub fn get_booleans(&self, vrs: &[u32], out: &mut [c_int]) -> Result<(), String> {
        let st = unsafe {
            (self.fmu.api.get_boolean)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetBoolean", st)
    }
    /// fmi2LastSuccessfulTime.
    pub fn last_successful_time(&self) -> Result<f64, String> {
        let mut t = 0.0;
        let st = unsafe { (self.fmu.api.get_real_status)(self.c, 2, &mut t) };
        self.check("fmi2GetRealStatus", st)?;
        Ok(t)
    }
    #[inline]
    pub fn get_bool(&self, vr: u32) -> Result<bool, String> {
        let mut v: c_int = 0;
        let st = unsafe { (self.fmu.api.get_boolean)(self.c, &vr, 1, &mut v) };
        self.check("fmi2GetBoolean", st)?;
        Ok(v != 0)
    }
    /// fmi2DoStep; Ok(true) when the FMU answered fmi2Warning.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<bool, String> {
        let st = unsafe { (self.fmu.api.do_step)(self.c, t, h, 1) };
        self.check_with(st, || format!("fmi2DoStep(t = {t}, h = {h})"))?;
        Ok(st == 1)
    }
}

impl Drop for Slave {
    fn drop(&mut self) {
        // SAFETY: c came from fmi2Instantiate of this library and is freed once.
        unsafe { (self.fmu.api.free)(self.c) }
    }
}

#[cfg(test)]
mod tests {
    use super::file_uri;
    use std::path::Path;

    #[test]
    fn file_uris_are_rfc_8089() {
        assert_eq!(
            file_uri(Path::new("/tmp/a/resources")),
            "file:///tmp/a/resources"
        );
        assert_eq!(
            file_uri(Path::new("/tmp/dir with space %41 #1/resources")),
            "file:///tmp/dir%20with%20space%20%2541%20%231/resources"
        );
        // Windows paths, as strings (backslashes are plain characters on Unix)
        assert_eq!(
            file_uri(Path::new("C:\\Users\\a b\\resources")),
            "file:///C:/Users/a%20b/resources"
        );
        assert_eq!(
            file_uri(Path::new("\\\\?\\D:\\x\\resources")),
            "file:///D:/x/resources"
        );
        assert_eq!(file_uri(Path::new("/t/\u{e9}")), "file:///t/%C3%A9");
    }
}
