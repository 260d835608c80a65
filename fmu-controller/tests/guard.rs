//! The thermal guard (docs/model-reference.md §2.12): the estimate T̂ against the heat
//! balance integrated independently, the limit held, the u_min floor, the guard off, and
//! its validation rules.

use fmu_controller::law::*;
use std::f64::consts::PI;

const TA: f64 = 297.15;

/// The plant's wire, computed here independently of law.rs.
struct Wire {
    rc: f64,
    h_ac: f64,
    m_cp: f64,
}

fn wire() -> Wire {
    let d = 1.0e-4;
    Wire {
        rc: 126.0,
        h_ac: 150.0 * PI * d,
        m_cp: 6450.0 * PI * d * d / 4.0 * 837.0,
    }
}

/// m·cp·Ṫ = i²·Rc − h·Ac·(T − Ta) over `t` seconds with i held: classical RK4, n steps.
fn rk4(w: &Wire, t0: f64, i: f64, t: f64, n: usize) -> f64 {
    let f = |x: f64| (i * i * w.rc - w.h_ac * (x - TA)) / w.m_cp;
    let dt = t / n as f64;
    let mut x = t0;
    for _ in 0..n {
        let k1 = f(x);
        let k2 = f(x + 0.5 * dt * k1);
        let k3 = f(x + 0.5 * dt * k2);
        let k4 = f(x + dt * k3);
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    x
}

fn guarded(t_guard: f64) -> Gains {
    let g = Gains {
        t_guard,
        ..Gains::default()
    };
    g.validate().unwrap();
    g
}

/// The guard's defaults are the plant's wire, bit for bit.
#[test]
fn defaults_are_the_plants_wire() {
    let g = Gains::default();
    assert_eq!(g.t_guard, f64::INFINITY);
    assert_eq!((g.rc, g.h, g.cp, g.ta), (126.0, 150.0, 837.0, TA));
    let plant = sma_physics::wire::WireParams {
        d: 1.0e-4,
        rho: 6450.0,
        ..sma_physics::wire::WireParams::UNSET
    }
    .derive();
    assert_eq!(g.ac.to_bits(), plant.surface.to_bits());
    assert_eq!(g.m_wire.to_bits(), plant.mass.to_bits());
    // the kelvin plausibility floor of Ta is the temperatures' `min` in the XML
    let at = |ta: f64| {
        Gains {
            ta,
            ..Gains::default()
        }
        .validate()
    };
    assert!(at(fmi2::md::units::T_MIN_K).is_ok());
    assert!(at(fmi2::md::units::T_MIN_K - 1e-9)
        .unwrap_err()
        .contains("looks like degC given as K"));
}

/// Test 1: T̂ over a sequence of held currents against RK4 of the heat balance (100 substeps a
/// sample), relative error of the temperature rise ≤ 1e-9.
#[test]
fn estimate_is_the_exact_heat_balance() {
    let w = wire();
    let mut c = Controller::new(Gains::default());
    c.init(0.0, [0.0; 4]);
    assert_eq!(c.t_hat, TA);
    let currents = [0.4, 0.0, 0.25, 0.1, 0.35, 0.0, 0.05, 0.3];
    let mut exact = TA;
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for (j, &i) in currents.iter().enumerate() {
        for k in 0..(150 + 97 * j) {
            exact = rk4(&w, exact, i, c.g.ts, 100);
            c.t_hat = c.t_hat_after(i);
            let err = (c.t_hat - exact).abs();
            let rise = (exact - TA).abs().max(1.0);
            worst = worst.max(err);
            peak = peak.max(exact);
            assert!(
                err <= 1e-9 * rise,
                "i = {i} A, sample {k}: T_hat = {}, exact {exact}",
                c.t_hat
            );
        }
    }
    assert!(peak > TA + 100.0, "the run must heat the wire: peak {peak}");
    println!("worst |T_hat - exact| = {worst:e} K, peak {peak} K");
}

/// The estimate inside the controller's step is the update with the controller's own
/// output (guarded), also when the observer is fed `current_applied`.
#[test]
fn step_updates_the_estimate_with_the_commanded_current() {
    for use_current_input in [false, true] {
        let mut c = Controller::new(Gains {
            use_current_input,
            ..guarded(TA + 60.0)
        });
        c.init(0.0, [0.0; 4]);
        for k in 0..3000 {
            let (prev, u) = (c, c.u);
            let applied = if use_current_input { 0.1 } else { u };
            c.step_applied(0.0, 0.0, [30.0, 0.0, 0.0, 0.0], applied);
            let want = prev.t_hat_after(u);
            assert_eq!(c.t_hat.to_bits(), want.to_bits(), "sample {k}");
        }
    }
}

/// A demanding reference (30 deg above the measurement): u_max heats towards Ta + 428 K.
fn demanding(c: &mut Controller, n: usize, mut each: impl FnMut(usize, &Controller)) {
    c.init(0.0, [30.0, 0.0, 0.0, 0.0]);
    each(0, c);
    for k in 1..=n {
        c.step(0.0, 30.0, [30.0, 0.0, 0.0, 0.0]);
        each(k, c);
    }
}

/// Test 2: With T_guard = Ta + 60 K, T̂ reaches T_guard and stays there (within 1e-9 K) while
/// the guard is active; it never exceeds T_guard + 1e-9 K.
#[test]
fn guard_holds_the_estimate_at_the_limit() {
    let t_guard = TA + 60.0;
    let mut c = Controller::new(guarded(t_guard));
    let (mut reached, mut active, mut worst_above) = (None, 0, f64::NEG_INFINITY);
    demanding(&mut c, 8000, |k, c| {
        worst_above = worst_above.max(c.t_hat - t_guard);
        assert!(c.t_hat <= t_guard + 1e-9, "sample {k}: T_hat = {}", c.t_hat);
        assert!(c.u >= c.g.u_min && c.u <= c.g.u_max);
        if c.guard_active {
            active += 1;
            // the guard reduced u below what the law gave
            assert!(c.u < c.diag.u_raw.max(c.g.u_min).min(c.g.u_max));
            // and the end of the sample lands on the limit
            assert!((c.t_hat_after(c.u) - t_guard).abs() <= 1e-9, "sample {k}");
        } else {
            assert_eq!(c.u, c.diag.u_raw.max(c.g.u_min).min(c.g.u_max));
        }
        if reached.is_none() && (c.t_hat - t_guard).abs() <= 1e-9 {
            reached = Some(k);
        }
        if let Some(r) = reached {
            if k > r && c.guard_active {
                assert!((c.t_hat - t_guard).abs() <= 1e-9, "sample {k}: {}", c.t_hat);
            }
        }
    });
    let r = reached.expect("T_hat never reached T_guard");
    assert!(active > 1000, "guard active in only {active} samples");
    // held at the limit: the current settles where T∞ = T_guard
    let w = wire();
    let i_hold = ((t_guard - TA) * w.h_ac / w.rc).sqrt();
    assert!((c.u - i_hold).abs() < 1e-9 * i_hold, "u = {}", c.u);
    println!("reached T_guard at sample {r}; worst T_hat - T_guard = {worst_above:e} K");
}

/// Test 3: Off (the default, +INF): u is exactly clip(u_raw), the flag stays false, and the
/// whole controller (observer, pre-filter, diagnostics) evolves as with a guard that
/// never limits (a limit no current reaches). The check values of tests/law.rs pass
/// unchanged besides.
#[test]
fn guard_off_changes_nothing() {
    for kind in [KIND_ANFTSMC, KIND_ESMC] {
        for use_prefilter in [false, true] {
            let g = Gains {
                kind,
                use_prefilter,
                ..Gains::default()
            };
            assert_eq!(g.t_guard, f64::INFINITY);
            let mut off = Controller::new(g);
            let mut far = Controller::new(Gains {
                t_guard: 1e300,
                ..g
            });
            off.init(0.0, [30.0, 0.0, 0.0, 0.0]);
            far.init(0.0, [30.0, 0.0, 0.0, 0.0]);
            for k in 0..20_000 {
                let t = k as f64 * 0.005;
                let y = 10.0 * (0.3 * t).sin();
                let r = 20.0 + 10.0 * (0.1 * t).cos();
                let rt = [r, -(0.1 * t).sin(), -0.1 * (0.1 * t).cos(), 0.0];
                off.step(y, r, rt);
                far.step(y, r, rt);
                assert!(!off.guard_active);
                let clip = off.diag.u_raw.max(off.g.u_min).min(off.g.u_max);
                assert_eq!(off.u.to_bits(), clip.to_bits());
                let strip = |c: &Controller| Controller {
                    g: Gains::default(),
                    k: Invariants::default(),
                    ..*c
                };
                assert_eq!(strip(&off), strip(&far), "sample {k}");
            }
            // the estimate still runs (T_hat is an output) and went far above any guard
            assert!(off.t_hat > TA + 60.0, "T_hat = {}", off.t_hat);
        }
    }
}

/// Test 4: i* = 0 and the u_min floor: with u_min > 0 the output never goes below u_min,
/// even where the guard wants less (then T̂ may pass T_guard: documented).
#[test]
fn i_star_zero_and_the_u_min_floor() {
    // hotter than the limit: even 0 A cannot bring T̂ to T_guard in one sample
    let mut c = Controller::new(Gains {
        u_min: 0.05,
        use_prefilter: false,
        ..guarded(TA + 30.0)
    });
    c.init(0.0, [30.0, 0.0, 0.0, 0.0]);
    c.t_hat = TA + 40.0;
    assert_eq!(c.i_star(), 0.0);
    c.step(0.0, 30.0, [30.0, 0.0, 0.0, 0.0]);
    assert_eq!(c.u, 0.05);
    assert!(c.guard_active);
    // u_min = 0 lets i* = 0 through: the estimate then decays exactly as the balance at 0 A
    let mut z = Controller::new(Gains {
        use_prefilter: false,
        ..guarded(TA + 30.0)
    });
    z.init(0.0, [30.0, 0.0, 0.0, 0.0]);
    z.t_hat = TA + 40.0;
    z.step(0.0, 30.0, [30.0, 0.0, 0.0, 0.0]);
    assert_eq!(z.u, 0.0);
    assert!(z.guard_active);
    // and the next sample's estimate is the balance at the 0 A just commanded
    let before = z.t_hat;
    z.step(0.0, 30.0, [30.0, 0.0, 0.0, 0.0]);
    let exact = rk4(&wire(), before, 0.0, z.g.ts, 100);
    assert!((z.t_hat - exact).abs() < 1e-9, "{} vs {exact}", z.t_hat);
    assert!(z.t_hat < before);
    // a limit below what u_min holds: never below u_min, over a long run
    let mut f = Controller::new(Gains {
        u_min: 0.05,
        ..guarded(TA + 1.0)
    });
    let mut limited = 0;
    demanding(&mut f, 20_000, |k, c| {
        assert!(c.u >= 0.05, "sample {k}: u = {}", c.u);
        limited += c.guard_active as usize;
    });
    assert!(limited > 0);
    // T∞(u_min) = Ta + 6.7 K: the floor wins over the guard
    assert!(f.u == 0.05 && f.t_hat > TA + 1.0 + 1e-9);
}

/// The guard releases when the demand falls: T_guard lowered below T̂ (tunable) gives
/// u = u_min until T̂ is back at the limit, then the holding current.
#[test]
fn lowering_the_limit_while_hot() {
    let mut c = Controller::new(guarded(TA + 60.0));
    demanding(&mut c, 4000, |_, _| {});
    assert!((c.t_hat - (TA + 60.0)).abs() < 1e-9);
    c.g.t_guard = TA + 30.0;
    c.derive();
    let mut zero = 0;
    for _ in 0..4000 {
        c.step(0.0, 30.0, [30.0, 0.0, 0.0, 0.0]);
        assert!(c.t_hat <= TA + 60.0 + 1e-9);
        if c.u == 0.0 {
            zero += 1;
        }
    }
    assert!(zero > 10, "i* = 0 for {zero} samples");
    assert!((c.t_hat - (TA + 30.0)).abs() < 1e-9 && c.guard_active);
}

/// Test 5: The guard's validation rules, each refusing with a message that names it.
#[test]
fn guard_validation_rules() {
    let b = Gains::default();
    assert!(b.validate().is_ok());
    assert!(guarded(373.15).validate().is_ok());
    let cases: [(&str, &str, Gains); 14] = [
        (
            "T_guard",
            "INF",
            Gains {
                t_guard: f64::NAN,
                ..b
            },
        ),
        (
            "T_guard",
            "T_guard is in K",
            Gains {
                t_guard: 150.0,
                ..b
            },
        ),
        ("T_guard", "above the ambient", Gains { t_guard: TA, ..b }),
        (
            "T_guard",
            "above the ambient",
            Gains {
                t_guard: f64::NEG_INFINITY,
                ..b
            },
        ),
        ("Ta", "degC given as K", Gains { ta: 24.0, ..b }),
        (
            "Ta",
            "finite",
            Gains {
                ta: f64::INFINITY,
                ..b
            },
        ),
        ("Rc", "> 0", Gains { rc: -126.0, ..b }),
        ("Rc", "finite", Gains { rc: f64::NAN, ..b }),
        ("h", "> 0", Gains { h: 0.0, ..b }),
        ("Ac", "> 0", Gains { ac: -1e-4, ..b }),
        ("m_wire", "> 0", Gains { m_wire: 0.0, ..b }),
        (
            "cp",
            "finite",
            Gains {
                cp: f64::INFINITY,
                ..b
            },
        ),
        ("cp", "> 0", Gains { cp: -837.0, ..b }),
        // Ts/tau underflows: e = 1, no current can be solved for
        (
            "tau",
            "time constant",
            Gains {
                m_wire: 1e9,
                cp: 1e9,
                h: 1e-9,
                ..b
            },
        ),
    ];
    for (name, rule, g) in cases {
        let e = g.validate().expect_err(name);
        assert!(e.contains(name), "message for {name} does not name it: {e}");
        assert!(
            e.contains(rule),
            "message for {name} does not say {rule:?}: {e}"
        );
    }
}
