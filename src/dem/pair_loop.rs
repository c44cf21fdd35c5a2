//! The pair loop of a force evaluation: geometry and contact law of every
//! candidate pair of the neighbour list, in parallel over fixed chunks of
//! the list, each pair writing only its own slots (history, warm start,
//! result, energy terms, touching flag).
//!
//! A chunk of a sphere-only system takes two passes. Pass 1 decides for
//! each pair whether the spheres overlap, `|l|² < (r_i + r_j)²`, and lists
//! the touching ones and the ones whose contact has just ended, without a
//! branch on the outcome (a listed pair touches or not about as often as a
//! coin falls, so a branch there is mispredicted half the time); in open
//! space on a CPU with AVX2 it takes four pairs at a time (`pair_sieve`).
//! Pass 2 runs the exact sphere geometry and the contact law on the
//! touching pairs, and clears the ended ones; without the energy audit it
//! runs them in SIMD lanes (`pair_lanes`), with it one contact at a time
//! (the audit keeps more of each contact), with the same bits. With ellipsoids the
//! chunk is taken a window at a time: the window's pairs that touched at
//! the last step first run the common path of the narrow phase in SIMD
//! lanes (`ellipsoid::lanes`), then every pair in list order gets its
//! geometry (from its lane, or from `cached_contact`: the rejection tests,
//! then the warm-started narrow phase) and its law.
//!
//! While a result is at hand the loop notes the first pair beyond the
//! overlap guard and the stiffest pair (by k_n / m*) of its chunk; the
//! system checks them after the gather.

use super::boundary::periodic::PeriodicCell;
use super::contact::body::{effective_mass, ContactBody};
use super::contact::hertz_mindlin::{hertz_mindlin, ContactForce, ContactKinematics};
use super::contact::law_lanes::{LaneForce, LawLanes, LAW_LANES};
use super::contact::sphere::{sphere_sphere, SphereContact};
use super::contact::{ContactEnergy, PairResult};
use super::ellipsoid::contact::WarmContact;
use super::ellipsoid::lanes::EllipsoidLanes;
use super::ellipsoid::{cached_contact, ContactFailure, ContactResult, EllipsoidPose};
use super::material::PairLaw;
use super::pair_lanes::{Answer, SphereLanes, BATCH};
#[cfg(target_arch = "x86_64")]
use super::pair_sieve;
use super::system::{GatherSummary, MAX_OVERLAP_RATIO};
use nalgebra::Vector3;
use rayon::prelude::*;

/// Pairs per parallel task in the force loop (fits the u16 slot lists).
pub const PAIR_CHUNK: usize = 2048;
const _: () = assert!(PAIR_CHUNK.is_power_of_two() && PAIR_CHUNK <= 1 << 16);

/// One contact of a batch between the two stages of pass 2.
#[derive(Clone, Copy, Debug, Default)]
struct Staged {
    /// Slot in the chunk.
    k: usize,
    /// Index into the pair laws.
    law: usize,
    geometry: PairGeometry,
    motion: PairMotion,
}

/// Where pass 2 of a sphere chunk puts each touching pair's result.
enum ResultSink<'f> {
    /// Into the pair's result slot.
    Slots,
    /// Onto the forces and torques of its two particles (the slices start
    /// at the particle given).
    Particles(&'f mut [Vector3<f64>], &'f mut [Vector3<f64>], usize),
}

impl ResultSink<'_> {
    /// Put the result `r` of pair (i, j), slot `k` of the chunk, where the
    /// sink says: into `results[k]`, or onto the two particles' sums.
    #[inline(always)]
    fn deliver(
        &mut self,
        results: &mut [PairResult],
        k: usize,
        pair: (usize, usize),
        r: &PairResult,
    ) {
        match self {
            ResultSink::Slots => results[k] = *r,
            ResultSink::Particles(force, torque, first) => {
                add_onto_particles((force, torque, *first), pair, r)
            }
        }
    }
}

/// A touching pair whose second body lies in a later block of particles
/// than its first (`DemSystem::forces_scattered`): its particles and what
/// it adds to them.
#[derive(Clone, Copy, Debug)]
pub struct CrossContact {
    pub i: u32,
    pub j: u32,
    /// Force on i (N); j gets its opposite.
    pub force: Vector3<f64>,
    /// Torques on i and on j (N m).
    pub torque_i: Vector3<f64>,
    pub torque_j: Vector3<f64>,
}

/// A narrow-phase failure: list index, particles i and j, the reason.
pub type PairFailure = (usize, usize, usize, ContactFailure);

/// What every chunk of the pair loop reads.
pub struct PairLoop<'a> {
    pub bodies: &'a [ContactBody],
    /// Poses of all particles (empty when all are spheres).
    pub poses: &'a [EllipsoidPose],
    pub pair_i: &'a [u32],
    pub pair_j: &'a [u32],
    /// Periodic image shift of each pair (empty without a cell).
    pub shifts: &'a [[i32; 3]],
    pub cell: Option<&'a PeriodicCell>,
    /// `laws[a * n_materials + b]`.
    pub laws: &'a [PairLaw],
    pub n_materials: usize,
    pub semi_axes: &'a [Vector3<f64>],
    /// See [`safe_overlap`].
    pub safe_overlap: f64,
    pub dt: f64,
    pub record_energy: bool,
}

/// The slots of one chunk of pairs (same length each).
pub struct PairSlots<'s> {
    pub history: &'s mut [Vector3<f64>],
    pub warm: &'s mut [Vector3<f64>],
    pub result: &'s mut [PairResult],
    pub energy: &'s mut [ContactEnergy],
    pub touching: &'s mut [bool],
}

