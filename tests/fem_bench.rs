//! One-off timing of assembly and solve for ~100,000 dofs (hex8, linear
//! elastic): `cargo test --release --test fem_bench -- --ignored --nocapture`.
//! Not a timed unit test: it only checks that the solve is in equilibrium.

use std::time::Instant;

use fexdem::fem::boundary::{group_faces, pressure_load, Load, LoadCase, Ramp};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::linsolve::LinearSolverKind;
use fexdem::fem::material::{LinearElastic, MaterialPoint};
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{Model, StepSettings};

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

#[test]
#[ignore]
fn hex8_elastic_100k_dofs() {
    let n = std::env::var("FEM_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(32);
    let t0 = Instant::now();
    let mesh = box_mesh(ElementKind::Hex8, [0.0; 3], [1.0; 3], [n, n, n]);
    let mut loads = LoadCase::default();
    let bottom = mesh.surface_group_nodes("zmin").unwrap();
    for c in 0..3 {
        loads.fix(&bottom, c, Ramp::Linear(0.0));
    }
    let faces = group_faces(&mesh, "zmax").unwrap();
    loads.loads.push(Load {
        name: "p".into(),
        vector: pressure_load(&mesh, &faces, 1.0e5),
        factor: Ramp::Linear(1.0),
    });
    let mut model = Model::new(mesh, loads, Integration::Full, |_, _| {
        Ok(Box::new(LinearElastic::new(1.0e8, 0.3)) as Box<dyn MaterialPoint>)
    })
    .unwrap();
    let setup = t0.elapsed().as_secs_f64();
    println!(
        "dofs {}, elements {}, nnz {}, setup (mesh, pattern, materials) {setup:.2} s",
        model.mesh.dof_count(),
        model.mesh.elements.len(),
        model.pattern.nnz()
    );
    let mut last = Instant::now();
    let t1 = Instant::now();
    let linear_solver = match std::env::var("FEM_BENCH_SOLVER").as_deref() {
        Ok("cg") => LinearSolverKind::Cg,
        _ => LinearSolverKind::Direct,
    };
    let settings = StepSettings {
        count: 1,
        linear_solver,
        ..StepSettings::default()
    };
    model
        .run(&settings, &mut |_, _| Ok(()), &mut |r| {
            println!(
                "  iteration {} ({}): residual ratio {:.2e}, {:.2} s since last",
                r.iteration,
                r.linear_solver,
                r.residual_ratio,
                last.elapsed().as_secs_f64()
            );
            last = Instant::now();
        })
        .unwrap();
    println!(
        "Newton (assemblies + solves) {:.2} s, threads {}, peak RSS {:.0} MB",
        t1.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        peak_rss_mb()
    );
}
