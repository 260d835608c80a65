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

use std::collections::BTreeMap;
use std::ffi::{c_char, c_int, c_void, CString};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

use model_description::{Causality, VarMeta, VarType, Variability};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::Api;
use fmi2::types::{CallbackFunctions, FmuStatePtr, LoggerFn, FMI2_CO_SIMULATION};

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
    }

    /// `key value` lines (the child-to-parent format).
    fn to_lines(&self) -> String {
        let mut s = format!(
            "sequences {}\ncalls {}\nrefused_as_expected {}\nrequired_ok {}\nfatal {}\nlog_lines {}\ncrashes {}\nbatches {}\n",
            self.sequences, self.calls, self.refused_as_expected, self.required_ok, self.fatal,
            self.log_lines, self.crashes, self.batches
        );
        for (k, v) in &self.by_status {
            s.push_str(&format!("status{k} {v}\n"));
        }
        s
    }

    fn from_lines(text: &str) -> Counts {
        let mut c = Counts::default();
        for line in text.lines() {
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

fn op_strategy(n_vars: usize, steps: Vec<f64>) -> impl Strategy<Value = Op> {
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
    prop_oneof![
        1 => prop_oneof![Just(0.0), Just(f64::NAN), -5.0f64..5.0].prop_map(Op::Setup),
        2 => Just(Op::Enter),
        2 => Just(Op::Exit),
        6 => (prop_oneof![4 => Just(0.0), 1 => Just(1.0), 1 => Just(f64::NAN)], h)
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
}

struct Runner<'a> {
    t: &'a Target,
    c: *mut c_void,
    st: St,
    time: f64,
    /// A wild value was accepted since the last reset: the model may refuse or fail.
    tainted: bool,
    states: Vec<(FmuStatePtr, St, bool)>,
    counts: &'a mut Counts,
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
                FMI2_CO_SIMULATION,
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
        self.tainted = false;
        self.states.clear();
    }

    /// Check `status` against the acceptable set; follow it.
    fn expect(&mut self, op: &Op, status: c_int, allowed: &[c_int]) -> Result<(), TestCaseError> {
        self.counts.calls += 1;
        *self.counts.by_status.entry(status).or_default() += 1;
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
                // a tame parameter set must be accepted; after a wild value it may be
                // refused (Error) or doubtful (Warning, e.g. the plant's n_sub = 1)
                let allowed: &[c_int] = match (self.in_states(&[Init]), self.tainted) {
                    (true, false) => &[OK],
                    (true, true) => &[OK, WARNING, ERROR],
                    _ => only_error,
                };
                self.expect(op, s, allowed)?;
                if s == OK || s == WARNING {
                    self.st = Step;
                }
            }
            Op::Step { t_off, h } => {
                let t = self.time + t_off;
                let s = (api.do_step)(c, t, *h, 1);
                let good_h = self.t.good_steps.contains(h);
                let valid = self.in_states(&[Step]) && *t_off == 0.0 && good_h;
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
                self.expect(
                    op,
                    s,
                    if self.in_states(&[Step]) {
                        &[OK]
                    } else {
                        only_error
                    },
                )?;
                if s == OK {
                    self.st = Terminated;
                }
            }
            Op::Reset => {
                let s = (api.reset)(c);
                self.expect(op, s, &[OK])?;
                self.st = Instantiated;
                self.time = 0.0;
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
                let in_range =
                    x.is_finite() && v.min.is_none_or(|m| x >= m) && v.max.is_none_or(|m| x <= m);
                let settable = matches!(v.causality, Causality::Input | Causality::Parameter)
                    && (v.causality == Causality::Input
                        || v.variability == Variability::Tunable
                        || self.in_states(&[Instantiated, Init]));
                let ok = self.in_states(&[Instantiated, Init, Step]) && settable && in_range;
                // a tunable change in step mode is validated with the whole set: a tame one
                // must be accepted, a wild one may be refused
                let tunable_in_step = self.st == Step && v.causality == Causality::Parameter;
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
                let ok = self.in_states(&[Init, Step, Terminated, Error])
                    && all_real
                    && (!*null || vrs.is_empty());
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
            }
            Op::GetState => {
                let mut p: FmuStatePtr = ptr::null_mut();
                let s = (api.get_fmu_state)(c, &mut p);
                self.expect(
                    op,
                    s,
                    if self.in_states(&[Instantiated, Init, Step, Terminated]) {
                        &[OK]
                    } else {
                        only_error
                    },
                )?;
                if s == OK {
                    prop_assert!(!p.is_null());
                    self.states.push((p, self.st, self.tainted));
                }
            }
            Op::SetState(i) => {
                let (p, restored, tainted) = self.states.get(*i).copied().unwrap_or((
                    0xdead_0000 as FmuStatePtr,
                    Error,
                    true,
                ));
                let s = (api.set_fmu_state)(c, p);
                let ok = *i < self.states.len();
                self.expect(op, s, if ok { &[OK] } else { only_error })?;
                if s == OK {
                    self.st = restored;
                    self.tainted = tainted;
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
                    let (mut p, _, _) = self.states.remove(*i);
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
                let Some(&(p, phase, tainted)) = self.states.get(*which) else {
                    return Ok(());
                };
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
                self.expect(op, s, if damaged { only_error } else { &[OK] })?;
                if s == OK {
                    self.states.push((q, phase, tainted));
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
                    1 => (api.enter_event_mode)(c),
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
                    if self.in_states(&[Step, Terminated]) {
                        &[OK]
                    } else {
                        only_error
                    },
                )?;
            }
        }
        Ok(())
    }
}

