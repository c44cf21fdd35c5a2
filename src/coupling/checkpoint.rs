//! Checkpoint/restart of a whole coupled problem (DESIGN.md
//! "Checkpoint/restart").
//!
//! `DIR/checkpoint/checkpoint.json` holds, after a converged load step:
//! the model state of [`Model::checkpoint`] (time, steps done,
//! displacements, internal forces and every material point: a DEM RVE
//! point stores its committed RVE as the RVE's own binary checkpoint,
//! base64-encoded), the text of the problem file (a restart with another
//! problem is refused), and the rows of the result tables and the VTK
//! series so far, so that a restarted run writes the same files as an
//! uninterrupted one. It is written atomically (a temporary file, then a
//! rename): an interrupted write leaves the previous checkpoint intact.
//!
//! # Layout (version 2): a JSON object whose last member is the payload
//!
//! ```text
//! {"format":"fexdem-couple-checkpoint","version":2,"payload_bytes":N,"crc32":"89abcdef","payload":{...}}
//! ```
//!
//! `payload` is the [`Checkpoint`] serialised by serde_json; `payload_bytes`
//! is its exact length in bytes and `crc32` the CRC-32 (IEEE 802.3, as in
//! gzip/zip) of those bytes as they stand in the file. Reading checks, in
//! this order, the header, the length (a shorter file is *truncated*) and
//! the checksum (a changed byte anywhere in the payload — an RVE state, a
//! number of the mesh state — is a *checksum mismatch*) before anything
//! of the payload is used. A random change escapes CRC-32 with probability
//! 2⁻³²; a single changed byte (any burst up to 32 bits) is always caught.
//!
//! Floating-point numbers are written by serde_json in shortest
//! round-trip form and parsed back exactly (`float_roundtrip`), so the
//! restored state is bit-identical.
//!
//! [`Model::checkpoint`]: crate::fem::solver::Model::checkpoint

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fem::FemError;

/// Identifies the file kind (first member of the JSON object).
pub const FORMAT: &str = "fexdem-couple-checkpoint";
/// Bumped when the layout changes; other versions are refused.
pub const VERSION: u32 = 2;
/// File name inside the checkpoint directory.
pub const FILE_NAME: &str = "checkpoint.json";
/// Largest checkpoint file read (bytes): 16 GiB, far above a checkpoint of
/// thousands of Gauss-point RVEs, below a wrong path to a disk image.
pub const MAX_CHECKPOINT_BYTES: u64 = 1 << 34;
/// What precedes the payload in the file.
const PAYLOAD_KEY: &str = "\"payload\":";

/// Everything a restart needs.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    /// Load steps completed when written.
    pub step: usize,
    /// The problem file's text.
    pub problem: String,
    /// [`crate::fem::solver::Model::checkpoint`].
    pub model: serde_json::Value,
    pub convergence: Vec<String>,
    pub load_displacement: Vec<String>,
    pub stress_strain: Vec<String>,
    /// `mesh.pvd` entries: (time, file name).
    pub mesh_series: Vec<(f64, String)>,
    /// `rve_GGGG.pvd` entries per snapshot Gauss point.
    pub rve_series: Vec<(usize, Vec<(f64, String)>)>,
}

/// The members before the payload.
#[derive(Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
    payload_bytes: u64,
    crc32: String,
}

/// The bytes of the file for `checkpoint` (header, then payload).
pub fn encode(checkpoint: &Checkpoint) -> Result<Vec<u8>, FemError> {
    let payload = serde_json::to_vec(checkpoint)
        .map_err(|e| FemError::Other(format!("cannot serialise the checkpoint: {e}")))?;
    Ok(frame(&payload))
}

/// Wrap a serialised payload with its header (length and CRC-32).
pub fn frame(payload: &[u8]) -> Vec<u8> {
    let header = Header {
        format: FORMAT.to_owned(),
        version: VERSION,
        payload_bytes: payload.len() as u64,
        crc32: format!("{:08x}", crc32fast::hash(payload)),
    };
    // a struct of strings and integers always serialises
    let mut out = serde_json::to_vec(&header).unwrap_or_default();
    out.pop(); // the closing brace: the payload follows
    out.extend_from_slice(b",");
    out.extend_from_slice(PAYLOAD_KEY.as_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(b"}\n");
    out
}

/// Write `dir/checkpoint.json` atomically (creating `dir`).
pub fn write(dir: &Path, checkpoint: &Checkpoint) -> Result<(), FemError> {
    std::fs::create_dir_all(dir).map_err(|e| FemError::io(dir, e))?;
    let bytes = encode(checkpoint)?;
    let path = dir.join(FILE_NAME);
    crate::io::atomic::write_atomic_synced(&path, |out| std::io::Write::write_all(out, &bytes))
        .map_err(|e| FemError::Other(format!("checkpoint not written: {e}")))
}

/// The checkpoint file of `path` (a checkpoint directory or the file).
pub fn file_of(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join(FILE_NAME)
    } else {
        path.to_path_buf()
    }
}

