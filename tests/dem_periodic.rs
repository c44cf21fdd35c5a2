//! The periodic cell deformed by a velocity gradient L (`dem::boundary::periodic`):
//! wrapping, contacts through images, the lattice stress, the affine motion
//! and momentum conservation.

mod common_dem;

use common_dem::{quartz, seed};
use fexdem::dem::boundary::periodic::PeriodicCell;
use fexdem::dem::ellipsoid::{ellipsoid_contact, ContactResult, Ellipsoid, EllipsoidPose};
use fexdem::dem::material::{effective_young, Damping, Material};
use fexdem::dem::packing::{random_spheres_periodic, GenerateSpec};
use fexdem::dem::particles::{ParticleSeed, Particles};
use fexdem::dem::snapshot::StressOverrides;
use fexdem::dem::system::DemSystem;
use fexdem::stress::formulas::all_tensors;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

const R: f64 = 1e-3;

fn spheres(
    material: &Material,
    seeds: &[ParticleSeed],
    cell: Option<PeriodicCell>,
    dt: f64,
) -> DemSystem {
    let mut particles = Particles::default();
    for s in seeds {
        particles.push_sphere(s, material.density);
    }
    let mut system = DemSystem::new(particles, vec![material.clone()], Vec::new(), dt);
    system.periodic = cell;
    system
}

fn cube_cell(side: f64) -> PeriodicCell {
    PeriodicCell::new_box(Vector3::zeros(), Vector3::repeat(side))
}

/// A sphere leaving through the +x face re-enters through the −x face:
/// after the wrap its position differs from the unwrapped straight path by
/// exactly one edge, and its (fluctuating) velocity is unchanged.
#[test]
fn particle_crossing_a_face_reenters_on_the_opposite_face() {
    let side = 10.0 * R;
    let v = Vector3::new(2.0, 0.3, -0.1);
    let x0 = Vector3::new(side - 1.5 * R, 4.0 * R, 6.0 * R);
    let dt = 1e-6;
    let mut system = spheres(
        &quartz(Damping::Ratio(0.1)),
        &[seed(x0, R, v)],
        Some(cube_cell(side)),
        dt,
    );
    let steps = 2000; // travels 4 mm = 4 R along x: through the face
    for _ in 0..=steps {
        system.step().unwrap();
    }
    // The state is at the force instant of step `steps`.
    let unwrapped = x0 + v * (dt * steps as f64);
    let x = system.particles.position[0];
    assert!(
        unwrapped.x > side,
        "the particle must have crossed the face"
    );
    let expected = unwrapped - Vector3::new(side, 0.0, 0.0);
    assert!((x - expected).norm() < 1e-12 * side, "{x} vs {expected}");
    assert_eq!(system.particles.velocity[0], v);
}

/// Lees–Edwards: in simple shear `v_x = γ̇ (y − y_c)` a particle with the
/// fluctuating velocity ṽ = (0, v_y, 0) leaving through the top face
/// re-enters through the bottom one shifted in x by the cell's offset γ H
/// (γ = γ̇ t) and with its full x velocity lowered by γ̇ H — the image
/// velocity. The continuous trajectory
/// `x = x₀ + γ̇ [(y₀ − y_c) t + v_y t²/2]`, `y = y₀ + v_y t` is reproduced
/// to round-off (the midpoint drift is exact here).
#[test]
fn lees_edwards_image_position_and_velocity() {
    let side = 10.0 * R;
    let rate = 200.0;
    let mut cell = cube_cell(side);
    cell.velocity_gradient[(0, 1)] = rate;
    let centre = cell.centre();
    let (x0, vy) = (Vector3::new(5.0 * R, 8.0 * R, 5.0 * R), 2.0);
    let dt = 1e-6;
    let mut system = spheres(
        &quartz(Damping::Ratio(0.1)),
        &[seed(x0, R, Vector3::new(0.0, vy, 0.0))],
        Some(cell),
        dt,
    );
    let steps = 2000; // y travels 4 mm: through the top face
    for _ in 0..=steps {
        system.step().unwrap();
    }
    let t = dt * steps as f64;
    let y = x0.y + vy * t;
    let x = x0.x + rate * ((x0.y - centre.y) * t + 0.5 * vy * t * t);
    assert!(y > side, "the particle must have crossed the top face");
    let gamma = rate * t;
    let expected = Vector3::new(x - gamma * side, y - side, x0.z);
    let cell = system.periodic.as_ref().unwrap();
    // x may in turn have wrapped through the x faces: compare modulo the x edge.
    let mut got = system.particles.position[0];
    got.x -= side * ((got.x - expected.x) / side).round();
    assert!(
        (got - expected).norm() < 1e-12 * side,
        "{got} vs {expected}"
    );
    let full_unwrapped = rate * (y - centre.y);
    let full = system.full_velocity_now(0);
    assert!(
        (full.x - (full_unwrapped - rate * side)).abs() < 1e-12 * rate * side,
        "{full}"
    );
    assert!((cell.h[(0, 1)] - gamma * side).abs() < 1e-12 * side);
}

