//! The parallel force gather (`DemSystem::accumulate`): every particle sums
//! its own contacts in list order, which must give exactly the forces and
//! torques of a serial scatter over the pair list (pair k adds its force to
//! i and subtracts it from j, in increasing k), then the walls, then the
//! loads — bit for bit, for 1 and 2 threads — and the wall resultants must
//! equal minus the sum of the particle–wall forces.

mod common_box;
mod common_dem;

use common_box::*;
use common_dem::*;
use fexdem::dem::contact::PairResult;
use fexdem::dem::material::Damping;
use fexdem::dem::particles::{ParticleSeed, Particles};
use fexdem::dem::system::DemSystem;
use nalgebra::Vector3;

const R: f64 = 1e-3;

/// 300 spheres of two sizes on a jittered, slightly overlapping lattice
/// (pitch 1.99 R) in a box whose lid
/// moves down, under gravity, with friction: many touching and some skin
/// pairs, wall contacts on every face after a while.
fn packed_box() -> DemSystem {
    packed_box_of(lattice())
}

/// The packed box with every fourth sphere of glass and every third sphere
/// of the bottom layer fixed: pairs of two materials (each pair of
/// materials its own law, the lanes loaded with it contact by contact) and
/// pairs with a fixed body (m* the free body's mass).
fn mixed_box() -> DemSystem {
    let (mut seeds, lengths) = lattice();
    let mut glass = glass(Damping::Ratio(0.2));
    glass.friction = 0.3;
    let materials = vec![friction_material(), glass];
    let mut particles = Particles::default();
    for (k, seed) in seeds.iter_mut().enumerate() {
        seed.material = usize::from(k % 4 == 1);
        // (the first 30 seeds are the bottom layer of the 6 × 5 × 10 lattice)
        seed.fixed = k < 30 && k % 3 == 0;
        particles.push_sphere(seed, materials[seed.material].density);
    }
    box_around(particles, materials, lengths)
}

/// The jittered lattice of [`packed_box`] and the box's edge lengths (m).
fn lattice() -> (Vec<ParticleSeed>, (f64, f64, f64)) {
    lattice_of(6, 5, 10)
}

/// The bits of every component of `vectors`, for exact comparisons.
fn bits<'a>(vectors: impl IntoIterator<Item = &'a Vector3<f64>>) -> Vec<u64> {
    vectors
        .into_iter()
        .flat_map(|x| x.map(f64::to_bits).data.0[0])
        .collect()
}

/// The bits of the particles' positions, velocities, spins, forces and
/// torques and of the pair and wall springs.
fn state_bits(s: &DemSystem) -> Vec<u64> {
    let p = &s.particles;
    let vectors = p
        .position
        .iter()
        .chain(&p.velocity)
        .chain(&p.angular_velocity);
    bits(
        vectors
            .chain(&p.force)
            .chain(&p.torque)
            .chain(&s.contacts.history)
            .chain(&s.wall_history),
    )
}

/// Per-particle forces, per-particle torques and per-wall forces.
type Resultants = (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<Vector3<f64>>);

/// Forces and torques of a serial scatter over this step's results.
fn serial_scatter(s: &DemSystem) -> Resultants {
    let n = s.particles.len();
    let mut force = vec![Vector3::zeros(); n];
    let mut torque = vec![Vector3::zeros(); n];
    for (k, r) in s.contacts.result.iter().enumerate() {
        if r.overlap > 0.0 {
            let (i, j) = (
                s.neighbours.pair_i[k] as usize,
                s.neighbours.pair_j[k] as usize,
            );
            force[i] += r.force;
            force[j] -= r.force;
            torque[i] += r.torque_i;
            torque[j] += r.torque_j;
        }
    }
    let n_walls = s.walls.len();
    let mut wall_force = vec![Vector3::zeros(); n_walls];
    for (slot, r) in s.wall_results().iter().enumerate() {
        if r.overlap > 0.0 {
            let (i, w) = (slot / n_walls, slot % n_walls);
            force[i] += r.force;
            torque[i] += r.torque_i;
            wall_force[w] -= r.force;
        }
    }
    (force, torque, wall_force)
}

#[test]
fn gather_equals_the_serial_scatter_bit_for_bit() {
    let mut s = packed_box();
    let mut checked = 0;
    let mut wall_contacts = 0;
    for step in 0..3000 {
        s.step().unwrap();
        if step % 500 != 499 {
            continue;
        }
        let (force, torque, wall_force) = serial_scatter(&s);
        assert_eq!(
            bits(&s.particles.force),
            bits(&force),
            "forces differ at step {step}"
        );
        assert_eq!(
            bits(&s.particles.torque),
            bits(&torque),
            "torques differ at step {step}"
        );
        // The wall resultants are summed per chunk of particles: equal to
        // the serial sum up to round-off of the summation order.
        for (wall, serial) in s.walls.iter().zip(&wall_force) {
            let scale = serial.norm().max(1e-30);
            assert!(
                (wall.force - serial).norm() <= 1e-12 * scale,
                "wall force {} vs {}",
                wall.force,
                serial
            );
        }
        wall_contacts += s.walls.iter().map(|w| w.contacts).sum::<usize>();
        checked += 1;
    }
    assert_eq!(checked, 6);
    assert!(
        s.contacts.touching() > 300,
        "a dense packing: {} touching pairs",
        s.contacts.touching()
    );
    assert!(wall_contacts > 0, "the walls are touched");
}

