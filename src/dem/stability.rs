//! Explicit stability of each particle against the sum of its contacts.
//!
//! The per-contact limit of `system::accumulate` (Δt ≤ 0.3 · 2 sqrt(m*/k_n)
//! for the stiffest contact) ignores two things that matter in a stiff,
//! heavily damped packing: a particle feels the *sum* of its contacts, and
//! the viscous normal damping `c_n = 2 ξ_n sqrt(m* k_n)` is explicit (it uses
//! the half-step velocity `v_{n−1/2}`).
//!
//! For one degree of freedom `m ẍ = −k x − c ẋ` the scheme of eq. (29),
//! `v_{n+1/2} = v_{n−1/2} + Δt (−k x_n − c v_{n−1/2})/m`,
//! `x_{n+1} = x_n + Δt v_{n+1/2}`, has the amplification matrix
//! `[[1 − A, 1 − B], [−A, 1 − B]]` in `(x, Δt v)`, with
//! `A = Δt² k/m`, `B = Δt c/m`: trace `2 − A − B`, determinant `1 − B`.
//! By the Jury conditions it is stable iff `B ≤ 2` and `A + 2B ≤ 4`
//! (for a single contact on a fixed body, `B = 2ξ sqrt(A)`, this is the
//! known `Δt ≤ (2/ω)(sqrt(1+ξ²) − ξ)`). For a particle whose neighbours are
//! held fixed, its contacts add: with `g = (n, r × n)` the normal direction
//! of contact c in the particle's 6 degrees of freedom (r the arm from the
//! centroid to the contact point), the mass-normalised stiffness is
//! `Σ_c k_c M^{-1/2} g gᵀ M^{-1/2}`, whose largest eigenvalue is at most its
//! trace `Σ_c k_c w_c`, `w_c = 1/m + (r × n)ᵀ J⁻¹ (r × n)` (1/kg); the same
//! holds for the damping. So
//!
//! `A_p = Δt² Σ_c k_c w_c`,  `B_p = Δt Σ_c c_c w_c`
//!
//! bound the particle's own modes from above. A run stops when
//! `A_p + 2 B_p` exceeds [`PARTICLE_STABILITY_LIMIT`] = 3.6, 10 % below the
//! limit 4. The margin is small on purpose: the trace over-estimates the
//! largest mode when the contacts of a grain point in different directions
//! (in the oedometer below, overlaps did not oscillate yet at a measure of
//! 4.7 and did at 5.7), and the paper's own settings (dt = 5e-7 s, ξ = 0.85)
//! put grains of a bed at rest under gravity at ~2 (`rve/impact.toml`).
//!
//! Why it matters (issue 4): in the 200-ellipsoid oedometer at 2.5 MPa
//! (dt = 5e-7 s, ξ = 0.85) every single contact passed the per-contact limit
//! (ω Δt ≈ 0.55), but small grains with five stiff contacts reached
//! `B_p ≈ 2.8`, `A_p + 2 B_p ≈ 6`: their contact overlaps then alternated
//! by ±1e-6 m from one step to the next (the period-2 mode of an unstable
//! explicit damper), the kinetic energy grew ×30 within 3,000 steps and the
//! jammed packing collapsed from Z = 4.1 to Z = 1.3 while the top wall kept
//! moving down. The narrow phase was exact throughout (normals turned
//! ≲ 1e-3 rad per step, overlaps far inside its validity range).

use super::boundary::wall::wall_bit;
use super::broadphase::NeighbourList;
use super::contact::PairResult;
use super::material::PairLaw;
use super::system::DemSystem;
use crate::error::{FexdemError, Result};
use nalgebra::Vector3;
use rayon::prelude::*;

/// Largest `A_p + 2 B_p` of a particle (see the module doc; the scheme is
/// unstable beyond 4).
pub const PARTICLE_STABILITY_LIMIT: f64 = 3.6;
/// Steps between checks (step 0, the given configuration, is checked):
/// stiffness and damping change slowly compared with the growth of an
/// unstable mode (thousands of steps in the oedometer: ×30 in 3,000
/// steps, so ×1.07 over 64). A check reads every contact result once
/// (5.3 ms for 30,000 spheres on one thread, 1.3 steps), and a step that
/// checks must write the pair results (`DemSystem::step_without_pair_results`),
/// so every 16 steps it cost 8 % of the run and every 64 steps 2 %
/// (BENCHMARKS.md).
pub const CHECK_EVERY: u64 = 64;

/// Stability sums of one particle: `Σ k w` (1/s²) and `Σ c w` (1/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StabilitySums {
    pub stiffness: f64,
    pub damping: f64,
    pub contacts: u32,
}

impl StabilitySums {
    /// `A_p + 2 B_p` at the step `dt` (s).
    pub fn measure(&self, dt: f64) -> f64 {
        dt * dt * self.stiffness + 2.0 * dt * self.damping
    }

    /// The largest Δt (s) with `A_p + 2 B_p ≤ limit`: the positive root of
    /// `Δt² Σkw + 2 Δt Σcw = limit`.
    pub fn largest_step(&self, limit: f64) -> f64 {
        let (a, b) = (self.stiffness, self.damping);
        if a <= 0.0 {
            return if b > 0.0 {
                limit / (2.0 * b)
            } else {
                f64::INFINITY
            };
        }
        (limit / ((b * b + a * limit).sqrt() + b)).max(0.0)
    }
}

