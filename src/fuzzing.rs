//! One entry point per parser a user feeds, taking raw bytes, for the
//! fuzz targets in `fuzz/` and for the regression tests that replay their
//! corpus (`tests/fuzz_regressions.rs`).
//!
//! The contract checked is the one of DESIGN.md for bad input: every input
//! gives either a valid result or a bad-input error (exit code 2) whose
//! message names the file — never a panic, a hang or an allocation that
//! grows with a number read from the file rather than with its size.

use crate::error::FexdemError;
use std::path::Path;

/// What a parser made of an input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The input was valid.
    Accepted,
    /// The input was refused with this bad-input message.
    Refused(String),
}

/// The name given to fuzzed inputs in error messages.
pub const FUZZ_FILE: &str = "fuzz-input";

fn outcome<T, E: std::fmt::Display>(result: Result<T, E>) -> Outcome {
    match result {
        Ok(_) => Outcome::Accepted,
        Err(e) => Outcome::Refused(e.to_string()),
    }
}

/// Text files must be UTF-8 (as `std::fs::read_to_string` demands).
fn text(data: &[u8]) -> Result<&str, String> {
    std::str::from_utf8(data).map_err(|e| format!("{FUZZ_FILE}: not UTF-8 text: {e}"))
}

/// A Gmsh MSH 4.1 mesh (ASCII or binary).
pub fn msh(data: &[u8]) -> Outcome {
    outcome(crate::fem::mesh::parse_msh(data, FUZZ_FILE))
}

/// A particle packing CSV.
pub fn packing_csv(data: &[u8]) -> Outcome {
    match text(data) {
        Ok(t) => outcome(crate::io::packing_csv::parse_packing(t, FUZZ_FILE, 0)),
        Err(e) => Outcome::Refused(e),
    }
}

/// The problem file of `fexdem couple`.
pub fn problem_toml(data: &[u8]) -> Outcome {
    match text(data) {
        Ok(t) => outcome(crate::fem::problem::Problem::from_toml(
            t,
            Path::new(FUZZ_FILE),
        )),
        Err(e) => Outcome::Refused(e),
    }
}

/// An RVE config (validated into a ready system; a packing file it names
/// is looked up in the crate's `rve/` directory, so the shipped configs of
/// the corpus find their packings).
pub fn rve_toml(data: &[u8]) -> Outcome {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve");
    match text(data) {
        Ok(t) => outcome(crate::config::build::parse_rve_config(t, FUZZ_FILE, &base)),
        Err(e) => Outcome::Refused(e),
    }
}

/// A `state.json`, then every stress formula on the state it holds (what
/// `fexdem stress` does).
pub fn state_json(data: &[u8]) -> Outcome {
    let parsed = text(data)
        .map_err(FexdemError::BadInput)
        .and_then(|t| crate::io::run_output::SavedState::parse(t, FUZZ_FILE));
    match parsed {
        // as `fexdem stress` reports it: the file, then what is wrong
        Ok(state) => outcome(
            crate::stress::report::evaluate_checked(&state.stress_input)
                .map_err(|e| format!("{FUZZ_FILE}: {e}")),
        ),
        Err(e) => Outcome::Refused(e.to_string()),
    }
}

/// A binary RVE checkpoint ([`crate::rve::checkpoint`]) as read at a
/// restart (magic, version, length and CRC-32 checked before the state
/// is decoded), then the stress report of the RVE it holds (what a
/// restored Gauss point computes first).
pub fn rve_checkpoint(data: &[u8]) -> Outcome {
    decode_rve(data)
}

/// The state decoder behind the checksum: the fuzzer's bytes (without a
/// checkpoint header, if they have one) framed with a valid header, so
/// that every mutation reaches the postcard decoder and [`crate::rve::Rve::new`].
/// Such an input is a deliberately forged file (a damaged one fails the
/// CRC-32 first); see docs/reliability.md for what this target found.
pub fn rve_state(data: &[u8]) -> Outcome {
    let payload = data
        .get(rve_checkpoint_header_len()..)
        .filter(|_| data.starts_with(crate::rve::checkpoint::MAGIC))
        .unwrap_or(data);
    decode_rve(&frame_rve_payload(payload))
}

