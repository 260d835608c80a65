//! The C controller computes what the Rust controller computes: the two differ only in the
//! last bits of pow, exp, tanh (glibc's against the libm crate's), so the trajectories must
//! agree to 1e-9 relative. Run with --nocapture for the figures. The plant's agreement is
//! in agree_plant.rs: fmu-plant and fmu-controller both export the fmi2* C symbols, so
//! one test binary cannot link both.

mod common;

use cbench::{CController, Kind, Status};
use common::{Worst, RTOL};
use fmi2::{Events, Model};
use fmu_controller::law::{Controller, Gains, RefTuple, KIND_ANFTSMC, KIND_ESMC};
use fmu_controller::AnftsmcController;
use std::f64::consts::PI;

const TS: f64 = 0.005;

/// §8.2's bypass reference (deg) and its derivatives at t.
fn reference(t: f64) -> RefTuple {
    let w = 2.0 * PI / 25.0;
    [
        7.5 * (w * t).cos() + 12.5,
        -7.5 * w * (w * t).sin(),
        -7.5 * w * w * (w * t).cos(),
        7.5 * w * w * w * (w * t).sin(),
    ]
}

/// §8.2's scripted (y_k, r_k, bypass tuple) in degrees.
fn scripted(prefilter: bool, k: usize) -> (f64, f64, RefTuple) {
    let t = k as f64 * TS;
    if prefilter {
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

const CASES: [(Kind, bool); 4] = [
    (Kind::Anftsmc, true),
    (Kind::Anftsmc, false),
    (Kind::Esmc, true),
    (Kind::Esmc, false),
];

fn name(kind: Kind, prefilter: bool) -> String {
    let k = if kind == Kind::Anftsmc {
        "ANFTSMC"
    } else {
        "ESMC"
    };
    let m = if prefilter { "pre-filter" } else { "bypass" };
    format!("{k}/{m}")
}

fn rust_kind(kind: Kind) -> i32 {
    match kind {
        Kind::Anftsmc => KIND_ANFTSMC,
        Kind::Esmc => KIND_ESMC,
    }
}

/// The check values of tests/data/check_values_9_controller.tsv (the spec's §8.2 table): (kind, mode, k, [u, u_raw, s, θ̂1..4]).
fn spec_table() -> Vec<(String, String, usize, Vec<f64>)> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/check_values_9_controller.tsv"
    );
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            let v = f[3..].iter().map(|s| s.parse().unwrap()).collect();
            (f[0].into(), f[1].into(), f[2].parse().unwrap(), v)
        })
        .collect()
}

/// The law in degrees over §8.2's 400 samples, sample by sample against law::Controller,
/// and the C values against the spec's table.
#[test]
fn controller_law_8_2() {
    let table = spec_table();
    let mut spec = Worst::default();
    for (kind, prefilter) in CASES {
        let case = &*name(kind, prefilter);
        let g = Gains {
            kind: rust_kind(kind),
            use_prefilter: prefilter,
            ..Gains::default()
        };
        let mut rs = Controller::new(g);
        let mut cs = CController::new();
        let (y0, _, r0) = scripted(prefilter, 0);
        rs.init(y0, r0);
        cs.law_init(kind, prefilter, y0, r0);
        let (mut u, mut other) = (Worst::default(), Worst::default());
        for k in 0..=400 {
            if k > 0 {
                let (y, r, rt) = scripted(prefilter, k - 1);
                rs.step(y, r, rt);
                cs.law_step(y, r, rt);
            }
            let at = |n: String| move || format!("{case} k = {k}: {n}");
            // u, u_raw are in A (a few mA), s and θ̂ in degrees
            u.check(cs.u(), rs.u, 1e-3, &at("u".into()));
            other.check(cs.u_raw(), rs.diag.u_raw, 1e-3, &at("u_raw".into()));
            other.check(cs.s(), rs.diag.s, 1e-3, &at("s".into()));
            for (i, (c, r)) in cs.xhat().iter().zip(rs.xhat).enumerate() {
                other.check(*c, r, 1e-3, &at(format!("theta{}_hat", i + 1)));
            }
            let (kn, mn) = case.split_once('/').unwrap();
            for (_, _, _, v) in table
                .iter()
                .filter(|(a, b, n, _)| a == kn && b == mn && *n == k)
            {
                let got = [cs.u(), cs.u_raw(), cs.s()].into_iter().chain(cs.xhat());
                for (g, w) in got.zip(v) {
                    // the table has 10 significant digits: 1e-9 relative plus the
                    // spec's 1e-12 absolute (§8.2)
                    let err = (g - w).abs();
                    assert!(
                        err <= RTOL * w.abs() + 1e-12,
                        "{case} k = {k}: C {g:.12e}, table {w:.12e}"
                    );
                    spec.rel = spec.rel.max(err / w.abs().max(1e-3));
                    spec.n += 1;
                }
            }
        }
        println!("law {case}: u {u}; u_raw, s, theta_hat {other}");
    }
    assert_eq!(spec.n, 64 * 7);
    println!(
        "C against the spec's table: {} values, worst {:.2e}",
        spec.n, spec.rel
    );
}

