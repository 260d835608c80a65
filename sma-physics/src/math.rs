//! The transcendental functions of every FMU, from the pure-Rust `libm` crate (a Rust port
//! of fdlibm-derived C code) instead of the platform's C library. glibc, mingw-w64 (x87 code) and macOS
//! round sin, cos, pow, log, tanh differently in the last bit for a few per cent of the
//! inputs, and a closed loop carries such a bit on: the same FMU gave results that differed
//! by up to 1.5e-5 Pa (wire stress) between its linux64 and win64 binaries. With these, every
//! platform's binary computes the same bits (tests/test_wine.py compares them). IEEE
//! operations (+, -, *, /, sqrt, abs, min, max) are exact everywhere and stay as they are.
//! pow is the exception: this crate's own (pow.rs, pure IEEE double arithmetic, the same
//! bits everywhere): with `libm::pow` the controller's fmi2DoStep was 2.8× its C
//! transcription with glibc's pow (packaging/benches/fmu.rs compares the two).
//! The masters' own stimuli (cosim's sinusoid reference) keep the platform's libm, as the
//! FMPy master they are checked against bit for bit does.

#[inline(always)]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

#[inline(always)]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// (sin x, cos x) in one argument reduction.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

#[inline(always)]
pub fn asin(x: f64) -> f64 {
    libm::asin(x)
}

#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    libm::tanh(x)
}

#[inline(always)]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// The natural logarithm.
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// x^y for real y: the project's own table-driven pow (crate::pow, below 0.506 ulp against
/// the correctly rounded result, tests/pow.rs), which falls back to `libm::pow` outside its
/// range (x ≤ 0, non-finite arguments, results near overflow or underflow).
#[inline(always)]
pub fn powf(x: f64, y: f64) -> f64 {
    crate::pow::pow(x, y)
}
