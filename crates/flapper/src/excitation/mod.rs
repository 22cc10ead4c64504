//! Excitation signals for identification experiments, sampled at `fs` and held (ZOH).
//!
//! All signals are functions of the sample index `k` (time `t_k = k/fs`); `A` is the amplitude.
//!
//! - **sine**: `u_k = A sin(2π f t_k)`.
//! - **chirp** (swept sine) from `f₀` to `f₁` over the record length `T`:
//!   linear `u = A sin(2π(f₀t + (f₁−f₀)t²/(2T)))` (instantaneous frequency `f₀ + (f₁−f₀)t/T`);
//!   logarithmic `u = A sin(2π f₀ T/ln(f₁/f₀)·(e^{t ln(f₁/f₀)/T} − 1))` (frequency `f₀(f₁/f₀)^{t/T}`).
//! - **multisine** with Schroeder phases: `u = c Σ_{k=1}^{K} cos(2π f_k t + φ_k)`,
//!   `φ_k = −πk(k−1)/K`, the lines `f_k` the multiples of `1/period` inside `[f_min, f_max]`.
//!   Schroeder's phases give a low crest factor (peak/RMS ≈ √2 instead of up to √(2K) for zero
//!   phases); `c` scales the peak over one period to `A`. The signal is periodic, so an integer
//!   number of periods has no leakage. It is generated as the inverse DFT of its line spectrum
//!   (`e^{iφ_k}` at bin `f_k·period`, zero elsewhere) over one period, repeated: O(N + M log M)
//!   for `M` samples a period, not O(N·K) for `K` lines (see `multisine`).
//! - **prbs**: a maximum-length sequence from an `n`-bit Fibonacci linear-feedback shift
//!   register (period `2ⁿ−1`), each bit held for `clock_divider` samples, mapped to `±A`. Its
//!   spectrum is flat to within 3 dB up to about `0.44·fs/clock_divider`.
//! - **noise**: Gaussian white noise through a 4th-order Butterworth low-pass at `f_max` and a
//!   2nd-order Butterworth high-pass at `f_min` (bilinear transform, frequencies pre-warped),
//!   scaled so that the RMS of the record is `A` (for noise the amplitude is the RMS, not the
//!   peak: a Gaussian has no peak).
//!
//! Random signals use the xoshiro256++ generator seeded from a `u64` (an algorithm fixed by its
//! authors, so the same seed gives the same sequence on every platform and version).

use crate::Compiled;
pub mod largest;
use crate::error::{Error, Result};
pub use largest::{AmplitudeLimit, largest_amplitude_in_range};
use lti::faer::c64;
use lti::fft::{Direction, dft};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use std::f64::consts::PI;

/// How a chirp sweeps its frequency.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Sweep {
    /// Frequency linear in time.
    Linear,
    /// Frequency exponential in time (equal time per octave).
    Logarithmic,
}

/// The kind of excitation, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ExcitationKind {
    /// Swept sine.
    Chirp,
    /// Schroeder-phase multisine.
    Multisine,
    /// Pseudo-random binary sequence.
    Prbs,
    /// Band-limited Gaussian noise.
    Noise,
    /// Single sine.
    Sine,
}

impl ExcitationKind {
    /// All kinds, in the order the command line lists them.
    pub const ALL: [ExcitationKind; 5] = [
        ExcitationKind::Chirp,
        ExcitationKind::Multisine,
        ExcitationKind::Prbs,
        ExcitationKind::Noise,
        ExcitationKind::Sine,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            ExcitationKind::Chirp => "chirp",
            ExcitationKind::Multisine => "multisine",
            ExcitationKind::Prbs => "prbs",
            ExcitationKind::Noise => "noise",
            ExcitationKind::Sine => "sine",
        }
    }
}

impl std::str::FromStr for ExcitationKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        ExcitationKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| Error::UnknownExcitation(s.to_string()))
    }
}

