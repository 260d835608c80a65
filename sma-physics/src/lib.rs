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

pub mod math;
pub mod pow;
pub mod wire;
