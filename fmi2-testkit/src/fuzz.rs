//! Call-sequence fuzzing of an FMU's real exported functions.
//!
//! proptest generates random sequences of FMI calls with random arguments; every call
//! goes through the C entry points of [`Api`]. An oracle written from the FMI 2.0
//! Co-Simulation state machine (independent of `fmi2::phase::mask`) predicts, for each
//! call, which statuses are acceptable; the run fails on any other status or on
//! fmi2Fatal.
//!
//! The oracle is exact wherever the standard is. Values come in two kinds: *tame* ones
//! (each FMU's target lists ranges that keep its parameter set valid and its numbers
//! finite) and *wild* ones (NaN, infinities, 1e308, and arbitrary finite values). While
//! only tame values were set since the last reset, a valid step must succeed (fmi2OK, or
//! fmi2Warning for a model warning), a valid tunable change must be accepted and
//! initialization must end with fmi2OK. Once a wild value was accepted, the model may
//! legitimately refuse its parameter set or fail a step, and the oracle allows fmi2Error
//! there.
//!
//! Crashes are counted, not assumed away: the test re-runs its own binary as child
//! processes, each fuzzing for a slice of the time budget, and counts the children that
//! die from a signal.
//!
//! Model Exchange: an FMU that provides it (`Target::me`) is also fuzzed as an instance
//! created with fmuType = fmi2ModelExchange, against the FMI 2.0 ME state machine
//! (§3.2.3: instantiated, initializationMode, eventMode, continuousTimeMode, terminated,
//! error): every ME function with good and bad arguments, the common functions, and the
//! Co-Simulation functions, which an ME instance must refuse with fmi2Error. The CS and
//! ME instances share the time budget (half each). Where this FMU is more permissive
//! than the FMI 2.0 table, the oracle accepts both answers and counts the permissive one
//! as a deviation (see `Deviation`).

use std::collections::BTreeMap;
use std::ffi::{c_char, c_int, c_void, CString};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

use model_description::{Causality, VarMeta, VarType, Variability};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::Api;
use fmi2::types::{
    CallbackFunctions, EventInfoC, FmuStatePtr, LoggerFn, FMI2_CO_SIMULATION, FMI2_MODEL_EXCHANGE,
};

const OK: c_int = 0;
const WARNING: c_int = 1;
const ERROR: c_int = 3;
const FATAL: c_int = 4;

static LOG_LINES: AtomicUsize = AtomicUsize::new(0);

unsafe extern "C" fn count_logger(
    _: *mut c_void,
    _: *const c_char,
    _: c_int,
    _: *const c_char,
    m: *const c_char,
) {
    assert!(!m.is_null());
    LOG_LINES.fetch_add(1, Ordering::Relaxed);
    // copied into a fixed buffer: this host must not allocate, or the allocation tests
    // would count the host's allocations as the FMU's
    if let Ok(mut last) = LAST_MESSAGE.lock() {
        let bytes = std::ffi::CStr::from_ptr(m).to_bytes();
        let n = bytes.len().min(last.0.len());
        last.0[..n].copy_from_slice(&bytes[..n]);
        last.1 = n;
    }
}

/// The FMU's last log message (its first KiB), for the report of a disagreement.
static LAST_MESSAGE: std::sync::Mutex<([u8; 1024], usize)> = std::sync::Mutex::new(([0; 1024], 0));

fn last_message() -> String {
    LAST_MESSAGE
        .lock()
        .map(|m| String::from_utf8_lossy(&m.0[..m.1]).into_owned())
        .unwrap_or_default()
}

fn callbacks() -> CallbackFunctions {
    // SAFETY: the FMUs pass exactly the five fixed arguments (messages are pre-formatted).
    let l: LoggerFn =
        unsafe { std::mem::transmute::<*const (), LoggerFn>(count_logger as *const ()) };
    CallbackFunctions {
        logger: Some(l),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: ptr::null_mut(),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum St {
    Instantiated,
    Init,
    Step,
    Terminated,
    Error,
    /// Model Exchange only: eventMode and continuousTimeMode.
    Event,
    Cont,
}

impl St {
    fn name(self) -> &'static str {
        match self {
            St::Instantiated => "instantiated",
            St::Init => "initializationMode",
            St::Step => "stepComplete",
            St::Terminated => "terminated",
            St::Error => "error",
            St::Event => "eventMode",
            St::Cont => "continuousTimeMode",
        }
    }
}

/// The ME functions, each of which the ME lane must call in each ME state.
pub const ME_FUNCTIONS: [&str; 11] = [
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2GetDirectionalDerivative",
];
/// The states of the FMI 2.0 ME state machine the fuzzer reaches (fatal never is).
pub const ME_STATES: [&str; 6] = [
    "instantiated",
    "initializationMode",
    "eventMode",
    "continuousTimeMode",
    "terminated",
    "error",
];

/// The FMI function an operation calls (the first, for the few that call more).
fn op_fn(op: &Op) -> &'static str {
    match op {
        Op::Setup(_) => "fmi2SetupExperiment",
        Op::Enter => "fmi2EnterInitializationMode",
        Op::Exit => "fmi2ExitInitializationMode",
        Op::Step { .. } => "fmi2DoStep",
        Op::Terminate => "fmi2Terminate",
        Op::Reset => "fmi2Reset",
        Op::Recreate => "fmi2FreeInstance",
        Op::Set { .. } | Op::SetUnknown => "fmi2SetXXX",
        Op::Get { .. } => "fmi2GetReal",
        Op::GetState => "fmi2GetFMUstate",
        Op::SetState(_) => "fmi2SetFMUstate",
        Op::FreeState(_) => "fmi2FreeFMUstate",
        Op::RoundTrip { .. } | Op::ForeignState => "fmi2DeSerializeFMUstate",
        Op::Logging(_) => "fmi2SetDebugLogging",
        Op::Unsupported(_) | Op::CsCall(_) => "a function of the other interface",
        Op::RealStatus => "fmi2GetRealStatus",
        Op::SetTime { .. } => "fmi2SetTime",
        Op::SetStates { .. } => "fmi2SetContinuousStates",
        Op::MeGet { which, .. } => match which {
            0 => "fmi2GetDerivatives",
            1 => "fmi2GetEventIndicators",
            2 => "fmi2GetContinuousStates",
            _ => "fmi2GetNominalsOfContinuousStates",
        },
        Op::EnterEventMode => "fmi2EnterEventMode",
        Op::NewDiscreteStates { .. } => "fmi2NewDiscreteStates",
        Op::EnterContinuousTimeMode => "fmi2EnterContinuousTimeMode",
        Op::CompletedIntegratorStep { .. } => "fmi2CompletedIntegratorStep",
        Op::Directional { .. } => "fmi2GetDirectionalDerivative",
    }
}

/// Where this FMU answers fmi2OK and the FMI 2.0 table of §3.2.3 says the call is not
/// allowed (fmi2Error). The oracle accepts both; the permissive answers are counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Deviation {
    /// fmi2GetDerivatives / fmi2GetNominalsOfContinuousStates in initializationMode
    /// (phase.rs: GET_DERIVATIVES, GET_NOMINALS include it; the table does not).
    MeGetInInit,
    /// fmi2SetInteger / fmi2SetBoolean of a (discrete) input in continuousTimeMode
    /// (instance.rs lets every input be set there; the table allows only fmi2SetReal of
    /// continuous-time Real inputs).
    DiscreteInputInCont,
}

#[derive(Clone, Debug)]
pub enum Op {
    Setup(f64),
    Enter,
    Exit,
    Step {
        t_off: f64,
        h: f64,
    },
    Terminate,
    Reset,
    Recreate,
    Set {
        var: usize,
        value: f64,
        /// `value` is a fraction in [0, 1] of the variable's tame range.
        tame: bool,
    },
    SetUnknown,
    Get {
        vars: Vec<usize>,
        null: bool,
    },
    GetState,
    SetState(usize),
    FreeState(usize),
    RoundTrip {
        which: usize,
        corrupt: Option<(usize, u8)>,
        cut: Option<usize>,
    },
    Logging(usize),
    Unsupported(u8),
    RealStatus,
    // ---- Model Exchange (on a CS instance: all fmi2Error but the directional derivative) ----
    /// fmi2SetTime: 0 forward by `dt`, 1 the same time, 2 back but not before the last
    /// event or completed step (fraction `dt` of the way), 3 back before it, 4 NaN, 5 +inf,
    /// 6 -inf, 7 far ahead (1e9 s).
    SetTime {
        kind: u8,
        dt: f64,
    },
    /// fmi2SetContinuousStates: 0 the states as read, perturbed by `x`·1e-9 (tame), 1 one
    /// element too many, 2 NULL, 3 one element NaN, 4 wild values (`x`·10, 1e308), 5 nx = 0.
    SetStates {
        kind: u8,
        x: f64,
    },
    /// 0 fmi2GetDerivatives, 1 fmi2GetEventIndicators, 2 fmi2GetContinuousStates, 3
    /// fmi2GetNominalsOfContinuousStates; `len` 0 right, 1 one too many, 2 zero, 3 NULL.
    MeGet {
        which: u8,
        len: u8,
    },
    EnterEventMode,
    NewDiscreteStates {
        null: bool,
    },
    EnterContinuousTimeMode,
    CompletedIntegratorStep {
        null: bool,
    },
    /// fmi2GetDirectionalDerivative: 0 good, 1 an unknown that is none, 2 a known that is
    /// none (a parameter), 3 NULL arrays with lengths > 0, 4 a NaN seed, 5 empty.
    Directional {
        kind: u8,
        unknowns: Vec<usize>,
        knowns: Vec<usize>,
        seed: f64,
    },
    /// A Co-Simulation function on an ME instance (k in 0..9).
    CsCall(u8),
    /// A serialized state of an instance of the other interface: refused.
    ForeignState,
}

