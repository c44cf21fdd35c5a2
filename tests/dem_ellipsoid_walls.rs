//! Ellipsoid–wall contacts in the engine: head-on impacts along each
//! principal axis against Hertz theory, and an ellipsoid coming to rest
//! flat on a floor from a tilted start.
//!
//! Hertz (Johnson 1985, §11.4) for a contact law `F = 4/3 E* sqrt(R*) δ^{3/2}`
//! and mass m* hitting at speed v: `δ_max = (15 m* v² / (16 E* sqrt(R*)))^{2/5}`,
//! `F_max = 4/3 E* sqrt(R*) δ_max^{3/2}`, `t_c = 2.868 (m*² / (R* E*² v))^{1/5}`.
//! On a principal axis, say a, the ellipsoid's principal radii of curvature
//! are `b²/a` and `c²/a`, so `R* = sqrt(R1 R2) = bc/a` (the plane is flat),
//! `m* = m` (the wall is immovable).

mod common_dem;
use common_dem::*;
use fexdem::dem::ellipsoid::{ellipsoid_plane_contact, Ellipsoid, EllipsoidPose};
use fexdem::dem::material::{effective_young, Damping};
use fexdem::dem::particles::Particles;
use fexdem::dem::system::DemSystem;
use nalgebra::{UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;

const AXES: [f64; 3] = [2.0e-3, 1.6e-3, 1.2e-3];

/// Orientation that puts body axis `k` along global z.
fn axis_up(k: usize) -> UnitQuaternion<f64> {
    match k {
        0 => UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -FRAC_PI_2),
        1 => UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
        _ => UnitQuaternion::identity(),
    }
}

fn one_ellipsoid(
    damping: Damping,
    orientation: UnitQuaternion<f64>,
    height: f64,
    velocity: Vector3<f64>,
    dt: f64,
) -> DemSystem {
    let material = quartz(damping);
    let mut particles = Particles::default();
    let mut s = seed(Vector3::new(0.0, 0.0, height), 0.0, velocity);
    s.orientation = orientation;
    particles
        .push_ellipsoid(&s, Vector3::from(AXES), material.density)
        .expect("valid ellipsoid");
    let walls = vec![fixed_wall(Vector3::zeros(), Vector3::z())];
    DemSystem::new(particles, vec![material], walls, dt)
}

#[test]
#[allow(clippy::needless_range_loop)] // k names the body axis, used in several arrays
fn head_on_wall_impacts_along_principal_axes_match_hertz() {
    let v = 0.5;
    for k in 0..3 {
        let (o1, o2) = ((k + 1) % 3, (k + 2) % 3);
        let r_eff = AXES[o1] * AXES[o2] / AXES[k];
        // The narrow phase's R* at the tip equals the analytic one.
        let pose = EllipsoidPose::new(
            Ellipsoid::new(AXES[0], AXES[1], AXES[2]).expect("shape"),
            Vector3::new(0.0, 0.0, AXES[k] - 1e-7),
            axis_up(k),
        );
        let c = ellipsoid_plane_contact(&pose, &Vector3::zeros(), &Vector3::z()).expect("touch");
        assert!(
            (c.radius_effective - r_eff).abs() < 1e-12 * r_eff,
            "axis {k}: R* {} vs {r_eff}",
            c.radius_effective
        );

        let mat = quartz(Damping::Ratio(0.0));
        let e_eff = effective_young(&mat, &mat);
        let mass = mat.density * 4.0 / 3.0 * std::f64::consts::PI * AXES[0] * AXES[1] * AXES[2];
        let overlap = (15.0 * mass * v * v / (16.0 * e_eff * r_eff.sqrt())).powf(0.4);
        let force = 4.0 / 3.0 * e_eff * r_eff.sqrt() * overlap.powf(1.5);
        let duration = 2.868 * (mass * mass / (r_eff * e_eff * e_eff * v)).powf(0.2);
        let dt = duration / 4000.0;
        let mut sys = one_ellipsoid(
            Damping::Ratio(0.0),
            axis_up(k),
            AXES[k] + 0.5 * v * dt,
            Vector3::new(0.0, 0.0, -v),
            dt,
        );
        let e0 = sys.kinetic_energy();
        let (mut max_overlap, mut max_force, mut contact_steps, mut started) =
            (0.0_f64, 0.0_f64, 0u64, false);
        for _ in 0..100_000 {
            sys.step().expect("step");
            let r = sys.wall_results()[0];
            if r.overlap > 0.0 {
                started = true;
                contact_steps += 1;
                max_overlap = max_overlap.max(r.overlap);
                max_force = max_force.max(r.normal_force);
            } else if started {
                break;
            }
        }
        let t_c = contact_steps as f64 * dt;
        let spin = sys.particles.angular_velocity[0].norm();
        let energy_ratio = sys.kinetic_energy() / e0;
        println!("axis {k}: R* {r_eff:.4e}, δ {max_overlap:.4e}/{overlap:.4e}, F {max_force:.4e}/{force:.4e}, t {t_c:.4e}/{duration:.4e}, E {energy_ratio:.8}, spin {spin:.1e}");
        // 1 % (the brief); at 4000 steps per contact the O(Δt²) errors are ~1e-7.
        for (what, got, want) in [
            ("δ_max", max_overlap, overlap),
            ("F_max", max_force, force),
            ("t_c", t_c, duration),
        ] {
            assert!(
                (got - want).abs() < 0.01 * want,
                "axis {k}: {what} = {got:e}, Hertz {want:e}"
            );
        }
        // Undamped and central: the rebound is elastic and spin-free (the
        // force passes through the centroid).
        assert!(
            (energy_ratio - 1.0).abs() < 1e-5,
            "axis {k}: energy ratio {energy_ratio}"
        );
        assert!(spin < 1e-9, "axis {k}: spin {spin:e} rad/s");
        assert!((sys.particles.velocity[0].z - v).abs() < 1e-5 * v);
    }
}

