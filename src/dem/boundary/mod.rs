//! Boundaries of an RVE: planar walls and applied loads (and, later, the
//! periodic cell).

pub mod load;
pub mod wall;
