//! Power spectra of the inputs, and the band of frequencies the inputs excite.
//!
//! # Welch's estimate
//!
//! A record `x[0..N)` is cut into segments of `L` samples (a power of two) that overlap by half;
//! each segment is centred, multiplied by the Hann window `w[k] = sin²(πk/L)` and transformed,
//! `X_s(f_q) = Σ_k w[k] x_s[k] e^{−j2πqk/L}`, and the one-sided periodograms `|X_s(f_q)|²` (lines
//! `q = 0 … L/2`, `f_q = q/(L·dt)`, the interior lines doubled) are averaged over the segments.
//! Only the *shape* of the spectrum is used here (how the power is distributed over frequency), so
//! no absolute scaling is applied.
//!
//! # The excited band
//!
//! A model identified from data is supported by the data only where the input put power: outside
//! that band the output holds only noise, and whatever the model does there (a lightly damped
//! mode at 4 kHz from an input band-limited to 2 kHz) was fitted to noise. [`excited_band`] is the
//! smallest band `[f_lo, f_hi]` that holds all but [`BAND_EXCLUDED_FRACTION`] of every input's
//! power (half of it below `f_lo`, half above `f_hi`, each line counted whole). Frequency-limited
//! model reduction and the Bode plot use it to tell what the data support.

use crate::data::Experiment;
use lti::faer::c64;
use lti::fft::{Direction, Fft};

/// The fraction of an input's power left outside its excited band (half at each end).
pub const BAND_EXCLUDED_FRACTION: f64 = 1e-3;

/// The longest Welch segment (samples): 1024 lines of resolution are plenty for a band edge.
const MAX_SEGMENT: usize = 2048;

/// The band of frequencies the inputs excite, in Hz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExcitedBand {
    /// Lower edge in Hz (0 for an input with power at DC).
    pub low_hz: f64,
    /// Upper edge in Hz (at most the Nyquist frequency).
    pub high_hz: f64,
    /// The Nyquist frequency `1/(2 dt)` of the data, in Hz.
    pub nyquist_hz: f64,
}

impl ExcitedBand {
    /// Whether the band is (all but) the whole of `[0, Nyquist]`: a white input.
    pub fn is_whole(&self) -> bool {
        self.low_hz <= 0.01 * self.nyquist_hz && self.high_hz >= 0.99 * self.nyquist_hz
    }
}

/// The Welch segment length for records of `shortest` samples: the largest power of two up to
/// `MAX_SEGMENT` (2048) that fits at least four half-overlapping segments (at least 8 samples).
pub fn segment_length(shortest: usize) -> usize {
    let mut l = 8;
    while l * 2 <= MAX_SEGMENT && (l * 2) * 5 / 2 <= shortest {
        l *= 2;
    }
    l
}

/// Welch's averaged, Hann-windowed one-sided periodogram of `x` with segments of `segment`
/// samples (a power of two), lines `0 … segment/2`, unscaled (see the module docs). A record
/// shorter than one segment is zero-padded.
pub fn welch_power(x: &[f64], segment: usize) -> Vec<f64> {
    assert!(segment.is_power_of_two() && segment >= 2, "segment must be a power of two");
    let half = segment / 2;
    let window: Vec<f64> =
        (0..segment).map(|k| (std::f64::consts::PI * k as f64 / segment as f64).sin().powi(2)).collect();
    let mut power = vec![0.0; half + 1];
    let fft = Fft::new(segment, Direction::Forward);
    let mut spectrum = vec![c64::new(0.0, 0.0); segment];
    let mut start = 0;
    loop {
        let end = (start + segment).min(x.len());
        let piece = &x[start..end];
        let mean = piece.iter().sum::<f64>() / piece.len().max(1) as f64;
        for (k, (s, w)) in spectrum.iter_mut().zip(&window).enumerate() {
            *s = c64::new(piece.get(k).map_or(0.0, |v| (v - mean) * w), 0.0);
        }
        fft.process(&mut spectrum);
        for (q, p) in power.iter_mut().enumerate() {
            let line = spectrum[q].norm_sqr();
            *p += if q == 0 || q == half { line } else { 2.0 * line };
        }
        if end == x.len() || start + half + segment > x.len() {
            break;
        }
        start += half;
    }
    power
}

