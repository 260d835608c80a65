//! Experiment files (TOML): a user defines a new experiment without writing Rust.
//! Every input is a function of the sample index k, so floating-point rounding of
//! k·Ts cannot shift an event (MODEL_SPEC §7).

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

use serde::Deserialize;

pub use sma_physics::TS;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name: file names of the CSVs and plots.
    pub id: String,
    pub title: String,
    /// "closed_loop" (plant + controller, Jacobi order) or "observer" (Exp. a).
    pub kind: String,
    #[serde(default)]
    pub duration_s: f64,
    #[serde(default)]
    pub theta0_deg: f64,
    /// "prefilter" (steps, set points) or "bypass" (analytic derivatives of a sinusoid).
    #[serde(default = "default_mode")]
    pub reference_mode: String,
    pub reference: Option<Reference>,
    /// Which metrics of MODEL_SPEC §7 apply: multistep, load, sinusoid, step.
    #[serde(default)]
    pub metrics: String,
    #[serde(default = "both")]
    pub controllers: Vec<String>,
    #[serde(default)]
    pub load: Vec<Pulse>,
    #[serde(default)]
    pub slack: Vec<Pulse>,
    /// Parameter overrides, by FMU variable name, in the FMU's units.
    #[serde(default)]
    pub plant: BTreeMap<String, f64>,
    #[serde(default)]
    pub controller: BTreeMap<String, f64>,
    pub observer: Option<ObserverSpec>,
}

fn default_mode() -> String {
    "prefilter".into()
}

fn both() -> Vec<String> {
    vec!["ANFTSMC".into(), "ESMC".into()]
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Reference {
    Constant {
        deg: f64,
    },
    Steps {
        levels_deg: Vec<f64>,
        samples_per_level: usize,
    },
    Sinusoid {
        amplitude_deg: f64,
        offset_deg: f64,
        period_s: f64,
    },
}

/// A value held for samples from_k ≤ k < to_k (0 elsewhere).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pulse {
    pub from_k: usize,
    pub to_k: usize,
    pub value: f64,
}

/// Exp. a: open-loop sinusoidal current and the observers on the recorded data.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverSpec {
    pub periods_s: Vec<f64>,
    /// Number of periods per run.
    pub periods_per_run: f64,
    /// Nominal model θ⃛ = a0 + a1 θ + a2 θ̇ + a3 θ̈ + g_n u (θ in deg).
    pub nominal: [f64; 5],
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let s: Scenario = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        s.check().map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(s)
    }

    fn check(&self) -> Result<(), String> {
        match self.kind.as_str() {
            "closed_loop" => {
                if self.reference.is_none() {
                    return Err("a closed_loop experiment needs [reference]".into());
                }
                if !matches!(self.reference_mode.as_str(), "prefilter" | "bypass") {
                    return Err(format!(
                        "reference_mode {:?}: use prefilter or bypass",
                        self.reference_mode
                    ));
                }
                if self.reference_mode == "bypass"
                    && !matches!(self.reference, Some(Reference::Sinusoid { .. }))
                {
                    return Err(
                        "bypass mode needs a sinusoid reference (it supplies analytic derivatives)"
                            .into(),
                    );
                }
                if self.duration_s.is_nan() || self.duration_s <= 0.0 {
                    return Err("duration_s must be > 0".into());
                }
                for c in &self.controllers {
                    if c != "ANFTSMC" && c != "ESMC" {
                        return Err(format!("controller {c:?}: use ANFTSMC or ESMC"));
                    }
                }
                Ok(())
            }
            "observer" => self
                .observer
                .as_ref()
                .map(|_| ())
                .ok_or_else(|| "an observer experiment needs [observer]".into()),
            k => Err(format!("kind {k:?}: use closed_loop or observer")),
        }
    }

    pub fn steps(&self) -> usize {
        (self.duration_s / TS).round() as usize
    }

    /// r_k and, for a sinusoid, its analytic derivatives at t_k = k·Ts (deg units).
    pub fn reference(&self, k: usize) -> [f64; 4] {
        let t = k as f64 * TS;
        match self.reference.as_ref().expect("checked") {
            Reference::Constant { deg } => [*deg, 0.0, 0.0, 0.0],
            Reference::Steps {
                levels_deg,
                samples_per_level,
            } => {
                let i = (k / samples_per_level).min(levels_deg.len() - 1);
                [levels_deg[i], 0.0, 0.0, 0.0]
            }
            Reference::Sinusoid {
                amplitude_deg: a,
                offset_deg,
                period_s,
            } => {
                let w = 2.0 * PI / period_s;
                [
                    a * (w * t).cos() + offset_deg,
                    -a * w * (w * t).sin(),
                    -a * w * w * (w * t).cos(),
                    a * w * w * w * (w * t).sin(),
                ]
            }
        }
    }

    pub fn load_kg(&self, k: usize) -> f64 {
        pulse(&self.load, k)
    }

    pub fn slack_deg(&self, k: usize) -> f64 {
        pulse(&self.slack, k)
    }
}

fn pulse(p: &[Pulse], k: usize) -> f64 {
    p.iter()
        .filter(|p| (p.from_k..p.to_k).contains(&k))
        .map(|p| p.value)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_experiments_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                Scenario::load(&p).unwrap();
                n += 1;
            }
        }
        assert_eq!(n, 5);
    }

    #[test]
    fn events_by_sample_index() {
        let s: Scenario = toml::from_str(
            r#"id = "x"
title = "x"
kind = "closed_loop"
duration_s = 1.0
reference = { kind = "steps", levels_deg = [10.0, 20.0], samples_per_level = 100 }
load = [{ from_k = 10, to_k = 20, value = 0.05 }]"#,
        )
        .unwrap();
        assert_eq!(s.reference(99)[0], 10.0);
        assert_eq!(s.reference(100)[0], 20.0);
        assert_eq!(s.reference(1000)[0], 20.0);
        assert_eq!(
            (s.load_kg(9), s.load_kg(10), s.load_kg(19), s.load_kg(20)),
            (0.0, 0.05, 0.05, 0.0)
        );
        assert_eq!(s.steps(), 200);
    }
}
