//! The energy audit of the DEM engine: where the energy of an RVE comes
//! from and where it goes, one update per time step, written to
//! `history.csv`.
//!
//! The balance, every term in joules, at the force instant n:
//!
//! `E_kin + E_el − E_kin0 − E_el0 = W_walls + W_loads + W_gravity + W_cell
//!  − D_damping − D_friction − D_background`,
//!
//! * `E_kin = Σ ½ m |v_n|² + ½ ω_n · J ω_n` with the synchronous velocities
//!   of the force instant (`DemSystem::velocity_now`; the fluctuating ṽ in a
//!   periodic cell);
//! * `E_el = Σ_contacts (8/15) E* sqrt(R*) δ^{5/2} + |F_s|²/(2 k_t)` (Hertz
//!   plus the tangential spring, walls included);
//! * the works and the viscous dissipations are integrals of a power,
//!   evaluated at the force instants with the synchronous velocities:
//!   `P_walls = −Σ_w F_w · v_w` (F_w the force of the particles on wall w,
//!   v_w the wall's synchronous velocity, the mean of the two half-step
//!   velocities), `P_loads = Σ F · v + T · ω`, `P_gravity = Σ m g · v`,
//!   `P_cell = Σ_c f_c · (L l_c)` (`tests/dem_periodic_energy.rs`),
//!   `P_damping = Σ_c F_d · v_rel` (F_d the viscous part of the contact
//!   force on the first body, v_rel the velocity of the second body's contact
//!   point minus the first's), `P_background = α Σ (m |v|² + ω · J ω)`
//!   (eq. 29);
//! * `D_friction = Σ_steps Σ_c ½ (F_s,old + F_t) · Δs`, the Coulomb force
//!   (mean over the step) times the slip increment of the step
//!   (`hertz_mindlin`).
//!
//! **Rule.** A power P is accumulated by the trapezoidal rule over each step,
//! `W += ½ (P_{n−1} + P_n) Δt`. This is the rule under which the leapfrog
//! balances the synchronous kinetic energy: by eq. (29) the half-step kinetic
//! energy changes by exactly `F_n · v_n Δt` over `[n−½, n+½]`, and
//! `K_n = K_{n+½} − ½ F_n · v_n Δt − m |a_n|² Δt²/8`; so the balance closes
//! up to a bounded O(Δt²) term, without drift. The friction work is a sum of
//! per-step works over `[n−1, n]`, the same window.
//!
//! `energy_balance_error` is the left side minus the right side divided by
//! the largest magnitude any of the terms has reached so far.
//!
//! Known non-closure (by the law, not the audit): the incremental Mindlin
//! spring with `k_t ∝ sqrt(δ)` is not a potential — at a fixed spring force,
//! a change of overlap changes `|F_s|²/(2k_t)` without work — so with
//! friction the balance closes only to that (small) amount.
//!
//! Contact sums are reduced in fixed chunks of the contact list and then in
//! chunk order, so the audit is bit-identical for any thread count.

use super::system::DemSystem;
use nalgebra::Vector3;
use rayon::prelude::*;

/// Contacts per parallel task of the contact sums.
const CONTACT_CHUNK: usize = 4096;

/// Column names the audit adds to `history.csv`, in order.
pub const ENERGY_COLUMNS: [&str; 10] = [
    "energy_kinetic",
    "energy_elastic",
    "work_walls",
    "work_loads",
    "work_gravity",
    "work_cell",
    "dissipated_damping",
    "dissipated_friction",
    "dissipated_background",
    "energy_balance_error",
];

/// Powers (W) at one force instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct Powers {
    walls: f64,
    loads: f64,
    gravity: f64,
    cell: f64,
    damping: f64,
    background: f64,
}

/// Contact sums of one force instant.
#[derive(Clone, Copy, Debug, Default)]
struct ContactSums {
    elastic: f64,
    friction_work: f64,
    damping_power: f64,
    cell_power: f64,
}

impl ContactSums {
    fn add(self, o: ContactSums) -> ContactSums {
        ContactSums {
            elastic: self.elastic + o.elastic,
            friction_work: self.friction_work + o.friction_work,
            damping_power: self.damping_power + o.damping_power,
            cell_power: self.cell_power + o.cell_power,
        }
    }
}

