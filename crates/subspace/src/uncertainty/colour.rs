//! Coloured residuals: the sandwich covariance with an autoregressive model of the residual noise.
//!
//! # Why
//!
//! The expression of the [module documentation](super) assumes the output noise `v` white. It is
//! not when an output-error model describes a system with process noise, nor when a linear model
//! describes a nonlinear plant: the best linear approximation leaves a residual that is
//! uncorrelated with the input but concentrated where the plant is most nonlinear — for the fly,
//! at the wing's resonance, exactly where the wing mode's sensitivities are. The white expression
//! spreads the residual's variance evenly over all frequencies and so understates the spread there.
//!
//! # The sandwich
//!
//! The first-order error `θ̂ − θ₀ ≈ (JᵀJ)⁻¹ Jᵀ v` holds whatever `v` is; its covariance is (Ljung,
//! *System Identification*, 2nd ed., §9.3)
//!
//! ```text
//! Cov(θ̂) ≈ (JᵀJ)⁻¹ (Σ_r J_rᵀ Σ_r J_r) (JᵀJ)⁻¹,      Σ_r = E[v_r v_rᵀ], Toeplitz in time,
//! ```
//!
//! the noise of different outputs taken independent, as in the white case. Each `Σ_r` is modelled
//! by an autoregression fitted to output `r`'s residuals,
//!
//! ```text
//! v[k] + a₁ v[k−1] + … + a_q v[k−q] = e[k],   e white of variance λ_e:
//! v = H e,  H = 1/A(q),  Σ = λ_e H Hᵀ,  JᵀΣJ = λ_e (HᵀJ)ᵀ(HᵀJ).
//! ```
//!
//! `H` is lower-triangular Toeplitz. `H Hᵀ` and `Hᵀ H` are the same Toeplitz matrix (the noise's
//! stationary autocovariance) except within the filter's memory of the record's two ends, so
//! `JᵀΣJ ≈ λ_e (HJ)ᵀ(HJ)`: each column of `J` filtered forward in time by `1/A(q)`, row by row as
//! the sensitivities are produced, and never stored. The middle factor is accumulated as a Gram
//! matrix `Σ_r λ_e,r Z_rᵀ Z_r`, `Z_r = H_r J_r`; the outer ones are the white case's
//! pseudo-inverse, so the gauge directions are projected out as before.
//!
//! # The order of the autoregression
//!
//! The residuals' autocovariance `c(τ) = Σ_k r[k] r[k+τ] / N` (biased, pooled over experiments,
//! which makes the Toeplitz matrix positive definite and `1/A(q)` stable) is solved by
//! Levinson–Durbin for every order `q ≤` [`MAX_AR_ORDER`], and the order minimising the Bayesian
//! information criterion `N ln σ̂²_q + q ln N` is kept (`σ̂²_q` the order-`q` prediction error
//! variance). White residuals give `q = 0`, and the covariance is then the white expression
//! exactly.

use super::UncertaintyError;
use crate::data::Experiment;
use lti::StateSpace;

/// The largest order of the residuals' autoregression.
pub const MAX_AR_ORDER: usize = 64;

/// Multiply-adds the coloured sandwich adds to a covariance of `params` parameters on `samples`
/// samples of `p` outputs: the residuals' simulation is small beside the rows filtered by an
/// autoregression of at most [`MAX_AR_ORDER`] and their Gram matrix.
pub fn coloured_cost(params: f64, p: f64, samples: f64) -> f64 {
    samples * p * params * (MAX_AR_ORDER as f64 + params)
}

/// The noise model of one output's residuals: `v[k] + Σ a_i v[k−i] = e[k]`, `e` of variance
/// `innovation_variance` (scaled units, like the residuals).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ResidualNoise {
    /// `a₁ … a_q` (empty: white).
    pub ar: Vec<f64>,
    /// The variance of `e`.
    pub innovation_variance: f64,
    /// The variance of `v` itself.
    pub variance: f64,
}

impl ResidualNoise {
    /// Whether the residuals are modelled as white.
    pub fn is_white(&self) -> bool {
        self.ar.is_empty()
    }
}

/// The residual noise model of each output of `sys` on `experiments` (initial states `x0`, each
/// output's residual divided by `scale[r]`), the order chosen by BIC up to `max_order`.
pub(crate) fn residual_noise(
    sys: &StateSpace,
    experiments: &[Experiment],
    x0: &[Vec<f64>],
    scale: &[f64],
    max_order: usize,
) -> Result<Vec<ResidualNoise>, UncertaintyError> {
    let p = sys.n_outputs();
    let samples: usize = experiments.iter().map(Experiment::n_samples).sum();
    let max_order = max_order.min(samples / 20);
    let mut autocov = vec![vec![0.0; max_order + 1]; p];
    for (exp, x) in experiments.iter().zip(x0) {
        let yhat =
            sys.simulate(exp.u.as_ref(), Some(x)).map_err(|e| UncertaintyError::Numerical(e.to_string()))?;
        for (r, c) in autocov.iter_mut().enumerate() {
            let residual: Vec<f64> =
                (0..exp.n_samples()).map(|k| (exp.y[(k, r)] - yhat[(k, r)]) / scale[r]).collect();
            for (lag, ck) in c.iter_mut().enumerate() {
                *ck += residual
                    .iter()
                    .zip(&residual[lag.min(residual.len())..])
                    .map(|(a, b)| a * b)
                    .sum::<f64>();
            }
        }
    }
    autocov
        .into_iter()
        .map(|mut c| {
            c.iter_mut().for_each(|x| *x /= samples as f64);
            if !c.iter().all(|x| x.is_finite()) {
                return Err(UncertaintyError::Numerical(
                    "the model's simulation overflows on these data".into(),
                ));
            }
            Ok(autoregression_by_bic(&c, samples))
        })
        .collect()
}

