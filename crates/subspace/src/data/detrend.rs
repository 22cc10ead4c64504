//! Removing the mean or a least-squares line from each channel of an experiment, and keeping what
//! was removed: a model identified from deviations needs the operating point to meet logged data
//! again ([`lti::Offsets`]).
//!
//! Mean: `x̃[k] = x[k] − x̄`. Line: `x̃[k] = x[k] − x̄ − b (k − k̄)` with `k̄ = (N − 1)/2` and
//! `b = Σ(k − k̄)(x[k] − x̄) / Σ(k − k̄)²`, `Σ(k − k̄)² = N(N² − 1)/12`; the line's value at the first
//! sample is `x̄ − b k̄`.

use super::{Detrend, Experiment};
use faer::Mat;
use lti::Offsets;

/// What [`detrend`] removed from one experiment: per channel, the trend's value at the first
/// sample and its slope per sample (zero for mean removal).
#[derive(Clone, Debug, PartialEq)]
pub struct Trend {
    /// How the trend was removed.
    pub how: Detrend,
    /// Samples in the experiment.
    pub samples: usize,
    /// Each input's trend at the first sample.
    pub u_start: Vec<f64>,
    /// Each output's trend at the first sample.
    pub y_start: Vec<f64>,
    /// Each input's slope per sample.
    pub u_slope: Vec<f64>,
    /// Each output's slope per sample.
    pub y_slope: Vec<f64>,
}

impl Trend {
    /// The operating point of several experiments' trends, sampled every `dt` s: each start value
    /// and slope averaged with the experiments' sample counts as weights (for mean removal, the
    /// mean over all samples). `None` when nothing was removed.
    pub fn pooled_offsets(trends: &[Trend], dt: f64) -> Option<Offsets> {
        let first = trends.first()?;
        if first.how == Detrend::None {
            return None;
        }
        let total: usize = trends.iter().map(|t| t.samples).sum();
        let total = total.max(1) as f64;
        let average = |pick: fn(&Trend) -> &Vec<f64>, scale: f64| -> Vec<f64> {
            let mut acc = vec![0.0; pick(first).len()];
            for t in trends {
                for (a, v) in acc.iter_mut().zip(pick(t)) {
                    *a += v * t.samples as f64 / total;
                }
            }
            acc.iter().map(|a| a * scale).collect()
        };
        let u0 = average(|t| &t.u_start, 1.0);
        let y0 = average(|t| &t.y_start, 1.0);
        if first.how == Detrend::Mean {
            return Some(Offsets::constant(u0, y0));
        }
        Some(Offsets {
            u0,
            y0,
            u_slope: Some(average(|t| &t.u_slope, 1.0 / dt)),
            y_slope: Some(average(|t| &t.y_slope, 1.0 / dt)),
        })
    }
}

/// Removes from every input and output column of `exp` its mean ([`Detrend::Mean`]) or its
/// least-squares straight line in the sample index ([`Detrend::Linear`]); [`Detrend::None`] leaves
/// the data as they are. An experiment of one sample has no slope: a line then removes the mean.
/// Returns what was removed.
pub fn detrend(exp: &mut Experiment, how: Detrend) -> Trend {
    let remove = |x: &mut Mat<f64>| -> (Vec<f64>, Vec<f64>) {
        match how {
            Detrend::None => (vec![0.0; x.ncols()], vec![0.0; x.ncols()]),
            Detrend::Mean => (remove_mean(x), vec![0.0; x.ncols()]),
            Detrend::Linear => remove_line(x),
        }
    };
    let (u_start, u_slope) = remove(&mut exp.u);
    let (y_start, y_slope) = remove(&mut exp.y);
    Trend { how, samples: exp.n_samples(), u_start, y_start, u_slope, y_slope }
}

fn remove_mean(x: &mut Mat<f64>) -> Vec<f64> {
    let n = x.nrows();
    if n == 0 {
        return vec![0.0; x.ncols()];
    }
    (0..x.ncols())
        .map(|j| {
            let col = x.col_as_slice_mut(j);
            let mean = col.iter().sum::<f64>() / n as f64;
            col.iter_mut().for_each(|v| *v -= mean);
            mean
        })
        .collect()
}

/// Removes each column's line; returns its values at the first sample and its slopes per sample.
fn remove_line(x: &mut Mat<f64>) -> (Vec<f64>, Vec<f64>) {
    let n = x.nrows();
    if n < 2 {
        return (remove_mean(x), vec![0.0; x.ncols()]);
    }
    let kbar = (n - 1) as f64 / 2.0;
    let skk = (n as f64) * ((n as f64).powi(2) - 1.0) / 12.0;
    let mut starts = Vec::with_capacity(x.ncols());
    let mut slopes = Vec::with_capacity(x.ncols());
    for j in 0..x.ncols() {
        let col = x.col_as_slice_mut(j);
        let mean = col.iter().sum::<f64>() / n as f64;
        let sxk: f64 = col.iter().enumerate().map(|(k, v)| (k as f64 - kbar) * (v - mean)).sum();
        let slope = sxk / skk;
        col.iter_mut().enumerate().for_each(|(k, v)| *v -= mean + slope * (k as f64 - kbar));
        starts.push(mean - slope * kbar);
        slopes.push(slope);
    }
    (starts, slopes)
}
