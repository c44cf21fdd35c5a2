//! Finite-element meshes as `.vtu`: the four 3-D element types of fexdem,
//! their VTK cell type ids, and the node-order conversion from Gmsh.
//!
//! Gmsh and VTK number the 8 corners of a hexahedron and the 4 corners of a
//! tetrahedron the same way; they differ in the mid-edge nodes of the
//! quadratic elements (Gmsh manual, "Node ordering"; VTK
//! `vtkQuadraticHexahedron`, `vtkQuadraticTetra`):
//!
//! | edge (corners) | Gmsh hex20 | VTK hex20 |
//! |---|---|---|
//! | 0–1 | 8  | 8  |
//! | 1–2 | 11 | 9  |
//! | 2–3 | 13 | 10 |
//! | 3–0 | 9  | 11 |
//! | 4–5 | 16 | 12 |
//! | 5–6 | 18 | 13 |
//! | 6–7 | 19 | 14 |
//! | 7–4 | 17 | 15 |
//! | 0–4 | 10 | 16 |
//! | 1–5 | 12 | 17 |
//! | 2–6 | 14 | 18 |
//! | 3–7 | 15 | 19 |
//!
//! Gmsh numbers the hex20 edges by their lowest corner first, VTK goes
//! round the bottom face, then the top face, then the vertical edges.
//! For tet10, Gmsh node 8 (0-based) sits on edge 2–3 and node 9 on edge 1–3;
//! VTK has them the other way round (8 on 1–3, 9 on 2–3): a swap of the last
//! two nodes ("nodes 9 and 10" in Gmsh's 1-based numbering). meshio uses
//! the same two permutations (`meshio/gmsh/common.py`,
//! `_gmsh_to_meshio_order`; meshio's order is VTK's).

use super::xml::{write_vtu, CellArray, DataArray, UnstructuredGrid};
use crate::io::error::{IoError, Result};
use nalgebra::Vector3;
use std::path::Path;

/// `VTK[i] = Gmsh[HEX20_GMSH_TO_VTK[i]]` for the 20-node hexahedron.
pub const HEX20_GMSH_TO_VTK: [usize; 20] = [
    0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 13, 9, 16, 18, 19, 17, 10, 12, 14, 15,
];

/// `VTK[i] = Gmsh[TET10_GMSH_TO_VTK[i]]` for the 10-node tetrahedron.
pub const TET10_GMSH_TO_VTK: [usize; 10] = [0, 1, 2, 3, 4, 5, 6, 7, 9, 8];

/// The 3-D finite elements fexdem writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellType {
    /// 8-node trilinear hexahedron (`VTK_HEXAHEDRON` = 12, Gmsh type 5).
    Hex8,
    /// 20-node serendipity hexahedron (`VTK_QUADRATIC_HEXAHEDRON` = 25, Gmsh type 17).
    Hex20,
    /// 4-node linear tetrahedron (`VTK_TETRA` = 10, Gmsh type 4).
    Tet4,
    /// 10-node quadratic tetrahedron (`VTK_QUADRATIC_TETRA` = 24, Gmsh type 11).
    Tet10,
}

impl CellType {
    /// The VTK cell type id.
    pub fn vtk_id(self) -> u8 {
        match self {
            Self::Hex8 => 12,
            Self::Hex20 => 25,
            Self::Tet4 => 10,
            Self::Tet10 => 24,
        }
    }

    /// Number of nodes of the element.
    pub fn node_count(self) -> usize {
        match self {
            Self::Hex8 => 8,
            Self::Hex20 => 20,
            Self::Tet4 => 4,
            Self::Tet10 => 10,
        }
    }

    /// The element of a Gmsh element type number, if fexdem supports it.
    pub fn from_gmsh_type(gmsh_type: u32) -> Option<Self> {
        match gmsh_type {
            5 => Some(Self::Hex8),
            17 => Some(Self::Hex20),
            4 => Some(Self::Tet4),
            11 => Some(Self::Tet10),
            _ => None,
        }
    }

    /// Reorder the nodes of one element from Gmsh order to VTK order
    /// (identity for the linear elements; see the module table).
    /// Returns `None` when `gmsh_nodes` does not have [`node_count`](Self::node_count) entries.
    pub fn gmsh_to_vtk(self, gmsh_nodes: &[usize]) -> Option<Vec<usize>> {
        if gmsh_nodes.len() != self.node_count() {
            return None;
        }
        Some(match self {
            Self::Hex20 => HEX20_GMSH_TO_VTK.iter().map(|&g| gmsh_nodes[g]).collect(),
            Self::Tet10 => TET10_GMSH_TO_VTK.iter().map(|&g| gmsh_nodes[g]).collect(),
            Self::Hex8 | Self::Tet4 => gmsh_nodes.to_vec(),
        })
    }
}

/// One element of a mesh to be written, its nodes already in **VTK** order
/// (use [`CellType::gmsh_to_vtk`] on Gmsh connectivity).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshCell {
    /// Element type.
    pub kind: CellType,
    /// Node indices into the node list, VTK order.
    pub nodes: Vec<usize>,
}

/// Write `mesh_NNNN.vtu`: nodes, cells, point data (one tuple per node,
/// e.g. `displacement`) and cell data (one tuple per cell, e.g. `stress`
/// as a 9-component tensor, `p`, `q`, `rai`).
pub fn write_mesh_vtu(
    path: &Path,
    nodes: &[Vector3<f64>],
    cells: &[MeshCell],
    point_data: &[DataArray],
    cell_data: &[DataArray],
) -> Result<()> {
    let mut topology = CellArray::default();
    let mut cell_types = Vec::with_capacity(cells.len());
    for (k, cell) in cells.iter().enumerate() {
        if cell.nodes.len() != cell.kind.node_count() {
            return Err(IoError::invalid(
                path,
                format!(
                    "cell {k} ({:?}) has {} nodes; expected {}",
                    cell.kind,
                    cell.nodes.len(),
                    cell.kind.node_count()
                ),
            ));
        }
        topology.push(&cell.nodes);
        cell_types.push(cell.kind.vtk_id());
    }
    let grid = UnstructuredGrid {
        points: nodes,
        cells: topology,
        cell_types,
        point_data,
        cell_data,
    };
    write_vtu(path, &grid)
}

/// Volume average over one element of a Gauss-point field, for the cell
/// data of a `.vtu`: `ā = Σ_g V_g a_g / Σ_g V_g`, with `V_g = w_g det J_g` the
/// volume the Gauss point g represents (quadrature weight × Jacobian
/// determinant, m³). This is the quadrature of `(1/V_e) ∫_e a dV`. Works for
/// scalars (`f64`) and tensors (`Matrix3<f64>`). `None` when there is no
/// Gauss point, the lengths differ, or the total volume is not positive.
pub fn gauss_average<T>(values: &[T], volumes: &[f64]) -> Option<T>
where
    T: Copy + std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
{
    let total: f64 = volumes.iter().sum();
    if values.len() != volumes.len() || total <= 0.0 {
        return None;
    }
    values
        .iter()
        .zip(volumes)
        .map(|(&a, &v)| a * v)
        .reduce(|x, y| x + y)
        .map(|sum| sum * (1.0 / total))
}
