//! The force evaluation after the neighbour list: the pair loop
//! (`pair_loop`), the particle–wall loop and the gather of every contact
//! onto its particles, in two schedules with the same bits.
//!
//! Each particle sums its own contacts in list order — the pairs where it
//! is the second body, then those where it is the first, then its walls —
//! the same additions in the same order as a serial scatter over the list,
//! so the forces do not depend on the thread count. The wall resultants
//! are summed per chunk of [`GATHER_CHUNK`] particles and then over the
//! chunks in order (fixed chunks: the same sums for any thread count).
//!
//! * **In parallel** (more than one thread): the pair loop over all pairs,
//!   the walls, then the gather over all particles.
//! * **In one pass** (one thread): the walls first (they do not depend on
//!   the pairs), then the pair loop a chunk at a time, and after each chunk
//!   the gather of every particle whose pairs are all done. The list is
//!   sorted by the first particle, so once the pairs of particle m as first
//!   body are done, those where it is the second body (earlier in the
//!   list) are done too; the gather then reads the results the pair loop
//!   has just written while they are still in cache, instead of streaming
//!   every result through memory twice. The sums are the parallel ones bit
//!   for bit: the same values added in the same order, only earlier
//!   (`tests/dem_gather.rs` compares one and two threads).

use super::kick_along::{KickAlong, Kicked};
use super::{add_wall_contact, DemSystem, GatherScratch, GatherSummary, WallSums, GATHER_CHUNK};
use crate::dem::boundary::wall::walls_in;
use crate::dem::broadphase::NeighbourList;
use crate::dem::contact::{ContactEnergy, PairContacts, PairResult};
use crate::dem::pair_loop::{
    safe_overlap, CrossContact, PairFailure, PairLoop, PairSlots, PAIR_CHUNK,
};
use crate::error::{FexdemError, Result};
use nalgebra::Vector3;
use rayon::prelude::*;

/// The fewest pairs a block of the scattered pair loop holds: below, the
/// fixed cost of a parallel phase outweighs its gain (measured: 1,000
/// spheres, 3,600 pairs, ran half as fast per core on two threads in two
/// blocks; 8,000 spheres in two blocks 1.3 times as fast as on one thread).
const MIN_BLOCK_PAIRS: usize = 4096;

impl DemSystem {
    /// Slot arrays and the overlap guard's threshold for the pair loop of
    /// this evaluation (the bodies are current: `compute_forces`).
    fn prepare_pairs(&mut self) {
        self.contacts.results_stale = false;
        let pairs = self.contacts.history.len();
        if self.contacts.warm_normal.len() != pairs {
            self.contacts.warm_normal = vec![Vector3::zeros(); pairs];
        }
        if self.contacts.energy.len() != pairs {
            self.contacts.energy = vec![ContactEnergy::default(); pairs];
        }
        self.contacts.ensure_touching_flags();
        // (a reduction over every particle: once per build, not per step)
        let taken_for = Some((self.neighbours.builds, self.particles.len()));
        if self.gather_scratch.safe_overlap_for != taken_for {
            self.gather_scratch.safe_overlap = safe_overlap(&self.particles.semi_axes);
            self.gather_scratch.safe_overlap_for = taken_for;
        }
        let summaries = &mut self.gather_scratch.pairs;
        summaries.clear();
        summaries.resize(pairs.div_ceil(PAIR_CHUNK), GatherSummary::default());
    }

