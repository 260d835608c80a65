//! Safe wrappers of the C transcriptions in packaging/benches/c: the controller's and the
//! plant's fmi2DoStep in C99 with the platform's libm (glibc's pow, exp, sin, cos, ...),
//! the baselines the FMU benchmarks (packaging/benches/fmu.rs) are compared with.
//! tests/agree.rs checks that they compute what the Rust models compute.

use std::ptr::NonNull;

mod ffi {
    #[repr(C)]
    pub struct AnftsmcState {
        _opaque: [u8; 0],
    }
    #[repr(C)]
    pub struct PlantState {
        _opaque: [u8; 0],
    }
    extern "C" {
        pub fn anftsmc_c_new() -> *mut AnftsmcState;
        pub fn anftsmc_c_free(s: *mut AnftsmcState);
        pub fn anftsmc_c_law_init(
            s: *mut AnftsmcState,
            kind: i32,
            use_prefilter: i32,
            y0: f64,
            bypass: *const f64,
        );
        pub fn anftsmc_c_law_step(s: *mut AnftsmcState, y: f64, r: f64, bypass: *const f64);
        pub fn anftsmc_c_init(
            s: *mut AnftsmcState,
            kind: i32,
            use_prefilter: i32,
            theta_meas: f64,
            theta_ref: *const f64,
        ) -> i32;
        pub fn anftsmc_c_step(s: *mut AnftsmcState, theta_meas: f64, theta_ref: f64) -> i32;
        pub fn anftsmc_c_u(s: *const AnftsmcState) -> f64;
        pub fn anftsmc_c_u_raw(s: *const AnftsmcState) -> f64;
        pub fn anftsmc_c_s(s: *const AnftsmcState) -> f64;
        pub fn anftsmc_c_xhat(s: *const AnftsmcState, out: *mut f64);

        pub fn plant_c_new() -> *mut PlantState;
        pub fn plant_c_free(s: *mut PlantState);
        pub fn plant_c_init(s: *mut PlantState) -> i32;
        pub fn plant_c_set_inputs(
            s: *mut PlantState,
            current: f64,
            load_mass: f64,
            slack: f64,
            tau_ext: f64,
        );
        pub fn plant_c_do_step(s: *mut PlantState, h: f64) -> i32;
        pub fn plant_c_x(s: *const PlantState, out: *mut f64);
        pub fn plant_c_memories(s: *const PlantState, out: *mut f64);
    }
}

/// Controller kind, as the FMU's Integer parameter `kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// ANFTSMC with the variable-gain ESO.
    Anftsmc = 0,
    /// ESMC with the linear ESO.
    Esmc = 1,
}

/// The status a C step returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Ok,
    /// A warning was recorded (the plant's clipping or over-temperature).
    Warning,
    /// A non-finite state or a step size the model refuses.
    Error,
}

fn status(rc: i32) -> Status {
    match rc {
        0 => Status::Ok,
        1 => Status::Warning,
        _ => Status::Error,
    }
}

/// The C controller: default gains, with the kind and the pre-filter mode chosen at
/// initialisation. Two levels, as in the Rust crate: `law_*` is `law::Controller` (degrees),
/// `init`/`step` is the FMU's `AnftsmcController` (SI inputs, one 5 ms fmi2DoStep).
pub struct CController(NonNull<ffi::AnftsmcState>);

impl CController {
    /// Not initialised yet: call `law_init` or `init`.
    pub fn new() -> Self {
        // SAFETY: plain allocation; null only when out of memory.
        let p = unsafe { ffi::anftsmc_c_new() };
        CController(NonNull::new(p).expect("anftsmc_c_new: out of memory"))
    }

    /// `Controller::new` + `Controller::init(y0, bypass)`, in degrees.
    pub fn law_init(&mut self, kind: Kind, use_prefilter: bool, y0: f64, bypass: [f64; 4]) {
        // SAFETY: valid state; `bypass` outlives the call and holds 4 values.
        unsafe {
            ffi::anftsmc_c_law_init(
                self.0.as_ptr(),
                kind as i32,
                use_prefilter as i32,
                y0,
                bypass.as_ptr(),
            )
        }
    }

    /// `Controller::step(y, r, bypass)`, in degrees.
    pub fn law_step(&mut self, y: f64, r: f64, bypass: [f64; 4]) {
        // SAFETY: as in `law_init`.
        unsafe { ffi::anftsmc_c_law_step(self.0.as_ptr(), y, r, bypass.as_ptr()) }
    }

