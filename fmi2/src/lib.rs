//! The FMI 2.0 Co-Simulation C ABI, written once for every FMU of the project.
//!
//! A model author writes a plain struct implementing [`Model`], a static table of
//! [`Var`]s, and one line: `fmi2::export_fmu!(MyModel);`. This crate supplies the 44
//! exported functions, the instance state machine, status escalation, logging,
//! value access by value reference, and FMU states (in memory and serialized).
//! No physics here.

#![allow(clippy::missing_safety_doc)] // the safety contract of every unsafe fn is the FMI 2.0 standard's

pub mod abi;
pub mod alloc_count;
pub mod export;
#[cfg(feature = "fuzz")]
pub mod fuzz;
pub mod instance;
pub mod model;
pub mod state;
pub mod types;

pub use instance::{Clock, Instance, Phase, LOG_CATEGORIES, STEP_RTOL};
pub use model::{Access, Events, Model, StateVisitor, Var};
pub use model_description as md;