/// What the oracle needs to know about an FMU.
pub struct Target {
    pub name: &'static str,
    /// The name of the #[test] function that calls `fuzz_test`, to re-run it as a child.
    pub test_name: &'static str,
    pub api: Api,
    pub vars: Vec<VarMeta>,
    /// Step sizes the model accepts (all others must be refused).
    pub good_steps: Vec<f64>,
    /// Step sizes it must refuse besides h <= 0 and non-finite ones.
    pub bad_steps: Vec<f64>,
    /// Tame ranges [lo, hi] by variable name. Variables not listed: start ± 1 % for a
    /// Real, exactly the start value for an Integer or Boolean.
    pub tame: Vec<(&'static str, f64, f64)>,
    /// What the FMU's Model Exchange has (None: Co-Simulation only); `MeInfo::of`.
    pub me: Option<MeInfo>,
}

/// The Model Exchange shape of an FMU: its continuous states and event indicators, for
/// the array lengths the ME functions must check.
#[derive(Clone, Debug)]
pub struct MeInfo {
    /// Value references of the states and of their derivatives, in state order.
    pub states: Vec<u32>,
    pub derivatives: Vec<u32>,
    pub event_indicators: usize,
    /// fmi2GetDirectionalDerivative is provided.
    pub directional: bool,
    /// No continuous states: time events at t0 + k·Ts (fmi2NewDiscreteStates gives the next).
    pub sampled: bool,
}

impl MeInfo {
    /// The ME shape of model `M`, or None if it provides no Model Exchange.
    pub fn of<M: fmi2::Model>() -> Option<MeInfo> {
        M::MODEL_EXCHANGE.then(|| MeInfo {
            states: M::STATES.iter().map(|s| s.state).collect(),
            derivatives: M::STATES.iter().map(|s| s.derivative).collect(),
            event_indicators: M::EVENT_INDICATORS,
            directional: M::DIRECTIONAL,
            sampled: M::STATES.is_empty(),
        })
    }
}

impl Target {
    /// The tame range of variable `i`.
    fn tame_range(&self, i: usize) -> (f64, f64) {
        let v = &self.vars[i];
        if let Some(&(_, lo, hi)) = self.tame.iter().find(|t| t.0 == v.name) {
            return (lo, hi);
        }
        let s = v.start.unwrap_or(0.0);
        match v.ty {
            VarType::Real => {
                let (a, b) = (s * 0.99, s * 1.01);
                (a.min(b), a.max(b))
            }
            _ => (s, s),
        }
    }

    /// The tame value at fraction `u` of variable `i`'s range.
    fn tame_value(&self, i: usize, u: f64) -> f64 {
        let (lo, hi) = self.tame_range(i);
        let x = lo + u * (hi - lo);
        match self.vars[i].ty {
            VarType::Real => x.clamp(lo, hi),
            _ => x.round().clamp(lo, hi),
        }
    }
}

#[derive(Default, Debug)]
pub struct Counts {
    pub sequences: u64,
    pub calls: u64,
    pub by_status: BTreeMap<c_int, u64>,
    pub refused_as_expected: u64,
    /// Calls the oracle required to succeed (tame state, valid call) that did.
    pub required_ok: u64,
    pub fatal: u64,
    pub log_lines: u64,
    pub crashes: u64,
    pub batches: u64,
    /// Calls answered fmi2OK where the FMI 2.0 table says fmi2Error (`Deviation`).
    pub deviations: u64,
    /// Child processes killed because a call did not return (parent side only).
    pub hangs: u64,
    /// Calls by (function, state called in, status).
    pub cells: BTreeMap<(&'static str, &'static str, c_int), u64>,
}

impl Counts {
    fn merge(&mut self, o: &Counts) {
        self.sequences += o.sequences;
        self.calls += o.calls;
        for (k, v) in &o.by_status {
            *self.by_status.entry(*k).or_default() += v;
        }
        self.refused_as_expected += o.refused_as_expected;
        self.required_ok += o.required_ok;
        self.fatal += o.fatal;
        self.log_lines += o.log_lines;
        self.crashes += o.crashes;
        self.batches += o.batches;
        self.deviations += o.deviations;
        self.hangs += o.hangs;
        for (k, v) in &o.cells {
            *self.cells.entry(*k).or_default() += v;
        }
    }

    /// The (function, state) cells of the ME state machine never called, and the number of
    /// cells called and called with fmi2OK.
    fn me_coverage(&self) -> (Vec<String>, usize, usize) {
        let mut missing = Vec::new();
        for f in ME_FUNCTIONS {
            for st in ME_STATES {
                if !self.cells.keys().any(|&(g, s, _)| g == f && s == st) {
                    missing.push(format!("{f}@{st}"));
                }
            }
        }
        let called: std::collections::BTreeSet<_> =
            self.cells.keys().map(|(f, s, _)| (f, s)).collect();
        let ok = self.cells.keys().filter(|k| k.2 == OK).count();
        (missing, called.len(), ok)
    }

    /// `key value` lines (the child-to-parent format).
    fn to_lines(&self) -> String {
        let mut s = format!(
            "sequences {}\ncalls {}\nrefused_as_expected {}\nrequired_ok {}\nfatal {}\nlog_lines {}\ncrashes {}\nbatches {}\ndeviations {}\n",
            self.sequences, self.calls, self.refused_as_expected, self.required_ok, self.fatal,
            self.log_lines, self.crashes, self.batches, self.deviations
        );
        for (k, v) in &self.by_status {
            s.push_str(&format!("status{k} {v}\n"));
        }
        for ((f, st, status), v) in &self.cells {
            s.push_str(&format!("cell {f}@{st}@{status} {v}\n"));
        }
        s
    }

