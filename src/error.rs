//! Error kinds of fexdem and their exit codes (DESIGN.md "Command line").

use thiserror::Error;

/// Everything that can stop a fexdem command.
#[derive(Debug, Error)]
pub enum FexdemError {
    /// A config, mesh, CSV or state file is malformed or inconsistent.
    /// The message names the file, the key or line, and what was expected.
    #[error("bad input: {0}")]
    BadInput(String),
    /// The simulation itself failed (blow-up, overlap, non-convergence).
    /// The message names the particle / element, the step and the cause.
    #[error("simulation failure: {0}")]
    Simulation(String),
    /// Anything else (I/O while writing results, ...).
    #[error("{0}")]
    Other(String),
}

impl FexdemError {
    /// Process exit code: 2 bad input, 3 simulation failure, 1 other.
    pub fn exit_code(&self) -> i32 {
        match self {
            FexdemError::BadInput(_) => 2,
            FexdemError::Simulation(_) => 3,
            FexdemError::Other(_) => 1,
        }
    }

    /// An I/O error on `path`, with what was being done.
    pub fn io(path: &std::path::Path, what: &str, err: std::io::Error) -> Self {
        FexdemError::Other(format!("{}: {what}: {err}", path.display()))
    }
}

pub type Result<T> = std::result::Result<T, FexdemError>;