/// The running energy balance of one DEM system (J). Start: the first
/// [`EnergyAudit::update`] after `DemSystem::initialise`. Serialised with
/// the system (checkpoints), so a restart continues the balance.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct EnergyAudit {
    /// Switched off (its columns are then NaN): the per-step sums cost
    /// about a third of a step, so `fexdem bench` and the RVEs at Gauss
    /// points, whose balance nobody reads, skip them.
    #[serde(default)]
    pub disabled: bool,
    /// The audit has its initial state.
    pub started: bool,
    pub kinetic_initial: f64,
    pub elastic_initial: f64,
    pub kinetic: f64,
    pub elastic: f64,
    pub work_walls: f64,
    pub work_loads: f64,
    pub work_gravity: f64,
    pub work_cell: f64,
    pub dissipated_damping: f64,
    pub dissipated_friction: f64,
    pub dissipated_background: f64,
    /// Largest magnitude of any term so far (J).
    pub reference: f64,
    previous: Powers,
    /// Wall velocities of the previous update (the half step before n).
    wall_velocity: Vec<Vector3<f64>>,
    /// Per-chunk contact sums, reused from step to step.
    #[serde(skip)]
    partial: Vec<ContactSums>,
    /// Per-chunk particle sums (gravity power, twice the kinetic energy), reused.
    #[serde(skip)]
    particle_partial: Vec<(f64, f64)>,
}

impl EnergyAudit {
    /// Take the state of `system` at its force instant (after the kick) into
    /// the balance: accumulate the step since the previous update.
    pub fn update(&mut self, system: &DemSystem) {
        if self.disabled {
            return;
        }
        let mut partial = std::mem::take(&mut self.partial);
        let contacts = contact_sums(system, self, &mut partial);
        self.partial = partial;
        let mut particle_partial = std::mem::take(&mut self.particle_partial);
        let (powers, kinetic) = self.powers(system, &contacts, &mut particle_partial);
        self.particle_partial = particle_partial;
        self.kinetic = kinetic;
        self.elastic = contacts.elastic;
        if self.started {
            let dt = system.dt;
            let trapezoid = |a: f64, b: f64| 0.5 * (a + b) * dt;
            let p = &self.previous;
            self.work_walls += trapezoid(p.walls, powers.walls);
            self.work_loads += trapezoid(p.loads, powers.loads);
            self.work_gravity += trapezoid(p.gravity, powers.gravity);
            self.work_cell += trapezoid(p.cell, powers.cell);
            self.dissipated_damping += trapezoid(p.damping, powers.damping);
            self.dissipated_background += trapezoid(p.background, powers.background);
            self.dissipated_friction += contacts.friction_work;
        } else {
            self.kinetic_initial = self.kinetic;
            self.elastic_initial = self.elastic;
            self.started = true;
        }
        self.previous = powers;
        self.wall_velocity.clear();
        self.wall_velocity
            .extend(system.walls.iter().map(|w| w.velocity));
        self.reference = self
            .terms()
            .iter()
            .fold(self.reference, |r, t| r.max(t.abs()));
    }

    /// Every term of the balance, signed as in the module doc's left side.
    fn terms(&self) -> [f64; 11] {
        [
            self.kinetic,
            self.elastic,
            -self.kinetic_initial,
            -self.elastic_initial,
            -self.work_walls,
            -self.work_loads,
            -self.work_gravity,
            -self.work_cell,
            self.dissipated_damping,
            self.dissipated_friction,
            self.dissipated_background,
        ]
    }

    /// `(E_kin + E_el − E_kin0 − E_el0 − W + D) / max(reference, tiny)`.
    pub fn balance_error(&self) -> f64 {
        self.terms().iter().sum::<f64>() / self.reference.max(f64::MIN_POSITIVE)
    }

    /// The values of [`ENERGY_COLUMNS`], in order.
    pub fn history_values(&self) -> [f64; 10] {
        if self.disabled {
            return [f64::NAN; 10];
        }
        [
            self.kinetic,
            self.elastic,
            self.work_walls,
            self.work_loads,
            self.work_gravity,
            self.work_cell,
            self.dissipated_damping,
            self.dissipated_friction,
            self.dissipated_background,
            self.balance_error(),
        ]
    }

    /// The powers of walls, loads, gravity, cell, damping and background
    /// damping at the force instant (W), and the synchronous kinetic energy
    /// (J), translation plus rotation, in the same pass over the particles.
    fn powers(
        &self,
        system: &DemSystem,
        contacts: &ContactSums,
        partial: &mut Vec<(f64, f64)>,
    ) -> (Powers, f64) {
        let (gravity, twice_kinetic) = particle_powers(system, partial);
        let loads = system
            .loads
            .iter()
            .map(|l| {
                l.force.dot(&system.velocity_now(l.particle))
                    + l.torque().dot(&system.angular_velocity_now(l.particle))
            })
            .sum();
        let walls = (0..system.walls.len())
            .map(|w| {
                -system.walls[w]
                    .force
                    .dot(&self.wall_velocity_now(system, w))
            })
            .sum();
        let powers = Powers {
            walls,
            loads,
            gravity,
            cell: contacts.cell_power,
            damping: contacts.damping_power,
            background: system.background_damping * twice_kinetic,
        };
        (powers, 0.5 * twice_kinetic)
    }

    /// Synchronous velocity of wall w: the mean of the velocity it moved
    /// with into this instant and the one it leaves with (m/s).
    fn wall_velocity_now(&self, system: &DemSystem, w: usize) -> Vector3<f64> {
        let now = system.walls[w].velocity;
        match self.wall_velocity.get(w) {
            Some(before) if self.started => 0.5 * (before + now),
            _ => now,
        }
    }
}