    fn from_lines(text: &str) -> Counts {
        let mut c = Counts::default();
        for line in text.lines() {
            if let Some(cell) = line.strip_prefix("cell ") {
                // "cell <function>@<state>@<status> <n>" (a function name may hold spaces)
                if let Some((key, n)) = cell.rsplit_once(' ') {
                    let mut it = key.split('@');
                    if let (Some(f), Some(st), Some(status)) = (it.next(), it.next(), it.next()) {
                        let n: u64 = n.parse().unwrap_or(0);
                        let status: c_int = status.parse().unwrap_or(-1);
                        // a few hundred names per child, kept for the parent's lifetime
                        let name = |x: &str| -> &'static str { Box::leak(x.into()) };
                        *c.cells.entry((name(f), name(st), status)).or_default() += n;
                    }
                }
                continue;
            }
            let Some((k, v)) = line.split_once(' ') else {
                continue;
            };
            let v: u64 = v.parse().unwrap_or(0);
            match k {
                "sequences" => c.sequences = v,
                "calls" => c.calls = v,
                "refused_as_expected" => c.refused_as_expected = v,
                "required_ok" => c.required_ok = v,
                "fatal" => c.fatal = v,
                "log_lines" => c.log_lines = v,
                "crashes" => c.crashes = v,
                "batches" => c.batches = v,
                "deviations" => c.deviations = v,
                k if k.starts_with("status") => {
                    if let Ok(st) = k[6..].parse() {
                        c.by_status.insert(st, v);
                    }
                }
                _ => {}
            }
        }
        c
    }
}

/// The call mix of one lane: a Co-Simulation lane mostly steps and calls an ME function
/// now and then (all refused); a Model Exchange lane rarely steps (refused) and mostly
/// calls the ME functions.
fn op_strategy(n_vars: usize, steps: Vec<f64>, me_lane: bool) -> BoxedStrategy<Op> {
    let value = prop_oneof![
        Just(0.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-1.0),
        Just(1e308),
        -10.0f64..10.0,
        0.0f64..0.4,
    ];
    let h = proptest::sample::select(steps);
    let step_weight = if me_lane { 1 } else { 6 };
    let common = prop_oneof![
        1 => prop_oneof![Just(0.0), Just(f64::NAN), -5.0f64..5.0].prop_map(Op::Setup),
        2 => Just(Op::Enter),
        2 => Just(Op::Exit),
        step_weight => (prop_oneof![4 => Just(0.0), 1 => Just(1.0), 1 => Just(f64::NAN)], h)
            .prop_map(|(t_off, h)| Op::Step { t_off, h }),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        1 => Just(Op::Recreate),
        3 => (0..n_vars, value).prop_map(|(var, value)| Op::Set { var, value, tame: false }),
        5 => (0..n_vars, 0.0f64..=1.0).prop_map(|(var, value)| Op::Set { var, value, tame: true }),
        1 => Just(Op::SetUnknown),
        2 => (proptest::collection::vec(0..n_vars, 0..4), proptest::bool::weighted(0.1))
            .prop_map(|(vars, null)| Op::Get { vars, null }),
        1 => Just(Op::GetState),
        1 => (0usize..4).prop_map(Op::SetState),
        1 => (0usize..4).prop_map(Op::FreeState),
        1 => (0usize..4, proptest::option::of((0usize..4096, 1u8..=255)), proptest::option::of(0usize..400))
            .prop_map(|(which, corrupt, cut)| Op::RoundTrip { which, corrupt, cut }),
        1 => (0usize..8).prop_map(Op::Logging),
        1 => (0u8..3).prop_map(Op::Unsupported),
        1 => Just(Op::RealStatus),
    ]
    .boxed();
    let idx = proptest::collection::vec(0usize..64, 0..4);
    let me = prop_oneof![
        6 => (prop_oneof![6 => Just(0u8), 1 => Just(1u8), 2 => Just(2u8), 1 => 3u8..8], 0.0f64..1.0)
            .prop_map(|(kind, dt)| Op::SetTime { kind, dt: if kind == 0 { 1e-4 + dt * 0.02 } else { dt } }),
        3 => (prop_oneof![6 => Just(0u8), 1 => 1u8..6], -1.0f64..1.0)
            .prop_map(|(kind, x)| Op::SetStates { kind, x }),
        6 => (0u8..4, prop_oneof![6 => Just(0u8), 1 => 1u8..4])
            .prop_map(|(which, len)| Op::MeGet { which, len }),
        3 => Just(Op::EnterEventMode),
        4 => proptest::bool::weighted(0.1).prop_map(|null| Op::NewDiscreteStates { null }),
        4 => Just(Op::EnterContinuousTimeMode),
        4 => proptest::bool::weighted(0.1).prop_map(|null| Op::CompletedIntegratorStep { null }),
        3 => (prop_oneof![5 => Just(0u8), 1 => 1u8..6], idx.clone(), idx, -1.0f64..1.0)
            .prop_map(|(kind, unknowns, knowns, seed)| Op::Directional { kind, unknowns, knowns, seed }),
        1 => (0u8..9).prop_map(Op::CsCall),
        1 => Just(Op::ForeignState),
    ]
    .boxed();
    if me_lane {
        prop_oneof![25 => common, 30 => me].boxed()
    } else {
        prop_oneof![30 => common, 2 => me].boxed()
    }
}

/// An FMU state the sequence took, with what the oracle knew when it was taken.
#[derive(Clone, Copy)]
struct Saved {
    p: FmuStatePtr,
    st: St,
    tainted: bool,
    time: f64,
    accepted: f64,
    last_nds: f64,
}

struct Runner<'a> {
    t: &'a Target,
    c: *mut c_void,
    st: St,
    time: f64,
    /// A wild value was accepted since the last reset: the model may refuse or fail.
    tainted: bool,
    states: Vec<Saved>,
    counts: &'a mut Counts,
    /// The instance is Model Exchange (fmuType 0).
    me: bool,
    /// ME: the time of the last event or completed integrator step (fmi2SetTime may not go
    /// back before it), and of the last fmi2NewDiscreteStates (or the start).
    accepted: f64,
    last_nds: f64,
    cb: Box<CallbackFunctions>,
    name: CString,
    guid: CString,
}

