//! Narrow phase and contact forces between particles.
//!
//! [`PairContacts`] holds, for every candidate pair of the neighbour list
//! (same order), the tangential history and this step's results. The force
//! loop runs in parallel over pairs, each pair writing only its own slots;
//! the results are then gathered by each particle in pair order (see
//! `NeighbourList::pairs_as_first` / `pairs_as_second`), so the sums are the same for any thread count.
//! A pair that does not touch holds an all-zero [`PairResult`] (cleared
//! when its contact ends, zero when it enters the list), so the gather adds
//! every listed pair without asking whether it touches.
//!
//! Layout: [`PairResult`] holds what the step and the stress need (160
//! bytes per pair, 20 numbers); the energy terms (40 bytes) of the audit live in a separate
//! [`ContactEnergy`] array, written only while the audit is on, so a run
//! without it does not stream them through memory every step.

pub mod body;
pub mod hertz_mindlin;
pub mod law_lanes;
pub mod sphere;

use super::broadphase::NeighbourList;
use nalgebra::Vector3;

/// What the law produced for one pair (or one particle–wall contact) this step.
/// `point` and `normal` are set for touching contacts only.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct PairResult {
    /// Force on the first body by the second (N).
    pub force: Vector3<f64>,
    /// Torque on the first body about its centroid (N m).
    pub torque_i: Vector3<f64>,
    /// Torque on the second body about its centroid (N m).
    pub torque_j: Vector3<f64>,
    /// Overlap δ (m), 0 when not touching.
    pub overlap: f64,
    /// Normal force magnitude (N).
    pub normal_force: f64,
    /// Tangential force magnitude (N).
    pub tangential_force: f64,
    /// Hertz normal stiffness k_n (N/m).
    pub normal_stiffness: f64,
    /// Effective mass m* (kg), for the stable-time-step check.
    pub mass_effective: f64,
    /// Contact point (m): the middle of the overlap for a pair, the foot of
    /// the deepest point on the plane for a wall (DESIGN.md).
    pub point: Vector3<f64>,
    /// Unit contact normal from the first body to the second (for a wall
    /// contact: from the particle into the wall, `-wall.normal`).
    pub normal: Vector3<f64>,
}

/// The energy terms of one contact this step, for the energy audit
/// (`dem::energy`); written only while the audit is on.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ContactEnergy {
    /// Viscous part of `force` (N, on the first body), see `ContactForce`.
    pub damping_force: Vector3<f64>,
    /// Elastic energy stored in the contact (J).
    pub elastic_energy: f64,
    /// Coulomb sliding work of this step (J).
    pub friction_work: f64,
}

/// Per-pair contact state, parallel to the neighbour list.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct PairContacts {
    /// Tangential history: the elastic tangential force F_s on i (N), zero
    /// when not touching (see `hertz_mindlin`).
    pub history: Vec<Vector3<f64>>,
    /// What the ellipsoid narrow phase keeps of the pair between steps
    /// (`ellipsoid::cached_contact`): while touching, the last contact
    /// normal (i → j), its warm start; while apart, the last separating
    /// axis found, or zero. Always zero for a sphere–sphere pair.
    pub warm_normal: Vec<Vector3<f64>>,
    /// This step's results.
    pub result: Vec<PairResult>,
    /// This step's energy terms (same length as `result`; current only
    /// while the energy audit is on, and only for touching pairs).
    #[serde(skip)]
    pub energy: Vec<ContactEnergy>,
    /// `touching[k]` ⇔ `result[k].overlap > 0`: one byte per pair, so the
    /// loops skip pairs that do not touch without reading their results.
    #[serde(skip)]
    pub touching: Vec<bool>,
    /// The last evaluation skipped the result slots of touching pairs (a
    /// step without pair results, `DemSystem::step_without_pair_results`):
    /// `result` is current again after the next full step. `touching` and
    /// `history` are current either way, and a pair that does not touch
    /// holds a zero result either way.
    #[serde(skip)]
    pub results_stale: bool,
}

impl PairResult {
    /// The same contact with its two bodies swapped: the force and the
    /// normal on (from) the other body, the two torques exchanged.
    pub fn seen_from_the_other_body(&self) -> PairResult {
        PairResult {
            force: -self.force,
            torque_i: self.torque_j,
            torque_j: self.torque_i,
            normal: -self.normal,
            ..*self
        }
    }
}

