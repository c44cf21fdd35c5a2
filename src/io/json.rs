//! JSON files (`stress.json`, `state.json`): written atomically, read with
//! a size cap and errors that name the file, line and column.
//!
//! A truncated or corrupted file (an interrupted copy, a disk-full write by
//! another tool) is reported as a parse error at the point where it stops
//! making sense, e.g. `state.json:812:17: EOF while parsing a list`.

use super::atomic::write_atomic;
use super::error::{IoError, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

/// Largest JSON file [`read_json`] accepts (4 GiB): a state of a few million
/// particles, while a wrong path to a huge file fails fast.
pub const MAX_JSON_BYTES: u64 = 1 << 32;

/// Write `value` as pretty-printed JSON to `path` atomically (temporary
/// file, then rename). Non-finite floats become `null` (serde_json's rule).
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| IoError::invalid(path, format!("cannot serialise to JSON: {e}")))?;
    write_atomic(path, |out| {
        use std::io::Write;
        out.write_all(text.as_bytes())?;
        out.write_all(b"\n")
    })
}

/// Read and deserialise `path`, refusing files larger than `max_bytes`.
pub fn read_json<T: DeserializeOwned>(path: &Path, max_bytes: u64) -> Result<T> {
    let text = super::read_to_string_capped(path, max_bytes)?;
    serde_json::from_str(&text).map_err(|e| {
        let full = e.to_string();
        // serde_json appends " at line L column C"; we put the position first.
        let what = full.split(" at line ").next().unwrap_or(&full);
        IoError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            message: format!("column {}: {what}", e.column()),
        }
    })
}
