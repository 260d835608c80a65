//! The SMA wire (Flexinol NiTi): Joule heating and convection, the hysteretic phase model
//! with its branch memories (enhanced cosine model of Elahinia & Ahmadian with the
//! continuity rule for reversals inside a band), and the Tanaka law with slack. Both the
//! finger plant and the wire actuator integrate their states with these functions, so
//! the wire's physics exists once.
//!
//! Units: SI, temperatures in kelvin (only differences enter the equations), stresses in
//! Pa. The operations and their order are those the plant has always performed, so the
//! plant's results keep their bits.

use std::f64::consts::PI;

use crate::{math, ZERO_CELSIUS};

/// The wire's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WireParams {
    pub d: f64,
    pub l0: f64,
    pub rc: f64,
    pub rho: f64,
    pub i_max: f64,
    pub cp: f64,
    pub h: f64,
    pub ta: f64,
    pub ms: f64,
    pub mf: f64,
    pub a_s: f64,
    pub af: f64,
    pub ca: f64,
    pub cm: f64,
    pub e: f64,
    pub omega: f64,
    pub theta_t: f64,
    /// Temperature above which the FMU warns and raises `over_temperature` (no effect on
    /// the physics).
    pub t_limit: f64,
    /// Stress above which the FMU warns and raises `over_stress` (no effect on the physics).
    pub sigma_limit: f64,
}

/// Defaults of the wire's table (`wire_variables!`) that another model reuses: the
/// controller's thermal guard protects this wire with its heat balance.
pub mod defaults {
    /// Diameter, m [paper] 0.1 mm Flexinol.
    pub const D: f64 = 1.0e-4;
    /// Density, kg/m³ [lit].
    pub const RHO: f64 = 6450.0;
    /// Resistance per length, Ω/m [paper].
    pub const RC: f64 = 126.0;
    /// Specific heat, J/(kg·K) [lit].
    pub const CP: f64 = 837.0;
    /// Convection coefficient, W/(m²·K) [lit].
    pub const H: f64 = 150.0;
    /// Ambient temperature, degC [paper].
    pub const TA_C: f64 = 24.0;
}

/// Cross-section π d²/4 of a wire of diameter d (`WireParams::derive`, the one expression).
pub const fn cross_section(d: f64) -> f64 {
    PI * d * d / 4.0
}

/// Surface per length π d.
pub const fn surface_per_length(d: f64) -> f64 {
    PI * d
}

/// T_limit's default [chosen]: well above Af, where Flexinol's datasheet warns of
/// degradation of the shape memory.
pub const T_LIMIT_C: f64 = 150.0;

/// sigma_limit's default [chosen]: above this finger's peaks (520 MPa in the open-loop
/// check, 352 MPa in Exp. e) and far below the wire's tensile strength.
pub const SIGMA_LIMIT: f64 = 600e6;

impl WireParams {
    /// Every field NaN: what a variable table applies its start values to (the wire's
    /// values are written once, in `wire_variables!` below; the plant's and the actuator's
    /// `Default` come from their tables). A field a table missed stays NaN and fails
    /// `validate`.
    pub const UNSET: WireParams = WireParams {
        d: f64::NAN,
        l0: f64::NAN,
        rc: f64::NAN,
        rho: f64::NAN,
        i_max: f64::NAN,
        cp: f64::NAN,
        h: f64::NAN,
        ta: f64::NAN,
        ms: f64::NAN,
        mf: f64::NAN,
        a_s: f64::NAN,
        af: f64::NAN,
        ca: f64::NAN,
        cm: f64::NAN,
        e: f64::NAN,
        omega: f64::NAN,
        theta_t: f64::NAN,
        t_limit: f64::NAN,
        sigma_limit: f64::NAN,
    };
}

/// Quantities derived from the parameters once (the same operations, so the same bits,
/// as evaluating them inside every right-hand side).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WireDerived {
    /// Cross-section π d²/4.
    pub area: f64,
    /// Mass per length ρ A.
    pub mass: f64,
    /// Surface per length π d.
    pub surface: f64,
    pub a_a: f64,
    pub a_m: f64,
    pub m_cp: f64,
    pub h_ac: f64,
    pub xi_t_a: f64,
    pub e_ca: f64,
    pub xi_t_m: f64,
    pub e_cm: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Heating,
    Cooling,
    Frozen,
}

