//! Frequency response `G(j2πf)` (continuous) or `G(e^{j2πf·dt})` (discrete), magnitude and unwrapped
//! phase, normalisation to the DC gain, and resonant peaks.
//!
//! # The transfer function on the imaginary axis or the unit circle
//!
//! A state-space model has the transfer matrix `G(λ) = D + C (λI − A)⁻¹ B`, evaluated at `λ = s = j2πf`
//! for a continuous model and at `λ = z = e^{j2πf·dt}` for a discrete one. A dense complex solve per
//! frequency costs `O(n³)`. Instead we reduce `A` once to *upper Hessenberg* form by an orthogonal
//! similarity (Householder reflections, `O(n³)` once):
//!
//! ```text
//! A = Q H Qᵀ,  H_ij = 0 for i > j + 1,   so   G(λ) = D + (CQ) (λI − H)⁻¹ (QᵀB).
//! ```
//!
//! `λI − H` is still Hessenberg, and Gaussian elimination with partial pivoting only ever compares a
//! diagonal entry with the one below it: each of the `n − 1` steps eliminates one subdiagonal entry
//! with one row operation, `O(n²)` per frequency instead of `O(n³)` (Laub 1981). The elimination is
//! backward stable like ordinary partial pivoting.
//!
//! # Magnitude, phase and normalisation
//!
//! The magnitude is `20 log₁₀ |G|` dB. The phase `arg G` is only defined modulo 360°; along a frequency
//! grid we *unwrap* it, adding the multiple of 360° that makes consecutive samples differ by less than
//! 180°, so that a system with four poles is seen to approach −360° rather than jumping back to 0°
//! (the grid must be fine enough that the true phase moves less than 180° between samples).
//! [`FrequencyResponse::normalized_to_dc`] divides each channel by its DC gain, so every curve starts
//! at 0 dB and 0° — the presentation of the paper's Bode plots.
//!
//! # Resonant peaks
//!
//! A resonant peak is an interior local maximum of `|G(f)|`. We find the grid points that are larger
//! than their neighbours and refine each between the neighbouring grid points. Locating a maximum
//! from function values alone (golden section) is limited to `√ε ≈ 10⁻⁸` relative accuracy because the
//! function is flat there, so we find the zero of the derivative instead:
//!
//! ```text
//! d|G|²/df = 2 Re( conj(G) · dG/df ),   dG/dλ = −C (λI − A)⁻² B,
//! dλ/df = j2π (continuous)  or  j2π·dt·z (discrete),
//! ```
//!
//! which costs a second solve with the same Hessenberg factorisation. Regula falsi (Illinois
//! variant, bracketing) on a sign change from `+` to `−` converges superlinearly to the peak
//! frequency, to machine precision; when the derivative has no such sign change inside the bracket
//! we fall back to golden-section search on `|G|`.

use crate::error::{Error, Result};
use crate::statespace::{HessenbergModel, StateSpace};
use faer::{Mat, MatRef, c64};
use std::f64::consts::PI;

/// The frequency response of a `p × m` model on a grid of frequencies.
#[derive(Clone, Debug, PartialEq)]
pub struct FrequencyResponse {
    /// The frequencies in Hz.
    pub freqs_hz: Vec<f64>,
    n_outputs: usize,
    n_inputs: usize,
    /// `G(f_k)[out, inp]` at index `k·p·m + out·m + inp`.
    values: Vec<c64>,
}

