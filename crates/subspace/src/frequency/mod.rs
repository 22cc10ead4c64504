//! Frequency response functions (FRFs) from time data, and their file.
//!
//! An FRF is the nonparametric estimate `Ĝ(f_k)` of a system's transfer matrix on a grid of
//! frequencies, each line with its uncertainty. It is what a lab's analyser exports, and what
//! frequency-domain identification ([`mckelvey`]) fits a state-space model to.
//!
//! # Welch's H1 estimate ([`welch()`]): any persistently exciting input
//!
//! Each record (inputs `u`, `m` channels; outputs `y`, `p` channels; the record's mean removed) is
//! cut into `K` segments of `L` samples that overlap by a fraction `r`; each segment is multiplied
//! by a window `w` and transformed, `U_s(q) = Σ_k w_k u_s[k] e^{−2πi qk/L}` at the lines
//! `f_q = q/(L·dt)`, `q = 1 … L/2`. Summed over the segments of all experiments,
//!
//! ```text
//! S_uu(q) = Σ_s U_s U_sᴴ   (m × m),   S_yu(q) = Σ_s Y_s U_sᴴ   (p × m),   S_yy,i(q) = Σ_s |Y_s,i|²,
//! ```
//!
//! and `Y_s = G U_s + V_s` (noise `V` uncorrelated with `u`) makes the least-squares solution over
//! the segments, the *H1 estimate*, `Ĝ = S_yu S_uu⁻¹`. It is unbiased for noise on the output
//! (not on the input), apart from leakage: the window's spectral width (`≈ 2/(L dt)` for Hann)
//! smears a resonance narrower than that, which a longer segment cures.
//!
//! The residual power of output `i`, `S_vv,i = S_yy,i − (S_yu S_uu⁻¹ S_yuᴴ)_ii`, holds `K − m`
//! degrees of freedom of the noise, so `σ̂²_i = S_vv,i / (K − m)` estimates the noise power per
//! segment, and the variance of the estimate (the least-squares covariance) is
//!
//! ```text
//! var Ĝ_ij = E|Ĝ_ij − G_ij|² = σ̂²_i (S_uu⁻¹)_jj.
//! ```
//!
//! The (multiple) coherence `γ²_i = 1 − S_vv,i / S_yy,i` is the fraction of output `i`'s power
//! that the inputs explain linearly: 1 without noise, towards 0 where noise dominates. For one
//! input it is the ordinary coherence `|S_yu|² / (S_uu S_yy)`, and `var Ĝ = |Ĝ|² (1 − γ²) /
//! ((K − 1) γ²)` (Bendat & Piersol). Overlapping segments share noise samples, so with overlap the
//! variance is slightly optimistic (about 5 % for Hann at one half).
//!
//! # Periodic excitation ([`periodic()`]): no leakage, and noise separated from nonlinearity
//!
//! When the input is periodic with period `M` samples (a multisine) and the record holds `P` whole
//! periods after the transient, the DFT of each period `U^{[p]}(q)`, `Y^{[p]}(q)` at the lines
//! `q/(M dt)` has no leakage at all: the system's steady-state response to a periodic input is
//! periodic, so `Y^{[p]} = G U^{[p]} + V^{[p]}` holds exactly at every line. Averaging over the
//! periods, `Ȳ = (1/P) Σ_p Y^{[p]}`, and the sample variance over the periods
//! `σ̂²_Y,i(q) = Σ_p |Y_i^{[p]} − Ȳ_i|² / (P − 1)` measures the noise alone (a nonlinearity's
//! response to a periodic input is periodic too, and does not vary from period to period). With
//! `E` experiments (for `m` inputs, at least `m` with independent excitation),
//!
//! ```text
//! Ĝ = (Σ_e Ȳ_e Ū_eᴴ) S⁻¹,  S = Σ_e Ū_e Ū_eᴴ,   cov(Ĝ_i·) = S⁻¹ (Σ_e (σ̂²_Y,e,i / P_e) Ū_e Ū_eᴴ) S⁻¹,
//! ```
//!
//! which for one input and one experiment is `Ĝ = Ȳ/Ū` with `var Ĝ = σ̂²_Y / (P |Ū|²)`. Lines where
//! no input has power (below [`UNEXCITED_RELATIVE_POWER`] of its strongest line) are not estimated.
//!
//! # The best linear approximation and the nonlinear distortion
//!
//! For a nonlinear system excited by a multisine, `Ĝ` is the *best linear approximation* (BLA,
//! Pintelon & Schoukens, *System Identification: A Frequency Domain Approach*, ch. 3): the linear
//! system closest in mean square, plus a *stochastic nonlinear distortion* `Y_s(q)` that acts like
//! noise over realisations of the multisine but is the same in every period. A multisine that
//! leaves some lines unexcited inside its band (an odd multisine, or a random choice of lines)
//! shows that distortion directly: at an unexcited line a linear system's output is noise only,
//! so `|Ȳ_i(q)|² − σ̂²_Y,i(q)/P` there is the power of the nonlinear distortion, and its level
//! relative to the output at the excited lines is the nonlinear distortion level
//! ([`Distortion`]); the same comparison with `σ̂²_Y,i/P` is the noise level.

