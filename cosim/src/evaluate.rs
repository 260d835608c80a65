//! Metrics a file can name, evaluated on a run's recording: step response, tracking,
//! disturbance peaks, control total variation, extremes, times of events. Signals are
//! converted to the unit the metric reports in (a variable's display unit by default)
//! before anything is computed, so a metric in degrees is computed from degrees.

use crate::metrics;
use crate::results::Results;

/// What to compute.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    /// Overshoot, settling time and steady-state error of a step in `reference` (several
    /// windows: their means, unsettled steps counted as their window's length). The band
    /// is in the metric's unit unless it names its own; the steady-state window in s.
    Step {
        band: Quantity,
        steady: f64,
    },
    /// RMSE and maximum |signal − reference|.
    Tracking,
    /// Maximum |signal − reference| per window (several windows: also their mean).
    PeakError,
    Rmse,
    /// Σ|u_{k+1} − u_k| over the window.
    ControlTv,
    /// The largest / smallest value of every matched signal over the window.
    Max,
    Min,
    /// The value at a time (s).
    ValueAt(f64),
    /// Seconds from the window start to the first sample a Boolean signal is true.
    FirstTrue,
    /// Seconds from the window start after which a Boolean signal stays true to the
    /// window's end (None: false at the end).
    TrueFrom,
    /// 1 if a Boolean signal is true at every sample of the window, else 0.
    AllTrue,
}

/// A number in a unit (None: the metric's reporting unit).
pub type Quantity = (f64, Option<String>);

#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    Signal(String),
    /// A constant.
    Value(Quantity),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Metric {
    pub name: String,
    pub kind: Kind,
    /// A recorded `component.variable`; for Max/Min a `*` pattern over several.
    pub signal: String,
    pub reference: Option<Reference>,
    /// [from, to) in seconds; empty: the whole run.
    pub windows: Vec<(f64, f64)>,
    /// The unit to report in (None: the signal's display unit, else its unit).
    pub unit: Option<String>,
    /// Informative metrics get no comparison verdict.
    pub informative: bool,
}

/// One computed number (None: "not settled", "not held", "never").
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub name: String,
    pub unit: String,
    pub value: Option<f64>,
    pub informative: bool,
}

/// SI (or FMU) unit to a reporting unit: exact operations, so that a value converted
/// here equals one converted by `x.to_degrees()` or `x - 273.15` anywhere else.
pub fn to_display(unit: &str, display: &str) -> Result<fn(f64) -> f64, String> {
    fn id(x: f64) -> f64 {
        x
    }
    fn deg(x: f64) -> f64 {
        x.to_degrees()
    }
    fn celsius(x: f64) -> f64 {
        x - model_description::units::ZERO_CELSIUS
    }
    fn mega(x: f64) -> f64 {
        x / 1e6
    }
    fn giga(x: f64) -> f64 {
        x / 1e9
    }
    fn milli(x: f64) -> f64 {
        x * 1e3
    }
    Ok(match (unit, display) {
        (u, d) if u == d => id,
        ("rad", "deg") | ("rad/s", "deg/s") | ("rad/s2", "deg/s2") | ("rad/s3", "deg/s3") => deg,
        ("K", "degC") => celsius,
        ("Pa", "MPa") | ("Pa/K", "MPa/K") => mega,
        ("Pa", "GPa") => giga,
        ("N.m", "mN.m")
        | ("kg", "g")
        | ("m", "mm")
        | ("s", "ms")
        | ("A", "mA")
        | ("m/s", "mm/s") => milli,
        _ => return Err(format!("\"{unit}\" cannot be reported in \"{display}\"")),
    })
}

type Conv = fn(f64) -> f64;

/// The unit `signal` is reported in and the conversion to it.
fn unit_of(r: &Results, signal: &str, want: Option<&str>) -> Result<(String, Conv), String> {
    let i = r
        .names
        .iter()
        .position(|n| n == signal)
        .ok_or_else(|| format!("\"{signal}\" was not recorded"))?;
    let (u, d) = r.units.get(i).cloned().unwrap_or_default();
    let u = u.unwrap_or_default();
    let target = want.map(str::to_owned).or(d).unwrap_or_else(|| u.clone());
    let f = to_display(&u, &target).map_err(|e| format!("{signal}: {e}"))?;
    Ok((target, f))
}

