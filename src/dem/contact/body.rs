//! What the pair loop reads of a particle, packed into one record.
//!
//! The particle state is a structure of arrays (`particles.rs`), which suits
//! the integrator. A contact, though, needs position, radius, velocity,
//! spin, mass and flags of *both* bodies: from the arrays that is eight
//! scattered loads per body, each its own cache line once N outgrows the
//! cache. [`ContactBody`] packs them (96 bytes, position and radius in the
//! first 32, which is all a pair that does not touch reads); the records are
//! refreshed from the arrays once per force evaluation, a streaming pass
//! over the particles.

use super::super::particles::{ParticleShape, Particles};
use nalgebra::Vector3;
use rayon::prelude::*;

/// One particle as the pair loop sees it at the force instant.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub struct ContactBody {
    /// Centroid x (m).
    pub position: Vector3<f64>,
    /// Bounding radius (m), the radius of a sphere.
    pub radius: f64,
    /// Velocity (m/s; the fluctuating ṽ in a periodic cell).
    pub velocity: Vector3<f64>,
    /// Mass m (kg).
    pub mass: f64,
    /// Angular velocity (rad/s).
    pub angular_velocity: Vector3<f64>,
    /// Index into the material table.
    pub material: u32,
    /// The particle is a sphere (the exact sphere fast path applies).
    pub sphere: bool,
    /// The particle is fixed (infinitely heavy for m*).
    pub fixed: bool,
}

/// Particles per parallel task of the refresh.
const REFRESH_CHUNK: usize = 4096;

/// Refresh `bodies` (resized to N once) from the particle arrays.
pub fn refresh_bodies(particles: &Particles, bodies: &mut Vec<ContactBody>) {
    let p = particles;
    bodies.resize(p.len(), ContactBody::default());
    bodies
        .par_chunks_mut(REFRESH_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            for (offset, body) in chunk.iter_mut().enumerate() {
                let i = c * REFRESH_CHUNK + offset;
                *body = ContactBody {
                    position: p.position[i],
                    radius: p.radius[i],
                    velocity: p.velocity[i],
                    mass: p.mass[i],
                    angular_velocity: p.angular_velocity[i],
                    material: p.material[i] as u32,
                    sphere: p.shape[i] == ParticleShape::Sphere,
                    fixed: p.fixed[i],
                };
            }
        });
}

/// m* of two bodies (kg); a fixed body counts as infinitely heavy.
#[inline]
pub fn effective_mass(a: &ContactBody, b: &ContactBody) -> f64 {
    match (a.fixed, b.fixed) {
        (true, false) => b.mass,
        (false, true) => a.mass,
        _ => a.mass * b.mass / (a.mass + b.mass),
    }
}