#[test]
fn gather_is_bit_identical_for_one_and_two_threads() {
    let forces = |threads: usize| {
        on_threads(threads, || {
            let mut s = packed_box();
            for _ in 0..1500 {
                s.step().unwrap();
            }
            let p = &s.particles;
            bits(
                p.force
                    .iter()
                    .chain(&p.torque)
                    .chain(s.walls.iter().map(|w| &w.force)),
            )
        })
    };
    assert_eq!(forces(1), forces(2));
}

/// One thread evaluates the forces in one pass (the gather of each
/// particle right after the pair-loop chunk that completes it), two threads
/// in three parallel loops; on a lattice of 2,160 spheres, whose pairs fill
/// more than two chunks of the pair loop (2,048 pairs each), so particles
/// straddle chunk boundaries, the forces and trajectories are the same bits.
#[test]
fn one_pass_forces_over_many_pair_chunks_equal_the_parallel_ones() {
    let run = |threads: usize| {
        on_threads(threads, || {
            let (seeds, _) = lattice_of(12, 12, 15);
            let mut s = system(friction_material(), &seeds, Vec::new(), 2e-8);
            s.gravity = Vector3::new(0.0, 0.0, -9.81);
            s.energy.disabled = true;
            for _ in 0..300 {
                s.step().unwrap();
            }
            let p = &s.particles;
            let bits = bits(p.position.iter().chain(&p.force).chain(&p.torque));
            (bits, s.neighbours.len(), s.contacts.touching())
        })
    };
    let (one, pairs, touching) = run(1);
    let (two, _, _) = run(2);
    assert!(pairs > 2 * 2048, "{pairs} pairs: not three chunks");
    assert!(touching > 1000, "{touching} touching pairs");
    assert!(one == two, "one pass and the parallel loops differ");
}

/// The pair loop of a sphere-only system (two passes: which pairs touch,
/// then the law on those) and the general one-pass loop, which a system
/// takes as soon as it holds an ellipsoid, give the same forces and
/// trajectories bit for bit on sphere pairs: the same lattice is run once
/// alone and once with an ellipsoid far away that touches nothing. The
/// lattice overlaps slightly and flies apart, so contacts are made, kept
/// and ended on the way.
#[test]
fn sphere_fast_path_equals_the_general_pair_loop() {
    let (seeds, (lx, ly, lz)) = lattice();
    let material = friction_material();
    let alone = system(material.clone(), &seeds, Vec::new(), 2e-8);
    let mut particles = alone.particles.clone();
    let far = seed(
        Vector3::new(3.0 * lx, 3.0 * ly, 3.0 * lz),
        R,
        Vector3::zeros(),
    );
    particles
        .push_ellipsoid(&far, Vector3::new(R, 0.8 * R, 0.6 * R), material.density)
        .unwrap();
    let with_ellipsoid = DemSystem::new(particles, vec![material], Vec::new(), 2e-8);
    let run = |mut s: DemSystem| {
        let (mut ended, mut most) = (0usize, 0usize);
        let mut touching_before = 0usize;
        for _ in 0..2000 {
            s.step().unwrap();
            let touching = s.contacts.touching();
            ended += touching_before.saturating_sub(touching);
            most = most.max(touching);
            touching_before = touching;
        }
        let n = seeds_len();
        let p = &s.particles;
        let bits = bits(
            p.position[..n]
                .iter()
                .chain(&p.force[..n])
                .chain(&p.torque[..n]),
        );
        (bits, s.contacts.touching(), ended, most)
    };
    let (fast, touching, ended, most) = run(alone);
    let (general, touching_general, _, _) = run(with_ellipsoid);
    assert!(most > 300, "at most {most} touching pairs");
    assert!(ended > 100, "{ended} contacts ended");
    assert_eq!(touching, touching_general);
    assert!(fast == general, "the two pair loops differ");
}

fn seeds_len() -> usize {
    lattice().0.len()
}

/// A run with the energy audit off takes the sphere pairs in SIMD lanes
/// (`pair_lanes`) and the particle–wall law in lanes (`law_lanes`), a run
/// with it on the scalar staged law and the scalar wall law; the audit only
/// watches, so the two give the same trajectory bit for bit. The packed box
/// makes, keeps and ends contacts against its walls and the moving lid,
/// and some of them slide (checked, so that the Coulomb select of the
/// lanes is exercised).
#[test]
fn energy_audit_on_or_off_gives_the_same_trajectory_bits() {
    let run = |audit: bool| {
        let mut s = packed_box();
        s.energy.disabled = !audit;
        let mut sliding = 0usize;
        let mut wall_sliding = 0usize;
        let slides = |r: &&PairResult| {
            r.overlap > 0.0 && r.tangential_force >= 0.5 * r.normal_force * (1.0 - 1e-12)
        };
        for _ in 0..1500 {
            s.step().unwrap();
            sliding += s.contacts.result.iter().filter(slides).count();
            wall_sliding += s.wall_results().iter().filter(slides).count();
        }
        assert!(
            wall_sliding > 1000,
            "{wall_sliding} sliding wall contact-steps"
        );
        (state_bits(&s), sliding, s.contacts.touching())
    };
    let (lanes, sliding, touching) = run(false);
    let (scalar, _, touching_scalar) = run(true);
    assert!(sliding > 100, "{sliding} sliding contact-steps");
    assert!(touching > 300, "{touching} touching pairs at the end");
    assert_eq!(touching, touching_scalar);
    assert!(lanes == scalar, "the lanes and the scalar law differ");
}