impl Runner<'_> {
    fn new_instance(&mut self) {
        // SAFETY: valid strings and callbacks that outlive the instance.
        self.c = unsafe {
            (self.t.api.instantiate)(
                self.name.as_ptr(),
                if self.me {
                    FMI2_MODEL_EXCHANGE
                } else {
                    FMI2_CO_SIMULATION
                },
                self.guid.as_ptr(),
                ptr::null(),
                &*self.cb,
                0,
                1,
            )
        };
        assert!(!self.c.is_null(), "{}: instantiate failed", self.t.name);
        self.st = St::Instantiated;
        self.time = 0.0;
        self.accepted = 0.0;
        self.last_nds = 0.0;
        self.tainted = false;
        self.states.clear();
    }

    /// `expect` for a call the FMI 2.0 table forbids and this FMU allows (`Deviation`):
    /// fmi2OK is counted as a deviation, fmi2Error as the standard's answer.
    fn expect_deviation(
        &mut self,
        op: &Op,
        status: c_int,
        _which: Deviation,
    ) -> Result<(), TestCaseError> {
        self.expect(op, status, &[OK, ERROR])?;
        if status == OK {
            self.counts.deviations += 1;
        }
        Ok(())
    }

    fn me_info(&self) -> Option<&MeInfo> {
        self.t.me.as_ref()
    }

    /// nx and nz of the ME instance (0 on a CS-only FMU).
    fn nx(&self) -> usize {
        self.me_info().map_or(0, |m| m.states.len())
    }
    fn nz(&self) -> usize {
        self.me_info().map_or(0, |m| m.event_indicators)
    }

    /// Check `status` against the acceptable set; follow it.
    fn expect(&mut self, op: &Op, status: c_int, allowed: &[c_int]) -> Result<(), TestCaseError> {
        self.counts.calls += 1;
        *self.counts.by_status.entry(status).or_default() += 1;
        *self
            .counts
            .cells
            .entry((op_fn(op), self.st.name(), status))
            .or_default() += 1;
        if status == FATAL {
            self.counts.fatal += 1;
        }
        prop_assert!(
            allowed.contains(&status),
            "{}: {:?} in {:?} (tainted: {}) returned {} (acceptable {:?}); last message: {}",
            self.t.name,
            op,
            self.st,
            self.tainted,
            status,
            allowed,
            last_message()
        );
        if status == ERROR {
            if allowed == [ERROR] {
                self.counts.refused_as_expected += 1;
            }
            self.st = St::Error;
        } else if !allowed.contains(&ERROR) {
            self.counts.required_ok += 1;
        }
        Ok(())
    }

    fn in_states(&self, s: &[St]) -> bool {
        s.contains(&self.st)
    }

    unsafe fn run(&mut self, op: &Op) -> Result<(), TestCaseError> {
        use St::*;
        let api = self.t.api;
        let c = self.c;
        let only_error: &[c_int] = &[ERROR];
        match op {
            Op::Setup(t0) => {
                let s = (api.setup_experiment)(c, 0, 0.0, *t0, 0, 0.0);
                let ok = self.in_states(&[Instantiated]) && t0.is_finite();
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    self.time = *t0;
                }
            }
            Op::Enter => {
                let s = (api.enter_initialization_mode)(c);
                self.expect(
                    op,
                    s,
                    if self.in_states(&[Instantiated]) {
                        &[OK]
                    } else {
                        only_error
                    },
                )?;
                if s == OK {
                    self.st = Init;
                }
            }
            Op::Exit => {
                let s = (api.exit_initialization_mode)(c);
                // a tame parameter set must be accepted (a model warning is a success, as
                // in a step: tame inputs can start a wire above sigma_limit); after a wild
                // value it may be refused (Error) or doubtful (Warning, e.g. n_sub = 1)
                let allowed: &[c_int] = match (self.in_states(&[Init]), self.tainted) {
                    (true, false) => &[OK, WARNING],
                    (true, true) => &[OK, WARNING, ERROR],
                    _ => only_error,
                };
                self.expect(op, s, allowed)?;
                if s == OK || s == WARNING {
                    if self.me {
                        // ME: into event mode at the start time
                        self.st = Event;
                        self.accepted = self.time;
                        self.last_nds = self.time;
                    } else {
                        self.st = Step;
                    }
                }
            }
            Op::Step { t_off, h } => {
                let t = self.time + t_off;
                let s = (api.do_step)(c, t, *h, 1);
                let good_h = self.t.good_steps.contains(h);
                // a Co-Simulation function: always refused by an ME instance
                let valid = !self.me && self.in_states(&[Step]) && *t_off == 0.0 && good_h;
                // a valid step succeeds (a model warning is a success); only after a wild
                // value may it fail numerically
                let allowed: &[c_int] = match (valid, self.tainted) {
                    (true, false) => &[OK, WARNING],
                    (true, true) => &[OK, WARNING, ERROR],
                    _ => only_error,
                };
                self.expect(op, s, allowed)?;
                if s == OK {
                    self.time += h;
                }
            }
            Op::Terminate => {
                let s = (api.terminate)(c);
                let ok = if self.me {
                    self.in_states(&[Event, Cont])
                } else {
                    self.in_states(&[Step])
                };
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    self.st = Terminated;
                }
            }
            Op::Reset => {
                let s = (api.reset)(c);
                self.expect(op, s, &[OK])?;
                self.st = Instantiated;
                self.time = 0.0;
                self.accepted = 0.0;
                self.last_nds = 0.0;
                self.tainted = false;
            }
            Op::Recreate => {
                (api.free_instance)(c);
                self.counts.calls += 1;
                self.new_instance();
            }
            Op::Set { var, value, tame } => {
                let v = self.t.vars[*var];
                let vr = v.vr;
                let value = if *tame {
                    self.t.tame_value(*var, *value)
                } else {
                    *value
                };
                let s = match v.ty {
                    VarType::Real => (api.set_real)(c, &vr, 1, &value),
                    VarType::Integer => {
                        (api.set_integer)(c, &vr, 1, &(value.clamp(-1e6, 1e6) as i32))
                    }
                    VarType::Boolean => (api.set_boolean)(c, &vr, 1, &((value != 0.0) as i32)),
                };
                let x = match v.ty {
                    VarType::Real => value,
                    VarType::Integer => value.clamp(-1e6, 1e6) as i32 as f64,
                    VarType::Boolean => 0.0,
                };
                // +INF is a value only where the start is +INF (a limit that is off)
                let off = x == f64::INFINITY && v.start == Some(f64::INFINITY);
                let in_range = (x.is_finite() || off)
                    && v.min.is_none_or(|m| x >= m)
                    && v.max.is_none_or(|m| x <= m);
                let settable = matches!(v.causality, Causality::Input | Causality::Parameter)
                    && (v.causality == Causality::Input
                        || v.variability == Variability::Tunable
                        || self.in_states(&[Instantiated, Init]));
                let in_set_state = if self.me {
                    self.in_states(&[Instantiated, Init, Event, Cont])
                } else {
                    self.in_states(&[Instantiated, Init, Step])
                };
                // ME, continuous-time mode: inputs only (parameters in event mode)
                let cont_ok = self.st != Cont || v.causality == Causality::Input;
                let ok = in_set_state && settable && in_range && cont_ok;
                // a tunable change in step (or event) mode is validated with the whole set:
                // a tame one must be accepted, a wild one may be refused
                let tunable_in_step =
                    matches!(self.st, Step | Event) && v.causality == Causality::Parameter;
                let discrete_in_cont = self.st == Cont && v.ty != VarType::Real;
                if ok && discrete_in_cont {
                    self.expect_deviation(op, s, Deviation::DiscreteInputInCont)?;
                    if s == OK && !*tame {
                        self.tainted = true;
                    }
                    return Ok(());
                }
                let allowed: &[c_int] = if ok && tunable_in_step && (!*tame || self.tainted) {
                    &[OK, ERROR]
                } else if ok {
                    &[OK]
                } else {
                    only_error
                };
                self.expect(op, s, allowed)?;
                if s == OK && !*tame {
                    self.tainted = true;
                }
            }
            Op::SetUnknown => {
                let vr = 987_654u32;
                let s = (api.set_real)(c, &vr, 1, &1.0);
                self.expect(op, s, only_error)?;
            }
            Op::Get { vars, null } => {
                let vrs: Vec<u32> = vars.iter().map(|&i| self.t.vars[i].vr).collect();
                let all_real = vars.iter().all(|&i| self.t.vars[i].ty == VarType::Real);
                let mut out = vec![0.0; vrs.len()];
                let (pv, po) = if *null {
                    (ptr::null(), ptr::null_mut())
                } else {
                    (vrs.as_ptr(), out.as_mut_ptr())
                };
                let s = (api.get_real)(c, pv, vrs.len(), po);
                let get_states: &[St] = if self.me {
                    &[Init, Event, Cont, Terminated, Error]
                } else {
                    &[Init, Step, Terminated, Error]
                };
                let ok = self.in_states(get_states) && all_real && (!*null || vrs.is_empty());
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
            }
            Op::GetState => {
                let mut p: FmuStatePtr = ptr::null_mut();
                let s = (api.get_fmu_state)(c, &mut p);
                let ok = self.in_states(&[Instantiated, Init, Step, Terminated, Event, Cont]);
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    prop_assert!(!p.is_null());
                    self.states.push(Saved {
                        p,
                        st: self.st,
                        tainted: self.tainted,
                        time: self.time,
                        accepted: self.accepted,
                        last_nds: self.last_nds,
                    });
                }
            }
            Op::SetState(i) => {
                let saved = self.states.get(*i).copied().unwrap_or(Saved {
                    p: 0xdead_0000 as FmuStatePtr,
                    st: Error,
                    tainted: true,
                    time: 0.0,
                    accepted: 0.0,
                    last_nds: 0.0,
                });
                let s = (api.set_fmu_state)(c, saved.p);
                let ok = *i < self.states.len();
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK && self.me {
                    // the ME clock is part of the state, and the oracle kept it
                    self.st = saved.st;
                    self.tainted = saved.tainted;
                    self.time = saved.time;
                    self.accepted = saved.accepted;
                    self.last_nds = saved.last_nds;
                } else if s == OK {
                    self.st = saved.st;
                    self.tainted = saved.tainted;
                    self.time = f64::NAN; // unknown to the oracle: read it back below
                    let mut t = 0.0;
                    // the restored time is the state's last successful time in step mode
                    if (api.get_real_status)(c, 2, &mut t) == OK {
                        self.time = t;
                    } else {
                        self.st = St::Error; // status functions are not allowed here: move on safely
                        (api.reset)(c);
                        self.st = Instantiated;
                        self.time = 0.0;
                        self.tainted = false;
                    }
                }
            }
            Op::FreeState(i) => {
                if *i < self.states.len() {
                    let mut p = self.states.remove(*i).p;
                    let s = (api.free_fmu_state)(c, &mut p);
                    self.expect(op, s, &[OK])?;
                    prop_assert!(p.is_null());
                } else {
                    let mut p: FmuStatePtr = 0xbeef_0000 as FmuStatePtr;
                    let s = (api.free_fmu_state)(c, &mut p);
                    self.expect(op, s, only_error)?;
                }
            }
            Op::RoundTrip {
                which,
                corrupt,
                cut,
            } => {
                let Some(&saved) = self.states.get(*which) else {
                    return Ok(());
                };
                let p = saved.p;
                let mut size = 0usize;
                let s = (api.serialized_fmu_state_size)(c, p, &mut size);
                self.expect(op, s, &[OK])?;
                let mut buf = vec![0u8; size];
                let s = (api.serialize_fmu_state)(c, p, buf.as_mut_ptr() as *mut c_char, size);
                self.expect(op, s, &[OK])?;
                let mut damaged = false;
                if let Some((i, x)) = corrupt {
                    let i = i % size;
                    buf[i] ^= x;
                    damaged = true;
                }
                if let Some(n) = cut {
                    if *n < buf.len() {
                        buf.truncate(*n);
                        damaged = true;
                    }
                }
                let mut q: FmuStatePtr = ptr::null_mut();
                let s = (api.deserialize_fmu_state)(
                    c,
                    buf.as_ptr() as *const c_char,
                    buf.len(),
                    &mut q,
                );
                // ME: states set from outside (fmi2SetContinuousStates) may be ones the
                // model's consistency check refuses on reading back
                let allowed: &[c_int] = match (damaged, self.me && saved.tainted) {
                    (true, _) => only_error,
                    (false, false) => &[OK],
                    (false, true) => &[OK, ERROR],
                };
                self.expect(op, s, allowed)?;
                if s == OK {
                    self.states.push(Saved { p: q, ..saved });
                } else {
                    prop_assert!(q.is_null());
                }
            }
            Op::Logging(k) => {
                let names = [
                    "logEvents",
                    "logStatusWarning",
                    "logStatusError",
                    "logAll",
                    "bogus%n",
                    "",
                    "logStatusFatal",
                    "logStatusDiscard",
                ];
                let cs = CString::new(names[*k]).unwrap();
                let arr = [cs.as_ptr()];
                let s = (api.set_debug_logging)(c, 1, 1, arr.as_ptr());
                let known = !matches!(*k, 4 | 5);
                self.expect(op, s, if known { &[OK] } else { only_error })?;
            }
            Op::Unsupported(k) => {
                let s = match k {
                    0 => (api.cancel_step)(c),
                    // an ME function on a CS instance, a CS one on an ME instance
                    1 if !self.me => (api.enter_event_mode)(c),
                    1 => (api.set_real_input_derivatives)(
                        c,
                        ptr::null(),
                        0,
                        ptr::null(),
                        ptr::null(),
                    ),
                    _ => (api.do_step)(ptr::null_mut(), 0.0, 0.005, 1),
                };
                if *k == 2 {
                    // NULL instance: an error, and this instance is untouched
                    self.counts.calls += 1;
                    prop_assert_eq!(s, ERROR);
                } else {
                    self.expect(op, s, only_error)?;
                }
            }
            Op::RealStatus => {
                let mut t = 0.0;
                let s = (api.get_real_status)(c, 2, &mut t);
                self.expect(
                    op,
                    s,
                    if !self.me && self.in_states(&[Step, Terminated]) {
                        &[OK]
                    } else {
                        only_error
                    },
                )?;
            }
            Op::SetTime { kind, dt } => {
                let a = self.accepted;
                let t = match kind {
                    0 => self.time + dt,
                    1 => self.time,
                    2 => a + dt * (self.time - a).max(0.0),
                    3 => a - (1e-6 * a.abs()).max(1.0),
                    4 => f64::NAN,
                    5 => f64::INFINITY,
                    6 => f64::NEG_INFINITY,
                    _ => self.time + 1e9,
                };
                let s = (api.set_time)(c, t);
                // finite, and not before the last event or completed integrator step
                // (relative tolerance 1e-9, as the FMU's time checks)
                let ok = self.me
                    && self.in_states(&[Event, Cont])
                    && t.is_finite()
                    && t >= a - 1e-9 * a.abs().max(1.0);
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    self.time = t;
                }
            }
            Op::SetStates { kind, x } => {
                let nx = self.nx();
                let cont = self.me && self.st == Cont;
                let mut v = vec![1.0; nx + 1];
                if *kind == 0 && cont {
                    // the states as they are, a little smaller in magnitude (so a fraction
                    // stays within [0, 1])
                    let s0 = (api.get_continuous_states)(c, v.as_mut_ptr(), nx);
                    self.expect(op, s0, &[OK])?;
                    for e in &mut v[..nx] {
                        *e *= 1.0 - x.abs() * 1e-9;
                    }
                }
                if *kind == 3 && nx > 0 {
                    v[nx / 2] = f64::NAN;
                }
                if *kind == 4 {
                    for (i, e) in v.iter_mut().enumerate() {
                        *e = if i == 1 { 1e308 } else { x * 10.0 };
                    }
                }
                let (p, n) = match kind {
                    1 => (v.as_ptr(), nx + 1),
                    2 => (ptr::null(), nx),
                    5 => (v.as_ptr(), 0),
                    _ => (v.as_ptr(), nx),
                };
                let s = (api.set_continuous_states)(c, p, n);
                let args_ok = match kind {
                    0 | 4 => true,
                    1 => false,
                    _ => nx == 0, // NULL, a NaN or nx = 0: fine only where there are no states
                };
                let allowed: &[c_int] = match (cont && args_ok, *kind == 0 && self.tainted) {
                    (false, _) => only_error,
                    // states read back after wild values may be non-finite: refused
                    (true, true) => &[OK, ERROR],
                    (true, false) => &[OK],
                };
                self.expect(op, s, allowed)?;
                if s == OK && *kind == 4 && nx > 0 {
                    self.tainted = true;
                }
            }
            Op::MeGet { which, len } => {
                let (nx, nz) = (self.nx(), self.nz());
                let n = if *which == 1 { nz } else { nx };
                let f = match which {
                    0 => api.get_derivatives,
                    1 => api.get_event_indicators,
                    2 => api.get_continuous_states,
                    _ => api.get_nominals_of_continuous_states,
                };
                let mut buf = vec![0.0; n + 1];
                let (p, pass) = match len {
                    0 => (buf.as_mut_ptr(), n),
                    1 => (buf.as_mut_ptr(), n + 1),
                    2 => (buf.as_mut_ptr(), 0),
                    _ => (ptr::null_mut(), n),
                };
                let s = f(c, p, pass);
                let len_ok = pass == n && (*len != 3 || n == 0);
                // FMI 2.0 §3.2.3
                let std_states: &[St] = match which {
                    0 => &[Event, Cont, Terminated, Error],
                    1 | 2 => &[Init, Event, Cont, Terminated, Error],
                    _ => &[Instantiated, Event, Cont, Terminated, Error],
                };
                let in_std = self.me && self.in_states(std_states);
                if self.me && self.st == Init && matches!(which, 0 | 3) && len_ok {
                    return self.expect_deviation(op, s, Deviation::MeGetInInit);
                }
                let allowed: &[c_int] = match (in_std && len_ok, *which == 0 && self.tainted) {
                    (false, _) => only_error,
                    // derivatives of wild states or inputs may be non-finite: refused
                    (true, true) => &[OK, ERROR],
                    (true, false) => &[OK],
                };
                self.expect(op, s, allowed)?;
                if s == OK && *len == 0 {
                    match which {
                        0 => prop_assert!(buf[..n].iter().all(|d| d.is_finite())),
                        3 => prop_assert!(buf[..n].iter().all(|d| d.is_finite() && *d > 0.0)),
                        _ => {}
                    }
                }
            }
            Op::EnterEventMode => {
                let s = (api.enter_event_mode)(c);
                let ok = self.me && self.in_states(&[Event, Cont]);
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    self.st = Event;
                }
            }
            Op::NewDiscreteStates { null } => {
                let mut info = EventInfoC {
                    new_discrete_states_needed: 7,
                    terminate_simulation: 7,
                    nominals_of_continuous_states_changed: 7,
                    values_of_continuous_states_changed: 7,
                    next_event_time_defined: 7,
                    next_event_time: f64::NAN,
                };
                let p: *mut EventInfoC = if *null { ptr::null_mut() } else { &mut info };
                let s = (api.new_discrete_states)(c, p);
                let sampled = self.me_info().is_some_and(|m| m.sampled);
                // a sampled model catches up on the samples due since its last event, but
                // not on the millions after a jump of fmi2SetTime far ahead
                let far = sampled && self.time - self.last_nds > 1000.0;
                let valid = self.me && self.st == Event && !*null;
                let allowed: &[c_int] = match (valid, far, self.tainted) {
                    (false, _, _) | (true, true, false) => only_error,
                    (true, _, true) => &[OK, WARNING, ERROR],
                    (true, false, false) => &[OK, WARNING],
                };
                self.expect(op, s, allowed)?;
                if s == OK || s == WARNING {
                    self.accepted = self.time;
                    self.last_nds = self.time;
                    prop_assert_eq!(info.new_discrete_states_needed, 0);
                    prop_assert_eq!(info.terminate_simulation, 0);
                    prop_assert_eq!(info.next_event_time_defined, sampled as i32);
                    if sampled && !self.tainted {
                        let tol = 1e-9 * self.time.abs().max(1.0);
                        prop_assert!(
                            info.next_event_time > self.time - tol,
                            "next event at {} before the time {}",
                            info.next_event_time,
                            self.time
                        );
                    }
                }
            }
            Op::EnterContinuousTimeMode => {
                let s = (api.enter_continuous_time_mode)(c);
                let ok = self.me && self.st == Event;
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    self.st = Cont;
                    self.accepted = self.time;
                }
            }
            Op::CompletedIntegratorStep { null } => {
                let (mut enter, mut term) = (7, 7);
                let s = if *null {
                    (api.completed_integrator_step)(c, 1, ptr::null_mut(), ptr::null_mut())
                } else {
                    (api.completed_integrator_step)(c, 1, &mut enter, &mut term)
                };
                let ok = self.me && self.st == Cont && !*null;
                self.expect(op, s, if ok { &[OK, WARNING] } else { only_error })?;
                if s == OK || s == WARNING {
                    self.accepted = self.time;
                    prop_assert!(enter == 0 || enter == 1);
                    prop_assert_eq!(term, 0);
                }
            }
            Op::Directional {
                kind,
                unknowns,
                knowns,
                seed,
            } => {
                let vars = &self.t.vars;
                let real = |c: Causality| {
                    vars.iter()
                        .filter(move |v| v.causality == c && v.ty == VarType::Real)
                        .map(|v| v.vr)
                };
                let (ders, states) = self.me_info().map_or((vec![], vec![]), |m| {
                    (m.derivatives.clone(), m.states.clone())
                });
                let unk: Vec<u32> = ders.into_iter().chain(real(Causality::Output)).collect();
                let kno: Vec<u32> = states.into_iter().chain(real(Causality::Input)).collect();
                let pick = |cands: &[u32], idx: &[usize]| -> Vec<u32> {
                    let mut v: Vec<u32> = idx
                        .iter()
                        .map(|&i| {
                            cands
                                .get(i % cands.len().max(1))
                                .copied()
                                .unwrap_or(987_654)
                        })
                        .collect();
                    if v.is_empty() {
                        v.push(cands.first().copied().unwrap_or(987_654));
                    }
                    v
                };
                let mut u = pick(&unk, unknowns);
                let mut k = pick(&kno, knowns);
                let mut dv = vec![*seed; k.len()];
                match kind {
                    1 => u[0] = 987_654,
                    2 => {
                        k[0] = real(Causality::Parameter).next().unwrap_or(987_654);
                    }
                    4 => dv[0] = f64::NAN,
                    _ => {}
                }
                let mut out = vec![0.0; u.len()];
                let s = match kind {
                    3 => (api.get_directional_derivative)(
                        c,
                        ptr::null(),
                        u.len(),
                        ptr::null(),
                        k.len(),
                        ptr::null(),
                        ptr::null_mut(),
                    ),
                    5 => (api.get_directional_derivative)(
                        c,
                        ptr::null(),
                        0,
                        ptr::null(),
                        0,
                        ptr::null(),
                        ptr::null_mut(),
                    ),
                    _ => (api.get_directional_derivative)(
                        c,
                        u.as_ptr(),
                        u.len(),
                        k.as_ptr(),
                        k.len(),
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    ),
                };
                // a common function: in both interfaces, where values may be read
                let get_states: &[St] = if self.me {
                    &[Init, Event, Cont, Terminated, Error]
                } else {
                    &[Init, Step, Terminated, Error]
                };
                let provided = self.me_info().is_some_and(|m| m.directional);
                let ok = provided && self.in_states(get_states) && matches!(kind, 0 | 5);
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
            }
            Op::CsCall(k) => {
                if !self.me {
                    return Ok(()); // the CS lane calls these in Op::Step, RealStatus, Unsupported
                }
                let (mut i, mut b, mut r) = (0, 0, 0.0);
                let mut sp: *const c_char = ptr::null();
                let vr = self.t.vars[0].vr;
                let order = 1;
                let s = match k {
                    0 => (api.do_step)(c, self.time, 0.005, 1),
                    1 => (api.cancel_step)(c),
                    2 => (api.get_status)(c, 0, &mut i),
                    3 => (api.get_real_status)(c, 2, &mut r),
                    4 => (api.get_integer_status)(c, 0, &mut i),
                    5 => (api.get_boolean_status)(c, 3, &mut b),
                    6 => (api.get_string_status)(c, 1, &mut sp),
                    7 => (api.set_real_input_derivatives)(c, &vr, 1, &order, &r),
                    _ => (api.get_real_output_derivatives)(c, &vr, 1, &order, &mut r),
                };
                self.expect(op, s, only_error)?;
            }
            Op::ForeignState => {
                if self.t.me.is_none() {
                    return Ok(());
                }
                // a state of a fresh instance of the other interface, serialized
                let other = (api.instantiate)(
                    self.name.as_ptr(),
                    if self.me {
                        FMI2_CO_SIMULATION
                    } else {
                        FMI2_MODEL_EXCHANGE
                    },
                    self.guid.as_ptr(),
                    ptr::null(),
                    &*self.cb,
                    0,
                    0,
                );
                prop_assert!(!other.is_null());
                let mut p: FmuStatePtr = ptr::null_mut();
                prop_assert_eq!((api.get_fmu_state)(other, &mut p), OK);
                let mut size = 0usize;
                prop_assert_eq!((api.serialized_fmu_state_size)(other, p, &mut size), OK);
                let mut buf = vec![0u8; size];
                prop_assert_eq!(
                    (api.serialize_fmu_state)(other, p, buf.as_mut_ptr() as *mut c_char, size),
                    OK
                );
                (api.free_fmu_state)(other, &mut p);
                (api.free_instance)(other);
                self.counts.calls += 5;
                let mut q: FmuStatePtr = ptr::null_mut();
                let s = (api.deserialize_fmu_state)(
                    c,
                    buf.as_ptr() as *const c_char,
                    buf.len(),
                    &mut q,
                );
                self.expect(op, s, only_error)?;
                prop_assert!(q.is_null());
            }
        }
        Ok(())
    }
}

