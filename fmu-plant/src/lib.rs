//! SmaFingerPlant: the SMA-wire actuated finger of Li et al. (2024), MODEL_SPEC §2–§3,
//! as an FMI 2.0 Co-Simulation FMU.
//!
//! `physics` is the model in plain Rust; this file is its variable table (the single
//! source of the modelDescription, value references and getters/setters) and the one
//! line that exports it through the `fmi2` crate.

pub mod physics;

use fmi2::md::*;
use fmi2::{real_ro, real_rw, Access, Events, Model, StateVisitor, Var};
use physics::{Mode, Params, Plant, T0_C};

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
}

impl Default for SmaFingerPlant {
    fn default() -> Self {
        let plant = Plant::new(Params::default());
        SmaFingerPlant {
            plant,
            current: 0.0,
            load_mass: 0.0,
            slack: 0.0,
            tau_ext: 0.0,
            last_mode: 0,
            last_taut: true,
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
const fn pk(vr: u32, name: &'static str, desc: &'static str, start_c: f64) -> VarMeta {
    VarMeta::real(vr, name, desc)
        .parameter(start_c + T0_C)
        .units("K", "degC")
}

/// The variable table. Value references are frozen: never renumber, only add.
pub static VARIABLES: &[Var<SmaFingerPlant>] = &[
    // Outputs: functions of the state only (no direct feed-through).
    Var::new(
        VarMeta::real(0, "theta", "Joint angle (what the encoder measures); > 0 is flexion").output().units("rad", "deg"),
        real_ro!(|m| m.plant.x[1]),
    ),
    Var::new(
        VarMeta::real(1, "omega", "Joint angular rate").output().units("rad/s", "deg/s"),
        real_ro!(|m| m.plant.x[2]),
    ),
    Var::new(
        VarMeta::real(2, "T_wire", "Wire temperature").output().units("K", "degC").nominal(300.0),
        real_ro!(|m| m.plant.x[0]),
    ),
    Var::new(
        VarMeta::real(3, "R_m", "Martensite fraction: 1 fully martensitic, 0 fully austenitic").output().range(0.0, 1.0),
        real_ro!(|m| m.plant.x[3]),
    ),
    Var::new(
        VarMeta::real(4, "sigma", "Actual wire stress max(sigma_trial, 0) (a wire carries no compression)")
            .output()
            .units("Pa", "MPa")
            .min(0.0)
            .nominal(1e8),
        real_ro!(|m| m.sigma()),
    ),
    Var::new(
        VarMeta::boolean(5, "taut", "true while the wire carries tension (sigma_trial > 0), false while slack").output(),
        Access::Boolean(|m| m.plant.sigma_trial(&m.plant.x) > 0.0, None),
    ),
    Var::new(
        VarMeta::real(6, "tau_wire", "Torque the wire applies to the joint, sigma*A*r (MODEL_SPEC 9.2)")
            .output()
            .units("N.m", "mN.m"),
        real_ro!(|m| m.sigma() * m.plant.d.area * m.plant.p.r),
    ),
    Var::new(
        VarMeta::real(7, "F_wire", "Force in the wire, sigma*A (MODEL_SPEC 9.2)").output().unit("N"),
        real_ro!(|m| m.sigma() * m.plant.d.area),
    ),
    // Inputs, held constant over each communication step.
    Var::new(
        VarMeta::real(10, "current", "Wire current command; clipped to [0, i_max] inside the plant").input(0.0).unit("A"),
        real_rw!(current),
    ),
    Var::new(
        VarMeta::real(11, "load_mass", "Added fingertip mass (0, 0.05 or 0.15 kg in the experiments)")
            .input(0.0)
            .units("kg", "g")
            .range(0.0, 10.0),
        real_rw!(load_mass),
    ),
    Var::new(
        VarMeta::real(12, "slack", "Coupling slack command; positive relaxes the wire (smoothed with tau_delta)")
            .input(0.0)
            .units("rad", "deg")
            .range(-1.0, 1.0),
        real_rw!(slack),
    ),
    Var::new(
        VarMeta::real(13, "tau_ext", "External joint torque, flexion positive (a contact: connect the object's tau_i)")
            .input(0.0)
            .units("N.m", "mN.m")
            .range(-10.0, 10.0),
        real_rw!(tau_ext),
    ),
    // Parameters (MODEL_SPEC §2), each with its provenance tag.
    Var::new(p(100, "d", "Wire diameter [paper] 0.1 mm Flexinol", 1.0e-4, "m"), real_rw!(plant.p.d)),
    Var::new(p(101, "L0", "Wire length [paper]", 0.340, "m"), real_rw!(plant.p.l0)),
    Var::new(p(102, "Rc", "Wire resistance per length [paper]", 126.0, "Ohm/m"), real_rw!(plant.p.rc)),
    Var::new(p(103, "rho", "NiTi density [lit] Flexinol", 6450.0, "kg/m3"), real_rw!(plant.p.rho)),
    Var::new(p(104, "i_max", "Current driver limit; the input is clipped to [0, i_max] [paper]", 0.4, "A"), real_rw!(plant.p.i_max)),
    Var::new(
        p(105, "cp", "Specific heat [lit] Flexinol 0.2 cal/(g.K); the paper's 109.57 is not used (MODEL_SPEC 2.2)", 837.0, "J/(kg.K)"),
        real_rw!(plant.p.cp),
    ),
    Var::new(
        p(106, "h", "Convection coefficient [lit] Elahinia; the paper's 16.45 is not used (MODEL_SPEC 2.2)", 150.0, "W/(m2.K)"),
        real_rw!(plant.p.h),
    ),
    Var::new(pk(107, "Ta", "Ambient temperature [paper] 24 degC", 24.0), real_rw!(plant.p.ta)),
    Var::new(pk(108, "Ms", "Martensite start temperature [paper] 62.26 degC", 62.26), real_rw!(plant.p.ms)),
    Var::new(pk(109, "Mf", "Martensite finish temperature [paper] 35.86 degC", 35.86), real_rw!(plant.p.mf)),
    Var::new(pk(110, "As", "Austenite start temperature [paper] 72.58 degC", 72.58), real_rw!(plant.p.a_s)),
    Var::new(pk(111, "Af", "Austenite finish temperature [paper] 90 degC", 90.0), real_rw!(plant.p.af)),
    Var::new(
        VarMeta::real(112, "CA", "Stress influence coefficient, austenite [lit] Elahinia 10.3 MPa/K").parameter(10.3e6).units("Pa/K", "MPa/K"),
        real_rw!(plant.p.ca),
    ),
    Var::new(
        VarMeta::real(113, "CM", "Stress influence coefficient, martensite [lit] Elahinia 10.3 MPa/K").parameter(10.3e6).units("Pa/K", "MPa/K"),
        real_rw!(plant.p.cm),
    ),
    Var::new(
        VarMeta::real(114, "E", "Young's modulus [paper] 51.5 GPa").parameter(51.5e9).units("Pa", "GPa"),
        real_rw!(plant.p.e),
    ),
    Var::new(
        VarMeta::real(115, "Omega", "Phase transformation coefficient [paper] -2.06 GPa; -Omega/E = 4 % recoverable strain")
            .parameter(-2.06e9)
            .units("Pa", "GPa"),
        real_rw!(plant.p.omega),
    ),
    Var::new(
        VarMeta::real(116, "Theta", "Thermoelastic coefficient [paper*] printed 0.055 without unit, read as MPa/K")
            .parameter(0.055e6)
            .units("Pa/K", "MPa/K"),
        real_rw!(plant.p.theta_t),
    ),
    Var::new(p(117, "r", "Wire pulley radius (the paper's output force arm) [chosen]", 0.015, "m"), real_rw!(plant.p.r)),
    Var::new(p(118, "r_l", "Return-spring lever arm [chosen]", 0.010, "m"), real_rw!(plant.p.r_l)),
    Var::new(p(119, "F_l0", "Return-spring preload at theta = 0 [chosen]", 0.90, "N"), real_rw!(plant.p.f_l0)),
    Var::new(p(120, "k_s", "Return-spring stiffness [chosen]", 200.0, "N/m"), real_rw!(plant.p.k_s)),
    Var::new(p(121, "J0", "Finger and pulley inertia [chosen]", 4.0e-5, "kg.m2"), real_rw!(plant.p.j0)),
    Var::new(
        p(122, "c", "Damping [paper*] 128 N.s/m read as a tendon damper: c_theta = c*r^2", 128.0, "N.s/m"),
        real_rw!(plant.p.c),
    ),
    Var::new(p(123, "L_m", "Effective lever arm of the added fingertip mass [chosen]", 0.015, "m"), real_rw!(plant.p.l_m)),
    Var::new(p(124, "g", "Gravitational acceleration", 9.81, "m/s2"), real_rw!(plant.p.g)),
    Var::new(
        VarMeta::real(125, "tau_delta", "Lag of the coupling-offset input [chosen]").parameter(0.020).units("s", "ms"),
        real_rw!(plant.p.tau_delta),
    ),
    Var::new(
        VarMeta::real(126, "theta0", "Initial / pre-tension angle [paper] 0 deg (5 deg in Exp. d)").parameter(0.0).units("rad", "deg"),
        real_rw!(plant.p.theta0),
    ),
    Var::new(
        VarMeta::integer(127, "n_sub", "RK4 substeps per 5 ms of communication step [chosen] (MODEL_SPEC 3.10)")
            .parameter(5.0)
            .range(1.0, 10000.0),
        fmi2::int_rw!(plant.p.n_sub),
    ),
    // Calculated parameters.
    Var::new(
        VarMeta::real(200, "sigma_ref", "Wire preload F_l0*r_l/(A*r) that makes theta = 0 the rest equilibrium")
            .calculated_parameter()
            .units("Pa", "MPa"),
        real_ro!(|m| m.plant.d.sigma_ref),
    ),
    Var::new(
        VarMeta::real(201, "delta_pre", "Pre-tension coupling offset that makes theta0 the rest angle (MODEL_SPEC 3.4)")
            .calculated_parameter()
            .units("rad", "deg"),
        real_ro!(|m| m.plant.d.delta_pre),
    ),
    // Local diagnostics.
    Var::new(
        VarMeta::real(300, "delta", "Effective coupling offset (state)").local().units("rad", "deg"),
        real_ro!(|m| m.plant.x[4]),
    ),
    Var::new(
        VarMeta::real(301, "R_MA", "Heating-branch memory (may exceed 1)").local(),
        real_ro!(|m| m.plant.r_ma),
    ),
    Var::new(
        VarMeta::real(302, "R_AM", "Cooling-branch memory (may be negative)").local(),
        real_ro!(|m| m.plant.r_am),
    ),
    Var::new(
        VarMeta::integer(303, "branch", "Phase branch at the current state and inputs: 1 heating, -1 cooling, 0 frozen").local(),
        Access::Integer(|m| m.mode().code(), None),
    ),
    Var::new(
        VarMeta::real(304, "sigma_trial", "Trial stress of the Tanaka law before the no-compression limit")
            .local()
            .units("Pa", "MPa"),
        real_ro!(|m| m.plant.sigma_trial(&m.plant.x)),
    ),
    Var::new(
        VarMeta::real(305, "heat_power", "Joule heating i^2*Rc*L0 of the whole wire at the held current").local().unit("W"),
        real_ro!(|m| {
            let i = physics::clip(m.current, 0.0, m.plant.p.i_max);
            i * i * m.plant.p.rc * m.plant.p.l0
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

    fn variables() -> &'static [Var<Self>] {
        VARIABLES
    }

    fn validate(&self) -> Result<(), String> {
        self.plant.p.validate()
    }

    fn warning(&self) -> Option<String> {
        (self.plant.p.n_sub < 2).then(|| {
            format!(
                "n_sub = {}: below the hard minimum 2 of MODEL_SPEC 3.10; one RK4 step per 5 ms exceeds the \
                 stability limit of the -720 1/s damper mode and diverges",
                self.plant.p.n_sub
            )
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.plant.reset_state();
        self.last_mode = self.mode().code();
        self.last_taut = self.plant.sigma_trial(&self.plant.x) > 0.0;
        if self.plant.x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("the initial state is not finite".into())
        }
    }

    fn check_step_size(&self, h: f64) -> Result<(), String> {
        if h > 3600.0 {
            return Err(
                "steps longer than 3600 s are refused (they would take minutes of substeps)".into(),
            );
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, events: &mut Events) -> Result<(), &'static str> {
        let n = self.plant.substeps(h);
        let hs = h / n as f64;
        let u = self
            .plant
            .held(self.current, self.load_mass, self.slack, self.tau_ext);
        for j in 0..n {
            let e = self.plant.substep(&u, hs);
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

    /// The hidden state: parameters and inputs travel from the variable table.
    fn visit_state(&mut self, v: &mut dyn StateVisitor) {
        v.reals(&mut self.plant.x);
        v.real(&mut self.plant.r_ma);
        v.real(&mut self.plant.r_am);
        v.int(&mut self.last_mode);
        v.boolean(&mut self.last_taut);
    }

    fn restored(&mut self, initialized: bool) -> Result<(), String> {
        if initialized {
            self.plant.p.validate()?;
        }
        self.plant.d = self.plant.p.derive();
        let finite = self
            .plant
            .x
            .iter()
            .chain([&self.plant.r_ma, &self.plant.r_am])
            .all(|v| v.is_finite());
        if !(finite && (0.0..=1.0).contains(&self.plant.x[3])) {
            return Err("a state or memory value is non-finite or out of range".into());
        }
        Ok(())
    }
}

fmi2::export_fmu!(SmaFingerPlant);
