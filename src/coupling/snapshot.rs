//! Particle snapshots of chosen Gauss points: `DIR/rve_GGGG_NNNN.vtp`
//! (Gauss point GGGG, load step NNNN; the particles of its committed RVE
//! with radius, semi-axes, orientation, velocity, force, coordination) and
//! one `DIR/rve_GGGG.pvd` per Gauss point with the pseudo-time.

use std::path::Path;

use crate::dem::system::DemSystem;
use crate::fem::FemError;

/// Write the particles of `system` to `path` (`io::run_vtk::write_particles`).
pub fn write_rve_particles(path: &Path, system: &DemSystem) -> Result<(), FemError> {
    crate::io::run_vtk::write_particles(path, system).map_err(|e| FemError::Other(e.to_string()))
}

/// File name of the snapshot of Gauss point `gp` at load step `step`.
pub fn snapshot_name(gp: usize, step: usize) -> String {
    format!("rve_{gp:04}_{step:04}.vtp")
}

/// File name of the collection of Gauss point `gp`.
pub fn collection_name(gp: usize) -> String {
    format!("rve_{gp:04}.pvd")
}
