//! VTK XML output for ParaView: `.vtp` (particles, contacts, walls, point
//! clouds), `.vtu` (FE meshes) and `.pvd` (time series).
//!
//! Why a small writer of our own rather than `vtkio`: `vtkio 0.7.0-rc2`
//! writes binary data only inline and base64-encoded (a third larger than
//! raw, and slow to decode) and cannot write `.pvd` collections. This writer
//! uses raw appended binary (`format="appended"`, `encoding="raw"`,
//! `header_type="UInt64"`, little-endian), the most compact uncompressed
//! form VTK reads, and writes each file under a temporary name before
//! renaming it. The format is checked by the real VTK reader (Debian
//! `python3-vtk9`) and by `meshio` in `tests/io_vtk.rs`.

pub mod check;
mod dem;
mod mesh;
mod pvd;
mod series;
mod xml;

pub use dem::{
    orientation_tensor, write_contacts_vtp, write_particles_vtp, write_point_cloud_vtp,
    write_walls_vtp, ParticleFrame,
};
pub use mesh::{
    gauss_average, write_mesh_vtu, CellType, MeshCell, HEX20_GMSH_TO_VTK, TET10_GMSH_TO_VTK,
};
pub use pvd::Pvd;
pub use series::Series;
pub use xml::{write_vtp, write_vtu, CellArray, DataArray, PolyData, UnstructuredGrid, Values};