/// Run random call sequences from batch `first` on until `seconds` have passed (at least
/// one batch of `min_cases` sequences), on instances of Model Exchange (`me`, which the
/// target must provide) or Co-Simulation. After each batch `progress` gets the counts so far.
pub fn run(
    t: &Target,
    seconds: f64,
    min_cases: u32,
    first: u64,
    me: bool,
    mut progress: impl FnMut(&Counts),
) -> Counts {
    assert!(
        !me || t.me.is_some(),
        "{}: provides no Model Exchange",
        t.name
    );
    let counts = std::cell::RefCell::new(Counts::default());
    let start = std::time::Instant::now();
    let steps: Vec<f64> = t
        .good_steps
        .iter()
        .chain(&t.bad_steps)
        .copied()
        .chain([0.0, -0.005, f64::NAN, f64::INFINITY])
        .collect();
    let strategy = proptest::collection::vec(op_strategy(t.vars.len(), steps, me), 1..80);
    let mut batch = first;
    LOG_LINES.store(0, Ordering::Relaxed);
    while batch == first || start.elapsed().as_secs_f64() < seconds {
        let mut runner = TestRunner::new(Config {
            cases: min_cases,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED + batch),
            ..Config::default()
        });
        let result = runner.run(&strategy, |ops| {
            let mut counts = counts.borrow_mut();
            let mut r = Runner {
                t,
                c: ptr::null_mut(),
                st: St::Instantiated,
                time: 0.0,
                tainted: false,
                states: Vec::new(),
                counts: &mut counts,
                me,
                accepted: 0.0,
                last_nds: 0.0,
                cb: Box::new(callbacks()),
                name: CString::new("fuzz 100% ü").unwrap(),
                guid: CString::new(t.api.guid).unwrap(),
            };
            r.new_instance();
            let mut res = Ok(());
            for (i, op) in ops.iter().enumerate() {
                // Most calls in the error state are refused; leave it three times in four so the
                // sequences also cover the paths after a recovery.
                if r.st == St::Error && i % 4 != 0 {
                    res = unsafe { r.run(&Op::Reset) };
                }
                // ME: most functions need event or continuous-time mode; get there through the
                // same checked calls: out of instantiated three times in four, out of
                // initialization mode one time in two (so calls in it stay common), from event
                // into continuous-time mode one time in three
                if me {
                    for (from, step, go) in [
                        (St::Instantiated, Op::Enter, i % 4 != 0),
                        (St::Init, Op::Exit, i % 2 == 0),
                        (St::Event, Op::EnterContinuousTimeMode, i % 3 == 0),
                    ] {
                        if r.st == from && go {
                            res = res.and_then(|_| unsafe { r.run(&step) });
                        }
                    }
                }
                // SAFETY: the instance is live; every pointer passed is valid or NULL or refused by design.
                res = res.and_then(|_| unsafe { r.run(op) });
                if res.is_err() {
                    break;
                }
            }
            for mut saved in r.states.drain(..) {
                unsafe { (t.api.free_fmu_state)(r.c, &mut saved.p) };
            }
            unsafe { (t.api.free_instance)(r.c) };
            r.counts.sequences += 1;
            res
        });
        if let Err(e) = result {
            panic!(
                "{} ({}): fuzzing found a disagreement with the state machine (batch {batch}): {e}",
                t.name,
                if me {
                    "Model Exchange"
                } else {
                    "Co-Simulation"
                }
            );
        }
        batch += 1;
        let mut c = counts.borrow_mut();
        c.batches = batch - first;
        c.log_lines = LOG_LINES.load(Ordering::Relaxed) as u64;
        progress(&c);
    }
    counts.into_inner()
}

