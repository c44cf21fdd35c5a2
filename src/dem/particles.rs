//! The particle state in structure-of-arrays layout: one `Vec` per field,
//! indexed by the particle's storage index. A particle's identity is its
//! `id` (0-based, in input order): storage and id agree until the particles
//! are re-sorted along the space-filling curve (`[run] sort_every`,
//! [`Particles::permute`]), after which every output and message names
//! particles by `id`.
//!
//! Time levels of the central-difference scheme (eq. 29): `position` and
//! `orientation` at step n, `velocity` and `angular_velocity` at the half
//! step n+1/2 once the step's kick is done (n−1/2 before it). The
//! accelerations are those of step n (from its force balance), so the
//! synchronous velocity is `v_n = v_{n+1/2} − a_n Δt/2`.
//!
//! Shapes: a sphere (radius r) or a tri-axial ellipsoid (semi-axes
//! a ≥ b ≥ c along the body x, y, z axes), told apart by [`ParticleShape`].
//! `radius` is the bounding radius of the broad phase (r, or a).

use super::ellipsoid::{Ellipsoid, ShapeError};
use nalgebra::{UnitQuaternion, Vector3};

/// The shape tag of a particle (the contact dispatch branches on it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ParticleShape {
    #[default]
    Sphere,
    Ellipsoid,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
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
    /// Semi-axes (m); `(r, r, r)` for a sphere, `(a, b, c)`, a ≥ b ≥ c, for
    /// an ellipsoid.
    pub semi_axes: Vec<Vector3<f64>>,
    /// Sphere or ellipsoid.
    pub shape: Vec<ParticleShape>,
    /// Mass m (kg).
    pub mass: Vec<f64>,
    /// Principal moments of inertia in the body frame (kg m²).
    pub inertia: Vec<Vector3<f64>>,
    /// Index into the material table.
    pub material: Vec<usize>,
    /// A fixed particle never moves (its velocities are zero).
    pub fixed: Vec<bool>,
    /// The particle's identity: its index in the input (`particles.csv`,
    /// VTK `id`, `[[load]] ids`, messages), kept through re-sorts.
    pub id: Vec<u32>,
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

    /// Re-order the particles: the particle stored at `order[k]` moves to
    /// storage index k (`order` is a permutation of `0..len`). Every field
    /// moves, `id` with them.
    pub fn permute(&mut self, order: &[usize]) {
        // (listed without `..`: a new field that is not permuted does not compile)
        let Particles {
            position,
            orientation,
            velocity,
            angular_velocity,
            force,
            torque,
            acceleration,
            angular_acceleration,
            radius,
            semi_axes,
            shape,
            mass,
            inertia,
            material,
            fixed,
            id,
        } = self;
        permute(position, order);
        permute(orientation, order);
        permute(velocity, order);
        permute(angular_velocity, order);
        permute(force, order);
        permute(torque, order);
        permute(acceleration, order);
        permute(angular_acceleration, order);
        permute(radius, order);
        permute(semi_axes, order);
        permute(shape, order);
        permute(mass, order);
        permute(inertia, order);
        permute(material, order);
        permute(fixed, order);
        permute(id, order);
    }

    /// Where each particle is stored, by id: `storage_of_id()[id]` is the
    /// storage index of particle `id`.
    pub fn storage_of_id(&self) -> Vec<usize> {
        let mut storage = vec![0; self.len()];
        for (i, &id) in self.id.iter().enumerate() {
            storage[id as usize] = i;
        }
        storage
    }

    /// The id of the particle stored at `i` (what messages and outputs name).
    pub fn id_of(&self, i: usize) -> u32 {
        self.id[i]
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
        self.shape.push(ParticleShape::Sphere);
        self.mass.push(mass);
        self.inertia.push(Vector3::repeat(inertia));
        self.material.push(seed.material);
        self.fixed.push(seed.fixed);
        self.id.push(self.id.len() as u32);
    }

    /// Append a tri-axial ellipsoid with semi-axes `(a, b, c)`, a ≥ b ≥ c (m),
    /// of the given density (kg/m³): mass `ρ 4/3 π abc`, principal inertia
    /// `m/5 (b²+c², a²+c², a²+b²)` in the body frame, bounding radius a.
    /// `seed.radius` is ignored. Fails when the semi-axes are not positive
    /// and ordered, or the density is not positive.
    pub fn push_ellipsoid(
        &mut self,
        seed: &ParticleSeed,
        semi_axes: Vector3<f64>,
        density: f64,
    ) -> Result<(), ShapeError> {
        let shape = Ellipsoid::new(semi_axes.x, semi_axes.y, semi_axes.z)?;
        let mass = shape.mass(density)?;
        self.position.push(seed.position);
        self.orientation.push(seed.orientation);
        self.velocity.push(seed.velocity);
        self.angular_velocity.push(seed.angular_velocity);
        self.force.push(Vector3::zeros());
        self.torque.push(Vector3::zeros());
        self.acceleration.push(Vector3::zeros());
        self.angular_acceleration.push(Vector3::zeros());
        self.radius.push(shape.bounding_radius());
        self.semi_axes.push(semi_axes);
        self.shape.push(ParticleShape::Ellipsoid);
        self.mass.push(mass);
        self.inertia.push(shape.principal_inertia(mass));
        self.material.push(seed.material);
        self.fixed.push(seed.fixed);
        self.id.push(self.id.len() as u32);
        Ok(())
    }

    /// Append a sphere (`semi_axes = None`) or an ellipsoid.
    pub fn push(
        &mut self,
        seed: &ParticleSeed,
        semi_axes: Option<Vector3<f64>>,
        density: f64,
    ) -> Result<(), ShapeError> {
        match semi_axes {
            None => {
                self.push_sphere(seed, density);
                Ok(())
            }
            Some(s) => self.push_ellipsoid(seed, s, density),
        }
    }

    /// True when particle i is a sphere.
    #[inline]
    pub fn is_sphere(&self, i: usize) -> bool {
        self.shape[i] == ParticleShape::Sphere
    }

    /// True when some particle is an ellipsoid.
    pub fn has_ellipsoids(&self) -> bool {
        self.shape.contains(&ParticleShape::Ellipsoid)
    }

    /// The ellipsoid of particle i (a sphere as `a = b = c = r`).
    pub fn ellipsoid(&self, i: usize) -> Ellipsoid {
        let s = self.semi_axes[i];
        // Validated when the particle was pushed.
        Ellipsoid::new(s.x, s.y, s.z)
            .unwrap_or_else(|_| unreachable!("semi-axes of particle {i} were validated by push"))
    }

    /// The `r` column of `particles.csv` and packing files: the radius of a
    /// sphere, 0 for an ellipsoid (DESIGN.md).
    pub fn csv_radius(&self, i: usize) -> f64 {
        if self.is_sphere(i) {
            self.radius[i]
        } else {
            0.0
        }
    }

    /// Half extents of the axis-aligned bounding box of particle i (m):
    /// `r` for a sphere, `sqrt(M_kk)` with `M = R A² Rᵀ` for an ellipsoid
    /// (its support value along ±e_k).
    pub fn half_extent(&self, i: usize) -> Vector3<f64> {
        if self.is_sphere(i) {
            return Vector3::repeat(self.radius[i]);
        }
        let r = self.orientation[i].to_rotation_matrix().into_inner();
        let s2 = self.semi_axes[i].component_mul(&self.semi_axes[i]);
        Vector3::from_fn(|k, _| {
            (0..3)
                .map(|m| r[(k, m)] * r[(k, m)] * s2[m])
                .sum::<f64>()
                .sqrt()
        })
    }

    /// Global inertia tensor `J = R diag(I) Rᵀ` of particle i (kg m²).
    pub fn inertia_global(&self, i: usize) -> nalgebra::Matrix3<f64> {
        let r = self.orientation[i].to_rotation_matrix().into_inner();
        super::shape::rotated_diagonal(&r, &self.inertia[i])
    }

    /// Angular momentum about the centroid `J(q) ω` (kg m²/s) at the stored
    /// orientation and angular velocity (a diagnostic: after a step these are
    /// q_n and ω_{n+1/2}; the quantity the rigid-body kick conserves exactly
    /// is `J(q_{n+1/2}) ω_{n+1/2}`, see `integrate`).
    pub fn angular_momentum(&self, i: usize) -> Vector3<f64> {
        if self.is_sphere(i) {
            return self.angular_velocity[i] * self.inertia[i].x;
        }
        let q = self.orientation[i];
        let body = q.inverse_transform_vector(&self.angular_velocity[i]);
        q.transform_vector(&body.component_mul(&self.inertia[i]))
    }

    /// Rotational kinetic energy `½ ω·J ω` (J) at the stored angular velocity.
    pub fn rotational_energy(&self, i: usize) -> f64 {
        let w = self.angular_velocity[i];
        if self.is_sphere(i) {
            return 0.5 * self.inertia[i].x * w.norm_squared();
        }
        let body = self.orientation[i].inverse_transform_vector(&w);
        0.5 * body.component_mul(&self.inertia[i]).dot(&body)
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

    /// Solid volume of all particles (m³): `4/3 π abc` each (= `4/3 π r³`
    /// for a sphere).
    pub fn solid_volume(&self) -> f64 {
        self.semi_axes
            .iter()
            .map(|s| 4.0 / 3.0 * std::f64::consts::PI * s.x * s.y * s.z)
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

/// Re-order `values` so that `values[k]` becomes the old `values[order[k]]`
/// (`order` a permutation of the indices).
pub(crate) fn permute<T: Clone>(values: &mut Vec<T>, order: &[usize]) {
    debug_assert_eq!(values.len(), order.len());
    *values = order.iter().map(|&from| values[from].clone()).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_spheres() -> Particles {
        let mut p = Particles::default();
        for k in 0..3 {
            let seed = ParticleSeed {
                position: Vector3::new(k as f64, 0.0, 0.0),
                radius: 0.1 * (k + 1) as f64,
                orientation: UnitQuaternion::identity(),
                velocity: Vector3::new(0.0, k as f64, 0.0),
                angular_velocity: Vector3::zeros(),
                material: k,
                fixed: k == 1,
            };
            p.push_sphere(&seed, 1000.0);
        }
        p
    }

    #[test]
    fn a_permutation_moves_every_field_and_the_id_with_it() {
        let mut p = three_spheres();
        assert_eq!(p.id, [0, 1, 2]);
        p.permute(&[2, 0, 1]);
        assert_eq!(p.id, [2, 0, 1]);
        // each stored particle is still the one its id names
        for i in 0..3 {
            let id = p.id[i] as usize;
            assert_eq!(p.position[i].x, id as f64);
            assert_eq!(p.velocity[i].y, id as f64);
            assert_eq!(p.radius[i], 0.1 * (id + 1) as f64);
            assert_eq!(p.material[i], id);
            assert_eq!(p.fixed[i], id == 1);
        }
        let storage = p.storage_of_id();
        assert_eq!(storage, [1, 2, 0]);
        assert!((0..3).all(|id| p.id[storage[id]] as usize == id));
    }
}
