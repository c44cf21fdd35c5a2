//! The DEM system of one RVE: particles, walls, loads and contacts, and one
//! time step of the central-difference scheme.
//!
//! A step is: drift the positions of the previous step (x_n = x_{n−1} +
//! Δt v_{n−1/2}), move the walls, evaluate all forces at x_n (contact damping
//! uses v_{n−1/2}), then kick the velocities to n+1/2 (eq. 29). After a step
//! the state is *at the force instant n*: positions, forces and
//! accelerations belong to step n, which is when stresses are evaluated.
//! A run of steps that nobody reads in between
//! (`steps_without_pair_results`) does each kick and the next step's drift
//! in one pass over the particles, chunk by chunk, with the same bits; on
//! one thread that pass trails the force evaluation, each chunk of
//! particles kicked as soon as its pairs and walls are done (`kick_along`).
//!
//! Shapes: a sphere–sphere pair takes the exact sphere fast path; a pair
//! with an ellipsoid goes through `cached_contact`: the cheap rejection of
//! `may_touch` (or the pair's last separating axis), then
//! `ellipsoid_contact` (a sphere as the ellipsoid a = b = c = r), warm
//! started from the pair's last normal. Its contact point is the returned
//! middle of the overlap, the torque arms run from each centroid to it, the
//! relative velocity is that of the two material points there, and the
//! Hertz radius is the returned R* (relative curvature at the contact).
//! Ellipsoid–wall contacts use `ellipsoid_plane_contact` (point on the
//! plane, R* from the curvatures at the deepest point). The poses (centre,
//! rotation, `M = R A² Rᵀ`) of all particles are refreshed once per force
//! evaluation into `poses`, which is allocated once.

use super::boundary::load::AppliedLoad;
use super::boundary::near_walls::NearWalls;
use super::boundary::periodic::PeriodicCell;
use super::boundary::wall::{wall_bit, walls_in, Wall, WallMotion};
use super::broadphase::NeighbourList;
use super::contact::body::{refresh_bodies, ContactBody};
use super::contact::hertz_mindlin::{hertz_mindlin, ContactKinematics};
use super::contact::law_lanes::{LaneForce, LawLanes, LAW_LANES};
use super::contact::{ContactEnergy, PairContacts, PairResult};
use super::ellipsoid::{ellipsoid_plane_contact, EllipsoidPose};
use super::energy::EnergyAudit;
use super::integrate::{self, DisplacementWatch};
use super::material::{Material, PairLaw};
use super::pair_loop::PairLoop;
use super::particles::{ParticleShape, Particles};
use crate::error::{FexdemError, Result};
use nalgebra::Vector3;
use rayon::prelude::*;

mod gather;
mod kick_along;
mod resort;

/// Steps between two checks of the kinetic energy against the energy the
/// boundaries and gravity can have supplied (`check_state`).
const ENERGY_CHECK_EVERY: u64 = 64;

/// Overlap beyond this fraction of the smaller radius stops the run.
pub const MAX_OVERLAP_RATIO: f64 = 0.05;
/// The time step may not exceed this fraction of the critical step
/// 2 sqrt(m*/k_n) of the stiffest live contact (DESIGN.md).
pub const CRITICAL_STEP_FRACTION: f64 = 0.3;

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct DemSystem {
    pub particles: Particles,
    pub materials: Vec<Material>,
    /// Particle–particle laws, `pair_laws[a * n_materials + b]`.
    pub pair_laws: Vec<PairLaw>,
    /// Particle–wall laws, `wall_laws[(w * n_materials) + particle material]`.
    pub wall_laws: Vec<PairLaw>,
    pub walls: Vec<Wall>,
    pub loads: Vec<AppliedLoad>,
    /// Gravitational acceleration (m/s²).
    pub gravity: Vector3<f64>,
    /// Background damping α (1/s) of eq. (29).
    pub background_damping: f64,
    /// Time step Δt (s).
    pub dt: f64,
    /// Accept a Δt beyond the contact-stiffness limit.
    pub force_dt: bool,
    /// Completed steps and simulated time (s) of the force instant.
    pub step: u64,
    pub time: f64,
    pub neighbours: NeighbourList,
    pub contacts: PairContacts,
    /// Tangential history of particle–wall contacts, `[i * n_walls + w]`.
    pub wall_history: Vec<Vector3<f64>>,
    /// Particle–wall results of this step, `[i * n_walls + w]`; read them
    /// through [`DemSystem::wall_results`], which refuses them after a
    /// step without pair results.
    pub(crate) wall_results: Vec<PairResult>,
    /// The last force evaluation added the wall contacts straight onto
    /// the particles and left the live contacts' result slots of an
    /// earlier step (`wall_forces_onto_particles`); an ordinary step
    /// writes them all again. (Not saved, as `PairContacts::results_stale`.)
    #[serde(skip)]
    pub(crate) wall_results_stale: bool,
    /// Particle–wall energy terms of this step (energy audit only), same slots.
    #[serde(skip)]
    pub wall_energy: Vec<ContactEnergy>,
    /// Bit w of particle i set while wall slot `i * n_walls + w` touches.
    #[serde(skip)]
    pub wall_touching: Vec<u64>,
    /// The walls each particle may touch until the neighbour list or a
    /// wall moves on (`boundary::near_walls`).
    #[serde(skip)]
    pub near_walls: NearWalls,
    /// The particles packed for the pair loop, refreshed every evaluation.
    #[serde(skip)]
    pub bodies: Vec<ContactBody>,
    /// Reused buffers of the force gather.
    #[serde(skip)]
    pub gather_scratch: GatherScratch,
    /// The kick of the current step is done and its drift is still due.
    pub drift_pending: bool,
    /// The last kick already drifted the particles to the next step
    /// (inside [`DemSystem::steps_without_pair_results`]): what that drift
    /// found out, for the next step, which then only moves the walls.
    #[serde(skip)]
    pub(crate) drifted_ahead: Option<Drifted>,
    /// The last kick left the accelerations of its step unwritten (a step
    /// without pair results and without the energy audit, whose state at
    /// the force instant nobody reads): `particles.acceleration` and
    /// `angular_acceleration` belong to an earlier step until the next
    /// ordinary step, and the readers of the state at the force instant
    /// refuse them ([`DemSystem::velocity_now`]).
    #[serde(skip)]
    pub accelerations_stale: bool,
    /// Inside [`DemSystem::steps_without_pair_results`]: the last kick
    /// left the positions and velocities in the body records only
    /// (`integrate::kick_and_drift_on_records`), and `particles.position`,
    /// `velocity` and `angular_velocity` are those of an earlier step
    /// until [`restore_particle_state`](Self::restore_particle_state),
    /// which every reader of them inside the run calls first; never set
    /// when the run returns.
    #[serde(skip)]
    pub(crate) state_in_records: bool,
    /// Box outside which a particle has "left the domain" (m).
    pub domain: (Vector3<f64>, Vector3<f64>),
    /// Energy guard: kinetic energy at the start plus every energy the
    /// walls and loads can have fed in since (J); gravity's bound is added
    /// when checking.
    pub energy_budget: f64,
    /// Pose of every particle at the force instant (empty when all are
    /// spheres), refreshed in place at each force evaluation.
    pub poses: Vec<EllipsoidPose>,
    /// The periodic cell deformed by its velocity gradient L, or `None`
    /// (open space, walls). With a cell, `particles.velocity` holds the
    /// fluctuating velocity ṽ = v − L (x − x_c) (`boundary::periodic`).
    pub periodic: Option<PeriodicCell>,
    /// The running energy balance (`energy` module), updated once per step.
    pub energy: EnergyAudit,
}

/// A pair of the list as an output names it: by particle ids, `a < b`.
#[derive(Clone, Copy, Debug)]
pub struct PairById {
    pub a: u32,
    pub b: u32,
    /// This step's result seen from particle `a` (force on a, normal from a
    /// to b, `torque_i` on a), its contact point beside a.
    pub result: PairResult,
    /// The list stores the pair as (b, a) (after a re-sort).
    pub swapped: bool,
}

impl DemSystem {
    /// This step's particle–wall results, `[i * n_walls + w]` (a slot
    /// without a contact holds the zero result). Panics after a step
    /// without pair results, as [`PairContacts::results`] does.
    pub fn wall_results(&self) -> &[PairResult] {
        assert!(
            !self.wall_results_stale,
            "wall results read after a step without pair results (DemSystem::step_without_pair_results)"
        );
        &self.wall_results
    }

