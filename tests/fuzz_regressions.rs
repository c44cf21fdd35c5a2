//! Replays the fuzzers' corpora (`fuzz/corpus/<target>/`: seeds and the
//! interesting inputs the fuzzers kept; `fuzz/regressions/<target>/`:
//! inputs that once crashed, hung or allocated without bound), and runs a
//! small deterministic mutation smoke test of every parser, so a parser
//! change that panics on known bad input fails `cargo test`.
//!
//! The truth asserted is the bad-input contract of DESIGN.md: every input
//! is accepted or refused with a message naming the file; no panic.

use fexdem::fuzzing::{self, Outcome, FUZZ_FILE};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

type Parser = fn(&[u8]) -> Outcome;

const TARGETS: [(&str, Parser); 8] = [
    ("msh", fuzzing::msh),
    ("packing_csv", fuzzing::packing_csv),
    ("problem_toml", fuzzing::problem_toml),
    ("rve_toml", fuzzing::rve_toml),
    ("state_json", fuzzing::state_json),
    ("rve_checkpoint", fuzzing::rve_checkpoint),
    ("couple_checkpoint", fuzzing::couple_checkpoint),
    ("rve_state", fuzzing::rve_state),
];

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    out.retain(|p| p.is_file());
    out.sort();
    out
}

fn fuzz_dir(kind: &str, target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind)
        .join(target)
}

/// Run `parser` on `data`; a panic or a refusal that does not name the
/// file is a failure described with `what`.
fn check(parser: Parser, data: &[u8], what: &str) -> Result<Outcome, String> {
    match catch_unwind(AssertUnwindSafe(|| parser(data))) {
        Err(_) => Err(format!("{what}: the parser panicked")),
        Ok(Outcome::Refused(message)) if !message.contains(FUZZ_FILE) => Err(format!(
            "{what}: refused without naming the file: {message}"
        )),
        Ok(outcome) => Ok(outcome),
    }
}

#[test]
fn corpus_and_regressions_never_panic() {
    let mut failures = Vec::new();
    let mut replayed = 0;
    for (target, parser) in TARGETS {
        for kind in ["corpus", "regressions"] {
            for path in files(&fuzz_dir(kind, target)) {
                let data = std::fs::read(&path).expect("corpus file readable");
                replayed += 1;
                if let Err(e) = check(parser, &data, &path.display().to_string()) {
                    failures.push(e);
                }
            }
        }
    }
    assert!(replayed > 0, "no corpus found under fuzz/");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn shipped_seeds_are_accepted() {
    // The seeds are real files the project ships: a parser that refuses
    // them is broken (state.json seeds may be absent).
    for (target, parser) in TARGETS {
        for path in files(&fuzz_dir("corpus", target)) {
            if !path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("seed_"))
            {
                continue;
            }
            let data = std::fs::read(&path).expect("seed readable");
            assert_eq!(
                parser(&data),
                Outcome::Accepted,
                "shipped seed {} refused",
                path.display()
            );
        }
    }
}

/// Numbers a fuzzer finds quickly that break naive parsers.
const NASTY: [&str; 9] = [
    "1e308",
    "-1",
    "0",
    "nan",
    "inf",
    "4294967296",
    "18446744073709551615",
    "-0",
    "1e-320",
];

/// One random mutation of `seed`: a byte flip, a cut, a duplicated line,
/// or a number replaced by a nasty one.
fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut data = seed.to_vec();
    if data.is_empty() {
        return data;
    }
    match rng.random_range(0..4) {
        0 => {
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..data.len());
                data[i] ^= 1 << rng.random_range(0..8);
            }
        }
        1 => data.truncate(rng.random_range(0..data.len())),
        2 => {
            let i = rng.random_range(0..data.len());
            let start = data[..i]
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |p| p + 1);
            let end = data[i..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(data.len(), |p| i + p + 1);
            let line = data[start..end].to_vec();
            data.splice(start..start, line);
        }
        _ => {
            let digits: Vec<usize> = (0..data.len())
                .filter(|&k| data[k].is_ascii_digit())
                .collect();
            if let Some(&k) = digits.get(rng.random_range(0..digits.len().max(1))) {
                let mut end = k;
                while end < data.len() && (data[end].is_ascii_digit() || data[end] == b'.') {
                    end += 1;
                }
                let nasty = NASTY[rng.random_range(0..NASTY.len())].as_bytes().to_vec();
                data.splice(k..end, nasty);
            }
        }
    }
    data
}

#[test]
fn mutated_seeds_never_panic() {
    // 200 mutants per seed in the test suite; the fuzzers run millions.
    let mut failures = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(20261212);
    for (target, parser) in TARGETS {
        for path in files(&fuzz_dir("corpus", target)) {
            if !path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("seed_"))
            {
                continue;
            }
            let seed = std::fs::read(&path).expect("seed readable");
            for k in 0..200 {
                let data = mutate(&seed, &mut rng);
                let what = format!("{target}: mutant {k} of {}", path.display());
                if let Err(e) = check(parser, &data, &what) {
                    let dump = std::env::temp_dir().join(format!("fexdem_mutant_{target}_{k}"));
                    let _ = std::fs::write(&dump, &data);
                    failures.push(format!("{e} (input saved to {})", dump.display()));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_device_path_is_refused_not_read_forever() {
    // /dev/zero reports size 0 and never ends: the capped reader must stop
    // one byte past the cap and refuse it.
    let zero = Path::new("/dev/zero");
    if !zero.exists() {
        return;
    }
    let err = fexdem::io::read_capped(zero, 1 << 16).expect_err("an endless file is refused");
    assert!(
        matches!(err, fexdem::io::IoError::TooLarge { size, cap, .. } if size == cap + 1),
        "{err}"
    );
}

/// Forged RVE states (a payload framed with a *valid* checksum, so the
/// decoder trusts it) that the `rve_state` fuzzer once found to panic the
/// engine (16 places) or to run for more than a minute (one input):
/// `fuzz/regressions/rve_state/`. `rve::checkpoint::decode` now checks the
/// decoded state (`dem::consistency`) before any step and refuses them.
/// Each input runs in its own thread under a watchdog, so a hang fails
/// this test instead of stalling the suite: 60 s is ~10⁴ times the time a
/// refusal takes (≤ 5 ms here).
#[test]
fn forged_rve_states_are_refused_not_panicking() {
    use std::sync::mpsc;
    use std::time::Duration;
    let inputs = files(&fuzz_dir("regressions", "rve_state"));
    assert!(inputs.len() >= 17, "the 16 crash inputs and the hang input");
    let mut failures = Vec::new();
    for path in inputs {
        let data = std::fs::read(&path).expect("readable");
        let what = path.display().to_string();
        let (send, receive) = mpsc::channel();
        let name = what.clone();
        std::thread::spawn(move || {
            let _ = send.send(check(fuzzing::rve_state, &data, &name).map(|_| ()));
        });
        match receive.recv_timeout(Duration::from_secs(60)) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => failures.push(e),
            Err(_) => failures.push(format!("{what}: no answer within 60 s")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