impl PairLoop<'_> {
    /// The chunk of pairs starting at list index `base`, every touching
    /// pair's result written to its slot.
    pub fn chunk(
        &self,
        base: usize,
        slots: PairSlots<'_>,
        summary: &mut GatherSummary,
    ) -> Option<PairFailure> {
        if self.poses.is_empty() {
            self.sphere_chunk(base, slots, summary, ResultSink::Slots, u32::MAX);
            None
        } else {
            self.mixed_chunk(base, slots, summary, ResultSink::Slots)
        }
    }

    /// The chunk of sphere pairs starting at list index `base` of a block
    /// of particles (`block`: its first particle and the end of its range),
    /// for the pairs whose second body lies in the block too: each touching
    /// pair's force and torques added straight onto its two particles in
    /// `force`, `torque` (the block's particles, from its first), its
    /// result slot left as it was; pairs whose contact ended are cleared as
    /// in [`chunk`]. The pairs reaching beyond the block are left to
    /// [`cross_pairs`](Self::cross_pairs).
    ///
    /// Run over the block's chunks in list order, this adds to each
    /// particle the same values in the same order as the gather: the list
    /// is sorted by the first body, so a particle's pairs as second body
    /// come before those as first body. A pair that does not touch adds
    /// zero in the gather, which changes no bit of a sum that starts at +0.
    ///
    /// With ellipsoids (one pass per pair, [`chunk`]) the block must hold
    /// every particle. `Some` on a narrow-phase failure, as [`chunk`].
    ///
    /// [`chunk`]: Self::chunk
    pub fn scatter_chunk(
        &self,
        base: usize,
        slots: PairSlots<'_>,
        (force, torque): (&mut [Vector3<f64>], &mut [Vector3<f64>]),
        block: std::ops::Range<usize>,
        summary: &mut GatherSummary,
    ) -> Option<PairFailure> {
        debug_assert!(!self.record_energy);
        let sink = ResultSink::Particles(force, torque, block.start);
        if self.poses.is_empty() {
            self.sphere_chunk(base, slots, summary, sink, block.end as u32);
            None
        } else {
            debug_assert!(block.start == 0 && block.end == self.bodies.len());
            self.mixed_chunk(base, slots, summary, sink)
        }
    }

    /// The pairs `cross` (list indices, ascending) of the block of pairs
    /// starting at list index `base` (its slots `slots`), whose second body
    /// lies beyond the block, one at a time with the scalar law (the bits
    /// of the lanes, `tests/dem_gather.rs`): a touching pair's result goes
    /// to its slot and to `out` (in list order), an ended contact is
    /// cleared.
    pub fn cross_pairs(
        &self,
        base: usize,
        cross: &[u32],
        slots: &mut PairSlots<'_>,
        summary: &mut GatherSummary,
        out: &mut Vec<CrossContact>,
    ) {
        for &at in cross {
            let at = at as usize;
            let k = at - base;
            let (a, b) = self.pair_bodies(at);
            let (branch, _) = self.branch(at, a, b);
            let reach = a.radius + b.radius;
            if branch.norm_squared() >= reach * reach {
                if slots.touching[k] {
                    slots.clear(k);
                }
                continue;
            }
            let geometry = sphere_pair(a, b, branch).expect("the spheres overlap");
            let pair = (self.pair_i[at] as usize, self.pair_j[at] as usize);
            let sinks = (&mut *slots, &mut ResultSink::Slots);
            self.contact(base, k, pair, &geometry, branch, sinks, summary);
            let r = &slots.result[k];
            out.push(CrossContact {
                i: self.pair_i[at],
                j: self.pair_j[at],
                force: r.force,
                torque_i: r.torque_i,
                torque_j: r.torque_j,
            });
        }
    }

    /// Two passes over a chunk of sphere pairs (module doc), those whose
    /// second body is below `end` (all, for [`ResultSink::Slots`]).
    fn sphere_chunk(
        &self,
        base: usize,
        mut slots: PairSlots<'_>,
        summary: &mut GatherSummary,
        sink: ResultSink<'_>,
        end: u32,
    ) {
        let mut touching_slots = [0u16; PAIR_CHUNK];
        let mut ended_slots = [0u16; PAIR_CHUNK];
        let lists = (&mut touching_slots, &mut ended_slots);
        let (touching, ended) = match self.cell {
            Some(_) => self.pass_one::<true>(base, slots.touching, end, lists),
            None => self.pass_one::<false>(base, slots.touching, end, lists),
        };
        for &k in &ended_slots[..ended] {
            let k = k as usize;
            slots.clear(k);
        }
        let touching = &touching_slots[..touching];
        match sink {
            ResultSink::Slots if self.record_energy => {
                self.staged_contacts(base, touching, &mut slots, summary)
            }
            ResultSink::Slots => {
                let answer = Answer::Record;
                self.contacts_in_lanes(
                    base,
                    touching,
                    (&mut slots, summary),
                    answer,
                    |k, r, result| {
                        result[k] = *r;
                    },
                )
            }
            ResultSink::Particles(force, torque, first) => {
                // (the chunk's pair indices and the two sums of one length,
                // said once: one bounds check per slot and per particle
                // instead of one per array)
                let len = slots.history.len();
                let pair_i = &self.pair_i[base..base + len];
                let pair_j = &self.pair_j[base..base + len];
                assert_eq!(force.len(), torque.len());
                // (the forces and torques are all the sums read)
                let answer = Answer::Forces;
                self.contacts_in_lanes(base, touching, (&mut slots, summary), answer, |k, r, _| {
                    let pair = (pair_i[k] as usize, pair_j[k] as usize);
                    add_onto_particles((force, torque, first), pair, r);
                })
            }
        }
    }

    /// Pass 1 of a sphere chunk at `base` (module doc): the slots of the
    /// pairs that touch (second body below `end`) into `touching_slots`,
    /// those whose contact has just ended (`was_touching`) into
    /// `ended_slots`, in list order; returns how many of each. `PERIODIC`:
    /// the branch vectors run through the periodic images (a loop for
    /// each case, so that neither tests for the cell per pair).
    #[inline(always)]
    fn pass_one<const PERIODIC: bool>(
        &self,
        base: usize,
        was_touching: &[bool],
        end: u32,
        (touching_slots, ended_slots): (&mut [u16; PAIR_CHUNK], &mut [u16; PAIR_CHUNK]),
    ) -> (usize, usize) {
        let len = was_touching.len();
        // (what makes the masked indices below the plain ones)
        assert!(len <= PAIR_CHUNK, "a chunk of {len} pairs");
        let (pair_i, pair_j) = (
            &self.pair_i[base..base + len],
            &self.pair_j[base..base + len],
        );
        // In open space on a CPU with AVX2, four pairs at a time up to the
        // last few (`pair_sieve`), with the same outcome for every pair.
        #[cfg(target_arch = "x86_64")]
        let (mut touching, mut ended, start) = if !PERIODIC && crate::dem::lanes::has_avx2() {
            let pairs = (pair_i, pair_j, was_touching);
            let lists = (&mut *touching_slots, &mut *ended_slots);
            // SAFETY: the CPU has AVX2, checked on the line above.
            unsafe { pair_sieve::sieve_avx2(self.bodies, pairs, end, lists) }
        } else {
            (0, 0, 0)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let (mut touching, mut ended, start) = (0, 0, 0);
        for (k, ((&i, &j), &was_touching)) in pair_i
            .iter()
            .zip(pair_j)
            .zip(was_touching)
            .enumerate()
            .skip(start)
        {
            let (a, b) = (&self.bodies[i as usize], &self.bodies[j as usize]);
            let branch = if PERIODIC {
                branch_vector_to_image(self.cell, self.shifts, base + k, a, b).0
            } else {
                b.position - a.position
            };
            let reach = a.radius + b.radius;
            let inside = j < end;
            let touches = (branch.norm_squared() < reach * reach) & inside;
            // (a count is at most k here, below len ≤ PAIR_CHUNK, a power of
            // two: the mask only spares the bounds check)
            touching_slots[touching & (PAIR_CHUNK - 1)] = k as u16;
            touching += touches as usize;
            ended_slots[ended & (PAIR_CHUNK - 1)] = k as u16;
            ended += (was_touching & !touches & inside) as usize;
        }
        (touching, ended)
    }

    /// Pass 2 in SIMD lanes ([`SphereLanes`]): the touching pairs in
    /// `touching` (slots of the chunk at `base`), a batch at a time, each
    /// result handed to `deliver(slot, result, result slots)`, which
    /// reads what `answer` says of it.
    fn contacts_in_lanes(
        &self,
        base: usize,
        touching: &[u16],
        (slots, summary): (&mut PairSlots<'_>, &mut GatherSummary),
        answer: Answer,
        mut deliver: impl FnMut(usize, &PairResult, &mut [PairResult]),
    ) {
        let mut lanes = SphereLanes::default();
        // (one material: every lane holds its law from the start)
        let uniform_law = self.laws.len() == 1;
        if uniform_law {
            (0..BATCH).for_each(|lane| lanes.set_law(lane, &self.laws[0]));
        }
        // (the chunk's pair indices, as the transposed load reads them)
        #[cfg(target_arch = "x86_64")]
        let len = slots.history.len();
        #[cfg(target_arch = "x86_64")]
        let pairs = (
            &self.pair_i[base..base + len],
            &self.pair_j[base..base + len],
        );
        #[cfg(target_arch = "x86_64")]
        let transposed = self.cell.is_none() && crate::dem::lanes::has_avx2() && {
            // SAFETY: the CPU has AVX2 (checked just before).
            let fit = unsafe {
                super::pair_lanes::indices_fit_avx2(self.bodies.len(), pairs, touching, len)
            };
            assert!(fit, "a pair names a body or slot out of range");
            fit
        };
        #[cfg(not(target_arch = "x86_64"))]
        let transposed = false;
        for batch in touching.chunks(BATCH) {
            if transposed {
                // SAFETY: the CPU has AVX2 and the indices fit (`transposed`).
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    lanes.load_open_avx2(self.bodies, pairs, batch, slots.history)
                };
            } else {
                for (lane, &k) in batch.iter().enumerate() {
                    let k = k as usize;
                    let (a, b) = self.pair_bodies(base + k);
                    let (branch, _) = self.branch(base + k, a, b);
                    lanes.load(lane, (a, b), branch, self.cell, slots.history[k]);
                }
            }
            if !uniform_law {
                for (lane, &k) in batch.iter().enumerate() {
                    let (a, b) = self.pair_bodies(base + k as usize);
                    lanes.set_law(lane, &self.laws[self.law_index(a, b)]);
                }
            }
            lanes.run(self.dt, self.cell.is_some(), answer);
            // (said once: a slot below the springs' length is one of every
            // slot array, a lane one of the batch)
            assert_eq!(slots.touching.len(), slots.history.len());
            let batch = &batch[..batch.len().min(BATCH)];
            for (lane, &k) in batch.iter().enumerate() {
                let k = k as usize;
                slots.history[k] = lanes.spring(lane);
                let r = lanes.result(lane);
                deliver(k, &r, slots.result);
                self.noted(base, k, &r, slots.touching, summary);
            }
        }
    }

    /// Pass 2 with the energy audit on, in two stages per batch: geometry
    /// and kinematics of every contact of the batch, then the law on each,
    /// its energy terms kept. Each stage is a short loop of independent
    /// iterations, so the core overlaps the long dependency chains (square
    /// roots, divisions) of several contacts.
    fn staged_contacts(
        &self,
        base: usize,
        touching: &[u16],
        slots: &mut PairSlots<'_>,
        summary: &mut GatherSummary,
    ) {
        let mut staged = [Staged::default(); BATCH];
        for batch in touching.chunks(BATCH) {
            for (&k, stage) in batch.iter().zip(staged.iter_mut()) {
                let k = k as usize;
                let (a, b) = self.pair_bodies(base + k);
                let (branch, _) = self.branch(base + k, a, b);
                let geometry =
                    sphere_pair(a, b, branch).expect("pass 1 found the spheres overlapping");
                let motion = pair_kinematics(a, b, &geometry, branch, self.cell);
                let law = self.law_index(a, b);
                *stage = Staged {
                    k,
                    law,
                    geometry,
                    motion,
                };
            }
            for stage in &staged[..batch.len()] {
                let k = stage.k;
                let f = pair_result(
                    &stage.geometry,
                    &stage.motion,
                    &self.laws[stage.law],
                    &mut slots.history[k],
                    &mut slots.result[k],
                    self.dt,
                );
                self.noted(base, k, &slots.result[k], slots.touching, summary);
                slots.energy[k] = f.energy();
            }
        }
    }

    /// One pass over a chunk with ellipsoids (and spheres among them), a
    /// window of pairs at a time: the window's pairs with an ellipsoid that
    /// touched at the last step, a batch of [`LANES`](super::ellipsoid::lanes::LANES), first take the
    /// common path of the narrow phase in SIMD lanes ([`EllipsoidLanes`]);
    /// then every pair of the window in list order gets its geometry —
    /// from its lane where the path applied, else from the scalar narrow
    /// phase — and its contact law.
    fn mixed_chunk(
        &self,
        base: usize,
        mut slots: PairSlots<'_>,
        summary: &mut GatherSummary,
        mut sink: ResultSink<'_>,
    ) -> Option<PairFailure> {
        let len = slots.history.len();
        let mut lanes = EllipsoidLanes::default();
        let mut lane_of = [NO_LANE; WINDOW];
        // Without the audit the contact law runs in lanes too, a batch at a
        // time, each contact delivered in list order when its batch is done
        // (`QueuedPair`).
        let mut laws = (LawLanes::default(), [QueuedPair::default(); LAW_LANES]);
        let mut start = 0;
        while start < len {
            lanes.clear();
            let mut stop = start;
            while stop < len && stop - start < WINDOW && !lanes.is_full() {
                let k = stop;
                stop += 1;
                lane_of[k - start] = NO_LANE;
                let (i, j) = self.pair(base + k);
                let (a, b) = (&self.bodies[i], &self.bodies[j]);
                if slots.touching[k] && !(a.sphere && b.sphere) {
                    let (_, offset) = self.branch(base + k, a, b);
                    let center_j = self.image_center(j, &offset);
                    let warm = &slots.warm[k];
                    let lane = lanes.load(&self.poses[i], &self.poses[j], &center_j, warm);
                    lane_of[k - start] = lane as u8;
                }
            }
            lanes.run();
            for k in start..stop {
                let (i, j) = self.pair(base + k);
                let (a, b) = (&self.bodies[i], &self.bodies[j]);
                let (branch, offset) = self.branch(base + k, a, b);
                let lane = lane_of[k - start];
                let warm = (lane != NO_LANE).then(|| lanes.result(lane as usize));
                let geometry = match warm {
                    Some(c) if c.taken => {
                        slots.warm[k] = c.normal;
                        let center_j = self.image_center(j, &offset);
                        Some(warm_geometry(&self.poses[i].center, &center_j, &c))
                    }
                    _ if a.sphere && b.sphere => sphere_pair(a, b, branch),
                    _ => {
                        // j's pose at its periodic image (a copy only then).
                        let shifted;
                        let pose_j = if offset == Vector3::zeros() {
                            &self.poses[j]
                        } else {
                            shifted = EllipsoidPose {
                                center: self.poses[j].center + offset,
                                ..self.poses[j]
                            };
                            &shifted
                        };
                        let touching = slots.touching[k];
                        match ellipsoid_pair(&self.poses[i], pose_j, &mut slots.warm[k], touching) {
                            Ok(g) => g,
                            Err(reason) => return Some((base + k, i, j, reason)),
                        }
                    }
                };
                match geometry {
                    Some(g) if !self.record_energy => {
                        let (lanes, queued) = &mut laws;
                        let motion = pair_kinematics(a, b, &g, branch, self.cell);
                        let pair = QueuedPair::new(k, (i, j), g, &motion);
                        let kinematics = pair.kinematics(&motion);
                        let law = &self.laws[self.law_index(a, b)];
                        queued[lanes.load(&kinematics, law, &slots.history[k])] = pair;
                        if lanes.is_full() {
                            let sinks = (&mut slots, &mut sink);
                            self.laws_in_lanes(base, &mut laws, sinks, summary);
                        }
                    }
                    Some(g) => {
                        let sinks = (&mut slots, &mut sink);
                        self.contact(base, k, (i, j), &g, branch, sinks, summary);
                    }
                    None if slots.touching[k] => {
                        slots.clear(k);
                    }
                    None => {}
                }
            }
            start = stop;
        }
        self.laws_in_lanes(base, &mut laws, (&mut slots, &mut sink), summary);
        None
    }

    /// The law on the contacts queued in `lanes` (chunk at `base`), then
    /// each contact's spring, result and note in queue order (list order),
    /// as [`contact`](Self::contact) gives them (a lane is the scalar law
    /// bit for bit, `contact::law_lanes`).
    fn laws_in_lanes(
        &self,
        base: usize,
        (lanes, queued): &mut (LawLanes, [QueuedPair; LAW_LANES]),
        (slots, sink): (&mut PairSlots<'_>, &mut ResultSink<'_>),
        summary: &mut GatherSummary,
    ) {
        if lanes.is_empty() {
            return;
        }
        lanes.run(self.dt);
        for (lane, pair) in queued.iter().enumerate().take(lanes.len()) {
            let f = lanes.result(lane);
            slots.history[pair.k] = f.spring;
            let r = pair.result(&f);
            sink.deliver(slots.result, pair.k, (pair.i, pair.j), &r);
            self.noted(base, pair.k, &r, slots.touching, summary);
        }
        lanes.clear();
    }

    /// Particles i and j of list pair `k`.
    #[inline(always)]
    fn pair(&self, k: usize) -> (usize, usize) {
        (self.pair_i[k] as usize, self.pair_j[k] as usize)
    }

    /// The centre of j's pose at its periodic image `offset` (the pose's
    /// centre itself without one, as the shifted pose of the scalar path).
    #[inline(always)]
    fn image_center(&self, j: usize, offset: &Vector3<f64>) -> Vector3<f64> {
        if *offset == Vector3::zeros() {
            self.poses[j].center
        } else {
            self.poses[j].center + offset
        }
    }

    /// The two bodies of list pair `k`.
    #[inline(always)]
    fn pair_bodies(&self, k: usize) -> (&ContactBody, &ContactBody) {
        (
            &self.bodies[self.pair_i[k] as usize],
            &self.bodies[self.pair_j[k] as usize],
        )
    }

    /// Index into `laws` of the pair of bodies `a`, `b`.
    #[inline(always)]
    fn law_index(&self, a: &ContactBody, b: &ContactBody) -> usize {
        a.material as usize * self.n_materials + b.material as usize
    }

    /// The branch vector of list pair `k` and the periodic image offset of
    /// j ([`branch_vector_to_image`]).
    #[inline(always)]
    fn branch(&self, k: usize, a: &ContactBody, b: &ContactBody) -> (Vector3<f64>, Vector3<f64>) {
        branch_vector_to_image(self.cell, self.shifts, k, a, b)
    }

    /// The law on the touching pair in slot `k` (particles `i`, `j`), its
    /// result noted in `summary`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn contact(
        &self,
        base: usize,
        k: usize,
        (i, j): (usize, usize),
        g: &PairGeometry,
        branch: Vector3<f64>,
        (slots, sink): (&mut PairSlots<'_>, &mut ResultSink<'_>),
        summary: &mut GatherSummary,
    ) {
        let (a, b) = (&self.bodies[i], &self.bodies[j]);
        let motion = pair_kinematics(a, b, g, branch, self.cell);
        // The slot's old overlap is the law's previous one, which only the
        // energy audit's friction work reads: a step that adds its contacts
        // straight onto the particles has no audit (`scatter_chunk`) and
        // leaves the 160-byte slot unread, as the sphere lanes do.
        let mut r = match sink {
            ResultSink::Slots => slots.result[k],
            ResultSink::Particles(..) => PairResult::default(),
        };
        let law = &self.laws[self.law_index(a, b)];
        let f = pair_result(g, &motion, law, &mut slots.history[k], &mut r, self.dt);
        sink.deliver(slots.result, k, (i, j), &r);
        self.noted(base, k, &r, slots.touching, summary);
        if self.record_energy {
            slots.energy[k] = f.energy();
        }
    }

    /// After the law on slot `k` of the chunk at `base`: note its result
    /// `r` in `summary`, set the touching flag.
    #[inline(always)]
    fn noted(
        &self,
        base: usize,
        k: usize,
        r: &PairResult,
        touching: &mut [bool],
        summary: &mut GatherSummary,
    ) {
        if r.overlap > self.safe_overlap && summary.excessive_pair.is_none() {
            let (i, j) = (
                self.pair_i[base + k] as usize,
                self.pair_j[base + k] as usize,
            );
            let smaller = self.semi_axes[i].min().min(self.semi_axes[j].min());
            if r.overlap > MAX_OVERLAP_RATIO * smaller {
                summary.excessive_pair = Some((base + k, r.overlap));
            }
        }
        summary.note_pair(r, base + k);
        touching[k] = true;
    }
}