impl Mode {
    pub fn code(self) -> i32 {
        match self {
            Mode::Heating => 1,
            Mode::Cooling => -1,
            Mode::Frozen => 0,
        }
    }
}

/// Stress, tautness and branch of one evaluation.
#[derive(Clone, Copy, Debug)]
pub struct Eval {
    pub sigma_trial: f64,
    pub sigma: f64,
    pub taut: bool,
    pub mode: Mode,
}

/// The branch memories: R_MA of the heating branch, R_AM of the cooling branch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Memories {
    pub r_ma: f64,
    pub r_am: f64,
}

/// The excursions a user is warned about, once each when it begins (docs/model-reference.md
/// §1.10): the current input clipped below 0 or above i_max, and the wire above T_limit.
/// Only the clipping needs a memory (of the last step's input); being above T_limit is a
/// function of the state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Watch {
    /// -1 while the current input is below 0, 1 while above i_max, 0 otherwise.
    pub clip: i32,
}

impl Watch {
    /// The warning to give for this step's current input `cmd`, if an excursion begins.
    #[inline]
    pub fn current(&mut self, cmd: f64, i_max: f64) -> Option<&'static str> {
        let c = if cmd < 0.0 {
            -1
        } else if cmd > i_max {
            1
        } else {
            0
        };
        let begins = c != 0 && c != self.clip;
        self.clip = c;
        match (begins, c) {
            (true, -1) => Some("current input negative, clipped to 0 (current, A)"),
            (true, _) => Some("current input above i_max, clipped to i_max (current, A)"),
            _ => None,
        }
    }

    /// Whether the wire crossed T_limit upwards between two temperatures.
    #[inline(always)]
    pub fn overheats(before: f64, after: f64, t_limit: f64) -> bool {
        after > t_limit && before <= t_limit
    }
}

/// The over-temperature warning; its value is the temperature in degC.
pub const OVER_TEMPERATURE: &str = "wire temperature above T_limit (T_wire, degC)";
/// The over-stress warning; its value is the stress in MPa.
pub const OVER_STRESS: &str = "wire stress above sigma_limit (sigma, MPa)";

/// A wire that starts above sigma_limit (a low limit, or a tendon that starts stretched):
/// the excursion has not begun inside a step, so it is said at fmi2ExitInitializationMode.
pub fn stress_at_start(sigma: f64, sigma_limit: f64) -> Option<String> {
    (sigma > sigma_limit).then(|| {
        format!(
            "the wire starts above sigma_limit: sigma = {} MPa > sigma_limit = {} MPa (over_stress is true)",
            sigma / 1e6,
            sigma_limit / 1e6
        )
    })
}

impl WireParams {
    pub fn derive(&self) -> WireDerived {
        let area = cross_section(self.d);
        let mass = self.rho * area;
        let surface = surface_per_length(self.d);
        WireDerived {
            area,
            mass,
            surface,
            a_a: PI / (self.af - self.a_s),
            a_m: PI / (self.ms - self.mf),
            m_cp: mass * self.cp,
            h_ac: self.h * surface,
            xi_t_a: 1.0 - self.theta_t / self.ca,
            e_ca: self.e / self.ca,
            xi_t_m: 1.0 - self.theta_t / self.cm,
            e_cm: self.e / self.cm,
        }
    }

