//! The touching sphere pairs of one batch in SIMD lanes.
//!
//! Pass 2 of the sphere pair loop (`pair_loop`) spends its time in one
//! long dependency chain per contact: distance (square root, division) →
//! contact radius (square root) → normal damping (square root) → tangent
//! plane (division, square root) → tangential magnitude (square root) →
//! Coulomb test. One contact at a time the core overlaps too few of them.
//! Here a batch of [`BATCH`] contacts is laid out component by component
//! (structure of arrays): the gather copies what each contact reads of its
//! two bodies, its law and its spring into the lanes (in open space with
//! AVX2 four contacts at a time, each body record read in three loads and
//! four records turned into columns by a transpose), one loop over the
//! lanes runs the geometry, the kinematics and the law for every lane —
//! the compiler vectorises it, two (SSE2) or four (AVX2) contacts per
//! instruction; m* too, from the masses and fixed flags — and the scatter
//! writes each contact's result to its slot.
//!
//! The loop body is the scalar code of the other paths
//! ([`overlapping_spheres`], [`sphere_geometry`], [`hertz_mindlin`](super::contact::hertz_mindlin::hertz_mindlin)); its
//! few data-dependent choices (coincident centres, an empty spring, the
//! Coulomb limit) have both sides free of side effects, so the compiler
//! computes both and selects per lane. A lane gives the scalar path's
//! result bit for bit: IEEE arithmetic is the same in a lane, and Rust
//! never contracts a product and a sum into an FMA. The energy audit
//! needs more of each contact than the lanes keep, so a run with the audit
//! on takes the scalar path; `tests/dem_gather.rs` runs one lattice both
//! ways and compares the bits.

use super::boundary::periodic::PeriodicCell;
use super::contact::body::{effective_mass_of, fixed_flag, ContactBody};
use super::contact::hertz_mindlin::ContactKinematics;
use super::contact::sphere::overlapping_spheres;
use super::contact::PairResult;
#[cfg(target_arch = "x86_64")]
use super::lanes::transpose;
use super::lanes::{get, hertz_mindlin_on_lane, put, Column, Columns3, ForceColumns, LawColumns};
use super::material::PairLaw;
use super::pair_loop::sphere_geometry;
use nalgebra::Vector3;

/// Contacts per batch: the lanes of a batch (≈ 13 kB) stay in L1.
pub const BATCH: usize = 32;

/// What the caller of [`SphereLanes::run`] reads of each lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answer {
    /// The whole result record ([`SphereLanes::result`]): into the pairs'
    /// result slots.
    Record,
    /// What a contact added straight onto its particles and the overlap
    /// and time-step guards read: force, torques, new spring, overlap,
    /// normal force, k_n and m*. The lanes leave the contact point, the
    /// normal and the tangential force magnitude unwritten (zero from
    /// `default` while these lanes have run with `Forces` alone, as a
    /// chunk's do), a square root and seven stores fewer per contact:
    /// 1.6–2.6 % shorter steps of the 8,000- and 30,000-sphere benches
    /// (BENCHMARKS.md), the same bits of everything they write.
    Forces,
}

/// The fixed flags ([`fixed_flag`]: 1.0 fixed, 0.0 free) of four records
/// from their word 11 ([`flags_word`](crate::dem::contact::body::flags_word):
/// the fixed flag is byte 5, 0 or 1).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn fixed_column(flags: std::arch::x86_64::__m256d) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    let fixed_byte = _mm256_and_si256(_mm256_castpd_si256(flags), _mm256_set1_epi64x(0xff << 40));
    let free = _mm256_cmpeq_epi64(fixed_byte, _mm256_setzero_si256());
    _mm256_andnot_pd(_mm256_castsi256_pd(free), _mm256_set1_pd(1.0))
}

/// The precondition of [`SphereLanes::load_open_avx2`] on a chunk: its
/// pair index arrays and springs of one length, every slot below it, every
/// body index below `bodies` (a scan of the chunk's indices, eight to an
/// instruction, once per chunk rather than a bounds check per lane).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn indices_fit_avx2(
    bodies: usize,
    pairs: (&[u32], &[u32]),
    slots: &[u16],
    springs: usize,
) -> bool {
    indices_fit(bodies, pairs, slots, springs)
}

