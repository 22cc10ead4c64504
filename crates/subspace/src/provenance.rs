//! What a model file records of how this crate made it (its `provenance`): the identification's
//! settings and findings, the output-error refinement and the band the data excited. Every front
//! end (the `hankel` command, the Python package) writes these keys through the functions here, so
//! that a model file says the same of the same run whichever of them made it. The front end adds
//! what only it knows: the command line, the data's files or arrays, the initial states it kept.

use crate::data::Detrend;
use crate::identify::{BdMethod, Identified, Method, RFactorPath};
use crate::refine::Refined;
use crate::spectrum::ExcitedBand;
use serde_json::{Value, json};

/// How an identification was asked for, as the front end recorded the request.
#[derive(Clone, Debug)]
pub struct Request<'a> {
    /// The weighting asked for: `auto` or one of [`Method::as_str`].
    pub method_selection: &'a str,
    /// The order asked for: `auto`, `gap` or a number.
    pub order_selection: &'a str,
    /// The detrending applied before identification.
    pub detrend: Detrend,
    /// Whether `D` was estimated.
    pub feedthrough: bool,
    /// Whether an unstable `A` was to be made stable.
    pub stable: bool,
    /// How the data were read: `loaded` (from files), `streamed`, or `memory` (arrays).
    pub read: &'a str,
    /// How `B, D` were to be estimated.
    pub bd_method: BdMethod,
    /// The sample time (s).
    pub dt: f64,
    /// The band the inputs excited, when the data were analysed for it.
    pub band: Option<ExcitedBand>,
}

impl Method {
    /// The lower-case name of command lines and model files: `moesp`, `pi-moesp`, `n4sid`, `cva`.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Moesp => "moesp",
            Method::PiMoesp => "pi-moesp",
            Method::N4sid => "n4sid",
            Method::Cva => "cva",
        }
    }
}

impl BdMethod {
    /// The name of command lines and model files: `states`, `simulation-error`, `n4sid`.
    pub fn as_str(self) -> &'static str {
        match self {
            BdMethod::States => "states",
            BdMethod::SimulationError => "simulation-error",
            BdMethod::N4sid => "n4sid",
        }
    }
}

impl RFactorPath {
    /// The name of model files and summaries: `cholesky` or `qr`.
    pub fn as_str(self) -> &'static str {
        match self {
            RFactorPath::Cholesky => "cholesky",
            RFactorPath::Qr => "qr",
        }
    }
}

impl Identified {
    /// The provenance keys of an identification (`operation`, `method`, `horizon`, `order`,
    /// `singular_values`, …; one JSON object) asked for by `request`. The caller adds `data`,
    /// `x0_per_experiment`, `warnings` and `refine`, which depend on what it read and kept.
    pub fn provenance(&self, request: &Request<'_>) -> Value {
        json!({
            "operation": "identify",
            "method": self.method.as_str(),
            "method_selection": request.method_selection,
            "method_reason": self.method_reason,
            "horizon": {"past": self.explanation.past, "future": self.explanation.future},
            "order": self.order,
            "order_selection": request.order_selection,
            "order_reason": self.order_reason,
            "detrend": request.detrend.as_str(),
            "feedthrough": request.feedthrough,
            "stable": request.stable,
            "read": request.read,
            "bd_method": request.bd_method.as_str(),
            "r_factor_path": self.path.as_str(),
            "dt": request.dt,
            "excited_band_hz": request.band.as_ref().map(ExcitedBand::provenance),
            "singular_values": self.singular_values,
        })
    }
}

impl Refined {
    /// The `refine` member of a model file's provenance: the criterion, the costs and why it stopped.
    pub fn provenance(&self) -> Value {
        json!({
            "criterion": "output error (simulation), outputs scaled by their standard deviation",
            "initial_cost": self.initial_cost,
            "final_cost": self.final_cost,
            "iterations": self.iterations,
            "stop_reason": self.stop_reason,
            "stabilised_start_poles": self.stabilised_start,
            "spectral_radius": self.spectral_radius,
        })
    }
}

impl ExcitedBand {
    /// The `excited_band_hz` member of a model file's provenance, with what it means.
    pub fn provenance(&self) -> Value {
        json!({
            "low": self.low_hz,
            "high": self.high_hz,
            "nyquist": self.nyquist_hz,
            "meaning": "the band holding all but 0.1 % of the inputs' power (Welch): the model is supported by the data there",
        })
    }
}
