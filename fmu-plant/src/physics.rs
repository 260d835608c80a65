//! The SMA-wire finger plant of MODEL_SPEC §3, in plain Rust (no FFI).
//!
//! Internal units are SI with temperatures in kelvin (only differences enter the
//! equations, §0) and angles in rad.

use std::f64::consts::PI;

/// Every parameter of §2 (SI; temperatures in K).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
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
    pub r: f64,
    pub r_l: f64,
    pub f_l0: f64,
    pub k_s: f64,
    pub j0: f64,
    pub c: f64,
    pub l_m: f64,
    pub g: f64,
    pub tau_delta: f64,
    pub theta0: f64,
    pub n_sub: i32,
}

/// 0 °C in kelvin (the project's one definition).
pub use sma_physics::ZERO_CELSIUS as T0_C;

impl Default for Params {
    /// The spec's values (§2). The FMU's start values come from its variable table;
    /// a unit test checks that the two agree.
    fn default() -> Self {
        Params {
            d: 1.0e-4,
            l0: 0.340,
            rc: 126.0,
            rho: 6450.0,
            i_max: 0.4,
            cp: 837.0,
            h: 150.0,
            ta: 24.0 + T0_C,
            ms: 62.26 + T0_C,
            mf: 35.86 + T0_C,
            a_s: 72.58 + T0_C,
            af: 90.0 + T0_C,
            ca: 10.3e6,
            cm: 10.3e6,
            e: 51.5e9,
            omega: -2.06e9,
            theta_t: 0.055e6,
            r: 0.015,
            r_l: 0.010,
            f_l0: 0.90,
            k_s: 200.0,
            j0: 4.0e-5,
            c: 128.0,
            l_m: 0.015,
            g: 9.81,
            tau_delta: 0.020,
            theta0: 0.0,
            n_sub: 5,
        }
    }
}

/// Quantities derived from the parameters once (§2.1, §2.3, §2.5, §3.4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Derived {
    pub area: f64,
    pub mass: f64,
    pub surface: f64,
    pub e_r_l0: f64,
    pub sigma_ref: f64,
    pub c_theta: f64,
    pub a_a: f64,
    pub a_m: f64,
    pub delta_pre: f64,
    // Constant subexpressions of §3.5–§3.7, computed once (the same operations, so the
    // same bits, as evaluating them inside every right-hand side).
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

/// Continuous state x = [T (K), θ (rad), θ̇ (rad/s), R, δ (rad)].
pub type State = [f64; 5];

/// Inputs held over a communication step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Held {
    pub i: f64,
    pub m_l: f64,
    pub delta_cmd: f64,
    /// External joint torque, flexion positive (MODEL_SPEC §9.2): a contact, a user's load.
    pub tau_ext: f64,
}

/// The intermediate quantities of one right-hand-side evaluation.
#[derive(Clone, Copy, Debug)]
pub struct Eval {
    pub sigma_trial: f64,
    pub sigma: f64,
    pub taut: bool,
    pub mode: Mode,
}