    /// The parallel pair loop: each pair writes only its own slots. A
    /// narrow-phase failure stops the run naming the pair (the first failing
    /// pair in list order, whatever the thread count).
    pub(super) fn pair_forces(&mut self) -> Result<()> {
        self.prepare_pairs();
        let mut contacts = std::mem::take(&mut self.contacts);
        let mut summaries = std::mem::take(&mut self.gather_scratch.pairs);
        let pair_loop = self.pair_loop(self.gather_scratch.safe_overlap);
        let failure = contacts
            .history
            .par_chunks_mut(PAIR_CHUNK)
            .zip(contacts.warm_normal.par_chunks_mut(PAIR_CHUNK))
            .zip(contacts.result.par_chunks_mut(PAIR_CHUNK))
            .zip(contacts.energy.par_chunks_mut(PAIR_CHUNK))
            .zip(contacts.touching.par_chunks_mut(PAIR_CHUNK))
            .zip(summaries.par_iter_mut())
            .enumerate()
            .filter_map(
                |(c, (((((history, warm), result), energy), touching), summary))| {
                    let slots = PairSlots {
                        history,
                        warm,
                        result,
                        energy,
                        touching,
                    };
                    pair_loop.chunk(c * PAIR_CHUNK, slots, summary)
                },
            )
            .min_by_key(|failure| failure.0);
        self.contacts = contacts;
        self.gather_scratch.pairs = summaries;
        self.pair_failure(failure)
    }

    /// The error of a narrow-phase failure, if there was one.
    pub(super) fn pair_failure(&self, failure: Option<PairFailure>) -> Result<()> {
        match failure {
            None => Ok(()),
            Some((_, i, j, reason)) => Err(FexdemError::Simulation(format!(
                "step {}: the contact of particles {} and {} could not be resolved: {reason}",
                self.step,
                self.particles.id_of(i),
                self.particles.id_of(j)
            ))),
        }
    }

    /// Gather the pair, wall and load results onto the particles, and
    /// check overlaps and the stable time step (pair contacts were noted by
    /// the pair loop, wall contacts are noted here); in parallel over
    /// chunks of particles (module doc).
    pub(super) fn accumulate(&mut self) -> Result<()> {
        self.prepare_gather();
        self.with_force_buffers(|system, contacts, sums, scratch| {
            let (results, safe_overlap) = (&contacts.result, scratch.safe_overlap);
            let walls = system.walls.len();
            for_each_gather_chunk(sums, scratch, walls, |c, slices, sums| {
                let particles = c * GATHER_CHUNK..c * GATHER_CHUNK + slices.0.len();
                system.gather_part(particles, results, safe_overlap, slices, sums);
            });
        });
        self.finish_gather()
    }

    /// The whole force evaluation after the neighbour list on one thread,
    /// the gather of each particle right after its last pair (module doc).
    pub(super) fn forces_in_one_pass(&mut self) -> Result<()> {
        self.prepare_pairs();
        self.wall_forces();
        self.prepare_gather();
        let failure = self.with_force_buffers(|system, contacts, sums, scratch| {
            system.pairs_then_particles(contacts, sums, scratch)
        });
        self.pair_failure(failure)?;
        self.finish_gather()
    }

