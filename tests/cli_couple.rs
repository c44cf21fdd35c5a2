//! `fexdem couple` from the command line (the FEM side with classical
//! materials; the embedded default is the drained triaxial column).

use std::process::Command;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-couple-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

/// The embedded default runs to the end and writes its files (its physics
/// is verified by the `fem_*` tests).
#[test]
fn the_embedded_default_runs_and_writes_its_outputs() {
    let out = scratch("default").join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .args(["couple", "--out", out.to_str().expect("path"), "--quiet"])
        .output()
        .expect("run");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for file in [
        "convergence.csv",
        "load_displacement.csv",
        "mesh.pvd",
        "mesh_0010.vtu",
        "plots/load_displacement.png",
    ] {
        assert!(out.join(file).exists(), "{file} missing");
    }
    assert!(
        !out.join("problem.toml").exists(),
        "the embedded inputs are not outputs"
    );
}

#[test]
fn a_bad_problem_file_gives_exit_2() {
    let dir = scratch("bad");
    let problem = dir.join("problem.toml");
    std::fs::write(&problem, "mesh = \"missing.msh\"\n[steps]\ncount = 2\n").expect("write");
    let out = dir.join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .args([
            "couple",
            problem.to_str().expect("path"),
            "--out",
            out.to_str().expect("path"),
            "--quiet",
        ])
        .output()
        .expect("run");
    assert_eq!(
        run.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(String::from_utf8_lossy(&run.stderr).contains("missing.msh"));
    assert!(!out.exists(), "nothing may be written to DIR");
}