    /// Number of walls.
    pub fn n_walls(&self) -> usize {
        self.walls.len()
    }

    /// Prepare contact storage after particles and walls are set up.
    pub fn initialise(&mut self) {
        let n = self.particles.len();
        let slots = n * self.walls.len();
        self.wall_history = vec![Vector3::zeros(); slots];
        self.wall_results = vec![PairResult::default(); slots];
        self.wall_touching = vec![0; n];
        for i in 0..n {
            if self.particles.fixed[i] {
                self.particles.velocity[i] = Vector3::zeros();
                self.particles.angular_velocity[i] = Vector3::zeros();
            }
        }
        self.neighbours.clear_pairs();
        self.energy_budget = self.kinetic_energy();
        let disabled = self.energy.disabled;
        self.energy = EnergyAudit::default();
        self.energy.disabled = disabled;
        self.poses.clear();
        if self.particles.has_ellipsoids() {
            self.initialise_poses();
        }
    }

    /// Refresh the poses to the current positions and orientations (all
    /// particles, spheres too: a sphere meets an ellipsoid as a = b = c = r).
    fn refresh_poses(&mut self) {
        if self.poses.len() != self.particles.len() {
            debug_assert!(!self.state_in_records);
            self.initialise_poses();
        }
        // (the centres from the body records, which hold the current
        // positions at every force evaluation — also inside a run on
        // records, whose position arrays lag: `state_in_records`)
        let (bodies, orientation) = (&self.bodies, &self.particles.orientation);
        self.poses.par_iter_mut().enumerate().for_each(|(i, pose)| {
            *pose = EllipsoidPose::new(pose.shape, bodies[i].position, orientation[i])
        });
    }

    fn initialise_poses(&mut self) {
        let p = &self.particles;
        self.poses = (0..p.len())
            .map(|i| EllipsoidPose::new(p.ellipsoid(i), p.position[i], p.orientation[i]))
            .collect();
    }

    /// The step number the next step ends at: one on, but 0 for the first
    /// step of a fresh system, which only evaluates the forces.
    pub fn next_step(&self) -> u64 {
        self.step + self.drift_pending as u64
    }

    /// Advance one time step (see the module doc).
    pub fn step(&mut self) -> Result<()> {
        self.advance(false)
    }

    /// One step; with `drift_ahead` (the caller's promise that the next
    /// call is another step and nothing of the particles is read or
    /// changed before it) the kick drifts each chunk on to the next step
    /// right away (`integrate::kick_and_drift_watched`), where the fused
    /// pass applies (open space, no energy audit), and the next step
    /// starts from that drift instead of its own.
    fn advance(&mut self, drift_ahead: bool) -> Result<()> {
        let drifted = match self.drifted_ahead.take() {
            Some(ahead) => Some(ahead),
            None => self.drift_pending.then(|| self.drift()),
        };
        if drifted.is_some() {
            self.move_walls();
            self.step += 1;
            self.time += self.dt;
        }
        let drifted = drifted.unwrap_or_default();
        // (the energy audit reads the velocities at the force instant)
        let skip_accelerations = self.gather_scratch.skip_pair_results && self.energy.disabled;
        let kick = (self.gravity, self.background_damping, self.dt);
        let bounds = self.state_bounds();
        let on_records = drift_ahead && skip_accelerations && self.records_may_hold_state();
        let kicked = self.compute_forces(drifted, on_records.then_some((kick, &bounds)))?;
        self.update_servos();
        let bad = if let Some((bad, moved_beyond_skin)) = kicked {
            self.records_kicked(bad, moved_beyond_skin)
        } else if on_records {
            self.kick_and_drift_on_records(kick, &bounds)
        } else if drift_ahead && self.periodic.is_none() && self.energy.disabled {
            self.restore_particle_state();
            let mut bad = None;
            let drifted = self.watched_drift(|particles, watch, bodies| {
                let (found, moved) = integrate::kick_and_drift_watched(
                    particles,
                    kick,
                    !skip_accelerations,
                    &bounds,
                    watch,
                    bodies,
                );
                bad = found;
                moved
            });
            self.drifted_ahead = Some(drifted);
            bad
        } else {
            self.restore_particle_state();
            integrate::kick_watched(&mut self.particles, kick, !skip_accelerations, &bounds)
        };
        self.accelerations_stale = skip_accelerations;
        self.drift_pending = true;
        self.update_energy_audit();
        self.account_boundary_work();
        self.check_state(bad)
    }

    /// Whether this step's kick and the next drift may leave the state in
    /// the body records (`integrate::kick_and_drift_on_records`): open
    /// space, no energy audit, and nothing that reads the
    /// particles before the next force evaluation — no point loads (whose
    /// work bound reads the velocities), no servo (which reads the
    /// positions), not a step whose state check weighs the kinetic energy.
    fn records_may_hold_state(&self) -> bool {
        // (ellipsoids take the scattered loops on one thread only: on
        // more the arrays would be restored at every evaluation)
        self.periodic.is_none()
            && self.energy.disabled
            && (self.poses.is_empty() || rayon::current_num_threads() == 1)
            && self.loads.is_empty()
            && !self.has_servo()
            && !self.step.is_multiple_of(ENERGY_CHECK_EVERY)
    }

    /// The kick of this step and the drift to the next on the body
    /// records, the arrays left behind (`state_in_records`); the first bad
    /// particle, with the arrays restored for the message about it.
    fn kick_and_drift_on_records(
        &mut self,
        kick: (Vector3<f64>, f64, f64),
        bounds: &integrate::StateBounds,
    ) -> Option<usize> {
        let mut bad = None;
        let drifted = self.watched_drift(|particles, watch, bodies| {
            let (found, moved) =
                integrate::kick_and_drift_on_records(particles, kick, bounds, watch, bodies);
            bad = found;
            moved
        });
        self.records_kicked(bad, drifted.moved_beyond_skin)
    }

    /// After a kick and drift on the records that found the first bad
    /// particle `bad` and (with a displacement watch) whether a particle
    /// moved beyond it: the state is in the records, the next step starts
    /// from that drift; the arrays restored for the message about a bad
    /// particle.
    fn records_kicked(
        &mut self,
        bad: Option<usize>,
        moved_beyond_skin: Option<bool>,
    ) -> Option<usize> {
        self.drifted_ahead = Some(Drifted {
            moved_beyond_skin,
            bodies_current: true,
        });
        self.state_in_records = true;
        if bad.is_some() {
            self.restore_particle_state();
        }
        bad
    }

    /// Copy the positions and velocities the last kicks left in the body
    /// records back into the particle arrays, when they did
    /// (`state_in_records`).
    pub(crate) fn restore_particle_state(&mut self) {
        if !std::mem::take(&mut self.state_in_records) {
            return;
        }
        const RESTORE_CHUNK: usize = 4096;
        let p = &mut self.particles;
        p.position
            .par_chunks_mut(RESTORE_CHUNK)
            .zip(p.velocity.par_chunks_mut(RESTORE_CHUNK))
            .zip(p.angular_velocity.par_chunks_mut(RESTORE_CHUNK))
            .zip(self.bodies.par_chunks(RESTORE_CHUNK))
            .for_each(|(((x, v), w), bodies)| {
                let state = x.iter_mut().zip(v).zip(w);
                for (((x, v), w), body) in state.zip(bodies) {
                    *x = body.position;
                    *v = body.velocity;
                    *w = body.angular_velocity;
                }
            });
    }

    /// The drift of a step: positions and orientations to the next step,
    /// through the deforming cell when there is one, and what it found out.
    fn drift(&mut self) -> Drifted {
        match &mut self.periodic {
            Some(cell) => {
                let centre = cell.centre();
                let half_map = cell.step_map(0.5 * self.dt);
                let map = cell.advance(self.dt);
                integrate::drift_convected(&mut self.particles, self.dt, &map, &half_map, &centre);
                Drifted::default()
            }
            None => {
                let dt = self.dt;
                self.watched_drift(|particles, watch, bodies| {
                    integrate::drift_watched(particles, dt, watch, bodies)
                })
            }
        }
    }

