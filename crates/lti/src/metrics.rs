//! Fit metrics between a measured signal `y` and a model's `ŷ`, per output channel.
//!
//! - fit % (the "NRMSE fit" of MATLAB's `compare`): `100·(1 − ‖y − ŷ‖ / ‖y − ȳ‖)`, 100 for a perfect
//!   model, 0 for one no better than the mean, negative for worse;
//! - NRMSE: `‖y − ŷ‖ / ‖y − ȳ‖`, so fit % = 100·(1 − NRMSE);
//! - VAF (variance accounted for): `100·(1 − var(y − ŷ)/var(y))`.

use crate::error::{Error, Result};

fn check(y: &[f64], yhat: &[f64]) -> Result<()> {
    if y.len() != yhat.len() {
        return Err(Error::Dimension(format!(
            "measured signal has {} samples, model output has {}",
            y.len(),
            yhat.len()
        )));
    }
    if y.is_empty() {
        return Err(Error::InvalidArgument("a fit needs at least one sample".into()));
    }
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// `‖y − ŷ‖ / ‖y − ȳ‖`. Infinite when `y` is constant and `ŷ` differs from it.
pub fn nrmse(y: &[f64], yhat: &[f64]) -> Result<f64> {
    check(y, yhat)?;
    let ybar = mean(y);
    let err: f64 = y.iter().zip(yhat).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let spread: f64 = y.iter().map(|a| (a - ybar).powi(2)).sum::<f64>().sqrt();
    Ok(if spread == 0.0 { if err == 0.0 { 0.0 } else { f64::INFINITY } } else { err / spread })
}

/// Fit in percent, `100·(1 − ‖y − ŷ‖ / ‖y − ȳ‖)`.
pub fn fit_percent(y: &[f64], yhat: &[f64]) -> Result<f64> {
    Ok(100.0 * (1.0 - nrmse(y, yhat)?))
}

/// Variance accounted for, in percent: `100·(1 − var(y − ŷ)/var(y))`.
pub fn vaf_percent(y: &[f64], yhat: &[f64]) -> Result<f64> {
    check(y, yhat)?;
    let e: Vec<f64> = y.iter().zip(yhat).map(|(a, b)| a - b).collect();
    let var = |v: &[f64]| {
        let m = mean(v);
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let vy = var(y);
    Ok(if vy == 0.0 {
        if var(&e) == 0.0 { 100.0 } else { f64::NEG_INFINITY }
    } else {
        100.0 * (1.0 - var(&e) / vy)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_mean_and_scaled_models() {
        let y = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(fit_percent(&y, &y).unwrap(), 100.0);
        assert!((fit_percent(&y, &[2.5; 4]).unwrap()).abs() < 1e-12);
        // ŷ = 0: ‖y‖/‖y − ȳ‖ = √30/√5.
        let f = fit_percent(&y, &[0.0; 4]).unwrap();
        assert!((f - 100.0 * (1.0 - (30.0f64 / 5.0).sqrt())).abs() < 1e-12);
        // an offset error leaves the variance of the error zero: VAF 100 %, fit below 100 %.
        let shifted: Vec<f64> = y.iter().map(|v| v + 1.0).collect();
        assert_eq!(vaf_percent(&y, &shifted).unwrap(), 100.0);
        assert!(fit_percent(&y, &shifted).unwrap() < 100.0);
    }

    #[test]
    fn mismatched_lengths_are_an_error() {
        assert!(nrmse(&[1.0], &[1.0, 2.0]).is_err());
        assert!(nrmse(&[], &[]).is_err());
    }
}
