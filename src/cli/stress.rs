//! `fexdem stress STATE.json [--region xmin,ymin,zmin,xmax,ymax,zmax] [--json]`
//!
//! Every formula on a saved state; with `--region`, on the particles whose
//! centroids lie in the box, the contacts cut by its faces counting as
//! external contacts (a sub-volume of a specimen as an RVE of its own).

use crate::error::{FexdemError, Result};
use crate::io::run_output::SavedState;
use crate::stress::{evaluate_checked, format_table, restrict_to_region};
use clap::Args;
use nalgebra::Vector3;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct StressArgs {
    /// A `state.json` written by `fexdem rve`.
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

pub fn run(args: &StressArgs) -> Result<()> {
    let state = SavedState::read(&args.state)?;
    let mut input = state.stress_input;
    if let Some(text) = &args.region {
        let (min, max) = parse_region(text)?;
        input = restrict_to_region(&input, min, max)
            .map_err(|e| FexdemError::BadInput(format!("--region {text}: {e}")))?;
    }
    let report = evaluate_checked(&input)
        .map_err(|e| FexdemError::BadInput(format!("{}: {e}", args.state.display())))?;
    if args.json {
        println!("{}", super::rve::to_json(&report)?);
    } else {
        print!("{}", format_table(&report));
    }
    Ok(())
}
