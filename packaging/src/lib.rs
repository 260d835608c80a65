//! The packaging tool as a library: building and packaging the FMUs and systems, the
//! experiment files and their runs, metrics, plots and reports, the soak test.

pub mod experiment;
pub mod fmu_docs;
pub mod hand;
pub mod hand_drawing;
pub mod package;
pub mod plots;
pub mod report;
pub mod runner;
pub mod soak;
pub mod ssp;
pub mod systems;
pub mod zipping;
