//! `fexdem couple` from the command line: a classical problem file, the
//! embedded FE²-DEM default (ignored: minutes), bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-couple-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

/// `fexdem couple [PROBLEM] --out OUT --quiet`.
fn couple(problem: Option<&Path>, out: &Path) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_fexdem"));
    command.arg("couple");
    if let Some(problem) = problem {
        command.arg(problem);
    }
    command
        .args(["--out".as_ref(), out.as_os_str(), "--quiet".as_ref()])
        .output()
        .expect("run")
}

/// The run succeeded and every one of `files` exists under `out`.
fn assert_success_with_files(run: &Output, out: &Path, files: &[&str]) {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for file in files {
        assert!(out.join(file).exists(), "{file} missing");
    }
}

/// A classical problem file (the Drucker–Prager column) runs through the
/// FE² driver to the end and writes its files (its physics is verified by
/// the `fem_*` tests).
#[test]
fn a_classical_problem_runs_and_writes_its_outputs() {
    let out = scratch("classical").join("out");
    let problem = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/meshes/column_triaxial.toml"
    ));
    let run = couple(Some(problem), &out);
    assert_success_with_files(
        &run,
        &out,
        &[
            "convergence.csv",
            "load_displacement.csv",
            "stress_strain.csv",
            "mesh.pvd",
            "mesh_0010.vtu",
            "plots/load_displacement.png",
            "plots/stress_strain.png",
        ],
    );
}

/// The embedded default (FE²-DEM triaxial column, 8 RVEs) runs to the
/// end and leaves no inputs among the results. It takes minutes:
/// `cargo test --release --test cli_couple -- --ignored`.
#[test]
#[ignore]
fn the_embedded_default_runs_and_writes_its_outputs() {
    let out = scratch("default").join("out");
    let run = couple(None, &out);
    assert_success_with_files(
        &run,
        &out,
        &[
            "convergence.csv",
            "load_displacement.csv",
            "stress_strain.csv",
            "mesh.pvd",
            "mesh_0008.vtu",
            "rve_0000_0008.vtp",
            "plots/load_displacement.png",
            "plots/stress_strain.png",
            "checkpoint/checkpoint.json",
        ],
    );
    assert!(
        !out.join("default_input").exists(),
        "the embedded inputs are not outputs"
    );
}

#[test]
fn a_bad_problem_file_gives_exit_2() {
    let dir = scratch("bad");
    let problem = dir.join("problem.toml");
    std::fs::write(&problem, "mesh = \"missing.msh\"\n[steps]\ncount = 2\n").expect("write");
    let out = dir.join("out");
    let run = couple(Some(&problem), &out);
    assert_eq!(
        run.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(String::from_utf8_lossy(&run.stderr).contains("missing.msh"));
    assert!(!out.exists(), "nothing may be written to DIR");
}
