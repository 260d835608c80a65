//! The co-simulation master: instantiate every component of a system, apply its
//! parameter bindings and the run's start values, settle the connections in
//! initialization mode, then step Jacobi (docs/model-reference.md §6): at every t_k the
//! outputs of the components due are read, the inputs of those due are set from the latest
//! outputs (and from the stimuli at k), then every component due at t_k steps from t_k.
//! A component may step at a whole multiple of the base step (its OSP step-size hint); it
//! is then due every m-th base step and its outputs hold in between: its outputs are read
//! only at its own communication points. With every FMU
//! sampled, any Jacobi master gives the same bits.

use std::collections::HashMap;
use std::ffi::c_int;
use std::path::PathBuf;
use std::rc::Rc;

use crate::importer::{Fmu, Slave};
use crate::results::{ComponentInfo, Results};
use crate::ssp::Literal;
use crate::stimulus::{to_si, Stimulus};
use crate::system::{System, TempDir};

/// What one run does beyond the system's own configuration.
#[derive(Clone, Debug, Default)]
pub struct RunSpec {
    /// End time (s); None: the system's DefaultExperiment stopTime.
    pub stop_time: Option<f64>,
    /// Base communication step (s); None: the system's OSP base step, else the step its
    /// FMUs' DefaultExperiments agree on.
    pub step: Option<f64>,
    /// `component.variable` (with `*` wildcards) = value in an optional unit, applied
    /// before initialization after the system's parameter bindings.
    pub start_values: Vec<StartValue>,
    pub stimuli: Vec<Stimulus>,
    /// `component.variable` patterns to record; empty: every output of every component.
    pub record: Vec<String>,
    /// Per-component communication steps (patterns), overriding the system's hints.
    pub component_steps: Vec<(String, f64)>,
    /// Where the FMUs are unpacked (default: the system's temporary directory).
    pub work: Option<PathBuf>,
}

/// A value given to parameters or inputs before initialization.
#[derive(Clone, Debug, PartialEq)]
pub struct StartValue {
    pub target: String,
    pub value: Literal,
    /// The unit of a Real value (None: the variable's own unit).
    pub unit: Option<String>,
}

