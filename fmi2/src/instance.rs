//! One FMU instance: the FMI 2.0 Co-Simulation state machine around a [`Model`],
//! value access through the variable table, the drift-free clock, logging and FMU
//! states. Everything here is safe Rust; the raw-pointer handling is in `abi.rs`.

use std::ffi::{c_int, CString};
use std::fmt::Write as _;

use model_description::{Causality, VarType, Variability};

use crate::model::{Access, Events, Model, Var};
use crate::state::{self, Snapshot};
use crate::types::{CallbackFunctions, ComponentEnvironment, LoggerFn, Status};

/// The instance states of FMI 2.0 §4.2.4 that a synchronous CS slave can be in.
/// (stepInProgress never occurs: fmi2DoStep never returns fmi2Pending.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Phase {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    StepFailed = 1 << 3,
    StepCanceled = 1 << 4,
    Terminated = 1 << 5,
    Error = 1 << 6,
    Fatal = 1 << 7,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Instantiated => "instantiated",
            Phase::InitializationMode => "initializationMode",
            Phase::StepComplete => "stepComplete",
            Phase::StepFailed => "stepFailed",
            Phase::StepCanceled => "stepCanceled",
            Phase::Terminated => "terminated",
            Phase::Error => "error",
            Phase::Fatal => "fatal",
        }
    }
    pub fn from_bits(b: u32) -> Option<Phase> {
        [
            Phase::Instantiated,
            Phase::InitializationMode,
            Phase::StepComplete,
            Phase::StepFailed,
            Phase::StepCanceled,
            Phase::Terminated,
            Phase::Error,
            Phase::Fatal,
        ]
        .into_iter()
        .find(|p| *p as u32 == b)
    }
}

/// Bit masks of the states each function may be called in (FMI 2.0 CS state machine;
/// the same table as the standard's Reference FMUs).
pub mod mask {
    use super::Phase::*;
    pub const NONE: u32 = 0;
    pub const ANY_BUT_FATAL: u32 = Instantiated as u32
        | InitializationMode as u32
        | StepComplete as u32
        | StepFailed as u32
        | StepCanceled as u32
        | Terminated as u32
        | Error as u32;
    pub const FREE_RESET: u32 = ANY_BUT_FATAL;
    pub const SETUP_EXPERIMENT: u32 = Instantiated as u32;
    pub const ENTER_INIT: u32 = Instantiated as u32;
    pub const EXIT_INIT: u32 = InitializationMode as u32;
    pub const TERMINATE: u32 = StepComplete as u32 | StepFailed as u32;
    pub const GET: u32 = InitializationMode as u32
        | StepComplete as u32
        | StepFailed as u32
        | StepCanceled as u32
        | Terminated as u32
        | Error as u32;
    pub const SET: u32 = Instantiated as u32 | InitializationMode as u32 | StepComplete as u32;
    /// fmi2GetFMUstate needs a non-erroneous state (FMI 2.0 §2.1.3).
    pub const GET_FMU_STATE: u32 = ANY_BUT_FATAL & !(Error as u32);
    pub const FMU_STATE: u32 = ANY_BUT_FATAL;
    pub const SET_INPUT_DERIVATIVES: u32 = SET;
    pub const GET_OUTPUT_DERIVATIVES: u32 = StepComplete as u32
        | StepFailed as u32
        | StepCanceled as u32
        | Terminated as u32
        | Error as u32;
    pub const DO_STEP: u32 = StepComplete as u32;
    /// Only in stepInProgress, which a synchronous slave never enters.
    pub const CANCEL_STEP: u32 = NONE;
    pub const GET_STATUS: u32 = StepComplete as u32 | StepFailed as u32 | Terminated as u32;
}

/// Log categories, declared in every modelDescription from this list.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Model events: phase-branch switches and slack/taut changes, saturation changes",
    ),
    (
        "logStatusWarning",
        "Messages with status fmi2Warning (always delivered)",
    ),
    (
        "logStatusDiscard",
        "Messages with status fmi2Discard (always delivered)",
    ),
    (
        "logStatusError",
        "Messages with status fmi2Error (always delivered)",
    ),
    (
        "logStatusFatal",
        "Messages with status fmi2Fatal (always delivered)",
    ),
    ("logAll", "All of the above"),
];
pub const CAT_EVENTS: usize = 0;
const CAT_ALL: usize = 5;