/// Contact geometry of one pair, whatever the shapes.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PairGeometry {
    pub overlap: f64,
    /// Unit normal from i to j.
    pub normal: Vector3<f64>,
    /// Middle of the overlap (m).
    pub point: Vector3<f64>,
    /// Torque arms from the centroids of i and j to `point` (m).
    pub arm_i: Vector3<f64>,
    pub arm_j: Vector3<f64>,
    /// Hertz R* (m).
    pub radius_effective: f64,
}

/// The sphere fast path: the contact of `a` and `b` if they overlap
/// ([`sphere_geometry`]); `branch = x_j − x_i` (through the periodic image
/// of j when there is one).
#[inline]
fn sphere_pair(a: &ContactBody, b: &ContactBody, branch: Vector3<f64>) -> Option<PairGeometry> {
    let (ri, rj) = (a.radius, b.radius);
    let contact = sphere_sphere(branch, ri, rj)?;
    Some(sphere_geometry(a.position, ri, rj, &contact))
}

/// The pair geometry of touching spheres i (centre `position_i`, radius
/// `ri`) and j (`rj`): normal i → j, point at the middle of the overlap
/// `x_i + n (r_i − δ/2)`, arms `n (r_i − δ/2)` and `−n (r_j − δ/2)`,
/// `R* = r_i r_j / (r_i + r_j)`.
#[inline(always)]
pub(super) fn sphere_geometry(
    position_i: Vector3<f64>,
    ri: f64,
    rj: f64,
    contact: &SphereContact,
) -> PairGeometry {
    let arm_i = contact.normal * (ri - 0.5 * contact.overlap);
    PairGeometry {
        overlap: contact.overlap,
        normal: contact.normal,
        point: position_i + arm_i,
        arm_i,
        arm_j: -contact.normal * (rj - 0.5 * contact.overlap),
        radius_effective: ri * rj / (ri + rj),
    }
}

