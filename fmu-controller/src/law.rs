//! ANFTSMC with the variable-gain ESO, and ESMC with the linear ESO (docs/model-reference.md §2),
//! in plain Rust. Every quantity here is in degrees (deg, deg/s, deg/s², deg/s³):
//! the fractional powers make the law unit-dependent (§2.1).

use sma_physics::{math, wire};

/// Controller kind (Integer parameter `kind`).
pub const KIND_ANFTSMC: i32 = 0;
pub const KIND_ESMC: i32 = 1;
/// Reading of sat() (Integer parameter `sat_reading`).
pub const SAT_PRODUCT: i32 = 0;
pub const SAT_EXPONENT: i32 = 1;
/// Source of eθ (Integer parameter `etheta_source`).
pub const ETHETA_MEASUREMENT: i32 = 0;
pub const ETHETA_OBSERVER: i32 = 1;

/// The largest magnitude accepted for any gain or limit.
pub const MAX_MAGNITUDE: f64 = 1e9;
/// The sampling periods accepted (docs/model-reference.md §2.10): the law is a discrete
/// design for a 200 Hz-class loop; 10 µs to 1 s keeps a step of any length bounded in work.
pub const TS_MIN: f64 = 1e-5;
pub const TS_MAX: f64 = 1.0;
/// The largest β1 (and so β2) accepted: |e|^β stays far below overflow for any error
/// the law can see (360^10 ≈ 4e25), where β1 = 1e9 made it inf and the output NaN.
pub const BETA_MAX: f64 = 10.0;
/// The most samples one fmi2DoStep may run (a few seconds at most): a host must never hang
/// in one call.
pub const MAX_SAMPLES_PER_CALL: u64 = 10_000_000;

/// The wire the guard protects by default is the plant's (sma-physics' wire defaults, with
/// the expressions of `WireParams::derive`, so the plant's bits): Ac = π·d ...
pub const GUARD_AC: f64 = wire::surface_per_length(wire::defaults::D);
/// ... and m_wire = ρ·(π·d²/4).
pub const GUARD_M_WIRE: f64 = wire::defaults::RHO * wire::cross_section(wire::defaults::D);
/// The lowest ambient temperature accepted (−100 °C, the temperatures' `min`): below it the
/// value is a Celsius temperature typed as kelvin.
pub const TA_MIN_K: f64 = fmi2::md::units::T_MIN_K;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    pub kind: i32,
    pub use_prefilter: bool,
    pub sat_reading: i32,
    pub etheta_source: i32,
    pub ts: f64,
    pub alpha: [f64; 4],
    pub omega: f64,
    pub eps_a: f64,
    pub g_hat: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub beta3: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub l1: f64,
    pub l2: f64,
    pub l3: f64,
    pub c1: f64,
    pub psi: f64,
    pub s_delta: f64,
    pub ea_min: f64,
    pub omega_r: f64,
    pub k_esmc: f64,
    pub u_min: f64,
    pub u_max: f64,
    /// Feed the observer the input `current_applied` instead of the own output.
    pub use_current_input: bool,
    /// Thermal guard (docs/model-reference.md §2.12): the limit on the model estimate T̂
    /// of the wire temperature, K; +∞ = off.
    pub t_guard: f64,
    /// The heat balance of the protected wire: resistance per length Ω/m, convection
    /// coefficient W/(m²·K), surface per length m²/m, mass per length kg/m, specific heat
    /// J/(kg·K), ambient temperature K.
    pub rc: f64,
    pub h: f64,
    pub ac: f64,
    pub m_wire: f64,
    pub cp: f64,
    pub ta: f64,
}

