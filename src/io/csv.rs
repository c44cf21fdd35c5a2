//! CSV tables: a streaming writer with a header and full-precision numbers,
//! and the size cap of packing files (read by `io::packing_csv`).
//!
//! Numbers are written in Rust's shortest round-trip form: parsing the text
//! back gives the identical `f64` (plain notation for 1e-4 ≤ |x| < 1e16,
//! scientific `1.5e-7` otherwise, `NaN`, `inf`, `-inf`), readable by Python,
//! NumPy, pandas and spreadsheets.

use super::error::{IoError, Result};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Largest packing file `io::packing_csv::read_packing` accepts (1 GiB ≈ 5 million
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
