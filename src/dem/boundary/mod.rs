//! Boundaries of an RVE: planar walls, applied loads and the periodic cell.

pub mod load;
pub mod near_walls;
pub mod periodic;
pub mod wall;
