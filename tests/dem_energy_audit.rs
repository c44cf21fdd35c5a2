//! The energy audit (`dem::energy`) against conservation laws and
//! closed-form dissipations:
//!
//! * without dissipation the balance `ΔE_kin + ΔE_el = W_walls + W_gravity`
//!   closes to the leapfrog's bounded O(Δt²) energy error (symplectic: no
//!   drift), shown by halving Δt;
//! * with friction and damping it closes to the non-conservation of the
//!   incremental Mindlin spring (`hertz_mindlin` module doc) and the time
//!   discretisation;
//! * a head-on collision with restitution e dissipates `(1 − e²) K₀`;
//! * a sphere sliding on a floor dissipates by friction exactly the kinetic
//!   energy it loses.

mod common_dem;

use common_dem::*;
use fexdem::dem::boundary::wall::{Wall, WallMotion};
use fexdem::dem::material::{effective_young, Damping, Material};
use fexdem::dem::system::DemSystem;
use nalgebra::Vector3;

const R: f64 = 1e-3;

/// A soft material (E = 100 MPa): long contacts, so a collision spans many
/// steps at a moderate step count.
fn soft(friction: f64, damping: Damping) -> Material {
    let mut m = material("soft", 1e8, 0.25, 2650.0, damping);
    m.friction = friction;
    m.wall_friction = friction;
    m
}

/// Hertz contact duration `2.868 (m*²/(R* E*² v))^{1/5}` of two equal
/// spheres of radius R at relative speed v (Johnson 1985, §11.4).
fn contact_duration(m: &Material, v: f64) -> f64 {
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let (m_eff, r_eff, e_eff) = (0.5 * mass, 0.5 * R, effective_young(m, m));
    2.868 * (m_eff * m_eff / (r_eff * e_eff * e_eff * v)).powf(0.2)
}

