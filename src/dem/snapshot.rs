//! The bridge from the engine to the stress module: the read-only
//! [`StressInput`] of the current state, at the force instant n
//! (positions x_n, forces F_n, accelerations a_n, and the synchronous
//! velocities v_n = v_{n+1/2} − a_n Δt/2, Ω_n likewise).
//!
//! Inertia J and `chi = (tr J/2) I − J` are in the global frame at the
//! orientation q_n (for an ellipsoid `J = R diag(I) Rᵀ`, `chi = (m/5) R A² Rᵀ`);
//! contact points and normals are those of the narrow phase of step n
//! (middle of the overlap for pairs, foot on the plane for walls).
//!
//! Periodic cell: branch vectors run through the images,
//! `l = x_j + h n − x_i`; there are no wall contacts (loads stay external),
//! `V = det h` and `x0` = the cell centre unless overridden. The particle
//! velocities are the **fluctuating** ones ṽ = v − L (x − x_c) (and a_n
//! their rate from the force balance), so the kinetic and inertial terms
//! of the stress are those of the fluctuation: for a periodic cell Bagi
//! equals Weber, and modified Nicot subtracts the inertia of ṽ only.

use super::ellipsoid::EllipsoidPose;
use super::shape::{rotated_diagonal, second_moment_from_inertia};
use super::system::DemSystem;
use crate::stress::input::{
    ExternalContact, ExternalSource, InternalContact, ParticleView, StressInput, WallView,
};
use nalgebra::Vector3;

/// Where the RVE volume and centre come from.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StressOverrides {
    /// `[stress] volume` (m³).
    pub volume: Option<f64>,
    /// `[stress] origin` (m).
    pub origin: Option<Vector3<f64>>,
}

impl DemSystem {
    /// The stress view of the current state, its particles in the order
    /// of their ids (the contacts name them by id, a pair's `a` the lower).
    pub fn stress_input(&self, overrides: &StressOverrides) -> StressInput {
        let p = &self.particles;
        self.assert_accelerations_current();
        let id = |i: usize| p.id_of(i) as usize;
        let particles = p
            .storage_of_id()
            .into_iter()
            .map(|i| {
                let (inertia, chi) = if p.is_sphere(i) {
                    let rotation = p.orientation[i].to_rotation_matrix();
                    let inertia = rotated_diagonal(rotation.matrix(), &p.inertia[i]);
                    (inertia, second_moment_from_inertia(&inertia))
                } else {
                    let pose = EllipsoidPose::new(p.ellipsoid(i), p.position[i], p.orientation[i]);
                    (pose.inertia(p.mass[i]), pose.chi(p.mass[i]))
                };
                let volume = p.mass[i] / self.materials[p.material[i]].density;
                ParticleView {
                    position: p.position[i],
                    mass: p.mass[i],
                    volume,
                    chi,
                    inertia,
                    velocity: self.velocity_now(i),
                    acceleration: p.acceleration[i],
                    angular_velocity: self.angular_velocity_now(i),
                    angular_acceleration: p.angular_acceleration[i],
                    contact_resultant: p.force[i],
                    net_force: p.acceleration[i] * p.mass[i],
                }
            })
            .collect();
        let mut internal = Vec::new();
        for (k, r) in self.contacts.results().iter().enumerate() {
            if r.overlap <= 0.0 {
                continue;
            }
            // (a is the lower id, as in an unsorted run: a re-sort may
            // store the pair the other way round)
            let pair = self.pair_by_id(k);
            let branch = self.branch_vector(k);
            internal.push(InternalContact {
                a: pair.a as usize,
                b: pair.b as usize,
                force: pair.result.force,
                branch: if pair.swapped { -branch } else { branch },
                point: pair.result.point,
                normal: pair.result.normal,
            });
        }
        let mut external = Vec::new();
        let n_walls = self.walls.len();
        for (slot, r) in self.wall_results().iter().enumerate() {
            if r.overlap <= 0.0 {
                continue;
            }
            let (i, w) = (slot / n_walls, slot % n_walls);
            external.push(ExternalContact {
                particle: id(i),
                force: r.force,
                point: r.point,
                source: ExternalSource::Wall(w),
            });
        }
        for load in &self.loads {
            external.push(ExternalContact {
                particle: id(load.particle),
                force: load.force,
                point: p.position[load.particle] + load.offset,
                source: ExternalSource::Load,
            });
        }
        let specimen = self.specimen_box();
        let walls = (0..n_walls)
            .map(|w| WallView {
                point: self.walls[w].point,
                normal: self.walls[w].normal,
                area: self.wall_area_in(w, &specimen),
                force: self.walls[w].force,
            })
            .collect();
        let (lower, upper) = specimen;
        let extent: Vector3<f64> = upper - lower;
        let (volume, origin) = match &self.periodic {
            Some(cell) => (cell.volume(), cell.centre()),
            None => (
                extent.x.max(0.0) * extent.y.max(0.0) * extent.z.max(0.0),
                (lower + upper) * 0.5,
            ),
        };
        StressInput {
            time: self.time,
            step: self.step,
            particles,
            internal,
            external,
            walls,
            volume: overrides.volume.unwrap_or(volume),
            origin: overrides.origin.unwrap_or(origin),
            gravity: self.gravity,
        }
    }
}