/// The same touching pair, once across the x faces of the cell and once
/// inside it, and once in open space with the full velocities
/// v = ṽ + L (x − x_c): the force is the same to round-off, with L ≠ 0 and
/// moving, spinning particles (the image of j moves with the extra L h n).
#[test]
fn contact_across_the_boundary_equals_the_same_contact_inside() {
    let side = 10.0 * R;
    let material = quartz(Damping::Ratio(0.3));
    let gradient = Matrix3::new(0.0, 40.0, 0.0, 0.0, -15.0, 0.0, 10.0, 0.0, 15.0);
    let branch = Vector3::new(1.985 * R, 0.2 * R, -0.1 * R);
    let (vi, vj) = (
        Vector3::new(0.01, -0.02, 0.005),
        Vector3::new(-0.03, 0.01, 0.02),
    );
    let (wi, wj) = (Vector3::new(3.0, -1.0, 2.0), Vector3::new(-2.0, 4.0, 1.0));
    let make = |xi: Vector3<f64>, xj: Vector3<f64>, periodic: bool| {
        let mut cell = cube_cell(side);
        cell.velocity_gradient = gradient;
        let centre = cell.centre();
        let full = |x: Vector3<f64>, v: Vector3<f64>| {
            if periodic {
                v
            } else {
                v + gradient * (x - centre)
            }
        };
        let mut a = seed(xi, R, full(xi, vi));
        a.angular_velocity = wi;
        let mut b = seed(xj, R, full(xj, vj));
        b.angular_velocity = wj;
        let mut system = spheres(&material, &[a, b], periodic.then_some(cell), 1e-7);
        system.evaluate_only().unwrap();
        assert_eq!(system.contacts.touching(), 1);
        let stability = fexdem::dem::stability::stability_sums(&system);
        (
            system.particles.force[0],
            system.particles.torque[0],
            system.particles.torque[1],
            [
                (stability[0].stiffness, stability[0].damping),
                (stability[1].stiffness, stability[1].damping),
            ],
        )
    };
    let xi = Vector3::new(side - 0.5 * R, 5.0 * R, 5.0 * R);
    let across = make(xi, xi + branch - Vector3::new(side, 0.0, 0.0), true);
    let xi_inside = Vector3::new(3.0 * R, 5.0 * R, 5.0 * R);
    let inside = make(xi_inside, xi_inside + branch, true);
    // Open space: the pair where the image sits, with the image's full velocity.
    let open = make(xi, xi + branch, false);
    let scale = inside.0.norm();
    assert!(scale > 0.0);
    for (name, other) in [("across", across), ("open", open)] {
        assert!(
            (other.0 - inside.0).norm() < 1e-12 * scale,
            "{name}: force {} vs {}",
            other.0,
            inside.0
        );
        assert!(
            (other.1 - inside.1).norm() < 1e-12 * scale * R,
            "{name}: torque i"
        );
        assert!(
            (other.2 - inside.2).norm() < 1e-12 * scale * R,
            "{name}: torque j"
        );
        // The explicit-stability sums see the same lever arms: particle j's
        // arm runs from its image, not from its wrapped centroid.
        for (k, (a, b)) in other.3.iter().zip(&inside.3).enumerate() {
            assert!(
                (a.0 - b.0).abs() <= 1e-9 * b.0 && (a.1 - b.1).abs() <= 1e-9 * b.1,
                "{name}: stability sums of particle {k}: {a:?} vs {b:?}"
            );
        }
    }
    // The tangential part is nonzero: L l and the spins do enter.
    let normal = branch.normalize();
    assert!((inside.0 - normal * inside.0.dot(&normal)).norm() > 1e-3 * scale);
}

