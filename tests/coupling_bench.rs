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
//! process (Linux `/proc/self/stat`), one worker thread:
//! `RAYON_NUM_THREADS=1 cargo test --release --test coupling_bench -- --ignored --nocapture`.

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

#[test]
#[ignore]
fn gauss_point_increments_per_core_second() {
    let settings = Arc::new(RvePointSettings {
        tangent: TangentSpec::Contact,
        min_steps: 50,
        max_strain_per_step: 2e-6,
        relax_ratio: 1e-2,
        relax_max_steps: 1000,
        fd_perturbation: 1e-5,
    });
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
