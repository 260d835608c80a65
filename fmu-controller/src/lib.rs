//! AnftsmcController: the ANFTSMC + VGESO controller of Li et al. (2024) and its ESMC
//! (sliding mode + linear ESO) comparison, docs/model-reference.md §2, as an FMI 2.0 (CS and ME)
//! FMU sampled at 200 Hz.
//!
//! Signals at the FMI boundary are SI (rad, rad/s, ...) with degree display units, so
//! the FMU connects directly to the plant's outputs; the law itself runs in degrees
//! (§2.1), and its degree-based constants (eps_a, ea_min, g_hat) carry degree units.

pub mod law;

use fmi2::md::*;
use fmi2::{bool_ro, bool_rw, int_rw, real_ro, real_rw, Events, Model, StateVisitor, Var};
use law::{Controller, Gains, RefTuple};
use sma_physics::{controller_defaults, wire};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnftsmcController {
    pub c: Controller,
    /// Inputs, in SI as the master sets them.
    pub theta_meas: f64,
    pub theta_ref: f64,
    pub dtheta_ref: f64,
    pub ddtheta_ref: f64,
    pub dddtheta_ref: f64,
    pub current_applied: f64,
    /// -1 at u_min, 0 inside, +1 at u_max after the last sample (for event logging).
    pub last_sat: i32,
}

impl Default for Gains {
    /// The variable table's start values (docs/model-reference.md §2.9), the one place
    /// they are written.
    fn default() -> Self {
        fmi2::values::start_model::<AnftsmcController>().c.g
    }
}

impl Default for AnftsmcController {
    /// Before the table's start values (fmi2 applies them, `Gains::default` too).
    fn default() -> Self {
        AnftsmcController {
            c: Controller::new(Gains::UNSET),
            theta_meas: 0.0,
            theta_ref: 0.0,
            dtheta_ref: 0.0,
            ddtheta_ref: 0.0,
            dddtheta_ref: 0.0,
            current_applied: 0.0,
            last_sat: 0,
        }
    }
}

impl AnftsmcController {
    /// The bypass reference tuple in degrees.
    fn bypass(&self) -> RefTuple {
        [
            self.theta_ref.to_degrees(),
            self.dtheta_ref.to_degrees(),
            self.ddtheta_ref.to_degrees(),
            self.dddtheta_ref.to_degrees(),
        ]
    }
    fn saturation(&self) -> i32 {
        let d = &self.c.diag;
        if d.u_raw > self.c.g.u_max {
            1
        } else if d.u_raw < self.c.g.u_min {
            -1
        } else {
            0
        }
    }
    /// Samples in a communication step of length h (an integer multiple of Ts).
    pub fn samples(&self, h: f64) -> Option<u64> {
        let m = h / self.c.g.ts;
        // m + 0.5 truncated is m rounded (m >= 0) without a call: `round` is a libm
        // function on x86_64 without SSE4.1, and this runs twice per fmi2DoStep
        let whole = if m < 4.5e15 {
            (m + 0.5) as u64 as f64
        } else {
            m.round()
        };
        (whole >= 1.0 && (m - whole).abs() <= fmi2::STEP_RTOL * whole).then_some(whole as u64)
    }
}

/// The thermal guard's event messages; the value is T_hat in degC.
pub const GUARD_ON: &str = "thermal guard limiting the output current (T_hat, degC)";
pub const GUARD_OFF: &str = "thermal guard no longer limiting the output current (T_hat, degC)";

const fn gain(vr: u32, name: &'static str, desc: &'static str, start: f64) -> VarMeta {
    VarMeta::real(vr, name, desc).tunable(start)
}

