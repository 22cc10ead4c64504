//! The errors of the `fwmav` crate: one enum, each variant a sentence a user can act on.

use thiserror::Error;

/// Everything that can go wrong in `fwmav`.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A parameter file that is not valid JSON or lacks the expected structure.
    #[error("{source_name}: {message}")]
    ParamsFile {
        /// The file (or "preset") being read.
        source_name: String,
        /// What is wrong, naming the key.
        message: String,
    },
    /// A parameter with a value outside its physical range (a negative mass, a NaN, ...).
    #[error("parameter `{key}`: {reason}")]
    InvalidParameter {
        /// The parameter's key (as in the JSON file).
        key: String,
        /// Why the value is rejected.
        reason: String,
    },
    /// The fourbar cannot be assembled at this actuator position (the closing triangle does not exist).
    #[error(
        "the fourbar (L1={l1:e} m, L2={l2:e} m, L3={l3:e} m, L4={l4:e} m) does not assemble at x = {x:e} m"
    )]
    DoesNotAssemble {
        /// Link lengths (m).
        l1: f64,
        /// Link lengths (m).
        l2: f64,
        /// Link lengths (m).
        l3: f64,
        /// Link lengths (m).
        l4: f64,
        /// Actuator position (m).
        x: f64,
    },
    /// An argument outside its allowed range (a count, a range, a step).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A numerical optimiser failed.
    #[error("optimiser failed: {0}")]
    Optimizer(String),
    /// An error from the `lti` crate (building a state-space model).
    #[error(transparent)]
    Lti(#[from] lti::Error),
}

/// `Result` with the crate's [`enum@Error`].
pub type Result<T> = std::result::Result<T, Error>;
