//! Re-sorting the particles along the Morton curve (`[run] sort_every`,
//! `DemSystem::resort_now`): a re-sort only relabels storage, so the state
//! read by particle id — positions, velocities, forces, every contact's
//! tangential history and result (seen from the same body), the wall
//! contacts and the loads — is the same bit for bit; a run that re-sorts
//! follows the one that does not to round-off (its sums are taken in
//! another order); and it is the same for any thread count.

mod common_box;
mod common_dem;

use common_box::*;
use common_dem::on_threads;
use fexdem::dem::boundary::load::AppliedLoad;
use fexdem::dem::packing::cell_morton_keys;
use fexdem::dem::particles::Particles;
use fexdem::dem::system::DemSystem;
use fexdem::io::csv::CsvWriter;
use fexdem::io::run_output::{particles_csv, write_contact_rows, CONTACT_HISTORY_HEADER};
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// The packed box of `common_box` with its 300 spheres listed out of
/// order (row k holds lattice sphere 113 k mod 300; 113 is prime to 300)
/// and a point load on particle 17.
fn shuffled_box() -> DemSystem {
    let (seeds, lengths) = lattice_of(6, 5, 10);
    let n = seeds.len();
    let shuffled = (0..n).map(|k| seeds[(113 * k) % n].clone()).collect();
    with_load(packed_box_of((shuffled, lengths)))
}

/// The shuffled box with every third sphere an ellipsoid of semi-axes
/// (r, 0.85 r, 0.7 r): ellipsoid pairs keep a warm-start normal, and
/// their poses are stored per particle.
fn shuffled_ellipsoid_box() -> DemSystem {
    let (seeds, lengths) = lattice_of(6, 5, 10);
    let n = seeds.len();
    let material = friction_material();
    let mut particles = Particles::default();
    for k in 0..n {
        let seed = &seeds[(113 * k) % n];
        if k % 3 == 1 {
            let axes = Vector3::new(seed.radius, 0.85 * seed.radius, 0.7 * seed.radius);
            particles
                .push_ellipsoid(seed, axes, material.density)
                .expect("ordered semi-axes");
        } else {
            particles.push_sphere(seed, material.density);
        }
    }
    with_load(box_around(particles, vec![material], lengths))
}

/// `s` with a point load on particle 17.
fn with_load(mut s: DemSystem) -> DemSystem {
    s.loads.push(AppliedLoad {
        particle: 17,
        force: Vector3::new(1e-4, 0.0, 0.0),
        offset: Vector3::new(0.0, 0.0, 0.5 * R),
    });
    s
}

