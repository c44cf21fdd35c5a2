//! Explicit stability of a particle against the sum of its contacts
//! (issue 4: the collapse of the 200-ellipsoid oedometer at 2.5 MPa).
//!
//! The scheme of eq. (29) with the half-step damping velocity applied to
//! `m ẍ = −k x − c ẋ` has the amplification matrix
//! `[[1 − A, 1 − B], [−A, 1 − B]]`, `A = Δt² k/m`, `B = Δt c/m`, stable iff
//! `B ≤ 2` and `A + 2B ≤ 4` (Jury). An ellipsoid squeezed along its c axis
//! between two fixed walls is exactly this oscillator (both contacts act
//! on the axis: no lever arm), with `k = 2 k_n`, `c = 2 c_n`,
//! `k_n = 2 E* sqrt(R* δ)`, `R* = sqrt(a²/c · b²/c) = ab/c`,
//! `c_n = 2 ξ sqrt(m k_n)` (m* = m against a wall). With ξ = 0.85 and
//! `ω_n Δt = Δt sqrt(k_n/m) = 0.55` each contact passes the per-contact limit
//! `Δt ≤ 0.3 · 2 sqrt(m/k_n)` (ω_n Δt ≤ 0.6), but the pair gives
//! `A = 2 · 0.55² = 0.605`, `B = 4 ξ · 0.55 = 1.87`, `A + 2B = 4.35`: an
//! eigenvalue `λ ≈ −1.2`, a perturbation that doubles every 4 steps.

mod common_dem;
use common_dem::*;
use fexdem::dem::material::{effective_young, Damping};
use fexdem::dem::particles::Particles;
use fexdem::dem::stability::{stability_sums, PARTICLE_STABILITY_LIMIT};
use fexdem::dem::system::DemSystem;
use nalgebra::{Matrix2, Vector3};
use std::f64::consts::PI;

const AXES: [f64; 3] = [1.25e-3, 1.0e-3, 0.75e-3];
const XI: f64 = 0.85;
/// Static overlap of each wall contact (m): ~1 % of c, the MPa range.
const OVERLAP: f64 = 8.0e-6;

