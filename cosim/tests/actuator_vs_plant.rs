//! The packaged SmaWireActuator alone, driven by the tendon motion and the current
//! recorded from a packaged SmaFingerPlant run, reproduces that run's wire to within the
//! first-order-hold error of the drive (docs/model-reference.md §8): the temperature exactly (the heat
//! balance does not see the motion), R and sigma with an error that falls linearly with
//! the drive's step. Through the importer, as any master would drive them.

use std::path::Path;
use std::rc::Rc;

use cosim::importer::{Fmu, Slave};
use cosim::system::TempDir;

fn load(name: &str, work: &Path) -> Rc<Fmu> {
    let dist = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist");
    Fmu::load(&dist.join(format!("{name}.fmu")), work).expect("dist/: run `smafmu build` first")
}

fn ready(f: &Rc<Fmu>, name: &str, set: &[(&str, f64)]) -> Slave {
    let mut s = Slave::new(f, name).unwrap();
    s.setup(0.0).unwrap();
    s.enter_init().unwrap();
    for (n, v) in set {
        s.set(n, *v).unwrap();
    }
    s.exit_init().unwrap();
    s
}

struct Drive {
    x: Vec<f64>,
    v: Vec<f64>,
    i: Vec<f64>,
    /// (T, R, sigma) at every sample.
    wire: Vec<[f64; 3]>,
}

/// The plant under u = 0.1 - 0.1 cos(2 pi t / 20) A for 20 s at step h, recording at every
/// sample the tendon motion r (theta + delta), r (omega + d delta/dt) and the wire.
fn plant_run(f: &Rc<Fmu>, h: f64) -> Drive {
    let mut p = ready(f, "plant", &[]);
    let r = p.get("r").unwrap();
    let (delta_pre, tau_delta) = (p.get("delta_pre").unwrap(), p.get("tau_delta").unwrap());
    let n = (20.0 / h).round() as usize;
    let mut d = Drive {
        x: vec![],
        v: vec![],
        i: vec![],
        wire: vec![],
    };
    for k in 0..=n {
        let t = k as f64 * h;
        let u = 0.1 - 0.1 * (2.0 * std::f64::consts::PI * t / 20.0).cos();
        let (theta, omega, delta) = (
            p.get("theta").unwrap(),
            p.get("omega").unwrap(),
            p.get("delta").unwrap(),
        );
        d.x.push(r * (theta + delta));
        d.v.push(r * (omega + (delta_pre - delta) / tau_delta));
        d.i.push(u);
        d.wire
            .push(["T_wire", "R_m", "sigma"].map(|n| p.get(n).unwrap()));
        if k < n {
            p.set("current", u).unwrap();
            p.do_step(t, h).unwrap();
        }
    }
    d
}

/// The actuator driven by a recording at step h: (max |dT|, max |dR|, max |dsigma| in MPa, its t).
fn replay(f: &Rc<Fmu>, d: &Drive, h: f64) -> (f64, f64, f64, f64) {
    let mut a = ready(f, "actuator", &[("x_tendon", d.x[0])]);
    let (mut dt, mut dr, mut ds, mut at) = (0.0f64, 0.0f64, 0.0f64, 0.0);
    for k in 0..d.x.len() {
        let w = ["T_wire", "R_m", "sigma"].map(|n| a.get(n).unwrap());
        dt = dt.max((w[0] - d.wire[k][0]).abs());
        dr = dr.max((w[1] - d.wire[k][1]).abs());
        let e = (w[2] - d.wire[k][2]).abs() / 1e6;
        if e > ds {
            ds = e;
            at = k as f64 * h;
        }
        if k + 1 < d.x.len() {
            a.set("current", d.i[k]).unwrap();
            a.set("x_tendon", d.x[k]).unwrap();
            a.set("v_tendon", d.v[k]).unwrap();
            a.do_step(k as f64 * h, h).unwrap();
        }
    }
    (dt, dr, ds, at)
}

#[test]
fn the_actuator_reproduces_the_plants_wire_within_the_hold_error() {
    let work = TempDir::new_in(None, "actuator").unwrap();
    let plant = load("SmaFingerPlant", &work.0);
    let act = load("SmaWireActuator", &work.0);
    let mut sigma = Vec::new();
    for h in [0.005, 0.001, 0.0005] {
        let d = plant_run(&plant, h);
        let (dt, dr, ds, at) = replay(&act, &d, h);
        println!(
            "drive step {:.1} ms: max |dT| = {dt:e} K, max |dR| = {dr:.4}, max |dsigma| = {ds:.2} MPa (at t = {at:.3} s)",
            h * 1e3
        );
        assert_eq!(dt, 0.0, "the heat balance does not see the motion");
        sigma.push((h, dr, ds));
    }
    let (_, dr5, ds5) = sigma[0];
    // docs/model-reference.md §8 gives these figures for this drive: 0.021 in R and 44 MPa at 5 ms,
    // then 8.7 MPa at 1 ms and 4.3 MPa at 0.5 ms
    assert!((dr5 - 0.021).abs() < 0.003, "max |dR| at 5 ms: {dr5}");
    assert!((ds5 - 44.0).abs() < 4.0, "max |dsigma| at 5 ms: {ds5} MPa");
    assert!(
        (sigma[1].2 - 8.7).abs() < 1.0,
        "at 1 ms: {} MPa",
        sigma[1].2
    );
    assert!(
        (sigma[2].2 - 4.3).abs() < 0.5,
        "at 0.5 ms: {} MPa",
        sigma[2].2
    );
    let ratio = sigma[1].2 / sigma[2].2;
    assert!(
        (ratio - 2.0).abs() < 0.2,
        "1 ms / 0.5 ms error ratio {ratio}: linear in the step"
    );
}

#[test]
fn slack_and_absurd_motion_are_defined() {
    let work = TempDir::new_in(None, "actuator-bad").unwrap();
    let act = load("SmaWireActuator", &work.0);
    let mut a = ready(&act, "actuator", &[]);
    // the tendon pushed 5 mm the other way: the wire goes slack, sigma = 0
    a.set("x_tendon", 0.005).unwrap();
    a.do_step(0.0, 0.005).unwrap();
    assert_eq!(
        (
            a.get("sigma").unwrap(),
            a.get("F_wire").unwrap(),
            a.get("taut").unwrap()
        ),
        (0.0, 0.0, 0.0)
    );
    // the largest motion the inputs accept: finite outputs, and a warning
    a.set("x_tendon", -1.0).unwrap();
    a.set("v_tendon", 100.0).unwrap();
    assert!(
        a.do_step(0.005, 0.005).unwrap(),
        "fmi2Warning for a motion beyond 10 % of the wire"
    );
    assert!(a.take_warnings().iter().any(|w| w.contains("beyond 10 %")));
    for n in ["F_wire", "T_wire", "R_m", "sigma"] {
        assert!(a.get(n).unwrap().is_finite(), "{n}");
    }
    // NaN is refused, not propagated
    assert!(a.set("x_tendon", f64::NAN).is_err());
}
