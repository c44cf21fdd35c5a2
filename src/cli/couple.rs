//! `fexdem couple [PROBLEM.toml] [--out DIR] [--threads N]`
//!
//! The finite-element boundary-value problem of a problem file (DESIGN.md
//! "Problem file of fexdem couple"): Gmsh mesh, boundary conditions, load
//! steps, a material per volume group. Classical materials (elastic,
//! Drucker–Prager) run now; DEM RVE materials at the Gauss points are the
//! FE² coupling still being built. Without a problem file the embedded
//! default runs: a drained triaxial compression of a 2×2×4 hex8 soil column.

use crate::error::{FexdemError, Result};
use crate::fem::{run_problem, FemError, RunOptions};
use crate::io::atomic::prepare_output_dir;
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct CoupleArgs {
    /// Problem file (TOML); without it the embedded default runs.
    pub problem: Option<PathBuf>,
    /// Output directory (written as DIR.partial-<pid>, renamed when done).
    #[arg(long, default_value = "out/couple")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No per-step report.
    #[arg(long)]
    pub quiet: bool,
}

/// The embedded default problem and its mesh (`meshes/column_triaxial.toml`).
const DEFAULT_PROBLEM: &str = include_str!("../../meshes/column_triaxial.toml");
const DEFAULT_MESH: &str = include_str!("../../meshes/column.msh");

fn fem_error(error: FemError) -> FexdemError {
    match error.exit_code() {
        2 => FexdemError::BadInput(error.to_string()),
        3 => FexdemError::Simulation(error.to_string()),
        _ => FexdemError::Other(error.to_string()),
    }
}

pub fn run(args: &CoupleArgs) -> Result<()> {
    let out = prepare_output_dir(&args.out)?;
    let problem = match &args.problem {
        Some(file) => file.clone(),
        None => write_default_problem(out.path())?,
    };
    if !args.quiet {
        eprintln!("fexdem couple: {}", problem.display());
    }
    let options = RunOptions {
        write_vtk: true,
        verbose: !args.quiet,
    };
    let summary =
        super::with_threads(args.threads, || run_problem(&problem, out.path(), &options))?
            .map_err(fem_error)?;
    plot_load_displacement(out.path())?;
    if args.problem.is_none() {
        for file in ["problem.toml", "column.msh"] {
            let _ = std::fs::remove_file(out.path().join(file));
        }
    }
    let dir = out.finish()?;
    if !args.quiet {
        eprintln!(
            "fexdem couple: {} dofs, {} elements, {} load steps, {} Newton iterations, {} cuts; results in {}",
            summary.dofs,
            summary.elements,
            summary.steps.len(),
            summary.total_iterations,
            summary.total_cuts,
            dir.display()
        );
    }
    Ok(())
}

/// Write the embedded default problem and mesh next to the outputs.
fn write_default_problem(dir: &Path) -> Result<PathBuf> {
    let problem = dir.join("problem.toml");
    for (file, text) in [
        (&problem, DEFAULT_PROBLEM),
        (&dir.join("column.msh"), DEFAULT_MESH),
    ] {
        std::fs::write(file, text).map_err(|e| FexdemError::io(file, "cannot write", e))?;
    }
    Ok(problem)
}

/// `plots/load_displacement.png`: the axial (z) force of every boundary
/// group against its mean z displacement, from `load_displacement.csv`.
fn plot_load_displacement(dir: &Path) -> Result<()> {
    let table = crate::io::csv::read_table(&dir.join("load_displacement.csv"))?;
    let groups: Vec<String> = table
        .columns
        .iter()
        .filter_map(|c| c.strip_suffix("_uz").map(String::from))
        .collect();
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for g in &groups {
        if let (Some(u), Some(f)) = (
            table.column(&format!("{g}_uz")),
            table.column(&format!("{g}_fz")),
        ) {
            let mut points = vec![(0.0, 0.0)];
            points.extend(u.into_iter().zip(f));
            curves.push((g.clone(), points));
        }
    }
    let series: Vec<(&str, &[(f64, f64)])> = curves
        .iter()
        .map(|(n, p)| (n.as_str(), p.as_slice()))
        .collect();
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| FexdemError::io(&plots, "cannot create", e))?;
    crate::io::plot::line_plot(
        &plots.join("load_displacement.png"),
        "Load-displacement of the boundary groups",
        "mean displacement u_z (m)",
        "reaction force F_z (N)",
        &series,
        false,
    )?;
    Ok(())
}