impl std::fmt::Display for ExcitationKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An excitation signal with its parameters (amplitude and sampling are given at generation).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Excitation {
    /// `A sin(2π f t)`.
    Sine {
        /// Frequency (Hz).
        frequency_hz: f64,
    },
    /// Swept sine over the whole record.
    Chirp {
        /// Start frequency (Hz).
        f_start_hz: f64,
        /// End frequency (Hz).
        f_end_hz: f64,
        /// Linear or logarithmic sweep.
        sweep: Sweep,
    },
    /// Schroeder-phase multisine.
    Multisine {
        /// Lowest line (Hz).
        f_min_hz: f64,
        /// Highest line (Hz).
        f_max_hz: f64,
        /// Period (s); the line spacing is `1/period`.
        period_s: f64,
    },
    /// Maximum-length binary sequence.
    Prbs {
        /// Shift-register length `n` (period `2ⁿ − 1` bits), 2..=32.
        register_bits: u32,
        /// Samples per bit.
        clock_divider: u32,
    },
    /// Band-limited Gaussian noise (amplitude = RMS).
    Noise {
        /// High-pass corner (Hz); 0 for none.
        f_min_hz: f64,
        /// Low-pass corner (Hz).
        f_max_hz: f64,
    },
}

impl Excitation {
    /// The kind of this excitation.
    pub fn kind(&self) -> ExcitationKind {
        match self {
            Excitation::Sine { .. } => ExcitationKind::Sine,
            Excitation::Chirp { .. } => ExcitationKind::Chirp,
            Excitation::Multisine { .. } => ExcitationKind::Multisine,
            Excitation::Prbs { .. } => ExcitationKind::Prbs,
            Excitation::Noise { .. } => ExcitationKind::Noise,
        }
    }

