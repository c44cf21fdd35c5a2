//! fexdem: a multiscale FEM x DEM driver.
pub mod dem;
pub mod fem;
pub mod stress;
