//! fexdem: a multiscale FEM × DEM driver. A coarse finite-element mesh
//! whose Gauss points hold discrete-element RVEs answering with their
//! homogenised (Bagi / modified Nicot) stress.
//!
//! Data flows one way: `config` → typed spec → `dem` state → `stress` → `io`.

pub mod cli;
pub mod config;
pub mod coupling;
pub mod dem;
pub mod error;
pub mod fem;
pub mod fuzzing;
#[cfg(target_os = "linux")]
pub mod huge_pages;
pub mod io;
pub mod rve;
pub mod stress;
