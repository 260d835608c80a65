//! SmaFingerPlant: the SMA-wire actuated finger of Li et al. (2024), docs/model-reference.md §1,
//! as an FMI 2.0 Co-Simulation FMU.
//!
//! `physics` is the model in plain Rust; this file is its variable table (the single
//! source of the modelDescription, value references and getters/setters) and the one
//! line that exports it through the `fmi2` crate.

pub mod physics;

use fmi2::md::*;
use fmi2::{real_ro, real_rw, Access, Events, Model, StateVisitor, Var};
use physics::{Mode, Params, Plant};
use sma_physics::wire::{Watch, OVER_TEMPERATURE};

/// The FMU's model: the plant plus its three held inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmaFingerPlant {
    pub plant: Plant,
    pub current: f64,
    pub load_mass: f64,
    pub slack: f64,
    pub tau_ext: f64,
    /// Branch mode and tautness after the last substep, for event logging.
    pub last_mode: i32,
    pub last_taut: bool,
    /// The excursions being warned about (current clipped).
    pub watch: Watch,
}

impl Default for Params {
    /// The variable table's start values (docs/model-reference.md §1.9), the one place
    /// they are written.
    fn default() -> Self {
        fmi2::values::start_model::<SmaFingerPlant>().plant.p
    }
}

impl Default for SmaFingerPlant {
    /// Before the table's start values (fmi2 applies them, then `started`).
    fn default() -> Self {
        let plant = Plant::new(Params::UNSET);
        SmaFingerPlant {
            plant,
            current: 0.0,
            load_mass: 0.0,
            slack: 0.0,
            tau_ext: 0.0,
            last_mode: 0,
            last_taut: true,
            watch: Watch::default(),
        }
    }
}

impl SmaFingerPlant {
    fn mode(&self) -> Mode {
        let u = self
            .plant
            .held(self.current, self.load_mass, self.slack, self.tau_ext);
        self.plant.eval(&self.plant.x, &u).mode
    }
    fn sigma(&self) -> f64 {
        self.plant.sigma_trial(&self.plant.x).max(0.0)
    }
}

const fn p(
    vr: u32,
    name: &'static str,
    desc: &'static str,
    start: f64,
    unit: &'static str,
) -> VarMeta {
    VarMeta::real(vr, name, desc).parameter(start).unit(unit)
}