/// The variable table. Value references are frozen: never renumber, only add.
pub static VARIABLES: &[Var<AnftsmcController>] = &[
    // Outputs: change only inside fmi2DoStep (sampled controller), so no direct
    // feed-through at a communication point.
    Var::new(
        VarMeta::real(0, "current", "Wire current command u, saturated to [u_min, u_max] and limited by the thermal \
             guard; held over the next step")
            .output()
            .discrete()
            .unit("A"),
        real_ro!(|m| m.c.u),
    ),
    Var::new(
        VarMeta::real(1, "s", "Sliding variable s (degree-based, dimensionless mix) of the last sample").output().discrete(),
        real_ro!(|m| m.c.diag.s),
    ),
    Var::new(
        VarMeta::real(2, "theta1_hat", "Observer estimate of the angle").output().discrete().units("rad", "deg"),
        real_ro!(|m| m.c.xhat[0].to_radians()),
    ),
    Var::new(
        VarMeta::real(3, "theta2_hat", "Observer estimate of the angular rate").output().discrete().units("rad/s", "deg/s"),
        real_ro!(|m| m.c.xhat[1].to_radians()),
    ),
    Var::new(
        VarMeta::real(4, "theta3_hat", "Observer estimate of the angular acceleration")
            .output()
            .discrete()
            .units("rad/s2", "deg/s2"),
        real_ro!(|m| m.c.xhat[2].to_radians()),
    ),
    Var::new(
        VarMeta::real(5, "theta4_hat", "Observer estimate of the extended state (total disturbance)")
            .output()
            .discrete()
            .units("rad/s3", "deg/s3"),
        real_ro!(|m| m.c.xhat[3].to_radians()),
    ),
    Var::new(
        VarMeta::real(6, "u_raw", "Control law before saturation").output().discrete().unit("A"),
        real_ro!(|m| m.c.diag.u_raw),
    ),
    Var::new(
        VarMeta::real(7, "u_eq", "Equivalent-control part of u_raw").output().discrete().unit("A"),
        real_ro!(|m| m.c.diag.u_eq),
    ),
    Var::new(
        VarMeta::real(8, "u_sw", "Switching (reaching-law) part of u_raw").output().discrete().unit("A"),
        real_ro!(|m| m.c.diag.u_sw),
    ),
    Var::new(
        VarMeta::real(9, "u_d", "Disturbance-compensation part of u_raw (-theta4_hat/g_hat)").output().discrete().unit("A"),
        real_ro!(|m| m.c.diag.u_d),
    ),
    Var::new(
        VarMeta::real(10, "theta_d", "Reference angle used by the law (pre-filter output, or theta_ref in bypass mode)")
            .output()
            .discrete()
            .units("rad", "deg"),
        real_ro!(|m| m.c.diag.reference[0].to_radians()),
    ),
    Var::new(
        VarMeta::real(11, "observer_gain", "Observer gain g of the last sample: VGESO in [1, exp(vgeso_omega)], LESO 1")
            .output()
            .discrete(),
        real_ro!(|m| m.c.diag.gain),
    ),
    Var::new(
        VarMeta::boolean(12, "guard_active", "true while the thermal guard reduced the last output current \
             (T_hat would exceed T_guard), docs/model-reference.md §2.12")
        .output(),
        bool_ro!(|m| m.c.guard_active),
    ),
    // Locals.
    Var::new(
        VarMeta::real(13, "T_hat", "Thermal guard's model estimate of the wire temperature from the commanded \
             current (heat balance with Rc, h, Ac, m_wire, cp, Ta), docs/model-reference.md §2.12")
        .local()
        .discrete()
        .units("K", "degC"),
        real_ro!(|m| m.c.t_hat),
    ),
    // Inputs.
    Var::new(
        VarMeta::real(20, "theta_meas", "Measured joint angle y_k (connect the plant's theta)")
            .input(0.0)
            .units("rad", "deg")
            .range(-10.0, 10.0),
        real_rw!(theta_meas),
    ),
    Var::new(
        VarMeta::real(21, "theta_ref", "Reference angle r_k (set point in pre-filter mode, theta_d in bypass mode)")
            .input(0.0)
            .units("rad", "deg")
            .range(-10.0, 10.0),
        real_rw!(theta_ref),
    ),
    Var::new(
        VarMeta::real(22, "dtheta_ref", "First derivative of the reference (bypass mode only)")
            .input(0.0)
            .units("rad/s", "deg/s")
            .range(-1e4, 1e4),
        real_rw!(dtheta_ref),
    ),
    Var::new(
        VarMeta::real(23, "ddtheta_ref", "Second derivative of the reference (bypass mode only)")
            .input(0.0)
            .units("rad/s2", "deg/s2")
            .range(-1e6, 1e6),
        real_rw!(ddtheta_ref),
    ),
    Var::new(
        VarMeta::real(24, "dddtheta_ref", "Third derivative of the reference (bypass mode only)")
            .input(0.0)
            .units("rad/s3", "deg/s3")
            .range(-1e8, 1e8),
        real_rw!(dddtheta_ref),
    ),
    Var::new(
        VarMeta::real(25, "current_applied", "Current actually applied over the last step; fed to the observer \
             only when use_current_input = true (e.g. a driver with its own limits, or an open-loop observer test)")
        .input(0.0)
        .unit("A")
        .range(-10.0, 10.0),
        real_rw!(current_applied),
    ),
    // Structural parameters (fixed).
    Var::new(
        VarMeta::integer(100, "kind", "Controller: 0 = ANFTSMC with VGESO (paper), 1 = ESMC with LESO (comparison)")
            .parameter(0.0)
            .range(0.0, 1.0),
        int_rw!(c.g.kind),
    ),
    Var::new(
        VarMeta::boolean(101, "use_prefilter", "true: third-order pre-filter on theta_ref (steps); false: bypass, the \
             reference and its three derivatives come from the inputs")
        .parameter(1.0),
        bool_rw!(c.g.use_prefilter),
    ),
    Var::new(
        VarMeta::integer(102, "sat_reading", "Reading of sat() in eq. 24: 0 = product (|s|+psi)|s| (default), 1 = exponent (|s|+psi)^|s|")
            .parameter(0.0)
            .range(0.0, 1.0),
        int_rw!(c.g.sat_reading),
    ),
    Var::new(
        VarMeta::integer(103, "etheta_source", "Source of e_theta: 0 = measured angle y_k (default), 1 = observer theta1_hat")
            .parameter(0.0)
            .range(0.0, 1.0),
        int_rw!(c.g.etheta_source),
    ),
    Var::new(
        VarMeta::real(104, "Ts", "Sampling period [paper] 200 Hz; a communication step must be a whole number of samples")
            .parameter(sma_physics::TS)
            .range(law::TS_MIN, law::TS_MAX)
            .units("s", "ms"),
        real_rw!(c.g.ts),
    ),
    Var::new(
        VarMeta::boolean(105, "use_current_input", "false: the observer is fed the controller's own saturated output \
             (standard ESO anti-windup); true: it is fed the input current_applied")
        .parameter(0.0),
        bool_rw!(c.g.use_current_input),
    ),
    // Gains (tunable: a change takes effect at the next sample).
    Var::new(gain(110, "alpha1", "Observer gain alpha1 [paper]", 4.0), real_rw!(c.g.alpha[0])),
    Var::new(gain(111, "alpha2", "Observer gain alpha2 [paper]", 6.0), real_rw!(c.g.alpha[1])),
    Var::new(gain(112, "alpha3", "Observer gain alpha3 [paper]", 4.0), real_rw!(c.g.alpha[2])),
    Var::new(gain(113, "alpha4", "Observer gain alpha4 [paper]", 1.0), real_rw!(c.g.alpha[3])),
    Var::new(gain(114, "vgeso_omega", "VGESO speed factor omega [paper]; gain in [1, exp(omega)]", 0.4), real_rw!(c.g.omega)),
    Var::new(
        VarMeta::real(115, "eps_a", "Observer bandwidth parameter epsilon_a [paper] 0.1 deg").tunable(controller_defaults::EPS_A).unit("deg"),
        real_rw!(c.g.eps_a),
    ),
    Var::new(
        VarMeta::real(116, "g_hat", "Nominal input gain (ADRC b0) [chosen] 4000 deg/s3/A, docs/model-reference.md 2.2")
            .tunable(controller_defaults::G_HAT)
            .unit("deg/(s3.A)"),
        real_rw!(c.g.g_hat),
    ),
    Var::new(
        gain(117, "beta1", "Surface exponent beta1 [paper]", 2.8).max(law::BETA_MAX),
        real_rw!(c.g.beta1),
    ),
    Var::new(gain(118, "beta2", "Surface exponent beta2 [paper]", 2.15), real_rw!(c.g.beta2)),
    Var::new(gain(119, "beta3", "Surface exponent beta3 [paper] (1 < beta3 < 2)", 1.4), real_rw!(c.g.beta3)),
    Var::new(gain(120, "k1", "Surface gain k1 [paper]", 1.0), real_rw!(c.g.k1)),
    Var::new(gain(121, "k2", "Surface gain k2 [paper]", 1.0), real_rw!(c.g.k2)),
    Var::new(gain(122, "k3", "Surface gain k3 [paper]", 0.5), real_rw!(c.g.k3)),
    Var::new(gain(123, "l1", "Reaching-law gain l1 [paper]", 1.0), real_rw!(c.g.l1)),
    Var::new(gain(124, "l2", "Reaching-law gain l2 [paper] (also ESMC's)", 1.0), real_rw!(c.g.l2)),
    Var::new(gain(125, "l3", "Reaching-law gain l3 [paper]", 0.001), real_rw!(c.g.l3)),
    Var::new(gain(126, "c1", "Reaching-law exponent c1 [paper] (0 < c1 < 1)", 0.3), real_rw!(c.g.c1)),
    Var::new(gain(127, "psi", "sat() offset psi [chosen] (paper: psi >= 1)", 2.0), real_rw!(c.g.psi)),
    Var::new(gain(128, "s_delta", "sat() boundary layer s_delta [chosen]", 0.1), real_rw!(c.g.s_delta)),
    Var::new(
        VarMeta::real(129, "ea_min", "Floor of |e_a| in the singular term [chosen] 1 deg/s2").tunable(1.0).unit("deg/s2"),
        real_rw!(c.g.ea_min),
    ),
    Var::new(
        VarMeta::real(130, "omega_r", "Pre-filter bandwidth omega_r [chosen] 1 rad/s").tunable(controller_defaults::OMEGA_R).unit("1/s"),
        real_rw!(c.g.omega_r),
    ),
    Var::new(gain(131, "K", "ESMC switching gain K [chosen]", 0.3), real_rw!(c.g.k_esmc)),
    Var::new(
        VarMeta::real(132, "u_min", "Lower current limit [paper] (a current driver cannot go negative)").tunable(0.0).unit("A"),
        real_rw!(c.g.u_min),
    ),
    Var::new(
        VarMeta::real(133, "u_max", "Upper current limit [paper] 0.4 A").tunable(0.4).unit("A"),
        real_rw!(c.g.u_max),
    ),
    // Thermal guard (docs/model-reference.md §2.12): off by default.
    Var::new(
        VarMeta::real(134, "T_guard", "Thermal guard [chosen] off (INF): the output current is limited so that the \
             model estimate T_hat stays <= T_guard (in K, above Ta), docs/model-reference.md §2.12")
            .tunable(f64::INFINITY)
            .min(fmi2::md::units::T_MIN_K)
            .units("K", "degC"),
        real_rw!(c.g.t_guard),
    ),
    Var::new(
        VarMeta::real(135, "Rc", "Thermal guard: wire resistance per length [paper] as the plant's Rc").parameter(wire::defaults::RC).unit("Ohm/m"),
        real_rw!(c.g.rc),
    ),
    Var::new(
        VarMeta::real(136, "h", "Thermal guard: convection coefficient [lit] as the plant's h").parameter(wire::defaults::H).unit("W/(m2.K)"),
        real_rw!(c.g.h),
    ),
    Var::new(
        // m2/m is m: the catalog's "m"
        VarMeta::real(137, "Ac", "Thermal guard: wire surface per length (m2/m) pi*d, d = 0.1 mm, as the plant's")
            .parameter(law::GUARD_AC)
            .unit("m"),
        real_rw!(c.g.ac),
    ),
    Var::new(
        VarMeta::real(138, "m_wire", "Thermal guard: wire mass per length, rho*pi*d^2/4 with rho = 6450 kg/m3, \
             d = 0.1 mm, as the plant's")
        .parameter(law::GUARD_M_WIRE)
        .unit("kg/m"),
        real_rw!(c.g.m_wire),
    ),
    Var::new(
        VarMeta::real(139, "cp", "Thermal guard: specific heat [lit] as the plant's cp").parameter(wire::defaults::CP).unit("J/(kg.K)"),
        real_rw!(c.g.cp),
    ),
    Var::new(
        VarMeta::real(140, "Ta", "Thermal guard: ambient temperature [paper] 24 degC, as the plant's Ta")
            .parameter(wire::defaults::TA_C + sma_physics::ZERO_CELSIUS)
            .min(fmi2::md::units::T_MIN_K)
            .units("K", "degC"),
        real_rw!(c.g.ta),
    ),
];

