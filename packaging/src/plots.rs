//! PNG plots like the paper's figures (plotters, bitmap backend, embedded DejaVu font so
//! no system font library is needed).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use cosim::evaluate::to_display;
use cosim::Results;

use crate::experiment::{Experiment, PanelSpec};
use crate::runner::{file_label, Run};

pub use identify::plot::{font, COLORS};

/// One curve: label, x, y, color index (None = black reference).
pub struct Curve<'a> {
    pub label: String,
    pub x: &'a [f64],
    pub y: Vec<f64>,
    pub color: Option<usize>,
}

pub fn range(curves: &[Curve]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in curves {
        for &v in &c.y {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-9);
    (lo - pad, hi + pad)
}

pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// The corner of the plot where the legend covers the fewest curve points.
fn legend_corner(
    curves: &[Curve],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let covered = |right: bool, upper: bool| {
        let (bx0, bx1) = if right {
            (x1 - 0.22 * (x1 - x0), x1)
        } else {
            (x0, x0 + 0.22 * (x1 - x0))
        };
        let (by0, by1) = if upper {
            (y1 - 0.3 * (y1 - y0), y1)
        } else {
            (y0, y0 + 0.3 * (y1 - y0))
        };
        curves
            .iter()
            .flat_map(|c| c.x.iter().zip(&c.y))
            .filter(|(x, y)| (bx0..=bx1).contains(*x) && (by0..=by1).contains(*y))
            .count()
    };
    corners
        .into_iter()
        .min_by_key(|&(_, r, u)| covered(r, u))
        .map(|c| c.0)
        .unwrap()
}

pub fn panel(
    area: &Area,
    title: &str,
    y_desc: &str,
    x_desc: &str,
    curves: &[Curve],
) -> Result<(), String> {
    let x0 = curves
        .iter()
        .filter_map(|c| c.x.first())
        .fold(f64::INFINITY, |a, &b| a.min(b));
    let x1 = curves
        .iter()
        .filter_map(|c| c.x.last())
        .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    let (y0, y1) = range(curves);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(8)
        .margin_right(30)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .max_light_lines(2)
        .draw()
        .map_err(|e| e.to_string())?;
    for c in curves {
        let style: ShapeStyle = match c.color {
            Some(i) => COLORS[i % COLORS.len()].stroke_width(1),
            None => BLACK.stroke_width(2),
        };
        let pts = c.x.iter().copied().zip(c.y.iter().copied());
        let legend_style = style;
        chart
            .draw_series(LineSeries::new(pts, style))
            .map_err(|e| e.to_string())?
            .label(c.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend_style));
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(legend_corner(curves, (x0, x1), (y0, y1)))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// A recorded signal in a reporting unit (default: its display unit), and that unit.
pub fn signal(r: &Results, name: &str, unit: Option<&str>) -> Result<(Vec<f64>, String), String> {
    let i = r
        .names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| format!("plot: \"{name}\" was not recorded"))?;
    let (u, d) = r.units[i].clone();
    let u = u.unwrap_or_default();
    let target = unit.map(str::to_owned).or(d).unwrap_or_else(|| u.clone());
    let f = to_display(&u, &target)?;
    Ok((r.cols[i].iter().map(|&x| f(x)).collect(), target))
}

fn draw_panel(area: &Area, p: &PanelSpec, runs: &[Run]) -> Result<(), String> {
    let t = runs[0].results.time();
    let mut curves = Vec::new();
    let mut unit = p.unit.clone().unwrap_or_default();
    let reference = match &p.reference {
        Some(r) => {
            let (y, u) = signal(&runs[0].results, r, p.unit.as_deref())?;
            unit = u;
            Some(y)
        }
        None => None,
    };
    if let (Some(y), false) = (&reference, p.error) {
        curves.push(Curve {
            label: format!("reference {}", p.reference.as_deref().unwrap_or("")),
            x: t,
            y: y.clone(),
            color: None,
        });
    }
    for (i, run) in runs.iter().enumerate() {
        for (j, name) in p.signals.iter().enumerate() {
            let (y, u) = signal(
                &run.results,
                name,
                p.unit.as_deref().or(Some(&unit)).filter(|u| !u.is_empty()),
            )?;
            unit = u;
            let y = match (&reference, p.error) {
                (Some(r), true) => {
                    let (rr, _) =
                        signal(&run.results, p.reference.as_deref().unwrap(), Some(&unit))?;
                    let _ = r;
                    y.iter().zip(&rr).map(|(a, b)| a - b).collect()
                }
                _ => y,
            };
            let what = if p.error {
                format!("{name} - reference")
            } else {
                name.clone()
            };
            curves.push(Curve {
                label: if runs.len() > 1 {
                    format!("{what}, {}", run.label)
                } else {
                    what
                },
                x: t,
                y,
                color: Some(i * p.signals.len() + j),
            });
        }
    }
    let y_desc = if unit.is_empty() {
        "-".to_string()
    } else {
        unit
    };
    panel(area, &p.title, &y_desc, "time (s)", &curves)
}

/// The plots an experiment file asks for (and the built-in ones of Exp. a): file names.
pub fn experiment(out: &Path, exp: &Experiment, runs: &[Run]) -> Result<Vec<String>, String> {
    font();
    let mut files = Vec::new();
    if exp.observers.is_some() {
        let name = format!("{}.png", exp.id);
        observers(&out.join(&name), runs)?;
        files.push(name);
        let name = format!("{}_hysteresis.png", exp.id);
        hysteresis(
            &out.join(&name),
            &runs[0].results,
            &format!("open loop, {}", runs[0].label),
        )?;
        files.push(name);
    }
    for (i, p) in exp.plots.iter().enumerate() {
        let name = if exp.plots.len() == 1 {
            format!("{}.png", exp.id)
        } else {
            format!("{}_{}.png", exp.id, file_label(&p.title))
        };
        let path = out.join(&name);
        let root =
            BitMapBackend::new(&path, (1400, 40 + 315 * p.panel.len() as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (top, body) = root.split_vertically(40);
        top.titled(&p.title, ("sans-serif", 26))
            .map_err(|e| e.to_string())?;
        let areas = body.split_evenly((p.panel.len(), 1));
        for (panel, area) in p.panel.iter().zip(areas.iter()) {
            draw_panel(area, panel, runs)
                .map_err(|e| format!("{}: plot {}: {e}", exp.path.display(), i + 1))?;
        }
        root.present().map_err(|e| e.to_string())?;
        files.push(name);
    }
    Ok(files)
}

/// Exp. a: plant angle against the nominal model and the two observers, one panel per period.
pub fn observers(path: &Path, runs: &[Run]) -> Result<(), String> {
    let root = BitMapBackend::new(path, (1400, 300 * runs.len() as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(
        "Exp. a: plant angle, nominal model and observers (open loop)",
        ("sans-serif", 26),
    )
    .map_err(|e| e.to_string())?;
    let areas = body.split_evenly((runs.len(), 1));
    for (run, area) in runs.iter().zip(areas.iter()) {
        let r = &run.results;
        let (left, right) = area.split_horizontally(820);
        let t = r.time();
        let th = signal(r, "plant.theta", Some("deg"))?.0;
        let nom = signal(r, "nominal_model_theta", Some("deg"))?.0;
        let vg = signal(r, "vgeso.theta1_hat", Some("deg"))?.0;
        let le = signal(r, "leso.theta1_hat", Some("deg"))?.0;
        let curves = [
            Curve {
                label: "plant".into(),
                x: t,
                y: th.clone(),
                color: None,
            },
            Curve {
                label: "nominal model".into(),
                x: t,
                y: nom,
                color: Some(2),
            },
            Curve {
                label: "VGESO theta1_hat".into(),
                x: t,
                y: vg.clone(),
                color: Some(0),
            },
            Curve {
                label: "LESO theta1_hat".into(),
                x: t,
                y: le.clone(),
                color: Some(1),
            },
        ];
        let period = run.label.trim_start_matches('P');
        panel(
            &left,
            &format!("u = 0.2 - 0.2 cos(2 pi t / {period} s)"),
            "angle (deg)",
            "time (s)",
            &curves,
        )?;
        // The observers lie on the plant curve at this scale: show their errors beside it.
        let diff = |y: &[f64]| y.iter().zip(&th).map(|(a, b)| a - b).collect::<Vec<f64>>();
        let errors = [
            Curve {
                label: "VGESO - plant".into(),
                x: t,
                y: diff(&vg),
                color: Some(0),
            },
            Curve {
                label: "LESO - plant".into(),
                x: t,
                y: diff(&le),
                color: Some(1),
            },
        ];
        panel(
            &right,
            "observer estimation error",
            "error (deg)",
            "time (s)",
            &errors,
        )?;
    }
    root.present().map_err(|e| e.to_string())
}

/// The hysteresis loop of an open-loop run: R and the angle against wire temperature.
pub fn hysteresis(path: &Path, r: &Results, what: &str) -> Result<(), String> {
    let root = BitMapBackend::new(path, (1400, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(&format!("Hysteresis loop ({what})"), ("sans-serif", 26))
        .map_err(|e| e.to_string())?;
    let (l, rr) = body.split_horizontally(700);
    let temp = signal(r, "plant.T_wire", Some("degC"))?.0;
    let c1 = [Curve {
        label: "martensite fraction R".into(),
        x: &temp,
        y: signal(r, "plant.R_m", None)?.0,
        color: Some(0),
    }];
    let c2 = [Curve {
        label: "joint angle".into(),
        x: &temp,
        y: signal(r, "plant.theta", Some("deg"))?.0,
        color: Some(1),
    }];
    xy_panel(&l, "R against wire temperature", "R (-)", &c1)?;
    xy_panel(&rr, "Angle against wire temperature", "angle (deg)", &c2)?;
    root.present().map_err(|e| e.to_string())
}

fn xy_panel(area: &Area, title: &str, y_desc: &str, curves: &[Curve]) -> Result<(), String> {
    let xs: Vec<f64> = curves.iter().flat_map(|c| c.x.iter().copied()).collect();
    let (x0, x1) = (
        xs.iter().copied().fold(f64::INFINITY, f64::min),
        xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (y0, y1) = range(curves);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("wire temperature (degC)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| e.to_string())?;
    for c in curves {
        let style = COLORS[c.color.unwrap_or(0)].stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                c.x.iter().copied().zip(c.y.iter().copied()),
                style,
            ))
            .map_err(|e| e.to_string())?
            .label(c.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}
