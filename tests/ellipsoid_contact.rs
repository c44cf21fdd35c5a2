//! Ellipsoid–ellipsoid narrow phase against independent truths:
//! sphere–sphere closed forms, axis-aligned pairs with overlaps from the
//! semi-axes, pairs constructed to touch at a chosen common normal, and a
//! brute-force minimisation of the Minkowski-difference support function.

use fexdem::dem::ellipsoid::{
    cached_contact, ellipsoid_contact, may_touch, ContactFailure, ContactResult, Ellipsoid,
    EllipsoidContact, EllipsoidPose,
};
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

/// Angle between vectors, accurate when nearly parallel.
fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

fn touching(r: ContactResult) -> EllipsoidContact {
    match r {
        ContactResult::Touching(c) => c,
        other => panic!("expected Touching, got {other:?}"),
    }
}

/// Test-own support point offset from the centre, from the body frame:
/// y* = A² v / |A v|, v = Rᵀ u (the farthest point of the ellipsoid along u).
fn support_offset(e: &Ellipsoid, q: &UnitQuaternion<f64>, u: &Vector3<f64>) -> Vector3<f64> {
    let s = e.semi_axes();
    let v = q.inverse() * u;
    let av = v.component_mul(&s);
    q * (av.component_mul(&s) / av.norm())
}

/// Test-own support value h(u) - u·x_c = |A Rᵀ u|.
fn support_radius(e: &Ellipsoid, q: &UnitQuaternion<f64>, u: &Vector3<f64>) -> f64 {
    (q.inverse() * u).component_mul(&e.semi_axes()).norm()
}

/// Place B so that A and B share the common normal `u` (A → B) with the
/// support points p_A = s_A(u), p_B = s_B(-u) and p_A - p_B = δ u. This is
/// a stationary configuration of the penetration depth with value δ; for
/// |δ| below the smallest radius-of-curvature sum of A - B (Blaschke's
/// rolling ball) it is the exact overlap (δ > 0) or minus the gap (δ < 0).
struct Constructed {
    a: EllipsoidPose,
    b: EllipsoidPose,
    normal: Vector3<f64>,
    point_a: Vector3<f64>,
    point_b: Vector3<f64>,
}

fn construct(
    ea: Ellipsoid,
    eb: Ellipsoid,
    qa: UnitQuaternion<f64>,
    qb: UnitQuaternion<f64>,
    u: Vector3<f64>,
    delta: f64,
    xa: Vector3<f64>,
) -> Constructed {
    let oa = support_offset(&ea, &qa, &u);
    let ob = support_offset(&eb, &qb, &(-u));
    let xb = xa + oa - ob - u * delta;
    Constructed {
        a: EllipsoidPose::new(ea, xa, qa),
        b: EllipsoidPose::new(eb, xb, qb),
        normal: u,
        point_a: xa + oa,
        point_b: xb + ob,
    }
}

/// Relative curvature tensor from the implicit-surface principal curvatures
/// and directions at p_A and p_B (an independent route), as R*.
fn hertz_radius_from_surfaces(
    a: &EllipsoidPose,
    b: &EllipsoidPose,
    pa: &Vector3<f64>,
    pb: &Vector3<f64>,
    n: &Vector3<f64>,
) -> f64 {
    let mut k = Matrix3::zeros();
    for (pose, p) in [(a, pa), (b, pb)] {
        let pc = pose.shape.principal_curvatures(&pose.to_body(p));
        let (d1, d2) = (pose.rotation * pc.dir1, pose.rotation * pc.dir2);
        k += d1 * d1.transpose() * pc.k1 + d2 * d2.transpose() * pc.k2;
    }
    let t1 = n.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
    let t2 = n.cross(&t1);
    let (kxx, kxy, kyy) = ((k * t1).dot(&t1), (k * t2).dot(&t1), (k * t2).dot(&t2));
    1.0 / (kxx * kyy - kxy * kxy).sqrt()
}

fn aspect_shapes() -> Vec<Ellipsoid> {
    vec![
        Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap(),
        Ellipsoid::new(2.5e-3, 2.0e-3, 1.5e-3).unwrap(),
        Ellipsoid::new(1.5e-3, 0.75e-3, 0.375e-3).unwrap(),
    ]
}