/// The bits of the components of some vectors.
fn bits(vectors: &[Vector3<f64>]) -> Vec<u64> {
    vectors
        .iter()
        .flat_map(|v| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
        .collect()
}

/// The state of a system by particle id, as bits: per particle its
/// position, velocity, spin, force, torque and accelerations; per pair of
/// ids in contact (or with a history), the history, the result's force,
/// normal and the two torques seen from the lower id, and its overlap;
/// per (id, wall) slot in contact, the history and the force; the loads.
#[derive(Debug, PartialEq)]
struct ById {
    particles: Vec<Vec<u64>>,
    pairs: BTreeMap<(u32, u32), Vec<u64>>,
    walls: BTreeMap<(u32, usize), Vec<u64>>,
    loads: Vec<(u32, Vec<u64>)>,
}

fn by_id(s: &DemSystem) -> ById {
    let p = &s.particles;
    let particles = p
        .storage_of_id()
        .into_iter()
        .map(|i| {
            bits(&[
                p.position[i],
                p.velocity[i],
                p.angular_velocity[i],
                p.force[i],
                p.torque[i],
                p.acceleration[i],
                p.angular_acceleration[i],
            ])
        })
        .collect();
    let mut pairs = BTreeMap::new();
    let results = s.contacts.results();
    for (k, r) in results.iter().enumerate() {
        let history = s.contacts.history[k];
        if r.overlap <= 0.0 && history == Vector3::zeros() {
            continue;
        }
        let (a, b) = (
            p.id[s.neighbours.pair_i[k] as usize],
            p.id[s.neighbours.pair_j[k] as usize],
        );
        let warm = s.contacts.warm_normal[k];
        let (r, history, warm) = if a < b {
            (*r, history, warm)
        } else {
            (r.seen_from_the_other_body(), -history, -warm)
        };
        let mut state = bits(&[
            history, r.force, r.normal, r.torque_i, r.torque_j, r.point, warm,
        ]);
        state.push(r.overlap.to_bits());
        pairs.insert((a.min(b), a.max(b)), state);
    }
    let n_walls = s.walls.len();
    let mut walls = BTreeMap::new();
    for (slot, r) in s.wall_results().iter().enumerate() {
        if r.overlap > 0.0 {
            let state = bits(&[s.wall_history[slot], r.force, r.torque_i]);
            walls.insert((p.id[slot / n_walls], slot % n_walls), state);
        }
    }
    let loads = s
        .loads
        .iter()
        .map(|l| (p.id[l.particle], bits(&[l.force, l.offset])))
        .collect();
    ById {
        particles,
        pairs,
        walls,
        loads,
    }
}

/// The Morton keys of the stored particles, on the broad-phase cells.
fn morton_keys(s: &DemSystem) -> Vec<u64> {
    let p = &s.particles;
    cell_morton_keys(&p.position, 2.0 * p.max_radius() + s.neighbours.skin)
}

#[test]
fn a_resort_keeps_every_particle_and_contact_by_id_bit_for_bit() {
    resort_keeps_the_state_by_id(shuffled_box());
}

#[test]
fn a_resort_keeps_every_ellipsoid_and_its_warm_start_by_id_bit_for_bit() {
    let s = shuffled_ellipsoid_box();
    assert!(s.particles.has_ellipsoids());
    resort_keeps_the_state_by_id(s);
}

/// 1,500 steps of `s`, then a re-sort: the state by id, the files written
/// and the stress input are the same bit for bit, the particles are
/// stored along the curve, and many of them, and many pairs with a
/// history, changed places.
fn resort_keeps_the_state_by_id(mut s: DemSystem) {
    for _ in 0..1500 {
        s.step().expect("a gentle step");
    }
    let before = by_id(&s);
    let written_before = (particles_csv(&s), contact_rows(&s, "before"));
    let stress_before = stress_view(&s);
    let storage_before = s.particles.storage_of_id();
    assert!(before.pairs.len() > 300, "{} contacts", before.pairs.len());
    assert!(!before.walls.is_empty(), "the test needs wall contacts");
    s.resort_now().expect("open space");
    let after = by_id(&s);
    assert!(before == after, "the state by id changed in the re-sort");
    // what a run writes names particles by id: the same files (the contact
    // rows in the order of the new list)
    assert!(
        particles_csv(&s) == written_before.0,
        "particles.csv changed"
    );
    assert!(
        contact_rows(&s, "after") == written_before.1,
        "contact_history.csv changed"
    );
    assert!(stress_view(&s) == stress_before, "the stress input changed");
    let keys = morton_keys(&s);
    assert!(
        keys.windows(2).all(|w| w[0] <= w[1]),
        "the particles are not stored along the curve"
    );
    let storage_after = s.particles.storage_of_id();
    let moved = (0..storage_after.len())
        .filter(|&id| storage_after[id] != storage_before[id])
        .count();
    assert!(moved > 200, "only {moved} of 300 particles moved");
    // pairs whose first body became the second, with a tangential history
    let swapped_with_history = before
        .pairs
        .iter()
        .filter(|(&(a, b), state)| {
            let order = |storage: &[usize]| storage[a as usize] < storage[b as usize];
            order(&storage_before) != order(&storage_after) && state[..3].iter().any(|&c| c != 0)
        })
        .count();
    assert!(
        swapped_with_history > 50,
        "{swapped_with_history} contacts with history swapped bodies"
    );
    check_consistency(&s);
}

/// The stress input (what `state.json` saves), its contacts sorted.
fn stress_view(s: &DemSystem) -> String {
    let mut input = s.stress_input(&Default::default());
    input.internal.sort_by_key(|c| (c.a, c.b));
    input.external.sort_by_key(|c| c.particle);
    serde_json::to_string(&input).expect("serialisable")
}

/// The rows `contact_history.csv` gets now, sorted.
fn contact_rows(s: &DemSystem, name: &str) -> Vec<String> {
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("dem_resort-{}-{name}.csv", std::process::id()));
    let mut csv = CsvWriter::create(&path, &CONTACT_HISTORY_HEADER).expect("scratch file");
    write_contact_rows(s, &mut csv).expect("rows");
    drop(csv);
    let text = std::fs::read_to_string(&path).expect("read back");
    let _ = std::fs::remove_file(&path);
    let mut rows: Vec<String> = text.lines().skip(1).map(str::to_string).collect();
    rows.sort();
    assert!(rows.len() > 300, "{} contact rows", rows.len());
    rows
}