/// A quantity given in its own unit, in the reporting unit of a signal whose FMU unit is
/// `si`: an absolute value (`difference` false) or a difference such as a band.
fn in_report_unit(q: &Quantity, si: &str, report: &str, difference: bool) -> Result<f64, String> {
    let (x, unit) = q;
    let Some(u) = unit else { return Ok(*x) };
    if u == report {
        return Ok(*x);
    }
    let to_si = crate::stimulus::to_si(u, Some(si))?;
    let to_rep = to_display(si, report)?;
    let f = |v: f64| to_rep(to_si(v));
    Ok(if difference { f(*x) - f(0.0) } else { f(*x) })
}

fn converted(r: &Results, signal: &str, f: fn(f64) -> f64) -> Result<Vec<f64>, String> {
    Ok(r.need(signal)?.iter().map(|&x| f(x)).collect())
}

fn matching(r: &Results, pattern: &str) -> Vec<String> {
    r.names
        .iter()
        .skip(1)
        .filter(|n| crate::master::glob(pattern, n))
        .cloned()
        .collect()
}

impl Metric {
    /// The sample windows of a run of `n` samples at step `ts`.
    fn sample_windows(&self, ts: f64, n: usize) -> Vec<std::ops::Range<usize>> {
        if self.windows.is_empty() {
            std::iter::once(0..n).collect()
        } else {
            self.windows
                .iter()
                .map(|&(a, b)| metrics::window(a, b, ts))
                .collect()
        }
    }

    /// A row's name: `what` of window `w` (one of `count`).
    fn label(&self, what: &str, w: &std::ops::Range<usize>, count: usize, ts: f64) -> String {
        if count > 1 {
            format!(
                "{}: {what}, {:.4}-{:.4} s",
                self.name,
                w.start as f64 * ts,
                w.end as f64 * ts
            )
        } else if what.is_empty() {
            self.name.clone()
        } else {
            format!("{}: {what}", self.name)
        }
    }

    /// The names of the rows `evaluate` gives for a run of `n` samples at step `ts`,
    /// known before anything runs (so that a claim naming no row is refused up front).
    pub fn row_names(&self, ts: f64, n: usize) -> Vec<String> {
        let windows = self.sample_windows(ts, n);
        let k = windows.len();
        let per = |whats: &[&str]| -> Vec<String> {
            windows
                .iter()
                .flat_map(|w| whats.iter().map(move |what| self.label(what, w, k, ts)))
                .collect()
        };
        let mean = |what: &str| format!("{}: {what}", self.name);
        match &self.kind {
            Kind::Step { .. } if k > 1 => vec![
                mean("mean overshoot"),
                mean("mean settling time (unsettled = window length)"),
                mean("steps not settled"),
                mean("mean steady-state error"),
            ],
            Kind::Step { .. } => per(&["overshoot", "settling time", "steady-state error"]),
            Kind::Tracking => per(&["RMSE", "max |e|"]),
            Kind::PeakError | Kind::Rmse => {
                let mut v = per(&[""]);
                if k > 1 {
                    v.push(mean(&format!("mean of the {k} windows")));
                }
                v
            }
            Kind::ValueAt(_) => vec![self.name.clone()],
            _ => per(&[""]),
        }
    }