impl FrequencyResponse {
    /// The number of outputs `p`.
    pub fn n_outputs(&self) -> usize {
        self.n_outputs
    }
    /// The number of inputs `m`.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }
    /// The number of frequencies.
    pub fn len(&self) -> usize {
        self.freqs_hz.len()
    }
    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.freqs_hz.is_empty()
    }

    /// `G(f_k)` from input `inp` to output `out`. Panics when an index is out of range, like slice
    /// indexing.
    pub fn value(&self, k: usize, out: usize, inp: usize) -> c64 {
        assert!(out < self.n_outputs && inp < self.n_inputs, "channel ({out}, {inp}) out of range");
        self.values[(k * self.n_outputs + out) * self.n_inputs + inp]
    }

    /// The complex response of one channel along the grid.
    pub fn channel(&self, out: usize, inp: usize) -> Vec<c64> {
        (0..self.len()).map(|k| self.value(k, out, inp)).collect()
    }

    /// `20 log₁₀ |G|` in dB for one channel.
    pub fn magnitude_db(&self, out: usize, inp: usize) -> Vec<f64> {
        (0..self.len()).map(|k| 20.0 * self.value(k, out, inp).norm().log10()).collect()
    }

    /// The phase in degrees for one channel, unwrapped along the grid (starting from the principal
    /// value at the first frequency).
    pub fn phase_deg(&self, out: usize, inp: usize) -> Vec<f64> {
        let mut phase = Vec::with_capacity(self.len());
        let mut previous_raw = 0.0;
        for k in 0..self.len() {
            let g = self.value(k, out, inp);
            let raw = g.im.atan2(g.re).to_degrees();
            let next = match phase.last() {
                None => raw,
                Some(&last) => {
                    let mut step = raw - previous_raw;
                    step -= 360.0 * (step / 360.0).round();
                    last + step
                }
            };
            previous_raw = raw;
            phase.push(next);
        }
        phase
    }

    /// Each channel divided by the matching entry of `gain` (`p × m`), e.g. the DC gain.
    pub fn normalized_by(&self, gain: MatRef<'_, f64>) -> Result<FrequencyResponse> {
        let (p, m) = (self.n_outputs, self.n_inputs);
        if gain.nrows() != p || gain.ncols() != m {
            return Err(Error::Dimension(format!(
                "the normalising gain must be {p}×{m} (outputs × inputs), got {}×{}",
                gain.nrows(),
                gain.ncols()
            )));
        }
        for out in 0..p {
            for inp in 0..m {
                let g = gain[(out, inp)];
                if g == 0.0 || !g.is_finite() {
                    return Err(Error::InvalidArgument(format!(
                        "cannot normalise channel input {inp} → output {out}: its gain is {g}"
                    )));
                }
            }
        }
        let values = self
            .values
            .iter()
            .enumerate()
            .map(|(idx, v)| {
                let (out, inp) = ((idx / m) % p, idx % m);
                v / gain[(out, inp)]
            })
            .collect();
        Ok(FrequencyResponse { freqs_hz: self.freqs_hz.clone(), n_outputs: p, n_inputs: m, values })
    }

    /// Each channel divided by its DC gain ([`StateSpace::dc_gain`]), so its magnitude is 0 dB and
    /// phase 0° at DC. Fails when the model has an integrator or a channel has zero DC gain.
    pub fn normalized_to_dc(&self, sys: &StateSpace) -> Result<FrequencyResponse> {
        self.normalized_by(sys.dc_gain()?.as_ref())
    }
}

/// `n` logarithmically spaced frequencies from `fmin` to `fmax` inclusive (both positive).
/// `n = 1` gives `[fmin]`, `n = 0` nothing.
pub fn log_space(fmin: f64, fmax: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![fmin],
        _ => {
            let (lo, hi) = (fmin.ln(), fmax.ln());
            let mut v: Vec<f64> =
                (0..n).map(|i| (lo + (hi - lo) * i as f64 / (n - 1) as f64).exp()).collect();
            v[0] = fmin;
            v[n - 1] = fmax;
            v
        }
    }
}

/// `n` evenly spaced frequencies from `fmin` to `fmax` inclusive.
pub fn lin_space(fmin: f64, fmax: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![fmin],
        _ => {
            let mut v: Vec<f64> = (0..n).map(|i| fmin + (fmax - fmin) * i as f64 / (n - 1) as f64).collect();
            v[n - 1] = fmax;
            v
        }
    }
}

/// A resonant peak of one channel's magnitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// The refined frequency of the local maximum of `|G|`, Hz.
    pub freq_hz: f64,
    /// `20 log₁₀ |G|` there, dB.
    pub magnitude_db: f64,
}

/// A factorisation `P (λI − H) = L U` with adjacent-row pivoting, and its scratch space.
struct HessenbergLu {
    n: usize,
    /// `U` row-major (only `j ≥ i` used).
    u: Vec<c64>,
    swapped: Vec<bool>,
    multiplier: Vec<c64>,
    /// Working rows of the elimination (the pivot row and the next row).
    current: Vec<c64>,
    next: Vec<c64>,
}

/// The model's Hessenberg form, computed on first use and kept with the model
/// ([`StateSpace::hessenberg_cache`]).
pub(crate) fn hessenberg_model(sys: &StateSpace) -> std::sync::Arc<HessenbergModel> {
    sys.hessenberg_cache().get_or_init(|| std::sync::Arc::new(HessenbergModel::new(sys))).clone()
}

