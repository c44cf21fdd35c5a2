//! Benchmark of the FE² Gauss-point evaluation (issue 7): Gauss-point
//! strain increments per core-second for the 200-sphere RVE of the
//! embedded default (`rve/gauss_point.toml`) and a 1,000-sphere RVE of the
//! same kind (same radii and density, cell side × 5^(1/3)). One increment
//! is one `MaterialPoint::trial` of a `DemRvePoint` with the default's
//! settings (`meshes/rve_triaxial.toml`: ≥ 50 DEM steps and ≤ 2e-6 strain
//! per step, relax to an unbalanced force ratio of 1e-2 within 1,000
//! steps, contact tangent): clone of the committed RVE, the ramp, the
//! relaxation and the tangent. The increment is the default's first
//! trial: Δε_zz = −0.25 %, Δε_xx = Δε_yy = +0.04 % (measured lateral
//! expansion of the first step). Not a check: CPU time of the calling
//! process (Linux `/proc/self/stat`), inside a one-thread rayon pool as
//! `fexdem couple` runs a Gauss point (the CLI installs its pool and an RVE
//! is one task: the engine's parallel loops then run inline on that worker;
//! called from a thread outside the pool, every one of them would be sent
//! to the pool and waited for: 5.6× the CPU per increment of a 200-sphere
//! RVE):
//! `cargo test --release --test coupling_bench -- --ignored --nocapture --test-threads=1`.

use std::sync::Arc;

use fexdem::coupling::rve_point::{DemRvePoint, RveClock, RvePointSettings};
use fexdem::fem::material::{MaterialPoint, Voigt};
use fexdem::fem::problem::TangentSpec;
use fexdem::rve::Rve;

/// CPU time of the whole process (s): user + system time of all its
/// threads (the DEM's rayon worker included), from `/proc/self/stat`
/// (fields 14 and 15, in clock ticks of 1/100 s).
fn thread_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // fields after the parenthesised command name start at field 3
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(f64::NAN))
        .collect();
    (f[11] + f[12]) / 100.0
}

/// The consolidated RVE of `rve/gauss_point.toml` with `n` spheres in a
/// cubic cell of side `side` (m).
fn consolidated(n: usize, side: f64) -> Rve {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/rve/gauss_point.toml"))
            .expect("rve/gauss_point.toml");
    let config = text.replace("n = 200,", &format!("n = {n},")).replace(
        "0.0195, 0.0195, 0.0195]",
        &format!("{side}, {side}, {side}]"),
    );
    let path = std::env::temp_dir().join(format!("fexdem-coupling-bench-{n}.toml"));
    std::fs::write(&path, config).expect("write RVE config");
    let t0 = thread_cpu_seconds();
    let (rve, reports) = Rve::from_config_file(&path).expect("consolidation");
    eprintln!(
        "{n} spheres: consolidation {:.1} s CPU: {}",
        thread_cpu_seconds() - t0,
        fexdem::rve::strain_path::summary(&reports[0])
    );
    rve
}

/// The Gauss-point settings of the default (`meshes/rve_triaxial.toml`)
/// with the contact tangent (module doc).
fn default_settings() -> RvePointSettings {
    RvePointSettings {
        tangent: TangentSpec::Contact,
        min_steps: 50,
        max_strain_per_step: 2e-6,
        relax_ratio: 1e-2,
        relax_max_steps: 1000,
        fd_perturbation: 1e-5,
    }
}

/// Run `work` on the single worker of a one-thread rayon pool (module doc).
fn on_one_worker<T: Send>(work: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool")
        .install(work)
}

#[test]
#[ignore]
fn gauss_point_increments_per_core_second() {
    on_one_worker(increments_per_core_second);
}

fn increments_per_core_second() {
    let settings = Arc::new(default_settings());
    let side_200 = 0.0195_f64;
    for n in [200_usize, 1000] {
        let side = side_200 * (n as f64 / 200.0).cbrt();
        let rve = consolidated(n, side);
        let elastic = rve.contact_tangent(true);
        let mut point = DemRvePoint::new(rve, elastic, settings.clone(), RveClock::default(), None);
        let trials = 10;
        let t0 = thread_cpu_seconds();
        for k in 0..trials {
            // distinct increments (the point caches a repeated one)
            let s = 1.0 + 1e-3 * k as f64;
            let de: Voigt = [4e-4 * s, 4e-4 * s, -2.5e-3 * s, 0.0, 0.0, 0.0];
            point.trial(&de).expect("trial");
        }
        let cpu = (thread_cpu_seconds() - t0) / trials as f64;
        eprintln!(
            "{n} spheres: {cpu:.3} s CPU per Gauss-point increment = {:.2} increments per core-second",
            1.0 / cpu
        );
    }
}

/// Diagnostic (issue 7, Newton's slow contraction): the contact-projection
/// tangent of the consolidated 200-sphere RVE against the secant stiffness
/// of a relaxed increment of the default's size, Δσ / Δε for
/// Δε_zz = −0.25 % and against finite-difference tangents (h = 1e-5 and
/// 1e-4). Prints the zz-zz and xx-zz entries (Pa).
#[test]
#[ignore]
fn contact_tangent_against_the_secant_of_a_default_increment() {
    // FEXDEM_TANGENT_RVE=periodic: the consolidation stage of
    // rve/periodic_triaxial.toml (300 spheres, periodic cell) instead
    let rve = if std::env::var("FEXDEM_TANGENT_RVE").as_deref() == Ok("periodic") {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/rve/periodic_triaxial.toml"
        ))
        .expect("rve/periodic_triaxial.toml");
        let consolidation = text
            .split("[[stage]]\nname = \"triaxial\"")
            .next()
            .unwrap_or(&text)
            .to_string()
            + "\n[output]\nvtk = false\n";
        let path = std::env::temp_dir().join("fexdem-coupling-bench-periodic.toml");
        std::fs::write(&path, consolidation).expect("write RVE config");
        Rve::from_config_file(&path)
            .expect("periodic consolidation")
            .0
    } else {
        consolidated(200, 0.0195)
    };
    let contact = rve.contact_tangent(true);
    let settings = default_settings();
    let s0 = rve.stress_voigt();
    let mut deformed = rve.clone();
    let de = -2.5e-3;
    let increment = nalgebra::Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, de);
    deformed
        .apply_strain(&increment, &settings.control(de.abs()))
        .expect("increment");
    let s1 = deformed.stress_voigt();
    eprintln!(
        "contact tangent: C_zzzz = {:.3e}, C_xxzz = {:.3e} Pa",
        contact[2][2], contact[0][2]
    );
    eprintln!(
        "secant of Δε_zz = -0.25 % (lateral strain fixed): Δσ_zz/Δε = {:.3e}, Δσ_xx/Δε = {:.3e} Pa",
        (s1[2] - s0[2]) / de,
        (s1[0] - s0[0]) / de
    );
    for h in [1e-5, 1e-4] {
        let d = rve
            .finite_difference_tangent(&settings.control(h), h)
            .expect("finite differences");
        eprintln!(
            "finite-difference tangent h = {h:e}: C_zzzz = {:.3e}, C_xxzz = {:.3e} Pa",
            d[2][2], d[0][2]
        );
    }
}
