//! The FE² driver: read a problem, build the Gauss-point materials (RVEs
//! consolidated once and cloned), run the load steps with the FEM
//! Newton–Raphson (every iteration sends each Gauss point its strain
//! increment from the last converged state; all Gauss points are
//! evaluated in one parallel pass, one RVE per rayon task, single-threaded
//! inside; states are committed only when the global step converges,
//! a failed step is reverted, cut and retried), and write the results:
//! `mesh.pvd` + `mesh_NNNN.vtu`, `convergence.csv`, `load_displacement.csv`,
//! `stress_strain.csv`, `rve_GGGG_NNNN.vtp` + `rve_GGGG.pvd`,
//! `plots/*.png`, and `checkpoint/checkpoint.json` every
//! `steps.checkpoint_every` steps.
//!
//! Results do not depend on the number of threads: Gauss points are
//! independent, and the assembly sums in element order. With the feature
//! `mpi` and [`CoupleOptions`]`::mpi`, the RVE Gauss points are split over
//! MPI ranks instead (`super::mpi`), with the same results.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use crate::fem::material::MaterialPoint;
use crate::fem::output::{write_pvd, write_vtu};
use crate::fem::problem::Problem;
use crate::fem::quadrature::element_rule;
use crate::fem::solver::{Model, Summary};
use crate::fem::FemError;
use crate::io::progress::Progress;

use super::checkpoint::{self, Checkpoint};
use super::factory::MaterialLibrary;
use super::output::{
    convergence_header, convergence_row, stress_strain_row, Table, STRESS_STRAIN_HEADER,
};
use super::snapshot::{collection_name, snapshot_name, write_rve_particles};
use crate::fem::output::{load_displacement_header, load_displacement_row};

/// Options of a coupled run that are not part of the physics.
#[derive(Clone, Debug, Default)]
pub struct CoupleOptions {
    /// Continue from this checkpoint (directory or file).
    pub restart: Option<PathBuf>,
    /// Stop (successfully) after this load step (tests of restarts).
    pub stop_after_step: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
    /// Split the RVE Gauss points over these MPI ranks ([`super::mpi`]).
    #[cfg(feature = "mpi")]
    pub mpi: Option<std::sync::Arc<super::mpi::MpiContext>>,
}

/// The Gauss-point offset of every element (element by element, in
/// quadrature order) and the total count.
fn gauss_point_offsets(problem: &Problem, mesh: &crate::fem::Mesh) -> (Vec<usize>, usize) {
    let mut offsets = Vec::with_capacity(mesh.elements.len());
    let mut total = 0;
    for el in &mesh.elements {
        offsets.push(total);
        total += element_rule(el.kind, problem.integration).len();
    }
    (offsets, total)
}

/// Build the model of `problem` with `library`'s material points.
pub fn build_model(problem: &Problem, library: &MaterialLibrary) -> Result<Model, FemError> {
    build_model_with(problem, |m, gp| {
        library.material_point(&problem.material[m], m, gp)
    })
}

/// Build the model of `problem` with the material points of `make(m, gp)`
/// (m: index of the `[[material]]`, gp: global Gauss point, element by
/// element in quadrature order; called in increasing gp).
pub fn build_model_with(
    problem: &Problem,
    mut make: impl FnMut(usize, usize) -> Result<Box<dyn MaterialPoint>, FemError>,
) -> Result<Model, FemError> {
    let mesh = problem.read_mesh()?;
    let owner = problem.element_materials(&mesh)?;
    let loads = problem.load_case(&mesh, &owner)?;
    let (offsets, _) = gauss_point_offsets(problem, &mesh);
    let mut model = Model::new(mesh, loads, problem.integration, |e, g| {
        make(owner[e], offsets[e] + g)
    })?;
    model.gauss_point_prepass = true;
    Ok(model)
}

fn write_series(dir: &Path, name: &str, series: &[(f64, String)]) -> Result<(), FemError> {
    write_pvd(&dir.join(name), series)
}

