//! Benchmarks through the exported C functions of the packaged FMUs (what an importer
//! pays): ns per plant fmi2DoStep, ns per controller fmi2DoStep, ns per closed-loop macro
//! step, and the wall time of a 60 s open-loop run. Median of repeated runs.

use std::hint::black_box;
use std::path::Path;
use std::rc::Rc;
use std::time::Instant;

use crate::importer::{Fmu, Slave};
use crate::scenario::TS;

pub struct Figures {
    pub plant_step_ns: f64,
    pub controller_step_ns: f64,
    pub macro_step_ns: f64,
    pub open_loop_60s_ms: f64,
    pub set_real_ns: f64,
    pub lifecycle_us: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn ready(fmu: &Rc<Fmu>, name: &str) -> Result<Slave, String> {
    let mut s = Slave::new(fmu, name)?;
    s.setup(0.0)?;
    s.enter_init()?;
    s.exit_init()?;
    Ok(s)
}

const REPS: usize = 9;
const N: usize = 50_000;

pub fn run(dist: &Path, work: &Path) -> Result<Figures, String> {
    let plant = Fmu::load(&dist.join("SmaFingerPlant.fmu"), work)?;
    let ctrl = Fmu::load(&dist.join("AnftsmcController.fmu"), work)?;
    let cur = plant.real("current")?;

    // Plant doStep: a current pulse train keeps the wire cycling through its bands.
    let mut samples = Vec::new();
    for _ in 0..REPS {
        let mut p = ready(&plant, "bench-plant")?;
        let t0 = Instant::now();
        for k in 0..N {
            if k % 400 == 0 {
                p.set_reals(&[cur], &[if (k / 400) % 2 == 0 { 0.3 } else { 0.0 }])?;
            }
            p.do_step(black_box(k as f64 * TS), TS)?;
        }
        samples.push(t0.elapsed().as_nanos() as f64 / N as f64);
    }
    let plant_step_ns = median(samples);

    // Controller doStep with a moving measurement.
    let meas = [ctrl.real("theta_meas")?, ctrl.real("theta_ref")?];
    let mut samples = Vec::new();
    for _ in 0..REPS {
        let mut c = ready(&ctrl, "bench-ctrl")?;
        c.set_reals(&meas, &[0.0, 0.35])?;
        let t0 = Instant::now();
        for k in 0..N {
            if k % 50 == 0 {
                c.set_reals(&meas[..1], &[0.3 * (k as f64 * 1e-4).sin()])?;
            }
            c.do_step(black_box(k as f64 * TS), TS)?;
        }
        samples.push(t0.elapsed().as_nanos() as f64 / N as f64);
    }
    let controller_step_ns = median(samples);

    // A whole Jacobi macro step: 2 GetReal, 2 SetReal, 2 DoStep.
    let p_out = [plant.real("theta")?];
    let p_in = [cur];
    let c_out = [ctrl.real("current")?];
    let mut samples = Vec::new();
    for _ in 0..REPS {
        let mut p = ready(&plant, "bench-plant")?;
        let mut c = ready(&ctrl, "bench-ctrl")?;
        c.set_reals(&meas[1..], &[0.35])?;
        let (mut y, mut u) = ([0.0], [0.0]);
        let t0 = Instant::now();
        for k in 0..N {
            let t = k as f64 * TS;
            p.get_reals(&p_out, &mut y)?;
            c.get_reals(&c_out, &mut u)?;
            p.set_reals(&p_in, &u)?;
            p.do_step(t, TS)?;
            c.set_reals(&meas[..1], &y)?;
            c.do_step(t, TS)?;
        }
        samples.push(t0.elapsed().as_nanos() as f64 / N as f64);
    }
    let macro_step_ns = median(samples);

    // A 60 s open-loop run (MODEL_SPEC §8.1 input), instantiate to free.
    let mut samples = Vec::new();
    for _ in 0..REPS {
        let t0 = Instant::now();
        let mut p = ready(&plant, "bench-60s")?;
        for k in 0..12_000 {
            p.set_reals(&[cur], &[if k < 400 { 0.25 } else { 0.0 }])?;
            p.do_step(k as f64 * TS, TS)?;
        }
        drop(p);
        samples.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let open_loop_60s_ms = median(samples);

    // fmi2SetReal of one input, and a whole instance life cycle.
    let mut p = ready(&plant, "bench-set")?;
    let t0 = Instant::now();
    for k in 0..N {
        p.set_reals(&[cur], &[if k % 2 == 0 { 0.25 } else { 0.0 }])?;
    }
    let set_real_ns = t0.elapsed().as_nanos() as f64 / N as f64;
    drop(p);
    let t0 = Instant::now();
    for _ in 0..200 {
        drop(ready(&plant, "bench-life")?);
    }
    let lifecycle_us = t0.elapsed().as_secs_f64() * 1e6 / 200.0;
    Ok(Figures {
        plant_step_ns,
        controller_step_ns,
        macro_step_ns,
        open_loop_60s_ms,
        set_real_ns,
        lifecycle_us,
    })
}

pub fn print(f: &Figures) {
    println!("| benchmark (median of {REPS} runs, {N} steps each) | figure |");
    println!("|---|---|");
    println!(
        "| plant fmi2DoStep, h = 5 ms (5 RK4 substeps) | {:.0} ns |",
        f.plant_step_ns
    );
    println!(
        "| controller fmi2DoStep, h = 5 ms | {:.0} ns |",
        f.controller_step_ns
    );
    println!(
        "| closed-loop macro step (2 GetReal, 2 SetReal, 2 DoStep) | {:.0} ns |",
        f.macro_step_ns
    );
    println!(
        "| 60 s open-loop plant run (12 000 steps, instantiate to free) | {:.2} ms |",
        f.open_loop_60s_ms
    );
    println!(
        "| plant fmi2SetReal of one input | {:.0} ns |",
        f.set_real_ns
    );
    println!(
        "| plant instantiate, setup, initialize, free | {:.1} us |",
        f.lifecycle_us
    );
}
