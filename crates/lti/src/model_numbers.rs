//! The numbers of a model file: finite, no larger than [`MAX_ENTRY_MAGNITUDE`], and errors that
//! name the key and quote what was written. The model file and the operating point it stores
//! ([`crate::offsets`]) both read their numbers through these.

use crate::error::{Error, Result};
use serde_json::Value;

/// The largest magnitude a model entry may have: the poles, responses and Gramians computed from a
/// model square and sum its entries, and `1e308` in `A` would overflow them into nonsense (a pole
/// at `z = 1` that does not exist). No physical model in SI units comes near it.
pub const MAX_ENTRY_MAGNITUDE: f64 = 1e100;

/// `x` itself, or an error naming where it stands (`at`) when it is beyond [`MAX_ENTRY_MAGNITUDE`].
pub(crate) fn check_magnitude(x: f64, at: impl Fn() -> String) -> Result<f64> {
    if x.abs() > MAX_ENTRY_MAGNITUDE {
        return Err(Error::ModelFile(format!(
            "{} is {x:e}, beyond the ±{MAX_ENTRY_MAGNITUDE:e} a model entry may have (the poles and \
             responses computed from it would overflow)",
            at()
        )));
    }
    Ok(x)
}

/// A JSON value as an error quotes it (at most [`crate::input::QUOTE_MAX_CHARS`] characters).
pub(crate) fn excerpt(v: &Value) -> String {
    crate::input::quote(&v.to_string())
}

/// An array of finite numbers within [`MAX_ENTRY_MAGNITUDE`]; an error names `key` and the entry.
pub(crate) fn number_array(v: &Value, key: &str) -> Result<Vec<f64>> {
    let Value::Array(items) = v else {
        return Err(Error::ModelFile(format!(
            "key `{key}`: expected an array of numbers, got {}",
            excerpt(v)
        )));
    };
    items
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let at = || format!("key `{key}`: entry {}", i + 1);
            let x = e.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                Error::ModelFile(format!("{} is not a finite number: {}", at(), excerpt(e)))
            })?;
            check_magnitude(x, at)
        })
        .collect()
}
