//! Removing the mean or a least-squares line from each channel of an experiment.

use super::{Detrend, Experiment};
use faer::Mat;

/// Removes from every input and output column of `exp` its mean ([`Detrend::Mean`]) or its
/// least-squares straight line in the sample index ([`Detrend::Linear`]); [`Detrend::None`] leaves
/// the data as they are. An experiment of one sample has no slope: a line then removes the mean.
pub fn detrend(exp: &mut Experiment, how: Detrend) {
    match how {
        Detrend::None => {}
        Detrend::Mean => {
            remove_mean(&mut exp.u);
            remove_mean(&mut exp.y);
        }
        Detrend::Linear => {
            remove_line(&mut exp.u);
            remove_line(&mut exp.y);
        }
    }
}

fn remove_mean(x: &mut Mat<f64>) {
    let n = x.nrows();
    if n == 0 {
        return;
    }
    for j in 0..x.ncols() {
        let col = x.col_as_slice_mut(j);
        let mean = col.iter().sum::<f64>() / n as f64;
        col.iter_mut().for_each(|v| *v -= mean);
    }
}

/// `x[k] − x̄ − b (k − k̄)` with `b = Σ(k − k̄)(x[k] − x̄)/Σ(k − k̄)²`.
fn remove_line(x: &mut Mat<f64>) {
    let n = x.nrows();
    if n < 2 {
        remove_mean(x);
        return;
    }
    let kbar = (n - 1) as f64 / 2.0;
    // Σ(k − k̄)² = n(n² − 1)/12.
    let skk = (n as f64) * ((n as f64).powi(2) - 1.0) / 12.0;
    for j in 0..x.ncols() {
        let col = x.col_as_slice_mut(j);
        let mean = col.iter().sum::<f64>() / n as f64;
        let sxk: f64 = col.iter().enumerate().map(|(k, v)| (k as f64 - kbar) * (v - mean)).sum();
        let slope = sxk / skk;
        col.iter_mut().enumerate().for_each(|(k, v)| *v -= mean + slope * (k as f64 - kbar));
    }
}