/// The lanes (their load transposed from the body records in open space)
/// against the scalar staged law of the energy audit, in a box of two
/// materials with fixed spheres: the same trajectory bit for bit, with
/// contacts of both materials' pairs and of fixed spheres.
#[test]
fn two_materials_and_fixed_spheres_give_the_lanes_the_scalar_bits() {
    let run = |audit: bool| {
        let mut s = mixed_box();
        s.energy.disabled = !audit;
        let (mut mixed, mut with_fixed) = (0usize, 0usize);
        for _ in 0..600 {
            s.step().unwrap();
            let p = &s.particles;
            for k in (0..s.neighbours.len()).filter(|&k| s.contacts.result[k].overlap > 0.0) {
                let (i, j) = (
                    s.neighbours.pair_i[k] as usize,
                    s.neighbours.pair_j[k] as usize,
                );
                mixed += usize::from(p.material[i] != p.material[j]);
                with_fixed += usize::from(p.fixed[i] || p.fixed[j]);
            }
        }
        (state_bits(&s), mixed, with_fixed)
    };
    let (lanes, mixed, with_fixed) = run(false);
    let (scalar, ..) = run(true);
    assert!(
        mixed > 1000,
        "{mixed} contact-steps between the two materials"
    );
    assert!(
        with_fixed > 100,
        "{with_fixed} contact-steps with a fixed sphere"
    );
    assert!(lanes == scalar, "the lanes and the scalar law differ");
}

/// How [`steps_then_bits`] takes its steps.
#[derive(Clone, Copy, PartialEq)]
enum Stepping {
    /// `step`, one at a time.
    Full,
    /// `step_without_pair_results`, one at a time.
    WithoutResults,
    /// All in one `steps_without_pair_results` (each kick drifting on).
    Batched,
}

/// Run `s` for `steps` steps as `stepping` says,
/// then one ordinary step; the bits of the state and of that step's forces
/// (particles' motion, forces, torques, accelerations, tangential springs,
/// wall forces, contact forces), how many steps skipped the results (not
/// counted when batched), and the touching pairs at the end.
fn steps_then_bits(mut s: DemSystem, steps: usize, stepping: Stepping) -> (Vec<u64>, usize, usize) {
    let mut skipped = 0;
    if stepping == Stepping::Batched {
        s.steps_without_pair_results(steps as u64).unwrap();
    }
    for _ in 0..steps {
        match stepping {
            Stepping::Full => s.step().unwrap(),
            Stepping::WithoutResults => s.step_without_pair_results().unwrap(),
            Stepping::Batched => break,
        }
        skipped += s.contacts.results_stale as usize;
    }
    s.step().unwrap();
    let p = &s.particles;
    let vectors = p
        .position
        .iter()
        .chain(&p.velocity)
        .chain(&p.angular_velocity)
        .chain(&p.force)
        .chain(&p.torque)
        .chain(&p.acceleration)
        .chain(&p.angular_acceleration)
        .chain(&s.contacts.history);
    let walls: Vec<Vector3<f64>> = s.walls.iter().map(|w| w.force).collect();
    // (the wall results too: current again after the ordinary step,
    // though the steps before left the live contacts' slots unwritten)
    let contact_forces = s.contacts.results().iter().map(|r| &r.force);
    let contact_forces = contact_forces.chain(s.wall_results().iter().map(|r| &r.force));
    let bits = bits(vectors.chain(&walls).chain(contact_forces));
    (bits, skipped, s.contacts.touching())
}

