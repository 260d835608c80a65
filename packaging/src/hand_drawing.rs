//! The hand drawn (docs/model-reference.md §5.1): one picture of the whole hand at one
//! sample, the figure of the hand at the end of each posture window (`<id>_hand.png`)
//! and the animation of a run (`<id>.gif`, 10 frames per simulated second).
//!
//! The drawing is a palm with the five fingers at their knuckles: the four fingers side by
//! side above it, the thumb opposed at its left. Each finger is drawn in its own lane as the
//! side view of its plane of motion (every plane seen from the same side), so that its link
//! turns clockwise by its flexion angle θ from the extended position; the presented object is
//! drawn in every lane of a finger that can touch it. Everything is placed in millimetres in
//! one frame (x right, y up) and scaled to the pixels of the area it is drawn in; the drawing
//! is a pure function of the recorded values, so the same run gives the same bytes.

use std::borrow::Cow;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

use cosim::Results;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::systems::FINGERS;
use sma_physics::POSTURE_NAMES;

/// The drawn finger link, joint to fingertip (mm): a finger link of about 80 mm.
pub const LINK_MM: f64 = 80.0;
/// The knuckle (joint axis) of each finger, thumb … little, in mm, and the direction of the
/// extended finger (θ = 0) in degrees counter-clockwise from +x: the four fingers point up,
/// one lane of 95 mm each; the thumb sits at the palm's left edge, pointing away from it, and
/// flexes up towards the fingers.
pub const KNUCKLES: [(f64, f64, f64); 5] = [
    (-18.0, -55.0, 180.0),
    (0.0, 0.0, 90.0),
    (95.0, 0.0, 90.0),
    (190.0, 0.0, 90.0),
    (285.0, 0.0, 90.0),
];
/// The palm (mm): x from, x to, y from, y to.
pub const PALM: (f64, f64, f64, f64) = (-18.0, 368.0, -100.0, 0.0);
/// The part of the frame the drawing needs (mm): x from, x to, y from, y to.
const VIEW: (f64, f64, f64, f64) = (-112.0, 378.0, -106.0, 94.0);
/// The drawn finger's width (mm).
const FINGER_MM: f64 = 13.0;

/// Colours (multiples of 51, or one of the palette's `SPECIAL` ones, so that the GIF holds
/// them exactly).
pub const PALM_COLOR: RGBColor = RGBColor(255, 230, 204);
const KNUCKLE: RGBColor = RGBColor(102, 51, 0);
pub const OBJECT_FILL: RGBColor = RGBColor(204, 229, 255);
pub const OBJECT_EDGE: RGBColor = RGBColor(0, 102, 204);
pub const CONTACT: RGBColor = RGBColor(204, 0, 204);
const REF_COLOR: RGBColor = RGBColor(102, 102, 102);
const GREY: RGBColor = RGBColor(153, 153, 153);

/// The finger's colour by its distance from its reference: green at 0, orange at 2.5°,
/// red from 5° on.
pub fn error_color(err_deg: f64) -> RGBColor {
    let e = err_deg.abs().min(5.0);
    let mix = |a: (u8, u8, u8), b: (u8, u8, u8), t: f64| {
        let f = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * t).round() as u8;
        RGBColor(f(a.0, b.0), f(a.1, b.1), f(a.2, b.2))
    };
    let (green, orange, red) = ((0, 153, 51), (255, 153, 0), (204, 0, 0));
    if !e.is_finite() {
        RGBColor(red.0, red.1, red.2)
    } else if e <= 2.5 {
        mix(green, orange, e / 2.5)
    } else {
        mix(orange, red, (e - 2.5) / 2.5)
    }
}

/// Where GraspObject places the presented object for one finger: the circle of radius ρ at
/// distance D from the joint, at angle φ from the extended finger (flexion positive), with
/// the run's radius and distance scales and angle offset applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// D·s_D (m)
    pub distance: f64,
    /// φ + Δφ (rad)
    pub angle: f64,
    /// ρ·s_ρ (m)
    pub radius: f64,
}

impl Placement {
    /// θc = φ + asin(ρ/D), the angle at which the finger touches (rad).
    pub fn contact_angle(&self) -> f64 {
        self.angle + (self.radius / self.distance).asin()
    }
    /// The drawn circle's centre: at distance D, at the angle 2·θc − φ from the extended
    /// finger (the circle mirrored across the finger at θc, on the side it closes towards,
    /// with the same D, ρ and θc), and its radius (mm, rad).
    pub fn drawn(&self) -> (f64, f64, f64) {
        (
            self.distance * 1e3,
            2.0 * self.contact_angle() - self.angle,
            self.radius * 1e3,
        )
    }
    /// Distance of the contact point from the joint along the link (mm).
    pub fn contact_mm(&self) -> f64 {
        (self.distance.powi(2) - self.radius.powi(2))
            .max(0.0)
            .sqrt()
            * 1e3
    }
}

/// One finger at one sample.
#[derive(Clone, Debug, Default)]
pub struct Finger {
    /// angle θ (rad), flexion positive
    pub theta: f64,
    /// its reference (rad)
    pub theta_ref: f64,
    /// in contact with the object
    pub contact: bool,
    /// the grip torque −τ (N·m)
    pub grip: f64,
    /// where the presented object is for this finger (None: no object, or it cannot touch it)
    pub object: Option<Placement>,
    /// the finger touched for the first time in this posture a moment ago: ring the mark
    pub first: bool,
}

/// The hand at one sample, with its title.
#[derive(Clone, Debug, Default)]
pub struct Hand {
    pub title: String,
    pub fingers: [Finger; 5],
}

/// The scale and origin of the drawing in an area: pixel = origin + scale·(x, −y).
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub scale: f64,
    pub ox: f64,
    pub oy: f64,
}

/// Height of the title above the drawing (px).
const TITLE_PX: i32 = 22;