impl StartValue {
    pub fn new(target: &str, value: Literal, unit: Option<&str>) -> Self {
        StartValue {
            target: target.into(),
            value,
            unit: unit.map(str::to_owned),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ty {
    Real,
    Integer,
    Boolean,
}

impl Ty {
    fn name(self) -> &'static str {
        match self {
            Ty::Real => "Real",
            Ty::Integer => "Integer",
            Ty::Boolean => "Boolean",
        }
    }
}

#[derive(Clone, Debug)]
struct VarInfo {
    vr: u32,
    ty: Ty,
    causality: String,
    variability: String,
    unit: Option<String>,
    display: Option<String>,
}

type Vars = Rc<HashMap<String, VarInfo>>;
type Conv = fn(f64) -> f64;

fn vars_of(fmu: &Fmu) -> HashMap<String, VarInfo> {
    fmu.md
        .model_variables
        .variables
        .iter()
        .map(|v| {
            let ty = if v.real.is_some() {
                Ty::Real
            } else if v.integer.is_some() {
                Ty::Integer
            } else {
                Ty::Boolean
            };
            (
                v.name.clone(),
                VarInfo {
                    vr: v.value_reference,
                    ty,
                    causality: v.causality.clone().unwrap_or_else(|| "local".into()),
                    variability: v.variability.clone().unwrap_or_else(|| "continuous".into()),
                    unit: v.real.as_ref().and_then(|r| r.unit.clone()),
                    display: v.real.as_ref().and_then(|r| r.display_unit.clone()),
                },
            )
        })
        .collect()
}

/// A value given in `unit` (None: the variable's own) converted into the unit of `v`;
/// a unit on a non-Real variable is refused. `what` begins the messages.
fn in_unit(
    value: &Literal,
    unit: Option<&str>,
    v: &VarInfo,
    what: &str,
) -> Result<Literal, String> {
    let (u, x) = match (unit, value) {
        (None, l) => return Ok(l.clone()),
        (Some(u), Literal::Real(x)) if v.ty == Ty::Real => (u, *x),
        (Some(u), Literal::Integer(i)) if v.ty == Ty::Real => (u, *i as f64),
        (Some(u), _) => {
            return Err(format!(
                "{what}: a unit (\"{u}\") is given, but the variable is {}",
                v.ty.name()
            ))
        }
    };
    let conv = to_si(u, v.unit.as_deref()).map_err(|e| format!("{what}: {e}"))?;
    Ok(Literal::Real(conv(x)))
}

/// The linear map (factor, offset) from a value in unit `a` of one FMU to unit `b` of
/// another, from their UnitDefinitions (SI value = factor·v + offset): None when the
/// names are equal or either variable has no unit; an error when a unit is not defined
/// or their base units differ.
fn unit_conversion(
    (ma, ua): (&model_description::FmiModelDescription, Option<&str>),
    (mb, ub): (&model_description::FmiModelDescription, Option<&str>),
) -> Result<Option<(f64, f64)>, String> {
    let (Some(ua), Some(ub)) = (ua, ub) else {
        return Ok(None);
    };
    if ua == ub {
        return Ok(None);
    }
    let base = |md: &model_description::FmiModelDescription, u: &str| {
        md.unit_definitions
            .iter()
            .flat_map(|d| &d.units)
            .find(|x| x.name == u)
            .and_then(|x| x.base_unit.clone())
            .ok_or_else(|| {
                format!(
                    "the units differ (\"{ua}\" and \"{ub}\") and {} defines no BaseUnit for \"{u}\", \
                     so the value cannot be converted",
                    md.model_name
                )
            })
    };
    let (ba, bb) = (base(ma, ua)?, base(mb, ub)?);
    let dims = |b: &model_description::xml::XBaseUnit| {
        [b.kg, b.m, b.s, b.a, b.k, b.mol, b.cd, b.rad].map(|e| e.unwrap_or(0))
    };
    if dims(&ba) != dims(&bb) {
        return Err(format!(
            "the units \"{ua}\" and \"{ub}\" have different base units (kg, m, s, A, K, mol, cd, rad \
             exponents {:?} and {:?}): the value cannot be converted",
            dims(&ba),
            dims(&bb)
        ));
    }
    let (fa, oa) = (ba.factor.unwrap_or(1.0), ba.offset.unwrap_or(0.0));
    let (fb, ob) = (bb.factor.unwrap_or(1.0), bb.offset.unwrap_or(0.0));
    // v_b = (fa·v_a + oa − ob) / fb; names for the same unit (N.m and J) pass unchanged
    let (f, o) = (fa / fb, (oa - ob) / fb);
    Ok((f != 1.0 || o != 0.0).then_some((f, o)))
}

/// `*` matches any run of characters.
pub fn glob(pattern: &str, text: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == text;
    }
    let mut rest = text;
    for (i, p) in parts.iter().enumerate() {
        if i == 0 {
            match rest.strip_prefix(p) {
                Some(r) => rest = r,
                None => return false,
            }
        } else if i == parts.len() - 1 {
            return rest.ends_with(p);
        } else {
            match rest.find(p) {
                Some(j) => rest = &rest[j + p.len()..],
                None => return false,
            }
        }
    }
    true
}

/// The index of `vr` in a read list, added if new.
fn slot<T: Copy>(buf: &mut (Vec<u32>, Vec<T>), vr: u32, zero: T) -> usize {
    buf.0.iter().position(|&x| x == vr).unwrap_or_else(|| {
        buf.0.push(vr);
        buf.1.push(zero);
        buf.0.len() - 1
    })
}

/// A whole multiple of `base` within 1e-9 relative, as the multiple.
fn multiple(h: f64, base: f64) -> Option<u64> {
    let m = h / base;
    let r = m.round();
    (r >= 1.0 && (m - r).abs() <= 1e-9 * r).then_some(r as u64)
}

struct Comp {
    slave: Slave,
    vars: Rc<HashMap<String, VarInfo>>,
    every: u64,
    h: f64,
    /// Outputs read every step for the connections: per type, vrs and values.
    link_r: (Vec<u32>, Vec<f64>),
    link_i: (Vec<u32>, Vec<c_int>),
    link_b: (Vec<u32>, Vec<c_int>),
    /// Inputs set when due: vrs, sources and the values to set.
    in_r: (Vec<u32>, Vec<Src>, Vec<f64>),
    in_i: (Vec<u32>, Vec<Src>, Vec<c_int>),
    in_b: (Vec<u32>, Vec<Src>, Vec<c_int>),
    /// Recorded variables: per type, vrs, values and the column of each.
    rec_r: (Vec<u32>, Vec<f64>, Vec<usize>),
    rec_i: (Vec<u32>, Vec<c_int>, Vec<usize>),
    rec_b: (Vec<u32>, Vec<c_int>, Vec<usize>),
}

/// Where an input's value comes from.
#[derive(Clone, Copy, Debug)]
enum Src {
    /// Component, index into its link buffer of the input's type.
    Out(usize, usize),
    /// As Out, for a Real through a LinearTransformation: factor·x + offset.
    Lin(usize, usize, f64, f64),
    /// Index into the stimulus values.
    Stim(usize),
}

impl Comp {
    /// Forget the previous run's wiring (the instance itself is reset separately).
    fn clear(&mut self) {
        self.every = 1;
        self.h = 0.0;
        self.link_r = Default::default();
        self.link_i = Default::default();
        self.link_b = Default::default();
        self.in_r = Default::default();
        self.in_i = Default::default();
        self.in_b = Default::default();
        self.rec_r = Default::default();
        self.rec_i = Default::default();
        self.rec_b = Default::default();
    }
}

fn new_comp(slave: Slave, vars: Rc<HashMap<String, VarInfo>>) -> Comp {
    Comp {
        slave,
        vars,
        every: 1,
        h: 0.0,
        link_r: Default::default(),
        link_i: Default::default(),
        link_b: Default::default(),
        in_r: Default::default(),
        in_i: Default::default(),
        in_b: Default::default(),
        rec_r: Default::default(),
        rec_i: Default::default(),
        rec_b: Default::default(),
    }
}

fn set_literal(
    c: &mut Slave,
    name: &str,
    v: &VarInfo,
    lit: &Literal,
    origin: &str,
) -> Result<(), String> {
    let who = || format!("{origin}: {}.{name}", c.name);
    if !matches!(v.causality.as_str(), "parameter" | "input") {
        return Err(format!(
            "{}: is {} {} and cannot be given a value (only parameters and inputs)",
            who(),
            if v.causality.starts_with(['a', 'e', 'i', 'o', 'u']) {
                "an"
            } else {
                "a"
            },
            v.causality
        ));
    }
    let as_int = |x: f64| -> Result<i64, String> {
        if x.fract() == 0.0 && x.abs() < 2f64.powi(31) {
            Ok(x as i64)
        } else {
            Err(format!("{}: {x} is not an integer", who()))
        }
    };
    let r = match (v.ty, lit) {
        (Ty::Real, Literal::Real(x)) => c.set_reals(&[v.vr], &[*x]),
        (Ty::Real, Literal::Integer(i)) => c.set_reals(&[v.vr], &[*i as f64]),
        (Ty::Integer, Literal::Integer(i)) => c.set_integers(&[v.vr], &[*i as c_int]),
        (Ty::Integer, Literal::Real(x)) => c.set_integers(&[v.vr], &[as_int(*x)? as c_int]),
        (Ty::Boolean, Literal::Boolean(b)) => c.set_booleans(&[v.vr], &[*b as c_int]),
        // 0 and 1 are what Booleans are in FMI and in every CSV; any other integer is refused
        (Ty::Boolean, Literal::Integer(i @ (0 | 1))) => c.set_booleans(&[v.vr], &[*i as c_int]),
        (ty, lit) => {
            return Err(format!(
                "{}: is {} and cannot take the value {lit}",
                who(),
                ty.name()
            ))
        }
    };
    r.map_err(|e| format!("{origin}: {e}"))
}

/// The recording's columns, reserved for the whole run: a stop time typed wrongly
/// (`1e9` for `1e3`) is an error naming the memory it needs, never an aborted process.
fn recording(columns: usize, steps: usize, stop: f64) -> Result<Vec<Vec<f64>>, String> {
    let refuse = || {
        let bytes = (columns as f64) * (steps as f64 + 1.0) * 8.0;
        format!(
            "stop time {stop} s: recording {} samples of {columns} variables needs {:.3e} bytes \
             ({:.1} GiB) of memory, which cannot be had; record fewer variables (--record) or \
             check the stop time",
            steps as f64 + 1.0,
            bytes,
            bytes / (1u64 << 30) as f64
        )
    };
    let samples = steps.checked_add(1).ok_or_else(refuse)?;
    // the total must fit the address space, and be had as one block, before any column is
    // reserved: under Linux's overcommit each column alone may be granted and the process
    // killed later as the run fills them; one block beyond RAM and swap is refused at once
    // (the probe's pages are never touched, so it costs no memory)
    let total = columns
        .checked_mul(samples)
        .and_then(|v| v.checked_mul(8))
        .filter(|&b| b <= isize::MAX as usize)
        .ok_or_else(refuse)?;
    Vec::<u8>::new()
        .try_reserve_exact(total)
        .map_err(|_| refuse())?;
    let mut cols = Vec::new();
    cols.try_reserve_exact(columns).map_err(|_| refuse())?;
    for _ in 0..columns {
        let mut c: Vec<f64> = Vec::new();
        c.try_reserve_exact(samples).map_err(|_| refuse())?;
        cols.push(c);
    }
    Ok(cols)
}

/// Run `spec` on `system` and return what was recorded (loads the FMUs for this run).
pub fn simulate(system: &System, spec: &RunSpec) -> Result<Results, String> {
    Simulation::new(system, spec.work.as_deref())?.run(spec)
}

/// A system with its FMUs loaded and instantiated once, for many runs (each run after
/// the first resets every instance with fmi2Reset): what a sweep's worker keeps.
pub struct Simulation<'s> {
    // drop order: the instances, then their libraries, then the unpacked files, then
    // the system (and its unpacked archive)
    comps: Vec<Comp>,
    _fmus: HashMap<PathBuf, (Rc<Fmu>, Vars)>,
    _work: TempDir,
    runs: usize,
    system: SysRef<'s>,
}

