//! Input and output files: packing CSV, run outputs (history, particles,
//! contacts, state).

pub mod packing_csv;
pub mod run_output;
