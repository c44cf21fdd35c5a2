//! The force evaluation of a step without pair results with the kick and
//! the next drift trailing it, on one block of particles (one thread):
//! the pair loop a chunk of pairs at a time, and after each chunk, for
//! every chunk of [`WALL_CHUNK`] particles whose pairs are now all done,
//! its wall contacts onto its sums and then its kick, state check,
//! rotation and drift on the body records
//! (`integrate::RecordStep`).
//!
//! The list is sorted by the first body with i < j, so a particle whose
//! pairs as first body are done has all its pairs done (those where it is
//! the second body come earlier in the list): its force and torque are
//! complete once its walls are added, and no later pair reads its record
//! again. The kick then reads the sums and the record the pair loop has
//! just written, still in the cache, instead of streaming all of them
//! through memory in a pass of its own after the pair loop (at 100,000
//! spheres the records, the sums and the orientations are 14 MB, beyond
//! the 4 MB of the core's cache). Every particle gets the same additions
//! in the same order as in [`forces_scattered`](DemSystem::forces_scattered)
//! followed by `integrate::kick_and_drift_on_records`, and its kick the
//! same inputs: the same bits (`tests/dem_gather.rs`).
//!
//! What the step reports keeps its order too: a narrow-phase failure in
//! any chunk, then an overlap or time-step finding of the whole
//! evaluation (`finish_gather`), then the first bad particle of the kick
//! (the chunks after a bad one are not kicked; the message reads only
//! that particle). After an error the chunks finished before it was
//! found have been kicked and drifted (all of them, for a finding of the
//! whole evaluation), the others not; the run stops there in any case.

use super::gather::{ChunkSlices, ZeroedAhead};
use super::{DemSystem, GatherScratch, GatherSummary, ParticleSums, WallBuffers, WALL_CHUNK};
use crate::dem::contact::body::ContactBody;
use crate::dem::contact::PairContacts;
use crate::dem::integrate::{RecordStep, StateBounds};
use crate::dem::pair_loop::{PairFailure, PAIR_CHUNK};
use crate::error::Result;
use nalgebra::{UnitQuaternion, Vector3};

/// What the kick trailing a force evaluation needs from the step:
/// `(gravity (m/s²), background damping α (1/s), Δt (s))` and the state
/// check's bounds.
pub(super) type KickAlong<'a> = ((Vector3<f64>, f64, f64), &'a StateBounds);

/// What the trailing kick found: the first bad particle, and whether a
/// particle moved beyond the neighbour list's watch (None without one).
pub(super) type Kicked = (Option<usize>, Option<bool>);

/// The buffers the pass writes besides the force sums, taken out of the
/// system so that the pass may read the rest of it.
struct Written<'b> {
    contacts: &'b mut PairContacts,
    scratch: &'b mut GatherScratch,
    bodies: &'b mut [ContactBody],
    orientation: &'b mut [UnitQuaternion<f64>],
    walls: &'b mut WallBuffers,
}

impl DemSystem {
    /// The evaluation and the trailing kick (module doc), for
    /// `forces_scattered` on one block of particles, its pair and gather
    /// sums prepared; what the kick found (the state then in the records,
    /// `state_in_records`, as after `kick_and_drift_on_records`).
    pub(super) fn forces_and_kick_in_one_pass(&mut self, kick: KickAlong<'_>) -> Result<Kicked> {
        let has_walls = self.prepare_wall_loop();
        let mut walls = self.take_wall_buffers();
        let mut bodies = std::mem::take(&mut self.bodies);
        let mut orientation = std::mem::take(&mut self.particles.orientation);
        let (failure, kicked) = self.with_force_buffers(|system, contacts, sums, scratch| {
            let written = Written {
                contacts,
                scratch,
                bodies: &mut bodies,
                orientation: &mut orientation,
                walls: &mut walls,
            };
            system.pairs_walls_and_kicks(written, sums, kick)
        });
        self.bodies = bodies;
        self.particles.orientation = orientation;
        self.put_wall_buffers(walls);
        self.contacts.results_stale = true;
        self.wall_results_stale = has_walls;
        self.state_in_records = true;
        self.pair_failure(failure)?;
        self.finish_gather()?;
        Ok(kicked)
    }

