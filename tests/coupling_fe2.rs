//! FE²-DEM coupling: Gauss points whose material is a DEM RVE.
//!
//! Tiny RVEs (a few dozen spheres) keep each test well under a minute.

mod common_couple;

use common_couple::{assert_same_files, read};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use fexdem::coupling::rve_point::{strain_tensor, DemRvePoint, RveClock, RvePointSettings};
use fexdem::fem::boundary::{LoadCase, Ramp};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::material::{MaterialPoint, Voigt};
use fexdem::fem::problem::TangentSpec;
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{Model, StepSettings};
use fexdem::rve::Rve;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-coupling-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

/// A walled RVE of 80 spheres consolidated to 100 kPa (tiny: for tests).
const TINY_RVE: &str = include_str!("coupling_data/tiny_rve.toml");

fn tiny_rve_file(dir: &Path) -> PathBuf {
    let file = dir.join("tiny_rve.toml");
    std::fs::write(&file, TINY_RVE).expect("write RVE config");
    file
}

fn settings() -> Arc<RvePointSettings> {
    Arc::new(RvePointSettings {
        tangent: TangentSpec::Contact,
        min_steps: 20,
        max_strain_per_step: 1e-5,
        relax_ratio: 1e-2,
        relax_max_steps: 300,
        fd_perturbation: 1e-5,
    })
}

/// A single hex8 (unit cube, one Gauss point) whose eight nodes all follow
/// the homogeneous displacement u = E x: every load step hands the Gauss
/// point the step's strain increment E / count, so its stress path must
/// be the path of the same RVE driven directly by `Rve::apply_strain` with
/// those increments (the FE² loop adds nothing and loses nothing). The
/// strain components are powers of two, so E / 4 and the B-matrix strain
/// of the unit cube are exact in floating point; the paths agree to
/// round-off (asserted: 1e-8 relative).
#[test]
fn a_single_element_under_homogeneous_strain_follows_the_rve_driven_directly() {
    let dir = scratch("homogeneous");
    let (base, _) = Rve::from_config_file(&tiny_rve_file(&dir)).expect("tiny RVE");
    // total strain (engineering shears): axial shortening, lateral
    // extension, a shear γ_xy
    let total: Voigt = [
        2f64.powi(-10),
        2f64.powi(-10),
        -(2f64.powi(-8)),
        2f64.powi(-10),
        0.0,
        0.0,
    ];
    let e = strain_tensor(&total);
    let mesh = box_mesh(ElementKind::Hex8, [0.0; 3], [1.0; 3], [1, 1, 1]);
    let mut loads = LoadCase::default();
    for (n, x) in mesh.nodes.iter().enumerate() {
        for c in 0..3 {
            let u: f64 = (0..3).map(|j| e[(c, j)] * x[j]).sum();
            loads.fix(&[n], c, Ramp::Linear(u));
        }
    }
    let clock = RveClock::default();
    let s = settings();
    let tangent = base.contact_tangent(true);
    let mut model = Model::new(mesh, loads, Integration::Reduced, |_, _| {
        Ok(Box::new(DemRvePoint::new(
            base.clone(),
            tangent,
            s.clone(),
            clock.clone(),
            None,
        )) as Box<dyn MaterialPoint>)
    })
    .expect("model");
    model.gauss_point_prepass = true;
    let count = 4;
    let step_settings = StepSettings {
        count,
        tolerance: 1e-6,
        ..StepSettings::default()
    };
    let mut path: Vec<Voigt> = Vec::new();
    model
        .run(
            &step_settings,
            &mut |m, _| {
                path.push(m.states[0].materials[0].stress());
                Ok(())
            },
            &mut |_| {},
        )
        .expect("run");
    let increment: Voigt = total.map(|v| v / count as f64);
    let mut direct = base.clone();
    for (k, fem_stress) in path.iter().enumerate() {
        let magnitude = strain_tensor(&increment)
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        direct
            .apply_strain(&strain_tensor(&increment), &s.control(magnitude))
            .expect("direct increment");
        let d = direct.stress_voigt();
        let scale = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..6 {
            assert!(
                (fem_stress[i] - d[i]).abs() <= 1e-8 * scale,
                "step {}: component {i}: FE2 {} vs direct {}",
                k + 1,
                fem_stress[i],
                d[i]
            );
        }
    }
    // the path really loaded the RVE: axial stress grew in compression
    assert!(path[count - 1][2] < base.stress_voigt()[2]);
}

