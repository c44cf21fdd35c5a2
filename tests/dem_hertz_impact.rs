//! Head-on Hertzian impacts against Hertz theory (Johnson 1985, §11.4):
//!
//! * maximum overlap `δ_max = (15 m* v² / (16 E* sqrt(R*)))^{2/5}`
//! * maximum force `F_max = 4/3 E* sqrt(R*) δ_max^{3/2}`
//! * duration `t_c = 2.868 (m*² / (R* E*² v))^{1/5}`
//!
//! With ~4000 steps per contact the central-difference errors are O(Δt²)
//! ≈ 1e-7 relative, and the duration is resolved to 1/4000 = 0.025 %; so
//! the 1 % tolerance of the issue is generous, and the undamped rebound
//! recovers the kinetic energy to 1e-6 (the scheme is symplectic: the
//! energy error of a contact is bounded and O(Δt²)).

mod common_dem;
use common_dem::*;
use fexdem::dem::material::{effective_young, Damping, Material};
use nalgebra::Vector3;

struct Impact {
    max_overlap: f64,
    max_force: f64,
    duration: f64,
    energy_ratio: f64,
}

fn theory(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> (f64, f64, f64) {
    let overlap = (15.0 * m_eff * v * v / (16.0 * e_eff * r_eff.sqrt())).powf(0.4);
    let force = 4.0 / 3.0 * e_eff * r_eff.sqrt() * overlap.powf(1.5);
    let duration = 2.868 * (m_eff * m_eff / (r_eff * e_eff * e_eff * v)).powf(0.2);
    (overlap, force, duration)
}

/// Two spheres of radii r1, r2 approaching head-on along x at relative speed v.
fn sphere_sphere(mat: Material, r1: f64, r2: f64, v: f64) -> (Impact, f64, f64) {
    let e_eff = effective_young(&mat, &mat);
    let m1 = mat.density * 4.0 / 3.0 * std::f64::consts::PI * r1.powi(3);
    let m2 = mat.density * 4.0 / 3.0 * std::f64::consts::PI * r2.powi(3);
    let m_eff = m1 * m2 / (m1 + m2);
    let r_eff = r1 * r2 / (r1 + r2);
    let (_, _, tc) = theory(m_eff, r_eff, e_eff, v);
    let dt = tc / 4000.0;
    // Centre-of-mass frame: momenta cancel.
    let v1 = v * m2 / (m1 + m2);
    let v2 = -v * m1 / (m1 + m2);
    let gap = 0.5 * v * dt;
    let seeds = [
        seed(
            Vector3::new(-r1 - gap, 0.0, 0.0),
            r1,
            Vector3::new(v1, 0.0, 0.0),
        ),
        seed(
            Vector3::new(r2 + gap, 0.0, 0.0),
            r2,
            Vector3::new(v2, 0.0, 0.0),
        ),
    ];
    let mut sys = system(mat.clone(), &seeds, vec![], dt);
    let e0 = sys.kinetic_energy();
    let impact = run_until_separated(
        &mut sys,
        |s| {
            let r = s.contacts.result.first().copied().unwrap_or_default();
            (r.overlap, r.normal_force)
        },
        e0,
    );
    (impact, m_eff, e_eff * r_eff.sqrt())
}

fn run_until_separated(
    sys: &mut fexdem::dem::system::DemSystem,
    probe: impl Fn(&fexdem::dem::system::DemSystem) -> (f64, f64),
    e0: f64,
) -> Impact {
    let (mut max_overlap, mut max_force, mut steps_in_contact, mut started) =
        (0.0f64, 0.0f64, 0u64, false);
    for _ in 0..100_000 {
        sys.step().expect("impact step");
        let (overlap, force) = probe(sys);
        if overlap > 0.0 {
            started = true;
            steps_in_contact += 1;
            max_overlap = max_overlap.max(overlap);
            max_force = max_force.max(force);
        } else if started {
            break;
        }
    }
    assert!(started, "the bodies never touched");
    Impact {
        max_overlap,
        max_force,
        duration: steps_in_contact as f64 * sys.dt,
        energy_ratio: sys.kinetic_energy() / e0,
    }
}

fn assert_close(what: &str, got: f64, expected: f64, tol: f64) {
    let rel = (got - expected).abs() / expected.abs();
    assert!(
        rel < tol,
        "{what}: got {got:e}, Hertz theory {expected:e}, relative error {rel:e} > {tol:e}"
    );
}

#[test]
fn sphere_sphere_impacts_match_hertz_theory() {
    for mat in [quartz(Damping::Ratio(0.0)), glass(Damping::Ratio(0.0))] {
        for v in [0.05, 2.0] {
            let (r1, r2) = (1.0e-3, 2.5e-3);
            let (impact, m_eff, _) = sphere_sphere(mat.clone(), r1, r2, v);
            let e_eff = effective_young(&mat, &mat);
            let (overlap, force, duration) = theory(m_eff, r1 * r2 / (r1 + r2), e_eff, v);
            assert_close("max overlap", impact.max_overlap, overlap, 1e-2);
            assert_close("max force", impact.max_force, force, 1e-2);
            assert_close("contact duration", impact.duration, duration, 1e-2);
            assert!(
                (impact.energy_ratio - 1.0).abs() < 1e-6,
                "energy recovered {:.9}",
                impact.energy_ratio
            );
        }
    }
}

#[test]
fn sphere_wall_impacts_match_hertz_theory() {
    for mat in [quartz(Damping::Ratio(0.0)), glass(Damping::Ratio(0.0))] {
        for v in [0.05, 2.0] {
            let r: f64 = 2.0e-3;
            let m = mat.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            // The wall is of the same material: E* from both bodies, R* = r, m* = m.
            let e_eff = effective_young(&mat, &mat);
            let (overlap, force, duration) = theory(m, r, e_eff, v);
            let dt = duration / 4000.0;
            let seeds = [seed(
                Vector3::new(0.0, 0.0, r + 0.5 * v * dt),
                r,
                Vector3::new(0.0, 0.0, -v),
            )];
            let walls = vec![fixed_wall(Vector3::zeros(), Vector3::z())];
            let mut sys = system(mat.clone(), &seeds, walls, dt);
            let e0 = sys.kinetic_energy();
            let impact = run_until_separated(
                &mut sys,
                |s| {
                    let r = s.wall_results()[0];
                    (r.overlap, r.normal_force)
                },
                e0,
            );
            assert_close("max overlap", impact.max_overlap, overlap, 1e-2);
            assert_close("max force", impact.max_force, force, 1e-2);
            assert_close("contact duration", impact.duration, duration, 1e-2);
            assert!(
                (impact.energy_ratio - 1.0).abs() < 1e-6,
                "energy recovered {:.9}",
                impact.energy_ratio
            );
        }
    }
}

/// With `restitution = e`, the calibrated Hertz damping rebounds with e
/// within 0.5 % at every impact velocity (e depends on ξ alone).
#[test]
fn restitution_is_met_at_every_velocity() {
    for e in [0.3, 0.5, 0.9] {
        for v in [0.01, 3.0] {
            let mat = quartz(Damping::Restitution(e));
            let r: f64 = 1.5e-3;
            let e_eff = effective_young(&mat, &mat);
            let m = mat.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            let (_, _, duration) = theory(0.5 * m, 0.5 * r, e_eff, v);
            let dt = duration / 4000.0;
            let seeds = [
                seed(
                    Vector3::new(-r - 0.5 * v * dt, 0.0, 0.0),
                    r,
                    Vector3::new(0.5 * v, 0.0, 0.0),
                ),
                seed(
                    Vector3::new(r + 0.5 * v * dt, 0.0, 0.0),
                    r,
                    Vector3::new(-0.5 * v, 0.0, 0.0),
                ),
            ];
            let mut sys = system(mat.clone(), &seeds, vec![], dt);
            run_until_separated(
                &mut sys,
                |s| {
                    let r = s.contacts.result.first().copied().unwrap_or_default();
                    (r.overlap, r.normal_force)
                },
                1.0,
            );
            let rebound = sys.particles.velocity[1].x - sys.particles.velocity[0].x;
            let measured = rebound / v;
            assert!(
                (measured - e).abs() / e < 5e-3,
                "e = {e}, v = {v}: measured restitution {measured}"
            );
        }
    }
}
