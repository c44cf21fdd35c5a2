//! The Hertz–Mindlin–Coulomb contact law with viscous damping, split into
//! normal, damping and tangential parts (in the spirit of LAMMPS' GRANULAR
//! package). One pure function of the contact kinematics, used for every
//! shape pair and for walls.
//!
//! Body A and body B touch with overlap δ > 0 along the unit normal `n`
//! pointing **from A to B**. `relative_velocity` is the velocity of B's
//! material point at the contact minus A's. The returned force is the force
//! **on A by B** (DESIGN.md pairing).
//!
//! * Normal (Hertz): `F_e = 4/3 E* sqrt(R*) δ^{3/2}`, tangent stiffness
//!   `k_n = 2 E* a`, contact radius `a = sqrt(R* δ)`.
//! * Normal damping: `F_d = −c_n v_n`, `c_n = 2 ξ_n sqrt(m* k_n)`,
//!   `v_n = (v_B − v_A)·n` (negative while approaching). The total
//!   `F_N = F_e + F_d` is clamped at zero: contacts never attract.
//! * Tangential (Mindlin, no-slip stiffness `k_t = 8 G* a`), incremental:
//!   the history is the elastic tangential force `F_s` on A (N), first turned
//!   into the current tangent plane (projected and rescaled to its old
//!   length), then `F_s += k_t v_t Δt` with `v_t` the tangential part of the
//!   relative velocity (so `dF_s = k_t dξ`, ξ the tangential displacement of
//!   B relative to A). Force on A: `F_t = F_s + c_t v_t`,
//!   `c_t = 2 ξ_t sqrt(m_t k_t)` with the tangential effective mass
//!   `m_t = (2/7) m*` (spin included), limited for explicit stability (see
//!   [`MAX_TANGENTIAL_DAMPING_RATE`]).
//!
//!   Why incremental: the "total" form `F_t = k_t(δ) ξ` (LAMMPS' plain
//!   `mindlin`) is not a conservative force field — a contact that carries a
//!   tangential load ξ₀ and oscillates in δ and ξ exchanges work
//!   ∝ (a_high − a_low) ξ₀ Δξ per cycle, *first* order in the oscillation —
//!   and it pumped energy into packings at rest: the kinetic energy of a
//!   settled bed grew exponentially (by ~1 % per 10⁴ steps) even against a
//!   background damping of 200/s. The incremental form leaves an error of
//!   third order in the oscillation amplitude, which the damping removes.
//! * Coulomb: if `|F_t| > μ F_N`, `F_t` is scaled to `μ F_N` and the spring
//!   reset to `F_s = F_t`: while sliding, the spring alone carries the
//!   friction force (no damping on top). Resetting to `F_t − c_t v_t`
//!   instead (a common choice) makes the spring point *against* the friction
//!   when the damping term alone exceeds μ F_N (the first instants of an
//!   oblique impact), and the force then flips sign and drives the slip;
//!   `tests/dem_conservation.rs` shows the impulse solution this way.

use super::super::material::PairLaw;
use super::ContactEnergy;
use nalgebra::Vector3;

/// Effective mass of the tangential (sliding–rolling) mode of a contact
/// relative to m*: for two solid spheres `1/m_t = Σ (1/m + r²/I) = 3.5/m*`,
/// so `m_t = (2/7) m*`.
pub const TANGENTIAL_MASS_FRACTION: f64 = 2.0 / 7.0;

/// Largest tangential damping rate `c_t Δt / m_t` of one contact. The
/// damping force uses the half-step velocity (it is explicit), which is
/// unstable when a body's total damping rate exceeds 2: a small sphere
/// with six stiff contacts (100 kPa) reaches that with `c_t = 2ξ sqrt(m_t k_t)`
/// alone, its spin then oscillates with growing amplitude and the packing
/// never comes to rest. With at most 0.3 per contact, even twelve contacts
/// stay below the limit; soft contacts (ω_t Δt < 0.18 at ξ = 0.85) are not
/// affected.
pub const MAX_TANGENTIAL_DAMPING_RATE: f64 = 0.3;

/// Geometry and kinematics of one contact at the force instant.
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics {
    /// Overlap δ > 0 (m).
    pub overlap: f64,
    /// Unit normal from A to B.
    pub normal: Vector3<f64>,
    /// Velocity of B's contact point minus A's (m/s).
    pub relative_velocity: Vector3<f64>,
    /// Effective radius R* (m).
    pub radius_effective: f64,
    /// Effective mass m* (kg).
    pub mass_effective: f64,
    /// Overlap of the previous step (m), 0 for a new contact: the stiffness
    /// k_t of the spring energy stored before this step (energy audit).
    pub previous_overlap: f64,
}

