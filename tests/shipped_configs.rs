//! Every RVE config shipped in `rve/` (the README's examples) runs to its
//! end from the command line: exit 0 and a complete output directory.
//! Long (≈ 10 min on 2 cores): `cargo test --release --test shipped_configs
//! -- --ignored`. Four of them had stopped working unnoticed (two on the
//! particle-stability guard at the edge of dt, two on an output-size
//! estimate of u64::MAX steps); this is the check that they still run.

use std::path::{Path, PathBuf};
use std::process::Command;

fn configs(dir: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("rve directory")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    found.sort();
    found
}

#[test]
#[ignore = "long: runs every shipped RVE config (≈ 10 min on 2 cores)"]
fn every_shipped_rve_config_runs_to_its_end() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve");
    let mut all = configs(&root);
    all.extend(configs(&root.join("matrix")));
    assert!(all.len() >= 15, "the shipped configs are found: {all:?}");
    let scratch = std::env::temp_dir().join(format!("fexdem-shipped-{}", std::process::id()));
    let mut failures = Vec::new();
    for config in &all {
        let name = config
            .file_stem()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let out = scratch.join(&name);
        let started = std::time::Instant::now();
        let result = Command::new(env!("CARGO_BIN_EXE_fexdem"))
            .args([
                "rve",
                &config.to_string_lossy(),
                "--out",
                &out.to_string_lossy(),
                "--quiet",
            ])
            .output()
            .expect("run fexdem");
        let complete = ["history.csv", "stress.json", "state.json"]
            .iter()
            .all(|f| out.join(f).exists());
        println!(
            "{name}: exit {:?}, {:.0} s",
            result.status.code(),
            started.elapsed().as_secs_f64()
        );
        if !result.status.success() || !complete {
            failures.push(format!(
                "{}: exit {:?}, output complete: {complete}\n{}",
                config.display(),
                result.status.code(),
                String::from_utf8_lossy(&result.stderr)
            ));
        }
        let _ = std::fs::remove_dir_all(&out);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