    /// Checks the parameters against the sampling frequency.
    pub fn validate(&self, fs_hz: f64) -> Result<()> {
        let nyquist = 0.5 * fs_hz;
        let bad = |m: String| Err(Error::Config(m));
        let check_band = |lo: f64, hi: f64, what: &str| -> Result<()> {
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
                return Err(Error::Config(format!(
                    "{what}: band [{lo}, {hi}] Hz must satisfy 0 <= f_min < f_max"
                )));
            }
            if hi >= nyquist {
                return Err(Error::Config(format!(
                    "{what}: upper frequency {hi} Hz must be below the Nyquist frequency {nyquist} Hz"
                )));
            }
            Ok(())
        };
        match *self {
            Excitation::Sine { frequency_hz } => {
                if !(frequency_hz > 0.0 && frequency_hz < nyquist) {
                    return bad(format!("sine: frequency {frequency_hz} Hz must be in (0, {nyquist}) Hz"));
                }
            }
            Excitation::Chirp { f_start_hz, f_end_hz, .. } => {
                let (lo, hi) = (f_start_hz.min(f_end_hz), f_start_hz.max(f_end_hz));
                check_band(lo, hi, "chirp")?;
                if lo <= 0.0 && matches!(self, Excitation::Chirp { sweep: Sweep::Logarithmic, .. }) {
                    return bad("chirp: a logarithmic sweep needs a start frequency > 0".into());
                }
            }
            Excitation::Multisine { f_min_hz, f_max_hz, period_s } => {
                check_band(f_min_hz, f_max_hz, "multisine")?;
                if !(period_s > 0.0 && period_s.is_finite()) {
                    return bad(format!("multisine: period {period_s} s must be > 0"));
                }
                let lines = multisine_harmonics(f_min_hz, f_max_hz, period_s);
                if lines.is_empty() {
                    return bad(format!(
                        "multisine: no multiple of 1/{period_s} Hz lies in [{f_min_hz}, {f_max_hz}] Hz"
                    ));
                }
            }
            Excitation::Prbs { register_bits, clock_divider } => {
                if !(2..=32).contains(&register_bits) {
                    return bad(format!("prbs: register_bits {register_bits} must be in 2..=32"));
                }
                if clock_divider == 0 {
                    return bad("prbs: clock_divider must be >= 1".into());
                }
            }
            Excitation::Noise { f_min_hz, f_max_hz } => check_band(f_min_hz, f_max_hz, "noise")?,
        }
        Ok(())
    }

    /// Generates `n` samples at `fs_hz` with amplitude `amplitude` (peak; RMS for noise).
    pub fn generate(&self, amplitude: f64, fs_hz: f64, n: usize, seed: u64) -> Result<Vec<f64>> {
        let mut u = vec![0.0; n];
        self.generate_into(amplitude, fs_hz, seed, &mut u)?;
        Ok(u)
    }

    /// [`Excitation::generate`] into `u` (its length is the number of samples).
    pub fn generate_into(&self, amplitude: f64, fs_hz: f64, seed: u64, u: &mut [f64]) -> Result<()> {
        self.generate_compiled(amplitude, fs_hz, seed, u, Compiled::Detected)
    }

    /// [`Excitation::generate_into`] by the given compiled copy of the noise filters.
    pub(crate) fn generate_compiled(
        &self,
        amplitude: f64,
        fs_hz: f64,
        seed: u64,
        u: &mut [f64],
        compiled: Compiled,
    ) -> Result<()> {
        self.validate(fs_hz)?;
        if !(amplitude.is_finite() && amplitude >= 0.0) {
            return Err(Error::Config(format!("amplitude {amplitude} V must be finite and >= 0")));
        }
        let n = u.len();
        let dt = 1.0 / fs_hz;
        let duration = n as f64 * dt;
        match *self {
            Excitation::Sine { frequency_hz } => {
                for (k, v) in u.iter_mut().enumerate() {
                    *v = amplitude * (2.0 * PI * frequency_hz * k as f64 * dt).sin();
                }
            }
            Excitation::Chirp { f_start_hz, f_end_hz, sweep } => {
                for (k, v) in u.iter_mut().enumerate() {
                    let t = k as f64 * dt;
                    let phase = match sweep {
                        Sweep::Linear => {
                            2.0 * PI * (f_start_hz * t + (f_end_hz - f_start_hz) * t * t / (2.0 * duration))
                        }
                        Sweep::Logarithmic => {
                            let r = (f_end_hz / f_start_hz).ln();
                            2.0 * PI * f_start_hz * duration / r * ((t * r / duration).exp() - 1.0)
                        }
                    };
                    *v = amplitude * phase.sin();
                }
            }
            Excitation::Multisine { f_min_hz, f_max_hz, period_s } => {
                multisine(MultisineBand { f_min_hz, f_max_hz, period_s, fs_hz, amplitude }, u)
            }
            Excitation::Prbs { register_bits, clock_divider } => {
                let bits = prbs_bits(register_bits, seed, n.div_ceil(clock_divider as usize));
                for (k, v) in u.iter_mut().enumerate() {
                    let b = bits[k / clock_divider as usize];
                    *v = if b { amplitude } else { -amplitude };
                }
            }
            Excitation::Noise { f_min_hz, f_max_hz } => {
                band_limited_noise(NoiseBand { f_min_hz, f_max_hz, fs_hz, seed, amplitude }, u, compiled)
            }
        }
        Ok(())
    }
}

/// A multisine's band, period, sampling rate (Hz, s) and peak amplitude (V).
#[derive(Clone, Copy)]
struct MultisineBand {
    f_min_hz: f64,
    f_max_hz: f64,
    period_s: f64,
    fs_hz: f64,
    amplitude: f64,
}

