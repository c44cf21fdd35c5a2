//! The broad phase of particle–wall contacts: which walls each particle
//! may touch, kept between neighbour-list builds like a Verlet list.
//!
//! At the reference positions x₀ of the last neighbour-list build, wall w
//! (point p₀, unit normal n) is *near* particle i when its bounding sphere
//! comes within `NEAR_MARGIN · skin` of the plane: `(x₀ − p₀)·n − r < 1.25 skin`.
//! While the list is valid every particle has moved at most `skin/2` from
//! x₀ (`NeighbourList::needs_rebuild`), and while the wall has kept its
//! normal and moved at most `skin/2` along it, the signed distance of the
//! centre now is `s = (x − p)·n ≥ (x₀ − p₀)·n − skin`; so a particle without
//! the bit has `r − s ≤ r − (x₀ − p₀)·n + skin < 0` with a quarter skin to
//! spare for round-off: it cannot touch the wall, and the contact loop
//! skips it without computing anything. A wall that turns (an affine wall
//! under shear) or moves further invalidates the marks, which are then
//! rebuilt, an O(N · walls) pass.
//!
//! The rebuild also lists the *candidates*, the particles with a near wall
//! or a wall contact then: while the marks hold, no other particle can
//! touch a wall (no bit) or still hold a contact (the contact loop sets a
//! particle's contact bits only for the walls it visits), so the contact
//! loop visits the candidates alone (15 % of the particles of a settled
//! bed) instead of reading every particle's masks.

use super::wall::{wall_bit, Wall};
use nalgebra::Vector3;
use rayon::prelude::*;

/// Distance (in skins) within which a wall counts as near (module doc).
const NEAR_MARGIN: f64 = 1.25;
/// Particles per parallel task of a rebuild.
const CHUNK: usize = 4096;

/// Near-wall marks of every particle and the state they were made for.
#[derive(Clone, Debug, Default)]
pub struct NearWalls {
    /// Bit w of particle i set when wall w is near it (walls beyond the
    /// 64th share the last bit, as in the contact masks).
    pub near: Vec<u64>,
    /// The particles with a near wall or a wall contact at the rebuild,
    /// ascending (module doc).
    candidates: Vec<u32>,
    /// Each wall's point and normal when the marks were made.
    reference: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// `NeighbourList::builds` and the skin (m) when the marks were made.
    builds: u64,
    skin: f64,
}

impl NearWalls {
    /// True when the marks still hold for `walls`, the neighbour list built
    /// `builds` times, `n` particles and the skin `skin` (module doc).
    pub fn is_valid(&self, walls: &[Wall], builds: u64, n: usize, skin: f64) -> bool {
        self.near.len() == n
            && self.builds == builds
            && self.skin == skin
            && self.reference.len() == walls.len()
            && walls
                .iter()
                .zip(&self.reference)
                .all(|(wall, (point, normal))| {
                    wall.normal == *normal && ((wall.point - point).dot(normal)).abs() <= 0.5 * skin
                })
    }

