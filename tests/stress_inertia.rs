//! The inertial term N^p of eq. (5) against independent evaluations.
//!
//! N^p_ij is the integral ∫_p ρ a^rel_i r_j dV of the acceleration of the
//! material relative to the centroid, a^rel = dΩ × r + Ω × (Ω × r), times
//! the lever r; the code evaluates the index formula of eq. (5).

mod stress_common;

use fexdem::stress::diagnostics::{boundary_moment, volume_moment};
use fexdem::stress::formulas::{all_tensors, inertial_term};
use nalgebra::{Quaternion, UnitQuaternion};
use stress_common::*;

/// Cross-product matrix: [w]× v = w × v.
fn cross_matrix(w: &V3) -> M3 {
    M3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Single spinning, angularly accelerating sphere (radius r, mass m).
/// χ = (tr J / 2) I − J with J = (2/5) m r² I gives χ = (3/5 − 2/5) m r² I
/// = (m r²/5) I = c I. Then ∫ρ (dΩ × r) ⊗ r = [dΩ]× c and
/// ∫ρ (Ω (Ω·r) − |Ω|² r) ⊗ r = c (Ω Ωᵀ − |Ω|² I), so
/// N = c ([dΩ]× + Ω Ωᵀ − |Ω|² I): trace −2c|Ω|², skew part c [dΩ]×.
/// For Ω = ω ẑ, dΩ = α ẑ: N_xx = N_yy = −c ω² (centripetal), N_yx = −N_xy
/// = c α (tangential), all z-entries 0.
#[test]
fn spinning_sphere_closed_form() {
    let (r, density) = (2e-3, 2650.0);
    let p = sphere(V3::zeros(), r, density);
    let c = p.mass * r * r / 5.0;
    assert!(
        rel(
            &p.chi,
            &(M3::identity() * (p.inertia.trace() / 2.0) - p.inertia),
            0.0
        ) < 1e-15
    );

    let (w, alpha) = (30.0, 500.0);
    let n = inertial_term(&p.chi, &V3::new(0.0, 0.0, w), &V3::new(0.0, 0.0, alpha));
    let expected = M3::new(
        -c * w * w,
        -c * alpha,
        0.0,
        c * alpha,
        -c * w * w,
        0.0,
        0.0,
        0.0,
        0.0,
    );
    assert!(rel(&n, &expected, 0.0) < 1e-14, "{n} vs {expected}");

    let mut rng = rng(11);
    for _ in 0..20 {
        let omega = random_vector(&mut rng, 100.0);
        let domega = random_vector(&mut rng, 1e4);
        let n = inertial_term(&p.chi, &omega, &domega);
        let closed = (cross_matrix(&domega) + omega * omega.transpose()
            - M3::identity() * omega.norm_squared())
            * c;
        assert!(rel(&n, &closed, 0.0) < 1e-14);
    }
}

/// Through the formulas: for one sphere with no contacts, Weber = 0 and
/// Nicot = −N / V; and with Ω, dΩ = 0 every inertial term vanishes.
#[test]
fn spinning_sphere_in_nicot_formula() {
    let mut input = empty_input(1e-6, V3::zeros(), V3::zeros());
    let mut p = sphere(V3::new(1e-3, 0.0, 0.0), 1e-3, 2650.0);
    p.angular_velocity = V3::new(1.0, 2.0, 3.0) * 10.0;
    p.angular_acceleration = V3::new(-3.0, 1.0, 2.0) * 100.0;
    let n = inertial_term(&p.chi, &p.angular_velocity, &p.angular_acceleration);
    input.particles.push(p);
    let t = all_tensors(&input);
    assert!(rel(&t.nicot, &(-n / input.volume), 0.0) < 1e-14);
    assert!(rel(&t.nicot_modified, &(-n / input.volume), 0.0) < 1e-14);
    assert_eq!(t.weber, M3::zeros());
}

/// Exact cubature for quadratic integrands over the uniform unit ball:
/// six points ±s e_i with s² = 3/5 and weights V/6 (∫ξ_i ξ_j dV / V = δ_ij/5
/// and all odd moments vanish). A linear map ξ → R diag(a,b,c) ξ carries it
/// to the uniform ellipsoid, so Σ_q (m/6) f(r_q) integrates any quadratic
/// f(r) over the ellipsoid exactly.
fn ellipsoid_points(axes: [f64; 3], q: &UnitQuaternion<f64>) -> Vec<V3> {
    let s = (3.0f64 / 5.0).sqrt();
    let mut points = Vec::new();
    for (i, semi_axis) in axes.iter().enumerate() {
        for sign in [1.0, -1.0] {
            let body = V3::ith(i, sign * s * semi_axis);
            points.push(q * body);
        }
    }
    points
}

/// Tri-axial ellipsoid (semi-axes a, b, c), rotated by a quaternion: the
/// code's N (index formula, χ from the builder) against the cubature of
/// ∫ρ a^rel ⊗ r dV evaluated with cross products, and χ = (tr J/2) I − J
/// against the cubature of ∫ρ r ⊗ r. The integrand is quadratic in r, so
/// the cubature is exact and agreement is to round-off (1e-13 relative).
/// Also J dΩ + Ω × J Ω (in the volume moment) against ∫ρ r × a^rel dV.
#[test]
fn rotated_triaxial_ellipsoid_against_cubature() {
    let axes = [2.5e-3, 2.0e-3, 1.5e-3]; // the paper's 1 : 0.8 : 0.6
    let q = UnitQuaternion::from_quaternion(Quaternion::new(0.8, 0.3, -0.4, 0.33));
    let p = ellipsoid(V3::zeros(), axes, 2650.0, &q);
    let points = ellipsoid_points(axes, &q);
    let w = p.mass / 6.0;

    let chi_cubature: M3 = points.iter().map(|r| r * r.transpose() * w).sum();
    assert!(rel(&p.chi, &chi_cubature, 0.0) < 1e-13);
    let chi_from_j = M3::identity() * (p.inertia.trace() / 2.0) - p.inertia;
    assert!(rel(&p.chi, &chi_from_j, 0.0) < 1e-13);

    let mut rng = rng(3);
    for _ in 0..20 {
        let omega = random_vector(&mut rng, 100.0);
        let domega = random_vector(&mut rng, 1e4);
        let a_rel = |r: &V3| domega.cross(r) + omega.cross(&omega.cross(r));
        let n_cubature: M3 = points.iter().map(|r| a_rel(r) * r.transpose() * w).sum();
        let n = inertial_term(&p.chi, &omega, &domega);
        assert!(rel(&n, &n_cubature, 0.0) < 1e-13, "{n} vs {n_cubature}");

        // The spin part of the volume moment: one particle at x0, g = 0,
        // a = 0, so M_V = −(J dΩ + Ω × J Ω) = −∫ρ r × a^rel dV.
        let mut input = empty_input(1e-6, V3::zeros(), V3::zeros());
        let mut particle = p.clone();
        particle.angular_velocity = omega;
        particle.angular_acceleration = domega;
        input.particles.push(particle);
        let spin_rate: V3 = points.iter().map(|r| r.cross(&a_rel(r)) * w).sum();
        let mv = volume_moment(&input);
        assert!((mv + spin_rate).norm() <= 1e-13 * spin_rate.norm());
        assert_eq!(boundary_moment(&input), V3::zeros());
    }
}