fn run_cli(args: &[&str]) {
    let run = Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .args(args)
        .output()
        .expect("run fexdem");
    assert!(
        run.status.success(),
        "fexdem {args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// The quarter column of one hex8 (8 Gauss points of the tiny RVE) with
/// symmetry planes, lateral pressure, axial shortening by 0.2 %;
/// checkpoint every step.
fn column_problem(dir: &Path) -> PathBuf {
    let rve = tiny_rve_file(dir);
    let mesh = Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes/rve_column.msh");
    let text = format!(
        r#"mesh = "{}"
[[material]]
group = "soil"
model = "rve"
rve = "{}"
min_steps = 20
max_strain_per_step = 1e-5
relax_ratio = 1e-2
relax_max_steps = 300

[[boundary]]
group = "bottom"
displacement = {{ z = 0.0 }}
[[boundary]]
group = "xmin"
displacement = {{ x = 0.0 }}
[[boundary]]
group = "ymin"
displacement = {{ y = 0.0 }}
[[boundary]]
group = "top"
displacement = {{ z = -4e-4 }}
[[boundary]]
group = "lateral"
pressure = {{ table = [[0.0, 1.0e5], [1.0, 1.0e5]] }}

# tolerances above the stress noise of a 80-sphere RVE (~5 %): this
# test is about determinism, not accuracy
[steps]
count = 2
tolerance = 0.2
displacement_tolerance = 0.5
max_iterations = 6
cuts = 2
tangent = "contact"
checkpoint_every = 1

[output]
rve_snapshots = [0]
"#,
        mesh.display(),
        rve.display()
    );
    let file = dir.join("column.toml");
    std::fs::write(&file, text).expect("write problem");
    file
}

fn assert_same_results(a: &Path, b: &Path, what: &str) {
    assert_same_files(
        a,
        b,
        &[
            "load_displacement.csv",
            "stress_strain.csv",
            "mesh_0002.vtu",
            "mesh.pvd",
            "rve_0000_0002.vtp",
        ],
        what,
    );
}

/// Gauss points are independent and the assembly sums in element order,
/// so one thread and two threads give bit-identical results; a run stopped
/// after step 1 and restarted from its checkpoint gives bit-identical
/// results too (the RVEs, with their contact histories, round-trip
/// exactly through the checkpoint).
#[test]
fn threads_and_restart_give_bit_identical_results() {
    let dir = scratch("threads");
    let problem = column_problem(&dir);
    let p = problem.to_str().expect("path");
    let one = dir.join("one");
    let two = dir.join("two");
    run_cli(&[
        "couple",
        p,
        "--out",
        one.to_str().unwrap(),
        "--threads",
        "1",
        "--quiet",
    ]);
    run_cli(&[
        "couple",
        p,
        "--out",
        two.to_str().unwrap(),
        "--threads",
        "2",
        "--quiet",
    ]);
    assert_same_results(&one, &two, "--threads 1 vs 2");
    // the column did deform and the Gauss points carried RVE diagnostics
    let vtu = String::from_utf8_lossy(&read(&one.join("mesh_0002.vtu"))).into_owned();
    for name in [
        "\"void_ratio\"",
        "\"coordination\"",
        "\"rai\"",
        "\"nicot_zz\"",
    ] {
        assert!(vtu.contains(name), "{name} missing from the VTU");
    }

    let first = dir.join("first");
    run_cli(&[
        "couple",
        p,
        "--out",
        first.to_str().unwrap(),
        "--stop-after",
        "1",
        "--quiet",
    ]);
    assert!(first.join("checkpoint/checkpoint.json").exists());
    let resumed = dir.join("resumed");
    let ck = first.join("checkpoint");
    run_cli(&[
        "couple",
        p,
        "--out",
        resumed.to_str().unwrap(),
        "--restart",
        ck.to_str().unwrap(),
        "--quiet",
    ]);
    assert_same_results(&one, &resumed, "restart after step 1");
}

/// Isotropic elastic constants fitted to a 6×6 tangent (Voigt, engineering
/// shears) by the isotropic projection of the fourth-order tensor C:
/// `K = (1/9) C_iijj`, `G = (C_ijij − 3K) / 10`, i.e. in Voigt
/// `K = (1/9) Σ_{i,j<3} D_ij`, `G = (Σ_{i<3} D_ii + 2 Σ_{s≥3} D_ss − 3K) / 10`
/// (exact for an isotropic D), then `E = 9KG / (3K + G)`,
/// `ν = (3K − 2G) / (2 (3K + G))`.
fn isotropic_fit(d: &[[f64; 6]; 6]) -> (f64, f64) {
    let k: f64 = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| d[i][j])
        .sum::<f64>()
        / 9.0;
    let g = ((0..3).map(|i| d[i][i]).sum::<f64>() + 2.0 * (3..6).map(|s| d[s][s]).sum::<f64>()
        - 3.0 * k)
        / 10.0;
    (
        9.0 * k * g / (3.0 * k + g),
        (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
    )
}

/// The fit is exact for an isotropic tangent (checks the projection).
#[test]
fn the_isotropic_fit_recovers_an_isotropic_tangent() {
    let d = fexdem::fem::material::Elasticity {
        young: 7.0e7,
        poisson: 0.27,
    }
    .stiffness();
    let (young, poisson) = isotropic_fit(&d);
    assert!((young / 7.0e7 - 1.0).abs() < 1e-12 && (poisson - 0.27).abs() < 1e-12);
}

/// Replacing the RVE by the linear elastic law fitted to the RVE's
/// small-strain (contact) tangent, the FE² driver reproduces the plain FEM
/// solution of the same problem (the same displacements and forces, bit for
/// bit: the parallel Gauss-point pass changes nothing), and Newton needs
/// one iteration per step for this linear problem (displacement-driven,
/// linear material: the first solve is exact).
#[test]
fn an_elastic_law_fitted_to_the_rve_tangent_reproduces_the_pure_fem_solution() {
    let dir = scratch("elastic");
    let (rve, _) = Rve::from_config_file(&tiny_rve_file(&dir)).expect("tiny RVE");
    let (young, poisson) = isotropic_fit(&rve.contact_tangent(true));
    assert!(
        young > 0.0 && poisson > -1.0 && poisson < 0.5,
        "E = {young}, nu = {poisson}"
    );
    let mesh = Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes/column.msh");
    let problem = dir.join("elastic.toml");
    std::fs::write(
        &problem,
        format!(
            r#"mesh = "{}"
[[material]]
group = "soil"
model = "elastic"
young = {young:e}
poisson = {poisson}
[[boundary]]
group = "bottom"
displacement = {{ x = 0.0, y = 0.0, z = 0.0 }}
[[boundary]]
group = "top"
displacement = {{ z = -0.02 }}
[[boundary]]
group = "lateral"
pressure = 1.0e5
[steps]
count = 3
"#,
            mesh.display()
        ),
    )
    .expect("write problem");
    let fem_dir = dir.join("fem");
    let fe2_dir = dir.join("fe2");
    let options = fexdem::fem::RunOptions {
        write_vtk: false,
        verbose: false,
    };
    fexdem::fem::run_problem(&problem, &fem_dir, &options).expect("plain FEM");
    let summary = fexdem::coupling::run_coupled(
        &problem,
        &fe2_dir,
        &fexdem::coupling::CoupleOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .expect("FE2 driver");
    assert_eq!(
        read(&fem_dir.join("load_displacement.csv")),
        read(&fe2_dir.join("load_displacement.csv")),
        "the FE2 driver changed the elastic solution"
    );
    for step in &summary.steps {
        assert!(
            step.iterations <= 1,
            "step {}: {} iterations",
            step.step,
            step.iterations
        );
    }
}
