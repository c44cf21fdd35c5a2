//! Pass 1 of the sphere pair loop in open space, four pairs to an AVX2
//! instruction: which listed pairs touch, `|x_j − x_i|² < (r_i + r_j)²`,
//! and which touched at the last step but no longer do.
//!
//! One pair at a time (`PairLoop::pass_one`, kept for the periodic cell
//! and for CPUs without AVX2) this is 35–50 instructions per listed pair:
//! the two body records indexed with bounds checks, the distance, and the
//! two slot lists written without a branch. Here the first four words
//! of the two body records of each of four pairs (position and radius)
//! are read with one load each, turned into the row `[x_j − x_i, y_j −
//! y_i, z_j − z_i, r_i + r_j]`, and the four rows into four columns with
//! unpack and lane-swap shuffles (`lanes::transpose`; cheaper than four
//! gathers per column, `vgatherdpd`, which an earlier version used); the
//! squared distance and reach are compared four at a time, and each
//! list's new slots are written with one unaligned store of four `u16`
//! from a table indexed by the four lanes' outcomes. The squared distance
//! is `(dx² + dy²) + dz²`, nalgebra's `norm_squared` for a `Vector3`, and
//! the comparison is IEEE `<`, so every pair gets the scalar pass's
//! outcome, and the lists are the same (`tests`). The second body's record
//! is prefetched `PREFETCH_AHEAD` pairs before it is read. (x86-64 only;
//! elsewhere pass 1 is the scalar loop.)

use super::contact::body::{ContactBody, RECORD_WORDS};
use super::lanes::transpose;
use super::pair_loop::PAIR_CHUNK;
/// Pairs per group of the sieve.
pub const GROUP: usize = 4;

/// How many pairs ahead the sieve asks for the second body's record
/// (a software prefetch: the first bodies come in order, which the
/// hardware prefetcher follows, the second ones scattered over the
/// neighbourhood, which it cannot guess). Measured in one process,
/// prefetch on against off in alternating blocks of 20 steps: 2–5 %
/// shorter steps at 8,000, 30,000 and 100,000 spheres for 12, 24 and 48
/// pairs ahead alike (BENCHMARKS.md).
const PREFETCH_AHEAD: usize = 32;

/// The slot lists pass 1 fills: the touching pairs and the ended contacts.
pub type SlotLists<'a> = (&'a mut [u16; PAIR_CHUNK], &'a mut [u16; PAIR_CHUNK]);

/// For each outcome of four lanes (bit l: lane l), the lanes whose bit is
/// set, in ascending order, as four `u16` (the first in the low bits).
const COMPACTED: [u64; 16] = compacted_lanes();

const fn compacted_lanes() -> [u64; 16] {
    let mut table = [0u64; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut packed, mut slot, mut lane) = (0u64, 0, 0);
        while lane < 4 {
            if mask & (1 << lane) != 0 {
                packed |= (lane as u64) << (16 * slot);
                slot += 1;
            }
            lane += 1;
        }
        table[mask] = packed;
        mask += 1;
    }
    table
}