/// [`indices_fit_avx2`] for the baseline.
#[inline(always)]
pub fn indices_fit(
    bodies: usize,
    (pair_i, pair_j): (&[u32], &[u32]),
    slots: &[u16],
    springs: usize,
) -> bool {
    let highest = pair_i.iter().chain(pair_j).copied().max().unwrap_or(0);
    let last_slot = slots.iter().copied().max().map_or(0, |k| k as usize + 1);
    pair_i.len() == springs
        && pair_j.len() == springs
        && last_slot <= springs
        && (springs == 0 || (highest as usize) < bodies)
}

type Lane = Column<BATCH>;
type Lane3 = Columns3<BATCH>;

/// What the lanes read and write of a batch of touching sphere pairs. A
/// batch shorter than [`BATCH`] leaves the last lanes holding whatever
/// they held; they are computed and ignored.
#[derive(Clone)]
pub struct SphereLanes {
    /// Branch vector x_j − x_i, through j's periodic image (m).
    branch: Lane3,
    position_i: Lane3,
    radius_i: Lane,
    radius_j: Lane,
    velocity_i: Lane3,
    velocity_j: Lane3,
    spin_i: Lane3,
    spin_j: Lane3,
    /// The affine velocity `L l` of j's image relative to i (m/s; periodic
    /// cell only).
    affine: Lane3,
    /// Masses m_i, m_j (kg) and the fixed flags (1.0 / 0.0), from which the
    /// lanes form m* ([`effective_mass_of`], four divisions to an
    /// instruction instead of one at a time in the gather).
    mass_i: Lane,
    mass_j: Lane,
    fixed_i: Lane,
    fixed_j: Lane,
    /// m* (kg), formed in the lanes.
    mass_effective: Lane,
    law: LawColumns<BATCH>,
    /// The tangential spring F_s: this step's history in, the new one out (N).
    spring: Lane3,
    // What the law returns.
    overlap: Lane,
    normal: Lane3,
    point: Lane3,
    /// The law's force and magnitudes.
    law_force: ForceColumns<BATCH>,
    torque_i: Lane3,
    torque_j: Lane3,
}

// Written out rather than derived: the derived `Default` builds every
// array field on its own, which cost 13 instructions per particle-step of
// the 8,000-sphere bench (cachegrind), this one zeroes the struct at once.
impl Default for SphereLanes {
    fn default() -> Self {
        let lane = [0.0; BATCH];
        let lane3 = [lane; 3];
        SphereLanes {
            branch: lane3,
            position_i: lane3,
            radius_i: lane,
            radius_j: lane,
            velocity_i: lane3,
            velocity_j: lane3,
            spin_i: lane3,
            spin_j: lane3,
            affine: lane3,
            mass_i: lane,
            mass_j: lane,
            fixed_i: lane,
            fixed_j: lane,
            mass_effective: lane,
            law: LawColumns::default(),
            spring: lane3,
            overlap: lane,
            normal: lane3,
            point: lane3,
            law_force: ForceColumns::default(),
            torque_i: lane3,
            torque_j: lane3,
        }
    }
}

impl SphereLanes {
    /// Copy into lane `lane` the touching pair of bodies `a` (i) and `b`
    /// (j) with branch vector `branch` and tangential spring `spring`; its
    /// law is the last [`set_law`](Self::set_law) of the lane.
    #[inline(always)]
    pub fn load(
        &mut self,
        lane: usize,
        (a, b): (&ContactBody, &ContactBody),
        branch: Vector3<f64>,
        cell: Option<&PeriodicCell>,
        spring: Vector3<f64>,
    ) {
        put(&mut self.branch, lane, branch);
        put(&mut self.position_i, lane, a.position);
        self.radius_i[lane] = a.radius;
        self.radius_j[lane] = b.radius;
        put(&mut self.velocity_i, lane, a.velocity);
        put(&mut self.velocity_j, lane, b.velocity);
        put(&mut self.spin_i, lane, a.angular_velocity);
        put(&mut self.spin_j, lane, b.angular_velocity);
        if let Some(c) = cell {
            put(&mut self.affine, lane, c.velocity_gradient * branch);
        }
        self.mass_i[lane] = a.mass;
        self.mass_j[lane] = b.mass;
        self.fixed_i[lane] = fixed_flag(a.fixed);
        self.fixed_j[lane] = fixed_flag(b.fixed);
        put(&mut self.spring, lane, spring);
    }