/// 200 spheres on a jittered 5 × 5 × 8 lattice (pitch 3 R) with
/// pseudo-random velocities up to `speed`, in a box of six walls whose top
/// moves down at `lid_speed`; gravity `gravity` along −z.
fn cloud(material: Material, speed: f64, lid_speed: f64, gravity: f64, dt: f64) -> DemSystem {
    let pitch = 3.0 * R;
    let (nx, ny, nz) = (5, 5, 8);
    let mut seeds = Vec::new();
    for a in 0..nx {
        for b in 0..ny {
            for c in 0..nz {
                let k = seeds.len() + 1;
                let u = |m: usize| ((k * m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                let x = (Vector3::new(a as f64, b as f64, c as f64) + Vector3::repeat(0.5)) * pitch
                    + Vector3::new(u(5), u(13), u(17)) * 0.6 * R;
                let v = Vector3::new(u(3), u(7), u(11)) * (2.0 * speed);
                seeds.push(seed(x, R, v));
            }
        }
    }
    let top = nz as f64 * pitch;
    let side = nx as f64 * pitch;
    let walls = vec![
        fixed_wall(Vector3::zeros(), Vector3::x()),
        fixed_wall(Vector3::new(side, 0.0, 0.0), -Vector3::x()),
        fixed_wall(Vector3::zeros(), Vector3::y()),
        fixed_wall(Vector3::new(0.0, side, 0.0), -Vector3::y()),
        fixed_wall(Vector3::zeros(), Vector3::z()),
        Wall::new(
            Vector3::new(0.0, 0.0, top),
            -Vector3::z(),
            0,
            WallMotion::Velocity(Vector3::new(0.0, 0.0, -lid_speed)),
        ),
    ];
    let mut s = system(material, &seeds, walls, dt);
    s.gravity = Vector3::new(0.0, 0.0, -gravity);
    s
}

/// Run `steps` steps; return the final |balance error| and the audit.
fn run(s: &mut DemSystem, steps: usize) -> f64 {
    for _ in 0..steps {
        s.step().unwrap();
    }
    s.energy.balance_error().abs()
}

/// Elastic, frictionless, undamped: the balance error is the leapfrog's
/// O(Δt²) energy error. At 400 steps per contact, (ω Δt)²/8 ≈ 8e-6 of the
/// energy in the contacts at the moment, a few per cent of the total, so
/// ≤ 1e-6 relative; halving Δt divides it by ≈ 4 (accepted 2.5–6: the
/// error is a sum of bounded oscillating terms, not a smooth function).
#[test]
fn elastic_cloud_with_moving_wall_and_gravity_balances_to_1e_6() {
    let m = soft(0.0, Damping::Ratio(0.0));
    let speed = 0.3;
    let dt = contact_duration(&m, 2.0 * speed) / 400.0;
    let time = 3e-3;
    let mut errors = Vec::new();
    for refine in [1.0, 2.0] {
        let mut s = cloud(m.clone(), speed, 0.05, 9.81, dt / refine);
        let error = run(&mut s, (time / (dt / refine)).round() as usize);
        let e = &s.energy;
        eprintln!(
            "dt {:.3e}: error {error:.3e}, K {:.3e} (K0 {:.3e}), U {:.3e}, W_walls {:.3e}, W_gravity {:.3e}",
            dt / refine, e.kinetic, e.kinetic_initial, e.elastic, e.work_walls, e.work_gravity
        );
        assert!(
            e.work_walls > 0.0,
            "the descending lid does work on the gas"
        );
        assert!(e.work_gravity.abs() > 1e-3 * e.kinetic_initial);
        assert_eq!(e.dissipated_damping, 0.0);
        assert_eq!(e.dissipated_friction, 0.0);
        errors.push(error);
    }
    assert!(errors[0] <= 1e-6, "balance error {:e}", errors[0]);
    let ratio = errors[0] / errors[1];
    assert!(
        (2.5..=6.0).contains(&ratio),
        "error ratio {ratio} on halving Δt, expected ≈ 4 (errors {errors:?})"
    );
}

/// Friction 0.5, damping ratio 0.3, background damping: the cloud
/// collapses onto the floor. The balance closes to 5e-3 of the largest
/// term. The leapfrog error is ~1e-7 (test above); the rest is the law's
/// own non-conservation: a sticking incremental Mindlin spring whose
/// stiffness k_t ∝ sqrt(δ) changes at fixed force changes its energy
/// `|F_s|²/(2 k_t)` without work. That residual is a property of the law,
/// not of the time step: measured 2.6e-3 (μ 0.5, ξ 0) and 2.5e-3 (ξ 0.3)
/// at 200 steps per contact, 2.0e-3 and 2.3e-3 at 800 — so the bound is
/// 2× the measured law residual, and a wrong sign or a missing term (each
/// ~0.05–0.4 of the largest term here) would fail it by far.
#[test]
fn damped_frictional_deposition_balances_to_5e_3() {
    let m = soft(0.5, Damping::Ratio(0.3));
    let dt = contact_duration(&m, 0.6) / 200.0;
    let mut s = cloud(m, 0.3, 0.0, 9.81, dt);
    s.background_damping = 5.0;
    let error = run(&mut s, (6e-3 / dt).round() as usize);
    let e = &s.energy;
    eprintln!(
        "deposition: error {error:.3e}, K {:.3e}, U {:.3e}, W_g {:.3e}, D_damp {:.3e}, D_fric {:.3e}, D_bg {:.3e}",
        e.kinetic, e.elastic, e.work_gravity, e.dissipated_damping, e.dissipated_friction, e.dissipated_background
    );
    assert!(e.dissipated_damping > 0.0);
    assert!(e.dissipated_friction > 0.0);
    assert!(e.dissipated_background > 0.0);
    assert!(error <= 5e-3, "balance error {error:e}");
}

/// Two spheres head-on at relative speed v with restitution e: the damping
/// dissipates `(1 − e²) K₀` (centre-of-mass frame, all K₀ is relative
/// motion). Tolerance 1e-3: the calibration of ξ from e.
#[test]
fn head_on_collision_dissipates_one_minus_e_squared() {
    let e_restitution = 0.7;
    let m = soft(0.0, Damping::Restitution(e_restitution));
    let v = 0.2;
    let dt = contact_duration(&m, v) / 2000.0;
    let seeds = [
        seed(
            Vector3::new(-R - 1e-6, 0.0, 0.0),
            R,
            Vector3::new(0.5 * v, 0.0, 0.0),
        ),
        seed(
            Vector3::new(R + 1e-6, 0.0, 0.0),
            R,
            Vector3::new(-0.5 * v, 0.0, 0.0),
        ),
    ];
    let mut s = system(m, &seeds, vec![], dt);
    let steps = (3.0 * contact_duration(&s.materials[0], v) / dt) as usize;
    run(&mut s, steps);
    let e = &s.energy;
    assert_eq!(e.elastic, 0.0, "separated at the end");
    let expected = (1.0 - e_restitution * e_restitution) * e.kinetic_initial;
    let relative = (e.dissipated_damping - expected).abs() / expected;
    eprintln!(
        "head-on: D {:.6e} J, (1 − e²) K0 {expected:.6e} J, relative {relative:.2e}, balance {:.2e}",
        e.dissipated_damping,
        e.balance_error()
    );
    assert!(relative <= 1e-3);
}

/// A sphere resting on a floor at its Hertz equilibrium overlap, launched
/// horizontally at v₀ without spin, slides with `F_t = μ m g` until it
/// rolls at t = 2 v₀ / (7 μ g). Up to 0.8 of that time, the friction
/// dissipation equals the kinetic energy lost (translation + spin) less the
/// constant spring energy: with constant force and torque the leapfrog is
/// exact, so 1e-6 relative is round-off with margin.
#[test]
fn sliding_sphere_dissipates_its_lost_kinetic_energy_by_friction() {
    let mu = 0.3;
    let g = 9.81;
    let m = soft(mu, Damping::Ratio(0.0));
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let e_wall = effective_young(&m, &m);
    let overlap = (3.0 * mass * g / (4.0 * e_wall * R.sqrt())).powf(2.0 / 3.0);
    let v0 = 0.5;
    let floor = fixed_wall(Vector3::zeros(), Vector3::z());
    let seeds = [seed(
        Vector3::new(0.0, 0.0, R - overlap),
        R,
        Vector3::new(v0, 0.0, 0.0),
    )];
    let dt = 1e-6;
    let mut s = system(m, &seeds, vec![floor], dt);
    s.gravity = Vector3::new(0.0, 0.0, -g);
    let rolling = 2.0 * v0 / (7.0 * mu * g);
    run(&mut s, (0.8 * rolling / dt) as usize);
    let e = &s.energy;
    let lost = e.kinetic_initial - e.kinetic - (e.elastic - e.elastic_initial) + e.work_gravity;
    let relative = (e.dissipated_friction - lost).abs() / lost;
    eprintln!(
        "sliding: D_fric {:.9e} J, lost {lost:.9e} J, relative {relative:.2e}, v {:.4} m/s",
        e.dissipated_friction,
        s.velocity_now(0).x
    );
    assert!(s.velocity_now(0).x < 0.9 * v0, "the sphere decelerates");
    assert!(relative <= 1e-6);
}

/// The audit is reduced in a fixed order: 1 and 2 threads give the same
/// bits.
#[test]
fn audit_is_bit_identical_for_one_and_two_threads() {
    let audit = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let m = soft(0.5, Damping::Ratio(0.3));
            let dt = contact_duration(&m, 0.6) / 200.0;
            let mut s = cloud(m, 0.3, 0.05, 9.81, dt);
            run(&mut s, 3000);
            s.energy.history_values().map(f64::to_bits)
        })
    };
    assert_eq!(audit(1), audit(2));
}

