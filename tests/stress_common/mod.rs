//! Builders shared by the `stress_*` integration tests: particles, lattices
//! and random states, all constructed from first principles (no engine).
#![allow(dead_code)]

use fexdem::stress::input::{
    ExternalContact, ExternalSource, InternalContact, ParticleView, StressInput, WallView,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub type V3 = Vector3<f64>;
pub type M3 = Matrix3<f64>;

/// Relative difference ‖a − b‖_F / max(‖a‖_F, ‖b‖_F, floor).
pub fn rel(a: &M3, b: &M3, floor: f64) -> f64 {
    (a - b).norm() / a.norm().max(b.norm()).max(floor)
}

/// A sphere at rest: m = ρ 4/3 π r³, J = 2/5 m r² I, χ = (tr J/2) I − J = m r²/5 I.
pub fn sphere(position: V3, radius: f64, density: f64) -> ParticleView {
    let volume = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let mass = density * volume;
    ParticleView {
        position,
        mass,
        volume,
        chi: M3::identity() * (mass * radius * radius / 5.0),
        inertia: M3::identity() * (0.4 * mass * radius * radius),
        velocity: V3::zeros(),
        acceleration: V3::zeros(),
        angular_velocity: V3::zeros(),
        angular_acceleration: V3::zeros(),
        contact_resultant: V3::zeros(),
        net_force: V3::zeros(),
    }
}

/// A tri-axial ellipsoid (semi-axes a, b, c along the body axes) rotated
/// by `q`: χ_body = m/5 diag(a², b², c²), J_body = m/5 diag(b²+c², a²+c², a²+b²),
/// both rotated as R X Rᵀ into the global frame.
pub fn ellipsoid(
    position: V3,
    axes: [f64; 3],
    density: f64,
    q: &UnitQuaternion<f64>,
) -> ParticleView {
    let [a, b, c] = axes;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * a * b * c;
    let mass = density * volume;
    let r = q.to_rotation_matrix().into_inner();
    let chi_body = M3::from_diagonal(&V3::new(a * a, b * b, c * c)) * (mass / 5.0);
    let j_body =
        M3::from_diagonal(&V3::new(b * b + c * c, a * a + c * c, a * a + b * b)) * (mass / 5.0);
    ParticleView {
        chi: r * chi_body * r.transpose(),
        inertia: r * j_body * r.transpose(),
        volume,
        mass,
        ..sphere(position, 1.0, 0.0)
    }
}

pub fn empty_input(volume: f64, origin: V3, gravity: V3) -> StressInput {
    StressInput {
        time: 0.0,
        step: 0,
        particles: Vec::new(),
        internal: Vec::new(),
        external: Vec::new(),
        walls: Vec::new(),
        volume,
        origin,
        gravity,
    }
}

/// Internal contact between particles a and b of `input` carrying the force
/// `force_on_a`, with the branch vector from the positions and the contact
/// point dividing the branch in the ratio r_a : r_b.
pub fn contact(
    input: &StressInput,
    a: usize,
    b: usize,
    ra: f64,
    rb: f64,
    force_on_a: V3,
) -> InternalContact {
    let (xa, xb) = (input.particles[a].position, input.particles[b].position);
    let branch = xb - xa;
    InternalContact {
        a,
        b,
        force: force_on_a,
        branch,
        point: xa + branch * (ra / (ra + rb)),
        normal: branch.normalize(),
    }
}

/// Set every particle's `contact_resultant` to the sum of its contact and
/// external forces.
pub fn accumulate_resultants(input: &mut StressInput) {
    for p in &mut input.particles {
        p.contact_resultant = V3::zeros();
    }
    for c in &input.internal {
        input.particles[c.a].contact_resultant += c.force;
        input.particles[c.b].contact_resultant -= c.force;
    }
    for e in &input.external {
        input.particles[e.particle].contact_resultant += e.force;
    }
}

/// Torque about each particle's centroid of its contact and external forces.
pub fn contact_torques(input: &StressInput) -> Vec<V3> {
    let mut torque = vec![V3::zeros(); input.particles.len()];
    for c in &input.internal {
        let (xa, xb) = (input.particles[c.a].position, input.particles[c.b].position);
        torque[c.a] += (c.point - xa).cross(&c.force);
        torque[c.b] += (c.point - xb).cross(&(-c.force));
    }
    for e in &input.external {
        let x = input.particles[e.particle].position;
        torque[e.particle] += (e.point - x).cross(&e.force);
    }
    torque
}

/// Simple cubic n_x × n_y × n_z array of spheres of radius r in the wall box
/// [0, 2 n_x r] × [0, 2 n_y r] × [0, 2 n_z r], weightless. Every contact
/// whose normal is along axis k (internal and wall) carries the compressive
/// force `forces[k]` (N); each particle is in equilibrium because its
/// contacts along each axis come in opposite pairs of equal magnitude.
/// Walls 0..6 are x = 0, x = L_x, y = 0, y = L_y, z = 0, z = L_z.
pub fn cubic_lattice(n: [usize; 3], r: f64, forces: [f64; 3]) -> StressInput {
    let lengths = [0, 1, 2].map(|k| 2.0 * n[k] as f64 * r);
    let volume = lengths.iter().product();
    let origin = V3::new(lengths[0], lengths[1], lengths[2]) * 0.5;
    let mut input = empty_input(volume, origin, V3::zeros());
    let index = |i: usize, j: usize, k: usize| (i * n[1] + j) * n[2] + k;
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let x = V3::new((2 * i + 1) as f64, (2 * j + 1) as f64, (2 * k + 1) as f64) * r;
                input.particles.push(sphere(x, r, 2650.0));
            }
        }
    }
    for axis in 0..3 {
        let e = V3::ith(axis, 1.0);
        let area = lengths[(axis + 1) % 3] * lengths[(axis + 2) % 3];
        for (side, plane) in [(0usize, 0.0), (1, lengths[axis])] {
            let normal = if side == 0 { e } else { -e };
            input.walls.push(WallView {
                point: e * plane,
                normal,
                area,
                force: V3::zeros(),
            });
        }
    }
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let ijk = [i, j, k];
                let a = index(i, j, k);
                for axis in 0..3 {
                    let e = V3::ith(axis, 1.0);
                    let f = forces[axis];
                    if ijk[axis] + 1 < n[axis] {
                        let mut next = ijk;
                        next[axis] += 1;
                        let b = index(next[0], next[1], next[2]);
                        // B pushes A away from itself: force on A is −F e.
                        let c = contact(&input, a, b, r, r, -e * f);
                        input.internal.push(c);
                    }
                    let x = input.particles[a].position;
                    if ijk[axis] == 0 {
                        wall_contact(&mut input, a, 2 * axis, x - e * r, e * f);
                    }
                    if ijk[axis] + 1 == n[axis] {
                        wall_contact(&mut input, a, 2 * axis + 1, x + e * r, -e * f);
                    }
                }
            }
        }
    }
    accumulate_resultants(&mut input);
    input
}