pub mod file;
pub mod mckelvey;
pub mod periodic;
pub mod refine;
pub mod welch;

pub use file::{read_frf, read_frf_str, write_frf};
pub use periodic::{Distortion, PeriodicEstimate, PeriodicOptions, periodic};
pub use welch::{WelchEstimate, WelchOptions, Window, welch};

use faer::c64;
use thiserror::Error;

/// A line whose input power is below this fraction of the input's strongest line is unexcited.
pub const UNEXCITED_RELATIVE_POWER: f64 = 1e-6;

/// Everything that can be wrong with an FRF estimate, an FRF file or a fit to an FRF.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FrequencyError {
    /// An option outside its range (names the option and what it must be).
    #[error("{0}")]
    Option(String),
    /// Data that cannot give an FRF (too short, no input, inputs not exciting).
    #[error("{0}")]
    Data(String),
    /// An FRF file that cannot be read: names the file, row and column.
    #[error("{0}")]
    File(String),
    /// A numerical failure (a singular system, an SVD that did not converge).
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// A frequency response estimate: `Ĝ(f_k)` for `p` outputs and `m` inputs, optionally with the
/// variance `E|Ĝ − G|²` and the coherence of each line.
#[derive(Clone, Debug, PartialEq)]
pub struct Frf {
    /// The frequencies in Hz, increasing.
    pub freqs_hz: Vec<f64>,
    /// The output names (`p`).
    pub output_names: Vec<String>,
    /// The input names (`m`).
    pub input_names: Vec<String>,
    /// `Ĝ(f_k)[out, inp]` at `(k·p + out)·m + inp`.
    values: Vec<c64>,
    /// The variance of each value, same layout.
    variance: Option<Vec<f64>>,
    /// The coherence of each value, same layout (the multiple coherence of the output).
    coherence: Option<Vec<f64>>,
}

impl Frf {
    /// An FRF from its values (`(k·p + out)·m + inp` layout). Fails when the sizes do not fit, the
    /// frequencies are not finite, non-negative and increasing, or a value is not finite.
    pub fn new(
        freqs_hz: Vec<f64>,
        output_names: Vec<String>,
        input_names: Vec<String>,
        values: Vec<c64>,
    ) -> Result<Frf, FrequencyError> {
        let (p, m) = (output_names.len(), input_names.len());
        if p == 0 || m == 0 {
            return Err(FrequencyError::Data("an FRF needs at least one output and one input".into()));
        }
        if values.len() != freqs_hz.len() * p * m {
            return Err(FrequencyError::Data(format!(
                "{} values for {} frequencies of a {p} x {m} FRF (expected {})",
                values.len(),
                freqs_hz.len(),
                freqs_hz.len() * p * m
            )));
        }
        for (k, f) in freqs_hz.iter().enumerate() {
            if !(f.is_finite() && *f >= 0.0) {
                return Err(FrequencyError::Data(format!(
                    "frequency {k} is {f} Hz; expected a finite f >= 0"
                )));
            }
            if k > 0 && *f <= freqs_hz[k - 1] {
                return Err(FrequencyError::Data(format!(
                    "frequency {k} ({f} Hz) does not increase from {} Hz",
                    freqs_hz[k - 1]
                )));
            }
        }
        if let Some(i) = values.iter().position(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(FrequencyError::Data(format!("value {i} of the FRF is not finite")));
        }
        Ok(Frf { freqs_hz, output_names, input_names, values, variance: None, coherence: None })
    }

