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
    // Paths may be any bytes (clap hands them over as OsString); the command line recorded in
    // provenance is its lossy UTF-8 form.
    let argv_os: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let argv: Vec<String> = argv_os.iter().map(|a| a.to_string_lossy().into_owned()).collect();
    // clap prints its own usage errors and exits 2 (0 for --help / --version); a non-UTF-8 value
    // of a flag that is not a path gets one line naming it.
    let matches = match allow_negative_numbers(hankel::Cli::command()).try_get_matches_from(&argv_os) {
        Ok(m) => m,
        Err(e) if e.kind() == clap::error::ErrorKind::InvalidUtf8 => {
            let (k, bad) = argv_os
                .iter()
                .enumerate()
                .skip(1)
                .find(|(_, a)| a.to_str().is_none())
                .map(|(k, a)| (k, a.to_string_lossy().into_owned()))
                .unwrap_or((0, String::new()));
            let after = argv
                .get(k.wrapping_sub(1))
                .filter(|_| k > 1)
                .map(|f| format!(" (after {})", lti::input::quote(f)));
            let _ = writeln!(
                std::io::stderr(),
                "error: argument {k}{} `{}` is not UTF-8 text; only file paths may be arbitrary bytes",
                after.unwrap_or_default(),
                lti::input::quote(&bad)
            );
            std::process::exit(hankel::error::EXIT_INPUT);
        }
        Err(e) => e.exit(),
    };
    let cli = hankel::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let Err(e) = hankel::run(&cli, &argv) {
        let _ = writeln!(std::io::stderr(), "error: {}", e.message);
        std::process::exit(e.exit_code());
    }
}
