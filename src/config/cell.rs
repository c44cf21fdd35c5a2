//! `[cell]` and `[[stage]]`: validation of a strain-driven RVE config into
//! the cell's walls and the typed `strain_path` scenario.

use super::schema::{CellSection, StageSection, StageStress, WallSection};
use crate::error::{FexdemError, Result};
use crate::rve::cell::{Boundary, Cell};
use crate::rve::control::StrainControl;
use crate::rve::strain_path::{Stage, StrainPath};
use nalgebra::{Matrix3, Vector3};

fn bad(file: &str, message: String) -> FexdemError {
    FexdemError::BadInput(format!("{file}: {message}"))
}

/// The reference box of `[cell]`.
pub fn cell_box(file: &str, cell: &CellSection) -> Result<(Vector3<f64>, Vector3<f64>)> {
    let b = cell.region;
    let lower = Vector3::new(b[0], b[1], b[2]);
    let upper = Vector3::new(b[3], b[4], b[5]);
    if !b.iter().all(|c| c.is_finite()) || (0..3).any(|k| upper[k] <= lower[k]) {
        return Err(bad(file, format!("[cell] box must be [x0, y0, z0, x1, y1, z1] with x1 > x0, y1 > y0, z1 > z0, got {b:?}")));
    }
    Ok((lower, upper))
}

/// The `[[wall]]` sections of the six cell walls (`boundary = "walls"`),
/// to be built like user walls and then made affine by [`make_affine`].
/// Returns the index of the first cell wall (`None` for a periodic cell).
pub fn add_cell_walls(
    file: &str,
    cell: &CellSection,
    walls: &mut Vec<WallSection>,
) -> Result<Option<usize>> {
    match cell.boundary.as_str() {
        "walls" => {}
        "periodic" => {
            if cell.material.is_some() || cell.friction.is_some() {
                return Err(bad(file, "[cell] material / friction are for boundary = \"walls\" (a periodic cell has no walls)".into()));
            }
            if !walls.is_empty() {
                return Err(bad(
                    file,
                    "[cell] boundary = \"periodic\" takes no [[wall]] entries".into(),
                ));
            }
            return Ok(None);
        }
        other => {
            return Err(bad(
                file,
                format!(
                "[cell] boundary: unknown kind \"{other}\" (expected \"walls\" or \"periodic\")"
            ),
            ))
        }
    }
    if !walls.is_empty() {
        return Err(bad(
            file,
            "[cell] boundary = \"walls\" makes its own six walls; remove the [[wall]] entries"
                .into(),
        ));
    }
    let material = cell.material.clone().ok_or_else(|| {
        bad(
            file,
            "[cell] material is required with boundary = \"walls\" (the material of the six walls)"
                .into(),
        )
    })?;
    let (lower, upper) = cell_box(file, cell)?;
    for face in Cell::face_walls(lower, upper, 0) {
        walls.push(WallSection {
            point: face.point.into(),
            normal: face.normal.into(),
            material: material.clone(),
            motion: None,
            friction: cell.friction,
            area: face.area,
        });
    }
    Ok(Some(0))
}

/// Turn the built walls `first..first + 6` into the affine walls of the cell.
pub fn make_affine(cell: &Cell, walls: &mut [crate::dem::boundary::wall::Wall]) {
    match cell.boundary {
        Boundary::Walls { first_wall } => {
            let faces = Cell::face_walls(cell.reference_lower, cell.reference_upper, 0);
            for (wall, face) in walls[first_wall..first_wall + 6].iter_mut().zip(faces) {
                wall.motion = face.motion;
                wall.area = face.area;
            }
        }
        Boundary::Periodic => {}
    }
}

/// The periodic cell of `[cell] boundary = "periodic"` set on the system
/// (particles wrapped into it; its thickness checked).
pub fn set_periodic(
    file: &str,
    cell: &Cell,
    system: &mut crate::dem::system::DemSystem,
) -> Result<()> {
    if cell.boundary != Boundary::Periodic {
        return Ok(());
    }
    let periodic = crate::dem::boundary::periodic::PeriodicCell::new_box(
        cell.reference_lower,
        cell.reference_upper,
    );
    system
        .set_periodic_cell(periodic)
        .map_err(|e| bad(file, format!("[cell] box: {e}")))
}