/// A frictionless, undamped gas in a periodic cell compressed by a
/// velocity gradient L = −30/s · I: the fluctuating kinetic plus elastic
/// energy gain the work of the cell, `W = ∫ Σ f · (L l) dt`
/// (`tests/dem_periodic_energy.rs` derives it), to the leapfrog's O(Δt²)
/// error: ~1e-6 at 300 steps per contact (the walled cloud above shows the
/// same scheme at 1e-7), bounded by 1e-4; a missing or mis-signed cell work
/// (here 0.6 of the largest term) would miss by O(1).
#[test]
fn periodic_cell_work_balances_the_energy() {
    use fexdem::dem::boundary::periodic::PeriodicCell;
    use nalgebra::Matrix3;
    let m = soft(0.0, Damping::Ratio(0.0));
    let side = 7.2 * R;
    let mut seeds = Vec::new();
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                let k = seeds.len() + 1;
                let u = |q: usize| ((k * q) as f64 * 0.618_033_988_749_895).fract() - 0.5;
                let x = (Vector3::new(a as f64, b as f64, c as f64) + Vector3::repeat(0.5))
                    * (side / 3.0)
                    + Vector3::new(u(5), u(13), u(17)) * 0.2 * R;
                seeds.push(seed(x, R, Vector3::new(u(3), u(7), u(11)) * 0.8));
            }
        }
    }
    let dt = contact_duration(&m, 0.4) / 300.0;
    let mut s = system(m, &seeds, vec![], dt);
    s.set_periodic_cell(PeriodicCell::new_box(
        Vector3::zeros(),
        Vector3::repeat(side),
    ))
    .unwrap();
    s.periodic.as_mut().unwrap().velocity_gradient = -30.0 * Matrix3::identity();
    let error = run(&mut s, (4e-3 / dt).round() as usize);
    let e = &s.energy;
    eprintln!(
        "periodic: error {error:.3e}, W_cell {:.3e}, K {:.3e} (K0 {:.3e}), U {:.3e}",
        e.work_cell, e.kinetic, e.kinetic_initial, e.elastic
    );
    assert!(e.work_cell > 0.0, "compressing a gas takes work");
    assert!(error <= 1e-4, "balance error {error:e}");
}
