//! The `fexdem` command line: parse, call the library, map errors to exit
//! codes (0 ok, 2 bad input, 3 simulation failure, 1 other).

use clap::Parser;
use fexdem::cli::{run, Cli};

/// Transparent huge pages for the large arrays (`fexdem::huge_pages`).
#[cfg(target_os = "linux")]
#[global_allocator]
static ALLOCATOR: fexdem::huge_pages::HugePageAllocator = fexdem::huge_pages::HugePageAllocator;

fn main() {
    let cli = Cli::parse();
    if let Err(error) = run(cli) {
        eprintln!("fexdem: {error}");
        std::process::exit(error.exit_code());
    }
}