impl Params {
    /// §3.11, with messages that name the parameter, its value and the rule.
    pub fn validate(&self) -> Result<(), String> {
        let named = [
            ("d", self.d),
            ("L0", self.l0),
            ("Rc", self.rc),
            ("rho", self.rho),
            ("cp", self.cp),
            ("h", self.h),
            ("CA", self.ca),
            ("CM", self.cm),
            ("E", self.e),
            ("r", self.r),
            ("r_l", self.r_l),
            ("J0", self.j0),
            ("c", self.c),
            ("L_m", self.l_m),
            ("g", self.g),
            ("tau_delta", self.tau_delta),
            ("i_max", self.i_max),
        ];
        let all = named.iter().copied().chain([
            ("Ta", self.ta),
            ("Ms", self.ms),
            ("Mf", self.mf),
            ("As", self.a_s),
            ("Af", self.af),
            ("Omega", self.omega),
            ("Theta", self.theta_t),
            ("F_l0", self.f_l0),
            ("k_s", self.k_s),
            ("theta0", self.theta0),
        ]);
        for (n, v) in all {
            if !v.is_finite() {
                return Err(format!("{n} = {v}: every parameter must be finite"));
            }
        }
        for (n, v) in named {
            if v <= 0.0 {
                return Err(format!("{n} = {v}: must be > 0"));
            }
        }
        let c = |t: f64| t - T0_C;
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
        if self.omega >= 0.0 {
            return Err(format!(
                "Omega = {} Pa: must be < 0 (austenite formation must contract the wire)",
                self.omega
            ));
        }
        if self.f_l0 <= 0.0 {
            return Err(format!(
                "F_l0 = {} N: must be > 0 (the wire needs a preload to be taut at rest)",
                self.f_l0
            ));
        }
        if self.k_s < 0.0 {
            return Err(format!("k_s = {} N/m: must be >= 0", self.k_s));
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
        let sigma_ref = self.derive().sigma_ref;
        if sigma_ref >= 1e9 {
            return Err(format!(
                "sigma_ref = F_l0*r_l/(A*r) = {sigma_ref} Pa: must be < 1 GPa"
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

    pub fn derive(&self) -> Derived {
        let area = PI * self.d * self.d / 4.0;
        let e_r_l0 = self.e * self.r / self.l0;
        let mass = self.rho * area;
        let surface = PI * self.d;
        let sigma_ref = self.f_l0 * self.r_l / (area * self.r);
        let mut d = Derived {
            area,
            mass,
            surface,
            e_r_l0,
            sigma_ref,
            c_theta: self.c * self.r * self.r,
            a_a: PI / (self.af - self.a_s),
            a_m: PI / (self.ms - self.mf),
            delta_pre: 0.0,
            m_cp: mass * self.cp,
            h_ac: self.h * surface,
            xi_t_a: 1.0 - self.theta_t / self.ca,
            e_ca: self.e / self.ca,
            xi_t_m: 1.0 - self.theta_t / self.cm,
            e_cm: self.e / self.cm,
        };
        // §3.4: the offset that makes θ0 the static rest angle at R = 1, T = Ta, no load.
        let tau_l0 = self.load_torque(self.theta0, 0.0);
        d.delta_pre = (sigma_ref - tau_l0 / (area * self.r)) / e_r_l0 - self.theta0;
        d
    }

    /// τ_l of §3.6.
    #[inline(always)]
    pub fn load_torque(&self, theta: f64, m_l: f64) -> f64 {
        // one sincos call: the trigonometry dominates the cost of a right-hand side
        let (s, c) = theta.sin_cos();
        ((self.f_l0 + self.k_s * self.r_l * s) * self.r_l + m_l * self.g * self.l_m) * c
    }
}

/// The plant: parameters, derived constants, state and branch memories.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    pub p: Params,
    pub d: Derived,
    pub x: State,
    pub r_ma: f64,
    pub r_am: f64,
}

impl Plant {
    pub fn new(p: Params) -> Self {
        let mut s = Plant {
            p,
            d: p.derive(),
            x: [0.0; 5],
            r_ma: 1.0,
            r_am: 1.0,
        };
        s.reset_state();
        s
    }

    /// §3.9 initial state: T = Ta, θ = θ0, θ̇ = 0, R = 1, δ = δ_pre; memories by §3.8.
    pub fn reset_state(&mut self) {
        self.d = self.p.derive();
        self.x = [self.p.ta, self.p.theta0, 0.0, 1.0, self.d.delta_pre];
        let held = Held {
            i: 0.0,
            m_l: 0.0,
            delta_cmd: self.d.delta_pre,
            tau_ext: 0.0,
        };
        let ev = self.eval(&self.x, &held);
        self.r_ma = self.heating_memory(&self.x, ev.sigma);
        self.r_am = self.cooling_memory(&self.x, ev.sigma);
    }

    /// σ_trial of §3.3.
    #[inline(always)]
    pub fn sigma_trial(&self, x: &State) -> f64 {
        let p = &self.p;
        self.d.sigma_ref - self.d.e_r_l0 * (x[1] + x[4])
            + p.omega * (x[3] - 1.0)
            + p.theta_t * (x[0] - p.ta)
    }

    #[inline(always)]
    fn t_dot(&self, x: &State, i: f64) -> f64 {
        let p = &self.p;
        (i * i * p.rc - self.d.h_ac * (x[0] - p.ta)) / self.d.m_cp
    }

    /// σ, taut and the explicit driving rates ξA, ξM at x (§3.3, §3.7).
    #[inline(always)]
    fn drive(&self, x: &State, t_dot: f64, delta_dot: f64) -> (Eval, f64, f64) {
        let p = &self.p;
        let eps_dot = -p.r * (x[2] + delta_dot) / p.l0;
        let sigma_trial = self.sigma_trial(x);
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

    /// σ, taut and the branch mode at x with the held inputs.
    #[inline(always)]
    pub fn eval(&self, x: &State, u: &Held) -> Eval {
        self.drive(
            x,
            self.t_dot(x, u.i),
            (u.delta_cmd - x[4]) / self.p.tau_delta,
        )
        .0
    }

    /// The right-hand side f(x) of §3.9, with the memories frozen.
    #[inline(always)]
    pub fn rhs(&self, x: &State, u: &Held) -> State {
        let p = &self.p;
        let dv = &self.d;
        let t_dot = self.t_dot(x, u.i);
        let delta_dot = (u.delta_cmd - x[4]) / p.tau_delta;
        let (ev, xi_a, xi_m) = self.drive(x, t_dot, delta_dot);
        let (taut, sigma) = (ev.taut, ev.sigma);
        let abs_omega = p.omega.abs();
        let r_dot = if ev.mode == Mode::Heating {
            let xa = dv.a_a * (x[0] - p.a_s - sigma / p.ca);
            if xa > 0.0 && xa < PI {
                let ga = (self.r_ma / 2.0) * dv.a_a * xa.sin();
                if taut {
                    -ga * xi_a / (1.0 + ga * abs_omega / p.ca)
                } else {
                    -ga * xi_a
                }
            } else {
                0.0
            }
        } else if ev.mode == Mode::Cooling {
            let xm = dv.a_m * (x[0] - p.mf - sigma / p.cm);
            if xm > 0.0 && xm < PI {
                let gm = ((1.0 - self.r_am) / 2.0) * dv.a_m * xm.sin();
                if taut {
                    -gm * xi_m / (1.0 + gm * abs_omega / p.cm)
                } else {
                    -gm * xi_m
                }
            } else {
                0.0
            }
        } else {
            0.0
        };
        let tau_w = sigma * dv.area * p.r;
        let tau_l = p.load_torque(x[1], u.m_l);
        let j = p.j0 + u.m_l * p.l_m * p.l_m;
        let theta_dd = (tau_w - tau_l - dv.c_theta * x[2] + u.tau_ext) / j;
        [t_dot, x[2], theta_dd, r_dot, delta_dot]
    }

    /// §3.8 heating memory from (T, σ, R).
    #[inline(always)]
    pub fn heating_memory(&self, x: &State, sigma: f64) -> f64 {
        let xa = self.d.a_a * (x[0] - self.p.a_s - sigma / self.p.ca);
        if xa > 0.0 && xa < PI {
            let den = 1.0 + xa.cos();
            if den < 1e-12 {
                x[3]
            } else {
                2.0 * x[3] / den
            }
        } else {
            x[3]
        }
    }

    /// §3.8 cooling memory from (T, σ, R).
    #[inline(always)]
    pub fn cooling_memory(&self, x: &State, sigma: f64) -> f64 {
        let xm = self.d.a_m * (x[0] - self.p.mf - sigma / self.p.cm);
        if xm > 0.0 && xm < PI {
            (2.0 * x[3] - 1.0 - xm.cos()) / (1.0 - xm.cos())
        } else {
            x[3]
        }
    }

    /// Substeps for a communication step h: n_sub per 5 ms, rounded up, so the
    /// substep never exceeds 5 ms / n_sub (1 ms by default) whatever h is.
    pub fn substeps(&self, h: f64) -> u64 {
        let per = h / TS_REF;
        let whole = per.round();
        let m = if (per - whole).abs() <= 1e-9 * per.max(1.0) {
            whole
        } else {
            per.ceil()
        };
        (m.max(1.0) as u64) * self.p.n_sub as u64
    }

    /// One classical RK4 substep (§3.9), then clamp R and update the memories.
    /// Returns the mode and tautness at the new state, for event logging.
    #[inline(always)]
    pub fn substep(&mut self, u: &Held, h: f64) -> Eval {
        let x = self.x;
        let hh = h / 2.0;
        let k1 = self.rhs(&x, u);
        let x2 = add(&x, hh, &k1);
        let k2 = self.rhs(&x2, u);
        let x3 = add(&x, hh, &k2);
        let k3 = self.rhs(&x3, u);
        let x4 = add(&x, h, &k3);
        let k4 = self.rhs(&x4, u);
        let h6 = h / 6.0;
        let mut xn = x;
        for i in 0..5 {
            xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        xn[3] = xn[3].clamp(0.0, 1.0);
        flush_subnormals(&mut xn);
        self.x = xn;
        let ev = self.eval(&xn, u);
        if ev.mode != Mode::Heating {
            self.r_ma = self.heating_memory(&xn, ev.sigma);
        }
        if ev.mode != Mode::Cooling {
            self.r_am = self.cooling_memory(&xn, ev.sigma);
        }
        ev
    }

    /// The held inputs of §3.9 (and §9.2) from the raw input values.
    pub fn held(&self, current: f64, load_mass: f64, slack: f64, tau_ext: f64) -> Held {
        Held {
            i: clip(current, 0.0, self.p.i_max),
            m_l: load_mass,
            delta_cmd: self.d.delta_pre + slack,
            tau_ext,
        }
    }
}

/// clip(x, lo, hi) = min(max(x, lo), hi) as MODEL_SPEC §0 defines it. Unlike
/// f64::clamp it cannot panic when a not-yet-validated parameter set has lo > hi.
#[inline]
pub fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// The spec's sampling period: n_sub substeps are defined per 5 ms.
pub use sma_physics::TS as TS_REF;

/// A state decaying to rest (θ̇ → 0 with the −720 1/s damper mode) underflows into the
/// subnormal range, where x86 arithmetic is ~50× slower: a finger at rest would cost
/// 5.6 µs per step instead of 1 µs. Values below f64::MIN_POSITIVE (2.2e-308) are set to
/// zero; no normal number is changed.
#[inline]
pub fn flush_subnormals(x: &mut [f64]) {
    for v in x {
        if v.abs() < f64::MIN_POSITIVE {
            *v = 0.0;
        }
    }
}

#[inline(always)]
fn add(x: &State, h: f64, k: &State) -> State {
    [
        x[0] + h * k[0],
        x[1] + h * k[1],
        x[2] + h * k[2],
        x[3] + h * k[3],
        x[4] + h * k[4],
    ]
}