/// The Schroeder multisine into `u` (see the module docs for the formula).
///
/// With the lines at the harmonics `b·f₀` (`f₀ = 1/period`) the unscaled signal
/// `s(t) = Σ_i cos(2π b_i t/P + φ_i)` is the real part of an inverse DFT: sampled at `t_j = jP/M`,
/// `s_j = Re Σ_b X_b e^{2πi bj/M}` with `X_{b_i} = e^{iφ_i}` and zero elsewhere, exact as long as
/// `M > b_max` (no line wraps round). So
///
/// - the peak over one period is read off an inverse FFT on a fine grid (a power of two, at
///   least 16 points per period of the top line, as the direct evaluation used);
/// - when a period is a whole number of samples `M = P·f_s`, one period is an inverse FFT of
///   size `M` (`M > 2 b_max` by the Nyquist check) and the record repeats it: O(M log M + N)
///   instead of O(N·K) for `K` lines;
/// - otherwise (a period that is not a whole number of samples) each sample is the direct sum.
///
/// The scale is `A` over the larger of the fine grid's peak and the samples' (of the period, or
/// of the record when the samples do not repeat), so no sample exceeds `A`.
fn multisine(band: MultisineBand, u: &mut [f64]) {
    let MultisineBand { f_min_hz, f_max_hz, period_s, fs_hz, amplitude } = band;
    let lines = multisine_harmonics(f_min_hz, f_max_hz, period_s);
    let phases = schroeder_phases(lines.len());
    let b_max = *lines.last().expect("validated: at least one line") as usize;
    // One period, evaluated at `size` equally spaced points by an inverse DFT.
    let period_on = |size: usize| -> Vec<f64> {
        let mut spectrum = vec![c64::new(0.0, 0.0); size];
        for (&b, &phi) in lines.iter().zip(&phases) {
            spectrum[b as usize] = c64::from_polar(1.0, phi);
        }
        dft(&mut spectrum, Direction::Inverse);
        spectrum.into_iter().map(|c| c.re).collect()
    };
    let fine = ((period_s * f_max_hz * 16.0).ceil() as usize).max(64).max(16 * b_max).next_power_of_two();
    let peak_of = |v: &[f64]| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let fine_peak = peak_of(&period_on(fine));
    let samples_per_period = period_s * fs_hz;
    let whole = samples_per_period.round();
    if whole >= 1.0 && (samples_per_period - whole).abs() <= 1e-9 * samples_per_period {
        let m = whole as usize;
        let one_period = period_on(m);
        let peak = fine_peak.max(peak_of(&one_period));
        let scale = if peak > 0.0 { amplitude / peak } else { 0.0 };
        for chunk in u.chunks_mut(m) {
            for (v, s) in chunk.iter_mut().zip(&one_period) {
                *v = scale * s;
            }
        }
    } else {
        let f0 = 1.0 / period_s;
        let value = |t: f64| -> f64 {
            lines.iter().zip(&phases).map(|(&b, p)| (2.0 * PI * b as f64 * f0 * t + p).cos()).sum()
        };
        let dt = 1.0 / fs_hz;
        for (k, v) in u.iter_mut().enumerate() {
            *v = value(k as f64 * dt);
        }
        let peak = fine_peak.max(peak_of(u));
        let scale = if peak > 0.0 { amplitude / peak } else { 0.0 };
        u.iter_mut().for_each(|v| *v *= scale);
    }
}

/// The multisine's harmonic numbers `b` (lines at `b/period`) in `[f_min, f_max]`, DC excluded.
fn multisine_harmonics(f_min: f64, f_max: f64, period: f64) -> Vec<u64> {
    let f0 = 1.0 / period;
    let first = ((f_min / f0).ceil() as u64).max(1);
    let last = (f_max / f0).floor() as u64;
    (first..=last).collect()
}

/// Schroeder's phases `φ_k = −πk(k−1)/K`, `k = 1..=K`.
fn schroeder_phases(count: usize) -> Vec<f64> {
    let kk = count as f64;
    (1..=count).map(|k| -PI * (k as f64) * (k as f64 - 1.0) / kk).collect()
}

/// Feedback taps (1-based bit positions) of maximum-length Fibonacci LFSRs
/// (Xilinx application note XAPP052, table 3), for register lengths 2..=32.
const LFSR_TAPS: [&[u32]; 31] = [
    &[2, 1],
    &[3, 2],
    &[4, 3],
    &[5, 3],
    &[6, 5],
    &[7, 6],
    &[8, 6, 5, 4],
    &[9, 5],
    &[10, 7],
    &[11, 9],
    &[12, 6, 4, 1],
    &[13, 4, 3, 1],
    &[14, 5, 3, 1],
    &[15, 14],
    &[16, 15, 13, 4],
    &[17, 14],
    &[18, 11],
    &[19, 6, 2, 1],
    &[20, 17],
    &[21, 19],
    &[22, 21],
    &[23, 18],
    &[24, 23, 22, 17],
    &[25, 22],
    &[26, 6, 2, 1],
    &[27, 5, 2, 1],
    &[28, 25],
    &[29, 27],
    &[30, 6, 4, 1],
    &[31, 28],
    &[32, 22, 2, 1],
];

