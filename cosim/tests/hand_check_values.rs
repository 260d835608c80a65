//! docs/model-reference.md §9 through the packaged FMUs, run by the general master from
//! dist/SmaHand.ssp (built by `smafmu build`).

use cosim::{simulate, Literal, RunSpec, StartValue, System};

fn dist() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist")
}

struct Case {
    first_contact: usize,
    theta_at_contact: f64,
    theta: Vec<(usize, f64)>,
    grip3000: f64,
}

fn run(posture: i64, object: i64, kind: i64, finger: usize) -> (Case, cosim::Results) {
    let sys = System::load(&dist().join("SmaHand.ssp"))
        .expect("dist/SmaHand.ssp: run `smafmu build` first");
    let f = ["thumb", "index", "middle", "ring", "little"][finger - 1];
    let spec = RunSpec {
        stop_time: Some(15.0),
        start_values: vec![
            StartValue::new("command.posture", Literal::Integer(posture), None),
            StartValue::new("object.object", Literal::Integer(object), None),
            StartValue::new("ctrl_*.kind", Literal::Integer(kind), None),
        ],
        record: vec![
            format!("plant_{f}.theta"),
            format!("object.contact_{finger}"),
            format!("object.tau_{finger}"),
            format!("command.theta_ref_{finger}"),
        ],
        ..Default::default()
    };
    let r = simulate(&sys, &spec).unwrap();
    let th = r.need(&format!("plant_{f}.theta")).unwrap().to_vec();
    let contact = r.need(&format!("object.contact_{finger}")).unwrap();
    let tau = r.need(&format!("object.tau_{finger}")).unwrap();
    let k0 = contact
        .iter()
        .position(|&c| c != 0.0)
        .expect("the finger touches");
    let case = Case {
        first_contact: k0,
        theta_at_contact: th[k0].to_degrees(),
        theta: [600, 1000, 3000]
            .iter()
            .map(|&k| (k, th[k].to_degrees()))
            .collect(),
        grip3000: -tau[3000],
    };
    (case, r)
}

fn close(got: f64, want: f64, what: &str) {
    let tol = 1e-6 * want.abs().max(1e-3);
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got} against the check value {want} (tolerance {tol:e})"
    );
}

#[test]
fn index_finger_cylindrical_grip_check_values() {
    // (kind, first contact k, theta there, theta(600), theta(1000), theta(3000), grip(3000))
    let table = [
        (
            0,
            562,
            30.206031848,
            34.741164679,
            26.780418187,
            33.478180959,
            3.0870910795e-3,
        ),
        (
            1,
            580,
            30.333050063,
            32.793188718,
            31.852033690,
            33.107688199,
            2.7654631193e-3,
        ),
    ];
    for (kind, k0, th0, t600, t1000, t3000, grip) in table {
        let (c, r) = run(3, 1, kind, 2);
        println!(
            "kind {kind}: first contact {} theta {:.9} | {:?} grip {:.10e}",
            c.first_contact, c.theta_at_contact, c.theta, c.grip3000
        );
        assert_eq!(c.first_contact, k0, "kind {kind}: first contact sample");
        close(c.theta_at_contact, th0, "theta at first contact");
        close(c.theta[0].1, t600, "theta(600)");
        close(c.theta[1].1, t1000, "theta(1000)");
        close(c.theta[2].1, t3000, "theta(3000)");
        close(c.grip3000, grip, "grip(3000)");
        if kind == 0 {
            // the latch at k gives theta_k + 3 deg from k + 1 on
            let r_ref = r.need("command.theta_ref_2").unwrap();
            close(
                r_ref[563].to_degrees(),
                33.206031848,
                "reference from k = 563",
            );
            assert_eq!(r_ref[562].to_degrees(), 40.0f64.to_radians().to_degrees());
        }
    }
}

#[test]
fn thumb_precision_grip_check_values() {
    let (c, _) = run(5, 3, 0, 1);
    println!(
        "thumb: first contact {} theta {:.9} | {:?} grip {:.10e}",
        c.first_contact, c.theta_at_contact, c.theta, c.grip3000
    );
    assert_eq!(c.first_contact, 536);
    close(c.theta_at_contact, 26.676674395, "theta at first contact");
    close(c.theta[0].1, 34.746465478, "theta(600)");
    close(c.theta[2].1, 29.838884066, "theta(3000)");
    close(c.grip3000, 3.0116334613e-3, "grip(3000)");
}

#[test]
fn a_reused_simulation_repeats_a_fresh_one_bit_for_bit() {
    let sys = System::load(&dist().join("SmaHand.ssp")).unwrap();
    let spec = |kind: i64| RunSpec {
        stop_time: Some(5.0),
        start_values: vec![StartValue::new("ctrl_*.kind", Literal::Integer(kind), None)],
        record: vec!["plant_*.theta".into(), "object.tau_*".into()],
        ..Default::default()
    };
    let fresh: Vec<_> = [0, 1]
        .map(|k| simulate(&sys, &spec(k)).unwrap().cols)
        .to_vec();
    let mut sim = cosim::Simulation::new(&sys, None).unwrap();
    for _ in 0..2 {
        for (k, want) in [0, 1].iter().zip(&fresh) {
            let got = sim.run(&spec(*k)).unwrap().cols;
            assert!(
                got == *want,
                "a reset instance must repeat the fresh run exactly"
            );
        }
    }
    assert_ne!(fresh[0], fresh[1]);
}