    /// The wire's validity rules, with messages that name the parameter, its value and
    /// the rule.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("d", self.d),
            ("L0", self.l0),
            ("Rc", self.rc),
            ("rho", self.rho),
            ("cp", self.cp),
            ("h", self.h),
            ("CA", self.ca),
            ("CM", self.cm),
            ("E", self.e),
            ("i_max", self.i_max),
        ];
        let all = positive.iter().copied().chain([
            ("Ta", self.ta),
            ("Ms", self.ms),
            ("Mf", self.mf),
            ("As", self.a_s),
            ("Af", self.af),
            ("Omega", self.omega),
            ("Theta", self.theta_t),
            ("T_limit", self.t_limit),
            ("sigma_limit", self.sigma_limit),
        ]);
        for (n, v) in all {
            if !v.is_finite() {
                return Err(format!("{n} = {v}: every parameter must be finite"));
            }
        }
        for (n, v) in positive {
            if v <= 0.0 {
                return Err(format!("{n} = {v}: must be > 0"));
            }
        }
        let c = |t: f64| t - ZERO_CELSIUS;
        if self.af <= self.a_s {
            return Err(format!(
                "Af = {} degC <= As = {} degC: Af must exceed As",
                c(self.af),
                c(self.a_s)
            ));
        }
        if self.ms <= self.mf {
            return Err(format!(
                "Ms = {} degC <= Mf = {} degC: Ms must exceed Mf",
                c(self.ms),
                c(self.mf)
            ));
        }
        if self.a_s < self.mf {
            return Err(format!(
                "As = {} degC < Mf = {} degC: the bands would be inverted",
                c(self.a_s),
                c(self.mf)
            ));
        }
        if self.ta >= self.mf {
            return Err(format!(
                "Ta = {} degC >= Mf = {} degC: the rest state would not be fully martensitic",
                c(self.ta),
                c(self.mf)
            ));
        }
        if self.t_limit <= self.ta {
            return Err(format!(
                "T_limit = {} degC <= Ta = {} degC: the limit must lie above the ambient temperature",
                c(self.t_limit),
                c(self.ta)
            ));
        }
        if self.sigma_limit < 1e6 {
            return Err(format!(
                "sigma_limit = {} Pa: must be >= 1 MPa (the limit is in Pa: MPa entered as Pa?)",
                self.sigma_limit
            ));
        }
        if self.omega >= 0.0 {
            return Err(format!(
                "Omega = {} Pa: must be < 0 (austenite formation must contract the wire)",
                self.omega
            ));
        }
        if self.d >= 1e-2 {
            return Err(format!(
                "d = {} m: must be < 1e-2 m (millimetres entered as metres?)",
                self.d
            ));
        }
        if self.l0 >= 10.0 {
            return Err(format!(
                "L0 = {} m: must be < 10 m (millimetres entered as metres?)",
                self.l0
            ));
        }
        let strain = -self.omega / self.e;
        if !(strain > 0.005 && strain < 0.1) {
            return Err(format!(
                "-Omega/E = {strain} (Omega = {} Pa, E = {} Pa): the maximum recoverable strain must lie in (0.005, 0.1)",
                self.omega, self.e
            ));
        }
        Ok(())
    }
}

/// The wire: its parameters and what is derived from them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wire {
    pub p: WireParams,
    pub d: WireDerived,
}

impl Wire {
    pub fn new(p: WireParams) -> Self {
        Wire { p, d: p.derive() }
    }

    /// The heat balance: Ṫ = (i² Rc − h Ac (T − Ta)) / (m cp).
    #[inline(always)]
    pub fn t_dot(&self, temp: f64, i: f64) -> f64 {
        let p = &self.p;
        (i * i * p.rc - self.d.h_ac * (temp - p.ta)) / self.d.m_cp
    }

    /// The Tanaka law in total form: σ_trial = σ_ref − elastic + Ω (R − 1) + Θ (T − Ta),
    /// where `elastic` is the elastic stress drop E·(shortening)/L0 of the caller's
    /// geometry.
    #[inline(always)]
    pub fn sigma_trial(&self, sigma_ref: f64, elastic: f64, r: f64, temp: f64) -> f64 {
        let p = &self.p;
        sigma_ref - elastic + p.omega * (r - 1.0) + p.theta_t * (temp - p.ta)
    }

    /// σ, taut and the explicit driving rates ξA, ξM with the branch they select, from
    /// σ_trial, Ṫ and the strain rate ε̇.
    #[inline(always)]
    pub fn drive(&self, sigma_trial: f64, t_dot: f64, eps_dot: f64) -> (Eval, f64, f64) {
        let taut = sigma_trial > 0.0;
        let sigma = sigma_trial.max(0.0);
        let (xi_a, xi_m) = if taut {
            (
                self.d.xi_t_a * t_dot - self.d.e_ca * eps_dot,
                self.d.xi_t_m * t_dot - self.d.e_cm * eps_dot,
            )
        } else {
            (t_dot, t_dot)
        };
        let mode = if xi_a > 0.0 {
            Mode::Heating
        } else if xi_m < 0.0 {
            Mode::Cooling
        } else {
            Mode::Frozen
        };
        (
            Eval {
                sigma_trial,
                sigma,
                taut,
                mode,
            },
            xi_a,
            xi_m,
        )
    }

