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
//!
//! # Periodic cell
//!
//! With a [`PeriodicCell`] the grid lives in fractional coordinates
//! `s = h⁻¹ (x − origin) ∈ [0, 1)³`, `n_k = ⌊w_k / cutoff⌋` cells along
//! axis k (`w_k` the perpendicular width, `cutoff = 2 r_max + skin`), and
//! wraps around. Two points closer than the cutoff differ by less than
//! `cutoff / w_k ≤ 1 / n_k` in `s_k` (the row k of `h⁻¹` has the length
//! `1/w_k`), so they sit in neighbouring cells; the distinct cells among
//! the 27 neighbours are searched. Each candidate takes the minimum image
//! `n = −round(s_j − s_i)`, unique when every `w_k ≥ 2 cutoff` (then
//! `|Δs_k| < ½` for the image within reach); the pair is listed with its
//! shift n, branch `x_j + h n − x_i`, still sorted by (i, j) — a pair has
//! one image, so (i, j) keys the history merge even when a wrap changes n.
//!
//! The list stays valid while `2 d_max + ε cutoff < skin`, where `d_i` is
//! the non-affine displacement since the build, `x_i − [x_c + M (x_i⁰ − x_c⁰)]`
//! with `M = h h⁰⁻¹` the cell's deformation since the build, and
//! `ε = ‖M − I‖_F`: a branch vector b changes by at most
//! `2 d_max + ε |b|`, and a pair not listed had `|b⁰| ≥ r_i + r_j + skin`.

