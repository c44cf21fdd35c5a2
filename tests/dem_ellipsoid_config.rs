//! Ellipsoids from user input: `[[particle]] semi_axes`, `[particles]
//! generate = { shape = "ellipsoid", aspect }`, and the 11-column packing
//! CSV (r = 0 marks an ellipsoid). Mass and inertia follow the exact
//! volume; bad input names the key or the line.

use fexdem::config::load_rve_config;
use fexdem::io::packing_csv::{packing_text, parse_packing};
use nalgebra::Vector3;
use std::f64::consts::PI;

const MATERIAL: &str = r#"
[run]
dt = 1.0e-7
steps = 10
seed = 3
[[material]]
name = "quartz"
young = 4.5e10
poisson = 0.25
density = 2650.0
friction = 0.5
restitution = 0.5
"#;

fn load(name: &str, body: &str) -> fexdem::error::Result<fexdem::config::RveSpec> {
    let dir = std::env::temp_dir().join(format!("fexdem-ellcfg-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("config.toml");
    std::fs::write(&path, format!("{MATERIAL}\n{body}")).expect("write");
    let spec = load_rve_config(&path);
    let _ = std::fs::remove_dir_all(&dir);
    spec
}

/// The message of an error that must occur.
fn error_of<T>(result: fexdem::error::Result<T>) -> String {
    match result {
        Ok(_) => panic!("the input must be refused"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn explicit_ellipsoid_has_exact_mass_and_inertia() {
    let spec = load(
        "explicit",
        r#"
[[particle]]
position = [0.0, 0.0, 0.01]
semi_axes = [2.0e-3, 1.6e-3, 1.2e-3]
orientation = [0.0, 0.0, 0.0, 2.0]
material = "quartz"
[[particle]]
position = [0.01, 0.0, 0.01]
radius = 1.0e-3
material = "quartz"
"#,
    )
    .expect("config");
    let p = &spec.system.particles;
    assert!(!p.is_sphere(0) && p.is_sphere(1));
    let (a, b, c) = (2.0e-3, 1.6e-3, 1.2e-3);
    let mass = 2650.0 * 4.0 / 3.0 * PI * a * b * c;
    assert!((p.mass[0] - mass).abs() < 1e-14 * mass);
    let inertia = Vector3::new(b * b + c * c, a * a + c * c, a * a + b * b) * (mass / 5.0);
    assert!((p.inertia[0] - inertia).norm() < 1e-14 * inertia.norm());
    assert_eq!(p.radius[0], a, "bounding radius = a");
    // The quaternion is normalised: [0, 0, 0, 2] is a half turn about z.
    assert!((p.orientation[0].into_inner().norm() - 1.0).abs() < 1e-15);
    assert!((p.orientation[0].transform_vector(&Vector3::x()) + Vector3::x()).norm() < 1e-15);
    assert_eq!(p.csv_radius(0), 0.0);
    assert_eq!(p.csv_radius(1), 1.0e-3);
}

#[test]
fn bad_ellipsoid_input_names_the_key() {
    for (body, needle) in [
        ("semi_axes = [1.0e-3, 2.0e-3, 0.5e-3]", "a >= b >= c"),
        ("semi_axes = [1.0e-3, 1.0e-3, 0.0]", "finite and > 0"),
        (
            "semi_axes = [1.0e-3, 1.0e-3, 1.0e-3]\nradius = 1.0e-3",
            "not both",
        ),
    ] {
        let text =
            format!("[[particle]]\nposition = [0.0, 0.0, 0.0]\nmaterial = \"quartz\"\n{body}\n");
        let err = error_of(load("bad", &text));
        assert!(
            err.contains("[[particle]] 0") && err.contains(needle),
            "{err}"
        );
    }
    let text = r#"[particles]
generate = { n = 10, radius_min = 1.0e-3, radius_max = 2.0e-3, shape = "ellipsoid", aspect = [1.0, 0.5, 0.8], box = [0.0, 0.0, 0.0, 0.02, 0.02, 0.02], material = "quartz" }
"#;
    let err = error_of(load("aspect", text));
    assert!(err.contains("[particles] generate.aspect"), "{err}");
}

#[test]
fn generated_ellipsoids_have_the_aspect_and_random_orientations() {
    let spec = load(
        "generate",
        r#"[particles]
generate = { n = 40, radius_min = 1.0e-3, radius_max = 2.0e-3, shape = "ellipsoid", aspect = [1.0, 0.8, 0.6], box = [0.0, 0.0, 0.0, 0.02, 0.02, 0.02], material = "quartz" }
"#,
    )
    .expect("config");
    let p = &spec.system.particles;
    assert_eq!(p.len(), 40);
    let mut mean_axis = Vector3::zeros();
    for i in 0..p.len() {
        let s = p.semi_axes[i];
        assert!(!p.is_sphere(i));
        assert!((1.0e-3..=2.0e-3).contains(&s.x));
        assert!((s.y - 0.8 * s.x).abs() < 1e-15 && (s.z - 0.6 * s.x).abs() < 1e-15);
        // Bounding spheres do not overlap, so neither do the ellipsoids.
        for j in 0..i {
            assert!((p.position[i] - p.position[j]).norm() >= p.radius[i] + p.radius[j]);
        }
        let major = p.orientation[i].transform_vector(&Vector3::x());
        mean_axis += major.map(|x| x * x);
    }
    // Uniform orientations: E[(R e_x)_k²] = 1/3 for each k; with 40 samples
    // the standard error of each mean is sqrt(4/45/40) ≈ 0.047; 4 sigma.
    mean_axis /= p.len() as f64;
    for k in 0..3 {
        assert!((mean_axis[k] - 1.0 / 3.0).abs() < 0.19, "{mean_axis}");
    }
}

#[test]
fn packing_csv_reads_and_writes_ellipsoids() {
    let text = "x,y,z,r,a,b,c,qw,qx,qy,qz\n\
                0.0,0.0,0.0,0,2e-3,1.6e-3,1.2e-3,1,0,0,0\n\
                0.01,0.0,0.0,1.5e-3,1.5e-3,1.5e-3,1.5e-3,1,0,0,0\n\
                0.02,0.0,0.0,0,2e-3,1e-3,1e-3,0,1,0,0\n";
    let entries = parse_packing(text, "bed.csv", 0).expect("parse");
    assert_eq!(entries.len(), 3);
    assert_eq!(
        entries[0].semi_axes,
        Some(Vector3::new(2e-3, 1.6e-3, 1.2e-3))
    );
    assert_eq!(entries[1].semi_axes, None);
    assert_eq!(entries[1].seed.radius, 1.5e-3);
    assert!(
        (entries[2].seed.orientation.transform_vector(&Vector3::y()) + Vector3::y()).norm() < 1e-15
    );
    // Round trip through packing_text.
    let mut particles = fexdem::dem::particles::Particles::default();
    for e in &entries {
        particles.push(&e.seed, e.semi_axes, 2650.0).expect("push");
    }
    let again = parse_packing(&packing_text(&particles), "again.csv", 0).expect("reparse");
    assert_eq!(again, entries);
    // Headerless 11 columns are accepted; bad rows name the line.
    assert!(parse_packing("0,0,0,0,2e-3,1e-3,1e-3,1,0,0,0\n", "h.csv", 0).is_ok());
    for (bad, needle) in [
        ("x,y,z,r\n0,0,0,0\n", "no a,b,c"),
        (
            "x,y,z,r,a,b,c,qw,qx,qy,qz\n0,0,0,0,1e-3,2e-3,1e-3,1,0,0,0\n",
            "a >= b >= c",
        ),
        (
            "x,y,z,r,a,b,c,qw,qx,qy,qz\n0,0,0,0,2e-3,1e-3,1e-3,0,0,0,0\n",
            "quaternion",
        ),
        ("0,0,0,0,1\n", "4 columns"),
    ] {
        let err = error_of(parse_packing(bad, "bad.csv", 0));
        assert!(
            err.contains("bad.csv: line") && err.contains(needle),
            "{err}"
        );
    }
}