/// Simple-cubic lattice of equal frictionless spheres with spacing
/// s = 2r − δ filling the periodic cell: every sphere has six contacts
/// carrying the Hertz force F_n = 4/3 E* sqrt(r/2) δ^{3/2}, so
/// σ_xx = σ_yy = σ_zz = −F_n s / s³ = −F_n / s² (compression negative),
/// off-diagonal 0, and Bagi = Weber (no external contacts). The same
/// lattice described by a sheared cell basis h' = h U (U unimodular,
/// a₂' = a₂ + a₁) is the same periodic structure: the same stress.
#[test]
fn simple_cubic_lattice_stress_is_the_closed_form() {
    let mut material = quartz(Damping::Ratio(0.5));
    material.friction = 0.0;
    let delta = 1e-2 * R;
    let s = 2.0 * R - delta;
    let n = 6;
    let side = n as f64 * s;
    let e_star = effective_young(&material, &material);
    let force = 4.0 / 3.0 * e_star * (0.5 * R).sqrt() * delta.powf(1.5);
    let expected = -force / (s * s);
    let offset = Vector3::new(0.3 * s, 0.1 * s, 0.7 * s); // contacts straddle every face
    let mut seeds = Vec::new();
    for a in 0..n {
        for b in 0..n {
            for c in 0..n {
                let x = offset + Vector3::new(a as f64, b as f64, c as f64) * s;
                seeds.push(seed(x, R, Vector3::zeros()));
            }
        }
    }
    let box_cell = cube_cell(side);
    let mut sheared_h = box_cell.h;
    let a2 = sheared_h.column(1) + sheared_h.column(0);
    sheared_h.set_column(1, &a2);
    let sheared = PeriodicCell::from_edges(Vector3::new(-0.2 * s, 0.0, 0.0), sheared_h).unwrap();
    for (name, cell) in [("box", box_cell), ("sheared basis", sheared)] {
        let mut system = spheres(&material, &seeds, Some(cell.clone()), 1e-7);
        system.evaluate_only().unwrap();
        assert_eq!(system.contacts.touching(), 3 * n * n * n, "{name}");
        let input = system.stress_input(&StressOverrides::default());
        assert!((input.volume - side.powi(3)).abs() < 1e-12 * side.powi(3));
        assert!(input.external.is_empty());
        let t = all_tensors(&input);
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { expected } else { 0.0 };
                assert!(
                    (t.weber[(i, j)] - want).abs() < 1e-12 * expected.abs(),
                    "{name}: weber[{i}{j}] = {} vs {want}",
                    t.weber[(i, j)]
                );
            }
        }
        assert!(
            (t.bagi - t.weber).norm() <= 1e-12 * t.weber.norm(),
            "{name}: Bagi = Weber"
        );
        let want = Matrix3::identity() * expected;
        eprintln!(
            "lattice ({name}): sigma_xx {:.6e} Pa, closed form {expected:.6e} Pa, |weber - closed| / |closed| = {:.2e}, |bagi - weber| = {:.1e} Pa",
            t.weber[(0, 0)],
            (t.weber - want).norm() / want.norm(),
            (t.bagi - t.weber).norm()
        );
        // Every particle is in equilibrium: no net force.
        for f in &system.particles.force {
            assert!(f.norm() < 1e-9 * force);
        }
    }
}

