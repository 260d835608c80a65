//! Experiment files (TOML): what a user writes to run a system, without Rust.
//!
//! One convention throughout: a bare number is in the variable's own (SI) unit as the
//! FMU declares it (rad, K, A, kg, N.m) and times are in seconds; any value may instead
//! be a string with its unit, "20 deg", "24 degC", "50 g", "500 ms". Events happen at
//! sample indices: a time must be a whole number of base steps. Unknown keys, wrong
//! types, non-integer integers and contradictory settings are refused with the file,
//! line and field named. docs/experiment-files.md is the reference.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cosim::evaluate::{Kind, Metric, Reference};
use cosim::{Literal, Shape, StartValue, Stimulus};
use serde::Deserialize;

/// A number in the variable's unit (or seconds), or "<number> <unit>".
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(untagged)]
pub enum Quantity {
    Number(f64),
    Text(String),
}

/// A start value: a Boolean, an integer, a real, or "<number> <unit>".
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(untagged)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Real(f64),
    Text(String),
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct File {
    /// Short name: file names of the CSVs and plots (default: the file's stem).
    pub id: Option<String>,
    pub title: String,
    /// The system: an .ssp file, looked up in the dist directory unless it is a path.
    pub system: String,
    /// The run's length (every kind but "observers", whose runs last their periods).
    pub duration: Option<Quantity>,
    /// The base communication step (default: the system's).
    pub step: Option<Quantity>,
    /// Per-component communication steps ("component pattern" = step).
    #[serde(default)]
    pub component_steps: BTreeMap<String, Quantity>,
    /// A built-in report section: "observers" (Exp. a) or "hand" (Exp. e).
    pub kind: Option<String>,
    /// One run per entry, setting `kind` of every AnftsmcController component.
    pub controllers: Option<Vec<String>>,
    /// One run per entry, each with its own start values (instead of `controllers`).
    #[serde(default)]
    pub variant: Vec<Variant>,
    /// Start values of every run, by component.variable (wildcards allowed).
    #[serde(default)]
    pub start: BTreeMap<String, Value>,
    #[serde(default)]
    pub stimulus: Vec<StimulusSpec>,
    /// Extra variables to record (every output is recorded anyway).
    #[serde(default)]
    pub record: Vec<String>,
    #[serde(default)]
    pub metric: Vec<MetricSpec>,
    #[serde(default)]
    pub plot: Vec<PlotSpec>,
    /// Claims of the paper and the metric that tests each (the report says whether it holds).
    #[serde(default)]
    pub claim: Vec<Claim>,
    pub observers: Option<ObserversSpec>,
    /// Drawings of a hand run: "figure" (the hand at the end of each posture window) and
    /// "animation" (a GIF of the run).
    #[serde(default)]
    pub draw: Vec<String>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    pub label: String,
    #[serde(default)]
    pub start: BTreeMap<String, Value>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct StimulusSpec {
    /// component.variable: an unconnected input or a tunable parameter.
    pub target: String,
    /// The unit of every value below (default: the variable's own).
    pub unit: Option<String>,
    pub constant: Option<f64>,
    pub steps: Option<StepsSpec>,
    pub pulses: Option<Vec<PulseSpec>>,
    pub sinusoid: Option<SinusoidSpec>,
    pub table: Option<TableSpec>,
    pub ramp: Option<RampSpec>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct RampSpec {
    /// `initial` up to `from`, a straight line to `final` at `to`, `final` after.
    pub from: Quantity,
    pub to: Quantity,
    pub initial: f64,
    #[serde(rename = "final")]
    pub final_value: f64,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct StepsSpec {
    pub levels: Vec<f64>,
    /// How long each level holds.
    pub every: Quantity,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct PulseSpec {
    pub from: Quantity,
    pub to: Quantity,
    pub value: f64,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct SinusoidSpec {
    pub amplitude: f64,
    pub offset: f64,
    pub period: Quantity,
    /// 0: the value; 1, 2, 3: its time derivatives (for a controller's bypass inputs).
    #[serde(default)]
    pub derivative: u8,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Times from which each value holds (ascending).
    pub at: Vec<Quantity>,
    pub values: Vec<f64>,
    /// The value before the first time (default 0).
    #[serde(default)]
    pub before: f64,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct MetricSpec {
    pub name: String,
    /// step, tracking, peak_error, rmse, control_tv, max, min, value_at, first_true, true_from,
    /// all_true
    pub kind: String,
    pub signal: String,
    /// A recorded component.variable, or a value ("20 deg").
    pub reference: Option<Value>,
    pub window: Option<[Quantity; 2]>,
    pub windows: Option<Vec<[Quantity; 2]>>,
    /// step: the settling band (default 0.5 deg) and the steady-state window (default 2 s).
    pub band: Option<Quantity>,
    pub steady: Option<Quantity>,
    /// value_at: the time.
    pub at: Option<Quantity>,
    /// The unit to report in (default: the signal's display unit).
    pub unit: Option<String>,
    #[serde(default)]
    pub informative: bool,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    pub title: String,
    pub panel: Vec<PanelSpec>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct PanelSpec {
    pub title: String,
    /// Signals drawn for every run (the first run only for a reference drawn in black).
    #[serde(default)]
    pub signals: Vec<String>,
    #[serde(default)]
    pub reference: Option<String>,
    /// Draw signal − reference instead.
    #[serde(default)]
    pub error: bool,
    pub unit: Option<String>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    pub text: String,
    /// The metric's row name (a prefix matches; end with " |" for an exact name).
    pub metric: String,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct ObserversSpec {
    /// Periods P of u = 0.2 - 0.2 cos(2 pi t / P) A.
    pub periods: Vec<Quantity>,
    pub periods_per_run: f64,
    /// Nominal model d3theta = a0 + a1 theta + a2 dtheta + a3 ddtheta + g_n u (theta in deg).
    pub nominal: [f64; 5],
    /// The identification run, [period, duration]: the plant driven by the same u with
    /// this period, and the nominal model identified from it (SVF least squares) beside
    /// `nominal` in the report.
    #[serde(default)]
    pub identify: Option<[Quantity; 2]>,
}

/// Where in the text `needle` first appears, as "line N".
pub fn line_of(text: &str, needle: &str) -> String {
    text.lines()
        .position(|l| l.contains(needle))
        .map(|i| format!("line {}", i + 1))
        .unwrap_or_else(|| "(no line)".into())
}

/// As `line_of`, for the first line with `needle` at or after the first line with
/// `anchor` (a field inside the table that `anchor` opens, such as a metric's window).
pub fn line_after(text: &str, anchor: &str, needle: &str) -> String {
    let start = text.lines().position(|l| l.contains(anchor)).unwrap_or(0);
    text.lines()
        .enumerate()
        .skip(start)
        .find(|(_, l)| l.contains(needle))
        .map(|(i, _)| format!("line {}", i + 1))
        .unwrap_or_else(|| line_of(text, anchor))
}

/// "5 deg" → (5, Some("deg")); 5 → (5, None).
pub fn split_unit(q: &Quantity) -> Result<(f64, Option<String>), String> {
    match q {
        Quantity::Number(x) => Ok((*x, None)),
        Quantity::Text(t) => {
            let t = t.trim();
            let cut = t
                .find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))
                .unwrap_or(t.len());
            let (num, unit) = t.split_at(cut);
            let x: f64 = num
                .trim()
                .parse()
                .map_err(|_| format!("\"{t}\" is not \"<number> <unit>\""))?;
            let unit = unit.trim();
            Ok((x, (!unit.is_empty()).then(|| unit.to_owned())))
        }
    }
}

/// A time in seconds (a bare number, or with s / ms); "end" is the end of the run
/// (infinity: a window to "end" includes the last sample).
pub fn seconds(q: &Quantity) -> Result<f64, String> {
    if matches!(q, Quantity::Text(t) if t.trim() == "end") {
        return Ok(f64::INFINITY);
    }
    let (x, u) = split_unit(q)?;
    let t = match u.as_deref() {
        None | Some("s") => x,
        Some("ms") => x / 1000.0,
        Some("min") => x * 60.0,
        Some(other) => return Err(format!("\"{other}\" is not a unit of time (s, ms, min)")),
    };
    if !t.is_finite() || t < 0.0 {
        return Err(format!("{t} s: a time must be finite and >= 0"));
    }
    Ok(t)
}

/// A time that must be finite ("end" is not allowed here).
pub fn finite_seconds(q: &Quantity) -> Result<f64, String> {
    let t = seconds(q)?;
    if t.is_infinite() {
        return Err("\"end\" is only allowed as the end of a window".into());
    }
    Ok(t)
}

/// A time as a sample index: it must be a whole number of steps.
pub fn sample(q: &Quantity, ts: f64) -> Result<usize, String> {
    let t = finite_seconds(q)?;
    let k = t / ts;
    if (k - k.round()).abs() > 1e-9 * k.max(1.0) {
        return Err(format!(
            "{t} s is not a whole number of {} ms steps (events happen at samples)",
            ts * 1e3
        ));
    }
    Ok(k.round() as usize)
}

/// An observers experiment: (periods, periods per run, nominal model, identification run
/// (period, duration)).
pub type Observers = (Vec<f64>, f64, [f64; 5], Option<(f64, f64)>);

/// A parsed, checked experiment: everything a run needs.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub path: PathBuf,
    pub id: String,
    pub title: String,
    pub system: PathBuf,
    pub system_name: String,
    pub duration: f64,
    pub step: Option<f64>,
    pub component_steps: Vec<(String, f64)>,
    pub kind: Option<String>,
    /// (label, start values, controller kind it sets or None)
    pub runs: Vec<(String, Vec<StartValue>, Option<i64>)>,
    pub start: Vec<StartValue>,
    pub stimuli: Vec<Stimulus>,
    pub record: Vec<String>,
    pub metrics: Vec<Metric>,
    pub plots: Vec<PlotSpec>,
    pub claims: Vec<Claim>,
    pub observers: Option<Observers>,
    /// kind = "hand": the §10 section, with windows where posture and object hold.
    pub hand: bool,
    /// draw = ["figure"] (or kind = "hand"): `<id>_hand.png`.
    pub draw_figure: bool,
    /// draw = ["animation"]: `<id>.gif`.
    pub draw_animation: bool,
    /// What the user set, for the report: (what, value).
    pub settings: Vec<(String, String)>,
}

fn literal(v: &Value) -> Result<(Literal, Option<String>), String> {
    Ok(match v {
        Value::Bool(b) => (Literal::Boolean(*b), None),
        Value::Int(i) => (Literal::Integer(*i), None),
        Value::Real(x) => (Literal::Real(*x), None),
        Value::Text(_) => {
            let q = match v {
                Value::Text(t) => Quantity::Text(t.clone()),
                _ => unreachable!(),
            };
            let (x, u) = split_unit(&q)?;
            (Literal::Real(x), u)
        }
    })
}

fn show(v: &Value) -> String {
    match v {
        Value::Bool(b) => b.to_string(),
        Value::Int(i) => i.to_string(),
        Value::Real(x) => x.to_string(),
        Value::Text(t) => t.clone(),
    }
}

pub const CONTROLLER_KINDS: [&str; 2] = ["ANFTSMC", "ESMC"];

impl Experiment {
    /// Read and check `path`; `dist` is where system names are looked up.
    pub fn load(path: &Path, dist: &Path) -> Result<Experiment, String> {
        Self::load_with_system(path, dist, None)
    }

    /// As `load`, with the system file given instead of the one the file names (a sweep's
    /// worker that holds its own copy of the files).
    pub fn load_with_system(
        path: &Path,
        dist: &Path,
        system: Option<&Path>,
    ) -> Result<Experiment, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let f: File = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let at = |field: &str, needle: &str, e: String| {
            format!(
                "{}: {}, field {field}: {e}",
                path.display(),
                line_of(&text, needle)
            )
        };
        let id = f.id.clone().unwrap_or_else(|| {
            path.file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("experiment")
                .to_owned()
        });
        let system = if let Some(p) = system {
            p.to_path_buf()
        } else if f.system.contains('/') {
            path.parent().unwrap_or(Path::new(".")).join(&f.system)
        } else {
            dist.join(&f.system)
        };
        let observers_kind = f.kind.as_deref() == Some("observers");
        let duration = match (&f.duration, observers_kind) {
            (Some(q), false) => finite_seconds(q).map_err(|e| at("duration", "duration", e))?,
            (None, false) => {
                return Err(at(
                    "duration",
                    "title",
                    "missing: how long is the run?".into(),
                ))
            }
            (Some(_), true) => {
                return Err(at(
                    "duration",
                    "duration",
                    "an observers experiment's runs last their periods".into(),
                ))
            }
            (None, true) => 0.0,
        };
        if duration <= 0.0 && !observers_kind {
            return Err(at("duration", "duration", "must be > 0".into()));
        }
        let step = f
            .step
            .as_ref()
            .map(finite_seconds)
            .transpose()
            .map_err(|e| at("step", "step", e))?;
        if step == Some(0.0) {
            return Err(at("step", "step", "must be > 0".into()));
        }
        // events are placed on the base step: the file's, else the system's
        let ts = step
            .or_else(|| cosim::System::load(&system).ok().and_then(|s| s.base_step))
            .unwrap_or(sma_physics::TS);
        let mut settings = vec![("system".to_string(), f.system.clone())];
        if !observers_kind {
            settings.push(("duration".into(), format!("{duration} s")));
        }
        if let Some(h) = step {
            settings.push(("step".into(), format!("{h} s")));
        }
        let mut component_steps = Vec::new();
        for (k, q) in &f.component_steps {
            let h = finite_seconds(q).map_err(|e| at(&format!("component_steps.{k}"), k, e))?;
            component_steps.push((k.clone(), h));
            settings.push((format!("component step {k}"), format!("{h} s")));
        }
        let starts =
            |m: &BTreeMap<String, Value>, field: &str| -> Result<Vec<StartValue>, String> {
                m.iter()
                    .map(|(k, v)| {
                        let (lit, unit) =
                            literal(v).map_err(|e| at(&format!("{field}.\"{k}\""), k, e))?;
                        Ok(StartValue::new(k, lit, unit.as_deref()))
                    })
                    .collect()
            };
        let start = starts(&f.start, "start")?;
        for (k, v) in &f.start {
            settings.push((format!("start {k}"), show(v)));
        }
        let sets_kind =
            |m: &BTreeMap<String, Value>| m.keys().find(|k| k.ends_with(".kind")).cloned();
        let mut runs = Vec::new();
        match (&f.controllers, f.variant.is_empty()) {
            (Some(_), false) => {
                return Err(at(
                    "controllers",
                    "controllers",
                    "give either controllers or variants, not both".into(),
                ))
            }
            (Some(list), true) => {
                if let Some(k) = sets_kind(&f.start) {
                    return Err(at(
                        &format!("start.\"{k}\""),
                        &k,
                        "contradicts `controllers`, which sets every controller's kind per run"
                            .into(),
                    ));
                }
                if list.is_empty() {
                    return Err(at(
                        "controllers",
                        "controllers",
                        "name at least one controller".into(),
                    ));
                }
                for c in list {
                    let Some(kind) = CONTROLLER_KINDS.iter().position(|k| k == c) else {
                        return Err(at(
                            "controllers",
                            c,
                            format!("\"{c}\": use ANFTSMC or ESMC"),
                        ));
                    };
                    runs.push((c.clone(), Vec::new(), Some(kind as i64)));
                }
            }
            (None, false) => {
                for v in &f.variant {
                    runs.push((
                        v.label.clone(),
                        starts(&v.start, &format!("variant \"{}\".start", v.label))?,
                        None,
                    ));
                    for (k, x) in &v.start {
                        settings.push((format!("variant {} start {k}", v.label), show(x)));
                    }
                }
            }
            (None, true) => runs.push((String::new(), Vec::new(), None)),
        }
        let mut stimuli = Vec::new();
        for s in &f.stimulus {
            let field = format!("stimulus \"{}\"", s.target);
            let needle = format!("target = \"{}\"", s.target);
            let err = |e: String| at(&field, &needle, e);
            let mut shapes = Vec::new();
            if let Some(c) = s.constant {
                shapes.push(Shape::Constant(c));
            }
            if let Some(st) = &s.steps {
                shapes.push(Shape::Steps {
                    levels: st.levels.clone(),
                    every: sample(&st.every, ts).map_err(err)?,
                });
            }
            if let Some(p) = &s.pulses {
                let mut v = Vec::new();
                for x in p {
                    v.push((
                        sample(&x.from, ts).map_err(err)?,
                        sample(&x.to, ts).map_err(err)?,
                        x.value,
                    ));
                }
                shapes.push(Shape::Pulses(v));
            }
            if let Some(sn) = &s.sinusoid {
                shapes.push(Shape::Sinusoid {
                    amplitude: sn.amplitude,
                    offset: sn.offset,
                    period: finite_seconds(&sn.period).map_err(err)?,
                    derivative: sn.derivative,
                });
            }
            if let Some(t) = &s.table {
                let at_k =
                    t.at.iter()
                        .map(|q| sample(q, ts))
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(err)?;
                shapes.push(Shape::Table {
                    at: at_k,
                    values: t.values.clone(),
                    before: t.before,
                });
            }
            if let Some(r) = &s.ramp {
                shapes.push(Shape::Ramp {
                    from: sample(&r.from, ts).map_err(err)?,
                    to: sample(&r.to, ts).map_err(err)?,
                    initial: r.initial,
                    last: r.final_value,
                });
            }
            let shape = match shapes.len() {
                1 => shapes.pop().unwrap(),
                0 => {
                    return Err(err(
                        "give one of constant, steps, pulses, sinusoid, table, ramp".into(),
                    ))
                }
                _ => {
                    return Err(err(
                        "give only one of constant, steps, pulses, sinusoid, table, ramp".into(),
                    ))
                }
            };
            shape.check().map_err(err)?;
            settings.push((
                format!("stimulus {}", s.target),
                shape.describe(ts, s.unit.as_deref().unwrap_or("")),
            ));
            stimuli.push(Stimulus::new(&s.target, shape, s.unit.as_deref()));
        }
        let mut metrics = Vec::new();
        for m in &f.metric {
            let field = format!("metric \"{}\"", m.name);
            let needle = format!("name = \"{}\"", m.name);
            let err = |e: String| at(&field, &needle, e);
            let mut windows = Vec::new();
            if m.window.is_some() && m.windows.is_some() {
                return Err(err("give window or windows, not both".into()));
            }
            // a window's mistake is on its own line, below the metric's name
            let werr = |e: String| {
                let key = if m.window.is_some() {
                    "window"
                } else {
                    "windows"
                };
                format!(
                    "{}: {}, field {field}: {e}",
                    path.display(),
                    line_after(&text, &needle, key)
                )
            };
            for w in m.window.iter().chain(m.windows.iter().flatten()) {
                let (a, b) = (
                    finite_seconds(&w[0]).map_err(werr)?,
                    seconds(&w[1]).map_err(werr)?,
                );
                if !(a < b && (b <= duration + 1e-12 || b.is_infinite())) {
                    return Err(werr(format!(
                        "window [{a} s, {b} s) must satisfy from < to <= duration ({duration} s), or end at \"end\""
                    )));
                }
                windows.push((a, b));
            }
            let kind = match m.kind.as_str() {
                "step" => Kind::Step {
                    // a band with a unit is converted to the metric's unit when evaluated
                    band: match &m.band {
                        None => (0.5, Some("deg".to_string())),
                        Some(q) => split_unit(q).map_err(err)?,
                    },
                    steady: m.steady.as_ref().map_or(Ok(2.0), finite_seconds).map_err(err)?,
                },
                "tracking" => Kind::Tracking,
                "peak_error" => Kind::PeakError,
                "rmse" => Kind::Rmse,
                "control_tv" => Kind::ControlTv,
                "max" => Kind::Max,
                "min" => Kind::Min,
                "value_at" => {
                    Kind::ValueAt(finite_seconds(m.at.as_ref().ok_or_else(|| err("value_at needs at".into()))?).map_err(err)?)
                }
                "first_true" => Kind::FirstTrue,
                "true_from" => Kind::TrueFrom,
                "all_true" => Kind::AllTrue,
                k => {
                    return Err(err(format!(
                        "kind \"{k}\": use step, tracking, peak_error, rmse, control_tv, max, min, value_at, \
                         first_true, true_from or all_true"
                    )))
                }
            };
            let needs_ref = matches!(
                kind,
                Kind::Step { .. } | Kind::Tracking | Kind::PeakError | Kind::Rmse
            );
            let reference = match &m.reference {
                None if needs_ref => {
                    return Err(err(format!("kind \"{}\" needs a reference", m.kind)))
                }
                None => None,
                Some(_) if !needs_ref => {
                    return Err(err(format!("kind \"{}\" takes no reference", m.kind)))
                }
                Some(Value::Text(t))
                    if t.contains('.')
                        && !t
                            .trim_start()
                            .starts_with(|c: char| c.is_ascii_digit() || c == '-') =>
                {
                    Some(Reference::Signal(t.clone()))
                }
                Some(v) => {
                    let (lit, u) = literal(v).map_err(err)?;
                    let x = match lit {
                        Literal::Real(x) => x,
                        Literal::Integer(i) => i as f64,
                        _ => return Err(err("a reference is a signal or a number".into())),
                    };
                    // a value with a unit is converted to the metric's unit when evaluated
                    Some(Reference::Value((x, u)))
                }
            };
            metrics.push(Metric {
                name: m.name.clone(),
                kind,
                signal: m.signal.clone(),
                reference,
                windows,
                unit: m.unit.clone(),
                informative: m.informative,
            });
        }
        if observers_kind {
            let extra = [
                ("stimulus", !f.stimulus.is_empty()),
                ("controllers", f.controllers.is_some()),
                ("variant", !f.variant.is_empty()),
                ("metric", !f.metric.is_empty()),
                ("start", !f.start.is_empty()),
            ];
            if let Some((field, _)) = extra.iter().find(|x| x.1) {
                return Err(at(
                    field,
                    field,
                    "an observers experiment drives the plant itself and computes its own metrics: remove it".into(),
                ));
            }
        }
        let observers = match (&f.kind, &f.observers) {
            (Some(k), Some(o)) if k == "observers" => {
                let periods = o
                    .periods
                    .iter()
                    .map(finite_seconds)
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| at("observers.periods", "periods", e))?;
                let identify = match &o.identify {
                    Some([p, d]) => Some((
                        finite_seconds(p).map_err(|e| at("observers.identify", "identify", e))?,
                        finite_seconds(d).map_err(|e| at("observers.identify", "identify", e))?,
                    )),
                    None => None,
                };
                Some((periods, o.periods_per_run, o.nominal, identify))
            }
            (Some(k), None) if k == "observers" => {
                return Err(at(
                    "kind",
                    "kind",
                    "kind = \"observers\" needs an [observers] table".into(),
                ))
            }
            (_, Some(_)) => {
                return Err(at(
                    "observers",
                    "[observers]",
                    "an [observers] table needs kind = \"observers\"".into(),
                ))
            }
            _ => None,
        };
        // a claim whose metric names no row would read "n/a" after the whole run
        let n = (duration / ts).round() as usize + 1;
        let rows: Vec<String> = metrics.iter().flat_map(|m| m.row_names(ts, n)).collect();
        for c in &f.claim {
            let needle = format!("metric = \"{}\"", c.metric);
            let found = match c.metric.strip_suffix(" |") {
                Some(exact) => rows.iter().any(|r| r == exact),
                None => rows.iter().any(|r| r.starts_with(&c.metric)),
            };
            if !found {
                let have = if rows.is_empty() {
                    "the file has no metrics".to_string()
                } else {
                    format!("its metrics' rows are: {}", rows.join("; "))
                };
                return Err(at(
                    &format!("claim \"{}\"", c.text),
                    &needle,
                    format!(
                        "\"{}\" names no metric row ({have}); a claim names a row or the start of one",
                        c.metric.trim_end_matches(" |")
                    ),
                ));
            }
        }
        if !f.claim.is_empty() && runs.len() < 2 && !observers_kind {
            return Err(at(
                "claim",
                "[[claim]]",
                format!(
                    "a claim compares the first two runs, and this file has {} run: add controllers or variants",
                    runs.len()
                ),
            ));
        }
        let hand = f.kind.as_deref() == Some("hand");
        if let Some(k) = &f.kind {
            if k != "observers" && k != "hand" {
                return Err(at(
                    "kind",
                    "kind",
                    format!("\"{k}\": use \"observers\", \"hand\" or leave it out"),
                ));
            }
        }
        let system_name = system
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_owned();
        if !system.exists() {
            return Err(at(
                "system",
                "system",
                missing_system(&f.system, &system, dist),
            ));
        }
        let targets = Targets::of(&system).map_err(|e| at("system", "system", e))?;
        targets.check_file(&f, &at)?;
        for d in &f.draw {
            if d != "figure" && d != "animation" {
                return Err(at(
                    "draw",
                    "draw",
                    format!("\"{d}\": use \"figure\" and/or \"animation\""),
                ));
            }
        }
        if !f.draw.is_empty() {
            let comps: Vec<(String, String)> = targets
                .comps
                .iter()
                .map(|(n, m, _)| (n.clone(), m.clone()))
                .collect();
            let missing = crate::hand_drawing::missing(&comps);
            if !missing.is_empty() {
                return Err(at(
                    "draw",
                    "draw",
                    format!(
                        "the hand drawing needs a hand system (the components of SmaHand.ssp); {} has no {}",
                        system_name,
                        missing.join(", ")
                    ),
                ));
            }
            settings.push(("draw".into(), f.draw.join(", ")));
        }
        Ok(Experiment {
            path: path.to_path_buf(),
            id,
            title: f.title,
            system,
            system_name,
            duration,
            step,
            component_steps,
            kind: f.kind,
            runs,
            start,
            stimuli,
            record: f.record,
            metrics,
            plots: f.plot,
            claims: f.claim,
            observers,
            hand,
            draw_figure: hand || f.draw.iter().any(|d| d == "figure"),
            draw_animation: f.draw.iter().any(|d| d == "animation"),
            settings,
        })
    }
}

/// Why `system` (the file's `name`) is not there, and where it may be: a bare name is
/// looked up in `--dist`, whose default `dist` is relative to the working directory, so
/// a run outside the checkout needs `--dist`.
fn missing_system(name: &str, system: &Path, dist: &Path) -> String {
    if name.contains('/') {
        return format!(
            "{} does not exist (a system with a / is relative to the experiment file's folder)",
            system.display()
        );
    }
    let built = crate::package::workspace_root().join("dist");
    let hint = if built.join(name).exists() && built.canonicalize().ok() != dist.canonicalize().ok()
    {
        format!("pass --dist {}", built.display())
    } else {
        "pass --dist with the folder that holds the built systems (`smafmu build` writes them to dist/ of the checkout)".to_string()
    };
    format!(
        "\"{name}\" is not in {} (a bare system name is looked up in --dist, default dist/ of the working directory): {hint}",
        dist.display()
    )
}

/// The variables of a system's components, to check every name a file gives before
/// anything runs, so that a mistake is reported with its line and field.
struct Targets {
    /// component name → (model name, its variables)
    comps: Vec<(String, String, Vec<model_description::xml::ScalarVariable>)>,
    /// inputs fed by a connection: (component.variable, its source)
    connected: Vec<(String, String)>,
}

impl Targets {
    fn of(system: &Path) -> Result<Targets, String> {
        let sys = cosim::System::load(system)?;
        let mut comps = Vec::new();
        for c in &sys.components {
            let md = cosim::system::model_description(&c.fmu)?;
            comps.push((c.name.clone(), md.model_name, md.model_variables.variables));
        }
        let connected = sys
            .connections
            .iter()
            .map(|c| {
                (
                    format!("{}.{}", c.to.0, c.to.1),
                    format!("{}.{}", c.from.0, c.from.1),
                )
            })
            .collect();
        Ok(Targets { comps, connected })
    }

    fn var(&self, target: &str) -> Result<&model_description::xml::ScalarVariable, String> {
        let Some((c, v)) = target.split_once('.') else {
            return Err(format!("\"{target}\": name it component.variable"));
        };
        let Some((_, model, vars)) = self.comps.iter().find(|x| x.0 == c) else {
            let names: Vec<&str> = self.comps.iter().map(|x| x.0.as_str()).collect();
            return Err(format!(
                "\"{target}\": the system has no component \"{c}\" (it has {})",
                names.join(", ")
            ));
        };
        vars.iter()
            .find(|x| x.name == v)
            .ok_or_else(|| format!("\"{target}\": {model} has no variable \"{v}\""))
    }

    /// A name or a `*` pattern that must match at least one variable.
    fn signal(&self, pattern: &str) -> Result<(), String> {
        self.matches(pattern).map(|_| ())
    }

    fn unit_of(v: &model_description::xml::ScalarVariable) -> Option<&str> {
        v.real.as_ref().and_then(|r| r.unit.as_deref())
    }

    /// The variables a name or `*` pattern names, with their full names.
    fn matches(
        &self,
        pattern: &str,
    ) -> Result<Vec<(String, &model_description::xml::ScalarVariable)>, String> {
        if !pattern.contains('*') {
            return Ok(vec![(pattern.to_owned(), self.var(pattern)?)]);
        }
        let mut out = Vec::new();
        for (c, _, vars) in &self.comps {
            for v in vars {
                let full = format!("{c}.{}", v.name);
                if cosim::master::glob(pattern, &full) {
                    out.push((full, v));
                }
            }
        }
        if out.is_empty() {
            return Err(format!("\"{pattern}\" matches no variable of the system"));
        }
        Ok(out)
    }

    /// A value given before initialization (a name or a `*` pattern): every variable it
    /// names is a parameter or an input, of the value's type.
    fn start(&self, pattern: &str, value: &Value) -> Result<(), String> {
        for (target, v) in self.matches(pattern)? {
            self.start_one(&target, v, value)?;
        }
        Ok(())
    }

    fn start_one(
        &self,
        target: &str,
        v: &model_description::xml::ScalarVariable,
        value: &Value,
    ) -> Result<(), String> {
        let causality = v.causality.as_deref().unwrap_or("local");
        if !matches!(causality, "parameter" | "input") {
            return Err(format!(
                "\"{target}\" is {} {causality} and cannot be given a value (only parameters and inputs)",
                if causality.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" }
            ));
        }
        // a connection overwrites an input's start value before the first step
        if let Some((_, from)) = self.connected.iter().find(|(to, _)| to == target) {
            return Err(format!(
                "\"{target}\" is fed by the connection {from} -> {target}: a start value would be overwritten by it"
            ));
        }
        if v.integer.is_some() {
            match value {
                Value::Int(_) => {}
                Value::Real(x) if x.fract() == 0.0 && x.is_finite() => {}
                other => {
                    return Err(format!(
                        "{} is not an integer: \"{target}\" is an Integer",
                        show(other)
                    ))
                }
            }
        } else if v.boolean.is_some() {
            if !matches!(value, Value::Bool(_)) {
                return Err(format!(
                    "{} is not true or false: \"{target}\" is a Boolean",
                    show(value)
                ));
            }
        } else if let Value::Text(_) = value {
            let (_, unit) = literal(value)?;
            if let Some(u) = unit {
                cosim::stimulus::to_si(&u, Self::unit_of(v))?;
            }
        } else if matches!(value, Value::Bool(_)) {
            return Err(format!("true/false for \"{target}\", which is a Real"));
        }
        Ok(())
    }

    /// A stimulus: an input or a tunable parameter, in a unit that converts.
    fn stimulus(&self, s: &StimulusSpec) -> Result<(), String> {
        let v = self.var(&s.target)?;
        let causality = v.causality.as_deref().unwrap_or("local");
        let variability = v.variability.as_deref().unwrap_or("continuous");
        if !(causality == "input" || (causality == "parameter" && variability == "tunable")) {
            return Err(format!(
                "\"{}\" is a {variability} {causality}; a stimulus drives an input or a tunable parameter",
                s.target
            ));
        }
        if let Some((_, from)) = self.connected.iter().find(|(to, _)| *to == s.target) {
            return Err(format!(
                "\"{}\" is connected to {from} in the system: a stimulus would be its second source",
                s.target
            ));
        }
        if let Some(u) = &s.unit {
            if v.real.is_none() {
                return Err(format!("\"{}\" is not a Real and takes no unit", s.target));
            }
            cosim::stimulus::to_si(u, Self::unit_of(v))?;
        }
        if v.integer.is_some() || v.boolean.is_some() {
            let mut values: Vec<f64> = Vec::new();
            values.extend(s.constant);
            if let Some(st) = &s.steps {
                values.extend(&st.levels);
            }
            if let Some(t) = &s.table {
                values.extend(&t.values);
                values.push(t.before);
            }
            for p in s.pulses.iter().flatten() {
                values.push(p.value);
            }
            if s.sinusoid.is_some() {
                return Err(format!(
                    "\"{}\" takes whole numbers: a sinusoid is not one",
                    s.target
                ));
            }
            if let Some(x) = values.iter().find(|x| x.fract() != 0.0) {
                return Err(format!(
                    "{x} is not a whole number, and \"{}\" takes whole numbers",
                    s.target
                ));
            }
        }
        Ok(())
    }

    /// Every name the file gives, with the line and field of the first that is wrong.
    fn check_file(
        &self,
        f: &File,
        at: &dyn Fn(&str, &str, String) -> String,
    ) -> Result<(), String> {
        for (k, v) in &f.start {
            self.start(k, v)
                .map_err(|e| at(&format!("start.\"{k}\""), k, e))?;
            // a pattern may name a controller's kind without ending in ".kind"
            if f.controllers.is_some() {
                let kinds = self
                    .comps
                    .iter()
                    .filter(|(_, m, _)| m == crate::systems::CONTROLLER);
                if let Some((c, _, _)) = kinds
                    .into_iter()
                    .find(|(c, _, _)| cosim::master::glob(k, &format!("{c}.kind")))
                {
                    return Err(at(
                        &format!("start.\"{k}\""),
                        k,
                        format!(
                            "matches {c}.kind, which contradicts `controllers` (it sets every controller's kind per run)"
                        ),
                    ));
                }
            }
        }
        for var in &f.variant {
            for (k, v) in &var.start {
                self.start(k, v)
                    .map_err(|e| at(&format!("variant \"{}\".start.\"{k}\"", var.label), k, e))?;
            }
        }
        for s in &f.stimulus {
            self.stimulus(s).map_err(|e| {
                at(
                    &format!("stimulus \"{}\"", s.target),
                    &format!("target = \"{}\"", s.target),
                    e,
                )
            })?;
        }
        for m in &f.metric {
            let field = format!("metric \"{}\"", m.name);
            self.signal(&m.signal)
                .map_err(|e| at(&field, &format!("\"{}\"", m.signal), e))?;
            if let Some(Value::Text(t)) = &m.reference {
                let is_signal = t.contains('.')
                    && !t
                        .trim_start()
                        .starts_with(|c: char| c.is_ascii_digit() || c == '-');
                if is_signal {
                    self.signal(t)
                        .map_err(|e| at(&field, &format!("\"{t}\""), e))?;
                }
            }
        }
        for r in &f.record {
            self.signal(r)
                .map_err(|e| at("record", &format!("\"{r}\""), e))?;
        }
        for p in &f.plot {
            for panel in &p.panel {
                let field = format!("plot \"{}\", panel \"{}\"", p.title, panel.title);
                for s in panel.signals.iter().chain(&panel.reference) {
                    self.signal(s)
                        .map_err(|e| at(&field, &format!("\"{s}\""), e))?;
                }
            }
        }
        for k in f.component_steps.keys() {
            if !self.comps.iter().any(|(c, _, _)| cosim::master::glob(k, c)) {
                return Err(at(
                    &format!("component_steps.\"{k}\""),
                    k,
                    format!("\"{k}\" matches no component of the system"),
                ));
            }
        }
        if f.controllers.is_some()
            && !self
                .comps
                .iter()
                .any(|(_, m, _)| m == crate::systems::CONTROLLER)
        {
            return Err(at(
                "controllers",
                "controllers",
                format!(
                    "the system has no {} to set the kind of",
                    crate::systems::CONTROLLER
                ),
            ));
        }
        Ok(())
    }
}
