//! Shape, mass properties, support function and curvature of tri-axial
//! ellipsoids against closed forms and independent integrations.

use fexdem::dem::ellipsoid::curvature::{radii_tensor, tangent_basis};
use fexdem::dem::ellipsoid::{Ellipsoid, EllipsoidPose, ShapeError};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// Uniformly distributed rotation (Shoemake 1992).
fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (s1, s2) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = nalgebra::Quaternion::new(
        s2 * (2.0 * PI * u3).cos(),
        s1 * (2.0 * PI * u2).sin(),
        s1 * (2.0 * PI * u2).cos(),
        s2 * (2.0 * PI * u3).sin(),
    );
    UnitQuaternion::from_quaternion(q)
}

/// Angle between two vectors, accurate also when they are nearly parallel
/// (`acos` of the dot product loses half the digits there).
fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    Vector3::new(s * phi.cos(), s * phi.sin(), z)
}

/// Surface point of the body-frame ellipsoid at spherical angles.
fn surface_point(s: &Vector3<f64>, theta: f64, phi: f64) -> Vector3<f64> {
    Vector3::new(
        s.x * theta.sin() * phi.cos(),
        s.y * theta.sin() * phi.sin(),
        s.z * theta.cos(),
    )
}

fn shapes() -> Vec<Ellipsoid> {
    vec![
        Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap(),
        Ellipsoid::new(2.5e-3, 2.5e-3, 0.5e-3).unwrap(),
        Ellipsoid::sphere(1.5e-3).unwrap(),
    ]
}

#[test]
fn semi_axes_are_validated() {
    assert!(matches!(
        Ellipsoid::new(1.0, 2.0, 0.5),
        Err(ShapeError::Unordered { .. })
    ));
    assert!(matches!(
        Ellipsoid::new(1.0, 0.5, 0.8),
        Err(ShapeError::Unordered { .. })
    ));
    assert!(matches!(
        Ellipsoid::new(1.0, 0.5, 0.0),
        Err(ShapeError::NonPositive { .. })
    ));
    assert!(matches!(
        Ellipsoid::new(1.0, -0.5, -1.0),
        Err(ShapeError::NonPositive { .. })
    ));
    assert!(matches!(
        Ellipsoid::new(f64::NAN, 0.5, 0.2),
        Err(ShapeError::NonPositive { .. })
    ));
    assert!(matches!(
        Ellipsoid::new(f64::INFINITY, 0.5, 0.2),
        Err(ShapeError::NonPositive { .. })
    ));
    let e = Ellipsoid::new(1.0, 1.0, 1.0).unwrap();
    assert!(matches!(e.mass(-1.0), Err(ShapeError::BadDensity(_))));
    assert!(matches!(e.mass(f64::NAN), Err(ShapeError::BadDensity(_))));
}

/// Volume, principal inertia and second moments by slicing along x and
/// 3-point Gauss–Legendre in x (exact: the integrands are polynomials of
/// degree ≤ 4 in x). A slice at x is an ellipse with semi-axes
/// b' = b sqrt(1 - x²/a²), c' = c sqrt(1 - x²/a²), area π b'c',
/// ∫y² dA = π b'³c'/4, ∫z² dA = π b'c'³/4.
#[test]
fn mass_properties_match_slice_integration() {
    let nodes = [-(0.6_f64).sqrt(), 0.0, (0.6_f64).sqrt()];
    let weights = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
    let density = 2650.0;
    for e in shapes() {
        let s = e.semi_axes();
        let (mut vol, mut x2, mut y2, mut z2) = (0.0, 0.0, 0.0, 0.0);
        for (xi, w) in nodes.iter().zip(weights) {
            let x = s.x * xi;
            let f = 1.0 - x * x / (s.x * s.x);
            let (bp, cp) = (s.y * f.sqrt(), s.z * f.sqrt());
            let jac = w * s.x;
            vol += jac * PI * bp * cp;
            x2 += jac * x * x * PI * bp * cp;
            y2 += jac * PI * bp.powi(3) * cp / 4.0;
            z2 += jac * PI * bp * cp.powi(3) / 4.0;
        }
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            rel(e.volume(), vol) < 1e-14,
            "volume {} vs {}",
            e.volume(),
            vol
        );
        let m = e.mass(density).unwrap();
        assert!(rel(m, density * vol) < 1e-14);
        let (x2, y2, z2) = (density * x2, density * y2, density * z2);
        let inertia = e.principal_inertia(m);
        assert!(rel(inertia.x, y2 + z2) < 1e-13);
        assert!(rel(inertia.y, x2 + z2) < 1e-13);
        assert!(rel(inertia.z, x2 + y2) < 1e-13);
        let chi = e.principal_second_moment(m);
        assert!(rel(chi.x, x2) < 1e-13 && rel(chi.y, y2) < 1e-13 && rel(chi.z, z2) < 1e-13);
    }
}

