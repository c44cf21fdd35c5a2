//! Progress bars with elapsed time, rate and ETA for long commands (DEM
//! runs, load steps), drawn on stderr so stdout stays clean for `--json`.
//!
//! The bar is hidden when the user asks for `--quiet` or when stderr is not
//! a terminal (CI logs, redirected output). Warnings go to stderr in every
//! case: `--quiet` silences progress, never warnings.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

const TEMPLATE: &str =
    "{msg:>10} [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, ETA {eta})";

/// True when a progress bar should be drawn: not `quiet` and stderr is a
/// terminal.
pub fn progress_visible(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// A progress bar over `total` units of work (steps, load increments).
#[derive(Debug, Clone)]
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar labelled `label` (e.g. "deposit"), hidden when `quiet` or when
    /// stderr is not a terminal.
    pub fn new(total: u64, label: &str, quiet: bool) -> Self {
        let bar = if progress_visible(quiet) {
            let bar = ProgressBar::new(total);
            if let Ok(style) = ProgressStyle::with_template(TEMPLATE) {
                bar.set_style(style);
            }
            bar
        } else {
            ProgressBar::hidden()
        };
        bar.set_length(total);
        bar.set_message(label.to_owned());
        Self { bar }
    }

    /// Advance by `n` units.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
    }

    /// Set the absolute position.
    pub fn set_position(&self, position: u64) {
        self.bar.set_position(position);
    }

    /// Current position.
    pub fn position(&self) -> u64 {
        self.bar.position()
    }

    /// Change the label.
    pub fn set_label(&self, label: &str) {
        self.bar.set_message(label.to_owned());
    }

    /// True when nothing is drawn.
    pub fn is_hidden(&self) -> bool {
        self.bar.is_hidden()
    }

    /// Print `warning: MESSAGE` on stderr without breaking the bar (printed
    /// even when the bar is hidden).
    pub fn warn(&self, message: &str) {
        self.bar.suspend(|| eprintln!("warning: {message}"));
    }

    /// Finish and leave the final state on screen.
    pub fn finish(&self) {
        self.bar.finish();
    }
}
