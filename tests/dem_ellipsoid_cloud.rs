//! A free cloud of colliding ellipsoids (and a few spheres): conservation
//! of linear and angular momentum, bit-identical results for one and two
//! threads, and the sphere limit of the ellipsoid code path.

mod common_dem;
use common_dem::*;
use fexdem::dem::material::Damping;
use fexdem::dem::packing::{random_orientations, random_spheres, GenerateSpec};
use fexdem::dem::particles::Particles;
use fexdem::dem::system::DemSystem;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT: f64 = 2.0e-7;

/// 50 grains in a 1.5 cm box: every fifth a sphere, the others ellipsoids
/// of aspect 1 : 0.8 : 0.6 in random orientations; random spins, velocities
/// towards the centre so that they collide; no gravity, no walls.
fn cloud() -> DemSystem {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let side = 0.015;
    let grains = random_spheres(&GenerateSpec {
        count: 50,
        radius_min: 1.0e-3,
        radius_max: 2.0e-3,
        lower: Vector3::zeros(),
        upper: Vector3::repeat(side),
        seed: 5,
    })
    .expect("packing");
    let orientations = random_orientations(grains.len(), 5);
    let mut material = quartz(Damping::Restitution(0.5));
    material.friction = 0.5;
    let mut particles = Particles::default();
    for (k, ((x, r), q)) in grains.iter().zip(orientations).enumerate() {
        let mut s = seed(*x, *r, Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3)));
        s.velocity -= (x - Vector3::repeat(0.5 * side)) * 150.0;
        s.angular_velocity = Vector3::from_fn(|_, _| rng.random_range(-500.0..500.0));
        s.orientation = q;
        if k % 5 == 0 {
            particles.push_sphere(&s, material.density);
        } else {
            particles
                .push_ellipsoid(&s, Vector3::new(1.0, 0.8, 0.6) * *r, material.density)
                .expect("ellipsoid");
        }
    }
    DemSystem::new(particles, vec![material], vec![], DT)
}

/// Σ m v and Σ (m x_n × v_{n+1/2} + L_i), with the spin momentum at the half
/// step `L_i = J(q_{n+1/2}) ω_{n+1/2}`, `q_{n+1/2} = exp(Δt/2 ω) q_n`, which is
/// what the rigid-body kick advances by `Δt T_n` (integrate.rs). Pair forces
/// are equal and opposite and act at one contact point, so
/// Σ (x_i × F_i + T_i) = 0 and the kick changes the total by zero; the drift
/// leaves x × v unchanged. Also returns the scales Σ|m v| and
/// Σ (|m x × v| + |L_i|).
fn momenta(s: &DemSystem) -> (Vector3<f64>, Vector3<f64>, f64, f64) {
    let p = &s.particles;
    let (mut linear, mut angular, mut scale_l, mut scale_h) =
        (Vector3::zeros(), Vector3::zeros(), 0.0, 0.0);
    for i in 0..p.len() {
        let w = p.angular_velocity[i];
        let q_half = UnitQuaternion::from_scaled_axis(w * (0.5 * DT)) * p.orientation[i];
        let spin = q_half.transform_vector(
            &q_half
                .inverse_transform_vector(&w)
                .component_mul(&p.inertia[i]),
        );
        let orbital = p.position[i].cross(&p.velocity[i]) * p.mass[i];
        linear += p.velocity[i] * p.mass[i];
        angular += orbital + spin;
        scale_l += p.mass[i] * p.velocity[i].norm();
        scale_h += orbital.norm() + spin.norm();
    }
    (linear, angular, scale_l, scale_h)
}