    /// Run a drift in open space, `drift(particles, watch, bodies)`, which
    /// writes the body records and says whether a particle moved beyond
    /// the neighbour list's displacement watch (when there is one).
    fn watched_drift(
        &mut self,
        drift: impl FnOnce(&mut Particles, Option<&DisplacementWatch>, &mut Vec<ContactBody>) -> bool,
    ) -> Drifted {
        let watch = self.neighbours.displacement_watch(self.particles.len());
        let moved = drift(&mut self.particles, watch.as_ref(), &mut self.bodies);
        Drifted {
            moved_beyond_skin: watch.map(|_| moved),
            bodies_current: true,
        }
    }

    /// `count` times [`step_without_pair_results`](Self::step_without_pair_results),
    /// the same bits, with each kick but the last drifting its particles
    /// on to the next step in the same pass (nothing reads them in
    /// between): one pass over the particles per step instead of two.
    pub fn steps_without_pair_results(&mut self, count: u64) -> Result<()> {
        self.gather_scratch.skip_pair_results = true;
        let outcome = (0..count).try_for_each(|k| self.advance(k + 1 < count));
        self.gather_scratch.skip_pair_results = false;
        if outcome.is_err() {
            self.drifted_ahead = None;
        }
        self.restore_particle_state();
        outcome
    }

    /// [`step`](Self::step) for a caller that reads no pair result after
    /// it (`contacts.results()`: contact forces, points, normals, the
    /// stress) and nothing of the state at the force instant (the
    /// accelerations and the synchronous velocities [`velocity_now`]):
    /// without the energy audit the kick then leaves the accelerations
    /// unwritten (the rigid-body Euler solve of an ellipsoid's angular
    /// acceleration is a tenth of its step), as [`accelerations_stale`](Self::accelerations_stale)
    /// says. Where the evaluation allows it — spheres (ellipsoids on one
    /// thread),
    /// no energy audit, not a stability-check step, not the first
    /// evaluation, no periodic cell being deformed (whose work bound reads
    /// the results) — the pair loop adds each contact straight onto its
    /// particles and the touching pairs' result slots are not written,
    /// which saves the 160-byte record of every touching pair per step
    /// (BENCHMARKS.md). The trajectory is bit for bit that of `step`
    /// (`tests/dem_gather.rs`); the results are current again after the
    /// next `step`.
    pub fn step_without_pair_results(&mut self) -> Result<()> {
        self.gather_scratch.skip_pair_results = true;
        let outcome = self.step();
        self.gather_scratch.skip_pair_results = false;
        outcome
    }

    /// Whether this evaluation may skip the pair results
    /// ([`step_without_pair_results`](Self::step_without_pair_results)).
    fn scatter_pairs(&self) -> bool {
        let cell_at_rest = self
            .periodic
            .as_ref()
            .is_none_or(|c| c.velocity_gradient == nalgebra::Matrix3::zeros());
        // (with ellipsoids on one thread only: their pairs are not taken
        // between blocks of particles)
        let spheres = self.poses.is_empty();
        self.gather_scratch.skip_pair_results
            && (spheres || rayon::current_num_threads() == 1)
            && self.energy.disabled
            && cell_at_rest
            && !self.step.is_multiple_of(super::stability::CHECK_EVERY)
            && (self.step != 0 || self.drift_pending)
    }

    /// Forces at the current positions without moving anything (a stress
    /// probe of a fixed configuration, `steps = 0`): accelerations from the
    /// force balance, velocities unchanged.
    pub fn evaluate_only(&mut self) -> Result<()> {
        self.compute_forces(Drifted::default(), None)?;
        let p = &mut self.particles;
        for i in 0..p.len() {
            if p.fixed[i] {
                continue;
            }
            p.acceleration[i] =
                p.force[i] / p.mass[i] + self.gravity - p.velocity[i] * self.background_damping;
            p.angular_acceleration[i] = match p.shape[i] {
                ParticleShape::Sphere => {
                    p.torque[i].component_div(&p.inertia[i])
                        - p.angular_velocity[i] * self.background_damping
                }
                // Euler's equations at the given ω (no time step to span).
                ParticleShape::Ellipsoid => {
                    integrate::RigidInertia::new(&p.orientation[i], &p.inertia[i])
                        .euler_acceleration(
                            &p.angular_velocity[i],
                            &p.torque[i],
                            self.background_damping,
                            0.0,
                        )
                }
            };
        }
        self.accelerations_stale = false;
        self.drift_pending = false;
        Ok(())
    }

    /// Velocity of particle i at the force instant (m/s). Panics after a
    /// step that left the accelerations unwritten
    /// ([`step_without_pair_results`](Self::step_without_pair_results)).
    pub fn velocity_now(&self, i: usize) -> Vector3<f64> {
        if self.drift_pending {
            self.assert_accelerations_current();
            self.particles.velocity_at_force_instant(i, self.dt)
        } else {
            self.particles.velocity[i]
        }
    }

    /// The accelerations in `particles` are those of the last step.
    pub(crate) fn assert_accelerations_current(&self) {
        assert!(
            !self.accelerations_stale,
            "accelerations read after a step without pair results (DemSystem::step_without_pair_results)"
        );
    }

    /// Full velocity of particle i at the force instant (m/s): with a
    /// periodic cell `ṽ + L (x − x_c)`, else [`Self::velocity_now`].
    pub fn full_velocity_now(&self, i: usize) -> Vector3<f64> {
        let v = self.velocity_now(i);
        match &self.periodic {
            Some(cell) => cell.full_velocity(&self.particles.position[i], &v),
            None => v,
        }
    }

    /// Put the particles into the periodic cell `cell` (their velocities
    /// become the fluctuating velocities ṽ, `boundary::periodic`): checks
    /// the cell is thick enough for the broad phase (every perpendicular
    /// width ≥ 2 (2 r_max + skin)) and wraps the positions into it; the
    /// neighbour list is rebuilt at the next force evaluation.
    pub fn set_periodic_cell(&mut self, cell: PeriodicCell) -> Result<()> {
        let r_max = self.particles.radius.iter().cloned().fold(0.0, f64::max);
        cell.check_thickness(2.0 * r_max + self.neighbours.skin)
            .map_err(FexdemError::BadInput)?;
        cell.wrap_all(&mut self.particles.position);
        self.periodic = Some(cell);
        Ok(())
    }

    /// Angular velocity of particle i at the force instant (rad/s); panics
    /// as [`velocity_now`](Self::velocity_now).
    pub fn angular_velocity_now(&self, i: usize) -> Vector3<f64> {
        if self.drift_pending {
            self.assert_accelerations_current();
            self.particles.angular_velocity_at_force_instant(i, self.dt)
        } else {
            self.particles.angular_velocity[i]
        }
    }

    /// Take this step into the energy audit (state at the force instant).
    fn update_energy_audit(&mut self) {
        let mut audit = std::mem::take(&mut self.energy);
        audit.update(self);
        self.energy = audit;
    }

    fn move_walls(&mut self) {
        for w in &mut self.walls {
            w.advance(self.dt);
        }
    }

    /// Add the most work walls and loads can have done over this step,
    /// `Σ |F·v| Δt` with the new half-step velocities, to the energy budget.
    fn account_boundary_work(&mut self) {
        let work: f64 = self
            .walls
            .iter()
            .map(|w| w.force.dot(&w.velocity).abs() * self.dt)
            .sum();
        let load_work: f64 = self
            .loads
            .iter()
            .map(|l| l.force.dot(&self.particles.velocity[l.particle]).abs() * self.dt)
            .sum();
        self.energy_budget += work + load_work + self.cell_work_bound();
    }

    /// The most work the deforming periodic cell can have done on the
    /// contacts over this step, `Σ_c |f_c · (L l_c)| Δt` (J); 0 without a
    /// cell or with L = 0.
    fn cell_work_bound(&self) -> f64 {
        let Some(cell) = &self.periodic else {
            return 0.0;
        };
        if cell.velocity_gradient == nalgebra::Matrix3::zeros() {
            return 0.0;
        }
        let l = &cell.velocity_gradient;
        let power: f64 = (self.contacts.results().iter().enumerate())
            .filter(|(_, r)| r.overlap > 0.0)
            .map(|(k, r)| r.force.dot(&(l * self.branch_vector(k))).abs())
            .sum();
        power * self.dt
    }