/// The system a simulation runs: borrowed, or owned by it (`Simulation::owned`).
enum SysRef<'s> {
    Borrowed(&'s System),
    Owned(Box<System>),
}

impl SysRef<'_> {
    fn get(&self) -> &System {
        match self {
            SysRef::Borrowed(s) => s,
            SysRef::Owned(s) => s,
        }
    }
}

impl Simulation<'static> {
    /// As `new`, the simulation keeping the system: nothing borrowed, so it can live in
    /// a long-lived object (the Python package's `System`).
    pub fn owned(system: System, work: Option<&std::path::Path>) -> Result<Self, String> {
        Self::build(SysRef::Owned(Box::new(system)), work)
    }
}

impl<'s> Simulation<'s> {
    pub fn new(system: &'s System, work: Option<&std::path::Path>) -> Result<Self, String> {
        Self::build(SysRef::Borrowed(system), work)
    }

    /// The system this simulation runs.
    pub fn system(&self) -> &System {
        self.system.get()
    }

    /// How many runs were started on these instances.
    pub fn runs(&self) -> usize {
        self.runs
    }

    fn build(sysref: SysRef<'s>, work: Option<&std::path::Path>) -> Result<Self, String> {
        let system = sysref.get();
        let work = TempDir::new_in(work, "fmus")?;
        // one loaded library per FMU file
        let mut fmus: HashMap<PathBuf, (Rc<Fmu>, Vars)> = HashMap::new();
        let mut comps: Vec<Comp> = Vec::new();
        for (i, c) in system.components.iter().enumerate() {
            let (fmu, vars) = match fmus.get(&c.fmu) {
                Some(x) => x.clone(),
                None => {
                    let f = Fmu::load(&c.fmu, &work.0.join(format!("fmu{i}")))
                        .map_err(|e| format!("ssd:Component \"{}\": {e}", c.name))?;
                    let v = Rc::new(vars_of(&f));
                    fmus.insert(c.fmu.clone(), (f.clone(), v.clone()));
                    (f, v)
                }
            };
            for (name, kind, ty, unit) in &c.connectors {
                let Some(v) = vars.get(name) else {
                    return Err(format!(
                    "ssd:Component \"{}\": ssd:Connector \"{name}\": {} has no variable \"{name}\"",
                    c.name, fmu.md.model_name
                ));
                };
                if kind != &v.causality {
                    return Err(format!(
                    "ssd:Component \"{}\": ssd:Connector \"{name}\" has kind \"{kind}\", but the FMU's variable is a {}",
                    c.name, v.causality
                ));
                }
                if let Some(u) = unit {
                    if Some(u.as_str()) != v.unit.as_deref() {
                        return Err(format!(
                            "ssd:Component \"{}\": ssd:Connector \"{name}\" declares the unit \"{u}\", but \
                             the FMU's variable is in {}: this master does not convert units on \
                             connections; declare the FMU's unit (or none)",
                            c.name,
                            v.unit.as_deref().map_or("no unit".to_owned(), |x| format!("\"{x}\""))
                        ));
                    }
                }
                if let Some(t) = ty {
                    if *t != v.ty.name() {
                        return Err(format!(
                        "ssd:Component \"{}\": ssd:Connector \"{name}\" is declared {t}, but the FMU's variable is {}",
                        c.name,
                        v.ty.name()
                    ));
                    }
                }
            }
            comps.push(new_comp(Slave::new(&fmu, &c.name)?, vars));
        }
        Ok(Simulation {
            comps,
            _fmus: fmus,
            _work: work,
            runs: 0,
            system: sysref,
        })
    }

