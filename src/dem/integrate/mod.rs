//! Time integration: the central-difference scheme with background
//! damping α of the paper, eq. (29), for translation and rotation:
//!
//! `v_{n+1/2} = (1 − αΔt/2)/(1 + αΔt/2) · v_{n−1/2} + Δt/(1 + αΔt/2) · M⁻¹ F_n`,
//! `x_{n+1} = x_n + Δt v_{n+1/2}`.
//!
//! `F_n` contains the contact, wall and load forces and gravity `m g`
//! (torques for the rotation; a sphere's inertia is isotropic, so its
//! angular velocity obeys the same scalar form with `I = 2/5 m r²`).
//!
//! The accelerations of step n are stored for the stress module. By eq. (29)
//! the difference quotient `(v_{n+1/2} − v_{n−1/2})/Δt` equals exactly
//! `M⁻¹F_n − α v_n` with `v_n = (v_{n−1/2} + v_{n+1/2})/2`: the force balance
//! of step n (for α = 0, `a_n = F_n/m` to round-off).
//!
//! # Rotation of an ellipsoid (Euler's equations, gyroscopic term)
//!
//! The inertia `J(q) = R(q) diag(I₁, I₂, I₃) R(q)ᵀ` turns with the body, so
//! eq. (29) is applied to the **angular momentum** `L = J ω` (global frame),
//! the continuous law being `dL/dt = T − α L`, i.e. Euler's equations
//! `J dω/dt + ω × J ω = T − α J ω` with the background damping of eq. (29)
//! acting on ω through J (for a sphere this is exactly the scalar form):
//!
//! 1. `L_{n−1/2} = J(q_{n−1/2}) ω_{n−1/2}`, with the half-step orientation
//!    of the previous drift `q_{n−1/2} = exp(−Δt/2 ω_{n−1/2}) q_n`; as that
//!    rotation is about `ω_{n−1/2}` itself, `L_{n−1/2} = Rot(−Δt/2 ω_{n−1/2}) J_n ω_{n−1/2}`.
//! 2. `L_{n+1/2} = (1 − αΔt/2)/(1 + αΔt/2) L_{n−1/2} + Δt/(1 + αΔt/2) T_n` (eq. 29).
//! 3. `ω_{n+1/2}` solves `J(q_{n+1/2}) ω = L_{n+1/2}` with the mid-drift
//!    orientation `q_{n+1/2} = exp(Δt/2 ω) q_n`, i.e. `J_n ω = Rot(−Δt/2 ω) L_{n+1/2}`,
//!    by the fixed-point iteration `ω ← J_n⁻¹ Rot(−Δt/2 ω) L_{n+1/2}`
//!    (contraction factor q ≈ |ω|Δt/2 · I_max/I_min, stopped when its
//!    a-posteriori error bound q/(1 − q) |ω_{k+1} − ω_k| is below 1e-14 |ω|:
//!    one or two iterations in DEM, where |ω|Δt ≲ 1e-4).
//! 4. The drift `q_{n+1} = exp(Δt ω_{n+1/2}) q_n`, renormalised.
//!
//! This is the implicit-midpoint leapfrog for rigid bodies (the leapfrog of
//! Fincham, Mol. Simul. 8 (1992) 165, with its explicit half-step estimate
//! of the orientation replaced by the exact mid-drift orientation, solved
//! iteratively as in Omelyan, Comput. Phys. 12 (1998) 97). It is
//! time-reversible, keeps the central-difference structure (ω at half
//! steps, one force evaluation per step), conserves the global angular
//! momentum of a torque-free body exactly (step 2 with α = 0, T = 0) up to
//! the fixed-point tolerance, and its energy error is bounded, O((|ω|Δt)²),
//! without drift (`tests/dem_ellipsoid_rotation.rs`).
//!
//! The angular acceleration of step n stored for the stress module is that
//! of Euler's equations at the force instant, `J_n dΩ = T_n − α J_n Ω_n − Ω_n × J_n Ω_n`
//! with the synchronous `Ω_n = ω_{n+1/2} − dΩ Δt/2` (what the engine
//! reports as the angular velocity at the force instant), solved by a
//! fixed-point iteration from the difference quotient; so the moment balance
//! of every particle holds at instant n to round-off (the stress identity
//! De Saxcé = modified Nicotᵀ needs exactly this).

use super::contact::body::{BodyConstants, ContactBody};
use super::particles::{ParticleShape, Particles};
use super::shape::rotated_diagonal;
use kick_lanes::{kick_chunk, KickChunk, KickFactors};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use turn_lanes::turn_all;

