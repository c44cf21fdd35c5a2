//! Input/output: VTK files for ParaView, CSV tables, JSON, PNG plots, progress
//! bars, and atomic output directories. Writers take plain data (slices of
//! nalgebra vectors and tensors, numbers, ids), never engine types.
//! `packing_csv` and `run_output` are the DEM engine's readers/writers of
//! packings and run files.

pub mod atomic;
pub mod csv;
pub mod error;
pub mod json;
pub mod output_dir;
pub mod packing_csv;
pub mod plot;
pub mod progress;
pub mod run_check;
pub mod run_output;
pub mod run_vtk;
pub mod rve_plots;
pub mod vtk;

pub use error::{IoError, Result};

/// Largest text input (config, problem file) accepted (bytes).
pub const MAX_TEXT_INPUT_BYTES: u64 = 1 << 28;
/// Largest mesh file accepted (bytes).
pub const MAX_MESH_BYTES: u64 = 1 << 32;

/// Read `path`, refusing files larger than `max_bytes` (a guard against a
/// wrong path to a huge file) with [`IoError::TooLarge`]. The metadata size
/// is 0 for devices and pipes (`/dev/zero`), so at most one byte past the
/// cap is read and then refused: no path can exhaust the memory.
pub fn read_capped(path: &std::path::Path, max_bytes: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let too_large = |size: u64| IoError::TooLarge {
        path: path.to_path_buf(),
        size,
        cap: max_bytes,
    };
    let file = std::fs::File::open(path).map_err(|e| IoError::os("cannot read", path, e))?;
    let size = file
        .metadata()
        .map_err(|e| IoError::os("cannot read", path, e))?
        .len();
    if size > max_bytes {
        return Err(too_large(size));
    }
    let mut data = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut data)
        .map_err(|e| IoError::os("cannot read", path, e))?;
    if data.len() as u64 > max_bytes {
        return Err(too_large(data.len() as u64));
    }
    Ok(data)
}

/// [`read_capped`] as UTF-8 text.
pub fn read_to_string_capped(path: &std::path::Path, max_bytes: u64) -> Result<String> {
    String::from_utf8(read_capped(path, max_bytes)?).map_err(|e| IoError::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: format!("not UTF-8 text: {e}"),
    })
}
