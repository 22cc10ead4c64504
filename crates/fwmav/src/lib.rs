//! # fwmav — the physics of an insect-sized flapping-wing micro air vehicle
//!
//! Components of the Harvard Microrobotic Fly's single-wing flapper (Finio, Pérez-Arancibia &
//! Wood, 2011): the piezoelectric actuator as a force source ([`actuator`]), the slider-crank
//! fourbar transmission ([`fourbar`]), quasi-steady wing aerodynamics ([`aero`]), and the
//! parameter set of the paper's Table I ([`params`]); the linear model `P_T` and the paper's errata
//! ([`theory`]); design studies of the transmission and the resonance ([`design`]).
//!
//! All quantities are SI (m, kg, s, N, rad, V).

#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod actuator;
pub mod aero;
pub mod design;
pub mod error;
pub mod fourbar;
pub mod params;
pub mod theory;

pub use actuator::Actuator;
pub use error::{Error, Result};
pub use fourbar::Fourbar;
/// The linear-algebra crate of the matrices of [`TheoreticalModel::state_space_force`] and
/// [`TheoreticalModel::state_space_voltage`] (the version `lti` builds on), so a caller needs no
/// matching `faer` dependency of its own.
pub use lti::faer;
pub use params::PhysicalParams;
pub use theory::{OperatingPoint, TheoreticalModel};