mod drift_lanes;
mod kick_lanes;
mod record_lanes;
mod rigid_lanes;
mod state_check;
mod turn_lanes;

pub use state_check::StateBounds;

/// Particles per parallel task.
const CHUNK: usize = 1024;
/// Relative change of ω (or dΩ) below which the fixed-point iterations of
/// the rigid-body update stop.
const FIXED_POINT_TOLERANCE: f64 = 1e-14;
/// Iteration cap of those fixed points (reached only when |ω|Δt is not
/// small, where the time step is far too large anyway).
const FIXED_POINT_ITERATIONS: usize = 30;

/// The kick: half-step velocities from the forces of step n (eq. 29) with
/// gravity g (m/s²), background damping α (1/s) and time step Δt (s), and,
/// when `accelerations`, the accelerations of step n (else they are left
/// as they were: only the state at the force instant needs them); and the
/// first particle (lowest index) whose position and new velocities
/// `is_bad(x, v, ω)` flags — the state check of the step, made in the same
/// pass while the velocities are at hand instead of a second pass over all
/// of them.
pub fn kick_watched(
    particles: &mut Particles,
    (gravity, alpha, dt): (Vector3<f64>, f64, f64),
    accelerations: bool,
    bounds: &StateBounds,
) -> Option<usize> {
    let factors = KickFactors::new(gravity, alpha, dt);
    let (reads, _, m) = split_for_integration(particles);
    let (position, orientation) = (&*m.position, &*m.orientation);
    state_chunks(
        m.velocity,
        m.angular_velocity,
        m.acceleration,
        m.angular_acceleration,
    )
    .enumerate()
    .filter_map(|(c, (v, w, a, alpha_dot))| {
        let particles = c * CHUNK..c * CHUNK + v.len();
        let base = particles.start;
        let state = (&mut *v, &mut *w, a, alpha_dot);
        let chunk = reads.chunk(particles.clone(), state, &orientation[particles]);
        kick_chunk(&factors, chunk, accelerations);
        bounds
            .first_bad(&position[base..base + v.len()], v, w)
            .map(|k| base + k)
    })
    .min()
}

/// v, ω, a and dω/dt in chunks of [`CHUNK`] particles, in parallel.
fn state_chunks<'a>(
    velocity: &'a mut [Vector3<f64>],
    angular_velocity: &'a mut [Vector3<f64>],
    acceleration: &'a mut [Vector3<f64>],
    angular_acceleration: &'a mut [Vector3<f64>],
) -> impl IndexedParallelIterator<Item = KickState<'a>> {
    velocity
        .par_chunks_mut(CHUNK)
        .zip(angular_velocity.par_chunks_mut(CHUNK))
        .zip(acceleration.par_chunks_mut(CHUNK))
        .zip(angular_acceleration.par_chunks_mut(CHUNK))
        .map(|(((v, w), a), alpha_dot)| (v, w, a, alpha_dot))
}

/// The arrays the kick and the drift update.
struct KickArrays<'p> {
    position: &'p mut [Vector3<f64>],
    velocity: &'p mut [Vector3<f64>],
    angular_velocity: &'p mut [Vector3<f64>],
    acceleration: &'p mut [Vector3<f64>],
    angular_acceleration: &'p mut [Vector3<f64>],
    orientation: &'p mut [UnitQuaternion<f64>],
}

/// The particle arrays as the kick and the drift use them: what the kick
/// reads, the body records' constants, what the two update.
fn split_for_integration(p: &mut Particles) -> (KickReads<'_>, BodyConstants<'_>, KickArrays<'_>) {
    let Particles {
        position,
        velocity,
        angular_velocity,
        force,
        torque,
        acceleration,
        angular_acceleration,
        mass,
        inertia,
        orientation,
        shape,
        fixed,
        radius,
        material,
        ..
    } = p;
    let reads = KickReads {
        force,
        torque,
        mass,
        inertia,
        shape,
        fixed,
    };
    let constants = BodyConstants {
        radius,
        mass,
        material,
        shape,
        fixed,
    };
    let moving = KickArrays {
        position,
        velocity,
        angular_velocity,
        acceleration,
        angular_acceleration,
        orientation,
    };
    (reads, constants, moving)
}

/// What the kick reads of every particle besides its state.
struct KickReads<'p> {
    force: &'p [Vector3<f64>],
    torque: &'p [Vector3<f64>],
    mass: &'p [f64],
    inertia: &'p [Vector3<f64>],
    shape: &'p [ParticleShape],
    fixed: &'p [bool],
}

