//! SmaWireActuator: the SMA wire alone as an actuator for a user's own hand model
//! (docs/model-reference.md §8): current and tendon motion in, wire force out. The wire's physics is
//! `sma_physics::wire`, the same code the finger plant integrates.
//!
//! Sampled: within a step from t_k the tendon moves as x(t) = x_k + v_k (t − t_k)
//! (first-order hold) with the current held; the outputs after the step are evaluated at
//! the end of the step, from the state and x_k + v_k h (no direct feed-through).

use std::sync::OnceLock;

use fmi2::md::*;
use fmi2::{bool_ro, int_ro, real_ro, real_rw, ContinuousState, Events, Model, StateVisitor, Var};
use sma_physics::wire::{
    branch_text, clip, flush_subnormals, substeps, taut_text, MeFlags, Memories, Mode, Sides,
    Watch, Wire, WireParams, Xorshift, OVER_STRESS, OVER_TEMPERATURE,
};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmaWireActuator {
    pub wire: Wire,
    /// The stress at x = 0 with T = Ta and R = 1 (the preload of the finger by default).
    pub sigma_ref: f64,
    pub n_sub: i32,
    /// E / L0.
    pub e_l0: f64,
    /// Inputs.
    pub current: f64,
    pub x_tendon: f64,
    pub v_tendon: f64,
    /// State [T, R], the memories, and the tendon shortening at the end of the last step.
    pub s: [f64; 2],
    pub mem: Memories,
    pub x_end: f64,
    pub last_mode: i32,
    pub last_taut: bool,
    /// Excursions being warned about: current clipped, strain beyond 10 %.
    pub watch: Watch,
    pub overstrained: bool,
    /// `over_temperature`, as of the last step or event.
    pub hot: bool,
    /// Model Exchange: the outputs are at the tendon input as it is (continuous in time),
    /// not at the end of a step; and the side of the direct-branch indicator.
    pub me: bool,
    pub xi_up: bool,
    /// `over_stress` (σ > sigma_limit), as of the last step or event.
    pub stressed: bool,
}

/// The knowns of the partial derivatives: T, R, current, x_tendon, v_tendon.
const KNOWNS: usize = 5;

/// The finger's preload F_l0·r_l/(A·r) with the finger's defaults (docs/model-reference.md §1.4).
pub const SIGMA_REF: f64 = 0.90 * 0.010 / (std::f64::consts::PI * 1.0e-4 * 1.0e-4 / 4.0 * 0.015);

impl Default for SmaWireActuator {
    /// Before the table's start values (fmi2 applies them, then `started`).
    fn default() -> Self {
        let wire = Wire::new(WireParams::UNSET);
        let mut m = SmaWireActuator {
            wire,
            sigma_ref: f64::NAN,
            n_sub: 0,
            e_l0: 0.0,
            current: 0.0,
            x_tendon: 0.0,
            v_tendon: 0.0,
            s: [wire.p.ta, 1.0],
            mem: Memories {
                r_ma: 1.0,
                r_am: 1.0,
            },
            x_end: 0.0,
            last_mode: 0,
            last_taut: true,
            watch: Watch::default(),
            overstrained: false,
            hot: false,
            me: false,
            xi_up: false,
            stressed: false,
        };
        m.derive();
        m
    }
}

impl SmaWireActuator {
    fn derive(&mut self) {
        self.wire = Wire::new(self.wire.p);
        self.e_l0 = self.wire.p.e / self.wire.p.l0;
    }

    /// σ_trial at a tendon shortening x.
    #[inline(always)]
    fn sigma_trial(&self, s: &[f64; 2], x: f64) -> f64 {
        self.wire
            .sigma_trial(self.sigma_ref, self.e_l0 * x, s[1], s[0])
    }

    /// The tendon shortening the outputs are at: the end of the last step (CS), the
    /// input as it is (ME).
    fn x_out(&self) -> f64 {
        if self.me {
            self.x_tendon
        } else {
            self.x_end
        }
    }

    pub fn sigma(&self) -> f64 {
        self.sigma_trial(&self.s, self.x_out()).max(0.0)
    }