/// The band the inputs of `experiments` excite (see the module docs); `None` without inputs or
/// when every input is constant.
pub fn excited_band(experiments: &[Experiment], dt: f64) -> Option<ExcitedBand> {
    let m = experiments.first()?.u.ncols();
    let shortest = experiments.iter().map(|e| e.n_samples()).min()?;
    if m == 0 || shortest < 8 || !(dt.is_finite() && dt > 0.0) {
        return None;
    }
    let segment = segment_length(shortest);
    let line_hz = 1.0 / (segment as f64 * dt);
    let nyquist_hz = 0.5 / dt;
    let (mut low, mut high) = (f64::INFINITY, 0.0f64);
    for j in 0..m {
        let mut power = vec![0.0; segment / 2 + 1];
        for e in experiments {
            for (p, q) in power.iter_mut().zip(welch_power(e.u.col_as_slice(j), segment)) {
                *p += q;
            }
        }
        let total: f64 = power.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            continue;
        }
        let tail = 0.5 * BAND_EXCLUDED_FRACTION * total;
        let (mut below, mut q_low) = (0.0, 0);
        while q_low + 1 < power.len() && below + power[q_low] <= tail {
            below += power[q_low];
            q_low += 1;
        }
        let (mut above, mut q_high) = (0.0, power.len() - 1);
        while q_high > q_low && above + power[q_high] <= tail {
            above += power[q_high];
            q_high -= 1;
        }
        // Line 0 holds no power after centring: an input with power at the first lines reaches DC.
        low = low.min(if q_low <= 1 { 0.0 } else { q_low as f64 * line_hz });
        // The line's own width: its power spreads half a line (and the window's main lobe) beyond it.
        high = high.max(((q_high as f64 + 1.0) * line_hz).min(nyquist_hz));
    }
    low.is_finite().then_some(ExcitedBand { low_hz: low, high_hz: high, nyquist_hz })
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    #[test]
    fn a_sine_puts_its_power_on_its_line() {
        let (segment, dt) = (256, 1e-3);
        // 125 Hz is line 32 of a 256-sample segment at 1 kHz.
        let x: Vec<f64> =
            (0..4096).map(|k| (2.0 * std::f64::consts::PI * 125.0 * k as f64 * dt).sin()).collect();
        let p = welch_power(&x, segment);
        let peak = (0..p.len()).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
        assert_eq!(peak, 32);
        let total: f64 = p.iter().sum();
        assert!((p[31] + p[32] + p[33]) / total > 0.999);
    }

    /// An input that is a sum of sines below 100 Hz at fs = 1 kHz excites up to about 100 Hz; white
    /// noise excites the whole band.
    #[test]
    fn the_band_of_a_low_pass_input_and_of_white_noise() {
        let n = 20_000;
        let dt = 1e-3;
        let u = Mat::from_fn(n, 1, |k, _| {
            (1..=10)
                .map(|i| (2.0 * std::f64::consts::PI * 9.7 * i as f64 * k as f64 * dt + i as f64).sin())
                .sum()
        });
        let exp = Experiment { u, y: Mat::zeros(n, 1), source: "sines".into() };
        let band = excited_band(std::slice::from_ref(&exp), dt).unwrap();
        assert!(band.high_hz > 97.0 && band.high_hz < 110.0, "{band:?}");
        assert!(!band.is_whole());
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let white = Mat::from_fn(n, 1, |_, _| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        });
        let exp = Experiment { u: white, y: Mat::zeros(n, 1), source: "white".into() };
        let band = excited_band(std::slice::from_ref(&exp), dt).unwrap();
        assert!(band.is_whole(), "{band:?}");
        // A constant input excites nothing.
        let exp = Experiment { u: Mat::from_fn(n, 1, |_, _| 2.0), y: Mat::zeros(n, 1), source: "c".into() };
        assert_eq!(excited_band(std::slice::from_ref(&exp), dt), None);
    }
}