/// Run `problem_file` writing into `out_dir` (created if needed).
pub fn run_coupled(
    problem_file: &Path,
    out_dir: &Path,
    options: &CoupleOptions,
) -> Result<Summary, FemError> {
    let problem = Problem::load(problem_file)?;
    let problem_text = std::fs::read_to_string(problem_file)
        .map_err(|e| FemError::BadInput(format!("{}: {e}", problem_file.display())))?;
    let count = problem.steps.count;
    for &g in &problem.output.rve_snapshots {
        let mesh = problem.read_mesh()?;
        let (_, total) = gauss_point_offsets(&problem, &mesh);
        if g >= total {
            return Err(FemError::BadInput(format!(
                "{}: output.rve_snapshots: Gauss point {g} does not exist (the mesh has {total})",
                problem_file.display()
            )));
        }
    }
    let restart = match &options.restart {
        Some(path) => Some(checkpoint::read(path, &problem_text)?),
        None => None,
    };
    let progress = Progress::new(count as u64, "couple", options.quiet);
    progress.set_label("RVE build");
    let library = MaterialLibrary::build(&problem, &problem.output.rve_snapshots)?;
    #[cfg(feature = "mpi")]
    let mut model = match &options.mpi {
        Some(ctx) => super::mpi::build_model(ctx, &problem, &library)?,
        None => build_model(&problem, &library)?,
    };
    #[cfg(not(feature = "mpi"))]
    let mut model = build_model(&problem, &library)?;
    std::fs::create_dir_all(out_dir).map_err(|e| FemError::io(out_dir, e))?;

    let every = problem.output.vtk_every;
    let mut mesh_series: Vec<(f64, String)> = Vec::new();
    let mut rve_series: Vec<(usize, Vec<(f64, String)>)> = library
        .snapshots
        .iter()
        .map(|(g, _)| (*g, Vec::new()))
        .collect();
    let (mut conv_rows, mut ld_rows, mut ss_rows) = (Vec::new(), Vec::new(), Vec::new());
    if let Some(ck) = restart {
        model.restore(&ck.model)?;
        conv_rows = ck.convergence;
        ld_rows = ck.load_displacement;
        ss_rows = ck.stress_strain;
        mesh_series = ck.mesh_series;
        rve_series = ck.rve_series;
        let source = options
            .restart
            .as_deref()
            .map(checkpoint::file_of)
            .and_then(|f| f.parent().and_then(Path::parent).map(Path::to_path_buf));
        copy_earlier_files(source.as_deref(), out_dir, &mesh_series, &rve_series)?;
        // the collections of the steps so far (complete even when the
        // checkpoint was the last step's and no step remains to run)
        if !mesh_series.is_empty() {
            write_series(out_dir, "mesh.pvd", &mesh_series)?;
        }
        for (g, series) in rve_series.iter().filter(|(_, s)| !s.is_empty()) {
            write_series(out_dir, &collection_name(*g), series)?;
        }
    }
    let conv = RefCell::new(Table::create(
        &out_dir.join("convergence.csv"),
        &convergence_header(),
        conv_rows,
    )?);
    let mut ld = Table::create(
        &out_dir.join("load_displacement.csv"),
        &load_displacement_header(&model),
        ld_rows,
    )?;
    let mut ss = Table::create(
        &out_dir.join("stress_strain.csv"),
        STRESS_STRAIN_HEADER,
        ss_rows,
    )?;
    let write_outputs = |model: &Model,
                         step: usize,
                         mesh_series: &mut Vec<(f64, String)>,
                         rve_series: &mut Vec<(usize, Vec<(f64, String)>)>|
     -> Result<(), FemError> {
        if every == 0 || !(step.is_multiple_of(every) || step == count) {
            return Ok(());
        }
        let name = format!("mesh_{step:04}.vtu");
        write_vtu(&out_dir.join(&name), model)?;
        mesh_series.push((model.time, name));
        write_series(out_dir, "mesh.pvd", mesh_series)?;
        for ((g, slot), (_, series)) in library.snapshots.iter().zip(rve_series.iter_mut()) {
            let rve = slot.lock().ok().and_then(|s| s.clone());
            if let Some(rve) = rve {
                let name = snapshot_name(*g, step);
                write_rve_particles(&out_dir.join(&name), rve.system())?;
                series.push((model.time, name));
                write_series(out_dir, &collection_name(*g), series)?;
            }
        }
        Ok(())
    };
    let checkpoint_dir = out_dir.join("checkpoint");
    // The checkpoint of `model` after `step` load steps: the FEM and RVE
    // state and every table and series written so far (rows of
    // load_displacement.csv and stress_strain.csv passed in, because the
    // step callback holds those tables mutably).
    let save_checkpoint = |model: &Model,
                           step: usize,
                           load_displacement: &[String],
                           stress_strain: &[String],
                           mesh_series: &[(f64, String)],
                           rve_series: &[(usize, Vec<(f64, String)>)]|
     -> Result<(), FemError> {
        checkpoint::write(
            &checkpoint_dir,
            &Checkpoint {
                step,
                problem: problem_text.clone(),
                model: model.checkpoint(),
                convergence: conv.borrow().rows.clone(),
                load_displacement: load_displacement.to_vec(),
                stress_strain: stress_strain.to_vec(),
                mesh_series: mesh_series.to_vec(),
                rve_series: rve_series.to_vec(),
            },
        )
    };
    let restarted_elsewhere = options
        .restart
        .as_deref()
        .is_some_and(|p| checkpoint::file_of(p) != checkpoint_dir.join(checkpoint::FILE_NAME));
    if restarted_elsewhere {
        // the restored state is this run's first checkpoint: the directory
        // is restartable from the start (and complete when the checkpoint
        // was the last step's and nothing remains to run)
        save_checkpoint(
            &model,
            model.steps_done,
            &ld.rows,
            &ss.rows,
            &mesh_series,
            &rve_series,
        )?;
    }
    if model.steps_done == 0 {
        ss.push(stress_strain_row(0, &model))?;
        write_outputs(&model, 0, &mut mesh_series, &mut rve_series)?;
    }
    ensure_room_for_the_run(&problem, &model, out_dir, &problem_text)?;
    progress.set_label("couple");
    progress.set_position(model.steps_done as u64);
    let mut settings = problem.steps.settings();
    settings.stop_after_step = options.stop_after_step;
    let checkpoint_every = problem.steps.checkpoint_every;
    let clock = library.clock.clone();
    clock.store(0, Ordering::Relaxed);
    let mut cuts_in_step = (0usize, 0usize);
    let mut row_error: Option<FemError> = None;
    let result = model.run(
        &settings,
        &mut |m, rec| {
            ld.push(load_displacement_row(rec.step, m))?;
            ss.push(stress_strain_row(rec.step, m))?;
            write_outputs(m, rec.step, &mut mesh_series, &mut rve_series)?;
            let stopping = options.stop_after_step == Some(rec.step);
            if stopping
                || (checkpoint_every > 0
                    && (rec.step.is_multiple_of(checkpoint_every) || rec.step == count))
            {
                save_checkpoint(m, rec.step, &ld.rows, &ss.rows, &mesh_series, &rve_series)?;
            }
            progress.inc(1);
            progress.set_label(&format!("{} it", rec.iterations));
            Ok(())
        },
        &mut |r| {
            if cuts_in_step.0 != r.step {
                cuts_in_step = (r.step, 0);
            }
            let seconds = clock.swap(0, Ordering::Relaxed) as f64 * 1e-9;
            if let Err(e) = conv
                .borrow_mut()
                .push(convergence_row(r, cuts_in_step.1, seconds))
            {
                row_error.get_or_insert(e);
            }
            if r.status != "iterating" && r.status != "converged" {
                cuts_in_step.1 += 1;
            }
        },
    );
    progress.finish();
    if let Some(e) = row_error {
        return Err(e);
    }
    result
}