/// The branch vector x_j − x_i of pair `k` and j's periodic image offset
/// `h n` (zero without a cell), through which the branch runs (m).
#[inline(always)]
fn branch_vector_to_image(
    cell: Option<&PeriodicCell>,
    shifts: &[[i32; 3]],
    k: usize,
    a: &ContactBody,
    b: &ContactBody,
) -> (Vector3<f64>, Vector3<f64>) {
    match cell {
        Some(c) => {
            let offset = c.image_offset(&shifts[k]);
            (b.position + offset - a.position, offset)
        }
        None => (b.position - a.position, Vector3::zeros()),
    }
}

/// How the two bodies of a touching pair move at the contact.
#[derive(Clone, Copy, Debug, Default)]
struct PairMotion {
    /// Velocity of j's material point at the contact minus i's (m/s); with
    /// a periodic cell the velocities are the fluctuating ones and the
    /// affine `L l` is added.
    relative_velocity: Vector3<f64>,
    /// Effective mass m* (kg).
    mass_effective: f64,
}

/// A touching pair of the mixed loop waiting in the law's lanes: its slot
/// `k` in the chunk, its particles and geometry, its m* (what its result
/// records besides the law's answer).
#[derive(Clone, Copy, Debug, Default)]
struct QueuedPair {
    k: usize,
    i: usize,
    j: usize,
    geometry: PairGeometry,
    mass_effective: f64,
}