/// A sparse lattice (no contacts) in a cell with a general constant L:
/// every particle follows the cell, x − x_c = F (x₀ − x_c), h = F h₀, with
/// F the product of the step maps exp(Δt L) = exp(L t), to round-off, and
/// the fluctuating velocity (so its kinetic energy) stays exactly 0, with
/// background damping on.
#[test]
fn homogeneous_gradient_carries_particles_affinely() {
    let side = 20.0 * R;
    let mut cell = cube_cell(side);
    cell.velocity_gradient = Matrix3::new(30.0, 200.0, 50.0, -100.0, 20.0, 0.0, 40.0, 0.0, -60.0);
    let h0 = cell.h;
    let centre = cell.centre();
    let mut seeds = Vec::new();
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                let x = Vector3::new(a as f64 + 0.5, b as f64 + 0.5, c as f64 + 0.5) * (side / 3.0);
                seeds.push(seed(x, 0.5 * R, Vector3::zeros()));
            }
        }
    }
    let dt = 1e-6;
    let mut system = spheres(&quartz(Damping::Ratio(0.1)), &seeds, Some(cell), dt);
    system.background_damping = 50.0;
    let x0: Vec<Vector3<f64>> = system.particles.position.clone();
    let steps = 1000;
    for _ in 0..=steps {
        system.step().unwrap();
    }
    let gradient = system.periodic.as_ref().unwrap().velocity_gradient;
    let f = (gradient * (dt * steps as f64)).exp();
    assert!(
        (f - Matrix3::identity()).norm() > 0.2,
        "a finite deformation"
    );
    let cell = system.periodic.as_ref().unwrap();
    assert!((cell.h - f * h0).norm() < 1e-12 * side);
    assert!((cell.centre() - centre).norm() < 1e-12 * side);
    let worst = system
        .particles
        .position
        .iter()
        .zip(&x0)
        .map(|(x, x0)| (x - (centre + f * (x0 - centre))).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "affine: |F - I| = {:.3}, max |x - F x0| / side = {:.2e}",
        (f - Matrix3::identity()).norm(),
        worst / side
    );
    for (x, x0) in system.particles.position.iter().zip(&x0) {
        let affine = centre + f * (x0 - centre);
        assert!((x - affine).norm() < 1e-12 * side, "{x} vs {affine}");
    }
    assert_eq!(system.kinetic_energy(), 0.0);
    assert_eq!(system.contacts.touching(), 0);
}

/// A dense frictional gas colliding across the boundaries: the total
/// fluctuating momentum Σ m ṽ is conserved (pairwise opposite contact
/// forces, α = 0, g = 0) to 1e-12 of Σ m |ṽ|, for L = 0 and — a property of
/// the convected scheme — for a simple shear L too; and the run is
/// bit-identical on one and two threads.
#[test]
fn colliding_gas_conserves_momentum_and_is_deterministic() {
    for shear in [0.0, 300.0] {
        let one = run_gas(shear, 1);
        let two = run_gas(shear, 2);
        assert_eq!(one.0, two.0, "1 and 2 threads, shear {shear}");
        let (_, p0, p1, scale, collisions) = one;
        assert!(
            collisions > 20,
            "shear {shear}: only {collisions} contacts through images"
        );
        eprintln!(
            "gas, shear {shear}: |Δp| / Σ m|v| = {:.2e}, {collisions} step-contacts through images",
            (p1 - p0).norm() / scale
        );
        assert!(
            (p1 - p0).norm() < 1e-12 * scale,
            "shear {shear}: {p0} → {p1}"
        );
    }
}

/// The sheared gas with the energy audit off (the sphere pairs in SIMD
/// lanes, `pair_lanes`, with the cell's affine velocity added in the lanes)
/// and on (the scalar staged law): the same positions bit for bit.
#[test]
fn sheared_gas_with_or_without_energy_audit_has_the_same_bits() {
    let with_audit = run_gas_audited(300.0, 1, true);
    let without = run_gas_audited(300.0, 1, false);
    assert!(
        with_audit.4 > 20,
        "only {} contacts through images",
        with_audit.4
    );
    assert!(
        with_audit.0 == without.0,
        "the lanes and the scalar law differ"
    );
}

/// Positions at the end, initial and final momentum, Σ m|v|, the number of
/// step-contacts through an image.
fn run_gas(
    shear: f64,
    threads: usize,
) -> (Vec<Vector3<f64>>, Vector3<f64>, Vector3<f64>, f64, usize) {
    run_gas_audited(shear, threads, true)
}