/// `step_without_pair_results` adds each contact straight onto its
/// particles instead of writing its result and gathering; the additions
/// are the gather's, in the same order, so the trajectory is that of `step`
/// bit for bit, on one thread and on two or three (one block of particles
/// per thread, with the pairs between blocks evaluated first, once the
/// system is large enough: the big box). Two systems: the packed box (walls on every face,
/// a moving lid, sliding contacts) and the lattice whose pairs fill three
/// chunks of the pair loop (which also shows that the pairs as second body
/// of a particle, gathered first, come before its pairs as first body in
/// the list). After one ordinary step at the end both runs
/// hold the same results again (the skipped slots are current again).
#[test]
fn steps_without_pair_results_follow_the_same_trajectory_bits() {
    let packed = || {
        let mut s = packed_box();
        s.energy.disabled = true;
        s
    };
    let spread = || {
        let (seeds, _) = lattice_of(12, 12, 15);
        let mut s = system(friction_material(), &seeds, Vec::new(), 2e-8);
        s.gravity = Vector3::new(0.0, 0.0, -9.81);
        s.energy.disabled = true;
        s
    };
    let run = |make: &(dyn Fn() -> DemSystem + Sync), steps: usize, stepping, threads: usize| {
        on_threads(threads, || steps_then_bits(make(), steps, stepping))
    };
    // 8,000 spheres in the box: enough pairs for three blocks of the
    // scattered loop (at least 4,096 pairs each, MIN_BLOCK_PAIRS)
    let big = || {
        let mut s = packed_box_of(lattice_of(20, 20, 20));
        s.energy.disabled = true;
        s
    };
    // the packed box shaken, up to 20 m/s per component: particles move beyond
    // half the skin (0.125 mm) within the run, so the neighbour list is
    // rebuilt on the way (what the batched steps' drift must find out)
    let shake = |mut s: DemSystem| {
        for (k, v) in s.particles.velocity.iter_mut().enumerate() {
            let u = |m: usize| ((3 * k + m) as f64 * 0.618_033_988_749_895).fract() - 0.5;
            *v = Vector3::new(u(0), u(1), u(2)) * 40.0;
        }
        s
    };
    let shaken = || shake(packed());
    // the big box shaken the same way: the list rebuilt with new pairs on
    // the way, so the blocks and the pairs between them are found anew
    let big_shaken = || shake(big());
    // (the lattice flies apart: 300 steps keep over 1,000 contacts)
    let systems: [(&str, &(dyn Fn() -> DemSystem + Sync), usize, usize); 5] = [
        ("packed box", &packed, 1200, 300),
        ("shaken box", &shaken, 1200, 100),
        ("lattice", &spread, 300, 1000),
        ("big box", &big, 200, 2000),
        ("shaken big box", &big_shaken, 400, 2000),
    ];
    for (name, make, steps, least) in [
        ("shaken box", &shaken as &dyn Fn() -> DemSystem, 1200, 3),
        ("shaken big box", &big_shaken, 400, 2),
    ] {
        let mut s = make();
        let mut pairs = Vec::new();
        for _ in 0..steps {
            s.step().unwrap();
            pairs.push(s.neighbours.len());
        }
        let builds = s.neighbours.builds;
        assert!(
            builds >= least,
            "{builds} neighbour-list builds in the {name}"
        );
        assert!(pairs.first() != pairs.last(), "the {name}'s list changes");
    }
    let mut probe = big();
    probe.step().unwrap();
    let pairs = probe.neighbours.len();
    assert!(pairs >= 3 * 4096, "{pairs} pairs: fewer than three blocks");
    for (name, make, steps, contacts) in systems {
        let (full, skipped_full, touching) = run(make, steps, Stepping::Full, 1);
        let (lean, skipped, touching_lean) = run(make, steps, Stepping::WithoutResults, 1);
        for threads in [2, 3] {
            let (lean_threads, _, _) = run(make, steps, Stepping::WithoutResults, threads);
            assert!(
                lean_threads == lean,
                "{name}: {threads} threads differ from one"
            );
        }
        for threads in [1, 2] {
            let (batched, _, touching_batched) = run(make, steps, Stepping::Batched, threads);
            assert_eq!(touching_batched, touching, "{name}, {threads} threads");
            assert!(
                batched == full,
                "{name}: batched steps on {threads} threads differ"
            );
        }
        assert_eq!(skipped_full, 0, "{name}");
        // all but the stability-check steps and the first
        let checks = steps.div_ceil(fexdem::dem::stability::CHECK_EVERY as usize);
        assert!(
            skipped >= steps - checks - 1,
            "{name}: {skipped} steps skipped the results"
        );
        assert!(touching > contacts, "{name}: {touching} touching pairs");
        assert_eq!(touching, touching_lean, "{name}");
        assert!(full == lean, "{name}: the trajectories differ");
    }
}

/// The walls' resultants, stiffness sums and contact counts of every step
/// without pair results (the wall loop then adds each wall contact onto
/// its particle and its wall itself, after the particle's pairs) are those
/// of the ordinary step, bit for bit, on one thread and on two: the packed
/// box, walls on every face and a lid moving in. (A servo-controlled wall
/// moves by these resultants; the trajectory alone would not show a wrong
/// sum, since these walls do not.)
#[test]
fn steps_without_pair_results_give_every_step_the_same_wall_sums() {
    let walls_of = |s: &DemSystem| -> Vec<u64> {
        let numbers = s.walls.iter().flat_map(|w| {
            let counts = [w.stiffness, w.contacts as f64];
            w.force.iter().copied().chain(counts).collect::<Vec<_>>()
        });
        numbers.map(f64::to_bits).collect()
    };
    let history = |lean: bool| {
        let mut s = packed_box();
        s.energy.disabled = true;
        (0..400)
            .map(|_| {
                match lean {
                    true => s.step_without_pair_results().unwrap(),
                    false => s.step().unwrap(),
                }
                walls_of(&s)
            })
            .collect::<Vec<_>>()
    };
    let full = on_threads(1, || history(false));
    let touched = full
        .iter()
        .filter(|walls| walls.iter().any(|&b| b != 0))
        .count();
    assert!(touched > 300, "{touched} steps with wall contacts");
    for threads in [1, 2] {
        let lean = on_threads(threads, || history(true));
        for (step, (lean, full)) in lean.iter().zip(&full).enumerate() {
            assert!(
                lean == full,
                "step {step}, {threads} threads: the wall sums differ"
            );
        }
    }
    // (such a step leaves the live wall contacts' result slots of an
    // earlier step: reading them is refused, as for the pairs)
    let mut s = packed_box();
    s.energy.disabled = true;
    (0..3).for_each(|_| s.step_without_pair_results().unwrap());
    assert!(s.walls.iter().any(|w| w.contacts > 0));
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| s.wall_results().len()));
    assert!(read.is_err(), "wall results read after a step without them");
    s.step().unwrap();
    assert_eq!(s.wall_results().len(), s.particles.len() * s.walls.len());
}

