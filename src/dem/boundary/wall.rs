//! Planar walls: rigid half-spaces `(x − p)·n ≥ 0` with their own material
//! and friction, fixed, moving at a prescribed velocity, servo-controlled
//! to a target normal stress, or moving affinely with a velocity gradient.
//!
//! A sphere of radius r at x touches the wall when its signed distance
//! `s = (x − p)·n` is below r; overlap `δ = r − s`, contact point on the
//! plane `x − s n` (DESIGN.md), Hertz against a flat: `R* = r`, `m* = m`.
//!
//! Servo control (smooth, after the classical PFC servo): the normal speed
//! into the specimen is `v = α (σ_target − σ) A / (Σk_n Δt)`, the fraction α
//! (`gain`) of the stress error the contacts' current Hertz stiffness `Σk_n`
//! would remove in one step, limited to `max_velocity`. Without contacts the
//! wall approaches at `max_velocity`. The servo must be much slower than the
//! packing: a Hertz contact between mm grains rings with a period of ~20
//! steps and a stress wave crosses a specimen of ten grains in a few hundred,
//! so α = 0.002 (a time constant of 500 steps) is the default; α ≥ 0.05
//! couples the controller to the contact oscillations and the wall stress
//! then fluctuates by tens of percent.
//!
//! Affine motion (the walled RVE of `crate::rve`): the whole space moves
//! with the homogeneous velocity field `v(x) = L (x − c)` about a fixed
//! centre c, so over a step `x ↦ c + A (x − c)` with the step map
//! `A = exp(Δt L)` (exactly orthogonal for a rotation, skew L, so a rigid
//! rotation does not stretch the cell). A wall point follows that map and
//! its normal follows `n ↦ A⁻ᵀ n / |·|`, so the plane stays the image of
//! its reference plane under the accumulated deformation gradient
//! `F = Π exp(Δt L)` (six such walls on
//! the faces of a box bound the parallelepiped F·box). The velocity of the
//! wall at a contact point x is `L (x − c)`, not one translation velocity.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Default servo gain α (fraction of the stress error removed per step).
pub const DEFAULT_SERVO_GAIN: f64 = 0.002;

/// How a wall moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum WallMotion {
    Fixed,
    /// Prescribed translation velocity (m/s).
    Velocity(Vector3<f64>),
    /// Servo-controlled to the compressive normal stress `stress` (Pa).
    Servo {
        stress: f64,
        gain: f64,
        max_velocity: f64,
    },
    /// Moves with the homogeneous velocity field `v(x) = L (x − centre)`:
    /// `velocity_gradient` L (1/s), `centre` c (m), see the module doc.
    Affine {
        velocity_gradient: Matrix3<f64>,
        centre: Vector3<f64>,
    },
}

/// One planar wall and its per-particle contact history.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Wall {
    /// A point of the plane (m).
    pub point: Vector3<f64>,
    /// Unit normal pointing into the specimen.
    pub normal: Vector3<f64>,
    pub material: usize,
    /// Particle–wall friction μ₂ (overrides the particle material's).
    pub friction: Option<f64>,
    /// Area of the face (m²) when given; otherwise from the wall box.
    pub area: Option<f64>,
    pub motion: WallMotion,
    /// Current translation velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Tangential history per particle (m).
    pub history: Vec<Vector3<f64>>,
    /// Force exerted by the particles on the wall this step (N).
    pub force: Vector3<f64>,
    /// Sum of the Hertz normal stiffnesses of its contacts (N/m).
    pub stiffness: f64,
    /// Number of particles touching it this step.
    pub contacts: usize,
}

/// Bit of wall w in a particle's wall mask (the touching masks of the
/// system, the near-wall marks); walls beyond the 64th share the last bit
/// (their slots are then visited whenever one of them is marked, which is
/// merely slower).
#[inline]
pub fn wall_bit(w: usize) -> u64 {
    1u64 << w.min(63)
}

/// The walls whose bits `mask` has set, in ascending order, of `n_walls`
/// walls (bit 63 stands for walls 63 and beyond, [`wall_bit`]): one turn
/// per set bit, not one per wall.
#[inline]
pub fn walls_in(mask: u64, n_walls: usize) -> impl Iterator<Item = usize> {
    let low = mask & !wall_bit(63);
    let bits = std::iter::successors((low != 0).then_some(low), |&bits| {
        let rest = bits & (bits - 1);
        (rest != 0).then_some(rest)
    });
    let beyond = if mask & wall_bit(63) != 0 {
        63..n_walls
    } else {
        0..0
    };
    bits.map(|bits| bits.trailing_zeros() as usize)
        .chain(beyond)
}

