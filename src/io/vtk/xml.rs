//! The VTK XML core: data arrays, cell arrays, and the two dataset writers
//! (`PolyData` → `.vtp`, `UnstructuredGrid` → `.vtu`) with raw appended data.
//!
//! File layout (VTK XML file format, version 1.0):
//!
//! ```text
//! <VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">
//!   <PolyData><Piece NumberOfPoints=".." ...>
//!     <PointData> <DataArray type="Float64" Name="radius" NumberOfComponents="1"
//!                            format="appended" offset="0"/> ... </PointData>
//!     <CellData> ... </CellData>
//!     <Points> <DataArray type="Float64" NumberOfComponents="3" .../> </Points>
//!     <Verts> <DataArray type="Int64" Name="connectivity" .../>
//!             <DataArray type="Int64" Name="offsets" .../> </Verts> ...
//!   </Piece></PolyData>
//!   <AppendedData encoding="raw">_BLOCK BLOCK ...</AppendedData>
//! </VTKFile>
//! ```
//!
//! Each BLOCK is a little-endian `UInt64` byte count followed by the raw
//! little-endian values; an array's `offset` is the position of its block
//! counted from the byte after the `_`. Cell `offsets` are, as in VTK XML
//! version 1.0, the *end* index of each cell in `connectivity` (one entry per
//! cell, no leading zero).

use crate::io::atomic::write_atomic;
use crate::io::error::{IoError, Result};
use nalgebra::{Matrix3, Vector3};
use std::io::Write;
use std::path::Path;

/// The values of a data array, in one of the VTK scalar types we write.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// VTK `Float64`.
    Float64(Vec<f64>),
    /// VTK `Int32`.
    Int32(Vec<i32>),
    /// VTK `Int64`.
    Int64(Vec<i64>),
    /// VTK `UInt8`.
    UInt8(Vec<u8>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Self::Float64(v) => v.len(),
            Self::Int32(v) => v.len(),
            Self::Int64(v) => v.len(),
            Self::UInt8(v) => v.len(),
        }
    }

    fn vtk_type(&self) -> &'static str {
        match self {
            Self::Float64(_) => "Float64",
            Self::Int32(_) => "Int32",
            Self::Int64(_) => "Int64",
            Self::UInt8(_) => "UInt8",
        }
    }

    fn append_le_bytes(&self, blob: &mut Vec<u8>) {
        match self {
            Self::Float64(v) => v
                .iter()
                .for_each(|x| blob.extend_from_slice(&x.to_le_bytes())),
            Self::Int32(v) => v
                .iter()
                .for_each(|x| blob.extend_from_slice(&x.to_le_bytes())),
            Self::Int64(v) => v
                .iter()
                .for_each(|x| blob.extend_from_slice(&x.to_le_bytes())),
            Self::UInt8(v) => blob.extend_from_slice(v),
        }
    }
}

/// A named point-data or cell-data array with 1, 3 or 9 components per
/// tuple (scalar, vector, tensor), stored tuple after tuple.
#[derive(Debug, Clone, PartialEq)]
pub struct DataArray {
    /// Array name as shown by ParaView (e.g. `"radius"`, `"force"`).
    pub name: String,
    /// Components per tuple: 1, 3 or 9.
    pub components: usize,
    /// `components × tuples` values.
    pub values: Values,
}

impl DataArray {
    /// One `Float64` per tuple.
    pub fn scalars(name: &str, values: &[f64]) -> Self {
        Self::new(name, 1, Values::Float64(values.to_vec()))
    }

    /// One `Int32` per tuple (e.g. coordination numbers).
    pub fn scalars_i32(name: &str, values: &[i32]) -> Self {
        Self::new(name, 1, Values::Int32(values.to_vec()))
    }

    /// One `Int64` per tuple (e.g. particle ids).
    pub fn scalars_i64(name: &str, values: &[i64]) -> Self {
        Self::new(name, 1, Values::Int64(values.to_vec()))
    }

    /// One `UInt8` per tuple (e.g. flags).
    pub fn scalars_u8(name: &str, values: &[u8]) -> Self {
        Self::new(name, 1, Values::UInt8(values.to_vec()))
    }

    /// Three `Float64` per tuple (x, y, z).
    pub fn vectors(name: &str, values: &[Vector3<f64>]) -> Self {
        let flat = values.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
        Self::new(name, 3, Values::Float64(flat))
    }

    /// Nine `Float64` per tuple in **row-major** order
    /// (xx, xy, xz, yx, yy, yz, zx, zy, zz), the order of ParaView's
    /// component labels `_XX, _XY, …`. For a stress tensor σ this puts σ_ij at
    /// component 3i + j.
    pub fn tensors(name: &str, values: &[Matrix3<f64>]) -> Self {
        let flat = values
            .iter()
            .flat_map(|m| {
                [
                    m[(0, 0)],
                    m[(0, 1)],
                    m[(0, 2)],
                    m[(1, 0)],
                    m[(1, 1)],
                    m[(1, 2)],
                    m[(2, 0)],
                    m[(2, 1)],
                    m[(2, 2)],
                ]
            })
            .collect();
        Self::new(name, 9, Values::Float64(flat))
    }

