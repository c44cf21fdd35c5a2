//! Conservation laws of the engine and the oblique sliding impact.

mod common_dem;
use common_dem::*;
use fexdem::dem::material::{Damping, Material};
use fexdem::dem::system::DemSystem;
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Linear momentum Σ m v and angular momentum Σ (m x × v + I ω).
///
/// After a step the state holds x_n and v_{n+1/2}. Pair forces are equal
/// and opposite and act at one contact point, so Σ (x_i × F_i + T_i) = 0;
/// the kick then changes Σ m x_n × v + I ω by Δt Σ (x_n × F + T) = 0, and
/// the drift leaves x × v unchanged (x_{n+1} − x_n ∥ v_{n+1/2}). Both
/// momenta are therefore conserved to round-off by the discrete scheme.
fn momenta(s: &DemSystem) -> (Vector3<f64>, Vector3<f64>) {
    let p = &s.particles;
    let mut linear = Vector3::zeros();
    let mut angular = Vector3::zeros();
    for i in 0..p.len() {
        linear += p.velocity[i] * p.mass[i];
        angular += p.position[i].cross(&p.velocity[i]) * p.mass[i]
            + p.angular_velocity[i].component_mul(&p.inertia[i]);
    }
    (linear, angular)
}

#[test]
fn free_cloud_conserves_linear_and_angular_momentum() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut mat = quartz(Damping::Restitution(0.5));
    mat.friction = 0.5;
    // 200 spheres in a 2 cm cube, random velocities and spins, no gravity.
    let spheres = fexdem::dem::packing::random_spheres(&fexdem::dem::packing::GenerateSpec {
        count: 200,
        radius_min: 1.0e-3,
        radius_max: 2.0e-3,
        lower: Vector3::zeros(),
        upper: Vector3::repeat(0.02),
        seed: 3,
    })
    .expect("packing");
    let seeds: Vec<_> = spheres
        .iter()
        .map(|(x, r)| {
            let mut s = seed(*x, *r, Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)));
            s.angular_velocity = Vector3::from_fn(|_, _| rng.random_range(-500.0..500.0));
            // Move towards the centre so that they collide.
            s.velocity -= (x - Vector3::repeat(0.01)) * 100.0;
            s
        })
        .collect();
    let mut sys = system(mat, &seeds, vec![], 2.0e-7);
    let (l0, h0) = momenta(&sys);
    let scale_l: f64 = (0..sys.particles.len())
        .map(|i| sys.particles.mass[i] * sys.particles.velocity[i].norm())
        .sum();
    let mut contacts_seen = 0;
    for _ in 0..20_000 {
        sys.step().expect("step");
        contacts_seen += sys.contacts.touching();
    }
    assert!(
        contacts_seen > 1000,
        "the cloud must collide ({contacts_seen} contact-steps)"
    );
    let (l1, h1) = momenta(&sys);
    let scale_h = scale_l * 0.02;
    assert!(
        (l1 - l0).norm() < 1e-12 * scale_l,
        "linear momentum drift {:e} (scale {scale_l:e})",
        (l1 - l0).norm()
    );
    assert!(
        (h1 - h0).norm() < 1e-12 * scale_h,
        "angular momentum drift {:e} (scale {scale_h:e})",
        (h1 - h0).norm()
    );
}

/// A sphere hits a wall obliquely with v_t ≫ v_n and small friction, so it
/// slides during the whole contact. Rigid-body impulse solution (Brach;
/// Thornton): normal impulse J_n = m (1 + e) v_n, tangential J_t = μ J_n,
/// so v_t' = v_t − μ (1 + e) v_n and ω' = J_t r / I = 5 μ (1 + e) v_n / (2 r),
/// valid while v_t > 7/2 μ (1 + e) v_n. The spring stage is negligible
/// because F_t/F_N starts at 6 (G*/E*)(v_t/v_n) ≫ μ.
#[test]
fn oblique_sliding_impact_matches_impulse_solution() {
    for (mu, e) in [(0.1, 0.5), (0.05, 0.9)] {
        let mut mat: Material = quartz(Damping::Restitution(e));
        mat.wall_friction = mu;
        let r: f64 = 2.0e-3;
        let (vn, vt) = (0.5, 2.0);
        let dt = 2.0e-9;
        let seeds = [seed(
            Vector3::new(0.0, 0.0, r + vn * dt),
            r,
            Vector3::new(vt, 0.0, -vn),
        )];
        let mut sys = system(
            mat,
            &seeds,
            vec![fixed_wall(Vector3::zeros(), Vector3::z())],
            dt,
        );
        let mut touched = false;
        for _ in 0..200_000 {
            sys.step().expect("step");
            if sys.wall_results()[0].overlap > 0.0 {
                touched = true;
            } else if touched {
                break;
            }
        }
        let v = sys.particles.velocity[0];
        let w = sys.particles.angular_velocity[0];
        let vt_expected = vt - mu * (1.0 + e) * vn;
        // Friction on the bottom point along −x spins the sphere about −y... sign:
        // torque = arm × F = (−r z) × (−F_t x) = r F_t (z × x) = r F_t y.
        let wy_expected = 2.5 * mu * (1.0 + e) * vn / r;
        assert!(
            (v.z / vn - e).abs() < 5e-3 * e,
            "normal rebound {}",
            v.z / vn
        );
        assert!(
            (v.x - vt_expected).abs() < 1e-2 * (vt - vt_expected),
            "v_t' = {} expected {vt_expected}",
            v.x
        );
        assert!(
            (w.y - wy_expected).abs() < 1e-2 * wy_expected,
            "ω' = {} expected {wy_expected}",
            w.y
        );
    }
}
