//! Broad phase: a uniform cell grid (counting sort of particles into cells)
//! that builds a Verlet neighbour list of candidate pairs with a skin.
//!
//! A pair (i, j), i < j, is listed when `|x_j − x_i| < r_i + r_j + skin`.
//! The list stays valid while no particle has moved more than `skin / 2`
//! since the build (two particles approaching each other then close at most
//! one skin). Cells have the side `2 r_max + skin`, so only the 27
//! neighbouring cells are searched: the build costs O(N) and the list holds
//! O(N) pairs. Pairs are sorted by (i, j) whatever the thread count, which
//! makes the force accumulation order, and so the results, deterministic,
//! and lets contact history be carried over by a linear merge.

use nalgebra::Vector3;
use rayon::prelude::*;

/// Candidate pairs, sorted by (i, j) with i < j.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct NeighbourList {
    pub pair_i: Vec<u32>,
    pub pair_j: Vec<u32>,
    /// Positions at the last build, for the displacement criterion.
    reference_position: Vec<Vector3<f64>>,
    /// Verlet skin (m).
    pub skin: f64,
    /// Number of builds so far (for reports).
    pub builds: u64,
}

/// Particles per parallel task when building.
const BUILD_CHUNK: usize = 512;

impl NeighbourList {
    pub fn new(skin: f64) -> Self {
        NeighbourList {
            skin,
            ..Default::default()
        }
    }

    /// True when some particle has moved more than half the skin since the
    /// last build (or the list was never built).
    pub fn needs_rebuild(&self, position: &[Vector3<f64>]) -> bool {
        if self.reference_position.len() != position.len() {
            return true;
        }
        let limit = 0.25 * self.skin * self.skin;
        position
            .par_iter()
            .zip(self.reference_position.par_iter())
            .any(|(x, x0)| (x - x0).norm_squared() > limit)
    }

    /// Rebuild the list from scratch for the current positions.
    pub fn build(&mut self, position: &[Vector3<f64>], radius: &[f64]) {
        let grid = CellGrid::new(position, radius, self.skin);
        let skin = self.skin;
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..position.len())
            .collect::<Vec<_>>()
            .par_chunks(BUILD_CHUNK)
            .map(|chunk| {
                let mut pi = Vec::new();
                let mut pj = Vec::new();
                let mut found: Vec<u32> = Vec::new();
                for &i in chunk {
                    found.clear();
                    grid.for_each_near(position[i], |j| {
                        if j > i {
                            let reach = radius[i] + radius[j] + skin;
                            if (position[j] - position[i]).norm_squared() < reach * reach {
                                found.push(j as u32);
                            }
                        }
                    });
                    found.sort_unstable();
                    pi.extend(std::iter::repeat_n(i as u32, found.len()));
                    pj.extend_from_slice(&found);
                }
                (pi, pj)
            })
            .collect();
        self.pair_i.clear();
        self.pair_j.clear();
        for (pi, pj) in chunks {
            self.pair_i.extend(pi);
            self.pair_j.extend(pj);
        }
        self.reference_position.clear();
        self.reference_position.extend_from_slice(position);
        self.builds += 1;
    }

    pub fn len(&self) -> usize {
        self.pair_i.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pair_i.is_empty()
    }
}

/// A uniform grid over the bounding box of the particles.
struct CellGrid {
    origin: Vector3<f64>,
    cell_size: f64,
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c+1]` indexes `members` for cell c.
    cell_start: Vec<u32>,
    members: Vec<u32>,
}

impl CellGrid {
    fn new(position: &[Vector3<f64>], radius: &[f64], skin: f64) -> CellGrid {
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let mut lower = Vector3::repeat(f64::INFINITY);
        let mut upper = Vector3::repeat(f64::NEG_INFINITY);
        for x in position {
            lower = lower.inf(x);
            upper = upper.sup(x);
        }
        if position.is_empty() {
            lower = Vector3::zeros();
            upper = Vector3::zeros();
        }
        let extent = upper - lower;
        let mut cell_size = (2.0 * r_max + skin).max(f64::MIN_POSITIVE);
        // Keep the grid at most a few cells per particle for sparse clouds.
        let max_cells = (8 * position.len()).max(4096) as f64;
        loop {
            let cells: f64 = (0..3)
                .map(|k| (extent[k] / cell_size).floor() + 1.0)
                .product();
            if cells <= max_cells {
                break;
            }
            cell_size *= 1.5;
        }
        let dims = [0, 1, 2].map(|k| (extent[k] / cell_size).floor() as usize + 1);
        let n_cells = dims[0] * dims[1] * dims[2];
        let mut grid = CellGrid {
            origin: lower,
            cell_size,
            dims,
            cell_start: vec![0; n_cells + 1],
            members: vec![0; position.len()],
        };
        let cell_of: Vec<usize> = position.iter().map(|x| grid.cell_index(*x)).collect();
        for &c in &cell_of {
            grid.cell_start[c + 1] += 1;
        }
        for c in 0..n_cells {
            grid.cell_start[c + 1] += grid.cell_start[c];
        }
        let mut fill = grid.cell_start.clone();
        for (i, &c) in cell_of.iter().enumerate() {
            grid.members[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        grid
    }

    fn cell_coords(&self, x: Vector3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let c = ((x[k] - self.origin[k]) / self.cell_size).floor();
            (c.max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    fn cell_index(&self, x: Vector3<f64>) -> usize {
        let [i, j, k] = self.cell_coords(x);
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Call `visit(j)` for every particle in the 27 cells around `x`.
    #[inline]
    fn for_each_near(&self, x: Vector3<f64>, mut visit: impl FnMut(usize)) {
        let c = self.cell_coords(x);
        let range = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        for i in range(0) {
            for j in range(1) {
                let row = (i * self.dims[1] + j) * self.dims[2];
                let kr = range(2);
                let start = self.cell_start[row + kr.start()] as usize;
                let end = self.cell_start[row + kr.end() + 1] as usize;
                for &m in &self.members[start..end] {
                    visit(m as usize);
                }
            }
        }
    }
}
