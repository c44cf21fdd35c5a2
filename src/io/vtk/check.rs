//! Integrity check of the VTK files this module writes, without VTK: a
//! `.vtp`/`.vtu` with raw appended data ([`check_appended_file`]) and a
//! `.pvd` collection ([`read_pvd`]). Used by `fexdem stress DIR` to tell a
//! truncated or corrupted run directory from a good one.
//!
//! For a dataset file the XML header is scanned for the `<Piece>` counts
//! and every `<DataArray format="appended" offset=…>`; then each block of
//! the appended section (a UInt64 byte count, then the values) must
//! * lie inside the file,
//! * hold exactly the bytes the header implies: tuples × components × size of
//!   the type, the tuples being `NumberOfPoints` for `<Points>` and
//!   `<PointData>`, the number of cells for `<CellData>`, `offsets` and
//!   `types`, and the last entry of `offsets` for `connectivity`,
//! * not overlap the next block;
//!
//! and the file must end with `</AppendedData>` and `</VTKFile>`. A flipped
//! byte inside the values of an array cannot be seen this way (there is no
//! checksum); a flipped byte count, a cut file or a damaged header can.

use std::path::Path;

/// What a dataset file contains, once checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AppendedSummary {
    /// `NumberOfPoints` of the piece.
    pub points: u64,
    /// Number of cells (all kinds).
    pub cells: u64,
    /// Number of data arrays (including points and topology).
    pub arrays: usize,
}

/// One `<DataArray>` of the header.
#[derive(Debug, Clone)]
struct ArrayHeader {
    name: String,
    section: String,
    vtk_type: String,
    components: u64,
    offset: u64,
}

/// The value of attribute `name` in the text of one XML tag.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

fn count(tag: &str, name: &str) -> Result<u64, String> {
    match attribute(tag, name) {
        None => Ok(0),
        Some(v) => v
            .parse()
            .map_err(|_| format!("<Piece {name}=\"{v}\">: expected a count")),
    }
}

/// Size in bytes of one value of a VTK scalar type.
fn type_size(vtk_type: &str) -> Option<u64> {
    match vtk_type {
        "Float64" | "Int64" | "UInt64" => Some(8),
        "Float32" | "Int32" | "UInt32" => Some(4),
        "Int16" | "UInt16" => Some(2),
        "Int8" | "UInt8" => Some(1),
        _ => None,
    }
}

/// The counts of the `<Piece>` element.
#[derive(Debug, Clone, Default)]
struct Piece {
    points: u64,
    /// `(section, count)`: `Cells` (.vtu), `Verts`, `Lines`, `Strips`, `Polys` (.vtp).
    cells: Vec<(&'static str, u64)>,
}

impl Piece {
    fn parse(tag: &str) -> Result<Self, String> {
        let mut cells = Vec::new();
        for (section, key) in [
            ("Cells", "NumberOfCells"),
            ("Verts", "NumberOfVerts"),
            ("Lines", "NumberOfLines"),
            ("Strips", "NumberOfStrips"),
            ("Polys", "NumberOfPolys"),
        ] {
            cells.push((section, count(tag, key)?));
        }
        Ok(Self {
            points: count(tag, "NumberOfPoints")?,
            cells,
        })
    }

    /// All cells (the tuples of `<CellData>`).
    fn total_cells(&self) -> u64 {
        self.cells.iter().map(|(_, n)| n).sum()
    }

