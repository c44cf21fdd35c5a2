//! Torque-free rotation of a tri-axial ellipsoid (the asymmetric top):
//! conservation of energy and angular momentum by the rigid-body leapfrog,
//! Euler's equations at the force instant, and the intermediate-axis
//! instability (tennis-racket theorem).

mod common_dem;
use common_dem::*;
use fexdem::dem::material::Damping;
use fexdem::dem::particles::Particles;
use fexdem::dem::system::DemSystem;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Semi-axes a : b : c = 2 : 1.6 : 1.2 mm, the paper's 1 : 0.8 : 0.6.
const AXES: [f64; 3] = [2.0e-3, 1.6e-3, 1.2e-3];
const DT: f64 = 1.0e-5;

fn spinning(orientation: UnitQuaternion<f64>, omega: Vector3<f64>) -> DemSystem {
    let material = quartz(Damping::Ratio(0.0));
    let mut particles = Particles::default();
    let mut s = seed(Vector3::zeros(), 0.0, Vector3::zeros());
    s.orientation = orientation;
    s.angular_velocity = omega;
    particles
        .push_ellipsoid(&s, Vector3::from(AXES), material.density)
        .expect("valid ellipsoid");
    DemSystem::new(particles, vec![material], vec![], DT)
}

fn inertia_global(s: &DemSystem, q: &UnitQuaternion<f64>) -> Matrix3<f64> {
    let r = q.to_rotation_matrix().into_inner();
    r * Matrix3::from_diagonal(&s.particles.inertia[0]) * r.transpose()
}

/// Angular momentum at the half step, `L_{n+1/2} = J(q_{n+1/2}) ω_{n+1/2}`,
/// with `q_{n+1/2} = exp(Δt/2 ω_{n+1/2}) q_n` (after a step the state holds
/// q_n and ω_{n+1/2}).
fn half_step_momentum(s: &DemSystem) -> Vector3<f64> {
    let w = s.particles.angular_velocity[0];
    let q_half = UnitQuaternion::from_scaled_axis(w * (0.5 * DT)) * s.particles.orientation[0];
    inertia_global(s, &q_half) * w
}

fn half_step_energy(s: &DemSystem) -> f64 {
    0.5 * s.particles.angular_velocity[0].dot(&half_step_momentum(s))
}

/// Body-frame angular velocity at the force instant.
fn body_omega(s: &DemSystem) -> Vector3<f64> {
    s.particles.orientation[0].inverse_transform_vector(&s.angular_velocity_now(0))
}

#[test]
fn torque_free_top_conserves_energy_and_angular_momentum() {
    let q0 = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
    let omega = Vector3::new(60.0, -35.0, 80.0);
    let mut s = spinning(q0, omega);
    s.step().expect("step");
    let l0 = half_step_momentum(&s);
    let e0 = half_step_energy(&s);
    let w_dt = omega.norm() * DT;
    let (mut worst_l, mut worst_e) = (0.0_f64, 0.0_f64);
    // 1e5 steps = 1 s, about 16 turns and many nutation periods.
    for _ in 0..100_000 {
        s.step().expect("step");
        worst_l = worst_l.max((half_step_momentum(&s) - l0).norm() / l0.norm());
        worst_e = worst_e.max((half_step_energy(&s) - e0).abs() / e0);
    }
    let q = s.particles.orientation[0];
    println!("|ω|Δt = {w_dt:.2e}: max relative drift of L {worst_l:.2e}, of E {worst_e:.2e}, |q| − 1 = {:.1e}",
        q.into_inner().norm() - 1.0);
    // L_{n+1/2} = L_{n−1/2} exactly for T = 0 (eq. 29 on L); what remains
    // is the fixed-point tolerance 1e-14 times the contraction |ω|Δt ≈ 1e-3
    // (1e-17 per step) and round-off: the L of a step passes through ~10
    // rounded operations (two rotations, J and J⁻¹ products), each ≤ ε =
    // 1.1e-16 relative, and the worst case accumulates linearly: 1e5 · 10 ε
    // = 1.1e-10. (Measured: 4.3e-11, a linear drift of ~4 ε per step.)
    assert!(
        worst_l < 1e5 * 10.0 * f64::EPSILON / 2.0,
        "angular momentum drift {worst_l:e}"
    );
    // The scheme is second order and symmetric: the energy error is
    // bounded, O((|ω|Δt)²) = O(1e-7), without secular drift.
    assert!(
        worst_e < 10.0 * w_dt * w_dt,
        "energy error {worst_e:e} > 10 (|ω|Δt)² = {:e}",
        10.0 * w_dt * w_dt
    );
    assert!((q.into_inner().norm() - 1.0).abs() < 1e-14);
}

