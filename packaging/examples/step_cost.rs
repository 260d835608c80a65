//! Instruction counts of one controller and one plant fmi2DoStep against their C
//! transcriptions, for `valgrind --tool=callgrind` (counts are repeatable where timings on
//! a shared machine are not):
//!
//!   cargo build --release -p packaging --example step_cost
//!   valgrind --tool=callgrind --callgrind-out-file=target/step_cost.cg \
//!       target/release/examples/step_cost 20000 controller   # or plant
//!   callgrind_annotate --inclusive=yes target/step_cost.cg | grep -E 'fmi2DoStep|_c_step|_c_do_step'
//!
//! Divide the inclusive counts by the step count. Uses the FMUs in dist/ or $SMAFMU_DIST.

use std::hint::black_box;

use cosim::importer::{Fmu, Slave};

const TS: f64 = sma_physics::TS;

fn ready(fmu: &std::rc::Rc<Fmu>, name: &str) -> Slave {
    let mut s = Slave::new(fmu, name).unwrap();
    s.setup(0.0).unwrap();
    s.enter_init().unwrap();
    s.exit_init().unwrap();
    s
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("step count"))
        .unwrap_or(20_000);
    // "controller" or "plant" (default both): one FMU per profile keeps the counts apart
    let which = std::env::args().nth(2).unwrap_or_default();
    // SMAFMU_DIST: another dist/ (e.g. FMUs holding unstripped target/release/*.so)
    let dist = std::env::var_os("SMAFMU_DIST")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| packaging::package::workspace_root().join("dist"));
    let work = std::env::temp_dir().join(format!("smafmu-step-cost-{}", std::process::id()));
    let ctrl = Fmu::load(&dist.join("AnftsmcController.fmu"), &work).expect("dist/");
    let plant = Fmu::load(&dist.join("SmaFingerPlant.fmu"), &work).expect("dist/");
    let (meas, sref) = (
        ctrl.real("theta_meas").unwrap(),
        ctrl.real("theta_ref").unwrap(),
    );
    let cur = plant.real("current").unwrap();

    // the same input sequences as packaging/benches/fmu.rs
    let mut cs = ready(&ctrl, "cost-ctrl");
    cs.set_reals(&[sref], &[0.35]).unwrap();
    let mut cc = cbench::CController::new();
    cc.init(cbench::Kind::Anftsmc, true, 0.0, [0.0; 4]);
    for k in 0..if which == "plant" { 0 } else { n } {
        if k.is_multiple_of(50) {
            let y = 0.3 * (k as f64 * 1e-4).sin();
            cs.set_reals(&[meas], &[y]).unwrap();
            black_box(cc.step(black_box(y), 0.35));
        } else {
            black_box(cc.step(black_box(0.3 * ((k / 50 * 50) as f64 * 1e-4).sin()), 0.35));
        }
        cs.do_step(black_box(k as f64 * TS), TS).unwrap();
    }

    let mut p = ready(&plant, "cost-plant");
    let mut cp = cbench::CPlant::new();
    for k in 0..if which == "controller" { 0 } else { n } {
        if k.is_multiple_of(400) {
            let i = if (k / 400).is_multiple_of(2) {
                0.3
            } else {
                0.0
            };
            p.set_reals(&[cur], &[i]).unwrap();
            cp.set_current(i);
        }
        p.do_step(black_box(k as f64 * TS), TS).unwrap();
        black_box(cp.do_step(black_box(TS)));
    }
    let _ = std::fs::remove_dir_all(&work);
}
