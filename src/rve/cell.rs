//! The deformable cell of a strain-driven RVE: the reference box, the
//! accumulated deformation gradient F and the current velocity gradient L.
//!
//! Material points of the cell follow `x = c + F (X − c)` about the fixed
//! centre c of the reference box, so the velocity field is
//! `v(x) = L (x − c)` with `Ḟ = L F`. Over one step the engine applies
//! the step map `exp(Δt L)` (see `dem::boundary::wall`; the periodic cell
//! uses the same map), and the cell updates `F ← exp(Δt L) F` in the same
//! step, so F and the walls stay consistent to round-off; a constant L
//! over n steps gives `F = exp(n Δt L)` (a rigid rotation stays one). Volume `V = det F · V₀`; a face of reference normal N₀ and
//! area A₀ has the current area `A = det F |F⁻ᵀ N₀| A₀` (Nanson).
//!
//! Boundary kinds:
//! * `walls`: six affine walls on the faces of the box (the walls of
//!   indices `first_wall .. first_wall + 6`, order −x, +x, −y, +y, −z, +z
//!   faces, normals pointing into the box);
//! * `periodic`: the engine's periodic cell (`DemSystem::periodic`, see
//!   `dem::boundary::periodic`), whose edges `h = F h₀` follow L with the
//!   step map `exp(Δt L)`; the cell reads F back as `h h₀⁻¹`.

use crate::dem::boundary::wall::{Wall, WallMotion};
use crate::dem::system::DemSystem;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The boundary of a strain-driven RVE.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Boundary {
    /// Six affine walls, `system.walls[first_wall..first_wall + 6]`.
    Walls { first_wall: usize },
    /// The periodic cell `system.periodic` (no walls).
    Periodic,
}

/// Geometry and kinematics of the cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub boundary: Boundary,
    /// Reference box corners (m).
    pub reference_lower: Vector3<f64>,
    pub reference_upper: Vector3<f64>,
    /// Accumulated deformation gradient F (−).
    pub deformation_gradient: Matrix3<f64>,
    /// Velocity gradient L of the current step (1/s).
    pub velocity_gradient: Matrix3<f64>,
}