    fn eval_rates(&self) -> (sma_physics::wire::Eval, f64, f64) {
        let i = clip(self.current, 0.0, self.wire.p.i_max);
        let st = self.sigma_trial(&self.s, self.x_out());
        let eps_dot = -self.v_tendon / self.wire.p.l0;
        self.wire.drive(st, self.wire.t_dot(self.s[0], i), eps_dot)
    }

    fn mode(&self) -> Mode {
        self.eval_rates().0.mode
    }

    /// der([T, R]) for Model Exchange, R held inside [0, 1] (as the plant's).
    fn der(&self) -> [f64; 2] {
        let i = clip(self.current, 0.0, self.wire.p.i_max);
        let mut f = self.rhs(&self.s, self.x_tendon, self.v_tendon, i);
        if (self.s[1] <= 0.0 && f[1] < 0.0) || (self.s[1] >= 1.0 && f[1] > 0.0) {
            f[1] = 0.0;
        }
        f
    }

    /// The exact partials of der([T, R]) and σ over [T, R, current, x_tendon, v_tendon].
    fn partials(&self) -> ([[f64; KNOWNS]; 2], [f64; KNOWNS]) {
        let p = &self.wire.p;
        let wd = &self.wire.d;
        let passes = self.current >= 0.0 && self.current <= p.i_max;
        let i = clip(self.current, 0.0, p.i_max);
        let mut d_t_dot = [0.0; KNOWNS];
        d_t_dot[0] = -wd.h_ac / wd.m_cp;
        if passes {
            d_t_dot[2] = 2.0 * i * p.rc / wd.m_cp;
        }
        let mut d_eps_dot = [0.0; KNOWNS];
        d_eps_dot[4] = -1.0 / p.l0;
        let (ev, xi_a, xi_m) = self.eval_rates();
        let mut d_sigma = [0.0; KNOWNS];
        if ev.taut {
            d_sigma[0] = p.theta_t;
            d_sigma[1] = p.omega;
            d_sigma[3] = -self.e_l0;
        }
        let (mut d_xi_a, mut d_xi_m) = (d_t_dot, d_t_dot);
        if ev.taut {
            for j in 0..KNOWNS {
                d_xi_a[j] = wd.xi_t_a * d_t_dot[j] - wd.e_ca * d_eps_dot[j];
                d_xi_m[j] = wd.xi_t_m * d_t_dot[j] - wd.e_cm * d_eps_dot[j];
            }
        }
        let mut d_temp = [0.0; KNOWNS];
        d_temp[0] = 1.0;
        let (r_dot, mut d_r_dot) = self.wire.r_dot_partial(
            self.s[0], &ev, xi_a, xi_m, &self.mem, &d_temp, &d_sigma, &d_xi_a, &d_xi_m,
        );
        if (self.s[1] <= 0.0 && r_dot < 0.0) || (self.s[1] >= 1.0 && r_dot > 0.0) {
            d_r_dot = [0.0; KNOWNS];
        }
        ([d_t_dot, d_r_dot], d_sigma)
    }

