//! The state check of every step: after the kick, the first particle
//! (lowest index) with a NaN or an Inf in its position or velocities, or
//! outside the domain box, is the one the run stops on
//! (`DemSystem::check_state`).
//!
//! Almost every chunk of particles holds no bad one, so a chunk is first
//! screened as a whole: the sums of all components of x, v and ω must be
//! finite (a NaN or an Inf anywhere makes a sum NaN or ±Inf, and it stays
//! so) and the box of the positions must lie in the domain. The screen
//! never passes a chunk with a bad particle; it fails a good one at most
//! when a sum overflows, and a chunk it fails is searched particle by
//! particle with the exact test. With AVX2 the screen runs over the
//! components as flat runs of numbers, four per instruction.

#[cfg(target_arch = "x86_64")]
use crate::dem::lanes::components;
use nalgebra::Vector3;

/// The domain box (m) of the state check and whether it bounds (not in a
/// periodic cell, whose positions are wrapped).
#[derive(Clone, Copy)]
pub struct StateBounds {
    pub lower: Vector3<f64>,
    pub upper: Vector3<f64>,
    pub bounded: bool,
}

impl StateBounds {
    /// A NaN or Inf in x, v or ω (any component makes the sum non-finite),
    /// or x outside the box.
    #[inline]
    pub fn is_bad(&self, x: &Vector3<f64>, v: &Vector3<f64>, w: &Vector3<f64>) -> bool {
        let (lower, upper) = (self.lower, self.upper);
        let finite = (x.sum() + v.sum() + w.sum()).is_finite();
        let inside = (x.x >= lower.x)
            & (x.x <= upper.x)
            & (x.y >= lower.y)
            & (x.y <= upper.y)
            & (x.z >= lower.z)
            & (x.z <= upper.z);
        !finite | (self.bounded & !inside)
    }

    /// The first particle of a kicked chunk (index in the chunk) whose
    /// position x and new velocities v, ω [`Self::is_bad`] flags.
    #[inline]
    pub fn first_bad(
        &self,
        x: &[Vector3<f64>],
        v: &[Vector3<f64>],
        w: &[Vector3<f64>],
    ) -> Option<usize> {
        if !self.may_hold_bad(x, v, w) {
            return None;
        }
        let mut states = x.iter().zip(v.iter()).zip(w.iter());
        states.position(|((x, v), w)| self.is_bad(x, v, w))
    }

    /// The screen of a chunk (module doc): false only when none of its
    /// particles is bad.
    #[inline]
    fn may_hold_bad(&self, x: &[Vector3<f64>], v: &[Vector3<f64>], w: &[Vector3<f64>]) -> bool {
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            // SAFETY: the CPU has AVX2.
            let (finite, (low, high)) =
                unsafe { screen_avx2(components(x), components(v), components(w)) };
            return self.fails_screen(finite, (&low, &high));
        }
        // (a plain loop without a branch per particle)
        let states = x.iter().zip(v.iter()).zip(w.iter());
        states.fold(false, |any, ((x, v), w)| any | self.is_bad(x, v, w))
    }

    /// Whether a chunk fails the screen given its findings: the sums of
    /// its components are not all `finite`, or the box of its positions
    /// (smallest and largest on each axis) reaches out of the domain.
    #[inline]
    pub(super) fn fails_screen(&self, finite: bool, (low, high): (&[f64; 3], &[f64; 3])) -> bool {
        let inside = (0..3).all(|k| (self.lower[k] <= low[k]) & (high[k] <= self.upper[k]));
        !finite | (self.bounded & !inside)
    }
}

