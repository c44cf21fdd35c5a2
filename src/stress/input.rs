//! The read-only view of a DEM state that every stress formula works on.
//!
//! The DEM engine (or a saved `state.json`, or a sub-region of either) fills a
//! [`StressInput`]; the stress module never sees the engine itself. All
//! quantities are in SI units and in the global frame, and all follow the
//! sign and pairing conventions of DESIGN.md:
//!
//! * internal contact `c` between particles `a` and `b`: `force` is the force
//!   exerted **on a by b**, `branch = x_b - x_a` (through the periodic image
//!   when the contact crosses a periodic boundary);
//! * external contact `e` on particle `p` (a wall, an applied load, or a
//!   contact cut by a region boundary): `force` is the force **on p**,
//!   `point` the contact point `x^e`, and the boundary-radius gap is
//!   `l^e = x^e - x_p`.
//!
//! With this pairing, compression gives negative normal stress.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// One particle as the stress formulas see it.
///
/// `acceleration`, `angular_velocity` and `angular_acceleration` are taken
/// at the instant at which the contact forces were evaluated (step n of the
/// central-difference scheme; see `dem::integrate`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ParticleView {
    /// Centroid x_p (m).
    pub position: Vector3<f64>,
    /// Mass m_p (kg).
    pub mass: f64,
    /// Solid volume (m^3), for porosity and void ratio.
    pub volume: f64,
    /// Second moment of mass about the centroid in the global frame,
    /// chi_ij = ∫ rho r_i r_j dV = (tr J / 2) I - J (kg m^2).
    pub chi: Matrix3<f64>,
    /// Inertia tensor J about the centroid in the global frame (kg m^2).
    pub inertia: Matrix3<f64>,
    /// Linear velocity at the force instant (m/s).
    pub velocity: Vector3<f64>,
    /// Linear acceleration a^p at the force instant (m/s^2).
    pub acceleration: Vector3<f64>,
    /// Angular velocity Omega^p at the force instant (rad/s).
    pub angular_velocity: Vector3<f64>,
    /// Angular acceleration dOmega^p at the force instant (rad/s^2).
    pub angular_acceleration: Vector3<f64>,
    /// Resultant of all contact, wall and load forces on the particle (N),
    /// without gravity and without background damping.
    pub contact_resultant: Vector3<f64>,
    /// Net force including gravity and damping, m a (N): the "unbalanced"
    /// force of the unbalanced force ratio.
    pub net_force: Vector3<f64>,
}

/// A contact between two particles of the view.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct InternalContact {
    /// Index of particle A in `StressInput::particles`.
    pub a: usize,
    /// Index of particle B in `StressInput::particles`.
    pub b: usize,
    /// Force on A by B, f^c (N).
    pub force: Vector3<f64>,
    /// Branch vector l^c = x_B - x_A (m).
    pub branch: Vector3<f64>,
    /// Contact point (m): middle of the overlap along the normal.
    pub point: Vector3<f64>,
    /// Unit normal from A towards B.
    pub normal: Vector3<f64>,
}

/// Where an external force comes from.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum ExternalSource {
    /// A planar wall, by its index in `StressInput::walls`.
    Wall(usize),
    /// An applied `[[load]]`.
    Load,
    /// A particle contact cut by the boundary of a sub-region.
    Region,
}

/// A force applied to one particle from outside the particle set.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ExternalContact {
    /// Index of the particle in `StressInput::particles`.
    pub particle: usize,
    /// Force on the particle, f^e (N).
    pub force: Vector3<f64>,
    /// Contact / application point x^e (m). For a wall: on the wall plane.
    pub point: Vector3<f64>,
    pub source: ExternalSource,
}

/// A wall as the Cauchy check sees it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct WallView {
    /// A point of the wall plane (m).
    pub point: Vector3<f64>,
    /// Unit normal pointing into the specimen.
    pub normal: Vector3<f64>,
    /// Area of the wall face that bounds the specimen (m^2).
    pub area: f64,
    /// Resultant force exerted by the particles **on the wall** (N).
    pub force: Vector3<f64>,
}

/// Everything a stress evaluation needs, in one plain value.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StressInput {
    pub time: f64,
    pub step: u64,
    pub particles: Vec<ParticleView>,
    pub internal: Vec<InternalContact>,
    pub external: Vec<ExternalContact>,
    pub walls: Vec<WallView>,
    /// RVE volume V (m^3): enclosed by walls / cell, or `[stress] volume`.
    pub volume: f64,
    /// RVE centre x0 (m) for the origin-dependent formulas.
    pub origin: Vector3<f64>,
    /// Gravitational acceleration g (m/s^2).
    pub gravity: Vector3<f64>,
}