fn category_of(status: Status) -> usize {
    match status {
        Status::Warning => 1,
        Status::Discard => 2,
        Status::Error => 3,
        Status::Fatal => 4,
        _ => CAT_ALL,
    }
}

pub struct Logger {
    callback: Option<LoggerFn>,
    env: ComponentEnvironment,
    name: CString,
    on: bool,
    categories: u32,
}

impl Logger {
    pub fn new(callbacks: Option<&CallbackFunctions>, name: &str, on: bool) -> Self {
        Logger {
            callback: callbacks.and_then(|c| c.logger),
            env: callbacks
                .map(|c| c.component_environment)
                .unwrap_or(std::ptr::null_mut()),
            name: to_cstring(name),
            on,
            categories: if on { u32::MAX } else { 0 },
        }
    }

    pub fn enabled(&self, category: usize) -> bool {
        self.callback.is_some()
            && self.on
            && (self.categories & (1 << category) != 0 || self.categories & (1 << CAT_ALL) != 0)
    }

    /// Warnings, discards, errors and fatals are always delivered: they tell the user
    /// what went wrong. Model events (fmi2OK) only when their category is enabled.
    /// `%` is escaped because the host treats the message as a printf format.
    pub fn log(&self, status: Status, category: usize, message: &str) {
        let Some(cb) = self.callback else { return };
        if status < Status::Warning && !self.enabled(category) {
            return;
        }
        let msg = to_cstring(&message.replace('%', "%%"));
        let cat = to_cstring(LOG_CATEGORIES[category].0);
        // SAFETY: the host gave us this callback; all strings are valid NUL-terminated.
        unsafe {
            cb(
                self.env,
                self.name.as_ptr(),
                status as c_int,
                cat.as_ptr(),
                msg.as_ptr(),
            )
        };
    }

    /// Log with the category that belongs to the status.
    pub fn status(&self, status: Status, message: &str) {
        self.log(status, category_of(status), message)
    }

    pub fn set(&mut self, on: bool, names: &[&str]) -> Result<(), String> {
        let mut bits = 0u32;
        for n in names {
            match LOG_CATEGORIES.iter().position(|(c, _)| c == n) {
                Some(i) => bits |= 1 << i,
                None => {
                    let known: Vec<&str> = LOG_CATEGORIES.iter().map(|c| c.0).collect();
                    return Err(format!(
                        "unknown log category \"{n}\" (declared: {})",
                        known.join(", ")
                    ));
                }
            }
        }
        self.on = on;
        self.categories = if names.is_empty() { u32::MAX } else { bits };
        Ok(())
    }
}

pub fn to_cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).expect("NULs were replaced")
}

/// The communication clock. Time is always `anchor + k * h` from a counted step
/// index, never a running sum, so 720 000 steps of 5 ms end at exactly 3600 s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clock {
    pub anchor: f64,
    pub h: f64,
    pub k: u64,
}

/// Relative tolerance for "the same step size as before" and for matching the
/// master's currentCommunicationPoint: FMPy passes `(k+1)·h − k·h`, which differs
/// from h in the 15th digit.
pub const STEP_RTOL: f64 = 1e-9;

impl Clock {
    pub fn at(t0: f64) -> Self {
        Clock {
            anchor: t0,
            h: 0.0,
            k: 0,
        }
    }
    pub fn time(&self) -> f64 {
        if self.k == 0 {
            self.anchor
        } else {
            self.anchor + self.k as f64 * self.h
        }
    }
    /// The step size to integrate with: the anchored h when the master's h equals it
    /// within STEP_RTOL (so rounding in the master cannot change the results), else a
    /// new anchor at the current time.
    pub fn step_size(&mut self, h: f64) -> f64 {
        if self.k > 0 && (h - self.h).abs() <= STEP_RTOL * self.h {
            return self.h;
        }
        *self = Clock {
            anchor: self.time(),
            h,
            k: 0,
        };
        h
    }
}

