//! The drift's orientation update `q_{n+1} = exp(Δt ω_{n+1/2}) q_n`,
//! renormalised (`integrate::turn`), for [`LANES`] particles at a time in
//! SIMD lanes.
//!
//! One particle at a time the update is a chain of a square root and a
//! division (the renormalisation) that the core cannot overlap enough:
//! it was a third of the drift of the 30,000-sphere bench (`perf`). Here
//! a batch is copied component by component (structure of arrays), one
//! loop of fixed length runs the series rotation, the quaternion product
//! and the renormalisation on every lane — the compiler vectorises it,
//! four particles per instruction with AVX2 — and each particle takes its
//! lane's answer where the series applies, `0 < |Δt ω|² <`
//! [`SERIES_LIMIT`]. A particle that does not turn keeps its orientation
//! and one that turns by more (never, in DEM) takes the scalar
//! [`turn`], as before. A lane is the scalar expression, so the bits are
//! those of [`turn`] (`tests::lanes_give_the_bits_of_the_scalar_turn`).

use super::super::lanes::{get, put, Column, Columns3};
use super::{renormalised, series_rotation, turn, SERIES_LIMIT};
use crate::dem::contact::body::ContactBody;
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector4};

/// Particles per batch.
pub const LANES: usize = 32;

/// [`turn`] of every particle: orientations `q`, angular velocities `w`
/// (rad/s), time step `dt` (s). With AVX2 the lanes run four to an
/// instruction (the same IEEE operations, so the same bits).
pub fn turn_all(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        unsafe { turn_all_avx2(q, w, dt) };
        return;
    }
    turn_all_portable(q, w, dt);
}

/// [`turn_all`] compiled for the target's baseline (SSE2 on x86-64).
pub fn turn_all_portable(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
    turn_all_inline(q, w, dt);
}

/// [`turn_all`] compiled with AVX2 (no FMA, which would change the bits).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn turn_all_avx2(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
    turn_all_inline(q, w, dt);
}

/// Whole batches in lanes, the rest one at a time.
#[inline(always)]
fn turn_all_inline(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
    let mut q_batches = q.chunks_exact_mut(LANES);
    let mut w_batches = w.chunks_exact(LANES);
    for (q, w) in (&mut q_batches).zip(&mut w_batches) {
        turn_batch(q, |lane| w[lane], dt);
    }
    let rest = q_batches.into_remainder().iter_mut();
    for (q, w) in rest.zip(w_batches.remainder()) {
        turn(q, w, dt);
    }
}

/// [`turn_all`] with the angular velocities of the body records `bodies`
/// (`record_lanes`), same length as `q`.
pub fn turn_all_records(q: &mut [UnitQuaternion<f64>], bodies: &[ContactBody], dt: f64) {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        unsafe { turn_all_records_avx2(q, bodies, dt) };
        return;
    }
    turn_all_records_inline(q, bodies, dt);
}

/// [`turn_all_records`] compiled with AVX2 (no FMA).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn turn_all_records_avx2(q: &mut [UnitQuaternion<f64>], bodies: &[ContactBody], dt: f64) {
    turn_all_records_inline(q, bodies, dt);
}

/// Whole batches in lanes, the rest one at a time, as [`turn_all_inline`].
#[inline(always)]
fn turn_all_records_inline(q: &mut [UnitQuaternion<f64>], bodies: &[ContactBody], dt: f64) {
    let mut q_batches = q.chunks_exact_mut(LANES);
    let mut body_batches = bodies.chunks_exact(LANES);
    for (q, bodies) in (&mut q_batches).zip(&mut body_batches) {
        turn_batch(q, |lane| bodies[lane].angular_velocity, dt);
    }
    let rest = q_batches.into_remainder().iter_mut();
    for (q, body) in rest.zip(body_batches.remainder()) {
        turn(q, &body.angular_velocity, dt);
    }
}