/// Read and check a checkpoint written for `problem_text`.
pub fn read(path: &Path, problem_text: &str) -> Result<Checkpoint, FemError> {
    let file = file_of(path);
    let bytes = crate::io::read_capped(&file, MAX_CHECKPOINT_BYTES).map_err(|e| {
        FemError::BadInput(format!(
            "{e} (expected the checkpoint.json of an earlier run)"
        ))
    })?;
    let name = file.display().to_string();
    let ck = decode(&bytes, &name)?;
    if ck.problem != problem_text {
        return Err(FemError::BadInput(format!(
            "{name}: wrong problem: written for a different problem file (its text differs); restart with the problem it was written for"
        )));
    }
    Ok(ck)
}

/// The payload bytes of a checkpoint file after checking its header,
/// length and checksum; errors name `name` and say what is wrong.
pub fn verified_payload<'a>(bytes: &'a [u8], name: &str) -> Result<&'a [u8], FemError> {
    let bad = |m: String| FemError::BadInput(format!("{name}: {m}"));
    let not_ours = || {
        bad(format!(
            "not a fexdem couple checkpoint (expected a JSON object starting with {{\"format\":\"{FORMAT}\",...)"
        ))
    };
    let key = PAYLOAD_KEY.as_bytes();
    // the header is short: the payload key is within its first 512 bytes
    let window = &bytes[..bytes.len().min(512)];
    let at = window
        .windows(key.len())
        .position(|w| w == key)
        .ok_or_else(not_ours)?;
    let mut head = bytes[..at].to_vec();
    if head.last() != Some(&b',') {
        return Err(not_ours());
    }
    head.pop();
    head.push(b'}');
    let header: Header = serde_json::from_slice(&head).map_err(|_| not_ours())?;
    if header.format != FORMAT {
        return Err(not_ours());
    }
    if header.version != VERSION {
        return Err(bad(format!(
            "checkpoint format version {}, this fexdem reads version {VERSION} (write a new checkpoint with this version)",
            header.version
        )));
    }
    let start = at + key.len();
    let available = (bytes.len() - start) as u64;
    // the payload, then the closing brace of the object
    if available < header.payload_bytes.saturating_add(1) {
        return Err(bad(format!(
            "truncated: the header announces {} payload bytes, the file holds {} after the header (an interrupted copy?)",
            header.payload_bytes,
            available.saturating_sub(1)
        )));
    }
    let end = start + header.payload_bytes as usize;
    let tail = &bytes[end..];
    if tail[0] != b'}' || !tail[1..].iter().all(|b| b.is_ascii_whitespace()) {
        return Err(bad(format!(
            "damaged: the payload of {} bytes is not followed by the closing brace (bytes added or removed)",
            header.payload_bytes
        )));
    }
    let payload = &bytes[start..end];
    let actual = format!("{:08x}", crc32fast::hash(payload));
    if actual != header.crc32 {
        return Err(bad(format!(
            "checksum mismatch (stored crc32 {}, computed {actual}): the file was corrupted or modified; use an earlier checkpoint",
            header.crc32
        )));
    }
    Ok(payload)
}