/// Outputs and inputs.
static SIGNALS: &[Var<SmaFingerPlant>] = &[
    // Outputs: functions of the state only (no direct feed-through).
    Var::new(
        VarMeta::real(
            0,
            "theta",
            "Joint angle (what the encoder measures); > 0 is flexion",
        )
        .output()
        .units("rad", "deg"),
        real_ro!(|m| m.plant.x[1]),
    ),
    Var::new(
        VarMeta::real(1, "omega", "Joint angular rate")
            .output()
            .units("rad/s", "deg/s"),
        real_ro!(|m| m.plant.x[2]),
    ),
    Var::new(
        VarMeta::real(2, "T_wire", "Wire temperature")
            .output()
            .units("K", "degC")
            .nominal(300.0),
        real_ro!(|m| m.plant.x[0]),
    ),
    Var::new(
        VarMeta::real(
            3,
            "R_m",
            "Martensite fraction: 1 fully martensitic, 0 fully austenitic",
        )
        .output()
        .range(0.0, 1.0),
        real_ro!(|m| m.plant.x[3]),
    ),
    Var::new(
        VarMeta::real(
            4,
            "sigma",
            "Actual wire stress max(sigma_trial, 0) (a wire carries no compression)",
        )
        .output()
        .units("Pa", "MPa")
        .min(0.0)
        .nominal(1e8),
        real_ro!(|m| m.sigma()),
    ),
    Var::new(
        VarMeta::boolean(
            5,
            "taut",
            "true while the wire carries tension (sigma_trial > 0), false while slack",
        )
        .output(),
        Access::Boolean(|m| m.plant.sigma_trial(&m.plant.x) > 0.0, None),
    ),
    Var::new(
        VarMeta::real(
            6,
            "tau_wire",
            "Torque the wire applies to the joint, sigma*A*r (docs/model-reference.md 1.4)",
        )
        .output()
        .units("N.m", "mN.m"),
        real_ro!(|m| m.sigma() * m.plant.wire.d.area * m.plant.p.r),
    ),
    Var::new(
        VarMeta::real(
            7,
            "F_wire",
            "Force in the wire, sigma*A (docs/model-reference.md 1.4)",
        )
        .output()
        .unit("N"),
        real_ro!(|m| m.sigma() * m.plant.wire.d.area),
    ),
    Var::new(
        VarMeta::boolean(
            8,
            "over_temperature",
            "true while T_wire > T_limit (the FMU warns when it becomes true)",
        )
        .output(),
        Access::Boolean(|m| m.plant.x[0] > m.plant.p.wire.t_limit, None),
    ),
    // Inputs, held constant over each communication step.
    Var::new(
        VarMeta::real(
            10,
            "current",
            "Wire current command; clipped to [0, i_max] inside the plant",
        )
        .input(0.0)
        .unit("A"),
        real_rw!(current),
    ),
    Var::new(
        VarMeta::real(
            11,
            "load_mass",
            "Added fingertip mass (0, 0.05 or 0.15 kg in the experiments)",
        )
        .input(0.0)
        .units("kg", "g")
        .range(0.0, 10.0),
        real_rw!(load_mass),
    ),
    Var::new(
        VarMeta::real(
            12,
            "slack",
            "Coupling slack command; positive relaxes the wire (smoothed with tau_delta)",
        )
        .input(0.0)
        .units("rad", "deg")
        .range(-1.0, 1.0),
        real_rw!(slack),
    ),
    Var::new(
        VarMeta::real(
            13,
            "tau_ext",
            "External joint torque, flexion positive (a contact: connect the object's tau_i)",
        )
        .input(0.0)
        .units("N.m", "mN.m")
        .range(-10.0, 10.0),
        real_rw!(tau_ext),
    ),
    // Parameters (docs/model-reference.md §1.9), each with its provenance tag: the wire's (the same
    // rows as every model with a wire), then the joint's.
];