#[test]
fn colliding_ellipsoids_conserve_linear_and_angular_momentum() {
    let mut sys = cloud();
    sys.step().expect("step");
    let (l0, h0, scale_l, scale_h) = momenta(&sys);
    let steps = 15_000;
    let mut contact_steps = 0;
    let mut ellipsoid_contact_steps = 0;
    for _ in 0..steps {
        sys.step().expect("step");
        for (k, r) in sys.contacts.result.iter().enumerate() {
            if r.overlap > 0.0 {
                contact_steps += 1;
                let (i, j) = (
                    sys.neighbours.pair_i[k] as usize,
                    sys.neighbours.pair_j[k] as usize,
                );
                if !(sys.particles.is_sphere(i) && sys.particles.is_sphere(j)) {
                    ellipsoid_contact_steps += 1;
                }
            }
        }
    }
    let (l1, h1, _, _) = momenta(&sys);
    let dl = (l1 - l0).norm() / scale_l;
    let dh = (h1 - h0).norm() / scale_h;
    println!("{contact_steps} contact-steps ({ellipsoid_contact_steps} with an ellipsoid): |ΔP|/ΣmV = {dl:.2e}, |ΔH|/scale = {dh:.2e}");
    assert!(
        ellipsoid_contact_steps > 1000,
        "the cloud must collide ({ellipsoid_contact_steps} ellipsoid contact-steps)"
    );
    // Linear momentum: equal and opposite forces, round-off of the sums only.
    assert!(dl < 1e-12, "linear momentum drift {dl:e}");
    // Angular momentum: exact for the scheme; round-off of ~10 operations
    // per particle and step (each ≤ ε relative to the largest term),
    // accumulating at worst linearly: steps · 10 ε = 3.3e-11 of the scale.
    let bound = steps as f64 * 10.0 * f64::EPSILON;
    assert!(dh < bound, "angular momentum drift {dh:e} > {bound:e}");
}

fn run_on_threads(threads: usize, steps: usize) -> DemSystem {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut sys = cloud();
        for _ in 0..steps {
            sys.step().expect("step");
        }
        sys
    })
}

#[test]
fn ellipsoid_results_are_bit_identical_for_one_and_two_threads() {
    let (a, b) = (run_on_threads(1, 4000), run_on_threads(2, 4000));
    assert!(a.contacts.touching() > 0 || a.neighbours.builds > 1);
    let (p, q) = (&a.particles, &b.particles);
    for i in 0..p.len() {
        assert_eq!(p.position[i], q.position[i], "position of {i}");
        assert_eq!(p.orientation[i], q.orientation[i], "orientation of {i}");
        assert_eq!(p.velocity[i], q.velocity[i], "velocity of {i}");
        assert_eq!(p.angular_velocity[i], q.angular_velocity[i], "spin of {i}");
        assert_eq!(p.force[i], q.force[i], "force on {i}");
    }
}