/// Spheres: δ = r_A + r_B - |d|, n = d/|d|, point in the middle of the
/// overlap, R* = r_A r_B/(r_A + r_B), whatever the orientations.
#[test]
fn sphere_limit_is_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for k in 0..500 {
        let (ra, rb) = (
            rng.random_range(1e-3..2.5e-3),
            rng.random_range(1e-3..2.5e-3),
        );
        let delta = 10f64.powf(rng.random_range(-8.0..-4.0));
        let n = random_unit(&mut rng);
        let xa = Vector3::new(
            rng.random_range(0.0..0.02),
            rng.random_range(0.0..0.02),
            rng.random_range(0.0..0.02),
        );
        let xb = xa + n * (ra + rb - delta);
        let a = EllipsoidPose::new(
            Ellipsoid::sphere(ra).unwrap(),
            xa,
            random_rotation(&mut rng),
        );
        let b = EllipsoidPose::new(
            Ellipsoid::sphere(rb).unwrap(),
            xb,
            random_rotation(&mut rng),
        );
        let c = touching(ellipsoid_contact(&a, &b, None));
        let d = xb - xa;
        let exact_delta = ra + rb - d.norm();
        let exact_n = d.normalize();
        assert!(
            (c.overlap - exact_delta).abs() < 1e-12,
            "case {k}: {} vs {}",
            c.overlap,
            exact_delta
        );
        assert!((c.normal - exact_n).norm() < 1e-12);
        let exact_point = xa + exact_n * (ra - exact_delta / 2.0);
        assert!((c.point - exact_point).norm() < 1e-12);
        let exact_r = ra * rb / (ra + rb);
        assert!((c.radius_effective - exact_r).abs() < 1e-12 * exact_r);
        assert!((c.relative_curvatures()[0] - 1.0 / exact_r).abs() < 1e-9 / exact_r);
        assert!((c.relative_curvatures()[1] - 1.0 / exact_r).abs() < 1e-9 / exact_r);
    }
}

/// Aligned principal axes, centres on a common axis: δ from the semi-axes
/// and relative curvatures a/b², a/c² (tip to tip) etc.
#[test]
fn axis_aligned_pairs_are_exact() {
    let ea = Ellipsoid::new(1.3e-3, 0.9e-3, 0.5e-3).unwrap();
    let eb = Ellipsoid::new(1.0e-3, 0.8e-3, 0.6e-3).unwrap();
    let (sa, sb) = (ea.semi_axes(), eb.semi_axes());
    let flip = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI); // still aligned
    let xa = Vector3::new(0.004, 0.005, 0.006);
    for axis in 0..3 {
        for delta in [1e-8, 1e-7, 1e-6, 1e-5] {
            for qb in [UnitQuaternion::identity(), flip] {
                let dist = sa[axis] + sb[axis] - delta;
                let mut d = Vector3::zeros();
                d[axis] = dist;
                let a = EllipsoidPose::new(ea, xa, UnitQuaternion::identity());
                let b = EllipsoidPose::new(eb, xa + d, qb);
                let c = touching(ellipsoid_contact(&a, &b, None));
                assert!(
                    (c.overlap - delta).abs() < 1e-12,
                    "axis {axis}: {} vs {delta}",
                    c.overlap
                );
                let mut n = Vector3::zeros();
                n[axis] = 1.0;
                assert!(angle(&c.normal, &n) < 1e-12);
                // Tip of axis i: curvature along j is s_i / s_j².
                let (j, l) = ((axis + 1) % 3, (axis + 2) % 3);
                let kj = sa[axis] / sa[j].powi(2) + sb[axis] / sb[j].powi(2);
                let kl = sa[axis] / sa[l].powi(2) + sb[axis] / sb[l].powi(2);
                let r_exact = 1.0 / (kj * kl).sqrt();
                assert!((c.radius_effective - r_exact).abs() < 1e-12 * r_exact);
                assert!((c.relative_curvatures()[0] - kj.max(kl)).abs() < 1e-9 * kj.max(kl));
                assert!((c.relative_curvatures()[1] - kj.min(kl)).abs() < 1e-9 * kj.max(kl));
                let mut p = xa;
                p[axis] += sa[axis] - delta / 2.0;
                assert!((c.point - p).norm() < 1e-12);
            }
        }
    }
}