/// [`run_gas`] with the energy audit on or off.
fn run_gas_audited(
    shear: f64,
    threads: usize,
    audit: bool,
) -> (Vec<Vector3<f64>>, Vector3<f64>, Vector3<f64>, f64, usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let side = 12.0 * R;
        let mut cell = cube_cell(side);
        cell.velocity_gradient[(0, 1)] = shear;
        let mut seeds = Vec::new();
        let mut k = 0usize;
        for a in 0..4 {
            for b in 0..4 {
                for c in 0..4 {
                    k += 1;
                    let x =
                        Vector3::new(a as f64 + 0.5, b as f64 + 0.5, c as f64 + 0.5) * (side / 4.0);
                    // Deterministic pseudo-random velocities (Weyl sequence).
                    let u = |m: usize| ((k * m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                    seeds.push(seed(x, 0.7 * R, Vector3::new(u(3), u(7), u(11)) * 4.0));
                }
            }
        }
        let mut system = spheres(&quartz(Damping::Ratio(0.2)), &seeds, Some(cell), 2e-7);
        system.energy.disabled = !audit;
        let momentum = |s: &DemSystem| -> Vector3<f64> {
            (0..s.particles.len())
                .map(|i| s.particles.velocity[i] * s.particles.mass[i])
                .sum()
        };
        let scale: f64 = (0..system.particles.len())
            .map(|i| system.particles.velocity[i].norm() * system.particles.mass[i])
            .sum();
        let p0 = momentum(&system);
        let mut collisions = 0;
        for _ in 0..6000 {
            system.step().unwrap();
            collisions += (0..system.contacts.result.len())
                .filter(|&q| {
                    system.contacts.result[q].overlap > 0.0
                        && system.neighbours.pair_shift[q] != [0, 0, 0]
                })
                .count();
        }
        (
            system.particles.position.clone(),
            p0,
            momentum(&system),
            scale,
            collisions,
        )
    })
}

/// Two ellipsoids touching across the y faces of the cell, the same pair
/// inside the cell, and the pair in open space with full velocities: the
/// same force and torques (the narrow phase converges to 1e-12, so the
/// tolerance is 1e-8 relative).
#[test]
fn ellipsoid_contact_across_the_boundary() {
    let side = 12.0 * R;
    let material = quartz(Damping::Ratio(0.3));
    let gradient = Matrix3::new(0.0, 0.0, 0.0, 25.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let axes = Vector3::new(1.5 * R, 1.0 * R, 0.8 * R);
    let qi = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5);
    let qj = UnitQuaternion::from_euler_angles(-0.4, 0.7, 0.1);
    let branch = branch_with_overlap(axes, qi, qj, Vector3::new(0.2, 1.0, 0.1), 0.01 * R);
    let make = |xi: Vector3<f64>, xj: Vector3<f64>, periodic: bool| {
        let mut cell = cube_cell(side);
        cell.velocity_gradient = gradient;
        let centre = cell.centre();
        let vi = Vector3::new(0.01, 0.0, -0.01);
        let vj = Vector3::new(0.0, -0.02, 0.0);
        let full = |x: Vector3<f64>, v: Vector3<f64>| {
            if periodic {
                v
            } else {
                v + gradient * (x - centre)
            }
        };
        let mut particles = Particles::default();
        for (x, v, q) in [(xi, vi, qi), (xj, vj, qj)] {
            let mut s = seed(x, axes.x, full(x, v));
            s.orientation = q;
            particles
                .push_ellipsoid(&s, axes, material.density)
                .unwrap();
        }
        let mut system = DemSystem::new(particles, vec![material.clone()], Vec::new(), 1e-7);
        system.periodic = periodic.then_some(cell);
        system.evaluate_only().unwrap();
        assert_eq!(system.contacts.touching(), 1);
        (
            system.particles.force[0],
            system.particles.torque[0],
            system.particles.torque[1],
        )
    };
    let xi = Vector3::new(6.0 * R, side - 0.6 * R, 5.0 * R);
    let across = make(xi, xi + branch - Vector3::new(0.0, side, 0.0), true);
    let xi_inside = Vector3::new(5.0 * R, 4.0 * R, 5.0 * R);
    let inside = make(xi_inside, xi_inside + branch, true);
    let open = make(xi, xi + branch, false);
    let scale = inside.0.norm();
    assert!(scale > 0.0);
    for (name, other) in [("across", across), ("open", open)] {
        assert!(
            (other.0 - inside.0).norm() < 1e-8 * scale,
            "{name}: force {} vs {}",
            other.0,
            inside.0
        );
        assert!(
            (other.1 - inside.1).norm() < 1e-8 * scale * R,
            "{name}: torque i"
        );
        assert!(
            (other.2 - inside.2).norm() < 1e-8 * scale * R,
            "{name}: torque j"
        );
    }
}

