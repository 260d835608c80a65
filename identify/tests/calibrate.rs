//! Plant parameters recovered from synthetic recordings made with the plant itself at
//! h = 120 W/(m²·K), cp = 900 J/(kg·K) (other parameters at their defaults), fitted from
//! the defaults h = 150, cp = 837.
//!
//! Excitation: the identification current 0.2 − 0.2·cos(2πt/40) A for 80 s at 5 ms
//! (two full heating and cooling cycles through both transformation bands). One plant
//! run takes about 16 ms here, one fit about 0.3–0.5 s, so the 20 noisy fits stay well
//! under a minute.

use std::path::Path;
use std::time::Instant;

use identify::calibrate::{calibrate, to_ssv, Calibration, Setup};
use identify::plant::{Plant, TS};
use identify::synth::{identification_run, Encoder};

const H: f64 = 120.0;
const CP: f64 = 900.0;

fn truth() -> Plant {
    let mut p = Plant::new();
    p.set("h", H).unwrap();
    p.set("cp", CP).unwrap();
    p
}

fn fit(encoder: Encoder, seed: u64) -> Calibration {
    let rec = identification_run(&truth(), 40.0, 80.0, TS, encoder, seed).unwrap();
    let setup = Setup::new(Plant::new(), &["h", "cp"], &[]).unwrap();
    assert_eq!((setup.free[0].start, setup.free[1].start), (150.0, 837.0));
    calibrate(&rec, &setup).unwrap()
}

#[test]
fn without_noise_the_truth_is_recovered() {
    let c = fit(Encoder::EXACT, 0);
    let h = c.value("h").unwrap();
    let cp = c.value("cp").unwrap();
    eprintln!(
        "noise-free: h = {} (rel {:.1e}), cp = {} (rel {:.1e}); {} iterations, {} runs, {:.2} s",
        h.value,
        (h.value - H) / H,
        cp.value,
        (cp.value - CP) / CP,
        c.iterations,
        c.evaluations,
        c.fit_time_s
    );
    assert!(((h.value - H) / H).abs() < 1e-7, "{c:?}");
    assert!(((cp.value - CP) / CP).abs() < 1e-7, "{c:?}");
    assert!(c.residual_rms_deg < 1e-4);
    assert!(c.start_rms_deg > 1.0);
}