    /// An array of `components` values per tuple taken from `values`.
    pub fn new(name: &str, components: usize, values: Values) -> Self {
        Self {
            name: name.to_owned(),
            components,
            values,
        }
    }

    /// Number of tuples (values / components).
    pub fn tuples(&self) -> usize {
        self.values.len() / self.components.max(1)
    }
}

/// Cell topology in VTK's flat form: the point ids of all cells one after
/// the other, and the end position of each cell in that list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CellArray {
    /// Point ids of all cells, concatenated.
    pub connectivity: Vec<i64>,
    /// `offsets[k]` = one past the last entry of cell k in `connectivity`.
    pub offsets: Vec<i64>,
}

impl CellArray {
    /// Append one cell with the given point ids.
    pub fn push(&mut self, point_ids: &[usize]) {
        self.connectivity
            .extend(point_ids.iter().map(|&i| i as i64));
        self.offsets.push(self.connectivity.len() as i64);
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// True when there is no cell.
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    /// One vertex cell per point `0..n` (a point cloud).
    pub fn vertices(n: usize) -> Self {
        Self {
            connectivity: (0..n as i64).collect(),
            offsets: (1..=n as i64).collect(),
        }
    }
}

/// A `PolyData` dataset (`.vtp`): points, vertex/line/polygon cells and
/// their arrays. VTK orders the cell data of a `PolyData` as all verts, then
/// all lines, then all polygons.
#[derive(Debug, Clone, Default)]
pub struct PolyData<'a> {
    /// Point coordinates (m).
    pub points: &'a [Vector3<f64>],
    /// Vertex cells.
    pub verts: CellArray,
    /// Polyline cells.
    pub lines: CellArray,
    /// Polygon cells.
    pub polys: CellArray,
    /// One tuple per point.
    pub point_data: &'a [DataArray],
    /// One tuple per cell (verts, then lines, then polys).
    pub cell_data: &'a [DataArray],
}

/// An `UnstructuredGrid` dataset (`.vtu`).
#[derive(Debug, Clone)]
pub struct UnstructuredGrid<'a> {
    /// Node coordinates (m).
    pub points: &'a [Vector3<f64>],
    /// Cells, nodes in VTK order.
    pub cells: CellArray,
    /// VTK cell type of each cell (12 hex8, 25 hex20, 10 tet4, 24 tet10, …).
    pub cell_types: Vec<u8>,
    /// One tuple per node.
    pub point_data: &'a [DataArray],
    /// One tuple per cell.
    pub cell_data: &'a [DataArray],
}

/// Write a `.vtp` file atomically (temporary name, then rename).
pub fn write_vtp(path: &Path, data: &PolyData<'_>) -> Result<()> {
    let n_cells = data.verts.len() + data.lines.len() + data.polys.len();
    check_arrays(path, "point", data.point_data, data.points.len())?;
    check_arrays(path, "cell", data.cell_data, n_cells)?;
    for cells in [&data.verts, &data.lines, &data.polys] {
        check_cells(path, cells, data.points.len())?;
    }
    let mut doc = Document::new("PolyData");
    doc.line(&format!(
        "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        data.points.len(),
        data.verts.len(),
        data.lines.len(),
        data.polys.len()
    ));
    doc.attribute_section("PointData", data.point_data);
    doc.attribute_section("CellData", data.cell_data);
    doc.points(data.points);
    for (tag, cells) in [
        ("Verts", &data.verts),
        ("Lines", &data.lines),
        ("Polys", &data.polys),
    ] {
        doc.line(&format!("<{tag}>"));
        doc.cell_arrays(cells);
        doc.line(&format!("</{tag}>"));
    }
    doc.line("</Piece>");
    doc.write(path)
}

/// Write a `.vtu` file atomically (temporary name, then rename).
pub fn write_vtu(path: &Path, grid: &UnstructuredGrid<'_>) -> Result<()> {
    if grid.cell_types.len() != grid.cells.len() {
        return Err(IoError::invalid(
            path,
            format!(
                "{} cell types for {} cells",
                grid.cell_types.len(),
                grid.cells.len()
            ),
        ));
    }
    check_arrays(path, "point", grid.point_data, grid.points.len())?;
    check_arrays(path, "cell", grid.cell_data, grid.cells.len())?;
    check_cells(path, &grid.cells, grid.points.len())?;
    let mut doc = Document::new("UnstructuredGrid");
    doc.line(&format!(
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        grid.points.len(),
        grid.cells.len()
    ));
    doc.attribute_section("PointData", grid.point_data);
    doc.attribute_section("CellData", grid.cell_data);
    doc.points(grid.points);
    doc.line("<Cells>");
    doc.cell_arrays(&grid.cells);
    doc.block(Some("types"), 1, "UInt8", |blob| {
        blob.extend_from_slice(&grid.cell_types);
    });
    doc.line("</Cells>");
    doc.line("</Piece>");
    doc.write(path)
}