/// The joint's parameters and the derived and diagnostic variables.
static JOINT: &[Var<SmaFingerPlant>] = &[
    Var::new(
        p(
            117,
            "r",
            "Wire pulley radius (the paper's output force arm) [chosen]",
            0.015,
            "m",
        ),
        real_rw!(plant.p.r),
    ),
    Var::new(
        p(118, "r_l", "Return-spring lever arm [chosen]", 0.010, "m"),
        real_rw!(plant.p.r_l),
    ),
    Var::new(
        p(
            119,
            "F_l0",
            "Return-spring preload at theta = 0 [chosen]",
            0.90,
            "N",
        ),
        real_rw!(plant.p.f_l0),
    ),
    Var::new(
        p(120, "k_s", "Return-spring stiffness [chosen]", 200.0, "N/m"),
        real_rw!(plant.p.k_s),
    ),
    Var::new(
        p(
            121,
            "J0",
            "Finger and pulley inertia [chosen]",
            4.0e-5,
            "kg.m2",
        ),
        real_rw!(plant.p.j0),
    ),
    Var::new(
        p(
            122,
            "c",
            "Damping [paper*] 128 N.s/m read as a tendon damper: c_theta = c*r^2",
            128.0,
            "N.s/m",
        ),
        real_rw!(plant.p.c),
    ),
    Var::new(
        p(
            123,
            "L_m",
            "Effective lever arm of the added fingertip mass [chosen]",
            0.015,
            "m",
        ),
        real_rw!(plant.p.l_m),
    ),
    Var::new(
        p(124, "g", "Gravitational acceleration", 9.81, "m/s2"),
        real_rw!(plant.p.g),
    ),
    Var::new(
        VarMeta::real(
            125,
            "tau_delta",
            "Lag of the coupling-offset input [chosen]",
        )
        .parameter(0.020)
        .units("s", "ms"),
        real_rw!(plant.p.tau_delta),
    ),
    Var::new(
        VarMeta::real(
            126,
            "theta0",
            "Initial / pre-tension angle [paper] 0 deg (5 deg in Exp. d)",
        )
        .parameter(0.0)
        .range(-fmi2::md::units::ANGLE_MAX_RAD, fmi2::md::units::ANGLE_MAX_RAD)
        .units("rad", "deg"),
        real_rw!(plant.p.theta0),
    ),
    Var::new(
        VarMeta::integer(
            127,
            "n_sub",
            "RK4 substeps per 5 ms of communication step [chosen] (docs/model-reference.md 1.7)",
        )
        .parameter(5.0)
        .range(1.0, 10000.0),
        fmi2::int_rw!(plant.p.n_sub),
    ),
    // Calculated parameters.
    Var::new(
        VarMeta::real(
            200,
            "sigma_ref",
            "Wire preload F_l0*r_l/(A*r) that makes theta = 0 the rest equilibrium",
        )
        .calculated_parameter()
        .units("Pa", "MPa"),
        real_ro!(|m| m.plant.d.sigma_ref),
    ),
    Var::new(
        VarMeta::real(
            201,
            "delta_pre",
            "Pre-tension coupling offset that makes theta0 the rest angle (docs/model-reference.md 1.3)",
        )
        .calculated_parameter()
        .units("rad", "deg"),
        real_ro!(|m| m.plant.d.delta_pre),
    ),
    // Local diagnostics.
    Var::new(
        VarMeta::real(300, "delta", "Effective coupling offset (state)")
            .local()
            .units("rad", "deg"),
        real_ro!(|m| m.plant.x[4]),
    ),
    Var::new(
        VarMeta::real(301, "R_MA", "Heating-branch memory (may exceed 1)").local(),
        real_ro!(|m| m.plant.mem.r_ma),
    ),
    Var::new(
        VarMeta::real(302, "R_AM", "Cooling-branch memory (may be negative)").local(),
        real_ro!(|m| m.plant.mem.r_am),
    ),
    Var::new(
        VarMeta::integer(
            303,
            "branch",
            "Phase branch at the current state and inputs: 1 heating, -1 cooling, 0 frozen",
        )
        .local(),
        Access::Integer(|m| m.mode().code(), None),
    ),
    Var::new(
        VarMeta::real(
            304,
            "sigma_trial",
            "Trial stress of the Tanaka law before the no-compression limit",
        )
        .local()
        .units("Pa", "MPa"),
        real_ro!(|m| m.plant.sigma_trial(&m.plant.x)),
    ),
    Var::new(
        VarMeta::real(
            305,
            "heat_power",
            "Joule heating i^2*Rc*L0 of the whole wire at the held current",
        )
        .local()
        .unit("W"),
        real_ro!(|m| {
            let w = &m.plant.p.wire;
            let i = physics::clip(m.current, 0.0, w.i_max);
            i * i * w.rc * w.l0
        }),
    ),
];

