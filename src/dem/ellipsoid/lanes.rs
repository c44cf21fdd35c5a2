//! The touching ellipsoid pairs of a window of the pair list in SIMD lanes.
//!
//! A pair that touched at the last step almost always takes one path
//! through the narrow phase: no rejection test separates it, Newton's
//! first step from the last normal is already below the tolerance, and the
//! support points are evaluated once more at the new normal
//! ([`warm_contact`]). That path is one long chain of square roots and
//! divisions per pair; one pair at a time the core overlaps too few of
//! them. Here a batch of such pairs is laid out component by component
//! (structure of arrays), one loop over the lanes runs the path for every
//! lane — the compiler vectorises it, four pairs per instruction with AVX2
//! — and each lane says whether the path applied. A lane's result is the
//! scalar [`cached_contact`](super::cached_contact) result bit for bit
//! (the same IEEE operations; Rust never contracts a product and a sum
//! into an FMA); the pairs whose path did not apply are resolved by
//! `cached_contact` itself (`tests/dem_gather.rs` compares the bits of
//! whole runs).

use super::contact::{warm_contact, WarmContact};
use super::shape::EllipsoidPose;
use crate::dem::lanes::{get, put, Column, Columns3};
use nalgebra::{Matrix3, Vector3};

/// Pairs per batch (≈ 9 kB of lanes, in L1).
pub const LANES: usize = 32;

type Lane = Column<LANES>;
type Lane3 = Columns3<LANES>;

/// What the lanes read and write of a batch of touching ellipsoid pairs.
#[derive(Clone)]
pub struct EllipsoidLanes {
    /// Lanes in use.
    count: usize,
    /// Shape matrices `M = R A² Rᵀ` of A and B, entry `3 row + column` (m²).
    m_a: [Lane; 9],
    m_b: [Lane; 9],
    /// `d = x_B − x_A` (m), through B's periodic image.
    d: Lane3,
    /// Sum of the bounding radii (m).
    reach: Lane,
    /// The pair's last normal (the warm start).
    warm: Lane3,
    // What the path returns.
    taken: [bool; LANES],
    overlap: Lane,
    normal: Lane3,
    offset_a: Lane3,
    offset_b: Lane3,
    radius_effective: Lane,
}

impl Default for EllipsoidLanes {
    fn default() -> Self {
        let lane = [0.0; LANES];
        EllipsoidLanes {
            count: 0,
            m_a: [lane; 9],
            m_b: [lane; 9],
            d: [lane; 3],
            reach: lane,
            warm: [lane; 3],
            taken: [false; LANES],
            overlap: lane,
            normal: [lane; 3],
            offset_a: [lane; 3],
            offset_b: [lane; 3],
            radius_effective: lane,
        }
    }
}

#[inline(always)]
fn get_matrix(m: &[Lane; 9], lane: usize) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[3 * r + c][lane])
}

impl EllipsoidLanes {
    /// Empty the batch.
    pub fn clear(&mut self) {
        self.count = 0;
    }

    /// Whether the batch is full.
    pub fn is_full(&self) -> bool {
        self.count == LANES
    }

    /// Add the pair of poses `a`, `b` (B at `center_b`, its periodic image)
    /// with last normal `warm`; its lane. The batch must not be full.
    #[inline(always)]
    pub fn load(
        &mut self,
        a: &EllipsoidPose,
        b: &EllipsoidPose,
        center_b: &Vector3<f64>,
        warm: &Vector3<f64>,
    ) -> usize {
        let lane = self.count;
        for (k, (entry_a, entry_b)) in self.m_a.iter_mut().zip(&mut self.m_b).enumerate() {
            entry_a[lane] = a.m[(k / 3, k % 3)];
            entry_b[lane] = b.m[(k / 3, k % 3)];
        }
        put(&mut self.d, lane, center_b - a.center);
        // (as `bounding_spheres_apart` with margin 0)
        self.reach[lane] = a.shape.bounding_radius() + b.shape.bounding_radius() + 0.0;
        put(&mut self.warm, lane, *warm);
        self.count += 1;
        lane
    }

    /// The path on every lane (those not in use hold old or zero numbers,
    /// computed and ignored: a loop of fixed length vectorises, one up to
    /// the lanes in use does not); with AVX2 four lanes to an instruction
    /// (the same IEEE operations, so the same bits).
    pub fn run(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            // SAFETY: the CPU has AVX2, checked on the line above.
            unsafe { self.run_avx2() };
            return;
        }
        self.run_portable();
    }

    /// [`run`](Self::run) compiled for the target's baseline.
    pub fn run_portable(&mut self) {
        self.lanes();
    }

    /// [`run`](Self::run) compiled with AVX2 (no FMA: it would change the
    /// bits).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn run_avx2(&mut self) {
        self.lanes();
    }

    #[inline(always)]
    fn lanes(&mut self) {
        for lane in 0..LANES {
            let ma = get_matrix(&self.m_a, lane);
            let mb = get_matrix(&self.m_b, lane);
            let d = get(&self.d, lane);
            let c = warm_contact(&ma, &mb, &d, self.reach[lane], &get(&self.warm, lane));
            self.taken[lane] = c.taken;
            self.overlap[lane] = c.overlap;
            put(&mut self.normal, lane, c.normal);
            put(&mut self.offset_a, lane, c.offset_a);
            put(&mut self.offset_b, lane, c.offset_b);
            self.radius_effective[lane] = c.radius_effective;
        }
    }

    /// The result of lane `lane` (`taken` false: resolve the pair by
    /// `cached_contact`).
    #[inline(always)]
    pub fn result(&self, lane: usize) -> WarmContact {
        WarmContact {
            taken: self.taken[lane],
            overlap: self.overlap[lane],
            normal: get(&self.normal, lane),
            offset_a: get(&self.offset_a, lane),
            offset_b: get(&self.offset_b, lane),
            radius_effective: self.radius_effective[lane],
        }
    }
}
