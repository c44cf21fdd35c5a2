//! The kick and the next drift of a chunk of particles on their body
//! records, for a run of steps whose particle state nobody reads between
//! two force evaluations (`DemSystem::steps_without_pair_results`).
//!
//! A record (`contact::body::ContactBody`) holds x, v and ω of its
//! particle besides the constants the pair loop needs, and the pair and
//! wall loops of such a run read nothing else of the particles. So the
//! fused kick-and-drift pass may update the records in place and leave
//! the position and velocity arrays behind: per particle and step it then
//! reads and writes one 96-byte record (the pass wrote it anyway), instead
//! of also reading and writing three 24-byte arrays and reading five
//! arrays of constants for the record. Once N outgrows the cache the pass
//! is bound by the bytes it moves (BENCHMARKS.md), and this is a third
//! fewer. The system copies the state back into the arrays before
//! anything else reads them (`DemSystem::restore_particle_state`).
//!
//! The arithmetic is that of [`kick_particle`](super::kick_lanes::kick_particle)
//! for a free sphere or ellipsoid (a fixed one keeps its velocities), of the state
//! check, of the turn and of the drift `x += Δt v`, component by
//! component, so the bits are those of `integrate::kick_and_drift_watched`
//! (`tests::records_give_the_bits_of_the_arrays`). With AVX2 a record's
//! x and v go through the lanes four words at a time (x, y, z and the
//! record's constant word, radius or mass, which is put back untouched);
//! ω goes as a pair and a single number, since its fourth word, the
//! flags, must stay out of the arithmetic ([`kick_records_avx2`]).

use super::kick_lanes::{spin_kick, translation_kick, KickFactors};
use super::rigid_lanes;
use super::state_check::StateBounds;
use super::RigidInertia;
use crate::dem::contact::body::ContactBody;
use nalgebra::{UnitQuaternion, Vector3};

/// What the kick of a chunk reads besides its records: the forces (N),
/// torques (N m), principal moments of inertia (kg m²) and orientations
/// of its particles, index k of the chunk at k.
pub struct RecordKickReads<'a> {
    pub force: &'a [Vector3<f64>],
    pub torque: &'a [Vector3<f64>],
    pub inertia: &'a [Vector3<f64>],
    pub orientation: &'a [UnitQuaternion<f64>],
}

/// The kick of the free ellipsoids of the chunk `bodies`, [`rigid_lanes::LANES`]
/// at a time: eq. (29) for v, and for ω the implicit-midpoint update of
/// the angular momentum (`RigidInertia::kick`, module doc of `integrate`),
/// as [`kick_particle`](super::kick_lanes::kick_particle) does it (the
/// same bits: `rigid_lanes`).
#[inline(never)]
fn kick_ellipsoid_records(k: &KickFactors, bodies: &mut [ContactBody], reads: &RecordKickReads) {
    let mut batch = [0usize; rigid_lanes::LANES];
    let mut queued = 0;
    for p in 0..bodies.len() {
        if bodies[p].sphere || bodies[p].fixed {
            continue;
        }
        batch[queued] = p;
        queued += 1;
        if queued == rigid_lanes::LANES {
            kick_ellipsoid_batch(k, bodies, reads, &batch);
            queued = 0;
        }
    }
    if queued > 0 {
        // (the last batch filled up with its first particle, kicked once)
        let last: [usize; rigid_lanes::LANES] =
            std::array::from_fn(|l| batch[if l < queued { l } else { 0 }]);
        kick_ellipsoid_batch(k, bodies, reads, &last);
    }
}

/// One batch of [`kick_ellipsoid_records`], the particles `batch` of the
/// chunk (a particle listed twice is kicked once).
fn kick_ellipsoid_batch(
    k: &KickFactors,
    bodies: &mut [ContactBody],
    reads: &RecordKickReads,
    batch: &[usize; rigid_lanes::LANES],
) {
    let mut lanes = rigid_lanes::RigidBatch::default();
    for (l, &p) in batch.iter().enumerate() {
        let inertia = RigidInertia::new(&reads.orientation[p], &reads.inertia[p]);
        lanes.set(l, &inertia, &bodies[p].angular_velocity, &reads.torque[p]);
    }
    let (w_new, large) = rigid_lanes::kick_lanes(k, &lanes);
    for (l, &p) in batch.iter().enumerate() {
        if batch[..l].contains(&p) {
            continue;
        }
        let body = &mut bodies[p];
        let (w_old, torque) = (body.angular_velocity, &reads.torque[p]);
        body.velocity = translation_kick(k, &body.velocity, &reads.force[p], body.mass);
        body.angular_velocity = if large[l] {
            let inertia = RigidInertia::new(&reads.orientation[p], &reads.inertia[p]);
            inertia.kick(&w_old, torque, k.decay, k.gain, k.dt)
        } else {
            Vector3::new(w_new[0][l], w_new[1][l], w_new[2][l])
        };
    }
}

