//! Physics shared by the FMUs, in plain Rust (no FFI), and the constants every crate of
//! the project takes from here instead of repeating them.

pub use model_description::units::ZERO_CELSIUS;

/// The sampling period of the paper's controller (200 Hz) and the communication step of
/// every system of the project. The plant's substeps are defined per TS.
pub const TS: f64 = 0.005;

pub mod math;
pub mod wire;
