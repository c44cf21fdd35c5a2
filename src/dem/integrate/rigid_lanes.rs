//! The rotation kick of ellipsoids ([`RigidInertia::kick`], steps 1–3 of
//! the module doc of `integrate`) for [`LANES`] particles at a time.
//!
//! One particle at a time the kick is a chain of three rotations and four
//! matrix–vector products (the first angular momentum, then the fixed
//! point, which takes two iterations in DEM), each waiting on the last:
//! a quarter of the ellipsoid step (`perf`, 8,000 ellipsoids). Here the
//! lanes run side by side as structure of arrays — the compiler
//! vectorises each loop of fixed length, four lanes to an AVX2
//! instruction — every lane iterating until its own stopping test holds
//! and then keeping its value while the others go on. A lane is the
//! scalar expression, operation for operation, so the bits are those of
//! [`RigidInertia::kick`] (`tests::lanes_give_the_bits_of_the_scalar_kick`);
//! a lane whose rotation angle leaves the series of `rotate` (never in
//! DEM) is flagged, for the caller to kick it with the scalar kick.

use super::kick_lanes::KickFactors;
use super::SERIES_LIMIT;
use super::{rotate_by_series, RigidInertia, FIXED_POINT_ITERATIONS, FIXED_POINT_TOLERANCE};
use crate::dem::lanes::{self, get, put};
use nalgebra::Vector3;

/// Particles per batch.
pub const LANES: usize = 4;

type Column = lanes::Column<LANES>;
/// Three components per lane, `[c][lane]`.
pub type Columns3 = lanes::Columns3<LANES>;

/// A 3 × 3 matrix per lane, `m[3 r + c][lane]`.
type Matrices = [Column; 9];

/// `m v` per lane in nalgebra's order (`Matrix3 * Vector3`: column by
/// column, `((m₀ v₀ + m₁ v₁) + m₂ v₂)` with mₖ the k-th column).
#[inline(always)]
fn times(m: &Matrices, v: &Columns3) -> Columns3 {
    let mut out = [[0.0; LANES]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for l in 0..LANES {
            row[l] = m[3 * r][l] * v[0][l] + m[3 * r + 1][l] * v[1][l] + m[3 * r + 2][l] * v[2][l];
        }
    }
    out
}

/// `|v|²` per lane.
#[inline(always)]
fn norm_squared(v: &Columns3) -> Column {
    std::array::from_fn(|l| get(v, l).norm_squared())
}

/// `s v` per lane.
#[inline(always)]
fn scaled(v: &Columns3, s: f64) -> Columns3 {
    v.map(|c| c.map(|x| x * s))
}

/// `rotate(θ, v)` of `integrate` per lane, by its series
/// ([`rotate_by_series`]); `large[l]` is set where |θ|² is beyond the
/// series (the scalar kick then redoes that lane).
#[inline(always)]
fn rotate(theta: &Columns3, v: &Columns3, large: &mut [bool; LANES]) -> Columns3 {
    let mut out = [[0.0; LANES]; 3];
    for (l, large) in large.iter_mut().enumerate() {
        let theta = get(theta, l);
        let t2 = theta.norm_squared();
        *large |= t2 >= SERIES_LIMIT;
        put(&mut out, l, rotate_by_series(&theta, &get(v, l), t2));
    }
    out
}

/// What [`kick_lanes`] reads of each lane: its inertia at the kick
/// (`RigidInertia`: J, J⁻¹ and ‖J⁻¹‖ as columns of lanes), `ω_{n−1/2}`
/// (rad/s) and the torque `T_n` (N m).
#[derive(Default)]
pub struct RigidBatch {
    j: Matrices,
    j_inv: Matrices,
    j_inv_norm: Column,
    w_old: Columns3,
    torque: Columns3,
}

impl RigidBatch {
    /// Put a particle into lane `l`.
    #[inline(always)]
    pub fn set(
        &mut self,
        l: usize,
        inertia: &RigidInertia,
        w_old: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) {
        for e in 0..9 {
            self.j[e][l] = inertia.j[(e / 3, e % 3)];
            self.j_inv[e][l] = inertia.j_inv[(e / 3, e % 3)];
        }
        self.j_inv_norm[l] = inertia.j_inv_norm;
        for c in 0..3 {
            self.w_old[c][l] = w_old[c];
            self.torque[c][l] = torque[c];
        }
    }
}