pub const INSTANCE_MAGIC: u64 = 0x534d_4146_4d55_4932; // "SMAFMUI2"

pub struct Instance<M: Model> {
    pub(crate) magic: u64,
    pub(crate) phase: Phase,
    pub(crate) model: M,
    pub(crate) clock: Clock,
    pub(crate) start_time: f64,
    pub(crate) last_successful_time: f64,
    pub(crate) init_dirty: bool,
    pub(crate) log: Logger,
    events: Events,
    /// value reference -> index into the variable table (u32::MAX: none).
    vr_index: Vec<u32>,
    /// FMU states handed out by this instance; a pointer not in here is refused.
    pub(crate) states: Vec<*mut Snapshot<M>>,
    pub(crate) guid: &'static str,
}

// SAFETY: the raw pointers are owned FMU states (boxed snapshots) and the host's
// environment pointer, which FMI lets the host use from any one thread at a time.
unsafe impl<M: Model> Send for Instance<M> {}

/// The start values of the variable table, applied to `M::default()`.
pub fn start_model<M: Model>() -> M {
    let mut m = M::default();
    for v in M::variables() {
        let Some(start) = v.meta.start else { continue };
        match v.access {
            Access::Real(_, Some(set)) => set(&mut m, start),
            Access::Integer(_, Some(set)) => set(&mut m, start as i32),
            Access::Boolean(_, Some(set)) => set(&mut m, start != 0.0),
            _ => {}
        }
    }
    m
}

fn build_vr_index<M: Model>() -> Vec<u32> {
    let vars = M::variables();
    let max = vars.iter().map(|v| v.meta.vr).max().unwrap_or(0) as usize;
    let mut idx = vec![u32::MAX; max + 1];
    for (i, v) in vars.iter().enumerate() {
        idx[v.meta.vr as usize] = i as u32;
    }
    idx
}

fn type_name(t: VarType) -> &'static str {
    match t {
        VarType::Real => "Real",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean",
    }
}

/// A value passed to fmi2SetXXX, before it is applied.
#[derive(Clone, Copy)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

impl Value {
    fn ty(self) -> VarType {
        match self {
            Value::Real(_) => VarType::Real,
            Value::Integer(_) => VarType::Integer,
            Value::Boolean(_) => VarType::Boolean,
        }
    }
}

impl<M: Model> Instance<M> {
    pub fn new(
        name: &str,
        callbacks: Option<&CallbackFunctions>,
        logging_on: bool,
        guid: &'static str,
    ) -> Self {
        Instance {
            magic: INSTANCE_MAGIC,
            phase: Phase::Instantiated,
            model: start_model::<M>(),
            clock: Clock::at(0.0),
            start_time: 0.0,
            last_successful_time: 0.0,
            init_dirty: true,
            log: Logger::new(callbacks, name, logging_on),
            events: Events::new(),
            vr_index: build_vr_index::<M>(),
            states: Vec::new(),
            guid,
        }
    }

    pub fn error(&self, msg: &str) -> Status {
        self.log.status(Status::Error, msg);
        Status::Error
    }

    pub fn model(&self) -> &M {
        &self.model
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn time(&self) -> f64 {
        self.clock.time()
    }

    fn var(&self, vr: u32, fname: &str) -> Result<&'static Var<M>, String> {
        match self.vr_index.get(vr as usize) {
            Some(&i) if i != u32::MAX => Ok(&M::variables()[i as usize]),
            _ => Err(format!("{fname}: unknown value reference {vr}")),
        }
    }

    fn refresh_init(&mut self) {
        if self.phase == Phase::InitializationMode && self.init_dirty {
            // values are reported as computed; a failure is reported when initialization ends
            let _ = self.model.initialize();
            self.init_dirty = false;
        }
    }

    pub fn get(&mut self, vr: u32, want: VarType, fname: &str) -> Result<Value, String> {
        let var = self.var(vr, fname)?;
        if var.meta.ty != want {
            return Err(format!(
                "{fname}: value reference {vr} ({}) is {}, not {}",
                var.meta.name,
                type_name(var.meta.ty),
                type_name(want)
            ));
        }
        self.refresh_init();
        Ok(match var.access {
            Access::Real(g, _) => Value::Real(g(&self.model)),
            Access::Integer(g, _) => Value::Integer(g(&self.model)),
            Access::Boolean(g, _) => Value::Boolean(g(&self.model)),
        })
    }

