//! The hand's report section (docs/model-reference.md §10, Exp. e): per window and finger the
//! settling of fixed targets and the contact and grip of seeking fingers, per grip window
//! when the object is held, per window the hottest and most stressed wire; plots of the
//! angles with references and contact marks, of the grip torques, and a drawing of the
//! whole hand in each posture (crate::hand_drawing).

use std::fmt::Write as _;
use std::path::Path;

use cosim::metrics;
use plotters::prelude::*;

use crate::experiment::Experiment;
use crate::plots::{font, panel, signal, Curve, COLORS};
use crate::report::{cell, fmt};
use crate::runner::Run;
use crate::systems::FINGERS;

use sma_physics::POSTURE_NAMES as POSTURES;

fn name(list: &[&'static str], code: i64) -> &'static str {
    usize::try_from(code)
        .ok()
        .and_then(|c| list.get(c))
        .copied()
        .unwrap_or("?")
}

/// What the experiment needs recorded beyond every output.
pub fn record() -> Vec<String> {
    vec![
        "command.posture".into(),
        "object.object".into(),
        "command.posture*_seek_*".into(),
        "object.object*".into(),
        "object.radius_scale".into(),
        "object.distance_scale".into(),
        "object.angle_offset".into(),
    ]
}

fn at0(run: &Run, n: &str) -> Result<f64, String> {
    Ok(run.results.need(n)?[0])
}

struct Row {
    window: String,
    finger: &'static str,
    metric: &'static str,
    unit: &'static str,
    values: Vec<Option<f64>>,
}

/// The section's text and the plots it wrote.
/// The windows [a, b) in which the commanded posture and the presented object hold,
/// from the recorded inputs.
fn windows_of(run: &Run) -> Result<Vec<(usize, usize, i64, i64)>, String> {
    let p = run.results.need("command.posture")?;
    let o = run.results.need("object.object")?;
    let n = p.len();
    let mut out = Vec::new();
    let mut a = 0;
    for k in 1..=n {
        if k == n || p[k] != p[a] || o[k] != o[a] {
            // the last sample is a window's end point, not a window of its own
            let b = if k == n { n } else { k };
            if b - a > 1 || k < n {
                out.push((a, b, p[a] as i64, o[a] as i64));
            }
            a = k;
        }
    }
    Ok(out)
}

pub fn section(
    out: &Path,
    exp: &Experiment,
    runs: &[Run],
    plots: bool,
) -> Result<(String, Vec<String>), String> {
    let windows = windows_of(&runs[0])?;
    let ts = runs[0].results.base_step;
    let mut rows: Vec<Row> = Vec::new();
    for (wi, &(a, b, posture, object)) in windows.iter().enumerate() {
        let wname = format!(
            "{} {}-{} s {}",
            wi + 1,
            a as f64 * ts,
            b as f64 * ts,
            name(&POSTURES, posture)
        );
        for (i, f) in FINGERS.iter().enumerate() {
            let n = i + 1;
            let seek = at0(&runs[0], &format!("command.posture{posture}_seek_{n}"))? != 0.0;
            let mut push = |metric, unit, values| {
                rows.push(Row {
                    window: wname.clone(),
                    finger: f,
                    metric,
                    unit,
                    values,
                })
            };
            if seek && object > 0 {
                let mut first = Vec::new();
                let mut grip = Vec::new();
                for r in runs {
                    let c = r.results.need(&format!("object.contact_{n}"))?;
                    first.push(metrics::first_true(c, a..b).map(|k| (k - a) as f64 * ts));
                    let tau = r.results.need(&format!("object.tau_{n}"))?;
                    grip.push(Some(-tau[b - 1] * 1e3));
                }
                push("time to first contact", "s", first);
                push("grip torque at the window's end", "mN.m", grip);
            } else {
                let mut settle = Vec::new();
                let mut sse = Vec::new();
                for r in runs {
                    let y = signal(&r.results, &format!("plant_{f}.theta"), Some("deg"))?.0;
                    let rf = signal(&r.results, &format!("command.theta_ref_{n}"), Some("deg"))?.0;
                    let r_new = rf[b - 1];
                    let r_old = if a == 0 { y[0] } else { rf[a - 1] };
                    let m = metrics::step_metrics(&y, r_old, r_new, a..b, 2.0, 0.5, ts);
                    settle.push(m.settling_time);
                    sse.push(Some(m.steady_state_error));
                }
                push("settling time (0.5 deg band)", "s", settle);
                push("steady-state error (last 2 s)", "deg", sse);
            }
        }
        if object > 0 {
            let held: Vec<Option<f64>> = runs
                .iter()
                .map(|r| {
                    r.results
                        .need("object.held")
                        .map(|h| metrics::true_from(h, a..b).map(|j| (j - a) as f64 * ts))
                })
                .collect::<Result<_, _>>()?;
            rows.push(Row {
                window: wname.clone(),
                finger: "all",
                metric: "held from (then to the window's end)",
                unit: "s",
                values: held,
            });
        }
        let mut tmax = Vec::new();
        let mut smax = Vec::new();
        for r in runs {
            let (mut t, mut s) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
            for f in FINGERS {
                let tw = signal(&r.results, &format!("plant_{f}.T_wire"), Some("degC"))?.0;
                let sw = signal(&r.results, &format!("plant_{f}.sigma"), Some("MPa"))?.0;
                t = t.max(metrics::max_over(&tw, a..b).unwrap_or(t));
                s = s.max(metrics::max_over(&sw, a..b).unwrap_or(s));
            }
            tmax.push(Some(t));
            smax.push(Some(s));
        }
        rows.push(Row {
            window: wname.clone(),
            finger: "all",
            metric: "max wire temperature",
            unit: "degC",
            values: tmax,
        });
        rows.push(Row {
            window: wname,
            finger: "all",
            metric: "max wire stress",
            unit: "MPa",
            values: smax,
        });
    }
    let mut s = String::new();
    let labels: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    let _ = writeln!(s, "\n### Postures and grasps, per window\n");
    let _ = write!(s, "| window | finger | metric | unit |");
    for l in &labels {
        let _ = write!(s, " {l} |");
    }
    let _ = writeln!(s);
    let _ = write!(s, "|---|---|---|---|");
    for _ in &labels {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
    for r in &rows {
        let _ = write!(
            s,
            "| {} | {} | {} | {} |",
            cell(&r.window),
            r.finger,
            r.metric,
            r.unit
        );
        for v in &r.values {
            let _ = write!(s, " {} |", fmt(*v).replace("not reached", "never"));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "\n\"never\" in a time row: no contact, or not held at the window's end. Objects are presented only \
         during their grip's window; the hand drawing shows every finger at its angle at the end of each posture window \
         (docs/model-reference.md §5.1 says how it is drawn)."
    );
    let mut files = Vec::new();
    if plots {
        font();
        files.push(angles(out, exp, runs, &windows)?);
        files.push(grips(out, exp, runs, &windows)?);
        let (file, note) = drawing(out, exp, runs)?;
        files.push(file);
        let _ = writeln!(
            s,
            "\nThe hand at the end of each posture (docs/model-reference.md §5.1): {note}."
        );
    }
    Ok((s, files))
}

/// The five angles with their references and the first contact of each grip window.
fn angles(
    out: &Path,
    exp: &Experiment,
    runs: &[Run],
    windows: &[(usize, usize, i64, i64)],
) -> Result<String, String> {
    let file = format!("{}_angles.png", exp.id);
    let path = out.join(&file);
    let root = BitMapBackend::new(&path, (1500, 40 + 5 * 260)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(
        &format!(
            "{}: finger angles, references (dashed) and first contacts (dots)",
            exp.title
        ),
        ("sans-serif", 24),
    )
    .map_err(|e| e.to_string())?;
    let areas = body.split_evenly((5, 1));
    let ts = runs[0].results.base_step;
    for (i, (f, area)) in FINGERS.iter().zip(areas.iter()).enumerate() {
        let n = i + 1;
        let t = runs[0].results.time();
        let mut curves = Vec::new();
        let mut refs = Vec::new();
        let mut dots: Vec<(f64, f64, usize)> = Vec::new();
        for (j, r) in runs.iter().enumerate() {
            let y = signal(&r.results, &format!("plant_{f}.theta"), Some("deg"))?.0;
            let rf = signal(&r.results, &format!("command.theta_ref_{n}"), Some("deg"))?.0;
            let c = r.results.need(&format!("object.contact_{n}"))?;
            for &(a, b, _, object) in windows {
                if object > 0 {
                    if let Some(k) = metrics::first_true(c, a..b) {
                        dots.push((k as f64 * ts, y[k], j));
                    }
                }
            }
            curves.push(Curve {
                label: format!("theta, {}", r.label),
                x: t,
                y,
                color: Some(j),
            });
            refs.push((rf, j));
        }
        let y_all: Vec<Curve> = curves
            .iter()
            .map(|c| Curve {
                label: String::new(),
                x: c.x,
                y: c.y.clone(),
                color: c.color,
            })
            .chain(refs.iter().map(|(rf, j)| Curve {
                label: String::new(),
                x: t,
                y: rf.clone(),
                color: Some(*j),
            }))
            .collect();
        let (y0, y1) = crate::plots::range(&y_all);
        let mut chart = ChartBuilder::on(area)
            .caption(*f, ("sans-serif", 18))
            .margin(6)
            .margin_right(30)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t[0]..t[t.len() - 1], y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("angle (deg)")
            .label_style(("sans-serif", 13))
            .max_light_lines(1)
            .draw()
            .map_err(|e| e.to_string())?;
        for &(a, _, posture, _) in windows {
            let x = a as f64 * ts;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, y0), (x, y1)],
                    BLACK.mix(0.25),
                )))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    name(&POSTURES, posture).to_string(),
                    (x + 0.3, y1 - 0.05 * (y1 - y0)),
                    ("sans-serif", 12),
                )))
                .map_err(|e| e.to_string())?;
        }
        for c in &curves {
            let style = COLORS[c.color.unwrap() % COLORS.len()].stroke_width(1);
            chart
                .draw_series(LineSeries::new(
                    c.x.iter().copied().zip(c.y.iter().copied()),
                    style,
                ))
                .map_err(|e| e.to_string())?
                .label(c.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        for (rf, j) in &refs {
            let style = COLORS[*j % COLORS.len()].mix(0.6).stroke_width(1);
            let pts: Vec<(f64, f64)> = t.iter().copied().zip(rf.iter().copied()).collect();
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(
                dots.iter()
                    .map(|&(x, y, j)| Circle::new((x, y), 4, COLORS[j % COLORS.len()].filled())),
            )
            .map_err(|e| e.to_string())?;
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(file)
}

/// Grip torques −τ_i, one panel per controller.
fn grips(
    out: &Path,
    exp: &Experiment,
    runs: &[Run],
    _windows: &[(usize, usize, i64, i64)],
) -> Result<String, String> {
    let file = format!("{}_grip.png", exp.id);
    let path = out.join(&file);
    let root = BitMapBackend::new(&path, (1500, 40 + 300 * runs.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(&format!("{}: grip torques", exp.title), ("sans-serif", 24))
        .map_err(|e| e.to_string())?;
    let areas = body.split_evenly((runs.len(), 1));
    for (r, area) in runs.iter().zip(areas.iter()) {
        let t = r.results.time();
        let mut curves = Vec::new();
        for (i, f) in FINGERS.iter().enumerate() {
            let tau = signal(&r.results, &format!("object.tau_{}", i + 1), Some("mN.m"))?.0;
            curves.push(Curve {
                label: f.to_string(),
                x: t,
                y: tau.iter().map(|v| -v).collect(),
                color: Some(i),
            });
        }
        let mut extra = curves;
        let hold = signal(&r.results, "object.tau_hold", Some("mN.m"))
            .map(|x| x.0)
            .unwrap_or_else(|_| vec![1.0; t.len()]);
        extra.push(Curve {
            label: "tau_hold".into(),
            x: t,
            y: hold,
            color: None,
        });
        panel(
            area,
            &format!("grip torque -tau_i, {}", r.label),
            "torque (mN.m)",
            "time (s)",
            &extra,
        )?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(file)
}

/// The hand at the end of every posture window, one drawing per posture and controller
/// (crate::hand_drawing).
fn drawing(out: &Path, exp: &Experiment, runs: &[Run]) -> Result<(String, String), String> {
    let file = format!("{}_hand.png", exp.id);
    let recs = runs
        .iter()
        .map(|r| crate::hand_drawing::Recording::of(&r.label, &r.results))
        .collect::<Result<Vec<_>, _>>()?;
    let d = crate::hand_drawing::figure(&out.join(&file), &exp.title, &recs)?;
    Ok((file, d.note()))
}
