//! The drift of a chunk of particles as the step without pair results runs
//! it (`integrate::drift_watched`, `kick_and_drift_watched`): the new
//! positions `x_{n+1} = x_n + Δt v_{n+1/2}`, the body records of the pair
//! loop, and the neighbour list's displacement test, in loops the compiler
//! vectorises.
//!
//! The positions are advanced as one flat run of components (x₀, y₀, z₀,
//! x₁, …), four numbers per instruction with AVX2; the same IEEE
//! operations as the vector update `x += v Δt` component by component, so
//! the same bits. The displacement test `|x − x₀|² > limit` is screened
//! the same way: with `M` the largest squared component of any
//! displacement, `|x − x₀|² ≤ 3M` — in floating point below `3.001 M`
//! (three sums of terms ≤ M round up by at most a factor (1 + 2⁻⁵²)²) — so
//! when `3.001 M ≤ limit` no particle has moved beyond it; otherwise (the
//! steps before a rebuild) the exact test decides, particle by particle.

use super::super::contact::body::BodyConstants;
#[cfg(target_arch = "x86_64")]
use super::super::contact::body::{flags_word, write_record_avx2};
#[cfg(target_arch = "x86_64")]
use super::super::particles::ParticleShape;
use super::DriftChunk;
use crate::dem::lanes::{components, components_mut};
use nalgebra::Vector3;

/// What the drift of a chunk reads besides the chunk: the time step Δt
/// (s), the constants of its particles, and the neighbour list's
/// displacement bound (the positions of its last build and the squared
/// limit, m²), if there is one.
pub struct DriftTerms<'a> {
    pub dt: f64,
    pub constants: BodyConstants<'a>,
    pub reference: Option<(&'a [Vector3<f64>], f64)>,
}

/// The positions of the chunk advanced by `Δt v`, its body records
/// written from them, the velocities and the constants, and whether some
/// particle has moved beyond the bound (false without one). (The chunk's
/// orientations are the caller's: `turn_lanes`.)
pub fn drift_and_record(c: DriftChunk<'_>, terms: &DriftTerms) -> bool {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        return unsafe { drift_and_record_avx2(c, terms) };
    }
    drift_and_record_inline(c, terms)
}

/// [`drift_and_record`] compiled for AVX2, each record written with
/// [`write_record_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn drift_and_record_avx2(c: DriftChunk<'_>, terms: &DriftTerms) -> bool {
    let n = c.position.len();
    let (x, v, w) = (c.position, &c.velocity[..n], &c.angular_velocity[..n]);
    advance(x, v, terms.dt);
    let k = &terms.constants;
    let (radius, mass, material) = (&k.radius[..n], &k.mass[..n], &k.material[..n]);
    let (shape, fixed) = (&k.shape[..n], &k.fixed[..n]);
    for (p, body) in c.bodies[..n].iter_mut().enumerate() {
        let sphere = shape[p] == ParticleShape::Sphere;
        let flags = flags_word(material[p] as u32, sphere, fixed[p]);
        // SAFETY: the CPU has AVX2 (this function's contract).
        unsafe { write_record_avx2(body, (&x[p], &v[p], &w[p]), (radius[p], mass[p]), flags) };
    }
    terms
        .reference
        .is_some_and(|(x0, limit)| moved_beyond(x, x0, limit))
}

/// [`drift_and_record`] for the baseline (the records by
/// `BodyConstants::body`).
#[inline(always)]
fn drift_and_record_inline(c: DriftChunk<'_>, terms: &DriftTerms) -> bool {
    let n = c.position.len();
    let (x, v, w) = (c.position, &c.velocity[..n], &c.angular_velocity[..n]);
    advance(x, v, terms.dt);
    for (p, body) in c.bodies[..n].iter_mut().enumerate() {
        *body = terms.constants.body(p, &x[p], &v[p], &w[p]);
    }
    terms
        .reference
        .is_some_and(|(x0, limit)| moved_beyond(x, x0, limit))
}

/// `x += Δt v` over the flat runs of components.
#[inline(always)]
pub(super) fn advance(x: &mut [Vector3<f64>], v: &[Vector3<f64>], dt: f64) {
    for (x, v) in components_mut(x).iter_mut().zip(components(v)) {
        *x += v * dt;
    }
}

/// Whether some particle is more than `√limit` away from its reference
/// position `x0` (module doc: screened, then exact).
#[inline(always)]
fn moved_beyond(x: &[Vector3<f64>], x0: &[Vector3<f64>], limit: f64) -> bool {
    let n = x.len().min(x0.len());
    let (now, then) = (components(&x[..n]), components(&x0[..n]));
    let mut largest = [0.0f64; 4];
    let blocks = now.chunks_exact(4).zip(then.chunks_exact(4));
    for (a, b) in blocks {
        for k in 0..4 {
            let d = a[k] - b[k];
            let square = d * d;
            largest[k] = if square > largest[k] {
                square
            } else {
                largest[k]
            };
        }
    }
    let tail = 4 * (now.len() / 4);
    for (a, b) in now[tail..].iter().zip(&then[tail..]) {
        let d = a - b;
        largest[0] = largest[0].max(d * d);
    }
    let bound = largest.iter().fold(0.0f64, |m, &s| m.max(s));
    screened_then_exact(bound, x[..n].iter(), &x0[..n], limit)
}