/// A particle in no pair gets the force of its walls alone in steps
/// without pair results too: the scattered loop clears each particle's
/// sums just before the first pair that reaches it, and those that no pair
/// reaches at the end of its block, before the walls are added. The sphere
/// last in the index order (beyond every second body of the lattice's
/// pairs) lies on the floor, alone, under gravity; a sum not cleared would
/// keep adding the floor's push step after step. The trajectory must be
/// that of the ordinary steps bit for bit, on one thread and on two.
#[test]
fn a_particle_in_no_pair_feels_its_walls_alone_without_pair_results() {
    let make = || {
        let (mut seeds, (lx, ly, _)) = lattice_of(4, 4, 4);
        let alone = Vector3::new(lx + 10.0 * R, 0.5 * ly, 0.99 * R);
        seeds.push(seed(alone, R, Vector3::zeros()));
        let floor = vec![fixed_wall(Vector3::zeros(), Vector3::z())];
        let mut s = system(friction_material(), &seeds, floor, 2e-8);
        s.gravity = Vector3::new(0.0, 0.0, -9.81);
        s.energy.disabled = true;
        s
    };
    let steps = 1000;
    let mut probe = make();
    let last = probe.particles.len() - 1;
    probe.step().unwrap();
    let pairs = &probe.neighbours;
    let listed = (0..pairs.len()).any(|k| pairs.pair_j[k] as usize == last);
    assert!(!listed, "the lone sphere is in a pair");
    let push = probe.particles.force[last].z;
    assert!(push > 0.0, "the floor pushes the lone sphere with {push} N");
    let (full, _, _) = on_threads(1, || steps_then_bits(make(), steps, Stepping::Full));
    for threads in [1, 2] {
        let stepping = Stepping::WithoutResults;
        let (lean, skipped, _) = on_threads(threads, || steps_then_bits(make(), steps, stepping));
        assert!(skipped > steps / 2, "{skipped} steps skipped the results");
        assert!(full == lean, "{threads} threads: the trajectories differ");
    }
}

/// The overlap guard's threshold is taken once per neighbour-list build
/// (the smallest semi-axis of all particles), not every step: particles
/// added between steps (then `initialise`, which asks for a new list) are
/// guarded at their own size. Two small spheres (a tenth of the others'
/// radius) overlapping by 6 % of their radius, added after ten steps of
/// two large ones, stop the next step, ordinary or without pair results;
/// with the large spheres' threshold (5 % of R, five times their
/// overlap) the guard would not look at them.
#[test]
fn the_overlap_guard_takes_the_size_of_particles_added_between_steps() {
    for lean in [false, true] {
        let material = friction_material();
        let large = [
            seed(Vector3::zeros(), R, Vector3::zeros()),
            seed(Vector3::new(10.0 * R, 0.0, 0.0), R, Vector3::zeros()),
        ];
        let mut s = system(material.clone(), &large, Vec::new(), 2e-8);
        s.energy.disabled = true;
        for _ in 0..10 {
            s.step().unwrap();
        }
        let (r, at) = (0.1 * R, Vector3::new(0.0, 20.0 * R, 0.0));
        let half = Vector3::new(r - 0.03 * r, 0.0, 0.0);
        for x in [at - half, at + half] {
            s.particles
                .push_sphere(&seed(x, r, Vector3::zeros()), material.density);
        }
        s.initialise();
        let outcome = match lean {
            false => s.step(),
            true => s.steps_without_pair_results(1),
        };
        let message = outcome
            .expect_err("the guard must stop the step")
            .to_string();
        assert!(
            message.contains("particles 2 and 3") && message.contains("exceeds 5 %"),
            "{message}"
        );
    }
}

/// Reading the pair results after a step that skipped them is a
/// programming error, and says so.
#[test]
#[should_panic(expected = "pair results read after a step without pair results")]
fn pair_results_after_a_step_without_them_are_refused() {
    on_threads(1, || {
        let mut s = packed_box();
        s.energy.disabled = true;
        for _ in 0..3 {
            s.step_without_pair_results().unwrap();
        }
        let _ = s.contacts.results();
    });
}