/// The kick of every free particle of the chunk `bodies`: eq. (29) on the
/// velocities of its record (the ellipsoids after the spheres, by
/// [`kick_ellipsoid_records`]).
pub fn kick_records(k: &KickFactors, bodies: &mut [ContactBody], reads: &RecordKickReads) {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        unsafe { kick_records_avx2(k, bodies, reads) };
        return;
    }
    kick_records_portable(k, bodies, reads);
}

/// [`kick_records`] on the target's baseline: the scalar kick.
pub fn kick_records_portable(k: &KickFactors, bodies: &mut [ContactBody], reads: &RecordKickReads) {
    let n = bodies.len();
    let (force, torque, inertia) = (&reads.force[..n], &reads.torque[..n], &reads.inertia[..n]);
    let mut ellipsoids = false;
    for (p, body) in bodies.iter_mut().enumerate() {
        ellipsoids |= !body.sphere;
        if body.fixed | !body.sphere {
            continue;
        }
        body.velocity = translation_kick(k, &body.velocity, &force[p], body.mass);
        body.angular_velocity = spin_kick(k, &body.angular_velocity, &torque[p], &inertia[p]);
    }
    if ellipsoids {
        kick_ellipsoid_records(k, bodies, reads);
    }
}

/// [`kick_records`] with AVX2 (no FMA, which would change the bits): v
/// of a record in one register, its fourth word (the mass) put back as it
/// was; ω as a pair and a single number, so that its fourth word, the
/// flags — a subnormal when read as a number, which the core multiplies
/// only through a slow microcode assist — never enters the arithmetic (a
/// lane whose result is dropped is no protection: the compiler then
/// computes it from whatever the full load gives).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn kick_records_avx2(
    k: &KickFactors,
    bodies: &mut [ContactBody],
    reads: &RecordKickReads,
) {
    use std::arch::x86_64::*;
    let n = bodies.len();
    let (force, torque, inertia) = (&reads.force[..n], &reads.torque[..n], &reads.inertia[..n]);
    let three = _mm256_setr_epi64x(-1, -1, -1, 0);
    let decay = _mm256_set1_pd(k.decay);
    let gain = _mm256_set1_pd(k.gain);
    let gravity = _mm256_setr_pd(k.gravity.x, k.gravity.y, k.gravity.z, 0.0);
    let (decay_pair, gain_pair) = (_mm_set1_pd(k.decay), _mm_set1_pd(k.gain));
    let mut ellipsoids = false;
    for (p, body) in bodies.iter_mut().enumerate() {
        ellipsoids |= !body.sphere;
        if body.fixed | !body.sphere {
            continue;
        }
        let inverse_mass = _mm256_set1_pd(1.0 / body.mass);
        let (t, moments) = (&torque[p], &inertia[p]);
        let words = body as *mut ContactBody as *mut f64;
        // SAFETY: the record is 32-byte aligned and 12 words long
        // (`contact::body`); the masked load reads the three components
        // of the force, the pair loads the first two of a vector.
        unsafe {
            let v = _mm256_load_pd(words.add(4));
            let f = _mm256_maskload_pd(force[p].as_ptr(), three);
            // `translation_kick`: v decay + (f (1/m) + g) gain
            let pull = _mm256_add_pd(_mm256_mul_pd(f, inverse_mass), gravity);
            let v_new = _mm256_add_pd(_mm256_mul_pd(v, decay), _mm256_mul_pd(pull, gain));
            _mm256_store_pd(words.add(4), _mm256_blend_pd::<0b1000>(v_new, v));
            // `spin_kick`: ω decay + (T / I) gain
            let w = _mm_load_pd(words.add(8));
            let spin = _mm_div_pd(_mm_loadu_pd(t.as_ptr()), _mm_loadu_pd(moments.as_ptr()));
            let w_new = _mm_add_pd(_mm_mul_pd(w, decay_pair), _mm_mul_pd(spin, gain_pair));
            _mm_store_pd(words.add(8), w_new);
            let w_z = *words.add(10);
            *words.add(10) = w_z * k.decay + (t.z / moments.z) * k.gain;
        }
    }
    if ellipsoids {
        kick_ellipsoid_records(k, bodies, reads);
    }
}

