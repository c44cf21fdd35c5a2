//! Energy balance of the deforming periodic cell: the work of the cell on
//! the contacts, `W = ∫ Σ_c f_c · (L l_c) dt`, is what the fluctuating
//! kinetic energy and the elastic energy gain,
//! `ΔK + ΔU = W` (f on i by j, l = x_j + h n − x_i; from
//! `dl/dt = ṽ_j − ṽ_i + L l` and the pairwise opposite forces), for
//! frictionless, undamped Hertz contacts, α = 0, g = 0.

mod common_dem;

use common_dem::{quartz, seed};
use fexdem::dem::boundary::periodic::PeriodicCell;
use fexdem::dem::material::Damping;
use fexdem::dem::particles::Particles;
use fexdem::dem::snapshot::StressOverrides;
use fexdem::dem::system::DemSystem;
use fexdem::stress::formulas::all_tensors;
use nalgebra::{Matrix3, Vector3};

const R: f64 = 1e-3;

/// 64 spheres (radius 0.7 mm) on a jittered lattice with pseudo-random
/// velocities in a 12 mm periodic cube.
fn gas(friction: f64, damping: f64, speed: f64, dt: f64) -> DemSystem {
    let mut material = quartz(Damping::Ratio(damping));
    material.friction = friction;
    let side = 12.0 * R;
    let mut particles = Particles::default();
    let mut k = 0usize;
    for a in 0..4 {
        for b in 0..4 {
            for c in 0..4 {
                k += 1;
                let u = |m: usize| ((k * m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                let x = (Vector3::new(a as f64, b as f64, c as f64) + Vector3::repeat(0.5))
                    * (side / 4.0)
                    + Vector3::new(u(5), u(13), u(17)) * 0.5 * R;
                let v = Vector3::new(u(3), u(7), u(11)) * speed;
                particles.push_sphere(&seed(x, 0.7 * R, v), material.density);
            }
        }
    }
    let mut system = DemSystem::new(particles, vec![material], Vec::new(), dt);
    system
        .set_periodic_cell(PeriodicCell::new_box(
            Vector3::zeros(),
            Vector3::repeat(side),
        ))
        .unwrap();
    system
}

/// Fluctuating kinetic energy at the force instant, elastic Hertz energy
/// 2/5 F δ, and the power of the cell Σ f · (L l) (W).
fn energies(system: &DemSystem) -> (f64, f64, f64) {
    let p = &system.particles;
    let kinetic: f64 = (0..p.len())
        .map(|i| 0.5 * p.mass[i] * system.velocity_now(i).norm_squared())
        .sum();
    let elastic: f64 = system
        .contacts
        .result
        .iter()
        .filter(|r| r.overlap > 0.0)
        .map(|r| 0.4 * r.normal_force * r.overlap)
        .sum();
    let gradient = system.periodic.as_ref().unwrap().velocity_gradient;
    let power: f64 = (0..system.contacts.result.len())
        .filter(|&k| system.contacts.result[k].overlap > 0.0)
        .map(|k| {
            system.contacts.result[k]
                .force
                .dot(&(gradient * system.branch_vector(k)))
        })
        .sum();
    (kinetic, elastic, power)
}

/// Compress then shear the gas; return the energy-balance error
/// |ΔK + ΔU − W| and W.
fn balance(dt: f64) -> (f64, f64) {
    balance_with(dt, -400.0, 600.0)
}

fn balance_with(dt: f64, rate: f64, rate_shear: f64) -> (f64, f64) {
    let mut system = gas(0.0, 0.0, 2.0, dt);
    let steps = (1.2e-3 / dt).round() as usize;
    system.step().unwrap();
    let (k0, u0, _) = energies(&system);
    let mut work = 0.0;
    let compression = rate * Matrix3::identity();
    let shear = Matrix3::new(0.0, rate_shear, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for n in 0..steps {
        let gradient = if n < steps / 2 { compression } else { shear };
        system.periodic.as_mut().unwrap().velocity_gradient = gradient;
        // The cell deforms over the step [n, n+1] with this L; the contact
        // power is sampled at both ends (trapezoid).
        let (_, _, before) = energies(&system);
        system.step().unwrap();
        let (_, _, after) = energies(&system);
        work += 0.5 * (before + after) * dt;
    }
    let (k1, u1, _) = energies(&system);
    ((k1 + u1 - k0 - u0 - work).abs(), work)
}

/// The balance holds to the time-stepping error of the collisions (the
/// leapfrog through Hertz contacts, ~1e-5 of the kinetic energy here):
/// below 1e-3 of the work, and smaller at the smaller step. A wrong affine
/// drift or work formula would miss by O(1).
#[test]
fn work_of_the_cell_balances_the_energy() {
    let (coarse, work) = balance(2e-7);
    let (fine, work_fine) = balance(1e-7);
    eprintln!("energy balance: error {coarse:.3e} J (dt 2e-7), {fine:.3e} J (dt 1e-7), work {work:.3e} J / {work_fine:.3e} J");
    assert!(work_fine > 0.0, "compression and shear of a gas take work");
    assert!(
        fine < 1e-3 * work_fine,
        "error {fine:e} vs work {work_fine:e}"
    );
    assert!(
        fine < coarse,
        "error falls with the step: {coarse:e} → {fine:e}"
    );
}

/// A frictional, damped gas compressed into a packing and then sheared by
/// the cell: the energy guard does not fire (the cell's work is in the
/// budget), the broad phase finds every touching pair (brute force over
/// the images), the packing carries a compressive mean stress, and Bagi
/// equals Weber (no external contacts in a periodic cell).
#[test]
fn compressed_and_sheared_packing_runs_and_bagi_equals_weber() {
    let mut system = gas(0.5, 0.3, 1.0, 2e-7);
    system.background_damping = 500.0;
    // Fast to a loose gas, then slowly until the packing carries 100 kPa.
    let set = |system: &mut DemSystem, gradient: Matrix3<f64>| {
        system.periodic.as_mut().unwrap().velocity_gradient = gradient;
    };
    set(&mut system, -600.0 * Matrix3::identity());
    for _ in 0..6000 {
        system.step().unwrap();
    }
    set(&mut system, -100.0 * Matrix3::identity());
    let mut pressure = 0.0;
    for _ in 0..100 {
        for _ in 0..100 {
            system.step().unwrap();
        }
        let t = all_tensors(&system.stress_input(&StressOverrides::default()));
        pressure = -t.weber.trace() / 3.0;
        if pressure > 1e6 {
            break;
        }
    }
    assert!(pressure > 1e6, "the gas jams: p = {pressure:e} Pa");
    set(&mut system, Matrix3::zeros());
    for _ in 0..1000 {
        system.step().unwrap();
    }
    set(
        &mut system,
        Matrix3::new(0.0, 300.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    );
    for n in 0..2000 {
        system.step().unwrap();
        if n % 250 == 0 {
            // The broad phase through the images misses no contact.
            assert_eq!(system.contacts.touching(), brute_force_contacts(&system));
        }
    }
    let input = system.stress_input(&StressOverrides::default());
    let t = all_tensors(&input);
    let mean = t.weber.trace() / 3.0;
    eprintln!(
        "packing: {} contacts, solid fraction {:.3}, mean stress {mean:.3e} Pa, shear {:.3e} Pa",
        system.contacts.touching(),
        input.particles.iter().map(|p| p.volume).sum::<f64>() / input.volume,
        t.weber[(0, 1)]
    );
    assert!(system.contacts.touching() > 0, "a contact network");
    assert!(mean < 0.0, "compressive");
    assert!((t.bagi - t.weber).norm() <= 1e-12 * t.weber.norm());
}

/// Touching pairs by brute force over all pairs and the 27 nearest images.
fn brute_force_contacts(system: &DemSystem) -> usize {
    let p = &system.particles;
    let cell = system.periodic.as_ref().unwrap();
    let mut count = 0;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            for a in -1..=1 {
                for b in -1..=1 {
                    for c in -1..=1 {
                        let l = p.position[j] + cell.image_offset(&[a, b, c]) - p.position[i];
                        if l.norm() < p.radius[i] + p.radius[j] {
                            count += 1;
                        }
                    }
                }
            }
        }
    }
    count
}

/// Compressing a gas that starts at rest: all its kinetic energy comes
/// from the work of the cell, which the energy guard must count (without
/// it the budget is zero and the first collision would stop the run).
#[test]
fn compression_from_rest_does_not_trip_the_energy_guard() {
    let mut system = gas(0.5, 0.3, 0.0, 2e-7);
    system.periodic.as_mut().unwrap().velocity_gradient = -600.0 * Matrix3::identity();
    let mut steps = 0;
    while system.contacts.touching() == 0 && steps < 8000 {
        system.step().unwrap();
        steps += 1;
    }
    assert!(
        system.contacts.touching() > 0,
        "the compression made contacts"
    );
    for _ in 0..300 {
        system.step().unwrap();
    }
    system.periodic.as_mut().unwrap().velocity_gradient = Matrix3::zeros();
    for _ in 0..500 {
        system.step().unwrap();
    }
    assert!(system.kinetic_energy() > 0.0, "and stirred the gas");
}