impl HessenbergModel {
    pub(crate) fn new(sys: &StateSpace) -> Self {
        let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
        let row_major = |x: &Mat<f64>| -> Vec<f64> {
            (0..x.nrows()).flat_map(|i| (0..x.ncols()).map(move |j| (i, j))).map(|(i, j)| x[(i, j)]).collect()
        };
        if n >= crate::schur::BLOCKED_HESSENBERG_MIN {
            // blocked (matrix-product) reflections, carrying [B Cᵀ] along: Q₀ᵀ B and (C Q₀)ᵀ
            let x = Mat::from_fn(n, m + p, |i, j| if j < m { sys.b()[(i, j)] } else { sys.c()[(j - m, i)] });
            let (h, qx) = crate::schur::hessenberg_blocked(sys.a().as_ref(), Some(&x));
            return HessenbergModel {
                n,
                m,
                p,
                h: row_major(&h),
                b: row_major(&Mat::from_fn(n, m, |i, j| qx[(i, j)])),
                c: row_major(&Mat::from_fn(p, n, |i, j| qx[(j, m + i)])),
                d: row_major(sys.d()),
                dt: sys.dt(),
            };
        }
        let mut a = sys.a().clone();
        let mut b = sys.b().clone();
        let mut c = sys.c().clone();
        let mut v = vec![0.0; n];
        // Householder reflection P = I − 2vvᵀ/(vᵀv) zeroing A[k+2.., k], applied as A ← PAP.
        for k in 0..n.saturating_sub(2) {
            let alpha: f64 = (k + 1..n).map(|i| a[(i, k)] * a[(i, k)]).sum::<f64>().sqrt();
            if alpha == 0.0 {
                continue;
            }
            let x0 = a[(k + 1, k)];
            let beta = if x0 >= 0.0 { -alpha } else { alpha };
            for i in k + 1..n {
                v[i] = a[(i, k)];
            }
            v[k + 1] -= beta;
            let vtv: f64 = (k + 1..n).map(|i| v[i] * v[i]).sum();
            if vtv == 0.0 {
                continue;
            }
            let tau = 2.0 / vtv;
            // Left: rows k+1.. of A (all columns) and of B.
            for mat in [&mut a, &mut b] {
                for j in 0..mat.ncols() {
                    let s: f64 = (k + 1..n).map(|i| v[i] * mat[(i, j)]).sum::<f64>() * tau;
                    for i in k + 1..n {
                        mat[(i, j)] -= s * v[i];
                    }
                }
            }
            // Right: columns k+1.. of A (all rows) and of C.
            for mat in [&mut a, &mut c] {
                for i in 0..mat.nrows() {
                    let s: f64 = (k + 1..n).map(|j| mat[(i, j)] * v[j]).sum::<f64>() * tau;
                    for j in k + 1..n {
                        mat[(i, j)] -= s * v[j];
                    }
                }
            }
            a[(k + 1, k)] = beta;
            for i in k + 2..n {
                a[(i, k)] = 0.0;
            }
        }
        HessenbergModel {
            n,
            m,
            p,
            h: row_major(&a),
            b: row_major(&b),
            c: row_major(&c),
            d: row_major(sys.d()),
            dt: sys.dt(),
        }
    }

    /// The complex variable `λ` at frequency `f` and `dλ/df`.
    fn point(&self, f: f64) -> (c64, c64) {
        let w = 2.0 * PI * f;
        match self.dt {
            None => (c64::new(0.0, w), c64::new(0.0, 2.0 * PI)),
            Some(dt) => {
                let z = c64::new((w * dt).cos(), (w * dt).sin());
                (z, z * c64::new(0.0, 2.0 * PI * dt))
            }
        }
    }

    fn lu(&self) -> HessenbergLu {
        HessenbergLu {
            n: self.n,
            u: vec![c64::new(0.0, 0.0); self.n * self.n],
            swapped: vec![false; self.n],
            multiplier: vec![c64::new(0.0, 0.0); self.n],
            current: vec![c64::new(0.0, 0.0); self.n],
            next: vec![c64::new(0.0, 0.0); self.n],
        }
    }

    /// Factorises `λI − H` into `lu`; fails when `λ` is (numerically exactly) an eigenvalue.
    ///
    /// Row `k` of `U` is final once step `k` has chosen between it and row `k + 1` of `λI − H`,
    /// which no earlier step touched; so the elimination carries two working rows (the pivot row
    /// and the next row, read straight from `H`) and writes each row of `U` once. At a few thousand
    /// states that is one pass over `H` and one over `U` instead of copying `λI − H` into `U` first
    /// and then passing over it again (the factorisation is bound by memory traffic there).
    fn factor(&self, lambda: c64, lu: &mut HessenbergLu) -> Result<()> {
        let n = self.n;
        let h = &self.h;
        let HessenbergLu { u, swapped, multiplier, current, next, .. } = lu;
        let zero = c64::new(0.0, 0.0);
        if n == 0 {
            return Ok(());
        }
        for (j, x) in current.iter_mut().enumerate() {
            *x = c64::new(-h[j], 0.0);
        }
        current[0] += lambda;
        for k in 0..n.saturating_sub(1) {
            // row k + 1 of λI − H, from its subdiagonal entry on
            for (x, &hv) in next[k..].iter_mut().zip(&h[(k + 1) * n + k..(k + 2) * n]) {
                *x = c64::new(-hv, 0.0);
            }
            next[k + 1] += lambda;
            let swap = next[k].norm_sqr() > current[k].norm_sqr();
            if swap {
                std::mem::swap(current, next);
            }
            let pivot = current[k];
            let l = if pivot.norm_sqr() == 0.0 { zero } else { next[k] / pivot };
            if l.norm_sqr() != 0.0 {
                for (x, y) in next[k + 1..].iter_mut().zip(&current[k + 1..]) {
                    *x -= l * y;
                }
            }
            u[k * n + k..(k + 1) * n].copy_from_slice(&current[k..]);
            swapped[k] = swap;
            multiplier[k] = l;
            std::mem::swap(current, next);
        }
        u[n * n - 1] = current[n - 1];
        if (0..n).any(|i| u[i * n + i].norm_sqr() == 0.0) {
            return Err(Error::Numerical(format!(
                "the frequency response is infinite at λ = {:e}{:+e}j: a pole lies exactly there",
                lambda.re, lambda.im
            )));
        }
        Ok(())
    }