/// chi = (tr J / 2) I - J, and chi, J rotate as tensors: R X_body Rᵀ with
/// R built column by column from the rotated body axes, and composing a
/// further rotation Q gives Q X Qᵀ.
#[test]
fn chi_and_inertia_rotate_as_tensors() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for e in shapes() {
        let m = e.mass(2650.0).unwrap();
        for _ in 0..50 {
            let q = random_rotation(&mut rng);
            let pose = EllipsoidPose::new(e, Vector3::new(0.1, -0.2, 0.3), q);
            let r = Matrix3::from_columns(&[q * Vector3::x(), q * Vector3::y(), q * Vector3::z()]);
            let scale = m * e.semi_axes().x.powi(2);
            let chi = pose.chi(m);
            let j = pose.inertia(m);
            let chi_body = Matrix3::from_diagonal(&e.principal_second_moment(m));
            let j_body = Matrix3::from_diagonal(&e.principal_inertia(m));
            assert!((chi - r * chi_body * r.transpose()).norm() < 1e-15 * scale);
            assert!((j - r * j_body * r.transpose()).norm() < 1e-15 * scale);
            let identity = Matrix3::identity() * (j.trace() / 2.0) - j;
            assert!((chi - identity).norm() < 1e-15 * scale);
            let q2 = random_rotation(&mut rng);
            let r2 = q2.to_rotation_matrix().into_inner();
            let pose2 = EllipsoidPose::new(e, pose.center, q2 * q);
            assert!((pose2.chi(m) - r2 * chi * r2.transpose()).norm() < 1e-15 * scale);
        }
    }
}

/// The support point lies on the surface, has outward normal u, and no
/// densely sampled surface point lies farther along u.
#[test]
fn support_point_is_the_farthest_surface_point() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for e in shapes() {
        let s = e.semi_axes();
        for _ in 0..20 {
            let pose = EllipsoidPose::new(
                e,
                Vector3::new(1e-3, 2e-3, -3e-3),
                random_rotation(&mut rng),
            );
            let u = random_unit(&mut rng);
            let p = pose.support(&u);
            assert!(pose.implicit(&p).abs() < 1e-14);
            assert!(angle(&pose.normal(&p), &u) < 1e-12);
            assert!((pose.support_value(&u) - u.dot(&p)).abs() < 1e-18);
            let mut best = f64::NEG_INFINITY;
            let n = 200;
            for i in 0..=n {
                for j in 0..2 * n {
                    let y = surface_point(&s, PI * i as f64 / n as f64, PI * j as f64 / n as f64);
                    let x = pose.center + pose.rotation * y;
                    best = best.max(u.dot(&x));
                }
            }
            let h = u.dot(&p);
            // Sampling spacing ~ π a / n; the sampled max is below h by at
            // most ~ a (π/n)² and never above it.
            assert!(best <= h + 1e-18, "sample beyond support: {best} > {h}");
            assert!(h - best < s.x * (PI / n as f64).powi(2), "gap {}", h - best);
        }
    }
}

/// At the tip of the a-axis the principal radii are b²/a and c²/a
/// (directions y, z); at the tip of the c-axis a²/c and b²/c (x, y).
#[test]
fn curvature_at_axis_tips() {
    for e in shapes() {
        let s = e.semi_axes();
        let (a, b, c) = (s.x, s.y, s.z);
        let tip_a = e.principal_curvatures(&Vector3::new(a, 0.0, 0.0));
        assert!((1.0 / tip_a.k1 - c * c / a).abs() < 1e-15);
        assert!((1.0 / tip_a.k2 - b * b / a).abs() < 1e-15);
        let tip_c = e.principal_curvatures(&Vector3::new(0.0, 0.0, -c));
        assert!((1.0 / tip_c.k1 - b * b / c).abs() < 1e-15);
        assert!((1.0 / tip_c.k2 - a * a / c).abs() < 1e-15);
        if b > c {
            assert!(tip_a.dir1.cross(&Vector3::z()).norm() < 1e-12);
        }
        if a > b {
            assert!(tip_c.dir1.cross(&Vector3::y()).norm() < 1e-12);
        }
    }
}

