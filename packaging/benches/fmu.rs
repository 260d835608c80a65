//! `cargo bench -p packaging`: criterion benchmarks of the packaged FMUs through their
//! exported C functions (what an importer pays), on the FMUs in dist/ (run `smafmu build`
//! first). With SMAFMU_BENCH_BASELINE=DIR the same benchmarks also run on the FMUs in DIR
//! (e.g. an earlier build), in the same run, so before/after figures share the machine's
//! state.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Duration;

use cosim::importer::{Fmu, Slave};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

const TS: f64 = sma_physics::TS;

fn ready(fmu: &Rc<Fmu>, name: &str) -> Slave {
    let mut s = Slave::new(fmu, name).unwrap();
    s.setup(0.0).unwrap();
    s.enter_init().unwrap();
    s.exit_init().unwrap();
    s
}

/// (label, dist directory): dist/ and, if given, the baseline.
fn dists() -> Vec<(String, PathBuf)> {
    let root = packaging::package::workspace_root();
    let mut v = vec![("current".to_string(), root.join("dist"))];
    if let Some(b) = std::env::var_os("SMAFMU_BENCH_BASELINE") {
        v.push(("baseline".to_string(), PathBuf::from(b)));
    }
    v
}

fn load(dist: &Path, name: &str, work: &Path) -> Rc<Fmu> {
    Fmu::load(&dist.join(format!("{name}.fmu")), work).unwrap_or_else(|e| {
        panic!("{e} (build the FMUs first: cargo run --release -p packaging -- build)")
    })
}

fn benches(c: &mut Criterion) {
    let work = std::env::temp_dir().join(format!("smafmu-bench-{}", std::process::id()));
    for (label, dist) in dists() {
        let work = work.join(&label);
        let plant = load(&dist, "SmaFingerPlant", &work);
        let ctrl = load(&dist, "AnftsmcController", &work);
        let cur = plant.real("current").unwrap();
        let meas = ctrl.real("theta_meas").unwrap();
        let sref = ctrl.real("theta_ref").unwrap();
        let theta = plant.real("theta").unwrap();
        let u_out = ctrl.real("current").unwrap();

        // Plant doStep: a current pulse train keeps the wire cycling through its bands.
        let mut g = c.benchmark_group("plant fmi2DoStep (h = 5 ms)");
        let mut p = ready(&plant, "bench-plant");
        let mut k = 0u64;
        g.bench_function(BenchmarkId::from_parameter(&label), |b| {
            b.iter(|| {
                if k.is_multiple_of(400) {
                    p.set_reals(
                        &[cur],
                        &[if (k / 400).is_multiple_of(2) {
                            0.3
                        } else {
                            0.0
                        }],
                    )
                    .unwrap();
                }
                p.do_step(black_box(k as f64 * TS), TS).unwrap();
                k += 1;
            })
        });
        // The C transcription (packaging/benches/c, glibc's libm) of the same doStep on the
        // same input, once per run.
        if label == "current" {
            let mut cp = cbench::CPlant::new();
            let mut k = 0u64;
            g.bench_function("C transcription", |b| {
                b.iter(|| {
                    if k.is_multiple_of(400) {
                        cp.set_current(if (k / 400).is_multiple_of(2) {
                            0.3
                        } else {
                            0.0
                        });
                    }
                    black_box(cp.do_step(black_box(TS)));
                    k += 1;
                })
            });
        }
        g.finish();

        let mut g = c.benchmark_group("controller fmi2DoStep");
        let mut cs = ready(&ctrl, "bench-ctrl");
        cs.set_reals(&[sref], &[0.35]).unwrap();
        let mut k = 0u64;
        g.bench_function(BenchmarkId::from_parameter(&label), |b| {
            b.iter(|| {
                if k.is_multiple_of(50) {
                    cs.set_reals(&[meas], &[0.3 * (k as f64 * 1e-4).sin()])
                        .unwrap();
                }
                cs.do_step(black_box(k as f64 * TS), TS).unwrap();
                k += 1;
            })
        });
        // The C transcription of the same doStep: initialised with the FMU's start inputs
        // (0 rad), then theta_ref = 0.35 rad; it takes the FMU's SI inputs and converts to
        // degrees inside, as the FMU does.
        if label == "current" {
            let mut cc = cbench::CController::new();
            let st = cc.init(cbench::Kind::Anftsmc, true, 0.0, [0.0; 4]);
            assert_eq!(st, cbench::Status::Ok);
            let (mut k, mut y) = (0u64, 0.0);
            g.bench_function("C transcription", |b| {
                b.iter(|| {
                    if k.is_multiple_of(50) {
                        y = 0.3 * (k as f64 * 1e-4).sin();
                    }
                    black_box(cc.step(black_box(y), 0.35));
                    k += 1;
                })
            });
        }
        g.finish();

        // A whole Jacobi macro step of the finger loop: 2 GetReal, 2 SetReal, 2 DoStep.
        let mut g = c.benchmark_group("closed-loop macro step");
        let mut p = ready(&plant, "bench-plant");
        let mut cs = ready(&ctrl, "bench-ctrl");
        cs.set_reals(&[sref], &[0.35]).unwrap();
        let mut k = 0u64;
        let (mut y, mut u) = ([0.0], [0.0]);
        g.bench_function(BenchmarkId::from_parameter(&label), |b| {
            b.iter(|| {
                let t = k as f64 * TS;
                p.get_reals(&[theta], &mut y).unwrap();
                cs.get_reals(&[u_out], &mut u).unwrap();
                p.set_reals(&[cur], &u).unwrap();
                p.do_step(t, TS).unwrap();
                cs.set_reals(&[meas], &y).unwrap();
                cs.do_step(t, TS).unwrap();
                k += 1;
            })
        });
        g.finish();

        // A 60 s open-loop run (docs/model-reference.md §9 input), instantiate to free.
        let mut g = c.benchmark_group("60 s open-loop plant run");
        g.sample_size(20);
        g.bench_function(BenchmarkId::from_parameter(&label), |b| {
            b.iter(|| {
                let mut p = ready(&plant, "bench-60s");
                for k in 0..12_000 {
                    p.set_reals(&[cur], &[if k < 400 { 0.25 } else { 0.0 }])
                        .unwrap();
                    p.do_step(k as f64 * TS, TS).unwrap();
                }
            })
        });
        g.finish();

        let mut g = c.benchmark_group("plant fmi2SetReal of one input");
        let mut p = ready(&plant, "bench-set");
        let mut k = 0u64;
        g.bench_function(BenchmarkId::from_parameter(&label), |b| {
            b.iter(|| {
                p.set_reals(&[cur], &[if k.is_multiple_of(2) { 0.25 } else { 0.0 }])
                    .unwrap();
                k += 1;
            })
        });
        g.finish();

        let mut g = c.benchmark_group("plant instantiate, set up, initialize, free");
        g.bench_function(BenchmarkId::from_parameter(&label), |b| {
            b.iter(|| drop(ready(&plant, "bench-life")))
        });
        g.finish();
    }
    let _ = std::fs::remove_dir_all(&work);
}