impl Layout {
    /// The layout of the drawing in an area of `w` × `h` pixels (a title line on top).
    pub fn fit(w: u32, h: u32) -> Layout {
        let (x0, x1, y0, y1) = VIEW;
        let hh = (h as f64 - TITLE_PX as f64).max(1.0);
        let scale = (w as f64 / (x1 - x0)).min(hh / (y1 - y0));
        let ox = (w as f64 - scale * (x1 - x0)) / 2.0 - scale * x0;
        let oy = TITLE_PX as f64 + (hh - scale * (y1 - y0)) / 2.0 + scale * y1;
        Layout { scale, ox, oy }
    }
    /// A point of the frame (mm) in pixels.
    pub fn px(&self, (x, y): (f64, f64)) -> (i32, i32) {
        (
            (self.ox + self.scale * x).round() as i32,
            (self.oy - self.scale * y).round() as i32,
        )
    }
    /// The point of finger `i` (0 thumb … 4 little) at distance `r` mm from its joint along
    /// the direction that is `angle` (rad) clockwise from its extended position (mm).
    pub fn along(i: usize, r: f64, angle: f64) -> (f64, f64) {
        let (x, y, dir) = KNUCKLES[i];
        let b = dir.to_radians() - angle;
        (x + r * b.cos(), y + r * b.sin())
    }
    /// The fingertip of finger `i` at angle θ (rad), in pixels.
    pub fn tip(&self, i: usize, theta: f64) -> (i32, i32) {
        self.px(Layout::along(i, LINK_MM, theta))
    }
    /// The pixels of finger `i`'s lane: where only it (and its object) is drawn,
    /// (x from, y from, x to, y to).
    pub fn lane(&self, i: usize) -> (i32, i32, i32, i32) {
        let (a, b) = if i == 0 {
            ((-112.0, -70.0), (-25.0, 60.0))
        } else {
            let x = KNUCKLES[i].0;
            ((x - 14.0, 2.0), (x + 80.0, 94.0))
        };
        let (p, q) = (self.px((a.0, b.1)), self.px((b.0, a.1)));
        (p.0, p.1, q.0, q.1)
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn text(
    area: &Area,
    s: &str,
    (x, y): (i32, i32),
    size: f64,
    color: &RGBColor,
    h: HPos,
    v: VPos,
) -> Result<(), String> {
    let style = TextStyle::from(("sans-serif", size).into_font())
        .color(color)
        .pos(Pos::new(h, v));
    area.draw(&Text::new(s.to_owned(), (x, y), style))
        .map_err(err)
}

/// A dashed line between two pixels.
fn dashed(area: &Area, a: (i32, i32), b: (i32, i32), color: RGBColor) -> Result<(), String> {
    let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
    let len = (dx * dx + dy * dy).sqrt();
    let (on, off) = (5.0, 4.0);
    let mut s = 0.0;
    while s < len {
        let e = (s + on).min(len);
        let p = |t: f64| {
            (
                (a.0 as f64 + dx * t / len).round() as i32,
                (a.1 as f64 + dy * t / len).round() as i32,
            )
        };
        area.draw(&PathElement::new(vec![p(s), p(e)], color))
            .map_err(err)?;
        s += on + off;
    }
    Ok(())
}

/// A circle of the frame (centre and radius in mm) as a polygon of pixels.
fn circle_px(l: &Layout, c: (f64, f64), r: f64) -> Vec<(i32, i32)> {
    (0..72)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 72.0;
            l.px((c.0 + r * a.cos(), c.1 + r * a.sin()))
        })
        .collect()
}

/// The hand at one sample in `area`: the title, the palm, per finger its object, its
/// reference (dashed), its link coloured by the distance from the reference, its name and
/// angle, and, in contact, the contact point and the grip torque.
pub fn draw_hand(area: &Area, hand: &Hand) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let l = Layout::fit(w, h);
    text(
        area,
        &hand.title,
        (w as i32 / 2, 3),
        16.0,
        &BLACK,
        HPos::Center,
        VPos::Top,
    )?;
    let s = l.scale;
    let fpx = |v: f64| (v * s).round().max(1.0) as i32;
    // the palm
    let (x0, x1, y0, y1) = PALM;
    area.draw(&Rectangle::new(
        [l.px((x0, y1)), l.px((x1, y0))],
        PALM_COLOR.filled(),
    ))
    .map_err(err)?;
    area.draw(&Rectangle::new([l.px((x0, y1)), l.px((x1, y0))], GREY))
        .map_err(err)?;
    // the objects, under the fingers
    for (i, f) in hand.fingers.iter().enumerate() {
        if let Some(p) = f.object {
            let (d, psi, r) = p.drawn();
            let c = Layout::along(i, d, psi);
            let pts = circle_px(&l, c, r);
            area.draw(&Polygon::new(pts.clone(), OBJECT_FILL.filled()))
                .map_err(err)?;
            let mut edge = pts;
            edge.push(edge[0]);
            area.draw(&PathElement::new(edge, OBJECT_EDGE.stroke_width(2)))
                .map_err(err)?;
        }
    }
    for (i, f) in hand.fingers.iter().enumerate() {
        let base = l.px(Layout::along(i, 0.0, 0.0));
        // the extended position, faint, and the reference, dashed
        dashed(area, base, l.tip(i, 0.0), RGBColor(204, 204, 204))?;
        if f.theta_ref.is_finite() {
            dashed(area, base, l.tip(i, f.theta_ref), REF_COLOR)?;
        }
        let th = if f.theta.is_finite() { f.theta } else { 0.0 };
        let color = error_color((f.theta - f.theta_ref).to_degrees());
        // the link: a rounded bar from the knuckle to the tip
        let (a, b) = (Layout::along(i, 0.0, th), Layout::along(i, LINK_MM, th));
        // the link line is the finger's pad (where it touches the object): the finger is
        // drawn on its back, the side it turns away from
        let (dx, dy) = ((b.0 - a.0) / LINK_MM, (b.1 - a.1) / LINK_MM);
        let (nx, ny) = (-dy * FINGER_MM, dx * FINGER_MM);
        let bar = vec![
            l.px(a),
            l.px(b),
            l.px((b.0 + nx, b.1 + ny)),
            l.px((a.0 + nx, a.1 + ny)),
        ];
        area.draw(&Polygon::new(bar.clone(), color.filled()))
            .map_err(err)?;
        let cap = (b.0 + nx / 2.0, b.1 + ny / 2.0);
        area.draw(&Circle::new(
            l.px(cap),
            fpx(FINGER_MM / 2.0),
            color.filled(),
        ))
        .map_err(err)?;
        let mut outline = bar;
        outline.push(outline[0]);
        area.draw(&PathElement::new(outline, BLACK.mix(0.6)))
            .map_err(err)?;
        // the knuckle
        area.draw(&Circle::new(base, fpx(FINGER_MM / 2.0), KNUCKLE.filled()))
            .map_err(err)?;
        // name and angle: in the palm below the knuckle, below the thumb
        let label = l.px(if i == 0 {
            (-62.0, -74.0)
        } else {
            (KNUCKLES[i].0 + 2.0, -12.0)
        });
        text(
            area,
            FINGERS[i],
            label,
            12.0,
            &BLACK,
            HPos::Center,
            VPos::Top,
        )?;
        text(
            area,
            &if f.theta.is_finite() {
                format!("{:.1}°", f.theta.to_degrees())
            } else {
                "NaN".into()
            },
            (label.0, label.1 + 14),
            12.0,
            &BLACK,
            HPos::Center,
            VPos::Top,
        )?;
        // the contact point, on the link where it touches the object, and the grip torque
        if let (Some(p), true) = (f.object, f.contact) {
            let c = l.px(Layout::along(i, p.contact_mm(), th));
            area.draw(&Circle::new(c, 5, CONTACT.filled()))
                .map_err(err)?;
            if f.first {
                area.draw(&Circle::new(c, 10, CONTACT.stroke_width(2)))
                    .map_err(err)?;
            }
            let (d, psi, _) = p.drawn();
            let o = l.px(Layout::along(i, d, psi));
            text(
                area,
                &format!("{:.1}", f.grip * 1e3),
                (o.0, o.1 - 1),
                13.0,
                &CONTACT,
                HPos::Center,
                VPos::Bottom,
            )?;
            text(
                area,
                "mN·m",
                (o.0, o.1 + 1),
                11.0,
                &CONTACT,
                HPos::Center,
                VPos::Top,
            )?;
        }
    }
    Ok(())
}