/// Random orientations at a chosen common normal: the returned points lie
/// on the surfaces, their implicit normals are anti-parallel along the
/// returned normal, δ, normal and points equal the construction, and R*
/// matches the implicit-surface curvatures.
#[test]
fn constructed_contacts_random_orientations() {
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    let shapes = aspect_shapes();
    let (mut worst_delta, mut worst_angle, mut max_iter) = (0.0_f64, 0.0_f64, 0);
    for k in 0..4000 {
        let ea = shapes[k % shapes.len()];
        let eb = shapes[(k / shapes.len()) % shapes.len()];
        let delta = 10f64.powi(-8 + (k % 5) as i32); // 1e-8 .. 1e-4 m
        let xa = Vector3::new(
            rng.random_range(0.0..0.02),
            rng.random_range(0.0..0.02),
            rng.random_range(0.0..0.02),
        );
        let t = construct(
            ea,
            eb,
            random_rotation(&mut rng),
            random_rotation(&mut rng),
            random_unit(&mut rng),
            delta,
            xa,
        );
        let c = touching(ellipsoid_contact(&t.a, &t.b, None));
        let err = (c.overlap - delta).abs();
        worst_delta = worst_delta.max(err);
        assert!(err < 1e-12, "case {k}: overlap {} vs {delta}", c.overlap);
        let ang = angle(&c.normal, &t.normal);
        worst_angle = worst_angle.max(ang);
        assert!(ang < 1e-9, "case {k}: normal off by {ang} rad");
        max_iter = max_iter.max(c.iterations);
        assert!(t.a.implicit(&c.point_a).abs() < 1e-12 && t.b.implicit(&c.point_b).abs() < 1e-12);
        assert!(angle(&t.a.normal(&c.point_a), &c.normal) < 1e-9);
        assert!(angle(&t.b.normal(&c.point_b), &(-c.normal)) < 1e-9);
        assert!((c.point_a - t.point_a).norm() < 1e-12 && (c.point_b - t.point_b).norm() < 1e-12);
        assert!((c.point - 0.5 * (t.point_a + t.point_b)).norm() < 1e-12);
        assert!(((c.point_a - c.point_b).dot(&c.normal) - c.overlap).abs() < 1e-15);
        let r = hertz_radius_from_surfaces(&t.a, &t.b, &c.point_a, &c.point_b, &c.normal);
        assert!(
            (c.radius_effective - r).abs() < 1e-8 * r,
            "R* {} vs {r}",
            c.radius_effective
        );
    }
    println!("constructed: worst |Δδ| = {worst_delta:.3e} m, worst angle = {worst_angle:.3e} rad, max iterations = {max_iter}");
}

/// Test-own penetration depth function δ(u) = |A_A R_Aᵀ u| + |A_B R_Bᵀ u| - u·d.
fn overlap_along(a: &EllipsoidPose, b: &EllipsoidPose, u: &Vector3<f64>) -> f64 {
    support_radius(&a.shape, &a.orientation, u) + support_radius(&b.shape, &b.orientation, u)
        - u.dot(&(b.center - a.center))
}