/// Two grains in an oblique frictional collision with spin, as spheres and
/// as ellipsoids a = b = c = r through the ellipsoid narrow phase and the
/// rigid-body integrator: the same physics, so the same trajectories to
/// round-off (the Newton solution of the narrow phase is exact for spheres:
/// overlap r_A + r_B − |d|, normal d/|d|, R* = r_A r_B/(r_A + r_B), and the
/// rigid-body kick with isotropic J reduces to the sphere form).
#[test]
fn ellipsoids_with_equal_axes_behave_like_spheres() {
    let build = |as_ellipsoid: bool| {
        let material = quartz(Damping::Restitution(0.6));
        let (r1, r2) = (1.5e-3, 2.0e-3);
        let mut a = seed(
            Vector3::new(-r1, 0.3e-3, 0.1e-3),
            r1,
            Vector3::new(0.8, 0.1, 0.0),
        );
        a.angular_velocity = Vector3::new(30.0, -200.0, 90.0);
        a.orientation = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let mut b = seed(
            Vector3::new(r2 + 1e-5, 0.0, 0.0),
            r2,
            Vector3::new(-0.5, 0.0, 0.2),
        );
        b.angular_velocity = Vector3::new(-50.0, 10.0, 300.0);
        let mut particles = Particles::default();
        for s in [&a, &b] {
            if as_ellipsoid {
                particles
                    .push_ellipsoid(s, Vector3::repeat(s.radius), material.density)
                    .expect("ellipsoid");
            } else {
                particles.push_sphere(s, material.density);
            }
        }
        DemSystem::new(particles, vec![material], vec![], 1e-8)
    };
    let (mut spheres, mut ellipsoids) = (build(false), build(true));
    let mut touched = 0;
    let mut worst_force = 0.0_f64;
    for _ in 0..20_000 {
        spheres.step().expect("spheres");
        ellipsoids.step().expect("ellipsoids");
        let (rs, re) = (spheres.contacts.result[0], ellipsoids.contacts.result[0]);
        if rs.overlap > 0.0 {
            touched += 1;
            worst_force = worst_force.max((rs.force - re.force).norm() / rs.force.norm());
            assert!(
                (rs.overlap - re.overlap).abs() < 1e-9 * rs.overlap + 1e-18,
                "overlap {} vs {}",
                rs.overlap,
                re.overlap
            );
        }
    }
    assert!(touched > 100, "the grains must collide ({touched} steps)");
    let (p, q) = (&spheres.particles, &ellipsoids.particles);
    println!("{touched} contact steps, worst relative force difference {worst_force:.2e}");
    // Round-off: the two paths evaluate the same formulas in a different
    // order (≈ 1e-16 relative per operation); through ~2000 contact steps
    // the differences stay ≲ 1e-11 of the contact force (overlap ≈ 1e-6 m
    // amplifies an absolute position error ε·1e-3 m to 1e-13 relative).
    assert!(worst_force < 1e-8, "force differs by {worst_force:e}");
    for i in 0..2 {
        assert!((p.velocity[i] - q.velocity[i]).norm() < 1e-10 * p.velocity[i].norm().max(1.0));
        assert!(
            (p.angular_velocity[i] - q.angular_velocity[i]).norm()
                < 1e-9 * p.angular_velocity[i].norm()
        );
        assert!((p.position[i] - q.position[i]).norm() < 1e-15);
    }
}

/// Along the cloud's collisions under gravity without background damping,
/// `de_saxce` = `nicot_modified`ᵀ at every sampled step: both are Chree's
/// exact average (eq. 7) when each particle's a, Ω, dΩ obey its force and
/// moment balance at the force instant (Euler's equations with the rotating
/// J and chi of the ellipsoids). Round-off bound 1e-9 of the largest
/// component, as for the sphere runs (sums of many terms of different sizes).
#[test]
fn de_saxce_equals_nicot_modified_transposed_for_colliding_ellipsoids() {
    let mut sys = cloud();
    sys.gravity = Vector3::new(0.0, 0.0, -9.81);
    let overrides = fexdem::dem::snapshot::StressOverrides {
        volume: Some(0.015_f64.powi(3)),
        origin: Some(Vector3::repeat(0.0075)),
    };
    let mut checked = 0;
    let (mut largest_inertial, mut largest_bagi) = (0.0_f64, 0.0_f64);
    for n in 1..=6000 {
        sys.step().expect("step");
        if n % 250 != 0 {
            continue;
        }
        let report = fexdem::stress::evaluate(&sys.stress_input(&overrides));
        let de_saxce = report.stress.de_saxce.matrix();
        let nicot = report.stress.nicot_modified.matrix();
        let bagi = report.stress.bagi.matrix();
        // Scale: the largest component of either side (before the first
        // contacts both hold only the gravity and inertial terms).
        let scale = de_saxce.abs().max().max(nicot.abs().max());
        let gap = (de_saxce - nicot.transpose()).abs().max();
        assert!(
            gap < 1e-9 * scale,
            "step {n}: |de_saxce − nicot_modifiedᵀ| = {gap:e}, scale {scale:e}"
        );
        largest_inertial = largest_inertial.max((nicot - bagi).abs().max());
        largest_bagi = largest_bagi.max(bagi.abs().max());
        checked += 1;
    }
    assert!(checked == 24);
    // The inertial terms are not negligible in this state (so the identity
    // tests them): nicot_modified − bagi = −(1/V) Σ N^p.
    let inertial = largest_inertial / largest_bagi;
    println!("largest |Σ N^p|/V relative to the largest Bagi component: {inertial:.2e}");
    assert!(inertial > 1e-3, "inertial terms {inertial:e}");
}