/// The typed `strain_path` scenario of `[cell]` and the `[[stage]]`s.
pub fn strain_path(
    file: &str,
    cell: &CellSection,
    first_wall: Option<usize>,
    stages: &[StageSection],
) -> Result<StrainPath> {
    let (lower, upper) = cell_box(file, cell)?;
    if stages.is_empty() {
        return Err(bad(
            file,
            "kind = \"strain_path\" needs at least one [[stage]]".into(),
        ));
    }
    let stages = stages
        .iter()
        .enumerate()
        .map(|(k, s)| stage(file, k, s))
        .collect::<Result<Vec<_>>>()?;
    Ok(StrainPath {
        cell: Cell::new(
            match first_wall {
                Some(first_wall) => Boundary::Walls { first_wall },
                None => Boundary::Periodic,
            },
            lower,
            upper,
        ),
        stages,
    })
}

fn stage(file: &str, k: usize, s: &StageSection) -> Result<Stage> {
    let key = format!("[[stage]] {k}");
    let defaults = StrainControl::default();
    let strain = match s.strain {
        Some(rows) => {
            if !rows.iter().flatten().all(|c| c.is_finite()) {
                return Err(bad(
                    file,
                    format!("{key}.strain must be a 3x3 array of finite numbers"),
                ));
            }
            Matrix3::from_fn(|i, j| rows[i][j])
        }
        None => Matrix3::zeros(),
    };
    let steps = s.steps.unwrap_or(0);
    if steps == 0 && strain.iter().any(|c| *c != 0.0) {
        return Err(bad(
            file,
            format!("{key}.steps must be ≥ 1 to apply a non-zero `strain`"),
        ));
    }
    let positive = |name: &str, v: Option<f64>, default: f64| -> Result<f64> {
        let v = v.unwrap_or(default);
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(
                file,
                format!("{key}.{name} must be a positive number, got {v}"),
            ))
        }
    };
    let gain = positive("gain", s.gain, defaults.gain)?;
    if gain >= 1.0 {
        return Err(bad(
            file,
            format!("{key}.gain must be < 1 (a fraction of the stress error per step), got {gain}"),
        ));
    }
    let stress_targets = match &s.stress {
        Some(t) => targets(file, &key, t)?,
        None => [None; 6],
    };
    let stress_tolerance = match s.stress_tolerance {
        Some(t) => Some(positive("stress_tolerance", Some(t), 0.0)?),
        None => None,
    };
    let friction = match s.friction {
        Some(mu) if !(mu.is_finite() && mu >= 0.0) => {
            return Err(bad(
                file,
                format!("{key}.friction must be a friction coefficient ≥ 0, got {mu}"),
            ))
        }
        other => other,
    };
    Ok(Stage {
        name: s.name.clone().unwrap_or_else(|| format!("{}", k + 1)),
        strain,
        friction,
        control: StrainControl {
            steps,
            stress_targets,
            gain,
            max_strain_rate: positive(
                "max_strain_rate",
                s.max_strain_rate,
                defaults.max_strain_rate,
            )?,
            relax_ratio: positive("relax_ratio", s.relax_ratio, defaults.relax_ratio)?,
            relax_max_steps: s.relax_steps.unwrap_or(0),
            stress_tolerance,
            check_every: s.check_every.unwrap_or(defaults.check_every).max(1),
        },
    })
}

fn targets(file: &str, key: &str, t: &StageStress) -> Result<[Option<f64>; 6]> {
    let out = [t.xx, t.yy, t.zz, t.xy, t.yz, t.zx];
    let names = ["xx", "yy", "zz", "xy", "yz", "zx"];
    for (v, name) in out.iter().zip(names) {
        if let Some(v) = v {
            if !v.is_finite() {
                return Err(bad(file, format!("{key}.stress.{name} must be a finite stress (Pa, tension positive), got {v}")));
            }
        }
    }
    Ok(out)
}