    /// Check one fmi2SetXXX value against the table and the state machine.
    fn check_set(&self, var: &Var<M>, value: Value, fname: &str) -> Result<(), String> {
        let m = &var.meta;
        // Formatted only on refusal: a master sets inputs every step, and that path must not allocate.
        let who = || format!("{fname}: {} (vr {})", m.name, m.vr);
        if m.ty != value.ty() {
            return Err(format!(
                "{} is {}, not {}",
                who(),
                type_name(m.ty),
                type_name(value.ty())
            ));
        }
        if !m.is_settable() {
            return Err(format!(
                "{} is a {} and cannot be set",
                who(),
                m.causality.as_str()
            ));
        }
        if m.causality == Causality::Parameter
            && m.variability == Variability::Fixed
            && !matches!(self.phase, Phase::Instantiated | Phase::InitializationMode)
        {
            return Err(format!(
                "{} is a fixed parameter and can only be set before initialization ends",
                who()
            ));
        }
        let x = match value {
            Value::Real(x) => x,
            Value::Integer(i) => i as f64,
            Value::Boolean(_) => return Ok(()),
        };
        if !x.is_finite() {
            return Err(format!("{} = {x}: value must be finite", who()));
        }
        if let Some(lo) = m.min {
            if x < lo {
                return Err(format!("{} = {x} is below its minimum {lo}", who()));
            }
        }
        if let Some(hi) = m.max {
            if x > hi {
                return Err(format!("{} = {x} is above its maximum {hi}", who()));
            }
        }
        Ok(())
    }

    /// fmi2SetXXX: all values are checked before any is applied; a tunable change in
    /// step mode is validated as a whole and rolled back if refused.
    pub fn set(&mut self, vrs: &[u32], value: impl Fn(usize) -> Value, fname: &str) -> Status {
        let mut tunable = false;
        for (i, &vr) in vrs.iter().enumerate() {
            let var = match self.var(vr, fname) {
                Ok(v) => v,
                Err(e) => return self.error(&e),
            };
            if let Err(e) = self.check_set(var, value(i), fname) {
                return self.error(&e);
            }
            tunable |= var.meta.causality == Causality::Parameter;
        }
        let in_step = self.phase == Phase::StepComplete;
        let backup = (in_step && tunable).then(|| self.model.clone());
        for (i, &vr) in vrs.iter().enumerate() {
            let var = self.var(vr, fname).expect("checked above");
            match (&var.access, value(i)) {
                (Access::Real(_, Some(s)), Value::Real(x)) => s(&mut self.model, x),
                (Access::Integer(_, Some(s)), Value::Integer(x)) => s(&mut self.model, x),
                (Access::Boolean(_, Some(s)), Value::Boolean(x)) => s(&mut self.model, x),
                _ => return self.error(&format!("{fname}: {} has no setter", var.meta.name)),
            }
        }
        if let Some(backup) = backup {
            if let Err(e) = self.model.validate() {
                self.model = backup;
                return self.error(&format!("{fname}: tunable change refused: {e}"));
            }
            self.model.tunables_changed();
        } else if !in_step {
            self.init_dirty = true;
        }
        Status::Ok
    }