/// The autoregression of the autocovariance `c[0..=K]` (Levinson–Durbin) whose order minimises
/// `N ln σ̂²_q + q ln N`.
pub(crate) fn autoregression_by_bic(c: &[f64], samples: usize) -> ResidualNoise {
    let variance = c[0];
    let white = ResidualNoise { ar: Vec::new(), innovation_variance: variance, variance };
    if variance <= 0.0 || c.len() < 2 {
        return white;
    }
    let n = samples as f64;
    let mut best = (n * variance.ln(), white);
    let mut a: Vec<f64> = Vec::new();
    let mut error = variance;
    for q in 1..c.len() {
        // Reflection coefficient of order q.
        let acc = c[q] + a.iter().enumerate().map(|(i, ai)| ai * c[q - 1 - i]).sum::<f64>();
        let k = -acc / error;
        if !k.is_finite() || k.abs() >= 1.0 {
            break;
        }
        let previous = a.clone();
        a.push(k);
        for i in 0..q - 1 {
            a[i] = previous[i] + k * previous[q - 2 - i];
        }
        error *= 1.0 - k * k;
        if error <= 0.0 {
            break;
        }
        let bic = n * error.ln() + q as f64 * n.ln();
        if bic < best.0 {
            best = (bic, ResidualNoise { ar: a.clone(), innovation_variance: error, variance });
        }
    }
    best.1
}

/// Filters rows forward in time by `1/A(q)`: `z[k] = j[k] − Σ_i a_i z[k−i]`, one row of
/// `width` values at a time (the history restarts with each experiment).
pub(crate) struct RowFilter {
    ar: Vec<f64>,
    width: usize,
    history: Vec<f64>,
    rows_seen: usize,
}

impl RowFilter {
    pub(crate) fn new(ar: &[f64], width: usize) -> RowFilter {
        RowFilter { ar: ar.to_vec(), width, history: vec![0.0; ar.len() * width], rows_seen: 0 }
    }

    /// Forgets the past (a new experiment starts).
    pub(crate) fn restart(&mut self) {
        self.history.iter_mut().for_each(|x| *x = 0.0);
        self.rows_seen = 0;
    }

    /// The filtered row of `row`, written to `out`.
    pub(crate) fn push(&mut self, row: &[f64], out: &mut [f64]) {
        let q = self.ar.len();
        out.copy_from_slice(row);
        if q == 0 {
            return;
        }
        for (i, ai) in self.ar.iter().enumerate() {
            // z[k−1−i] sits in slot (rows_seen − 1 − i) mod q.
            let slot = (self.rows_seen + q - 1 - i) % q;
            let past = &self.history[slot * self.width..(slot + 1) * self.width];
            for (o, z) in out.iter_mut().zip(past) {
                *o -= ai * z;
            }
        }
        let slot = self.rows_seen % q;
        self.history[slot * self.width..(slot + 1) * self.width].copy_from_slice(out);
        self.rows_seen += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The autocovariance of an AR(2) process, exactly (Yule–Walker backwards).
    fn ar2_autocov(a1: f64, a2: f64, lags: usize) -> Vec<f64> {
        // c1 = −a1 c0 / (1 + a2); c0 from the variance equation with unit innovations.
        let rho1 = -a1 / (1.0 + a2);
        let rho2 = -a1 * rho1 - a2;
        let c0 = 1.0 / (1.0 + a1 * rho1 + a2 * rho2);
        let mut c = vec![c0, c0 * rho1];
        while c.len() <= lags {
            let k = c.len();
            c.push(-a1 * c[k - 1] - a2 * c[k - 2]);
        }
        c
    }

    #[test]
    fn levinson_recovers_an_ar2_model_and_its_innovation_variance() {
        let c = ar2_autocov(-1.6, 0.8, 10);
        let fit = autoregression_by_bic(&c, 100_000);
        assert_eq!(fit.ar.len(), 2, "{fit:?}");
        assert!((fit.ar[0] + 1.6).abs() < 1e-12 && (fit.ar[1] - 0.8).abs() < 1e-12, "{fit:?}");
        assert!((fit.innovation_variance - 1.0).abs() < 1e-12);
    }

    #[test]
    fn white_residuals_get_no_autoregression() {
        let c = [2.0, 0.0, 0.0, 0.0, 0.0];
        let fit = autoregression_by_bic(&c, 1000);
        assert!(fit.is_white());
        assert_eq!(fit.innovation_variance, 2.0);
    }

    #[test]
    fn the_row_filter_inverts_the_autoregression() {
        // e filtered by 1/A gives v; A(q) v must give e back.
        let ar = [-1.2, 0.5];
        let e: Vec<f64> = (0..50).map(|k| ((k * 7919) % 13) as f64 - 6.0).collect();
        let mut filter = RowFilter::new(&ar, 1);
        let mut v = vec![0.0; e.len()];
        for k in 0..e.len() {
            filter.push(&e[k..k + 1], &mut v[k..k + 1]);
        }
        for k in 2..e.len() {
            let back = v[k] + ar[0] * v[k - 1] + ar[1] * v[k - 2];
            assert!((back - e[k]).abs() < 1e-12);
        }
    }
}
