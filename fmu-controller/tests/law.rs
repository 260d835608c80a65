//! docs/model-reference.md §9 check values sample by sample, and properties of the law.

use fmu_controller::law::*;
use std::f64::consts::PI;

const TS: f64 = 0.005;

fn reference(t: f64) -> RefTuple {
    let w = 2.0 * PI / 25.0;
    [
        7.5 * (w * t).cos() + 12.5,
        -7.5 * w * (w * t).sin(),
        -7.5 * w * w * (w * t).cos(),
        7.5 * w * w * w * (w * t).sin(),
    ]
}

fn scripted(mode: &str, k: usize) -> (f64, f64, RefTuple) {
    let t = k as f64 * TS;
    if mode == "pre-filter" {
        let mut y = if k < 20 { 0.0 } else { 2.0 * (t - 0.1) };
        if k >= 200 {
            y += 1.0;
        }
        (y, 10.0, [0.0; 4])
    } else {
        let rt = reference(t);
        (rt[0] - if k < 200 { 0.5 } else { 0.25 }, rt[0], rt)
    }
}

/// (after-init, after call 1, ..., after call 400) for one case.
fn run(kind: &str, mode: &str) -> Vec<Controller> {
    let g = Gains {
        kind: if kind == "ESMC" {
            KIND_ESMC
        } else {
            KIND_ANFTSMC
        },
        use_prefilter: mode == "pre-filter",
        ..Gains::default()
    };
    g.validate().unwrap();
    let mut c = Controller::new(g);
    let (y0, _, r0) = scripted(mode, 0);
    c.init(y0, r0);
    let mut out = vec![c];
    for k in 0..400 {
        let (y, r, rt) = scripted(mode, k);
        c.step(y, r, rt);
        out.push(c);
    }
    out
}

fn table(name: &str) -> Vec<Vec<String>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/data/");
    std::fs::read_to_string(format!("{path}{name}"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split('\t').map(str::to_owned).collect())
        .collect()
}

fn check(got: f64, want: f64, what: &str, worst: &mut f64) {
    let err = (got - want).abs();
    let rel = if want.abs() > 1e-3 {
        err / want.abs()
    } else {
        err
    };
    *worst = worst.max(rel);
    assert!(
        err <= 1e-9 * want.abs() + 1e-12,
        "{what}: got {got:.13e}, want {want:.13e}"
    );
}

#[test]
fn controller_check_values() {
    let mut worst = 0.0;
    let mut rows = 0;
    for row in table("check_values_9_controller.tsv") {
        let (kind, mode, k) = (&row[0], &row[1], row[2].parse::<usize>().unwrap());
        let v: Vec<f64> = row[3..].iter().map(|s| s.parse().unwrap()).collect();
        let c = run(kind, mode)[k];
        let what = |n: &str| format!("{kind}/{mode} k={k} {n}");
        check(c.u, v[0], &what("u"), &mut worst);
        check(c.diag.u_raw, v[1], &what("u_raw"), &mut worst);
        check(c.diag.s, v[2], &what("s"), &mut worst);
        for i in 0..4 {
            check(
                c.xhat[i],
                v[3 + i],
                &what(&format!("theta{}_hat", i + 1)),
                &mut worst,
            );
        }
        rows += 1;
    }
    for row in table("check_values_9_controller_parts.tsv") {
        let (kind, mode, k) = (&row[0], &row[1], row[2].parse::<usize>().unwrap());
        let v: Vec<f64> = row[3..].iter().map(|s| s.parse().unwrap()).collect();
        let d = run(kind, mode)[k].diag;
        let what = |n: &str| format!("{kind}/{mode} k={k} {n}");
        for (got, want, n) in [
            (d.e_theta, v[0], "e_theta"),
            (d.e_omega, v[1], "e_omega"),
            (d.e_a, v[2], "e_a"),
            (d.u_eq, v[3], "u_eq"),
            (d.u_sw, v[4], "u_sw"),
            (d.u_d, v[5], "u_d"),
        ] {
            check(got, want, &what(n), &mut worst);
        }
        rows += 1;
    }
    assert_eq!(rows, 64 + 16);
    println!("8.2: {rows} rows, worst relative deviation {worst:.2e}");
}