    /// The branch vector of pair k of the neighbour list, from the centroid
    /// of i to that of j, through the periodic image when there is a cell:
    /// `l = x_j + h n − x_i` (m).
    pub fn branch_vector(&self, k: usize) -> Vector3<f64> {
        let p = &self.particles;
        let (i, j) = (
            self.neighbours.pair_i[k] as usize,
            self.neighbours.pair_j[k] as usize,
        );
        p.position[j] + self.image_offset(k) - p.position[i]
    }

    /// The offset `h n` of the image of pair k's second body that touches
    /// the first (m): zero without a periodic cell. A pair's contact point
    /// lies beside its first body; beside the second it is `point − h n`.
    pub fn image_offset(&self, k: usize) -> Vector3<f64> {
        match &self.periodic {
            Some(cell) => cell.image_offset(&self.neighbours.pair_shift[k]),
            None => Vector3::zeros(),
        }
    }

    /// Pair k named by particle ids, the lower id first (as in a run that
    /// never re-sorted): see [`PairById`].
    pub fn pair_by_id(&self, k: usize) -> PairById {
        let id = &self.particles.id;
        let (a, b) = (
            id[self.neighbours.pair_i[k] as usize],
            id[self.neighbours.pair_j[k] as usize],
        );
        let r = &self.contacts.results()[k];
        if a < b {
            PairById {
                a,
                b,
                result: *r,
                swapped: false,
            }
        } else {
            let mut result = r.seen_from_the_other_body();
            result.point -= self.image_offset(k);
            PairById {
                a: b,
                b: a,
                result,
                swapped: true,
            }
        }
    }

    /// Rebuild the periodic neighbour list when due: wrap the positions
    /// into the cell, build through the images, carry the history over.
    fn refresh_periodic_neighbours(&mut self) -> Result<()> {
        let Some(cell) = &self.periodic else {
            return Ok(());
        };
        if !self
            .neighbours
            .needs_rebuild_periodic(&self.particles.position, cell)
        {
            return Ok(());
        }
        cell.wrap_all(&mut self.particles.position);
        self.rebuild_neighbours(self.resort_due())
    }

    /// Build the neighbour list afresh (through the images of the periodic
    /// cell, when there is one, whose positions are wrapped), re-sorting
    /// the particles first with `resort`, and carry the pair history over
    /// by the merge.
    fn rebuild_neighbours(&mut self, resort: bool) -> Result<()> {
        let mut old = (
            std::mem::take(&mut self.neighbours.pair_i),
            std::mem::take(&mut self.neighbours.pair_j),
        );
        if resort {
            old = self.resort(old);
        }
        let p = &self.particles;
        match &self.periodic {
            Some(cell) => self
                .neighbours
                .build_periodic(&p.position, &p.radius, cell)
                .map_err(|e| FexdemError::Simulation(format!("step {}: {e}", self.step)))?,
            None => self.neighbours.build(&p.position, &p.radius),
        }
        self.contacts.rebuild((&old.0, &old.1), &self.neighbours);
        Ok(())
    }

    /// All forces and torques of step n at the current positions, with
    /// what the drift just before found out (`drifted`).
    /// With `kick`, the kick and drift on the records may trail the
    /// evaluation (`forces_scattered`): what they found, if they ran.
    fn compute_forces(
        &mut self,
        drifted: Drifted,
        kick: Option<kick_along::KickAlong<'_>>,
    ) -> Result<Option<kick_along::Kicked>> {
        // (only the scattered pair and wall loops and the ellipsoids' poses
        // read the state from the records)
        if !(drifted.moved_beyond_skin == Some(false) && self.scatter_pairs()) {
            self.restore_particle_state();
        }
        self.refresh_periodic_neighbours()?;
        let p = &self.particles;
        let rebuild = self.periodic.is_none()
            && drifted
                .moved_beyond_skin
                .unwrap_or_else(|| self.neighbours.needs_rebuild(&p.position));
        if !drifted.bodies_current {
            refresh_bodies(p, &mut self.bodies);
        }
        if rebuild {
            self.rebuild_neighbours(self.resort_due())?;
        }
        if !self.poses.is_empty() {
            self.refresh_poses();
        }
        self.wall_results_stale = false;
        let mut kicked = None;
        if self.scatter_pairs() {
            kicked = self.forces_scattered(kick)?;
        } else if rayon::current_num_threads() == 1 {
            self.forces_in_one_pass()?;
        } else {
            self.pair_forces()?;
            self.wall_forces();
            self.accumulate()?;
        }
        if self.step.is_multiple_of(super::stability::CHECK_EVERY) {
            // (not a step of the scattered loops: the arrays are current)
            debug_assert!(kicked.is_none());
            super::stability::check_particle_stability(self)?;
        }
        if self.step == 0 && !self.drift_pending {
            self.energy_budget += self.initial_elastic_energy();
        }
        Ok(kicked)
    }

    /// Elastic energy stored in the contacts of a configuration given with
    /// overlaps (a packing read from a file), for the energy guard: a Hertz
    /// contact stores ∫F dδ = 2/5 F δ (the normal forces of the first
    /// evaluation are elastic up to the damping of the given velocities).
    fn initial_elastic_energy(&self) -> f64 {
        self.contacts
            .result
            .iter()
            .chain(self.wall_results())
            .filter(|r| r.overlap > 0.0)
            .map(|r| 0.4 * r.normal_force * r.overlap)
            .sum()
    }

    // `pair_forces`, `accumulate` and the one-pass force evaluation: `gather.rs`.