/// Such a step leaves the accelerations unwritten (nobody reads the state
/// at the force instant after it); reading the synchronous velocities then
/// is a programming error too, and says so, while the stored half-step
/// velocities stay readable.
#[test]
#[should_panic(expected = "accelerations read after a step without pair results")]
fn velocities_at_the_force_instant_after_a_step_without_pair_results_are_refused() {
    on_threads(1, || {
        let mut s = packed_box();
        s.energy.disabled = true;
        for _ in 0..3 {
            s.step_without_pair_results().unwrap();
        }
        assert!(s.accelerations_stale);
        assert!(s.kinetic_energy() > 0.0);
        let _ = s.velocity_now(0);
    });
}

/// With the energy audit on, a step without pair results still writes the
/// accelerations (the audit reads the velocities at the force instant).
#[test]
fn the_energy_audit_keeps_the_accelerations_current() {
    on_threads(1, || {
        let mut s = packed_box();
        assert!(!s.energy.disabled);
        for _ in 0..3 {
            s.step_without_pair_results().unwrap();
        }
        assert!(!s.accelerations_stale);
        let _ = s.velocity_now(0);
    });
}

/// The packed box with every third particle a tri-axial ellipsoid (axes
/// 1 : 0.85 : 0.7 of its sphere's radius), without the energy audit.
fn ellipsoid_box() -> DemSystem {
    let mut s = packed_box();
    let material = friction_material();
    let mut particles = fexdem::dem::particles::Particles::default();
    let (seeds, _) = lattice();
    for (k, seed) in seeds.iter().enumerate() {
        if k % 3 == 1 {
            let axes = Vector3::new(seed.radius, 0.85 * seed.radius, 0.7 * seed.radius);
            particles
                .push_ellipsoid(seed, axes, material.density)
                .unwrap();
        } else {
            particles.push_sphere(seed, material.density);
        }
    }
    let walls = std::mem::take(&mut s.walls);
    let mut s = DemSystem::new(particles, vec![material], walls, 2e-8);
    s.gravity = Vector3::new(0.0, 0.0, -9.81);
    s.energy.disabled = true;
    s
}

/// The law of the mixed (ellipsoid) pair loop in lanes, without the
/// energy audit, against the scalar law with it: the same trajectory bit
/// for bit over 600 steps of the ellipsoid box, with many contacts of an
/// ellipsoid made, kept and ended, on one thread and on two.
#[test]
fn ellipsoid_pairs_give_the_lanes_the_scalar_bits() {
    let run = |audit: bool, threads: usize| {
        on_threads(threads, || {
            let mut s = ellipsoid_box();
            s.energy.disabled = !audit;
            let mut with_ellipsoid = 0usize;
            for _ in 0..600 {
                s.step().unwrap();
                let p = &s.particles;
                let ellipsoid =
                    |m: usize| p.shape[m] != fexdem::dem::particles::ParticleShape::Sphere;
                with_ellipsoid += (0..s.neighbours.len())
                    .filter(|&k| s.contacts.result[k].overlap > 0.0)
                    .filter(|&k| {
                        ellipsoid(s.neighbours.pair_i[k] as usize)
                            || ellipsoid(s.neighbours.pair_j[k] as usize)
                    })
                    .count();
            }
            (state_bits(&s), with_ellipsoid)
        })
    };
    let (lanes, with_ellipsoid) = run(false, 1);
    let (scalar, _) = run(true, 1);
    let (lanes_two, _) = run(false, 2);
    assert!(
        with_ellipsoid > 1000,
        "{with_ellipsoid} contact-steps with an ellipsoid"
    );
    assert!(lanes == scalar, "the lanes and the scalar law differ");
    assert!(lanes == lanes_two, "one and two threads differ");
}

/// With ellipsoids a step without pair results runs the general one-pass
/// pair loop and adds each contact onto its particles (one thread; on two
/// the ordinary parallel loops run), and a run of them on one thread keeps
/// the state in the body records: the same trajectory bits as `step`.
/// A third of the packed box's particles are tri-axial ellipsoids, so
/// ellipsoid–ellipsoid, ellipsoid–sphere and sphere–sphere contacts are
/// made, kept and ended against the walls and the moving lid.
#[test]
fn ellipsoids_without_pair_results_follow_the_same_trajectory_bits() {
    let make = ellipsoid_box;
    let run =
        |stepping, threads: usize| on_threads(threads, || steps_then_bits(make(), 800, stepping));
    let (full, _, touching) = run(Stepping::Full, 1);
    let (lean, skipped, _) = run(Stepping::WithoutResults, 1);
    let (lean_two, skipped_two, _) = run(Stepping::WithoutResults, 2);
    let (batched_two, _, _) = run(Stepping::Batched, 2);
    // (on one thread the batched kicks leave the state in the records)
    let (batched, _, _) = run(Stepping::Batched, 1);
    assert!(
        skipped >= 800 * 15 / 16 - 1,
        "{skipped} steps skipped the results"
    );
    assert_eq!(
        skipped_two, 0,
        "two threads keep the results with ellipsoids"
    );
    assert!(touching > 100, "{touching} touching pairs");
    assert!(full == lean, "one thread: the trajectories differ");
    assert!(full == lean_two, "two threads: the trajectories differ");
    assert!(
        full == batched_two,
        "batched on two threads: the trajectories differ"
    );
    assert!(
        full == batched,
        "batched on one thread: the trajectories differ"
    );
}

