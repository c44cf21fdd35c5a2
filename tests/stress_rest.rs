//! States at rest (a = 0, Ω = 0, dΩ = 0), in exact static equilibrium built
//! by hand: static equivalence (eq. 12) = Bagi, modified Nicot = modified
//! De Saxcé = Bagi, and Bagi symmetric where Weber is not.

mod stress_common;

use fexdem::stress::diagnostics::{boundary_moment, rai, volume_moment};
use fexdem::stress::formulas::all_tensors;
use fexdem::stress::input::{ExternalContact, ExternalSource, StressInput, WallView};
use nalgebra::{DMatrix, DVector};
use rand::RngExt;
use stress_common::*;

const G: f64 = 9.81;

/// A vertical column of spheres of radii r_k stacked on a floor at z = 0
/// under gravity g = −G ẑ. The contact between k − 1 and k carries the
/// weight W_k of particles k, k+1, ...; the floor carries W_0.
///
/// Closed form (Bagi): contact (k−1, k), force on the lower particle −W_k ẑ,
/// branch (r_{k−1} + r_k) ẑ; floor: force +W_0 ẑ, gap −r_0 ẑ. Hence
/// V σ_zz = −Σ_k W_k (r_{k−1} + r_k) − W_0 r_0 = −Σ_j m_j G z_j
/// (each weight counted over the diameters below its centre, z_j the height
/// of centre j above the floor); all other components 0.
fn column(radii: &[f64]) -> StressInput {
    let width = 2.0 * radii.iter().cloned().fold(0.0, f64::max);
    let height: f64 = radii.iter().map(|r| 2.0 * r).sum();
    let origin = V3::new(0.0, 0.0, height / 2.0);
    let mut input = empty_input(width * width * height, origin, V3::new(0.0, 0.0, -G));
    input.walls.push(WallView {
        point: V3::zeros(),
        normal: V3::z(),
        area: width * width,
        force: V3::zeros(),
    });
    let mut z = 0.0;
    for &r in radii {
        z += r;
        input
            .particles
            .push(sphere(V3::new(0.0, 0.0, z), r, 2650.0));
        z += r;
    }
    let weight_above = |k: usize| -> f64 { input.particles[k..].iter().map(|p| p.mass * G).sum() };
    let floor_force = V3::new(0.0, 0.0, weight_above(0));
    let contacts: Vec<_> = (1..radii.len())
        .map(|k| {
            contact(
                &input,
                k - 1,
                k,
                radii[k - 1],
                radii[k],
                V3::new(0.0, 0.0, -weight_above(k)),
            )
        })
        .collect();
    input.internal = contacts;
    wall_contact(&mut input, 0, 0, V3::zeros(), floor_force);
    accumulate_resultants(&mut input);
    input
}

#[test]
fn column_under_gravity_closed_form_and_static_identities() {
    let input = column(&[2e-3, 1e-3, 1.5e-3, 2.5e-3, 1.2e-3]);
    // precondition: every particle in equilibrium, F^p + m g = 0
    for p in &input.particles {
        assert!((p.contact_resultant + p.mass * input.gravity).norm() < 1e-15);
    }
    let t = all_tensors(&input);
    let overburden: f64 = input
        .particles
        .iter()
        .map(|p| p.mass * G * p.position.z)
        .sum();
    let szz = -overburden / input.volume;
    assert!((t.bagi[(2, 2)] - szz).abs() <= 1e-12 * szz.abs());
    assert!((t.bagi - M3::from_diagonal(&V3::new(0.0, 0.0, szz))).norm() <= 1e-12 * szz.abs());
    // eq. (12) read with the application points equals Bagi at rest
    assert!(rel(&t.static_equivalence, &t.bagi, 0.0) <= 1e-12);
    // at rest the inertial terms vanish
    assert!(rel(&t.nicot_modified, &t.bagi, 0.0) <= 1e-12);
    assert!(rel(&t.de_saxce_modified, &t.bagi, 0.0) <= 1e-12);
    // Weber misses the floor gap and the gravity of the particle halves
    assert!(rel(&t.weber, &t.bagi, 0.0) > 0.05);
}

/// Minimum-norm forces at three surface points of particle `p` that put it
/// in static equilibrium with its other contacts and gravity: six
/// equations Σ f_q = −(F + m g), Σ (x_q − x_p) × f_q = −T, nine unknowns,
/// solved as f = Aᵀ (A Aᵀ)⁻¹ b (exact to round-off; A has full rank when
/// the three levers are not coplanar with the centroid in a degenerate way).
fn equilibrate(input: &StressInput, p: usize, levers: &[V3; 3]) -> [V3; 3] {
    let particle = &input.particles[p];
    let torque = contact_torques(input)[p];
    let rhs_force = -(particle.contact_resultant + particle.mass * input.gravity);
    let mut a = DMatrix::<f64>::zeros(6, 9);
    for (q, lever) in levers.iter().enumerate() {
        for i in 0..3 {
            a[(i, 3 * q + i)] = 1.0;
        }
        // torque rows: lever × f = [lever]× f
        let l = lever;
        let cross = [[0.0, -l.z, l.y], [l.z, 0.0, -l.x], [-l.y, l.x, 0.0]];
        for i in 0..3 {
            for j in 0..3 {
                a[(3 + i, 3 * q + j)] = cross[i][j];
            }
        }
    }
    let b = DVector::from_vec(vec![
        rhs_force.x,
        rhs_force.y,
        rhs_force.z,
        -torque.x,
        -torque.y,
        -torque.z,
    ]);
    let aat = &a * a.transpose();
    let y = aat.lu().solve(&b).expect("full-rank equilibrium system");
    let f = a.transpose() * y;
    [0, 1, 2].map(|q| V3::new(f[3 * q], f[3 * q + 1], f[3 * q + 2]))
}

