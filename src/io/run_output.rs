//! The files of an `fexdem rve` run (DESIGN.md "Output files of rve"):
//! `history.csv`, `particles.csv`, `contact_history.csv`, `state.json`.
//!
//! Everything is written into `DIR.partial` and renamed to `DIR` only when
//! the run has finished, so an interrupted or failed run never leaves a
//! directory that looks complete.

use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use crate::stress::input::StressInput;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// An output directory under construction.
pub struct OutputDir {
    pub final_path: PathBuf,
    pub partial_path: PathBuf,
}

impl OutputDir {
    /// Create `DIR.partial` (emptied if left over from an earlier run).
    pub fn create(dir: &Path) -> Result<OutputDir> {
        let name = dir.file_name().ok_or_else(|| {
            FexdemError::BadInput(format!("--out {}: not a directory name", dir.display()))
        })?;
        let mut partial_name = name.to_os_string();
        partial_name.push(".partial");
        let partial_path = dir.with_file_name(partial_name);
        if partial_path.exists() {
            std::fs::remove_dir_all(&partial_path).map_err(|e| {
                FexdemError::io(&partial_path, "cannot remove the old partial output", e)
            })?;
        }
        std::fs::create_dir_all(&partial_path)
            .map_err(|e| FexdemError::io(&partial_path, "cannot create the output directory", e))?;
        Ok(OutputDir {
            final_path: dir.to_path_buf(),
            partial_path,
        })
    }

    /// Path of a file inside the directory under construction.
    pub fn file(&self, name: &str) -> PathBuf {
        self.partial_path.join(name)
    }

    /// Replace `DIR` by the finished directory.
    pub fn finish(self) -> Result<PathBuf> {
        if self.final_path.exists() {
            std::fs::remove_dir_all(&self.final_path).map_err(|e| {
                FexdemError::io(&self.final_path, "cannot replace the old output", e)
            })?;
        }
        std::fs::rename(&self.partial_path, &self.final_path).map_err(|e| {
            FexdemError::io(
                &self.final_path,
                "cannot move the finished output in place",
                e,
            )
        })?;
        Ok(self.final_path)
    }
}

/// A CSV file written row by row.
pub struct CsvWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl CsvWriter {
    pub fn create(path: PathBuf, header: &[String]) -> Result<CsvWriter> {
        let file = File::create(&path).map_err(|e| FexdemError::io(&path, "cannot create", e))?;
        let mut w = CsvWriter {
            path,
            out: BufWriter::new(file),
        };
        w.line(&header.join(","))?;
        Ok(w)
    }

    pub fn line(&mut self, text: &str) -> Result<()> {
        writeln!(self.out, "{text}").map_err(|e| FexdemError::io(&self.path, "cannot write", e))
    }

    pub fn flush(&mut self) -> Result<()> {
        self.out
            .flush()
            .map_err(|e| FexdemError::io(&self.path, "cannot write", e))
    }
}

/// Format a number for CSV: shortest round-trip form; NaN for undefined.
pub fn number(x: f64) -> String {
    if x.is_finite() {
        format!("{x:e}")
    } else {
        "NaN".to_string()
    }
}

/// Columns `wall{K}_fx,wall{K}_fy,wall{K}_fz,wall{K}_pos` for every wall.
pub fn wall_columns(n_walls: usize) -> Vec<String> {
    (0..n_walls)
        .flat_map(|k| ["fx", "fy", "fz", "pos"].map(|c| format!("wall{k}_{c}")))
        .collect()
}

/// Wall forces (on the wall) and positions, in `wall_columns` order.
pub fn wall_values(system: &DemSystem) -> Vec<f64> {
    system
        .walls
        .iter()
        .flat_map(|w| [w.force.x, w.force.y, w.force.z, w.position()])
        .collect()
}

