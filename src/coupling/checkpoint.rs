//! Checkpoint/restart of a whole coupled problem (DESIGN.md
//! "Checkpoint/restart").
//!
//! `DIR/checkpoint/checkpoint.json` holds, after a converged load step:
//! the model state of [`Model::checkpoint`] (time, steps done,
//! displacements, internal forces and every material point: a DEM RVE
//! point stores its committed RVE as the RVE's own binary checkpoint,
//! base64-encoded), the text of the problem file (a restart with another
//! problem is refused), and the rows of the result tables and the VTK
//! series so far, so that a restarted run writes the same files as an
//! uninterrupted one. It is written atomically (a temporary file, then a
//! rename): an interrupted write leaves the previous checkpoint intact.
//!
//! Floating-point numbers are written by serde_json in shortest
//! round-trip form and parsed back exactly (`float_roundtrip`), so the
//! restored state is bit-identical.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fem::FemError;

/// Identifies the file kind (first key of the JSON object).
pub const FORMAT: &str = "fexdem-couple-checkpoint";
/// Bumped when the layout changes; older files are refused.
pub const VERSION: u32 = 1;
/// File name inside the checkpoint directory.
pub const FILE_NAME: &str = "checkpoint.json";

/// Everything a restart needs.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub version: u32,
    /// Load steps completed when written.
    pub step: usize,
    /// The problem file's text.
    pub problem: String,
    /// [`crate::fem::solver::Model::checkpoint`].
    pub model: serde_json::Value,
    pub convergence: Vec<String>,
    pub load_displacement: Vec<String>,
    pub stress_strain: Vec<String>,
    /// `mesh.pvd` entries: (time, file name).
    pub mesh_series: Vec<(f64, String)>,
    /// `rve_GGGG.pvd` entries per snapshot Gauss point.
    pub rve_series: Vec<(usize, Vec<(f64, String)>)>,
}

/// Write `dir/checkpoint.json` atomically (creating `dir`).
pub fn write(dir: &Path, checkpoint: &Checkpoint) -> Result<(), FemError> {
    std::fs::create_dir_all(dir).map_err(|e| FemError::io(dir, e))?;
    let path = dir.join(FILE_NAME);
    crate::io::atomic::write_atomic(&path, |out| {
        serde_json::to_writer(&mut *out, checkpoint).map_err(std::io::Error::other)
    })
    .map_err(|e| FemError::Other(e.to_string()))
}

/// The checkpoint file of `path` (a checkpoint directory or the file).
pub fn file_of(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join(FILE_NAME)
    } else {
        path.to_path_buf()
    }
}

/// Read and check a checkpoint written for `problem_text`.
pub fn read(path: &Path, problem_text: &str) -> Result<Checkpoint, FemError> {
    let file = file_of(path);
    let bad = |m: String| FemError::BadInput(format!("{}: {m}", file.display()));
    let text = std::fs::read_to_string(&file)
        .map_err(|e| bad(format!("cannot read the checkpoint: {e}")))?;
    let ck: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| bad(format!("not a fexdem couple checkpoint: {e}")))?;
    if ck.format != FORMAT || ck.version != VERSION {
        return Err(bad(format!(
            "expected format '{FORMAT}' version {VERSION}, found '{}' version {}",
            ck.format, ck.version
        )));
    }
    if ck.problem != problem_text {
        return Err(bad(
            "written for a different problem file (its text differs); restart with the problem it was written for".to_owned(),
        ));
    }
    Ok(ck)
}