/// Gravity power Σ m g·v (W) and twice the kinetic energy Σ (m v² + ω·Jω)
/// (J) of the free particles at the force instant, summed per chunk of
/// [`CONTACT_CHUNK`] particles and then over the chunks in order (the same
/// sums for any thread count).
fn particle_powers(system: &DemSystem, partial: &mut Vec<(f64, f64)>) -> (f64, f64) {
    let p = &system.particles;
    let chunk_sums = |c: usize| {
        let end = ((c + 1) * CONTACT_CHUNK).min(p.len());
        (c * CONTACT_CHUNK..end)
            .filter(|&i| !p.fixed[i])
            .map(|i| {
                let v = system.velocity_now(i);
                let w = system.angular_velocity_now(i);
                (
                    p.mass[i] * system.gravity.dot(&v),
                    p.mass[i] * v.norm_squared() + 2.0 * rotational_energy(system, i, &w),
                )
            })
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    };
    (0..p.len().div_ceil(CONTACT_CHUNK))
        .into_par_iter()
        .map(chunk_sums)
        .collect_into_vec(partial);
    partial
        .iter()
        .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
}

/// `½ ω · J ω` of particle i at the angular velocity `w` (J).
fn rotational_energy(system: &DemSystem, i: usize, w: &Vector3<f64>) -> f64 {
    let p = &system.particles;
    if p.is_sphere(i) {
        return 0.5 * p.inertia[i].x * w.norm_squared();
    }
    let body = p.orientation[i].inverse_transform_vector(w);
    0.5 * body.component_mul(&p.inertia[i]).dot(&body)
}

/// Velocity of the material point of particle i at `arm` from its centroid
/// at the force instant (m/s; fluctuating in a periodic cell).
fn point_velocity(system: &DemSystem, i: usize, arm: &Vector3<f64>) -> Vector3<f64> {
    system.velocity_now(i) + system.angular_velocity_now(i).cross(arm)
}

/// Elastic energy, friction work, damping and cell power of all touching
/// pairs and wall contacts; `partial` holds the per-chunk sums (reused, so
/// no allocation once it has grown).
fn contact_sums(
    system: &DemSystem,
    audit: &EnergyAudit,
    partial: &mut Vec<ContactSums>,
) -> ContactSums {
    let results = &system.contacts.results();
    let n_chunks = results.len().div_ceil(CONTACT_CHUNK);
    let chunk_sums = |c: usize| {
        let end = ((c + 1) * CONTACT_CHUNK).min(results.len());
        (c * CONTACT_CHUNK..end)
            .map(|k| pair_sums(system, k))
            .fold(ContactSums::default(), ContactSums::add)
    };
    partial.clear();
    if n_chunks > 1 {
        partial.par_extend((0..n_chunks).into_par_iter().map(chunk_sums));
    } else {
        partial.extend((0..n_chunks).map(chunk_sums));
    }
    let pairs = partial
        .iter()
        .fold(ContactSums::default(), |a, b| a.add(*b));
    let n_walls = system.walls.len();
    let walls = system
        .wall_results()
        .iter()
        .enumerate()
        .filter(|(_, r)| r.overlap > 0.0)
        .map(|(slot, r)| {
            let (i, w) = (slot / n_walls, slot % n_walls);
            let e = &system.wall_energy[slot];
            let arm = r.point - system.particles.position[i];
            let wall_velocity = audit.wall_velocity_now(system, w);
            let relative = wall_velocity - point_velocity(system, i, &arm);
            ContactSums {
                elastic: e.elastic_energy,
                friction_work: e.friction_work,
                damping_power: e.damping_force.dot(&relative),
                cell_power: 0.0,
            }
        })
        .fold(ContactSums::default(), ContactSums::add);
    pairs.add(walls)
}

/// The sums of pair k of the neighbour list (zero when not touching).
fn pair_sums(system: &DemSystem, k: usize) -> ContactSums {
    if !system.contacts.touching.get(k).copied().unwrap_or(false) {
        return ContactSums::default();
    }
    let r = &system.contacts.results()[k];
    let (i, j) = (
        system.neighbours.pair_i[k] as usize,
        system.neighbours.pair_j[k] as usize,
    );
    let branch = system.branch_vector(k);
    let arm_i = r.point - system.particles.position[i];
    let arm_j = arm_i - branch;
    let mut relative = point_velocity(system, j, &arm_j) - point_velocity(system, i, &arm_i);
    let mut cell_power = 0.0;
    if let Some(cell) = &system.periodic {
        let affine = cell.velocity_gradient * branch;
        relative += affine;
        cell_power = r.force.dot(&affine);
    }
    let e = &system.contacts.energy[k];
    ContactSums {
        elastic: e.elastic_energy,
        friction_work: e.friction_work,
        damping_power: e.damping_force.dot(&relative),
        cell_power,
    }
}
