//! The particle state in structure-of-arrays layout: one `Vec` per field,
//! indexed by the particle id (0-based, in input order).
//!
//! Time levels of the central-difference scheme (eq. 29): `position` and
//! `orientation` at step n, `velocity` and `angular_velocity` at the half
//! step n+1/2 once the step's kick is done (n−1/2 before it). The
//! accelerations are those of step n (from its force balance), so the
//! synchronous velocity is `v_n = v_{n+1/2} − a_n Δt/2`.

use nalgebra::{UnitQuaternion, Vector3};

#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Centroid x (m).
    pub position: Vec<Vector3<f64>>,
    /// Orientation body → global.
    pub orientation: Vec<UnitQuaternion<f64>>,
    /// Linear velocity (m/s), half step.
    pub velocity: Vec<Vector3<f64>>,
    /// Angular velocity in the global frame (rad/s), half step.
    pub angular_velocity: Vec<Vector3<f64>>,
    /// Resultant of contact, wall and load forces at step n (N), without
    /// gravity and background damping.
    pub force: Vec<Vector3<f64>>,
    /// Resultant torque about the centroid at step n (N m).
    pub torque: Vec<Vector3<f64>>,
    /// Linear acceleration a_n from the force balance of step n (m/s²).
    pub acceleration: Vec<Vector3<f64>>,
    /// Angular acceleration at step n (rad/s²).
    pub angular_acceleration: Vec<Vector3<f64>>,
    /// Bounding radius (m): the radius of a sphere.
    pub radius: Vec<f64>,
    /// Semi-axes (m); `(r, r, r)` for a sphere.
    pub semi_axes: Vec<Vector3<f64>>,
    /// Mass m (kg).
    pub mass: Vec<f64>,
    /// Principal moments of inertia in the body frame (kg m²).
    pub inertia: Vec<Vector3<f64>>,
    /// Index into the material table.
    pub material: Vec<usize>,
    /// A fixed particle never moves (its velocities are zero).
    pub fixed: Vec<bool>,
}

/// One particle as given by a config or a packing file.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSeed {
    pub position: Vector3<f64>,
    pub radius: f64,
    pub orientation: UnitQuaternion<f64>,
    pub velocity: Vector3<f64>,
    pub angular_velocity: Vector3<f64>,
    pub material: usize,
    pub fixed: bool,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Append a sphere of the given density (kg/m³).
    pub fn push_sphere(&mut self, seed: &ParticleSeed, density: f64) {
        let mass = density * super::shape::sphere_volume(seed.radius);
        let inertia = super::shape::sphere_inertia(mass, seed.radius);
        self.position.push(seed.position);
        self.orientation.push(seed.orientation);
        self.velocity.push(seed.velocity);
        self.angular_velocity.push(seed.angular_velocity);
        self.force.push(Vector3::zeros());
        self.torque.push(Vector3::zeros());
        self.acceleration.push(Vector3::zeros());
        self.angular_acceleration.push(Vector3::zeros());
        self.radius.push(seed.radius);
        self.semi_axes
            .push(super::shape::sphere_semi_axes(seed.radius));
        self.mass.push(mass);
        self.inertia.push(Vector3::repeat(inertia));
        self.material.push(seed.material);
        self.fixed.push(seed.fixed);
    }

    /// Largest bounding radius (m), 0 when empty.
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }

    /// Smallest bounding radius (m), 0 when empty.
    pub fn min_radius(&self) -> f64 {
        self.radius
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
            .min(f64::MAX)
    }

    /// Solid volume of all particles (m³).
    pub fn solid_volume(&self) -> f64 {
        self.radius
            .iter()
            .map(|&r| super::shape::sphere_volume(r))
            .sum()
    }

    /// Synchronous velocity at step n, `v_n = v_{n+1/2} − a_n Δt/2`.
    pub fn velocity_at_force_instant(&self, i: usize, dt: f64) -> Vector3<f64> {
        self.velocity[i] - self.acceleration[i] * (0.5 * dt)
    }

    /// Synchronous angular velocity at step n.
    pub fn angular_velocity_at_force_instant(&self, i: usize, dt: f64) -> Vector3<f64> {
        self.angular_velocity[i] - self.angular_acceleration[i] * (0.5 * dt)
    }
}
