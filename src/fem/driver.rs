//! Glue from a problem file to result files: read, build, run, write.

use std::path::Path;

use super::material::MaterialPoint;
use super::output::{write_pvd, write_vtu, ConvergenceLog, LoadDisplacementLog};
use super::problem::{MaterialSpec, Problem};
use super::solver::{Model, RunOptions, Summary};
use super::FemError;

/// Creates the material point of Gauss point `g` of element `e` from its
/// spec (the coupling passes one that builds DEM RVEs).
pub type MaterialFactory<'a> =
    dyn Fn(&MaterialSpec, usize, usize) -> Result<Box<dyn MaterialPoint>, FemError> + 'a;

/// Build the model of a loaded problem.
pub fn build_model(problem: &Problem, factory: &MaterialFactory<'_>) -> Result<Model, FemError> {
    let mesh = problem.read_mesh()?;
    let owner = problem.element_materials(&mesh)?;
    let loads = problem.load_case(&mesh, &owner)?;
    Model::new(mesh, loads, problem.integration, |e, g| {
        factory(&problem.material[owner[e]], e, g)
    })
}

/// Run `problem_file`, writing `convergence.csv`, `load_displacement.csv`
/// and (if `options.write_vtk`) `mesh.pvd` + `mesh_NNNN.vtu` into
/// `out_dir` (created if needed).
pub fn run_problem_with(
    problem_file: &Path,
    out_dir: &Path,
    options: &RunOptions,
    factory: &MaterialFactory<'_>,
) -> Result<Summary, FemError> {
    let problem = Problem::load(problem_file)?;
    let mut model = build_model(&problem, factory)?;
    std::fs::create_dir_all(out_dir).map_err(|e| FemError::io(out_dir, e))?;
    let mut conv = ConvergenceLog::create(&out_dir.join("convergence.csv"))?;
    let mut ld = LoadDisplacementLog::create(&out_dir.join("load_displacement.csv"), &model)?;
    let every = problem.output.vtk_every;
    let vtk = options.write_vtk && every > 0;
    let mut series: Vec<(f64, String)> = Vec::new();
    if vtk {
        let name = "mesh_0000.vtu".to_owned();
        write_vtu(&out_dir.join(&name), &model)?;
        series.push((0.0, name));
        write_pvd(&out_dir.join("mesh.pvd"), &series)?;
    }
    let settings = problem.steps.settings();
    let count = settings.count;
    let result = model.run(
        &settings,
        &mut |m, rec| {
            ld.record(rec.step, m)?;
            if options.verbose {
                eprintln!(
                    "step {}/{count}: t = {:.4}, {} iterations, {} cuts",
                    rec.step, rec.time, rec.iterations, rec.cuts
                );
            }
            if vtk && (rec.step % every == 0 || rec.step == count) {
                let name = format!("mesh_{:04}.vtu", rec.step);
                write_vtu(&out_dir.join(&name), m)?;
                series.push((rec.time, name));
                write_pvd(&out_dir.join("mesh.pvd"), &series)?;
            }
            Ok(())
        },
        &mut |r| conv.record(r),
    );
    conv.finish()?;
    result
}

/// The factory of the classical materials (errors on `rve`).
pub fn classical_factory(
    spec: &MaterialSpec,
    _e: usize,
    _g: usize,
) -> Result<Box<dyn MaterialPoint>, FemError> {
    super::problem::classical_material(spec)
}
