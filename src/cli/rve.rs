//! `fexdem rve CONFIG.toml --out DIR [--threads N] [--quiet]`

use crate::config::load_rve_config;
use crate::dem::scenario::Scenario;
use crate::dem::snapshot::StressOverrides;
use crate::dem::system::DemSystem;
use crate::error::Result;
use crate::io::csv::{CsvWriter, Field};
use crate::io::run_output::{
    particles_csv, wall_columns, wall_values, write_contact_rows, write_file, SavedState,
    CONTACT_HISTORY_HEADER,
};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RveArgs {
    /// RVE config (TOML), see README "RVE config".
    pub config: PathBuf,
    /// Output directory (written as DIR.partial, renamed when done).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar and no summary.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &RveArgs) -> Result<()> {
    let mut spec = load_rve_config(&args.config)?;
    let out = crate::io::output_dir::start(&args.out)?;
    let file = |name: &str| out.path().join(name);
    if !args.quiet {
        eprintln!(
            "fexdem rve: {} particles, {} walls, scenario {}, dt = {:.3e} s (Rayleigh step of the smallest particle {:.3e} s)",
            spec.system.particles.len(),
            spec.system.walls.len(),
            spec.scenario.name(),
            spec.system.dt,
            spec.rayleigh_step
        );
    }
    let mut header: Vec<String> = ["step", "time"].map(String::from).to_vec();
    header.extend(crate::stress::history_columns());
    header.extend(
        [
            "kinetic_energy",
            "unbalanced_force_ratio",
            "coordination",
            "void_ratio",
        ]
        .map(String::from),
    );
    header.extend(wall_columns(spec.system.walls.len()));
    header.extend(crate::dem::energy::ENERGY_COLUMNS.map(String::from));
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let frames = spec.scenario.step_estimate(&spec.system) / spec.output_every.max(1) + 1;
    crate::io::output_dir::ensure_free_space(
        out.path(),
        &crate::io::output_dir::rve_run_estimate(
            spec.system.particles.len() as u64,
            frames,
            header.len() as u64,
            spec.vtk,
            spec.contact_history,
        ),
    )?;
    let mut history = CsvWriter::create(&file("history.csv"), &header)?;
    let mut contacts = if spec.contact_history {
        Some(CsvWriter::create(
            &file("contact_history.csv"),
            &CONTACT_HISTORY_HEADER,
        )?)
    } else {
        None
    };
    let mut vtk = if spec.vtk {
        Some(crate::io::run_vtk::RunVtk::create(&file("vtk"))?)
    } else {
        None
    };
    let bar = super::progress_bar(spec.scenario.step_estimate(&spec.system), args.quiet);
    let stress = spec.stress;
    let strain_path = matches!(spec.scenario, Scenario::StrainPath(_));
    let mut observe = |system: &DemSystem| -> Result<()> {
        let overrides = rve_overrides(system, &stress, strain_path);
        let report = crate::stress::evaluate(&system.stress_input(&overrides));
        let mut row = crate::stress::history_values(&report);
        row.extend([
            report.kinetic_energy.total,
            report.unbalanced_force_ratio.unwrap_or(f64::NAN),
            report.coordination.unwrap_or(f64::NAN),
            report.void_ratio.unwrap_or(f64::NAN),
        ]);
        row.extend(wall_values(system));
        row.extend(system.energy.history_values());
        let mut fields = vec![Field::Int(system.step as i64), Field::F64(system.time)];
        fields.extend(row.into_iter().map(Field::F64));
        history.write_fields(&fields)?;
        if let Some(c) = contacts.as_mut() {
            write_contact_rows(system, c)?;
        }
        if let Some(v) = vtk.as_mut() {
            v.write_frame(system)?;
        }
        bar.set_position(system.step);
        Ok(())
    };
    let scenario = spec.scenario.clone();
    let every = spec.output_every;
    let outcome = super::with_threads(args.threads, || {
        scenario.run(&mut spec.system, every, &mut observe)
    })??;
    bar.finish_and_clear();
    drop((history, contacts));
    crate::io::rve_plots::plot_rve_history(&file("history.csv"), &file("plots"))?;
    let system = &spec.system;
    write_file(&file("particles.csv"), &particles_csv(system))?;
    let input = system.stress_input(&rve_overrides(system, &spec.stress, strain_path));
    let report = crate::stress::evaluate(&input);
    write_file(&file("stress.json"), &to_json(&report)?)?;
    write_file(
        &file("state.json"),
        &to_json(&SavedState::of(system, input))?,
    )?;
    let dir = out.finish()?;
    if !args.quiet {
        eprintln!(
            "fexdem rve: {} after {} steps (t = {:.4e} s); results in {}",
            outcome.reason,
            outcome.steps,
            system.time,
            dir.display()
        );
    }
    Ok(())
}

/// V and x0 of the stress report: for a walled strain-path cell the
/// parallelepiped of its affine walls (`[stress]` keys still win); the
/// periodic cell's det h and centre come with `stress_input` itself.
fn rve_overrides(
    system: &DemSystem,
    given: &StressOverrides,
    strain_path: bool,
) -> StressOverrides {
    match crate::rve::cell::parallelepiped_of(system) {
        Some((volume, centre)) if strain_path => StressOverrides {
            volume: given.volume.or(Some(volume)),
            origin: given.origin.or(Some(centre)),
        },
        _ => *given,
    }
}

/// Pretty JSON of a report or state.
pub fn to_json<T: serde::Serialize>(value: &T) -> Result<String> {
    serde_json::to_string_pretty(value)
        .map_err(|e| crate::error::FexdemError::Other(format!("cannot serialise to JSON: {e}")))
}