/// `count` bits of the maximum-length sequence of an `n`-bit LFSR, the start state from `seed`.
fn prbs_bits(n: u32, seed: u64, count: usize) -> Vec<bool> {
    let taps = LFSR_TAPS[(n - 2) as usize];
    let mask: u64 = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
    // Any nonzero state lies on the single maximal cycle; the seed picks where the record starts.
    let mut state = {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut s = rand::RngExt::random::<u64>(&mut rng) & mask;
        if s == 0 {
            s = 1;
        }
        s
    };
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        // XNOR-free Fibonacci form: the new bit is the XOR of the tapped bits.
        let mut feedback = 0u64;
        for &t in taps {
            feedback ^= (state >> (t - 1)) & 1;
        }
        out.push(state & 1 == 1);
        state = ((state << 1) | feedback) & mask;
    }
    out
}

/// Q factors of the two sections of a 4th-order Butterworth filter.
const BUTTERWORTH4_Q: [f64; 2] = [0.541_196_100_146_197, 1.306_562_964_876_376_5];

/// What band-limited noise is drawn from: its band and sampling rate (Hz), seed and RMS (V).
#[derive(Clone, Copy)]
struct NoiseBand {
    f_min_hz: f64,
    f_max_hz: f64,
    fs_hz: f64,
    seed: u64,
    amplitude: f64,
}

/// Gaussian white noise through a 4th-order Butterworth low-pass at `f_max` (and a 2nd-order
/// high-pass at `f_min` when it is above 0), scaled to RMS `amplitude` over the record.
fn band_limited_noise(band: NoiseBand, u: &mut [f64], compiled: Compiled) {
    #[cfg(target_arch = "x86_64")]
    if compiled.fma() {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has the feature the function is compiled for.
        return unsafe { band_limited_noise_fma(band, u) };
    }
    band_limited_noise_body(band, u)
}

/// [`band_limited_noise`] with fused multiply-add instructions (the filters use `mul_add`,
/// correctly rounded either way: the same bits, faster).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
fn band_limited_noise_fma(band: NoiseBand, u: &mut [f64]) {
    band_limited_noise_body(band, u)
}

#[inline(always)]
fn band_limited_noise_body(band: NoiseBand, u: &mut [f64]) {
    let NoiseBand { f_min_hz, f_max_hz, fs_hz, seed, amplitude } = band;
    let n = u.len();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut lowpass = [
        Biquad::butterworth_lowpass(f_max_hz, fs_hz, BUTTERWORTH4_Q[0]),
        Biquad::butterworth_lowpass(f_max_hz, fs_hz, BUTTERWORTH4_Q[1]),
    ];
    let mut highpass = (f_min_hz > 0.0)
        .then(|| Biquad::butterworth_highpass(f_min_hz, fs_hz, std::f64::consts::FRAC_1_SQRT_2));
    // Run the filters in for a while so the record starts in steady state.
    let settle = (4.0 * fs_hz / f_min_hz.max(f_max_hz * 0.01).max(1.0)) as usize;
    let settle = settle.min(200_000);
    let mut filtered = |w: f64| {
        let first = lowpass[0].step(w);
        let mut s = lowpass[1].step(first);
        if let Some(h) = highpass.as_mut() {
            s = h.step(s);
        }
        s
    };
    for _ in 0..settle {
        let w: f64 = StandardNormal.sample(&mut rng);
        filtered(w);
    }
    // The sum of squares in the same loop: its chain of multiply-adds runs beside the filters'.
    let mut sum_of_squares = 0.0;
    for v in u.iter_mut() {
        let w: f64 = StandardNormal.sample(&mut rng);
        *v = filtered(w);
        sum_of_squares = v.mul_add(*v, sum_of_squares);
    }
    let mean_square = sum_of_squares / n.max(1) as f64;
    let scale = if mean_square > 0.0 { amplitude / mean_square.sqrt() } else { 0.0 };
    u.iter_mut().for_each(|v| *v *= scale);
}