impl QueuedPair {
    #[inline(always)]
    fn new(k: usize, (i, j): (usize, usize), geometry: PairGeometry, motion: &PairMotion) -> Self {
        QueuedPair {
            k,
            i,
            j,
            geometry,
            mass_effective: motion.mass_effective,
        }
    }

    /// The law's kinematics of the pair moving as `motion`. The previous
    /// overlap, which only the audit's friction work reads, is not needed:
    /// the audit takes the scalar law.
    #[inline(always)]
    fn kinematics(&self, motion: &PairMotion) -> ContactKinematics {
        law_kinematics(&self.geometry, motion, 0.0)
    }

    /// Its result for the law's answer `f` (that of `pair_result`).
    #[inline(always)]
    fn result(&self, f: &LaneForce) -> PairResult {
        pair_record(&self.geometry, f, self.mass_effective)
    }
}

/// The motion of the touching pair `a`, `b` at the contact point of `g`.
#[inline(always)]
fn pair_kinematics(
    a: &ContactBody,
    b: &ContactBody,
    g: &PairGeometry,
    branch: Vector3<f64>,
    cell: Option<&PeriodicCell>,
) -> PairMotion {
    let velocity_i = a.velocity + a.angular_velocity.cross(&g.arm_i);
    let velocity_j = b.velocity + b.angular_velocity.cross(&g.arm_j);
    let relative_velocity = match cell {
        Some(c) => velocity_j - velocity_i + c.velocity_gradient * branch,
        None => velocity_j - velocity_i,
    };
    PairMotion {
        relative_velocity,
        mass_effective: effective_mass(a, b),
    }
}