/// What the law returns for one contact. The energy terms of the audit are
/// derived on demand ([`ContactForce::energy`]) from the parts kept here,
/// so a step without the audit does not compute them.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactForce {
    /// Force on A by B (N).
    pub force: Vector3<f64>,
    /// Normal force magnitude F_N ≥ 0 (N).
    pub normal_force: f64,
    /// Tangential force magnitude |F_t| (N).
    pub tangential_force: f64,
    /// Hertz tangent normal stiffness k_n (N/m), for the stable time step.
    pub normal_stiffness: f64,
    /// Coulomb work of a sliding step (J), 0 while sticking: the work of
    /// the tangential force over the step, `½ (F_s,old + F_t) · v_t Δt`, less
    /// the change of the stored spring energy `|F_s|²/(2 k_t)` (k_t of the
    /// previous and of this overlap); at constant k_t this is `½ (F_s,old +
    /// F_t) · Δs` with the slip increment `Δs = (F_s* − F_t) / k_t`.
    pub friction_work: f64,
    /// Elastic Hertz force F_e (N).
    pub elastic_normal_force: f64,
    /// Overlap δ (m) and unit normal (A → B) of the contact.
    pub overlap: f64,
    pub normal: Vector3<f64>,
    /// Tangential force F_t on A (N) and the spring force F_s after the
    /// step (N); k_t (N/m).
    pub tangential: Vector3<f64>,
    pub spring: Vector3<f64>,
    pub tangential_stiffness: f64,
}

impl ContactForce {
    /// The viscous part of `force` actually applied (N, on A): normal
    /// `−(F_N − F_e) n` (the clamp included) plus the tangential dashpot
    /// `c_t v_t` while sticking; its power `−F_d · v_rel` is dissipated.
    #[inline]
    pub fn damping_force(&self) -> Vector3<f64> {
        (self.tangential - self.spring)
            - (self.normal_force - self.elastic_normal_force) * self.normal
    }

    /// Elastic energy stored in the contact (J): Hertz `(8/15) E* sqrt(R*) δ^{5/2}
    /// = (2/5) F_e δ` plus the tangential spring `|F_s|² / (2 k_t)`.
    #[inline]
    pub fn elastic_energy(&self) -> f64 {
        let spring_energy = if self.tangential_stiffness > 0.0 {
            0.5 * self.spring.norm_squared() / self.tangential_stiffness
        } else {
            0.0
        };
        0.4 * self.elastic_normal_force * self.overlap + spring_energy
    }

    /// The energy terms of this contact for the audit.
    #[inline]
    pub fn energy(&self) -> ContactEnergy {
        ContactEnergy {
            damping_force: self.damping_force(),
            elastic_energy: self.elastic_energy(),
            friction_work: self.friction_work,
        }
    }
}

/// Evaluate the law and advance the tangential spring force `spring` (N, on
/// A, the contact's history) by `dt` (s).
#[inline(always)]
pub fn hertz_mindlin(
    kin: &ContactKinematics,
    law: &PairLaw,
    spring: &mut Vector3<f64>,
    dt: f64,
) -> ContactForce {
    let n = kin.normal;
    let contact_radius = (kin.radius_effective * kin.overlap).sqrt();
    let normal_stiffness = 2.0 * law.effective_young * contact_radius;
    let elastic = 2.0 / 3.0 * normal_stiffness * kin.overlap;
    let normal_speed = kin.relative_velocity.dot(&n);
    let normal_damping =
        2.0 * law.normal_damping_ratio * (kin.mass_effective * normal_stiffness).sqrt();
    let normal_force = (elastic - normal_damping * normal_speed).max(0.0);

    let tangential_velocity = kin.relative_velocity - normal_speed * n;
    let tangential_stiffness = 8.0 * law.effective_shear * contact_radius;
    rotate_into_tangent_plane(spring, &n);
    let spring_old = *spring;
    *spring += tangential_velocity * (tangential_stiffness * dt);
    let tangential_mass = TANGENTIAL_MASS_FRACTION * kin.mass_effective;
    let tangential_damping =
        (2.0 * law.tangential_damping_ratio * (tangential_mass * tangential_stiffness).sqrt())
            .min(MAX_TANGENTIAL_DAMPING_RATE * tangential_mass / dt);
    let mut tangential = *spring + tangential_velocity * tangential_damping;
    let limit = law.friction * normal_force;
    let magnitude = tangential.norm();
    let mut tangential_force = magnitude;
    let mut friction_work = 0.0;
    if magnitude > limit {
        tangential *= if magnitude > 0.0 {
            limit / magnitude
        } else {
            0.0
        };
        if tangential_stiffness > 0.0 {
            let previous_stiffness =
                8.0 * law.effective_shear * (kin.radius_effective * kin.previous_overlap).sqrt();
            let stored_before = if previous_stiffness > 0.0 {
                0.5 * spring_old.norm_squared() / previous_stiffness
            } else {
                0.0
            };
            let stored_after = 0.5 * tangential.norm_squared() / tangential_stiffness;
            let work = 0.5 * (spring_old + tangential).dot(&tangential_velocity) * dt;
            friction_work = work - (stored_after - stored_before);
        }
        *spring = tangential;
        tangential_force = tangential.norm();
    }
    ContactForce {
        force: tangential - normal_force * n,
        normal_force,
        tangential_force,
        normal_stiffness,
        friction_work,
        elastic_normal_force: elastic,
        overlap: kin.overlap,
        normal: n,
        tangential,
        spring: *spring,
        tangential_stiffness,
    }
}

/// Project a tangential vector onto the plane ⟂ `n` keeping its length
/// (the contact frame turned with the bodies).
#[inline]
pub fn rotate_into_tangent_plane(t: &mut Vector3<f64>, n: &Vector3<f64>) {
    let old = t.norm_squared();
    if old == 0.0 {
        return;
    }
    *t -= t.dot(n) * n;
    let new = t.norm_squared();
    if new > 0.0 {
        *t *= (old / new).sqrt();
    }
}