    /// Model Exchange's discrete update at t (`Wire::me_update`), the current's clipping
    /// warning and, at an event, the tendon's.
    fn me_update(&mut self, t: f64, events: &mut Events, at_event: bool) {
        let p = self.wire.p;
        if let Some(what) = self.watch.current(self.current, p.i_max) {
            events.warn(t, what, self.current);
        }
        if at_event {
            let over = self.x_tendon.abs() > 0.1 * p.l0;
            if over && !self.overstrained {
                events.warn(t, OVERSTRAINED, self.x_tendon);
            }
            self.overstrained = over;
        }
        let (ev, xi_a, _) = self.eval_rates();
        let flags = MeFlags {
            mode: &mut self.last_mode,
            taut: &mut self.last_taut,
            hot: &mut self.hot,
            xi_up: &mut self.xi_up,
            stressed: &mut self.stressed,
        };
        let (temp, r) = (self.s[0], self.s[1]);
        self.wire.me_update(
            &ev,
            xi_a,
            temp,
            r,
            &mut self.mem,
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

    /// f([T, R]) at tendon shortening x, rate v, current i, memories frozen.
    #[inline(always)]
    fn rhs(&self, s: &[f64; 2], x: f64, v: f64, i: f64) -> [f64; 2] {
        let t_dot = self.wire.t_dot(s[0], i);
        let eps_dot = -v / self.wire.p.l0;
        let (ev, xi_a, xi_m) = self.wire.drive(self.sigma_trial(s, x), t_dot, eps_dot);
        [t_dot, self.wire.r_dot(s[0], &ev, xi_a, xi_m, &self.mem)]
    }

    pub fn validate(&self) -> Result<(), String> {
        self.wire.p.validate()?;
        if !(self.sigma_ref.is_finite() && self.sigma_ref >= 0.0 && self.sigma_ref < 1e9) {
            return Err(format!(
                "sigma_ref = {} Pa: the stress at x_tendon = 0 must lie in [0, 1 GPa)",
                self.sigma_ref
            ));
        }
        if !(1..=10000).contains(&self.n_sub) {
            return Err(format!(
                "n_sub = {}: must be an integer in [1, 10000]",
                self.n_sub
            ));
        }
        Ok(())
    }
}

const OVERSTRAINED: &str = "tendon motion beyond 10 % of the wire length (x_tendon, m)";

fn table() -> Vec<Var<SmaWireActuator>> {
    type V = Var<SmaWireActuator>;
    let signals: [V; 10] = [
        Var::new(
            VarMeta::real(
                0,
                "F_wire",
                "Force of the wire on the tendon, sigma*A (>= 0: a wire carries no compression)",
            )
            .output()
            .unit("N")
            .min(0.0),
            real_ro!(|m| m.sigma() * m.wire.d.area),
        ),
        Var::new(
            VarMeta::real(1, "T_wire", "Wire temperature")
                .output()
                .units("K", "degC")
                .nominal(300.0),
            real_ro!(|m| m.s[0]),
        ),
        Var::new(
            VarMeta::real(
                2,
                "R_m",
                "Martensite fraction: 1 fully martensitic, 0 fully austenitic",
            )
            .output()
            .range(0.0, 1.0),
            real_ro!(|m| m.s[1]),
        ),
        Var::new(
            VarMeta::real(3, "sigma", "Wire stress max(sigma_trial, 0)")
                .output()
                .units("Pa", "MPa")
                .min(0.0)
                .nominal(1e8),
            real_ro!(|m| m.sigma()),
        ),
        Var::new(
            VarMeta::boolean(
                4,
                "taut",
                "true while the wire carries tension, false while slack",
            )
            .output(),
            // the flag of the last step (CS) or event (ME)
            bool_ro!(|m| m.last_taut),
        ),
        Var::new(
            VarMeta::boolean(
                5,
                "over_temperature",
                "true while T_wire > T_limit (the FMU warns when it becomes true)",
            )
            .output(),
            bool_ro!(|m| m.hot),
        ),
        Var::new(
            VarMeta::boolean(
                6,
                "over_stress",
                "true while sigma > sigma_limit (the FMU warns when it becomes true)",
            )
            .output(),
            bool_ro!(|m| m.stressed),
        ),
        Var::new(
            VarMeta::real(
                10,
                "current",
                "Wire current command; clipped to [0, i_max] inside",
            )
            .input(0.0)
            .unit("A"),
            real_rw!(current),
        ),
        Var::new(
            VarMeta::real(
                11,
                "x_tendon",
                "Tendon shortening from the reference state, positive when the wire is shortened \
                 (for a finger: r*(theta + delta))",
            )
            .input(0.0)
            .units("m", "mm")
            .range(-1.0, 1.0),
            real_rw!(x_tendon),
        ),
        Var::new(
            VarMeta::real(
                12,
                "v_tendon",
                "Rate of x_tendon; x moves as x_k + v_k (t - t_k) within a step",
            )
            .input(0.0)
            .units("m/s", "mm/s")
            .range(-100.0, 100.0),
            real_rw!(v_tendon),
        ),
    ];
    let wire: [V; 19] = sma_physics::wire_variables!(wire.p);
    let rest: [V; 10] = [
        Var::new(
            VarMeta::integer(127, "n_sub", "RK4 substeps per 5 ms of communication step [chosen]")
                .parameter(5.0)
                .range(1.0, 10000.0),
            fmi2::int_rw!(n_sub),
        ),
        Var::new(
            VarMeta::real(
                130,
                "sigma_ref",
                "Stress at x_tendon = 0 with T = Ta and R = 1 [chosen] the finger's preload F_l0*r_l/(A*r)",
            )
            .parameter(SIGMA_REF)
            .units("Pa", "MPa"),
            real_rw!(sigma_ref),
        ),
        Var::new(
            VarMeta::real(300, "x_end", "Tendon shortening at the end of the last step, x_k + v_k h (the outputs' x)")
                .local()
                .units("m", "mm"),
            real_ro!(|m| m.x_end),
        ),
        Var::new(VarMeta::real(301, "R_MA", "Heating-branch memory (may exceed 1)").local(), real_ro!(|m| m.mem.r_ma)),
        Var::new(VarMeta::real(302, "R_AM", "Cooling-branch memory (may be negative)").local(), real_ro!(|m| m.mem.r_am)),
        Var::new(
            VarMeta::integer(303, "branch", "Phase branch: 1 heating, -1 cooling, 0 frozen").local(),
            int_ro!(|m| m.mode().code()),
        ),
        Var::new(
            VarMeta::real(304, "sigma_trial", "Trial stress of the Tanaka law before the no-compression limit")
                .local()
                .units("Pa", "MPa"),
            real_ro!(|m| m.sigma_trial(&m.s, m.x_out())),
        ),
        Var::new(
            VarMeta::real(305, "heat_power", "Joule heating i^2*Rc*L0 of the whole wire at the held current")
                .local()
                .unit("W"),
            real_ro!(|m| {
                let w = &m.wire.p;
                let i = clip(m.current, 0.0, w.i_max);
                i * i * w.rc * w.l0
            }),
        ),
        // The state derivatives (Model Exchange).
        Var::new(
            VarMeta::real(400, "der(T_wire)", "Rate of the wire temperature")
                .local()
                .unit("K/s")
                .nominal(100.0),
            real_ro!(|m| m.der()[0]),
        ),
        Var::new(
            VarMeta::real(401, "der(R_m)", "Rate of the martensite fraction").local().unit("1/s"),
            real_ro!(|m| m.der()[1]),
        ),
    ];
    signals.into_iter().chain(wire).chain(rest).collect()
}

impl Model for SmaWireActuator {
    const INFO: ModelInfo = ModelInfo {
        model_name: "SmaWireActuator",
        model_identifier: "SmaWireActuator",
        description: "The SMA wire of the finger of Li et al. (Actuators 2024, 13(9), 367) alone, as an actuator for \
                      other hand models: Joule heating and convection, hysteretic phase transformation with branch \
                      memories, Tanaka law; tendon motion in, wire force out",
        author: "sma-fmu contributors",
        version: env!("CARGO_PKG_VERSION"),
        log_categories: fmi2::LOG_CATEGORIES,
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 60.0,
            step_size: sma_physics::TS,
        },
        capabilities: Capabilities {
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
        },
    };
    const STRUCTURE: Structure = Structure {
        direct_feedthrough: false,
        initial_outputs_depend_on_inputs: true,
    };

    fn variables() -> &'static [Var<Self>] {
        static TABLE: OnceLock<Vec<Var<SmaWireActuator>>> = OnceLock::new();
        TABLE.get_or_init(table)
    }

