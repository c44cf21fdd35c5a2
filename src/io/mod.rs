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
pub mod run_check;
pub mod run_output;
pub mod run_vtk;
pub mod rve_plots;
pub mod vtk;

pub use error::{IoError, Result};

/// Read `path` as text, refusing files larger than `max_bytes` (a guard
/// against a wrong path to a huge file) with [`IoError::TooLarge`].
pub fn read_to_string_capped(path: &std::path::Path, max_bytes: u64) -> Result<String> {
    let size = std::fs::metadata(path)
        .map_err(|e| IoError::os("cannot read", path, e))?
        .len();
    if size > max_bytes {
        return Err(IoError::TooLarge {
            path: path.to_path_buf(),
            size,
            cap: max_bytes,
        });
    }
    std::fs::read_to_string(path).map_err(|e| IoError::os("cannot read", path, e))
}