impl PairContacts {
    /// Move the pair state to a relabelled list of the same pairs: slot k
    /// takes the old slot `from[k].0`, seen from the other body when
    /// `from[k].1` (the pair's first body is now its second, so the
    /// tangential force on the first body and the normal change sign,
    /// Newton's third law). The energy terms are dropped; the next
    /// evaluation writes them.
    pub fn relabel(&mut self, from: &[(usize, bool)]) {
        let has_warm = self.warm_normal.len() == self.history.len();
        let has_result = self.result.len() == self.history.len();
        let has_flags = self.touching.len() == self.history.len();
        let sign = |swapped: bool| if swapped { -1.0 } else { 1.0 };
        self.history = from
            .iter()
            .map(|&(k, swapped)| self.history[k] * sign(swapped))
            .collect();
        if has_warm {
            self.warm_normal = from
                .iter()
                .map(|&(k, swapped)| self.warm_normal[k] * sign(swapped))
                .collect();
        }
        if has_result {
            self.result = from
                .iter()
                .map(|&(k, swapped)| match swapped {
                    true => self.result[k].seen_from_the_other_body(),
                    false => self.result[k],
                })
                .collect();
        }
        if has_flags {
            self.touching = from.iter().map(|&(k, _)| self.touching[k]).collect();
        }
        self.energy.clear();
    }

    /// Carry the tangential history, warm-start normal and last result of
    /// `old` pairs over to the pairs of the freshly built list `new` by a
    /// merge of the two (i, j)-sorted lists (the last result keeps the
    /// previous overlap, which the energy audit's k_t needs, across builds).
    pub fn rebuild(&mut self, old: (&[u32], &[u32]), new: &NeighbourList) {
        let (old_i, old_j) = old;
        let mut history = vec![Vector3::zeros(); new.len()];
        let mut warm_normal = vec![Vector3::zeros(); new.len()];
        let mut result = vec![PairResult::default(); new.len()];
        let has_warm = self.warm_normal.len() == self.history.len();
        let has_result = self.result.len() == self.history.len();
        let mut new_touching = vec![false; new.len()];
        let has_flags = self.touching.len() == self.history.len();
        let mut k_old = 0;
        for (k, (&i, &j)) in new.pair_i.iter().zip(&new.pair_j).enumerate() {
            while k_old < old_i.len() && (old_i[k_old], old_j[k_old]) < (i, j) {
                k_old += 1;
            }
            if k_old < old_i.len() && (old_i[k_old], old_j[k_old]) == (i, j) {
                history[k] = self.history[k_old];
                if has_warm {
                    warm_normal[k] = self.warm_normal[k_old];
                }
                if has_result {
                    result[k] = self.result[k_old];
                }
                new_touching[k] = if has_flags {
                    self.touching[k_old]
                } else {
                    result[k].overlap > 0.0
                };
            }
        }
        self.history = history;
        self.warm_normal = warm_normal;
        // (the carried flags, not the results: after a step without pair
        // results a touching pair's result may still read zero)
        self.touching = new_touching;
        self.result = result;
        self.energy.clear();
        self.energy.resize(new.len(), ContactEnergy::default());
    }

    /// Make `touching` match `result` (after a restart, where it is not
    /// serialised), and restore the invariant the force gather relies on:
    /// the result and the history of a pair that does not touch are all
    /// zeros (so the gather adds every pair without a branch, and the pair
    /// loop clears only pairs that touched).
    pub fn ensure_touching_flags(&mut self) {
        if self.touching.len() != self.result.len() {
            for (r, spring) in self.result.iter_mut().zip(&mut self.history) {
                if r.overlap <= 0.0 {
                    *r = PairResult::default();
                    *spring = Vector3::zeros();
                }
            }
            self.touching = self.result.iter().map(|r| r.overlap > 0.0).collect();
        }
    }

    /// Number of pairs currently touching.
    pub fn touching(&self) -> usize {
        if self.touching.len() == self.result.len() {
            self.touching.iter().filter(|&&t| t).count()
        } else {
            self.result.iter().filter(|r| r.overlap > 0.0).count()
        }
    }

    /// This step's results, which every reader after a step takes from
    /// here. Panics after a step without pair results (a programming
    /// error: that step was asked for by a caller that reads no results).
    pub fn results(&self) -> &[PairResult] {
        assert!(
            !self.results_stale,
            "pair results read after a step without pair results (DemSystem::step_without_pair_results)"
        );
        &self.result
    }

    /// The slots of all pairs, for the pair loop.
    pub(crate) fn all_slots(&mut self) -> crate::dem::pair_loop::PairSlots<'_> {
        crate::dem::pair_loop::PairSlots {
            history: &mut self.history,
            warm: &mut self.warm_normal,
            result: &mut self.result,
            energy: &mut self.energy,
            touching: &mut self.touching,
        }
    }

    /// The slots of pairs `range`, for the pair loop.
    pub(crate) fn slots(
        &mut self,
        range: std::ops::Range<usize>,
    ) -> crate::dem::pair_loop::PairSlots<'_> {
        let (_, from) = self.all_slots().split_at(range.start);
        from.split_at(range.len()).0
    }
}
