//! Physics of docs/model-reference.md §1 checked with numbers: §9 check values, closed forms,
//! energy balance, hysteresis, convergence, validation rules.

use fmi2::{Events, Model};
use fmu_plant::physics::{Mode, Params, T0_C};
use fmu_plant::SmaFingerPlant;

const TS: f64 = 0.005;

fn close(got: f64, want: f64, what: &str, t: f64) {
    let tol = if want.abs() < 1e-2 {
        1e-8
    } else {
        1e-6 * want.abs()
    };
    assert!(
        (got - want).abs() <= tol,
        "{what} at t = {t}: got {got:.12e}, want {want:.12e}"
    );
}

/// Step the FMU model with the §9 open-loop input and return the state at each k.
fn open_loop(n_steps: usize, current: impl Fn(usize) -> f64) -> Vec<SmaFingerPlant> {
    let mut m = fmi2::values::start_model::<SmaFingerPlant>();
    m.validate().unwrap();
    m.initialize().unwrap();
    let mut ev = Events::new();
    let mut out = vec![m];
    for k in 0..n_steps {
        m.current = current(k);
        m.do_step(k as f64 * TS, TS, &mut ev).unwrap();
        out.push(m);
    }
    out
}

#[test]
fn plant_check_values() {
    let rows: [(f64, f64, f64, f64, f64, f64, bool); 6] = [
        (
            0.5,
            95.2445318,
            0.907837367,
            1.81454931,
            27.0300553,
            198.212062,
            true,
        ),
        (
            1.0,
            136.115647,
            0.147699265,
            33.243052,
            88.5745858,
            520.050103,
            true,
        ),
        (
            2.0,
            173.013079,
            3.69478653e-06,
            50.7591001,
            0.0556755703,
            131.735072,
            true,
        ),
        (
            3.0,
            73.0404331,
            0.0046384845,
            50.6041581,
            -1.98602194,
            122.83312,
            true,
        ),
        (
            4.0,
            40.1392818,
            0.936820219,
            24.0207378,
            -31.1629139,
            0.0,
            false,
        ),
        (
            6.0,
            25.7480104,
            1.0,
            0.0025585664,
            -0.00303074982,
            76.3890535,
            true,
        ),
    ];
    let traj = open_loop(1200, |k| if k < 400 { 0.25 } else { 0.0 });
    let deg = 180.0 / std::f64::consts::PI;
    for (t, temp, r, theta, omega, sigma, taut) in rows {
        let k = (t / TS).round() as usize;
        let m = &traj[k];
        close(m.plant.x[0] - T0_C, temp, "T", t);
        close(m.plant.x[3], r, "R", t);
        close(m.plant.x[1] * deg, theta, "theta", t);
        close(m.plant.x[2] * deg, omega, "omega", t);
        let st = m.plant.sigma_trial(&m.plant.x);
        close(st.max(0.0) / 1e6, sigma, "sigma", t);
        assert_eq!(st > 0.0, taut, "taut at t = {t}");
    }
}

#[test]
fn spec_values_derived() {
    let w = Params::default().wire.derive();
    let d = Params::default().derive(&w);
    assert!((w.area - 7.853981634e-9).abs() < 1e-18);
    assert!((d.sigma_ref / 1e6 - 76.394373).abs() < 1e-6);
    assert!((d.e_r_l0 - 2.272058824e9).abs() < 1.0);
    assert!((w.a_a - 0.18034401).abs() < 1e-8 && (w.a_m - 0.11899972).abs() < 1e-8);
    assert_eq!(d.delta_pre, 0.0);
    let p5 = Params {
        theta0: 5f64.to_radians(),
        ..Params::default()
    };
    let d5 = p5.derive(&w);
    assert!(
        (d5.delta_pre.to_degrees() - (-5.3643688)).abs() < 1e-6,
        "delta_pre = {}",
        d5.delta_pre.to_degrees()
    );
}

/// The table's start values are the spec's parameters.
#[test]
fn table_starts_equal_spec_defaults() {
    let m = fmi2::values::start_model::<SmaFingerPlant>();
    assert_eq!(m.plant.p, Params::default());
}