    /// What every chunk of the pair loop reads (after `prepare_pairs`),
    /// with the overlap guard's threshold `safe_overlap` (m).
    fn pair_loop(&self, safe_overlap: f64) -> PairLoop<'_> {
        self.pair_loop_over(&self.bodies, safe_overlap)
    }

    /// [`pair_loop`](Self::pair_loop) on the body records `bodies` (the
    /// system's, taken out of it).
    fn pair_loop_over<'a>(&'a self, bodies: &'a [ContactBody], safe_overlap: f64) -> PairLoop<'a> {
        PairLoop {
            bodies,
            poses: &self.poses,
            pair_i: &self.neighbours.pair_i,
            pair_j: &self.neighbours.pair_j,
            shifts: &self.neighbours.pair_shift,
            cell: self.periodic.as_ref(),
            laws: &self.pair_laws,
            n_materials: self.materials.len(),
            semi_axes: &self.particles.semi_axes,
            safe_overlap,
            dt: self.dt,
            record_energy: !self.energy.disabled,
        }
    }

    /// Particle–wall contacts, in parallel over particles. `wall_touching`
    /// has bit w of particle i set while the slot `i * n_walls + w` holds a
    /// contact, so a slot is cleared once, when its contact ends, and the
    /// gather visits only touching slots.
    fn wall_forces(&mut self) {
        self.wall_loop(false);
    }

    /// [`wall_forces`](Self::wall_forces) after the scattered pair loop
    /// (`forces_scattered`), each contact also added onto its particle's
    /// force and torque, which hold its pairs, and onto its wall's sums and
    /// its gather chunk's summary, as the gather would add it
    /// (`add_wall_contact`): a particle's walls in wall order after its
    /// pairs, each wall's contacts in particle order within the chunk, so
    /// the bits are the gather's. The live contacts' result slots are not
    /// written (`wall_results_stale`: 3–6 % of the 8,000-sphere bench's
    /// step, BENCHMARKS.md); an ended contact's slot is still cleared, so
    /// the next ordinary step finds every slot as it expects. The
    /// gather's chunk sums must be prepared (`prepare_gather`).
    pub(super) fn wall_forces_onto_particles(&mut self) {
        self.wall_loop(true);
        self.wall_results_stale = !self.walls.is_empty();
    }

    /// The wall loop of [`wall_forces`](Self::wall_forces) and, with
    /// `onto_particles`, of [`wall_forces_onto_particles`](Self::wall_forces_onto_particles).
    fn wall_loop(&mut self, onto_particles: bool) {
        if !self.prepare_wall_loop() {
            return;
        }
        let n_walls = self.walls.len();
        let mut buffers = self.take_wall_buffers();
        let chunks = self.particles.len().div_ceil(WALL_CHUNK);
        self.with_force_buffers(|system, _, (force, torque), scratch| {
            let wall_loop = system.wall_loop_over(&system.bodies, scratch.safe_overlap);
            let particle_sums = if onto_particles {
                assert!(!wall_loop.record_energy, "the audit reads the wall results");
                assert!(scratch.chunks.len() == chunks && scratch.walls.len() == chunks * n_walls);
                rayon::iter::Either::Left(
                    force
                        .par_chunks_mut(WALL_CHUNK)
                        .zip(torque.par_chunks_mut(WALL_CHUNK))
                        .zip(scratch.chunks.par_iter_mut())
                        .zip(scratch.walls.par_chunks_mut(n_walls))
                        .map(|(((force, torque), summary), walls)| {
                            Some(ParticleSums {
                                force,
                                torque,
                                summary,
                                walls,
                            })
                        }),
                )
            } else {
                rayon::iter::Either::Right((0..chunks).into_par_iter().map(|_| None))
            };
            buffers
                .history
                .par_chunks_mut(WALL_CHUNK * n_walls)
                .zip(buffers.result.par_chunks_mut(WALL_CHUNK * n_walls))
                .zip(buffers.energy.par_chunks_mut(WALL_CHUNK * n_walls))
                .zip(buffers.touching.par_chunks_mut(WALL_CHUNK))
                .zip(particle_sums)
                .enumerate()
                .for_each(|(c, ((((history, result), energy), touching), sums))| {
                    wall_loop.chunk(c, (history, result, energy), touching, sums);
                });
        });
        self.put_wall_buffers(buffers);
    }

    /// Size the wall loop's slots and masks and make the near-wall marks
    /// current; false when there are no walls.
    fn prepare_wall_loop(&mut self) -> bool {
        let n_walls = self.walls.len();
        if n_walls == 0 {
            return false;
        }
        let n = self.particles.len();
        if self.wall_touching.len() != n {
            self.wall_touching = touching_masks(&self.wall_results, n, n_walls);
        }
        if self.wall_energy.len() != self.wall_results.len() {
            self.wall_energy = vec![ContactEnergy::default(); self.wall_results.len()];
        }
        // The near-wall marks need the displacement bound of the plain
        // neighbour list; in a periodic cell every particle visits every wall.
        let (skin, builds) = (self.neighbours.skin, self.neighbours.builds);
        if self.periodic.is_none() && !self.near_walls.is_valid(&self.walls, builds, n, skin) {
            self.near_walls.rebuild(
                &self.walls,
                (
                    self.neighbours.reference_positions(),
                    &self.particles.radius,
                ),
                &self.wall_touching,
                builds,
                skin,
            );
        }
        true
    }

    /// What every chunk of the wall loop reads, with the body records
    /// `bodies` (the pair loop's, current at a force evaluation: what a
    /// wall contact reads of its particle, in one place) and the overlap
    /// guard's threshold `safe_overlap` (m).
    fn wall_loop_over<'a>(&'a self, bodies: &'a [ContactBody], safe_overlap: f64) -> WallLoop<'a> {
        let n_walls = self.walls.len();
        WallLoop {
            bodies,
            poses: &self.poses,
            walls: &self.walls,
            laws: &self.wall_laws,
            n_materials: self.materials.len(),
            dt: self.dt,
            record_energy: !self.energy.disabled,
            guard: (safe_overlap, &self.particles.semi_axes),
            near: self.periodic.is_none().then_some(&self.near_walls),
            every_wall: (0..n_walls).fold(0, |mask, w| mask | wall_bit(w)),
        }
    }

    /// The wall slots and masks, taken out of the system for a wall loop
    /// that reads the rest of it (put back with [`Self::put_wall_buffers`]).
    fn take_wall_buffers(&mut self) -> WallBuffers {
        WallBuffers {
            history: std::mem::take(&mut self.wall_history),
            result: std::mem::take(&mut self.wall_results),
            energy: std::mem::take(&mut self.wall_energy),
            touching: std::mem::take(&mut self.wall_touching),
        }
    }

    fn put_wall_buffers(&mut self, buffers: WallBuffers) {
        self.wall_history = buffers.history;
        self.wall_results = buffers.result;
        self.wall_energy = buffers.energy;
        self.wall_touching = buffers.touching;
    }

    /// The overlap guard and the stable-step check on what the gather found.
    fn check_gathered(&self, summary: &GatherSummary) -> Result<()> {
        let p = &self.particles;
        let pair = |k: usize| {
            (
                self.neighbours.pair_i[k] as usize,
                self.neighbours.pair_j[k] as usize,
            )
        };
        let id = |i: usize| p.id_of(i);
        let n_walls = self.walls.len();
        if let Some((k, overlap)) = summary.excessive_pair {
            let (i, j) = pair(k);
            let smaller = p.semi_axes[i].min().min(p.semi_axes[j].min());
            return Err(FexdemError::Simulation(format!(
                "step {}: overlap {overlap:.3e} m between particles {} and {} exceeds {:.0} % of the smaller radius (smallest semi-axis) {:.3e} m (time step too large or loading too fast)",
                self.step, id(i), id(j), MAX_OVERLAP_RATIO * 100.0, smaller
            )));
        }
        if let Some((slot, overlap)) = summary.excessive_wall {
            let (i, w) = (slot / n_walls, slot % n_walls);
            let smallest = p.semi_axes[i].min();
            return Err(FexdemError::Simulation(format!(
                "step {}: overlap {:.3e} m between particle {} and wall {w} exceeds {:.0} % of its radius (smallest semi-axis) {:.3e} m (particle passed through the wall, or the wall moves too fast)",
                self.step, overlap, id(i), MAX_OVERLAP_RATIO * 100.0, smallest
            )));
        }
        // Pairs first: a wall contact is the stiffest only when strictly stiffer.
        let stiffest = match (summary.stiffest_pair.found(), summary.stiffest_wall.found()) {
            (Some(a), Some(b)) if b.ratio > a.ratio => Some((b, false)),
            (Some(a), _) => Some((a, true)),
            (None, Some(b)) => Some((b, false)),
            (None, None) => None,
        };
        let Some((contact, is_pair)) = stiffest else {
            return Ok(());
        };
        let critical = 2.0 / contact.ratio.sqrt();
        if self.force_dt || self.dt <= CRITICAL_STEP_FRACTION * critical {
            return Ok(());
        }
        let index = contact.index;
        let who = if is_pair {
            let (i, j) = pair(index);
            format!("particles {} and {}", id(i), id(j))
        } else {
            let (i, w) = (index / n_walls, index % n_walls);
            format!("particle {} and wall {w}", id(i))
        };
        Err(FexdemError::Simulation(format!(
            "step {}: the contact between {who} (overlap {:.3e} m, Hertz stiffness k_n = {:.3e} N/m) has the critical central-difference step 2 sqrt(m*/k_n) = {critical:.3e} s; dt = {:.3e} s exceeds {CRITICAL_STEP_FRACTION} x that. Reduce [run] dt or set force_dt = true",
            self.step, contact.overlap, contact.normal_stiffness, self.dt
        )))
    }

    /// What makes a particle's state bad (`check_state`): a NaN or Inf,
    /// or a position outside the domain (not in a periodic cell, whose
    /// positions are wrapped).
    fn state_bounds(&self) -> integrate::StateBounds {
        integrate::StateBounds {
            lower: self.domain.0,
            upper: self.domain.1,
            bounded: self.periodic.is_none(),
        }
    }

    /// NaN/Inf, particles outside the domain, energy blow-up. `bad` is the
    /// first particle the kick found bad ([`integrate::StateBounds`]).
    fn check_state(&self, bad: Option<usize>) -> Result<()> {
        let p = &self.particles;
        let (lower, upper) = self.domain;
        if let Some(i) = bad {
            let x = p.position[i];
            let cause = if x.iter().chain(p.velocity[i].iter()).all(|c| c.is_finite()) {
                format!(
                    "left the domain [{:.4e}, {:.4e}, {:.4e}] – [{:.4e}, {:.4e}, {:.4e}] at position ({:.4e}, {:.4e}, {:.4e})",
                    lower.x, lower.y, lower.z, upper.x, upper.y, upper.z, x.x, x.y, x.z
                )
            } else {
                "has a non-finite (NaN/Inf) position or velocity".to_string()
            };
            return Err(FexdemError::Simulation(format!(
                "step {}: particle {} {cause}",
                self.step,
                p.id_of(i)
            )));
        }
        if self.step.is_multiple_of(ENERGY_CHECK_EVERY) {
            let energy = self.kinetic_energy();
            let supplied = self.energy_budget + self.gravity_energy_bound();
            if energy > 2.0 * supplied + 1e-30 {
                let (worst, _) = (0..p.len())
                    .map(|i| (i, p.mass[i] * p.velocity[i].norm_squared()))
                    .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                return Err(FexdemError::Simulation(format!(
                    "step {}: kinetic energy {energy:.3e} J exceeds twice the energy the boundaries and gravity can have supplied ({:.3e} J): the system is blowing up (fastest particle {}, speed {:.3e} m/s)",
                    self.step, supplied, p.id_of(worst), p.velocity[worst].norm()
                )));
            }
        }
        Ok(())
    }

    /// Translational plus rotational kinetic energy (J) at the stored velocities.
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|i| 0.5 * p.mass[i] * p.velocity[i].norm_squared() + p.rotational_energy(i))
            .sum()
    }

    /// The most energy gravity can release inside the domain (J).
    fn gravity_energy_bound(&self) -> f64 {
        let (lower, upper) = self.domain;
        let span = (upper - lower).abs().dot(&self.gravity.abs());
        self.particles.mass.iter().sum::<f64>() * span
    }

    /// Set the velocity of servo walls from this step's forces.
    pub fn update_servos(&mut self) {
        if !self.has_servo() {
            return;
        }
        let specimen = self.specimen_box();
        let areas: Vec<f64> = (0..self.walls.len())
            .map(|w| self.wall_area_in(w, &specimen))
            .collect();
        for (wall, area) in self.walls.iter_mut().zip(areas) {
            wall.servo_update(area, self.dt);
        }
    }

    /// The box enclosed by the axis-aligned walls; along an axis without a
    /// pair of walls, the extent of the particles (for an open top: from the
    /// floor to the highest particle top).
    pub fn specimen_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        let p = &self.particles;
        let mut lower = Vector3::repeat(f64::INFINITY);
        let mut upper = Vector3::repeat(f64::NEG_INFINITY);
        for i in 0..p.len() {
            let half = p.half_extent(i);
            lower = lower.inf(&(p.position[i] - half));
            upper = upper.sup(&(p.position[i] + half));
        }
        if p.is_empty() {
            lower = Vector3::zeros();
            upper = Vector3::zeros();
        }
        for wall in &self.walls {
            if let Some((axis, sign)) = axis_of(&wall.normal) {
                if sign > 0.0 {
                    lower[axis] = wall.point[axis];
                } else {
                    upper[axis] = wall.point[axis];
                }
            }
        }
        (lower, upper)
    }

    /// Area of wall `w` (m²): given, or the face of the specimen box.
    pub fn wall_area(&self, w: usize) -> f64 {
        self.wall_area_in(w, &self.specimen_box())
    }

    /// Area of wall `w` (m²) for a known specimen box.
    pub fn wall_area_in(&self, w: usize, specimen: &(Vector3<f64>, Vector3<f64>)) -> f64 {
        let wall = &self.walls[w];
        if let Some(area) = wall.area {
            return area;
        }
        let (lower, upper) = specimen;
        match axis_of(&wall.normal) {
            Some((axis, _)) => (0..3)
                .filter(|&k| k != axis)
                .map(|k| (upper[k] - lower[k]).max(0.0))
                .product(),
            None => 0.0,
        }
    }

    /// True when a wall is servo-controlled.
    pub fn has_servo(&self) -> bool {
        self.walls
            .iter()
            .any(|w| matches!(w.motion, WallMotion::Servo { .. }))
    }

    /// Number of contacts of each particle (particle and wall contacts).
    pub fn contact_counts(&self) -> Vec<u32> {
        let mut count = vec![0u32; self.particles.len()];
        for (k, r) in self.contacts.results().iter().enumerate() {
            if r.overlap > 0.0 {
                count[self.neighbours.pair_i[k] as usize] += 1;
                count[self.neighbours.pair_j[k] as usize] += 1;
            }
        }
        let n_walls = self.walls.len();
        for (slot, r) in self.wall_results().iter().enumerate() {
            if r.overlap > 0.0 {
                count[slot / n_walls] += 1;
            }
        }
        count
    }
}