fn check_consistency(s: &DemSystem) {
    fexdem::dem::consistency::check_consistency(s).expect("a consistent state");
}

/// `steps` steps of `s` with the re-sort every `sort_every` builds and a
/// skin of 0.001 R, so that the list is rebuilt every few hundred steps.
fn run(mut s: DemSystem, sort_every: u64, steps: usize) -> DemSystem {
    s.neighbours.sort_every = sort_every;
    s.neighbours.skin = 1e-3 * R;
    for _ in 0..steps {
        s.step().expect("a gentle step");
    }
    s
}

/// The packed box shaken ([`shaken`]).
fn shaken_box() -> DemSystem {
    shaken(shuffled_box())
}

/// `s` shaken: up to 2 m/s per component, so that particles cross
/// broad-phase cells and the re-sorts during the run move them.
fn shaken(mut s: DemSystem) -> DemSystem {
    for (k, v) in s.particles.velocity.iter_mut().enumerate() {
        let u = |m: usize| ((3 * k + m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
        *v = Vector3::new(u(0), u(1), u(2)) * 4.0;
    }
    s
}

#[test]
fn a_run_that_resorts_follows_the_one_that_does_not_by_id() {
    let steps = 2000;
    let plain = run(shaken_box(), 0, steps);
    let sorted = run(shaken_box(), 1, steps);
    let builds = sorted.neighbours.builds;
    assert!(builds >= 5, "{builds} builds");
    // the re-sorts during the run moved particles: the order is not the
    // one of the first sort any more
    let first_sort = run(shaken_box(), 1, 1);
    assert!(
        sorted.particles.id != first_sort.particles.id,
        "no re-sort after the first moved a particle"
    );
    let (p, q) = (&plain.particles, &sorted.particles);
    // (by id)
    let (pi, qi) = (p.storage_of_id(), q.storage_of_id());
    let mut worst = (0.0f64, 0.0f64);
    for id in 0..p.len() {
        let dx = (p.position[pi[id]] - q.position[qi[id]]).norm();
        let dv = (p.velocity[pi[id]] - q.velocity[qi[id]]).norm();
        worst = (worst.0.max(dx), worst.1.max(dv));
    }
    // Round-off of the sums taken in another order: 1e-16 m and 3e-12 m/s
    // here after 2,000 steps. Relabelling wrongly is seen at once: the
    // load left on the old index gives 2e-8 m and 1e-3 m/s, the wall
    // springs left behind or the pair springs not turned 1e-5 m and 1 m/s.
    // The bounds sit four orders of magnitude from either.
    assert!(worst.0 <= 1e-9 * R, "positions differ by {:.3e} m", worst.0);
    assert!(worst.1 <= 1e-7, "velocities differ by {:.3e} m/s", worst.1);
    for (w, (a, b)) in plain.walls.iter().zip(&sorted.walls).enumerate() {
        let scale = a.force.norm().max(1e-30);
        assert!(
            (a.force - b.force).norm() <= 1e-9 * scale,
            "wall {w}: {} N against {} N",
            a.force,
            b.force
        );
    }
}

#[test]
fn an_ellipsoid_run_that_resorts_follows_the_one_that_does_not_by_id() {
    let plain = run(shaken(shuffled_ellipsoid_box()), 0, 1000);
    let sorted = run(shaken(shuffled_ellipsoid_box()), 1, 1000);
    assert!(
        sorted.neighbours.builds >= 3,
        "{} builds",
        sorted.neighbours.builds
    );
    let (p, q) = (&plain.particles, &sorted.particles);
    let (pi, qi) = (p.storage_of_id(), q.storage_of_id());
    let worst = (0..p.len())
        .map(|id| (p.position[pi[id]] - q.position[qi[id]]).norm())
        .fold(0.0f64, f64::max);
    let turned = (0..p.len())
        .map(|id| p.orientation[pi[id]].angle_to(&q.orientation[qi[id]]))
        .fold(0.0f64, f64::max);
    eprintln!("ellipsoids: worst dx {worst:.3e} m, rotation {turned:.3e} rad");
    assert!(worst <= 1e-9 * R, "positions differ by {worst:.3e} m");
    assert!(turned <= 1e-9, "orientations differ by {turned:.3e} rad");
}

#[test]
fn a_run_that_resorts_is_the_same_for_one_and_two_threads() {
    let one = on_threads(1, || by_id(&run(shaken_box(), 1, 1000)));
    let two = on_threads(2, || by_id(&run(shaken_box(), 1, 1000)));
    assert!(one == two, "two threads differ from one");
}

#[test]
fn restarting_the_motion_keeps_the_sort() {
    let mut s = shuffled_box();
    s.neighbours.sort_every = 3;
    s.reset_motion();
    assert_eq!(
        s.neighbours.sort_every, 3,
        "reset_motion dropped sort_every"
    );
}

/// A system that has stepped (one build, unsorted) and then restarts its
/// motion with the re-sort on: the next build sorts, and nothing kept for
/// the earlier list (the walls each particle may touch, the blocks, all
/// keyed by the build count, which the restart sets back) may be taken
/// for the new one. It must run as a system that never stepped.
#[test]
fn a_restart_of_the_motion_forgets_the_earlier_list() {
    let restarted = {
        let mut s = shuffled_box();
        s.step().expect("a gentle step");
        s.neighbours.sort_every = 1;
        s.reset_motion();
        s
    };
    let fresh = {
        let mut s = shuffled_box();
        s.neighbours.sort_every = 1;
        s.reset_motion();
        s
    };
    let run = |mut s: DemSystem| {
        s.steps_without_pair_results(1000).expect("gentle steps");
        s.step().expect("a gentle step");
        by_id(&s)
    };
    assert!(run(restarted) == run(fresh), "the restarted system differs");
}

/// A re-sort may swap a pair's bodies; the pair's law must not depend on
/// which is first. `DemSystem::new` takes the friction and damping of the
/// material listed first in `materials`, for either order of the bodies.
#[test]
fn the_law_of_a_pair_of_materials_does_not_depend_on_which_body_is_first() {
    let (seeds, _) = lattice_of(2, 1, 1);
    let mut particles = Particles::default();
    let mut glass = common_dem::glass(fexdem::dem::material::Damping::Ratio(0.05));
    glass.friction = 0.3;
    let materials = vec![friction_material(), glass];
    for (k, seed) in seeds.iter().enumerate() {
        let mut seed = seed.clone();
        seed.material = k;
        particles.push_sphere(&seed, materials[k].density);
    }
    let s = DemSystem::new(particles, materials, Vec::new(), 2e-8);
    let (ab, ba) = (&s.pair_laws[1], &s.pair_laws[2]);
    let bits = |l: &fexdem::dem::material::PairLaw| {
        [
            l.effective_young,
            l.effective_shear,
            l.friction,
            l.normal_damping_ratio,
            l.tangential_damping_ratio,
        ]
        .map(f64::to_bits)
    };
    assert_eq!(
        bits(ab),
        bits(ba),
        "(quartz, glass) against (glass, quartz)"
    );
    assert_eq!(ab.friction, 0.5, "the first material's friction");
}
