//! PNG plots like the paper's figures (plotters, bitmap backend, embedded DejaVu font so
//! no system font library is needed).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cosim::Trace;

const COLORS: [RGBColor; 4] = [
    RGBColor(200, 30, 30),
    RGBColor(30, 90, 200),
    RGBColor(20, 140, 60),
    RGBColor(150, 80, 200),
];

fn font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// One curve: label, x, y, color index (None = black reference).
pub struct Curve<'a> {
    pub label: String,
    pub x: &'a [f64],
    pub y: Vec<f64>,
    pub color: Option<usize>,
}

fn range(curves: &[Curve]) -> (f64, f64) {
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

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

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

fn panel(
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

/// Closed loop: angle with reference, error, current and sliding variable, with every
/// controller overlaid (as in the paper's Figs. 7–19).
pub fn closed_loop(path: &Path, title: &str, runs: &[(String, &Trace)]) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, (1400, 1300)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(title, ("sans-serif", 26))
        .map_err(|e| e.to_string())?;
    let areas = body.split_evenly((4, 1));
    let t = runs[0].1.col("time");
    let mut angle = vec![Curve {
        label: "reference r".into(),
        x: t,
        y: runs[0].1.col("ref_deg").to_vec(),
        color: None,
    }];
    let mut err = Vec::new();
    let mut cur = Vec::new();
    let mut s = Vec::new();
    for (i, (name, tr)) in runs.iter().enumerate() {
        angle.push(Curve {
            label: format!("theta, {name}"),
            x: t,
            y: tr.col("theta_deg").to_vec(),
            color: Some(i),
        });
        let e: Vec<f64> = tr
            .col("theta_deg")
            .iter()
            .zip(tr.col("ref_deg"))
            .map(|(a, b)| a - b)
            .collect();
        err.push(Curve {
            label: format!("theta - r, {name}"),
            x: t,
            y: e,
            color: Some(i),
        });
        cur.push(Curve {
            label: format!("u, {name}"),
            x: t,
            y: tr.col("current_A").to_vec(),
            color: Some(i),
        });
        s.push(Curve {
            label: format!("s, {name}"),
            x: t,
            y: tr.col("s").to_vec(),
            color: Some(i),
        });
    }
    panel(&areas[0], "Joint angle", "angle (deg)", "time (s)", &angle)?;
    panel(&areas[1], "Tracking error", "error (deg)", "time (s)", &err)?;
    panel(
        &areas[2],
        "Control current",
        "current (A)",
        "time (s)",
        &cur,
    )?;
    panel(&areas[3], "Sliding variable", "s (-)", "time (s)", &s)?;
    root.present().map_err(|e| e.to_string())
}

/// Exp. a: plant angle against the nominal model and the two observers, one panel per period.
pub fn observers(path: &Path, runs: &[(f64, &Trace)]) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, (1400, 300 * runs.len() as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(
        "Exp. a: plant angle, nominal model and observers (open loop)",
        ("sans-serif", 26),
    )
    .map_err(|e| e.to_string())?;
    let areas = body.split_evenly((runs.len(), 1));
    for ((period, tr), area) in runs.iter().zip(areas.iter()) {
        let (left, right) = area.split_horizontally(820);
        let t = tr.col("time");
        let th = tr.col("theta_deg");
        let curves = [
            Curve {
                label: "plant".into(),
                x: t,
                y: th.to_vec(),
                color: None,
            },
            Curve {
                label: "nominal model".into(),
                x: t,
                y: tr.col("nominal_deg").to_vec(),
                color: Some(2),
            },
            Curve {
                label: "VGESO theta1_hat".into(),
                x: t,
                y: tr.col("vgeso_deg").to_vec(),
                color: Some(0),
            },
            Curve {
                label: "LESO theta1_hat".into(),
                x: t,
                y: tr.col("leso_deg").to_vec(),
                color: Some(1),
            },
        ];
        panel(
            &left,
            &format!("u = 0.2 - 0.2 cos(2 pi t / {period} s)"),
            "angle (deg)",
            "time (s)",
            &curves,
        )?;
        // The observers lie on the plant curve at this scale: show their errors beside it.
        let diff = |c: &str| {
            tr.col(c)
                .iter()
                .zip(th)
                .map(|(a, b)| a - b)
                .collect::<Vec<f64>>()
        };
        let errors = [
            Curve {
                label: "VGESO - plant".into(),
                x: t,
                y: diff("vgeso_deg"),
                color: Some(0),
            },
            Curve {
                label: "LESO - plant".into(),
                x: t,
                y: diff("leso_deg"),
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
pub fn hysteresis(path: &Path, tr: &Trace, what: &str) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, (1400, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, body) = root.split_vertically(40);
    top.titled(&format!("Hysteresis loop ({what})"), ("sans-serif", 26))
        .map_err(|e| e.to_string())?;
    let (l, r) = body.split_horizontally(700);
    let temp = tr.col("T_degC");
    let c1 = [Curve {
        label: "martensite fraction R".into(),
        x: temp,
        y: tr.col("R").to_vec(),
        color: Some(0),
    }];
    let c2 = [Curve {
        label: "joint angle".into(),
        x: temp,
        y: tr.col("theta_deg").to_vec(),
        color: Some(1),
    }];
    xy_panel(&l, "R against wire temperature", "R (-)", &c1)?;
    xy_panel(&r, "Angle against wire temperature", "angle (deg)", &c2)?;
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
