//! Exact ellipsoid–plane contact against closed forms: the centre height at
//! touching is sqrt(nᵀ Q n), Q = Σ a_i² v_i v_iᵀ (v_i the rotated body axes),
//! the deepest point is the surface point whose outward normal is -n, and
//! the Hertz radius at an axis tip is sqrt of the product of the tip radii.

use fexdem::dem::ellipsoid::{ellipsoid_plane_contact, plane_overlap, Ellipsoid, EllipsoidPose};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

use fexdem::dem::packing::uniform_rotation as random_rotation;

fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    Vector3::new(s * phi.cos(), s * phi.sin(), z)
}

fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Random orientations, random wall normals, overlaps 1e-8 .. 1e-4 m.
#[test]
fn overlap_and_deepest_point_match_closed_form() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let shapes = [
        (1e-3, 0.8e-3, 0.6e-3),
        (1e-3, 0.5e-3, 0.25e-3),
        (2e-3, 1.9e-3, 0.3e-3),
    ];
    for (a, b, c) in shapes {
        let e = Ellipsoid::new(a, b, c).unwrap();
        for k in 0..200 {
            let q = random_rotation(&mut rng);
            let n = random_unit(&mut rng);
            let p0 = Vector3::new(0.01, -0.02, 0.005);
            // Q from the rotated axes, independent of the code's R A² Rᵀ.
            let axes = [q * Vector3::x(), q * Vector3::y(), q * Vector3::z()];
            let qm: Matrix3<f64> = axes
                .iter()
                .zip([a, b, c])
                .map(|(v, s)| v * v.transpose() * (s * s))
                .sum();
            let rest_height = n.dot(&(qm * n)).sqrt();
            let overlap = 10f64.powf(-8.0 + 4.0 * (k % 5) as f64 / 4.0);
            let centre = p0 + n * (rest_height - overlap) + random_unit(&mut rng).cross(&n) * 1e-3;
            let pose = EllipsoidPose::new(e, centre, q);
            let contact = ellipsoid_plane_contact(&pose, &p0, &n).expect("overlapping");
            assert!(
                (contact.overlap - overlap).abs() < 1e-15,
                "{} vs {}",
                contact.overlap,
                overlap
            );
            assert_eq!(contact.normal, n);
            // Deepest point: on the surface, outward normal -n, depth δ.
            let x = contact.deepest_point;
            assert!(pose.implicit(&x).abs() < 1e-12);
            assert!(angle(&pose.normal(&x), &(-n)) < 1e-9);
            assert!(((x - p0).dot(&n) + overlap).abs() < 1e-15);
            // Contact point on the plane, straight above the deepest point.
            assert!((contact.point - p0).dot(&n).abs() < 1e-15);
            assert!((contact.point - x).cross(&n).norm() < 1e-15);
            // Gaussian curvature at the deepest point (closed form) gives R*.
            let y = pose.to_body(&x);
            let h2 = (y.x / (a * a)).powi(2) + (y.y / (b * b)).powi(2) + (y.z / (c * c)).powi(2);
            let gauss = 1.0 / ((a * b * c).powi(2) * h2 * h2);
            assert!(
                (contact.radius_effective - 1.0 / gauss.sqrt()).abs()
                    < 1e-10 * contact.radius_effective
            );
            let [r1, r2] = contact.radii;
            assert!((r1 * r2).sqrt() - contact.radius_effective < 1e-12 * r1);
            assert!(r1 >= r2 && r2 >= c * c / a * (1.0 - 1e-12) && r1 <= a * a / c * (1.0 + 1e-12));
        }
    }
}

/// Standing on the tip of the a-axis: radii b²/a, c²/a, R* = bc/a.
/// Lying on the c-axis: radii a²/c, b²/c, R* = ab/c.
#[test]
fn hertz_radius_at_axis_tips() {
    let (a, b, c) = (1.2e-3, 0.9e-3, 0.4e-3);
    let e = Ellipsoid::new(a, b, c).unwrap();
    let n = Vector3::z();
    let p0 = Vector3::zeros();
    let standing = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI / 2.0);
    let pose = EllipsoidPose::new(e, Vector3::new(0.0, 0.0, a - 1e-6), standing);
    let contact = ellipsoid_plane_contact(&pose, &p0, &n).unwrap();
    assert!((contact.overlap - 1e-6).abs() < 1e-18);
    assert!(
        (contact.radii[0] - b * b / a).abs() < 1e-15
            && (contact.radii[1] - c * c / a).abs() < 1e-15
    );
    assert!((contact.radius_effective - b * c / a).abs() < 1e-15);
    let lying = EllipsoidPose::new(
        e,
        Vector3::new(0.0, 0.0, c - 1e-7),
        UnitQuaternion::identity(),
    );
    let contact = ellipsoid_plane_contact(&lying, &p0, &n).unwrap();
    assert!((contact.overlap - 1e-7).abs() < 1e-18);
    assert!(
        (contact.radii[0] - a * a / c).abs() < 1e-15
            && (contact.radii[1] - b * b / c).abs() < 1e-15
    );
    assert!((contact.radius_effective - a * b / c).abs() < 1e-15);
    assert!(contact.point.norm() < 1e-18);
}

/// A sphere reduces to δ = r - h exactly, contact point under the centre.
#[test]
fn sphere_on_plane() {
    let r = 1.7e-3;
    let pose = EllipsoidPose::new(
        Ellipsoid::sphere(r).unwrap(),
        Vector3::new(0.3, 0.2, r - 3e-8),
        UnitQuaternion::identity(),
    );
    let c = ellipsoid_plane_contact(&pose, &Vector3::zeros(), &Vector3::z()).unwrap();
    assert!((c.overlap - 3e-8).abs() < 1e-18);
    assert!((c.radius_effective - r).abs() < 1e-15);
    assert!((c.point - Vector3::new(0.3, 0.2, 0.0)).norm() < 1e-16);
}

/// A gap reports no contact; the signed overlap is minus the gap.
#[test]
fn separated_from_plane() {
    let e = Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap();
    let pose = EllipsoidPose::new(
        e,
        Vector3::new(0.0, 0.0, 0.6e-3 + 1e-9),
        UnitQuaternion::identity(),
    );
    assert!(ellipsoid_plane_contact(&pose, &Vector3::zeros(), &Vector3::z()).is_none());
    assert!((plane_overlap(&pose, &Vector3::zeros(), &Vector3::z()) + 1e-9).abs() < 1e-18);
}
