//! The co-simulation master as a library, used alike by the `smafmu` command line, the
//! tests and the Python package: an FMI 2.0 importer, SSP systems (serde + quick-xml),
//! a Jacobi multi-rate master with stimuli and recording, and the metrics of runs.

pub mod evaluate;
pub mod importer;
pub mod master;
pub mod metrics;
pub mod results;
pub mod ssp;
pub mod ssp_check;
pub mod stimulus;
pub mod system;

pub use master::{simulate, RunSpec, Simulation, StartValue};
pub use results::Results;
pub use ssp::Literal;
pub use stimulus::{Shape, Stimulus};
pub use system::System;