/// Brute force: min of δ(u) over a Fibonacci sphere of 20,000 directions,
/// then a derivative-free compass search (8 directions, step halving down
/// to 1e-10 rad) from the 4 best samples.
fn brute_force_overlap(a: &EllipsoidPose, b: &EllipsoidPose) -> f64 {
    let n = 20_000;
    let golden = PI * (3.0 - 5f64.sqrt());
    let mut samples: Vec<(f64, Vector3<f64>)> = (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let s = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            let u = Vector3::new(s * phi.cos(), s * phi.sin(), z);
            (overlap_along(a, b, &u), u)
        })
        .collect();
    samples.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut best = f64::INFINITY;
    for &(mut f, mut u) in samples.iter().take(4) {
        let mut step = 0.05;
        while step > 1e-10 {
            let t1 = u.cross(&Vector3::new(0.6, 0.7, -0.2)).normalize();
            let t2 = u.cross(&t1);
            let mut improved = false;
            for k in 0..8 {
                let th = PI / 4.0 * k as f64;
                let trial = (u + (t1 * th.cos() + t2 * th.sin()) * step).normalize();
                let ft = overlap_along(a, b, &trial);
                if ft < f {
                    f = ft;
                    u = trial;
                    improved = true;
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        best = best.min(f);
    }
    best
}

/// Random poses near contact: the method agrees with the brute-force
/// minimum to < 1e-9 m (overlapping), and reports Separated exactly when the
/// brute force finds a gap; a pair whose surface sampling shows a point of
/// A inside B is never reported Separated.
#[test]
fn random_poses_agree_with_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let shapes = [
        Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap(),
        Ellipsoid::new(1e-3, 1e-3, 0.2e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.2e-3, 0.2e-3).unwrap(),
    ];
    let (mut worst, mut touching_cases, mut separated_cases) = (0.0_f64, 0, 0);
    for k in 0..240 {
        // Mostly the paper's grains and 1:0.5:0.25; one pair in four
        // involves a flat or a needle-like grain.
        let pick = |i: usize| if i % 4 == 3 { 2 + (i / 4) % 2 } else { i % 2 };
        let (ea, eb) = (shapes[pick(k)], shapes[pick(k / 3)]);
        let (qa, qb) = (random_rotation(&mut rng), random_rotation(&mut rng));
        let w = random_unit(&mut rng);
        // Overlap along the centre line between -0.1 and 1 times the
        // smallest radius-of-curvature sum (-1e-5 .. 1e-4 m for the paper's
        // grains): the true overlap is smaller still.
        let (sa, sb) = (ea.semi_axes(), eb.semi_axes());
        let reach = (sa.z * sa.z / sa.x + sb.z * sb.z / sb.x).min(1e-4);
        let along = reach * rng.random_range(-0.1..1.0);
        let dist = support_radius(&ea, &qa, &w) + support_radius(&eb, &qb, &w) - along;
        let xa = Vector3::new(0.01, 0.01, 0.01);
        let a = EllipsoidPose::new(ea, xa, qa);
        let b = EllipsoidPose::new(eb, xa + w * dist, qb);
        let truth = brute_force_overlap(&a, &b);
        match ellipsoid_contact(&a, &b, None) {
            ContactResult::Touching(c) => {
                touching_cases += 1;
                assert!(
                    truth > -1e-15,
                    "case {k}: Touching but brute force gap {truth}"
                );
                worst = worst.max((c.overlap - truth).abs());
                assert!(
                    (c.overlap - truth).abs() < 1e-9,
                    "case {k}: {} vs {truth}",
                    c.overlap
                );
                assert!(
                    c.overlap <= truth + 1e-15,
                    "method above the global minimum"
                );
            }
            ContactResult::Separated => {
                separated_cases += 1;
                assert!(
                    truth < 1e-15,
                    "case {k}: Separated but brute force overlap {truth}"
                );
                assert!(
                    !surface_sample_overlaps(&a, &b),
                    "case {k}: missed an overlap"
                );
            }
            ContactResult::Failed(f) => panic!("case {k}: {f}"),
        }
    }
    println!("brute force: {touching_cases} touching, {separated_cases} separated, worst |Δδ| = {worst:.3e} m");
    assert!(touching_cases > 40 && separated_cases > 10);
}

/// True when some sampled surface point of A lies strictly inside B.
fn surface_sample_overlaps(a: &EllipsoidPose, b: &EllipsoidPose) -> bool {
    let s = a.shape.semi_axes();
    let n = 200;
    (0..=n).any(|i| {
        (0..2 * n).any(|j| {
            let (th, ph) = (PI * i as f64 / n as f64, PI * j as f64 / n as f64);
            let y = Vector3::new(
                s.x * th.sin() * ph.cos(),
                s.y * th.sin() * ph.sin(),
                s.z * th.cos(),
            );
            b.implicit(&(a.center + a.rotation * y)) < 0.0
        })
    })
}

/// Wherever dense surface sampling proves an overlap, the method reports
/// Touching (overlaps down to the sampling resolution, flat and elongated).
#[test]
fn overlap_found_by_sampling_is_never_missed() {
    let mut rng = ChaCha8Rng::seed_from_u64(34);
    let shapes = [
        Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap(),
        Ellipsoid::new(1e-3, 1e-3, 0.2e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.2e-3, 0.2e-3).unwrap(),
    ];
    let mut proven = 0;
    for k in 0..150 {
        let (ea, eb) = (shapes[k % 3], shapes[(k / 3) % 3]);
        let (qa, qb) = (random_rotation(&mut rng), random_rotation(&mut rng));
        let w = random_unit(&mut rng);
        let along = rng.random_range(-1e-5..2e-4);
        let dist = support_radius(&ea, &qa, &w) + support_radius(&eb, &qb, &w) - along;
        let a = EllipsoidPose::new(ea, Vector3::zeros(), qa);
        let b = EllipsoidPose::new(eb, w * dist, qb);
        if surface_sample_overlaps(&a, &b) || surface_sample_overlaps(&b, &a) {
            proven += 1;
            assert!(
                matches!(ellipsoid_contact(&a, &b, None), ContactResult::Touching(_)),
                "case {k} missed"
            );
            assert!(may_touch(&a, &b, 0.0));
        }
    }
    println!("sampling proved {proven} overlaps of 150 pairs; all found");
    assert!(proven > 20, "only {proven} sampled overlaps");
}

/// Swapping A and B flips the normal and keeps δ and the contact point.
#[test]
fn swapping_bodies_flips_the_normal_only() {
    let mut rng = ChaCha8Rng::seed_from_u64(35);
    let shapes = aspect_shapes();
    for k in 0..500 {
        let delta = 10f64.powi(-8 + (k % 5) as i32);
        let t = construct(
            shapes[k % 4],
            shapes[(k / 4) % 4],
            random_rotation(&mut rng),
            random_rotation(&mut rng),
            random_unit(&mut rng),
            delta,
            Vector3::new(0.01, 0.0, 0.02),
        );
        let ab = touching(ellipsoid_contact(&t.a, &t.b, None));
        let ba = touching(ellipsoid_contact(&t.b, &t.a, None));
        assert!((ab.normal + ba.normal).norm() < 1e-12);
        assert!((ab.overlap - ba.overlap).abs() < 1e-15);
        assert!((ab.point - ba.point).norm() < 1e-15);
        assert!((ab.point_a - ba.point_b).norm() < 1e-15);
        assert!((ab.radius_effective - ba.radius_effective).abs() < 1e-12 * ab.radius_effective);
    }
}

/// δ = 1e-10 m is found; a gap of 1e-10 m is Separated; pairs far apart are
/// rejected by `may_touch`, and a rejection is only made beyond the margin.
#[test]
fn near_touching_and_separated_pairs() {
    let mut rng = ChaCha8Rng::seed_from_u64(36);
    let shapes = aspect_shapes();
    for k in 0..400 {
        let (ea, eb) = (shapes[k % 4], shapes[(k / 4) % 4]);
        let (qa, qb, u) = (
            random_rotation(&mut rng),
            random_rotation(&mut rng),
            random_unit(&mut rng),
        );
        let xa = Vector3::new(0.003, 0.004, 0.005);
        let near = construct(ea, eb, qa, qb, u, 1e-10, xa);
        let c = touching(ellipsoid_contact(&near.a, &near.b, None));
        assert!((c.overlap - 1e-10).abs() < 1e-15, "{}", c.overlap);
        assert!(angle(&c.normal, &u) < 1e-9);
        assert!(may_touch(&near.a, &near.b, 0.0));
        let apart = construct(ea, eb, qa, qb, u, -1e-10, xa);
        assert_eq!(
            ellipsoid_contact(&apart.a, &apart.b, None),
            ContactResult::Separated
        );
        assert!(may_touch(&apart.a, &apart.b, 1e-6));
        let gap = 1e-4;
        let far = construct(ea, eb, qa, qb, u, -gap, xa);
        assert_eq!(
            ellipsoid_contact(&far.a, &far.b, None),
            ContactResult::Separated
        );
        assert!(
            may_touch(&far.a, &far.b, gap * 1.0001),
            "rejected within the margin"
        );
        let very_far = EllipsoidPose::new(eb, xa + u * 10.0 * ea.bounding_radius(), qb);
        assert!(!may_touch(&near.a, &very_far, 1e-4));
    }
}

/// Non-finite input is an error, never a contact.
#[test]
fn non_finite_input_fails_loudly() {
    let e = Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap();
    let a = EllipsoidPose::new(e, Vector3::zeros(), UnitQuaternion::identity());
    let b = EllipsoidPose::new(
        e,
        Vector3::new(f64::NAN, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    assert_eq!(
        ellipsoid_contact(&a, &b, None),
        ContactResult::Failed(ContactFailure::NonFinite)
    );
    // The pair loop's path too, touching or not, with or without a cached
    // normal or axis, for a NaN centre and a NaN orientation.
    let mut bad_turn = UnitQuaternion::identity().into_inner();
    bad_turn.w = f64::NAN;
    let c = EllipsoidPose::new(
        e,
        Vector3::new(1.5e-3, 0.0, 0.0),
        UnitQuaternion::new_unchecked(bad_turn),
    );
    for other in [&b, &c] {
        for touching in [false, true] {
            for start in [Vector3::zeros(), Vector3::x()] {
                let mut cache = start;
                assert_eq!(
                    cached_contact(&a, other, &mut cache, touching),
                    ContactResult::Failed(ContactFailure::NonFinite),
                    "touching {touching}, cache {start:?}"
                );
            }
        }
    }
}

/// A pair rotating slowly (1e-4 rad per step) in contact: warm starts from
/// the previous normal need fewer Newton iterations than cold starts, and
/// give the same contact.
#[test]
fn warm_start_reduces_iterations() {
    let ea = Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap();
    let eb = Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(37);
    let (qa0, qb0, u0) = (
        random_rotation(&mut rng),
        random_rotation(&mut rng),
        random_unit(&mut rng),
    );
    let spin_a = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8).normalize() * 1e-4);
    let spin_b = UnitQuaternion::from_scaled_axis(Vector3::new(-0.7, 0.1, 0.4).normalize() * 1e-4);
    let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(0.2, 0.9, 0.1).normalize() * 5e-5);
    let (mut qa, mut qb, mut u) = (qa0, qb0, u0);
    let (mut cold_total, mut warm_total) = (0, 0);
    let mut previous: Option<Vector3<f64>> = None;
    for step in 0..200 {
        let delta = 1e-6 * (1.0 + 0.5 * (step as f64 * 0.05).sin());
        let t = construct(ea, eb, qa, qb, u, delta, Vector3::new(0.01, 0.01, 0.01));
        let cold = touching(ellipsoid_contact(&t.a, &t.b, None));
        let warm = touching(ellipsoid_contact(&t.a, &t.b, previous));
        assert!((cold.overlap - warm.overlap).abs() < 1e-15);
        assert!(angle(&cold.normal, &warm.normal) < 1e-12);
        cold_total += cold.iterations;
        warm_total += warm.iterations;
        if step > 0 {
            assert!(
                warm.iterations <= cold.iterations,
                "step {step}: warm {} > cold {}",
                warm.iterations,
                cold.iterations
            );
        }
        previous = Some(warm.normal);
        qa = spin_a * qa;
        qb = spin_b * qb;
        u = tilt * u;
    }
    println!("iterations over 200 steps: cold {cold_total}, warm {warm_total}");
    assert!(warm_total < cold_total);
}