    /// The body of [`forces_and_kick_in_one_pass`](Self::forces_and_kick_in_one_pass).
    fn pairs_walls_and_kicks(
        &self,
        mut out: Written<'_>,
        (force, torque): ChunkSlices<'_>,
        (kick, bounds): KickAlong<'_>,
    ) -> (Option<PairFailure>, Kicked) {
        let n = self.particles.len();
        let watch = self.neighbours.displacement_watch(n);
        let step = RecordStep::new(kick, bounds, watch.as_ref());
        let safe_overlap = out.scratch.safe_overlap;
        out.scratch.pairs.clear();
        out.scratch.pairs.resize(1, GatherSummary::default());
        let mut sums = ZeroedAhead::new(force, torque);
        let mut kicked = (None, false);
        // Particle chunks [0, finished) have their walls and kick.
        let mut finished = 0;
        let pairs = self.neighbours.len();
        for start in (0..pairs).step_by(PAIR_CHUNK) {
            let end = (start + PAIR_CHUNK).min(pairs);
            let pair_loop = self.pair_loop_over(out.bodies, safe_overlap);
            let pairs = (start..end, out.contacts.slots(start..end));
            let block = (0..n, &mut out.scratch.pairs[0]);
            if let Some(failure) = sums.scatter(&pair_loop, &self.neighbours, pairs, block) {
                return (Some(failure), (kicked.0, None));
            }
            let ready = self.neighbours.particles_done(end);
            while (finished + 1) * WALL_CHUNK <= ready {
                self.finish_chunk(finished, &mut out, &mut sums, (&step, &mut kicked));
                finished += 1;
            }
        }
        while finished * WALL_CHUNK < n {
            self.finish_chunk(finished, &mut out, &mut sums, (&step, &mut kicked));
            finished += 1;
        }
        (None, (kicked.0, watch.map(|_| kicked.1)))
    }

    /// Particle chunk c, its pairs done: its sums cleared if no pair
    /// reached them, its walls added, then (unless an earlier chunk had a
    /// bad particle) its kick and drift, noted in `kicked`.
    fn finish_chunk(
        &self,
        c: usize,
        out: &mut Written<'_>,
        sums: &mut ZeroedAhead<'_>,
        (step, kicked): (&RecordStep<'_>, &mut (Option<usize>, bool)),
    ) {
        let n_walls = self.walls.len();
        let particles = c * WALL_CHUNK..((c + 1) * WALL_CHUNK).min(self.particles.len());
        sums.zero_until(particles.end);
        if n_walls > 0 {
            let slots = c * WALL_CHUNK * n_walls..particles.end * n_walls;
            let w = &mut *out.walls;
            let wall_slots = (
                &mut w.history[slots.clone()],
                &mut w.result[slots.clone()],
                &mut w.energy[slots],
            );
            let particle_sums = ParticleSums {
                force: &mut sums.force[particles.clone()],
                torque: &mut sums.torque[particles.clone()],
                summary: &mut out.scratch.chunks[c],
                walls: &mut out.scratch.walls[c * n_walls..(c + 1) * n_walls],
            };
            let touching = &mut w.touching[particles.clone()];
            let wall_loop = self.wall_loop_over(out.bodies, out.scratch.safe_overlap);
            wall_loop.chunk(c, wall_slots, touching, Some(particle_sums));
        }
        if kicked.0.is_some() {
            return;
        }
        let reads = (
            &sums.force[..],
            &sums.torque[..],
            &self.particles.inertia[..],
        );
        let (bad, moved) = step.chunk(
            particles.start,
            &mut out.bodies[particles.clone()],
            &mut out.orientation[particles],
            reads,
        );
        *kicked = (bad, kicked.1 | moved);
    }
}
