//! The errors of the `lti` crate: one enum, each variant a sentence a user can act on.

use thiserror::Error;

/// Everything that can go wrong in `lti`.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// Matrices whose sizes do not fit together.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A NaN or infinite entry where a finite number was expected.
    #[error("{0} has a non-finite entry (NaN or Inf) at row {1}, column {2}")]
    NotFinite(&'static str, usize, usize),
    /// A sample time that is not a positive finite number.
    #[error("sample time dt must be a positive finite number of seconds, got {0}")]
    InvalidSampleTime(f64),
    /// The operation needs a discrete-time model and got a continuous one, or the reverse.
    #[error("{0}")]
    WrongTimeDomain(String),
    /// The model is unstable and the operation needs a stable one.
    #[error("the model is unstable: {0}")]
    Unstable(String),
    /// A numerical method did not converge or met a singular matrix.
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// An argument outside its allowed range (an order, a frequency, a count).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A model file that cannot be read: names the key and what is wrong.
    #[error("{0}")]
    ModelFile(String),
}

/// `Result` with the crate's [`enum@Error`].
pub type Result<T> = std::result::Result<T, Error>;
