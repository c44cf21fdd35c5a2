//! One entry point per parser a user feeds, taking raw bytes, for the
//! fuzz targets in `fuzz/` and for the regression tests that replay their
//! corpus (`tests/fuzz_regressions.rs`).
//!
//! The contract checked is the one of DESIGN.md for bad input: every input
//! gives either a valid result or a bad-input error (exit code 2) whose
//! message names the file — never a panic, a hang or an allocation that
//! grows with a number read from the file rather than with its size.

use crate::error::FexdemError;
use std::path::Path;

/// What a parser made of an input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The input was valid.
    Accepted,
    /// The input was refused with this bad-input message.
    Refused(String),
}

/// The name given to fuzzed inputs in error messages.
pub const FUZZ_FILE: &str = "fuzz-input";

fn outcome<T, E: std::fmt::Display>(result: Result<T, E>) -> Outcome {
    match result {
        Ok(_) => Outcome::Accepted,
        Err(e) => Outcome::Refused(e.to_string()),
    }
}

/// Text files must be UTF-8 (as `std::fs::read_to_string` demands).
fn text(data: &[u8]) -> Result<&str, String> {
    std::str::from_utf8(data).map_err(|e| format!("{FUZZ_FILE}: not UTF-8 text: {e}"))
}

/// A Gmsh MSH 4.1 mesh (ASCII or binary).
pub fn msh(data: &[u8]) -> Outcome {
    outcome(crate::fem::mesh::parse_msh(data, FUZZ_FILE))
}

/// A particle packing CSV.
pub fn packing_csv(data: &[u8]) -> Outcome {
    match text(data) {
        Ok(t) => outcome(crate::io::packing_csv::parse_packing(t, FUZZ_FILE, 0)),
        Err(e) => Outcome::Refused(e),
    }
}

/// The problem file of `fexdem couple`.
pub fn problem_toml(data: &[u8]) -> Outcome {
    match text(data) {
        Ok(t) => outcome(crate::fem::problem::Problem::from_toml(
            t,
            Path::new(FUZZ_FILE),
        )),
        Err(e) => Outcome::Refused(e),
    }
}

/// An RVE config (validated into a ready system; a packing file it names
/// is looked up in the crate's `rve/` directory, so the shipped configs of
/// the corpus find their packings).
pub fn rve_toml(data: &[u8]) -> Outcome {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve");
    match text(data) {
        Ok(t) => outcome(crate::config::build::parse_rve_config(t, FUZZ_FILE, &base)),
        Err(e) => Outcome::Refused(e),
    }
}

/// A `state.json`, then every stress formula on the state it holds (what
/// `fexdem stress` does).
pub fn state_json(data: &[u8]) -> Outcome {
    let parsed = text(data)
        .map_err(FexdemError::BadInput)
        .and_then(|t| crate::io::run_output::SavedState::parse(t, FUZZ_FILE));
    match parsed {
        // as `fexdem stress` reports it: the file, then what is wrong
        Ok(state) => outcome(
            crate::stress::report::evaluate_checked(&state.stress_input)
                .map_err(|e| format!("{FUZZ_FILE}: {e}")),
        ),
        Err(e) => Outcome::Refused(e.to_string()),
    }
}