/// The law on a touching pair: advances the tangential `spring` and
/// overwrites `result` (whose overlap is the previous step's on entry,
/// which the law's energy terms need).
#[inline(always)]
fn pair_result(
    g: &PairGeometry,
    motion: &PairMotion,
    law: &PairLaw,
    spring: &mut Vector3<f64>,
    result: &mut PairResult,
    dt: f64,
) -> ContactForce {
    let kinematics = law_kinematics(g, motion, result.overlap);
    let f = hertz_mindlin(&kinematics, law, spring, dt);
    *result = pair_record(g, &LaneForce::of(&f, *spring), motion.mass_effective);
    f
}

/// The contact law's kinematics of a pair of geometry `g` moving as
/// `motion`, with the previous overlap `previous_overlap` (m; read only by
/// the energy audit's friction work).
#[inline(always)]
fn law_kinematics(
    g: &PairGeometry,
    motion: &PairMotion,
    previous_overlap: f64,
) -> ContactKinematics {
    ContactKinematics {
        overlap: g.overlap,
        normal: g.normal,
        relative_velocity: motion.relative_velocity,
        radius_effective: g.radius_effective,
        mass_effective: motion.mass_effective,
        previous_overlap,
    }
}

/// The result record of a pair of geometry `g` and effective mass
/// `mass_effective` (kg) for the law's answer `f`: the force on i, the
/// torques about both centroids.
#[inline(always)]
fn pair_record(g: &PairGeometry, f: &LaneForce, mass_effective: f64) -> PairResult {
    PairResult {
        force: f.force,
        torque_i: g.arm_i.cross(&f.force),
        torque_j: g.arm_j.cross(&(-f.force)),
        overlap: g.overlap,
        normal_force: f.normal_force,
        tangential_force: f.tangential_force,
        normal_stiffness: f.normal_stiffness,
        mass_effective,
        point: g.point,
        normal: g.normal,
    }
}