/// Particles per parallel task of the force gather.
const GATHER_CHUNK: usize = 1024;
/// Particles per parallel task of the particle–wall loop (the gather's:
/// a wall loop that adds its contacts onto the particles fills the
/// gather chunks' wall sums and summaries).
const WALL_CHUNK: usize = GATHER_CHUNK;

/// Add the live wall contact `r` in wall slot `slot` onto its particle's
/// sums (after its pairs) and its wall's sums, checked against the overlap
/// guard (`safe_overlap` (m), below which no overlap can trip it, and the
/// particle's semi-axes) and noted in its gather chunk's `summary`.
#[inline(always)]
fn add_wall_contact(
    r: &PairResult,
    slot: usize,
    (safe_overlap, semi_axes): (f64, &Vector3<f64>),
    (sum_f, sum_t, sums): (&mut Vector3<f64>, &mut Vector3<f64>, &mut WallSums),
    summary: &mut GatherSummary,
) {
    if r.overlap > safe_overlap
        && r.overlap > MAX_OVERLAP_RATIO * semi_axes.min()
        && summary.excessive_wall.is_none()
    {
        summary.excessive_wall = Some((slot, r.overlap));
    }
    summary.note_wall(r, slot);
    *sum_f += r.force;
    *sum_t += r.torque_i;
    sums.force -= r.force;
    sums.stiffness += r.normal_stiffness;
    sums.contacts += 1;
}

/// What the force gather of one chunk of particles found: the first
/// contacts (in list / slot order) beyond the overlap guard, and the
/// stiffest contacts by k_n / m* with their index (the first of equals).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct GatherSummary {
    /// The first pair beyond the guard: list index and overlap (m).
    pub(crate) excessive_pair: Option<(usize, f64)>,
    excessive_wall: Option<(usize, f64)>,
    stiffest_pair: Stiffest,
    stiffest_wall: Stiffest,
}

/// The stiffest contact seen so far: its k_n / m* (1/s²), index, overlap
/// (m) and k_n (N/m), the last two for the error message (a step without
/// pair results keeps no record of the pair); `(0, usize::MAX)` while none
/// is seen, so a zero result (a pair that does not touch) never beats it
/// and the gather needs no branch on touching.
#[derive(Clone, Copy, Debug)]
struct Stiffest {
    ratio: f64,
    index: usize,
    overlap: f64,
    normal_stiffness: f64,
}

impl Default for Stiffest {
    fn default() -> Self {
        Stiffest {
            ratio: 0.0,
            index: usize::MAX,
            overlap: 0.0,
            normal_stiffness: 0.0,
        }
    }
}

impl Stiffest {
    /// Keep contact `index` when its k_n / m* beats the best so far
    /// (compared as k_n > best · m*: no division per contact).
    #[inline]
    fn note(&mut self, r: &PairResult, index: usize) {
        if r.normal_stiffness > self.ratio * r.mass_effective {
            *self = Stiffest {
                ratio: r.normal_stiffness / r.mass_effective,
                index,
                overlap: r.overlap,
                normal_stiffness: r.normal_stiffness,
            };
        }
    }

    /// The stiffer of two (the lower index of equals).
    fn stiffer(self, other: Stiffest) -> Stiffest {
        if other.ratio > self.ratio || (other.ratio == self.ratio && other.index < self.index) {
            other
        } else {
            self
        }
    }

    /// The contact, or `None` when none was seen.
    fn found(self) -> Option<Stiffest> {
        (self.index != usize::MAX).then_some(self)
    }
}

impl GatherSummary {
    pub(crate) fn note_pair(&mut self, r: &PairResult, k: usize) {
        self.stiffest_pair.note(r, k);
    }

    fn note_wall(&mut self, r: &PairResult, slot: usize) {
        self.stiffest_wall.note(r, slot);
    }