/// §1.1 closed form: T_ss = Ta + i²Rc/(h·Ac); 452 °C at 0.4 A and 131 °C at 0.2 A.
#[test]
fn steady_state_temperature() {
    for (i, want_c) in [(0.4, 452.0), (0.2, 131.0)] {
        let traj = open_loop(6000, |_| i); // 30 s = 28 thermal time constants
        let p = Params::default().wire;
        let d = p.derive();
        let closed = p.ta + i * i * p.rc / (p.h * d.surface);
        let t_end = traj.last().unwrap().plant.x[0];
        assert!(
            (t_end - closed).abs() < 1e-6 * closed,
            "T = {t_end}, closed form {closed}"
        );
        assert!(
            (closed - T0_C - want_c).abs() < 0.5,
            "closed form {} degC vs spec {want_c}",
            closed - T0_C
        );
    }
}

/// Energy balance of the wire: m·cp·ΔT = ∫ i²Rc dt − ∫ h·Ac·(T − Ta) dt, per metre.
#[test]
fn energy_balance() {
    let i = 0.25;
    let traj = open_loop(800, |k| if k < 400 { i } else { 0.0 });
    let p = Params::default().wire;
    let d = p.derive();
    let (mut q_in, mut q_out) = (0.0, 0.0);
    for (k, w) in traj.windows(2).enumerate() {
        let ik = if k < 400 { i } else { 0.0 };
        q_in += ik * ik * p.rc * TS;
        // trapezoid on the convective loss
        q_out += p.h * d.surface * 0.5 * ((w[0].plant.x[0] - p.ta) + (w[1].plant.x[0] - p.ta)) * TS;
    }
    let stored = d.mass * p.cp * (traj.last().unwrap().plant.x[0] - p.ta);
    let err = (q_in - q_out - stored).abs() / q_in;
    assert!(
        err < 1e-4,
        "energy balance off by {err:.2e} of the input ({q_in} J/m)"
    );
}

/// A slow heating/cooling cycle: at equal temperature the two branches give different R.
#[test]
fn hysteresis_loop() {
    let n = 8000; // 40 s
    let current = |k: usize| 0.2 - 0.2 * (2.0 * std::f64::consts::PI * k as f64 * TS / 40.0).cos();
    let traj = open_loop(n, current);
    let t_probe = 75.0 + T0_C; // inside both bands at the loop's stresses
    let mut r_heat = None;
    let mut r_cool = None;
    for w in traj.windows(2) {
        let (a, b) = (w[0].plant.x[0], w[1].plant.x[0]);
        if a < t_probe && b >= t_probe && r_heat.is_none() {
            r_heat = Some(w[1].plant.x[3]);
        }
        if a > t_probe && b <= t_probe {
            r_cool = Some(w[1].plant.x[3]);
        }
    }
    let (rh, rc) = (
        r_heat.expect("heated past 75 degC"),
        r_cool.expect("cooled past 75 degC"),
    );
    assert!(
        rh - rc > 0.3,
        "no hysteresis: R heating {rh}, R cooling {rc} at 75 degC"
    );
}