/// Add the result `r` of pair (i, j) onto the forces and torques of its
/// particles: `+f` and `τ_i` on i, `−f` and `τ_j` on j (`force`, `torque`
/// start at particle `first`).
#[inline(always)]
fn add_onto_particles(
    (force, torque, first): (&mut [Vector3<f64>], &mut [Vector3<f64>], usize),
    (i, j): (usize, usize),
    r: &PairResult,
) {
    let (i, j) = (i - first, j - first);
    force[i] += r.force;
    torque[i] += r.torque_i;
    force[j] -= r.force;
    torque[j] += r.torque_j;
}

impl<'s> PairSlots<'s> {
    /// The slots before `mid` and those from it on.
    pub fn split_at(self, mid: usize) -> (PairSlots<'s>, PairSlots<'s>) {
        let (history, history_b) = self.history.split_at_mut(mid);
        let (warm, warm_b) = self.warm.split_at_mut(mid);
        let (result, result_b) = self.result.split_at_mut(mid);
        let (energy, energy_b) = self.energy.split_at_mut(mid);
        let (touching, touching_b) = self.touching.split_at_mut(mid);
        (
            PairSlots {
                history,
                warm,
                result,
                energy,
                touching,
            },
            PairSlots {
                history: history_b,
                warm: warm_b,
                result: result_b,
                energy: energy_b,
                touching: touching_b,
            },
        )
    }

    /// The slots `range` (a shorter borrow).
    pub fn part(&mut self, range: std::ops::Range<usize>) -> PairSlots<'_> {
        PairSlots {
            history: &mut self.history[range.clone()],
            warm: &mut self.warm[range.clone()],
            result: &mut self.result[range.clone()],
            energy: &mut self.energy[range.clone()],
            touching: &mut self.touching[range],
        }
    }

    /// Forget the contact of the pair in slot `k`, which has come apart:
    /// history and result back to zero (the gather relies on the zero
    /// result), not touching. The warm slot belongs to the narrow phase,
    /// which keeps a separating axis there ([`cached_contact`]).
    #[inline]
    fn clear(&mut self, k: usize) {
        self.history[k] = Vector3::zeros();
        self.result[k] = PairResult::default();
        self.touching[k] = false;
    }
}

/// No overlap below this can trip the overlap guard: the guard's fraction
/// of the smallest semi-axis of all particles (m), so the common case costs
/// one compare per contact. (The minimum does not depend on the order in
/// which it is taken, so the parallel reduction gives the same number for
/// any thread count.)
pub(super) fn safe_overlap(semi_axes: &[Vector3<f64>]) -> f64 {
    MAX_OVERLAP_RATIO
        * semi_axes
            .par_iter()
            .with_min_len(4096)
            .map(|a| a.min())
            .reduce(|| f64::INFINITY, f64::min)
}

/// No lane of [`EllipsoidLanes`] (the pair takes the scalar path).
const NO_LANE: u8 = u8::MAX;
/// Most pairs in a window of the ellipsoid pair loop (`mixed_chunk`).
const WINDOW: usize = 256;

/// The pair geometry of a contact found by the common path of the narrow
/// phase ([`WarmContact`]), with centres `center_i`, `center_j` (j at its
/// periodic image): what [`ellipsoid_pair`] makes of the scalar contact —
/// support points `x + offset`, the point between them, the arms from the
/// centres.
#[inline(always)]
fn warm_geometry(
    center_i: &Vector3<f64>,
    center_j: &Vector3<f64>,
    c: &WarmContact,
) -> PairGeometry {
    let point_a = center_i + c.offset_a;
    let point_b = center_j + c.offset_b;
    let point = 0.5 * (point_a + point_b);
    PairGeometry {
        overlap: c.overlap,
        normal: c.normal,
        point,
        arm_i: point - center_i,
        arm_j: point - center_j,
        radius_effective: c.radius_effective,
    }
}

/// A pair with an ellipsoid: the narrow phase with the pair's cached warm
/// start or separating axis `cache` ([`cached_contact`]; `touching`: the
/// pair touched at the last step). `Err` carries the failure reason.
#[inline]
fn ellipsoid_pair(
    a: &EllipsoidPose,
    b: &EllipsoidPose,
    cache: &mut Vector3<f64>,
    touching: bool,
) -> std::result::Result<Option<PairGeometry>, ContactFailure> {
    // a.center, b.center are the particles' centroids at this force instant.
    match cached_contact(a, b, cache, touching) {
        ContactResult::Separated => Ok(None),
        ContactResult::Touching(c) => Ok(Some(PairGeometry {
            overlap: c.overlap,
            normal: c.normal,
            point: c.point,
            arm_i: c.point - a.center,
            arm_j: c.point - b.center,
            radius_effective: c.radius_effective,
        })),
        ContactResult::Failed(reason) => Err(reason),
    }
}

#[cfg(test)]
mod ellipsoid_lane_tests {
    use super::*;
    use crate::dem::ellipsoid::{ellipsoid_contact, Ellipsoid};
    use nalgebra::UnitQuaternion;

    /// Weyl sequence in [0, 1): deterministic, no dependency.
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    fn bits(g: &PairGeometry) -> Vec<u64> {
        let vectors = [g.normal, g.point, g.arm_i, g.arm_j];
        let scalars = [g.overlap, g.radius_effective];
        vectors
            .iter()
            .flat_map(|v| [v.x, v.y, v.z])
            .chain(scalars)
            .map(f64::to_bits)
            .collect()
    }

