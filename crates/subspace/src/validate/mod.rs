//! Validation of a model against data: simulation and one-step prediction fit, residual tests.
//!
//! A discrete model `x[k+1] = A x[k] + B u[k] (+ K e[k])`, `y[k] = C x[k] + D u[k] (+ e[k])` is
//! checked on each experiment in three ways:
//!
//! 1. **Simulation.** The initial state is estimated by least squares
//!    ([`estimate_initial_state`]), the model is run on the measured input alone, and each output
//!    scores fit % `= 100·(1 − ‖y − ŷ‖/‖y − ȳ‖)` ([`lti::metrics::fit_percent`]). This is the
//!    demanding test: errors of the dynamics accumulate over the whole record.
//! 2. **One-step prediction**, when the model has a Kalman gain `K`: the predictor
//!    `x̂[k+1] = (A − K C) x̂[k] + (B − K D) u[k] + K y[k]`, `ŷ[k] = C x̂[k] + D u[k]` uses the measured
//!    outputs up to `k − 1`. Its initial state is estimated the same way, for the predictor
//!    as a system with inputs `[u; y]`.
//! 3. **Residual tests** on `e = y − ŷ` of the predictor (of the simulation when there is no
//!    `K`): a correct model leaves white residuals, uncorrelated with past inputs
//!    ([`correlation`] states the statistics and the 99 % band `±2.576/√N`).
//!
//! A model validated on its own noise-free output scores 100 % and leaves residuals that are zero
//! to rounding; the residual tests then report `negligible_signal` and pass.
//!
//! A model that carries an operating point ([`lti::Offsets`], from detrending before
//! identification) relates deviations from it: its trends are removed from the data first, the
//! fits and residuals are those of the deviations, and the simulated and predicted outputs of the
//! report have the output trend added back, in the units of the logged record. Validating the raw
//! record then scores what validating the detrended estimation record scores. Data that were
//! detrended already must be validated with a model without offsets.
//!
//! A record too short for the model ([`min_samples`]: fewer samples than the initial state can
//! fit exactly plus 100 for the residual tests) is refused with [`ValidateError::TooShort`]: on it
//! the fit would be 100 % (or −∞ %) by construction and the tests would pass on nothing.

pub mod correlation;
mod initial_state;

use crate::data::Experiment;
use faer::Mat;
use lti::StateSpace;
use serde::Serialize;
use thiserror::Error;

pub use correlation::{CorrelationTest, MAX_LAG, Z_99};
pub use initial_state::estimate_initial_state;
pub(crate) use initial_state::solve_triangular_least_squares;

/// Why a model cannot be validated against the data.
// The variants' fields are what their `#[error]` messages name; a doc line each would repeat them.
#[allow(missing_docs)]
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ValidateError {
    /// Validation simulates in discrete time.
    #[error(
        "the model is continuous-time; validation needs a discrete-time model (convert it with the data's sample time)"
    )]
    Continuous,
    /// Input counts differ.
    #[error("the model has {model} inputs but {experiment} has {data}")]
    InputCount { model: usize, data: usize, experiment: String },
    /// Output counts differ.
    #[error("the model has {model} outputs but {experiment} has {data}")]
    OutputCount { model: usize, data: usize, experiment: String },
    /// Input and output records of different lengths.
    #[error("{experiment}: {inputs} input samples but {outputs} output samples")]
    LengthMismatch { inputs: usize, outputs: usize, experiment: String },
    /// No samples.
    #[error("{experiment}: no samples to validate on")]
    NoSamples { experiment: String },
    /// Too few samples for the model: the initial state would fit them exactly and the residual
    /// tests would have nothing to test (see [`min_samples`]).
    #[error(
        "{experiment}: {samples} sample(s) are too few to validate a model of {states} state(s) and \
         {outputs} output(s): at least {needed} are needed ({why})"
    )]
    TooShort { experiment: String, samples: usize, needed: usize, states: usize, outputs: usize, why: String },
    /// A Kalman gain of the wrong size.
    #[error("the model's Kalman gain K is {rows}×{cols}, expected {n}×{p} (states × outputs)")]
    KalmanGainShape { rows: usize, cols: usize, n: usize, p: usize },
    /// No experiments given.
    #[error("no experiments to validate on")]
    NoExperiments,
    /// A failure inside lti (a metric or model construction).
    #[error(transparent)]
    Lti(#[from] lti::Error),
}

fn check_model_and_data(sys: &StateSpace, exp: &Experiment) -> Result<(), ValidateError> {
    if !sys.is_discrete() {
        return Err(ValidateError::Continuous);
    }
    let experiment = exp.source.clone();
    if exp.u.nrows() != exp.y.nrows() {
        return Err(ValidateError::LengthMismatch {
            inputs: exp.u.nrows(),
            outputs: exp.y.nrows(),
            experiment,
        });
    }
    if sys.n_inputs() != exp.u.ncols() {
        return Err(ValidateError::InputCount { model: sys.n_inputs(), data: exp.u.ncols(), experiment });
    }
    if sys.n_outputs() != exp.y.ncols() {
        return Err(ValidateError::OutputCount { model: sys.n_outputs(), data: exp.y.ncols(), experiment });
    }
    if exp.y.nrows() == 0 {
        return Err(ValidateError::NoSamples { experiment });
    }
    Ok(())
}

