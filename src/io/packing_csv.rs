//! Packing files: `x,y,z,r[,a,b,c,qw,qx,qy,qz]` with a header line, `#`
//! comments allowed. Errors name the file, the line and what was expected.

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

/// Parse packing CSV text (see the module doc).
pub fn parse_packing(text: &str, file: &str, material: usize) -> Result<Vec<ParticleSeed>> {
    let bad =
        |line: usize, what: String| FexdemError::BadInput(format!("{file}: line {line}: {what}"));
    let mut seeds = Vec::new();
    let mut header_seen = false;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        if !header_seen {
            header_seen = true;
            if content
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
            {
                let columns: Vec<&str> = content.split(',').map(|c| c.trim()).collect();
                if columns.len() < 4 || columns[..4] != ["x", "y", "z", "r"] {
                    return Err(bad(
                        line,
                        format!(
                            "expected the header `x,y,z,r[,a,b,c,qw,qx,qy,qz]`, got `{content}`"
                        ),
                    ));
                }
                continue;
            }
        }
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
        if values.len() != 4 && values.len() != 11 {
            return Err(bad(
                line,
                format!(
                    "expected 4 columns (x,y,z,r) or 11 (x,y,z,r,a,b,c,qw,qx,qy,qz), got {}",
                    values.len()
                ),
            ));
        }
        let radius = values[3];
        if values.len() == 11 && radius == 0.0 {
            return Err(bad(
                line,
                "ellipsoids (r = 0 with semi-axes) are not available yet".into(),
            ));
        }
        if radius <= 0.0 {
            return Err(bad(line, format!("radius must be positive, got {radius}")));
        }
        if seeds.len() >= MAX_ROWS {
            return Err(bad(line, format!("more than {MAX_ROWS} particles")));
        }
        seeds.push(ParticleSeed {
            position: Vector3::new(values[0], values[1], values[2]),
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
