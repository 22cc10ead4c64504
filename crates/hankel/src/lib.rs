//! # hankel — the command line of the system-identification workbench
//!
//! `hankel <command> ...`: each command is a module under [`commands`] with its clap `Args` and a
//! `run` that returns a [`CliError`]-classified result; [`run`] dispatches. Output files are
//! written atomically through [`output`], figures are drawn by [`plot`]. The binary (`main.rs`)
//! only parses the command line, calls [`run`] and maps the error to one stderr line and an exit
//! status (2 bad input, 1 a job that could not succeed, 0 success).

#![forbid(unsafe_code)]

pub mod commands;
pub mod error;
pub mod limits;
pub mod output;
pub mod plot;
pub mod reproduce;

pub use error::{CliError, CliResult, ErrorKind};

use clap::{Parser, Subcommand};

/// The `hankel` command line.
#[derive(Debug, Parser)]
#[command(
    name = "hankel",
    version,
    about = "System identification workbench: subspace identification, model reduction, Bode plots and the virtual flapping-wing robot"
)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
    /// Threads for the parallel parts (identification's correlation pass, frequency grids,
    /// validate's fit-interval draws, the covariance's propagation in bode --confidence), 1 to 256
    /// (default: all the machine's cores); every count gives the same result bits.
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
}

/// Checks `--threads` and hands it to the library ([`lti::parallel::set_threads`]).
fn apply_threads(threads: Option<usize>) -> CliResult<()> {
    if let Some(n) = threads {
        if !(1..=lti::parallel::MAX_THREADS).contains(&n) {
            return Err(CliError::input(format!(
                "--threads: expected 1 to {} threads, got {n}",
                lti::parallel::MAX_THREADS
            )));
        }
        lti::parallel::set_threads(n);
    }
    Ok(())
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Order, poles (frequency in Hz, damping ratio), DC gain and stability of a model.
    Show(commands::show::Args),
    /// Frequency responses of models: resonant peaks, CSV table, SVG Bode plot.
    Bode(commands::bode::Args),
    /// Convert between continuous and discrete time (d2c / c2d by ZOH or Tustin).
    Convert(commands::convert::Args),
    /// Estimate a frequency response (FRF) from input/output data: Welch's H1 or a periodic
    /// (multisine) average, with coherence, noise variance and nonlinear distortion.
    Frf(commands::frf::Args),
    /// Identify a state-space model from input/output data (MOESP, PI-MOESP, N4SID, CVA), or from
    /// an FRF file (--frf, frequency-domain subspace).
    Identify(commands::identify::Args),
    /// Reduce a model: balanced truncation or singular perturbation, Hankel singular values.
    Reduce(commands::reduce::Args),
    /// Run the virtual flapper, or a model file (--model), and log its input and output (CSV and
    /// JSON sidecar).
    Simulate(commands::simulate::Args),
    /// A random stable discrete-time model with known poles (drss), as a model file.
    RandomModel(commands::random_model::Args),
    /// The theoretical model P_T of the flapper from physical parameters; Table I and errata.
    Theory(commands::theory::Args),
    /// Design studies with P_T: l3-sweep (Figs 17, 18), transmission (Fig. 11), drag (Fig. 13),
    /// damping (Fig. 16), sensitivity.
    Design(commands::design::Args),
    /// Validate a model on data: simulation and prediction fit, residual tests, SVG; or against a
    /// measured FRF (--frf): fit per channel, Bode overlay.
    Validate(commands::validate::Args),
    /// The whole paper end to end: every figure as SVG, report.html, summary.json, models, logs.
    Reproduce(reproduce::Args),
}

/// Runs a parsed command line. `argv` is the raw command line, recorded in provenance.
pub fn run(cli: &Cli, argv: &[String]) -> CliResult<()> {
    apply_threads(cli.threads)?;
    match &cli.command {
        Command::Show(a) => commands::show::run(a),
        Command::Bode(a) => commands::bode::run(a),
        Command::Convert(a) => commands::convert::run(a, argv),
        Command::Frf(a) => commands::frf::run(a, argv),
        // Each command's variants read their arguments from the command's own Args, one way.
        Command::Identify(a) => match &a.frf {
            Some(frf) => commands::identify_frf::run(a, frf, argv),
            None => commands::identify::run(a, argv),
        },
        Command::Reduce(a) => commands::reduce::run(a, argv),
        Command::Simulate(a) => match &a.model {
            Some(model) => commands::simulate_model::run(a, model, argv),
            None => commands::simulate::run(a, argv),
        },
        Command::RandomModel(a) => commands::random_model::run(a, argv),
        Command::Theory(a) => commands::theory::run(a, argv),
        Command::Design(a) => commands::design::run(a),
        Command::Validate(a) => match &a.frf {
            Some(frf) => commands::validate_frf::run(a, frf),
            None => commands::validate::run(a),
        },
        Command::Reproduce(a) => reproduce::run(a, argv),
    }
}
