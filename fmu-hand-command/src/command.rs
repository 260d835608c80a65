//! Postures and the grasp command of the five-finger hand (docs/model-reference.md §4), in plain
//! Rust. Angles in rad.

use std::f64::consts::FRAC_PI_2;

pub const FINGERS: usize = 5;
/// open, pointing, OK, cylindrical grip, spherical grip, precision grip
pub const POSTURES: usize = 6;
pub use sma_physics::POSTURE_NAMES;
const _: () = assert!(POSTURE_NAMES.len() == POSTURES);

const fn deg(x: f64) -> f64 {
    x * (std::f64::consts::PI / 180.0)
}

/// Per posture and finger: a fixed target angle, or seek (close on the object).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Postures {
    pub target: [[f64; FINGERS]; POSTURES],
    pub seek: [[bool; FINGERS]; POSTURES],
}

/// The table of §4 [chosen].
pub const DEFAULT_POSTURES: Postures = Postures {
    target: [
        [0.0; FINGERS],
        [deg(30.0), 0.0, deg(35.0), deg(35.0), deg(35.0)],
        [deg(28.0), deg(32.0), 0.0, 0.0, 0.0],
        [0.0; FINGERS],
        [0.0; FINGERS],
        [0.0, 0.0, deg(35.0), deg(35.0), deg(35.0)],
    ],
    seek: [
        [false; FINGERS],
        [false; FINGERS],
        [false; FINGERS],
        [true; FINGERS],
        [true; FINGERS],
        [true, true, false, false, false],
    ],
};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Reference of a seeking finger before it touches.
    pub theta_close: f64,
    /// How far past the touch angle a seeking finger squeezes.
    pub press: f64,
    pub postures: Postures,
    /// The posture of the last sample (a change clears every latch).
    pub last_posture: i32,
    pub latched: [bool; FINGERS],
    /// The measured angle at which each latched finger first saw contact.
    pub touch: [f64; FINGERS],
    /// The references after the last sample.
    pub refs: [f64; FINGERS],
}

impl Default for Command {
    fn default() -> Self {
        Command {
            theta_close: deg(40.0),
            press: deg(3.0),
            postures: DEFAULT_POSTURES,
            last_posture: 0,
            latched: [false; FINGERS],
            touch: [0.0; FINGERS],
            refs: [0.0; FINGERS],
        }
    }
}

/// What one sample latched (for event logging): finger index and angle.
pub type Latches = [Option<f64>; FINGERS];

impl Command {
    /// Start from the inputs at t0: no latch (unless a finger already touches).
    pub fn init(&mut self, posture: i32, theta: &[f64; FINGERS], contact: &[bool; FINGERS]) {
        self.last_posture = posture;
        self.latched = [false; FINGERS];
        self.touch = [0.0; FINGERS];
        self.sample(posture, theta, contact);
    }

    /// One sample with the inputs at t_k: the references that hold from t_{k+1}.
    /// Returns whether the posture changed and what latched.
    pub fn sample(
        &mut self,
        posture: i32,
        theta: &[f64; FINGERS],
        contact: &[bool; FINGERS],
    ) -> (bool, Latches) {
        let changed = posture != self.last_posture;
        if changed {
            self.latched = [false; FINGERS];
            self.last_posture = posture;
        }
        let p = posture.clamp(0, POSTURES as i32 - 1) as usize;
        let mut latches = [None; FINGERS];
        for i in 0..FINGERS {
            if self.postures.seek[p][i] {
                if !self.latched[i] && contact[i] {
                    self.latched[i] = true;
                    self.touch[i] = theta[i];
                    latches[i] = Some(theta[i]);
                }
                self.refs[i] = if self.latched[i] {
                    self.touch[i] + self.press
                } else {
                    self.theta_close
                };
            } else {
                self.latched[i] = false;
                self.refs[i] = self.postures.target[p][i];
            }
        }
        (changed, latches)
    }

    /// The rules a parameter set must keep; the message names the rule.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.theta_close.is_finite()
            && self.theta_close > 0.0
            && self.theta_close <= FRAC_PI_2)
        {
            return Err(format!(
                "theta_close = {} rad: a seeking finger's reference must lie in (0, pi/2]",
                self.theta_close
            ));
        }
        if !(self.press.is_finite() && self.press >= 0.0 && self.press <= FRAC_PI_2 / 2.0) {
            return Err(format!(
                "press = {} rad: the squeeze past the touch angle must lie in [0, pi/4]",
                self.press
            ));
        }
        for (p, row) in self.postures.target.iter().enumerate() {
            for (i, &t) in row.iter().enumerate() {
                if !(t.is_finite() && t.abs() <= FRAC_PI_2) {
                    return Err(format!(
                        "posture{p}_target_{} = {t} rad: a target angle must lie in [-pi/2, pi/2]",
                        i + 1
                    ));
                }
            }
        }
        Ok(())
    }
}