#[test]
fn vgeso_gain_bounds() {
    let c = Controller::new(Gains::default());
    let top = 0.4f64.exp();
    for e in [-1e9, -10.0, -0.1, -1e-9, 0.0, 1e-12, 0.05, 0.1, 3.0, 1e300] {
        let g = c.observer_gain(e);
        assert!((1.0..=top).contains(&g), "g({e}) = {g}");
    }
    assert_eq!(c.observer_gain(0.0), top);
    let leso = Controller::new(Gains {
        kind: KIND_ESMC,
        ..Gains::default()
    });
    assert_eq!(leso.observer_gain(0.7), 1.0);
}

/// On a synthetic third-order signal (a smooth chirp-free sinusoid) with no input, the
/// observer's angle and rate estimates converge to the true ones.
#[test]
fn observer_converges() {
    for kind in [KIND_ANFTSMC, KIND_ESMC] {
        let mut c = Controller::new(Gains {
            kind,
            u_max: 1e-300,
            u_min: 0.0,
            ..Gains::default()
        });
        let f = |t: f64| 10.0 * (0.5 * t).sin() + 2.0 * t;
        let df = |t: f64| 5.0 * (0.5 * t).cos() + 2.0;
        c.init(f(0.0), [0.0; 4]);
        c.u = 0.0;
        for k in 0..4000 {
            let t = k as f64 * TS;
            c.step(f(t), 0.0, [0.0; 4]);
            c.u = 0.0; // observe only: no input enters the plant model
        }
        // after consuming y_k the estimate is the one-step prediction for t_{k+1}
        let t = 4000.0 * TS;
        assert!(
            (c.xhat[0] - f(t)).abs() < 1e-3,
            "kind {kind}: theta1 {} vs {}",
            c.xhat[0],
            f(t)
        );
        assert!(
            (c.xhat[1] - df(t)).abs() < 0.05,
            "kind {kind}: theta2 {} vs {}",
            c.xhat[1],
            df(t)
        );
    }
}

#[test]
fn sat_continuous_at_boundary() {
    for reading in [SAT_PRODUCT, SAT_EXPONENT] {
        for sd in [0.01, 0.1, 1.0] {
            for sign in [-1.0, 1.0] {
                let s = sign * sd;
                let inside = sat(s, 2.0, sd, reading);
                let outside = sat(s * (1.0 + 1e-12), 2.0, sd, reading);
                assert!(
                    (inside - outside).abs() <= 1e-9 * inside.abs(),
                    "reading {reading} sd {sd}: {inside} vs {outside}"
                );
            }
        }
        assert_eq!(sat(0.0, 2.0, 0.1, reading), 0.0);
    }
    // the exponent reading's cap keeps it finite
    assert!(sat(1e6, 2.0, 0.1, SAT_EXPONENT).is_finite());
    assert_eq!(sat(1e6, 2.0, 0.1, SAT_EXPONENT), 30f64.exp());
}

#[test]
fn spow_and_sgn() {
    assert_eq!(spow(-8.0, 1.0 / 3.0), -2.0);
    assert_eq!(spow(0.0, 0.3), 0.0);
    assert_eq!(spow(-0.0, 2.8), 0.0);
    assert!((spow(-2.0, 2.8) + 2f64.powf(2.8)).abs() < 1e-15);
    assert_eq!(sgn(0.0), 0.0);
    assert_eq!(sgn(-3.0), -1.0);
    // the law's form x·|x|^(β−1) agrees with spow to rounding, across the errors a finger sees
    for &x in &[-400.0, -3.7, -1e-3, 1e-9, 0.2, 7.5, 360.0] {
        for &b in &[1.4, 2.15, 2.8] {
            let shared = x * sma_physics::math::powf(f64::abs(x), b - 1.0);
            assert!(
                (shared - spow(x, b)).abs() <= 4.0 * f64::EPSILON * spow(x, b).abs(),
                "{x} {b}"
            );
        }
    }
    // the boundary layer's constant is the bits of tanh(1) the law computed before
    assert_eq!(TANH_1.to_bits(), sma_physics::math::tanh(1.0).to_bits());
}

