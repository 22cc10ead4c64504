//! Residual tests: whiteness of the residuals and their independence of the inputs.
//!
//! For residuals `e[k]` of a correct model (the one-step prediction errors, the innovations) the
//! normalised sample autocorrelation
//!
//! ```text
//! r_e(τ) = Σ_k ẽ[k] ẽ[k−τ] / Σ_k ẽ[k]²,            τ = 1 … L,   ẽ = e − ē
//! ```
//!
//! is asymptotically normal with mean 0 and variance `1/N`, and so is the input–residual
//! cross-correlation
//!
//! ```text
//! r_ue(τ) = Σ_k ẽ[k] ũ[k−τ] / √(Σ ẽ² · Σ ũ²),      τ = −L … L
//! ```
//!
//! (positive `τ`: past inputs against the present residual, what a missed input dynamics shows;
//! negative `τ`: future inputs, feedback). A lag is outside the 99 % confidence band when
//! `|r| > 2.576/√N`. Even for white residuals about 1 % of the lags fall outside, so a test
//! passes when the count outside is no more than the 99th percentile of the binomial
//! distribution `Bin(lags, 0.01)`: with `L = 25`, 2 of the 25 autocorrelation lags and 3 of the 51
//! cross-correlation lags. (The lags are treated as independent, which they are asymptotically.)

use serde::Serialize;

/// The 99 % two-sided quantile of the standard normal distribution.
pub const Z_99: f64 = 2.576;

/// The largest lag tested.
pub const MAX_LAG: usize = 25;

/// Residuals (or inputs) whose sum of squares is below this fraction of the output's spread are
/// zero to rounding: the test is then not meaningful and counts as passed.
const NEGLIGIBLE: f64 = 1e-20;

/// One correlation test: the correlation at each lag, the band, and the verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrelationTest {
    /// The lags `τ` (in samples).
    pub lags: Vec<i64>,
    /// The normalised correlation at each lag.
    pub values: Vec<f64>,
    /// The half-width of the 99 % confidence band, `2.576/√N`.
    pub band: f64,
    /// Lags with `|r| > band`.
    pub outside: usize,
    /// The most lags outside the band for which the test still passes.
    pub allowed_outside: usize,
    /// `outside ≤ allowed_outside` (or the signal is negligible).
    pub passes: bool,
    /// The residual (or the input) is zero to rounding: the correlation is undefined and the test
    /// passes trivially. A model validated on its own noise-free data is in this case.
    pub negligible_signal: bool,
}

/// The 99th percentile of `Bin(lags, 0.01)`: the smallest `c` with `P(X > c) ≤ 0.01`.
pub fn allowed_outside(lags: usize) -> usize {
    let p: f64 = 0.01;
    let mut pmf = (1.0 - p).powi(lags as i32); // P(X = 0)
    let mut cdf = pmf;
    let mut c = 0;
    while 1.0 - cdf > 0.01 && c < lags {
        pmf *= (lags - c) as f64 / (c + 1) as f64 * p / (1.0 - p);
        c += 1;
        cdf += pmf;
    }
    c
}

fn centred(x: &[f64]) -> Vec<f64> {
    let mean = if x.is_empty() { 0.0 } else { x.iter().sum::<f64>() / x.len() as f64 };
    x.iter().map(|v| v - mean).collect()
}

/// `Σ_k a[k] b[k−τ]` over the samples where both exist (`τ` may be negative).
fn lagged_product(a: &[f64], b: &[f64], tau: i64) -> f64 {
    let n = a.len() as i64;
    let (lo, hi) = (tau.max(0), (n + tau.min(0)).min(n));
    (lo..hi).map(|k| a[k as usize] * b[(k - tau) as usize]).sum()
}