impl KickReads<'_> {
    /// The kick's view of particles `range`: their velocities ω and
    /// accelerations `(v, ω, a, dω/dt)` to update, their orientations.
    #[inline]
    fn chunk<'a>(
        &'a self,
        range: std::ops::Range<usize>,
        (velocity, angular_velocity, acceleration, angular_acceleration): KickState<'a>,
        orientation: &'a [UnitQuaternion<f64>],
    ) -> KickChunk<'a> {
        KickChunk {
            velocity,
            angular_velocity,
            acceleration,
            angular_acceleration,
            force: &self.force[range.clone()],
            torque: &self.torque[range.clone()],
            mass: &self.mass[range.clone()],
            inertia: &self.inertia[range.clone()],
            orientation,
            shape: &self.shape[range.clone()],
            fixed: &self.fixed[range],
        }
    }
}

/// A chunk's v, ω, a and dω/dt, as the kick updates them.
type KickState<'a> = (
    &'a mut [Vector3<f64>],
    &'a mut [Vector3<f64>],
    &'a mut [Vector3<f64>],
    &'a mut [Vector3<f64>],
);

/// [`kick_watched`] and then, chunk by chunk while the chunk's state is
/// still in the cache, the next step's [`drift_watched`] (dt is both
/// steps' time step): the same arithmetic in the same order per particle
/// as the two passes one after the other, so the same bits, with one
/// pass over the particles instead of two (their velocities, positions
/// and orientations read from memory once per step, not twice). For a
/// caller that neither reads nor changes anything of the particles
/// between the kick and the next drift (`DemSystem::steps_without_pair_results`).
/// Returns the first particle the state check flags, and whether some
/// particle has moved beyond the watch's bound. A chunk with a flagged
/// particle is not drifted (the message about that particle reports
/// the state the check saw).
pub fn kick_and_drift_watched(
    particles: &mut Particles,
    (gravity, alpha, dt): (Vector3<f64>, f64, f64),
    accelerations: bool,
    bounds: &StateBounds,
    watch: Option<&DisplacementWatch>,
    bodies: &mut Vec<ContactBody>,
) -> (Option<usize>, bool) {
    let factors = KickFactors::new(gravity, alpha, dt);
    let (reads, constants, m) = split_for_integration(particles);
    bodies.resize(m.position.len(), ContactBody::default());
    state_chunks(
        m.velocity,
        m.angular_velocity,
        m.acceleration,
        m.angular_acceleration,
    )
    .zip(m.position.par_chunks_mut(CHUNK))
    .zip(m.orientation.par_chunks_mut(CHUNK))
    .zip(bodies.par_chunks_mut(CHUNK))
    .enumerate()
    .map(|(c, ((((v, w, a, alpha_dot), x), q), bodies))| {
        let particles = c * CHUNK..c * CHUNK + v.len();
        let base = particles.start;
        let state = (&mut *v, &mut *w, a, alpha_dot);
        kick_chunk(&factors, reads.chunk(particles, state, q), accelerations);
        if let Some(k) = bounds.first_bad(x, v, w) {
            return (Some(base + k), false);
        }
        let chunk = DriftChunk {
            position: x,
            orientation: q,
            velocity: v,
            angular_velocity: w,
            bodies,
        };
        (
            None,
            drift_chunk_watched(chunk, dt, &constants, watch, base),
        )
    })
    .reduce(
        || (None, false),
        |a, b| (a.0.into_iter().chain(b.0).min(), a.1 | b.1),
    )
}

/// [`kick_and_drift_watched`] without the accelerations, on the body
/// records `bodies` (`record_lanes`): the
/// kick reads v and ω from each particle's record and the drift leaves x,
/// v and ω there, with the orientations turned in `particles`; the
/// position and velocity arrays of `particles` are left as they were. The
/// records must hold the state at the kick (those of the force evaluation
/// just made). The same bits and the same answers as
/// [`kick_and_drift_watched`]; the caller copies the state back into the
/// arrays before anything else reads them.
pub fn kick_and_drift_on_records(
    particles: &mut Particles,
    kick: (Vector3<f64>, f64, f64),
    bounds: &StateBounds,
    watch: Option<&DisplacementWatch>,
    bodies: &mut [ContactBody],
) -> (Option<usize>, bool) {
    assert_eq!(bodies.len(), particles.len(), "one record per particle");
    let step = RecordStep::new(kick, bounds, watch);
    let Particles {
        force,
        torque,
        inertia,
        orientation,
        ..
    } = particles;
    let sums = (&**force, &**torque, &**inertia);
    bodies
        .par_chunks_mut(CHUNK)
        .zip(orientation.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, (bodies, q))| step.chunk(c * CHUNK, bodies, q, sums))
        .reduce(
            || (None, false),
            |a, b| (a.0.into_iter().chain(b.0).min(), a.1 | b.1),
        )
}