    pub fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> Status {
        if !start.is_finite() {
            return self.error(&format!(
                "fmi2SetupExperiment: startTime = {start} must be finite"
            ));
        }
        if let Some(stop) = stop {
            if stop.is_nan() || stop < start {
                return self.error(&format!(
                    "fmi2SetupExperiment: stopTime = {stop} is before startTime = {start}"
                ));
            }
        }
        if let Some(tol) = tolerance {
            if tol.is_nan() || tol < 0.0 {
                return self.error(&format!(
                    "fmi2SetupExperiment: tolerance = {tol} must be >= 0"
                ));
            }
        }
        self.start_time = start;
        self.clock = Clock::at(start);
        self.last_successful_time = start;
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        self.phase = Phase::InitializationMode;
        self.init_dirty = true;
        Status::Ok
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        if let Err(e) = self.model.validate() {
            return self.error(&format!(
                "fmi2ExitInitializationMode: invalid parameters: {e}"
            ));
        }
        let before = self.model.clone();
        if let Err(e) = self.model.initialize() {
            self.model = before;
            return self.error(&format!("fmi2ExitInitializationMode: {e}"));
        }
        self.init_dirty = false;
        self.phase = Phase::StepComplete;
        match self.model.warning() {
            Some(w) => {
                self.log
                    .status(Status::Warning, &format!("fmi2ExitInitializationMode: {w}"));
                Status::Warning
            }
            None => Status::Ok,
        }
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        if !h.is_finite() || h <= 0.0 {
            return self.error(&format!(
                "fmi2DoStep: communicationStepSize = {h} must be finite and > 0"
            ));
        }
        let now = self.clock.time();
        if !t.is_finite() || (t - now).abs() > STEP_RTOL * now.abs().max(h) {
            return self.error(&format!(
                "fmi2DoStep: currentCommunicationPoint = {t:?} does not match the instance time {now:?} \
                 (relative tolerance {STEP_RTOL:e})"
            ));
        }
        let mut clock = self.clock;
        let h_eff = clock.step_size(h);
        if let Err(e) = self.model.check_step_size(h_eff) {
            return self.error(&format!("fmi2DoStep: communicationStepSize = {h}: {e}"));
        }
        self.events.set_enabled(self.log.enabled(CAT_EVENTS));
        let backup = self.model.clone();
        if let Err(e) = self.model.do_step(now, h_eff, &mut self.events) {
            self.model = backup;
            return self.error(&format!(
                "fmi2DoStep at t = {now}: {e}; the state before the step is kept"
            ));
        }
        clock.k += 1;
        self.clock = clock;
        self.last_successful_time = clock.time();
        if self.events.enabled() {
            self.flush_events();
        }
        Status::Ok
    }

    fn flush_events(&mut self) {
        let (events, dropped) = self.events.drain();
        let mut text = String::new();
        for (t, what, v) in events {
            text.clear();
            let _ = write!(text, "t = {t:.6} s: {what} ({v})");
            self.log.log(Status::Ok, CAT_EVENTS, &text);
        }
        if dropped > 0 {
            self.log.log(
                Status::Ok,
                CAT_EVENTS,
                &format!("{dropped} more events in this step not shown"),
            );
        }
    }

    pub fn terminate(&mut self) -> Status {
        self.phase = Phase::Terminated;
        Status::Ok
    }

    /// Back to the state right after fmi2Instantiate; FMU states and logging survive.
    pub fn reset(&mut self) -> Status {
        self.model = start_model::<M>();
        self.phase = Phase::Instantiated;
        self.clock = Clock::at(0.0);
        self.start_time = 0.0;
        self.last_successful_time = 0.0;
        self.init_dirty = true;
        Status::Ok
    }

    pub fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            phase: self.phase,
            model: self.model.clone(),
            clock: self.clock,
            start_time: self.start_time,
            last_successful_time: self.last_successful_time,
        }
    }

    pub fn restore(&mut self, s: &Snapshot<M>) {
        self.phase = s.phase;
        self.model = s.model.clone();
        self.clock = s.clock;
        self.start_time = s.start_time;
        self.last_successful_time = s.last_successful_time;
        self.init_dirty = true;
    }

    pub fn serialize(&self, s: &Snapshot<M>) -> Vec<u8> {
        state::serialize(self.guid, s)
    }

    pub fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot<M>, String> {
        state::deserialize(self.guid, bytes)
    }

    pub fn owns(&self, p: *mut Snapshot<M>) -> bool {
        !p.is_null() && self.states.contains(&p)
    }
}

impl<M: Model> Drop for Instance<M> {
    fn drop(&mut self) {
        for p in self.states.drain(..) {
            // SAFETY: every pointer in `states` came from Box::into_raw and is owned here.
            drop(unsafe { Box::from_raw(p) });
        }
        self.magic = 0;
    }
}