/// The colour key of the drawings, in one line (the top of the figure).
fn draw_key(area: &Area, (x, y): (i32, i32)) -> Result<(), String> {
    text(
        area,
        "finger colour: distance from its reference",
        (x, y),
        14.0,
        &BLACK,
        HPos::Left,
        VPos::Center,
    )?;
    let x = x + 290;
    for k in 0..=50 {
        let c = error_color(k as f64 / 10.0);
        area.draw(&Rectangle::new(
            [(x + 2 * k, y - 7), (x + 2 * k + 2, y + 7)],
            c.filled(),
        ))
        .map_err(err)?;
    }
    text(
        area,
        "0°",
        (x, y + 9),
        12.0,
        &BLACK,
        HPos::Center,
        VPos::Top,
    )?;
    text(
        area,
        "≥ 5°",
        (x + 100, y + 9),
        12.0,
        &BLACK,
        HPos::Center,
        VPos::Top,
    )?;
    let x = x + 130;
    dashed(area, (x, y), (x + 30, y), REF_COLOR)?;
    text(
        area,
        "reference",
        (x + 36, y),
        14.0,
        &BLACK,
        HPos::Left,
        VPos::Center,
    )?;
    let x = x + 120;
    area.draw(&Circle::new((x, y), 5, CONTACT.filled()))
        .map_err(err)?;
    text(
        area,
        "contact, with the grip torque",
        (x + 10, y),
        14.0,
        &BLACK,
        HPos::Left,
        VPos::Center,
    )?;
    let x = x + 215;
    area.draw(&Circle::new((x, y), 7, OBJECT_FILL.filled()))
        .map_err(err)?;
    area.draw(&Circle::new((x, y), 7, OBJECT_EDGE.stroke_width(2)))
        .map_err(err)?;
    text(
        area,
        "object (GraspObject), in each finger's plane",
        (x + 12, y),
        14.0,
        &BLACK,
        HPos::Left,
        VPos::Center,
    )
}

/// The recorded values a drawing needs, from one run's recording.
pub struct Recording<'a> {
    pub label: String,
    pub base_step: f64,
    pub len: usize,
    theta: Vec<&'a [f64]>,
    theta_ref: Vec<&'a [f64]>,
    contact: Vec<&'a [f64]>,
    tau: Vec<&'a [f64]>,
    temp: Vec<&'a [f64]>,
    posture: &'a [f64],
    object: &'a [f64],
    /// per object code 0…3 and finger, where the object is for that finger
    places: Vec<[Option<Placement>; 5]>,
}

/// What a drawing needs recorded beyond every output (the object's placement).
pub fn record() -> Vec<String> {
    crate::hand::record()
}

/// Everything a drawing reads: `record()` and the outputs it draws.
pub fn needs() -> Vec<String> {
    let mut v = record();
    v.extend(
        [
            "plant_*.theta",
            "plant_*.T_wire",
            "command.theta_ref_*",
            "object.contact_*",
            "object.tau_*",
        ]
        .map(String::from),
    );
    v
}

/// The components a hand drawing needs that `components` (name, model) lacks: the five
/// plants, the command and the object of SmaHand.ssp.
pub fn missing(components: &[(String, String)]) -> Vec<String> {
    let mut need: Vec<(String, &str)> = FINGERS
        .iter()
        .map(|f| (format!("plant_{f}"), crate::systems::PLANT))
        .collect();
    need.push(("command".into(), crate::systems::COMMAND));
    need.push(("object".into(), crate::systems::OBJECT));
    need.into_iter()
        .filter(|(n, m)| !components.iter().any(|(cn, cm)| cn == n && cm == m))
        .map(|(n, m)| format!("{n} ({m})"))
        .collect()
}

impl<'a> Recording<'a> {
    pub fn of(label: &str, r: &'a Results) -> Result<Recording<'a>, String> {
        let per = |f: &dyn Fn(usize, &str) -> String| -> Result<Vec<&'a [f64]>, String> {
            FINGERS
                .iter()
                .enumerate()
                .map(|(i, n)| r.need(&f(i + 1, n)))
                .collect()
        };
        let at0 = |n: &str| r.need(n).map(|c| c[0]);
        let mut places = vec![[None; 5]];
        for o in 1.. {
            if r.col(&format!("object.object{o}_radius")).is_none() {
                if o == 1 {
                    r.need("object.object1_radius")?;
                }
                break;
            }
            let mut p = [None; 5];
            for (i, slot) in p.iter_mut().enumerate() {
                let n = i + 1;
                if at0(&format!("object.object{o}_touches_{n}"))? != 0.0 {
                    *slot = Some(Placement {
                        distance: at0(&format!("object.object{o}_distance_{n}"))?
                            * at0("object.distance_scale")?,
                        angle: at0(&format!("object.object{o}_angle_{n}"))?
                            + at0("object.angle_offset")?,
                        radius: at0(&format!("object.object{o}_radius"))?
                            * at0("object.radius_scale")?,
                    });
                }
            }
            places.push(p);
        }
        Ok(Recording {
            label: label.to_owned(),
            base_step: r.base_step,
            len: r.len(),
            theta: per(&|_, f| format!("plant_{f}.theta"))?,
            theta_ref: per(&|n, _| format!("command.theta_ref_{n}"))?,
            contact: per(&|n, _| format!("object.contact_{n}"))?,
            tau: per(&|n, _| format!("object.tau_{n}"))?,
            temp: per(&|_, f| format!("plant_{f}.T_wire"))?,
            posture: r.need("command.posture")?,
            object: r.need("object.object")?,
            places,
        })
    }