    fn validate(&self) -> Result<(), String> {
        SmaWireActuator::validate(self)
    }

    fn started(&mut self) {
        self.derive();
        self.s[0] = self.wire.p.ta;
    }

    /// The rest state: T = Ta, R = 1, the memories through it, the outputs at x_tendon.
    fn initialize(&mut self) -> Result<(), String> {
        self.derive();
        self.s = [self.wire.p.ta, 1.0];
        self.x_end = self.x_tendon;
        let sigma = self.sigma();
        self.mem = self.wire.memories(self.s[0], sigma, self.s[1]);
        let (ev, xi_a, _) = self.eval_rates();
        self.last_mode = ev.mode.code();
        self.last_taut = ev.taut;
        self.hot = self.s[0] > self.wire.p.t_limit;
        self.stressed = ev.sigma > self.wire.p.sigma_limit;
        self.xi_up = xi_a > 0.0;
        self.watch = Watch::default();
        self.overstrained = false;
        if self
            .s
            .iter()
            .chain([&self.mem.r_ma, &self.mem.r_am, &sigma])
            .all(|v| v.is_finite())
        {
            Ok(())
        } else {
            Err("the initial state is not finite".into())
        }
    }

    fn warning(&self) -> Option<String> {
        sma_physics::wire::stress_at_start(self.sigma(), self.wire.p.sigma_limit)
    }