fn finish(lags: Vec<i64>, values: Vec<f64>, n: usize, negligible: bool) -> CorrelationTest {
    let band = Z_99 / (n as f64).sqrt();
    let outside = if negligible { 0 } else { values.iter().filter(|v| v.abs() > band).count() };
    let allowed = allowed_outside(lags.len());
    CorrelationTest {
        lags,
        values,
        band,
        outside,
        allowed_outside: allowed,
        passes: negligible || outside <= allowed,
        negligible_signal: negligible,
    }
}

/// The autocorrelation test of residuals `e` for lags `1 … min(max_lag, N−1)`; `scale2` is the
/// sum of squares against which `e` counts as negligible (the output's spread).
pub fn autocorrelation_test(e: &[f64], max_lag: usize, scale2: f64) -> CorrelationTest {
    let n = e.len();
    let l = max_lag.min(n.saturating_sub(1));
    let ec = centred(e);
    let r0: f64 = ec.iter().map(|v| v * v).sum();
    let negligible = r0 <= NEGLIGIBLE * scale2 || r0 == 0.0;
    let lags: Vec<i64> = (1..=l as i64).collect();
    let values =
        lags.iter().map(|&t| if negligible { 0.0 } else { lagged_product(&ec, &ec, t) / r0 }).collect();
    finish(lags, values, n, negligible)
}

/// The input–residual cross-correlation test for lags `−L … L`, `L = min(max_lag, N−1)`.
pub fn cross_correlation_test(u: &[f64], e: &[f64], max_lag: usize, scale2: f64) -> CorrelationTest {
    let n = e.len();
    let l = max_lag.min(n.saturating_sub(1)) as i64;
    let (uc, ec) = (centred(u), centred(e));
    let ee: f64 = ec.iter().map(|v| v * v).sum();
    let uu: f64 = uc.iter().map(|v| v * v).sum();
    let negligible = ee <= NEGLIGIBLE * scale2 || ee == 0.0 || uu == 0.0;
    let lags: Vec<i64> = (-l..=l).collect();
    let norm = (ee * uu).sqrt();
    let values =
        lags.iter().map(|&t| if negligible { 0.0 } else { lagged_product(&ec, &uc, t) / norm }).collect();
    finish(lags, values, n, negligible)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binomial_allowance() {
        // Against a direct sum of the binomial tail.
        for lags in [1usize, 2, 10, 25, 51, 100, 500] {
            let c = allowed_outside(lags);
            let tail = |c: usize| -> f64 {
                let mut s = 0.0;
                for x in (c + 1)..=lags {
                    let logc: f64 = (0..x).map(|i| ((lags - i) as f64 / (i + 1) as f64).ln()).sum();
                    s += (logc + x as f64 * 0.01f64.ln() + (lags - x) as f64 * 0.99f64.ln()).exp();
                }
                s
            };
            assert!(tail(c) <= 0.01 + 1e-12, "{lags}: {c}");
            if c > 0 {
                assert!(tail(c - 1) > 0.01, "{lags}: {c}");
            }
        }
        assert_eq!(allowed_outside(25), 2);
        assert_eq!(allowed_outside(51), 3);
    }

    #[test]
    fn lagged_products_by_hand() {
        let a = [1.0, 2.0, 3.0];
        let b = [4.0, 5.0, 6.0];
        assert_eq!(lagged_product(&a, &b, 0), 32.0);
        assert_eq!(lagged_product(&a, &b, 1), 2.0 * 4.0 + 3.0 * 5.0);
        assert_eq!(lagged_product(&a, &b, -1), 5.0 + 2.0 * 6.0);
        assert_eq!(lagged_product(&a, &b, 3), 0.0);
    }

    #[test]
    fn a_sine_is_not_white() {
        let e: Vec<f64> = (0..1000).map(|k| (0.05 * k as f64).sin()).collect();
        let t = autocorrelation_test(&e, MAX_LAG, 1.0);
        assert!(!t.passes && t.outside == 25);
        assert!((t.values[0] - (0.05f64).cos()).abs() < 0.01);
    }
}