/// Three per-particle arrays a kick reads (here force (N), torque (N m)
/// and principal moments of inertia (kg m²)), indexed from particle 0.
pub type ParticleColumns<'a> = (&'a [Vector3<f64>], &'a [Vector3<f64>], &'a [Vector3<f64>]);

/// The kick of one step and the drift to the next on the body records,
/// a chunk of particles at a time ([`kick_and_drift_on_records`]; the
/// force evaluation of `DemSystem::forces_scattered` calls it for each
/// chunk of particles whose sums it has just completed).
pub struct RecordStep<'a> {
    factors: KickFactors,
    bounds: &'a StateBounds,
    watch: Option<&'a DisplacementWatch<'a>>,
}

impl<'a> RecordStep<'a> {
    /// For the kick `(gravity (m/s²), background damping α (1/s), Δt (s))`,
    /// the state check's `bounds` and the neighbour list's `watch`.
    pub fn new(
        (gravity, alpha, dt): (Vector3<f64>, f64, f64),
        bounds: &'a StateBounds,
        watch: Option<&'a DisplacementWatch<'a>>,
    ) -> Self {
        RecordStep {
            factors: KickFactors::new(gravity, alpha, dt),
            bounds,
            watch,
        }
    }

    /// The particles from `base` on with records `bodies` and
    /// orientations `q`, of the particle arrays `(force, torque, inertia)`
    /// (indexed from 0): kick, state check, rotation, drift and the
    /// displacement test; the first bad particle (the chunk then neither
    /// turned nor drifted) and whether one moved beyond the watch.
    pub fn chunk(
        &self,
        base: usize,
        bodies: &mut [ContactBody],
        q: &mut [UnitQuaternion<f64>],
        (force, torque, inertia): ParticleColumns<'_>,
    ) -> (Option<usize>, bool) {
        let range = base..base + bodies.len();
        let reads = record_lanes::RecordKickReads {
            force: &force[range.clone()],
            torque: &torque[range.clone()],
            inertia: &inertia[range.clone()],
            orientation: q,
        };
        record_lanes::kick_records(&self.factors, bodies, &reads);
        if let Some(k) = record_lanes::first_bad_record(self.bounds, bodies) {
            return (Some(base + k), false);
        }
        let dt = self.factors.dt;
        turn_lanes::turn_all_records(q, bodies, dt);
        record_lanes::advance_records(bodies, dt);
        let moved = self.watch.is_some_and(|watch| {
            let reference = watch.reference.get(range).unwrap_or(&[]);
            record_lanes::records_moved_beyond(bodies, reference, watch.limit_squared)
        });
        (None, moved)
    }
}

/// The inertia of one body at orientation q_n in the global frame.
#[derive(Clone, Copy, Debug)]
pub struct RigidInertia {
    /// `J_n = R diag(I) Rᵀ` (kg m²).
    pub j: Matrix3<f64>,
    /// `J_n⁻¹ = R diag(1/I) Rᵀ` (1/(kg m²)).
    pub j_inv: Matrix3<f64>,
    /// `‖J_n⁻¹‖ = 1 / I_min`, the largest inverse principal moment
    /// (1/(kg m²)).
    pub j_inv_norm: f64,
}

impl RigidInertia {
    /// From the orientation (body → global) and principal moments (kg m²).
    pub fn new(q: &UnitQuaternion<f64>, principal: &Vector3<f64>) -> Self {
        let r = q.to_rotation_matrix().into_inner();
        let j = rotated_diagonal(&r, principal);
        let inverse = principal.map(|x| 1.0 / x);
        let j_inv = rotated_diagonal(&r, &inverse);
        RigidInertia {
            j,
            j_inv,
            j_inv_norm: inverse.max(),
        }
    }