/// Samples per tested lag that the residual tests need: their band `±2.576/√N` and the count of
/// lags outside it assume a record long against the lags (Ljung's rule of thumb, `N ≥ 4 L`).
pub const SAMPLES_PER_LAG: usize = 4;

/// The fewest samples on which a model of `states` states and `outputs` outputs can be
/// validated: the `⌈n/p⌉` samples that the estimated initial state (`n` unknowns against `p`
/// values a sample) can fit exactly, plus `4 × 25` for the residual tests (see
/// [`SAMPLES_PER_LAG`]).
/// On fewer, the fit is 100 % or −∞ % by construction and the tests pass vacuously.
pub fn min_samples(states: usize, outputs: usize) -> usize {
    states.div_ceil(outputs.max(1)) + SAMPLES_PER_LAG * MAX_LAG
}

fn check_length(sys: &StateSpace, exp: &Experiment) -> Result<(), ValidateError> {
    let (n, p) = (sys.order(), sys.n_outputs());
    let needed = min_samples(n, p);
    let samples = exp.y.nrows();
    if samples < needed {
        let x0 = n.div_ceil(p.max(1));
        return Err(ValidateError::TooShort {
            experiment: exp.source.clone(),
            samples,
            needed,
            states: n,
            outputs: p,
            why: format!(
                "{x0} that the estimated initial state can fit exactly, and {} for the residual tests' \
                 {MAX_LAG} lags",
                SAMPLES_PER_LAG * MAX_LAG
            ),
        });
    }
    Ok(())
}

/// Which residuals the tests were made on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ResidualKind {
    /// One-step prediction errors (the model has a Kalman gain).
    Prediction,
    /// Simulation errors (no Kalman gain).
    Simulation,
}

/// The results for one output of one experiment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutputValidation {
    /// The output's name (from the model).
    pub name: String,
    /// Simulation fit in percent, with the estimated initial state.
    pub simulation_fit_percent: f64,
    /// One-step prediction fit in percent, when the model has a Kalman gain.
    pub prediction_fit_percent: Option<f64>,
    /// Whiteness of the residual, lags `1 … 25`.
    pub residual_autocorrelation: CorrelationTest,
    /// Cross-correlation of each input with the residual, lags `−25 … 25`.
    pub input_residual_cross_correlation: Vec<CorrelationTest>,
}

impl OutputValidation {
    /// Whether the whiteness test and every cross-correlation test pass.
    pub fn residual_tests_pass(&self) -> bool {
        self.residual_autocorrelation.passes && self.input_residual_cross_correlation.iter().all(|t| t.passes)
    }
}

/// The results for one experiment, with the model's signals for plotting.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentValidation {
    /// The experiment's source (file and range).
    pub source: String,
    /// Samples `N`.
    pub samples: usize,
    /// The estimated initial state of the simulation.
    pub x0: Vec<f64>,
    /// Simulated outputs `N × p` (from `x0`, driven by the measured input).
    pub simulated: Mat<f64>,
    /// One-step predicted outputs `N × p`, when the model has a Kalman gain.
    pub predicted: Option<Mat<f64>>,
    /// The estimated initial state of the predictor, when there is one.
    pub predictor_x0: Option<Vec<f64>>,
    /// Which residuals the tests were made on.
    pub residuals: ResidualKind,
    /// Per output.
    pub outputs: Vec<OutputValidation>,
}

/// The validation of one model on one or more experiments.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidationReport {
    /// Per experiment, in the order given.
    pub experiments: Vec<ExperimentValidation>,
    /// Input names (from the model).
    pub input_names: Vec<String>,
    /// Output names (from the model).
    pub output_names: Vec<String>,
}

impl ValidationReport {
    /// Whether every residual test of every output of every experiment passes.
    pub fn residual_tests_pass(&self) -> bool {
        self.experiments.iter().flat_map(|e| &e.outputs).all(OutputValidation::residual_tests_pass)
    }

    /// The smallest simulation fit over experiments and outputs.
    pub fn worst_simulation_fit_percent(&self) -> f64 {
        self.experiments
            .iter()
            .flat_map(|e| &e.outputs)
            .map(|o| o.simulation_fit_percent)
            .fold(f64::INFINITY, f64::min)
    }

    /// A machine-readable summary (everything but the signals).
    pub fn summary_json(&self) -> serde_json::Value {
        serde_json::json!({
            "inputs": self.input_names,
            "outputs": self.output_names,
            "residual_tests_pass": self.residual_tests_pass(),
            "experiments": self.experiments.iter().map(|e| serde_json::json!({
                "source": e.source,
                "samples": e.samples,
                "x0": e.x0,
                "residuals": e.residuals,
                "outputs": e.outputs,
            })).collect::<Vec<_>>(),
        })
    }
}