    /// This summary followed by `later` (a chunk of higher particles).
    fn then(self, later: &GatherSummary) -> GatherSummary {
        GatherSummary {
            excessive_pair: first_of(self.excessive_pair, later.excessive_pair, |p| p.0),
            excessive_wall: first_of(self.excessive_wall, later.excessive_wall, |w| w.0),
            stiffest_pair: self.stiffest_pair.stiffer(later.stiffest_pair),
            stiffest_wall: self.stiffest_wall.stiffer(later.stiffest_wall),
        }
    }
}

/// The one of `a`, `b` with the lower `index` (the first in list or slot
/// order), or the one that is there.
fn first_of<T>(a: Option<T>, b: Option<T>, index: impl Fn(&T) -> usize) -> Option<T> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if index(&y) < index(&x) { y } else { x }),
        (x, y) => x.or(y),
    }
}

/// One chunk's share of a wall's resultant: force on the wall (N),
/// summed contact stiffness (N/m) and number of contacts.
#[derive(Clone, Copy, Debug, Default)]
struct WallSums {
    force: Vector3<f64>,
    stiffness: f64,
    contacts: usize,
}

/// Reused buffers of the force gather (one entry per chunk of particles).
#[derive(Clone, Debug, Default)]
pub struct GatherScratch {
    /// What each chunk of the pair loop found (pair contacts).
    pairs: Vec<GatherSummary>,
    /// What each chunk of the gather found (wall contacts).
    chunks: Vec<GatherSummary>,
    /// `pair_loop::safe_overlap` (m), taken at each neighbour-list build
    /// (the radii the list is built for; a particle's size is fixed
    /// between builds, as the list and the near-wall marks assume), and
    /// what it was taken for: (list builds, particles).
    safe_overlap: f64,
    safe_overlap_for: Option<(u64, usize)>,
    walls: Vec<WallSums>,
    /// The particle blocks of the scattered pair loop and what they were
    /// made for: (list builds, blocks, pairs).
    blocks: ((u64, usize, usize), Vec<usize>),
    /// The pairs between those blocks.
    cross: gather::CrossPairs,
    /// The step under way was asked for without pair results
    /// ([`DemSystem::step_without_pair_results`]).
    skip_pair_results: bool,
}

/// What the drift of a step found out for its force evaluation
/// (`integrate::drift_watched`); nothing (`default`) when there was no
/// drift or it could not tell.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Drifted {
    /// Some particle moved beyond the neighbour list's bound, when the
    /// drift could tell (open space, a current list).
    moved_beyond_skin: Option<bool>,
    /// The drift wrote the pair loop's body records.
    bodies_current: bool,
}

/// The `wall_touching` masks of the slots in `results` (after a restart).
fn touching_masks(results: &[PairResult], n: usize, n_walls: usize) -> Vec<u64> {
    (0..n)
        .map(|i| {
            (0..n_walls)
                .filter(|&w| {
                    results
                        .get(i * n_walls + w)
                        .is_some_and(|r| r.overlap > 0.0)
                })
                .fold(0u64, |mask, w| mask | wall_bit(w))
        })
        .collect()
}

/// A particle–wall contact: overlap (m), point on the plane (m), torque
/// arm from the centroid to it (m), Hertz R* (m).
type WallGeometry = (f64, Vector3<f64>, Vector3<f64>, f64);

/// Sphere against a wall: `δ = r − s`, point on the plane `x − s n`, `R* = r`.
#[inline]
fn sphere_wall(body: &ContactBody, wall: &Wall) -> Option<WallGeometry> {
    let s = wall.signed_distance(&body.position);
    let overlap = body.radius - s;
    let arm = -wall.normal * s;
    (overlap > 0.0).then(|| (overlap, body.position + arm, arm, body.radius))
}

/// A particle–wall contact waiting in the law's lanes: its slot in the
/// chunk's wall arrays and the geometry its result records.
#[derive(Clone, Copy, Debug, Default)]
struct QueuedWallContact {
    slot: usize,
    overlap: f64,
    /// Contact point and the arm to it from the particle's centroid (m).
    point: Vector3<f64>,
    arm: Vector3<f64>,
    /// Unit normal from the particle to the wall.
    normal: Vector3<f64>,
    /// The particle's mass, the contact's m* (kg).
    mass: f64,
}

impl QueuedWallContact {
    /// The contact's result record for the law's answer `f`.
    #[inline(always)]
    fn result(&self, f: &LaneForce) -> PairResult {
        PairResult {
            force: f.force,
            torque_i: self.arm.cross(&f.force),
            torque_j: Vector3::zeros(),
            overlap: self.overlap,
            normal_force: f.normal_force,
            tangential_force: f.tangential_force,
            normal_stiffness: f.normal_stiffness,
            mass_effective: self.mass,
            point: self.point,
            normal: self.normal,
        }
    }
}

/// What the particle–wall contact loop reads (`DemSystem::wall_forces`).
struct WallLoop<'a> {
    bodies: &'a [ContactBody],
    poses: &'a [EllipsoidPose],
    walls: &'a [Wall],
    /// `laws[w * n_materials + material]`.
    laws: &'a [PairLaw],
    n_materials: usize,
    dt: f64,
    record_energy: bool,
    /// The overlap guard's threshold (m) and every particle's semi-axes,
    /// for the contacts added onto the particles (`add_wall_contact`).
    guard: (f64, &'a [Vector3<f64>]),
    /// The near-wall marks (open space); in a periodic cell every particle
    /// visits every wall (`every_wall`).
    near: Option<&'a NearWalls>,
    every_wall: u64,
}

/// The wall loop's slots (`wall_history`, `wall_results`, `wall_energy`)
/// and contact masks (`wall_touching`), out of the system.
pub(super) struct WallBuffers {
    history: Vec<Vector3<f64>>,
    result: Vec<PairResult>,
    energy: Vec<ContactEnergy>,
    touching: Vec<u64>,
}

/// A wall chunk's share of the particle sums, for a wall loop that adds
/// its contacts onto them: the force and torque of its particles, its
/// gather chunk's summary and wall sums.
struct ParticleSums<'s> {
    force: &'s mut [Vector3<f64>],
    torque: &'s mut [Vector3<f64>],
    summary: &'s mut GatherSummary,
    walls: &'s mut [WallSums],
}

/// A wall chunk's history, result and energy slots (from its first
/// particle's first wall on).
type WallSlots<'s> = (
    &'s mut [Vector3<f64>],
    &'s mut [PairResult],
    &'s mut [ContactEnergy],
);

/// The wall law's lanes and the contacts queued in them.
type QueuedLanes = (LawLanes, [QueuedWallContact; LAW_LANES]);