/// The FMU level (SI inputs, rad → deg inside, one 5 ms doStep), against the FMU's model
/// AnftsmcController: §8.2's scripted input converted to rad, and the benchmark's input
/// (theta_ref = 0.35 rad, theta_meas = 0.3·sin(k·1e-4) rad changed every 50 steps).
#[test]
fn controller_fmu_do_step() {
    for (kind, prefilter) in CASES {
        let case = name(kind, prefilter);
        let mut rs = fmi2::values::start_model::<AnftsmcController>();
        rs.c.g.kind = rust_kind(kind);
        rs.c.g.use_prefilter = prefilter;
        rs.validate().unwrap();
        let (y0, _, r0) = scripted(prefilter, 0);
        let rad = |v: RefTuple| v.map(f64::to_radians);
        rs.theta_meas = y0.to_radians();
        [rs.theta_ref, rs.dtheta_ref, rs.ddtheta_ref, rs.dddtheta_ref] = rad(r0);
        rs.initialize().unwrap();
        let mut cs = CController::new();
        assert_eq!(
            cs.init(kind, prefilter, y0.to_radians(), rad(r0)),
            Status::Ok
        );
        let mut ev = Events::new();
        let mut u = Worst::default();
        for k in 0..400 {
            // bypass: the derivatives were set at initialisation; theta_ref follows r(t)
            let (y, r, _) = scripted(prefilter, k);
            rs.theta_meas = y.to_radians();
            rs.theta_ref = r.to_radians();
            rs.do_step(k as f64 * TS, TS, &mut ev).unwrap();
            assert_eq!(cs.step(y.to_radians(), r.to_radians()), Status::Ok);
            u.check(cs.u(), rs.c.u, 1e-3, &|| format!("{case} step {k}: u"));
        }
        println!("FMU {case}, scripted input: u {u}");
    }
    // the benchmark's input
    let mut rs = fmi2::values::start_model::<AnftsmcController>();
    rs.initialize().unwrap();
    rs.theta_ref = 0.35;
    let mut cs = CController::new();
    assert_eq!(cs.init(Kind::Anftsmc, true, 0.0, [0.0; 4]), Status::Ok);
    let mut ev = Events::new();
    let mut u = Worst::default();
    for k in 0..20_000u64 {
        if k.is_multiple_of(50) {
            rs.theta_meas = 0.3 * (k as f64 * 1e-4).sin();
        }
        rs.do_step(k as f64 * TS, TS, &mut ev).unwrap();
        assert_eq!(cs.step(rs.theta_meas, 0.35), Status::Ok);
        u.check(cs.u(), rs.c.u, 1e-3, &|| {
            format!("benchmark input, step {k}: u")
        });
    }
    println!("FMU ANFTSMC/pre-filter, benchmark input (20000 steps): u {u}");
}