/// The screen's two findings for the components of x, v and ω (flat runs,
/// three per particle): whether the sums of all of them are finite, and
/// the smallest and largest position on each axis (±Inf for no particle).
/// The sums run in four lanes; the box in blocks of twelve numbers, four
/// particles, where lane k of the three registers holds axis k mod 3.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn screen_avx2(x: &[f64], v: &[f64], w: &[f64]) -> (bool, ([f64; 3], [f64; 3])) {
    use std::arch::x86_64::*;
    let mut sum = _mm256_setzero_pd();
    let mut rest = 0.0;
    for values in [x, v, w] {
        let blocks = values.chunks_exact(4);
        rest += blocks.remainder().iter().sum::<f64>();
        for block in blocks {
            // SAFETY: a block holds four numbers.
            sum = _mm256_add_pd(sum, unsafe { _mm256_loadu_pd(block.as_ptr()) });
        }
    }
    let mut lanes = [0.0; 4];
    // SAFETY: `lanes` holds four numbers.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), sum) };
    let finite = lanes.iter().all(|s| s.is_finite()) & rest.is_finite();
    let mut low = [_mm256_set1_pd(f64::INFINITY); 3];
    let mut high = [_mm256_set1_pd(f64::NEG_INFINITY); 3];
    let blocks = x.chunks_exact(12);
    let tail = blocks.remainder();
    for block in blocks {
        for r in 0..3 {
            // SAFETY: a block holds twelve numbers.
            let c = unsafe { _mm256_loadu_pd(block.as_ptr().add(4 * r)) };
            low[r] = _mm256_min_pd(low[r], c);
            high[r] = _mm256_max_pd(high[r], c);
        }
    }
    let mut box_low = [f64::INFINITY; 3];
    let mut box_high = [f64::NEG_INFINITY; 3];
    for r in 0..3 {
        let (mut l, mut h) = ([0.0; 4], [0.0; 4]);
        // SAFETY: `l` and `h` hold four numbers each.
        unsafe {
            _mm256_storeu_pd(l.as_mut_ptr(), low[r]);
            _mm256_storeu_pd(h.as_mut_ptr(), high[r]);
        }
        for k in 0..4 {
            let axis = (4 * r + k) % 3;
            box_low[axis] = box_low[axis].min(l[k]);
            box_high[axis] = box_high[axis].max(h[k]);
        }
    }
    for (k, &c) in tail.iter().enumerate() {
        box_low[k % 3] = box_low[k % 3].min(c);
        box_high[k % 3] = box_high[k % 3].max(c);
    }
    (finite, (box_low, box_high))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> StateBounds {
        StateBounds {
            lower: Vector3::new(-1.0, -2.0, -3.0),
            upper: Vector3::new(1.0, 2.0, 3.0),
            bounded: true,
        }
    }

    /// A chunk of `n` good particles spread over most of the box.
    fn chunk(n: usize) -> [Vec<Vector3<f64>>; 3] {
        let u = |k: usize| ((k as f64 * 0.618_033_988_749_895).fract() - 0.5) * 1.9;
        let x = (0..n)
            .map(|k| Vector3::new(u(3 * k), 2.0 * u(3 * k + 1), 3.0 * u(3 * k + 2)))
            .collect();
        let v = (0..n).map(|k| Vector3::repeat(u(k) * 1e3)).collect();
        let w = (0..n).map(|k| Vector3::repeat(-u(k) * 1e5)).collect();
        [x, v, w]
    }

    /// The screened search names exactly the particle the exact test
    /// finds first, for one bad component (NaN, ±Inf, a position beyond
    /// each face) at every place of chunks of 1 to 30 particles (whole
    /// blocks of four and twelve numbers and the tails after them), and
    /// none in a good chunk, with or without bounds.
    #[test]
    fn the_screen_finds_the_first_bad_particle_of_the_exact_test() {
        let b = bounds();
        let exact = |[x, v, w]: &[Vec<Vector3<f64>>; 3], b: &StateBounds| {
            (0..x.len()).find(|&k| b.is_bad(&x[k], &v[k], &w[k]))
        };
        let defects = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 3.5, -3.5];
        for n in 1..=30 {
            let good = chunk(n);
            assert_eq!(b.first_bad(&good[0], &good[1], &good[2]), None, "{n}");
            for (array, component, value) in (0..3)
                .flat_map(|a| (0..3).flat_map(move |c| defects.map(|d| (a, c, d))))
                .filter(|&(a, _, d)| a == 0 || !d.is_finite())
            {
                for at in 0..n {
                    let mut state = good.clone();
                    state[array][at][component] = value;
                    let [x, v, w] = &state;
                    let found = b.first_bad(x, v, w);
                    assert_eq!(
                        found,
                        exact(&state, &b),
                        "{n} {array} {component} {value} {at}"
                    );
                    assert_eq!(found, Some(at));
                    let unbounded = StateBounds {
                        bounded: false,
                        ..b
                    };
                    let expected = (!value.is_finite()).then_some(at);
                    assert_eq!(unbounded.first_bad(x, v, w), expected);
                }
            }
        }
    }
}