impl Gains {
    /// Every field unset (NaN, or an invalid code): what the controller's variable table
    /// applies its start values to (`Default` comes from the table, the one place they are
    /// written). A field the table missed stays unset and fails `validate`.
    pub const UNSET: Gains = Gains {
        kind: -1,
        use_prefilter: false,
        sat_reading: -1,
        etheta_source: -1,
        ts: f64::NAN,
        alpha: [f64::NAN; 4],
        omega: f64::NAN,
        eps_a: f64::NAN,
        g_hat: f64::NAN,
        beta1: f64::NAN,
        beta2: f64::NAN,
        beta3: f64::NAN,
        k1: f64::NAN,
        k2: f64::NAN,
        k3: f64::NAN,
        l1: f64::NAN,
        l2: f64::NAN,
        l3: f64::NAN,
        c1: f64::NAN,
        psi: f64::NAN,
        s_delta: f64::NAN,
        ea_min: f64::NAN,
        omega_r: f64::NAN,
        k_esmc: f64::NAN,
        u_min: f64::NAN,
        u_max: f64::NAN,
        use_current_input: false,
        t_guard: f64::NAN,
        rc: f64::NAN,
        h: f64::NAN,
        ac: f64::NAN,
        m_wire: f64::NAN,
        cp: f64::NAN,
        ta: f64::NAN,
    };
}

impl Gains {
    /// §2.10, with messages naming the parameter, its value and the rule.
    pub fn validate(&self) -> Result<(), String> {
        let g = self;
        let reals = [
            ("Ts", g.ts),
            ("alpha1", g.alpha[0]),
            ("alpha2", g.alpha[1]),
            ("alpha3", g.alpha[2]),
            ("alpha4", g.alpha[3]),
            ("vgeso_omega", g.omega),
            ("eps_a", g.eps_a),
            ("g_hat", g.g_hat),
            ("beta1", g.beta1),
            ("beta2", g.beta2),
            ("beta3", g.beta3),
            ("k1", g.k1),
            ("k2", g.k2),
            ("k3", g.k3),
            ("l1", g.l1),
            ("l2", g.l2),
            ("l3", g.l3),
            ("c1", g.c1),
            ("psi", g.psi),
            ("s_delta", g.s_delta),
            ("ea_min", g.ea_min),
            ("omega_r", g.omega_r),
            ("K", g.k_esmc),
            ("u_min", g.u_min),
            ("u_max", g.u_max),
            // the thermal guard's heat balance (T_guard, which may be +INF, has its own rule)
            ("Rc", g.rc),
            ("h", g.h),
            ("Ac", g.ac),
            ("m_wire", g.m_wire),
            ("cp", g.cp),
            ("Ta", g.ta),
        ];
        for (n, v) in reals {
            if !v.is_finite() {
                return Err(format!("{n} = {v}: every parameter must be finite"));
            }
            // Beyond §2.10: bounds every gain, so that the law's terms stay finite for the
            // errors a finger sees; absurd inputs can still overflow it, which do_step and
            // initialization refuse (a non-finite u_raw).
            if v.abs() > MAX_MAGNITUDE {
                return Err(format!(
                    "{n} = {v}: magnitude above {MAX_MAGNITUDE:e} (a term of the law or of the guard's heat balance would overflow)"
                ));
            }
        }
        if !(g.beta3 > 1.0 && g.beta3 < 2.0) {
            return Err(format!("beta3 = {}: must satisfy 1 < beta3 < 2", g.beta3));
        }
        if g.beta1 > BETA_MAX {
            return Err(format!("beta1 = {}: must be <= {BETA_MAX}", g.beta1));
        }
        if !(TS_MIN..=TS_MAX).contains(&g.ts) {
            return Err(format!(
                "Ts = {} s: must lie in [{TS_MIN:e}, {TS_MAX}] s",
                g.ts
            ));
        }
        if !(g.beta1 > g.beta2 && g.beta2 > g.beta3) {
            return Err(format!(
                "beta1 = {}, beta2 = {}, beta3 = {}: must satisfy beta1 > beta2 > beta3",
                g.beta1, g.beta2, g.beta3
            ));
        }
        // §2.10: every gain is > 0 except these, which have rules of their own below.
        const OWN_RULES: [&str; 8] = [
            "vgeso_omega",
            "beta1",
            "beta2",
            "beta3",
            "psi",
            "u_min",
            "u_max",
            "Ta",
        ];
        let positive = reals.iter().filter(|(n, _)| !OWN_RULES.contains(n));
        for &(n, v) in positive {
            if v <= 0.0 {
                return Err(format!("{n} = {v}: must be > 0"));
            }
        }
        if g.c1 >= 1.0 {
            return Err(format!("c1 = {}: must lie in (0, 1)", g.c1));
        }
        if g.psi < 1.0 {
            return Err(format!("psi = {}: must be >= 1", g.psi));
        }
        if !(g.u_min >= 0.0 && g.u_min < g.u_max) {
            return Err(format!(
                "u_min = {}, u_max = {}: must satisfy 0 <= u_min < u_max",
                g.u_min, g.u_max
            ));
        }
        if g.omega < 0.0 {
            return Err(format!("vgeso_omega = {}: must be >= 0", g.omega));
        }
        if g.kind != KIND_ANFTSMC && g.kind != KIND_ESMC {
            return Err(format!(
                "kind = {}: must be 0 (ANFTSMC) or 1 (ESMC)",
                g.kind
            ));
        }
        if g.sat_reading != SAT_PRODUCT && g.sat_reading != SAT_EXPONENT {
            return Err(format!(
                "sat_reading = {}: must be 0 (product) or 1 (exponent)",
                g.sat_reading
            ));
        }
        if g.etheta_source != ETHETA_MEASUREMENT && g.etheta_source != ETHETA_OBSERVER {
            return Err(format!(
                "etheta_source = {}: must be 0 (measurement) or 1 (observer)",
                g.etheta_source
            ));
        }
        g.validate_guard()
    }

