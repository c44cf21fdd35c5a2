//! Surface curvature of an ellipsoid and the Hertz effective radius.
//!
//! Two independent routes to the same tensor are provided (and cross-checked
//! in the tests):
//!
//! * from the implicit surface `f(y) = yᵀ D y - 1`, `D = diag(1/a², 1/b², 1/c²)`:
//!   the shape operator on the tangent plane is `S = Tᵀ D T / |D y|`
//!   (T an orthonormal tangent basis), whose eigenvalues are the principal
//!   curvatures κ1 ≥ κ2 > 0 (1/m);
//! * from the support function `h(u) = sqrt(uᵀ M u)`, `M = R A² Rᵀ`: its
//!   Hessian restricted to the tangent plane at the unit normal `u`,
//!   `W = Tᵀ M T / h - (Tᵀ M u)(Tᵀ M u)ᵀ / h³` (m), is the tensor of the
//!   principal radii of curvature at the support point, `W = S⁻¹`.
//!
//! Hertz effective radius (used for ellipsoid–plane and ellipsoid–ellipsoid
//! contacts): with `K = S_A + S_B` the relative curvature tensor in the
//! common tangent plane (S_B = 0 for a plane), its eigenvalues are the
//! principal relative curvatures `1/R'`, `1/R''`, and we use
//! `R* = sqrt(R' R'') = 1 / sqrt(det K)` — the equivalent radius `R_e` of
//! Hertz's elliptical contact (Johnson, *Contact Mechanics*, 1985, §4.2,
//! eq. 4.28–4.33). With it the circular-contact formula
//! `F = 4/3 E* sqrt(R_e) δ^{3/2}` reproduces the exact elliptical
//! force–approach relation to within a few per cent for `R'/R'' ≲ 10` (the
//! correction factor `F2(e)` of Johnson's Fig. 4.4 stays close to 1), it is
//! exact for spheres (`R' = R'' = R1 R2/(R1+R2)`), symmetric in A and B, and
//! it needs no elliptic integrals — the usual DEM choice. The arithmetic
//! mean of the curvatures would overestimate the stiffness of elongated
//! contacts; the Gaussian-curvature radius is the geometric mean used here.

use super::shape::Ellipsoid;
use nalgebra::{Matrix3, Vector2, Vector3};

/// A symmetric 2×2 tensor `[[xx, xy], [xy, yy]]` on a tangent plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sym2 {
    pub xx: f64,
    pub xy: f64,
    pub yy: f64,
}

impl Sym2 {
    /// `t_iᵀ M t_j` for a symmetric 3×3 `M` and tangent vectors `t1`, `t2`.
    #[inline(always)]
    pub fn project(m: &Matrix3<f64>, t1: &Vector3<f64>, t2: &Vector3<f64>) -> Self {
        let mt1 = m * t1;
        let mt2 = m * t2;
        Self {
            xx: t1.dot(&mt1),
            xy: t2.dot(&mt1),
            yy: t2.dot(&mt2),
        }
    }

    #[inline(always)]
    pub fn det(&self) -> f64 {
        self.xx * self.yy - self.xy * self.xy
    }

    #[inline(always)]
    pub fn trace(&self) -> f64 {
        self.xx + self.yy
    }

    #[inline(always)]
    pub fn add(&self, o: &Self) -> Self {
        Self {
            xx: self.xx + o.xx,
            xy: self.xy + o.xy,
            yy: self.yy + o.yy,
        }
    }

    /// `self + s I`.
    #[inline(always)]
    pub fn shift(&self, s: f64) -> Self {
        Self {
            xx: self.xx + s,
            xy: self.xy,
            yy: self.yy + s,
        }
    }

    /// Inverse (caller guarantees `det != 0`).
    #[inline(always)]
    pub fn inverse(&self) -> Self {
        let inv = 1.0 / self.det();
        Self {
            xx: self.yy * inv,
            xy: -self.xy * inv,
            yy: self.xx * inv,
        }
    }

    /// Solve `self x = r` (caller guarantees `det != 0`).
    #[inline(always)]
    pub fn solve(&self, r: &Vector2<f64>) -> Vector2<f64> {
        let inv = 1.0 / self.det();
        Vector2::new(
            (self.yy * r.x - self.xy * r.y) * inv,
            (self.xx * r.y - self.xy * r.x) * inv,
        )
    }

    /// Eigenvalues `(λ1, λ2)`, `λ1 ≥ λ2`.
    #[inline]
    pub fn eigenvalues(&self) -> (f64, f64) {
        let mean = 0.5 * (self.xx + self.yy);
        let half = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        (mean + half, mean - half)
    }

