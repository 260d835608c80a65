//! SmaFingerPlant: the SMA-wire actuated finger of Li et al. (2024), docs/model-reference.md §1,
//! as an FMI 2.0 FMU (Co-Simulation and Model Exchange).
//!
//! `physics` is the model in plain Rust; this file is its variable table (the single
//! source of the modelDescription, value references and getters/setters) and the one
//! line that exports it through the `fmi2` crate.

pub mod physics;

use fmi2::md::*;
use fmi2::{real_ro, real_rw, Access, ContinuousState, Events, Model, StateVisitor, Var};
use physics::{Mode, Params, Plant, KNOWNS};
use sma_physics::wire::{
    branch_text, taut_text, MeFlags, Sides, Watch, Xorshift, OVER_STRESS, OVER_TEMPERATURE,
};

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
    /// `over_temperature` (T_wire > T_limit), as of the last step or event.
    pub hot: bool,
    /// Model Exchange: the sign of ξA at the last event (the direct-branch indicator's side).
    pub xi_up: bool,
    /// `over_stress` (σ > sigma_limit), as of the last step or event.
    pub stressed: bool,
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
            hot: false,
            xi_up: false,
            stressed: false,
        }
    }
}

impl SmaFingerPlant {
    fn held(&self) -> physics::Held {
        self.plant
            .held(self.current, self.load_mass, self.slack, self.tau_ext)
    }
    fn mode(&self) -> Mode {
        self.plant.eval(&self.plant.x, &self.held()).mode
    }
    /// der(x) as Model Exchange sees it.
    fn der(&self) -> physics::State {
        self.plant.rhs_me(&self.plant.x, &self.held())
    }

    /// Model Exchange's discrete update at time t (`Wire::me_update`), and the current's
    /// clipping warning.
    fn me_update(&mut self, t: f64, events: &mut Events, at_event: bool) {
        if let Some(what) = self.watch.current(self.current, self.plant.p.wire.i_max) {
            events.warn(t, what, self.current);
        }
        let x = self.plant.x;
        let (ev, xi_a, _) = self.plant.eval_rates(&x, &self.held());
        let flags = MeFlags {
            mode: &mut self.last_mode,
            taut: &mut self.last_taut,
            hot: &mut self.hot,
            xi_up: &mut self.xi_up,
            stressed: &mut self.stressed,
        };
        let wire = self.plant.wire;
        wire.me_update(
            &ev,
            xi_a,
            x[0],
            x[3],
            &mut self.plant.mem,
            flags,
            at_event,
            |w, v, warn| {
                if warn {
                    events.warn(t, w, v)
                } else {
                    events.push(t, w, v)
                }
            },
        );
    }

    /// The derivative of unknown `vr` (a state derivative or a Real output) along the
    /// tangents `t` of the knowns, from the forward pass `p`.
    fn unknown_along<const N: usize>(
        &self,
        p: &physics::Partials<N>,
        t: &[[f64; N]; KNOWNS],
        vr: u32,
    ) -> Option<[f64; N]> {
        let ar = (self.plant.wire.d.area, self.plant.p.r);
        Some(match vr {
            400..=404 => p.d_f[(vr - 400) as usize],
            0 => t[1],
            1 => t[2],
            2 => t[0],
            3 => t[3],
            4 => p.d_sigma,
            6 => p.d_sigma.map(|v| v * ar.0 * ar.1),
            7 => p.d_sigma.map(|v| v * ar.0),
            _ => return None,
        })
    }

    /// The column of a known (state or input) by value reference.
    fn known_col(vr: u32) -> Option<usize> {
        Some(match vr {
            2 => 0,
            0 => 1,
            1 => 2,
            3 => 3,
            300 => 4,
            10 => 5,
            11 => 6,
            12 => 7,
            13 => 8,
            _ => return None,
        })
    }
    fn sigma(&self) -> f64 {
        self.plant.sigma_trial(&self.plant.x).max(0.0)
    }
}

