//! The plant FMU's own model, driven through its variable table only: parameters, the
//! current input and the angle output are found by name, as a master would find them,
//! so this crate never depends on how the physics is written inside.

use fmi2::md::{Causality, VarType};
use fmi2::values::{self, Value};
use fmi2::{Events, Model, Var};
use fmu_plant::SmaFingerPlant;

/// Communication step of the plant's check values and experiments (s).
pub const TS: f64 = 0.005;

/// A row of the plant's variable table, by name.
pub fn var(name: &str) -> Result<&'static Var<SmaFingerPlant>, String> {
    SmaFingerPlant::variables()
        .iter()
        .find(|v| v.meta.name == name)
        .ok_or_else(|| format!("the plant has no variable named \"{name}\""))
}

/// The plant's Real parameters that can be set (the names `--fit` accepts).
pub fn real_parameters() -> impl Iterator<Item = &'static Var<SmaFingerPlant>> {
    SmaFingerPlant::variables().iter().filter(|v| {
        v.meta.causality == Causality::Parameter
            && v.meta.ty == VarType::Real
            && values::has_setter(v)
    })
}

/// A Real parameter of the plant, by name, or a refusal that lists the names there are.
pub fn real_parameter(name: &str) -> Result<&'static Var<SmaFingerPlant>, String> {
    real_parameters()
        .find(|v| v.meta.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = real_parameters().map(|v| v.meta.name).collect();
            format!(
                "\"{name}\" is not a Real parameter of the plant; these are: {}",
                names.join(", ")
            )
        })
}

fn real(v: Value) -> f64 {
    match v {
        Value::Real(x) => x,
        Value::Integer(i) => i as f64,
        Value::Boolean(b) => b as i32 as f64,
    }
}

/// The plant with a parameter set, ready to be run from rest.
#[derive(Clone, Copy)]
pub struct Plant {
    model: SmaFingerPlant,
}

impl Default for Plant {
    fn default() -> Self {
        Self::new()
    }
}

impl Plant {
    /// The FMU's start values.
    pub fn new() -> Self {
        Plant {
            model: values::start_model::<SmaFingerPlant>(),
        }
    }

    /// Set a Real parameter by name (SI units, as the FMU declares them). The value must
    /// lie inside the variable's declared min/max; the whole set is checked by
    /// [`Plant::check`].
    pub fn set(&mut self, name: &str, x: f64) -> Result<(), String> {
        let v = real_parameter(name)?;
        if !x.is_finite() {
            return Err(format!("{name} = {x}: must be finite"));
        }
        if let Some(lo) = v.meta.min {
            if x < lo {
                return Err(format!("{name} = {x} is below its minimum {lo}"));
            }
        }
        if let Some(hi) = v.meta.max {
            if x > hi {
                return Err(format!("{name} = {x} is above its maximum {hi}"));
            }
        }
        if values::write(v, &mut self.model, Value::Real(x)) {
            Ok(())
        } else {
            Err(format!("{name} cannot be written"))
        }
    }

    /// Any variable's present value by name (as a number).
    pub fn get(&self, name: &str) -> Result<f64, String> {
        Ok(real(values::read(var(name)?, &self.model)))
    }

    /// The FMU's own parameter check.
    pub fn check(&self) -> Result<(), String> {
        self.model.validate()
    }

    /// Run from rest with `current[k]` (A) held over [t_k, t_k + ts): the angle (deg) at
    /// every sample k = 0 … n−1, read before the step from t_k (the last current is
    /// not used: nothing follows it).
    pub fn run(&self, current: &[f64], ts: f64) -> Result<Vec<f64>, String> {
        let mut out = Vec::with_capacity(current.len());
        self.run_into(current, ts, &mut out)?;
        Ok(out)
    }

    /// [`Plant::run`] into a buffer (cleared first).
    pub fn run_into(&self, current: &[f64], ts: f64, out: &mut Vec<f64>) -> Result<(), String> {
        out.clear();
        let mut m = self.model;
        m.validate()?;
        m.initialize()?;
        m.check_step_size(ts)?;
        let input = var("current")?;
        let theta = var("theta")?;
        let mut events = Events::new();
        let deg = 180.0 / std::f64::consts::PI;
        for (k, &u) in current.iter().enumerate() {
            out.push(real(values::read(theta, &m)) * deg);
            if k + 1 == current.len() {
                break;
            }
            if !values::write(input, &mut m, Value::Real(u)) {
                return Err("the plant's current input cannot be written".into());
            }
            m.do_step(k as f64 * ts, ts, &mut events)
                .map_err(|e| format!("plant step at t = {} s: {e}", k as f64 * ts))?;
            // The warnings (a clipped input) are not needed here; keep the record empty.
            let _ = events.drain();
        }
        Ok(())
    }
}

/// The identification current 0.2 − 0.2·cos(2πt/period) A at t_k = k·ts (the model
/// reference §10 writes it so; Exp. a's runs use the same samples).
pub fn excitation(period: f64, k: usize, ts: f64) -> f64 {
    0.2 - 0.2 * (2.0 * std::f64::consts::PI * (k as f64 * ts) / period).cos()
}

/// `excitation` at k = 0 … n − 1.
pub fn identification_current(period: f64, n: usize, ts: f64) -> Vec<f64> {
    (0..n).map(|k| excitation(period, k, ts)).collect()
}