    /// Cells of one topology section.
    fn cells_of(&self, section: &str) -> u64 {
        self.cells
            .iter()
            .find(|(s, _)| *s == section)
            .map_or(0, |(_, n)| *n)
    }
}

/// Parse the XML header: the piece counts and the appended arrays.
fn parse_header(header: &str) -> Result<(Piece, Vec<ArrayHeader>), String> {
    let mut piece = None;
    let mut arrays = Vec::new();
    let mut section = String::new();
    for tag in header.split('<').skip(1) {
        let tag_name = tag.split([' ', '>', '/']).next().unwrap_or("");
        match tag_name {
            "Piece" => piece = Some(Piece::parse(tag)?),
            "PointData" | "CellData" | "Points" | "Cells" | "Verts" | "Lines" | "Strips"
            | "Polys" => section = tag_name.to_owned(),
            "DataArray" => arrays.push(array_header(tag, &section)?),
            _ => {}
        }
    }
    let piece = piece.ok_or("no <Piece> element in the XML header")?;
    Ok((piece, arrays))
}

fn array_header(tag: &str, section: &str) -> Result<ArrayHeader, String> {
    let name = attribute(tag, "Name").unwrap_or("(unnamed)").to_owned();
    if attribute(tag, "format") != Some("appended") {
        return Err(format!("array `{name}` is not in appended format"));
    }
    let number = |key: &str, default: Option<u64>| -> Result<u64, String> {
        match (attribute(tag, key), default) {
            (Some(v), _) => v
                .parse()
                .map_err(|_| format!("array `{name}`: {key}=\"{v}\" is not a count")),
            (None, Some(d)) => Ok(d),
            (None, None) => Err(format!("array `{name}` has no {key}")),
        }
    };
    Ok(ArrayHeader {
        vtk_type: attribute(tag, "type").unwrap_or("").to_owned(),
        components: number("NumberOfComponents", Some(1))?,
        offset: number("offset", None)?,
        section: section.to_owned(),
        name,
    })
}

/// The UInt64 at `at` in `blob`, if it is inside.
fn read_u64(blob: &[u8], at: u64) -> Option<u64> {
    let at = usize::try_from(at).ok()?;
    let bytes: [u8; 8] = blob.get(at..at.checked_add(8)?)?.try_into().ok()?;
    Some(u64::from_le_bytes(bytes))
}

/// The last Int64 of the block at `offset` holding `len` bytes (0 if
/// empty or negative): the length of the connectivity it ends.
fn last_i64(blob: &[u8], offset: u64, len: u64) -> u64 {
    if len < 8 {
        return 0;
    }
    read_u64(blob, offset + len).map_or(0, |v| (v as i64).max(0) as u64)
}

/// Check a `.vtp`/`.vtu` file with raw appended data (module doc).
/// The error message says what is wrong, without the path.
pub fn check_appended_bytes(bytes: &[u8]) -> Result<AppendedSummary, String> {
    let marker = b"<AppendedData encoding=\"raw\">";
    let start = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or(
            "no <AppendedData encoding=\"raw\"> section (file cut short or not written by fexdem)",
        )?;
    let underscore = bytes[start..]
        .iter()
        .position(|&b| b == b'_')
        .ok_or("no `_` opening the appended data")?;
    let header = std::str::from_utf8(&bytes[..start])
        .map_err(|e| format!("XML header is not UTF-8 text ({e}): corrupted"))?;
    let blob = &bytes[start + underscore + 1..];
    let (piece, mut arrays) = parse_header(header)?;
    arrays.sort_by_key(|a| a.offset);
    let mut end_of_previous = 0;
    // Per topology section: its connectivity array and the last cell offset.
    let mut connectivity: Vec<(usize, u64)> = Vec::new();
    let mut last_offset: Vec<(String, u64)> = Vec::new();
    for (k, a) in arrays.iter().enumerate() {
        if a.offset < end_of_previous {
            return Err(format!(
                "array `{}` starts at byte {} of the appended data, inside the previous array (ends at {end_of_previous})",
                a.name, a.offset
            ));
        }
        let len = read_u64(blob, a.offset).ok_or_else(|| {
            format!(
                "array `{}`: its block at byte {} is past the end of the appended data ({} bytes): file truncated",
                a.name,
                a.offset,
                blob.len()
            )
        })?;
        let end = a.offset.saturating_add(8).saturating_add(len);
        if end > blob.len() as u64 {
            return Err(format!(
                "array `{}` declares {len} bytes, but only {} follow its byte count: file truncated or count corrupted",
                a.name,
                (blob.len() as u64).saturating_sub(a.offset + 8)
            ));
        }
        let size = type_size(&a.vtk_type)
            .ok_or_else(|| format!("array `{}` has unknown type \"{}\"", a.name, a.vtk_type))?;
        let tuples = match (a.section.as_str(), a.name.as_str()) {
            ("Points" | "PointData", _) => Some(piece.points),
            ("CellData", _) => Some(piece.total_cells()),
            (section, "offsets") => {
                last_offset.push((section.to_owned(), last_i64(blob, a.offset, len)));
                Some(piece.cells_of(section))
            }
            (section, "types") => Some(piece.cells_of(section)),
            (_, "connectivity") => {
                connectivity.push((k, len));
                None
            }
            _ => None,
        };
        if let Some(tuples) = tuples {
            check_length(a, len, tuples * a.components * size)?;
        }
        end_of_previous = end;
    }
    for (k, len) in connectivity {
        let a = &arrays[k];
        let ends = last_offset
            .iter()
            .find(|(s, _)| *s == a.section)
            .map_or(0, |(_, n)| *n);
        check_length(a, len, ends * 8)?;
    }
    let tail = &blob[end_of_previous.min(blob.len() as u64) as usize..];
    let tail = String::from_utf8_lossy(tail);
    if !(tail.contains("</AppendedData>") && tail.trim_end().ends_with("</VTKFile>")) {
        return Err(format!(
            "{} bytes after the last array instead of `</AppendedData></VTKFile>`: file truncated or corrupted",
            tail.len()
        ));
    }
    Ok(AppendedSummary {
        points: piece.points,
        cells: piece.total_cells(),
        arrays: arrays.len(),
    })
}

fn check_length(a: &ArrayHeader, len: u64, expected: u64) -> Result<(), String> {
    if len == expected {
        return Ok(());
    }
    Err(format!(
        "array `{}` ({}, {} components) holds {len} bytes of appended data; its header implies {expected}",
        a.name, a.section, a.components
    ))
}

/// Largest VTK file the check reads (bytes).
pub const MAX_VTK_BYTES: u64 = 1 << 32;

/// Read and check one dataset file; errors are `"FILE: what is wrong"`.
pub fn check_appended_file(path: &Path) -> Result<AppendedSummary, String> {
    let bytes = crate::io::read_capped(path, MAX_VTK_BYTES).map_err(|e| e.to_string())?;
    check_appended_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// The `(timestep, file)` entries of a `.pvd`; errors are
/// `"FILE: what is wrong"` (not UTF-8, no closing `</VTKFile>`, a
/// `DataSet` without a numeric `timestep` or a `file`).
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, String)>, String> {
    let fail = |what: String| format!("{}: {what}", path.display());
    let bytes = crate::io::read_capped(path, MAX_VTK_BYTES).map_err(|e| e.to_string())?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| fail(format!("not UTF-8 text ({e}): corrupted")))?;
    if !text.contains("type=\"Collection\"") || !text.trim_end().ends_with("</VTKFile>") {
        return Err(fail(
            "not a complete VTK Collection (no type=\"Collection\" or no closing </VTKFile>)"
                .into(),
        ));
    }
    let mut steps = Vec::new();
    for (k, tag) in text
        .split('<')
        .filter(|t| t.starts_with("DataSet "))
        .enumerate()
    {
        let time = attribute(tag, "timestep")
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| fail(format!("DataSet {k} has no numeric timestep")))?;
        let file =
            attribute(tag, "file").ok_or_else(|| fail(format!("DataSet {k} has no file")))?;
        steps.push((time, file.to_owned()));
    }
    Ok(steps)
}