    /// `body(self, contacts, (force, torque), scratch)` with the pair
    /// slots, the force and torque arrays and the gather's buffers taken
    /// out of the system (so that `body` may read the rest of it), put
    /// back after.
    pub(super) fn with_force_buffers<R>(
        &mut self,
        body: impl FnOnce(&Self, &mut PairContacts, ChunkSlices<'_>, &mut GatherScratch) -> R,
    ) -> R {
        let mut contacts = std::mem::take(&mut self.contacts);
        let mut force = std::mem::take(&mut self.particles.force);
        let mut torque = std::mem::take(&mut self.particles.torque);
        let mut scratch = std::mem::take(&mut self.gather_scratch);
        let outcome = body(self, &mut contacts, (&mut force, &mut torque), &mut scratch);
        self.contacts = contacts;
        self.particles.force = force;
        self.particles.torque = torque;
        self.gather_scratch = scratch;
        outcome
    }

    /// The force evaluation of a step without pair results (module doc):
    /// the pair loop adding each touching pair straight onto its
    /// particles, then the wall loop adding each particle's wall contacts
    /// after its pairs ([`wall_forces_onto_particles`]); the touching
    /// pairs' result slots keep older values (`PairContacts::results_stale`).
    ///
    /// [`wall_forces_onto_particles`]: Self::wall_forces_onto_particles
    ///
    /// The particles are split into one block per thread, contiguous in
    /// index, of about the same cost ([`update_particle_blocks`]; a pair belongs
    /// to the block of its first body). First, in parallel, each block evaluates
    /// its pairs that reach a later block (few: the list is in the
    /// particles' spatial order). Then, in parallel, each block sums onto
    /// its own particles, in list order: the cross pairs of earlier blocks
    /// onto their second bodies (they come first in the list), its own
    /// pairs in SIMD lanes ([`PairLoop::scatter_chunk`]), then its cross
    /// pairs onto their first bodies (each particle's pairs are sorted by
    /// the second body, so its cross pairs are its last). Every particle
    /// thus gets the additions of the gather in the gather's order: the
    /// same bits for any number of blocks, one thread or many.
    ///
    /// [`PairLoop::scatter_chunk`]: crate::dem::pair_loop::PairLoop::scatter_chunk
    /// [`update_particle_blocks`]: Self::update_particle_blocks
    ///
    /// With `kick` and one block, the kick and the next drift trail the
    /// evaluation chunk by chunk ([`forces_and_kick_in_one_pass`]), and
    /// what they found is returned.
    ///
    /// [`forces_and_kick_in_one_pass`]: Self::forces_and_kick_in_one_pass
    pub(super) fn forces_scattered(
        &mut self,
        kick: Option<KickAlong<'_>>,
    ) -> Result<Option<Kicked>> {
        self.prepare_pairs();
        self.prepare_gather();
        self.update_particle_blocks(rayon::current_num_threads());
        if let Some(kick) = kick.filter(|_| self.gather_scratch.blocks.1.len() == 2) {
            return self.forces_and_kick_in_one_pass(kick).map(Some);
        }
        let failure = self.with_force_buffers(|system, contacts, (force, torque), scratch| {
            // (taken out of the scratch for the loop, put back: no copy)
            let blocks = std::mem::take(&mut scratch.blocks.1);
            let failure =
                system.scatter_pairs_onto_particles(&blocks, contacts, (force, torque), scratch);
            scratch.blocks.1 = blocks;
            failure
        });
        self.pair_failure(failure)?;
        self.wall_forces_onto_particles();
        self.finish_gather()?;
        Ok(None)
    }

    /// The body of [`forces_scattered`](Self::forces_scattered), on the
    /// buffers taken out of the system, for the particle blocks `blocks`.
    fn scatter_pairs_onto_particles(
        &self,
        blocks: &[usize],
        contacts: &mut PairContacts,
        (force, torque): ChunkSlices<'_>,
        scratch: &mut GatherScratch,
    ) -> Option<PairFailure> {
        let threads = blocks.len() - 1;
        let pair_loop = self.pair_loop(scratch.safe_overlap);
        let blocks_key = scratch.blocks.0;
        scratch.pairs.clear();
        scratch.pairs.resize(2 * threads, GatherSummary::default());
        let (cross_summaries, block_summaries) = scratch.pairs.split_at_mut(threads);
        self.cross_pairs(
            (blocks, blocks_key),
            contacts,
            &pair_loop,
            cross_summaries,
            &mut scratch.cross,
        );
        let blocks_of = BlockWork {
            system: self,
            pair_loop: &pair_loop,
            cross: &scratch.cross.found[..threads],
        };
        let failure = blocks_of.scatter(
            blocks,
            contacts.all_slots(),
            (force, torque),
            block_summaries,
        );
        contacts.results_stale = true;
        failure
    }

    /// The pairs whose second body lies in a later block than the first
    /// (bounds `blocks`, made for the key `blocks_key`), evaluated in
    /// parallel in equal shares ([`PairLoop::cross_pairs`]); the touching
    /// ones in list order, share after share, in `cross.found`. Which pairs
    /// reach a later block is found once per list and blocks (a scan of
    /// the list on one thread, while the other waits: 3–4 % of a step at
    /// 30,000 spheres on two threads).
    ///
    /// [`PairLoop::cross_pairs`]: crate::dem::pair_loop::PairLoop::cross_pairs
    fn cross_pairs(
        &self,
        (blocks, blocks_key): (&[usize], (u64, usize, usize)),
        contacts: &mut PairContacts,
        pair_loop: &PairLoop<'_>,
        summaries: &mut [GatherSummary],
        cross: &mut CrossPairs,
    ) {
        let neighbours = &self.neighbours;
        let shares = summaries.len();
        cross
            .found
            .resize_with(shares.max(cross.found.len()), Vec::new);
        cross.found.iter_mut().for_each(Vec::clear);
        let reaching = &mut cross.reaching;
        if cross.reaching_for != Some(blocks_key) {
            reaching.clear();
            // (no pair of the last block reaches beyond it)
            for b in blocks.windows(2).take(shares - 1) {
                let range = neighbours.first_pair(b[0])..neighbours.first_pair(b[1]);
                let pair_j = &neighbours.pair_j[range.clone()];
                let end = b[1] as u32;
                reaching.extend(
                    (range.start as u32..range.end as u32)
                        .zip(pair_j)
                        .filter_map(|(k, &j)| (j >= end).then_some(k)),
                );
            }
            cross.reaching_for = Some(blocks_key);
        }
        if reaching.is_empty() {
            return;
        }
        // Equal shares of the reaching pairs, each over its own stretch of
        // the list's slots (from its first pair on).
        let share = reaching.len().div_ceil(shares);
        evaluate_cross_shares(
            pair_loop,
            reaching,
            share,
            (0, contacts.all_slots()),
            summaries,
            &mut cross.found[..shares],
        );
    }

    /// Make the particle blocks of the scattered pair loop current
    /// (`gather_scratch.blocks`): the first particle of each of at most
    /// `blocks` blocks of particles of about the same cost — a listed pair
    /// counts one, a touching pair three more (the law in the lanes) — and
    /// the number of particles last (`blocks + 1` ascending bounds; needs
    /// the index by particle). Kept while the list and the thread count
    /// stay (the touching pairs of the step of the build are a good enough
    /// weight until the next).
    fn update_particle_blocks(&mut self, blocks: usize) {
        // (ellipsoid pairs are not taken between blocks; a small system,
        // such as an RVE evaluated beside others, is one block)
        let large = self.neighbours.len() >= 2 * MIN_BLOCK_PAIRS;
        let blocks = if self.poses.is_empty() && large {
            blocks.min(self.neighbours.len() / MIN_BLOCK_PAIRS)
        } else {
            1
        };
        let key = (self.neighbours.builds, blocks, self.neighbours.len());
        if self.gather_scratch.blocks.0 == key {
            return;
        }
        let n = self.particles.len();
        let touching = &self.contacts.touching;
        let cost = |k: usize| 1 + 3 * touching.get(k).copied().unwrap_or(false) as usize;
        let total: usize = (0..self.neighbours.len()).map(cost).sum();
        let mut bounds = vec![0];
        let (mut m, mut so_far) = (0, 0);
        for b in 1..blocks {
            let target = b * total / blocks;
            while m < n && so_far < target {
                so_far += self.neighbours.pairs_as_first(m).map(cost).sum::<usize>();
                m += 1;
            }
            bounds.push(m);
        }
        bounds.push(n);
        self.gather_scratch.blocks = (key, bounds);
    }

    /// The pair loop chunk by chunk, each followed by the gather of the
    /// particles it completed; the first narrow-phase failure in list order
    /// stops it.
    fn pairs_then_particles(
        &self,
        contacts: &mut PairContacts,
        (force, torque): (&mut [Vector3<f64>], &mut [Vector3<f64>]),
        scratch: &mut GatherScratch,
    ) -> Option<PairFailure> {
        let pair_loop = self.pair_loop(scratch.safe_overlap);
        let safe_overlap = scratch.safe_overlap;
        let (pairs, n) = (contacts.history.len(), self.particles.len());
        let walls = self.walls.len().max(1);
        // Particles [0, next) are gathered.
        let mut next = 0;
        let mut gather_until = |next: &mut usize, done: usize, results: &[PairResult]| {
            let ready = self.neighbours.particles_done(done);
            while *next < ready {
                let c = *next / GATHER_CHUNK;
                let chunk = c * GATHER_CHUNK..((c + 1) * GATHER_CHUNK).min(n);
                let part = *next..ready.min(chunk.end);
                let slices = (&mut force[chunk.clone()], &mut torque[chunk]);
                let sums = (
                    &mut scratch.chunks[c],
                    &mut scratch.walls[c * walls..(c + 1) * walls],
                );
                self.gather_part(part.clone(), results, safe_overlap, slices, sums);
                *next = part.end;
            }
        };
        for start in (0..pairs).step_by(PAIR_CHUNK) {
            let end = (start + PAIR_CHUNK).min(pairs);
            let slots = contacts.slots(start..end);
            let summary = &mut scratch.pairs[start / PAIR_CHUNK];
            if let Some(failure) = pair_loop.chunk(start, slots, summary) {
                return Some(failure);
            }
            gather_until(&mut next, end, &contacts.result);
        }
        gather_until(&mut next, pairs, &contacts.result);
        None
    }

    /// Gather the particles `part` of one gather chunk into that chunk's
    /// `force` and `torque` slices (which start at the chunk's first
    /// particle), noting its walls in the chunk's summary and wall sums.
    #[inline(always)]
    fn gather_part(
        &self,
        part: std::ops::Range<usize>,
        results: &[PairResult],
        safe_overlap: f64,
        (force, torque): (&mut [Vector3<f64>], &mut [Vector3<f64>]),
        (summary, wall_sums): (&mut GatherSummary, &mut [WallSums]),
    ) {
        let first = part.start / GATHER_CHUNK * GATHER_CHUNK;
        let slices = force[part.start - first..part.end - first]
            .iter_mut()
            .zip(&mut torque[part.start - first..part.end - first]);
        for (m, (f, t)) in part.zip(slices) {
            (*f, *t) = self.gather_particle(m, results, safe_overlap, summary, wall_sums);
        }
    }

    /// The per-particle index of the list and the gather's chunk sums.
    fn prepare_gather(&mut self) {
        let n = self.particles.len();
        self.neighbours.index_by_particle(n);
        let n_chunks = n.div_ceil(GATHER_CHUNK);
        let scratch = &mut self.gather_scratch;
        scratch.chunks.clear();
        scratch.chunks.resize(n_chunks, GatherSummary::default());
        scratch.walls.clear();
        scratch
            .walls
            .resize(n_chunks * self.walls.len().max(1), WallSums::default());
    }

    /// Force and torque on particle m from its pairs (in `results`) and
    /// walls; its wall contacts checked against the overlap guard (no
    /// overlap below `safe_overlap` can trip it), noted in `summary` and
    /// added to its chunk's `wall_sums`.
    #[inline(always)]
    fn gather_particle(
        &self,
        m: usize,
        results: &[PairResult],
        safe_overlap: f64,
        summary: &mut GatherSummary,
        wall_sums: &mut [WallSums],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let neighbours = &self.neighbours;
        let (mut sum_f, mut sum_t) = (Vector3::zeros(), Vector3::zeros());
        // A pair that does not touch holds a zero result (`PairContacts`
        // invariant): adding it changes no bit, and the loops have no
        // data-dependent branch.
        for &k in neighbours.pairs_as_second(m) {
            let r = &results[k as usize];
            sum_f -= r.force;
            sum_t += r.torque_j;
        }
        for r in &results[neighbours.pairs_as_first(m)] {
            sum_f += r.force;
            sum_t += r.torque_i;
        }
        self.add_walls(
            m,
            (&mut sum_f, &mut sum_t),
            safe_overlap,
            summary,
            wall_sums,
        );
        (sum_f, sum_t)
    }

    /// Add the wall contacts of particle m to its sums `sum_f`, `sum_t`
    /// (after its pairs), checked against the overlap guard (no overlap
    /// below `safe_overlap` can trip it), noted in `summary` and added to
    /// its gather chunk's `wall_sums`.
    #[inline(always)]
    fn add_walls(
        &self,
        m: usize,
        (sum_f, sum_t): (&mut Vector3<f64>, &mut Vector3<f64>),
        safe_overlap: f64,
        summary: &mut GatherSummary,
        wall_sums: &mut [WallSums],
    ) {
        let n_walls = self.walls.len();
        let touching = self.wall_touching.get(m).copied().unwrap_or(0);
        // (most particles touch no wall: the loop has no turn)
        for w in walls_in(touching, n_walls) {
            let slot = m * n_walls + w;
            let r = &self.wall_results[slot];
            if r.overlap <= 0.0 {
                continue;
            }
            let guard = (safe_overlap, &self.particles.semi_axes[m]);
            let sums = (&mut *sum_f, &mut *sum_t, &mut wall_sums[w]);
            add_wall_contact(r, slot, guard, sums, summary);
        }
    }

    /// After the gather: the applied loads, the wall resultants (the chunk
    /// sums in chunk order), and the checks of what the pair loop and the
    /// gather found.
    pub(super) fn finish_gather(&mut self) -> Result<()> {
        let p = &mut self.particles;
        for load in &self.loads {
            p.force[load.particle] += load.force;
            p.torque[load.particle] += load.torque();
        }
        let scratch = &self.gather_scratch;
        let n_walls = self.walls.len();
        for (w, wall) in self.walls.iter_mut().enumerate() {
            wall.force = Vector3::zeros();
            wall.stiffness = 0.0;
            wall.contacts = 0;
            for c in 0..scratch.chunks.len() {
                let sums = &scratch.walls[c * n_walls + w];
                wall.force += sums.force;
                wall.stiffness += sums.stiffness;
                wall.contacts += sums.contacts;
            }
        }
        // The pair chunks' findings with the gather's (first index,
        // stiffest with the lowest index of equals: the same in any order
        // of combination).
        let summary = scratch
            .pairs
            .iter()
            .chain(&scratch.chunks)
            .fold(GatherSummary::default(), |a, b| a.then(b));
        self.check_gathered(&summary)
    }
}

/// The force and torque slices of a chunk of the gather.
pub(super) type ChunkSlices<'a> = (&'a mut [Vector3<f64>], &'a mut [Vector3<f64>]);
/// The summary and wall sums of a chunk of the gather.
type ChunkSums<'a> = (&'a mut GatherSummary, &'a mut [WallSums]);

/// `body(c, (force, torque), (summary, wall sums))` for every chunk c of
/// [`GATHER_CHUNK`] particles, in parallel (`walls` walls).
fn for_each_gather_chunk(
    (force, torque): ChunkSlices<'_>,
    scratch: &mut GatherScratch,
    walls: usize,
    body: impl Fn(usize, ChunkSlices<'_>, ChunkSums<'_>) + Sync + Send,
) {
    force
        .par_chunks_mut(GATHER_CHUNK)
        .zip(torque.par_chunks_mut(GATHER_CHUNK))
        .zip(scratch.chunks.par_iter_mut())
        .zip(scratch.walls.par_chunks_mut(walls.max(1)))
        .enumerate()
        .for_each(|(c, (((force, torque), summary), wall_sums))| {
            body(c, (force, torque), (summary, wall_sums))
        });
}

/// The reused buffers of the pairs between blocks of the scattered pair
/// loop (no allocation per step once they have grown).
#[derive(Clone, Default, Debug)]
pub(super) struct CrossPairs {
    /// List indices of the pairs reaching a later block, ascending, and
    /// the blocks' key they were found for (`GatherScratch::blocks`: the
    /// same list and bounds, the same pairs).
    reaching: Vec<u32>,
    reaching_for: Option<(u64, usize, usize)>,
    /// The touching ones' results, one list per share, in list order.
    found: Vec<Vec<CrossContact>>,
}

/// Evaluate the pairs `reaching` (list indices, ascending) in shares of
/// `share` pairs, in parallel: halves by `rayon::join` down to one share,
/// each on the slots from its first pair on (`slots` starting at list index
/// `base`), its summary and its output list.
fn evaluate_cross_shares(
    pair_loop: &PairLoop<'_>,
    reaching: &[u32],
    share: usize,
    (base, mut slots): (usize, PairSlots<'_>),
    summaries: &mut [GatherSummary],
    found: &mut [Vec<CrossContact>],
) {
    let shares = reaching.len().div_ceil(share).min(summaries.len());
    if shares <= 1 {
        if let (Some(summary), Some(out)) = (summaries.first_mut(), found.first_mut()) {
            pair_loop.cross_pairs(base, reaching, &mut slots, summary, out);
        }
        return;
    }
    let left = shares / 2;
    let (reaching_left, reaching_right) = reaching.split_at(left * share);
    let right_base = reaching_right[0] as usize;
    let (slots_left, slots_right) = slots.split_at(right_base - base);
    let (summaries_left, summaries_right) = summaries.split_at_mut(left);
    let (found_left, found_right) = found.split_at_mut(left);
    rayon::join(
        || {
            let left = (base, slots_left);
            evaluate_cross_shares(
                pair_loop,
                reaching_left,
                share,
                left,
                summaries_left,
                found_left,
            )
        },
        || {
            let right = (right_base, slots_right);
            evaluate_cross_shares(
                pair_loop,
                reaching_right,
                share,
                right,
                summaries_right,
                found_right,
            )
        },
    );
}

/// What every block of the scattered pair loop reads: the system, the pair
/// loop and the cross pairs found (in list order, share after share).
struct BlockWork<'a> {
    system: &'a DemSystem,
    pair_loop: &'a PairLoop<'a>,
    cross: &'a [Vec<CrossContact>],
}

impl BlockWork<'_> {
    /// The blocks with bounds `blocks` (particles), on their pairs' slots
    /// (`slots` from the first pair of `blocks[0]` on), their particles'
    /// sums and one summary each: halves by `rayon::join` down to one
    /// block ([`Self::block`]); the failure at the lowest list index.
    fn scatter(
        &self,
        blocks: &[usize],
        slots: PairSlots<'_>,
        (force, torque): ChunkSlices<'_>,
        summaries: &mut [GatherSummary],
    ) -> Option<PairFailure> {
        if blocks.len() <= 2 {
            return self.block(
                blocks[0]..blocks[1],
                slots,
                (force, torque),
                &mut summaries[0],
            );
        }
        let left = (blocks.len() - 1) / 2;
        let first_pair = |m: usize| self.system.neighbours.first_pair(m);
        let middle = blocks[left];
        let (slots_left, slots_right) = slots.split_at(first_pair(middle) - first_pair(blocks[0]));
        let (force_left, force_right) = force.split_at_mut(middle - blocks[0]);
        let (torque_left, torque_right) = torque.split_at_mut(middle - blocks[0]);
        let (summaries_left, summaries_right) = summaries.split_at_mut(left);
        let (a, b) = rayon::join(
            || {
                self.scatter(
                    &blocks[..=left],
                    slots_left,
                    (force_left, torque_left),
                    summaries_left,
                )
            },
            || {
                let sums = (force_right, torque_right);
                self.scatter(&blocks[left..], slots_right, sums, summaries_right)
            },
        );
        // (the left half's pairs come first in the list)
        a.or(b)
    }