#[test]
fn stored_angular_acceleration_obeys_euler_equations() {
    let q0 = UnitQuaternion::from_euler_angles(-0.4, 0.9, 0.2);
    let mut s = spinning(q0, Vector3::new(-50.0, 90.0, 30.0));
    let mut omegas = Vec::new();
    let mut accelerations = Vec::new();
    let mut residual = 0.0_f64;
    for _ in 0..200 {
        s.step().expect("step");
        let w = s.angular_velocity_now(0);
        let j = inertia_global(&s, &s.particles.orientation[0]);
        let dw = s.particles.angular_acceleration[0];
        // J dΩ + Ω × J Ω = T = 0 at the force instant.
        residual = residual.max((j * dw + w.cross(&(j * w))).norm() / (w.cross(&(j * w))).norm());
        omegas.push(w);
        accelerations.push(dw);
    }
    assert!(residual < 1e-12, "Euler residual {residual:e}");
    // Independent check: dΩ_n against the central difference of the
    // synchronous Ω over two steps, exact to O(Δt² |d³Ω/dt³|) ≈ (|ω|Δt)²
    // relative.
    let mut worst = 0.0_f64;
    for n in 1..omegas.len() - 1 {
        let fd = (omegas[n + 1] - omegas[n - 1]) / (2.0 * DT);
        worst = worst.max((fd - accelerations[n]).norm() / accelerations[n].norm());
    }
    println!("dΩ vs central difference of Ω: {worst:.2e}");
    assert!(
        worst < 1e-5,
        "angular acceleration vs finite difference: {worst:e}"
    );
}

/// Spin ω0 = 100 rad/s about a body axis with a 1e-6 relative perturbation;
/// returns the smallest body component along that axis over the run, and
/// the largest perpendicular body component (both relative to ω0).
fn spin_about(axis: usize) -> (f64, f64) {
    let q0 = UnitQuaternion::from_euler_angles(0.5, 0.2, -0.3);
    let mut body = Vector3::repeat(1e-4);
    body[axis] = 100.0;
    let mut s = spinning(q0, q0.transform_vector(&body));
    let (mut along, mut across) = (f64::INFINITY, 0.0_f64);
    // Growth rate of the intermediate-axis perturbation: λ = ω0 sqrt((I2 −
    // I1)(I3 − I2)/(I1 I3)) ≈ 24.8 /s here, so 1e-6 grows to O(1) in
    // ln(1e6)/λ ≈ 0.56 s: run 1 s.
    for _ in 0..100_000 {
        s.step().expect("step");
        let w = body_omega(&s) / 100.0;
        along = along.min(w[axis]);
        across = across.max(
            (0..3)
                .filter(|&k| k != axis)
                .map(|k| w[k].abs())
                .fold(0.0, f64::max),
        );
    }
    (along, across)
}

#[test]
fn intermediate_axis_is_unstable_and_the_others_are_stable() {
    let (along, across) = spin_about(1);
    assert!(
        along < -0.5,
        "spin about the intermediate axis b did not flip (min ω_b/ω0 = {along})"
    );
    assert!(across > 0.5);
    for axis in [0, 2] {
        let (along, across) = spin_about(axis);
        // Stable: the perturbation 1e-6 oscillates with an amplitude of the
        // same order, (I ratio)^(1/2) ≲ 2 times the initial one.
        assert!(along > 0.999_999, "axis {axis}: ω along dropped to {along}");
        assert!(
            across < 1e-5,
            "axis {axis}: perpendicular spin grew to {across:e}"
        );
    }
}