    /// The same FRF with a variance per value (same layout; finite and `>= 0`).
    pub fn with_variance(mut self, variance: Vec<f64>) -> Result<Frf, FrequencyError> {
        if variance.len() != self.values.len() || variance.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(FrequencyError::Data(format!(
                "the variance needs {} finite values >= 0, one per line and channel",
                self.values.len()
            )));
        }
        self.variance = Some(variance);
        Ok(self)
    }

    /// The same FRF with a coherence per value (same layout; in `[0, 1]`).
    pub fn with_coherence(mut self, coherence: Vec<f64>) -> Result<Frf, FrequencyError> {
        if coherence.len() != self.values.len() || coherence.iter().any(|v| !(0.0..=1.0).contains(v)) {
            return Err(FrequencyError::Data(format!(
                "the coherence needs {} values in [0, 1], one per line and channel",
                self.values.len()
            )));
        }
        self.coherence = Some(coherence);
        Ok(self)
    }

    /// The number of outputs `p`.
    pub fn n_outputs(&self) -> usize {
        self.output_names.len()
    }
    /// The number of inputs `m`.
    pub fn n_inputs(&self) -> usize {
        self.input_names.len()
    }
    /// The number of lines.
    pub fn len(&self) -> usize {
        self.freqs_hz.len()
    }
    /// Whether there are no lines.
    pub fn is_empty(&self) -> bool {
        self.freqs_hz.is_empty()
    }
    fn index(&self, k: usize, out: usize, inp: usize) -> usize {
        assert!(out < self.n_outputs() && inp < self.n_inputs(), "channel ({out}, {inp}) out of range");
        (k * self.n_outputs() + out) * self.n_inputs() + inp
    }
    /// `Ĝ(f_k)` from input `inp` to output `out`; panics out of range, like slice indexing.
    pub fn value(&self, k: usize, out: usize, inp: usize) -> c64 {
        self.values[self.index(k, out, inp)]
    }
    /// The variance of `Ĝ(f_k)[out, inp]`, when known.
    pub fn variance(&self, k: usize, out: usize, inp: usize) -> Option<f64> {
        self.variance.as_ref().map(|v| v[self.index(k, out, inp)])
    }
    /// The coherence at `f_k` for the channel, when known.
    pub fn coherence(&self, k: usize, out: usize, inp: usize) -> Option<f64> {
        self.coherence.as_ref().map(|v| v[self.index(k, out, inp)])
    }
    /// Whether a variance is known.
    pub fn has_variance(&self) -> bool {
        self.variance.is_some()
    }
    /// Whether a coherence is known.
    pub fn has_coherence(&self) -> bool {
        self.coherence.is_some()
    }
    /// All values in the `(k·p + out)·m + inp` layout.
    pub fn values(&self) -> &[c64] {
        &self.values
    }
    /// The complex response of one channel along the grid.
    pub fn channel(&self, out: usize, inp: usize) -> Vec<c64> {
        (0..self.len()).map(|k| self.value(k, out, inp)).collect()
    }

    /// The lines with `fmin <= f <= fmax` (either bound optional).
    pub fn band(&self, fmin: Option<f64>, fmax: Option<f64>) -> Frf {
        let keep: Vec<usize> = (0..self.len())
            .filter(|&k| {
                fmin.is_none_or(|lo| self.freqs_hz[k] >= lo) && fmax.is_none_or(|hi| self.freqs_hz[k] <= hi)
            })
            .collect();
        let pm = self.n_outputs() * self.n_inputs();
        let pick = |v: &[f64]| keep.iter().flat_map(|&k| v[k * pm..(k + 1) * pm].iter().copied()).collect();
        Frf {
            freqs_hz: keep.iter().map(|&k| self.freqs_hz[k]).collect(),
            output_names: self.output_names.clone(),
            input_names: self.input_names.clone(),
            values: keep.iter().flat_map(|&k| self.values[k * pm..(k + 1) * pm].iter().copied()).collect(),
            variance: self.variance.as_deref().map(pick),
            coherence: self.coherence.as_deref().map(pick),
        }
    }
}

/// Adds one line's `u uᴴ` to `s` (`m × m`) and `y uᴴ` to `b` (`p × m`), row-major, for the
/// input spectra `u` (`m`) and output spectra `y` (`p`) of that line: the sums from which the H1
/// estimate `Ĝ = B S⁻¹` of the line is formed ([`welch`] sums over segments, [`periodic`] over
/// experiments).
pub(crate) fn add_cross_spectra(s: &mut [c64], b: &mut [c64], u: &[c64], y: &[c64]) {
    let m = u.len();
    for (i, ui) in u.iter().enumerate() {
        for (j, uj) in u.iter().enumerate() {
            s[i * m + j] += ui * uj.conj();
        }
    }
    for (i, yi) in y.iter().enumerate() {
        for (j, uj) in u.iter().enumerate() {
            b[i * m + j] += yi * uj.conj();
        }
    }
}