    /// One run of `spec`.
    pub fn run(&mut self, spec: &RunSpec) -> Result<Results, String> {
        let system = self.system.get();
        if self.runs > 0 {
            for c in self.comps.iter_mut() {
                c.slave.reset()?;
                c.clear();
            }
        }
        self.runs += 1;
        let comps = &mut self.comps;
        let index: HashMap<&str, usize> = system
            .components
            .iter()
            .enumerate()
            .map(|(i, c)| (c.name.as_str(), i))
            .collect();
        let lookup =
            |comps: &[Comp], path: &str, what: &str| -> Result<(usize, String, VarInfo), String> {
                let Some((c, v)) = path.split_once('.') else {
                    return Err(format!("{what} \"{path}\": name it component.variable"));
                };
                let Some(&ci) = index.get(c) else {
                    return Err(format!(
                        "{what} \"{path}\": the system has no component \"{c}\""
                    ));
                };
                let Some(info) = comps[ci].vars.get(v) else {
                    return Err(format!(
                        "{what} \"{path}\": {} has no variable \"{v}\"",
                        comps[ci].slave.fmu.md.model_name
                    ));
                };
                Ok((ci, v.to_owned(), info.clone()))
            };
        // every component.variable the patterns match
        let expand = |comps: &[Comp], pattern: &str, what: &str| -> Result<Vec<String>, String> {
            if !pattern.contains('*') {
                lookup(comps, pattern, what)?;
                return Ok(vec![pattern.to_owned()]);
            }
            let mut out = Vec::new();
            for (i, c) in system.components.iter().enumerate() {
                let mut names: Vec<&String> = comps[i].vars.keys().collect();
                names.sort();
                for v in names {
                    let full = format!("{}.{v}", c.name);
                    if glob(pattern, &full) {
                        out.push(full);
                    }
                }
            }
            if out.is_empty() {
                return Err(format!(
                    "{what} \"{pattern}\" matches no variable of the system"
                ));
            }
            Ok(out)
        };

        // Steps.
        let base = match spec.step.or(system.base_step) {
            Some(h) => h,
            None => {
                let hs: Vec<f64> = comps
                    .iter()
                    .filter_map(|c| {
                        c.slave
                            .fmu
                            .md
                            .default_experiment
                            .as_ref()
                            .and_then(|d| d.step_size)
                    })
                    .collect();
                match hs.first() {
                Some(&h) if hs.len() == comps.len() && hs.iter().all(|&x| x == h) => h,
                _ => {
                    return Err(
                        "the system gives no base step (no OSP FixedStepAlgorithm annotation) and its FMUs' \
                         default step sizes differ or are missing: give a step"
                            .into(),
                    )
                }
            }
            }
        };
        if !(base.is_finite() && base > 0.0) {
            return Err(format!("the base step {base} s must be finite and > 0"));
        }
        for (i, c) in system.components.iter().enumerate() {
            let mut h = c.step_hint.unwrap_or(base);
            for (pat, hs) in &spec.component_steps {
                if glob(pat, &c.name) {
                    h = *hs;
                }
            }
            let Some(m) = multiple(h, base) else {
                return Err(format!(
                "ssd:Component \"{}\": its step {h} s is not a whole multiple of the base step {base} s",
                c.name
            ));
            };
            comps[i].every = m;
            comps[i].h = m as f64 * base;
        }
        let stop = spec
            .stop_time
            .or(system.stop_time)
            .ok_or("no stop time: the system's DefaultExperiment gives none, so the run must")?;
        let n = match (stop - system.start_time) / base {
            x if x.is_finite() && x >= 0.0 && (x - x.round()).abs() <= 1e-9 * x.max(1.0) => {
                x.round() as usize
            }
            _ => {
                return Err(format!(
                    "the run from {} s to {stop} s is not a whole number of base steps of {base} s",
                    system.start_time
                ))
            }
        };

        // Connections: output -> input, same type, one source per input.
        let mut sources: HashMap<(usize, String), String> = HashMap::new();
        struct Link {
            from: (usize, Ty, usize),
            to: (usize, VarInfo),
            /// LinearTransformation (factor, offset) of a Real connection
            lin: Option<(f64, f64)>,
        }
        let mut links: Vec<Link> = Vec::new();
        for c in &system.connections {
            let what = format!(
                "ssd:Connection {}.{} -> {}.{}",
                c.from.0, c.from.1, c.to.0, c.to.1
            );
            let (a, _, va) = lookup(comps, &format!("{}.{}", c.from.0, c.from.1), &what)?;
            let (b, _, vb) = lookup(comps, &format!("{}.{}", c.to.0, c.to.1), &what)?;
            if c.linear.is_some() && va.ty != Ty::Real {
                return Err(format!(
                    "{what}: a LinearTransformation applies to Real connections, and this one is {}",
                    va.ty.name()
                ));
            }
            if va.causality != "output" {
                return Err(format!(
                    "{what}: {}.{} is a {}, not an output",
                    c.from.0, c.from.1, va.causality
                ));
            }
            if vb.causality != "input" {
                return Err(format!(
                    "{what}: {}.{} is a {}, not an input",
                    c.to.0, c.to.1, vb.causality
                ));
            }
            if va.ty != vb.ty {
                return Err(format!(
                    "{what}: the types differ ({} is {}, {} is {})",
                    c.from.1,
                    va.ty.name(),
                    c.to.1,
                    vb.ty.name()
                ));
            }
            // different units: converted through the FMUs' unit definitions, or refused
            let conv = if c.linear.is_some() || c.suppress_unit_conversion {
                None
            } else {
                unit_conversion(
                    (&comps[a].slave.fmu.md, va.unit.as_deref()),
                    (&comps[b].slave.fmu.md, vb.unit.as_deref()),
                )
                .map_err(|e| format!("{what}: {e}"))?
            };
            let src = format!("{}.{}", c.from.0, c.from.1);
            if let Some(other) = sources.insert((b, c.to.1.clone()), src.clone()) {
                return Err(format!(
                    "{what}: the input {}.{} has two sources ({other} and {src})",
                    c.to.0, c.to.1
                ));
            }
            let k = match va.ty {
                Ty::Real => slot(&mut comps[a].link_r, va.vr, 0.0),
                Ty::Integer => slot(&mut comps[a].link_i, va.vr, 0),
                Ty::Boolean => slot(&mut comps[a].link_b, va.vr, 0),
            };
            links.push(Link {
                from: (a, va.ty, k),
                to: (b, vb),
                lin: c.linear.or(conv),
            });
        }
        for l in &links {
            let (b, v) = (l.to.0, &l.to.1);
            let src = match l.lin {
                Some((f, o)) => Src::Lin(l.from.0, l.from.2, f, o),
                None => Src::Out(l.from.0, l.from.2),
            };
            match v.ty {
                Ty::Real => {
                    comps[b].in_r.0.push(v.vr);
                    comps[b].in_r.1.push(src);
                    comps[b].in_r.2.push(0.0);
                }
                Ty::Integer => {
                    comps[b].in_i.0.push(v.vr);
                    comps[b].in_i.1.push(src);
                    comps[b].in_i.2.push(0);
                }
                Ty::Boolean => {
                    comps[b].in_b.0.push(v.vr);
                    comps[b].in_b.1.push(src);
                    comps[b].in_b.2.push(0);
                }
            }
        }

        // Stimuli: unconnected inputs or tunable parameters.
        // (component, target variable, unit conversion)
        let mut stims: Vec<(usize, VarInfo, Conv)> = Vec::new();
        for (si, s) in spec.stimuli.iter().enumerate() {
            let what = format!("stimulus {}", s.target);
            s.shape.check().map_err(|e| format!("{what}: {e}"))?;
            let (ci, var, v) = lookup(comps, &s.target, "stimulus")?;
            let settable_in_run = v.causality == "input"
                || (v.causality == "parameter" && v.variability == "tunable");
            if !settable_in_run {
                return Err(format!(
                    "{what}: {} is a {} {}; a stimulus drives an input or a tunable parameter",
                    var, v.variability, v.causality
                ));
            }
            if let Some(src) = sources.get(&(ci, var.clone())) {
                return Err(format!(
                "{what}: the input has two sources (the connection from {src} and this stimulus)"
            ));
            }
            if spec.stimuli[..si].iter().any(|o| o.target == s.target) {
                return Err(format!("{what}: the input has two stimuli"));
            }
            let conv = match &s.unit {
                Some(u) => to_si(u, v.unit.as_deref()).map_err(|e| format!("{what}: {e}"))?,
                None => |x| x,
            };
            if v.ty != Ty::Real && s.unit.is_some() {
                return Err(format!("{what}: an {} input takes no unit", v.ty.name()));
            }
            let src = Src::Stim(stims.len());
            match v.ty {
                Ty::Real => {
                    comps[ci].in_r.0.push(v.vr);
                    comps[ci].in_r.1.push(src);
                    comps[ci].in_r.2.push(0.0);
                }
                Ty::Integer => {
                    comps[ci].in_i.0.push(v.vr);
                    comps[ci].in_i.1.push(src);
                    comps[ci].in_i.2.push(0);
                }
                Ty::Boolean => {
                    comps[ci].in_b.0.push(v.vr);
                    comps[ci].in_b.1.push(src);
                    comps[ci].in_b.2.push(0);
                }
            }
            stims.push((ci, v, conv));
        }
        let stim_value = |si: usize, k: usize, t: f64| -> f64 {
            let s = &spec.stimuli[si];
            (stims[si].2)(s.shape.value(k, t))
        };
        let check_int = |si: usize, x: f64| -> Result<c_int, String> {
            if x.fract() == 0.0 && x.abs() < 2f64.powi(31) {
                Ok(x as c_int)
            } else {
                Err(format!(
                    "stimulus {}: {x} is not an integer (the input is {})",
                    spec.stimuli[si].target,
                    stims[si].1.ty.name()
                ))
            }
        };

        // Recording.
        let mut names = vec!["time".to_string()];
        let mut units = vec![(Some("s".to_string()), None)];
        let patterns: Vec<String> = if spec.record.is_empty() {
            let mut v = Vec::new();
            for (i, c) in system.components.iter().enumerate() {
                let mut outs: Vec<(&String, &VarInfo)> = comps[i]
                    .vars
                    .iter()
                    .filter(|(_, v)| v.causality == "output")
                    .collect();
                outs.sort_by_key(|(_, v)| v.vr);
                v.extend(outs.iter().map(|(n, _)| format!("{}.{n}", c.name)));
            }
            v
        } else {
            spec.record.clone()
        };
        for p in &patterns {
            for full in expand(comps, p, "record")? {
                if names.contains(&full) {
                    continue;
                }
                let (ci, _, v) = lookup(comps, &full, "record")?;
                let col = names.len();
                names.push(full);
                units.push((v.unit.clone(), v.display.clone()));
                match v.ty {
                    Ty::Real => {
                        comps[ci].rec_r.0.push(v.vr);
                        comps[ci].rec_r.1.push(0.0);
                        comps[ci].rec_r.2.push(col);
                    }
                    Ty::Integer => {
                        comps[ci].rec_i.0.push(v.vr);
                        comps[ci].rec_i.1.push(0);
                        comps[ci].rec_i.2.push(col);
                    }
                    Ty::Boolean => {
                        comps[ci].rec_b.0.push(v.vr);
                        comps[ci].rec_b.1.push(0);
                        comps[ci].rec_b.2.push(col);
                    }
                }
            }
        }
        let mut cols = recording(names.len(), n, stop)?;

        // Initialization.
        let t0 = system.start_time;
        for c in comps.iter_mut() {
            c.slave.setup(t0)?;
            c.slave.enter_init()?;
        }
        for b in &system.bindings {
            let ci = index[b.component.as_str()];
            let Some(v) = comps[ci].vars.get(&b.variable).cloned() else {
                return Err(format!(
                    "{}: {} has no variable \"{}\"",
                    b.origin, comps[ci].slave.fmu.md.model_name, b.variable
                ));
            };
            let what = format!("{}: parameter \"{}.{}\"", b.origin, b.component, b.variable);
            let value = in_unit(&b.value, b.unit.as_deref(), &v, &what)?;
            set_literal(&mut comps[ci].slave, &b.variable, &v, &value, &b.origin)?;
        }
        for sv in &spec.start_values {
            for full in expand(comps, &sv.target, "start value")? {
                let (ci, var, v) = lookup(comps, &full, "start value")?;
                // the connection sets the input before the first step: the value would be lost
                if let Some(src) = sources.get(&(ci, var.clone())) {
                    return Err(format!(
                        "start value {full}: the input is fed by the connection {src} -> {full}, \
                         which would overwrite the value before the first step"
                    ));
                }
                let lit = in_unit(
                    &sv.value,
                    sv.unit.as_deref(),
                    &v,
                    &format!("start value {full}"),
                )?;
                set_literal(&mut comps[ci].slave, &var, &v, &lit, "start value")?;
            }
        }
        let mut stim_vals: Vec<f64> = (0..stims.len()).map(|si| stim_value(si, 0, t0)).collect();
        for (si, (ci, v, _)) in stims.iter().enumerate() {
            let x = stim_vals[si];
            let c = &mut comps[*ci].slave;
            match v.ty {
                Ty::Real => c.set_reals(&[v.vr], &[x])?,
                Ty::Integer => c.set_integers(&[v.vr], &[check_int(si, x)?])?,
                Ty::Boolean => c.set_booleans(&[v.vr], &[(x != 0.0) as c_int])?,
            }
        }
        // Settle the connections: each pass moves values one hop; stop when nothing changes.
        let mut last: Vec<Option<u64>> = vec![None; links.len()];
        let mut settled = links.is_empty();
        for _ in 0..=comps.len() + 1 {
            let mut changed = false;
            for (li, l) in links.iter().enumerate() {
                let (a, ty, _) = l.from;
                let src_vr = match ty {
                    Ty::Real => comps[a].link_r.0[l.from.2],
                    Ty::Integer => comps[a].link_i.0[l.from.2],
                    Ty::Boolean => comps[a].link_b.0[l.from.2],
                };
                let bits = match ty {
                    Ty::Real => {
                        let mut x = [0.0];
                        comps[a].slave.get_reals(&[src_vr], &mut x)?;
                        x[0].to_bits()
                    }
                    Ty::Integer => {
                        let mut x = [0];
                        comps[a].slave.get_integers(&[src_vr], &mut x)?;
                        x[0] as u64
                    }
                    Ty::Boolean => {
                        let mut x = [0];
                        comps[a].slave.get_booleans(&[src_vr], &mut x)?;
                        (x[0] != 0) as u64
                    }
                };
                if last[li] == Some(bits) {
                    continue;
                }
                changed = true;
                last[li] = Some(bits);
                let (b, v) = (l.to.0, &l.to.1);
                let dst = &mut comps[b].slave;
                match ty {
                    Ty::Real => {
                        let x = f64::from_bits(bits);
                        let x = l.lin.map_or(x, |(f, o)| f * x + o);
                        dst.set_reals(&[v.vr], &[x])?
                    }
                    Ty::Integer => dst.set_integers(&[v.vr], &[bits as c_int])?,
                    Ty::Boolean => dst.set_booleans(&[v.vr], &[bits as c_int])?,
                }
            }
            if !changed {
                settled = true;
                break;
            }
        }
        if !settled {
            return Err(
            "initialization does not settle: the connections keep changing (an algebraic loop through outputs \
             that depend on inputs at initialization)"
                .into(),
        );
        }
        let mut warnings = Vec::new();
        for c in comps.iter_mut() {
            c.slave.exit_init()?;
            for w in c.slave.take_warnings() {
                warnings.push(format!("initialization, {}: {w}", c.slave.name));
            }
        }

        // Stepping.
        let mut first_step = vec![true; comps.len()];
        for k in 0..=n {
            let t = t0 + k as f64 * base;
            // A component's outputs are read at its own communication points only: after
            // a step of m base steps they become visible when that step ends, and hold
            // (sampled) until its next one.
            for c in comps.iter_mut() {
                if !(k as u64).is_multiple_of(c.every) {
                    continue;
                }
                if !c.link_r.0.is_empty() {
                    c.slave.get_reals(&c.link_r.0, &mut c.link_r.1)?;
                }
                if !c.link_i.0.is_empty() {
                    c.slave.get_integers(&c.link_i.0, &mut c.link_i.1)?;
                }
                if !c.link_b.0.is_empty() {
                    c.slave.get_booleans(&c.link_b.0, &mut c.link_b.1)?;
                }
            }
            for (si, v) in stim_vals.iter_mut().enumerate() {
                *v = stim_value(si, k, t);
            }
            for ci in 0..comps.len() {
                if !(k as u64).is_multiple_of(comps[ci].every) {
                    continue;
                }
                for j in 0..comps[ci].in_r.1.len() {
                    comps[ci].in_r.2[j] = match comps[ci].in_r.1[j] {
                        Src::Out(a, x) => comps[a].link_r.1[x],
                        Src::Lin(a, x, f, o) => f * comps[a].link_r.1[x] + o,
                        Src::Stim(s) => stim_vals[s],
                    };
                }
                for j in 0..comps[ci].in_i.1.len() {
                    comps[ci].in_i.2[j] = match comps[ci].in_i.1[j] {
                        // Lin is refused on Integer connections when the links are made
                        Src::Out(a, x) | Src::Lin(a, x, ..) => comps[a].link_i.1[x],
                        Src::Stim(s) => check_int(s, stim_vals[s])?,
                    };
                }
                for j in 0..comps[ci].in_b.1.len() {
                    comps[ci].in_b.2[j] = match comps[ci].in_b.1[j] {
                        Src::Out(a, x) | Src::Lin(a, x, ..) => comps[a].link_b.1[x],
                        Src::Stim(s) => (stim_vals[s] != 0.0) as c_int,
                    };
                }
                let c = &mut comps[ci];
                if !c.in_r.0.is_empty() {
                    c.slave.set_reals(&c.in_r.0, &c.in_r.2)?;
                }
                if !c.in_i.0.is_empty() {
                    c.slave.set_integers(&c.in_i.0, &c.in_i.2)?;
                }
                if !c.in_b.0.is_empty() {
                    c.slave.set_booleans(&c.in_b.0, &c.in_b.2)?;
                }
            }
            cols[0].push(t);
            // recorded values likewise: read at the component's communication points, held between
            for c in comps.iter_mut() {
                let due = (k as u64).is_multiple_of(c.every);
                if !c.rec_r.0.is_empty() {
                    if due {
                        c.slave.get_reals(&c.rec_r.0, &mut c.rec_r.1)?;
                    }
                    for (x, &col) in c.rec_r.1.iter().zip(&c.rec_r.2) {
                        cols[col].push(*x);
                    }
                }
                if !c.rec_i.0.is_empty() {
                    if due {
                        c.slave.get_integers(&c.rec_i.0, &mut c.rec_i.1)?;
                    }
                    for (x, &col) in c.rec_i.1.iter().zip(&c.rec_i.2) {
                        cols[col].push(*x as f64);
                    }
                }
                if !c.rec_b.0.is_empty() {
                    if due {
                        c.slave.get_booleans(&c.rec_b.0, &mut c.rec_b.1)?;
                    }
                    for (x, &col) in c.rec_b.1.iter().zip(&c.rec_b.2) {
                        cols[col].push((*x != 0) as u8 as f64);
                    }
                }
            }
            if k == n {
                break;
            }
            for (ci, c) in comps.iter_mut().enumerate() {
                if !(k as u64).is_multiple_of(c.every) {
                    continue;
                }
                match c.slave.do_step(t, c.h) {
                    Ok(false) => {}
                    Ok(true) => {
                        for w in c.slave.take_warnings() {
                            // our FMUs say when within the step; others get the step's start
                            warnings.push(if w.starts_with("t = ") {
                                format!("{}: {w}", c.slave.name)
                            } else {
                                format!("{}, step from t = {t:.6} s: {w}", c.slave.name)
                            });
                        }
                    }
                    Err(e) if first_step[ci] => {
                        return Err(format!(
                            "ssd:Component \"{}\" refused its communication step of {} s: {e}",
                            c.slave.name, c.h
                        ))
                    }
                    Err(e) => return Err(format!("at t = {t} s: {e}")),
                }
                first_step[ci] = false;
            }
        }
        for c in comps.iter_mut() {
            c.slave.terminate()?;
        }
        let components = system
            .components
            .iter()
            .zip(comps.iter())
            .map(|(d, c)| ComponentInfo {
                name: d.name.clone(),
                model: c.slave.fmu.md.model_name.clone(),
                guid: c.slave.fmu.md.guid.clone(),
                source: d.source.clone(),
                step: c.h,
            })
            .collect();
        Ok(Results {
            names,
            cols,
            units,
            warnings,
            components,
            base_step: base,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glob_and_multiples() {
        assert!(glob("plant_*.theta", "plant_index.theta"));
        assert!(!glob("plant_*.theta", "plant_index.omega"));
        assert!(glob("*.kind", "ctrl_thumb.kind"));
        assert!(glob("a*b*c", "aXXbYYc") && !glob("a*b*c", "aXXbYY"));
        assert_eq!(multiple(0.005, 0.001), Some(5));
        assert_eq!(multiple(0.0051, 0.001), None);
        assert_eq!(multiple(0.0005, 0.001), None);
    }
}