/// Hertz overlap of a body of weight W resting on a flat: `W = 4/3 E* sqrt(R*) δ^{3/2}`.
fn static_overlap(weight: f64, e_eff: f64, r_eff: f64) -> f64 {
    (3.0 * weight / (4.0 * e_eff * r_eff.sqrt())).powf(2.0 / 3.0)
}

#[test]
fn tilted_ellipsoid_settles_flat_on_a_floor() {
    // Tilted by 0.6 rad about a horizontal axis that mixes all three body
    // axes; released a little above the floor, at rest.
    let tilt = UnitQuaternion::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.0)),
        0.6,
    ) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4);
    let dt = 2.0e-6;
    let mut sys = one_ellipsoid(Damping::Ratio(0.85), tilt, 2.0e-3, Vector3::zeros(), dt);
    sys.gravity = Vector3::new(0.0, 0.0, -9.81);
    sys.background_damping = 50.0;
    // 0.6 s: the fall (~10 ms), the rocking about the flat position (period
    // ~30 ms) decays with the rotational background damping, e^{-αt/2} ≈ 1e-7.
    for _ in 0..300_000 {
        sys.step().expect("step");
    }
    let p = &sys.particles;
    let c_axis = p.orientation[0].transform_vector(&Vector3::z());
    let angle = c_axis.z.abs().min(1.0).acos();
    let mat = &sys.materials[0];
    let e_eff = effective_young(mat, mat);
    let r_eff = AXES[0] * AXES[1] / AXES[2];
    let delta = static_overlap(p.mass[0] * 9.81, e_eff, r_eff);
    let height = p.position[0].z;
    println!(
        "c-axis tilt {angle:.2e} rad, height − c = {:.4e} m, Hertz −δ = {:.4e} m, speed {:.1e}",
        height - AXES[2],
        -delta,
        p.velocity[0].norm()
    );
    assert!(angle < 1e-6, "c-axis is {angle:e} rad from vertical");
    // At rest the centre is at sqrt(nᵀ Q n) = c minus the Hertz overlap under
    // the weight (5.6e-9 m); 1 % of it.
    assert!(
        (height - (AXES[2] - delta)).abs() < 0.01 * delta,
        "height {height:e} vs {:e}",
        AXES[2] - delta
    );
    assert!(p.velocity[0].norm() < 1e-6 && p.angular_velocity[0].norm() < 1e-4);
}