/// The branch vector along `direction` at which the two ellipsoids
/// overlap by `overlap` (bisection on the narrow phase, whose overlap falls
/// monotonically with the distance along a fixed direction).
fn branch_with_overlap(
    axes: Vector3<f64>,
    qi: UnitQuaternion<f64>,
    qj: UnitQuaternion<f64>,
    direction: Vector3<f64>,
    overlap: f64,
) -> Vector3<f64> {
    let shape = Ellipsoid::new(axes.x, axes.y, axes.z).unwrap();
    let u = direction.normalize();
    let overlap_at = |d: f64| {
        let a = EllipsoidPose::new(shape, Vector3::zeros(), qi);
        let b = EllipsoidPose::new(shape, u * d, qj);
        match ellipsoid_contact(&a, &b, None) {
            ContactResult::Touching(c) => c.overlap,
            _ => 0.0,
        }
    };
    let (mut near, mut far) = (0.5 * axes.z, 2.0 * axes.x + axes.z);
    for _ in 0..80 {
        let mid = 0.5 * (near + far);
        if overlap_at(mid) > overlap {
            near = mid;
        } else {
            far = mid;
        }
    }
    u * near
}

/// The periodic generator: no two spheres overlap through any image
/// (brute force over all pairs and the 27 nearest images), the centres fill
/// the whole cell (some lie closer to a face than their radius, which the
/// walled generator never allows), and the engine finds no contact.
#[test]
fn periodic_generator_gives_a_non_overlapping_periodic_packing() {
    let side = 10.0 * R;
    let spec = GenerateSpec {
        count: 150,
        radius_min: 0.6 * R,
        radius_max: 0.9 * R,
        lower: Vector3::zeros(),
        upper: Vector3::repeat(side),
        seed: 7,
    };
    let spheres = random_spheres_periodic(&spec).unwrap();
    assert_eq!(spheres.len(), 150);
    let cell = cube_cell(side);
    for (a, &(x, r)) in spheres.iter().enumerate() {
        assert!(x.iter().all(|&c| (0.0..side).contains(&c)));
        for &(y, s) in &spheres[a + 1..] {
            for n in 0..27 {
                let shift = [n / 9 - 1, (n / 3) % 3 - 1, n % 3 - 1];
                assert!((y + cell.image_offset(&shift) - x).norm() >= r + s);
            }
        }
    }
    let near_face = spheres
        .iter()
        .filter(|(x, r)| x.iter().any(|&c| c < *r || c > side - r))
        .count();
    assert!(near_face > 10, "only {near_face} spheres cut a face");
    let seeds: Vec<ParticleSeed> = spheres
        .iter()
        .map(|&(x, r)| seed(x, r, Vector3::zeros()))
        .collect();
    let mut system = spheres_system(&seeds, cell);
    system.evaluate_only().unwrap();
    assert_eq!(system.contacts.touching(), 0);
    assert!(
        system.neighbours.pair_shift.iter().any(|s| *s != [0, 0, 0]),
        "pairs through images are listed"
    );
}

fn spheres_system(seeds: &[ParticleSeed], cell: PeriodicCell) -> DemSystem {
    spheres(&quartz(Damping::Ratio(0.1)), seeds, Some(cell), 1e-7)
}

