//! Synthetic recordings made with the plant itself, and the encoder noise laid on them:
//! for the tests and the bundled example.

use crate::data::Recording;
use crate::plant::{identification_current, Plant};

/// A small deterministic generator (SplitMix64) with Box–Muller normals, so that seeded
/// noise is the same on every machine and needs no dependency.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng {
            state: seed,
            spare: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1): never 0, so its logarithm is finite.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}

/// Encoder model: Gaussian noise of `sigma` (deg RMS), then quantisation to `step` (deg;
/// 0 = none).
#[derive(Clone, Copy, Debug)]
pub struct Encoder {
    pub sigma: f64,
    pub step: f64,
}

impl Encoder {
    pub const EXACT: Encoder = Encoder {
        sigma: 0.0,
        step: 0.0,
    };
    /// 0.05° RMS noise, 0.1° resolution.
    pub const RIG: Encoder = Encoder {
        sigma: 0.05,
        step: 0.1,
    };

    pub fn measure(&self, angle: &[f64], rng: &mut Rng) -> Vec<f64> {
        angle
            .iter()
            .map(|&a| {
                let y = a + self.sigma * rng.normal();
                if self.step > 0.0 {
                    // Counts over counts per degree where that is a whole number, so
                    // that 0.1° steps print as 50.7, not 50.7000000001.
                    let q = (y / self.step).round();
                    let per = 1.0 / self.step;
                    // (+ 0.0 turns a −0 into 0.)
                    if (per - per.round()).abs() < 1e-9 {
                        q / per.round() + 0.0
                    } else {
                        q * self.step + 0.0
                    }
                } else {
                    y
                }
            })
            .collect()
    }
}

/// The plant driven by `current` (held over each sample), its angle measured by
/// `encoder`: a recording with times k·ts.
pub fn record(
    plant: &Plant,
    current: Vec<f64>,
    ts: f64,
    encoder: Encoder,
    seed: u64,
) -> Result<Recording, String> {
    let angle = plant.run(&current, ts)?;
    let measured = encoder.measure(&angle, &mut Rng::new(seed));
    let time = (0..current.len()).map(|k| k as f64 * ts).collect();
    Ok(Recording::from_columns(
        "synthetic",
        time,
        current,
        measured,
    ))
}

/// The identification run: 0.2 − 0.2·cos(2πt/period) A for `duration` s, samples
/// k = 0 … duration/ts.
pub fn identification_run(
    plant: &Plant,
    period: f64,
    duration: f64,
    ts: f64,
    encoder: Encoder,
    seed: u64,
) -> Result<Recording, String> {
    let n = (duration / ts).round() as usize + 1;
    record(
        plant,
        identification_current(period, n, ts),
        ts,
        encoder,
        seed,
    )
}
