//! `hankel.HankelError`: every error of the library crates, and every bad value of an argument,
//! with the library's one-line message (the same text the CLI prints after `error: `).

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(
    hankel,
    HankelError,
    PyValueError,
    "An input that cannot be used, or a job that could not succeed on it; the message is the hankel library's one-line reason."
);

/// A `HankelError` with this message.
pub fn hankel_error(message: impl Into<String>) -> PyErr {
    HankelError::new_err(message.into())
}

/// Any displayable library error as a `HankelError`, prefixed with what was being done when given.
pub fn lib_err(context: &str) -> impl Fn(&dyn std::fmt::Display) -> PyErr + '_ {
    move |e| {
        if context.is_empty() { hankel_error(e.to_string()) } else { hankel_error(format!("{context}: {e}")) }
    }
}

/// Maps a library `Result` into a `PyResult` with a `HankelError`.
pub trait OrHankel<T> {
    fn or_hankel(self, context: &str) -> PyResult<T>;
}

impl<T, E: std::fmt::Display> OrHankel<T> for Result<T, E> {
    fn or_hankel(self, context: &str) -> PyResult<T> {
        self.map_err(|e| lib_err(context)(&e))
    }
}