    /// Ṙ on the active branch with the memories frozen (zero outside the band).
    #[inline(always)]
    pub fn r_dot(&self, temp: f64, ev: &Eval, xi_a: f64, xi_m: f64, mem: &Memories) -> f64 {
        let p = &self.p;
        let dv = &self.d;
        let abs_omega = p.omega.abs();
        if ev.mode == Mode::Heating {
            let xa = dv.a_a * (temp - p.a_s - ev.sigma / p.ca);
            if xa > 0.0 && xa < PI {
                let ga = (mem.r_ma / 2.0) * dv.a_a * math::sin(xa);
                if ev.taut {
                    -ga * xi_a / (1.0 + ga * abs_omega / p.ca)
                } else {
                    -ga * xi_a
                }
            } else {
                0.0
            }
        } else if ev.mode == Mode::Cooling {
            let xm = dv.a_m * (temp - p.mf - ev.sigma / p.cm);
            if xm > 0.0 && xm < PI {
                let gm = ((1.0 - mem.r_am) / 2.0) * dv.a_m * math::sin(xm);
                if ev.taut {
                    -gm * xi_m / (1.0 + gm * abs_omega / p.cm)
                } else {
                    -gm * xi_m
                }
            } else {
                0.0
            }
        } else {
            0.0
        }
    }

    /// Ṙ of `r_dot` and its gradient over N knowns, from the gradients of T, σ and the
    /// driving rates (the branch, tautness and memories as they stand).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn r_dot_partial<const N: usize>(
        &self,
        temp: f64,
        ev: &Eval,
        xi_a: f64,
        xi_m: f64,
        mem: &Memories,
        d_temp: &[f64; N],
        d_sigma: &[f64; N],
        d_xi_a: &[f64; N],
        d_xi_m: &[f64; N],
    ) -> (f64, [f64; N]) {
        let p = &self.p;
        let dv = &self.d;
        let abs_omega = p.omega.abs();
        let mut g = [0.0; N];
        // (band slope a, band start, C, amplitude, driving rate and its gradient)
        let (a, start, c, amp, xi, d_xi) = match ev.mode {
            Mode::Heating => (dv.a_a, p.a_s, p.ca, mem.r_ma / 2.0, xi_a, d_xi_a),
            Mode::Cooling => (dv.a_m, p.mf, p.cm, (1.0 - mem.r_am) / 2.0, xi_m, d_xi_m),
            Mode::Frozen => return (0.0, g),
        };
        let x = a * (temp - start - ev.sigma / c);
        if !(x > 0.0 && x < PI) {
            return (0.0, g);
        }
        let (sx, cx) = math::sin_cos(x);
        let gain = amp * a * sx;
        let d_gain = amp * a * cx * a;
        if ev.taut {
            let den = 1.0 + gain * abs_omega / c;
            for j in 0..N {
                let dx = d_temp[j] - d_sigma[j] / c;
                g[j] = -(d_gain * dx) * xi / (den * den) - gain * d_xi[j] / den;
            }
            (-gain * xi / den, g)
        } else {
            for j in 0..N {
                let dx = d_temp[j] - d_sigma[j] / c;
                g[j] = -(d_gain * dx) * xi - gain * d_xi[j];
            }
            (-gain * xi, g)
        }
    }

    /// The heating memory through (T, σ, R): the continuity rule.
    #[inline(always)]
    pub fn heating_memory(&self, temp: f64, sigma: f64, r: f64) -> f64 {
        let xa = self.d.a_a * (temp - self.p.a_s - sigma / self.p.ca);
        if xa > 0.0 && xa < PI {
            let den = 1.0 + math::cos(xa);
            if den < 1e-12 {
                r
            } else {
                2.0 * r / den
            }
        } else {
            r
        }
    }

    /// The cooling memory through (T, σ, R): the continuity rule.
    #[inline(always)]
    pub fn cooling_memory(&self, temp: f64, sigma: f64, r: f64) -> f64 {
        let xm = self.d.a_m * (temp - self.p.mf - sigma / self.p.cm);
        if xm > 0.0 && xm < PI {
            let den = 1.0 - math::cos(xm);
            // the band edge, where the rule divides by zero (an importer's step can land
            // on it; the heating memory has the same guard)
            if den < 1e-12 {
                r
            } else {
                (2.0 * r - 1.0 - math::cos(xm)) / den
            }
        } else {
            r
        }
    }

    /// After a substep: recompute the memory of every branch that is not active.
    #[inline(always)]
    pub fn update_memories(&self, ev: &Eval, temp: f64, r: f64, mem: &mut Memories) {
        if ev.mode != Mode::Heating {
            mem.r_ma = self.heating_memory(temp, ev.sigma, r);
        }
        if ev.mode != Mode::Cooling {
            mem.r_am = self.cooling_memory(temp, ev.sigma, r);
        }
    }

    /// Both memories through a state (at rest: R_MA = R_AM = R).
    pub fn memories(&self, temp: f64, sigma: f64, r: f64) -> Memories {
        Memories {
            r_ma: self.heating_memory(temp, sigma, r),
            r_am: self.cooling_memory(temp, sigma, r),
        }
    }
}

