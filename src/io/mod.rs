//! Input/output: VTK files for ParaView, CSV tables, JSON, PNG plots, progress
//! bars, and atomic output directories. Writers take plain data (slices of
//! nalgebra vectors and tensors, numbers, ids), never engine types.
//! `packing_csv` and `run_output` are the DEM engine's readers/writers of
//! packings and run files.

pub mod atomic;
pub mod csv;
pub mod error;
pub mod json;
pub mod packing_csv;
pub mod plot;
pub mod progress;
pub mod run_output;
pub mod run_vtk;
pub mod rve_plots;
pub mod vtk;

pub use error::{IoError, Result};