/// A frictional cluster at rest: spheres of different radii, each touching
/// the previous one in a random direction, with contact forces that have a
/// compressive normal part F_n ∈ [1, 2] N and a tangential (friction) part
/// up to 0.5 F_n; the lowest sphere rests on a floor wall with a frictional
/// contact. Every sphere is then equilibrated exactly (forces and torques,
/// gravity included) by three applied loads at points of its surface.
/// Weber is then asymmetric (friction: f not ∥ l), while Bagi must be
/// symmetric: V skew(Bagi) = −Σ_I l × f − Σ_E l^e × f^e = −Σ_p (torque on p
/// about its centroid) = 0, whatever the contact points.
fn frictional_cluster(seed: u64, n: usize) -> StressInput {
    let mut rng = rng(seed);
    let radii: Vec<f64> = (0..n).map(|_| rng.random_range(1e-3..2.5e-3)).collect();
    let mut input = empty_input(1.0, V3::zeros(), V3::new(0.0, 0.0, -G));
    input.walls.push(WallView {
        point: V3::zeros(),
        normal: V3::z(),
        area: 1e-4,
        force: V3::zeros(),
    });
    let mut x = V3::new(0.0, 0.0, radii[0]);
    for k in 0..n {
        if k > 0 {
            let mut dir = random_unit(&mut rng);
            dir.z = dir.z.abs() + 0.2; // build upwards, away from the floor
            x += dir.normalize() * (radii[k - 1] + radii[k]);
        }
        input.particles.push(sphere(x, radii[k], 2650.0));
    }
    for k in 1..n {
        let normal = (input.particles[k].position - input.particles[k - 1].position).normalize();
        let fn_ = rng.random_range(1.0..2.0);
        let mut t = random_vector(&mut rng, 1.0);
        t -= normal * normal.dot(&t);
        let ft = t.normalize() * (0.5 * fn_ * rng.random_range(0.3..1.0));
        // force on the lower particle k−1 by k: pushed away from k, plus friction
        let c = contact(&input, k - 1, k, radii[k - 1], radii[k], -normal * fn_ + ft);
        input.internal.push(c);
    }
    let floor_force = V3::new(0.3, -0.2, 1.0);
    let floor_point = input.particles[0].position - V3::z() * radii[0];
    wall_contact(&mut input, 0, 0, floor_point, floor_force);
    accumulate_resultants(&mut input);
    for (p, radius) in radii.iter().enumerate() {
        let levers = [0, 1, 2].map(|_| random_unit(&mut rng) * *radius);
        let forces = equilibrate(&input, p, &levers);
        for (lever, force) in levers.iter().zip(forces) {
            let point = input.particles[p].position + lever;
            input.external.push(ExternalContact {
                particle: p,
                force,
                point,
                source: ExternalSource::Load,
            });
        }
        accumulate_resultants(&mut input);
    }
    // an RVE volume: the bounding box of the spheres, centred
    let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
    for (p, r) in input.particles.iter().zip(&radii) {
        lo = lo.inf(&(p.position - V3::repeat(*r)));
        hi = hi.sup(&(p.position + V3::repeat(*r)));
    }
    let size = hi - lo;
    input.volume = size.x * size.y * size.z;
    input.origin = (lo + hi) / 2.0;
    input
}

#[test]
fn frictional_cluster_bagi_symmetric_weber_not() {
    for seed in 0..10 {
        let input = frictional_cluster(seed, 4);
        // precondition: exact equilibrium of forces and torques
        let torques = contact_torques(&input);
        for (p, t) in input.particles.iter().zip(&torques) {
            let weight = p.mass * G;
            assert!((p.contact_resultant + p.mass * input.gravity).norm() < 1e-12 * (1.0 + weight));
            assert!(t.norm() < 1e-14, "torque {t}");
        }
        let t = all_tensors(&input);
        let rai_bagi = rai(&t.bagi).expect("sheared");
        let rai_weber = rai(&t.weber).expect("sheared");
        assert!(rai_bagi < 1e-10, "seed {seed}: Bagi RAI {rai_bagi:e}");
        assert!(rai_weber > 1e-2, "seed {seed}: Weber RAI {rai_weber:e}");
        // at rest: eq. (12) and the modified dynamic formulas equal Bagi
        assert!(
            rel(&t.static_equivalence, &t.bagi, 0.0) <= 1e-11,
            "seed {seed}"
        );
        assert!(rel(&t.nicot_modified, &t.bagi, 0.0) <= 1e-12);
        assert!(rel(&t.de_saxce_modified, &t.bagi, 0.0) <= 1e-12);
        // eq. (23): the moments balance. M_B sums terms |x^e − x0||f^e| ~ 1e-3 N m
        // that cancel to ~1e-7, so round-off is judged against that sum.
        let (mv, mb) = (volume_moment(&input), boundary_moment(&input));
        let scale: f64 = input
            .external
            .iter()
            .map(|e| (e.point - input.origin).norm() * e.force.norm())
            .sum();
        assert!(
            (mv - mb).norm() <= 1e-12 * scale,
            "seed {seed}: {mv:?} vs {mb:?}"
        );
    }
}
