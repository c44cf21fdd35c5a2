//! The tri-axial ellipsoid: semi-axes, mass properties, and its pose
//! (centre + orientation) with the support function.
//!
//! Body frame: the principal axes, the surface is
//! `f(y) = (y1/a)^2 + (y2/b)^2 + (y3/c)^2 - 1 = 0` with `a >= b >= c > 0`.
//! The orientation `q` maps body to global: `x = x_c + R(q) y`.

use crate::dem::shape::rotated_diagonal;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::f64::consts::PI;
use thiserror::Error;

/// Why a set of semi-axes (or a density) is not a valid ellipsoid.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ShapeError {
    /// A semi-axis is zero, negative, NaN or infinite.
    #[error("ellipsoid semi-axes must be finite and > 0 (m), got a = {a}, b = {b}, c = {c}")]
    NonPositive { a: f64, b: f64, c: f64 },
    /// The semi-axes are not ordered a >= b >= c.
    #[error("ellipsoid semi-axes must be ordered a >= b >= c, got a = {a}, b = {b}, c = {c}")]
    Unordered { a: f64, b: f64, c: f64 },
    /// The density is zero, negative, NaN or infinite.
    #[error("density must be finite and > 0 (kg/m3), got {0}")]
    BadDensity(f64),
}

/// A tri-axial ellipsoid in its body frame, semi-axes `a >= b >= c` (m).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ellipsoid {
    /// Semi-axes `[a, b, c]` along the body x, y, z axes (m), `a >= b >= c`.
    semi_axes: Vector3<f64>,
}

impl Ellipsoid {
    /// A validated ellipsoid: all semi-axes finite and positive, `a >= b >= c`.
    pub fn new(a: f64, b: f64, c: f64) -> Result<Self, ShapeError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !(positive(a) && positive(b) && positive(c)) {
            return Err(ShapeError::NonPositive { a, b, c });
        }
        if !(a >= b && b >= c) {
            return Err(ShapeError::Unordered { a, b, c });
        }
        Ok(Self {
            semi_axes: Vector3::new(a, b, c),
        })
    }

    /// A sphere of radius `r` as the ellipsoid `a = b = c = r`.
    pub fn sphere(r: f64) -> Result<Self, ShapeError> {
        Self::new(r, r, r)
    }

    /// Semi-axes `[a, b, c]` (m).
    pub fn semi_axes(&self) -> Vector3<f64> {
        self.semi_axes
    }

    /// Bounding-sphere radius: the largest semi-axis `a` (m).
    pub fn bounding_radius(&self) -> f64 {
        self.semi_axes.x
    }

    /// Volume `V = 4/3 π a b c` (m^3).
    pub fn volume(&self) -> f64 {
        let s = self.semi_axes;
        4.0 / 3.0 * PI * s.x * s.y * s.z
    }

    /// Mass `m = ρ V` (kg) for density `ρ` (kg/m^3).
    pub fn mass(&self, density: f64) -> Result<f64, ShapeError> {
        if !(density.is_finite() && density > 0.0) {
            return Err(ShapeError::BadDensity(density));
        }
        Ok(density * self.volume())
    }

    /// Principal moments of inertia about the centroid, body frame (kg m^2):
    /// `m/5 (b²+c², a²+c², a²+b²)`.
    pub fn principal_inertia(&self, mass: f64) -> Vector3<f64> {
        let s2 = self.semi_axes.component_mul(&self.semi_axes);
        mass / 5.0 * Vector3::new(s2.y + s2.z, s2.x + s2.z, s2.x + s2.y)
    }

    /// Principal second moments of mass, body frame (kg m^2):
    /// `chi_body = ∫ρ y yᵀ dV = m/5 diag(a², b², c²)`.
    pub fn principal_second_moment(&self, mass: f64) -> Vector3<f64> {
        mass / 5.0 * self.semi_axes.component_mul(&self.semi_axes)
    }

    /// Implicit function `f(y) = Σ (y_i/a_i)² - 1` at a body-frame point
    /// (dimensionless): `< 0` inside, `0` on the surface.
    pub fn implicit(&self, body_point: &Vector3<f64>) -> f64 {
        body_point.component_div(&self.semi_axes).norm_squared() - 1.0
    }

    /// Outward unit normal at a body-frame surface point,
    /// `n ∝ ∇f = 2 (y1/a², y2/b², y3/c²)` (body frame).
    pub fn normal_body(&self, body_point: &Vector3<f64>) -> Vector3<f64> {
        let s2 = self.semi_axes.component_mul(&self.semi_axes);
        body_point.component_div(&s2).normalize()
    }
}