/// Whole systems through the general master (cosim::simulate), in the same run: the finger
/// loop and the 12-FMU hand over the same simulated time, and Exp. e's 100 s.
fn systems(c: &mut Criterion) {
    use cosim::{RunSpec, Shape, Simulation, Stimulus, System};
    let dist = packaging::package::workspace_root().join("dist");
    let finger = System::load(&dist.join("SmaFingerLoop.ssp")).expect("dist/SmaFingerLoop.ssp");
    let hand = System::load(&dist.join("SmaHand.ssp")).expect("dist/SmaHand.ssp");
    let steps = 2000;
    let short = |record: &str| RunSpec {
        stop_time: Some(steps as f64 * TS),
        record: vec![record.into()],
        ..Default::default()
    };
    // loaded once; each run resets the instances (what a sweep's worker does)
    let mut fsim = Simulation::new(&finger, None).unwrap();
    let mut hsim = Simulation::new(&hand, None).unwrap();
    let mut g = c.benchmark_group("master, 2000 macro steps (10 s), FMUs loaded");
    g.sample_size(20);
    g.bench_function("finger loop (2 FMUs)", |b| {
        b.iter(|| fsim.run(&short("plant.theta")).unwrap())
    });
    g.bench_function("hand (12 FMUs)", |b| {
        b.iter(|| hsim.run(&short("plant_index.theta")).unwrap())
    });
    g.finish();
    let mut g = c.benchmark_group("master, 0 macro steps (set-up only), FMUs loaded");
    g.sample_size(20);
    let zero = |record: &str| RunSpec {
        stop_time: Some(0.0),
        record: vec![record.into()],
        ..Default::default()
    };
    g.bench_function("finger loop (2 FMUs)", |b| {
        b.iter(|| fsim.run(&zero("plant.theta")).unwrap())
    });
    g.bench_function("hand (12 FMUs)", |b| {
        b.iter(|| hsim.run(&zero("plant_index.theta")).unwrap())
    });
    g.finish();
    let table = |at: Vec<usize>, values: Vec<f64>| Shape::Table {
        at,
        values,
        before: 0.0,
    };
    let exp_e = RunSpec {
        stop_time: Some(100.0),
        stimuli: vec![
            Stimulus::new(
                "command.posture",
                table(
                    [0, 12, 20, 32, 40, 52, 60, 72, 80, 92]
                        .map(|s| s * 200)
                        .to_vec(),
                    vec![1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 4.0, 0.0, 5.0, 0.0],
                ),
                None,
            ),
            Stimulus::new(
                "object.object",
                table(
                    [0, 40, 52, 60, 72, 80, 92].map(|s| s * 200).to_vec(),
                    vec![0.0, 1.0, 0.0, 2.0, 0.0, 3.0, 0.0],
                ),
                None,
            ),
        ],
        ..Default::default()
    };
    let mut g = c.benchmark_group("Exp. e in the master");
    g.sample_size(10);
    g.bench_function("100 s of hand, every output recorded", |b| {
        b.iter(|| cosim::simulate(&hand, &exp_e).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = fmu;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = benches, systems
}
criterion_main!(fmu);