    /// One block, its particles `particles` (sums `force`, `torque` from
    /// its first particle on): the earlier blocks' cross pairs onto their
    /// second bodies, its own pairs in list order, its cross pairs onto
    /// their first bodies (`forces_scattered`).
    fn block(
        &self,
        particles: std::ops::Range<usize>,
        mut slots: PairSlots<'_>,
        (force, torque): ChunkSlices<'_>,
        summary: &mut GatherSummary,
    ) -> Option<PairFailure> {
        let inside = |m: u32| particles.contains(&(m as usize));
        let cross = || self.cross.iter().flatten();
        let mut sums = ZeroedAhead::new(force, torque);
        let cross_onto_second = cross().filter(|c| inside(c.j));
        let last_second = cross_onto_second.clone().map(|c| c.j as usize).max();
        sums.zero_until(last_second.map_or(0, |j| j + 1 - particles.start));
        for c in cross_onto_second {
            let j = c.j as usize - particles.start;
            sums.force[j] -= c.force;
            sums.torque[j] += c.torque_j;
        }
        let neighbours = &self.system.neighbours;
        let range = neighbours.first_pair(particles.start)..neighbours.first_pair(particles.end);
        for start in (range.start..range.end).step_by(PAIR_CHUNK) {
            let end = (start + PAIR_CHUNK).min(range.end);
            let part = slots.part(start - range.start..end - range.start);
            let block = (particles.clone(), &mut *summary);
            if let Some(failure) =
                sums.scatter(self.pair_loop, neighbours, (start..end, part), block)
            {
                return Some(failure);
            }
        }
        // (particles in no pair of the block: zero force from the pairs)
        sums.zero_until(particles.len());
        let (force, torque) = (sums.force, sums.torque);
        for c in cross().filter(|c| inside(c.i)) {
            let i = c.i as usize - particles.start;
            force[i] += c.force;
            torque[i] += c.torque_i;
        }
        None
    }
}