/// The displacement test after its screen (module doc): false when the
/// largest squared component `largest` of any displacement clears the
/// limit, `3.001 M ≤ limit`; else whether some position of `x` is more
/// than `√limit` from its reference in `x0`, `|x − x₀|² > limit`.
#[inline(always)]
pub(super) fn screened_then_exact<'a>(
    largest: f64,
    x: impl Iterator<Item = &'a Vector3<f64>>,
    x0: &[Vector3<f64>],
    limit: f64,
) -> bool {
    if 3.001 * largest <= limit {
        return false;
    }
    // (a plain loop without a branch per particle)
    x.zip(x0).fold(false, |moved, (x, x0)| {
        moved | ((x - x0).norm_squared() > limit)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract() - 0.5
    }

    fn vectors(n: usize, seed: usize, scale: f64) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|k| {
                Vector3::new(u(3 * k + seed), u(3 * k + seed + 1), u(3 * k + seed + 2)) * scale
            })
            .collect()
    }

    /// The dispatched drift (AVX2 on a CPU that has it) gives the bits of
    /// the portable loops: positions, and every field of every record —
    /// spheres and ellipsoids, fixed and free, four materials — for chunks
    /// of 0 to 13 particles (whole blocks of four numbers and the tails).
    #[test]
    fn the_dispatched_drift_writes_the_bits_of_the_portable_one() {
        use crate::dem::contact::body::ContactBody;
        use crate::dem::particles::ParticleShape;
        use nalgebra::UnitQuaternion;
        for n in 0..14 {
            let x = vectors(n, 1, 1e-2);
            let (v, w) = (vectors(n, 7, 3.0), vectors(n, 13, 50.0));
            let radius: Vec<f64> = (0..n).map(|k| 1e-3 * (1.0 + u(k))).collect();
            let mass: Vec<f64> = (0..n).map(|k| 1e-5 * (1.0 + u(k + 3))).collect();
            let material: Vec<usize> = (0..n).map(|k| k % 4).collect();
            let shape: Vec<ParticleShape> = (0..n)
                .map(|k| {
                    if k % 3 == 1 {
                        ParticleShape::Ellipsoid
                    } else {
                        ParticleShape::Sphere
                    }
                })
                .collect();
            let fixed: Vec<bool> = (0..n).map(|k| k % 5 == 2).collect();
            let constants = BodyConstants {
                radius: &radius,
                mass: &mass,
                material: &material,
                shape: &shape,
                fixed: &fixed,
            };
            let run = |dispatched: bool| {
                let (mut x, mut q) = (x.clone(), vec![UnitQuaternion::identity(); n]);
                let mut bodies = vec![ContactBody::default(); n];
                let chunk = DriftChunk {
                    position: &mut x,
                    orientation: &mut q,
                    velocity: &v,
                    angular_velocity: &w,
                    bodies: &mut bodies,
                };
                let terms = DriftTerms {
                    dt: 2e-6,
                    constants,
                    reference: None,
                };
                if dispatched {
                    drift_and_record(chunk, &terms);
                } else {
                    drift_and_record_inline(chunk, &terms);
                }
                (x, bodies)
            };
            let ((x_fast, fast), (x_plain, plain)) = (run(true), run(false));
            let bits = |x: &Vector3<f64>| x.map(f64::to_bits);
            for k in 0..n {
                assert_eq!(bits(&x_fast[k]), bits(&x_plain[k]), "{n}: position {k}");
                let (a, b) = (&fast[k], &plain[k]);
                assert_eq!(bits(&a.position), bits(&b.position), "{n}: {k}");
                assert_eq!(bits(&a.velocity), bits(&b.velocity), "{n}: {k}");
                assert_eq!(
                    bits(&a.angular_velocity),
                    bits(&b.angular_velocity),
                    "{n}: {k}"
                );
                assert_eq!(a.radius.to_bits(), b.radius.to_bits(), "{n}: {k}");
                assert_eq!(a.mass.to_bits(), b.mass.to_bits(), "{n}: {k}");
                assert_eq!(
                    (a.material, a.sphere, a.fixed),
                    (b.material, b.sphere, b.fixed)
                );
                assert_eq!(
                    a.position, x_plain[k],
                    "{n}: the record holds the new position"
                );
            }
        }
    }

    /// The screened displacement test answers as the exact one,
    /// `|x − x₀|² > limit` for some particle, for limits just below, at and
    /// just above every particle's squared displacement (where the screen
    /// must hand over to the exact test), far above all of them, and with a
    /// NaN or an Inf in a position; and on chunks of 1 to 9 particles.
    #[test]
    fn the_screened_displacement_test_answers_as_the_exact_one() {
        for n in 1..10 {
            let x0 = vectors(n, 3, 1e-2);
            let displacement = vectors(n, 11, 1e-4);
            let x: Vec<Vector3<f64>> = x0.iter().zip(&displacement).map(|(a, d)| a + d).collect();
            let exact = |x: &[Vector3<f64>], limit: f64| {
                x.iter()
                    .zip(&x0)
                    .any(|(x, x0)| (x - x0).norm_squared() > limit)
            };
            let mut limits = vec![1.0, 0.0];
            for (x, x0) in x.iter().zip(&x0) {
                let d2 = (x - x0).norm_squared();
                limits.extend([d2, d2 * (1.0 - 1e-15), d2 * (1.0 + 1e-15), 3.0 * d2]);
            }
            for &limit in &limits {
                assert_eq!(
                    moved_beyond(&x, &x0, limit),
                    exact(&x, limit),
                    "{n} {limit}"
                );
            }
            for bad in [f64::NAN, f64::INFINITY] {
                let mut x = x.clone();
                x[n / 2].y = bad;
                for &limit in &limits {
                    assert_eq!(moved_beyond(&x, &x0, limit), exact(&x, limit), "{n} {bad}");
                }
            }
        }
    }
}