    /// Steps 1–3 of the module doc: `ω_{n+1/2}` from `ω_{n−1/2}` and `T_n`.
    ///
    /// The fixed point `ω = F(ω) = J⁻¹ Rot(−Δt/2 ω) L` is a contraction
    /// with the constant `q = ‖J⁻¹‖ |L| Δt/2` (the map θ ↦ Rot(θ) L is
    /// Lipschitz with |L|), so an iterate that moved by `|ω_{k+1} − ω_k|`
    /// is within `q/(1 − q) |ω_{k+1} − ω_k|` of the fixed point; the
    /// iteration stops once that bound is below the tolerance relative to
    /// |ω| (one iteration in DEM, where q ≈ |ω|Δt/2 · I_max/I_min ≲ 1e-5;
    /// the iterate-to-iterate change alone, the test for q ≥ 1/2, takes
    /// one more).
    pub fn kick(
        &self,
        w_old: &Vector3<f64>,
        torque: &Vector3<f64>,
        decay: f64,
        gain: f64,
        dt: f64,
    ) -> Vector3<f64> {
        let l_old = rotate(&(w_old * (-0.5 * dt)), &(self.j * w_old));
        let l_new = l_old * decay + torque * gain;
        let q = self.j_inv_norm * l_new.norm() * (0.5 * dt);
        // (q/(1 − q) squared, or 1 when q is not small: the plain test)
        let bound = if q < 0.5 {
            (q / (1.0 - q)).powi(2)
        } else {
            1.0
        };
        let mut w = self.j_inv * l_new;
        for _ in 0..FIXED_POINT_ITERATIONS {
            let next = self.j_inv * rotate(&(w * (-0.5 * dt)), &l_new);
            let change = (next - w).norm_squared();
            w = next;
            if change * bound <= (FIXED_POINT_TOLERANCE * FIXED_POINT_TOLERANCE) * w.norm_squared()
            {
                break;
            }
        }
        w
    }

    /// dΩ of Euler's equations at the force instant (module doc):
    /// `J dΩ = T − α J Ω − Ω × J Ω`, `Ω = ω_{n+1/2} − dΩ Δt/2` (rad/s²).
    pub fn euler_acceleration(
        &self,
        w_half: &Vector3<f64>,
        torque: &Vector3<f64>,
        alpha: f64,
        dt: f64,
    ) -> Vector3<f64> {
        let rhs = |omega: &Vector3<f64>| {
            let l = self.j * omega;
            self.j_inv * (torque - l * alpha - omega.cross(&l))
        };
        let mut d_omega = rhs(w_half);
        for _ in 0..FIXED_POINT_ITERATIONS {
            let next = rhs(&(w_half - d_omega * (0.5 * dt)));
            let change = (next - d_omega).norm_squared();
            d_omega = next;
            if change <= (FIXED_POINT_TOLERANCE * FIXED_POINT_TOLERANCE) * d_omega.norm_squared() {
                break;
            }
        }
        d_omega
    }
}

/// `Rot(θ) v`: v rotated by the rotation vector θ, Rodrigues' formula
/// `v + s θ × v + c θ × (θ × v)` with `s = sin|θ|/|θ|`, `c = (1 − cos|θ|)/|θ|²`.
/// For |θ| < 1e-2 (always, in DEM: |θ| = |ω|Δt/2) `s` and `c` are their
/// Taylor series to the θ⁶ term, whose remainder θ⁸/9! < 3e-22 is below
/// round-off, so no sine, cosine or square root is needed.
#[inline]
fn rotate(theta: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let t2 = theta.norm_squared();
    if t2 >= SERIES_LIMIT {
        return UnitQuaternion::from_scaled_axis(*theta).transform_vector(v);
    }
    rotate_by_series(theta, v, t2)
}

/// [`rotate`] for `t2 = |θ|² <` [`SERIES_LIMIT`], by the series (no branch,
/// so that a loop of them over lanes vectorises: `rigid_lanes`).
#[inline(always)]
pub(crate) fn rotate_by_series(theta: &Vector3<f64>, v: &Vector3<f64>, t2: f64) -> Vector3<f64> {
    // Products by the reciprocals, not divisions (a division costs as much
    // as a dozen products, and these run for every particle and step).
    let s = 1.0 - t2 * (1.0 / 6.0) * (1.0 - t2 * (1.0 / 20.0) * (1.0 - t2 * (1.0 / 42.0)));
    let c = 0.5 * (1.0 - t2 * (1.0 / 12.0) * (1.0 - t2 * (1.0 / 30.0) * (1.0 - t2 * (1.0 / 56.0))));
    let tv = theta.cross(v);
    v + tv * s + theta.cross(&tv) * c
}

/// The drift: positions and orientations to step n+1, in one pass over
/// the particles.
pub fn drift(particles: &mut Particles, dt: f64) {
    let Particles {
        position,
        velocity,
        orientation,
        angular_velocity,
        ..
    } = particles;
    position
        .par_chunks_mut(CHUNK)
        .zip(orientation.par_chunks_mut(CHUNK))
        .zip(velocity.par_chunks(CHUNK))
        .zip(angular_velocity.par_chunks(CHUNK))
        .for_each(|(((x, q), v), w)| drift_chunk(x, q, v, w, dt));
}

