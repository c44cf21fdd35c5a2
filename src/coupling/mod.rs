//! FE²-DEM coupling: finite-element Gauss points whose constitutive law is
//! a DEM RVE (DESIGN.md "FEM side and coupling"). `fem` knows only the
//! [`MaterialPoint`](crate::fem::MaterialPoint) trait, `rve` knows nothing
//! of FEM; this module is where they meet.
//!
//! * [`rve_point`] — [`rve_point::DemRvePoint`]: trial (clone of the
//!   committed RVE, deformed by the step's strain increment), commit,
//!   revert, checkpoint, and the three tangent kinds.
//! * [`factory`] — one consolidated RVE per `rve` material, cloned to
//!   every Gauss point.
//! * [`run`] — the driver: [`run::run_coupled`] (used by `fexdem couple`).
//! * [`checkpoint`] — whole-problem checkpoint/restart, bit-identical.
//! * `mpi` (cargo feature `mpi`) — the RVE Gauss points split over MPI
//!   ranks, bit-identical to the threaded run.
//! * [`output`], [`snapshot`] — result tables, plots, RVE particle files.

pub mod base64;
pub mod checkpoint;
pub mod factory;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod output;
pub mod run;
pub mod rve_point;
pub mod snapshot;

pub use run::{run_coupled, CoupleOptions};
