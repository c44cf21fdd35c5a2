//! CSV tables: a streaming writer with a header and full-precision numbers,
//! and the reader of particle packings (`x,y,z,r[,a,b,c,qw,qx,qy,qz]`).
//!
//! Numbers are written in Rust's shortest round-trip form: parsing the text
//! back gives the identical `f64` (plain notation for 1e-4 ≤ |x| < 1e16,
//! scientific `1.5e-7` otherwise, `NaN`, `inf`, `-inf`), readable by Python,
//! NumPy, pandas and spreadsheets.

use super::error::{IoError, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Largest packing file [`read_packing_csv`] accepts (1 GiB ≈ 5 million
/// ellipsoids), so a wrong path to a huge file fails fast.
pub const MAX_PACKING_BYTES: u64 = 1 << 30;

/// Append `x` to `out` in shortest round-trip form.
pub fn push_f64(out: &mut String, x: f64) {
    let magnitude = x.abs();
    // Writing into a String cannot fail.
    let _ = if x == 0.0 || !x.is_finite() || (1e-4..1e16).contains(&magnitude) {
        write!(out, "{x}")
    } else {
        write!(out, "{x:e}")
    };
}

/// `x` in shortest round-trip form (see [`push_f64`]).
pub fn format_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// One field of a mixed CSV row.
#[derive(Debug, Clone, Copy)]
pub enum Field<'a> {
    /// A real number, full precision.
    F64(f64),
    /// An integer (step, id).
    Int(i64),
    /// Text written as is (must not contain commas or newlines), e.g. `wall:3`.
    Str(&'a str),
}

/// A CSV file written row by row. Each row is flushed, so an interrupted run
/// keeps all complete rows; the atomicity of a run's output comes from its
/// output directory (see [`crate::io::atomic::prepare_output_dir`]).
#[derive(Debug)]
pub struct CsvWriter {
    out: BufWriter<File>,
    path: PathBuf,
    columns: usize,
    line: String,
}

impl CsvWriter {
    /// Create `path` and write the header line.
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let file = File::create(path).map_err(|e| IoError::os("cannot create", path, e))?;
        let mut writer = Self {
            out: BufWriter::new(file),
            path: path.to_path_buf(),
            columns: header.len(),
            line: String::new(),
        };
        let fields: Vec<Field<'_>> = header.iter().map(|h| Field::Str(h)).collect();
        writer.write_fields(&fields)?;
        Ok(writer)
    }

    /// Write one row of numbers.
    pub fn write_row(&mut self, values: &[f64]) -> Result<()> {
        self.check_width(values.len())?;
        self.line.clear();
        for (k, &v) in values.iter().enumerate() {
            if k > 0 {
                self.line.push(',');
            }
            push_f64(&mut self.line, v);
        }
        self.emit()
    }

    /// Write one row of mixed fields.
    pub fn write_fields(&mut self, fields: &[Field<'_>]) -> Result<()> {
        self.check_width(fields.len())?;
        self.line.clear();
        for (k, field) in fields.iter().enumerate() {
            if k > 0 {
                self.line.push(',');
            }
            match *field {
                Field::F64(v) => push_f64(&mut self.line, v),
                Field::Int(i) => {
                    let _ = write!(self.line, "{i}");
                }
                Field::Str(s) => self.line.push_str(s),
            }
        }
        self.emit()
    }

    fn check_width(&self, n: usize) -> Result<()> {
        if n == self.columns {
            Ok(())
        } else {
            Err(IoError::invalid(
                &self.path,
                format!("row of {n} fields for a header of {} columns", self.columns),
            ))
        }
    }

    fn emit(&mut self) -> Result<()> {
        self.line.push('\n');
        self.out
            .write_all(self.line.as_bytes())
            .and_then(|()| self.out.flush())
            .map_err(|e| IoError::os("cannot write", &self.path, e))
    }
}

/// One particle of a packing file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingRow {
    /// Centroid (m).
    pub position: Vector3<f64>,
    /// Sphere radius (m); 0 marks an ellipsoid in the 11-column form.
    pub radius: f64,
    /// Semi-axes (m): (r, r, r) for a sphere.
    pub semi_axes: Vector3<f64>,
    /// Body → global orientation (identity in the 4-column form).
    pub orientation: UnitQuaternion<f64>,
}

impl PackingRow {
    /// True for a sphere (`r > 0`), false for an ellipsoid (`r = 0`).
    pub fn is_sphere(&self) -> bool {
        self.radius > 0.0
    }
}

const SPHERE_COLUMNS: [&str; 4] = ["x", "y", "z", "r"];
const FULL_COLUMNS: [&str; 11] = ["x", "y", "z", "r", "a", "b", "c", "qw", "qx", "qy", "qz"];

/// Read a packing with the default size cap [`MAX_PACKING_BYTES`].
///
/// Format: lines starting with `#` and blank lines are ignored; the first
/// other line is the header, exactly `x,y,z,r` (spheres) or
/// `x,y,z,r,a,b,c,qw,qx,qy,qz` (r = 0 for an ellipsoid with semi-axes a, b, c
/// and orientation quaternion (qw, qx, qy, qz), normalised on reading;
/// r > 0 for a sphere, with a = b = c = r). Lengths in m.
pub fn read_packing_csv(path: &Path) -> Result<Vec<PackingRow>> {
    read_packing_csv_capped(path, MAX_PACKING_BYTES)
}

/// [`read_packing_csv`] with an explicit size cap in bytes.
pub fn read_packing_csv_capped(path: &Path, max_bytes: u64) -> Result<Vec<PackingRow>> {
    let text = super::read_to_string_capped(path, max_bytes)?;
    parse_packing(path, &text)
}

/// Parse the text of a packing file (`path` only names it in errors).
pub fn parse_packing(path: &Path, text: &str) -> Result<Vec<PackingRow>> {
    let parse_error = |line: usize, message: String| IoError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (header_line, header) = lines
        .next()
        .ok_or_else(|| parse_error(1, "empty file; expected the header x,y,z,r".into()))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let width = if names == SPHERE_COLUMNS {
        4
    } else if names == FULL_COLUMNS {
        11
    } else {
        return Err(parse_error(
            header_line,
            format!("header is {header:?}; expected \"x,y,z,r\" or \"x,y,z,r,a,b,c,qw,qx,qy,qz\""),
        ));
    };
    let mut rows = Vec::new();
    let mut values = [0.0; 11];
    for (line, text) in lines {
        let mut count = 0;
        for (k, field) in text.split(',').enumerate() {
            count += 1;
            if k < width {
                let name = names[k];
                values[k] = field.trim().parse::<f64>().map_err(|_| {
                    parse_error(
                        line,
                        format!("column {name} is {field:?}; expected a number"),
                    )
                })?;
                if !values[k].is_finite() {
                    return Err(parse_error(
                        line,
                        format!("column {name} is {field:?}; expected a finite number"),
                    ));
                }
            }
        }
        if count != width {
            return Err(parse_error(
                line,
                format!("{count} columns; expected {width} as in the header"),
            ));
        }
        rows.push(packing_row(&values[..width]).map_err(|m| parse_error(line, m))?);
    }
    Ok(rows)
}

/// Build and check one particle from its parsed columns.
fn packing_row(v: &[f64]) -> std::result::Result<PackingRow, String> {
    let position = Vector3::new(v[0], v[1], v[2]);
    let radius = v[3];
    if radius < 0.0 {
        return Err(format!("radius r = {radius}; expected r >= 0"));
    }
    if v.len() == 4 {
        if radius == 0.0 {
            return Err("radius r = 0; expected r > 0 for a sphere".into());
        }
        return Ok(PackingRow {
            position,
            radius,
            semi_axes: Vector3::repeat(radius),
            orientation: UnitQuaternion::identity(),
        });
    }
    let semi_axes = Vector3::new(v[4], v[5], v[6]);
    if semi_axes.iter().any(|&s| s <= 0.0) {
        return Err(format!(
            "semi-axes a, b, c = {}, {}, {}; expected all > 0",
            v[4], v[5], v[6]
        ));
    }
    if radius > 0.0
        && semi_axes
            .iter()
            .any(|&s| (s - radius).abs() > 1e-9 * radius)
    {
        return Err(format!(
            "sphere (r = {radius} > 0) with semi-axes {}, {}, {}; expected a = b = c = r \
             (or r = 0 for an ellipsoid)",
            v[4], v[5], v[6]
        ));
    }
    let q = Quaternion::new(v[7], v[8], v[9], v[10]);
    if q.norm() < 1e-12 {
        return Err("quaternion qw, qx, qy, qz is zero; expected a rotation".into());
    }
    Ok(PackingRow {
        position,
        radius,
        semi_axes,
        orientation: UnitQuaternion::from_quaternion(q),
    })
}

/// Largest table [`read_table`] accepts (1 GiB).
pub const MAX_TABLE_BYTES: u64 = 1 << 30;

/// A numeric CSV table (e.g. `history.csv`): column names from the header,
/// one `f64` per field; fields that are not numbers (`wall:3`, `null`,
/// empty) read as NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Header names, in order.
    pub columns: Vec<String>,
    /// Rows, each with one value per column.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// The values of column `name`, or `None` when there is no such column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Read a CSV table with a header line (`#` comment and blank lines
/// skipped). Every row must have as many fields as the header.
pub fn read_table(path: &Path) -> Result<Table> {
    let text = super::read_to_string_capped(path, MAX_TABLE_BYTES)?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (_, header) = lines.next().ok_or_else(|| IoError::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: "empty file; expected a header line".into(),
    })?;
    let columns: Vec<String> = header.split(',').map(|c| c.trim().to_owned()).collect();
    let mut rows = Vec::new();
    for (line, text) in lines {
        let row: Vec<f64> = text
            .split(',')
            .map(|f| f.trim().parse().unwrap_or(f64::NAN))
            .collect();
        if row.len() != columns.len() {
            return Err(IoError::Parse {
                path: path.to_path_buf(),
                line,
                message: format!(
                    "{} fields; expected {} as in the header",
                    row.len(),
                    columns.len()
                ),
            });
        }
        rows.push(row);
    }
    Ok(Table { columns, rows })
}