    fn check_step_size(&self, h: f64) -> Result<(), String> {
        sma_physics::wire::check_step_size(h, self.n_sub)
    }

    fn do_step(&mut self, t: f64, h: f64, events: &mut Events) -> Result<(), &'static str> {
        let p = self.wire.p;
        let i = clip(self.current, 0.0, p.i_max);
        if let Some(what) = self.watch.current(self.current, p.i_max) {
            events.warn(t, what, self.current);
        }
        let (x0, v) = (self.x_tendon, self.v_tendon);
        let n = substeps(h, self.n_sub);
        let hs = h / n as f64;
        let mut stressed = self.stressed;
        for j in 0..n {
            let tau = j as f64 * hs;
            let s = self.s;
            let k1 = self.rhs(&s, x0 + v * tau, v, i);
            let s2 = [s[0] + hs / 2.0 * k1[0], s[1] + hs / 2.0 * k1[1]];
            let k2 = self.rhs(&s2, x0 + v * (tau + hs / 2.0), v, i);
            let s3 = [s[0] + hs / 2.0 * k2[0], s[1] + hs / 2.0 * k2[1]];
            let k3 = self.rhs(&s3, x0 + v * (tau + hs / 2.0), v, i);
            let s4 = [s[0] + hs * k3[0], s[1] + hs * k3[1]];
            let k4 = self.rhs(&s4, x0 + v * (tau + hs), v, i);
            let h6 = hs / 6.0;
            let mut sn = [
                s[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                s[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            ];
            sn[1] = sn[1].clamp(0.0, 1.0);
            flush_subnormals(&mut sn);
            if Watch::overheats(s[0], sn[0], p.t_limit) {
                events.warn(
                    t + (j + 1) as f64 * hs,
                    OVER_TEMPERATURE,
                    sn[0] - sma_physics::ZERO_CELSIUS,
                );
            }
            self.s = sn;
            let x = x0 + v * (tau + hs);
            let (ev, _, _) = self.wire.drive(
                self.sigma_trial(&sn, x),
                self.wire.t_dot(sn[0], i),
                -v / p.l0,
            );
            self.wire.update_memories(&ev, sn[0], sn[1], &mut self.mem);
            if ev.sigma > p.sigma_limit && !stressed {
                events.warn(t + (j + 1) as f64 * hs, OVER_STRESS, ev.sigma / 1e6);
            }
            stressed = ev.sigma > p.sigma_limit;
            if events.enabled() {
                let ts = t + (j + 1) as f64 * hs;
                if ev.mode.code() != self.last_mode {
                    events.push(ts, branch_text(ev.mode), sn[1]);
                }
                if ev.taut != self.last_taut {
                    events.push(ts, taut_text(ev.taut), ev.sigma_trial);
                }
            }
            self.last_mode = ev.mode.code();
            self.last_taut = ev.taut;
        }
        self.x_end = x0 + v * h;
        self.hot = self.s[0] > p.t_limit;
        self.stressed = stressed;
        let over = self.x_end.abs() > 0.1 * p.l0;
        if over && !self.overstrained {
            events.warn(t + h, OVERSTRAINED, self.x_end);
        }
        self.overstrained = over;
        if self
            .s
            .iter()
            .chain([&self.mem.r_ma, &self.mem.r_am])
            .all(|v| v.is_finite())
            && self.sigma().is_finite()
        {
            Ok(())
        } else {
            Err("the wire state became non-finite")
        }
    }

    /// The hidden state: [T, R], the memories, the tendon at the step's end, the flags.
    fn visit_state(&mut self, v: &mut dyn StateVisitor) {
        v.reals(&mut self.s);
        v.real(&mut self.mem.r_ma);
        v.real(&mut self.mem.r_am);
        v.real(&mut self.x_end);
        v.int(&mut self.last_mode);
        v.boolean(&mut self.last_taut);
        v.int(&mut self.watch.clip);
        v.boolean(&mut self.overstrained);
        v.boolean(&mut self.hot);
        v.boolean(&mut self.me);
        v.boolean(&mut self.xi_up);
        v.boolean(&mut self.stressed);
    }

    const MODEL_EXCHANGE: bool = true;
    /// T, R (docs/model-reference.md, "Model Exchange").
    const STATES: &'static [ContinuousState] = &[
        ContinuousState {
            state: 1,
            derivative: 400,
        },
        ContinuousState {
            state: 2,
            derivative: 401,
        },
    ];
    /// The slack switch, T − T_limit, the direct heating/cooling change, σ − sigma_limit (as
    /// the plant's).
    const EVENT_INDICATORS: usize = 4;
    const DIRECTIONAL: bool = true;

