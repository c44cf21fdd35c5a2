//! `fexdem stress STATE.json|DIR [--region xmin,ymin,zmin,xmax,ymax,zmax] [--json]`
//!
//! Every formula on a saved state; with `--region`, on the particles whose
//! centroids lie in the box, the contacts cut by its faces counting as
//! external contacts (a sub-volume of a specimen as an RVE of its own).
//!
//! Given a run directory `DIR` (or a `DIR` that does not exist but has an
//! interrupted `DIR.partial-*` next to it), the run's files are checked
//! first ([`check_run_directory`]: stress.json, history.csv, vtk/) and a
//! corrupted or truncated one is a bad-input error (exit 2) naming the file;
//! then `DIR/state.json` is evaluated.

use crate::error::{FexdemError, Result};
use crate::io::run_check::{check_run_directory, interrupted_runs};
use crate::io::run_output::SavedState;
use crate::stress::{evaluate_checked, format_table, restrict_to_region};
use clap::Args;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct StressArgs {
    /// A `state.json` written by `fexdem rve`, or a run directory (its
    /// files are checked, then its state.json is evaluated).
    pub state: PathBuf,
    /// Sub-region box: xmin,ymin,zmin,xmax,ymax,zmax (m).
    #[arg(long)]
    pub region: Option<String>,
    /// Print the report as JSON (the layout of stress.json).
    #[arg(long)]
    pub json: bool,
}

/// Parse `xmin,ymin,zmin,xmax,ymax,zmax`.
fn parse_region(text: &str) -> Result<(Vector3<f64>, Vector3<f64>)> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| {
            FexdemError::BadInput(format!(
                "--region {text}: expected six numbers xmin,ymin,zmin,xmax,ymax,zmax"
            ))
        })?;
    if values.len() != 6 {
        return Err(FexdemError::BadInput(format!(
            "--region {text}: expected six numbers xmin,ymin,zmin,xmax,ymax,zmax, got {}",
            values.len()
        )));
    }
    Ok((
        Vector3::new(values[0], values[1], values[2]),
        Vector3::new(values[3], values[4], values[5]),
    ))
}

/// The state file to evaluate: `args.state` itself, or, for a run
/// directory, its `state.json` once the directory has passed the check
/// (interrupted runs next to a good directory are reported on stderr).
fn state_file(path: &Path) -> Result<PathBuf> {
    let is_run_dir = path.is_dir() || (!path.exists() && !interrupted_runs(path).is_empty());
    if !is_run_dir {
        return Ok(path.to_path_buf());
    }
    let check = check_run_directory(path)?;
    for dir in &check.interrupted {
        eprintln!(
            "fexdem stress: warning: {} is an interrupted run (it did not finish); {} is a complete earlier run",
            dir.display(),
            path.display()
        );
    }
    eprintln!(
        "fexdem stress: {} checked: state at step {} (t = {:e} s), {} history rows, {} VTK files in {} collections",
        path.display(),
        check.step,
        check.time,
        check.history_rows,
        check.vtk_files,
        check.collections
    );
    Ok(path.join("state.json"))
}

pub fn run(args: &StressArgs) -> Result<()> {
    let file = state_file(&args.state)?;
    let state = SavedState::read(&file)?;
    let mut input = state.stress_input;
    if let Some(text) = &args.region {
        let (min, max) = parse_region(text)?;
        input = restrict_to_region(&input, min, max)
            .map_err(|e| FexdemError::BadInput(format!("--region {text}: {e}")))?;
    }
    let report = evaluate_checked(&input)
        .map_err(|e| FexdemError::BadInput(format!("{}: {e}", file.display())))?;
    if args.json {
        println!("{}", super::rve::to_json(&report)?);
    } else {
        print!("{}", format_table(&report));
    }
    Ok(())
}
