//! # flapper — the virtual flapper
pub mod error;
pub mod excitation;
pub mod integrator;
pub use error::{Error, Result};