    /// The thermal guard's own rules (§2.12; finiteness, magnitude and Rc, h, Ac, m_wire,
    /// cp > 0 are checked with every gain).
    fn validate_guard(&self) -> Result<(), String> {
        let g = self;
        if g.ta < TA_MIN_K {
            return Err(format!(
                "Ta = {} K: below {TA_MIN_K} K, this looks like degC given as K (Ta is in K: \
                 {} degC is {} K)",
                g.ta,
                g.ta,
                g.ta + sma_physics::ZERO_CELSIUS
            ));
        }
        if g.t_guard.is_nan() {
            return Err(format!(
                "T_guard = {}: must be +INF (guard off) or a temperature in K above Ta",
                g.t_guard
            ));
        }
        if g.t_guard != f64::INFINITY && !(g.t_guard.is_finite() && g.t_guard > g.ta) {
            return Err(format!(
                "T_guard = {} K <= Ta = {} K: the guard must lie above the ambient temperature \
                 (T_guard is in K: {} degC is {} K; +INF turns the guard off)",
                g.t_guard,
                g.ta,
                g.t_guard,
                g.t_guard + sma_physics::ZERO_CELSIUS
            ));
        }
        // the guard's constants must give a finite, positive time constant
        let k = Invariants::of(g);
        if !(k.th_tau.is_finite() && k.th_tau > 0.0 && k.th_one_me > 0.0 && k.th_gain.is_finite()) {
            return Err(format!(
                "m_wire = {}, cp = {}, h = {}, Ac = {}, Rc = {}: the wire's time constant \
                 m_wire*cp/(h*Ac) = {} s must be finite and > 0, and Ts/tau must not underflow",
                g.m_wire, g.cp, g.h, g.ac, g.rc, k.th_tau
            ));
        }
        Ok(())
    }
}

/// sgn with sgn(0) = 0.
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// spow(x, a) = |x|^a · sgn(x), spow(0, a) = 0.
#[inline]
pub fn spow(x: f64, a: f64) -> f64 {
    if x == 0.0 {
        0.0
    } else {
        math::powf(x.abs(), a) * sgn(x)
    }
}

/// sat() of eq. (24), product reading (default) or exponent reading with the
/// overflow cap of §2.9; continuous at |s| = sδ thanks to the division by tanh(1).
#[inline]
pub fn sat(s: f64, psi: f64, s_delta: f64, reading: i32) -> f64 {
    let a = s.abs();
    let mag = if reading == SAT_EXPONENT {
        math::exp((a * math::ln(a + psi)).min(30.0))
    } else {
        (a + psi) * a
    };
    if a > s_delta {
        mag * sgn(s)
    } else {
        mag * math::tanh(s / s_delta) / TANH_1
    }
}

/// tanh(1), the bits `math::tanh(1.0)` gives (a test checks), so that the boundary layer
/// does not compute it on every call.
pub const TANH_1: f64 = 0.761_594_155_955_764_9;

