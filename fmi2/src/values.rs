//! Value access through a model's variable table: value-reference lookup, type and
//! set-rule checks, start values.

use model_description::{Causality, VarType, Variability};

use crate::model::{Access, Model, Var};
use crate::phase::Phase;

/// A value passed to or returned from fmi2Get/SetXXX.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

impl Value {
    pub fn ty(self) -> VarType {
        match self {
            Value::Real(_) => VarType::Real,
            Value::Integer(_) => VarType::Integer,
            Value::Boolean(_) => VarType::Boolean,
        }
    }
}

pub fn type_name(t: VarType) -> &'static str {
    match t {
        VarType::Real => "Real",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean",
    }
}

/// Read a variable of the model through its accessor.
pub fn read<M>(var: &Var<M>, m: &M) -> Value {
    match var.access {
        Access::Real(g, _) => Value::Real(g(m)),
        Access::Integer(g, _) => Value::Integer(g(m)),
        Access::Boolean(g, _) => Value::Boolean(g(m)),
    }
}

/// Write a variable through its setter; false when it has none or the type differs.
pub fn write<M>(var: &Var<M>, m: &mut M, v: Value) -> bool {
    match (&var.access, v) {
        (Access::Real(_, Some(s)), Value::Real(x)) => s(m, x),
        (Access::Integer(_, Some(s)), Value::Integer(x)) => s(m, x),
        (Access::Boolean(_, Some(s)), Value::Boolean(x)) => s(m, x),
        _ => return false,
    }
    true
}

pub fn has_setter<M>(var: &Var<M>) -> bool {
    matches!(
        var.access,
        Access::Real(_, Some(_)) | Access::Integer(_, Some(_)) | Access::Boolean(_, Some(_))
    )
}

/// The variables an FMU state carries from the table: every one a master may set
/// (parameters and inputs), in table order.
pub fn settable<M: Model>() -> impl Iterator<Item = &'static Var<M>> {
    M::variables().iter().filter(|v| v.meta.is_settable())
}

/// The input variables, in table order.
pub fn inputs<M: Model>() -> impl Iterator<Item = &'static Var<M>> {
    M::variables()
        .iter()
        .filter(|v| v.meta.causality == Causality::Input)
}

/// The start values of the variable table, applied to `M::default()`.
pub fn start_model<M: Model>() -> M {
    let mut m = M::default();
    for v in M::variables() {
        let Some(start) = v.meta.start else { continue };
        let value = match v.meta.ty {
            VarType::Real => Value::Real(start),
            VarType::Integer => Value::Integer(start as i32),
            VarType::Boolean => Value::Boolean(start != 0.0),
        };
        write(v, &mut m, value);
    }
    m.started();
    m
}

/// value reference -> index into the variable table.
pub struct VarIndex {
    idx: Vec<u32>,
}

impl VarIndex {
    pub fn of<M: Model>() -> Self {
        let vars = M::variables();
        let max = vars.iter().map(|v| v.meta.vr).max().unwrap_or(0) as usize;
        let mut idx = vec![u32::MAX; max + 1];
        for (i, v) in vars.iter().enumerate() {
            idx[v.meta.vr as usize] = i as u32;
        }
        VarIndex { idx }
    }

    pub fn var<M: Model>(&self, vr: u32, fname: &str) -> Result<&'static Var<M>, String> {
        match self.idx.get(vr as usize) {
            Some(&i) if i != u32::MAX => Ok(&M::variables()[i as usize]),
            _ => Err(format!("{fname}: unknown value reference {vr}")),
        }
    }
}

/// Check one fmi2SetXXX value against the table and the state machine.
pub fn check_set<M>(var: &Var<M>, value: Value, phase: Phase, fname: &str) -> Result<(), String> {
    let m = &var.meta;
    // Formatted only on refusal: a master sets inputs every step, and that path must not allocate.
    let who = || format!("{fname}: {} (vr {})", m.name, m.vr);
    if m.ty != value.ty() {
        return Err(format!(
            "{} is {}, not {}",
            who(),
            type_name(m.ty),
            type_name(value.ty())
        ));
    }
    if !m.is_settable() {
        return Err(format!(
            "{} is a {} and cannot be set",
            who(),
            m.causality.as_str()
        ));
    }
    if m.causality == Causality::Parameter
        && m.variability == Variability::Fixed
        && phase.initialized()
    {
        return Err(format!(
            "{} is a fixed parameter and can only be set before initialization ends",
            who()
        ));
    }
    let x = match value {
        Value::Real(x) => x,
        Value::Integer(i) => i as f64,
        Value::Boolean(_) => return Ok(()),
    };
    // +INF is a value only of a variable whose start is +INF (a limit that is off, e.g. the
    // controller's T_guard), so that it can be set back and travels in a serialized state.
    let off = x == f64::INFINITY && m.start == Some(f64::INFINITY);
    if !x.is_finite() && !off {
        return Err(format!("{} = {x}: value must be finite", who()));
    }
    if let Some(lo) = m.min {
        if x < lo {
            return Err(format!(
                "{} = {x} is below its minimum {lo}{}",
                who(),
                unit_hint(m, x)
            ));
        }
    }
    if let Some(hi) = m.max {
        if x > hi {
            return Err(format!(
                "{} = {x} is above its maximum {hi}{}",
                who(),
                unit_hint(m, x)
            ));
        }
    }
    Ok(())
}

/// For a refused value that reads right in the unit people type: "22 K: did you mean
/// 22 degC (295.15 K)?", "40 rad: did you mean 40 deg (0.698 rad)?".
fn unit_hint(m: &crate::md::VarMeta, x: f64) -> String {
    use crate::md::units::ZERO_CELSIUS;
    let Some(unit) = m.unit else {
        return String::new();
    };
    let as_si = match (unit, m.display_unit) {
        ("K", Some("degC")) => Some(x + ZERO_CELSIUS),
        ("rad", Some("deg")) => Some(x.to_radians()),
        _ => None,
    };
    match (as_si, m.display_unit) {
        (Some(si), Some(d))
            if m.min.is_none_or(|lo| si >= lo) && m.max.is_none_or(|hi| si <= hi) =>
        {
            format!(": {x} {unit}: did you mean {x} {d} ({} {unit})?", short(si))
        }
        _ => String::new(),
    }
}

/// A number with at most six decimals, for a hint.
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_owned()
}
