//! Input/output: VTK files for ParaView, CSV tables, JSON, PNG plots, progress
//! bars, and atomic output directories. Writers take plain data (slices of
//! nalgebra vectors and tensors, numbers, ids), never engine types.

pub mod atomic;
pub mod csv;
pub mod error;
pub mod json;
pub mod plot;
pub mod progress;
pub mod vtk;

pub use error::{IoError, Result};