impl Model for AnftsmcController {
    const INFO: ModelInfo = ModelInfo {
        model_name: "AnftsmcController",
        model_identifier: "AnftsmcController",
        description: "ANFTSMC with variable-gain ESO (Li et al., Actuators 2024, 13(9), 367), and the ESMC comparison \
                      controller, sampled at 200 Hz",
        author: "sma-fmu contributors",
        version: env!("CARGO_PKG_VERSION"),
        log_categories: fmi2::LOG_CATEGORIES,
        default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 60.0, step_size: sma_physics::TS },
        capabilities: Capabilities {
            // Only whole multiples of Ts are accepted, so a master must keep h fixed.
            can_handle_variable_communication_step_size: false,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
        },
    };
    const STRUCTURE: Structure = Structure {
        direct_feedthrough: false,
        initial_outputs_depend_on_inputs: true,
    };

    fn variables() -> &'static [Var<Self>] {
        VARIABLES
    }

    fn validate(&self) -> Result<(), String> {
        self.c.g.validate()
    }

    fn tunables_changed(&mut self) {
        self.c.derive();
    }

    fn started(&mut self) {
        self.c.derive();
    }

    fn initialize(&mut self) -> Result<(), String> {
        let bypass = self.bypass();
        self.c.init(self.theta_meas.to_degrees(), bypass);
        self.last_sat = self.saturation();
        if self.c.u.is_finite() && self.c.diag.u_raw.is_finite() {
            Ok(())
        } else {
            Err(format!(
                "the initial output is not finite (theta_meas = {}, theta_ref = {})",
                self.theta_meas, self.theta_ref
            ))
        }
    }

    fn check_step_size(&self, h: f64) -> Result<(), String> {
        match self.samples(h) {
            Some(n) if n > law::MAX_SAMPLES_PER_CALL => Err(format!(
                "the step is {n} samples of Ts = {} s, more than the {} one call may run: take shorter steps",
                self.c.g.ts,
                law::MAX_SAMPLES_PER_CALL
            )),
            Some(_) => Ok(()),
            None => Err(format!(
                "the controller samples at Ts = {} s: the step must be a whole multiple of Ts (within {:e} relative)",
                self.c.g.ts,
                fmi2::STEP_RTOL
            )),
        }
    }

    /// Model Exchange: time events at t0 + k·Ts, Ts the controller's `Ts`, each the
    /// CS step over Ts on the inputs sampled at the event before.
    const MODEL_EXCHANGE: bool = true;
    fn sample_period(&self) -> Option<f64> {
        Some(self.c.g.ts)
    }

    fn do_step(&mut self, t: f64, h: f64, events: &mut Events) -> Result<(), &'static str> {
        let n = self
            .samples(h)
            .ok_or("step is not a whole multiple of Ts")?;
        let y = self.theta_meas.to_degrees();
        let r = self.theta_ref.to_degrees();
        let bypass = self.bypass();
        let mut finite = true;
        for j in 0..n {
            let guarded = self.c.guard_active;
            let u_obs = if self.c.g.use_current_input {
                self.current_applied
            } else {
                self.c.u
            };
            self.c.step_applied(y, r, bypass, u_obs);
            // the clip turns a NaN u_raw into u_min: a non-finite law must not pass as a current
            finite &= self.c.diag.u_raw.is_finite();
            let sat = self.saturation();
            if sat != self.last_sat && events.enabled() {
                let what = match sat {
                    1 => "output saturated at u_max (u_raw, A)",
                    -1 => "output saturated at u_min (u_raw, A)",
                    _ => "output left saturation (u_raw, A)",
                };
                events.push(t + (j + 1) as f64 * self.c.g.ts, what, self.c.diag.u_raw);
            }
            self.last_sat = sat;
            if self.c.guard_active != guarded && events.enabled() {
                let what = if self.c.guard_active {
                    GUARD_ON
                } else {
                    GUARD_OFF
                };
                let t_c = self.c.t_hat - sma_physics::ZERO_CELSIUS;
                events.push(t + (j + 1) as f64 * self.c.g.ts, what, t_c);
            }
        }
        if !finite {
            Err("the control law gave a non-finite u_raw (the inputs or gains overflow the law)")
        } else if self.c.u.is_finite() && self.c.xhat.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("the controller state became non-finite")
        }
    }

    /// A step changes only the law's memory and diagnostics, the guard's estimate and flag
    /// and `last_sat`: keep those (26 numbers) instead of the whole model with its gains.
    fn step_or_keep(&mut self, t: f64, h: f64, events: &mut Events) -> Result<(), &'static str> {
        let c = &self.c;
        let kept = (
            c.xhat,
            c.z,
            c.u,
            c.y_last,
            c.diag,
            c.t_hat,
            c.guard_active,
            self.last_sat,
        );
        let r = self.do_step(t, h, events);
        if r.is_err() {
            let c = &mut self.c;
            (
                c.xhat,
                c.z,
                c.u,
                c.y_last,
                c.diag,
                c.t_hat,
                c.guard_active,
                self.last_sat,
            ) = kept;
        }
        r
    }

    /// The hidden state: parameters and inputs travel from the variable table.
    fn visit_state(&mut self, v: &mut dyn StateVisitor) {
        v.reals(&mut self.c.xhat);
        v.reals(&mut self.c.z);
        v.real(&mut self.c.u);
        v.real(&mut self.c.y_last);
        let d = &mut self.c.diag;
        for x in [
            &mut d.s,
            &mut d.e_theta,
            &mut d.e_omega,
            &mut d.e_a,
            &mut d.u_eq,
            &mut d.u_sw,
            &mut d.u_d,
            &mut d.u_raw,
            &mut d.gain,
        ] {
            v.real(x);
        }
        v.reals(&mut d.reference);
        v.int(&mut self.last_sat);
        v.real(&mut self.c.t_hat);
        v.boolean(&mut self.c.guard_active);
    }

    fn restored(&mut self, initialized: bool) -> Result<(), String> {
        if initialized {
            self.c.g.validate()?;
        }
        self.c.derive();
        let c = &self.c;
        let finite = c
            .xhat
            .iter()
            .chain(&c.z)
            .chain([&c.u, &c.y_last, &c.t_hat])
            .all(|v| v.is_finite());
        if !finite {
            return Err(
                "an observer, pre-filter, output or guard-estimate value is non-finite".into(),
            );
        }
        Ok(())
    }
}

fmi2::export_fmu!(AnftsmcController);