/// One batch of [`LANES`] particles, the angular velocity of lane k `w(k)`.
#[inline(always)]
fn turn_batch(q: &mut [UnitQuaternion<f64>], w: impl Fn(usize) -> Vector3<f64>, dt: f64) {
    let mut theta: Columns3<LANES> = [[0.0; LANES]; 3];
    let mut angle_squared: Column<LANES> = [0.0; LANES];
    let mut quaternion: [Column<LANES>; 4] = [[0.0; LANES]; 4];
    for lane in 0..LANES {
        put(&mut theta, lane, w(lane) * dt);
        for (c, column) in quaternion.iter_mut().enumerate() {
            column[lane] = q[lane].coords[c];
        }
    }
    // (a fixed length: a loop up to a variable count does not vectorise)
    for lane in 0..LANES {
        let theta = get(&theta, lane);
        let t2 = theta.norm_squared();
        let coords = Vector4::from_fn(|c, _| quaternion[c][lane]);
        let old = UnitQuaternion::new_unchecked(Quaternion::from(coords));
        let new = renormalised(series_rotation(&theta, t2) * old);
        for (c, column) in quaternion.iter_mut().enumerate() {
            column[lane] = new.coords[c];
        }
        angle_squared[lane] = t2;
    }
    for lane in 0..LANES {
        let t2 = angle_squared[lane];
        if t2 >= SERIES_LIMIT {
            turn(&mut q[lane], &w(lane), dt);
        } else if t2 > 0.0 {
            let coords = Vector4::from_fn(|c, _| quaternion[c][lane]);
            q[lane] = UnitQuaternion::new_unchecked(Quaternion::from(coords));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Weyl sequence in [0, 1).
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    /// Orientations spread over the sphere of unit quaternions and
    /// angular velocities from rest through the DEM range (|ω|Δt from
    /// 1e-12 to 1e-3) to beyond the series (|ω|Δt = 0.02 and 1), 3 × 32 + 7
    /// particles (whole batches and a remainder).
    fn particles() -> (Vec<UnitQuaternion<f64>>, Vec<Vector3<f64>>) {
        let n = 3 * LANES + 7;
        let u = |k: usize, m: usize| uniform(11 * k + m) - 0.5;
        let q = (0..n)
            .map(|k| {
                let axis = Vector3::new(u(k, 1), u(k, 2), u(k, 3) + 0.01);
                UnitQuaternion::from_scaled_axis(axis.normalize() * 6.0 * uniform(11 * k + 4))
            })
            .collect();
        let w = (0..n)
            .map(|k| {
                let direction = Vector3::new(u(k, 5), u(k, 6), u(k, 7) + 0.01).normalize();
                let turn = match k % 9 {
                    0 => 0.0,
                    4 => 0.02,
                    8 => 1.0,
                    _ => 10f64.powf(-12.0 + 9.0 * uniform(11 * k + 8)),
                };
                direction * (turn / DT)
            })
            .collect();
        (q, w)
    }

    const DT: f64 = 5e-7;

    /// Every particle's new orientation is that of the scalar `turn` bit
    /// for bit, in the baseline build and in the AVX2 build, including the
    /// particles at rest (unchanged) and those beyond the series.
    #[test]
    fn lanes_give_the_bits_of_the_scalar_turn() {
        let (q0, w) = particles();
        let mut scalar = q0.clone();
        for (q, w) in scalar.iter_mut().zip(&w) {
            turn(q, w, DT);
        }
        let bits = |q: &[UnitQuaternion<f64>]| -> Vec<u64> {
            q.iter()
                .flat_map(|q| q.coords.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
                .collect()
        };
        let mut portable = q0.clone();
        turn_all_portable(&mut portable, &w, DT);
        assert!(bits(&portable) == bits(&scalar));
        let at_rest = (0..q0.len()).filter(|k| k % 9 == 0);
        assert!(at_rest.clone().all(|k| portable[k] == q0[k]));
        let turned = (0..q0.len()).filter(|k| portable[*k] != q0[*k]).count();
        assert_eq!(turned, q0.len() - at_rest.count());
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            let mut avx2 = q0.clone();
            // SAFETY: AVX2 is present, checked above.
            unsafe { turn_all_avx2(&mut avx2, &w, DT) };
            assert!(bits(&avx2) == bits(&scalar));
        }
    }
}