/// Estimates decaying at rest underflow into the subnormal range, where x86 arithmetic
/// is ~50× slower; values below f64::MIN_POSITIVE (2.2e-308) are set to zero, no normal
/// number is changed.
#[inline]
pub fn flush_subnormals(x: &mut [f64]) {
    for v in x {
        if v.abs() < f64::MIN_POSITIVE {
            *v = 0.0;
        }
    }
}

/// The reference tuple (θd, θ̇d, θ̈d, θ⃛d) used by the law.
pub type RefTuple = [f64; 4];

/// The parts of the last control computation, for the diagnostic outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diag {
    pub s: f64,
    pub e_theta: f64,
    pub e_omega: f64,
    pub e_a: f64,
    pub u_eq: f64,
    pub u_sw: f64,
    pub u_d: f64,
    pub u_raw: f64,
    pub gain: f64,
    pub reference: RefTuple,
}

/// Products of the gains that every sample needs, computed once per parameter change with
/// exactly the operations the law would perform (so the same bits).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Invariants {
    /// α_i / εa^i of the observer.
    pub obs: [f64; 4],
    /// 1/ĝ.
    pub inv_g: f64,
    /// ω_r³, 3ω_r², 3ω_r of the pre-filter's jerk.
    pub w3: f64,
    pub w2x3: f64,
    pub wx3: f64,
    /// k1·β1, β1 − 1, k2·β2, β2 − 1, β3 − 1, k3·β3 of the law.
    pub k1b1: f64,
    pub b1m1: f64,
    pub k2b2: f64,
    pub b2m1: f64,
    pub b3m1: f64,
    pub k3b3: f64,
    /// k3·β3·ea_min^(β3−1): the divisor of the singular term while |ea| < ea_min.
    pub k3b3_floor: f64,
    /// Thermal guard (§2.12): τ = m·cp/(h·Ac), e = exp(−Ts/τ), 1 − e, Rc/(h·Ac) (so that
    /// T∞(i) = Ta + i²·th_gain) and h·Ac/Rc (its inverse, for i*).
    pub th_tau: f64,
    pub th_e: f64,
    pub th_one_me: f64,
    pub th_gain: f64,
    pub th_inv_gain: f64,
}

impl Invariants {
    pub fn of(g: &Gains) -> Self {
        let ea = g.eps_a;
        let w = g.omega_r;
        Invariants {
            obs: [
                g.alpha[0] / ea,
                g.alpha[1] / (ea * ea),
                g.alpha[2] / (ea * ea * ea),
                g.alpha[3] / (ea * ea * ea * ea),
            ],
            inv_g: 1.0 / g.g_hat,
            w3: w * w * w,
            w2x3: 3.0 * w * w,
            wx3: 3.0 * w,
            k1b1: g.k1 * g.beta1,
            b1m1: g.beta1 - 1.0,
            k2b2: g.k2 * g.beta2,
            b2m1: g.beta2 - 1.0,
            b3m1: g.beta3 - 1.0,
            k3b3: g.k3 * g.beta3,
            k3b3_floor: g.k3 * g.beta3 * math::powf(g.ea_min, g.beta3 - 1.0),
            ..Invariants::thermal(g)
        }
    }