/// The first record of the chunk (index in it) whose position and new
/// velocities [`StateBounds::is_bad`] flags, after a screen of the whole
/// chunk (`state_check`: finite sums of all components, the box of the
/// positions inside the domain) that never passes a bad one.
pub fn first_bad_record(bounds: &StateBounds, bodies: &[ContactBody]) -> Option<usize> {
    if !may_hold_bad_record(bounds, bodies) {
        return None;
    }
    bodies
        .iter()
        .position(|b| bounds.is_bad(&b.position, &b.velocity, &b.angular_velocity))
}

/// The screen of [`first_bad_record`]: false only when no record is bad.
fn may_hold_bad_record(bounds: &StateBounds, bodies: &[ContactBody]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        let (finite, (low, high)) = unsafe { screen_records_avx2(bodies) };
        return bounds.fails_screen(finite, (&low, &high));
    }
    bodies.iter().fold(false, |any, b| {
        any | bounds.is_bad(&b.position, &b.velocity, &b.angular_velocity)
    })
}

/// Whether the sums of all components of x, v and ω of the records are
/// finite, and the smallest and largest position on each axis (±Inf for
/// no record). The constant words stay out of both.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn screen_records_avx2(bodies: &[ContactBody]) -> (bool, ([f64; 3], [f64; 3])) {
    use std::arch::x86_64::*;
    let zero = _mm256_setzero_pd();
    let mut sum = zero;
    // (ω as a pair and a single number: the flags word stays out, as in
    // `kick_records_avx2`)
    let (mut spin_pair, mut spin_z) = (_mm_setzero_pd(), 0.0);
    let mut low = _mm256_set1_pd(f64::INFINITY);
    let mut high = _mm256_set1_pd(f64::NEG_INFINITY);
    for body in bodies {
        let words = body as *const ContactBody as *const f64;
        // SAFETY: the record is 32-byte aligned and 12 words long.
        let (x, v, w) = unsafe {
            (
                _mm256_load_pd(words),
                _mm256_load_pd(words.add(4)),
                _mm_load_pd(words.add(8)),
            )
        };
        sum = _mm256_add_pd(sum, _mm256_blend_pd::<0b1000>(_mm256_add_pd(x, v), zero));
        spin_pair = _mm_add_pd(spin_pair, w);
        spin_z += body.angular_velocity.z;
        low = _mm256_min_pd(low, x);
        high = _mm256_max_pd(high, x);
    }
    let (mut s, mut pair, mut l, mut h) = ([0.0; 4], [0.0; 2], [0.0; 4], [0.0; 4]);
    // SAFETY: each array holds as many numbers as the register.
    unsafe {
        _mm256_storeu_pd(s.as_mut_ptr(), sum);
        _mm_storeu_pd(pair.as_mut_ptr(), spin_pair);
        _mm256_storeu_pd(l.as_mut_ptr(), low);
        _mm256_storeu_pd(h.as_mut_ptr(), high);
    }
    let finite = s.iter().chain(&pair).all(|s| s.is_finite()) & spin_z.is_finite();
    let axes = |a: [f64; 4]| [a[0], a[1], a[2]];
    (finite, (axes(l), axes(h)))
}

/// The drift of the records' positions, `x += Δt v` (m).
pub fn advance_records(bodies: &mut [ContactBody], dt: f64) {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        unsafe { advance_records_avx2(bodies, dt) };
        return;
    }
    advance_records_portable(bodies, dt);
}

/// [`advance_records`] on the target's baseline.
pub fn advance_records_portable(bodies: &mut [ContactBody], dt: f64) {
    for body in bodies {
        body.position += body.velocity * dt;
    }
}