/// Every array must have a valid component count, one tuple per
/// point/cell, and a unique non-empty name.
fn check_arrays(path: &Path, kind: &str, arrays: &[DataArray], tuples: usize) -> Result<()> {
    for (k, a) in arrays.iter().enumerate() {
        if a.name.is_empty() || arrays[..k].iter().any(|b| b.name == a.name) {
            return Err(IoError::invalid(
                path,
                format!("{kind} data array name {:?} is empty or repeated", a.name),
            ));
        }
        if !matches!(a.components, 1 | 3 | 9) {
            return Err(IoError::invalid(
                path,
                format!(
                    "{kind} data array {:?} has {} components; expected 1, 3 or 9",
                    a.name, a.components
                ),
            ));
        }
        if a.values.len() != a.components * tuples {
            return Err(IoError::invalid(
                path,
                format!(
                    "{kind} data array {:?} has {} values; expected {} ({} {kind}s × {} components)",
                    a.name,
                    a.values.len(),
                    a.components * tuples,
                    tuples,
                    a.components
                ),
            ));
        }
    }
    Ok(())
}

/// Every point id of every cell must exist.
fn check_cells(path: &Path, cells: &CellArray, n_points: usize) -> Result<()> {
    match cells
        .connectivity
        .iter()
        .find(|&&i| i < 0 || i as usize >= n_points)
    {
        Some(bad) => Err(IoError::invalid(
            path,
            format!("cell refers to point {bad}, but there are {n_points} points"),
        )),
        None => Ok(()),
    }
}

/// The XML text under construction and the appended binary blob.
struct Document {
    kind: &'static str,
    xml: String,
    blob: Vec<u8>,
}

impl Document {
    fn new(kind: &'static str) -> Self {
        let mut xml = String::from("<?xml version=\"1.0\"?>\n");
        xml.push_str(&format!(
            "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" \
             header_type=\"UInt64\">\n<{kind}>\n"
        ));
        Self {
            kind,
            xml,
            blob: Vec::new(),
        }
    }

    fn line(&mut self, text: &str) {
        self.xml.push_str(text);
        self.xml.push('\n');
    }

    /// Declare an appended array of `vtk_type` and append its block
    /// (UInt64 byte count, then the raw values written by `fill`).
    fn block<F: FnOnce(&mut Vec<u8>)>(
        &mut self,
        name: Option<&str>,
        components: usize,
        vtk_type: &str,
        fill: F,
    ) {
        let name_attr = name
            .map(|n| format!(" Name=\"{}\"", escape_xml(n)))
            .unwrap_or_default();
        self.line(&format!(
            "<DataArray type=\"{vtk_type}\"{name_attr} NumberOfComponents=\"{components}\" \
             format=\"appended\" offset=\"{}\"/>",
            self.blob.len()
        ));
        let start = self.blob.len();
        self.blob.extend_from_slice(&0u64.to_le_bytes());
        fill(&mut self.blob);
        let bytes = (self.blob.len() - start - 8) as u64;
        self.blob[start..start + 8].copy_from_slice(&bytes.to_le_bytes());
    }

    fn array(&mut self, name: Option<&str>, components: usize, values: &Values) {
        self.block(name, components, values.vtk_type(), |blob| {
            values.append_le_bytes(blob);
        });
    }

    fn ids(&mut self, name: &str, ids: &[i64]) {
        self.block(Some(name), 1, "Int64", |blob| {
            ids.iter()
                .for_each(|x| blob.extend_from_slice(&x.to_le_bytes()));
        });
    }

    fn attribute_section(&mut self, tag: &str, arrays: &[DataArray]) {
        self.line(&format!("<{tag}>"));
        for a in arrays {
            self.array(Some(&a.name), a.components, &a.values);
        }
        self.line(&format!("</{tag}>"));
    }

    fn points(&mut self, points: &[Vector3<f64>]) {
        self.line("<Points>");
        self.block(Some("Points"), 3, "Float64", |blob| {
            for x in points.iter().flat_map(|p| [p.x, p.y, p.z]) {
                blob.extend_from_slice(&x.to_le_bytes());
            }
        });
        self.line("</Points>");
    }

    fn cell_arrays(&mut self, cells: &CellArray) {
        self.ids("connectivity", &cells.connectivity);
        self.ids("offsets", &cells.offsets);
    }

    fn write(mut self, path: &Path) -> Result<()> {
        self.line(&format!("</{}>", self.kind));
        self.line("<AppendedData encoding=\"raw\">");
        let Self { xml, blob, .. } = self;
        write_atomic(path, |out| {
            out.write_all(xml.as_bytes())?;
            out.write_all(b"_")?;
            out.write_all(&blob)?;
            out.write_all(b"\n</AppendedData>\n</VTKFile>\n")
        })
    }
}

/// Escape the five XML special characters of an attribute value.
pub(crate) fn escape_xml(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}
