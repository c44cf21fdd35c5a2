//! Particle snapshots of chosen Gauss points: `DIR/rve_GGGG_NNNN.vtp`
//! (Gauss point GGGG, load step NNNN; the particles of its committed RVE
//! with radius, semi-axes, orientation, velocity, force, coordination) and
//! one `DIR/rve_GGGG.pvd` per Gauss point with the pseudo-time.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::dem::system::DemSystem;
use crate::fem::FemError;
use crate::io::vtk::{write_particles_vtp, ParticleFrame};

/// Write the particles of `system` to `path`.
pub fn write_rve_particles(path: &Path, system: &DemSystem) -> Result<(), FemError> {
    let p = &system.particles;
    let n = p.len();
    let rotation: Vec<Matrix3<f64>> = p
        .orientation
        .iter()
        .map(|q| q.to_rotation_matrix().into_inner())
        .collect();
    let velocity: Vec<Vector3<f64>> = (0..n).map(|i| system.velocity_now(i)).collect();
    let angular_velocity: Vec<Vector3<f64>> =
        (0..n).map(|i| system.angular_velocity_now(i)).collect();
    let coordination: Vec<i32> = system
        .contact_counts()
        .into_iter()
        .map(|c| c as i32)
        .collect();
    let id: Vec<i64> = (0..n as i64).collect();
    let radius: Vec<f64> = (0..n).map(|i| p.csv_radius(i)).collect();
    write_particles_vtp(
        path,
        &ParticleFrame {
            position: &p.position,
            radius: &radius,
            semi_axes: &p.semi_axes,
            rotation: &rotation,
            velocity: &velocity,
            angular_velocity: &angular_velocity,
            force: &p.force,
            coordination: &coordination,
            id: &id,
        },
    )
    .map_err(|e| FemError::Other(e.to_string()))
}

/// File name of the snapshot of Gauss point `gp` at load step `step`.
pub fn snapshot_name(gp: usize, step: usize) -> String {
    format!("rve_{gp:04}_{step:04}.vtp")
}

/// File name of the collection of Gauss point `gp`.
pub fn collection_name(gp: usize) -> String {
    format!("rve_{gp:04}.pvd")
}