    /// Solves `(λI − H) X = R` in place for `R` row-major `n × r`, with `lu` from [`Self::factor`].
    fn solve(lu: &HessenbergLu, x: &mut [c64], r: usize) {
        let n = lu.n;
        for k in 0..n.saturating_sub(1) {
            if lu.swapped[k] {
                for j in 0..r {
                    x.swap(k * r + j, (k + 1) * r + j);
                }
            }
            let l = lu.multiplier[k];
            for j in 0..r {
                let v = x[k * r + j];
                x[(k + 1) * r + j] -= l * v;
            }
        }
        for i in (0..n).rev() {
            for j in 0..r {
                let mut s = x[i * r + j];
                for q in i + 1..n {
                    s -= lu.u[i * n + q] * x[q * r + j];
                }
                x[i * r + j] = s / lu.u[i * n + i];
            }
        }
    }

    /// `G(λ)` into `out` (row-major `p × m`).
    fn eval(&self, lambda: c64, lu: &mut HessenbergLu, x: &mut Vec<c64>, out: &mut [c64]) -> Result<()> {
        let (n, m, p) = (self.n, self.m, self.p);
        for (o, d) in out.iter_mut().zip(&self.d) {
            *o = c64::new(*d, 0.0);
        }
        if n == 0 {
            return Ok(());
        }
        self.factor(lambda, lu)?;
        x.clear();
        x.extend(self.b.iter().map(|&v| c64::new(v, 0.0)));
        Self::solve(lu, x, m);
        for i in 0..p {
            for q in 0..n {
                let cq = self.c[i * n + q];
                if cq != 0.0 {
                    for j in 0..m {
                        out[i * m + j] += x[q * m + j] * cq;
                    }
                }
            }
        }
        Ok(())
    }

    /// One channel's `G` and `dG/df` at frequency `f`.
    fn eval_channel_with_derivative(
        &self,
        f: f64,
        out: usize,
        inp: usize,
        lu: &mut HessenbergLu,
    ) -> Result<(c64, c64)> {
        let (n, m) = (self.n, self.m);
        let g0 = c64::new(self.d[out * m + inp], 0.0);
        if n == 0 {
            return Ok((g0, c64::new(0.0, 0.0)));
        }
        let (lambda, dlambda) = self.point(f);
        self.factor(lambda, lu)?;
        let mut x: Vec<c64> = (0..n).map(|i| c64::new(self.b[i * m + inp], 0.0)).collect();
        Self::solve(lu, &mut x, 1);
        let mut y = x.clone();
        Self::solve(lu, &mut y, 1);
        let row = &self.c[out * n..out * n + n];
        let g = g0 + row.iter().zip(&x).map(|(c, v)| v * *c).sum::<c64>();
        let dg_dlambda = -row.iter().zip(&y).map(|(c, v)| v * *c).sum::<c64>();
        Ok((g, dg_dlambda * dlambda))
    }
}

/// Below this many multiply-adds (points × (n² + n(m + p))) a grid is computed on one thread.
const PARALLEL_WORK_MIN: usize = 4_000_000;

fn check_frequencies(freqs_hz: &[f64]) -> Result<()> {
    if let Some((k, f)) = freqs_hz.iter().enumerate().find(|(_, f)| !(f.is_finite() && **f >= 0.0)) {
        return Err(Error::InvalidArgument(format!(
            "frequency {k} is {f} Hz; frequencies must be finite and non-negative"
        )));
    }
    Ok(())
}

impl StateSpace {
    /// The frequency response on `freqs_hz` (Hz): `G(j2πf)` for a continuous model, `G(e^{j2πf·dt})`
    /// for a discrete one, through one Hessenberg reduction and an `O(n²)` solve per frequency.
    pub fn freq_response(&self, freqs_hz: &[f64]) -> Result<FrequencyResponse> {
        check_frequencies(freqs_hz)?;
        let model = hessenberg_model(self);
        let (p, m) = (self.n_outputs(), self.n_inputs());
        let pm = p * m;
        // Every point is computed alone (its own factorisation), so splitting the grid into one
        // run of points per thread changes no bit; the scratch is allocated once per run.
        let points = |range: std::ops::Range<usize>| -> Result<Vec<c64>> {
            let mut out = vec![c64::new(0.0, 0.0); range.len() * pm];
            let mut lu = model.lu();
            let mut x = Vec::with_capacity(self.order() * m);
            for (k, &f) in freqs_hz[range].iter().enumerate() {
                let (lambda, _) = model.point(f);
                model
                    .eval(lambda, &mut lu, &mut x, &mut out[k * pm..(k + 1) * pm])
                    .map_err(|e| Error::Numerical(format!("at {f} Hz: {e}")))?;
            }
            Ok(out)
        };
        let nf = freqs_hz.len();
        let n = self.order();
        // Threads pay only for a few million multiply-adds or more (a spawn costs ~50 µs).
        let values = if nf < 2 || nf * (n * n + n * (m + p)) < PARALLEL_WORK_MIN {
            points(0..nf)?
        } else {
            let parts = crate::parallel::map_ranges(nf, points);
            let mut values = Vec::with_capacity(nf * pm);
            for part in parts {
                values.extend(part?);
            }
            values
        };
        Ok(FrequencyResponse { freqs_hz: freqs_hz.to_vec(), n_outputs: p, n_inputs: m, values })
    }
}