/// [`RigidInertia::kick`] of the [`LANES`] particles of `batch`, with the
/// factors of eq. (29): each lane's `ω_{n+1/2}` (component c of lane l at
/// `[c][l]`), and the lanes whose rotation angle left the series, which
/// the caller must kick with the scalar [`RigidInertia::kick`] instead.
pub fn kick_lanes(k: &KickFactors, batch: &RigidBatch) -> (Columns3, [bool; LANES]) {
    let (j, j_inv) = (&batch.j, &batch.j_inv);
    let (w0, t) = (&batch.w_old, &batch.torque);
    let mut large = [false; LANES];
    let half = -0.5 * k.dt;
    // l_old = rotate(ω_old (−Δt/2), J ω_old); l_new = l_old decay + T gain
    let l_old = rotate(&scaled(w0, half), &times(j, w0), &mut large);
    let mut l_new = [[0.0; LANES]; 3];
    for c in 0..3 {
        for l in 0..LANES {
            l_new[c][l] = l_old[c][l] * k.decay + t[c][l] * k.gain;
        }
    }
    let l_norm_squared = norm_squared(&l_new);
    let bound: Column = std::array::from_fn(|l| {
        let q = batch.j_inv_norm[l] * l_norm_squared[l].sqrt() * (0.5 * k.dt);
        if q < 0.5 {
            (q / (1.0 - q)).powi(2)
        } else {
            1.0
        }
    });
    let mut w = times(j_inv, &l_new);
    let mut active = [true; LANES];
    let tolerance = FIXED_POINT_TOLERANCE * FIXED_POINT_TOLERANCE;
    for _ in 0..FIXED_POINT_ITERATIONS {
        let next = times(j_inv, &rotate(&scaled(&w, half), &l_new, &mut large));
        let mut difference = [[0.0; LANES]; 3];
        for c in 0..3 {
            for l in 0..LANES {
                difference[c][l] = next[c][l] - w[c][l];
            }
        }
        let change = norm_squared(&difference);
        for c in 0..3 {
            for l in 0..LANES {
                w[c][l] = if active[l] { next[c][l] } else { w[c][l] };
            }
        }
        let w_squared = norm_squared(&w);
        for l in 0..LANES {
            // (the scalar loop's test, NaN included: it stops on `<=`)
            let converged = change[l] * bound[l] <= tolerance * w_squared[l];
            active[l] &= !converged;
        }
        if !active.iter().any(|a| *a) {
            break;
        }
    }
    (w, large)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// Weyl sequence in [0, 1).
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    /// Every lane's ω_{n+1/2} is the scalar kick's bit for bit, over
    /// orientations spread over the sphere, principal moments with ratios
    /// up to 5, spins from rest through the DEM range to beyond the
    /// series (|ω|Δt = 0.05, flagged for the scalar kick) and
    /// torques of both signs; the lanes of a batch stop after different
    /// numbers of iterations.
    #[test]
    fn lanes_give_the_bits_of_the_scalar_kick() {
        let dt = 5e-7;
        let k = KickFactors::new(Vector3::new(0.0, 0.0, -9.81), 20.0, dt);
        let u = |i: usize, m: usize| uniform(19 * i + m) - 0.5;
        let n = 64 * LANES;
        let inertia: Vec<RigidInertia> = (0..n)
            .map(|i| {
                let axis = Vector3::new(u(i, 1), u(i, 2), u(i, 3) + 0.01).normalize();
                let q = UnitQuaternion::from_scaled_axis(axis * 6.0 * uniform(19 * i + 4));
                let principal = Vector3::new(1.0, 1.0 + 2.0 * uniform(19 * i + 5), 5.0) * 1e-12;
                RigidInertia::new(&q, &principal)
            })
            .collect();
        let w: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                let direction = Vector3::new(u(i, 6), u(i, 7), u(i, 8) + 0.01).normalize();
                let turn = match i % 7 {
                    0 => 0.0,
                    3 => 0.05,
                    _ => 10f64.powf(-10.0 + 7.0 * uniform(19 * i + 9)),
                };
                direction * (turn / dt)
            })
            .collect();
        let t: Vec<Vector3<f64>> = (0..n)
            .map(|i| Vector3::new(u(i, 10), u(i, 11), u(i, 12)) * 1e-9)
            .collect();
        let bits = |v: &Vector3<f64>| v.map(f64::to_bits);
        for b in 0..n / LANES {
            let lanes = b * LANES..(b + 1) * LANES;
            let mut batch = RigidBatch::default();
            for (l, i) in lanes.clone().enumerate() {
                batch.set(l, &inertia[i], &w[i], &t[i]);
            }
            let (fast, large) = kick_lanes(&k, &batch);
            for (l, i) in lanes.enumerate() {
                let scalar = inertia[i].kick(&w[i], &t[i], k.decay, k.gain, k.dt);
                let lane = Vector3::new(fast[0][l], fast[1][l], fast[2][l]);
                assert_eq!(large[l], i % 7 == 3, "batch {b} lane {l}");
                if !large[l] {
                    assert_eq!(bits(&lane), bits(&scalar), "batch {b} lane {l}");
                }
            }
        }
    }
}