/// The explicit-stability sums (`stability::stability_sums`) are, bit for
/// bit and for 1 and 2 threads, each particle's own contacts summed in list
/// order: its pairs as
/// second body, then as first body, then its walls, each adding
/// `k_n w` and `c_n w` with `c_n = 2 ξ sqrt(m* k_n)`,
/// `w = 1/m + |r × n|²/I` (spheres); fixed particles get zero.
#[test]
fn stability_sums_are_each_particles_contacts_in_list_order() {
    use fexdem::dem::stability::{stability_sums, StabilitySums};
    let settled = |threads: usize| {
        on_threads(threads, || {
            let (mut seeds, lengths) = lattice();
            for seed in seeds.iter_mut().step_by(7) {
                seed.fixed = true;
            }
            let mut s = packed_box_of((seeds, lengths));
            for _ in 0..800 {
                s.step().unwrap();
            }
            let sums = stability_sums(&s);
            (s, sums)
        })
    };
    let (s, sums) = settled(1);
    let (_, sums_two_threads) = settled(2);
    let p = &s.particles;
    let results = s.contacts.results();
    // (one material: one pair law; the walls' laws of the same material)
    let pair_xi = s.pair_laws[0].normal_damping_ratio;
    let add = |sums: &mut StabilitySums,
               xi: f64,
               m: usize,
               r: &fexdem::dem::contact::PairResult,
               arm: Vector3<f64>| {
        let c = 2.0 * xi * (r.mass_effective * r.normal_stiffness).sqrt();
        let w = 1.0 / p.mass[m] + arm.cross(&r.normal).norm_squared() / p.inertia[m].x;
        sums.stiffness += r.normal_stiffness * w;
        sums.damping += c * w;
        sums.contacts += 1;
    };
    let n_walls = s.walls.len();
    let (mut pair_contacts, mut fixed_with_contacts) = (0, 0);
    for m in 0..p.len() {
        let mut expected = StabilitySums::default();
        for &k in s.neighbours.pairs_as_second(m) {
            let (k, i) = (k as usize, s.neighbours.pair_i[k as usize] as usize);
            if results[k].overlap > 0.0 {
                let r = &results[k];
                add(
                    &mut expected,
                    pair_xi,
                    m,
                    r,
                    r.point - p.position[i] - (p.position[m] - p.position[i]),
                );
            }
        }
        for k in s.neighbours.pairs_as_first(m) {
            if results[k].overlap > 0.0 {
                add(
                    &mut expected,
                    pair_xi,
                    m,
                    &results[k],
                    results[k].point - p.position[m],
                );
            }
        }
        for w in 0..n_walls {
            let r = &s.wall_results()[m * n_walls + w];
            if r.overlap > 0.0 {
                let xi = s.wall_laws[w].normal_damping_ratio;
                add(&mut expected, xi, m, r, r.point - p.position[m]);
            }
        }
        pair_contacts += expected.contacts;
        if p.fixed[m] {
            fixed_with_contacts += (expected.contacts > 0) as usize;
            expected = StabilitySums::default();
        }
        assert_eq!(sums[m], expected, "particle {m}");
        assert_eq!(sums_two_threads[m], expected, "particle {m}, 2 threads");
    }
    assert!(pair_contacts > 500, "{pair_contacts} contacts");
    assert!(
        fixed_with_contacts > 10,
        "{fixed_with_contacts} fixed particles touch"
    );
}

/// The state check after the kick names the lowest-numbered bad particle,
/// for 1 and 2 threads, over several chunks of particles: with a NaN
/// velocity at particle 1,234 that one ("non-finite"), else the first
/// particle of the top layer (3,600), which a shrunken domain leaves
/// outside ("left the domain").
#[test]
fn the_first_bad_particle_is_named_for_any_thread_count() {
    let failure = |threads: usize, nan: bool| {
        on_threads(threads, || {
            let (seeds, lengths) = lattice_of(20, 20, 10);
            let mut s = packed_box_of((seeds, lengths));
            s.step().unwrap();
            // below the centres of the top layer (z = 9.5 pitch), above the rest
            s.domain.1.z = 9.0 * 1.99 * R;
            if nan {
                s.particles.velocity[1234].y = f64::NAN;
            }
            let s_before = s.clone();
            let stepped = s.step().expect_err("a bad particle").to_string();
            // (the batched steps find it in their first kick, whose chunk
            // then is not drifted: the message is the same)
            let mut batched = s_before;
            let batched = batched
                .steps_without_pair_results(3)
                .expect_err("a bad particle")
                .to_string();
            assert_eq!(batched, stepped, "{threads} threads");
            stepped
        })
    };
    for threads in [1, 2] {
        let left = failure(threads, false);
        assert!(
            left.contains("particle 3600 left the domain"),
            "{threads} threads: {left}"
        );
        let nan = failure(threads, true);
        assert!(
            nan.contains("particle 1234 has a non-finite"),
            "{threads} threads: {nan}"
        );
    }
}

