//! The packaging tool as a library: packaging, the importer, the co-simulation runner,
//! metrics, plots, the report, the SSP file and the benchmarks.

pub mod cosim;
pub mod experiments;
pub mod metrics;
pub mod package;
pub mod plots;
pub mod scenario;
pub mod soak;
pub mod ssp;
pub mod systems;
pub mod zipping;