impl Model for SmaFingerPlant {
    const INFO: ModelInfo = ModelInfo {
        model_name: "SmaFingerPlant",
        model_identifier: "SmaFingerPlant",
        description: "SMA-wire actuated prosthetic finger joint (Li et al., Actuators 2024, 13(9), 367): Joule heating \
                      and convection, hysteretic phase transformation, Tanaka law, spring-loaded joint",
        author: "sma-fmu contributors",
        version: env!("CARGO_PKG_VERSION"),
        log_categories: fmi2::LOG_CATEGORIES,
        default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 60.0, step_size: physics::TS_REF },
        capabilities: Capabilities {
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
        },
    };
    const STRUCTURE: Structure = Structure {
        direct_feedthrough: false,
        initial_outputs_depend_on_inputs: false,
    };

    /// The variable table. Value references are frozen: never renumber, only add.
    fn variables() -> &'static [Var<Self>] {
        static TABLE: std::sync::OnceLock<Vec<Var<SmaFingerPlant>>> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            let wire: [Var<SmaFingerPlant>; 18] = sma_physics::wire_variables!(plant.p.wire);
            SIGNALS
                .iter()
                .copied()
                .chain(wire)
                .chain(JOINT.iter().copied())
                .collect()
        })
    }

    fn validate(&self) -> Result<(), String> {
        self.plant.p.validate()
    }

    fn warning(&self) -> Option<String> {
        (self.plant.p.n_sub < 2).then(|| {
            format!(
                "n_sub = {}: below the hard minimum 2 of docs/model-reference.md 1.7; one RK4 step per 5 ms exceeds the \
                 stability limit of the -720 1/s damper mode and diverges",
                self.plant.p.n_sub
            )
        })
    }

    fn started(&mut self) {
        self.plant.reset_state();
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.plant.reset_state();
        self.last_mode = self.mode().code();
        self.last_taut = self.plant.sigma_trial(&self.plant.x) > 0.0;
        self.watch = Watch::default();
        if self.plant.x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("the initial state is not finite".into())
        }
    }

    fn check_step_size(&self, h: f64) -> Result<(), String> {
        sma_physics::wire::check_step_size(h, self.plant.p.n_sub)
    }

    fn do_step(&mut self, t: f64, h: f64, events: &mut Events) -> Result<(), &'static str> {
        if let Some(what) = self.watch.current(self.current, self.plant.p.wire.i_max) {
            events.warn(t, what, self.current);
        }
        let n = self.plant.substeps(h);
        let hs = h / n as f64;
        let u = self
            .plant
            .held(self.current, self.load_mass, self.slack, self.tau_ext);
        let t_limit = self.plant.p.wire.t_limit;
        for j in 0..n {
            let before = self.plant.x[0];
            let e = self.plant.substep(&u, hs);
            if Watch::overheats(before, self.plant.x[0], t_limit) {
                events.warn(
                    t + (j + 1) as f64 * hs,
                    OVER_TEMPERATURE,
                    self.plant.x[0] - sma_physics::ZERO_CELSIUS,
                );
            }
            let code = e.mode.code();
            if events.enabled() {
                let ts = t + (j + 1) as f64 * hs;
                if code != self.last_mode {
                    let what = match e.mode {
                        Mode::Heating => "phase branch -> heating (R)",
                        Mode::Cooling => "phase branch -> cooling (R)",
                        Mode::Frozen => "phase branch -> frozen (R)",
                    };
                    events.push(ts, what, self.plant.x[3]);
                }
                if e.taut != self.last_taut {
                    let what = if e.taut {
                        "wire taut again (sigma_trial, Pa)"
                    } else {
                        "wire went slack (sigma_trial, Pa)"
                    };
                    events.push(ts, what, e.sigma_trial);
                }
            }
            self.last_mode = code;
            self.last_taut = e.taut;
        }
        if self.plant.x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("the plant state became non-finite")
        }
    }

    /// A step changes only the hidden state of `visit_state`: keep that (10 numbers)
    /// instead of the whole model with its parameters and derived constants.
    fn step_or_keep(&mut self, t: f64, h: f64, events: &mut Events) -> Result<(), &'static str> {
        let kept = (
            self.plant.x,
            self.plant.mem,
            self.last_mode,
            self.last_taut,
            self.watch,
        );
        let r = self.do_step(t, h, events);
        if r.is_err() {
            (
                self.plant.x,
                self.plant.mem,
                self.last_mode,
                self.last_taut,
                self.watch,
            ) = kept;
        }
        r
    }

    /// The hidden state: parameters and inputs travel from the variable table.
    fn visit_state(&mut self, v: &mut dyn StateVisitor) {
        v.reals(&mut self.plant.x);
        v.real(&mut self.plant.mem.r_ma);
        v.real(&mut self.plant.mem.r_am);
        v.int(&mut self.last_mode);
        v.boolean(&mut self.last_taut);
        v.int(&mut self.watch.clip);
    }

    fn restored(&mut self, initialized: bool) -> Result<(), String> {
        if initialized {
            self.plant.p.validate()?;
        }
        self.plant.derive();
        let finite = self
            .plant
            .x
            .iter()
            .chain([&self.plant.mem.r_ma, &self.plant.mem.r_am])
            .all(|v| v.is_finite());
        if !(finite && (0.0..=1.0).contains(&self.plant.x[3])) {
            return Err("a state or memory value is non-finite or out of range".into());
        }
        Ok(())
    }
}

fmi2::export_fmu!(SmaFingerPlant);