/// An ellipsoid placed in the global frame: centre, orientation (body →
/// global) and the cached matrices the contact routines use.
///
/// Build one per particle per step with [`EllipsoidPose::new`]; every
/// contact of that particle reuses the cached `rotation` and `m`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EllipsoidPose {
    /// The shape (semi-axes).
    pub shape: Ellipsoid,
    /// Centroid `x_c` (m).
    pub center: Vector3<f64>,
    /// Orientation, body → global.
    pub orientation: UnitQuaternion<f64>,
    /// `R = R(q)`, cached.
    pub rotation: Matrix3<f64>,
    /// `M = R A² Rᵀ` with `A = diag(a, b, c)` (m²), cached. The support
    /// function is `x_c + M u / sqrt(uᵀ M u)`.
    pub m: Matrix3<f64>,
}

impl EllipsoidPose {
    /// Place `shape` with centroid `center` and orientation `orientation`.
    pub fn new(shape: Ellipsoid, center: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        let rotation = orientation.to_rotation_matrix().into_inner();
        let s2 = shape.semi_axes.component_mul(&shape.semi_axes);
        let m = rotated_diagonal(&rotation, &s2);
        Self {
            shape,
            center,
            orientation,
            rotation,
            m,
        }
    }

    /// Global point → body-frame coordinates `y = Rᵀ (x - x_c)` (m).
    pub fn to_body(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.tr_mul(&(x - self.center))
    }

    /// Implicit function at a global point (dimensionless, 0 on the surface).
    pub fn implicit(&self, x: &Vector3<f64>) -> f64 {
        self.shape.implicit(&self.to_body(x))
    }

    /// Outward unit normal at a global surface point.
    pub fn normal(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * self.shape.normal_body(&self.to_body(x))
    }

    /// Support function: the surface point farthest along the unit direction
    /// `u`, `s(u) = x_c + R A² Rᵀ u / |A Rᵀ u|` (m). Its outward normal is `u`.
    pub fn support(&self, u: &Vector3<f64>) -> Vector3<f64> {
        self.center + support_offset(&self.m, u)
    }

    /// Support value `h(u) = max_x u·x = u·x_c + |A Rᵀ u|` (m) for unit `u`.
    pub fn support_value(&self, u: &Vector3<f64>) -> f64 {
        u.dot(&self.center) + u.dot(&(self.m * u)).sqrt()
    }

    /// Inertia tensor about the centroid, global frame:
    /// `J = R diag(m/5 (b²+c², a²+c², a²+b²)) Rᵀ` (kg m²).
    pub fn inertia(&self, mass: f64) -> Matrix3<f64> {
        let d = self.shape.principal_inertia(mass);
        rotated_diagonal(&self.rotation, &d)
    }

    /// Second moment of mass about the centroid, global frame (DESIGN.md):
    /// `chi = (tr J / 2) I - J = R (m/5 diag(a², b², c²)) Rᵀ = (m/5) M` (kg m²).
    pub fn chi(&self, mass: f64) -> Matrix3<f64> {
        self.m * (mass / 5.0)
    }
}

/// `s(u) - x_c = M u / sqrt(uᵀ M u)` for unit `u` (m), `M = R A² Rᵀ`.
#[inline]
pub(crate) fn support_offset(m: &Matrix3<f64>, u: &Vector3<f64>) -> Vector3<f64> {
    let mu = m * u;
    mu / u.dot(&mu).sqrt()
}