use super::boundary::periodic::PeriodicCell;
use super::integrate::DisplacementWatch;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Candidate pairs, sorted by (i, j) with i < j.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct NeighbourList {
    pub pair_i: Vec<u32>,
    pub pair_j: Vec<u32>,
    /// Image shift n of each pair in a periodic cell (branch
    /// `x_j + h n − x_i`); empty without a cell.
    pub pair_shift: Vec<[i32; 3]>,
    /// Positions at the last build, for the displacement criterion.
    reference_position: Vec<Vector3<f64>>,
    /// The periodic cell at the last build (`None` without a cell).
    reference_cell: Option<PeriodicCell>,
    /// Broad-phase cutoff `2 r_max + skin` of the last periodic build (m).
    reference_cutoff: f64,
    /// Verlet skin (m).
    pub skin: f64,
    /// Number of builds so far (for reports).
    pub builds: u64,
    /// Re-sort the particles along the space-filling curve before every
    /// `sort_every`-th build, the first included (`[run] sort_every`;
    /// 0: never). See `DemSystem::resort`.
    pub sort_every: u64,
    /// The list indexed by particle (rebuilt with it, not serialised):
    /// the pairs in which particle m is the first body are
    /// `first_pair[m]..first_pair[m + 1]` (the list is sorted by i), those
    /// in which it is the second body are
    /// `second_pairs[second_start[m]..second_start[m + 1]]`, ascending.
    #[serde(skip)]
    first_pair: Vec<u32>,
    #[serde(skip)]
    second_start: Vec<u32>,
    #[serde(skip)]
    second_pairs: Vec<u32>,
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

    /// The list re-sorting the particles before every `builds`-th build
    /// (0: never), see [`NeighbourList::sort_every`].
    pub fn sorting_every(self, builds: u64) -> Self {
        NeighbourList {
            sort_every: builds,
            ..self
        }
    }

    /// The positions of the last build (m), from which no particle has
    /// moved more than half the skin while [`Self::needs_rebuild`] is false.
    pub fn reference_positions(&self) -> &[Vector3<f64>] {
        &self.reference_position
    }

    /// True when some particle has moved more than half the skin since the
    /// last build (or the list was never built).
    pub fn needs_rebuild(&self, position: &[Vector3<f64>]) -> bool {
        let Some(watch) = self.displacement_watch(position.len()) else {
            return true;
        };
        position
            .par_iter()
            .zip(watch.reference.par_iter())
            .any(|(x, x0)| (x - x0).norm_squared() > watch.limit_squared)
    }

    /// The bound [`Self::needs_rebuild`] tests, for a drift of `n`
    /// particles to test while it moves them (`integrate::drift_watched`);
    /// `None` when the list must be rebuilt anyway (never built, other
    /// particles, a periodic build).
    pub fn displacement_watch(&self, n: usize) -> Option<DisplacementWatch<'_>> {
        (self.reference_position.len() == n && self.reference_cell.is_none()).then(|| {
            DisplacementWatch {
                reference: &self.reference_position,
                limit_squared: 0.25 * self.skin * self.skin,
            }
        })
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
        self.pair_shift.clear();
        self.reference_position.clear();
        self.reference_position.extend_from_slice(position);
        self.reference_cell = None;
        self.first_pair.clear();
        self.index_by_particle(position.len());
        self.builds += 1;
    }

    /// True when the periodic list must be rebuilt (module doc): never
    /// built, built without the cell, or `2 d_max + ε cutoff ≥ skin`.
    pub fn needs_rebuild_periodic(&self, position: &[Vector3<f64>], cell: &PeriodicCell) -> bool {
        let Some(reference) = &self.reference_cell else {
            return true;
        };
        if self.reference_position.len() != position.len() {
            return true;
        }
        let map = cell.h * reference.inverse();
        let strain = (map - Matrix3::identity()).norm();
        let margin = self.skin - strain * self.reference_cutoff;
        if margin <= 0.0 {
            return true;
        }
        let limit = 0.25 * margin * margin;
        let (centre, centre0) = (cell.centre(), reference.centre());
        position
            .par_iter()
            .zip(self.reference_position.par_iter())
            .any(|(x, x0)| (x - (centre + map * (x0 - centre0))).norm_squared() >= limit)
    }

    /// Rebuild the list for positions inside the periodic cell (wrap them
    /// first, [`PeriodicCell::wrap_all`]). Fails when the cell is too thin
    /// for a unique minimum image.
    pub fn build_periodic(
        &mut self,
        position: &[Vector3<f64>],
        radius: &[f64],
        cell: &PeriodicCell,
    ) -> Result<(), String> {
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let cutoff = 2.0 * r_max + self.skin;
        cell.check_thickness(cutoff)?;
        let grid = FractionalGrid::new(position, cell, cutoff);
        let skin = self.skin;
        type Chunk = (Vec<u32>, Vec<u32>, Vec<[i32; 3]>);
        let chunks: Vec<Chunk> = (0..position.len())
            .collect::<Vec<_>>()
            .par_chunks(BUILD_CHUNK)
            .map(|chunk| {
                let (mut pi, mut pj, mut ps) = (Vec::new(), Vec::new(), Vec::new());
                let mut found: Vec<(u32, [i32; 3])> = Vec::new();
                for &i in chunk {
                    found.clear();
                    let si = grid.fractional[i];
                    grid.for_each_near(&si, |j| {
                        if j <= i {
                            return;
                        }
                        let ds = grid.fractional[j] - si;
                        let shift = ds.map(|c| -c.round());
                        let branch = cell.h * (ds + shift);
                        let reach = radius[i] + radius[j] + skin;
                        if branch.norm_squared() < reach * reach {
                            found.push((j as u32, [0, 1, 2].map(|k| shift[k] as i32)));
                        }
                    });
                    found.sort_unstable();
                    pi.extend(std::iter::repeat_n(i as u32, found.len()));
                    pj.extend(found.iter().map(|f| f.0));
                    ps.extend(found.iter().map(|f| f.1));
                }
                (pi, pj, ps)
            })
            .collect();
        self.pair_i.clear();
        self.pair_j.clear();
        self.pair_shift.clear();
        for (pi, pj, ps) in chunks {
            self.pair_i.extend(pi);
            self.pair_j.extend(pj);
            self.pair_shift.extend(ps);
        }
        self.reference_position.clear();
        self.reference_position.extend_from_slice(position);
        self.reference_cell = Some(cell.clone());
        self.reference_cutoff = cutoff;
        self.first_pair.clear();
        self.index_by_particle(position.len());
        self.builds += 1;
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.pair_i.len()
    }

    /// Forget all pairs (and the particle index).
    pub fn clear_pairs(&mut self) {
        self.pair_i.clear();
        self.pair_j.clear();
        self.pair_shift.clear();
        self.first_pair.clear();
        self.second_start.clear();
        self.second_pairs.clear();
    }

    /// True when the particle index matches this list for `n` particles.
    pub fn is_indexed(&self, n: usize) -> bool {
        self.first_pair.len() == n + 1
            && self.first_pair[n] as usize == self.pair_i.len()
            && self.second_pairs.len() == self.pair_i.len()
    }

    /// Index the list by particle for `n` particles (a counting sort of
    /// the pairs by their second body), unless the index is current.
    pub fn index_by_particle(&mut self, n: usize) {
        let pairs = self.pair_i.len();
        if self.is_indexed(n) {
            return;
        }
        self.first_pair.clear();
        self.first_pair.resize(n + 1, 0);
        self.second_start.clear();
        self.second_start.resize(n + 1, 0);
        for (&i, &j) in self.pair_i.iter().zip(&self.pair_j) {
            self.first_pair[i as usize + 1] += 1;
            self.second_start[j as usize + 1] += 1;
        }
        for m in 0..n {
            self.first_pair[m + 1] += self.first_pair[m];
            self.second_start[m + 1] += self.second_start[m];
        }
        // Filling in list order keeps every particle's pairs ascending.
        let mut next = self.second_start.clone();
        self.second_pairs.clear();
        self.second_pairs.resize(pairs, 0);
        for (k, &j) in self.pair_j.iter().enumerate() {
            self.second_pairs[next[j as usize] as usize] = k as u32;
            next[j as usize] += 1;
        }
    }

    /// The pairs (list indices) in which particle m is the first body
    /// (needs [`Self::index_by_particle`]).
    #[inline]
    pub fn pairs_as_first(&self, m: usize) -> std::ops::Range<usize> {
        self.first_pair[m] as usize..self.first_pair[m + 1] as usize
    }

    /// The list index of particle m's first pair as first body, or of the
    /// next particle's when it has none; `m = n` gives the list's length
    /// (needs [`Self::index_by_particle`]).
    #[inline]
    pub fn first_pair(&self, m: usize) -> usize {
        self.first_pair[m] as usize
    }

    /// How many particles have all their pairs before list index `done`
    /// (needs [`Self::index_by_particle`]): the list is sorted by the first
    /// particle and i < j in every pair, so particle m's pairs as second
    /// body come before its pairs as first body, and m is complete once
    /// its range as first body ends at or before `done`.
    #[inline]
    pub fn particles_done(&self, done: usize) -> usize {
        self.first_pair[1..].partition_point(|&end| end as usize <= done)
    }

    /// The highest particle index in the pairs `range` (list indices,
    /// not empty): the largest second body, as i < j in every pair.
    #[inline]
    pub fn last_particle_of(&self, range: std::ops::Range<usize>) -> usize {
        self.pair_j[range].iter().copied().max().unwrap_or(0) as usize
    }

    /// The pairs (list indices, ascending) in which particle m is the
    /// second body (needs [`Self::index_by_particle`]).
    #[inline]
    pub fn pairs_as_second(&self, m: usize) -> &[u32] {
        &self.second_pairs[self.second_start[m] as usize..self.second_start[m + 1] as usize]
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

/// A wrapping grid over the fractional coordinates of a periodic cell.
struct FractionalGrid {
    /// `s_i ∈ [0, 1)³` of every particle.
    fractional: Vec<Vector3<f64>>,
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c+1]` indexes `members` for cell c.
    cell_start: Vec<u32>,
    members: Vec<u32>,
}

impl FractionalGrid {
    fn new(position: &[Vector3<f64>], cell: &PeriodicCell, cutoff: f64) -> FractionalGrid {
        let h_inv = cell.inverse();
        let fractional: Vec<Vector3<f64>> = position
            .iter()
            .map(|x| cell.fractional_with(&h_inv, x))
            .collect();
        let widths = cell.widths();
        let mut dims = [0, 1, 2].map(|k| ((widths[k] / cutoff).floor() as usize).max(1));
        // Keep the grid at most a few cells per particle for sparse cells
        // (coarser cells stay correct: they are only wider than the cutoff).
        let max_cells = (8 * position.len()).max(64);
        while dims.iter().product::<usize>() > max_cells {
            let k = (0..3).max_by_key(|&k| dims[k]).unwrap_or(0);
            dims[k] = (dims[k] / 2).max(1);
        }
        let n_cells = dims[0] * dims[1] * dims[2];
        let mut grid = FractionalGrid {
            fractional,
            dims,
            cell_start: vec![0; n_cells + 1],
            members: vec![0; position.len()],
        };
        let cell_of: Vec<usize> = grid.fractional.iter().map(|s| grid.cell_index(s)).collect();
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

    /// Grid coordinates of s (wrapped, so a point at s = 1 − ε or slightly
    /// outside lands in a valid cell).
    fn cell_coords(&self, s: &Vector3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let n = self.dims[k] as f64;
            let c = (s[k] - s[k].floor()) * n;
            (c.floor().max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    fn cell_index(&self, s: &Vector3<f64>) -> usize {
        let [i, j, k] = self.cell_coords(s);
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// The distinct cells c − 1, c, c + 1 (mod n) along one axis.
    fn around(c: usize, n: usize) -> ([usize; 3], usize) {
        match n {
            1 => ([0, 0, 0], 1),
            2 => ([0, 1, 0], 2),
            _ => ([(c + n - 1) % n, c, (c + 1) % n], 3),
        }
    }

    /// Call `visit(j)` once for every particle in the distinct cells
    /// around s.
    #[inline]
    fn for_each_near(&self, s: &Vector3<f64>, mut visit: impl FnMut(usize)) {
        let c = self.cell_coords(s);
        let (xs, nx) = Self::around(c[0], self.dims[0]);
        let (ys, ny) = Self::around(c[1], self.dims[1]);
        let (zs, nz) = Self::around(c[2], self.dims[2]);
        for &a in &xs[..nx] {
            for &b in &ys[..ny] {
                for &z in &zs[..nz] {
                    let cell = (a * self.dims[1] + b) * self.dims[2] + z;
                    let (start, end) = (
                        self.cell_start[cell] as usize,
                        self.cell_start[cell + 1] as usize,
                    );
                    for &m in &self.members[start..end] {
                        visit(m as usize);
                    }
                }
            }
        }
    }
}
