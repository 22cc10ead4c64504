//! Errors of the virtual flapper.

use thiserror::Error;

/// Everything that can go wrong when loading a preset or running a simulation.
// The variants' fields are what their `#[error]` messages name; a doc line each would repeat them.
#[allow(missing_docs)]
#[derive(Debug, Error)]
pub enum Error {
    /// A preset name that is neither built in nor a readable file.
    #[error("unknown preset '{name}' (built-in presets: {known})")]
    UnknownPreset { name: String, known: String },
    /// A preset or parameter file could not be read.
    #[error("cannot read preset file {path}: {reason}")]
    Io { path: String, reason: String },
    /// A preset is not valid JSON.
    #[error("{source_name}: invalid JSON {reason}")]
    Json { source_name: String, reason: String },
    /// A parameter has a bad value, a wrong type, or is missing; `path` names it (e.g. `mount.mass_kg`).
    #[error("{source_name}: parameter '{path}': {reason}")]
    Parameter { source_name: String, path: String, reason: String },
    /// A key the preset format does not know.
    #[error("{source_name}: unknown key '{path}' (expected one of: {expected})")]
    UnknownKey { source_name: String, path: String, expected: String },
    /// An excitation name that is not one of the supported kinds.
    #[error("unknown excitation '{0}' (expected chirp, multisine, prbs, noise or sine)")]
    UnknownExcitation(String),
    /// A simulation setting that cannot work (zero duration, a band above Nyquist, ...).
    #[error("simulation configuration: {0}")]
    Config(String),
    /// The integration produced a non-finite state (the step is far too large or the drive far too strong).
    #[error("simulation diverged at t = {t} s (state not finite); reduce the amplitude or increase substeps")]
    Diverged { t: f64 },
    /// The actuator tip left the range of `x` where the fourbar assembles (the run stops at the
    /// first sample outside it).
    #[error(
        "at t = {t_s:.6} s the actuator tip reached x = {:.1} um, outside the fourbar's range [{:.1}, {:.1}] um; reduce the amplitude",
        .x_m * 1e6, .range_m.0 * 1e6, .range_m.1 * 1e6
    )]
    OutOfRange { t_s: f64, x_m: f64, range_m: (f64, f64) },
    /// The [`RowSink`](crate::simulate::RowSink) of a streamed run failed (a full disk, a closed pipe).
    #[error("writing the log's rows from row {row} on failed: {source}")]
    Sink { row: usize, source: std::io::Error },
    /// An error from the physics crate (e.g. a bad value in the preset's "physical" member).
    #[error(transparent)]
    Physics(#[from] fwmav::Error),
    /// An error from the linear-systems crate.
    #[error(transparent)]
    Lti(#[from] lti::Error),
}

/// Result with the flapper [`Error`](enum@Error).
pub type Result<T> = std::result::Result<T, Error>;