    /// Unit eigenvector (in tangent coordinates) of the larger eigenvalue.
    pub fn major_eigenvector(&self) -> Vector2<f64> {
        let angle = 0.5 * (2.0 * self.xy).atan2(self.xx - self.yy);
        Vector2::new(angle.cos(), angle.sin())
    }
}

/// An orthonormal basis `(t1, t2)` of the plane normal to the unit vector
/// `n` (Duff et al., JCGT 6(1), 2017; the branch switches at `n_z = 0`).
#[inline(always)]
pub fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let sign = 1.0_f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vector3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vector3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Principal curvatures and directions at a surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrincipalCurvatures {
    /// Larger principal curvature κ1 (1/m).
    pub k1: f64,
    /// Smaller principal curvature κ2 ≤ κ1 (1/m).
    pub k2: f64,
    /// Unit tangent direction of κ1 (same frame as the query point).
    pub dir1: Vector3<f64>,
    /// Unit tangent direction of κ2.
    pub dir2: Vector3<f64>,
}

impl Ellipsoid {
    /// Principal curvatures at a body-frame surface point from the implicit
    /// surface: eigen-decomposition of the shape operator
    /// `S = Tᵀ D T / |D y|`, `D = diag(1/a², 1/b², 1/c²)` (1/m). Directions
    /// are returned in the body frame.
    pub fn principal_curvatures(&self, body_point: &Vector3<f64>) -> PrincipalCurvatures {
        let s = self.semi_axes();
        let d = Vector3::new(1.0 / (s.x * s.x), 1.0 / (s.y * s.y), 1.0 / (s.z * s.z));
        let grad = body_point.component_mul(&d);
        let g = grad.norm();
        let n = grad / g;
        let (t1, t2) = tangent_basis(&n);
        let shape_op = Sym2::project(&Matrix3::from_diagonal(&d), &t1, &t2);
        let shape_op = Sym2 {
            xx: shape_op.xx / g,
            xy: shape_op.xy / g,
            yy: shape_op.yy / g,
        };
        let (k1, k2) = shape_op.eigenvalues();
        let e = shape_op.major_eigenvector();
        let dir1 = t1 * e.x + t2 * e.y;
        let dir2 = n.cross(&dir1);
        PrincipalCurvatures { k1, k2, dir1, dir2 }
    }
}

/// Tensor of principal radii of curvature (m) at the support point of the
/// ellipsoid `M = R A² Rᵀ` in the unit direction `u`, in the tangent basis
/// `(t1, t2)` of `u`: the tangent Hessian of `h(u) = sqrt(uᵀ M u)`,
/// `W = Tᵀ M T / h - (Tᵀ M u)(Tᵀ M u)ᵀ / h³`.
#[inline]
pub fn radii_tensor(
    m: &Matrix3<f64>,
    u: &Vector3<f64>,
    t1: &Vector3<f64>,
    t2: &Vector3<f64>,
) -> Sym2 {
    let mu = m * u;
    radii_tensor_from(m, &mu, u.dot(&mu).sqrt(), t1, t2)
}

/// [`radii_tensor`] given `mu = M u` and `h = sqrt(uᵀ M u)`, which the
/// support point needs too (one division).
#[inline(always)]
pub fn radii_tensor_from(
    m: &Matrix3<f64>,
    mu: &Vector3<f64>,
    h: f64,
    t1: &Vector3<f64>,
    t2: &Vector3<f64>,
) -> Sym2 {
    let tmt = Sym2::project(m, t1, t2);
    let g1 = t1.dot(mu);
    let g2 = t2.dot(mu);
    let inv_h = 1.0 / h;
    let inv_h3 = inv_h * inv_h * inv_h;
    Sym2 {
        xx: tmt.xx * inv_h - g1 * g1 * inv_h3,
        xy: tmt.xy * inv_h - g1 * g2 * inv_h3,
        yy: tmt.yy * inv_h - g2 * g2 * inv_h3,
    }
}

/// Hertz effective radius `R* = sqrt(R' R'') = 1/sqrt(det K)` (m) from the
/// relative curvature tensor `K` (1/m); see the module doc for the choice.
#[inline]
pub fn hertz_radius(relative_curvature: &Sym2) -> f64 {
    1.0 / relative_curvature.det().sqrt()
}

impl super::shape::EllipsoidPose {
    /// Principal curvatures (1/m) and global-frame principal directions at a
    /// global surface point (see [`Ellipsoid::principal_curvatures`]).
    pub fn principal_curvatures(&self, x: &Vector3<f64>) -> PrincipalCurvatures {
        let body = self.shape.principal_curvatures(&self.to_body(x));
        PrincipalCurvatures {
            dir1: self.rotation * body.dir1,
            dir2: self.rotation * body.dir2,
            ..body
        }
    }
}
