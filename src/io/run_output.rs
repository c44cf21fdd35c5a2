//! The files of an `fexdem rve` run (DESIGN.md "Output files of rve"):
//! `history.csv`, `particles.csv`, `contact_history.csv`, `state.json`.
//!
//! Everything is written into the `DIR.partial-<pid>` of
//! [`crate::io::atomic::prepare_output_dir`] and renamed to `DIR` only when
//! the run has finished, so an interrupted or failed run never leaves a
//! directory that looks complete.

use crate::dem::contact::PairResult;
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use crate::io::csv::{push_f64, CsvWriter, Field};
use crate::stress::input::StressInput;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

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

/// `particles.csv`: the state at the force instant, one row per particle,
/// in the order of the ids (so that it reads back as the same packing).
pub fn particles_csv(system: &DemSystem) -> String {
    let p = &system.particles;
    let mut out = String::from("id,x,y,z,r,a,b,c,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n");
    for i in p.storage_of_id() {
        let x = p.position[i];
        let s = p.semi_axes[i];
        let q = p.orientation[i];
        let v = system.velocity_now(i);
        let w = system.angular_velocity_now(i);
        let row = [
            x.x,
            x.y,
            x.z,
            p.csv_radius(i),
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
        let _ = write!(out, "{}", p.id_of(i));
        for value in row {
            out.push(',');
            push_f64(&mut out, value);
        }
        out.push('\n');
    }
    out
}

/// Header of `contact_history.csv`.
pub const CONTACT_HISTORY_HEADER: [&str; 13] = [
    "step", "time", "a", "b", "overlap", "fn", "ft", "fx", "fy", "fz", "px", "py", "pz",
];

/// Append one `contact_history.csv` row per active contact now (particles
/// by id, a pair's `a` the lower id; the force on a).
pub fn write_contact_rows(system: &DemSystem, csv: &mut CsvWriter) -> Result<()> {
    let id = |i: usize| system.particles.id_of(i);
    let mut row = |a: u32, b: &str, r: &PairResult, point: Vector3<f64>| -> Result<()> {
        let numbers = [
            r.overlap,
            r.normal_force,
            r.tangential_force,
            r.force.x,
            r.force.y,
            r.force.z,
            point.x,
            point.y,
            point.z,
        ];
        let mut fields = vec![
            Field::Int(system.step as i64),
            Field::F64(system.time),
            Field::Int(a as i64),
            Field::Str(b),
        ];
        fields.extend(numbers.map(Field::F64));
        Ok(csv.write_fields(&fields)?)
    };
    for (k, r) in system.contacts.results().iter().enumerate() {
        if r.overlap > 0.0 {
            // (a re-sort may store the pair with its higher id first)
            let pair = system.pair_by_id(k);
            row(pair.a, &pair.b.to_string(), &pair.result, pair.result.point)?;
        }
    }
    let n_walls = system.walls.len();
    for (slot, r) in system.wall_results().iter().enumerate() {
        if r.overlap > 0.0 {
            let (i, w) = (slot / n_walls, slot % n_walls);
            row(id(i), &format!("wall:{w}"), r, r.point)?;
        }
    }
    Ok(())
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
        let text = crate::io::read_to_string_capped(path, crate::io::json::MAX_JSON_BYTES)
            .map_err(|e| FexdemError::BadInput(e.to_string()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse the text of a `state.json`; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<SavedState> {
        let state: SavedState = serde_json::from_str(text).map_err(|e| {
            FexdemError::BadInput(format!("{file}: not a valid fexdem state.json: {e}"))
        })?;
        if state.format != Self::FORMAT {
            return Err(FexdemError::BadInput(format!(
                "{file}: `format` is \"{}\", expected \"{}\"",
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