/// Model Exchange (docs/model-reference.md §11.1): the dead bands of the event indicators,
/// each on the side of the last event, so that a state resting at a switch (ξA = 0 at rest)
/// raises no event and no event is reported twice. 1e-3 Pa of stress is about 1e-11 s of a
/// slack switch.
pub const BAND_SIGMA: f64 = 1e-3;
pub const BAND_T: f64 = 1e-6;
pub const BAND_XI: f64 = 1e-6;

/// The flags of a wire model that Model Exchange changes only in event mode (the CS step at
/// its end): the branch logged last, `taut`, `over_temperature`, and the side of the direct
/// branch indicator.
pub struct MeFlags<'a> {
    pub mode: &'a mut i32,
    pub taut: &'a mut bool,
    pub hot: &'a mut bool,
    pub xi_up: &'a mut bool,
    pub stressed: &'a mut bool,
}

/// The flags the event indicators sit beside (each indicator's dead band lies on the side
/// of the last event): `taut`, `over_temperature`, the side of ξA, `over_stress`.
#[derive(Clone, Copy, Debug)]
pub struct Sides {
    pub taut: bool,
    pub hot: bool,
    pub xi_up: bool,
    pub stressed: bool,
}

pub fn branch_text(m: Mode) -> &'static str {
    match m {
        Mode::Heating => "phase branch -> heating (R)",
        Mode::Cooling => "phase branch -> cooling (R)",
        Mode::Frozen => "phase branch -> frozen (R)",
    }
}

pub fn taut_text(taut: bool) -> &'static str {
    if taut {
        "wire taut again (sigma_trial, Pa)"
    } else {
        "wire went slack (sigma_trial, Pa)"
    }
}

impl Wire {
    /// The four event indicators: the slack switch σ_trial, T − T_limit, ξA where CA ≠ CM
    /// (the direct heating/cooling change; the constant 1 where CA = CM, since there
    /// ξA ≡ ξM and Ṙ stays continuous through every branch change), and σ − sigma_limit.
    pub fn event_indicators(&self, ev: &Eval, xi_a: f64, temp: f64, f: Sides, z: &mut [f64]) {
        let side = |on: bool, band: f64| if on { band } else { -band };
        z[0] = ev.sigma_trial + side(f.taut, BAND_SIGMA);
        z[1] = temp - self.p.t_limit + side(f.hot, BAND_T);
        z[2] = if self.p.ca != self.p.cm {
            xi_a + side(f.xi_up, BAND_XI)
        } else {
            1.0
        };
        z[3] = ev.sigma - self.p.sigma_limit + side(f.stressed, BAND_SIGMA);
    }