    pub fn evaluate(&self, r: &Results) -> Result<Vec<Row>, String> {
        let ts = r.base_step;
        let n = r.len();
        let windows = self.sample_windows(ts, n);
        let signals = matching(r, &self.signal);
        let Some(first) = signals.first() else {
            return Err(format!(
                "metric \"{}\": \"{}\" matches nothing recorded",
                self.name, self.signal
            ));
        };
        let (unit, f) = unit_of(r, first, self.unit.as_deref())?;
        let si_unit = {
            let i = r.names.iter().position(|x| x == first).unwrap_or(0);
            r.units.get(i).and_then(|u| u.0.clone()).unwrap_or_default()
        };
        let y = converted(r, first, f)?;
        let reference = || -> Result<Vec<f64>, String> {
            match &self.reference {
                Some(Reference::Signal(s)) => {
                    let (_, g) = unit_of(r, s, Some(&unit))?;
                    converted(r, s, g)
                }
                Some(Reference::Value(q)) => {
                    let v = in_report_unit(q, &si_unit, &unit, false)
                        .map_err(|e| format!("metric \"{}\": reference {e}", self.name))?;
                    Ok(vec![v; n])
                }
                None => Err(format!("metric \"{}\" needs a reference", self.name)),
            }
        };
        let row = |name: String, unit: &str, value: Option<f64>| Row {
            name,
            unit: unit.to_owned(),
            value,
            informative: self.informative,
        };
        let label = |what: &str, w: &std::ops::Range<usize>| self.label(what, w, windows.len(), ts);
        let mut rows = Vec::new();
        match &self.kind {
            Kind::Step { band, steady } => {
                let rf = reference()?;
                let band = in_report_unit(band, &si_unit, &unit, true)
                    .map_err(|e| format!("metric \"{}\": band {e}", self.name))?;
                let (mut os, mut st, mut ss, mut unsettled) = (0.0, 0.0, 0.0, 0);
                for w in &windows {
                    let r_new = rf[w.start.min(n - 1)];
                    let r_old = if w.start == 0 { y[0] } else { rf[w.start - 1] };
                    let m = metrics::step_metrics(&y, r_old, r_new, w.clone(), *steady, band, ts);
                    os += m.overshoot;
                    ss += m.steady_state_error;
                    match m.settling_time {
                        Some(t) => st += t,
                        None => {
                            st += w.len() as f64 * ts;
                            unsettled += 1;
                        }
                    }
                    if windows.len() == 1 {
                        rows.push(row(label("overshoot", w), &unit, Some(m.overshoot)));
                        rows.push(row(label("settling time", w), "s", m.settling_time));
                        rows.push(row(
                            label("steady-state error", w),
                            &unit,
                            Some(m.steady_state_error),
                        ));
                    }
                }
                if windows.len() > 1 {
                    let k = windows.len() as f64;
                    rows.push(row(
                        format!("{}: mean overshoot", self.name),
                        &unit,
                        Some(os / k),
                    ));
                    rows.push(row(
                        format!(
                            "{}: mean settling time (unsettled = window length)",
                            self.name
                        ),
                        "s",
                        Some(st / k),
                    ));
                    rows.push(row(
                        format!("{}: steps not settled", self.name),
                        "",
                        Some(unsettled as f64),
                    ));
                    rows.push(row(
                        format!("{}: mean steady-state error", self.name),
                        &unit,
                        Some(ss / k),
                    ));
                }
            }
            Kind::Tracking => {
                let rf = reference()?;
                for w in &windows {
                    rows.push(row(
                        label("RMSE", w),
                        &unit,
                        Some(metrics::rmse(&y, &rf, w.clone())),
                    ));
                    rows.push(row(
                        label("max |e|", w),
                        &unit,
                        Some(metrics::max_abs_error(&y, &rf, w.clone())),
                    ));
                }
            }
            Kind::PeakError | Kind::Rmse => {
                let rf = reference()?;
                let mut all = Vec::new();
                for w in &windows {
                    let v = if self.kind == Kind::Rmse {
                        metrics::rmse(&y, &rf, w.clone())
                    } else {
                        metrics::max_abs_error(&y, &rf, w.clone())
                    };
                    all.push(v);
                    rows.push(row(label("", w), &unit, Some(v)));
                }
                if windows.len() > 1 {
                    rows.push(row(
                        format!("{}: mean of the {} windows", self.name, windows.len()),
                        &unit,
                        Some(all.iter().sum::<f64>() / all.len() as f64),
                    ));
                }
            }
            Kind::ControlTv => {
                for w in &windows {
                    rows.push(row(
                        label("", w),
                        &unit,
                        Some(metrics::total_variation(&y, w.clone())),
                    ));
                }
            }
            Kind::Max | Kind::Min => {
                for w in &windows {
                    let mut best: Option<f64> = None;
                    for s in &signals {
                        let (_, g) = unit_of(r, s, Some(&unit))?;
                        let ys = converted(r, s, g)?;
                        let v = if self.kind == Kind::Max {
                            metrics::max_over(&ys, w.clone())
                        } else {
                            metrics::min_over(&ys, w.clone())
                        };
                        best = match (best, v) {
                            (Some(a), Some(b)) if self.kind == Kind::Max => Some(a.max(b)),
                            (Some(a), Some(b)) => Some(a.min(b)),
                            (a, b) => a.or(b),
                        };
                    }
                    rows.push(row(label("", w), &unit, best));
                }
            }
            Kind::ValueAt(t) => {
                let k = ((t / ts).round() as usize).min(n - 1);
                rows.push(row(self.name.clone(), &unit, Some(y[k])));
            }
            Kind::AllTrue => {
                let b = r.need(first)?;
                for w in &windows {
                    // a window to "end" runs to usize::MAX: clamp it, as the other kinds do
                    let c = w.start.min(b.len())..w.end.min(b.len());
                    let all = !c.is_empty() && b[c].iter().all(|&x| x != 0.0);
                    rows.push(row(label("", w), "", Some(all as u8 as f64)));
                }
            }
            Kind::FirstTrue | Kind::TrueFrom => {
                let b = r.need(first)?;
                for w in &windows {
                    let k = if self.kind == Kind::FirstTrue {
                        metrics::first_true(b, w.clone())
                    } else {
                        metrics::true_from(b, w.clone())
                    };
                    rows.push(row(label("", w), "s", k.map(|k| (k - w.start) as f64 * ts)));
                }
            }
        }
        Ok(rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `row_names` is what `evaluate` names, for every kind, with one window and several.
    #[test]
    fn row_names_are_those_evaluate_gives() {
        let n = 401;
        let ts = 0.005;
        let ramp: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
        let r = Results {
            names: vec!["time".into(), "p.y".into(), "p.r".into(), "p.b".into()],
            cols: vec![
                (0..n).map(|k| k as f64 * ts).collect(),
                ramp.clone(),
                vec![0.2; n],
                (0..n).map(|k| (k > 100) as u8 as f64).collect(),
            ],
            units: vec![(Some("s".into()), None); 4],
            base_step: ts,
            ..Default::default()
        };
        let kinds = [
            Kind::Step {
                band: (0.01, None),
                steady: 0.1,
            },
            Kind::Tracking,
            Kind::PeakError,
            Kind::Rmse,
            Kind::ControlTv,
            Kind::Max,
            Kind::Min,
            Kind::ValueAt(0.5),
            Kind::FirstTrue,
            Kind::TrueFrom,
            Kind::AllTrue,
        ];
        for kind in kinds {
            for windows in [
                vec![],
                vec![(0.0, 1.0)],
                vec![(0.0, 1.0), (1.0, f64::INFINITY)],
            ] {
                let needs_ref = matches!(
                    kind,
                    Kind::Step { .. } | Kind::Tracking | Kind::PeakError | Kind::Rmse
                );
                let signal = if matches!(kind, Kind::FirstTrue | Kind::TrueFrom | Kind::AllTrue) {
                    "p.b"
                } else {
                    "p.y"
                };
                let m = Metric {
                    name: "m".into(),
                    kind: kind.clone(),
                    signal: signal.into(),
                    reference: needs_ref.then(|| Reference::Signal("p.r".into())),
                    windows: windows.clone(),
                    unit: None,
                    informative: false,
                };
                let got: Vec<String> = m
                    .evaluate(&r)
                    .unwrap()
                    .into_iter()
                    .map(|x| x.name)
                    .collect();
                assert_eq!(m.row_names(ts, n), got, "{kind:?} {windows:?}");
            }
        }
    }
}