/// [`advance_records`] with AVX2, the radius put back as it was.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn advance_records_avx2(bodies: &mut [ContactBody], dt: f64) {
    use std::arch::x86_64::*;
    let step = _mm256_set1_pd(dt);
    for body in bodies {
        let words = body as *mut ContactBody as *mut f64;
        // SAFETY: the record is 32-byte aligned and 12 words long.
        unsafe {
            let x = _mm256_load_pd(words);
            let v = _mm256_load_pd(words.add(4));
            let moved = _mm256_add_pd(x, _mm256_mul_pd(v, step));
            _mm256_store_pd(words, _mm256_blend_pd::<0b1000>(moved, x));
        }
    }
}

/// Whether some record is more than `√limit` (m) from its reference
/// position `x0`: the screen and exact test of `drift_lanes`
/// (`screened_then_exact`) on the largest squared component of any
/// displacement.
pub fn records_moved_beyond(bodies: &[ContactBody], x0: &[Vector3<f64>], limit: f64) -> bool {
    let n = bodies.len().min(x0.len());
    let (bodies, x0) = (&bodies[..n], &x0[..n]);
    #[cfg(target_arch = "x86_64")]
    let largest = if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        unsafe { largest_squared_component_avx2(bodies, x0) }
    } else {
        largest_squared_component(bodies, x0)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let largest = largest_squared_component(bodies, x0);
    let positions = bodies.iter().map(|b| &b.position);
    super::drift_lanes::screened_then_exact(largest, positions, x0, limit)
}

/// The largest squared component of the displacements `x − x₀` (m²; a
/// NaN component is passed over, as the exact test passes over its
/// particle: a NaN squared norm exceeds no limit).
fn largest_squared_component(bodies: &[ContactBody], x0: &[Vector3<f64>]) -> f64 {
    let squares = bodies.iter().zip(x0).flat_map(|(b, x0)| {
        let d = b.position - x0;
        [d.x * d.x, d.y * d.y, d.z * d.z]
    });
    squares.fold(0.0, |m, square| if square > m { square } else { m })
}

/// [`largest_squared_component`] with AVX2, the radius word kept out.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn largest_squared_component_avx2(bodies: &[ContactBody], x0: &[Vector3<f64>]) -> f64 {
    use std::arch::x86_64::*;
    let three = _mm256_setr_epi64x(-1, -1, -1, 0);
    let zero = _mm256_setzero_pd();
    let mut largest = zero;
    for (body, x0) in bodies.iter().zip(x0) {
        // SAFETY: the record is 32-byte aligned; the masked load reads
        // the three components of x₀.
        let (x, x0) = unsafe {
            (
                _mm256_load_pd(body as *const ContactBody as *const f64),
                _mm256_maskload_pd(x0.as_ptr(), three),
            )
        };
        let d = _mm256_blend_pd::<0b1000>(_mm256_sub_pd(x, x0), zero);
        let square = _mm256_mul_pd(d, d);
        // (`max` keeps its second operand where the first is a NaN)
        largest = _mm256_max_pd(square, largest);
    }
    let mut lanes = [0.0; 4];
    // SAFETY: `lanes` holds four numbers.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), largest) };
    lanes.iter().fold(0.0f64, |m, &s| m.max(s))
}

#[cfg(test)]
mod tests {
    use super::super::{kick_and_drift_watched, DisplacementWatch, StateBounds, CHUNK};
    use crate::dem::contact::body::{refresh_bodies, ContactBody};
    use crate::dem::particles::{ParticleSeed, Particles};
    use nalgebra::{UnitQuaternion, Vector3};

    /// Weyl sequence in [0, 1).
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    /// `n` particles with spread positions, velocities, spins, forces and
    /// torques, every fifth a tri-axial ellipsoid, every seventh fixed.
    fn spheres(n: usize) -> Particles {
        let u = |k: usize, m: usize| uniform(13 * k + m) - 0.5;
        let vector = |k: usize, m: usize, scale: f64| {
            Vector3::new(u(k, m), u(k, m + 1), u(k, m + 2)) * scale
        };
        let mut p = Particles::default();
        for k in 0..n {
            let seed = ParticleSeed {
                position: vector(k, 0, 0.1),
                radius: 1e-3 * (1.0 + 0.5 * uniform(7 * k + 3)),
                orientation: UnitQuaternion::from_scaled_axis(vector(k, 3, 4.0)),
                velocity: vector(k, 6, 2.0),
                angular_velocity: vector(k, 9, 300.0),
                material: k % 3,
                fixed: k % 7 == 3,
            };
            if k % 5 == 1 {
                let semi_axes = Vector3::new(1.5, 1.0, 0.6) * seed.radius;
                p.push_ellipsoid(&seed, semi_axes, 2500.0)
                    .expect("ordered semi-axes");
            } else {
                p.push_sphere(&seed, 2500.0);
            }
            p.force[k] = vector(k, 12, 1e-2);
            p.torque[k] = vector(k, 15, 1e-5);
        }
        p
    }