/// `w = 1/m + (r × n)ᵀ J⁻¹ (r × n)` (1/kg) of particle `i` for a normal
/// force along `normal` applied at the arm `arm` = contact point − centroid
/// (in a periodic cell, from the image of the centroid the contact sees).
fn normal_mobility(system: &DemSystem, i: usize, arm: &Vector3<f64>, normal: &Vector3<f64>) -> f64 {
    let p = &system.particles;
    let lever = arm.cross(normal);
    let inertia = p.inertia[i];
    if inertia.x == inertia.y && inertia.y == inertia.z {
        // isotropic (a sphere): J⁻¹ = 1/I in every frame
        return 1.0 / p.mass[i] + lever.norm_squared() / inertia.x;
    }
    let body = p.orientation[i].inverse_transform_vector(&lever);
    1.0 / p.mass[i]
        + body.x * body.x / inertia.x
        + body.y * body.y / inertia.y
        + body.z * body.z / inertia.z
}

/// Stability sums of every particle from this step's contact results
/// (fixed particles get zero).
pub fn stability_sums(system: &DemSystem) -> Vec<StabilitySums> {
    let neighbours = indexed(system);
    (0..system.particles.len())
        .into_par_iter()
        .map(|m| particle_sums(system, &neighbours, m))
        .collect()
}

/// The system's neighbour list indexed by particle (a copy only when it is
/// not, after a restart).
fn indexed(system: &DemSystem) -> std::borrow::Cow<'_, NeighbourList> {
    let n = system.particles.len();
    if system.neighbours.is_indexed(n) {
        return std::borrow::Cow::Borrowed(&system.neighbours);
    }
    let mut list = system.neighbours.clone();
    list.index_by_particle(n);
    std::borrow::Cow::Owned(list)
}

/// The sums of particle m, its contacts taken in list order (pairs where
/// it is the second body, then the first, then its walls: the order of a
/// serial pass over the list, so the same for any thread count).
fn particle_sums(system: &DemSystem, neighbours: &NeighbourList, m: usize) -> StabilitySums {
    let p = &system.particles;
    let mut sums = StabilitySums::default();
    if p.fixed[m] {
        return sums;
    }
    let n_materials = system.materials.len();
    let mut add = |law: &PairLaw, r: &PairResult, arm: &Vector3<f64>| {
        let c = 2.0 * law.normal_damping_ratio * (r.mass_effective * r.normal_stiffness).sqrt();
        let w = normal_mobility(system, m, arm, &r.normal);
        sums.stiffness += r.normal_stiffness * w;
        sums.damping += c * w;
        sums.contacts += 1;
    };
    let pair_law = |k: usize| {
        let (i, j) = (neighbours.pair_i[k] as usize, neighbours.pair_j[k] as usize);
        &system.pair_laws[p.material[i] * n_materials + p.material[j]]
    };
    let results = &system.contacts.results();
    let touching = &system.contacts.touching;
    let is_touching = |k: usize| touching.get(k).copied().unwrap_or(results[k].overlap > 0.0);
    for &k in neighbours.pairs_as_second(m) {
        let k = k as usize;
        let r = &results[k];
        if is_touching(k) {
            // the arm of j runs from its image x_i + branch (x_j itself
            // without a periodic cell) to the contact point
            let i = neighbours.pair_i[k] as usize;
            let arm = r.point - p.position[i] - system.branch_vector(k);
            add(pair_law(k), r, &arm);
        }
    }
    for k in neighbours.pairs_as_first(m) {
        let r = &results[k];
        if is_touching(k) {
            add(pair_law(k), r, &(r.point - p.position[m]));
        }
    }
    let n_walls = system.walls.len();
    // walls this particle does not touch are skipped by its mask (all
    // walls when the masks are not set up, after a restart)
    let mask = system.wall_touching.get(m).copied().unwrap_or(u64::MAX);
    for w in 0..n_walls {
        if mask & wall_bit(w) == 0 {
            continue;
        }
        let r = &system.wall_results()[m * n_walls + w];
        if r.overlap > 0.0 {
            let law = &system.wall_laws[w * n_materials + p.material[m]];
            add(law, r, &(r.point - p.position[m]));
        }
    }
    sums
}

/// Stop the run when a particle is beyond [`PARTICLE_STABILITY_LIMIT`]
/// (unless `force_dt`), naming it, its sums and the largest safe Δt.
pub fn check_particle_stability(system: &DemSystem) -> Result<()> {
    if system.force_dt {
        return Ok(());
    }
    let dt = system.dt;
    let neighbours = indexed(system);
    // The largest measure, the last particle of a tie (`Iterator::max_by`),
    // without a vector of all sums.
    let worst = (0..system.particles.len())
        .into_par_iter()
        .map(|i| {
            let s = particle_sums(system, &neighbours, i);
            (i, s, s.measure(dt))
        })
        .reduce_with(|a, b| if b.2.total_cmp(&a.2).is_ge() { b } else { a });
    match worst {
        Some((i, s, measure)) if measure > PARTICLE_STABILITY_LIMIT => {
            Err(FexdemError::Simulation(format!(
                "step {}: particle {} is beyond the explicit stability limit: its {} contacts give A = dt² Σ k_n w = {:.3}, B = dt Σ c_n w = {:.3} (c_n = 2 ξ_n sqrt(m* k_n) the normal damping, w = 1/m + (r×n)·J⁻¹(r×n)), A + 2B = {measure:.3} > {PARTICLE_STABILITY_LIMIT} (the central-difference scheme with the half-step damping velocity is unstable beyond 4). Reduce [run] dt to at most {:.3e} s (or the damping ratio), or set force_dt = true",
                system.step,
                system.particles.id_of(i),
                s.contacts,
                dt * dt * s.stiffness,
                dt * s.damping,
                s.largest_step(PARTICLE_STABILITY_LIMIT),
            )))
        }
        _ => Ok(()),
    }
}
