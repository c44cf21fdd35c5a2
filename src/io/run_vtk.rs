//! VTK frames of a DEM run: `DIR/vtk/particles_NNNNN.vtp`,
//! `contacts_NNNNN.vtp` (force chains), `walls_NNNNN.vtp` and one `.pvd`
//! per series carrying the simulation time (DESIGN.md "Output files").

use crate::dem::system::{axis_of, DemSystem};
use crate::io::error::{IoError, Result};
use crate::io::vtk::{
    write_contacts_vtp, write_particles_vtp, write_walls_vtp, ParticleFrame, Series,
};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// The three VTK series of a run.
pub struct RunVtk {
    particles: Series,
    contacts: Series,
    walls: Series,
    frame: usize,
}

impl RunVtk {
    /// Series in `dir` (created).
    pub fn create(dir: &Path) -> Result<RunVtk> {
        std::fs::create_dir_all(dir).map_err(|e| IoError::os("cannot create", dir, e))?;
        Ok(RunVtk {
            particles: Series::new(dir, "particles", "vtp", 5),
            contacts: Series::new(dir, "contacts", "vtp", 5),
            walls: Series::new(dir, "walls", "vtp", 5),
            frame: 0,
        })
    }

    /// Write the current state as the next frame.
    pub fn write_frame(&mut self, system: &DemSystem) -> Result<()> {
        let (k, time) = (self.frame, system.time);
        self.particles
            .add(k, time, |path| write_particles(path, system))?;
        self.contacts
            .add(k, time, |path| write_contacts(path, system))?;
        self.walls.add(k, time, |path| write_walls(path, system))?;
        self.frame += 1;
        Ok(())
    }
}

/// The particles of `system` at its force instant as one `.vtp` (radius,
/// semi-axes, orientation tensor, synchronous velocities, force,
/// coordination, id); used by `fexdem rve` and the Gauss-point snapshots
/// of `fexdem couple`.
pub fn write_particles(path: &Path, system: &DemSystem) -> Result<()> {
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
    let id: Vec<i64> = p.id.iter().map(|&id| i64::from(id)).collect();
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
}

/// Force chains: one line from centroid to centroid per touching pair
/// (in a periodic cell, to the image of the second particle the contact
/// goes through, so a chain across a face is not drawn across the cell).
fn write_contacts(path: &Path, system: &DemSystem) -> Result<()> {
    let p = &system.particles;
    let (mut a, mut b, mut normal, mut force) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, r) in system.contacts.results().iter().enumerate() {
        if r.overlap > 0.0 {
            let start = p.position[system.neighbours.pair_i[k] as usize];
            a.push(start);
            b.push(start + system.branch_vector(k));
            normal.push(r.normal_force);
            force.push(r.force);
        }
    }
    write_contacts_vtp(path, &a, &b, &normal, &force)
}

/// Walls as quadrilaterals: a wall normal to a coordinate axis spans the
/// specimen box in the other two axes; another wall is drawn as a square of
/// its area around the point of its plane nearest to the box centre.
fn write_walls(path: &Path, system: &DemSystem) -> Result<()> {
    let (lower, upper) = system.specimen_box();
    let centre = (lower + upper) * 0.5;
    let mut corners = Vec::new();
    for (w, wall) in system.walls.iter().enumerate() {
        let n = wall.normal;
        let quad = match axis_of(&n) {
            Some((axis, _)) => {
                let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
                let corner = |ui: f64, uj: f64| {
                    let mut x = Vector3::zeros();
                    x[axis] = wall.point[axis];
                    x[i] = ui;
                    x[j] = uj;
                    x
                };
                [
                    corner(lower[i], lower[j]),
                    corner(upper[i], lower[j]),
                    corner(upper[i], upper[j]),
                    corner(lower[i], upper[j]),
                ]
            }
            None => {
                let foot = centre - n * wall.signed_distance(&centre);
                let t1 = n
                    .cross(&Vector3::x())
                    .try_normalize(1e-9)
                    .unwrap_or_else(|| n.cross(&Vector3::y()).normalize());
                let t2 = n.cross(&t1);
                let h = 0.5 * system.wall_area(w).sqrt();
                [
                    foot - t1 * h - t2 * h,
                    foot + t1 * h - t2 * h,
                    foot + t1 * h + t2 * h,
                    foot - t1 * h + t2 * h,
                ]
            }
        };
        corners.push(quad);
    }
    let force: Vec<Vector3<f64>> = system.walls.iter().map(|w| w.force).collect();
    let id: Vec<i64> = (0..system.walls.len() as i64).collect();
    write_walls_vtp(path, &corners, &force, &id)
}