    /// Mark the near walls of every particle at the reference positions
    /// `reference` (those of the last neighbour-list build), bounding radii
    /// `radius` (m), and list the candidates: the particles with a near
    /// wall or a bit of their wall contacts `touching` set (module doc).
    pub fn rebuild(
        &mut self,
        walls: &[Wall],
        (reference, radius): (&[Vector3<f64>], &[f64]),
        touching: &[u64],
        builds: u64,
        skin: f64,
    ) {
        let reach = NEAR_MARGIN * skin;
        self.near.resize(reference.len(), 0);
        self.near
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, near)| {
                for (offset, mask) in near.iter_mut().enumerate() {
                    let i = c * CHUNK + offset;
                    *mask = walls.iter().enumerate().fold(0u64, |mask, (w, wall)| {
                        let gap = wall.signed_distance(&reference[i]) - radius[i];
                        mask | if gap < reach { wall_bit(w) } else { 0 }
                    });
                }
            });
        self.candidates.clear();
        self.candidates.extend(
            (0..self.near.len() as u32)
                .filter(|&i| self.near[i as usize] | touching.get(i as usize).unwrap_or(&0) != 0),
        );
        self.reference.clear();
        self.reference
            .extend(walls.iter().map(|wall| (wall.point, wall.normal)));
        self.builds = builds;
        self.skin = skin;
    }

    /// The candidates (module doc) among the particles `range`, ascending.
    pub fn candidates_in(&self, range: std::ops::Range<usize>) -> &[u32] {
        let from = self
            .candidates
            .partition_point(|&i| (i as usize) < range.start);
        let to = self
            .candidates
            .partition_point(|&i| (i as usize) < range.end);
        &self.candidates[from..to]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::boundary::wall::WallMotion;

    /// A deterministic sequence in [−1, 1).
    fn jitter(k: usize) -> f64 {
        2.0 * ((k as f64 * 0.618_033_988_749_895).fract() - 0.5)
    }

    /// The invariant of the module doc: after any particle moves by up to
    /// skin/2 and any wall by up to skin/2 along its normal, every particle
    /// whose bounding sphere reaches a wall still has that wall's bit.
    #[test]
    fn marks_cover_every_contact_within_the_displacement_bounds() {
        let skin = 0.1;
        let walls: Vec<Wall> = [
            (Vector3::zeros(), Vector3::x()),
            (Vector3::new(1.0, 0.0, 0.0), -Vector3::x()),
            (Vector3::zeros(), Vector3::z()),
            (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.0, 0.6, -0.8)),
        ]
        .into_iter()
        .map(|(p, n)| Wall::new(p, n, 0, WallMotion::Fixed))
        .collect();
        let n = 4000;
        let reference: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                Vector3::new(jitter(3 * i), jitter(3 * i + 1), jitter(3 * i + 2)) * 0.6
                    + Vector3::repeat(0.5)
            })
            .collect();
        let radius: Vec<f64> = (0..n).map(|i| 0.05 + 0.02 * jitter(7 * i)).collect();
        let mut marks = NearWalls::default();
        marks.rebuild(&walls, (&reference, &radius), &[], 1, skin);
        assert!(marks.is_valid(&walls, 1, n, skin));
        let marked: usize = marks.near.iter().map(|m| m.count_ones() as usize).sum();
        assert!(marked > 0 && marked < n * walls.len(), "{marked} marks");

        let mut moved = walls.clone();
        for (w, wall) in moved.iter_mut().enumerate() {
            // towards the particles, by (almost) half the skin
            wall.point += wall.normal * (0.5 * skin * (1.0 - 1e-9) * (1.0 - 0.1 * w as f64));
        }
        assert!(marks.is_valid(&moved, 1, n, skin));
        let mut contacts = 0;
        for i in 0..n {
            let step = Vector3::new(jitter(5 * i), jitter(5 * i + 1), jitter(5 * i + 2));
            let x = reference[i] + step.normalize() * (0.5 * skin);
            for (w, wall) in moved.iter().enumerate() {
                if radius[i] - wall.signed_distance(&x) > 0.0 {
                    contacts += 1;
                    assert!(marks.near[i] & (1 << w) != 0, "particle {i}, wall {w}");
                }
            }
        }
        assert!(contacts > 0, "the moved walls touch some particles");
    }

    /// A wall moved by more than half the skin, or turned, or a new
    /// neighbour-list build invalidates the marks.
    #[test]
    fn marks_expire_when_a_wall_or_the_list_moves_on() {
        let skin = 0.1;
        let walls = vec![Wall::new(
            Vector3::zeros(),
            Vector3::z(),
            0,
            WallMotion::Fixed,
        )];
        let reference = vec![Vector3::new(0.0, 0.0, 0.5)];
        let mut marks = NearWalls::default();
        assert!(!marks.is_valid(&walls, 0, 1, skin));
        marks.rebuild(&walls, (&reference, &[0.1]), &[], 3, skin);
        assert!(marks.is_valid(&walls, 3, 1, skin));
        assert!(!marks.is_valid(&walls, 4, 1, skin));
        assert!(!marks.is_valid(&walls, 3, 1, 0.2));
        let mut far = walls.clone();
        far[0].point.z += 0.51 * skin;
        assert!(!marks.is_valid(&far, 3, 1, skin));
        let mut turned = walls.clone();
        turned[0].normal = Vector3::new(0.0, 1e-3, 1.0).normalize();
        assert!(!marks.is_valid(&turned, 3, 1, skin));
    }

    /// The candidates are the particles with a near wall or a contact bit,
    /// in ascending order, and a range gets those inside it.
    #[test]
    fn the_candidates_are_the_particles_near_a_wall_or_touching_one() {
        let skin = 0.1;
        let walls = vec![Wall::new(
            Vector3::zeros(),
            Vector3::z(),
            0,
            WallMotion::Fixed,
        )];
        // heights 0.05, 0.15, ..., 0.95, radius 0.1: near when z − r < 1.25 skin,
        // z < 0.225: particles 0 and 1
        let reference: Vec<Vector3<f64>> = (0..10)
            .map(|i| Vector3::new(0.0, 0.0, 0.05 + 0.1 * i as f64))
            .collect();
        let radius = vec![0.1; 10];
        // particle 7 still holds a contact (the wall was near it before)
        let mut touching = vec![0u64; 10];
        touching[7] = 1;
        let mut marks = NearWalls::default();
        marks.rebuild(&walls, (&reference, &radius), &touching, 1, skin);
        assert_eq!(marks.candidates_in(0..10), &[0, 1, 7]);
        assert_eq!(marks.candidates_in(1..8), &[1, 7]);
        assert_eq!(marks.candidates_in(3..7), &[] as &[u32]);
        marks.rebuild(&walls, (&reference, &radius), &[0; 10], 2, skin);
        assert_eq!(marks.candidates_in(0..10), &[0, 1]);
    }
}