fn rve_checkpoint_header_len() -> usize {
    8 + 4 + 8 + 4
}

/// The header of [`crate::rve::checkpoint`] (magic, version, length,
/// CRC-32) in front of `payload`.
fn frame_rve_payload(payload: &[u8]) -> Vec<u8> {
    use crate::rve::checkpoint::{MAGIC, VERSION};
    let mut out = Vec::with_capacity(rve_checkpoint_header_len() + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

fn decode_rve(data: &[u8]) -> Outcome {
    match crate::rve::Rve::from_checkpoint(data) {
        Ok(rve) => {
            let _ = rve.report();
            Outcome::Accepted
        }
        Err(e) => Outcome::Refused(format!("{FUZZ_FILE}: {e}")),
    }
}

/// The `checkpoint.json` of `fexdem couple` ([`crate::coupling::checkpoint`])
/// restored into a one-hex8 model (8 Gauss points, 24 dofs: the mesh of
/// the shipped seeds): the length and checksum checks, the payload's
/// fields, and every material point's state (a `dem_rve` state becomes a
/// DEM RVE point, the others a linear-elastic point). Like
/// [`rve_checkpoint`], the bytes are also tried re-framed with a valid
/// header so that mutations reach the payload decoder.
pub fn couple_checkpoint(data: &[u8]) -> Outcome {
    let _ = restore_couple(&crate::coupling::checkpoint::frame(couple_payload(data)));
    restore_couple(data)
}

/// The payload part of a framed checkpoint (or all of `data`).
fn couple_payload(data: &[u8]) -> &[u8] {
    let key = b"\"payload\":";
    let head = &data[..data.len().min(512)];
    match head.windows(key.len()).position(|w| w == key) {
        Some(at) => {
            let rest = &data[at + key.len()..];
            let end = rest.iter().rposition(|&b| b == b'}').unwrap_or(rest.len());
            &rest[..end]
        }
        None => data,
    }
}

fn restore_couple(data: &[u8]) -> Outcome {
    use crate::fem::{element::ElementKind, generate::box_mesh, solver::Model};
    let ck = match crate::coupling::checkpoint::decode(data, FUZZ_FILE) {
        Ok(ck) => ck,
        Err(e) => return Outcome::Refused(e.to_string()),
    };
    let states = ck.model["materials"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mesh = box_mesh(ElementKind::Hex8, [0.0; 3], [1.0; 3], [1, 1, 1]);
    let model = Model::new(
        mesh,
        Default::default(),
        crate::fem::quadrature::Integration::Full,
        |_, g| Ok(material_for(states.get(g))),
    );
    let restored = model.and_then(|mut m| m.restore(&ck.model));
    outcome(restored.map_err(|e| format!("{FUZZ_FILE}: {e}")))
}

/// A DEM RVE point for a decodable `dem_rve` state (restored from it
/// later by `Model::restore`), a linear-elastic point otherwise.
fn material_for(state: Option<&serde_json::Value>) -> Box<dyn crate::fem::MaterialPoint> {
    use crate::coupling::rve_point::{DemRvePoint, RvePointSettings};
    let rve = state
        .and_then(|s| s["rve"].as_str())
        .and_then(crate::coupling::base64::decode)
        .and_then(|bytes| crate::rve::Rve::from_checkpoint(&bytes).ok());
    match rve {
        Some(rve) => Box::new(DemRvePoint::new(
            rve,
            [[0.0; 6]; 6],
            std::sync::Arc::new(RvePointSettings {
                tangent: crate::fem::problem::TangentSpec::Elastic,
                min_steps: 1,
                max_strain_per_step: 1e-5,
                relax_ratio: 1e-2,
                relax_max_steps: 0,
                fd_perturbation: 1e-5,
            }),
            Default::default(),
            None,
        )),
        None => Box::new(crate::fem::LinearElastic::new(1e8, 0.3)),
    }
}