/// A cell thinner than twice the broad-phase cutoff stops with a message
/// naming the widths.
#[test]
fn too_thin_a_cell_is_refused() {
    let cell = PeriodicCell::new_box(Vector3::zeros(), Vector3::new(20.0 * R, 20.0 * R, 3.0 * R));
    let mut system = spheres(
        &quartz(Damping::Ratio(0.1)),
        &[seed(Vector3::repeat(R), R, Vector3::zeros())],
        Some(cell),
        1e-7,
    );
    let err = system.step().unwrap_err().to_string();
    assert!(err.contains("too thin") && err.contains("widths"), "{err}");
}

/// A gas of 27 ellipsoids colliding through the faces of a sheared cell:
/// Σ m ṽ conserved to 1e-12, every pair whose bounding spheres overlap
/// through an image is in the neighbour list (brute force), and the run is
/// bit-identical on one and two threads.
#[test]
fn ellipsoid_gas_in_a_sheared_cell() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let side = 7.5 * R;
            let mut cell = cube_cell(side);
            cell.velocity_gradient[(0, 2)] = 200.0;
            let material = quartz(Damping::Ratio(0.2));
            let axes = Vector3::new(0.9 * R, 0.7 * R, 0.5 * R);
            let mut particles = Particles::default();
            let mut k = 0usize;
            for a in 0..3 {
                for b in 0..3 {
                    for c in 0..3 {
                        k += 1;
                        let u = |m: usize| ((k * m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                        let x = Vector3::new(a as f64 + 0.5, b as f64 + 0.5, c as f64 + 0.5)
                            * (side / 3.0);
                        let mut s = seed(x, axes.x, Vector3::new(u(3), u(7), u(11)) * 4.0);
                        s.orientation = UnitQuaternion::from_euler_angles(
                            u(13) * 6.0,
                            u(17) * 3.0,
                            u(19) * 6.0,
                        );
                        s.angular_velocity = Vector3::new(u(23), u(29), u(31)) * 200.0;
                        particles
                            .push_ellipsoid(&s, axes, material.density)
                            .unwrap();
                    }
                }
            }
            let mut system = DemSystem::new(particles, vec![material], Vec::new(), 2e-7);
            system.set_periodic_cell(cell).unwrap();
            let momentum = |s: &DemSystem| -> Vector3<f64> {
                (0..s.particles.len())
                    .map(|i| s.particles.velocity[i] * s.particles.mass[i])
                    .sum()
            };
            let p0 = momentum(&system);
            let scale: f64 = (0..system.particles.len())
                .map(|i| system.particles.velocity[i].norm() * system.particles.mass[i])
                .sum();
            let mut through_images = 0;
            for n in 0..6000 {
                system.step().unwrap();
                through_images += (0..system.contacts.result.len())
                    .filter(|&q| {
                        system.contacts.result[q].overlap > 0.0
                            && system.neighbours.pair_shift[q] != [0, 0, 0]
                    })
                    .count();
                if n % 500 == 0 {
                    assert_bounding_pairs_listed(&system);
                }
            }
            assert!((momentum(&system) - p0).norm() < 1e-12 * scale);
            (
                system.particles.position.clone(),
                system.particles.orientation.clone(),
                through_images,
            )
        })
    };
    let one = run(1);
    let two = run(2);
    eprintln!("ellipsoid gas: {} step-contacts through images", one.2);
    assert!(one.2 > 10, "only {} step-contacts through images", one.2);
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
}

/// Every pair whose bounding spheres overlap through some image is listed.
fn assert_bounding_pairs_listed(system: &DemSystem) {
    let p = &system.particles;
    let cell = system.periodic.as_ref().unwrap();
    let listed: std::collections::HashSet<(u32, u32)> = system
        .neighbours
        .pair_i
        .iter()
        .zip(&system.neighbours.pair_j)
        .map(|(&i, &j)| (i, j))
        .collect();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            for n in 0..27 {
                let shift = [n / 9 - 1, (n / 3) % 3 - 1, n % 3 - 1];
                let l = p.position[j] + cell.image_offset(&shift) - p.position[i];
                if l.norm() < p.radius[i] + p.radius[j] {
                    assert!(
                        listed.contains(&(i as u32, j as u32)),
                        "pair {i} {j} through {shift:?} missed"
                    );
                }
            }
        }
    }
}
