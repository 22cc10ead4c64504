//! The error type of the command line: a one-line message and its classification.
//!
//! Every failure is one of two kinds, and the kind decides the exit status:
//! - [`ErrorKind::Input`] (exit 2): the user gave something unusable — an unreadable or invalid
//!   file, a bad flag value, an output path that cannot be used;
//! - [`ErrorKind::Job`] (exit 1): the input is valid but the job cannot succeed on it, e.g. data
//!   that are not persistently exciting, a numerical method that does not converge.
//!
//! Library errors carry no kind of their own; the command that calls the library decides, since it
//! knows whether the offending value came from the user or from an intermediate result.

use std::fmt;

/// Exit status for bad input.
pub const EXIT_INPUT: i32 = 2;
/// Exit status for a job that could not succeed on valid input.
pub const EXIT_JOB: i32 = 1;

/// Whether an error is the user's input or the job.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// Unreadable or invalid input, bad flags, unusable output path: exit status 2.
    Input,
    /// Valid input on which the job could not succeed: exit status 1.
    Job,
}

/// A command-line error: its kind and a single-line message (without the `error: ` prefix).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CliError {
    /// Input or job.
    pub kind: ErrorKind,
    /// One line naming the file, row or column and what was expected.
    pub message: String,
}

impl CliError {
    /// An input error (exit status 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Input, message: one_line(message.into()) }
    }

    /// A job error (exit status 1).
    pub fn job(message: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Job, message: one_line(message.into()) }
    }

    /// The process exit status for this error.
    pub fn exit_code(&self) -> i32 {
        match self.kind {
            ErrorKind::Input => EXIT_INPUT,
            ErrorKind::Job => EXIT_JOB,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for CliError {}

/// Folds a message onto one line, so stderr carries exactly one line per error.
fn one_line(message: String) -> String {
    if !message.contains('\n') {
        return message;
    }
    message.split('\n').map(str::trim).filter(|s| !s.is_empty()).collect::<Vec<_>>().join("; ")
}

/// `Result` with a [`CliError`].
pub type CliResult<T> = std::result::Result<T, CliError>;

/// Classifies a library error with a prefix that names its subject (a file, a flag).
pub trait Classify<T> {
    /// Turns the error into an input error, prefixed with `context: `.
    fn input_err(self, context: impl fmt::Display) -> CliResult<T>;
    /// Turns the error into a job error, prefixed with `context: `.
    fn job_err(self, context: impl fmt::Display) -> CliResult<T>;
}

impl<T, E: fmt::Display> Classify<T> for std::result::Result<T, E> {
    fn input_err(self, context: impl fmt::Display) -> CliResult<T> {
        self.map_err(|e| CliError::input(format!("{context}: {e}")))
    }
    fn job_err(self, context: impl fmt::Display) -> CliResult<T> {
        self.map_err(|e| CliError::job(format!("{context}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_map_to_exit_codes() {
        assert_eq!(CliError::input("x").exit_code(), 2);
        assert_eq!(CliError::job("x").exit_code(), 1);
    }

    #[test]
    fn messages_are_folded_onto_one_line() {
        let e = CliError::input("first\n  second\n");
        assert_eq!(e.message, "first; second");
        let r: Result<(), String> = Err("bad".into());
        assert_eq!(r.input_err("m.json").unwrap_err().message, "m.json: bad");
    }
}
