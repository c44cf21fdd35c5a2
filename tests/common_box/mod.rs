//! The packed box of the engine's bit-identity tests (included with
//! `mod common_box;`): a jittered lattice of spheres of two sizes, with
//! friction, in a box of five fixed walls and a lid moving down, under
//! gravity. The including test also includes `mod common_dem;`.
#![allow(dead_code)]

use super::common_dem::{fixed_wall, quartz, seed};
use fexdem::dem::boundary::wall::{Wall, WallMotion};
use fexdem::dem::material::{Damping, Material};
use fexdem::dem::particles::{ParticleSeed, Particles};
use fexdem::dem::system::DemSystem;
use nalgebra::Vector3;

/// The larger radius of the lattice (m); every third sphere has 0.9 R.
pub const R: f64 = 1e-3;

/// The spheres `lattice` (seeds and edge lengths) in the box.
pub fn packed_box_of(lattice: (Vec<ParticleSeed>, (f64, f64, f64))) -> DemSystem {
    let (seeds, lengths) = lattice;
    let material = friction_material();
    let mut particles = Particles::default();
    for seed in &seeds {
        particles.push_sphere(seed, material.density);
    }
    box_around(particles, vec![material], lengths)
}

/// The particles in a box with edge lengths `lx`, `ly`, `lz`: five fixed
/// walls and a lid moving down at 0.02 m/s, under gravity; Δt = 2e-8 s.
pub fn box_around(
    particles: Particles,
    materials: Vec<Material>,
    (lx, ly, lz): (f64, f64, f64),
) -> DemSystem {
    let walls = vec![
        fixed_wall(Vector3::zeros(), Vector3::x()),
        fixed_wall(Vector3::new(lx, 0.0, 0.0), -Vector3::x()),
        fixed_wall(Vector3::zeros(), Vector3::y()),
        fixed_wall(Vector3::new(0.0, ly, 0.0), -Vector3::y()),
        fixed_wall(Vector3::zeros(), Vector3::z()),
        Wall::new(
            Vector3::new(0.0, 0.0, lz),
            -Vector3::z(),
            0,
            WallMotion::Velocity(Vector3::new(0.0, 0.0, -0.02)),
        ),
    ];
    let mut s = DemSystem::new(particles, materials, walls, 2e-8);
    s.gravity = Vector3::new(0.0, 0.0, -9.81);
    s
}

/// The paper's quartz with friction 0.5 and damping ratio 0.2.
pub fn friction_material() -> Material {
    let mut material = quartz(Damping::Ratio(0.2));
    material.friction = 0.5;
    material
}

/// The jittered lattice of nx × ny × nz spheres and its edge lengths (m).
pub fn lattice_of(nx: usize, ny: usize, nz: usize) -> (Vec<ParticleSeed>, (f64, f64, f64)) {
    let pitch = 1.99 * R;
    let mut seeds = Vec::new();
    for c in 0..nz {
        for b in 0..ny {
            for a in 0..nx {
                let k = seeds.len() + 1;
                let u = |m: usize| ((k * m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                let x = (Vector3::new(a as f64, b as f64, c as f64) + Vector3::repeat(0.5)) * pitch
                    + Vector3::new(u(5), u(13), u(17)) * 0.02 * R;
                let r = if k % 3 == 0 { 0.9 * R } else { R };
                seeds.push(seed(x, r, Vector3::new(u(3), u(7), u(11)) * 0.05));
            }
        }
    }
    let lengths = (nx as f64 * pitch, ny as f64 * pitch, nz as f64 * pitch);
    (seeds, lengths)
}
