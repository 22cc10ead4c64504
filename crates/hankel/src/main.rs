//! The `hankel` binary: parse, run, report one error line, exit 0 / 1 / 2.

#![forbid(unsafe_code)]

use clap::{CommandFactory, FromArgMatches};
use std::io::Write;

/// Lets every option take a negative number (`--fs -5`), so that a bad value gets the command's
/// own one-line message instead of clap's "unexpected argument" usage text.
fn allow_negative_numbers(cmd: clap::Command) -> clap::Command {
    cmd.allow_negative_numbers(true).mut_subcommands(allow_negative_numbers)
}

fn main() {
    // Ctrl-C / SIGTERM / SIGHUP remove unfinished outputs and exit 128 + the signal.
    hankel::output::interrupt::install();
    let argv: Vec<String> = std::env::args().collect();
    // clap prints its own usage errors and exits 2 (0 for --help / --version).
    let matches = allow_negative_numbers(hankel::Cli::command()).get_matches();
    let cli = hankel::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let Err(e) = hankel::run(&cli, &argv) {
        let _ = writeln!(std::io::stderr(), "error: {}", e.message);
        std::process::exit(e.exit_code());
    }
}
