//! The error type of the output/input layer.
//!
//! Every variant names the file it concerns, and for parse errors the line and
//! what was expected, so a user can fix the input without reading the code.

use std::path::PathBuf;

/// Errors raised while reading inputs (CSV packings) or writing outputs
/// (VTK, CSV, PNG, output directories).
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An operating-system error on `path` while doing `action`.
    #[error("{action} {}: {source}", .path.display())]
    Os {
        /// What was being done, e.g. "cannot create".
        action: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying OS error.
        #[source]
        source: std::io::Error,
    },
    /// A malformed line in an input file (1-based line number).
    #[error("{}:{line}: {message}", .path.display())]
    Parse {
        /// The input file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was found and what was expected.
        message: String,
    },
    /// An input file larger than the accepted cap.
    #[error("{}: file is {size} bytes, larger than the limit of {cap} bytes", .path.display())]
    TooLarge {
        /// The input file.
        path: PathBuf,
        /// Its size in bytes.
        size: u64,
        /// The cap in bytes.
        cap: u64,
    },
    /// Data handed to a writer that is inconsistent (e.g. an array whose
    /// length does not match the number of points).
    #[error("{}: {message}", .path.display())]
    Invalid {
        /// The output file that was to be written.
        path: PathBuf,
        /// What is inconsistent.
        message: String,
    },
}

impl IoError {
    /// Wrap an OS error with the path and the action that failed.
    pub fn os(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Os {
            action,
            path: path.into(),
            source,
        }
    }

    /// An inconsistency in the data handed to a writer for `path`.
    pub fn invalid(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Result alias of the io layer.
pub type Result<T> = std::result::Result<T, IoError>;

impl IoError {
    /// True when the user's input is at fault (a malformed, oversized or
    /// unreadable input file): exit code 2. Output failures are not.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::Parse { .. } | Self::TooLarge { .. } => true,
            Self::Os { action, .. } => action.starts_with("cannot read"),
            Self::Invalid { .. } => false,
        }
    }
}

impl From<IoError> for crate::error::FexdemError {
    fn from(e: IoError) -> Self {
        if e.is_bad_input() {
            Self::BadInput(e.to_string())
        } else {
            Self::Other(e.to_string())
        }
    }
}
