//! Writes `identify/examples/synthetic_rig.csv`: a SYNTHETIC recording, made with the
//! plant FMU's own model at h = 120 W/(m²·K) and cp = 900 J/(kg·K) (the other parameters
//! at their defaults), driven by 80 s of the identification current
//! 0.2 − 0.2·cos(2πt/40) A at 5 ms, its angle read through a simulated encoder
//! (0.05° RMS Gaussian noise, then 0.1° steps; seed 2024).
//!
//! ```text
//! cargo run --release -p identify --example synthetic_rig
//! ```

use identify::plant::{Plant, TS};
use identify::synth::{identification_run, Encoder};

/// Truth and noise seed of the bundled recording.
const H: f64 = 120.0;
const CP: f64 = 900.0;
const SEED: u64 = 2024;

fn main() -> Result<(), String> {
    let mut plant = Plant::new();
    plant.set("h", H)?;
    plant.set("cp", CP)?;
    let rec = identification_run(&plant, 40.0, 80.0, TS, Encoder::RIG, SEED)?;
    let text = rec.to_csv(&[
        "SYNTHETIC DATA, not a measurement: made with the SmaFingerPlant model at h = 120 W/(m2.K),",
        "cp = 900 J/(kg.K), other parameters at their defaults; current 0.2 - 0.2 cos(2 pi t / 40) A",
        "held over each 5 ms sample, 80 s from rest; angle through a simulated encoder: 0.05 deg RMS",
        "Gaussian noise (seed 2024), then rounded to 0.1 deg. Regenerate with",
        "cargo run --release -p identify --example synthetic_rig",
        "columns: time (s), current (A), angle (deg)",
    ]);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/synthetic_rig.csv");
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {} ({} samples)", path.display(), rec.len());
    Ok(())
}