/// A one-line JSON record for the conformance table.
/// `interface`: "CS" or "ME", the kind of instance fuzzed.
pub fn to_json(name: &str, interface: &str, c: &Counts, seconds: f64, children: u64) -> String {
    let statuses: Vec<String> = c
        .by_status
        .iter()
        .map(|(k, v)| format!("\"{k}\": {v}"))
        .collect();
    let (_, cells, cells_ok) = c.me_coverage();
    format!(
        "{{\"fmu\": \"{name}\", \"interface\": \"{interface}\", \"seconds\": {seconds:.1}, \"sequences\": {}, \"calls\": {}, \"refused_as_expected\": {}, \"required_ok\": {}, \"fatal\": {}, \"crashes\": {}, \"hangs\": {}, \"children\": {}, \"log_lines\": {}, \"deviations\": {}, \"function_state_cells\": {}, \"function_state_cells_ok\": {}, \"by_status\": {{{}}}}}\n",
        c.sequences,
        c.calls,
        c.refused_as_expected,
        c.required_ok,
        c.fatal,
        c.crashes,
        c.hangs,
        children,
        c.log_lines,
        c.deviations,
        cells,
        cells_ok,
        statuses.join(", ")
    )
}

/// An instance initialized with `params`, and the callbacks that must outlive it.
///
/// # Safety
/// `api` must be the exported functions of one FMU.
unsafe fn ready(
    api: &Api,
    name: &str,
    params: &[(u32, f64)],
) -> (*mut c_void, Box<CallbackFunctions>) {
    let cb = Box::new(callbacks());
    let name = CString::new(name).unwrap();
    let guid = CString::new(api.guid).unwrap();
    let c = (api.instantiate)(
        name.as_ptr(),
        FMI2_CO_SIMULATION,
        guid.as_ptr(),
        ptr::null(),
        &*cb,
        0,
        0,
    );
    assert!(!c.is_null());
    assert_eq!((api.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0), OK);
    assert_eq!((api.enter_initialization_mode)(c), OK);
    for (vr, v) in params {
        assert_eq!((api.set_real)(c, vr, 1, v), OK);
    }
    assert_eq!((api.exit_initialization_mode)(c), OK);
    (c, cb)
}