    fn code(&self, k: usize) -> usize {
        self.object[k].max(0.0) as usize
    }

    /// The windows [a, b) in which the posture and the object hold.
    pub fn windows(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut a = 0;
        for k in 1..=self.len {
            if k == self.len
                || self.posture[k] != self.posture[a]
                || self.object[k] != self.object[a]
            {
                out.push((a, k));
                a = k;
            }
        }
        out
    }

    /// The first contacts of every finger in every window with an object: (sample, finger).
    pub fn first_contacts(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (a, b) in self.windows() {
            if self.code(a) == 0 {
                // the contact outputs are sampled: one sample into a window without an
                // object they may still show the last window's contact
                continue;
            }
            for i in 0..5 {
                if let Some(k) = (a..b).find(|&k| self.contact[i][k] != 0.0) {
                    out.push((k, i));
                }
            }
        }
        out.sort();
        out
    }

    pub fn posture_name(&self, k: usize) -> &'static str {
        usize::try_from(self.posture[k] as i64)
            .ok()
            .and_then(|c| POSTURE_NAMES.get(c))
            .copied()
            .unwrap_or("posture ?")
    }

    /// The hand at sample k, as recorded.
    pub fn hand_at(&self, k: usize) -> Hand {
        let o = self.code(k);
        let fingers = std::array::from_fn(|i| Finger {
            theta: self.theta[i][k],
            theta_ref: self.theta_ref[i][k],
            contact: self.contact[i][k] != 0.0,
            grip: -self.tau[i][k],
            object: self.places.get(o).and_then(|p| p[i]),
            first: false,
        });
        Hand {
            title: format!("{}, {}", self.posture_name(k), self.label),
            fingers,
        }
    }

    /// The wire temperatures at sample k (K).
    pub fn temps(&self, k: usize) -> [f64; 5] {
        std::array::from_fn(|i| self.temp[i][k])
    }
}

/// What was drawn: the file, its size, its frames, the time it took.
pub struct Drawn {
    pub file: String,
    pub bytes: u64,
    pub frames: usize,
    pub seconds: f64,
}

impl Drawn {
    /// "`exp_e.gif` (1001 frames, 1.2 MB, drawn in 3.4 s)"
    pub fn note(&self) -> String {
        let size = if self.bytes >= 1_000_000 {
            format!("{:.2} MB", self.bytes as f64 / 1e6)
        } else {
            format!("{:.0} kB", self.bytes as f64 / 1e3)
        };
        let frames = if self.frames > 1 {
            format!("{} frames, ", self.frames)
        } else {
            String::new()
        };
        format!(
            "`{}` ({frames}{size}, drawn in {:.2} s)",
            self.file, self.seconds
        )
    }
}

