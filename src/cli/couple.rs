//! `fexdem couple [PROBLEM.toml] [--out DIR] [--threads N] [--restart DIR/checkpoint]`
//!
//! The FE² boundary-value problem of a problem file (DESIGN.md "Problem
//! file of fexdem couple"): Gmsh mesh, boundary conditions, load steps, a
//! material per volume group — a classical law or a DEM RVE at every Gauss
//! point ([`crate::coupling`]). Without a problem file the embedded default
//! runs: `meshes/rve_triaxial.toml`, a drained triaxial compression of a
//! small soil column whose Gauss points are sphere RVEs (six affine walls)
//! (`rve/gauss_point.toml`, consolidated once to 100 kPa, then cloned).

use crate::coupling::{run_coupled, CoupleOptions};
use crate::error::{FexdemError, Result};
use crate::fem::FemError;
use crate::io::atomic::{prepare_output_dir, OutputDir};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug, Clone)]
pub struct CoupleArgs {
    /// Problem file (TOML); without it the embedded default runs.
    pub problem: Option<PathBuf>,
    /// Output directory (written as DIR.partial-<pid>, renamed when done).
    #[arg(long, default_value = "out/couple")]
    pub out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue from a checkpoint (DIR/checkpoint of an earlier run of the
    /// same problem); the output equals that of an uninterrupted run.
    #[arg(long)]
    pub restart: Option<PathBuf>,
    /// Stop after this load step (e.g. to try a restart).
    #[arg(long)]
    pub stop_after: Option<usize>,
    /// No progress bar and no summary.
    #[arg(long)]
    pub quiet: bool,
}

/// The embedded default problem, its mesh and its RVE, at their paths
/// relative to the repository root (the problem names the other two
/// relative to itself).
const DEFAULT_INPUTS: [(&str, &str); 3] = [
    (
        "meshes/rve_triaxial.toml",
        include_str!("../../meshes/rve_triaxial.toml"),
    ),
    (
        "meshes/rve_column.msh",
        include_str!("../../meshes/rve_column.msh"),
    ),
    (
        "rve/gauss_point.toml",
        include_str!("../../rve/gauss_point.toml"),
    ),
];
/// Where the embedded inputs are written while the default runs (removed
/// at the end: they are inputs, not results).
const DEFAULT_INPUT_DIR: &str = "default_input";

fn fem_error(error: FemError) -> FexdemError {
    if let FemError::BadInput(message) = error {
        return FexdemError::BadInput(message); // one "bad input:" prefix
    }
    match error.exit_code() {
        2 => FexdemError::BadInput(error.to_string()),
        3 => FexdemError::Simulation(error.to_string()),
        _ => FexdemError::Other(error.to_string()),
    }
}

pub fn run(args: &CoupleArgs) -> Result<()> {
    #[cfg(feature = "mpi")]
    if let Some(session) = crate::coupling::mpi::Session::start()? {
        let context = session.context();
        let part = Part {
            rank: context.rank(),
            ranks: context.size(),
            mpi: true,
            options: CoupleOptions {
                mpi: Some(context),
                ..CoupleOptions::default()
            },
        };
        let args = &CoupleArgs {
            threads: args.threads.or_else(|| session.default_threads()),
            ..args.clone()
        };
        let result = run_part(args, part);
        return session.finish(result);
    }
    run_part(
        args,
        Part {
            rank: 0,
            ranks: 1,
            mpi: false,
            options: CoupleOptions::default(),
        },
    )
}

/// This process's part of the run: the only one, or one MPI rank. Rank 0
/// writes the output directory; the others write their copy of it into a
/// scratch directory that is removed at the end.
struct Part {
    rank: usize,
    ranks: usize,
    /// Started by an MPI launcher (feature `mpi`).
    mpi: bool,
    options: CoupleOptions,
}

fn run_part(args: &CoupleArgs, part: Part) -> Result<()> {
    if part.rank == 0 {
        return run_into(args, part, crate::io::output_dir::start(&args.out)?);
    }
    let scratch = std::env::temp_dir().join(format!(
        "fexdem-couple-rank{}-{}",
        part.rank,
        std::process::id()
    ));
    let out = prepare_output_dir(&scratch)?;
    let path = out.path().to_path_buf();
    let result = run_into(args, part, out);
    let _ = std::fs::remove_dir_all(path);
    result
}

fn run_into(args: &CoupleArgs, part: Part, out: OutputDir) -> Result<()> {
    let root = part.rank == 0;
    let args = &CoupleArgs {
        quiet: args.quiet || !root,
        ..args.clone()
    };
    let problem = match &args.problem {
        Some(file) => file.clone(),
        None => write_default_problem(&out.path().join(DEFAULT_INPUT_DIR))?,
    };
    if !args.quiet {
        let ranks = match (part.mpi, part.ranks) {
            (false, _) => String::new(),
            (true, 1) => " (MPI: 1 rank)".to_owned(),
            (true, n) => format!(" (MPI: {n} ranks)"),
        };
        eprintln!("fexdem couple: {}{ranks}", problem.display());
    }
    let mut options = part.options;
    options.restart = args.restart.clone();
    options.stop_after_step = args.stop_after;
    options.quiet = args.quiet;
    let start = std::time::Instant::now();
    let summary =
        super::with_threads(args.threads, || run_coupled(&problem, out.path(), &options))?
            .map_err(fem_error)?;
    if !root {
        return Ok(());
    }
    crate::coupling::output::write_plots(out.path())?;
    if args.problem.is_none() {
        let _ = std::fs::remove_dir_all(out.path().join(DEFAULT_INPUT_DIR));
    }
    let dir = out.finish()?;
    if !args.quiet {
        eprintln!(
            "fexdem couple: {} dofs, {} elements, {} Gauss points, {} load steps, {} Newton iterations, {} cuts, {:.1} s; results in {}",
            summary.dofs,
            summary.elements,
            summary.gauss_points,
            summary.steps.len(),
            summary.total_iterations,
            summary.total_cuts,
            start.elapsed().as_secs_f64(),
            dir.display()
        );
    }
    Ok(())
}

/// Write the embedded default inputs under `dir`; returns the problem file.
fn write_default_problem(dir: &Path) -> Result<PathBuf> {
    for (name, text) in DEFAULT_INPUTS {
        let file = dir.join(name);
        if let Some(parent) = file.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| FexdemError::io(parent, "cannot create", e))?;
        }
        std::fs::write(&file, text).map_err(|e| FexdemError::io(&file, "cannot write", e))?;
    }
    Ok(dir.join(DEFAULT_INPUTS[0].0))
}