/// The interior local maxima of `|G|` from input `inp` to output `out` on the grid `freqs_hz`
/// (increasing), each refined between its neighbouring grid points; sorted by frequency.
pub fn resonant_peaks(sys: &StateSpace, out: usize, inp: usize, freqs_hz: &[f64]) -> Result<Vec<Peak>> {
    if out >= sys.n_outputs() || inp >= sys.n_inputs() {
        return Err(Error::InvalidArgument(format!(
            "channel input {inp} → output {out} does not exist in a model with {} inputs and {} outputs",
            sys.n_inputs(),
            sys.n_outputs()
        )));
    }
    check_frequencies(freqs_hz)?;
    if let Some(k) = (1..freqs_hz.len()).find(|&k| freqs_hz[k] <= freqs_hz[k - 1]) {
        return Err(Error::InvalidArgument(format!(
            "frequencies must increase strictly; frequency {k} ({} Hz) does not",
            freqs_hz[k]
        )));
    }
    let model = hessenberg_model(sys);
    let nf = freqs_hz.len();
    let n = sys.order();
    // Every grid point and every peak's refinement is computed alone (its own factorisations),
    // so splitting them over threads changes no bit; threads only for enough work.
    let parallel = nf >= 2 && nf * n * n >= PARALLEL_WORK_MIN;
    let grid_points = |range: std::ops::Range<usize>| -> Result<Vec<(c64, c64)>> {
        let mut lu = model.lu();
        freqs_hz[range].iter().map(|&f| model.eval_channel_with_derivative(f, out, inp, &mut lu)).collect()
    };
    let grid: Vec<(c64, c64)> = if parallel {
        let parts = crate::parallel::map_ranges(nf, grid_points);
        let mut grid = Vec::with_capacity(nf);
        for part in parts {
            grid.extend(part?);
        }
        grid
    } else {
        grid_points(0..nf)?
    };
    let mag: Vec<f64> = grid.iter().map(|(g, _)| g.norm()).collect();
    // d|G|²/df up to the factor 2.
    let slope = |(g, dg): (c64, c64)| (g.conj() * dg).re;
    let candidates: Vec<usize> =
        (1..nf.saturating_sub(1)).filter(|&k| mag[k] > mag[k - 1] && mag[k] >= mag[k + 1]).collect();
    let refine = |k: usize, lu: &mut HessenbergLu| -> Result<Peak> {
        let (fl, fc, fr) = (freqs_hz[k - 1], freqs_hz[k], freqs_hz[k + 1]);
        let (sl, sc, sr) = (slope(grid[k - 1]), slope(grid[k]), slope(grid[k + 1]));
        let bracket = if sc == 0.0 {
            None
        } else if sc > 0.0 && sr < 0.0 {
            Some(((fc, sc), (fr, sr)))
        } else if sl > 0.0 && sc < 0.0 {
            Some(((fl, sl), (fc, sc)))
        } else {
            None
        };
        let f_peak = match bracket {
            None if sc == 0.0 => fc,
            None => golden_section_max(fl, fr, |f| {
                model.eval_channel_with_derivative(f, out, inp, lu).map(|(g, _)| g.norm()).unwrap_or(0.0)
            }),
            Some((lo, hi)) => {
                slope_zero(lo, hi, |f| Ok(slope(model.eval_channel_with_derivative(f, out, inp, lu)?)))?
            }
        };
        let g = model.eval_channel_with_derivative(f_peak, out, inp, lu)?.0.norm();
        // Never report a refined value below the grid value it came from.
        let (f_peak, g) = if g >= mag[k] { (f_peak, g) } else { (fc, mag[k]) };
        Ok(Peak { freq_hz: f_peak, magnitude_db: 20.0 * g.log10() })
    };
    let refine_run = |range: std::ops::Range<usize>| -> Vec<Result<Peak>> {
        let mut lu = model.lu();
        candidates[range].iter().map(|&k| refine(k, &mut lu)).collect()
    };
    let refined: Vec<Result<Peak>> = if parallel && candidates.len() > 1 {
        crate::parallel::map_ranges(candidates.len(), refine_run).concat()
    } else {
        refine_run(0..candidates.len())
    };
    refined.into_iter().collect()
}

