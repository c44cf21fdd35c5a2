//! Packing files: `x,y,z,r[,a,b,c,qw,qx,qy,qz]` with a header line, `#`
//! comments allowed (or a run's `particles.csv`). Errors name the file, the line and what was expected.

use crate::dem::particles::{ParticleSeed, Particles};
use crate::error::{FexdemError, Result};
use nalgebra::{UnitQuaternion, Vector3};
use std::fmt::Write as _;
use std::path::Path;

/// More rows than this are refused (a guard against absurd files).
pub const MAX_ROWS: usize = 50_000_000;

/// Read a packing as particle seeds of one material.
pub fn read_packing(path: &Path, material: usize) -> Result<Vec<ParticleSeed>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        FexdemError::BadInput(format!("{}: cannot read packing: {e}", path.display()))
    })?;
    parse_packing(&text, &path.display().to_string(), material)
}

/// Parse packing CSV text (see the module doc). The header names the
/// columns; `x,y,z,r` are required, other columns (`id`, velocities, ... as
/// in an `rve` run's `particles.csv`) are ignored, so a finished run's
/// `particles.csv` can be the packing of the next one. Without a header the
/// columns are `x,y,z,r`.
pub fn parse_packing(text: &str, file: &str, material: usize) -> Result<Vec<ParticleSeed>> {
    let bad =
        |line: usize, what: String| FexdemError::BadInput(format!("{file}: line {line}: {what}"));
    let mut seeds = Vec::new();
    let mut columns: Option<[usize; 4]> = None;
    let mut width = 4;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        if columns.is_none() {
            if content
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
            {
                let names: Vec<&str> = content.split(',').map(|c| c.trim()).collect();
                let find = |name: &str| names.iter().position(|n| *n == name);
                match (find("x"), find("y"), find("z"), find("r")) {
                    (Some(x), Some(y), Some(z), Some(r)) => columns = Some([x, y, z, r]),
                    _ => {
                        return Err(bad(
                            line,
                            format!(
                                "the header must name the columns x, y, z and r, got `{content}`"
                            ),
                        ))
                    }
                }
                width = names.len();
                continue;
            }
            columns = Some([0, 1, 2, 3]);
        }
        let [cx, cy, cz, cr] = columns.unwrap_or([0, 1, 2, 3]);
        let values: Vec<f64> = content
            .split(',')
            .enumerate()
            .map(|(c, v)| {
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        bad(
                            line,
                            format!(
                                "column {}: expected a finite number, got `{}`",
                                c + 1,
                                v.trim()
                            ),
                        )
                    })
            })
            .collect::<Result<_>>()?;
        if values.len() != width {
            return Err(bad(
                line,
                format!(
                    "expected {width} columns as in the header, got {}",
                    values.len()
                ),
            ));
        }
        let radius = values[cr];
        if radius <= 0.0 {
            return Err(bad(line, format!("radius must be positive, got {radius} (ellipsoids, r = 0, are not available yet)")));
        }
        if seeds.len() >= MAX_ROWS {
            return Err(bad(line, format!("more than {MAX_ROWS} particles")));
        }
        seeds.push(ParticleSeed {
            position: Vector3::new(values[cx], values[cy], values[cz]),
            radius,
            orientation: UnitQuaternion::identity(),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            material,
            fixed: false,
        });
    }
    if seeds.is_empty() {
        return Err(FexdemError::BadInput(format!(
            "{file}: no particles in the packing"
        )));
    }
    Ok(seeds)
}

/// A packing as CSV text (`x,y,z,r`, full precision).
pub fn packing_text(p: &Particles) -> String {
    let mut out = String::from("x,y,z,r\n");
    for i in 0..p.len() {
        let x = p.position[i];
        let _ = writeln!(out, "{:e},{:e},{:e},{:e}", x.x, x.y, x.z, p.radius[i]);
    }
    out
}
