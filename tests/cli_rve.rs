//! `fexdem rve` from the command line: bad input gives exit 2 and names the
//! key or line, failures give exit 3 and name the particle and step,
//! nothing is left in DIR, and results do not depend on the thread count.

use std::path::{Path, PathBuf};
use std::process::Command;

fn fexdem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fexdem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

const MATERIAL: &str = r#"
[[material]]
name = "quartz"
young = 4.5e10
poisson = 0.25
density = 2650.0
friction = 0.5
restitution = 0.5
"#;

/// Two spheres approaching head-on, one wall below.
fn two_spheres(extra: &str) -> String {
    format!(
        r#"
[run]
dt = 1.0e-7
steps = 2000
output_every = 100
{MATERIAL}
[[particle]]
position = [0.0, 0.0, 0.0]
radius = 1.0e-3
velocity = [0.1, 0.0, 0.0]
material = "quartz"

[[particle]]
position = [2.02e-3, 0.0, 0.0]
radius = 1.0e-3
velocity = [-0.1, 0.0, 0.0]
material = "quartz"
{extra}
"#
    )
}

/// Run `fexdem rve` on config text; returns (exit code, stderr, out dir).
fn run_rve(name: &str, config: &str, threads: usize) -> (i32, String, PathBuf) {
    let dir = scratch(name);
    let file = dir.join("config.toml");
    std::fs::write(&file, config).expect("write config");
    let out = dir.join("out");
    let result = fexdem()
        .args([
            "rve",
            file.to_str().expect("path"),
            "--out",
            out.to_str().expect("path"),
            "--quiet",
        ])
        .args(["--threads", &threads.to_string()])
        .output()
        .expect("run fexdem");
    (
        result.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&result.stderr).into_owned(),
        out,
    )
}

fn assert_bad_input(name: &str, config: &str, needles: &[&str]) {
    let (code, stderr, out) = run_rve(name, config, 1);
    assert_eq!(code, 2, "{name}: expected exit 2, stderr: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{name}: stderr should mention `{needle}`: {stderr}"
        );
    }
    assert!(!out.exists(), "{name}: nothing may be written to DIR");
}

#[test]
fn a_good_run_writes_every_file() {
    let (code, stderr, out) = run_rve(
        "good",
        &two_spheres("[output]\ncontact_history = true\nevery = 5"),
        1,
    );
    assert_eq!(code, 0, "{stderr}");
    for file in [
        "history.csv",
        "particles.csv",
        "contact_history.csv",
        "state.json",
        "stress.json",
    ] {
        assert!(out.join(file).exists(), "{file} missing");
    }
    let particles = std::fs::read_to_string(out.join("particles.csv")).expect("particles");
    assert!(particles.starts_with("id,x,y,z,r,a,b,c,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n"));
    let contacts = std::fs::read_to_string(out.join("contact_history.csv")).expect("contacts");
    assert!(contacts.starts_with("step,time,a,b,overlap,fn,ft,fx,fy,fz,px,py,pz\n"));
    assert!(
        contacts.lines().count() > 2,
        "the spheres collide, so contacts are recorded"
    );
}

#[test]
fn unknown_key_is_named() {
    assert_bad_input(
        "unknown",
        &two_spheres("[gravity]\ng = [0.0, 0.0, -9.81]\ngee = 1.0"),
        &["config.toml", "gee"],
    );
}

#[test]
fn missing_material_is_named() {
    let config = two_spheres("").replace(
        "material = \"quartz\"\n\n[[particle]]",
        "material = \"glass\"\n\n[[particle]]",
    );
    assert_bad_input("material", &config, &["glass", "[[particle]] 0"]);
}

#[test]
fn negative_radius_is_refused() {
    let config = two_spheres("").replacen("radius = 1.0e-3", "radius = -1.0e-3", 1);
    assert_bad_input("radius", &config, &["[[particle]] 0.radius", "positive"]);
}

#[test]
fn zero_wall_normal_is_refused() {
    let wall =
        "[[wall]]\npoint = [0.0, 0.0, -2.0e-3]\nnormal = [0.0, 0.0, 0.0]\nmaterial = \"quartz\"";
    assert_bad_input(
        "normal",
        &two_spheres(wall),
        &["[[wall]] 0.normal", "non-zero"],
    );
}

#[test]
fn different_materials_need_an_interaction() {
    let glass = MATERIAL.replace("quartz", "glass");
    let config = two_spheres(&glass).replacen(
        "material = \"quartz\"\n\n[[particle]]",
        "material = \"glass\"\n\n[[particle]]",
        1,
    );
    assert_bad_input(
        "interaction",
        &config,
        &["[[interaction]]", "glass", "quartz"],
    );
}