/// Gaussian and mean curvature at random surface points against the closed
/// forms K = 1/(a²b²c² h⁴), H = (a²+b²+c² - |y|²)/(2 a²b²c² h³),
/// h² = x²/a⁴ + y²/b⁴ + z²/c⁴; principal directions tangent and orthogonal.
/// The support-function radii tensor at the normal is the inverse.
#[test]
fn curvature_matches_closed_forms_and_support_hessian() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for e in shapes() {
        let s = e.semi_axes();
        let abc2 = (s.x * s.y * s.z).powi(2);
        for _ in 0..200 {
            let y = surface_point(
                &s,
                rng.random_range(0.0..PI),
                rng.random_range(0.0..2.0 * PI),
            );
            let h =
                (y.x.powi(2) / s.x.powi(4) + y.y.powi(2) / s.y.powi(4) + y.z.powi(2) / s.z.powi(4))
                    .sqrt();
            let gauss = 1.0 / (abc2 * h.powi(4));
            let mean = (s.norm_squared() - y.norm_squared()) / (2.0 * abc2 * h.powi(3));
            let pc = e.principal_curvatures(&y);
            assert!(pc.k1 >= pc.k2 && pc.k2 > 0.0);
            assert!(((pc.k1 * pc.k2) - gauss).abs() < 1e-12 * gauss);
            assert!((0.5 * (pc.k1 + pc.k2) - mean).abs() < 1e-12 * mean);
            let n = e.normal_body(&y);
            assert!(pc.dir1.dot(&n).abs() < 1e-12 && pc.dir2.dot(&n).abs() < 1e-12);
            assert!(pc.dir1.dot(&pc.dir2).abs() < 1e-12);
            // The same tensor from the support function's Hessian.
            let m = Matrix3::from_diagonal(&s.component_mul(&s));
            let (t1, t2) = tangent_basis(&n);
            let (r1, r2) = radii_tensor(&m, &n, &t1, &t2).eigenvalues();
            assert!(
                (r2 * pc.k1 - 1.0).abs() < 1e-10,
                "{} vs {}",
                r2,
                1.0 / pc.k1
            );
            assert!(
                (r1 * pc.k2 - 1.0).abs() < 1e-10,
                "{} vs {}",
                r1,
                1.0 / pc.k2
            );
        }
    }
}

/// In the global frame: the curvatures do not depend on the pose, the
/// directions are tangent to the global normal, and the normal section
/// along dir1 through the support point of a rotated ellipsoid bends with
/// curvature k1 (second difference of the support point along the
/// direction, an independent finite-difference check).
#[test]
fn global_frame_curvature() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let e = Ellipsoid::new(1e-3, 0.6e-3, 0.3e-3).unwrap();
    for _ in 0..50 {
        let pose = EllipsoidPose::new(e, Vector3::new(0.01, 0.02, 0.03), random_rotation(&mut rng));
        let u = random_unit(&mut rng);
        let x = pose.support(&u);
        let pc = pose.principal_curvatures(&x);
        let body = e.principal_curvatures(&pose.to_body(&x));
        assert!(
            (pc.k1 - body.k1).abs() < 1e-9 * body.k1 && (pc.k2 - body.k2).abs() < 1e-9 * body.k1
        );
        assert!(pc.dir1.dot(&u).abs() < 1e-12 && pc.dir2.dot(&u).abs() < 1e-12);
        // Radius of curvature of the normal section along dir1: turning the
        // normal by ε along dir1 moves the support point by ε/κ along dir1
        // to first order (Rodrigues: dp = W dn, W = S⁻¹).
        let eps = 1e-6;
        let moved = pose.support(&(u + pc.dir1 * eps).normalize());
        let radius = (moved - x).dot(&pc.dir1) / eps;
        assert!(
            (radius * pc.k1 - 1.0).abs() < 1e-4,
            "{radius} vs {}",
            1.0 / pc.k1
        );
    }
}