    /// Pair `k`: ellipsoids of aspect up to 1 : 0.5 : 0.3 at random
    /// orientations, B placed along a random direction at its contact
    /// distance less an overlap of 1e-7–1e-4 of the size; the normal of
    /// that contact, and the pose of B one "step" later (turned by `turn`
    /// rad, moved by `shift` m), whose contact the warm start must find.
    fn moved_pair(k: usize, turn: f64, shift: f64) -> (EllipsoidPose, EllipsoidPose, Vector3<f64>) {
        let u = |m: usize| uniform(k * 17 + m);
        let axes = |m: usize| {
            let a = 1e-3 * (1.0 + u(m));
            Ellipsoid::new(a, a * (0.5 + 0.5 * u(m + 1)), a * (0.3 + 0.2 * u(m + 2))).unwrap()
        };
        let angles = |m: usize| {
            UnitQuaternion::from_euler_angles(6.0 * u(m), 6.0 * u(m + 1), 6.0 * u(m + 2))
        };
        let a = EllipsoidPose::new(axes(1), Vector3::new(u(4), u(5), u(6)) * 1e-2, angles(7));
        let direction = Vector3::new(u(10) - 0.5, u(11) - 0.5, u(12) - 0.5).normalize();
        let place = |distance: f64| {
            EllipsoidPose::new(axes(13), a.center + direction * distance, angles(16))
        };
        // the distance at which B just touches A along `direction`
        let (mut touching, mut apart) = (0.0, 1e-2);
        for _ in 0..80 {
            let middle = 0.5 * (touching + apart);
            match ellipsoid_contact(&a, &place(middle), None) {
                ContactResult::Touching(_) => touching = middle,
                _ => apart = middle,
            }
        }
        let overlap = 1e-3 * 10f64.powf(-4.0 + 3.0 * u(19));
        let b = place(touching - overlap);
        let ContactResult::Touching(c) = ellipsoid_contact(&a, &b, None) else {
            panic!("pair {k} does not touch");
        };
        let axis = Vector3::new(u(20) - 0.5, u(21) - 0.5, u(22) - 0.5).normalize();
        let moved = EllipsoidPose::new(
            b.shape,
            b.center + axis * shift,
            UnitQuaternion::from_scaled_axis(axis * turn) * b.orientation,
        );
        (a, moved, c.normal)
    }

    /// Every lane whose common path applies gives the scalar narrow
    /// phase's geometry and new warm start bit for bit, and the AVX2 build
    /// of the lanes the baseline build's: over pairs moved by a DEM step
    /// (the path applies to nearly all), turned too far for one Newton
    /// step, pulled apart, and with an unusable warm start (zero, reversed:
    /// the path must not apply to those).
    #[test]
    fn lanes_give_the_scalar_narrow_phase_bits() {
        let (mut taken, mut declined) = (0, 0);
        for batch in 0..12 {
            let mut lanes = EllipsoidLanes::default();
            let mut avx2 = EllipsoidLanes::default();
            let mut pairs = Vec::new();
            while !lanes.is_full() {
                let k = batch * 64 + pairs.len() + 1;
                let kind = k % 8;
                let (turn, shift) = match kind {
                    6 => (0.05, 0.0),
                    _ => (1e-7, 1e-10),
                };
                let (a, mut b, normal) = moved_pair(k, turn, shift);
                if kind == 7 {
                    b.center += normal * 1e-4;
                }
                let warm = match kind {
                    5 if k % 16 == 5 => Vector3::zeros(),
                    5 => -normal,
                    _ => normal,
                };
                lanes.load(&a, &b, &b.center, &warm);
                avx2.load(&a, &b, &b.center, &warm);
                pairs.push((a, b, warm, kind));
            }
            lanes.run_portable();
            #[cfg(target_arch = "x86_64")]
            if crate::dem::lanes::has_avx2() {
                // SAFETY: AVX2 is present, checked above.
                unsafe { avx2.run_avx2() };
                for (lane, (a, b, ..)) in pairs.iter().enumerate() {
                    let (x, y) = (lanes.result(lane), avx2.result(lane));
                    assert_eq!(x.taken, y.taken, "batch {batch}, lane {lane}");
                    if x.taken {
                        let geometry = |c| bits(&warm_geometry(&a.center, &b.center, c));
                        assert!(
                            geometry(&x) == geometry(&y),
                            "batch {batch}, lane {lane}: AVX2 differs"
                        );
                    }
                }
            }
            for (lane, (a, b, warm, kind)) in pairs.iter().enumerate() {
                let lane_result = lanes.result(lane);
                let mut cache = *warm;
                let scalar = ellipsoid_pair(a, b, &mut cache, true).expect("resolved");
                if !lane_result.taken {
                    declined += 1;
                    continue;
                }
                assert!(
                    *kind < 5,
                    "batch {batch}, lane {lane}: the path took kind {kind}"
                );
                taken += 1;
                let scalar = scalar.expect("the scalar path finds the contact too");
                let geometry = warm_geometry(&a.center, &b.center, &lane_result);
                assert!(
                    bits(&geometry) == bits(&scalar),
                    "batch {batch}, lane {lane}"
                );
                assert_eq!(lane_result.normal, cache, "the new warm start");
            }
        }
        // every ordinary step (kinds 0-4, 5 in 8) takes the path: a turn of
        // 1e-7 rad moves the normal by less than the step tolerance 1e-6
        assert_eq!(taken, 12 * 32 * 5 / 8, "lanes that took the path");
        assert_eq!(declined, 12 * 32 * 3 / 8, "lanes that declined");
    }
}
