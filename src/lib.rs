//! fexdem: a multiscale FEM x DEM driver.
pub mod dem;
pub mod io;
pub mod stress;