/// A block's force and torque sums, zeroed just ahead of the pair loop
/// rather than all at its start: a particle's sums are cleared right
/// before the first chunk whose pairs reach it, so the zeroed lines are
/// still in the cache when the contacts add onto them (a block of many
/// particles cleared at once is out of the cache again by the time the
/// pair loop gets to its end).
pub(super) struct ZeroedAhead<'a> {
    pub(super) force: &'a mut [Vector3<f64>],
    pub(super) torque: &'a mut [Vector3<f64>],
    /// The sums `[0, zeroed)` are cleared.
    zeroed: usize,
}

impl<'a> ZeroedAhead<'a> {
    pub(super) fn new(force: &'a mut [Vector3<f64>], torque: &'a mut [Vector3<f64>]) -> Self {
        ZeroedAhead {
            force,
            torque,
            zeroed: 0,
        }
    }

    /// The pairs `pairs` (list indices, their slots) of the block of
    /// particles `block` (whose first particle these sums start at, and
    /// its summary): the sums cleared up to the highest particle the pairs
    /// reach, then the touching pairs added onto them
    /// ([`PairLoop::scatter_chunk`]); a narrow-phase failure.
    pub(super) fn scatter(
        &mut self,
        pair_loop: &PairLoop<'_>,
        neighbours: &NeighbourList,
        (pairs, slots): (std::ops::Range<usize>, PairSlots<'_>),
        (block, summary): (std::ops::Range<usize>, &mut GatherSummary),
    ) -> Option<PairFailure> {
        let last = neighbours.last_particle_of(pairs.clone());
        self.zero_until((last + 1).min(block.end) - block.start);
        let sums = (&mut self.force[..], &mut self.torque[..]);
        pair_loop.scatter_chunk(pairs.start, slots, sums, block, summary)
    }

    /// Clear the sums up to `end` (exclusive, block index) that are not yet.
    #[inline]
    pub(super) fn zero_until(&mut self, end: usize) {
        if end > self.zeroed {
            self.force[self.zeroed..end].fill(Vector3::zeros());
            self.torque[self.zeroed..end].fill(Vector3::zeros());
            self.zeroed = end;
        }
    }
}
