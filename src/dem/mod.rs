//! The discrete-element RVE engine: spheres and tri-axial ellipsoids
//! with Hertz–Mindlin contacts, walls and loads, central-difference time
//! integration. Knows nothing of FEM.

pub mod boundary;
pub mod broadphase;
pub mod consistency;
pub mod contact;
pub mod ellipsoid;
pub mod energy;
pub mod integrate;
pub(crate) mod lanes;
pub mod material;
pub mod packing;
pub(crate) mod pair_lanes;
pub(crate) mod pair_loop;
#[cfg(target_arch = "x86_64")]
pub(crate) mod pair_sieve;
pub mod particles;
pub mod scenario;
pub mod shape;
pub mod snapshot;
pub mod stability;
pub mod system;
pub mod timestep;
pub mod workers;