/// After a restart into another directory, copy the VTK files of the steps
/// before the checkpoint (meshes, their Gauss-point files, RVE snapshots)
/// from the directory that holds it (when present).
fn copy_earlier_files(
    source: Option<&Path>,
    out_dir: &Path,
    mesh_series: &[(f64, String)],
    rve_series: &[(usize, Vec<(f64, String)>)],
) -> Result<(), FemError> {
    let Some(source) = source else {
        return Ok(());
    };
    if source == out_dir {
        return Ok(());
    }
    let mesh_files = mesh_series
        .iter()
        .flat_map(|(_, n)| [n.clone(), crate::fem::output::gauss_points_file(n)]);
    let rve_files = rve_series
        .iter()
        .flat_map(|(_, s)| s.iter())
        .map(|(_, n)| n.clone());
    for name in mesh_files.chain(rve_files) {
        let name = &name;
        let from = source.join(name);
        if from.exists() {
            std::fs::copy(&from, out_dir.join(name)).map_err(|e| FemError::io(&from, e))?;
        }
    }
    Ok(())
}

/// Start-up check of the free space, before the first load step: the
/// run needs two checkpoints (measured: the encoded checkpoint of the
/// current state), one output step's files per remaining output step
/// (measured: the files of the last written output step), and at most
/// `(max_iterations + 1) × (cuts + 1)` convergence rows plus two table rows
/// per load step (counted at 400 bytes a row), and its plots. Refused
/// with exit code 2 naming the directory, the bytes needed and free.
fn ensure_room_for_the_run(
    problem: &Problem,
    model: &Model,
    out_dir: &Path,
    problem_text: &str,
) -> Result<(), FemError> {
    use crate::io::output_dir::{bytes_of_files, ensure_free_space, RunSizeEstimate};
    let steps = &problem.steps;
    let remaining = steps.count.saturating_sub(model.steps_done) as u64;
    let every = problem.output.vtk_every as u64;
    let checkpoint = if steps.checkpoint_every > 0 {
        let ck = Checkpoint {
            step: model.steps_done,
            problem: problem_text.to_owned(),
            model: model.checkpoint(),
            convergence: Vec::new(),
            load_displacement: Vec::new(),
            stress_strain: Vec::new(),
            mesh_series: Vec::new(),
            rve_series: Vec::new(),
        };
        checkpoint::encode(&ck)?.len() as u64
    } else {
        0
    };
    let written = bytes_of_files(out_dir, &["mesh_", "rve_", "gauss_points_"]);
    let output_steps_written = (model.steps_done as u64 / every.max(1)) + 1;
    let rows_per_step = ((steps.max_iterations + 1) * (steps.cuts + 1) + 2) as u64;
    let estimate = RunSizeEstimate {
        checkpoint,
        outputs: remaining.checked_div(every).map_or(0, |n| n + 1),
        per_output: written / output_steps_written,
        rows: remaining * rows_per_step,
        per_row: 400,
        final_files: crate::io::output_dir::FINAL_FIXED_BYTES,
    };
    ensure_free_space(out_dir, &estimate).map_err(|e| FemError::BadInput(e.to_string()))
}
