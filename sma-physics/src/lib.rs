//! Physics shared by the FMUs, in plain Rust (no FFI), and the constants every crate of
//! the project takes from here instead of repeating them.

pub use model_description::units::ZERO_CELSIUS;

/// The sampling period of the paper's controller (200 Hz) and the communication step of
/// every system of the project. The plant's substeps are defined per TS.
pub const TS: f64 = 0.005;

/// The hand's postures by code (HandCommand's `posture`), named once for the FMU and the
/// reports.
pub const POSTURE_NAMES: [&str; 6] = [
    "open",
    "pointing",
    "OK",
    "cylindrical grip",
    "spherical grip",
    "precision grip",
];

/// The controller's defaults that another crate derives values from: the
/// identification's first guess scales them (identify/src/first_guess.rs). The
/// controller's variable table takes its start values from here.
pub mod controller_defaults {
    /// ĝ, deg/(s³·A) (the model reference §2.2)
    pub const G_HAT: f64 = 4000.0;
    /// ω_r, rad/s (§2.4)
    pub const OMEGA_R: f64 = 1.0;
    /// εa, deg (§2.3)
    pub const EPS_A: f64 = 0.1;
}

pub mod math;
pub mod pow;
pub mod wire;
