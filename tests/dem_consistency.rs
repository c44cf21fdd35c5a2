//! `dem::consistency::check_consistency`, the guard of a decoded
//! checkpoint: a state the engine itself produced (spheres in contact
//! with each other and with walls, after steps) is consistent, and each
//! kind of impossible state a forged file can carry — an index out of
//! range, arrays of different lengths, a non-positive mass, a non-finite
//! number — is refused with a message that names what is wrong.

mod common_dem;

use common_dem::{fixed_wall, quartz, seed, system};
use fexdem::dem::consistency::check_consistency;
use fexdem::dem::material::Damping;
use fexdem::dem::system::DemSystem;
use nalgebra::Vector3;

/// Three touching spheres of radius 1 mm on a floor, after 50 steps:
/// pairs, histories and wall slots are populated.
fn settled_system() -> DemSystem {
    let r = 1e-3;
    let seeds: Vec<_> = (0..3)
        .map(|k| {
            seed(
                Vector3::new(k as f64 * 1.98 * r, 0.0, 0.99 * r),
                r,
                Vector3::zeros(),
            )
        })
        .collect();
    let floor = fixed_wall(Vector3::zeros(), Vector3::z());
    let mut s = system(quartz(Damping::Restitution(0.5)), &seeds, vec![floor], 1e-8);
    for _ in 0..50 {
        s.step().expect("a gentle step");
    }
    assert!(!s.neighbours.pair_i.is_empty(), "the test needs pairs");
    s
}

fn refused(corrupt: impl FnOnce(&mut DemSystem), expected: &str) {
    let mut s = settled_system();
    corrupt(&mut s);
    let message = check_consistency(&s).expect_err("a corrupted state must be refused");
    assert!(
        message.contains(expected),
        "message {message:?} should name {expected:?}"
    );
}

#[test]
fn a_state_the_engine_produced_is_consistent() {
    check_consistency(&settled_system()).expect("consistent");
}

#[test]
fn out_of_range_indices_are_refused() {
    refused(|s| s.neighbours.pair_j[0] = 3, "pair (0, 3)");
    refused(|s| s.particles.material[1] = 7, "particle 1: material 7");
    refused(|s| s.walls[0].material = 2, "wall 0: material 2");
    refused(|s| s.particles.id[1] = 3, "particle id 3");
    refused(|s| s.particles.id[2] = 0, "particle id 0 is repeated");
}

#[test]
fn arrays_of_different_lengths_are_refused() {
    refused(
        |s| {
            s.particles.mass.pop();
        },
        "entries of mass",
    );
    refused(
        |s| {
            s.particles.id.pop();
        },
        "entries of id",
    );
    refused(
        |s| {
            s.contacts.history.pop();
        },
        "histories",
    );
    refused(
        |s| {
            s.wall_history.pop();
        },
        "particle–wall slots",
    );
}

#[test]
fn impossible_values_are_refused() {
    refused(|s| s.particles.mass[2] = 0.0, "particle 2: radius and mass");
    refused(
        |s| s.particles.position[0].x = f64::NAN,
        "particle 0: position",
    );
    refused(
        |s| s.particles.velocity[1].y = f64::INFINITY,
        "particle 1: velocity",
    );
    refused(|s| s.dt = -1e-8, "time step");
    refused(|s| s.walls[0].normal *= 2.0, "unit vector");
    refused(|s| s.neighbours.skin = 0.0, "skin");
}