/// No NaN for any finite input, including errors of exactly zero.
#[test]
fn finite_for_finite_inputs() {
    let vals = [0.0, -0.0, 1e-300, -1e-300, 1e-6, -3.0, 45.0, 1e6, -1e6];
    for kind in [KIND_ANFTSMC, KIND_ESMC] {
        for reading in [SAT_PRODUCT, SAT_EXPONENT] {
            for src in [ETHETA_MEASUREMENT, ETHETA_OBSERVER] {
                for &y in &vals {
                    for &r in &vals {
                        let mut c = Controller::new(Gains {
                            kind,
                            sat_reading: reading,
                            etheta_source: src,
                            ..Gains::default()
                        });
                        c.init(y, [r, 0.0, 0.0, 0.0]);
                        for _ in 0..3 {
                            c.step(y, r, [r, 0.0, 0.0, 0.0]);
                            assert!(
                                c.u.is_finite() && c.diag.u_raw.is_finite() && c.diag.s.is_finite(),
                                "y={y} r={r}"
                            );
                            assert!((0.0..=0.4).contains(&c.u));
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn validation_rules() {
    let b = Gains::default();
    assert!(b.validate().is_ok());
    let cases = [
        ("beta3", Gains { beta3: 2.0, ..b }),
        ("beta3", Gains { beta3: 1.0, ..b }),
        ("beta1", Gains { beta1: 2.0, ..b }),
        ("k1", Gains { k1: 0.0, ..b }),
        ("l3", Gains { l3: -1.0, ..b }),
        ("c1", Gains { c1: 1.0, ..b }),
        ("c1", Gains { c1: 0.0, ..b }),
        ("psi", Gains { psi: 0.5, ..b }),
        (
            "g_hat",
            Gains {
                g_hat: f64::INFINITY,
                ..b
            },
        ),
        ("g_hat", Gains { g_hat: 0.0, ..b }),
        ("u_min", Gains { u_min: 0.5, ..b }),
        ("u_min", Gains { u_min: -0.1, ..b }),
        (
            "alpha2",
            Gains {
                alpha: [4.0, 0.0, 4.0, 1.0],
                ..b
            },
        ),
        ("eps_a", Gains { eps_a: 0.0, ..b }),
        ("vgeso_omega", Gains { omega: -0.1, ..b }),
        ("kind", Gains { kind: 2, ..b }),
        ("Ts", Gains { ts: 0.0, ..b }),
        ("omega_r", Gains { omega_r: 0.0, ..b }),
        ("K", Gains { k_esmc: 0.0, ..b }),
        (
            "s_delta",
            Gains {
                s_delta: f64::NAN,
                ..b
            },
        ),
        ("ea_min", Gains { ea_min: 0.0, ..b }),
        (
            "sat_reading",
            Gains {
                sat_reading: 5,
                ..b
            },
        ),
        (
            "etheta_source",
            Gains {
                etheta_source: -1,
                ..b
            },
        ),
    ];
    for (name, g) in cases {
        let e = g.validate().expect_err(name);
        assert!(e.contains(name), "message for {name} does not name it: {e}");
    }
}

/// Estimates decaying at rest stay zero or normal (no 50x slower subnormal arithmetic).
#[test]
fn no_subnormal_states_at_rest() {
    for kind in [KIND_ANFTSMC, KIND_ESMC] {
        let mut c = Controller::new(Gains {
            kind,
            ..Gains::default()
        });
        c.init(1.0, [0.0; 4]);
        for _ in 0..200_000 {
            c.step(1.0, 1.0, [0.0; 4]);
            for v in c.xhat.iter().chain(&c.z) {
                assert!(*v == 0.0 || v.abs() >= f64::MIN_POSITIVE, "subnormal {v:e}");
            }
        }
    }
}
