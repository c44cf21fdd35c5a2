//! Shared comparisons of `fexdem couple` run directories (included with
//! `mod common_couple;`): two runs of the same problem — other thread or
//! rank counts, a restart — must write the same bytes, except the CPU-time
//! column of `convergence.csv`.
#![allow(dead_code)]

use std::path::Path;

/// The bytes of `path` (a test failure naming the file if unreadable).
pub fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The rows of `DIR/convergence.csv` without their last column
/// (`rve_time_s`: CPU seconds, different run to run).
pub fn convergence_without_time(dir: &Path) -> Vec<String> {
    String::from_utf8(read(&dir.join("convergence.csv")))
        .expect("utf8")
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_owned())
        .collect()
}

/// Each of `files` is byte-identical in the run directories `a` and `b`,
/// and so are their convergence rows without the time column.
pub fn assert_same_files(a: &Path, b: &Path, files: &[&str], what: &str) {
    for file in files {
        assert!(
            read(&a.join(file)) == read(&b.join(file)),
            "{what}: {file} differs"
        );
    }
    assert_eq!(
        convergence_without_time(a),
        convergence_without_time(b),
        "{what}: convergence.csv (without rve_time_s) differs"
    );
}