    fn bits(vectors: &[Vector3<f64>]) -> Vec<u64> {
        vectors
            .iter()
            .flat_map(|v| v.map(f64::to_bits).data.0[0])
            .collect()
    }

    /// The kick, state check, turn and drift on the records give the bits
    /// of `kick_and_drift_watched` on the arrays, for spheres and
    /// ellipsoids, free and fixed: positions, velocities,
    /// spins and orientations, the records' constants untouched, the same
    /// first bad particle and the same answer of the displacement watch,
    /// for a chunk and a half and for a few particles, with and without a
    /// bad one, with limits the drift does and does not cross.
    #[test]
    fn records_give_the_bits_of_the_arrays() {
        let kick = (Vector3::new(0.0, 0.0, -9.81), 30.0, 5e-7);
        for n in [5, CHUNK + CHUNK / 2 + 3] {
            let cases = [
                (None, 1.0),
                (None, 1e-16),
                (Some((n / 2, Defect::Velocity)), 1.0),
                (Some((n - 1, Defect::Spin)), 1.0),
                (Some((1, Defect::Outside)), 1e-16),
            ];
            for (defect, limit) in cases {
                let bad = defect.map(|(b, _)| b);
                let mut arrays = spheres_with(n, defect);
                let reference: Vec<Vector3<f64>> =
                    arrays.position.iter().map(|x| x * (1.0 - 1e-9)).collect();
                let watch = DisplacementWatch {
                    reference: &reference,
                    limit_squared: limit,
                };
                let bounds = StateBounds {
                    lower: Vector3::repeat(-1.0),
                    upper: Vector3::repeat(1.0),
                    bounded: true,
                };
                let mut records = arrays.clone();
                let mut bodies = Vec::new();
                refresh_bodies(&records, &mut bodies);
                let constants = bodies.clone();
                let mut written = Vec::new();
                let expected = kick_and_drift_watched(
                    &mut arrays,
                    kick,
                    false,
                    &bounds,
                    Some(&watch),
                    &mut written,
                );
                let found = super::super::kick_and_drift_on_records(
                    &mut records,
                    kick,
                    &bounds,
                    Some(&watch),
                    &mut bodies,
                );
                assert_eq!(found, expected, "{n} {defect:?} {limit}");
                assert_eq!(expected.0, bad);
                // (a chunk with a bad particle is not drifted: here only
                // the second chunk moves when the first holds the bad one)
                let drifted = bad.is_none() || (n > CHUNK && bad < Some(CHUNK));
                assert_eq!(expected.1, drifted && limit < 1.0, "{n} {defect:?}");
                let field = |b: &[ContactBody], f: fn(&ContactBody) -> Vector3<f64>| {
                    bits(&b.iter().map(f).collect::<Vec<_>>())
                };
                assert_eq!(field(&bodies, |b| b.position), bits(&arrays.position));
                assert_eq!(field(&bodies, |b| b.velocity), bits(&arrays.velocity));
                assert_eq!(
                    field(&bodies, |b| b.angular_velocity),
                    bits(&arrays.angular_velocity)
                );
                let q = |p: &Particles| -> Vec<u64> {
                    p.orientation
                        .iter()
                        .flat_map(|q| q.coords.map(f64::to_bits).data.0[0])
                        .collect()
                };
                assert_eq!(q(&records), q(&arrays), "{n} {defect:?}");
                for (b, c) in bodies.iter().zip(&constants) {
                    assert_eq!(b.radius.to_bits(), c.radius.to_bits());
                    assert_eq!(b.mass.to_bits(), c.mass.to_bits());
                    assert_eq!(
                        (b.material, b.sphere, b.fixed, b.zero),
                        (c.material, c.sphere, c.fixed, c.zero)
                    );
                }
                // (the arrays of the record run are left as they were)
                assert_eq!(
                    bits(&records.velocity),
                    bits(&spheres_with(n, defect).velocity)
                );
            }
        }
    }