/// Pass 1 over the first `4 ⌊len/4⌋` pairs of a chunk (`pair_i`, `pair_j`,
/// `was_touching`, each `len ≤ PAIR_CHUNK` long): the slots of the pairs
/// that touch (second body below `end`) appended to `lists.0`, those whose
/// contact has ended (touching before, inside `end`, not now) to
/// `lists.1`, in slot order; returns how many of each and the pairs done.
/// The caller takes the remaining pairs one at a time.
///
/// # Panics
/// If a pair names a body beyond `bodies` (the loads must stay inside).
///
/// # Safety
/// The CPU must support AVX2 ([`crate::dem::lanes::has_avx2`]).
#[target_feature(enable = "avx2")]
pub unsafe fn sieve_avx2(
    bodies: &[ContactBody],
    (pair_i, pair_j, was_touching): (&[u32], &[u32], &[bool]),
    end: u32,
    lists: SlotLists<'_>,
) -> (usize, usize, usize) {
    use std::arch::x86_64::*;
    let len = was_touching.len();
    assert!(len <= PAIR_CHUNK && pair_i.len() == len && pair_j.len() == len);
    let highest = pair_i.iter().chain(pair_j).copied().max().unwrap_or(0);
    assert!(
        len == 0 || (highest as usize) < bodies.len(),
        "pair with body {highest} of {}",
        bodies.len()
    );
    let (touching_slots, ended_slots) = lists;
    let records = bodies.as_ptr() as *const f64;
    let flip = _mm_set1_epi32(i32::MIN);
    let end_flipped = _mm_xor_si128(_mm_set1_epi32(end as i32), flip);
    let (mut touching, mut ended) = (0usize, 0usize);
    let groups = len / GROUP;
    for g in 0..groups {
        let k = g * GROUP;
        // SAFETY: k + 4 ≤ len, the slices' length; every index is below
        // bodies.len() (asserted), so each load reads words 0–3 (position
        // and radius, the layout asserted in `contact::body`) of a 32-byte
        // aligned record.
        let j = _mm_loadu_si128(pair_j.as_ptr().add(k) as *const __m128i);
        // (the second bodies of the group `PREFETCH_AHEAD` pairs on, into
        // L1: an index below bodies.len() as above, so each address is in
        // the records)
        if k + PREFETCH_AHEAD + GROUP <= len {
            for l in 0..GROUP {
                let index = *pair_j.get_unchecked(k + PREFETCH_AHEAD + l) as usize;
                _mm_prefetch::<_MM_HINT_T0>(records.add(index * RECORD_WORDS) as *const i8);
            }
        }
        // Per pair the row [x_j − x_i, y_j − y_i, z_j − z_i, r_i + r_j]
        // (the same operations as the scalar pass: IEEE addition is
        // commutative), four rows turned into four columns.
        let row = |l: usize| {
            let at = |index: u32| records.add(index as usize * RECORD_WORDS);
            let record_i = _mm256_load_pd(at(*pair_i.get_unchecked(k + l)));
            let record_j = _mm256_load_pd(at(*pair_j.get_unchecked(k + l)));
            let difference = _mm256_sub_pd(record_j, record_i);
            _mm256_blend_pd::<0b1000>(difference, _mm256_add_pd(record_i, record_j))
        };
        let [dx, dy, dz, reach] = transpose([row(0), row(1), row(2), row(3)]);
        let distance_squared = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        );
        let overlaps = _mm256_cmp_pd::<_CMP_LT_OQ>(distance_squared, _mm256_mul_pd(reach, reach));
        let overlaps = _mm256_movemask_pd(overlaps) as usize;
        // unsigned j < end, as a signed compare of both with the sign flipped
        let inside = _mm_cmpgt_epi32(end_flipped, _mm_xor_si128(j, flip));
        let inside = _mm_movemask_ps(_mm_castsi128_ps(inside)) as usize;
        // (a bool is the byte 0 or 1)
        let was = u32::from_le_bytes(*(was_touching.as_ptr().add(k) as *const [u8; 4]));
        let was = (was & 1) | ((was >> 7) & 2) | ((was >> 14) & 4) | ((was >> 21) & 8);
        let touches = overlaps & inside;
        let ends = was as usize & !touches & inside;
        // (four slots written at the count, which is at most k, so they end
        // at most at k + 4 ≤ len ≤ PAIR_CHUNK)
        let first = k as u64 * 0x0001_0001_0001_0001;
        let touching_at = touching_slots.as_mut_ptr().add(touching) as *mut u64;
        touching_at.write_unaligned(first + COMPACTED[touches]);
        touching += touches.count_ones() as usize;
        let ended_at = ended_slots.as_mut_ptr().add(ended) as *mut u64;
        ended_at.write_unaligned(first + COMPACTED[ends]);
        ended += ends.count_ones() as usize;
    }
    (touching, ended, groups * GROUP)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Weyl sequence in [0, 1).
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    /// The scalar pass 1 written out: `PairLoop::pass_one` in open space.
    fn scalar(
        bodies: &[ContactBody],
        (pair_i, pair_j, was_touching): (&[u32], &[u32], &[bool]),
        end: u32,
    ) -> (Vec<u16>, Vec<u16>) {
        let (mut touching, mut ended) = (Vec::new(), Vec::new());
        for k in 0..pair_i.len() {
            let (a, b) = (&bodies[pair_i[k] as usize], &bodies[pair_j[k] as usize]);
            let reach = a.radius + b.radius;
            let inside = pair_j[k] < end;
            let touches = ((b.position - a.position).norm_squared() < reach * reach) & inside;
            if touches {
                touching.push(k as u16);
            }
            if was_touching[k] & !touches & inside {
                ended.push(k as u16);
            }
        }
        (touching, ended)
    }

    /// 3,000 bodies of radius 0.5–1.5 mm scattered in a 2 cm box, and
    /// `len` pairs among them: each a random pair, or (every fifth) a pair
    /// exactly at contact (|l| = r_i + r_j up to round-off, both outcomes
    /// occur), with random "touched before" flags.
    fn chunk(len: usize, seed: usize) -> (Vec<ContactBody>, Vec<u32>, Vec<u32>, Vec<bool>) {
        let mut bodies: Vec<ContactBody> = (0..3000)
            .map(|k| ContactBody {
                position: Vector3::new(uniform(3 * k), uniform(3 * k + 1), uniform(3 * k + 2))
                    * 2e-2,
                radius: 1e-3 * (0.5 + uniform(7 * k + seed)),
                ..ContactBody::default()
            })
            .collect();
        let (mut pair_i, mut pair_j, mut was) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..len {
            let u = |m: usize| uniform(11 * (k + seed) + m);
            let i = (u(0) * 2999.0) as usize;
            let j = i + 1 + (u(1) * (2999 - i) as f64) as usize;
            if k % 5 == 0 {
                let direction = Vector3::new(u(2) - 0.5, u(3) - 0.5, u(4) - 0.5).normalize();
                let reach = bodies[i].radius + bodies[j].radius;
                bodies[j].position = bodies[i].position + direction * reach;
            } else if k % 5 == 1 {
                // close enough to overlap
                let reach = bodies[i].radius + bodies[j].radius;
                bodies[j].position = bodies[i].position + Vector3::x() * reach * u(5);
            }
            pair_i.push(i as u32);
            pair_j.push(j as u32);
            was.push(u(6) < 0.5);
        }
        (bodies, pair_i, pair_j, was)
    }

    #[test]
    fn the_sieve_lists_the_scalar_pass_slots() {
        if !crate::dem::lanes::has_avx2() {
            return;
        }
        let (mut checked_touching, mut checked_ended) = (0, 0);
        for (len, seed) in [(0, 1), (3, 2), (4, 3), (1001, 4), (PAIR_CHUNK, 5)] {
            let (bodies, pair_i, pair_j, was) = chunk(len, seed);
            for end in [u32::MAX, 1500, 0] {
                let pairs = (&pair_i[..], &pair_j[..], &was[..]);
                let (mut touching, mut ended) = ([0u16; PAIR_CHUNK], [0u16; PAIR_CHUNK]);
                // SAFETY: AVX2 is present, checked above.
                let (t, e, done) =
                    unsafe { sieve_avx2(&bodies, pairs, end, (&mut touching, &mut ended)) };
                assert_eq!(done, len / GROUP * GROUP);
                let done_pairs = (&pair_i[..done], &pair_j[..done], &was[..done]);
                let (want_touching, want_ended) = scalar(&bodies, done_pairs, end);
                assert_eq!(&touching[..t], &want_touching[..], "len {len}, end {end}");
                assert_eq!(&ended[..e], &want_ended[..], "len {len}, end {end}");
                checked_touching += t;
                checked_ended += e;
            }
        }
        assert!(
            checked_touching > 500 && checked_ended > 200,
            "{checked_touching} touching, {checked_ended} ended"
        );
    }

    #[test]
    #[should_panic(expected = "pair with body")]
    fn a_pair_beyond_the_bodies_is_refused() {
        if !crate::dem::lanes::has_avx2() {
            panic!("pair with body (no AVX2 here)");
        }
        let (bodies, pair_i, mut pair_j, was) = chunk(8, 1);
        pair_j[5] = bodies.len() as u32;
        let (mut touching, mut ended) = ([0u16; PAIR_CHUNK], [0u16; PAIR_CHUNK]);
        let pairs = (&pair_i[..], &pair_j[..], &was[..]);
        // SAFETY: AVX2 is present, checked above.
        unsafe { sieve_avx2(&bodies, pairs, u32::MAX, (&mut touching, &mut ended)) };
    }
}
