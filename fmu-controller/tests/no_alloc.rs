//! The master's per-step path through the exported C functions (fmi2SetReal of the
//! inputs, fmi2DoStep, fmi2GetReal of the outputs) performs no heap allocation.
//! One test in this binary, so no other thread allocates meanwhile.

use std::ffi::CString;
use std::ptr;

use fmi2::alloc_count::CountingAlloc;
use fmi2::types::{CallbackFunctions, FMI2_CO_SIMULATION};
use fmu_controller::fmi2_exports::*;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new();

#[test]
fn step_path_does_not_allocate() {
    let cb = CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: ptr::null_mut(),
    };
    let name = CString::new("noalloc").unwrap();
    let guid = CString::new(description().guid.as_str()).unwrap();
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            ptr::null(),
            &cb,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        let inputs = [20u32, 21, 22];
        let outputs = [0u32, 1, 2, 3, 6];
        let mut out = [0.0f64; 5];
        let before = ALLOC.count();
        for k in 0..2000u32 {
            let u = [0.001 * k as f64, 0.2, 0.0];
            assert_eq!(fmi2SetReal(c, inputs.as_ptr(), 3, u.as_ptr()), 0);
            assert_eq!(fmi2DoStep(c, k as f64 * 0.005, 0.005, 1), 0);
            assert_eq!(fmi2GetReal(c, outputs.as_ptr(), 5, out.as_mut_ptr()), 0);
        }
        let allocs = ALLOC.count() - before;
        let probe = ALLOC.count();
        drop(std::hint::black_box(vec![1u8; 16]));
        assert!(
            ALLOC.count() > probe,
            "the counting allocator must see allocations"
        );
        assert_eq!(allocs, 0, "{allocs} heap allocations in 2000 steps");
        assert!(out.iter().all(|v| v.is_finite()));
        fmi2FreeInstance(c);
    }
}
