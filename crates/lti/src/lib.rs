//! # lti — linear time-invariant models
//!
//! The crate every other part of hankel stands on: continuous- and discrete-time state-space
//! models ([`StateSpace`]), their poles, DC gain and stability ([`poles`]), frequency responses
//! ([`freq`]), time simulation ([`simulate`]), conversions between continuous and discrete time
//! ([`convert`]), the discrete Fourier transform of any length ([`fft`]), matrix functions ([`matfun`]), the real Schur form ([`schur`]), Lyapunov and
//! Stein equations ([`lyapunov`]), the discrete Riccati equation and Kalman gain ([`riccati`]),
//! model reduction ([`reduce`]), the thread count and a deterministic parallel map ([`parallel`]), random stable systems with known poles and their excitation
//! ([`random`]), the model file `hankel-model/1` ([`model_file`]), the operating point detrending removed
//! ([`offsets`]), the uncertainty a model carries and its propagation ([`uncertainty`]) and fit metrics
//! ([`metrics`]).
//!
//! Matrices are [`faer::Mat<f64>`]; all quantities are in SI units.

#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod convert;
pub mod error;
pub mod fft;
pub mod freq;
pub mod input;
pub mod lyapunov;
pub mod matfun;
pub mod metrics;
pub mod model_file;
mod model_numbers;
pub mod offsets;
pub mod parallel;
pub mod poles;
pub mod random;
pub mod reduce;
pub mod riccati;
pub mod schur;
pub mod simulate;
pub mod statespace;
pub mod uncertainty;

pub use error::{Error, Result};
pub use faer;
pub use model_file::{Model, NoiseCovariance};
pub use offsets::Offsets;
pub use poles::Pole;
pub use statespace::{StateSpace, mat};
pub use uncertainty::ParameterCovariance;