fn drawn(path: &Path, frames: usize, t0: Instant) -> Result<Drawn, String> {
    Ok(Drawn {
        file: path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        bytes: std::fs::metadata(path)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .len(),
        frames,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The cell of the figure (px).
pub const CELL: (u32, u32) = (560, 270);
const HEAD_PX: u32 = 70;

/// The figure: the hand at the end of every posture window (rows; the open windows between
/// postures left out when there are others) for every run (columns).
pub fn figure(path: &Path, title: &str, runs: &[Recording]) -> Result<Drawn, String> {
    crate::plots::font();
    let t0 = Instant::now();
    let first = runs.first().ok_or("no run to draw")?;
    let all = first.windows();
    let mut shown: Vec<(usize, usize)> = all
        .iter()
        .copied()
        .filter(|&(a, _)| first.posture[a] != 0.0)
        .collect();
    if shown.is_empty() {
        shown = all;
    }
    let (cw, ch) = CELL;
    let (w, h) = (cw * runs.len() as u32, HEAD_PX + ch * shown.len() as u32);
    {
        let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (top, body) = root.split_vertically(HEAD_PX);
        text(
            &top,
            &format!("{title}: the hand at the end of each posture"),
            (w as i32 / 2, 6),
            20.0,
            &BLACK,
            HPos::Center,
            VPos::Top,
        )?;
        draw_key(&top, (10, 48))?;
        let cells = body.split_evenly((shown.len(), runs.len()));
        for (wi, &(a, b)) in shown.iter().enumerate() {
            for (ri, r) in runs.iter().enumerate() {
                let mut hand = r.hand_at(b - 1);
                hand.title = format!(
                    "{}, {} (at {:.1} s)",
                    r.posture_name(a),
                    r.label,
                    (b - 1) as f64 * r.base_step
                );
                draw_hand(&cells[wi * runs.len() + ri], &hand)?;
            }
        }
        root.present().map_err(err)?;
    }
    drawn(path, 1, t0)
}

/// One panel of the animation (px): the hand, the gauges at its right, the time bar below.
pub const PANEL: (u32, u32) = (560, 300);
const GAUGES_PX: u32 = 100;
const BAR_PX: u32 = 52;
/// Animation frames per simulated second.
pub const FPS: f64 = 10.0;

/// The five wire temperatures as gauges from 20 to 120 °C.
fn draw_gauges(area: &Area, temps: [f64; 5]) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    text(
        area,
        "wire °C",
        (w / 2, 26),
        12.0,
        &BLACK,
        HPos::Center,
        VPos::Top,
    )?;
    let (top, bottom) = (58, h - 34);
    let (lo, hi) = (20.0, 120.0);
    for (i, t) in temps.iter().enumerate() {
        let x = 8 + i as i32 * 18;
        let c = t - 273.15;
        let frac = ((c - lo) / (hi - lo)).clamp(0.0, 1.0);
        let y = bottom - (frac * (bottom - top) as f64).round() as i32;
        area.draw(&Rectangle::new(
            [(x, top), (x + 9, bottom)],
            RGBColor(229, 229, 229).filled(),
        ))
        .map_err(err)?;
        let fill = if c >= 90.0 {
            RGBColor(204, 0, 0)
        } else if c >= 60.0 {
            RGBColor(255, 102, 0)
        } else {
            RGBColor(51, 102, 204)
        };
        area.draw(&Rectangle::new([(x, y), (x + 9, bottom)], fill.filled()))
            .map_err(err)?;
        area.draw(&Rectangle::new([(x, top), (x + 9, bottom)], GREY))
            .map_err(err)?;
        text(
            area,
            &format!("{c:.0}"),
            (x + 5, top - 4),
            9.0,
            &BLACK,
            HPos::Center,
            VPos::Bottom,
        )?;
        text(
            area,
            &FINGERS[i][..1].to_uppercase(),
            (x + 5, bottom + 3),
            11.0,
            &BLACK,
            HPos::Center,
            VPos::Top,
        )?;
    }
    text(
        area,
        "90 °C: Af",
        (w / 2, bottom + 18),
        10.0,
        &GREY,
        HPos::Center,
        VPos::Top,
    )
}

/// The time bar: the run so far, the windows' starts, a mark at every first contact.
fn draw_bar(
    area: &Area,
    rec: &Recording,
    k: usize,
    windows: &[(usize, usize)],
    firsts: &[(usize, usize)],
) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let n = (rec.len.max(2) - 1) as f64;
    let (x0, x1) = (80, w as i32 - 14);
    let xk = |k: usize| x0 + ((x1 - x0) as f64 * k as f64 / n).round() as i32;
    let y = 12;
    text(
        area,
        &format!("t = {:.1} s", k as f64 * rec.base_step),
        (8, y + 5),
        13.0,
        &BLACK,
        HPos::Left,
        VPos::Center,
    )?;
    area.draw(&Rectangle::new(
        [(x0, y), (x1, y + 10)],
        RGBColor(229, 229, 229).filled(),
    ))
    .map_err(err)?;
    area.draw(&Rectangle::new(
        [(x0, y), (xk(k), y + 10)],
        RGBColor(102, 102, 102).filled(),
    ))
    .map_err(err)?;
    for &(a, _) in windows.iter().skip(1) {
        area.draw(&PathElement::new(
            vec![(xk(a), y - 3), (xk(a), y + 12)],
            BLACK,
        ))
        .map_err(err)?;
    }
    for &(kc, _) in firsts {
        let x = xk(kc);
        area.draw(&Polygon::new(
            vec![(x, y + 12), (x - 4, y + 20), (x + 4, y + 20)],
            CONTACT.filled(),
        ))
        .map_err(err)?;
    }
    text(
        area,
        "▲ first contacts",
        (x0, y + 24),
        11.0,
        &CONTACT,
        HPos::Left,
        VPos::Top,
    )?;
    text(
        area,
        &format!("{:.0} s", n * rec.base_step),
        (x1, y + 24),
        11.0,
        &BLACK,
        HPos::Right,
        VPos::Top,
    )
}

/// The samples drawn as frames: 10 per simulated second, from 0 to the end.
pub fn frame_samples(rec: &Recording) -> Vec<usize> {
    let stride = ((1.0 / FPS) / rec.base_step).round().max(1.0) as usize;
    (0..rec.len).step_by(stride).collect()
}

/// The animation of one or more runs side by side (same duration and step), 10 frames per
/// simulated second in real time: per run the hand, the wire temperatures and the time bar
/// with the first contacts; at a first contact the mark is ringed for a second.
pub fn animation(path: &Path, runs: &[Recording]) -> Result<Drawn, String> {
    crate::plots::font();
    let t0 = Instant::now();
    let first = runs.first().ok_or("no run to draw")?;
    let samples = frame_samples(first);
    let stride = samples.get(1).copied().unwrap_or(1);
    let (pw, ph) = PANEL;
    let (w, h) = (pw * runs.len() as u32, ph);
    let file = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut gif = GifWriter::new(BufWriter::new(file), w, h)?;
    let windows: Vec<Vec<(usize, usize)>> = runs.iter().map(|r| r.windows()).collect();
    let firsts: Vec<Vec<(usize, usize)>> = runs.iter().map(|r| r.first_contacts()).collect();
    // one frame: drawn, then in palette indices
    let render = |k: usize| -> Result<Vec<u8>, String> {
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let panels = root.split_evenly((1, runs.len()));
            for (ri, (r, area)) in runs.iter().zip(panels.iter()).enumerate() {
                let (upper, bar) = area.split_vertically(ph - BAR_PX);
                let (hand_area, gauges) = upper.split_horizontally(pw - GAUGES_PX);
                // a first contact since the last frame is shown (marked), and ringed for 1 s
                let mut hand = r.hand_at(k);
                for &(kc, i) in &firsts[ri] {
                    if kc <= k && k < kc + stride {
                        hand.fingers[i].contact = true;
                    }
                    if kc <= k && k < kc + 10 * stride {
                        hand.fingers[i].first = true;
                    }
                }
                draw_hand(&hand_area, &hand)?;
                draw_gauges(&gauges, r.temps(k))?;
                draw_bar(&bar, r, k, &windows[ri], &firsts[ri])?;
            }
            root.present().map_err(err)?;
        }
        Ok(quantize(&buf))
    };
    // the frames are drawn on every core, a batch at a time, and written in order (the
    // bytes do not depend on the number of cores)
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    for batch in samples.chunks(8 * threads) {
        let drawn: Vec<Vec<Result<Vec<u8>, String>>> = std::thread::scope(|sc| {
            let jobs: Vec<_> = (0..threads)
                .map(|t| {
                    let render = &render;
                    sc.spawn(move || {
                        batch
                            .iter()
                            .skip(t)
                            .step_by(threads)
                            .map(|&k| render(k))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            jobs.into_iter()
                .map(|j| {
                    j.join()
                        .unwrap_or_else(|_| vec![Err("a drawing thread panicked".into())])
                })
                .collect()
        });
        let mut parts: Vec<std::vec::IntoIter<Result<Vec<u8>, String>>> =
            drawn.into_iter().map(Vec::into_iter).collect();
        for f in 0..batch.len() {
            let idx = parts[f % threads]
                .next()
                .ok_or("a drawing thread stopped early")??;
            gif.frame(idx, (100.0 / FPS).round() as u16)?;
        }
    }
    gif.finish()?;
    drawn(path, samples.len(), t0)
}

/// The GIF palette: the 6×6×6 colour cube, 31 more greys, the drawing's own colours that
/// are not in the cube, and a transparent entry.
const TRANSPARENT: u8 = 255;
const GREYS: u32 = 31;
const SPECIAL: [(u8, u8, u8); 8] = [
    (255, 230, 204),
    (204, 229, 255),
    (229, 229, 229),
    (255, 240, 220),
    (230, 240, 255),
    (245, 245, 245),
    (90, 90, 90),
    (30, 30, 30),
];

fn palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(768);
    for r in 0..6u8 {
        for g in 0..6u8 {
            for b in 0..6u8 {
                p.extend([r * 51, g * 51, b * 51]);
            }
        }
    }
    for k in 1..=GREYS {
        let v = grey(k);
        p.extend([v, v, v]);
    }
    for c in SPECIAL {
        p.extend([c.0, c.1, c.2]);
    }
    p.extend([255, 255, 255]);
    p
}

fn grey(k: u32) -> u8 {
    ((k * 255 + GREYS.div_ceil(2)) / (GREYS + 1)) as u8
}

/// The palette entry of a colour: its own if it is one of the drawing's, else the nearest
/// of the cube and the greys.
pub fn palette_index(r: u8, g: u8, b: u8) -> u8 {
    if let Some(i) = SPECIAL.iter().position(|&c| c == (r, g, b)) {
        return 216 + GREYS as u8 + i as u8;
    }
    let q = |v: u8| ((v as u32 + 25) / 51) as u8;
    let (qr, qg, qb) = (q(r), q(g), q(b));
    let d = |a: u8, b: u8| (a as i32 - b as i32).pow(2);
    let cube = d(r, qr * 51) + d(g, qg * 51) + d(b, qb * 51);
    let m = (r as u32 + g as u32 + b as u32) / 3;
    let k = ((m * (GREYS + 1) + 127) / 255).clamp(1, GREYS);
    let v = grey(k);
    let grey = d(r, v) + d(g, v) + d(b, v);
    if grey < cube {
        216 + (k - 1) as u8
    } else {
        qr * 36 + qg * 6 + qb
    }
}

/// An RGB image in palette indices.
fn quantize(rgb: &[u8]) -> Vec<u8> {
    let mut idx = Vec::with_capacity(rgb.len() / 3);
    let mut last = ([0u8; 3], 0u8);
    for px in rgb.chunks_exact(3) {
        let c = [px[0], px[1], px[2]];
        if c != last.0 || idx.is_empty() {
            last = (c, palette_index(c[0], c[1], c[2]));
        }
        idx.push(last.1);
    }
    idx
}

/// A GIF of frames of one size with one global palette: each frame after the first holds
/// only the rectangle that changed, its unchanged pixels transparent.
struct GifWriter<W: Write> {
    enc: gif::Encoder<W>,
    w: u32,
    h: u32,
    prev: Option<Vec<u8>>,
}

impl<W: Write> GifWriter<W> {
    fn new(out: W, w: u32, h: u32) -> Result<Self, String> {
        let mut enc = gif::Encoder::new(out, w as u16, h as u16, &palette()).map_err(err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(err)?;
        Ok(GifWriter {
            enc,
            w,
            h,
            prev: None,
        })
    }

    fn frame(&mut self, idx: Vec<u8>, delay: u16) -> Result<(), String> {
        let (w, h) = (self.w as usize, self.h as usize);
        let mut frame = gif::Frame {
            delay,
            dispose: gif::DisposalMethod::Keep,
            ..Default::default()
        };
        match &self.prev {
            None => {
                frame.width = w as u16;
                frame.height = h as u16;
                frame.buffer = Cow::Borrowed(&idx);
            }
            Some(prev) => {
                let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
                for y in 0..h {
                    let row = &idx[y * w..(y + 1) * w];
                    let prow = &prev[y * w..(y + 1) * w];
                    if let Some(a) = row.iter().zip(prow).position(|(a, b)| a != b) {
                        let b = row.iter().zip(prow).rposition(|(a, b)| a != b).unwrap();
                        x0 = x0.min(a);
                        x1 = x1.max(b + 1);
                        y0 = y0.min(y);
                        y1 = y + 1;
                    }
                }
                if x1 == 0 {
                    (x0, y0, x1, y1) = (0, 0, 1, 1);
                }
                let mut sub = Vec::with_capacity((x1 - x0) * (y1 - y0));
                for y in y0..y1 {
                    for x in x0..x1 {
                        let i = y * w + x;
                        sub.push(if idx[i] == prev[i] {
                            TRANSPARENT
                        } else {
                            idx[i]
                        });
                    }
                }
                frame.left = x0 as u16;
                frame.top = y0 as u16;
                frame.width = (x1 - x0) as u16;
                frame.height = (y1 - y0) as u16;
                frame.transparent = Some(TRANSPARENT);
                frame.buffer = Cow::Owned(sub);
            }
        }
        self.enc.write_frame(&frame).map_err(err)?;
        self.prev = Some(idx);
        Ok(())
    }

    fn finish(self) -> Result<(), String> {
        let mut out = self.enc.into_inner().map_err(err)?;
        out.flush().map_err(err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    /// The cylinder as GraspObject places it by default (docs/model-reference.md §3).
    fn cylinder(i: usize) -> Placement {
        let (d, phi) = if i == 0 {
            (0.060, -10.0)
        } else {
            (0.055, -5.0)
        };
        Placement {
            distance: d,
            angle: phi * DEG,
            radius: 0.0315,
        }
    }

    fn render(hand: &Hand, (w, h): (u32, u32)) -> Vec<u8> {
        font();
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            draw_hand(&root, hand).unwrap();
            root.present().unwrap();
        }
        buf
    }

    use crate::plots::font;

    fn pixel(buf: &[u8], w: u32, (x, y): (i32, i32)) -> (u8, u8, u8) {
        let i = (y as usize * w as usize + x as usize) * 3;
        (buf[i], buf[i + 1], buf[i + 2])
    }

    fn rgb(c: RGBColor) -> (u8, u8, u8) {
        (c.0, c.1, c.2)
    }

    /// Every finger at θ with its reference there too, no object.
    fn at(angles: [f64; 5]) -> Hand {
        Hand {
            title: "test".into(),
            fingers: std::array::from_fn(|i| Finger {
                theta: angles[i] * DEG,
                theta_ref: angles[i] * DEG,
                ..Default::default()
            }),
        }
    }

    /// The point of the drawn finger near its tip, from the geometry the docs state: the
    /// knuckles of KNUCKLES, an 80 mm link turning clockwise by θ from its extended
    /// direction, the finger drawn 13 mm wide on the link's back.
    fn near_tip(i: usize, theta_deg: f64) -> (f64, f64) {
        let (x, y, dir) = [
            (-18.0, -55.0, 180.0),
            (0.0, 0.0, 90.0),
            (95.0, 0.0, 90.0),
            (190.0, 0.0, 90.0),
            (285.0, 0.0, 90.0),
        ][i];
        let b = (dir - theta_deg) * DEG;
        let back = b + 90.0 * DEG;
        (
            x + 74.0 * b.cos() + 6.5 * back.cos(),
            y + 74.0 * b.sin() + 6.5 * back.sin(),
        )
    }

    #[test]
    fn a_finger_at_0_and_at_40_deg_is_drawn_where_the_geometry_says() {
        let size = CELL;
        let l = Layout::fit(size.0, size.1);
        let green = rgb(error_color(0.0));
        let straight = render(&at([0.0; 5]), size);
        let bent = render(&at([40.0; 5]), size);
        for i in 0..5 {
            let (p0, p40) = (l.px(near_tip(i, 0.0)), l.px(near_tip(i, 40.0)));
            assert_eq!(pixel(&straight, size.0, p0), green, "{} at 0°", FINGERS[i]);
            assert_ne!(pixel(&straight, size.0, p40), green, "{} at 0°", FINGERS[i]);
            assert_eq!(pixel(&bent, size.0, p40), green, "{} at 40°", FINGERS[i]);
            assert_ne!(pixel(&bent, size.0, p0), green, "{} at 40°", FINGERS[i]);
            // and the tip the layout names is the link's end
            let tip = l.tip(i, 40.0 * DEG);
            let (x, y, dir) = KNUCKLES[i];
            let b = (dir - 40.0) * DEG;
            assert_eq!(tip, l.px((x + 80.0 * b.cos(), y + 80.0 * b.sin())));
        }
        // a finger 5° off its reference is red
        let mut off = at([40.0; 5]);
        off.fingers[2].theta_ref = 30.0 * DEG;
        let buf = render(&off, size);
        assert_eq!(
            pixel(&buf, size.0, l.px(near_tip(2, 40.0))),
            rgb(error_color(10.0))
        );
    }

    /// The postures of docs/model-reference.md §4 at their targets (seeking fingers at 33°,
    /// where they grip), with their objects.
    fn postures() -> Vec<(&'static str, Hand)> {
        let table: [(&str, [f64; 5], bool, bool); 6] = [
            ("open", [0.0; 5], false, false),
            ("pointing", [30.0, 0.0, 35.0, 35.0, 35.0], false, false),
            ("OK", [28.0, 32.0, 0.0, 0.0, 0.0], false, false),
            (
                "cylindrical grip",
                [26.0, 34.8, 34.8, 34.8, 34.8],
                true,
                false,
            ),
            (
                "spherical grip",
                [24.3, 33.6, 33.6, 33.6, 33.6],
                true,
                false,
            ),
            (
                "precision grip",
                [31.4, 35.7, 35.0, 35.0, 35.0],
                false,
                true,
            ),
        ];
        table
            .iter()
            .map(|&(name, a, grip, ball)| {
                let mut h = at(a);
                for (i, f) in h.fingers.iter_mut().enumerate() {
                    if grip {
                        f.object = Some(cylinder(i));
                    }
                    if ball && i < 2 {
                        f.object = Some(Placement {
                            distance: 0.045,
                            angle: if i == 0 { 0.0 } else { 5.0 * DEG },
                            radius: 0.020,
                        });
                    }
                    f.contact = f.object.is_some_and(|p| f.theta > p.contact_angle());
                    f.grip = 3e-3;
                }
                (name, h)
            })
            .collect()
    }

    #[test]
    fn each_posture_differs_from_the_others_where_the_fingers_differ() {
        let size = CELL;
        let l = Layout::fit(size.0, size.1);
        let all = postures();
        let drawn: Vec<Vec<u8>> = all.iter().map(|(_, h)| render(h, size)).collect();
        let differ = |a: &[u8], b: &[u8], i: usize| {
            let (x0, y0, x1, y1) = l.lane(i);
            let mut n = 0;
            for y in y0..y1 {
                for x in x0..x1 {
                    n += (pixel(a, size.0, (x, y)) != pixel(b, size.0, (x, y))) as usize;
                }
            }
            n
        };
        let mut checked = (0, 0);
        for p in 0..all.len() {
            for q in p + 1..all.len() {
                for (i, finger) in FINGERS.iter().enumerate() {
                    let (fp, fq) = (&all[p].1.fingers[i], &all[q].1.fingers[i]);
                    let n = differ(&drawn[p], &drawn[q], i);
                    let what = format!("{} against {}, {finger}", all[p].0, all[q].0);
                    if (fp.theta - fq.theta).abs() > 1.5 * DEG {
                        assert!(n > 100, "{what}: {n} pixels differ");
                        checked.0 += 1;
                    } else if fp.theta == fq.theta && fp.object == fq.object {
                        assert_eq!(n, 0, "{what}: the same finger drawn differently");
                        checked.1 += 1;
                    }
                }
            }
        }
        // 15 pairs of postures: most fingers differ somewhere, and open, pointing and OK share
        // some extended fingers
        assert!(checked.0 >= 40 && checked.1 >= 4, "{checked:?}");
    }

    /// A recording of a grasp of the cylinder for `secs` s: every finger closes at 12°/s,
    /// touches at its contact angle and is pushed back by the pad law.
    fn grasp(secs: f64) -> Results {
        let ts = 0.005;
        let n = (secs / ts).round() as usize + 1;
        let mut names = vec!["time".to_string()];
        let mut cols = vec![(0..n).map(|k| k as f64 * ts).collect::<Vec<_>>()];
        let mut push = |name: String, col: Vec<f64>| {
            names.push(name);
            cols.push(col);
        };
        push("command.posture".into(), vec![3.0; n]);
        push("object.object".into(), vec![1.0; n]);
        for s in ["radius_scale", "distance_scale"] {
            push(format!("object.{s}"), vec![1.0; n]);
        }
        push("object.angle_offset".into(), vec![0.0; n]);
        push("object.object1_radius".into(), vec![0.0315; n]);
        for (i, f) in FINGERS.iter().enumerate() {
            let m = i + 1;
            let p = cylinder(i);
            push(format!("object.object1_touches_{m}"), vec![1.0; n]);
            push(format!("object.object1_distance_{m}"), vec![p.distance; n]);
            push(format!("object.object1_angle_{m}"), vec![p.angle; n]);
            let th: Vec<f64> = (0..n)
                .map(|k| (k as f64 * ts * 12.0 * DEG).min(p.contact_angle() + 3.0 * DEG))
                .collect();
            let contact: Vec<f64> = th
                .iter()
                .map(|&t| (t > p.contact_angle()) as u8 as f64)
                .collect();
            let tau: Vec<f64> = th
                .iter()
                .map(|&t| -(0.05 * (t - p.contact_angle())).max(0.0))
                .collect();
            push(format!("plant_{f}.theta"), th);
            push(format!("command.theta_ref_{m}"), vec![40.0 * DEG; n]);
            push(format!("object.contact_{m}"), contact);
            push(format!("object.tau_{m}"), tau);
            push(
                format!("plant_{f}.T_wire"),
                (0..n).map(|k| 297.0 + 20.0 * k as f64 * ts).collect(),
            );
        }
        let units = vec![(None, None); names.len()];
        Results {
            names,
            cols,
            units,
            base_step: ts,
            ..Default::default()
        }
    }

    /// The frames of a GIF, composited: (width, height, per frame the RGB image).
    fn decode(path: &Path) -> (u32, u32, Vec<Vec<u8>>) {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut dec = opts.read_info(File::open(path).unwrap()).unwrap();
        let (w, h) = (dec.width() as usize, dec.height() as usize);
        let pal = dec.global_palette().unwrap().to_vec();
        let mut canvas = vec![255u8; w * h * 3];
        let mut frames = Vec::new();
        while let Some(f) = dec.read_next_frame().unwrap() {
            for y in 0..f.height as usize {
                for x in 0..f.width as usize {
                    let c = f.buffer[y * f.width as usize + x];
                    if Some(c) == f.transparent {
                        continue;
                    }
                    let i = ((f.top as usize + y) * w + f.left as usize + x) * 3;
                    canvas[i..i + 3].copy_from_slice(&pal[c as usize * 3..c as usize * 3 + 3]);
                }
            }
            frames.push(canvas.clone());
        }
        (w as u32, h as u32, frames)
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("smafmu-hand-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn the_animation_has_ten_frames_a_second_and_marks_the_first_contacts() {
        let secs = 4.0;
        let r = grasp(secs);
        let rec = Recording::of("ANFTSMC", &r).unwrap();
        let path = scratch("grasp.gif");
        let d = animation(&path, &[rec]).unwrap();
        let (w, _, frames) = decode(&path);
        let want = (secs * FPS) as usize;
        assert!(frames.len().abs_diff(want) <= 1, "{} frames", frames.len());
        assert_eq!(d.frames, frames.len());
        assert!(d.bytes < 5_000_000, "{} bytes", d.bytes);
        // the same run gives the same bytes
        let again = scratch("again.gif");
        animation(&again, &[Recording::of("ANFTSMC", &r).unwrap()]).unwrap();
        assert_eq!(
            std::fs::read(&path).unwrap(),
            std::fs::read(&again).unwrap()
        );
        // the first contact of each finger: its frame shows the mark, the frame before not
        let rec = Recording::of("ANFTSMC", &r).unwrap();
        let stride = frame_samples(&rec)[1];
        let l = Layout::fit(PANEL.0 - GAUGES_PX, PANEL.1 - BAR_PX);
        let firsts = rec.first_contacts();
        assert_eq!(firsts.len(), 5);
        for (kc, i) in firsts {
            let f = kc.div_ceil(stride);
            let k = f * stride;
            let th = r.need(&format!("plant_{}.theta", FINGERS[i])).unwrap();
            let mark = l.px(Layout::along(i, cylinder(i).contact_mm(), th[k]));
            assert_eq!(pixel(&frames[f], w, mark), rgb(CONTACT), "{}", FINGERS[i]);
            let before = l.px(Layout::along(i, cylinder(i).contact_mm(), th[k - stride]));
            assert_ne!(
                pixel(&frames[f - 1], w, before),
                rgb(CONTACT),
                "{}",
                FINGERS[i]
            );
        }
    }

    #[test]
    fn the_palette_holds_the_drawing_s_colours_exactly() {
        let pal = palette();
        assert_eq!(pal.len(), 256 * 3);
        for c in [
            WHITE,
            BLACK,
            PALM_COLOR,
            OBJECT_FILL,
            OBJECT_EDGE,
            CONTACT,
            error_color(0.0),
        ] {
            let i = palette_index(c.0, c.1, c.2) as usize;
            assert_ne!(i, TRANSPARENT as usize);
            assert_eq!(&pal[i * 3..i * 3 + 3], &[c.0, c.1, c.2], "{c:?}");
        }
    }

    #[test]
    fn a_drawing_needs_the_hand_s_components() {
        let finger = vec![
            ("plant".to_string(), crate::systems::PLANT.to_string()),
            (
                "controller".to_string(),
                crate::systems::CONTROLLER.to_string(),
            ),
        ];
        let m = missing(&finger);
        assert_eq!(m.len(), 7);
        assert!(m[0].starts_with("plant_thumb") && m[6].starts_with("object"));
    }

    /// Writes one frame of a GIF as a PNG, to look at: SMAFMU_GIF, SMAFMU_FRAME, SMAFMU_PNG.
    #[test]
    #[ignore]
    fn dump_a_frame() {
        let gif = std::env::var("SMAFMU_GIF").unwrap();
        let f: usize = std::env::var("SMAFMU_FRAME").unwrap().parse().unwrap();
        let png = std::env::var("SMAFMU_PNG").unwrap();
        let (w, h, frames) = decode(Path::new(&gif));
        let mut b = BitMapBackend::new(&png, (w, h));
        b.blit_bitmap((0, 0), (w, h), &frames[f]).unwrap();
        b.present().unwrap();
    }
}