impl WallLoop<'_> {
    /// The wall contacts of wall chunk c (particles from c·WALL_CHUNK on,
    /// `touching` their masks, `slots` their slots), added onto the
    /// chunk's particle sums when there are `sums`. Without the audit the
    /// law runs in lanes, a batch at a time (`contact::law_lanes`; each
    /// contact writes its own slots, so the order does not matter).
    fn chunk(
        &self,
        c: usize,
        (history, result, energy): WallSlots<'_>,
        touching: &mut [u64],
        mut sums: Option<ParticleSums<'_>>,
    ) {
        let mut lanes = (
            LawLanes::default(),
            [QueuedWallContact::default(); LAW_LANES],
        );
        let first = c * WALL_CHUNK;
        let mut slots = (&mut *history, &mut *result, &mut *energy);
        let sums = &mut sums;
        match self.near {
            // Most particles are far from every wall: the candidates alone
            // can touch one (`near_walls`).
            Some(marks) => {
                for &i in marks.candidates_in(first..first + touching.len()) {
                    let (i, near) = (i as usize, marks.near[i as usize]);
                    let touching = &mut touching[i - first];
                    let masks = (near, touching);
                    self.particle((i, first), masks, (&mut slots, sums), &mut lanes);
                }
            }
            None => {
                for (offset, touching) in touching.iter_mut().enumerate() {
                    let (i, masks) = (first + offset, (self.every_wall, touching));
                    self.particle((i, first), masks, (&mut slots, sums), &mut lanes);
                }
            }
        }
        self.laws_in_lanes(&mut lanes, (history, result), (first, sums));
    }

    /// The wall contacts of particle i (of the wall chunk from particle
    /// `first` on) with the walls of `near` or of its contact bits
    /// `touching`: a contact found is queued in `lanes` (the law run when
    /// they are full, the results delivered into the slots and onto the
    /// chunk's particle sums `sums` if there are any) or, with the audit,
    /// evaluated at once; a contact that has ended is cleared; `touching`
    /// becomes the walls touched.
    #[inline(always)]
    fn particle(
        &self,
        (i, first): (usize, usize),
        (near, touching): (u64, &mut u64),
        ((history, result, energy), sums): (&mut WallSlots<'_>, &mut Option<ParticleSums<'_>>),
        lanes: &mut QueuedLanes,
    ) {
        // a wall neither near nor touched has no contact to find or to clear
        if near | *touching == 0 {
            return;
        }
        let n_walls = self.walls.len();
        let offset = i - first;
        let body = &self.bodies[i];
        let mut mask = 0u64;
        for w in walls_in(near | *touching, n_walls) {
            let wall = &self.walls[w];
            let slot = offset * n_walls + w;
            let geometry = if body.sphere {
                sphere_wall(body, wall)
            } else {
                ellipsoid_wall(&self.poses[i], wall)
            };
            let Some((overlap, point, arm, radius_effective)) = geometry else {
                if *touching & wall_bit(w) != 0 {
                    history[slot] = Vector3::zeros();
                    result[slot] = PairResult::default();
                }
                continue;
            };
            mask |= wall_bit(w);
            // Body A = particle, body B = wall; normal from A to B.
            let n = -wall.normal;
            let velocity_particle = body.velocity + body.angular_velocity.cross(&arm);
            let kinematics = ContactKinematics {
                overlap,
                normal: n,
                relative_velocity: wall.velocity_at(&point) - velocity_particle,
                radius_effective,
                mass_effective: body.mass,
                previous_overlap: result[slot].overlap,
            };
            let law = &self.laws[w * self.n_materials + body.material as usize];
            let contact = QueuedWallContact {
                slot,
                overlap,
                point,
                arm,
                normal: n,
                mass: body.mass,
            };
            if self.record_energy {
                let f = hertz_mindlin(&kinematics, law, &mut history[slot], self.dt);
                result[slot] = contact.result(&LaneForce::of(&f, history[slot]));
                energy[slot] = f.energy();
                continue;
            }
            let (law_lanes, queued) = &mut *lanes;
            queued[law_lanes.load(&kinematics, law, &history[slot])] = contact;
            if law_lanes.is_full() {
                self.laws_in_lanes(lanes, (history, result), (first, sums));
            }
        }
        *touching = mask;
    }

    /// Run the law on the contacts waiting in the lanes (queued lane by
    /// lane) and write their springs and results into the chunk's
    /// `history` and `result` slots, and, when there are particle sums
    /// (of the chunk from particle `first` on), add each onto them in
    /// queue order; the lanes are empty afterwards.
    fn laws_in_lanes(
        &self,
        (lanes, queued): &mut QueuedLanes,
        (history, result): (&mut [Vector3<f64>], &mut [PairResult]),
        (first, sums): (usize, &mut Option<ParticleSums<'_>>),
    ) {
        if lanes.is_empty() {
            return;
        }
        lanes.run(self.dt);
        let n_walls = self.walls.len();
        for (lane, contact) in queued.iter().enumerate().take(lanes.len()) {
            let f = lanes.result(lane);
            history[contact.slot] = f.spring;
            let r = contact.result(&f);
            match sums {
                // (the result slot is not written: its 160 bytes were the
                // largest cost of a wall contact, `wall_results_stale`)
                Some(sums) => {
                    let (offset, w) = (contact.slot / n_walls, contact.slot % n_walls);
                    let guard = (self.guard.0, &self.guard.1[first + offset]);
                    let sums_of = (
                        &mut sums.force[offset],
                        &mut sums.torque[offset],
                        &mut sums.walls[w],
                    );
                    let slot = first * n_walls + contact.slot;
                    add_wall_contact(&r, slot, guard, sums_of, sums.summary);
                }
                None => result[contact.slot] = r,
            }
        }
        lanes.clear();
    }
}

/// Ellipsoid against a wall: the exact support-point contact.
#[inline]
fn ellipsoid_wall(pose: &EllipsoidPose, wall: &Wall) -> Option<WallGeometry> {
    ellipsoid_plane_contact(pose, &wall.point, &wall.normal).map(|c| {
        (
            c.overlap,
            c.point,
            c.point - pose.center,
            c.radius_effective,
        )
    })
}

/// The coordinate axis a unit normal lies along, with its sign.
pub fn axis_of(normal: &Vector3<f64>) -> Option<(usize, f64)> {
    (0..3).find_map(|k| {
        let others = (0..3).filter(|&m| m != k).all(|m| normal[m].abs() < 1e-12);
        (others && normal[k].abs() > 0.0).then(|| (k, normal[k].signum()))
    })
}

impl DemSystem {
    /// A system with the given particles, materials and walls, each pair of
    /// materials using the friction and damping of the one listed first in
    /// `materials`, whichever body of a pair is the first (a re-sort may
    /// swap them); walls: the particle material's `wall_friction`. No
    /// gravity, no background
    /// damping, skin 0.25 r_min. For programmatic set-ups (bench, tests);
    /// configs go through `config::build`.
    pub fn new(
        particles: Particles,
        materials: Vec<Material>,
        walls: Vec<Wall>,
        dt: f64,
    ) -> DemSystem {
        let n_materials = materials.len();
        let mut pair_laws = Vec::with_capacity(n_materials * n_materials);
        for (i, a) in materials.iter().enumerate() {
            for (j, b) in materials.iter().enumerate() {
                let first = &materials[i.min(j)];
                pair_laws.push(PairLaw::new(a, b, first.friction, first.damping));
            }
        }
        let mut wall_laws = Vec::new();
        for wall in &walls {
            for m in &materials {
                let friction = wall.friction.unwrap_or(m.wall_friction);
                wall_laws.push(PairLaw::new(
                    m,
                    &materials[wall.material],
                    friction,
                    m.damping,
                ));
            }
        }
        let skin = 0.25 * particles.min_radius();
        let mut lower = Vector3::repeat(f64::INFINITY);
        let mut upper = Vector3::repeat(f64::NEG_INFINITY);
        for x in &particles.position {
            lower = lower.inf(x);
            upper = upper.sup(x);
        }
        let margin = 10.0 * (upper - lower).max().max(1.0);
        let mut system = DemSystem {
            particles,
            materials,
            pair_laws,
            wall_laws,
            walls,
            loads: Vec::new(),
            gravity: Vector3::zeros(),
            background_damping: 0.0,
            dt,
            force_dt: false,
            step: 0,
            time: 0.0,
            neighbours: NeighbourList::new(skin),
            contacts: PairContacts::default(),
            wall_history: Vec::new(),
            wall_results: Vec::new(),
            wall_results_stale: false,
            wall_energy: Vec::new(),
            wall_touching: Vec::new(),
            near_walls: NearWalls::default(),
            bodies: Vec::new(),
            gather_scratch: GatherScratch::default(),
            drift_pending: false,
            drifted_ahead: None,
            accelerations_stale: false,
            state_in_records: false,
            domain: (
                lower - Vector3::repeat(margin),
                upper + Vector3::repeat(margin),
            ),
            energy_budget: 0.0,
            poses: Vec::new(),
            periodic: None,
            energy: EnergyAudit::default(),
        };
        system.initialise();
        system
    }

    /// Forget velocities, accelerations and contact history (a packing
    /// restarted "from rest, without history"), keeping positions and the
    /// re-sort policy.
    pub fn reset_motion(&mut self) {
        let p = &mut self.particles;
        for i in 0..p.len() {
            p.velocity[i] = Vector3::zeros();
            p.angular_velocity[i] = Vector3::zeros();
            p.acceleration[i] = Vector3::zeros();
            p.angular_acceleration[i] = Vector3::zeros();
        }
        self.accelerations_stale = false;
        self.drift_pending = false;
        self.step = 0;
        self.time = 0.0;
        self.initialise();
        self.contacts = PairContacts::default();
        let list = &self.neighbours;
        self.neighbours = NeighbourList::new(list.skin).sorting_every(list.sort_every);
        // (what is kept per list is keyed by the build count, which starts
        // again: the next list, re-sorted, may have the same count)
        self.near_walls = NearWalls::default();
        self.gather_scratch = GatherScratch::default();
    }
}