/// Very flat (1 : 1 : 0.1), very elongated (1 : 0.1 : 0.1) and strongly
/// tri-axial (1 : 0.3 : 0.1) grains, constructed contacts with overlaps up
/// to a tenth of the smallest radius-of-curvature sum: δ, normal and
/// points exact, never missed, never failed.
#[test]
fn extreme_aspect_ratios_constructed() {
    let mut rng = ChaCha8Rng::seed_from_u64(38);
    let shapes = [
        Ellipsoid::new(1e-3, 1e-3, 0.1e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.1e-3, 0.1e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.3e-3, 0.1e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap(),
    ];
    let (mut worst_delta, mut worst_angle, mut max_iter) = (0.0_f64, 0.0_f64, 0);
    for k in 0..4000 {
        let (ea, eb) = (shapes[k % 4], shapes[(k / 4) % 4]);
        let (sa, sb) = (ea.semi_axes(), eb.semi_axes());
        let reach = sa.z * sa.z / sa.x + sb.z * sb.z / sb.x;
        let delta = 0.1 * reach * 10f64.powi(-((k % 4) as i32)); // down to 1e-4 of the reach
        let t = construct(
            ea,
            eb,
            random_rotation(&mut rng),
            random_rotation(&mut rng),
            random_unit(&mut rng),
            delta,
            Vector3::new(0.01, 0.02, 0.03),
        );
        let c = touching(ellipsoid_contact(&t.a, &t.b, None));
        worst_delta = worst_delta.max((c.overlap - delta).abs());
        worst_angle = worst_angle.max(angle(&c.normal, &t.normal));
        max_iter = max_iter.max(c.iterations);
        assert!(
            (c.overlap - delta).abs() < 1e-12,
            "case {k}: {} vs {delta}",
            c.overlap
        );
        assert!(angle(&c.normal, &t.normal) < 1e-9, "case {k}");
        assert!((c.point_a - t.point_a).norm() < 1e-12 && (c.point_b - t.point_b).norm() < 1e-12);
    }
    println!("extreme shapes: worst |Δδ| = {worst_delta:.3e} m, worst angle = {worst_angle:.3e} rad, max iterations = {max_iter}");
}

/// A bad warm start (the flipped normal, a random direction, a zero or NaN
/// vector) never changes the answer: it is discarded or the method falls
/// back to the centre line.
#[test]
fn bad_warm_starts_give_the_cold_answer() {
    let mut rng = ChaCha8Rng::seed_from_u64(39);
    let shapes = [
        Ellipsoid::new(1e-3, 1e-3, 0.1e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap(),
    ];
    for k in 0..600 {
        let (ea, eb) = (shapes[k % 3], shapes[(k / 3) % 3]);
        let u = random_unit(&mut rng);
        let t = construct(
            ea,
            eb,
            random_rotation(&mut rng),
            random_rotation(&mut rng),
            u,
            1e-6,
            Vector3::new(0.01, 0.01, 0.01),
        );
        let cold = touching(ellipsoid_contact(&t.a, &t.b, None));
        for w in [
            -u,
            random_unit(&mut rng),
            Vector3::zeros(),
            Vector3::new(f64::NAN, 0.0, 0.0),
        ] {
            let c = touching(ellipsoid_contact(&t.a, &t.b, Some(w)));
            assert!(
                (c.overlap - 1e-6).abs() < 1e-12,
                "case {k}, warm {w:?}: overlap {}",
                c.overlap
            );
            assert!(angle(&c.normal, &u) < 1e-9 && angle(&c.normal, &cold.normal) < 1e-9);
        }
    }
}

/// Far outside the DEM regime, started at a maximum of δ(u): two identical
/// aligned ellipsoids with (almost) coincident centres. The minimum
/// translation distance is 2c along ±z (δ(u) = 2|A u| - u·d); the method
/// leaves the maximum (the centre line along the a-axis) along the negative
/// curvature and finds it.
#[test]
fn coincident_centres_escape_the_maximum() {
    let e = Ellipsoid::new(1e-3, 0.7e-3, 0.4e-3).unwrap();
    let a = EllipsoidPose::new(e, Vector3::zeros(), UnitQuaternion::identity());
    for offset in [
        Vector3::new(1e-9, 0.0, 0.0),
        Vector3::new(0.0, 1e-9, 0.0),
        Vector3::zeros(),
    ] {
        let b = EllipsoidPose::new(e, offset, UnitQuaternion::identity());
        let c = touching(ellipsoid_contact(&a, &b, None));
        assert!(
            (c.overlap - 2.0 * e.semi_axes().z).abs() < 2e-9,
            "{offset:?}: {}",
            c.overlap
        );
        assert!(c.normal.z.abs() > 1.0 - 1e-9, "{:?}", c.normal);
    }
}

/// The pair loop's `cached_contact` keeps the last normal of a touching pair
/// and the last separating axis of a pair apart. It must give the outcome of
/// the plain path, `may_touch` (margin 0) then `ellipsoid_contact` warm
/// started from the last normal, bit for bit. 40 pairs of tri-axial grains
/// of different aspect ratios, started apart and random in orientation,
/// approach, overlap and part again along random straight paths while both
/// spin, over 400 steps; every step of every pair is compared. The count of
/// steps that the cached axis alone settled shows the cache is used.
#[test]
fn cached_separating_axis_gives_the_plain_outcome() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let shapes = [
        Ellipsoid::new(1e-3, 0.8e-3, 0.6e-3).unwrap(),
        Ellipsoid::new(1e-3, 0.5e-3, 0.25e-3).unwrap(),
        Ellipsoid::new(0.7e-3, 0.7e-3, 0.7e-3).unwrap(),
    ];
    let (mut compared, mut touching_steps, mut settled_by_axis) = (0, 0, 0);
    for pair in 0..40 {
        let (ea, eb) = (shapes[pair % 3], shapes[(pair / 3) % 3]);
        let reach = ea.bounding_radius() + eb.bounding_radius();
        // B passes A at a miss distance below the sum of the smallest semi-axes
        // on about half of the pairs, so contacts are made and broken.
        let direction = random_unit(&mut rng);
        let side = random_unit(&mut rng).cross(&direction).normalize();
        let miss = rng.random_range(0.0..1.2) * (ea.semi_axes().z + eb.semi_axes().z);
        let start = -direction * (1.2 * reach) + side * miss;
        let travel = direction * (2.4 * reach / 400.0);
        let spin_a = UnitQuaternion::from_scaled_axis(random_unit(&mut rng) * 2e-3);
        let spin_b = UnitQuaternion::from_scaled_axis(random_unit(&mut rng) * 2e-3);
        let (mut qa, mut qb) = (random_rotation(&mut rng), random_rotation(&mut rng));
        let (mut cache, mut was_touching) = (Vector3::zeros(), false);
        let mut last_normal: Option<Vector3<f64>> = None;
        for step in 0..400 {
            let a = EllipsoidPose::new(ea, Vector3::zeros(), qa);
            let b = EllipsoidPose::new(eb, start + travel * step as f64, qb);
            let plain = if may_touch(&a, &b, 0.0) {
                ellipsoid_contact(&a, &b, last_normal)
            } else {
                ContactResult::Separated
            };
            let before = cache;
            let cached = cached_contact(&a, &b, &mut cache, was_touching);
            assert_eq!(cached, plain, "pair {pair} step {step}");
            compared += 1;
            match cached {
                ContactResult::Touching(c) => {
                    touching_steps += 1;
                    assert_eq!(cache, c.normal, "the cache holds the new normal");
                    last_normal = Some(c.normal);
                    was_touching = true;
                }
                ContactResult::Separated => {
                    if !was_touching && before != Vector3::zeros() && cache == before {
                        settled_by_axis += 1;
                    }
                    // What the cache holds while apart is a separating axis.
                    if cache != Vector3::zeros() {
                        assert!(
                            overlap_along(&a, &b, &cache) < 0.0,
                            "pair {pair} step {step}"
                        );
                    }
                    last_normal = None;
                    was_touching = false;
                }
                ContactResult::Failed(f) => panic!("pair {pair} step {step}: {f}"),
            }
            qa = spin_a * qa;
            qb = spin_b * qb;
        }
    }
    println!(
        "{compared} steps compared, {touching_steps} touching, {settled_by_axis} settled by the cached axis"
    );
    assert!(touching_steps > 1000, "contacts are made: {touching_steps}");
    assert!(
        settled_by_axis > 1000,
        "the cache is used: {settled_by_axis}"
    );
}
