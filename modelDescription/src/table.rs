//! The variable table: the one place a model declares its variables.
//!
//! Everything about a variable that the XML, the value-reference lookup and the
//! getters/setters need lives in one [`VarMeta`], built with `const` methods so a
//! model's table is a `static`.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// One scalar variable. Integer and Boolean starts/bounds are stored as f64
/// (exact for every i32), so one `const` builder serves all three types.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VarMeta {
    pub name: &'static str,
    pub vr: u32,
    pub ty: VarType,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub nominal: Option<f64>,
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
}

impl VarMeta {
    const fn base(ty: VarType, vr: u32, name: &'static str, description: &'static str) -> Self {
        VarMeta {
            name,
            vr,
            ty,
            description,
            causality: Causality::Local,
            variability: Variability::Continuous,
            initial: None,
            start: None,
            min: None,
            max: None,
            nominal: None,
            unit: None,
            display_unit: None,
        }
    }
    pub const fn real(vr: u32, name: &'static str, description: &'static str) -> Self {
        Self::base(VarType::Real, vr, name, description)
    }
    pub const fn integer(vr: u32, name: &'static str, description: &'static str) -> Self {
        Self::base(VarType::Integer, vr, name, description).discrete()
    }
    pub const fn boolean(vr: u32, name: &'static str, description: &'static str) -> Self {
        Self::base(VarType::Boolean, vr, name, description).discrete()
    }

    /// A fixed parameter with its start value (initial="exact").
    pub const fn parameter(mut self, start: f64) -> Self {
        self.causality = Causality::Parameter;
        self.variability = Variability::Fixed;
        self.initial = Some(Initial::Exact);
        self.start = Some(start);
        self
    }
    /// A tunable parameter: may be changed between communication steps.
    pub const fn tunable(mut self, start: f64) -> Self {
        self = self.parameter(start);
        self.variability = Variability::Tunable;
        self
    }
    /// A parameter computed from the others during initialization.
    pub const fn calculated_parameter(mut self) -> Self {
        self.causality = Causality::CalculatedParameter;
        self.variability = Variability::Fixed;
        self.initial = Some(Initial::Calculated);
        self
    }
    /// An input with its start value (inputs carry start, no `initial`).
    pub const fn input(mut self, start: f64) -> Self {
        self.causality = Causality::Input;
        self.start = Some(start);
        self
    }
    /// An output computed by the model (initial="calculated", no start).
    pub const fn output(mut self) -> Self {
        self.causality = Causality::Output;
        self.initial = Some(Initial::Calculated);
        self
    }
    /// A local (diagnostic) variable computed by the model.
    pub const fn local(mut self) -> Self {
        self.causality = Causality::Local;
        self.initial = Some(Initial::Calculated);
        self
    }
    pub const fn discrete(mut self) -> Self {
        self.variability = Variability::Discrete;
        self
    }
    pub const fn min(mut self, v: f64) -> Self {
        self.min = Some(v);
        self
    }
    pub const fn max(mut self, v: f64) -> Self {
        self.max = Some(v);
        self
    }
    pub const fn range(self, lo: f64, hi: f64) -> Self {
        self.min(lo).max(hi)
    }
    pub const fn nominal(mut self, v: f64) -> Self {
        self.nominal = Some(v);
        self
    }
    pub const fn unit(mut self, u: &'static str) -> Self {
        self.unit = Some(u);
        self
    }
    /// Unit and display unit together (e.g. "rad" shown as "deg").
    pub const fn units(mut self, u: &'static str, display: &'static str) -> Self {
        self.unit = Some(u);
        self.display_unit = Some(display);
        self
    }

    /// Whether a master may set this variable at all (FMI 2.0 §2.2.7).
    pub fn is_settable(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input)
            && self.variability != Variability::Constant
    }
}

/// SI base-unit exponents plus factor/offset: value_SI = factor * value + offset.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub rad: i32,
    pub factor: f64,
    pub offset: f64,
}

impl BaseUnit {
    pub const fn new(kg: i32, m: i32, s: i32, a: i32, k: i32, rad: i32) -> Self {
        BaseUnit {
            kg,
            m,
            s,
            a,
            k,
            rad,
            factor: 1.0,
            offset: 0.0,
        }
    }
    pub const fn scaled(mut self, factor: f64) -> Self {
        self.factor = factor;
        self
    }
}

/// A display unit of a unit: value_display = factor * value + offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplayUnitDef {
    pub name: &'static str,
    pub factor: f64,
    pub offset: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitDef {
    pub name: &'static str,
    pub base: BaseUnit,
    pub display: &'static [DisplayUnitDef],
}

impl UnitDef {
    pub const fn new(
        name: &'static str,
        base: BaseUnit,
        display: &'static [DisplayUnitDef],
    ) -> Self {
        UnitDef {
            name,
            base,
            display,
        }
    }
}

impl DisplayUnitDef {
    pub const fn scaled(name: &'static str, factor: f64) -> Self {
        DisplayUnitDef {
            name,
            factor,
            offset: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
}

/// Co-Simulation capability flags. The ABI crate reads the same struct, so the
/// XML and the behaviour cannot disagree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capabilities {
    pub can_handle_variable_communication_step_size: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
}

/// Everything about a model except its variables.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub description: &'static str,
    pub author: &'static str,
    pub version: &'static str,
    pub log_categories: &'static [(&'static str, &'static str)],
    pub default_experiment: DefaultExperiment,
    pub capabilities: Capabilities,
}