    /// Model Exchange's discrete update at a state (T, R) with its evaluation `ev`: the
    /// memories of the inactive branches re-anchored (as after every CS substep), a branch
    /// change logged; at an event also the flags `taut`, `over_temperature` and
    /// `over_stress` and the direct-branch indicator's side. `log(what, value, warning)` for each change.
    #[allow(clippy::too_many_arguments)]
    pub fn me_update(
        &self,
        ev: &Eval,
        xi_a: f64,
        temp: f64,
        r: f64,
        mem: &mut Memories,
        f: MeFlags,
        at_event: bool,
        mut log: impl FnMut(&'static str, f64, bool),
    ) {
        self.update_memories(ev, temp, r, mem);
        let code = ev.mode.code();
        if code != *f.mode {
            // A direct heating <-> cooling change (located by the third indicator where the
            // bands overlap): the branch entered passes through the state where it was
            // entered (§3.8's continuity rule), not through the state of the update before,
            // which lies a whole importer step back while R was still moving on the other
            // branch. CS gets the same limit from its substeps. A change from FROZEN keeps
            // the rule (its memory is one step old, as Ṙ starts from zero there).
            if code * *f.mode == -1 {
                match ev.mode {
                    Mode::Heating => mem.r_ma = self.heating_memory(temp, ev.sigma, r),
                    Mode::Cooling => mem.r_am = self.cooling_memory(temp, ev.sigma, r),
                    Mode::Frozen => {}
                }
            }
            log(branch_text(ev.mode), r, false);
            *f.mode = code;
        }
        if !at_event {
            return;
        }
        if ev.taut != *f.taut {
            log(taut_text(ev.taut), ev.sigma_trial, false);
            *f.taut = ev.taut;
        }
        let hot = temp > self.p.t_limit;
        if hot != *f.hot {
            let c = temp - ZERO_CELSIUS;
            if hot {
                log(OVER_TEMPERATURE, c, true);
            } else {
                log(
                    "wire temperature back below T_limit (T_wire, degC)",
                    c,
                    false,
                );
            }
            *f.hot = hot;
        }
        let stressed = ev.sigma > self.p.sigma_limit;
        if stressed != *f.stressed {
            let mpa = ev.sigma / 1e6;
            if stressed {
                log(OVER_STRESS, mpa, true);
            } else {
                log(
                    "wire stress back below sigma_limit (sigma, MPa)",
                    mpa,
                    false,
                );
            }
            *f.stressed = stressed;
        }
        *f.xi_up = xi_a > 0.0;
    }
}

/// A fixed xorshift generator for the models' sample states (the same on every build).
pub struct Xorshift(pub u64);

impl Xorshift {
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// clip(x, lo, hi) = min(max(x, lo), hi). Unlike f64::clamp it cannot panic when a
/// not-yet-validated parameter set has lo > hi.
#[inline]
pub fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// The most RK4 substeps one call may run (about a second of this machine's time): a host
/// must never hang in one fmi2DoStep. 3600 s at the default n_sub = 5 is 3.6e6 substeps.
pub const MAX_SUBSTEPS_PER_CALL: u64 = 10_000_000;

/// The longest communication step the wire models take, and the bound on the substeps
/// (h / 5 ms · n_sub) that one step may need.
pub fn check_step_size(h: f64, n_sub: i32) -> Result<(), String> {
    if h > 3600.0 {
        return Err(
            "steps longer than 3600 s are refused (they would take minutes of substeps)".into(),
        );
    }
    let n = substeps(h, n_sub);
    if n > MAX_SUBSTEPS_PER_CALL {
        return Err(format!(
            "the step needs {n} RK4 substeps (h / 5 ms · n_sub = {n_sub}), more than the \
             {MAX_SUBSTEPS_PER_CALL} one call may run: take shorter steps or a smaller n_sub"
        ));
    }
    Ok(())
}

/// Substeps for a communication step h: n_sub per TS, rounded up, so the substep never
/// exceeds TS / n_sub (1 ms by default) whatever h is.
pub fn substeps(h: f64, n_sub: i32) -> u64 {
    let per = h / crate::TS;
    let whole = per.round();
    let m = if (per - whole).abs() <= 1e-9 * per.max(1.0) {
        whole
    } else {
        per.ceil()
    };
    (m.max(1.0) as u64) * n_sub as u64
}

/// A state decaying to rest underflows into the subnormal range, where x86 arithmetic is
/// ~50× slower; values below f64::MIN_POSITIVE are set to zero, no normal number changes.
#[inline]
pub fn flush_subnormals(x: &mut [f64]) {
    for v in x {
        if v.abs() < f64::MIN_POSITIVE {
            *v = 0.0;
        }
    }
}

/// The wire's parameters as FMI variable-table rows, for every model with a wire: one
/// metadata list (names, value references 100–116, 140 and 141, defaults, units, provenance) with the
/// accessors at `$path` (the model's `WireParams` field). Expands to an array of
/// `fmi2::Var`; the calling crate depends on `fmi2`.
#[macro_export]
macro_rules! wire_variables {
    ($($path:tt)+) => {{
        use ::fmi2::md::VarMeta;
        use ::fmi2::{real_rw, Var};
        const fn p(vr: u32, name: &'static str, desc: &'static str, start: f64, unit: &'static str) -> VarMeta {
            VarMeta::real(vr, name, desc).parameter(start).unit(unit)
        }
        const fn pk(vr: u32, name: &'static str, desc: &'static str, start_c: f64) -> VarMeta {
            VarMeta::real(vr, name, desc)
                .parameter(start_c + $crate::ZERO_CELSIUS)
                .min(::fmi2::md::units::T_MIN_K)
                .units("K", "degC")
        }
        [
            Var::new(p(100, "d", "Wire diameter [paper] 0.1 mm Flexinol", $crate::wire::defaults::D, "m"), real_rw!($($path)+.d)),
            Var::new(p(101, "L0", "Wire length [paper]", 0.340, "m"), real_rw!($($path)+.l0)),
            Var::new(p(102, "Rc", "Wire resistance per length [paper]", $crate::wire::defaults::RC, "Ohm/m"), real_rw!($($path)+.rc)),
            Var::new(p(103, "rho", "NiTi density [lit] Flexinol", $crate::wire::defaults::RHO, "kg/m3"), real_rw!($($path)+.rho)),
            Var::new(
                p(104, "i_max", "Current driver limit; the current input is clipped to [0, i_max] [paper]", 0.4, "A"),
                real_rw!($($path)+.i_max),
            ),
            Var::new(
                p(105, "cp", "Specific heat [lit] Flexinol 0.2 cal/(g.K); the paper's 109.57 is not used (docs/model-reference.md)", $crate::wire::defaults::CP, "J/(kg.K)"),
                real_rw!($($path)+.cp),
            ),
            Var::new(
                p(106, "h", "Convection coefficient [lit] Elahinia; the paper's 16.45 is not used (docs/model-reference.md)", $crate::wire::defaults::H, "W/(m2.K)"),
                real_rw!($($path)+.h),
            ),
            Var::new(pk(107, "Ta", "Ambient temperature [paper] 24 degC", $crate::wire::defaults::TA_C), real_rw!($($path)+.ta)),
            Var::new(pk(108, "Ms", "Martensite start temperature [paper] 62.26 degC", 62.26), real_rw!($($path)+.ms)),
            Var::new(pk(109, "Mf", "Martensite finish temperature [paper] 35.86 degC", 35.86), real_rw!($($path)+.mf)),
            Var::new(pk(110, "As", "Austenite start temperature [paper] 72.58 degC", 72.58), real_rw!($($path)+.a_s)),
            Var::new(pk(111, "Af", "Austenite finish temperature [paper] 90 degC", 90.0), real_rw!($($path)+.af)),
            Var::new(
                VarMeta::real(112, "CA", "Stress influence coefficient, austenite [lit] Elahinia 10.3 MPa/K")
                    .parameter(10.3e6)
                    .units("Pa/K", "MPa/K"),
                real_rw!($($path)+.ca),
            ),
            Var::new(
                VarMeta::real(113, "CM", "Stress influence coefficient, martensite [lit] Elahinia 10.3 MPa/K")
                    .parameter(10.3e6)
                    .units("Pa/K", "MPa/K"),
                real_rw!($($path)+.cm),
            ),
            Var::new(
                VarMeta::real(114, "E", "Young's modulus [paper] 51.5 GPa").parameter(51.5e9).units("Pa", "GPa"),
                real_rw!($($path)+.e),
            ),
            Var::new(
                VarMeta::real(115, "Omega", "Phase transformation coefficient [paper] -2.06 GPa; -Omega/E = 4 % recoverable strain")
                    .parameter(-2.06e9)
                    .units("Pa", "GPa"),
                real_rw!($($path)+.omega),
            ),
            Var::new(
                VarMeta::real(116, "Theta", "Thermoelastic coefficient [paper*] printed 0.055 without unit, read as MPa/K")
                    .parameter(0.055e6)
                    .units("Pa/K", "MPa/K"),
                real_rw!($($path)+.theta_t),
            ),
            Var::new(
                pk(140, "T_limit", "Temperature above which the FMU warns and over_temperature is true [chosen] 150 degC, \
                    where Flexinol's datasheet warns of degradation; no effect on the physics", $crate::wire::T_LIMIT_C),
                real_rw!($($path)+.t_limit),
            ),
            Var::new(
                VarMeta::real(141, "sigma_limit", "Stress above which the FMU warns and over_stress is true [chosen] 600 MPa, \
                    above this finger's peaks and far below the wire's tensile strength; no effect on the physics")
                    .parameter($crate::wire::SIGMA_LIMIT)
                    .units("Pa", "MPa"),
                real_rw!($($path)+.sigma_limit),
            ),
        ]
    }};
}