/// der(x) rows of the variable table: value references 400–404 in the state order.
const fn der(vr: u32, name: &'static str, desc: &'static str) -> VarMeta {
    VarMeta::real(vr, name, desc).local()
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
            .units("rad/s", "deg/s")
            .nominal(10.0),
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
        // the flag of the last step (CS: sigma_trial > 0 at its end) or event (ME)
        Access::Boolean(|m| m.last_taut, None),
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
        Access::Boolean(|m| m.hot, None),
    ),
    Var::new(
        VarMeta::boolean(
            9,
            "over_stress",
            "true while sigma > sigma_limit (the FMU warns when it becomes true)",
        )
        .output(),
        Access::Boolean(|m| m.stressed, None),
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
            .units("rad", "deg")
            .nominal(0.1),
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
    // The state derivatives (Model Exchange; in CS, at the state after the step).
    Var::new(
        der(400, "der(T_wire)", "Rate of the wire temperature")
            .unit("K/s")
            .nominal(100.0),
        real_ro!(|m| m.der()[0]),
    ),
    Var::new(
        der(401, "der(theta)", "Rate of the joint angle (= omega)").units("rad/s", "deg/s"),
        real_ro!(|m| m.der()[1]),
    ),
    Var::new(
        der(402, "der(omega)", "Joint angular acceleration")
            .units("rad/s2", "deg/s2")
            .nominal(100.0),
        real_ro!(|m| m.der()[2]),
    ),
    Var::new(
        der(403, "der(R_m)", "Rate of the martensite fraction").unit("1/s"),
        real_ro!(|m| m.der()[3]),
    ),
    Var::new(
        der(404, "der(delta)", "Rate of the coupling offset").units("rad/s", "deg/s"),
        real_ro!(|m| m.der()[4]),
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
            let wire: [Var<SmaFingerPlant>; 19] = sma_physics::wire_variables!(plant.p.wire);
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
        let n_sub = (self.plant.p.n_sub < 2).then(|| {
            format!(
                "n_sub = {}: below the hard minimum 2 of docs/model-reference.md 1.7; one RK4 step per 5 ms exceeds the \
                 stability limit of the -720 1/s damper mode and diverges",
                self.plant.p.n_sub
            )
        });
        let stress =
            sma_physics::wire::stress_at_start(self.sigma(), self.plant.p.wire.sigma_limit);
        match (n_sub, stress) {
            (Some(a), Some(b)) => Some(format!("{a}; {b}")),
            (a, b) => a.or(b),
        }
    }

    fn started(&mut self) {
        self.plant.reset_state();
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.plant.reset_state();
        let (ev, xi_a, _) = self.plant.eval_rates(&self.plant.x, &self.held());
        self.last_mode = ev.mode.code();
        self.last_taut = ev.taut;
        self.hot = self.plant.x[0] > self.plant.p.wire.t_limit;
        self.stressed = ev.sigma > self.plant.p.wire.sigma_limit;
        self.xi_up = xi_a > 0.0;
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
        let (t_limit, sigma_limit) = (self.plant.p.wire.t_limit, self.plant.p.wire.sigma_limit);
        let mut stressed = self.stressed;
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
            if e.sigma > sigma_limit && !stressed {
                events.warn(t + (j + 1) as f64 * hs, OVER_STRESS, e.sigma / 1e6);
            }
            stressed = e.sigma > sigma_limit;
            let code = e.mode.code();
            if events.enabled() {
                let ts = t + (j + 1) as f64 * hs;
                if code != self.last_mode {
                    events.push(ts, branch_text(e.mode), self.plant.x[3]);
                }
                if e.taut != self.last_taut {
                    events.push(ts, taut_text(e.taut), e.sigma_trial);
                }
            }
            self.last_mode = code;
            self.last_taut = e.taut;
        }
        self.hot = self.plant.x[0] > t_limit;
        self.stressed = stressed;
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
            self.hot,
            self.stressed,
        );
        let r = self.do_step(t, h, events);
        if r.is_err() {
            (
                self.plant.x,
                self.plant.mem,
                self.last_mode,
                self.last_taut,
                self.watch,
                self.hot,
                self.stressed,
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
        v.boolean(&mut self.hot);
        v.boolean(&mut self.xi_up);
        v.boolean(&mut self.stressed);
    }

    const MODEL_EXCHANGE: bool = true;
    /// T, θ, θ̇, R, δ (docs/model-reference.md, "Model Exchange").
    const STATES: &'static [ContinuousState] = &[
        ContinuousState {
            state: 2,
            derivative: 400,
        },
        ContinuousState {
            state: 0,
            derivative: 401,
        },
        ContinuousState {
            state: 1,
            derivative: 402,
        },
        ContinuousState {
            state: 3,
            derivative: 403,
        },
        ContinuousState {
            state: 300,
            derivative: 404,
        },
    ];
    /// The slack switch, T − T_limit, the direct heating/cooling change (constant 1 where
    /// CA = CM: there ξA ≡ ξM, so R's rate is continuous through every change), and
    /// σ − sigma_limit.
    const EVENT_INDICATORS: usize = 4;
    const DIRECTIONAL: bool = true;

    fn get_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.plant.x);
    }
    fn set_states(&mut self, x: &[f64]) -> Result<(), String> {
        self.plant.x.copy_from_slice(x);
        Ok(())
    }
    fn derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&self.der());
    }
    fn event_indicators(&self, z: &mut [f64]) {
        let x = &self.plant.x;
        let (ev, xi_a, _) = self.plant.eval_rates(x, &self.held());
        let f = Sides {
            taut: self.last_taut,
            hot: self.hot,
            xi_up: self.xi_up,
            stressed: self.stressed,
        };
        self.plant.wire.event_indicators(&ev, xi_a, x[0], f, z);
    }
    fn me_event(&mut self, t: f64, events: &mut Events) {
        self.me_update(t, events, true);
    }
    fn completed_step(&mut self, t: f64, events: &mut Events) -> bool {
        self.me_update(t, events, false);
        false
    }
    fn directional(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<(), String> {
        let w = &self.plant.p.wire;
        let passes = self.current >= 0.0 && self.current <= w.i_max;
        // one forward pass along the seed: the tangent of each known is its seed entry
        let mut t = [[0.0; 1]; KNOWNS];
        for (&k, &sd) in knowns.iter().zip(seed) {
            let c =
                Self::known_col(k).ok_or_else(|| format!("value reference {k} is not a known"))?;
            t[c][0] += sd;
        }
        let p = self.plant.partials(&self.plant.x, &self.held(), passes, &t);
        for (o, &u) in out.iter_mut().zip(unknowns) {
            *o = self
                .unknown_along(&p, &t, u)
                .ok_or_else(|| format!("value reference {u} is not an unknown"))?[0];
        }
        Ok(())
    }
    /// Random states over every branch, both sides of slack, the clamp of R and the clip
    /// of the current (a fixed generator: the same structure on every build).
    fn structure_samples() -> Vec<Self> {
        let base = fmi2::values::start_model::<Self>();
        let mut g = Xorshift(0x2545_f491_4f6c_dd1d);
        let mut r = move |lo, hi| g.uniform(lo, hi);
        (0..400)
            .map(|_| {
                let mut m = base;
                let ta = m.plant.p.wire.ta;
                let pre = m.plant.d.delta_pre;
                m.plant.x = [
                    r(ta, ta + 130.0),
                    r(-0.3, 1.2),
                    r(-5.0, 5.0),
                    r(0.0, 1.0),
                    pre + r(-0.3, 0.3),
                ];
                m.plant.mem.r_ma = r(0.5, 1.5);
                m.plant.mem.r_am = r(-0.5, 0.5);
                m.current = r(0.0, 0.39);
                m.load_mass = r(0.0, 0.2);
                m.slack = r(-0.2, 0.2);
                m.tau_ext = r(-0.01, 0.01);
                m
            })
            .collect()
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
