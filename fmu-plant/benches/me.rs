//! What Model Exchange costs against the CS right-hand side: one `Plant::rhs` (what each RK4
//! stage of a CS substep evaluates), one `fmi2GetDerivatives` through the C ABI (registry,
//! state check, bounds, the clamp of R), and one `fmi2GetDirectionalDerivative` with one
//! seed (J·v over the five states). `cargo bench -p fmu-plant --bench me`.

use std::ffi::CString;
use std::hint::black_box;
use std::ptr;

use criterion::{criterion_group, criterion_main, Criterion};
use fmi2::types::*;
use fmu_plant::fmi2_exports as api;
use fmu_plant::SmaFingerPlant;

/// A state inside the heating band, taut, with the current on: every term of f is live.
fn state(m: &SmaFingerPlant) -> [f64; 5] {
    [360.0, 0.3, 1.0, 0.5, m.plant.d.delta_pre]
}

/// An ME instance in continuous-time mode at that state, 0.25 A.
unsafe fn me_instance() -> Component {
    let cb = Box::leak(Box::new(CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: ptr::null_mut(),
    }));
    let guid = CString::new(api::guid()).unwrap();
    let c = api::fmi2Instantiate(
        c"bench".as_ptr(),
        FMI2_MODEL_EXCHANGE,
        guid.as_ptr(),
        c"".as_ptr(),
        cb,
        0,
        0,
    );
    assert!(!c.is_null());
    assert_eq!(api::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
    assert_eq!(api::fmi2EnterInitializationMode(c), 0);
    assert_eq!(api::fmi2ExitInitializationMode(c), 0);
    let mut info = std::mem::zeroed::<EventInfoC>();
    assert_eq!(api::fmi2NewDiscreteStates(c, &mut info), 0);
    assert_eq!(api::fmi2EnterContinuousTimeMode(c), 0);
    let (vr, i) = (10u32, 0.25f64);
    assert_eq!(api::fmi2SetReal(c, &vr, 1, &i), 0);
    let x = state(&fmi2::values::start_model::<SmaFingerPlant>());
    assert_eq!(api::fmi2SetContinuousStates(c, x.as_ptr(), 5), 0);
    c
}

fn benches(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("SmaFingerPlant Model Exchange");
    let mut m = fmi2::values::start_model::<SmaFingerPlant>();
    m.current = 0.25;
    let x = state(&m);
    m.plant.x = x;
    let u = m.plant.held(0.25, 0.0, 0.0, 0.0);
    g.bench_function("CS right-hand side (Plant::rhs)", |b| {
        b.iter(|| m.plant.rhs(black_box(&x), black_box(&u)))
    });
    // the row above lets the compiler hoist the parameters' part of the work out of the
    // loop; an importer's call cannot, so the ratios compare with this one
    g.bench_function("CS right-hand side, plant opaque", |b| {
        b.iter(|| black_box(&m.plant).rhs(black_box(&x), black_box(&u)))
    });
    unsafe {
        let c = me_instance();
        let mut dx = [0.0; 5];
        g.bench_function("fmi2GetDerivatives", |b| {
            b.iter(|| {
                let s = api::fmi2GetDerivatives(black_box(c), dx.as_mut_ptr(), 5);
                black_box((s, dx))
            })
        });
        // the floor of any call: the handle, the busy flag (two compare-exchanges), the
        // state machine
        g.bench_function("fmi2SetTime (the cost of a call)", |b| {
            b.iter(|| api::fmi2SetTime(black_box(c), black_box(0.0)))
        });
        let unknowns = [400u32, 401, 402, 403, 404];
        let knowns = [2u32, 0, 1, 3, 300];
        let seed = [1.0, 0.5, -0.25, 0.125, 2.0];
        let mut out = [0.0; 5];
        g.bench_function("fmi2GetDirectionalDerivative (J·v over the states)", |b| {
            b.iter(|| {
                let s = api::fmi2GetDirectionalDerivative(
                    black_box(c),
                    unknowns.as_ptr(),
                    5,
                    knowns.as_ptr(),
                    5,
                    seed.as_ptr(),
                    out.as_mut_ptr(),
                );
                black_box((s, out))
            })
        });
        api::fmi2FreeInstance(c);
    }
    g.finish();
}

criterion_group! {
    name = me;
    config = Criterion::default().sample_size(60).measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(me);
