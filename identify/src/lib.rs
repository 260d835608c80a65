//! Identification of the SMA finger from recordings of time, current and angle.
//!
//! * [`nominal`]: the linear third-order nominal model the controller's design uses,
//!   by state-variable-filter least squares;
//! * [`calibrate`]: plant parameters (any Real parameter of the plant FMU, by name)
//!   fitted to a recording by Levenberg–Marquardt, the plant FMU's own code being the
//!   model;
//! * [`data`]: the CSV format and its checks; [`synth`]: synthetic recordings;
//! * [`cli`]: the two commands as functions that write their outputs into a folder.

pub mod calibrate;
pub mod cli;
pub mod data;
pub mod first_guess;
pub mod lm;
pub mod nominal;
pub mod plant;
pub mod plot;
pub mod synth;

pub use data::{Checks, Recording};