    /// The thermal guard's part (the law's fields zero).
    fn thermal(g: &Gains) -> Self {
        let h_ac = g.h * g.ac;
        let tau = g.m_wire * g.cp / h_ac;
        let e = math::exp(-g.ts / tau);
        Invariants {
            th_tau: tau,
            th_e: e,
            th_one_me: 1.0 - e,
            th_gain: g.rc / h_ac,
            th_inv_gain: h_ac / g.rc,
            ..Invariants::default()
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Controller {
    pub g: Gains,
    /// Derived from `g` by `derive` (call it after changing a gain).
    pub k: Invariants,
    /// Observer state x̂ = [θ̂1, θ̂2, θ̂3, θ̂4].
    pub xhat: [f64; 4],
    /// Pre-filter state z = [θd, θ̇d, θ̈d].
    pub z: [f64; 3],
    /// Applied (saturated) output u_k.
    pub u: f64,
    /// Latest measurement y_k.
    pub y_last: f64,
    pub diag: Diag,
    /// Thermal guard (§2.12): the model estimate T̂ of the wire temperature, K, at the
    /// current sample instant, from the currents the controller commanded.
    pub t_hat: f64,
    /// The guard reduced the last output u.
    pub guard_active: bool,
}

impl Controller {
    pub fn new(g: Gains) -> Self {
        Controller {
            g,
            k: Invariants::of(&g),
            xhat: [0.0; 4],
            z: [0.0; 3],
            u: 0.0,
            y_last: 0.0,
            diag: Diag::default(),
            // Ta from `init`; a number before it (the gains may still be UNSET), so that a
            // state saved before initialization is finite
            t_hat: 0.0,
            guard_active: false,
        }
    }

    /// Re-derive the cached gain products after a change of `g`.
    pub fn derive(&mut self) {
        self.k = Invariants::of(&self.g);
    }

    fn vgeso(&self) -> bool {
        self.g.kind == KIND_ANFTSMC
    }

    /// The observer's gain g(e1): VGESO exp(ω / (1 + (e1/εa)²)), LESO 1.
    #[inline]
    pub fn observer_gain(&self, e1: f64) -> f64 {
        if self.vgeso() {
            let q = e1 / self.g.eps_a;
            math::exp(self.g.omega / (1.0 + q * q))
        } else {
            1.0
        }
    }

    #[inline]
    fn jerk(&self, z: &[f64; 3], r: f64) -> f64 {
        let k = &self.k;
        k.w3 * (r - z[0]) - k.w2x3 * z[1] - k.wx3 * z[2]
    }

    /// §2.7: initialise from the first measurement y0 (and, in bypass mode, the
    /// reference tuple at t0); computes u_0.
    pub fn init(&mut self, y0: f64, bypass: RefTuple) {
        self.derive();
        self.t_hat = self.g.ta;
        self.xhat = [y0, 0.0, 0.0, 0.0];
        self.y_last = y0;
        self.diag.gain = self.observer_gain(0.0);
        let reference = if self.g.use_prefilter {
            self.z = [y0, 0.0, 0.0];
            [y0, 0.0, 0.0, self.jerk(&self.z, y0)]
        } else {
            self.z = [0.0; 3];
            bypass
        };
        self.law(reference);
    }

    /// §2.8: one 5 ms sample with measurement y_k, set point r_k and (bypass) the
    /// reference tuple at t_k. Updates u to u_{k+1}.
    #[inline]
    pub fn step(&mut self, y: f64, r: f64, bypass: RefTuple) {
        self.step_applied(y, r, bypass, self.u)
    }

    /// As `step`, with the observer fed `u_applied` (the current actually applied on
    /// [t_k, t_k + Ts)) instead of the controller's own output u_k.
    #[inline]
    pub fn step_applied(&mut self, y: f64, r: f64, bypass: RefTuple, u_applied: f64) {
        // 0. The guard's estimate over [t_k, t_k + Ts), from the current commanded (u_k, the
        // own output, whatever the observer is fed).
        self.t_hat = self.t_hat_after(self.u);
        // 1. Observer (forward Euler, all right-hand sides from the old x̂, fed the applied u_k).
        let g = &self.g;
        let k = &self.k.obs;
        let x = self.xhat;
        let e1 = x[0] - y;
        let gain = self.observer_gain(e1);
        let ge = gain * e1;
        self.xhat = [
            x[0] + g.ts * (x[1] - k[0] * ge),
            x[1] + g.ts * (x[2] - k[1] * ge),
            x[2] + g.ts * (x[3] + g.g_hat * u_applied - k[2] * ge),
            x[3] + g.ts * (-k[3] * ge),
        ];
        flush_subnormals(&mut self.xhat);
        self.diag.gain = gain;
        self.y_last = y;
        // 2. Reference.
        let reference = if self.g.use_prefilter {
            let z = self.z;
            let zn = [
                z[0] + self.g.ts * z[1],
                z[1] + self.g.ts * z[2],
                z[2] + self.g.ts * self.jerk(&z, r),
            ];
            self.z = zn;
            flush_subnormals(&mut self.z);
            let zn = self.z;
            [zn[0], zn[1], zn[2], self.jerk(&zn, r)]
        } else {
            bypass
        };
        // 3. Law; 4. guard and output.
        self.law(reference);
    }

    /// T∞(i) = Ta + i²·Rc/(h·Ac): the temperature a current i held forever settles at.
    #[inline]
    pub fn t_inf(&self, i: f64) -> f64 {
        self.g.ta + i * i * self.k.th_gain
    }

    /// T̂ at the end of a sample with the current i held over it (exact for a held current).
    #[inline]
    pub fn t_hat_after(&self, i: f64) -> f64 {
        let t_inf = self.t_inf(i);
        t_inf + (self.t_hat - t_inf) * self.k.th_e
    }

    /// §2.12: the current that brings T̂ exactly to T_guard at the end of the sample,
    /// 0 when even 0 A cannot.
    #[inline]
    pub fn i_star(&self) -> f64 {
        let k = &self.k;
        let q = (self.g.t_guard - self.t_hat * k.th_e) / k.th_one_me - self.g.ta;
        if q > 0.0 {
            (k.th_inv_gain * q).sqrt()
        } else {
            0.0
        }
    }

    /// §2.12: limit u so that T̂ at the end of the sample stays at or below T_guard.
    /// Off (T_guard = +∞): leaves u as it is.
    #[inline]
    fn guard(&mut self) {
        let u = self.u;
        let t_guard = self.g.t_guard;
        // NaN T_guard (not validated) also leaves u alone
        self.guard_active = false;
        if t_guard == f64::INFINITY || t_guard.is_nan() {
            return;
        }
        if self.t_inf(u) > t_guard && self.t_hat_after(u) > t_guard {
            let v = self.i_star().min(u).max(self.g.u_min);
            self.guard_active = v < u;
            self.u = v;
        }
    }

    /// §2.5 (ANFTSMC) or §2.6 (ESMC): sets u and the diagnostics.
    #[inline]
    fn law(&mut self, reference: RefTuple) {
        let g = &self.g;
        let k = &self.k;
        let [td, td1, td2, td3] = reference;
        let theta = if g.etheta_source == ETHETA_MEASUREMENT {
            self.y_last
        } else {
            self.xhat[0]
        };
        let e_theta = theta - td;
        let e_omega = self.xhat[1] - td1;
        let e_a = self.xhat[2] - td2;
        // spow(x, β) = x·|x|^(β−1): the surface shares |eθ|^(β1−1) and |eω|^(β2−1) with its
        // derivative term; every β > 1, so x = 0 gives 0·0 = 0 as spow does. The singular
        // term max(|ea|, ea_min)^(1−β3) / (k3·β3) is 1 / (k3·β3·|ea|^(β3−1)), the power the
        // surface has, or a constant below the floor: four pow calls a sample, not seven
        let p1 = math::powf(e_theta.abs(), k.b1m1);
        let p2 = math::powf(e_omega.abs(), k.b2m1);
        let p3 = math::powf(e_a.abs(), k.b3m1);
        let s = e_theta + g.k1 * (e_theta * p1) + g.k2 * (e_omega * p2) + g.k3 * (e_a * p3);
        let a = (1.0 + k.k1b1 * p1) * e_omega + k.k2b2 * p2 * e_a;
        let inv = k.inv_g;
        // NaN |ea| takes the floor, as max(NaN, ea_min) did
        let d = if e_a.abs() >= g.ea_min {
            k.k3b3 * p3
        } else {
            k.k3b3_floor
        };
        let u_eq = inv * (-a / d + td3);
        let u_sw = if g.kind == KIND_ANFTSMC {
            -inv * (g.l1 * spow(s, g.c1)
                + g.l2 * s
                + g.l3 * sat(s, g.psi, g.s_delta, g.sat_reading))
        } else {
            -inv * (g.k_esmc * sgn(s) + g.l2 * s)
        };
        let u_d = -inv * self.xhat[3];
        let u_raw = u_eq + u_sw + u_d;
        // clip = min(max(x, lo), hi) (§0): never panics, even on a set not yet validated
        self.u = u_raw.max(g.u_min).min(g.u_max);
        self.guard();
        let gain = self.diag.gain;
        self.diag = Diag {
            s,
            e_theta,
            e_omega,
            e_a,
            u_eq,
            u_sw,
            u_d,
            u_raw,
            gain,
            reference,
        };
    }
}