/// The zero of the slope `s(f)` between `(a, s(a) > 0)` and `(b, s(b) < 0)`, to machine precision.
///
/// Regula falsi with the Illinois modification (the end that stays twice in a row has its slope
/// halved, so that both ends keep moving), which converges superlinearly on the smooth slope near a
/// peak: about ten evaluations where bisection to machine precision took about fifty, each a
/// Hessenberg factorisation (tens of milliseconds at a few thousand states). A step that would
/// leave the bracket or not shrink it is replaced by a bisection step, so the bracket always holds
/// the sign change.
fn slope_zero(
    (mut a, mut sa): (f64, f64),
    (mut b, mut sb): (f64, f64),
    mut slope: impl FnMut(f64) -> Result<f64>,
) -> Result<f64> {
    let mut kept = 0i32; // > 0: `a` was kept that many times in a row, < 0: `b`
    for _ in 0..200 {
        if b - a <= 2.0 * f64::EPSILON * b.abs() {
            break;
        }
        let mut c = b - sb * (b - a) / (sb - sa);
        if !(c > a && c < b && c.is_finite()) {
            c = 0.5 * (a + b);
            if c <= a || c >= b {
                break;
            }
        }
        let sc = slope(c)?;
        if sc > 0.0 {
            a = c;
            sa = sc;
            if kept < 0 {
                kept -= 1;
                sb *= 0.5;
            } else {
                kept = -1;
            }
        } else if sc < 0.0 {
            b = c;
            sb = sc;
            if kept > 0 {
                kept += 1;
                sa *= 0.5;
            } else {
                kept = 1;
            }
        } else {
            return Ok(c);
        }
    }
    Ok(0.5 * (a + b))
}

