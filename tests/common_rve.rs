//! Shared builders of the RVE tests (included with `mod common_rve;`).
#![allow(dead_code)]

use fexdem::dem::material::{Damping, Material};
use fexdem::dem::particles::{ParticleSeed, Particles};
use fexdem::dem::system::DemSystem;
use fexdem::rve::{Boundary, Cell, Rve};
use nalgebra::{UnitQuaternion, Vector3};

/// The paper's quartz, frictionless, with contact damping ratio 0.5.
pub fn quartz(friction: f64) -> Material {
    Material {
        name: "quartz".into(),
        young: 4.5e10,
        poisson: 0.25,
        density: 2650.0,
        friction,
        wall_friction: friction,
        damping: Damping::Ratio(0.5),
    }
}

/// A rigid wall material (E = 1e25 Pa).
pub fn rigid() -> Material {
    Material {
        name: "rigid".into(),
        young: 1e25,
        poisson: 0.25,
        density: 1.0,
        friction: 0.0,
        wall_friction: 0.0,
        damping: Damping::Ratio(0.5),
    }
}

/// A simple-cubic lattice of `n³` spheres of radius `r` at spacing `s`
/// (centres at (k + 1/2) s), in a walled cell of side n s: the walls sit
/// s/2 from the outer centres, so a rigid wall has the overlap r − s/2 =
/// δ/2 and the stiffness 2 k_n of a pair (its mirror image), and the
/// lattice is at rest and deforms affinely.
pub fn walled_lattice(n: usize, r: f64, s: f64, friction: f64, dt: f64) -> Rve {
    let material = quartz(friction);
    let mut particles = Particles::default();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x = Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * s;
                particles.push_sphere(
                    &ParticleSeed {
                        position: x,
                        radius: r,
                        orientation: UnitQuaternion::identity(),
                        velocity: Vector3::zeros(),
                        angular_velocity: Vector3::zeros(),
                        material: 0,
                        fixed: false,
                    },
                    material.density,
                );
            }
        }
    }
    let (lower, upper) = (Vector3::zeros(), Vector3::repeat(n as f64 * s));
    let walls = Cell::face_walls(lower, upper, 1);
    let system = DemSystem::new(particles, vec![material, rigid()], walls, dt);
    Rve::new(
        system,
        Cell::new(Boundary::Walls { first_wall: 0 }, lower, upper),
    )
    .expect("cell")
}

/// The same lattice in a periodic cell of side n s (no walls): every
/// sphere has six neighbours, through the images at the faces.
pub fn periodic_lattice(n: usize, r: f64, s: f64, friction: f64, dt: f64) -> Rve {
    let walled = walled_lattice(n, r, s, friction, dt);
    periodic_rve_of(
        walled.system().particles.clone(),
        n as f64 * s,
        friction,
        dt,
    )
}

/// `particles` in a periodic cell [0, side]³ of quartz with `friction`.
pub fn periodic_rve_of(particles: Particles, side: f64, friction: f64, dt: f64) -> Rve {
    let (lower, upper) = (Vector3::zeros(), Vector3::repeat(side));
    let mut system = DemSystem::new(particles, vec![quartz(friction)], Vec::new(), dt);
    system
        .set_periodic_cell(fexdem::dem::boundary::periodic::PeriodicCell::new_box(
            lower, upper,
        ))
        .expect("thick enough");
    Rve::new(system, Cell::new(Boundary::Periodic, lower, upper)).expect("cell")
}