impl Wall {
    pub fn new(
        point: Vector3<f64>,
        normal: Vector3<f64>,
        material: usize,
        motion: WallMotion,
    ) -> Wall {
        let velocity = match &motion {
            WallMotion::Velocity(v) => *v,
            _ => Vector3::zeros(),
        };
        Wall {
            point,
            normal: normal.normalize(),
            material,
            friction: None,
            area: None,
            motion,
            velocity,
            history: Vec::new(),
            force: Vector3::zeros(),
            stiffness: 0.0,
            contacts: 0,
        }
    }

    /// Signed distance of `x` from the plane along the normal (m).
    #[inline]
    pub fn signed_distance(&self, x: &Vector3<f64>) -> f64 {
        (x - self.point).dot(&self.normal)
    }

    /// Scalar position of the plane along its normal, `p·n` (m), as in the
    /// `wall{K}_pos` column.
    pub fn position(&self) -> f64 {
        self.point.dot(&self.normal)
    }

    /// Compressive normal stress the particles exert on the wall (Pa).
    pub fn normal_stress(&self, area: f64) -> f64 {
        if area > 0.0 {
            -self.force.dot(&self.normal) / area
        } else {
            0.0
        }
    }

    /// Velocity of the wall's material point at `x` (m/s): `L (x − c)` for
    /// an affine wall, its translation velocity otherwise.
    #[inline]
    pub fn velocity_at(&self, x: &Vector3<f64>) -> Vector3<f64> {
        match &self.motion {
            WallMotion::Affine {
                velocity_gradient,
                centre,
            } => velocity_gradient * (x - centre),
            _ => self.velocity,
        }
    }

    /// Move the wall over one step Δt (s): translate by `velocity Δt`, or,
    /// for an affine wall, map point and normal by `exp(Δt L)` (module doc);
    /// `velocity` then holds the velocity `L (p − c)` of its point p.
    pub fn advance(&mut self, dt: f64) {
        let WallMotion::Affine {
            velocity_gradient,
            centre,
        } = &self.motion
        else {
            self.point += self.velocity * dt;
            return;
        };
        if *velocity_gradient == Matrix3::zeros() {
            self.velocity = Vector3::zeros();
            return;
        }
        let map = (velocity_gradient * dt).exp();
        self.point = centre + map * (self.point - centre);
        if let Some(inverse) = map.try_inverse() {
            self.normal = (inverse.transpose() * self.normal).normalize();
        }
        self.velocity = velocity_gradient * (self.point - centre);
    }

    /// Update the velocity of a servo wall from this step's force.
    pub fn servo_update(&mut self, area: f64, dt: f64) {
        if let WallMotion::Servo {
            stress,
            gain,
            max_velocity,
        } = self.motion
        {
            let error = stress - self.normal_stress(area);
            let speed = if self.stiffness > 0.0 {
                gain * error * area / (self.stiffness * dt)
            } else {
                max_velocity
            };
            self.velocity = self.normal * speed.clamp(-max_velocity, max_velocity);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `walls_in` lists exactly the walls w whose `wall_bit(w)` the mask
    /// has, ascending: for every mask over 5 walls, for masks over 70 walls
    /// (walls 63 to 69 share bit 63), and none for an empty mask.
    #[test]
    fn walls_in_lists_the_walls_of_the_set_bits_in_order() {
        let by_filter = |mask: u64, n: usize| -> Vec<usize> {
            (0..n).filter(|&w| mask & wall_bit(w) != 0).collect()
        };
        for mask in 0..32u64 {
            assert_eq!(walls_in(mask, 5).collect::<Vec<_>>(), by_filter(mask, 5));
        }
        let masks = [
            0,
            1,
            wall_bit(63),
            wall_bit(62) | wall_bit(63),
            0x8000_0000_0000_0105,
        ];
        for mask in masks {
            assert_eq!(walls_in(mask, 70).collect::<Vec<_>>(), by_filter(mask, 70));
        }
        let expected = vec![0, 2, 8, 63, 64, 65, 66, 67, 68, 69];
        assert_eq!(
            walls_in(0x8000_0000_0000_0105, 70).collect::<Vec<_>>(),
            expected
        );
        assert_eq!(walls_in(0, 70).count(), 0);
    }
}