/// The maximiser of a unimodal `f` on `[a, b]` by golden-section search.
fn golden_section_max(mut a: f64, mut b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = b - ratio * (b - a);
    let mut x2 = a + ratio * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..200 {
        if b - a <= 4.0 * f64::EPSILON * b.abs() {
            break;
        }
        if f1 < f2 {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + ratio * (b - a);
            f2 = f(x2);
        } else {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - ratio * (b - a);
            f1 = f(x1);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::Discretization;
    use crate::convert::test_models::random_stable;
    use crate::statespace::mat;
    use faer::linalg::solvers::Solve;

    fn mass_spring_damper(mass: f64, damp: f64, stiff: f64) -> StateSpace {
        StateSpace::continuous(
            mat(&[&[0.0, 1.0], &[-stiff / mass, -damp / mass]]),
            mat(&[&[0.0], &[1.0 / mass]]),
            mat(&[&[1.0, 0.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap()
    }

    /// A grid large enough to be split over threads, and its peaks, have the same bits on 1, 2 and
    /// 3 threads.
    #[test]
    fn the_frequency_grid_has_the_same_bits_for_any_thread_count() {
        let sys = crate::random::RandomStable::new(60, 2, 2).seed(3).build().unwrap().system;
        let freqs = log_space(0.1, 400.0, 2001);
        assert!(freqs.len() * 60 * 60 >= PARALLEL_WORK_MIN);
        let at = |t: usize| {
            let (r, peaks) = crate::parallel::with_threads(t, || {
                (sys.freq_response(&freqs).unwrap(), resonant_peaks(&sys, 1, 0, &freqs).unwrap())
            });
            let mut bits: Vec<u64> = r.values.iter().flat_map(|z| [z.re.to_bits(), z.im.to_bits()]).collect();
            bits.extend(peaks.iter().flat_map(|p| [p.freq_hz.to_bits(), p.magnitude_db.to_bits()]));
            (bits, peaks.len())
        };
        let one = at(1);
        assert!(one.1 > 1, "the model should have several peaks");
        assert_eq!(one, at(2));
        assert_eq!(one, at(3));
    }

    /// The bracketing regula falsi finds the zero of a smooth slope to a few ulp in far fewer
    /// evaluations than bisection (about 50 to machine precision), and keeps the bracket on a
    /// slope that is nearly flat on one side.
    #[test]
    fn the_slope_zero_is_found_to_machine_precision_in_few_steps() {
        for (f0, a, b, bend) in
            [(129.0, 100.0, 150.0, 1.0), (0.7, 0.5, 0.71, 40.0), (751.3, 700.0, 800.0, 1e-3)]
        {
            let mut count = 0;
            let s = |f: f64| (f0 - f) * (1.0 + bend * (f - a) * (f - a));
            let z = slope_zero((a, s(a)), (b, s(b)), |f| {
                count += 1;
                Ok(s(f))
            })
            .unwrap();
            assert!((z - f0).abs() <= 4.0 * f64::EPSILON * f0, "zero {z} vs {f0}");
            assert!(count <= 25, "{count} evaluations for f0 = {f0}");
        }
    }

    #[test]
    fn the_peak_of_a_second_order_system_is_at_the_damped_resonance() {
        for (mass, damp, stiff) in [(1e-3, 0.126, 395.0), (2.0, 3.0, 5000.0), (1.0, 0.01, 1.0)] {
            let sys = mass_spring_damper(mass, damp, stiff);
            let wn = (stiff / mass).sqrt();
            let zeta = damp / (2.0 * (stiff * mass).sqrt());
            let f_peak = wn * (1.0 - 2.0 * zeta * zeta).sqrt() / (2.0 * PI);
            // |G|max = 1 / (k · 2ζ√(1 − ζ²))
            let g_peak = 1.0 / (stiff * 2.0 * zeta * (1.0 - zeta * zeta).sqrt());
            let grid = log_space(f_peak / 30.0, f_peak * 30.0, 101);
            let peaks = resonant_peaks(&sys, 0, 0, &grid).unwrap();
            assert_eq!(peaks.len(), 1, "{peaks:?}");
            let rel = (peaks[0].freq_hz - f_peak).abs() / f_peak;
            assert!(rel < 1e-9, "peak at {} Hz, expected {f_peak} (rel {rel:e})", peaks[0].freq_hz);
            let g = 10f64.powf(peaks[0].magnitude_db / 20.0);
            assert!((g - g_peak).abs() / g_peak < 1e-12, "{g} vs {g_peak}");
        }
    }

    #[test]
    fn an_overdamped_system_or_a_peak_at_the_grid_edge_is_not_a_peak() {
        let sys = mass_spring_damper(1.0, 3.0, 1.0); // ζ = 1.5
        assert!(resonant_peaks(&sys, 0, 0, &log_space(0.001, 10.0, 200)).unwrap().is_empty());
        let sys = mass_spring_damper(1.0, 0.02, 1.0); // peak at ≈ 0.159 Hz, outside the grid
        assert!(resonant_peaks(&sys, 0, 0, &log_space(1.0, 10.0, 50)).unwrap().is_empty());
        assert!(resonant_peaks(&sys, 1, 0, &log_space(1.0, 10.0, 50)).is_err());
    }

    fn dense_response(sys: &StateSpace, f: f64) -> Mat<c64> {
        let n = sys.order();
        let w = 2.0 * PI * f;
        let lambda = match sys.dt() {
            None => c64::new(0.0, w),
            Some(dt) => c64::new(0.0, w * dt).exp(),
        };
        let m = Mat::from_fn(n, n, |i, j| {
            let h = c64::new(-sys.a()[(i, j)], 0.0);
            if i == j { h + lambda } else { h }
        });
        let b = Mat::from_fn(n, sys.n_inputs(), |i, j| c64::new(sys.b()[(i, j)], 0.0));
        let c = Mat::from_fn(sys.n_outputs(), n, |i, j| c64::new(sys.c()[(i, j)], 0.0));
        let d = Mat::from_fn(sys.n_outputs(), sys.n_inputs(), |i, j| c64::new(sys.d()[(i, j)], 0.0));
        let x = m.partial_piv_lu().solve(&b);
        d + c * x
    }

    #[test]
    fn hessenberg_path_equals_a_dense_complex_solve() {
        for seed in 0..6u64 {
            let dt = 1e-3;
            let cont = random_stable(20, 3, 2, dt, (0.005, 1.0), 1.5, seed);
            let disc = cont.c2d(dt, Discretization::Zoh).unwrap();
            let grid = log_space(0.1, 499.0, 57);
            for sys in [&cont, &disc] {
                let resp = sys.freq_response(&grid).unwrap();
                for (k, &f) in grid.iter().enumerate() {
                    let dense = dense_response(sys, f);
                    let scale = (0..2)
                        .flat_map(|o| (0..3).map(move |i| (o, i)))
                        .map(|(o, i)| dense[(o, i)].norm())
                        .fold(0.0, f64::max);
                    for o in 0..2 {
                        for i in 0..3 {
                            let err = (resp.value(k, o, i) - dense[(o, i)]).norm();
                            assert!(err < 1e-10 * scale, "seed {seed}, {f} Hz, ({o},{i}): err {err:e}");
                        }
                    }
                }
            }
        }
    }

    /// At an order with the blocked Hessenberg reduction, the response equals the dense solve, and
    /// a second evaluation and the peak search (which reuse the model's kept Hessenberg form) give
    /// the same bits as the first.
    #[test]
    fn the_kept_hessenberg_form_at_a_blocked_order_equals_a_dense_solve() {
        let dt = 1e-3;
        let sys = random_stable(160, 2, 2, dt, (0.005, 1.0), 1.5, 3).c2d(dt, Discretization::Zoh).unwrap();
        let grid = log_space(0.1, 499.0, 23);
        let first = sys.freq_response(&grid).unwrap();
        for (k, &f) in grid.iter().enumerate() {
            let dense = dense_response(&sys, f);
            let scale = dense.norm_max();
            for o in 0..2 {
                for i in 0..2 {
                    let err = (first.value(k, o, i) - dense[(o, i)]).norm();
                    assert!(err < 1e-10 * scale, "{f} Hz, ({o},{i}): err {err:e}");
                }
            }
        }
        let again = sys.clone().freq_response(&grid).unwrap();
        assert_eq!(first, again);
        let fresh =
            StateSpace::new(sys.a().clone(), sys.b().clone(), sys.c().clone(), sys.d().clone(), sys.dt())
                .unwrap();
        assert_eq!(resonant_peaks(&sys, 0, 0, &grid).unwrap(), resonant_peaks(&fresh, 0, 0, &grid).unwrap());
    }

    #[test]
    fn a_zoh_discretisation_matches_the_continuous_response_at_low_frequency() {
        let wn = 2.0 * PI * 50.0;
        let sys = mass_spring_damper(1.0, 2.0 * 0.05 * wn, wn * wn);
        let dt = 1e-4;
        let disc = sys.c2d(dt, Discretization::Zoh).unwrap();
        let grid = log_space(0.1, 20.0, 40);
        let (rc, rd) = (sys.freq_response(&grid).unwrap(), disc.freq_response(&grid).unwrap());
        for (k, &f) in grid.iter().enumerate() {
            let (gc, gd) = (rc.value(k, 0, 0), rd.value(k, 0, 0));
            // ZOH ≈ a half-sample delay: relative error ≈ ωT/2.
            let rel = (gc - gd).norm() / gc.norm();
            assert!(rel < 2.0 * PI * f * dt, "{f} Hz: relative difference {rel:e}");
        }
        // and the DC gains agree exactly
        let dc = disc.freq_response(&[0.0]).unwrap().value(0, 0, 0);
        assert!((dc.re - 1.0 / (wn * wn)).abs() < 1e-12 / (wn * wn) && dc.im.abs() < 1e-20);
    }

    #[test]
    fn the_unwrapped_phase_of_four_poles_goes_to_minus_360() {
        // (s + 1)(s + 3)(s² + 2 s + 100), poles at 1, 3 rad/s and a pair at 10 rad/s
        let a = mat(&[
            &[-1.0, 1.0, 0.0, 0.0],
            &[0.0, -3.0, 1.0, 0.0],
            &[0.0, 0.0, 0.0, 1.0],
            &[0.0, 0.0, -100.0, -2.0],
        ]);
        let sys = StateSpace::continuous(
            a,
            mat(&[&[0.0], &[0.0], &[0.0], &[300.0]]),
            mat(&[&[1.0, 0.0, 0.0, 0.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap();
        let resp = sys.freq_response(&log_space(1e-5, 1e3, 300)).unwrap();
        let phase = resp.phase_deg(0, 0);
        assert!(phase[0].abs() < 0.01, "{}", phase[0]);
        assert!((phase[299] + 360.0).abs() < 0.5, "phase at 1 kHz: {}", phase[299]);
        assert!(
            phase.windows(2).all(|w| w[1] <= w[0] + 1e-9),
            "phase of a minimum-phase all-pole system decreases"
        );
        // normalised to DC: 0 dB at the lowest frequency (DC gain 300/300 = 1 here, so also unchanged)
        let norm = resp.normalized_to_dc(&sys).unwrap();
        assert!(norm.magnitude_db(0, 0)[0].abs() < 1e-4);
        assert!(resp.magnitude_db(0, 0)[299] < -150.0);
    }

    #[test]
    fn normalisation_makes_every_channel_start_at_zero_db() {
        let sys = random_stable(6, 2, 2, 1e-3, (0.01, 1.0), 1.0, 7);
        let resp = sys.freq_response(&[0.0, 1e-3]).unwrap().normalized_to_dc(&sys).unwrap();
        for o in 0..2 {
            for i in 0..2 {
                assert!((resp.value(0, o, i) - c64::new(1.0, 0.0)).norm() < 1e-12);
            }
        }
        assert!(sys.freq_response(&[1.0, f64::NAN]).unwrap_err().to_string().contains("frequency 1"));
    }

    #[test]
    fn grids() {
        let g = log_space(1.0, 1000.0, 4);
        assert_eq!(g.len(), 4);
        assert_eq!((g[0], g[3]), (1.0, 1000.0));
        assert!((g[1] - 10.0).abs() < 1e-12 && (g[2] - 100.0).abs() < 1e-12);
        assert_eq!(lin_space(0.0, 1.0, 3), vec![0.0, 0.5, 1.0]);
        assert!(log_space(1.0, 2.0, 0).is_empty());
    }

    #[test]
    fn a_static_gain_has_a_flat_response() {
        let sys =
            StateSpace::continuous(Mat::zeros(0, 0), Mat::zeros(0, 1), Mat::zeros(1, 0), mat(&[&[-2.0]]))
                .unwrap();
        let resp = sys.freq_response(&[1.0, 10.0]).unwrap();
        assert_eq!(resp.value(1, 0, 0), c64::new(-2.0, 0.0));
        assert!((resp.phase_deg(0, 0)[0] - 180.0).abs() < 1e-12);
    }
}