/// Spectral radius of the amplification matrix of the damped oscillator.
fn spectral_radius(a: f64, b: f64) -> f64 {
    let m = Matrix2::new(1.0 - a, 1.0 - b, -a, 1.0 - b);
    m.complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

#[test]
fn jury_conditions_bound_the_amplification_matrix() {
    // On a grid of (A, B): |λ| ≤ 1 exactly when B ≤ 2 and A + 2B ≤ 4,
    // away from the boundary by 1e-3 (where |λ| − 1 is of that order).
    for ia in 0..=80 {
        for ib in 0..=50 {
            let (a, b) = (ia as f64 * 0.05, ib as f64 * 0.05);
            let inside = b <= 2.0 - 1e-3 && a + 2.0 * b <= 4.0 - 1e-3;
            let outside = b > 2.0 + 1e-3 || a + 2.0 * b > 4.0 + 1e-3;
            let rho = spectral_radius(a, b);
            if inside {
                assert!(rho <= 1.0 + 1e-12, "A {a} B {b}: |λ| {rho} should be ≤ 1");
            }
            if outside {
                assert!(rho > 1.0 + 1e-6, "A {a} B {b}: |λ| {rho} should be > 1");
            }
        }
    }
    // The oscillator of this file, and the single-contact textbook limit
    // ω Δt = 2 (sqrt(1 + ξ²) − ξ) where B = 2ξ sqrt(A) meets A + 2B = 4.
    assert!(spectral_radius(2.0 * 0.55 * 0.55, 4.0 * XI * 0.55) > 1.15);
    let w = 2.0 * ((1.0 + XI * XI).sqrt() - XI);
    assert!((w * w + 4.0 * XI * w - 4.0).abs() < 1e-12);
}

/// The ellipsoid between walls z = 0 (normal +z) and z = h (normal −z),
/// each overlapping it by `OVERLAP`, centre moving up at `v0`.
fn squeezed(dt: f64, v0: f64) -> DemSystem {
    let material = quartz(Damping::Ratio(XI));
    let mut particles = Particles::default();
    let c = AXES[2];
    let s = seed(Vector3::new(0.0, 0.0, c - OVERLAP), 0.0, Vector3::z() * v0);
    particles
        .push_ellipsoid(&s, Vector3::from(AXES), material.density)
        .expect("valid ellipsoid");
    let h = 2.0 * (c - OVERLAP);
    let walls = vec![
        fixed_wall(Vector3::zeros(), Vector3::z()),
        fixed_wall(Vector3::new(0.0, 0.0, h), -Vector3::z()),
    ];
    DemSystem::new(particles, vec![material], walls, dt)
}

/// Mass (kg) and the Hertz tangent stiffness k_n (N/m) of one wall contact.
fn mass_and_stiffness() -> (f64, f64) {
    let material = quartz(Damping::Ratio(XI));
    let [a, b, c] = AXES;
    let mass = material.density * 4.0 / 3.0 * PI * a * b * c;
    let r_eff = a * b / c;
    let stiffness = 2.0 * effective_young(&material, &material) * (r_eff * OVERLAP).sqrt();
    (mass, stiffness)
}

/// Largest |v_z| (m/s) over the last `window` of `steps` steps, or the error.
fn run(system: &mut DemSystem, steps: usize, window: usize) -> Result<f64, String> {
    let mut largest: f64 = 0.0;
    for n in 0..steps {
        system.step().map_err(|e| e.to_string())?;
        if n + window >= steps {
            largest = largest.max(system.particles.velocity[0].z.abs());
        }
    }
    Ok(largest)
}

#[test]
fn squeezed_ellipsoid_beyond_the_summed_limit_is_refused() {
    let (mass, k) = mass_and_stiffness();
    let omega = (k / mass).sqrt();
    let dt = 0.55 / omega;
    // Each contact alone passes the per-contact limit of the engine.
    assert!(dt < 0.3 * 2.0 / omega);
    let v0 = 1e-3 * OVERLAP * omega;
    let mut system = squeezed(dt, v0);
    // A damped oscillator never gains energy: either the engine refuses
    // the step, or the perturbation has decayed after 400 steps
    // (~35 periods). Before the summed check, the period-2 mode grew until
    // the 5 % overlap guard stopped the run.
    match run(&mut system, 400, 50) {
        Err(message) => assert!(
            message.contains("explicit stability limit"),
            "the run must stop at the stability check, not later: {message}"
        ),
        Ok(largest) => assert!(
            largest < v0,
            "the perturbation grew from {v0:.3e} to {largest:.3e} m/s"
        ),
    }
}

#[test]
fn summed_measure_matches_the_oscillator_and_its_step_is_stable() {
    let (mass, k) = mass_and_stiffness();
    let omega = (k / mass).sqrt();
    let v0 = 1e-3 * OVERLAP * omega;
    let mut system = squeezed(0.1 / omega, v0);
    system.evaluate_only().expect("forces");
    let sums = stability_sums(&system)[0];
    assert_eq!(sums.contacts, 2);
    // Σ k w = 2 k_n / m and Σ c w = 2 · 2ξ sqrt(m k_n) / m (no lever arm);
    // the engine's k_n at δ = OVERLAP is the closed form up to round-off.
    let rel = |x: f64, y: f64| (x - y).abs() / y;
    assert!(rel(sums.stiffness, 2.0 * k / mass) < 1e-9);
    assert!(rel(sums.damping, 4.0 * XI * (mass * k).sqrt() / mass) < 1e-9);
    // At the largest step the check allows, A + 2B = 3.6 < 4 and the
    // perturbation decays (|λ| = 0.77): after 400 steps it is far below v0.
    // The run uses 0.98 of that step: the perturbation itself changes the
    // overlaps, and so the measure, by ~1e-3.
    let dt = sums.largest_step(PARTICLE_STABILITY_LIMIT);
    assert!((sums.measure(dt) - PARTICLE_STABILITY_LIMIT).abs() < 1e-12);
    let mut system = squeezed(0.98 * dt, v0);
    let largest = run(&mut system, 400, 50).expect("stable run");
    assert!(
        largest < 1e-3 * v0,
        "decayed to {largest:.3e} of {v0:.3e} m/s"
    );
}
