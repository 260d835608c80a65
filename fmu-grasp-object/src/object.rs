//! The objects a hand grasps and the finger-pad contact law (docs/model-reference.md §3), in plain
//! Rust. Angles in rad, lengths in m, torques in N·m.

use std::f64::consts::FRAC_PI_2;

pub const FINGERS: usize = 5;
pub const OBJECTS: usize = 3;
pub const FINGER_NAMES: [&str; FINGERS] = ["thumb", "index", "middle", "ring", "little"];
pub const OBJECT_NAMES: [&str; OBJECTS + 1] = [
    "none",
    "cylinder (63 mm)",
    "sphere (60 mm)",
    "table-tennis ball (40 mm)",
];

/// One object: its radius and, per finger, where its centre lies in that finger's plane
/// (distance from the joint axis, angle from the extended finger) and whether the finger
/// can touch it at all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    pub radius: f64,
    pub distance: [f64; FINGERS],
    pub angle: [f64; FINGERS],
    pub touches: [bool; FINGERS],
}

const fn deg(x: f64) -> f64 {
    x * (std::f64::consts::PI / 180.0)
}

/// The table of §3: sizes [paper], placement [chosen].
pub const DEFAULT_SHAPES: [Shape; OBJECTS] = [
    Shape {
        radius: 0.0315,
        distance: [0.060, 0.055, 0.055, 0.055, 0.055],
        angle: [deg(-10.0), deg(-5.0), deg(-5.0), deg(-5.0), deg(-5.0)],
        touches: [true; FINGERS],
    },
    Shape {
        radius: 0.030,
        distance: [0.060, 0.055, 0.055, 0.055, 0.055],
        angle: [deg(-10.0), deg(-5.0), deg(-5.0), deg(-5.0), deg(-5.0)],
        touches: [true; FINGERS],
    },
    Shape {
        radius: 0.020,
        distance: [0.045, 0.045, 0.045, 0.045, 0.045],
        angle: [deg(0.0), deg(5.0), deg(0.0), deg(0.0), deg(0.0)],
        // the middle, ring and little fingers cannot reach the ball
        touches: [true, true, false, false, false],
    },
];

/// Contact law and the variation of the presented object (§3, §10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub k_c: f64,
    pub c_c: f64,
    pub tau_hold: f64,
    pub radius_scale: f64,
    pub distance_scale: f64,
    pub angle_offset: f64,
}

impl Default for Contact {
    fn default() -> Self {
        Contact {
            k_c: 0.05,
            c_c: 1.0e-3,
            tau_hold: 1.0e-3,
            radius_scale: 1.0,
            distance_scale: 1.0,
            angle_offset: 0.0,
        }
    }
}

/// What the object reports for one sample of the finger angles and rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reaction {
    pub tau: [f64; FINGERS],
    pub contact: [bool; FINGERS],
    pub held: bool,
    /// The smallest grip torque (−τ_i) over the fingers that can touch the object (0 when
    /// nothing is presented).
    pub grip_min: f64,
}

impl Contact {
    /// θc_i = (φ_i + Δφ) + asin(ρ·s_ρ / (D_i·s_D)), or None when finger i cannot touch.
    pub fn contact_angle(&self, s: &Shape, i: usize) -> Option<f64> {
        s.touches[i].then(|| {
            let rho = s.radius * self.radius_scale;
            let d = s.distance[i] * self.distance_scale;
            (s.angle[i] + self.angle_offset) + sma_physics::math::asin(rho / d)
        })
    }

    /// The contact law for the presented object (None: nothing presented).
    pub fn react(
        &self,
        shape: Option<&Shape>,
        theta: &[f64; FINGERS],
        omega: &[f64; FINGERS],
    ) -> Reaction {
        let mut r = Reaction::default();
        let Some(s) = shape else { return r };
        let mut required = 0;
        let mut gripping = 0;
        let mut grip_min = f64::INFINITY;
        for i in 0..FINGERS {
            let Some(tc) = self.contact_angle(s, i) else {
                continue;
            };
            required += 1;
            let pen = theta[i] - tc;
            if pen > 0.0 {
                r.contact[i] = true;
                r.tau[i] = (-(self.k_c * pen + self.c_c * omega[i])).min(0.0);
            }
            if -r.tau[i] >= self.tau_hold {
                gripping += 1;
            }
            grip_min = grip_min.min(-r.tau[i]);
        }
        r.held = required > 0 && gripping == required;
        r.grip_min = if required > 0 { grip_min } else { 0.0 };
        r
    }

    /// The rules a parameter set must keep; the message names the rule.
    pub fn validate(&self, shapes: &[Shape; OBJECTS]) -> Result<(), String> {
        let named = [
            ("k_c", self.k_c),
            ("c_c", self.c_c),
            ("tau_hold", self.tau_hold),
            ("radius_scale", self.radius_scale),
            ("distance_scale", self.distance_scale),
            ("angle_offset", self.angle_offset),
        ];
        for (n, v) in named {
            if !v.is_finite() {
                return Err(format!("{n} = {v}: every parameter must be finite"));
            }
        }
        if self.k_c < 0.0 {
            return Err(format!(
                "k_c = {}: a contact stiffness must be >= 0 (a negative one would pull the finger in)",
                self.k_c
            ));
        }
        if self.c_c < 0.0 {
            return Err(format!(
                "c_c = {}: a contact damping must be >= 0",
                self.c_c
            ));
        }
        if self.tau_hold <= 0.0 {
            return Err(format!("tau_hold = {}: must be > 0", self.tau_hold));
        }
        if self.radius_scale <= 0.0 || self.distance_scale <= 0.0 {
            return Err(format!(
                "radius_scale = {}, distance_scale = {}: both must be > 0",
                self.radius_scale, self.distance_scale
            ));
        }
        if self.angle_offset.abs() >= FRAC_PI_2 {
            return Err(format!(
                "angle_offset = {} rad: must lie within (-pi/2, pi/2)",
                self.angle_offset
            ));
        }
        for (j, s) in shapes.iter().enumerate() {
            let o = j + 1;
            if !(s.radius.is_finite() && s.radius > 0.0) {
                return Err(format!(
                    "object{o}_radius = {} m: an object's radius must be > 0",
                    s.radius
                ));
            }
            for (i, name) in FINGER_NAMES.iter().enumerate() {
                let (d, a) = (s.distance[i], s.angle[i]);
                let f = i + 1;
                if !(d.is_finite() && a.is_finite()) {
                    return Err(format!(
                        "object{o}_distance_{f} = {d}, object{o}_angle_{f} = {a}: must be finite"
                    ));
                }
                if !s.touches[i] {
                    continue;
                }
                if a.abs() >= FRAC_PI_2 {
                    return Err(format!(
                        "object{o}_angle_{f} = {a} rad: an object's centre must lie within (-pi/2, pi/2) of the \
                         extended {name} finger"
                    ));
                }
                let rho = s.radius * self.radius_scale;
                let dd = d * self.distance_scale;
                if rho >= dd || rho.is_nan() || dd.is_nan() {
                    return Err(format!(
                        "object{o}_radius = {} m (x radius_scale = {rho} m) must be below object{o}_distance_{f} = \
                         {d} m (x distance_scale = {dd} m): otherwise the {name} joint would be inside the object",
                        s.radius
                    ));
                }
            }
        }
        Ok(())
    }
}