/// `x_{n+1} = x_n + Δt v_{n+1/2}` and `q_{n+1}` ([`turn`], in SIMD lanes:
/// `turn_lanes`) of a chunk of particles.
#[inline]
fn drift_chunk(
    x: &mut [Vector3<f64>],
    q: &mut [UnitQuaternion<f64>],
    v: &[Vector3<f64>],
    w: &[Vector3<f64>],
    dt: f64,
) {
    drift_lanes::advance(x, v, dt);
    turn_all(q, w, dt);
}

/// The neighbour list's displacement bound: the positions of its last
/// build (m) and the squared displacement (m²) beyond which it must be
/// rebuilt (`NeighbourList::needs_rebuild`).
pub struct DisplacementWatch<'a> {
    pub reference: &'a [Vector3<f64>],
    pub limit_squared: f64,
}

/// [`drift`], and in the same pass, while the new positions are at hand
/// (instead of two more passes over all particles):
/// * the pair loop's records `bodies` (resized to N) of the moved
///   particles, what `contact::body::refresh_bodies` would write next;
/// * whether some particle has moved beyond the bound of `watch` from its
///   reference position (false without a watch): the test of
///   `NeighbourList::needs_rebuild`.
pub fn drift_watched(
    particles: &mut Particles,
    dt: f64,
    watch: Option<&DisplacementWatch>,
    bodies: &mut Vec<ContactBody>,
) -> bool {
    let (_, constants, m) = split_for_integration(particles);
    bodies.resize(m.position.len(), ContactBody::default());
    m.position
        .par_chunks_mut(CHUNK)
        .zip(m.orientation.par_chunks_mut(CHUNK))
        .zip(m.velocity.par_chunks(CHUNK))
        .zip(m.angular_velocity.par_chunks(CHUNK))
        .zip(bodies.par_chunks_mut(CHUNK))
        .enumerate()
        .map(
            |(c, ((((position, orientation), velocity), angular_velocity), bodies))| {
                let chunk = DriftChunk {
                    position,
                    orientation,
                    velocity,
                    angular_velocity,
                    bodies,
                };
                drift_chunk_watched(chunk, dt, &constants, watch, c * CHUNK)
            },
        )
        .reduce(|| false, |a, b| a | b)
}

/// The particles of one chunk as the watched drift sees them: the state
/// it moves and the body records it writes.
struct DriftChunk<'a> {
    position: &'a mut [Vector3<f64>],
    orientation: &'a mut [UnitQuaternion<f64>],
    velocity: &'a [Vector3<f64>],
    angular_velocity: &'a [Vector3<f64>],
    bodies: &'a mut [ContactBody],
}

/// The drift of the chunk of particles from index `base` on (`c`; the
/// constants of all particles), its body records written, and whether one
/// of them has moved beyond the bound of `watch` (false without one).
/// With AVX2 the same loops are compiled for it (`drift_lanes`: the same
/// IEEE operations, so the same bits).
#[inline]
fn drift_chunk_watched(
    c: DriftChunk<'_>,
    dt: f64,
    constants: &BodyConstants,
    watch: Option<&DisplacementWatch>,
    base: usize,
) -> bool {
    let n = c.position.len();
    let constants = constants.part(base..base + n);
    let reference = watch.map(|watch| {
        let reference = watch.reference.get(base..base + n).unwrap_or(&[]);
        (reference, watch.limit_squared)
    });
    turn_all(c.orientation, c.angular_velocity, dt);
    let terms = drift_lanes::DriftTerms {
        dt,
        constants,
        reference,
    };
    drift_lanes::drift_and_record(c, &terms)
}

/// The drift in a periodic cell deformed over the step by the map
/// `A = exp(Δt L)` about its centre `x_c`, with the half-step map
/// `B = exp(Δt L / 2)`: `x_{n+1} = x_c + A (x_n − x_c) + Δt B ṽ_{n+1/2}`,
/// ṽ the stored fluctuating velocity (`boundary::periodic` module doc);
/// orientations as in [`drift`].
pub fn drift_convected(
    particles: &mut Particles,
    dt: f64,
    map: &Matrix3<f64>,
    half_map: &Matrix3<f64>,
    centre: &Vector3<f64>,
) {
    if *map == Matrix3::identity() && *half_map == Matrix3::identity() {
        // L = 0 (or below round-off): the plain drift, without the
        // round-off of going through the centre.
        return drift(particles, dt);
    }
    let Particles {
        position, velocity, ..
    } = particles;
    position
        .par_iter_mut()
        .zip(velocity.par_iter())
        .for_each(|(x, v)| *x = centre + map * (*x - centre) + half_map * (v * dt));
    turn_orientations(particles, dt);
}

