//! # lti — linear time-invariant models
//!
//! The crate every other part of hankel stands on: continuous- and discrete-time state-space
//! models ([`StateSpace`]), their poles, DC gain and stability ([`poles`]), the model file
//! `hankel-model/1` ([`model_file`]) and fit metrics ([`metrics`]).
//!
//! Matrices are [`faer::Mat<f64>`]; all quantities are in SI units.

pub mod error;
pub mod metrics;
pub mod model_file;
pub mod poles;
pub mod statespace;

pub use error::{Error, Result};
pub use faer;
pub use model_file::{Model, NoiseCovariance};
pub use poles::Pole;
pub use statespace::{StateSpace, mat};