    /// The FMU's initialisation with the inputs theta_meas and theta_ref (its value and,
    /// for bypass mode, its three derivatives), in rad, rad/s, ...
    pub fn init(
        &mut self,
        kind: Kind,
        use_prefilter: bool,
        theta_meas: f64,
        theta_ref: [f64; 4],
    ) -> Status {
        // SAFETY: as in `law_init`.
        status(unsafe {
            ffi::anftsmc_c_init(
                self.0.as_ptr(),
                kind as i32,
                use_prefilter as i32,
                theta_meas,
                theta_ref.as_ptr(),
            )
        })
    }

    /// Set the inputs theta_meas and theta_ref (rad), then one fmi2DoStep of 5 ms.
    #[inline]
    pub fn step(&mut self, theta_meas: f64, theta_ref: f64) -> Status {
        // SAFETY: valid state.
        status(unsafe { ffi::anftsmc_c_step(self.0.as_ptr(), theta_meas, theta_ref) })
    }

    /// The applied output u (A).
    pub fn u(&self) -> f64 {
        // SAFETY: valid state.
        unsafe { ffi::anftsmc_c_u(self.0.as_ptr()) }
    }

    /// u before saturation (A).
    pub fn u_raw(&self) -> f64 {
        // SAFETY: valid state.
        unsafe { ffi::anftsmc_c_u_raw(self.0.as_ptr()) }
    }

    /// The sliding variable of the last sample.
    pub fn s(&self) -> f64 {
        // SAFETY: valid state.
        unsafe { ffi::anftsmc_c_s(self.0.as_ptr()) }
    }

    /// The observer state θ̂1…θ̂4 (degrees).
    pub fn xhat(&self) -> [f64; 4] {
        let mut x = [0.0; 4];
        // SAFETY: valid state; `x` holds 4 values.
        unsafe { ffi::anftsmc_c_xhat(self.0.as_ptr(), x.as_mut_ptr()) };
        x
    }
}

impl Default for CController {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for CController {
    fn drop(&mut self) {
        // SAFETY: allocated by anftsmc_c_new, freed once.
        unsafe { ffi::anftsmc_c_free(self.0.as_ptr()) }
    }
}

/// The C plant with the default parameters (n_sub = 5).
pub struct CPlant(NonNull<ffi::PlantState>);

impl CPlant {
    /// Initialised with all inputs 0.
    pub fn new() -> Self {
        // SAFETY: plain allocation; null only when out of memory.
        let p = unsafe { ffi::plant_c_new() };
        let mut s = CPlant(NonNull::new(p).expect("plant_c_new: out of memory"));
        assert_eq!(s.init(), Status::Ok);
        s
    }

    /// The FMU's initialisation (state at rest, memories, event flags).
    pub fn init(&mut self) -> Status {
        // SAFETY: valid state.
        status(unsafe { ffi::plant_c_init(self.0.as_ptr()) })
    }

    /// The inputs current (A), load_mass (kg), slack (rad), tau_ext (N·m).
    #[inline]
    pub fn set_inputs(&mut self, current: f64, load_mass: f64, slack: f64, tau_ext: f64) {
        // SAFETY: valid state.
        unsafe { ffi::plant_c_set_inputs(self.0.as_ptr(), current, load_mass, slack, tau_ext) }
    }

    /// Set the current (the other inputs 0).
    #[inline]
    pub fn set_current(&mut self, current: f64) {
        self.set_inputs(current, 0.0, 0.0, 0.0)
    }

    /// One fmi2DoStep of length h.
    #[inline]
    pub fn do_step(&mut self, h: f64) -> Status {
        // SAFETY: valid state.
        status(unsafe { ffi::plant_c_do_step(self.0.as_ptr(), h) })
    }

    /// The state [T (K), θ (rad), θ̇ (rad/s), R, δ (rad)].
    pub fn x(&self) -> [f64; 5] {
        let mut x = [0.0; 5];
        // SAFETY: valid state; `x` holds 5 values.
        unsafe { ffi::plant_c_x(self.0.as_ptr(), x.as_mut_ptr()) };
        x
    }

    /// The branch memories [R_MA, R_AM].
    pub fn memories(&self) -> [f64; 2] {
        let mut m = [0.0; 2];
        // SAFETY: valid state; `m` holds 2 values.
        unsafe { ffi::plant_c_memories(self.0.as_ptr(), m.as_mut_ptr()) };
        m
    }
}

impl Default for CPlant {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for CPlant {
    fn drop(&mut self) {
        // SAFETY: allocated by plant_c_new, freed once.
        unsafe { ffi::plant_c_free(self.0.as_ptr()) }
    }
}
