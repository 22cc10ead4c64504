//! Input/output data: experiments, loading from delimited text, detrending.

use faer::Mat;

/// One experiment: `N` samples of `m` inputs and `l` outputs, one row per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    /// Inputs, `N × m`.
    pub u: Mat<f64>,
    /// Outputs, `N × l`.
    pub y: Mat<f64>,
    /// Where the samples came from (file name and range), for messages and provenance.
    pub source: String,
}

/// How the data were detrended before identification (recorded in the model's provenance).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Detrend {
    /// Used as they are.
    None,
    /// The mean of each channel removed, per experiment.
    Mean,
    /// A least-squares straight line removed from each channel, per experiment.
    Linear,
}