/// Run random call sequences from batch `first` on until `seconds` have passed (at least
/// one batch of `min_cases` sequences). After each batch `progress` gets the counts so far.
pub fn run(
    t: &Target,
    seconds: f64,
    min_cases: u32,
    first: u64,
    mut progress: impl FnMut(&Counts),
) -> Counts {
    let counts = std::cell::RefCell::new(Counts::default());
    let start = std::time::Instant::now();
    let steps: Vec<f64> = t
        .good_steps
        .iter()
        .chain(&t.bad_steps)
        .copied()
        .chain([0.0, -0.005, f64::NAN, f64::INFINITY])
        .collect();
    let strategy = proptest::collection::vec(op_strategy(t.vars.len(), steps), 1..80);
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
                // SAFETY: the instance is live; every pointer passed is valid or NULL or refused by design.
                res = res.and_then(|_| unsafe { r.run(op) });
                if res.is_err() {
                    break;
                }
            }
            for (mut p, _, _) in r.states.drain(..) {
                unsafe { (t.api.free_fmu_state)(r.c, &mut p) };
            }
            unsafe { (t.api.free_instance)(r.c) };
            r.counts.sequences += 1;
            res
        });
        if let Err(e) = result {
            panic!(
                "{}: fuzzing found a disagreement with the state machine (batch {batch}): {e}",
                t.name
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
pub fn to_json(name: &str, c: &Counts, seconds: f64, children: u64) -> String {
    let statuses: Vec<String> = c
        .by_status
        .iter()
        .map(|(k, v)| format!("\"{k}\": {v}"))
        .collect();
    format!(
        "{{\"fmu\": \"{name}\", \"seconds\": {seconds:.1}, \"sequences\": {}, \"calls\": {}, \"refused_as_expected\": {}, \"required_ok\": {}, \"fatal\": {}, \"crashes\": {}, \"children\": {}, \"log_lines\": {}, \"by_status\": {{{}}}}}\n",
        c.sequences,
        c.calls,
        c.refused_as_expected,
        c.required_ok,
        c.fatal,
        c.crashes,
        children,
        c.log_lines,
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

/// What one lane of fuzzing children did: counts, children, crashed batches with signals.
type Lane = (Counts, u64, Vec<(u64, i32)>);

/// One lane of child processes for `seconds` of wall time.
fn fuzz_lane(target: &Target, dir: &str, lane: usize, seconds: f64) -> Lane {
    let progress = format!("{dir}/fuzz-{}-{lane}.progress", target.name);
    let exe = std::env::current_exe().unwrap();
    let t0 = std::time::Instant::now();
    let mut total = Counts::default();
    let mut first = (lane as u64) << 40;
    let mut children = 0u64;
    let mut crashed_batches = Vec::new();
    while children == 0 || t0.elapsed().as_secs_f64() < seconds {
        let left = (seconds - t0.elapsed().as_secs_f64()).clamp(0.0, SLICE_S);
        let _ = std::fs::remove_file(&progress);
        let out = std::process::Command::new(&exe)
            .args([
                target.test_name,
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, format!("{first} {left} {progress}"))
            .output()
            .expect("re-run the fuzz test binary");
        children += 1;
        let c = std::fs::read_to_string(&progress)
            .map(|t| Counts::from_lines(&t))
            .unwrap_or_default();
        total.merge(&c);
        first += c.batches;
        if out.status.success() {
            continue;
        }
        let text = String::from_utf8_lossy(&out.stdout).into_owned()
            + &String::from_utf8_lossy(&out.stderr);
        #[cfg(unix)]
        let signal = std::os::unix::process::ExitStatusExt::signal(&out.status);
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
/// the counts in target/conformance/fuzz-<name>.json, and require no fmi2Fatal, no crash
/// and no disagreement with the oracle.
pub fn fuzz_test(target: Target, target_dir: &str) {
    if let Ok(spec) = std::env::var(CHILD_ENV) {
        // child: "<first batch> <seconds> <progress file>"
        let mut it = spec.split(' ');
        let first: u64 = it.next().and_then(|x| x.parse().ok()).unwrap();
        let seconds: f64 = it.next().and_then(|x| x.parse().ok()).unwrap();
        let file = it.next().unwrap().to_owned();
        let tmp = format!("{file}.tmp");
        run(&target, seconds, 64, first, |c| {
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
    // it in half the wall time. Lane L numbers its batches from L·2^40 (disjoint seeds).
    let lanes = std::thread::available_parallelism().map_or(1, |n| n.get().min(2));
    let t0 = std::time::Instant::now();
    let per_lane = seconds / lanes as f64;
    let runs: Vec<Lane> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..lanes)
            .map(|lane| {
                let (target, dir) = (&target, &dir);
                s.spawn(move || fuzz_lane(target, dir, lane, per_lane))
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut total = Counts::default();
    let mut children = 0u64;
    let mut crashed_batches = Vec::new();
    for (c, n, crashed) in runs {
        total.merge(&c);
        children += n;
        crashed_batches.extend(crashed);
    }
    // seconds of fuzzing summed over the lanes (CPU time), comparable with one lane's wall time
    let json = to_json(
        target.name,
        &total,
        t0.elapsed().as_secs_f64() * lanes as f64,
        children,
    );
    print!("{json}");
    std::fs::write(format!("{dir}/fuzz-{}.json", target.name), json).unwrap();
    assert!(
        crashed_batches.is_empty(),
        "{}: {} child processes crashed (batch, signal): {crashed_batches:?}",
        target.name,
        total.crashes
    );
    assert_eq!(total.fatal, 0);
    assert!(total.calls > 1000 && total.refused_as_expected > 100 && total.required_ok > 100);
}
