//! Integrity check of an `fexdem rve` output directory, for `fexdem stress
//! DIR`: is every file of the run there, complete and consistent?
//!
//! * `DIR/state.json` parses as a saved state (it is written last, so its
//!   absence means the run did not finish);
//! * `DIR/stress.json` parses and its `step` and `time` equal state.json's;
//! * `DIR/history.csv` has a `step,time,…` header, every row has as many
//!   numeric fields as the header, the file ends with a complete line, the
//!   steps increase and the last one is not past state.json's;
//! * every `DIR/vtk/*.pvd` is a complete collection, and every file it names
//!   exists and passes [`check_appended_file`] (appended block lengths
//!   match the header, file not cut);
//! * a `DIR.partial-<pid>` next to `DIR` (or `DIR` itself being one) is an
//!   interrupted run: [`crate::io::atomic`] builds a run there and renames
//!   it to `DIR` only once it has finished.
//!
//! Every failure is a [`FexdemError::BadInput`] (exit code 2) naming the
//! file and what is wrong.

use crate::error::{FexdemError, Result};
use crate::io::run_output::SavedState;
use crate::io::vtk::check::{check_appended_file, read_pvd};
use std::path::{Path, PathBuf};

/// What a checked run directory holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RunCheck {
    /// The saved state (`state.json`).
    pub step: u64,
    /// Simulation time of the saved state (s).
    pub time: f64,
    /// Data rows of `history.csv`.
    pub history_rows: usize,
    /// `.pvd` collections checked in `vtk/`.
    pub collections: usize,
    /// Dataset files checked (all listed by the collections).
    pub vtk_files: usize,
    /// `DIR.partial-*` siblings: interrupted runs into the same `DIR`.
    pub interrupted: Vec<PathBuf>,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> FexdemError {
    FexdemError::BadInput(format!("{}: {what}", path.display()))
}

/// The `NAME.partial-*` directories next to `dir` (sorted).
pub fn interrupted_runs(dir: &Path) -> Vec<PathBuf> {
    let Some(name) = dir.file_name().and_then(|n| n.to_str()) else {
        return Vec::new();
    };
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let prefix = format!("{name}.partial-");
    let mut found: Vec<PathBuf> = std::fs::read_dir(parent)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| parent.join(e.file_name()))
        .collect();
    found.sort();
    found
}

/// Check the run directory `dir` (module doc).
pub fn check_run_directory(dir: &Path) -> Result<RunCheck> {
    let interrupted = interrupted_runs(dir);
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned());
    if name.as_deref().is_some_and(|n| n.contains(".partial-")) {
        return Err(bad(
            dir,
            "an interrupted run (a run is written to DIR.partial-<pid> and renamed to DIR only when it has finished); run it again",
        ));
    }
    if !dir.is_dir() {
        return Err(match interrupted.first() {
            Some(p) => bad(
                dir,
                format!(
                    "no such run directory; {} is an interrupted run into it (it did not finish)",
                    p.display()
                ),
            ),
            None => bad(dir, "no such run directory"),
        });
    }
    let state_path = dir.join("state.json");
    if !state_path.is_file() && dir.join("mesh.pvd").is_file() {
        return Err(bad(
            dir,
            "a `fexdem couple` directory (mesh.pvd, no state.json); `fexdem stress` reads the directory or state.json of an `fexdem rve` run",
        ));
    }
    if !state_path.is_file() {
        return Err(bad(
            &state_path,
            "missing (a finished `fexdem rve` run writes it last): not a complete run directory",
        ));
    }
    let state = SavedState::read(&state_path)?;
    check_stress_json(&dir.join("stress.json"), &state)?;
    let history_rows = check_history(&dir.join("history.csv"), state.step)?;
    let (collections, vtk_files) = check_vtk_dir(&dir.join("vtk"))?;
    Ok(RunCheck {
        step: state.step,
        time: state.time,
        history_rows,
        collections,
        vtk_files,
        interrupted,
    })
}

