//! Shared builders for the engine tests (included with `mod common_dem;`).
#![allow(dead_code)]

use fexdem::dem::boundary::wall::{Wall, WallMotion};
use fexdem::dem::material::{Damping, Material};
use fexdem::dem::particles::{ParticleSeed, Particles};
use fexdem::dem::system::DemSystem;
use nalgebra::{UnitQuaternion, Vector3};

pub fn material(name: &str, young: f64, poisson: f64, density: f64, damping: Damping) -> Material {
    Material {
        name: name.into(),
        young,
        poisson,
        density,
        friction: 0.5,
        wall_friction: 0.5,
        damping,
    }
}

/// The paper's quartz (Table 2) with the given damping.
pub fn quartz(damping: Damping) -> Material {
    material("quartz", 4.5e10, 0.25, 2650.0, damping)
}

/// Glass-like second material.
pub fn glass(damping: Damping) -> Material {
    material("glass", 6.3e10, 0.23, 2500.0, damping)
}

pub fn seed(position: Vector3<f64>, radius: f64, velocity: Vector3<f64>) -> ParticleSeed {
    ParticleSeed {
        position,
        radius,
        orientation: UnitQuaternion::identity(),
        velocity,
        angular_velocity: Vector3::zeros(),
        material: 0,
        fixed: false,
    }
}

/// A system of spheres of one material, optionally with walls.
pub fn system(material: Material, seeds: &[ParticleSeed], walls: Vec<Wall>, dt: f64) -> DemSystem {
    let mut particles = Particles::default();
    for s in seeds {
        particles.push_sphere(s, material.density);
    }
    DemSystem::new(particles, vec![material], walls, dt)
}

pub fn fixed_wall(point: Vector3<f64>, normal: Vector3<f64>) -> Wall {
    Wall::new(point, normal, 0, WallMotion::Fixed)
}

/// Run `f` on a rayon pool of `threads` threads (determinism tests).
#[allow(dead_code)]
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
        .install(f)
}
