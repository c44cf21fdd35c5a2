//! Timing of the ellipsoid narrow phase against a sphere–sphere distance
//! check (not a correctness test; ignored by default). Run with
//! `cargo test --release --test ellipsoid_narrow_bench -- --ignored --nocapture`.

use fexdem::dem::ellipsoid::{
    ellipsoid_contact, ellipsoid_plane_contact, may_touch, ContactResult, Ellipsoid, EllipsoidPose,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use fexdem::dem::packing::uniform_rotation as random_rotation;

fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    Vector3::new(s * phi.cos(), s * phi.sin(), z)
}

/// CPU time of this thread (ns) from the scheduler (`/proc/thread-self/schedstat`,
/// first field), so that other processes on a shared machine do not inflate
/// the numbers; `None` where unavailable.
fn thread_cpu_ns() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

/// ns per call of `f`, sweeping the `n` items repeatedly until 0.2 s of CPU
/// time have passed (the scheduler statistics advance in ticks of a few
/// ms), best of 3 such passes; thread CPU time, or wall time where the
/// scheduler statistics are unavailable.
fn time_ns(n: usize, mut f: impl FnMut(usize) -> f64) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let cpu0 = thread_cpu_ns();
        let start = Instant::now();
        let mut acc = 0.0;
        let mut calls = 0;
        let elapsed = loop {
            for i in 0..n {
                acc += f(i);
            }
            calls += n;
            let wall = start.elapsed().as_secs_f64() * 1e9;
            let used = match (cpu0, thread_cpu_ns()) {
                (Some(a), Some(b)) => b - a,
                _ => wall,
            };
            if used >= 2e8 {
                break used;
            }
        };
        black_box(acc);
        best = best.min(elapsed / calls as f64);
    }
    best
}

#[test]
#[ignore]
fn narrow_phase_cost() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let n = 20_000;
    let mut pairs = Vec::with_capacity(n);
    let mut moved = Vec::with_capacity(n);
    for _ in 0..n {
        let r = rng.random_range(1e-3..2.5e-3);
        let e = Ellipsoid::new(r, 0.8 * r, 0.6 * r).unwrap();
        let (qa, qb, u) = (
            random_rotation(&mut rng),
            random_rotation(&mut rng),
            random_unit(&mut rng),
        );
        let delta = 10f64.powf(rng.random_range(-8.0..-5.0));
        let a = EllipsoidPose::new(e, Vector3::zeros(), qa);
        let b0 = EllipsoidPose::new(e, Vector3::zeros(), qb);
        let xb = a.support(&u) - b0.support(&(-u)) - u * delta;
        let b = EllipsoidPose::new(e, xb, qb);
        // The same pair one DEM step later: B turned by 1e-6 rad.
        let spin = UnitQuaternion::from_scaled_axis(random_unit(&mut rng) * 1e-6);
        moved.push((a, EllipsoidPose::new(e, xb, spin * qb)));
        pairs.push((a, b));
    }
    let normals: Vec<Vector3<f64>> = pairs
        .iter()
        .map(|(a, b)| match ellipsoid_contact(a, b, None) {
            ContactResult::Touching(c) => c.normal,
            other => panic!("{other:?}"),
        })
        .collect();
    let overlap = |r: ContactResult| match r {
        ContactResult::Touching(c) => c.overlap,
        _ => 0.0,
    };
    let iterations = |r: ContactResult| match r {
        ContactResult::Touching(c) => c.iterations as f64,
        _ => 0.0,
    };
    let cold = time_ns(n, |i| {
        overlap(ellipsoid_contact(
            black_box(&moved[i].0),
            black_box(&moved[i].1),
            None,
        ))
    });
    let warm = time_ns(n, |i| {
        overlap(ellipsoid_contact(
            black_box(&moved[i].0),
            black_box(&moved[i].1),
            Some(normals[i]),
        ))
    });
    let cold_it: f64 = (0..n)
        .map(|i| iterations(ellipsoid_contact(&moved[i].0, &moved[i].1, None)))
        .sum::<f64>()
        / n as f64;
    let warm_it: f64 = (0..n)
        .map(|i| {
            iterations(ellipsoid_contact(
                &moved[i].0,
                &moved[i].1,
                Some(normals[i]),
            ))
        })
        .sum::<f64>()
        / n as f64;
    // Near but separated pairs (gap 1e-6 m): the centre line or the
    // previous normal is then usually a separating axis.
    let apart: Vec<(EllipsoidPose, EllipsoidPose)> = pairs
        .iter()
        .zip(&normals)
        .map(|((a, b), u)| {
            (
                *a,
                EllipsoidPose::new(b.shape, b.center + u * 1e-6, b.orientation),
            )
        })
        .collect();
    let separated = time_ns(n, |i| {
        overlap(ellipsoid_contact(
            black_box(&apart[i].0),
            black_box(&apart[i].1),
            Some(normals[i]),
        ))
    });
    let separated_cold = time_ns(n, |i| {
        overlap(ellipsoid_contact(
            black_box(&apart[i].0),
            black_box(&apart[i].1),
            None,
        ))
    });
    let rejection = time_ns(n, |i| {
        may_touch(black_box(&moved[i].0), black_box(&moved[i].1), 0.0) as u8 as f64
    });
    let wall = Vector3::new(0.0, 0.0, 1.0);
    let plane = time_ns(n, |i| {
        let p = &moved[i].0;
        let p0 = p.center - wall * (p.support_value(&wall) - 1e-7 - p.center.dot(&wall));
        ellipsoid_plane_contact(black_box(p), black_box(&p0), &wall).map_or(0.0, |c| c.overlap)
    });
    let pose_update = time_ns(n, |i| {
        let (a, _) = &moved[i];
        black_box(EllipsoidPose::new(a.shape, a.center, a.orientation)).m[(0, 0)]
    });
    // Sphere reference: the distance check and overlap/normal of one pair.
    let spheres: Vec<(Vector3<f64>, f64, Vector3<f64>, f64)> = pairs
        .iter()
        .map(|(a, b)| {
            (
                a.center,
                a.shape.semi_axes().y,
                b.center,
                b.shape.semi_axes().y,
            )
        })
        .collect();
    let sphere = time_ns(n, |i| {
        let (xa, ra, xb, rb) = black_box(&spheres[i]);
        let d = xb - xa;
        let dist2 = d.norm_squared();
        let reach = ra + rb;
        if dist2 < reach * reach {
            let dist = dist2.sqrt();
            let normal = d / dist;
            reach - dist + normal.x
        } else {
            0.0
        }
    });
    println!("ellipsoid-ellipsoid cold: {cold:8.1} ns/query ({cold_it:.2} Newton iterations)");
    println!("ellipsoid-ellipsoid warm: {warm:8.1} ns/query ({warm_it:.2} Newton iterations)");
    println!("separated by 1e-6 m, warm:  {separated:6.1} ns/query");
    println!("separated by 1e-6 m, cold:  {separated_cold:6.1} ns/query");
    println!("may_touch (touching pairs): {rejection:6.1} ns/query");
    println!("ellipsoid-plane:          {plane:8.1} ns/query");
    println!("EllipsoidPose::new:       {pose_update:8.1} ns/particle");
    println!("sphere-sphere check:      {sphere:8.1} ns/query");
    println!(
        "ratio warm/sphere = {:.0}, cold/sphere = {:.0}",
        warm / sphere,
        cold / sphere
    );
}