/// The one-step predictor of the innovation form as a system with inputs `[u; y]`:
/// `(A − K C, [B − K D, K], C, [D, 0])`.
fn predictor(sys: &StateSpace, k: &Mat<f64>) -> Result<StateSpace, ValidateError> {
    let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
    let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
    if k.nrows() != n || k.ncols() != p {
        return Err(ValidateError::KalmanGainShape { rows: k.nrows(), cols: k.ncols(), n, p });
    }
    let ap = a - k * c;
    let bkd = b - k * d;
    let bp = Mat::from_fn(n, m + p, |i, j| if j < m { bkd[(i, j)] } else { k[(i, j - m)] });
    let dp = Mat::from_fn(p, m + p, |i, j| if j < m { d[(i, j)] } else { 0.0 });
    Ok(StateSpace::new(ap, bp, c.clone(), dp, sys.dt())?)
}

/// Validates `model` on each experiment: simulation fit with estimated `x0`, one-step prediction
/// fit when the model has a Kalman gain, and the residual tests. See the module documentation.
pub fn validate(model: &lti::Model, exps: &[Experiment]) -> Result<ValidationReport, ValidateError> {
    let sys = &model.system;
    if !sys.is_discrete() {
        return Err(ValidateError::Continuous);
    }
    if exps.is_empty() {
        return Err(ValidateError::NoExperiments);
    }
    for exp in exps {
        check_model_and_data(sys, exp)?;
    }
    let pred_sys = model.kalman_gain.as_ref().map(|k| predictor(sys, k)).transpose()?;
    for exp in exps {
        check_length(sys, exp)?;
    }
    let p = sys.n_outputs();
    let name = |i: usize| model.outputs.get(i).cloned().unwrap_or_else(|| format!("y{}", i + 1));
    let mut experiments = Vec::with_capacity(exps.len());
    let dt = sys.dt().unwrap_or(1.0);
    for logged in exps {
        let deviations;
        let exp = match &model.offsets {
            Some(off) => {
                let mut e = logged.clone();
                off.remove(&mut e.u, &mut e.y, dt);
                deviations = e;
                &deviations
            }
            None => logged,
        };
        let x0 = estimate_initial_state(sys, exp)?;
        let simulated = sys.simulate(exp.u.as_ref(), Some(&x0))?;
        let (predicted, predictor_x0) = match &pred_sys {
            Some(ps) => {
                let uy = Mat::from_fn(exp.u.nrows(), exp.u.ncols() + p, |k, j| {
                    if j < exp.u.ncols() { exp.u[(k, j)] } else { exp.y[(k, j - exp.u.ncols())] }
                });
                let pexp = Experiment { u: uy, y: exp.y.clone(), source: exp.source.clone() };
                let px0 = estimate_initial_state(ps, &pexp)?;
                (Some(ps.simulate(pexp.u.as_ref(), Some(&px0))?), Some(px0))
            }
            None => (None, None),
        };
        let residual_source = predicted.as_ref().unwrap_or(&simulated);
        let mut outputs = Vec::with_capacity(p);
        for i in 0..p {
            let y = exp.y.col_as_slice(i);
            let simulation_fit_percent = lti::metrics::fit_percent(y, simulated.col_as_slice(i))?;
            let prediction_fit_percent =
                predicted.as_ref().map(|yp| lti::metrics::fit_percent(y, yp.col_as_slice(i))).transpose()?;
            let e: Vec<f64> = y.iter().zip(residual_source.col_as_slice(i)).map(|(a, b)| a - b).collect();
            // Rounding errors scale with the size of y: against Σy² a residual is negligible.
            let spread2: f64 = y.iter().map(|v| v * v).sum();
            let residual_autocorrelation = correlation::autocorrelation_test(&e, MAX_LAG, spread2);
            let input_residual_cross_correlation = (0..exp.u.ncols())
                .map(|j| correlation::cross_correlation_test(exp.u.col_as_slice(j), &e, MAX_LAG, spread2))
                .collect();
            outputs.push(OutputValidation {
                name: name(i),
                simulation_fit_percent,
                prediction_fit_percent,
                residual_autocorrelation,
                input_residual_cross_correlation,
            });
        }
        let (mut simulated, mut predicted) = (simulated, predicted);
        if let Some(off) = &model.offsets {
            off.add_to_outputs(&mut simulated, dt);
            if let Some(p) = predicted.as_mut() {
                off.add_to_outputs(p, dt);
            }
        }
        experiments.push(ExperimentValidation {
            source: exp.source.clone(),
            samples: exp.y.nrows(),
            x0,
            simulated,
            predicted,
            predictor_x0,
            residuals: if pred_sys.is_some() { ResidualKind::Prediction } else { ResidualKind::Simulation },
            outputs,
        });
    }
    Ok(ValidationReport {
        experiments,
        input_names: model.inputs.clone(),
        output_names: model.outputs.clone(),
    })
}

#[cfg(test)]
mod tests;
