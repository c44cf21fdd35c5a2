//! Re-sorting the particles along the space-filling curve during a run
//! (`[run] sort_every`).
//!
//! The pair loop reads both bodies of every pair and scatters onto both;
//! it streams through memory when contact partners are stored close
//! together. A packing is generated in Morton order over the broad-phase
//! cells (`packing::sort_along_cells`), but a packing read from a file
//! may come in any order, and particles that flow mix. Before every
//! `sort_every`-th neighbour-list build (the first included), the
//! particles are therefore put back in the z-order (Morton) of the cell
//! that holds them, on a power-of-two grid over their box of cells no
//! longer than `2 r_max + skin` (`packing::cell_morton_keys`) — a stable
//! sort, so particles of one cell keep their order, and the same input
//! gives the same order on any number of threads.
//!
//! Everything indexed by particle moves with them: the particle arrays
//! (`Particles::permute`, the `id` too), the wall-contact slots
//! `[i * n_walls + w]`, the wall-touching masks, the ellipsoid poses and
//! the point loads. The pair list being replaced is relabelled; a pair
//! whose first body becomes its second is seen from the other body
//! (`PairContacts::relabel`), and the list is sorted again by (i, j), so
//! the build's merge carries the tangential history over as at any build.
//! Outputs and messages name particles by `id`, and a pair by its lower id
//! first (`DemSystem::pair_by_id`), so a sorted run reads as an unsorted
//! one; it differs from it only by the round-off of the sums taken in
//! another order. A pair's law does not depend on which body is first
//! (`DemSystem::new`; configs give both orders).

use super::DemSystem;
use crate::dem::contact::body::refresh_bodies;
use crate::dem::packing::cell_morton_keys;
use crate::dem::particles::permute;
use crate::error::{FexdemError, Result};

/// The pairs of a neighbour list, `(pair_i, pair_j)`.
pub(super) type PairList = (Vec<u32>, Vec<u32>);

impl DemSystem {
    /// Re-sort the particles along the curve now, between steps, and
    /// rebuild the neighbour list (what `[run] sort_every` does before a
    /// build). The state read by id — positions, velocities, forces,
    /// contacts with their history and results, wall contacts, loads — is
    /// unchanged, bit for bit (`tests/dem_resort.rs`). Open space and
    /// walls only: a periodic list is built on positions wrapped into the
    /// cell, which would leave this step's contact points behind, so in a
    /// cell the particles are re-sorted at the list's own rebuilds.
    pub fn resort_now(&mut self) -> Result<()> {
        if self.periodic.is_some() {
            return Err(FexdemError::BadInput(
                "resort_now: in a periodic cell the particles are re-sorted at the neighbour list's own rebuilds ([run] sort_every)".into(),
            ));
        }
        self.restore_particle_state();
        self.rebuild_neighbours(true)
    }

    /// Whether the neighbour-list build about to be made re-sorts the
    /// particles first: every `sort_every`-th build, counting from the
    /// first (build 0).
    pub(super) fn resort_due(&self) -> bool {
        let every = self.neighbours.sort_every;
        every > 0 && self.neighbours.builds.is_multiple_of(every)
    }

    /// Re-sort the particles along the Morton curve (module doc), just
    /// before a build, and return `old`, the pairs
    /// of the list being replaced, relabelled and sorted by (i, j), with
    /// the pair state moved to match. Nothing moves when the particles
    /// are in order already.
    pub(super) fn resort(&mut self, old: PairList) -> PairList {
        debug_assert!(!self.state_in_records, "a re-sort reads the arrays");
        let order = self.morton_order();
        if order.iter().enumerate().all(|(k, &from)| k == from) {
            return old;
        }
        let mut new_of_old = vec![0u32; order.len()];
        for (k, &from) in order.iter().enumerate() {
            new_of_old[from] = k as u32;
        }
        self.particles.permute(&order);
        let n_walls = self.walls.len();
        permute_blocks(&mut self.wall_history, &order, n_walls);
        permute_blocks(&mut self.wall_results, &order, n_walls);
        permute_blocks(&mut self.wall_energy, &order, n_walls);
        permute_blocks(&mut self.wall_touching, &order, 1);
        permute_blocks(&mut self.poses, &order, 1);
        for load in &mut self.loads {
            load.particle = new_of_old[load.particle] as usize;
        }
        refresh_bodies(&self.particles, &mut self.bodies);
        let (pairs, from) = relabel_pairs(&old, &new_of_old);
        self.contacts.relabel(&from);
        pairs
    }

    /// The storage order along the Morton curve: `order[k]` is the particle
    /// that goes to storage index k (stable: ties keep their order).
    fn morton_order(&self) -> Vec<usize> {
        let p = &self.particles;
        let cell = 2.0 * p.max_radius() + self.neighbours.skin;
        // ((key, index) pairs are distinct: the unstable sort is stable)
        let mut keyed: Vec<(u64, usize)> = cell_morton_keys(&p.position, cell)
            .into_iter()
            .zip(0..)
            .collect();
        keyed.sort_unstable();
        keyed.into_iter().map(|(_, i)| i).collect()
    }
}

/// Re-order an array of `block`-long slots per particle (`[i * block + w]`)
/// as the particles (`permute`); an array of another length (not in use)
/// is left as it is.
fn permute_blocks<T: Clone>(values: &mut Vec<T>, order: &[usize], block: usize) {
    if block == 0 || values.len() != order.len() * block {
        return;
    }
    let slots: Vec<usize> = order
        .iter()
        .flat_map(|&from| from * block..(from + 1) * block)
        .collect();
    permute(values, &slots);
}

/// The pairs `old` under the relabelling `new_of_old`, each with its first
/// body the lower new index, sorted by (i, j); and for each new slot, the
/// old slot it comes from and whether its bodies swapped.
fn relabel_pairs(old: &PairList, new_of_old: &[u32]) -> (PairList, Vec<(usize, bool)>) {
    let mut keyed: Vec<(u32, u32, usize, bool)> = old
        .0
        .iter()
        .zip(&old.1)
        .enumerate()
        .map(|(k, (&i, &j))| {
            let (a, b) = (new_of_old[i as usize], new_of_old[j as usize]);
            (a.min(b), a.max(b), k, a > b)
        })
        .collect();
    // (a pair is listed once: the keys are distinct)
    keyed.sort_unstable_by_key(|&(a, b, _, _)| (a, b));
    let pair_i = keyed.iter().map(|&(a, ..)| a).collect();
    let pair_j = keyed.iter().map(|&(_, b, ..)| b).collect();
    let from = keyed
        .iter()
        .map(|&(_, _, k, swapped)| (k, swapped))
        .collect();
    ((pair_i, pair_j), from)
}