/// Parse the bytes of a checkpoint file (header, length and checksum
/// first, then the payload's fields).
pub fn decode(bytes: &[u8], name: &str) -> Result<Checkpoint, FemError> {
    let payload = verified_payload(bytes, name)?;
    serde_json::from_slice(payload).map_err(|e| {
        FemError::BadInput(format!(
            "{name}: the checksum matches but the payload is not a fexdem couple checkpoint: {e}"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint shaped like a real one: a mesh state with numbers and
    /// a material point holding a base64 RVE state.
    fn sample() -> Checkpoint {
        let rve = crate::coupling::base64::encode(&(0..=255u8).collect::<Vec<_>>());
        Checkpoint {
            step: 3,
            problem: "mesh = \"column.msh\"\n".to_owned(),
            model: serde_json::json!({
                "time": 0.75,
                "steps_done": 3,
                "u": [0.0, -1.25e-4, 3.0e-5, 2.5e-4],
                "f_int": [1.0, -2.0, 3.5, 4.0],
                "materials": [{"kind": "dem_rve", "rve": rve}],
            }),
            convergence: vec!["1,0,0.25".to_owned()],
            load_displacement: vec!["1,0.25,-1e-4".to_owned()],
            stress_strain: vec!["0,0,0".to_owned()],
            mesh_series: vec![(0.25, "mesh_0001.vtu".to_owned())],
            rve_series: vec![(0, vec![(0.25, "rve_0000_0001.vtp".to_owned())])],
        }
    }

    fn refusal(bytes: &[u8]) -> String {
        match decode(bytes, "ck/checkpoint.json") {
            Ok(_) => panic!("a damaged checkpoint was accepted"),
            Err(e) => {
                assert_eq!(e.exit_code(), 2, "{e}");
                let m = e.to_string();
                assert!(m.contains("ck/checkpoint.json"), "{m}");
                m
            }
        }
    }

    #[test]
    fn a_checkpoint_round_trips_bit_for_bit() {
        let bytes = encode(&sample()).expect("encode");
        let back = decode(&bytes, "ck").expect("decode");
        assert_eq!(encode(&back).expect("encode"), bytes);
        assert!(serde_json::from_slice::<serde_json::Value>(&bytes).is_ok());
    }

    #[test]
    fn a_truncated_checkpoint_is_refused_at_every_cut() {
        let bytes = encode(&sample()).expect("encode");
        let header_end = bytes
            .windows(PAYLOAD_KEY.len())
            .position(|w| w == PAYLOAD_KEY.as_bytes())
            .expect("payload key")
            + PAYLOAD_KEY.len();
        // every cut except the last byte (the optional newline)
        for cut in 0..bytes.len() - 1 {
            let m = refusal(&bytes[..cut]);
            if cut >= header_end {
                assert!(m.contains("truncated"), "cut at {cut}: {m}");
            }
        }
        assert!(decode(&bytes[..bytes.len() - 1], "ck").is_ok());
    }

    /// Replace one byte of the payload, keeping the JSON valid, inside the
    /// value that follows `marker`.
    fn tamper(bytes: &[u8], marker: &str, replace: impl Fn(u8) -> Option<u8>) -> Vec<u8> {
        let at = bytes
            .windows(marker.len())
            .position(|w| w == marker.as_bytes())
            .expect("marker")
            + marker.len();
        let mut out = bytes.to_vec();
        let k = (at..out.len())
            .find(|&k| replace(out[k]).is_some())
            .expect("a byte to change");
        out[k] = replace(out[k]).expect("replacement");
        out
    }

    #[test]
    fn one_changed_byte_in_an_rve_state_or_a_mesh_number_is_a_checksum_mismatch() {
        let bytes = encode(&sample()).expect("encode");
        // a base64 letter of the RVE state changed to another letter
        let rve = tamper(&bytes, "\"rve\":\"", |b| {
            b.is_ascii_alphabetic().then_some(b ^ 0x20)
        });
        // a digit of the displacement vector changed to another digit
        let u = tamper(&bytes, "\"u\":[", |b| {
            (b.is_ascii_digit() && b != b'9').then_some(b + 1)
        });
        for (what, damaged) in [("RVE state", rve), ("displacement", u)] {
            assert!(
                serde_json::from_slice::<serde_json::Value>(&damaged).is_ok(),
                "{what}: still valid JSON"
            );
            let m = refusal(&damaged);
            assert!(m.contains("checksum mismatch"), "{what}: {m}");
        }
    }

    #[test]
    fn an_inserted_byte_and_other_formats_are_refused() {
        let bytes = encode(&sample()).expect("encode");
        let mut longer = bytes.clone();
        let at = bytes.len() / 2;
        longer.insert(at, b' ');
        assert!(refusal(&longer).contains("damaged"));
        let old = String::from_utf8(bytes.clone()).expect("utf8").replacen(
            "\"version\":2",
            "\"version\":1",
            1,
        );
        assert!(refusal(old.as_bytes()).contains("version 1"));
        assert!(refusal(b"{\"step\":1}").contains("not a fexdem couple checkpoint"));
        assert!(refusal(b"").contains("not a fexdem couple checkpoint"));
    }
}