    /// [`load`](Self::load) of lanes `0..slots.len()` in open space: the
    /// touching pairs `slots` (≤ [`BATCH`]) of a chunk whose pair indices
    /// are `pair_i`, `pair_j` and tangential springs `history` (all
    /// indexed by slot). Four lanes at a time, each body record is read
    /// with three loads of four words — position and radius, velocity and
    /// mass, angular velocity and flags — and four records are turned into
    /// four columns with unpack and lane-swap shuffles (a 4 × 4 transpose),
    /// so a lane costs a quarter of the scalar copy's loads and stores; the
    /// fixed flags come out of the flags column with three instructions
    /// per four lanes ([`fixed_column`]). The same
    /// values land in the same columns as with `load` (`x_j − x_i` by the
    /// same subtraction), so the lanes compute the same bits
    /// (`tests::the_avx2_load_fills_the_columns_of_the_scalar_load`).
    ///
    /// # Safety
    /// The CPU must support AVX2; `pair_i`, `pair_j` and `history` have the
    /// same length, every slot is below it and every body index of
    /// `pair_i`, `pair_j` is below `bodies.len()` (the caller checks the
    /// indices once per chunk, [`indices_fit`]; here they are read
    /// unchecked).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn load_open_avx2(
        &mut self,
        bodies: &[ContactBody],
        (pair_i, pair_j): (&[u32], &[u32]),
        slots: &[u16],
        history: &[Vector3<f64>],
    ) {
        use std::arch::x86_64::*;
        assert!(slots.len() <= BATCH);
        debug_assert!(indices_fit(
            bodies.len(),
            (pair_i, pair_j),
            slots,
            history.len()
        ));
        let quads = slots.len() / 4;
        // (the angular velocity and a spring are three words: the fourth
        // is neither read nor stored)
        let three = _mm256_set_epi64x(0, -1, -1, -1);
        for (q, quad) in slots.chunks_exact(4).enumerate() {
            let lane = 4 * q;
            // (said once for the eighteen column stores below)
            assert!(lane + 4 <= BATCH);
            let k: [usize; 4] = std::array::from_fn(|l| quad[l] as usize);
            // SAFETY: every slot and body index is in range (the contract).
            let body = |pairs: &[u32], k: usize| unsafe {
                bodies.get_unchecked(*pairs.get_unchecked(k) as usize)
            };
            let a: [&ContactBody; 4] = std::array::from_fn(|l| body(pair_i, k[l]));
            let b: [&ContactBody; 4] = std::array::from_fn(|l| body(pair_j, k[l]));
            // SAFETY: as above.
            let spring: [&Vector3<f64>; 4] =
                std::array::from_fn(|l| unsafe { history.get_unchecked(k[l]) });
            // SAFETY: each pointer comes from a reference to a 96-byte,
            // 32-byte aligned record (layout asserted in `contact::body`):
            // words 0–3 are position and radius, 4–7 velocity and mass,
            // 8–10 the angular velocity, 11 the material and flags with no
            // padding (`flags_word`); a spring is three words.
            let words = |body: &ContactBody| body as *const ContactBody as *const f64;
            let rows = |bodies: &[&ContactBody; 4], word: usize| -> [__m256d; 4] {
                std::array::from_fn(|l| {
                    let at = words(bodies[l]).add(word);
                    _mm256_load_pd(at)
                })
            };
            let [x_i, y_i, z_i, radius_i] = transpose(rows(&a, 0));
            let [x_j, y_j, z_j, radius_j] = transpose(rows(&b, 0));
            let [vx_i, vy_i, vz_i, mass_i] = transpose(rows(&a, 4));
            let [vx_j, vy_j, vz_j, mass_j] = transpose(rows(&b, 4));
            let [wx_i, wy_i, wz_i, flags_i] = transpose(rows(&a, 8));
            let [wx_j, wy_j, wz_j, flags_j] = transpose(rows(&b, 8));
            let [sx, sy, sz, _] = transpose(std::array::from_fn(|l| {
                _mm256_maskload_pd(spring[l].as_ptr(), three)
            }));
            let store = |column: &mut Lane, value: __m256d| {
                _mm256_storeu_pd(column[lane..lane + 4].as_mut_ptr(), value)
            };
            let store3 = |columns: &mut Lane3, [x, y, z]: [__m256d; 3]| {
                let [cx, cy, cz] = columns;
                store(cx, x);
                store(cy, y);
                store(cz, z);
            };
            let branch = [
                _mm256_sub_pd(x_j, x_i),
                _mm256_sub_pd(y_j, y_i),
                _mm256_sub_pd(z_j, z_i),
            ];
            store3(&mut self.branch, branch);
            store3(&mut self.position_i, [x_i, y_i, z_i]);
            store(&mut self.radius_i, radius_i);
            store(&mut self.radius_j, radius_j);
            store3(&mut self.velocity_i, [vx_i, vy_i, vz_i]);
            store3(&mut self.velocity_j, [vx_j, vy_j, vz_j]);
            store3(&mut self.spin_i, [wx_i, wy_i, wz_i]);
            store3(&mut self.spin_j, [wx_j, wy_j, wz_j]);
            store(&mut self.mass_i, mass_i);
            store(&mut self.mass_j, mass_j);
            store3(&mut self.spring, [sx, sy, sz]);
            store(&mut self.fixed_i, fixed_column(flags_i));
            store(&mut self.fixed_j, fixed_column(flags_j));
        }
        for (lane, &k) in slots.iter().enumerate().skip(4 * quads) {
            let k = k as usize;
            let (a, b) = (&bodies[pair_i[k] as usize], &bodies[pair_j[k] as usize]);
            self.load(lane, (a, b), b.position - a.position, None, history[k]);
        }
    }

    /// The contact law of lane `lane`.
    #[inline(always)]
    pub fn set_law(&mut self, lane: usize, law: &PairLaw) {
        self.law.put(lane, law);
    }

    /// Geometry, kinematics and law of every lane, time step `dt` (s);
    /// `periodic`: add the affine velocity of the cell; `answer`: what the
    /// caller reads. On a CPU with AVX2 the lanes run four to an
    /// instruction (the same IEEE operations, so the same bits as two to
    /// an instruction with SSE2).
    pub fn run(&mut self, dt: f64, periodic: bool, answer: Answer) {
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            // SAFETY: the CPU has AVX2, checked on the line above.
            unsafe { self.run_avx2(dt, periodic, answer) };
            return;
        }
        self.run_portable(dt, periodic, answer);
    }

    /// [`run`](Self::run) compiled for the target's baseline (SSE2 on
    /// x86-64).
    pub fn run_portable(&mut self, dt: f64, periodic: bool, answer: Answer) {
        self.run_inline(dt, periodic, answer);
    }

    /// [`run`](Self::run) compiled with AVX2 (no FMA: a fused product and
    /// sum rounds once, and would change the bits).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn run_avx2(&mut self, dt: f64, periodic: bool, answer: Answer) {
        self.run_inline(dt, periodic, answer);
    }

    /// The lanes with or without the cell's affine velocity, for the
    /// whole record or the forces, compiled into each caller with the
    /// caller's CPU features.
    #[inline(always)]
    fn run_inline(&mut self, dt: f64, periodic: bool, answer: Answer) {
        match (periodic, answer) {
            (true, Answer::Record) => self.lanes::<true, true>(dt),
            (true, Answer::Forces) => self.lanes::<true, false>(dt),
            (false, Answer::Record) => self.lanes::<false, true>(dt),
            (false, Answer::Forces) => self.lanes::<false, false>(dt),
        }
    }

    /// `RECORD`: write all of [`Answer::Record`], else [`Answer::Forces`].
    #[inline(always)]
    fn lanes<const PERIODIC: bool, const RECORD: bool>(&mut self, dt: f64) {
        for lane in 0..BATCH {
            let mass_effective = effective_mass_of(
                (self.mass_i[lane], self.mass_j[lane]),
                (self.fixed_i[lane], self.fixed_j[lane]),
            );
            self.mass_effective[lane] = mass_effective;
            let branch = get(&self.branch, lane);
            let (radius_i, radius_j) = (self.radius_i[lane], self.radius_j[lane]);
            let contact = overlapping_spheres(branch, radius_i, radius_j);
            let g = sphere_geometry(get(&self.position_i, lane), radius_i, radius_j, &contact);
            let velocity_i = get(&self.velocity_i, lane) + get(&self.spin_i, lane).cross(&g.arm_i);
            let velocity_j = get(&self.velocity_j, lane) + get(&self.spin_j, lane).cross(&g.arm_j);
            let mut relative_velocity = velocity_j - velocity_i;
            if PERIODIC {
                relative_velocity += get(&self.affine, lane);
            }
            let kinematics = ContactKinematics {
                overlap: g.overlap,
                normal: g.normal,
                relative_velocity,
                radius_effective: g.radius_effective,
                mass_effective,
                // Only the energy audit's friction work reads it.
                previous_overlap: 0.0,
            };
            let columns = (&self.law, &mut self.spring);
            let f = hertz_mindlin_on_lane::<BATCH, RECORD>(
                lane,
                &kinematics,
                columns,
                &mut self.law_force,
                dt,
            );
            self.overlap[lane] = g.overlap;
            if RECORD {
                put(&mut self.normal, lane, g.normal);
                put(&mut self.point, lane, g.point);
            }
            put(&mut self.torque_i, lane, g.arm_i.cross(&f.force));
            put(&mut self.torque_j, lane, g.arm_j.cross(&(-f.force)));
        }
    }

    /// The result of lane `lane` (the same record the scalar path writes;
    /// with [`Answer::Forces`] alone since `default`, its point, normal
    /// and tangential force are zero).
    #[inline(always)]
    pub fn result(&self, lane: usize) -> PairResult {
        PairResult {
            force: get(&self.law_force.force, lane),
            torque_i: get(&self.torque_i, lane),
            torque_j: get(&self.torque_j, lane),
            overlap: self.overlap[lane],
            normal_force: self.law_force.normal_force[lane],
            tangential_force: self.law_force.tangential_force[lane],
            normal_stiffness: self.law_force.normal_stiffness[lane],
            mass_effective: self.mass_effective[lane],
            point: get(&self.point, lane),
            normal: get(&self.normal, lane),
        }
    }

    /// The new tangential spring of lane `lane` (N).
    #[inline(always)]
    pub fn spring(&self, lane: usize) -> Vector3<f64> {
        get(&self.spring, lane)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::boundary::periodic::PeriodicCell;

    /// The gate of the unchecked loads refuses every way a chunk could
    /// lead them out of range: a slot at or past the chunk's length, a body
    /// index at or past the number of bodies, index arrays and springs of
    /// different lengths; and passes a chunk that fits (also with the
    /// AVX2 build).
    #[test]
    fn the_index_gate_refuses_what_would_read_out_of_range() {
        let (pair_i, pair_j) = (vec![0u32, 1, 2, 2], vec![1u32, 3, 3, 4]);
        let pairs = (&pair_i[..], &pair_j[..]);
        assert!(indices_fit(5, pairs, &[0, 3], 4));
        assert!(indices_fit(5, pairs, &[], 4));
        assert!(!indices_fit(5, pairs, &[0, 4], 4), "slot past the chunk");
        assert!(
            !indices_fit(4, pairs, &[0], 4),
            "body index past the bodies"
        );
        assert!(
            !indices_fit(5, pairs, &[0], 3),
            "springs shorter than the pairs"
        );
        assert!(
            !indices_fit(5, (&pair_i[..3], &pair_j[..]), &[0], 4),
            "pair arrays differ"
        );
        assert!(indices_fit(0, (&[], &[]), &[], 0), "an empty chunk");
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            // SAFETY: the CPU has AVX2.
            unsafe {
                assert!(indices_fit_avx2(5, pairs, &[0, 3], 4));
                assert!(!indices_fit_avx2(4, pairs, &[0], 4));
            }
        }
    }

    /// Weyl sequence in [0, 1): deterministic, no dependency.
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    /// A body of radius 0.5–1.5 mm at `position` with velocity and spin of
    /// a few cm/s and a few hundred rad/s drawn from `k`.
    fn body(k: usize, position: Vector3<f64>, fixed: bool) -> ContactBody {
        let u = |m: usize| uniform(k * 7 + m) - 0.5;
        ContactBody {
            position,
            radius: 1e-3 * (1.0 + u(1)),
            velocity: Vector3::new(u(2), u(3), u(4)) * 0.1,
            mass: 1e-5 * (1.0 + u(5)),
            angular_velocity: Vector3::new(u(6), u(7), u(8)) * 500.0,
            material: 0,
            sphere: true,
            fixed,
            zero: [0; 2],
        }
    }

    /// A batch of every kind of contact: overlaps from 1e-9 m to half a
    /// radius, springs from zero to far beyond Coulomb (sliding), a fixed
    /// body, coincident centres; through a sheared cell when `cell` is set.
    fn loaded(batch: usize, cell: Option<&PeriodicCell>) -> SphereLanes {
        let law = PairLaw {
            effective_young: 3.7e10,
            effective_shear: 1.5e10,
            friction: 0.5,
            normal_damping_ratio: 0.3,
            tangential_damping_ratio: 0.3,
        };
        let mut lanes = SphereLanes::default();
        for lane in 0..BATCH {
            let k = batch * BATCH + lane + 1;
            let u = |m: usize| uniform(k * 13 + m) - 0.5;
            let a = body(2 * k, Vector3::new(u(1), u(2), u(3)) * 1e-2, false);
            let mut b = body(2 * k + 1, Vector3::zeros(), lane == 5);
            let direction = Vector3::new(u(4), u(5), u(6)).normalize();
            let overlap = (a.radius + b.radius) * 10f64.powf(-1.0 - 7.0 * uniform(k * 13 + 7));
            let distance = if lane == 3 {
                0.0
            } else {
                a.radius + b.radius - overlap
            };
            b.position = a.position + direction * distance;
            let spring = Vector3::new(u(8), u(9), u(10)) * 10f64.powf(3.0 * u(11)) * 0.1;
            let spring = if lane == 7 { Vector3::zeros() } else { spring };
            lanes.load(lane, (&a, &b), b.position - a.position, cell, spring);
            lanes.set_law(lane, &law);
        }
        lanes
    }

    /// Every number a lane returns, as bits.
    fn bits(lanes: &SphereLanes) -> Vec<u64> {
        (0..BATCH)
            .flat_map(|lane| {
                let r = lanes.result(lane);
                let vectors = [r.force, r.torque_i, r.torque_j, r.point, r.normal];
                let scalars = [
                    r.overlap,
                    r.normal_force,
                    r.tangential_force,
                    r.normal_stiffness,
                    r.mass_effective,
                ];
                vectors
                    .into_iter()
                    .chain([lanes.spring(lane)])
                    .flat_map(|v| [v.x, v.y, v.z])
                    .chain(scalars)
                    .map(f64::to_bits)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// Every input column of lanes `0..n`, as bits.
    fn inputs(lanes: &SphereLanes, n: usize) -> Vec<u64> {
        let vectors = [
            &lanes.branch,
            &lanes.position_i,
            &lanes.velocity_i,
            &lanes.velocity_j,
            &lanes.spin_i,
            &lanes.spin_j,
            &lanes.spring,
        ];
        let scalars = [
            &lanes.radius_i,
            &lanes.radius_j,
            &lanes.mass_i,
            &lanes.mass_j,
            &lanes.fixed_i,
            &lanes.fixed_j,
        ];
        (0..n)
            .flat_map(|lane| {
                let components = vectors
                    .iter()
                    .flat_map(move |v| v.iter().map(move |c| c[lane]));
                components.chain(scalars.iter().map(move |c| c[lane]))
            })
            .map(f64::to_bits)
            .collect()
    }

    /// The transposing load puts every body's position, radius, velocity,
    /// mass, spin and fixed flag, each pair's branch vector and each
    /// spring into the columns the scalar load puts them in, for batches
    /// of every length from empty to full (whole groups of four and the
    /// lanes after them), some bodies fixed.
    #[test]
    fn the_avx2_load_fills_the_columns_of_the_scalar_load() {
        if !crate::dem::lanes::has_avx2() {
            return;
        }
        let u = |m: usize| uniform(m) - 0.5;
        let bodies: Vec<ContactBody> = (0..200)
            .map(|k| {
                body(
                    k,
                    Vector3::new(u(3 * k), u(3 * k + 1), u(3 * k + 2)) * 1e-2,
                    k % 7 == 3,
                )
            })
            .collect();
        let chunk = 9 * BATCH + BATCH + 1;
        let pair_i: Vec<u32> = (0..chunk)
            .map(|k| (uniform(5 * k) * 199.0) as u32)
            .collect();
        let pair_j: Vec<u32> = (0..chunk)
            .map(|k| (uniform(5 * k + 1) * 199.0) as u32)
            .collect();
        let history: Vec<Vector3<f64>> = (0..chunk)
            .map(|k| Vector3::new(u(7 * k), u(7 * k + 1), u(7 * k + 2)))
            .collect();
        let mut fixed_lanes = 0;
        for len in 0..=BATCH {
            let slots: Vec<u16> = (0..len).map(|l| (l * 9 + len) as u16).collect();
            let mut scalar = SphereLanes::default();
            for (lane, &k) in slots.iter().enumerate() {
                let k = k as usize;
                let (a, b) = (&bodies[pair_i[k] as usize], &bodies[pair_j[k] as usize]);
                scalar.load(lane, (a, b), b.position - a.position, None, history[k]);
                fixed_lanes += usize::from(a.fixed || b.fixed);
            }
            let mut transposed = SphereLanes::default();
            // SAFETY: AVX2 is present, checked above.
            unsafe { transposed.load_open_avx2(&bodies, (&pair_i, &pair_j), &slots, &history) };
            assert!(
                inputs(&transposed, len) == inputs(&scalar, len),
                "batch of {len}"
            );
        }
        assert!(fixed_lanes > 50, "{fixed_lanes} lanes with a fixed body");
    }

    /// The AVX2 build of the lanes (four to an instruction) returns the
    /// bits of the baseline build (two to an instruction, or one), with and
    /// without a periodic cell; and the batches do slide, stick, and meet
    /// the coincident-centre lane.
    #[test]
    fn avx2_lanes_give_the_bits_of_the_baseline_lanes() {
        let mut cell = PeriodicCell::new_box(Vector3::zeros(), Vector3::repeat(0.02));
        cell.velocity_gradient[(0, 1)] = 300.0;
        let (mut sliding, mut sticking) = (0, 0);
        for batch in 0..40 {
            for cell in [None, Some(&cell)] {
                let mut portable = loaded(batch, cell);
                portable.run_portable(5e-7, cell.is_some(), Answer::Record);
                for lane in 0..BATCH {
                    let r = portable.result(lane);
                    let limit = 0.5 * r.normal_force;
                    assert!(r.tangential_force <= limit * (1.0 + 1e-12), "Coulomb");
                    if r.tangential_force >= limit * (1.0 - 1e-12) {
                        sliding += 1;
                    } else {
                        sticking += 1;
                    }
                }
                assert_eq!(
                    portable.result(3).normal,
                    Vector3::x(),
                    "coincident centres"
                );
                if !crate::dem::lanes::has_avx2() {
                    continue;
                }
                let mut avx2 = loaded(batch, cell);
                // SAFETY: AVX2 is present, checked above.
                unsafe { avx2.run_avx2(5e-7, cell.is_some(), Answer::Record) };
                assert!(
                    bits(&avx2) == bits(&portable),
                    "batch {batch}, cell {cell:?}"
                );
            }
        }
        assert!(
            sliding > 200 && sticking > 200,
            "{sliding} sliding, {sticking} sticking"
        );
    }

    /// With `Answer::Forces` every lane returns the bits of
    /// `Answer::Record` in what it writes — force, torques, new spring,
    /// overlap, normal force, k_n, m* — and zero point, normal and
    /// tangential force; with and without a cell, in the run of this CPU.
    #[test]
    fn the_forces_answer_writes_the_bits_of_the_record() {
        let mut cell = PeriodicCell::new_box(Vector3::zeros(), Vector3::repeat(0.02));
        cell.velocity_gradient[(0, 1)] = 300.0;
        let written = |lanes: &SphereLanes, lane: usize| -> Vec<u64> {
            let r = lanes.result(lane);
            let vectors = [r.force, r.torque_i, r.torque_j, lanes.spring(lane)];
            let scalars = [
                r.overlap,
                r.normal_force,
                r.normal_stiffness,
                r.mass_effective,
            ];
            let mut numbers: Vec<f64> = vectors.iter().flat_map(|v| v.iter().copied()).collect();
            numbers.extend(scalars);
            numbers.iter().map(|x| x.to_bits()).collect()
        };
        let mut tangential = 0;
        for batch in 0..40 {
            for cell in [None, Some(&cell)] {
                let (mut record, mut forces) = (loaded(batch, cell), loaded(batch, cell));
                record.run(5e-7, cell.is_some(), Answer::Record);
                forces.run(5e-7, cell.is_some(), Answer::Forces);
                for lane in 0..BATCH {
                    assert!(
                        written(&forces, lane) == written(&record, lane),
                        "lane {lane}"
                    );
                    let r = forces.result(lane);
                    assert_eq!((r.point, r.normal), (Vector3::zeros(), Vector3::zeros()));
                    assert_eq!(r.tangential_force, 0.0);
                    tangential += usize::from(record.result(lane).tangential_force > 0.0);
                }
            }
        }
        // (so that the zeros above are the lanes' omission)
        assert!(
            tangential > 40 * 2 * BATCH / 2,
            "{tangential} lanes with friction"
        );
    }
}