/// Convergence under substep refinement (§1.7), against n_sub = 200 over a 12 s run
/// with pulses and a slack event. Past n_sub = 2 the error is set by the non-smooth
/// events (branch switches at substep boundaries), not by RK4's h⁴, so the check is:
/// refining from 2 helps, every n_sub ≥ 5 is within 0.01 deg, and n_sub = 1 (one RK4
/// step per 5 ms, beyond the stability limit of the −720 1/s damper mode) diverges.
#[test]
fn substep_convergence() {
    let run = |n_sub: i32| -> Option<Vec<f64>> {
        let mut m = fmi2::values::start_model::<SmaFingerPlant>();
        m.plant.p.n_sub = n_sub;
        m.initialize().unwrap();
        let mut ev = Events::new();
        let mut th = Vec::new();
        for k in 0..2400 {
            m.current = if k < 400 {
                0.25
            } else if k < 1200 {
                0.0
            } else {
                0.15
            };
            m.slack = if (1800..2000).contains(&k) { 0.2 } else { 0.0 };
            m.do_step(k as f64 * TS, TS, &mut ev).ok()?;
            th.push(m.plant.x[1].to_degrees());
        }
        Some(th)
    };
    let reference = run(200).unwrap();
    let err = |n| {
        run(n)
            .unwrap()
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (e2, e5, e10, e50) = (err(2), err(5), err(10), err(50));
    assert!(
        e5 < e2 && e10 < e2 && e50 < e2,
        "refining from n_sub = 2 ({e2}) must help: {e5} {e10} {e50}"
    );
    for (n, e) in [(5, e5), (10, e10), (50, e50)] {
        assert!(e < 0.01, "n_sub = {n}: max error {e} deg");
    }
    let diverged = match run(1) {
        None => true,
        Some(th) => th.iter().any(|v| v.abs() > 1e3),
    };
    assert!(
        diverged,
        "n_sub = 1 should be unstable (5 ms > 3.9 ms RK4 limit)"
    );
}

/// The branch logic: heating from rest enters the heating branch, cooling the cooling branch.
#[test]
fn branch_modes() {
    let mut m = fmi2::values::start_model::<SmaFingerPlant>();
    m.initialize().unwrap();
    let u = m.plant.held(0.3, 0.0, 0.0, 0.0);
    assert_eq!(m.plant.eval(&m.plant.x, &u).mode, Mode::Heating);
    m.plant.x[0] += 50.0;
    let u0 = m.plant.held(0.0, 0.0, 0.0, 0.0);
    assert_eq!(m.plant.eval(&m.plant.x, &u0).mode, Mode::Cooling);
}

/// Every §1.10 rule refuses what it should, and names the parameter.
#[test]
fn validation_rules() {
    let base = Params::default();
    assert!(base.validate().is_ok());
    let wire = |f: &dyn Fn(&mut fmu_plant::physics::WireParams)| {
        let mut p = base;
        f(&mut p.wire);
        p
    };
    let cases: Vec<(&str, Params)> = vec![
        ("h", wire(&|w| w.h = -1.0)),
        ("d", wire(&|w| w.d = f64::NAN)),
        ("d", wire(&|w| w.d = 0.0)),
        ("L0", wire(&|w| w.l0 = 0.0)),
        ("Rc", wire(&|w| w.rc = -1.0)),
        ("rho", wire(&|w| w.rho = 0.0)),
        ("cp", wire(&|w| w.cp = 0.0)),
        ("CA", wire(&|w| w.ca = 0.0)),
        ("CM", wire(&|w| w.cm = -1.0)),
        ("E", wire(&|w| w.e = 0.0)),
        ("r", Params { r: 0.0, ..base }),
        ("r_l", Params { r_l: 0.0, ..base }),
        ("J0", Params { j0: 0.0, ..base }),
        ("c", Params { c: 0.0, ..base }),
        ("L_m", Params { l_m: 0.0, ..base }),
        ("g", Params { g: 0.0, ..base }),
        (
            "tau_delta",
            Params {
                tau_delta: 0.0,
                ..base
            },
        ),
        ("i_max", wire(&|w| w.i_max = 0.0)),
        ("Af", wire(&|w| w.af = base.wire.a_s)),
        ("Ms", wire(&|w| w.ms = base.wire.mf)),
        ("As", wire(&|w| w.a_s = base.wire.mf - 1.0)),
        ("Ta", wire(&|w| w.ta = base.wire.mf)),
        ("Omega", wire(&|w| w.omega = 0.0)),
        ("F_l0", Params { f_l0: 0.0, ..base }),
        ("k_s", Params { k_s: -1.0, ..base }),
        ("d", wire(&|w| w.d = 0.1)),
        ("L0", wire(&|w| w.l0 = 340.0)),
        ("-Omega/E", wire(&|w| w.omega = -1e8)),
        ("sigma_ref", Params { f_l0: 20.0, ..base }),
        ("n_sub", Params { n_sub: 0, ..base }),
        (
            "n_sub",
            Params {
                n_sub: 10001,
                ..base
            },
        ),
        ("Theta", wire(&|w| w.theta_t = f64::INFINITY)),
    ];
    for (name, p) in cases {
        let e = p.validate().expect_err(name);
        assert!(e.contains(name), "message for {name} does not name it: {e}");
    }
}

/// A finger left at rest must not drift into subnormal numbers (50x slower arithmetic):
/// every state value is zero or normal at every step of a 60 s run.
#[test]
fn no_subnormal_states_at_rest() {
    let traj = open_loop(12000, |k| if k < 400 { 0.25 } else { 0.0 });
    for (k, m) in traj.iter().enumerate() {
        for v in m.plant.x {
            assert!(
                v == 0.0 || v.abs() >= f64::MIN_POSITIVE,
                "subnormal {v:e} at k = {k}"
            );
        }
    }
}