/// Solves `X S = B` for `X` (`rows × n`) with `S` an `n × n` complex matrix (row-major), by
/// Gaussian elimination with partial pivoting on `Sᵀ`; `None` when `S` is singular to working
/// precision (a pivot below `1e-13` of the largest entry).
pub(crate) fn solve_right(s: &[c64], n: usize, b: &[c64], rows: usize) -> Option<Vec<c64>> {
    // X S = B  ⇔  Sᵀ Xᵀ = Bᵀ: eliminate on the transpose, columns of Xᵀ are the rows of X.
    let mut a: Vec<c64> = (0..n * n).map(|ij| s[(ij % n) * n + ij / n]).collect();
    let mut x: Vec<c64> = (0..n * rows).map(|ij| b[(ij % rows) * n + ij / rows]).collect();
    let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.norm()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i * n + col].norm().total_cmp(&a[j * n + col].norm()))?;
        if a[pivot * n + col].norm() <= 1e-13 * scale {
            return None;
        }
        if pivot != col {
            for j in 0..n {
                a.swap(pivot * n + j, col * n + j);
            }
            for j in 0..rows {
                x.swap(pivot * rows + j, col * rows + j);
            }
        }
        let inv = c64::new(1.0, 0.0) / a[col * n + col];
        for i in col + 1..n {
            let f = a[i * n + col] * inv;
            if f != c64::new(0.0, 0.0) {
                for j in col..n {
                    let v = a[col * n + j];
                    a[i * n + j] -= f * v;
                }
                for j in 0..rows {
                    let v = x[col * rows + j];
                    x[i * rows + j] -= f * v;
                }
            }
        }
    }
    for col in (0..n).rev() {
        let inv = c64::new(1.0, 0.0) / a[col * n + col];
        for j in 0..rows {
            let mut v = x[col * rows + j];
            for k in col + 1..n {
                v -= a[col * n + k] * x[k * rows + j];
            }
            x[col * rows + j] = v * inv;
        }
    }
    // Back from Xᵀ (n × rows) to X (rows × n).
    Some((0..rows * n).map(|ij| x[(ij % n) * rows + ij / n]).collect())
}

/// The inverse of the `n × n` complex matrix `s` (row-major), `None` when singular.
pub(crate) fn inverse(s: &[c64], n: usize) -> Option<Vec<c64>> {
    let identity: Vec<c64> =
        (0..n * n).map(|ij| if ij / n == ij % n { c64::new(1.0, 0.0) } else { c64::new(0.0, 0.0) }).collect();
    solve_right(s, n, &identity, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_right_solves_and_refuses_a_singular_matrix() {
        let s = vec![c64::new(2.0, 1.0), c64::new(0.5, 0.0), c64::new(0.0, -1.0), c64::new(1.0, 3.0)];
        let x_true = vec![
            c64::new(1.0, 0.0),
            c64::new(-2.0, 0.5),
            c64::new(0.3, 0.3),
            c64::new(0.0, 1.0),
            c64::new(4.0, -1.0),
            c64::new(2.0, 2.0),
        ];
        // B = X S, X 3 × 2.
        let b: Vec<c64> =
            (0..6).map(|ij| (0..2).map(|k| x_true[(ij / 2) * 2 + k] * s[k * 2 + ij % 2]).sum()).collect();
        let x = solve_right(&s, 2, &b, 3).unwrap();
        for (a, b) in x.iter().zip(&x_true) {
            assert!((a - b).norm() < 1e-14, "{a} vs {b}");
        }
        let singular = vec![c64::new(1.0, 0.0), c64::new(2.0, 0.0), c64::new(2.0, 0.0), c64::new(4.0, 0.0)];
        assert!(inverse(&singular, 2).is_none());
    }

    #[test]
    fn a_band_keeps_the_lines_inside_with_their_variance() {
        let frf = Frf::new(
            vec![1.0, 2.0, 3.0, 4.0],
            vec!["y".into()],
            vec!["u".into()],
            (0..4).map(|k| c64::new(k as f64, 0.0)).collect(),
        )
        .unwrap()
        .with_variance(vec![0.1, 0.2, 0.3, 0.4])
        .unwrap();
        let band = frf.band(Some(2.0), Some(3.5));
        assert_eq!(band.freqs_hz, vec![2.0, 3.0]);
        assert_eq!(band.value(1, 0, 0), c64::new(2.0, 0.0));
        assert_eq!(band.variance(0, 0, 0), Some(0.2));
        assert!(
            Frf::new(vec![2.0, 1.0], vec!["y".into()], vec!["u".into()], vec![c64::new(0.0, 0.0); 2])
                .is_err()
        );
    }
}