#[test]
fn malformed_packing_line_is_named() {
    let dir = scratch("csv");
    std::fs::write(
        dir.join("packing.csv"),
        "x,y,z,r\n0,0,0,1e-3\n0.01,0,zero,1e-3\n",
    )
    .expect("csv");
    let config = format!(
        "[run]\ndt = 1e-7\nsteps = 10\n{MATERIAL}\n[particles]\nfile = \"{}\"\nmaterial = \"quartz\"\n",
        dir.join("packing.csv").display()
    );
    assert_bad_input("csvline", &config, &["packing.csv", "line 3", "column 3"]);
}

#[test]
fn excessive_overlap_stops_with_exit_3_naming_the_particles() {
    // 10 % overlap of the radius at the start.
    let config = two_spheres("").replace(
        "position = [2.02e-3, 0.0, 0.0]",
        "position = [1.9e-3, 0.0, 0.0]",
    );
    let (code, stderr, out) = run_rve("overlap", &config, 1);
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("particles 0 and 1") && stderr.contains("step 0"),
        "{stderr}"
    );
    assert!(!out.exists(), "a failed run must not leave DIR");
}

#[test]
fn a_time_step_beyond_the_contact_limit_is_refused_unless_forced() {
    // The critical step of these 1 mm spheres at 0.2 m/s is ~5e-6 s at the
    // maximum overlap (6.8e-7 m), so 0.3 of it is 1.5e-6 s < dt = 4e-6 s.
    let config = two_spheres("")
        .replace("dt = 1.0e-7", "dt = 4.0e-6")
        .replace("steps = 2000", "steps = 200");
    let (code, stderr, _) = run_rve("dt", &config, 1);
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("critical") && stderr.contains("force_dt"),
        "{stderr}"
    );
    let forced = config.replace("[run]\n", "[run]\nforce_dt = true\n");
    let (code, stderr, _) = run_rve("dtforced", &forced, 1);
    assert_ne!(code, 2, "force_dt is a valid key: {stderr}");
}

#[test]
fn steps_zero_probes_without_moving() {
    let config = two_spheres("")
        .replace("steps = 2000", "steps = 0")
        .replace(
            "position = [2.02e-3, 0.0, 0.0]",
            "position = [1.99e-3, 0.0, 0.0]",
        );
    let (code, stderr, out) = run_rve("probe", &config, 1);
    assert_eq!(code, 0, "{stderr}");
    let particles = std::fs::read_to_string(out.join("particles.csv")).expect("particles");
    let row: Vec<f64> = particles
        .lines()
        .nth(2)
        .expect("row")
        .split(',')
        .map(|v| v.parse().expect("number"))
        .collect();
    assert_eq!(row[1], 1.99e-3, "x of particle 1 must be unchanged");
    let history = std::fs::read_to_string(out.join("history.csv")).expect("history");
    assert_eq!(history.lines().count(), 2, "one row for the probed state");
}

fn deposition_config() -> String {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/deposition.toml"))
            .expect("shipped");
    // 0.05 s of fall: the lowest layer lands and the spheres collide.
    text.replace("max_steps = 3000000", "max_steps = 100000")
}

#[test]
fn results_are_bit_identical_for_one_and_two_threads() {
    let (c1, e1, out1) = run_rve("threads1", &deposition_config(), 1);
    let (c2, e2, out2) = run_rve("threads2", &deposition_config(), 2);
    assert_eq!((c1, c2), (0, 0), "{e1} {e2}");
    let a = std::fs::read(out1.join("particles.csv")).expect("particles 1");
    let b = std::fs::read(out2.join("particles.csv")).expect("particles 2");
    assert!(
        a == b,
        "particles.csv differs between --threads 1 and --threads 2"
    );
    let h1 = std::fs::read(out1.join("history.csv")).expect("history 1");
    let h2 = std::fs::read(out2.join("history.csv")).expect("history 2");
    assert!(h1 == h2, "history.csv differs between thread counts");
}