/// `particles.csv`: the state at the force instant, one row per particle.
pub fn particles_csv(system: &DemSystem) -> String {
    let p = &system.particles;
    let mut out = String::from("id,x,y,z,r,a,b,c,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n");
    for i in 0..p.len() {
        let x = p.position[i];
        let s = p.semi_axes[i];
        let q = p.orientation[i];
        let v = system.velocity_now(i);
        let w = system.angular_velocity_now(i);
        let row = [
            x.x,
            x.y,
            x.z,
            p.radius[i],
            s.x,
            s.y,
            s.z,
            q.w,
            q.i,
            q.j,
            q.k,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
        ];
        let _ = write!(out, "{i}");
        for value in row {
            let _ = write!(out, ",{}", number(value));
        }
        out.push('\n');
    }
    out
}

/// Header of `contact_history.csv`.
pub fn contact_history_header() -> Vec<String> {
    "step,time,a,b,overlap,fn,ft,fx,fy,fz,px,py,pz"
        .split(',')
        .map(String::from)
        .collect()
}

/// Rows of `contact_history.csv` for every active contact now.
pub fn contact_history_rows(system: &DemSystem) -> String {
    let p = &system.particles;
    let mut out = String::new();
    let mut row = |b: String,
                   a: usize,
                   r: &crate::dem::contact::PairResult,
                   point: nalgebra::Vector3<f64>| {
        let _ = write!(out, "{},{},{a},{b}", system.step, number(system.time));
        for v in [
            r.overlap,
            r.normal_force,
            r.tangential_force,
            r.force.x,
            r.force.y,
            r.force.z,
            point.x,
            point.y,
            point.z,
        ] {
            let _ = write!(out, ",{}", number(v));
        }
        out.push('\n');
    };
    for (k, r) in system.contacts.result.iter().enumerate() {
        if r.overlap > 0.0 {
            let (a, b) = (
                system.neighbours.pair_i[k] as usize,
                system.neighbours.pair_j[k] as usize,
            );
            let n = (p.position[b] - p.position[a]).normalize();
            row(
                b.to_string(),
                a,
                r,
                p.position[a] + n * (p.radius[a] - 0.5 * r.overlap),
            );
        }
    }
    let n_walls = system.walls.len();
    for (slot, r) in system.wall_results.iter().enumerate() {
        if r.overlap > 0.0 {
            let (i, w) = (slot / n_walls, slot % n_walls);
            let wall = &system.walls[w];
            let point = p.position[i] - wall.normal * wall.signed_distance(&p.position[i]);
            row(format!("wall:{w}"), i, r, point);
        }
    }
    out
}

/// The saved state: input of `fexdem stress`.
#[derive(Serialize, Deserialize)]
pub struct SavedState {
    /// Always `"fexdem-state"`.
    pub format: String,
    pub version: u32,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    /// The stress view of the state (particles, contacts, walls, V, x0, g).
    pub stress_input: StressInput,
}

impl SavedState {
    pub const FORMAT: &'static str = "fexdem-state";

    pub fn of(system: &DemSystem, stress_input: StressInput) -> SavedState {
        SavedState {
            format: Self::FORMAT.to_string(),
            version: 1,
            time: system.time,
            step: system.step,
            dt: system.dt,
            stress_input,
        }
    }

    /// Read a `state.json`; a bad file is a bad-input error naming it.
    pub fn read(path: &Path) -> Result<SavedState> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| FexdemError::BadInput(format!("{}: cannot read: {e}", path.display())))?;
        let state: SavedState = serde_json::from_str(&text).map_err(|e| {
            FexdemError::BadInput(format!(
                "{}: not a valid fexdem state.json: {e}",
                path.display()
            ))
        })?;
        if state.format != Self::FORMAT {
            return Err(FexdemError::BadInput(format!(
                "{}: `format` is \"{}\", expected \"{}\"",
                path.display(),
                state.format,
                Self::FORMAT
            )));
        }
        Ok(state)
    }
}

/// Write a whole file.
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| FexdemError::io(path, "cannot write", e))
}
