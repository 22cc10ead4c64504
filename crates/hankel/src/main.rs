//! The `hankel` binary: parse, run, report one error line, exit 0 / 1 / 2.

use clap::Parser;
use std::io::Write;

fn main() {
    let argv: Vec<String> = std::env::args().collect();
    // clap prints its own usage errors and exits 2 (0 for --help / --version).
    let cli = hankel::Cli::parse();
    if let Err(e) = hankel::run(&cli, &argv) {
        let _ = writeln!(std::io::stderr(), "error: {}", e.message);
        std::process::exit(e.exit_code());
    }
}
