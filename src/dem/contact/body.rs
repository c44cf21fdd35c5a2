//! What the pair loop reads of a particle, packed into one record.
//!
//! The particle state is a structure of arrays (`particles.rs`), which suits
//! the integrator. A contact, though, needs position, radius, velocity,
//! spin, mass and flags of *both* bodies: from the arrays that is eight
//! scattered loads per body, each its own cache line once N outgrows the
//! cache. [`ContactBody`] packs them (96 bytes, position and radius in the
//! first 32, which is all a pair that does not touch reads). The drift of a
//! step writes them in its pass over the particles, as it moves them
//! (`integrate::drift_watched`); a force evaluation without a drift before
//! it (the first, a periodic cell's) refreshes them from the arrays
//! ([`refresh_bodies`]).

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
    /// Always zero: the last two bytes of word 11, which the transposed
    /// load of `pair_lanes` reads whole (material and flags, no padding).
    pub zero: [u8; 2],
}

// The SIMD readers of the records (`pair_sieve`, `pair_lanes`) load a
// record as words of `f64`, four at a time from 32-byte boundaries: words
// 0–3 position and radius, 4–7 velocity and mass, 8–10 angular velocity,
// 11 material and flags ([`flags_word`]).
const _: () = assert!(std::mem::size_of::<ContactBody>() == RECORD_WORDS * 8);
const _: () = assert!(std::mem::align_of::<ContactBody>() == 32);
const _: () = assert!(std::mem::offset_of!(ContactBody, position) == 0);
const _: () = assert!(std::mem::offset_of!(ContactBody, radius) == 24);
const _: () = assert!(std::mem::offset_of!(ContactBody, velocity) == 32);
const _: () = assert!(std::mem::offset_of!(ContactBody, mass) == 56);
const _: () = assert!(std::mem::offset_of!(ContactBody, angular_velocity) == 64);

const _: () = assert!(std::mem::offset_of!(ContactBody, material) == 88);
const _: () = assert!(std::mem::offset_of!(ContactBody, sphere) == 92);
const _: () = assert!(std::mem::offset_of!(ContactBody, fixed) == 93);
const _: () = assert!(std::mem::offset_of!(ContactBody, zero) == 94);

/// `f64` words per [`ContactBody`] (96 bytes).
pub const RECORD_WORDS: usize = 12;

/// Word 11 of a record as a 64-bit pattern (little-endian, x86-64): the
/// material index in bytes 0–3, the sphere and fixed flags in bytes 4 and
/// 5, the two bytes of `zero` zero.
#[inline(always)]
pub fn flags_word(material: u32, sphere: bool, fixed: bool) -> u64 {
    u64::from(material) | u64::from(sphere) << 32 | u64::from(fixed) << 40
}

/// Write the record of a particle at position x, velocity v, angular
/// velocity ω with radius, mass and [`flags_word`] `flags`, as three
/// stores of four words: the fields of [`BodyConstants::body`], with the
/// padding bytes zero.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn write_record_avx2(
    body: &mut ContactBody,
    (x, v, w): (&Vector3<f64>, &Vector3<f64>, &Vector3<f64>),
    (radius, mass): (f64, f64),
    flags: u64,
) {
    use std::arch::x86_64::*;
    let three = _mm256_setr_epi64x(-1, -1, -1, 0);
    let words = body as *mut ContactBody as *mut f64;
    // SAFETY: each masked load reads the three components of one vector;
    // the record is 32-byte aligned and 12 words long (asserted above).
    unsafe {
        let load = |v: &Vector3<f64>| _mm256_maskload_pd(v.as_ptr(), three);
        let with = |a: __m256d, last: f64| _mm256_blend_pd::<0b1000>(a, _mm256_set1_pd(last));
        _mm256_store_pd(words, with(load(x), radius));
        _mm256_store_pd(words.add(4), with(load(v), mass));
        _mm256_store_pd(words.add(8), with(load(w), f64::from_bits(flags)));
    }
}

/// Particles per parallel task of the refresh.
const REFRESH_CHUNK: usize = 4096;

/// What of a particle does not change in a step: its fields of the record.
#[derive(Clone, Copy)]
pub struct BodyConstants<'p> {
    pub radius: &'p [f64],
    pub mass: &'p [f64],
    pub material: &'p [usize],
    pub shape: &'p [ParticleShape],
    pub fixed: &'p [bool],
}

impl<'p> BodyConstants<'p> {
    pub fn of(p: &'p Particles) -> Self {
        BodyConstants {
            radius: &p.radius,
            mass: &p.mass,
            material: &p.material,
            shape: &p.shape,
            fixed: &p.fixed,
        }
    }

    /// The constants of particles `range` (index 0 is `range.start`).
    #[inline]
    pub fn part(&self, range: std::ops::Range<usize>) -> Self {
        BodyConstants {
            radius: &self.radius[range.clone()],
            mass: &self.mass[range.clone()],
            material: &self.material[range.clone()],
            shape: &self.shape[range.clone()],
            fixed: &self.fixed[range],
        }
    }

    /// The record of particle i at position x, velocity v and angular
    /// velocity ω.
    #[inline]
    pub fn body(
        &self,
        i: usize,
        x: &Vector3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
    ) -> ContactBody {
        ContactBody {
            position: *x,
            radius: self.radius[i],
            velocity: *v,
            mass: self.mass[i],
            angular_velocity: *w,
            material: self.material[i] as u32,
            sphere: self.shape[i] == ParticleShape::Sphere,
            fixed: self.fixed[i],
            zero: [0; 2],
        }
    }
}

/// Refresh `bodies` (resized to N once) from the particle arrays.
pub fn refresh_bodies(particles: &Particles, bodies: &mut Vec<ContactBody>) {
    let p = particles;
    let constants = BodyConstants::of(p);
    bodies.resize(p.len(), ContactBody::default());
    bodies
        .par_chunks_mut(REFRESH_CHUNK)
        .enumerate()
        .for_each(|(c, chunk)| {
            for (offset, body) in chunk.iter_mut().enumerate() {
                let i = c * REFRESH_CHUNK + offset;
                *body = constants.body(i, &p.position[i], &p.velocity[i], &p.angular_velocity[i]);
            }
        });
}

/// m* of two bodies (kg); a fixed body counts as infinitely heavy.
#[inline]
pub fn effective_mass(a: &ContactBody, b: &ContactBody) -> f64 {
    effective_mass_of((a.mass, b.mass), (fixed_flag(a.fixed), fixed_flag(b.fixed)))
}

/// A fixed flag as a number: 1.0 for a fixed body, 0.0 for a free one
/// (what a SIMD lane holds of it).
#[inline(always)]
pub fn fixed_flag(fixed: bool) -> f64 {
    f64::from(u8::from(fixed))
}

/// [`effective_mass`] from the masses `m_i`, `m_j` (kg) and the fixed
/// flags ([`fixed_flag`]): the free body's mass when one of the two is
/// fixed, else `m_i m_j / (m_i + m_j)`. Written as selects, so that a loop
/// over SIMD lanes (`pair_lanes`) vectorises it.
#[inline(always)]
pub fn effective_mass_of((mass_i, mass_j): (f64, f64), (fixed_i, fixed_j): (f64, f64)) -> f64 {
    let both_free_or_fixed = mass_i * mass_j / (mass_i + mass_j);
    if fixed_i > fixed_j {
        mass_j
    } else if fixed_j > fixed_i {
        mass_i
    } else {
        both_free_or_fixed
    }
}
