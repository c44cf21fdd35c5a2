//! Binary checkpoint of an RVE: the complete engine state (particles,
//! contacts with their tangential history, neighbour list, walls, cell,
//! step count) so that a run continued from it is bit-identical to an
//! uninterrupted one.
//!
//! Layout (little endian):
//! `magic "FXDMRVE\0"` (8 bytes) · `version: u32` · `payload length: u64` ·
//! `crc32 of the payload: u32` · payload (postcard encoding of the state;
//! f64 are stored as their IEEE bits, so the round trip is exact).
//! Decoding checks the magic, the version, the length and the checksum,
//! and says which failed.

use super::cell::Cell;
use super::Rve;
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use serde::{Deserialize, Serialize};

/// File magic of an RVE checkpoint.
pub const MAGIC: &[u8; 8] = b"FXDMRVE\0";
/// Format version (bump when the state layout changes).
pub const VERSION: u32 = 3;
const HEADER_LEN: usize = 8 + 4 + 8 + 4;

#[derive(Serialize)]
struct StateRef<'a> {
    system: &'a DemSystem,
    cell: &'a Cell,
}

#[derive(Deserialize)]
struct State {
    system: DemSystem,
    cell: Cell,
}

/// Encode `rve` (header + postcard payload).
pub fn encode(rve: &Rve) -> Vec<u8> {
    let state = StateRef {
        system: rve.system(),
        cell: rve.cell(),
    };
    // Serialising plain in-memory data into a Vec cannot fail.
    let payload = postcard::to_stdvec(&state).unwrap_or_default();
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

fn bad(message: String) -> FexdemError {
    FexdemError::BadInput(format!("RVE checkpoint: {message}"))
}

/// Decode bytes written by [`encode`].
pub fn decode(bytes: &[u8]) -> Result<Rve> {
    if bytes.len() < HEADER_LEN {
        return Err(bad(format!(
            "truncated: {} bytes, shorter than the {HEADER_LEN}-byte header",
            bytes.len()
        )));
    }
    if &bytes[..8] != MAGIC {
        return Err(bad("not an RVE checkpoint (wrong magic bytes)".into()));
    }
    let word = |at: usize, n: usize| -> u64 {
        bytes[at..at + n]
            .iter()
            .rev()
            .fold(0u64, |acc, &b| (acc << 8) | b as u64)
    };
    let version = word(8, 4) as u32;
    if version != VERSION {
        return Err(bad(format!(
            "format version {version}, this fexdem reads version {VERSION}"
        )));
    }
    let length = word(12, 8);
    let crc = word(20, 4) as u32;
    let payload = &bytes[HEADER_LEN..];
    if payload.len() as u64 != length {
        return Err(bad(format!(
            "truncated or padded: the header announces {length} payload bytes, found {}",
            payload.len()
        )));
    }
    let actual = crc32fast::hash(payload);
    if actual != crc {
        return Err(bad(format!(
            "checksum mismatch (stored {crc:08x}, computed {actual:08x}): the data is corrupted or was modified"
        )));
    }
    let state: State =
        postcard::from_bytes(payload).map_err(|e| bad(format!("cannot decode the state: {e}")))?;
    // A valid checksum proves the bytes are those written, not that the
    // writer was this engine: refuse impossible states before any step.
    crate::dem::consistency::check_consistency(&state.system)
        .and_then(|()| check_cell(&state.cell))
        .map_err(|what| bad(format!("inconsistent state: {what}")))?;
    Rve::new(state.system, state.cell)
}

/// The cell's reference box and deformation must be finite, the box
/// non-empty and det F > 0.
fn check_cell(cell: &Cell) -> std::result::Result<(), String> {
    let finite = |m: &[f64]| m.iter().all(|c| c.is_finite());
    let (lower, upper) = (&cell.reference_lower, &cell.reference_upper);
    if !finite(lower.as_slice())
        || !finite(upper.as_slice())
        || (0..3).any(|k| lower[k] >= upper[k])
        || !finite(cell.deformation_gradient.as_slice())
        || !finite(cell.velocity_gradient.as_slice())
        || cell.deformation_gradient.determinant().partial_cmp(&0.0)
            != Some(std::cmp::Ordering::Greater)
    {
        return Err(
            "cell: the reference box must be finite and non-empty, F and L finite with det F > 0"
                .into(),
        );
    }
    Ok(())
}
