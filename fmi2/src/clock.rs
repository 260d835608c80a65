//! The communication clock: time is `anchor + k·h` from a counted step index, never a
//! running sum, so 720 000 steps of 5 ms end at exactly 3600 s.

/// Relative tolerance for "the same step size as before" and for matching the master's
/// currentCommunicationPoint: FMPy passes `(k+1)·h − k·h`, which differs from h in the
/// 15th digit, and sums its time.
pub const STEP_RTOL: f64 = 1e-9;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clock {
    pub anchor: f64,
    pub h: f64,
    pub k: u64,
}

impl Clock {
    pub fn at(t0: f64) -> Self {
        Clock {
            anchor: t0,
            h: 0.0,
            k: 0,
        }
    }

    pub fn time(&self) -> f64 {
        if self.k == 0 {
            self.anchor
        } else {
            self.anchor + self.k as f64 * self.h
        }
    }

    /// The step size to integrate with: the anchored h when the master's h equals it
    /// within STEP_RTOL (so rounding in the master cannot change the results), else a
    /// new anchor at the current time.
    pub fn step_size(&mut self, h: f64) -> f64 {
        if self.k > 0 && (h - self.h).abs() <= STEP_RTOL * self.h {
            return self.h;
        }
        *self = Clock {
            anchor: self.time(),
            h,
            k: 0,
        };
        h
    }

    /// Does the master's communication point `t` match this clock (within STEP_RTOL)?
    pub fn matches(&self, t: f64, h: f64) -> bool {
        let now = self.time();
        t.is_finite() && (t - now).abs() <= STEP_RTOL * now.abs().max(h)
    }
}