/// Add a wall contact (force on the particle) and its reaction on the wall.
pub fn wall_contact(input: &mut StressInput, particle: usize, wall: usize, point: V3, force: V3) {
    input.external.push(ExternalContact {
        particle,
        force,
        point,
        source: ExternalSource::Wall(wall),
    });
    input.walls[wall].force -= force;
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn random_vector(rng: &mut ChaCha8Rng, scale: f64) -> V3 {
    V3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    ) * scale
}

pub fn random_unit(rng: &mut ChaCha8Rng) -> V3 {
    loop {
        let v = random_vector(rng, 1.0);
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

pub fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(
        &nalgebra::Unit::new_normalize(random_unit(rng)),
        rng.random_range(0.0..std::f64::consts::TAU),
    )
}

/// An arbitrary non-equilibrium state: `n` ellipsoids at random places and
/// orientations, random internal contacts with random forces, random wall
/// and load contacts on random surface directions, random velocities and
/// spins. `contact_resultant` is consistent with the contacts; the
/// accelerations are left random (set them with [`make_consistent`]).
pub fn random_state(seed: u64, n: usize, contacts: usize, externals: usize) -> StressInput {
    let mut rng = rng(seed);
    let origin = random_vector(&mut rng, 0.01);
    let mut input = empty_input(
        1e-6 * rng.random_range(1.0..3.0),
        origin,
        V3::new(0.0, 0.0, -9.81),
    );
    let mut sizes = Vec::new();
    for _ in 0..n {
        let axes = [0, 1, 2].map(|_| rng.random_range(0.5e-3..2.5e-3));
        let q = random_rotation(&mut rng);
        let mut p = ellipsoid(random_vector(&mut rng, 0.01), axes, 2650.0, &q);
        p.velocity = random_vector(&mut rng, 0.1);
        p.acceleration = random_vector(&mut rng, 10.0);
        p.angular_velocity = random_vector(&mut rng, 50.0);
        p.angular_acceleration = random_vector(&mut rng, 1e3);
        p.net_force = p.mass * p.acceleration;
        sizes.push(axes[2]);
        input.particles.push(p);
    }
    for _ in 0..contacts {
        let a = rng.random_range(0..n);
        let b = (a + rng.random_range(1..n)) % n;
        let f = random_vector(&mut rng, 1.0);
        let c = contact(&input, a, b, sizes[a], sizes[b], f);
        input.internal.push(c);
    }
    input.walls.push(WallView {
        point: V3::new(0.0, 0.0, -0.02),
        normal: V3::z(),
        area: 4e-4,
        force: V3::zeros(),
    });
    for k in 0..externals {
        let p = rng.random_range(0..n);
        let point = input.particles[p].position + random_unit(&mut rng) * sizes[p];
        let force = random_vector(&mut rng, 1.0);
        let source = if k % 2 == 0 {
            ExternalSource::Wall(0)
        } else {
            ExternalSource::Load
        };
        input.external.push(ExternalContact {
            particle: p,
            force,
            point,
            source,
        });
        if let ExternalSource::Wall(w) = source {
            input.walls[w].force -= force;
        }
    }
    accumulate_resultants(&mut input);
    input
}

/// Make the motion consistent with the forces, as a DEM step without
/// background damping produces it: `m a = F + m g` and
/// `J dΩ + Ω × J Ω = T` (Euler's equations in the global frame).
pub fn make_consistent(input: &mut StressInput) {
    let torques = contact_torques(input);
    let g = input.gravity;
    for (p, t) in input.particles.iter_mut().zip(torques) {
        p.acceleration = p.contact_resultant / p.mass + g;
        p.net_force = p.mass * p.acceleration;
        let gyro = p.angular_velocity.cross(&(p.inertia * p.angular_velocity));
        p.angular_acceleration = p.inertia.try_inverse().expect("SPD inertia") * (t - gyro);
    }
}
