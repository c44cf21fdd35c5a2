//! Subcommands, one file each.

pub mod bench;
pub mod couple;
pub mod rve;
pub mod stress;

use crate::error::{FexdemError, Result};
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "fexdem",
    version,
    about = "Multiscale FEM x DEM driver: DEM RVEs with Bagi / modified Nicot stress"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run one DEM RVE (deposition, compression, impact, ...) and report its stress.
    Rve(rve::RveArgs),
    /// Solve a finite-element boundary-value problem (embedded default without a file).
    Couple(couple::CoupleArgs),
    /// All stress formulas of a saved state.json (optionally of a sub-region).
    Stress(stress::StressArgs),
    /// Time the DEM engine on a settled dense packing (particle-steps/s/core).
    Bench(bench::BenchArgs),
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Rve(args) => rve::run(&args),
        Command::Couple(args) => couple::run(&args),
        Command::Stress(args) => stress::run(&args),
        Command::Bench(args) => bench::run(&args),
    }
}

/// Run `work` on a rayon pool of `threads` threads (all cores when None).
pub fn with_threads<T: Send>(threads: Option<usize>, work: impl FnOnce() -> T + Send) -> Result<T> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(FexdemError::BadInput("--threads must be at least 1".into()));
        }
        builder = builder.num_threads(n);
    }
    let pool = builder
        .build()
        .map_err(|e| FexdemError::Other(format!("cannot start the thread pool: {e}")))?;
    Ok(pool.install(work))
}

/// A progress bar with ETA on stderr, hidden when quiet or not a terminal.
pub fn progress_bar(total: u64, quiet: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} steps (ETA {eta}) {msg}",
    ) {
        bar.set_style(style);
    }
    bar
}