/// `q_{n+1} = exp(Δt ω_{n+1/2}) q_n` for every particle.
fn turn_orientations(particles: &mut Particles, dt: f64) {
    let Particles {
        orientation,
        angular_velocity,
        ..
    } = particles;
    orientation
        .par_chunks_mut(CHUNK)
        .zip(angular_velocity.par_chunks(CHUNK))
        .for_each(|(q, w)| turn_all(q, w, dt));
}

/// `q_{n+1} = exp(Δt ω_{n+1/2}) q_n`, renormalised (unchanged when ω = 0).
#[inline]
pub(crate) fn turn(q: &mut UnitQuaternion<f64>, w: &Vector3<f64>, dt: f64) {
    let turn = w * dt;
    if turn.norm_squared() > 0.0 {
        *q = renormalised(rotation_of(&turn) * *q);
    }
}

/// `q / |q|` by one division and four products (a product of unit
/// quaternions drifts from unit length by round-off).
#[inline(always)]
pub(crate) fn renormalised(q: UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let q = q.into_inner();
    UnitQuaternion::new_unchecked(q * (1.0 / q.norm()))
}

/// The unit quaternion of the rotation vector θ (rad):
/// `(cos(|θ|/2), sin(|θ|/2) θ/|θ|)`. A DEM step turns a particle by
/// |θ| ≲ 1e-4, where the series `cos x = 1 − x²/2 + x⁴/24`,
/// `sin x / x = 1 − x²/6 + x⁴/120` (x = |θ|/2) are exact to round-off
/// (the next terms are below 3e-18 for |θ| < 1e-2) and cost no sin/cos.
#[inline]
pub fn rotation_of(theta: &Vector3<f64>) -> UnitQuaternion<f64> {
    let angle_squared = theta.norm_squared();
    if angle_squared >= SERIES_LIMIT {
        return UnitQuaternion::from_scaled_axis(*theta);
    }
    series_rotation(theta, angle_squared)
}

/// |θ|² (rad²) from which [`rotation_of`] takes the exact exponential map
/// instead of its series.
pub(crate) const SERIES_LIMIT: f64 = 1e-4;

/// The series of [`rotation_of`] for |θ|² = `angle_squared` below
/// [`SERIES_LIMIT`] (no branch, so that a loop of them vectorises,
/// `turn_lanes`).
#[inline(always)]
pub(crate) fn series_rotation(theta: &Vector3<f64>, angle_squared: f64) -> UnitQuaternion<f64> {
    let x2 = 0.25 * angle_squared;
    // Products by the reciprocals, not divisions (see `rotate`).
    let cos_half = 1.0 - x2 * 0.5 + x2 * x2 * (1.0 / 24.0);
    let sin_half_over_half = 1.0 - x2 * (1.0 / 6.0) + x2 * x2 * (1.0 / 120.0);
    let v = theta * (0.5 * sin_half_over_half);
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(cos_half, v.x, v.y, v.z))
}

#[cfg(test)]
mod rotation_tests {
    use super::*;