/// A particle that leaves the domain in the middle of a run of steps
/// without pair results — whose kicks leave the positions and velocities
/// in the body records, the particle arrays behind — is named at the step
/// of `step`, with the position `step` reports: the arrays are brought up
/// to date before the message is written. Particle 3,600 (the first of
/// the top layer, which no lid holds down here) flies up at 400 m/s, past
/// half the skin after 16 steps (the neighbour list is rebuilt in the
/// run), and crosses the top of the domain, 0.32 mm above it, at the
/// 40th; 1 and 2 threads.
#[test]
fn a_particle_leaving_in_a_run_of_steps_without_pair_results_is_named_as_by_step() {
    let failure = |threads: usize, batched: bool| {
        on_threads(threads, || {
            let (seeds, lengths) = lattice_of(20, 20, 10);
            let mut s = packed_box_of((seeds, lengths));
            s.walls.truncate(5);
            s.energy.disabled = true;
            s.step().unwrap();
            s.domain.1.z = s.particles.position[3600].z + 0.32 * R;
            s.particles.velocity[3600] = Vector3::new(0.0, 0.0, 400.0);
            let builds = s.neighbours.builds;
            let failure = run_until_it_stops(&mut s, batched);
            assert!(s.neighbours.builds > builds, "a rebuild in the run");
            failure
        })
    };
    for threads in [1, 2] {
        let (stepped, step) = failure(threads, false);
        assert!(
            stepped.contains("particle 3600 left the domain"),
            "{threads} threads: {stepped}"
        );
        assert!((30..64).contains(&step), "step {step}: {stepped}");
        assert_eq!(failure(threads, true), (stepped, step), "{threads} threads");
    }
}

/// The message and step number of the error that stops `s` within 200
/// steps: one run of `steps_without_pair_results` (`batched`) or 200
/// single `step`s.
fn run_until_it_stops(s: &mut DemSystem, batched: bool) -> (String, u64) {
    let error = if batched {
        s.steps_without_pair_results(200)
            .expect_err("the run stops")
    } else {
        (0..200)
            .try_for_each(|_| s.step())
            .expect_err("the run stops")
    };
    (error.to_string(), s.step)
}

/// An overlap with a wall beyond the guard's 5 % in a run of steps
/// without pair results — where, on one thread, each chunk of particles
/// has its walls, kick and drift right after its pairs, and the guard
/// reads the chunks' findings only at the end of the evaluation — stops
/// the run at the step of `step` with its message. Particle 3,400 (the
/// fourth of the 4,000 particles' chunks of 1,024, at the wall x = 0)
/// is thrown at that wall at 400 m/s; 1 and 2 threads.
#[test]
fn a_wall_overlap_in_a_run_of_steps_without_pair_results_is_named_as_by_step() {
    let failure = |threads: usize, batched: bool| {
        on_threads(threads, || {
            let (seeds, lengths) = lattice_of(20, 20, 10);
            let mut s = packed_box_of((seeds, lengths));
            s.energy.disabled = true;
            s.step().unwrap();
            s.particles.velocity[3400] = Vector3::new(-400.0, 0.0, 0.0);
            run_until_it_stops(&mut s, batched)
        })
    };
    for threads in [1, 2] {
        let (stepped, step) = failure(threads, false);
        assert!(
            stepped.contains("between particle 3400 and wall 0 exceeds 5 %"),
            "{threads} threads: {stepped}"
        );
        assert!(step % 64 != 0, "step {step} is not a stability-check step");
        assert_eq!(failure(threads, true), (stepped, step), "{threads} threads");
    }
}

/// A wall that leaps away (by more than half the skin, so the near-wall
/// marks are made anew and no longer mark it near the sphere it touched)
/// ends that contact at the next evaluation: the contact loop still visits
/// the sphere, as it holds a contact, clears the slot, and the sphere then
/// feels gravity alone. (Visiting only the particles near a wall after the
/// leap would leave the old contact force in place.)
#[test]
fn a_contact_with_a_wall_that_leaps_away_ends() {
    let sphere = seed(Vector3::new(0.0, 0.0, R - 1e-6), R, Vector3::zeros());
    // (a second sphere far off, so that there is a neighbour list)
    let other = seed(Vector3::new(0.0, 0.0, 20.0 * R), R, Vector3::zeros());
    let walls = vec![fixed_wall(Vector3::zeros(), Vector3::z())];
    let mut s = system(friction_material(), &[sphere, other], walls, 2e-8);
    s.gravity = Vector3::new(0.0, 0.0, -9.81);
    s.step().unwrap();
    assert_eq!(s.walls[0].contacts, 1, "the sphere rests on the floor");
    assert!(
        s.particles.acceleration[0].z > 0.0,
        "pushed up by the floor"
    );
    // (the skin is a quarter radius: the leap is 40 skins)
    s.walls[0].point.z -= 10.0 * R;
    s.step().unwrap();
    assert_eq!(s.walls[0].contacts, 0);
    assert_eq!(s.wall_touching[0], 0);
    assert_eq!(s.wall_results()[0].overlap, 0.0);
    let a = s.particles.acceleration[0];
    assert!(
        (a - s.gravity).norm() <= 1e-12 * 9.81,
        "free fall after the leap: {a:?}"
    );
}