/// Unit normals (into the box) of the six faces, in wall order.
const FACE_NORMALS: [[f64; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];

impl Cell {
    /// An undeformed cell on the box `lower`–`upper`.
    pub fn new(boundary: Boundary, lower: Vector3<f64>, upper: Vector3<f64>) -> Cell {
        Cell {
            boundary,
            reference_lower: lower,
            reference_upper: upper,
            deformation_gradient: Matrix3::identity(),
            velocity_gradient: Matrix3::zeros(),
        }
    }

    /// The fixed centre c of the affine map (m), also the RVE centre x0.
    pub fn centre(&self) -> Vector3<f64> {
        (self.reference_lower + self.reference_upper) * 0.5
    }

    /// Reference volume V₀ (m³).
    pub fn reference_volume(&self) -> f64 {
        (self.reference_upper - self.reference_lower).product()
    }

    /// Current volume `V = det F · V₀` (m³).
    pub fn volume(&self) -> f64 {
        self.deformation_gradient.determinant() * self.reference_volume()
    }

    /// Small-strain measure of the accumulated deformation,
    /// `ε = sym(F − I)`, in Voigt order with engineering shears.
    pub fn strain_voigt(&self) -> [f64; 6] {
        let h = self.deformation_gradient - Matrix3::identity();
        [
            h[(0, 0)],
            h[(1, 1)],
            h[(2, 2)],
            h[(0, 1)] + h[(1, 0)],
            h[(1, 2)] + h[(2, 1)],
            h[(2, 0)] + h[(0, 2)],
        ]
    }

    /// The six affine walls on the faces of `lower`–`upper` (order −x, +x,
    /// −y, +y, −z, +z; point at the face centre, normal into the box),
    /// with L = 0 about the box centre.
    pub fn face_walls(lower: Vector3<f64>, upper: Vector3<f64>, material: usize) -> Vec<Wall> {
        let centre = (lower + upper) * 0.5;
        FACE_NORMALS
            .iter()
            .enumerate()
            .map(|(face, n)| {
                let normal = Vector3::new(n[0], n[1], n[2]);
                let axis = face / 2;
                let mut point = centre;
                point[axis] = if face % 2 == 0 {
                    lower[axis]
                } else {
                    upper[axis]
                };
                let motion = WallMotion::Affine {
                    velocity_gradient: Matrix3::zeros(),
                    centre,
                };
                let mut wall = Wall::new(point, normal, material, motion);
                wall.area = Some(face_area(&lower, &upper, axis));
                wall
            })
            .collect()
    }

    /// Set the velocity gradient L (1/s) of the next step, on the cell and
    /// on its walls.
    pub fn set_velocity_gradient(&mut self, system: &mut DemSystem, l: Matrix3<f64>) {
        self.velocity_gradient = l;
        let centre = self.centre();
        match self.boundary {
            Boundary::Walls { first_wall } => {
                for wall in &mut system.walls[first_wall..first_wall + 6] {
                    wall.motion = WallMotion::Affine {
                        velocity_gradient: l,
                        centre,
                    };
                }
            }
            Boundary::Periodic => {
                if let Some(periodic) = system.periodic.as_mut() {
                    periodic.velocity_gradient = l;
                }
            }
        }
    }

    /// Update F after a step in which the boundary moved: walls
    /// `F ← exp(Δt L) F` (the walls' own map), periodic `F = h h₀⁻¹`.
    pub fn advance(&mut self, system: &DemSystem, dt: f64) {
        match self.boundary {
            Boundary::Walls { .. } => {
                if self.velocity_gradient != Matrix3::zeros() {
                    self.deformation_gradient =
                        (self.velocity_gradient * dt).exp() * self.deformation_gradient;
                }
            }
            Boundary::Periodic => {
                if let Some(periodic) = &system.periodic {
                    let h0 = self.reference_upper - self.reference_lower;
                    self.deformation_gradient =
                        periodic.h * Matrix3::from_diagonal(&h0.map(|c| 1.0 / c));
                }
            }
        }
    }

    /// Current face areas (Nanson) written to the walls (for the tractions
    /// and the Cauchy check of the stress report).
    pub fn update_wall_areas(&self, system: &mut DemSystem) {
        let f = &self.deformation_gradient;
        let (det, cofactor) = match f.try_inverse() {
            Some(inverse) => (f.determinant(), inverse.transpose()),
            None => return,
        };
        match self.boundary {
            Boundary::Walls { first_wall } => {
                for (face, n) in FACE_NORMALS.iter().enumerate() {
                    let n0 = Vector3::new(n[0], n[1], n[2]);
                    let a0 = face_area(&self.reference_lower, &self.reference_upper, face / 2);
                    system.walls[first_wall + face].area = Some(det * (cofactor * n0).norm() * a0);
                }
            }
            Boundary::Periodic => {}
        }
    }
}

/// Area of the reference faces normal to `axis` (m²).
fn face_area(lower: &Vector3<f64>, upper: &Vector3<f64>, axis: usize) -> f64 {
    (0..3)
        .filter(|&k| k != axis)
        .map(|k| upper[k] - lower[k])
        .product()
}

/// Volume (m³) and centre (m) of the parallelepiped bounded by the affine
/// walls of a system (the first six walls with affine motion, in face
/// order), from the planes alone: with the separations `d_k` of the three
/// pairs of planes and their normals `n_k`, `V = d₁ d₂ d₃ / |det[n₁ n₂ n₃]|`,
/// and the centre is where the three mid-planes meet. `None` when the
/// system has no six affine walls. Used where only the engine state is at
/// hand (the `fexdem rve` observer); equals `det F · V₀` to round-off.
pub fn parallelepiped_of(system: &DemSystem) -> Option<(f64, Vector3<f64>)> {
    let first = system
        .walls
        .iter()
        .position(|w| matches!(w.motion, WallMotion::Affine { .. }))?;
    let walls = system.walls.get(first..first + 6)?;
    let mut normals = Matrix3::zeros();
    let mut mid = Vector3::zeros();
    let mut separation = 1.0;
    for axis in 0..3 {
        let (low, high) = (&walls[2 * axis], &walls[2 * axis + 1]);
        let n = low.normal;
        let d = (high.point - low.point).dot(&n);
        separation *= d;
        normals.set_row(axis, &n.transpose());
        mid[axis] = 0.5 * (low.point + high.point).dot(&n);
    }
    let det = normals.determinant().abs();
    let centre = normals.try_inverse()? * mid;
    (det > 0.0).then_some((separation / det, centre))
}