    /// The kick's fixed point stops within its tolerance of the fixed
    /// point itself (here: the iteration run on until it no longer moves),
    /// for rotations from the DEM range (|ω|Δt ~ 1e-9) to well beyond it
    /// (0.05, where one iteration is not enough), with an inertia of ratio
    /// 9 between its axes in a turned frame.
    #[test]
    fn the_kick_stops_within_its_tolerance_of_the_fixed_point() {
        let q = UnitQuaternion::from_scaled_axis(Vector3::new(0.4, -1.1, 0.7));
        let principal = Vector3::new(1.0, 3.0, 9.0) * 1e-9;
        let j = RigidInertia::new(&q, &principal);
        let (dt, decay, gain) = (1e-6, 1.0, 1e-6);
        let mut checked = 0;
        for &turn in &[1e-9, 1e-7, 1e-5, 1e-3, 0.05] {
            for k in 0..20 {
                let axis = Vector3::new(
                    (k as f64).sin(),
                    (2.0 * k as f64).cos(),
                    0.3 + 0.1 * k as f64,
                );
                let w_old = axis.normalize() * (turn / dt);
                let torque = Vector3::new(1.0, -2.0, 0.5) * (1e-12 * k as f64);
                let w = j.kick(&w_old, &torque, decay, gain, dt);
                // the fixed point, iterated until it stands still
                let l_old = rotate(&(w_old * (-0.5 * dt)), &(j.j * w_old));
                let l_new = l_old * decay + torque * gain;
                let mut fixed = w;
                for _ in 0..200 {
                    fixed = j.j_inv * rotate(&(fixed * (-0.5 * dt)), &l_new);
                }
                let error = (w - fixed).norm() / fixed.norm();
                assert!(
                    error <= 1.5e-14,
                    "|ω|Δt = {turn}, case {k}: relative error {error:e}"
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 100);
    }

    /// The series quaternion equals the exact exponential map to round-off
    /// over the range it is used for (|θ| < 1e-2), and beyond it the exact
    /// map is used.
    #[test]
    fn series_rotation_matches_the_exponential_map() {
        for &angle in &[1e-12, 1e-8, 1e-5, 1e-4, 3e-3, 9.9e-3, 1e-2, 0.3, 2.0] {
            let axis = Vector3::new(0.3, -0.8, 0.52).normalize();
            let theta = axis * angle;
            let exact = UnitQuaternion::from_scaled_axis(theta);
            let series = rotation_of(&theta);
            let difference = (exact.into_inner() - series.into_inner()).norm();
            assert!(
                difference < 4e-16,
                "|θ| = {angle}: difference {difference:e}"
            );
            assert!((series.into_inner().norm() - 1.0).abs() < 4e-16);
        }
    }
}

#[cfg(test)]
mod drift_tests {
    use super::*;
    use crate::dem::broadphase::NeighbourList;
    use crate::dem::contact::body::refresh_bodies;
    use crate::dem::particles::ParticleSeed;

    /// 3,000 spheres on a line (three chunks of the drift), all at rest
    /// but one, which moves along x at `speed` and spins.
    fn line(moving: usize, speed: f64) -> Particles {
        let mut p = Particles::default();
        for k in 0..3000 {
            let fast = k == moving;
            p.push_sphere(
                &ParticleSeed {
                    position: Vector3::new(k as f64 * 2e-3, 0.0, 0.0),
                    radius: 1e-3,
                    orientation: UnitQuaternion::identity(),
                    velocity: Vector3::new(if fast { speed } else { 0.0 }, 0.0, 0.0),
                    angular_velocity: Vector3::new(0.0, 0.0, if fast { 3.0 } else { 0.0 }),
                    material: 0,
                    fixed: false,
                },
                2500.0,
            );
        }
        p
    }

    /// The watched drift moves everything as the plain one, writes the
    /// body records `refresh_bodies` would (Debug prints every bit of an
    /// f64: the shortest round-trip form), and tells
    /// whether a particle has gone beyond half the skin from where the list
    /// was built exactly when `needs_rebuild` says so afterwards: the one
    /// moving particle of each chunk crosses the bound after the step its
    /// displacement first exceeds skin/2.
    #[test]
    fn watched_drift_answers_needs_rebuild() {
        let (skin, dt, speed) = (1e-4, 1e-3, 0.012);
        for moving in [0, 1500, 2999] {
            let mut watched = line(moving, speed);
            let mut plain = watched.clone();
            let mut list = NeighbourList::new(skin);
            list.build(&watched.position, &watched.radius);
            let mut crossed_at = None;
            let (mut bodies, mut refreshed) = (Vec::new(), Vec::new());
            for step in 1..=10 {
                let watch = list.displacement_watch(watched.len());
                let moved = drift_watched(&mut watched, dt, watch.as_ref(), &mut bodies);
                drift(&mut plain, dt);
                assert_eq!(moved, list.needs_rebuild(&watched.position), "step {step}");
                refresh_bodies(&watched, &mut refreshed);
                assert_eq!(bodies.len(), refreshed.len());
                for (a, b) in bodies.iter().zip(&refreshed) {
                    assert_eq!(format!("{a:?}"), format!("{b:?}"), "step {step}");
                }
                if moved && crossed_at.is_none() {
                    crossed_at = Some(step);
                }
            }
            // 12 µm per step: 5 steps make 60 µm > skin/2 = 50 µm, 4 do not
            assert_eq!(crossed_at, Some(5), "particle {moving}");
            assert_eq!(watched.position, plain.position);
            assert_eq!(watched.orientation, plain.orientation);
            assert_ne!(watched.orientation[moving], UnitQuaternion::identity());
        }
        // without a watch (no list yet) it cannot tell
        let mut p = line(0, speed);
        assert!(!drift_watched(&mut p, 1.0, None, &mut Vec::new()));
    }
}