/// A second-order digital section (direct form I), designed by the bilinear transform.
#[derive(Debug, Clone)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Biquad {
    fn from_analog_prototype(b: [f64; 3], a0: f64, a: [f64; 2]) -> Self {
        Biquad {
            b: [b[0] / a0, b[1] / a0, b[2] / a0],
            a: [a[0] / a0, a[1] / a0],
            x1: 0.0,
            x2: 0.0,
            y1: 0.0,
            y2: 0.0,
        }
    }

    /// `H(s) = ω²/(s² + sω/Q + ω²)`, pre-warped so the corner is exact.
    fn butterworth_lowpass(f_c: f64, fs: f64, q: f64) -> Self {
        let k = (PI * f_c / fs).tan();
        let a0 = 1.0 + k / q + k * k;
        Biquad::from_analog_prototype(
            [k * k, 2.0 * k * k, k * k],
            a0,
            [2.0 * (k * k - 1.0), 1.0 - k / q + k * k],
        )
    }

    /// `H(s) = s²/(s² + sω/Q + ω²)`, pre-warped.
    fn butterworth_highpass(f_c: f64, fs: f64, q: f64) -> Self {
        let k = (PI * f_c / fs).tan();
        let a0 = 1.0 + k / q + k * k;
        Biquad::from_analog_prototype([1.0, -2.0, 1.0], a0, [2.0 * (k * k - 1.0), 1.0 - k / q + k * k])
    }

    /// The next output. The newest output `y₁` enters last, by one multiply-add: the
    /// recursion from one output to the next is then one operation long, not three (a
    /// multiply and two subtractions), and it bounds how fast a record can be drawn.
    #[inline(always)]
    fn step(&mut self, x: f64) -> f64 {
        let y = (-self.a[0]).mul_add(
            self.y1,
            (-self.a[1])
                .mul_add(self.y2, self.b[2].mul_add(self.x2, self.b[1].mul_add(self.x1, self.b[0] * x))),
        );
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }

    /// Magnitude of the frequency response at `f` (for tests).
    #[cfg(test)]
    fn magnitude(&self, f: f64, fs: f64) -> f64 {
        let w = 2.0 * PI * f / fs;
        let (c1, s1, c2, s2) = (w.cos(), w.sin(), (2.0 * w).cos(), (2.0 * w).sin());
        let nr = self.b[0] + self.b[1] * c1 + self.b[2] * c2;
        let ni = -self.b[1] * s1 - self.b[2] * s2;
        let dr = 1.0 + self.a[0] * c1 + self.a[1] * c2;
        let di = -self.a[0] * s1 - self.a[1] * s2;
        ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rms(u: &[f64]) -> f64 {
        (u.iter().map(|v| v * v).sum::<f64>() / u.len() as f64).sqrt()
    }

    #[test]
    fn parse_kinds() {
        assert_eq!("chirp".parse::<ExcitationKind>().unwrap(), ExcitationKind::Chirp);
        assert_eq!("PRBS".parse::<ExcitationKind>().unwrap(), ExcitationKind::Prbs);
        let e = "square".parse::<ExcitationKind>().unwrap_err().to_string();
        assert!(e.contains("square") && e.contains("multisine"), "{e}");
    }

    #[test]
    fn prbs_has_the_maximal_period() {
        for n in 2..=16u32 {
            let period = (1usize << n) - 1;
            let bits = prbs_bits(n, 7, 2 * period + 3);
            // Periodic with period 2ⁿ−1 and with no shorter period dividing it.
            assert_eq!(&bits[..period + 3], &bits[period..2 * period + 3], "n = {n}");
            let ones = bits[..period].iter().filter(|b| **b).count();
            assert_eq!(ones, 1 << (n - 1), "an m-sequence has 2^(n-1) ones (n = {n})");
        }
    }

    #[test]
    fn prbs_autocorrelation_is_two_valued() {
        // The ±1 m-sequence's periodic autocorrelation is N at lag 0 and −1 at every other lag.
        let n = 7;
        let period = 127;
        let bits = prbs_bits(n, 3, period);
        let s: Vec<f64> = bits.iter().map(|&b| if b { 1.0 } else { -1.0 }).collect();
        for lag in 0..period {
            let r: f64 = (0..period).map(|i| s[i] * s[(i + lag) % period]).sum();
            let expected = if lag == 0 { period as f64 } else { -1.0 };
            assert_eq!(r, expected, "lag {lag}");
        }
    }

    #[test]
    fn schroeder_multisine_has_low_crest_factor() {
        let e = Excitation::Multisine { f_min_hz: 10.0, f_max_hz: 1000.0, period_s: 0.1 };
        let u = e.generate(2.0, 10_000.0, 1000, 0).unwrap();
        let peak = u.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(peak <= 2.0 + 1e-9);
        let crest = peak / rms(&u);
        // 100 lines with zero phase would have crest factor √200 ≈ 14; Schroeder's is near √2.
        assert!(crest < 2.0, "crest factor {crest}");
    }

    #[test]
    fn chirp_instantaneous_frequency() {
        // Count zero crossings in the last tenth of a linear chirp 10 → 110 Hz over 1 s.
        let e = Excitation::Chirp { f_start_hz: 10.0, f_end_hz: 110.0, sweep: Sweep::Linear };
        let fs = 100_000.0;
        let u = e.generate(1.0, fs, 100_000, 0).unwrap();
        let tail = &u[90_000..];
        let crossings = tail.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
        // Mean frequency over [0.9, 1] s is 105 Hz → about 21 crossings in 0.1 s.
        assert!((crossings as i64 - 21).abs() <= 1, "{crossings}");
        let e = Excitation::Chirp { f_start_hz: 10.0, f_end_hz: 1000.0, sweep: Sweep::Logarithmic };
        let u = e.generate(1.0, fs, 100_000, 0).unwrap();
        // The first half covers 10 → 100 Hz: mean frequency (100−10)/ln 10 ≈ 39.1 Hz over 0.5 s.
        let crossings = u[..50_000].windows(2).filter(|w| w[0] * w[1] < 0.0).count();
        assert!((crossings as f64 - 2.0 * 0.5 * 90.0 / 10f64.ln()).abs() <= 2.0, "{crossings}");
    }

    #[test]
    fn butterworth_sections_have_the_right_corner() {
        let fs = 10_000.0;
        let lp0 = Biquad::butterworth_lowpass(1000.0, fs, BUTTERWORTH4_Q[0]);
        let lp1 = Biquad::butterworth_lowpass(1000.0, fs, BUTTERWORTH4_Q[1]);
        let at = |f: f64| lp0.magnitude(f, fs) * lp1.magnitude(f, fs);
        assert!((at(1000.0) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert!((at(1.0) - 1.0).abs() < 1e-9);
        let hp = Biquad::butterworth_highpass(50.0, fs, std::f64::consts::FRAC_1_SQRT_2);
        assert!((hp.magnitude(50.0, fs) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn noise_is_seeded_and_scaled_to_rms() {
        let e = Excitation::Noise { f_min_hz: 5.0, f_max_hz: 1000.0 };
        let a = e.generate(0.7, 10_000.0, 20_000, 42).unwrap();
        let b = e.generate(0.7, 10_000.0, 20_000, 42).unwrap();
        let c = e.generate(0.7, 10_000.0, 20_000, 43).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!((rms(&a) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn band_above_nyquist_is_rejected() {
        let e = Excitation::Noise { f_min_hz: 0.0, f_max_hz: 6000.0 };
        let err = e.generate(1.0, 10_000.0, 10, 0).unwrap_err().to_string();
        assert!(err.contains("Nyquist"), "{err}");
    }

    /// The direct sum `Σ cos(2π f_k t + φ_k)` at `t = k/fs`, unscaled.
    fn multisine_direct(f_min: f64, f_max: f64, period: f64, fs: f64, n: usize) -> Vec<f64> {
        let lines = multisine_harmonics(f_min, f_max, period);
        let phases = schroeder_phases(lines.len());
        (0..n)
            .map(|k| {
                let t = k as f64 / fs;
                lines.iter().zip(&phases).map(|(&b, p)| (2.0 * PI * b as f64 / period * t + p).cos()).sum()
            })
            .collect()
    }

    /// The forward DFT by its definition, O(n²), independent of the FFT under test.
    fn naive_dft(u: &[f64]) -> Vec<(f64, f64)> {
        let n = u.len();
        (0..n)
            .map(|b| {
                u.iter().enumerate().fold((0.0, 0.0), |(re, im), (j, &v)| {
                    let theta = -2.0 * PI * ((b * j) % n) as f64 / n as f64;
                    (re + v * theta.cos(), im + v * theta.sin())
                })
            })
            .collect()
    }

    #[test]
    fn multisine_spectrum_is_flat_on_the_lines_and_zero_elsewhere() {
        // (f_min, f_max, period, fs): 100 samples a period (Bluestein), 128 (radix 2).
        for (f_min, f_max, period, fs) in [(10.0, 400.0, 0.1, 1000.0), (20.0, 300.0, 0.128, 1000.0)] {
            let e = Excitation::Multisine { f_min_hz: f_min, f_max_hz: f_max, period_s: period };
            let m = (period * fs).round() as usize;
            let amplitude = 1.5;
            let u = e.generate(amplitude, fs, 3 * m + 7, 0).unwrap();
            // Periodic with the period, and peak at most the amplitude.
            for k in m..u.len() {
                assert!((u[k] - u[k - m]).abs() < 1e-12, "period, sample {k}");
            }
            let peak = u.iter().fold(0.0_f64, |p, v| p.max(v.abs()));
            assert!(peak <= amplitude * (1.0 + 1e-12) && peak > 0.9 * amplitude, "peak {peak}");
            let spectrum = naive_dft(&u[..m]);
            let harmonics = multisine_harmonics(f_min, f_max, period);
            let phases = schroeder_phases(harmonics.len());
            let line_magnitude = (spectrum[harmonics[0] as usize].0).hypot(spectrum[harmonics[0] as usize].1);
            assert!(line_magnitude > 0.1 * amplitude * m as f64 / 2.0, "{line_magnitude}");
            for (b, &(re, im)) in spectrum.iter().enumerate().take(m / 2 + 1) {
                let magnitude = re.hypot(im);
                match harmonics.iter().position(|&h| h as usize == b) {
                    Some(i) => {
                        assert!(
                            (magnitude - line_magnitude).abs() < 1e-9 * line_magnitude,
                            "line {b}: {magnitude} vs {line_magnitude}"
                        );
                        // The phase is Schroeder's.
                        let d = (im.atan2(re) - phases[i]).rem_euclid(2.0 * PI);
                        assert!(d.min(2.0 * PI - d) < 1e-9, "line {b}: phase off by {d}");
                    }
                    None => assert!(magnitude < 1e-9 * line_magnitude, "bin {b} not a line: {magnitude}"),
                }
            }
        }
    }

    #[test]
    fn multisine_is_the_scaled_direct_sum() {
        // A whole number of samples a period (the inverse-FFT path) and not (the direct path).
        for (f_min, f_max, period, fs) in [(10.0, 1000.0, 0.1, 10_000.0), (10.0, 400.0, 0.1234, 1000.0)] {
            let e = Excitation::Multisine { f_min_hz: f_min, f_max_hz: f_max, period_s: period };
            let n = 2500;
            let u = e.generate(2.0, fs, n, 0).unwrap();
            let d = multisine_direct(f_min, f_max, period, fs, n);
            let c = u.iter().zip(&d).map(|(u, d)| u * d).sum::<f64>() / d.iter().map(|d| d * d).sum::<f64>();
            let worst = u.iter().zip(&d).map(|(u, d)| (u - c * d).abs()).fold(0.0_f64, f64::max);
            assert!(worst < 1e-10, "fs {fs}: off the direct sum by {worst}");
            let peak = u.iter().fold(0.0_f64, |p, v| p.max(v.abs()));
            assert!(peak <= 2.0 * (1.0 + 1e-12) && peak > 1.8, "peak {peak}");
        }
    }

    #[test]
    fn the_dft_of_any_length_matches_its_definition() {
        for n in [1usize, 2, 3, 7, 16, 100, 127] {
            let x: Vec<f64> = (0..n).map(|j| ((j * j + 3) % 11) as f64 - 5.0).collect();
            let mut c: Vec<c64> = x.iter().map(|&re| c64::new(re, 0.0)).collect();
            dft(&mut c, Direction::Forward);
            for (got, want) in c.iter().zip(naive_dft(&x)) {
                assert!((got.re - want.0).abs() < 1e-9 && (got.im - want.1).abs() < 1e-9, "n = {n}");
            }
        }
    }
}