    /// What makes a particle bad for the state check.
    #[derive(Clone, Copy, Debug)]
    enum Defect {
        Velocity,
        Spin,
        Outside,
    }

    /// [`spheres`] with particle k bad as `defect` says.
    fn spheres_with(n: usize, defect: Option<(usize, Defect)>) -> Particles {
        let mut p = spheres(n);
        match defect {
            Some((k, Defect::Velocity)) => p.velocity[k].y = f64::NAN,
            Some((k, Defect::Spin)) => p.angular_velocity[k].z = f64::INFINITY,
            Some((k, Defect::Outside)) => p.position[k].x = 1.5,
            None => {}
        }
        p
    }

    /// The screened displacement test of the records answers as the exact
    /// one, `|x − x₀|² > limit` for some record, for limits just below, at
    /// and just above every record's squared displacement, and with a NaN
    /// or an Inf in a position; and the AVX2 screen finds the largest
    /// squared component the portable one does.
    #[test]
    fn the_records_displacement_test_answers_as_the_exact_one() {
        for n in 1..10 {
            let p = spheres(n);
            let mut bodies = Vec::new();
            refresh_bodies(&p, &mut bodies);
            let x0: Vec<Vector3<f64>> = (0..n)
                .map(|k| p.position[k] + Vector3::new(1.0, -2.0, 0.5) * 1e-5 * uniform(5 * k + 1))
                .collect();
            let exact = |bodies: &[ContactBody], limit: f64| {
                bodies
                    .iter()
                    .zip(&x0)
                    .any(|(b, x0)| (b.position - x0).norm_squared() > limit)
            };
            let mut limits = vec![1.0, 0.0];
            for (b, x0) in bodies.iter().zip(&x0) {
                let d2 = (b.position - x0).norm_squared();
                limits.extend([d2, d2 * (1.0 - 1e-15), d2 * (1.0 + 1e-15), 3.0 * d2]);
            }
            for bad in [None, Some(f64::NAN), Some(f64::INFINITY)] {
                let mut bodies = bodies.clone();
                if let Some(bad) = bad {
                    bodies[n / 2].position.y = bad;
                }
                for &limit in &limits {
                    let answer = super::records_moved_beyond(&bodies, &x0, limit);
                    assert_eq!(answer, exact(&bodies, limit), "{n} {bad:?} {limit}");
                }
                #[cfg(target_arch = "x86_64")]
                if crate::dem::lanes::has_avx2() {
                    let portable = super::largest_squared_component(&bodies, &x0);
                    // SAFETY: the CPU has AVX2, checked above.
                    let avx2 = unsafe { super::largest_squared_component_avx2(&bodies, &x0) };
                    assert_eq!(portable.to_bits(), avx2.to_bits(), "{n} {bad:?}");
                }
            }
        }
    }

    /// The portable kick and drift give the bits of the AVX2 ones.
    #[test]
    fn the_portable_record_kernels_give_the_bits_of_the_avx2_ones() {
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            let p = spheres(37);
            let mut bodies = Vec::new();
            refresh_bodies(&p, &mut bodies);
            let k = super::KickFactors::new(Vector3::new(0.0, -9.81, 0.0), 12.0, 1e-6);
            let reads = super::RecordKickReads {
                force: &p.force,
                torque: &p.torque,
                inertia: &p.inertia,
                orientation: &p.orientation,
            };
            let (mut a, mut b) = (bodies.clone(), bodies);
            super::kick_records_portable(&k, &mut a, &reads);
            // SAFETY: the CPU has AVX2, checked above.
            unsafe { super::kick_records_avx2(&k, &mut b, &reads) };
            super::advance_records_portable(&mut a, 1e-6);
            // SAFETY: as above.
            unsafe { super::advance_records_avx2(&mut b, 1e-6) };
            let words = |r: &[ContactBody]| -> Vec<u64> {
                r.iter()
                    .flat_map(|r| {
                        let v = [r.position, r.velocity, r.angular_velocity];
                        v.into_iter().flat_map(|v| v.map(f64::to_bits).data.0[0])
                    })
                    .collect()
            };
            assert_eq!(words(&a), words(&b));
            assert!(a
                .iter()
                .zip(&b)
                .all(|(a, b)| a.radius == b.radius && a.mass == b.mass));
        }
    }
}