    fn model_exchange_started(&mut self) {
        self.me = true;
    }
    fn get_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.s);
    }
    fn set_states(&mut self, x: &[f64]) -> Result<(), String> {
        self.s.copy_from_slice(x);
        Ok(())
    }
    fn derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&self.der());
    }
    fn event_indicators(&self, z: &mut [f64]) {
        // at the tendon input as it is (the outputs' x in ME)
        let (ev, xi_a, _) = self.eval_rates();
        let f = Sides {
            taut: self.last_taut,
            hot: self.hot,
            xi_up: self.xi_up,
            stressed: self.stressed,
        };
        self.wire.event_indicators(&ev, xi_a, self.s[0], f, z);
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
        let (d_f, d_sigma) = self.partials();
        let col = |vr: u32| match vr {
            1 => Some(0),
            2 => Some(1),
            10 => Some(2),
            11 => Some(3),
            12 => Some(4),
            _ => None,
        };
        let area = self.wire.d.area;
        for (o, &u) in out.iter_mut().zip(unknowns) {
            let mut unit = [0.0; KNOWNS];
            let row = match u {
                400 => d_f[0],
                401 => d_f[1],
                0 => d_sigma.map(|v| v * area),
                1 => {
                    unit[0] = 1.0;
                    unit
                }
                2 => {
                    unit[1] = 1.0;
                    unit
                }
                3 => d_sigma,
                _ => return Err(format!("value reference {u} is not an unknown")),
            };
            let mut acc = 0.0;
            for (&k, &sd) in knowns.iter().zip(seed) {
                let c = col(k).ok_or_else(|| format!("value reference {k} is not a known"))?;
                acc += row[c] * sd;
            }
            *o = acc;
        }
        Ok(())
    }
    fn structure_samples() -> Vec<Self> {
        let base = fmi2::values::start_model::<Self>();
        let mut g = Xorshift(0x9e37_79b9_7f4a_7c15);
        let mut r = move |lo, hi| g.uniform(lo, hi);
        (0..400)
            .map(|_| {
                let mut m = base;
                m.me = true;
                let ta = m.wire.p.ta;
                m.s = [r(ta, ta + 130.0), r(0.0, 1.0)];
                m.mem.r_ma = r(0.5, 1.5);
                m.mem.r_am = r(-0.5, 0.5);
                m.current = r(0.0, 0.39);
                m.x_tendon = r(-0.01, 0.02);
                m.v_tendon = r(-0.1, 0.1);
                m
            })
            .collect()
    }

    fn restored(&mut self, initialized: bool) -> Result<(), String> {
        if initialized {
            self.validate()?;
        }
        self.derive();
        let finite = self
            .s
            .iter()
            .chain([&self.mem.r_ma, &self.mem.r_am, &self.x_end])
            .all(|v| v.is_finite());
        if !(finite && (0.0..=1.0).contains(&self.s[1])) {
            return Err("a state or memory value is non-finite or out of range".into());
        }
        Ok(())
    }
}

fmi2::export_fmu!(SmaWireActuator);