/// An oedometer without `max_steps` is bounded by its drive: it must run
/// (its output-size estimate used to be u64::MAX steps, refused as "not
/// enough free space"), and its top wall must stop after travelling
/// `axial_strain · h₀`. One sphere r = 1 mm rests on the floor under a top
/// wall at h₀ = 2.5 mm; ε = 0.1 at 100 /s moves the wall at v = 0.25 m/s
/// by 0.25 mm (it never reaches the sphere) in 10,000 steps of 1e-7 s.
#[test]
fn an_oedometer_without_max_steps_runs_to_its_axial_strain() {
    let config = format!(
        r#"
[run]
dt = 1.0e-7
output_every = 1000
{MATERIAL}
[[particle]]
position = [0.0, 0.0, 1.0e-3]
radius = 1.0e-3
material = "quartz"

[[wall]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "quartz"

[[wall]]
point = [0.0, 0.0, 2.5e-3]
normal = [0.0, 0.0, -1.0]
material = "quartz"

[scenario]
kind = "oedometer"
strain_rate = 100.0
axial_strain = 0.1
rest_steps = 100
"#
    );
    let (code, stderr, out) = run_rve("oedometer_drive", &config, 1);
    assert_eq!(code, 0, "{stderr}");
    let history = std::fs::read_to_string(out.join("history.csv")).expect("history");
    let mut lines = history.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let last: Vec<&str> = lines.last().expect("rows").split(',').collect();
    let column = |name: &str| -> f64 {
        let k = header.iter().position(|h| *h == name).expect("column");
        last[k].parse().expect("number")
    };
    // The plane position p·n of the top wall (n = -e_z) is -z.
    let travel_per_step = 0.25 * 1.0e-7;
    let top = -column("wall1_pos");
    assert!(
        (top - 2.25e-3).abs() <= travel_per_step,
        "the top wall stops at h0 (1 - eps) = 2.25e-3 m within one step's travel, got {top:e}"
    );
    // 10,000 driven steps (one less when round-off puts the last one past
    // ε h₀), then 100 at rest.
    let step = column("step");
    assert!((10_099.0..=10_100.0).contains(&step), "steps {step}");
}

/// `[run] sort_every = 1` re-sorts the spheres along the Morton curve at
/// every neighbour-list build. In the first 0.01 s of the deposition the
/// spheres fall freely (no contact yet: each force is gravity alone), so
/// the run that re-sorts must write the same `particles.csv`, byte for
/// byte, as the one that does not — rows by particle id — and the same
/// stresses in `history.csv` (the stress input lists the particles by
/// id). The columns after the stresses (kinetic energy, unbalanced-force
/// ratio, void ratio, wall forces, the energy balance) are sums over the
/// particles in storage order, some accumulated over the steps: they may
/// differ by round-off (relative 1e-16 per step over 20,000 steps; 1e-10
/// of the column's value, or of the row's largest energy, is bound
/// enough). Its VTK frames, which list the particles in storage order with
/// their ids, differ.
#[test]
fn a_run_that_resorts_writes_its_particles_by_id() {
    let config = deposition_config().replace("max_steps = 100000", "max_steps = 20000");
    let sorted = config.replace("seed = 42", "seed = 42\nsort_every = 1");
    assert_ne!(config, sorted, "the key is added to [run]");
    let (c0, e0, plain) = run_rve("unsorted", &config, 1);
    let (c1, e1, resorted) = run_rve("sorted", &sorted, 1);
    assert_eq!((c0, c1), (0, 0), "{e0} {e1}");
    let read = |dir: &Path, file: &str| std::fs::read_to_string(dir.join(file)).expect(file);
    assert!(
        read(&plain, "particles.csv") == read(&resorted, "particles.csv"),
        "particles.csv differs when the particles are re-sorted"
    );
    let (a, b) = (read(&plain, "history.csv"), read(&resorted, "history.csv"));
    let header: Vec<&str> = a.lines().next().expect("header").split(',').collect();
    let sums_from = header
        .iter()
        .position(|&c| c == "kinetic_energy")
        .expect("a kinetic_energy column");
    let exact =
        |k: usize| k < sums_from || header[k] == "coordination" || header[k].ends_with("_pos");
    let energy = |k: usize| {
        ["energy_", "work_", "dissipated_"]
            .iter()
            .any(|p| header[k].starts_with(p))
    };
    for (row_a, row_b) in a.lines().zip(b.lines()).skip(1) {
        let (x, y): (Vec<&str>, Vec<&str>) =
            (row_a.split(',').collect(), row_b.split(',').collect());
        let number = |s: &str| s.parse::<f64>().expect("a number");
        let energy_scale = (0..header.len())
            .filter(|&k| energy(k))
            .map(|k| number(x[k]).abs())
            .fold(0.0, f64::max);
        for k in 0..header.len() {
            if exact(k) {
                assert_eq!(x[k], y[k], "{} at step {}", header[k], x[0]);
                continue;
            }
            let (u, v) = (number(x[k]), number(y[k]));
            let scale = if energy(k) { energy_scale } else { u.abs() };
            assert!(
                x[k] == y[k] || (u - v).abs() <= 1e-10 * scale,
                "{} at step {}: {} against {}",
                header[k],
                x[0],
                x[k],
                y[k]
            );
        }
    }
    assert_eq!(a.lines().count(), b.lines().count(), "history rows");
    let ids: Vec<String> = std::fs::read_to_string(resorted.join("particles.csv"))
        .expect("particles.csv")
        .lines()
        .skip(1)
        .map(|row| row.split(',').next().unwrap_or("").to_string())
        .collect();
    assert!(ids.iter().enumerate().all(|(k, id)| *id == k.to_string()));
    let frame = |dir: &Path| {
        let mut frames: Vec<_> = std::fs::read_dir(dir.join("vtk"))
            .expect("vtk dir")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().contains("particles_"))
            .collect();
        frames.sort();
        std::fs::read(frames.last().expect("a particle frame")).expect("read frame")
    };
    assert!(
        frame(&plain) != frame(&resorted),
        "the re-sort left the storage order as generated"
    );
}
