//! Configuration: TOML schemas (`schema`) and their validation into typed
//! engine specs (`build`). No physics here.

pub mod build;
pub mod cell;
pub mod schema;

pub use build::{load_rve_config, RveSpec};
