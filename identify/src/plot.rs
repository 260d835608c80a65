//! PNG plots (plotters' bitmap backend with the embedded DejaVu font, so no system font
//! library is needed): stacked panels of time series.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

/// Register the embedded font once (every PNG of the project, identify's and the reports').
pub fn font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// The project's curve colors (black is the data or the reference), for identify's plots
/// and the reports' alike.
pub const COLORS: [RGBColor; 4] = [
    RGBColor(200, 30, 30),
    RGBColor(30, 90, 200),
    RGBColor(20, 140, 60),
    RGBColor(150, 80, 200),
];

/// One curve of a panel: label, values (against the panel's time), color (None: black),
/// and whether to draw it as dots (for noisy residuals) rather than a line.
pub struct Curve<'a> {
    pub label: &'a str,
    pub y: &'a [f64],
    pub color: Option<usize>,
    pub dots: bool,
}

impl<'a> Curve<'a> {
    pub fn line(label: &'a str, y: &'a [f64], color: Option<usize>) -> Self {
        Curve {
            label,
            y,
            color,
            dots: false,
        }
    }
    pub fn dots(label: &'a str, y: &'a [f64], color: usize) -> Self {
        Curve {
            label,
            y,
            color: Some(color),
            dots: true,
        }
    }
}

/// One panel: title, y-axis label, curves.
pub struct Panel<'a> {
    pub title: String,
    pub y_desc: &'a str,
    pub curves: Vec<Curve<'a>>,
}

fn y_range(curves: &[Curve]) -> (f64, f64) {
    let (lo, hi) = curves
        .iter()
        .flat_map(|c| c.y.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-9);
    (lo - pad, hi + pad)
}

/// Draw `panels` stacked, against `time` (s), into a PNG at `path`.
pub fn panels(path: &Path, title: &str, time: &[f64], panels: &[Panel]) -> Result<(), String> {
    font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (1400, 40 + 330 * panels.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (top, body) = root.split_vertically(40);
    top.titled(title, ("sans-serif", 24)).map_err(|e| err(&e))?;
    let (x0, x1) = (time[0], time[time.len() - 1]);
    for (p, area) in panels
        .iter()
        .zip(body.split_evenly((panels.len(), 1)).iter())
    {
        let (y0, y1) = y_range(&p.curves);
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 18))
            .margin(8)
            .margin_right(30)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(p.y_desc)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .max_light_lines(2)
            .draw()
            .map_err(|e| err(&e))?;
        for c in &p.curves {
            let style: ShapeStyle = match c.color {
                Some(i) => COLORS[i % COLORS.len()].stroke_width(2),
                None => BLACK.stroke_width(1),
            };
            let pts = time.iter().copied().zip(c.y.iter().copied());
            let drawn = if c.dots {
                let fill = style.color.filled();
                chart
                    .draw_series(pts.map(|p| Circle::new(p, 1, fill)))
                    .map_err(|e| err(&e))?
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|e| err(&e))?
            };
            drawn
                .label(c.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}