#[test]
fn with_encoder_noise_the_reported_two_sigma_covers_the_truth() {
    // 0.05 deg RMS Gaussian noise, then 0.1 deg quantisation; 20 seeded draws.
    //
    // How many of 20 draws an exact 2-sigma interval (95.45 %) covers is binomial: all 20
    // with probability 0.39, at least 19 with 0.77, at least 18 with 0.94, at least 17
    // with 0.99. So "at least 19 of 20" would fail a correct interval one time in four;
    // this test asks at least 18 of 20 for each parameter, and that the errors measured
    // in standard errors have an RMS below 1.41 (what 20 draws of a standard normal
    // exceed with probability 0.005). Over 100 draws (seeds 1-100, run once by hand)
    // the standard errors covered the truth in 95 (h) and 96 (cp) of 100 draws, and the
    // RMS of the errors in standard errors was 0.95 and 1.01 (1.07 and 1.47 without the
    // final smoothing step).
    let t0 = Instant::now();
    let mut inside = [0usize; 2];
    let mut inside_total = [0usize; 2];
    let mut z2 = [0.0f64; 2];
    for seed in 1..=20 {
        let c = fit(Encoder::RIG, seed);
        let mut line = format!("seed {seed:2}:");
        for (i, (p, truth)) in c.parameters.iter().zip([H, CP]).enumerate() {
            assert!(!p.at_bound, "{p:?}");
            let z = (p.value - truth) / p.std_error;
            let zt = (p.value - truth) / p.total_error;
            inside[i] += (z.abs() <= 2.0) as usize;
            inside_total[i] += (zt.abs() <= 2.0) as usize;
            z2[i] += z * z;
            line += &format!(
                " {} = {:.5} ± {:.5} ({z:+.2} se; roughness {:.5}, {zt:+.2} total),",
                p.name, p.value, p.std_error, p.roughness_error
            );
        }
        eprintln!(
            "{line} corr {:+.3}, RMS {:.4} deg, {} iterations, {:.2} s",
            c.correlations[0][1], c.residual_rms_deg, c.iterations, c.fit_time_s
        );
        // The residual is the encoder: sqrt(0.05² + 0.1²/12) = 0.058 deg.
        assert!(
            (c.residual_rms_deg - 0.058).abs() < 0.003,
            "{}",
            c.residual_rms_deg
        );
    }
    let rms = z2.map(|s| (s / 20.0).sqrt());
    eprintln!(
        "within 2 standard errors: h {}/20, cp {}/20 (with the roughness: h {}/20, cp {}/20); \
         RMS of the errors in standard errors: h {:.2}, cp {:.2}; 20 fits in {:.1} s",
        inside[0],
        inside[1],
        inside_total[0],
        inside_total[1],
        rms[0],
        rms[1],
        t0.elapsed().as_secs_f64()
    );
    for (i, name) in ["h", "cp"].iter().enumerate() {
        assert!(
            inside[i] >= 18,
            "{name} within 2 se in {} of 20 draws",
            inside[i]
        );
        assert!(rms[i] < 1.41, "{name}: RMS of the errors {} se", rms[i]);
        // The criterion, 95 % of 20 draws, on the whole reported uncertainty
        // (standard error and roughness together, `total_error`): at the seeds 1-20 the
        // standard error alone covers h in 18, which the binomial above expects often.
        assert!(
            inside_total[i] >= 19,
            "{name} within 2 x its total error in {} of 20 draws",
            inside_total[i]
        );
    }
}

#[test]
fn the_parameter_set_is_an_ssv_file_the_master_reads() {
    let c = fit(Encoder::EXACT, 0);
    let xml = to_ssv(&c, "calibrated");
    assert!(xml.contains(
        "<ssv:ParameterSet xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" version=\"1.0\" name=\"calibrated\">"
    ), "{xml}");
    let set = cosim::ssp::ParameterSet::parse(&xml, "calibrated.ssv").unwrap();
    let names: Vec<&str> = set
        .parameters
        .parameters
        .iter()
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(names, ["h", "cp"]);
    for (p, f) in set.parameters.parameters.iter().zip(&c.parameters) {
        assert_eq!(p.literal(), Some(cosim::Literal::Real(f.value)));
    }
}

#[test]
fn the_bundled_recording_calibrates_and_identifies() {
    let csv = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/synthetic_rig.csv");
    let out = std::env::temp_dir().join(format!("identify-test-{}", std::process::id()));
    let s = identify::cli::calibrate(&csv, &out.join("calibrate"), &["h", "cp"], &[]).unwrap();
    eprintln!("{s}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("calibrate/calibration.json")).unwrap(),
    )
    .unwrap();
    for (i, truth) in [H, CP].into_iter().enumerate() {
        let p = &json["parameters"][i];
        let (v, se) = (
            p["value"].as_f64().unwrap(),
            p["std_error"].as_f64().unwrap(),
        );
        assert!((v - truth).abs() <= 3.0 * se, "{p}");
    }
    assert!(out.join("calibrate/calibrated.ssv").exists());
    assert!(
        std::fs::metadata(out.join("calibrate/calibration.png"))
            .unwrap()
            .len()
            > 10_000
    );
    let s = identify::cli::identify(&csv, &out.join("identify"), 10.0, 2.0).unwrap();
    eprintln!("{s}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("identify/nominal_model.json")).unwrap(),
    )
    .unwrap();
    for k in ["a0", "a1", "a2", "a3", "g_hat"] {
        assert!(json[k].as_f64().unwrap().is_finite(), "{k}");
    }
    assert!(
        std::fs::metadata(out.join("identify/nominal_model.png"))
            .unwrap()
            .len()
            > 10_000
    );
    let _ = std::fs::remove_dir_all(&out);
}
