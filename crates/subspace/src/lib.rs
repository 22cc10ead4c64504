//! # subspace — subspace identification of state-space models
//!
//! From input/output data (one or several experiments, [`data`]) to a discrete-time model
//! `x[k+1] = A x[k] + B u[k] + K e[k]`, `y[k] = C x[k] + D u[k] + e[k]` ([`identify`]), and the
//! checks of a model against data ([`validate`]); frequency response estimates from data and
//! models identified from them ([`frequency`]); the covariance of an identified model's parameters
//! ([`uncertainty`]).

#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod data;
pub mod frequency;
pub mod identify;
pub mod provenance;
pub mod refine;
pub mod spectrum;
pub mod uncertainty;
pub mod validate;

/// The linear-algebra crate of the matrices in this API (the version `lti` builds on), so a
/// caller needs no matching `faer` dependency of its own.
pub use faer;