/// `stress.json` parses and describes the same state as `state.json`.
fn check_stress_json(path: &Path, state: &SavedState) -> Result<()> {
    let text = crate::io::read_capped(path, crate::io::json::MAX_JSON_BYTES)
        .map_err(|e| FexdemError::BadInput(e.to_string()))?;
    let json: serde_json::Value = serde_json::from_slice(&text).map_err(|e| {
        bad(
            path,
            format!("not valid JSON ({e}): truncated or corrupted"),
        )
    })?;
    let step = json["step"].as_u64();
    if step != Some(state.step) {
        return Err(bad(
            path,
            format!(
                "`step` is {}, but state.json is at step {}: the files are of different runs or states",
                json["step"], state.step
            ),
        ));
    }
    let time = json["time"].as_f64();
    if time != Some(state.time) {
        return Err(bad(
            path,
            format!(
                "`time` is {}, but state.json is at t = {} s",
                json["time"], state.time
            ),
        ));
    }
    Ok(())
}

/// `history.csv`: header, complete numeric rows, increasing steps not past
/// `last_step`. Returns the number of rows.
fn check_history(path: &Path, last_step: u64) -> Result<usize> {
    let bytes = crate::io::read_capped(path, crate::io::csv::MAX_TABLE_BYTES)
        .map_err(|e| FexdemError::BadInput(e.to_string()))?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| bad(path, format!("not UTF-8 text ({e}): corrupted")))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    if header.len() < 2 || header[0] != "step" || header[1] != "time" {
        return Err(bad(
            path,
            "line 1: expected a header starting with `step,time`",
        ));
    }
    if !text.ends_with('\n') {
        return Err(bad(path, "the last line has no line end: file truncated"));
    }
    let mut previous: Option<u64> = None;
    let mut rows = 0;
    for (k, line) in lines.enumerate() {
        let number = k + 2;
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != header.len() {
            return Err(bad(
                path,
                format!(
                    "line {number} has {} fields; the header has {}: truncated or corrupted row",
                    fields.len(),
                    header.len()
                ),
            ));
        }
        if let Some((c, field)) = fields
            .iter()
            .enumerate()
            .find(|(_, f)| f.parse::<f64>().is_err())
        {
            return Err(bad(
                path,
                format!(
                    "line {number}, column `{}`: \"{field}\" is not a number",
                    header[c]
                ),
            ));
        }
        let step: u64 = fields[0].parse().map_err(|_| {
            bad(
                path,
                format!(
                    "line {number}: step \"{}\" is not a whole number",
                    fields[0]
                ),
            )
        })?;
        if previous.is_some_and(|p| step <= p) || step > last_step {
            return Err(bad(
                path,
                format!(
                    "line {number}: step {step} after step {}, state.json at step {last_step}: steps must increase and not pass the saved state",
                    previous.map_or("none".to_owned(), |p| p.to_string())
                ),
            ));
        }
        previous = Some(step);
        rows += 1;
    }
    Ok(rows)
}

/// Every `.pvd` in `vtk_dir` and every file it lists. Returns (collections,
/// files); a run without VTK output has no `vtk_dir`: (0, 0).
fn check_vtk_dir(vtk_dir: &Path) -> Result<(usize, usize)> {
    if !vtk_dir.is_dir() {
        return Ok((0, 0));
    }
    let mut collections: Vec<PathBuf> = std::fs::read_dir(vtk_dir)
        .map_err(|e| bad(vtk_dir, format!("cannot read: {e}")))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "pvd"))
        .collect();
    collections.sort();
    let mut files = 0;
    for pvd in &collections {
        let steps = read_pvd(pvd).map_err(FexdemError::BadInput)?;
        for (time, file) in &steps {
            let path = vtk_dir.join(file);
            if !path.is_file() {
                return Err(bad(
                    pvd,
                    format!("lists {file} (t = {time} s), which does not exist"),
                ));
            }
            check_appended_file(&path).map_err(FexdemError::BadInput)?;
            files += 1;
        }
    }
    Ok((collections.len(), files))
}