/// Drive one instance through the C API: instantiate, initialize with `params`, then
/// `n` steps of `h`, setting `inputs(k)` on `in_vrs` before each step and recording
/// `out_vrs` after it. For the concurrency tests.
///
/// # Safety
/// `api` must be the exported functions of one FMU.
#[allow(clippy::too_many_arguments)] // one test helper, each argument a different role
pub unsafe fn drive(
    api: &Api,
    name: &str,
    params: &[(u32, f64)],
    in_vrs: &[u32],
    inputs: impl Fn(usize) -> Vec<f64>,
    out_vrs: &[u32],
    n: usize,
    h: f64,
) -> Vec<f64> {
    let (c, _cb) = ready(api, name, params);
    let mut out = Vec::with_capacity(n * out_vrs.len());
    let mut buf = vec![0.0; out_vrs.len()];
    for k in 0..n {
        let u = inputs(k);
        assert_eq!(
            (api.set_real)(c, in_vrs.as_ptr(), in_vrs.len(), u.as_ptr()),
            OK
        );
        assert!((api.do_step)(c, k as f64 * h, h, 1) <= WARNING);
        assert_eq!(
            (api.get_real)(c, out_vrs.as_ptr(), out_vrs.len(), buf.as_mut_ptr()),
            OK
        );
        out.extend_from_slice(&buf);
    }
    (api.free_instance)(c);
    out
}

/// Heap allocations counted by `allocs` over `n` master rounds of fmi2SetReal (inputs),
/// fmi2DoStep and fmi2GetReal (outputs) on an initialized instance, and the number of
/// steps that returned fmi2Warning (so a test can show its path logged warnings).
///
/// # Safety
/// `api` must be the exported functions of one FMU; `inputs(k)` must have `in_vrs.len()` values.
pub unsafe fn step_path_allocations(
    api: &Api,
    in_vrs: &[u32],
    inputs: impl Fn(usize) -> Vec<f64>,
    out_vrs: &[u32],
    n: usize,
    allocs: impl Fn() -> usize,
) -> (usize, usize) {
    let (c, _cb) = ready(api, "noalloc", &[]);
    let mut warnings = 0;
    let values: Vec<Vec<f64>> = (0..n).map(&inputs).collect();
    let mut out = vec![0.0; out_vrs.len()];
    let before = allocs();
    for (k, u) in values.iter().enumerate() {
        assert_eq!(
            (api.set_real)(c, in_vrs.as_ptr(), in_vrs.len(), u.as_ptr()),
            OK
        );
        let status = (api.do_step)(c, k as f64 * 0.005, 0.005, 1);
        assert!(status <= WARNING);
        warnings += (status == WARNING) as usize;
        assert_eq!(
            (api.get_real)(c, out_vrs.as_ptr(), out_vrs.len(), out.as_mut_ptr()),
            OK
        );
    }
    let n_allocs = allocs() - before;
    assert!(out.iter().all(|v| v.is_finite()));
    (api.free_instance)(c);
    (n_allocs, warnings)
}

/// Run `f(i)` for i in 0..n one after another and on n threads at once; assert the
/// results are bit-identical and not all equal (so the instances really differ).
pub fn assert_concurrent_equals_sequential(n: usize, f: fn(usize) -> Vec<f64>) {
    concurrent_equals_sequential("", n, |i| f(i).iter().map(|v| v.to_bits()).collect());
}

/// The check both concurrency tests make: `run(i)` for i in 0..n one after another and on
/// n threads at once give the same bits, and no two instances give the same (so they
/// really differ).
fn concurrent_equals_sequential(name: &str, n: usize, run: impl Fn(usize) -> Vec<u64> + Sync) {
    let sequential: Vec<Vec<u64>> = (0..n).map(&run).collect();
    let run = &run;
    let concurrent: Vec<Vec<u64>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..n).map(|i| s.spawn(move || run(i))).collect();
        hs.into_iter().map(|t| t.join().unwrap()).collect()
    });
    for i in 0..n {
        assert!(
            sequential[i] == concurrent[i],
            "{name} instance {i}: the concurrent run differs from the sequential one"
        );
    }
    assert!(
        (0..n).all(|i| (0..i).all(|j| sequential[i] != sequential[j])),
        "{name}: the instances must differ to prove independence"
    );
}

