//! Packing files: `x,y,z,r[,a,b,c,qw,qx,qy,qz]` with a header line, `#`
//! comments allowed (or a run's `particles.csv`); `r = 0` marks an
//! ellipsoid with semi-axes a ≥ b ≥ c and orientation quaternion q. Errors name the file, the line and what was expected.

use crate::dem::ellipsoid::Ellipsoid;
use crate::dem::particles::{ParticleSeed, Particles};
use crate::error::{FexdemError, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::fmt::Write as _;
use std::path::Path;

/// More rows than this are refused (a guard against absurd files).
pub const MAX_ROWS: usize = 50_000_000;

/// One row of a packing: the seed and, for an ellipsoid, its semi-axes.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingEntry {
    pub seed: ParticleSeed,
    /// `Some((a, b, c))` for an ellipsoid (`r = 0` in the file), `None` for
    /// a sphere.
    pub semi_axes: Option<Vector3<f64>>,
}

/// The optional columns after `x,y,z,r`.
const SHAPE_COLUMNS: [&str; 7] = ["a", "b", "c", "qw", "qx", "qy", "qz"];

/// Read a packing as particle seeds of one material.
pub fn read_packing(path: &Path, material: usize) -> Result<Vec<PackingEntry>> {
    let text = crate::io::read_to_string_capped(path, crate::io::csv::MAX_PACKING_BYTES)
        .map_err(|e| FexdemError::BadInput(format!("packing: {e}")))?;
    parse_packing(&text, &path.display().to_string(), material)
}

/// Column indices of a packing file.
#[derive(Clone, Copy)]
struct Columns {
    /// x, y, z, r.
    centre_radius: [usize; 4],
    /// a, b, c, qw, qx, qy, qz when present.
    shape: Option<[usize; 7]>,
}

/// Parse packing CSV text (see the module doc). The header names the
/// columns; `x,y,z,r` are required, `a,b,c,qw,qx,qy,qz` are read when all
/// present, other columns (`id`, velocities, ... as in an `rve` run's
/// `particles.csv`) are ignored, so a finished run's `particles.csv` can be
/// the packing of the next one. Without a header the columns are
/// `x,y,z,r` (4 values) or `x,y,z,r,a,b,c,qw,qx,qy,qz` (11 values).
///
/// A row with `r > 0` is a sphere (its a, b, c, if any, are ignored); a row
/// with `r = 0` is an ellipsoid with semi-axes `a ≥ b ≥ c > 0` and the
/// orientation quaternion `(qw, qx, qy, qz)` (normalised; identity when the
/// file has no quaternion columns).
pub fn parse_packing(text: &str, file: &str, material: usize) -> Result<Vec<PackingEntry>> {
    let bad =
        |line: usize, what: String| FexdemError::BadInput(format!("{file}: line {line}: {what}"));
    let mut entries = Vec::new();
    let mut columns: Option<Columns> = None;
    let mut width = 0;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        if columns.is_none()
            && content
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
        {
            let names: Vec<&str> = content.split(',').map(|c| c.trim()).collect();
            let find = |name: &str| names.iter().position(|n| *n == name);
            let centre_radius = match (find("x"), find("y"), find("z"), find("r")) {
                (Some(x), Some(y), Some(z), Some(r)) => [x, y, z, r],
                _ => {
                    return Err(bad(
                        line,
                        format!("the header must name the columns x, y, z and r, got `{content}`"),
                    ))
                }
            };
            let found: Vec<Option<usize>> = SHAPE_COLUMNS.iter().map(|n| find(n)).collect();
            let shape = if found.iter().all(|c| c.is_some()) {
                Some(std::array::from_fn(|m| found[m].unwrap_or(0)))
            } else {
                None
            };
            columns = Some(Columns {
                centre_radius,
                shape,
            });
            width = names.len();
            continue;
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
        if columns.is_none() {
            width = values.len();
            columns = match width {
                4 => Some(Columns {
                    centre_radius: [0, 1, 2, 3],
                    shape: None,
                }),
                11 => Some(Columns {
                    centre_radius: [0, 1, 2, 3],
                    shape: Some([4, 5, 6, 7, 8, 9, 10]),
                }),
                n => {
                    return Err(bad(
                        line,
                        format!("without a header a packing has 4 columns (x,y,z,r) or 11 (x,y,z,r,a,b,c,qw,qx,qy,qz), got {n}"),
                    ))
                }
            };
        }
        let Some(cols) = columns else {
            continue;
        };
        if values.len() != width {
            return Err(bad(
                line,
                format!(
                    "expected {width} columns as in the header, got {}",
                    values.len()
                ),
            ));
        }
        if entries.len() >= MAX_ROWS {
            return Err(bad(line, format!("more than {MAX_ROWS} particles")));
        }
        entries.push(entry(&values, cols, material).map_err(|what| bad(line, what))?);
    }
    if entries.is_empty() {
        return Err(FexdemError::BadInput(format!(
            "{file}: no particles in the packing"
        )));
    }
    Ok(entries)
}

/// One row's values as a packing entry (see [`parse_packing`]).
fn entry(
    values: &[f64],
    cols: Columns,
    material: usize,
) -> std::result::Result<PackingEntry, String> {
    let [cx, cy, cz, cr] = cols.centre_radius;
    let radius = values[cr];
    let mut seed = ParticleSeed {
        position: Vector3::new(values[cx], values[cy], values[cz]),
        radius,
        orientation: UnitQuaternion::identity(),
        velocity: Vector3::zeros(),
        angular_velocity: Vector3::zeros(),
        material,
        fixed: false,
    };
    if radius > 0.0 {
        return Ok(PackingEntry {
            seed,
            semi_axes: None,
        });
    }
    if radius < 0.0 {
        return Err(format!(
            "radius must be positive (sphere) or 0 (ellipsoid), got {radius}"
        ));
    }
    let Some(shape) = cols.shape else {
        return Err(
            "r = 0 marks an ellipsoid, but the file has no a,b,c,qw,qx,qy,qz columns".into(),
        );
    };
    let axes = Vector3::new(values[shape[0]], values[shape[1]], values[shape[2]]);
    Ellipsoid::new(axes.x, axes.y, axes.z).map_err(|e| e.to_string())?;
    let q = Quaternion::new(
        values[shape[3]],
        values[shape[4]],
        values[shape[5]],
        values[shape[6]],
    );
    if q.norm() <= 0.0 {
        return Err("the quaternion qw,qx,qy,qz of an ellipsoid must not be zero".into());
    }
    seed.orientation = UnitQuaternion::from_quaternion(q);
    seed.radius = axes.x;
    Ok(PackingEntry {
        seed,
        semi_axes: Some(axes),
    })
}

/// A packing as CSV text, full precision: `x,y,z,r` when all particles are
/// spheres, else `x,y,z,r,a,b,c,qw,qx,qy,qz` (r = 0 for an ellipsoid).
pub fn packing_text(p: &Particles) -> String {
    let with_shape = p.has_ellipsoids();
    let mut out = String::from(if with_shape {
        "x,y,z,r,a,b,c,qw,qx,qy,qz\n"
    } else {
        "x,y,z,r\n"
    });
    for i in 0..p.len() {
        let x = p.position[i];
        let _ = write!(out, "{:e},{:e},{:e},{:e}", x.x, x.y, x.z, p.csv_radius(i));
        if with_shape {
            let (s, q) = (p.semi_axes[i], p.orientation[i]);
            let _ = write!(
                out,
                ",{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                s.x, s.y, s.z, q.w, q.i, q.j, q.k
            );
        }
        out.push('\n');
    }
    out
}
