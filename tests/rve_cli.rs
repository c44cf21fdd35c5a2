//! `fexdem rve` with `[scenario] kind = "strain_path"`: a 27-sphere
//! simple-cubic lattice (spacing s, Hertz overlap δ) in a periodic cell and
//! in a walled cell, compressed by ε_zz = −1e-5. The lattice deforms
//! affinely, so the results have closed forms. The increment is applied at
//! the constant rate L = ε / (steps Δt), so the cell stretches by
//! λ = exp(ε) (periodic: exactly the step maps exp(Δt L); walls: the
//! product (1 + ε/steps)^steps, within ε²/(2 steps) = 3e-13 of it):
//! V = λ V₀ and σ_zz = −F(δ − (λ − 1) s)/s² (the z branches and V scale
//! alike), with the Hertz
//! pair force F(δ) = (4/3) E* sqrt(r/2) δ^{3/2}, E* = E / (2 (1 − ν²)).
//! Bad `[cell]` / `[[stage]]` keys give exit 2 and name the key.

use std::path::{Path, PathBuf};
use std::process::Command;

const E: f64 = 4.5e10;
const NU: f64 = 0.25;
const R: f64 = 1.0e-3;
const OVERLAP: f64 = 2.0e-7;
const STRAIN: f64 = -1.0e-5;

fn spacing() -> f64 {
    2.0 * R - OVERLAP
}

fn hertz_force(overlap: f64) -> f64 {
    let e_star = E / (2.0 * (1.0 - NU * NU));
    4.0 / 3.0 * e_star * (0.5 * R).sqrt() * overlap.powf(1.5)
}

fn config(cell: &str, stage_extra: &str) -> String {
    let s = spacing();
    let mut particles = String::new();
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let x = |c: usize| (c as f64 + 0.5) * s;
                particles += &format!(
                    "[[particle]]\nposition = [{:e}, {:e}, {:e}]\nradius = {R:e}\nmaterial = \"quartz\"\n\n",
                    x(i),
                    x(j),
                    x(k)
                );
            }
        }
    }
    let side = 3.0 * s;
    format!(
        r#"
[run]
dt = 2.0e-7
output_every = 100

[[material]]
name = "quartz"
young = {E:e}
poisson = {NU}
density = 2650.0
friction = 0.0
damping_ratio = 0.5

[[material]]
name = "rigid"
young = 1.0e25
poisson = {NU}
density = 1.0

{particles}
[cell]
{cell}
box = [0.0, 0.0, 0.0, {side:e}, {side:e}, {side:e}]

[scenario]
kind = "strain_path"

[[stage]]
name = "compress"
strain = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, {STRAIN:e}]]
steps = 200
relax_steps = 50000
relax_ratio = 1.0e-9
{stage_extra}
"#
    )
}

fn run(name: &str, text: &str) -> (i32, String, PathBuf) {
    let dir = std::env::temp_dir().join(format!("fexdem-rve-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let file = dir.join("rve.toml");
    std::fs::write(&file, text).expect("write config");
    let out = dir.join("out");
    let result = Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .args([
            "rve",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--threads",
            "1",
        ])
        .output()
        .expect("run fexdem");
    (
        result.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&result.stderr).into_owned(),
        out,
    )
}

fn check_compressed_lattice(out: &Path, tolerance: f64) {
    let text = std::fs::read_to_string(out.join("stress.json")).expect("stress.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("json");
    let s = spacing();
    let v0 = (3.0 * s).powi(3);
    let volume = json["volume"].as_f64().unwrap();
    let stretch = STRAIN.exp();
    assert!(
        (volume / (v0 * stretch) - 1.0).abs() < 1e-12,
        "volume {volume:e}"
    );
    let zz = json["stress"]["bagi"]["tensor"][2][2].as_f64().unwrap();
    let expected = -hertz_force(OVERLAP - (stretch - 1.0) * s) / (s * s);
    let err = (zz / expected - 1.0).abs();
    assert!(
        err < tolerance,
        "σ_zz = {zz:e}, closed form {expected:e}, error {err:.2e}"
    );
    let history = std::fs::read_to_string(out.join("history.csv")).expect("history.csv");
    assert!(history.lines().count() > 2, "history rows");
}

#[test]
fn periodic_strain_path_gives_the_closed_form() {
    let (code, stderr, out) = run("periodic", &config("boundary = \"periodic\"", ""));
    assert_eq!(code, 0, "{stderr}");
    // Affine motion is imposed kinematically: exact to round-off.
    check_compressed_lattice(&out, 1e-9);
}

#[test]
fn walled_strain_path_gives_the_closed_form() {
    let (code, stderr, out) = run(
        "walls",
        &config("boundary = \"walls\"\nmaterial = \"rigid\"", ""),
    );
    assert_eq!(code, 0, "{stderr}");
    // The walls push the lattice, which relaxes to the affine state.
    check_compressed_lattice(&out, 1e-6);
}

#[test]
fn bad_cell_and_stage_keys_are_named() {
    let (code, stderr, _) = run("kind", &config("boundary = \"cubic\"", ""));
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("[cell] boundary") && stderr.contains("cubic"),
        "{stderr}"
    );
    let (code, stderr, _) = run("key", &config("boundary = \"periodic\"", "relax = 3"));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("relax"), "{stderr}");
    let (code, stderr, _) = run("walls", &config("boundary = \"walls\"", ""));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("[cell] material"), "{stderr}");
}