/// Every FMU's concurrency test, from its fuzz target: `n` instances, each driven by its
/// own pseudo-random inputs (every Real, Integer and Boolean input, inside the tame ranges,
/// new values every 20 steps), stepped at the first good step size, on `n` threads at once,
/// give bit for bit what they give one after another; every output of every step is
/// compared, and the instances must differ.
pub fn assert_concurrent_instances_independent(target: &Target, n: usize, steps: usize) {
    let of = |c: Causality, t: VarType| -> Vec<usize> {
        (0..target.vars.len())
            .filter(|&i| target.vars[i].causality == c && target.vars[i].ty == t)
            .collect()
    };
    let types = [VarType::Real, VarType::Integer, VarType::Boolean];
    let ins: Vec<Vec<usize>> = types.iter().map(|&t| of(Causality::Input, t)).collect();
    let outs: Vec<Vec<usize>> = types.iter().map(|&t| of(Causality::Output, t)).collect();
    let vrs = |idx: &[usize]| -> Vec<u32> { idx.iter().map(|&i| target.vars[i].vr).collect() };
    let (in_vrs, out_vrs): (Vec<Vec<u32>>, Vec<Vec<u32>>) = (
        ins.iter().map(|v| vrs(v)).collect(),
        outs.iter().map(|v| vrs(v)).collect(),
    );
    let h = target.good_steps[0];
    let run = |inst: usize| -> Vec<u64> {
        let mut x =
            0x9E37_79B9_7F4A_7C15u64 ^ (inst as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let api = target.api;
        let mut seen = Vec::with_capacity(steps * 8);
        let (mut r, mut iv, mut b) = (Vec::new(), Vec::new(), Vec::new());
        // SAFETY: the target's own exported functions, with arrays of the lengths passed.
        unsafe {
            let (c, _cb) = ready(&api, &format!("{}-{inst}", target.name), &[]);
            for k in 0..steps {
                if k % 20 == 0 {
                    r = ins[0]
                        .iter()
                        .map(|&i| target.tame_value(i, rnd()))
                        .collect::<Vec<f64>>();
                    iv = ins[1]
                        .iter()
                        .map(|&i| target.tame_value(i, rnd()) as i32)
                        .collect::<Vec<i32>>();
                    b = ins[2]
                        .iter()
                        .map(|&i| target.tame_value(i, rnd()) as i32)
                        .collect::<Vec<i32>>();
                }
                assert_eq!(
                    (api.set_real)(c, in_vrs[0].as_ptr(), r.len(), r.as_ptr()),
                    OK
                );
                assert_eq!(
                    (api.set_integer)(c, in_vrs[1].as_ptr(), iv.len(), iv.as_ptr()),
                    OK
                );
                assert_eq!(
                    (api.set_boolean)(c, in_vrs[2].as_ptr(), b.len(), b.as_ptr()),
                    OK
                );
                assert!((api.do_step)(c, k as f64 * h, h, 1) <= WARNING);
                let mut fr = vec![0.0; out_vrs[0].len()];
                let mut fi = vec![0; out_vrs[1].len()];
                let mut fb = vec![0; out_vrs[2].len()];
                assert_eq!(
                    (api.get_real)(c, out_vrs[0].as_ptr(), fr.len(), fr.as_mut_ptr()),
                    OK
                );
                assert_eq!(
                    (api.get_integer)(c, out_vrs[1].as_ptr(), fi.len(), fi.as_mut_ptr()),
                    OK
                );
                assert_eq!(
                    (api.get_boolean)(c, out_vrs[2].as_ptr(), fb.len(), fb.as_mut_ptr()),
                    OK
                );
                seen.extend(fr.iter().map(|v| v.to_bits()));
                seen.extend(fi.iter().chain(&fb).map(|&v| v as u64));
            }
            (api.free_instance)(c);
        }
        seen
    };
    assert!(
        !outs.iter().all(|o| o.is_empty()),
        "{}: no output to compare",
        target.name
    );
    concurrent_equals_sequential(target.name, n, run);
}

const CHILD_ENV: &str = "SMAFMU_FUZZ_CHILD";
/// Seconds of fuzzing per child process.
const SLICE_S: f64 = 15.0;
/// Seconds a child may run beyond its budget (it ends the batch it is in) before it counts
/// as hung: a batch takes milliseconds.
const HANG_S: f64 = 60.0;

/// What one slot of fuzzing children did: counts, children, crashed batches with signals.
type Lane = (Counts, u64, Vec<(u64, i32)>);

/// One slot of child processes for `seconds` of wall time, fuzzing instances of Model
/// Exchange (`me`) or Co-Simulation; its batches are numbered from slot·2^40.
fn fuzz_lane(target: &Target, dir: &str, slot: usize, me: bool, seconds: f64) -> Lane {
    let progress = format!("{dir}/fuzz-{}-{slot}.progress", target.name);
    let exe = std::env::current_exe().unwrap();
    let t0 = std::time::Instant::now();
    let mut total = Counts::default();
    let mut first = (slot as u64) << 40;
    let mut children = 0u64;
    let mut crashed_batches = Vec::new();
    while children == 0 || t0.elapsed().as_secs_f64() < seconds {
        let left = (seconds - t0.elapsed().as_secs_f64()).clamp(0.0, SLICE_S);
        let _ = std::fs::remove_file(&progress);
        // the child's output goes to a file (no pipe to fill while it runs)
        let log = format!("{progress}.out");
        let file = std::fs::File::create(&log).unwrap();
        let mut child = std::process::Command::new(&exe)
            .args([
                target.test_name,
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(
                CHILD_ENV,
                format!("{first} {left} {progress} {}", if me { "me" } else { "cs" }),
            )
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .spawn()
            .expect("re-run the fuzz test binary");
        // a call that does not return (a hang) would stop the test for good: a child still
        // running HANG_S after its budget is killed and counted like a crash
        let deadline =
            std::time::Instant::now() + std::time::Duration::from_secs_f64(left + HANG_S);
        let status = loop {
            if let Some(st) = child.try_wait().unwrap() {
                break Some(st);
            }
            if std::time::Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        children += 1;
        let c = std::fs::read_to_string(&progress)
            .map(|t| Counts::from_lines(&t))
            .unwrap_or_default();
        total.merge(&c);
        first += c.batches;
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let _ = std::fs::remove_file(&log);
        let Some(status) = status else {
            total.hangs += 1;
            crashed_batches.push((first, 0));
            first += 1;
            continue;
        };
        if status.success() {
            continue;
        }
        #[cfg(unix)]
        let signal = std::os::unix::process::ExitStatusExt::signal(&status);
        #[cfg(not(unix))]
        let signal: Option<i32> = None;
        match signal {
            Some(sig) => {
                // the batch after the last completed one crashed: count it, go on after it
                total.crashes += 1;
                crashed_batches.push((first, sig));
                first += 1;
            }
            None => panic!("{}: fuzzing child failed:\n{text}", target.name),
        }
    }
    let _ = std::fs::remove_file(&progress);
    (total, children, crashed_batches)
}

/// The fuzz test of a model crate: fuzz for SMAFMU_FUZZ_SECONDS (default 60) in child
/// processes of this test binary, count the ones that crash (die from a signal), record
/// the counts in target/conformance/fuzz-<name>.json (Co-Simulation instances) and
/// fuzz-<name>-me.json (Model Exchange instances, for an FMU that provides it), and
/// require no fmi2Fatal, no crash and no disagreement with the oracle.
pub fn fuzz_test(target: Target, target_dir: &str) {
    if let Ok(spec) = std::env::var(CHILD_ENV) {
        // child: "<first batch> <seconds> <progress file> <cs|me>"
        let mut it = spec.split(' ');
        let first: u64 = it.next().and_then(|x| x.parse().ok()).unwrap();
        let seconds: f64 = it.next().and_then(|x| x.parse().ok()).unwrap();
        let file = it.next().unwrap().to_owned();
        let me = it.next() == Some("me");
        let tmp = format!("{file}.tmp");
        run(&target, seconds, 64, first, me, |c| {
            // written after each batch, so a crash loses only the batch it happened in
            std::fs::write(&tmp, c.to_lines()).unwrap();
            std::fs::rename(&tmp, &file).unwrap();
        });
        return;
    }
    let seconds: f64 = std::env::var("SMAFMU_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let dir = format!("{target_dir}/conformance");
    std::fs::create_dir_all(&dir).unwrap();
    // SMAFMU_FUZZ_SECONDS is CPU time: on a machine with two cores two lanes of children
    // fuzz at once, each for half the time, so the calls are those of one lane for all of
    // it in half the wall time. The budget is cut into slots, one per lane and at least one
    // per interface (CS, and ME where the FMU provides it), each slot the same share; the
    // lanes run their slots one after another. Slot S numbers its batches from S·2^40
    // (disjoint seeds).
    let lanes = std::thread::available_parallelism().map_or(1, |n| n.get().min(2));
    let kinds: &[bool] = if target.me.is_some() {
        &[false, true]
    } else {
        &[false]
    };
    let slots = lanes.max(kinds.len());
    let per_slot = seconds / slots as f64;
    let t0 = std::time::Instant::now();
    let runs: Vec<(bool, Lane)> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..lanes)
            .map(|lane| {
                let (target, dir) = (&target, &dir);
                s.spawn(move || {
                    (lane..slots)
                        .step_by(lanes)
                        .map(|slot| {
                            let me = kinds[slot % kinds.len()];
                            (me, fuzz_lane(target, dir, slot, me, per_slot))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    // seconds of fuzzing summed over the lanes (CPU time), comparable with one lane's wall
    // time, shared among the interfaces by their slots
    let cpu = t0.elapsed().as_secs_f64() * lanes as f64;
    let mut failures = Vec::new();
    for &me in kinds {
        let mut total = Counts::default();
        let mut children = 0u64;
        let mut crashed_batches = Vec::new();
        let mut n_slots = 0;
        for (_, (c, n, crashed)) in runs.iter().filter(|r| r.0 == me) {
            total.merge(c);
            children += n;
            crashed_batches.extend(crashed.iter().copied());
            n_slots += 1;
        }
        let (interface, file) = if me {
            ("ME", format!("{dir}/fuzz-{}-me.json", target.name))
        } else {
            ("CS", format!("{dir}/fuzz-{}.json", target.name))
        };
        let json = to_json(
            target.name,
            interface,
            &total,
            cpu * n_slots as f64 / slots as f64,
            children,
        );
        print!("{json}");
        std::fs::write(file, json).unwrap();
        if !crashed_batches.is_empty() {
            failures.push(format!(
                "{interface}: {} child processes crashed, {} hung (batch, signal; 0: hung, killed \
                 after {HANG_S} s): {crashed_batches:?}",
                total.crashes, total.hangs
            ));
        }
        if total.fatal != 0 {
            failures.push(format!(
                "{interface}: {} calls returned fmi2Fatal",
                total.fatal
            ));
        }
        let (missing, _, _) = total.me_coverage();
        if me && !missing.is_empty() {
            failures.push(format!(
                "{interface}: ME functions never called in a state: {}",
                missing.join(", ")
            ));
        }
        if !(total.calls > 1000 && total.refused_as_expected > 100 && total.required_ok > 100) {
            failures.push(format!(
                "{interface}: too little fuzzing: {} calls, {} refused as expected, {} required OK",
                total.calls, total.refused_as_expected, total.required_ok
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{}: {}",
        target.name,
        failures.join("; ")
    );
}
