//! Random stable discrete-time systems with known poles, and the signals to excite them
//! (MATLAB's `drss` and the input half of `lsim`).
//!
//! # The system
//!
//! A test of an identification method needs a system whose answer is known exactly. We choose the
//! poles first and build a realisation around them:
//!
//! 1. **Poles.** `⌊n/2⌋` complex-conjugate pairs `z = r e^{±jθ}` with the radius `r` uniform in
//!    `[r_min, r_max]` and the angle `θ` uniform in `(0.05π, 0.95π)`, plus one real pole
//!    `z = r` (radius uniform in the same band) when `n` is odd. Keeping `θ` away from `0` and `π`
//!    keeps every pair a genuine oscillation, well separated from its conjugate, so that a pole
//!    error of an identified model is a well-defined number; `r_max < 1` makes the system stable
//!    with a margin, `r_min > 0` keeps every mode visible in a finite record.
//! 2. **Modal form.** `M = blockdiag(M₁, …)` with the real 2×2 block
//!
//!    ```text
//!    [  r cos θ   r sin θ ]      eigenvalues  r cos θ ± j r sin θ = r e^{±jθ}
//!    [ −r sin θ   r cos θ ]
//!    ```
//!
//!    for each pair and the 1×1 block `r` for the real pole.
//! 3. **A similarity that hides the structure.** `A = T M T⁻¹` has the same eigenvalues as `M`
//!    for any invertible `T`. A random `T` could be nearly singular, and then the computed
//!    eigenvalues of `A` would move away from the chosen ones by up to `κ(T)·ε‖M‖` (Bauer–Fike). We
//!    take `T = Q Σ` with `Q` the orthogonal factor of a standard-normal matrix (Householder QR)
//!    and `Σ = diag(σᵢ)`, `σᵢ` uniform in `[0.5, 2]`, so `κ₂(T) = max σ / min σ ≤ 4`. Then
//!    `T⁻¹ = Σ⁻¹ Qᵀ` needs no inversion: `A = Q (Σ M Σ⁻¹) Qᵀ`, where `(Σ M Σ⁻¹)ᵢⱼ = σᵢ Mᵢⱼ / σⱼ`.
//! 4. **B, C, D** are standard normal (`D = 0` without feedthrough). With random `B` and `C` the
//!    system is controllable and observable with probability one, so the order is exactly `n`.
//!
//! The random numbers are drawn from one `Xoshiro256PlusPlus` seeded with the seed, in a fixed
//! order: the poles (pair by pair: radius, angle; then the real pole's radius), the normal matrix
//! of `Q` (row by row), the `σᵢ`, then `B`, `C`, `D` (row by row). `D` is drawn even without
//! feedthrough, so `--no-feedthrough` changes nothing but `D`. Every operation is a plain scalar
//! loop (no SIMD kernels, no fused multiply-add), so the same seed gives the same bits on every
//! machine.
//!
//! # The signals
//!
//! [`input_signal`] draws the excitation: standard-normal white noise, or a random binary signal
//! (`±1`, each sample and input an independent fair sign), the classic persistently exciting
//! inputs of subspace identification. [`add_output_noise`] adds measurement noise scaled to each
//! output: `y_j ← y_j + ρ · std(y_j) · e_j` with `e_j` standard-normal white and `std` the
//! population standard deviation of the clean output, so `ρ` is the noise-to-signal ratio of
//! standard deviations (`ρ = 0.1` is a signal-to-noise ratio of 20 dB).

use crate::statespace::StateSpace;
use faer::{Mat, MatRef, c64};
use rand::SeedableRng;
use rand::distr::Open01;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// The smallest and largest angle of a complex pole pair, as fractions of π.
pub const ANGLE_BAND: (f64, f64) = (0.05, 0.95);

/// The default band of pole radii.
pub const DEFAULT_RADIUS: (f64, f64) = (0.5, 0.95);

/// The default sample time in seconds (1 kHz).
pub const DEFAULT_DT: f64 = 1e-3;

/// Everything that can be wrong with a request for a random system or signal.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RandomError {
    /// Zero states.
    #[error("the number of states must be at least 1, got 0")]
    NoStates,
    /// Zero inputs.
    #[error("the number of inputs must be at least 1, got 0")]
    NoInputs,
    /// Zero outputs.
    #[error("the number of outputs must be at least 1, got 0")]
    NoOutputs,
    /// A radius band that is not `0 < min ≤ max < 1`.
    #[error(
        "the pole radius band must satisfy 0 < min <= max < 1 (a stable system), got min {min}, max {max}"
    )]
    Radius {
        /// The smallest radius asked for.
        min: f64,
        /// The largest radius asked for.
        max: f64,
    },
    /// A sample time that is not a positive finite number.
    #[error("the sample time must be a positive finite number of seconds, got {0}")]
    SampleTime(f64),
    /// A relative noise level that is negative or not finite.
    #[error("the relative noise level must be a finite number >= 0, got {0}")]
    NoiseLevel(f64),
    /// The noise matrix does not fit the output record.
    #[error("the output record has {0} samples; noise needs at least 1")]
    EmptyRecord(usize),
}

/// A random stable system and the poles it was built from.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomSystem {
    /// The discrete-time model.
    pub system: StateSpace,
    /// The exact poles (eigenvalues of `A` up to rounding): each pair as `r e^{+jθ}, r e^{−jθ}`, in
    /// the order drawn, then the real pole if the order is odd.
    pub poles: Vec<c64>,
}

/// The settings of a random stable system; [`RandomStable::build`] validates them and draws it.
///
/// ```
/// let drawn = lti::random::RandomStable::new(4, 1, 1).seed(7).radius(0.6, 0.9).build().unwrap();
/// assert_eq!(drawn.system.order(), 4);
/// assert!(drawn.poles.iter().all(|z| z.norm() > 0.6 - 1e-15 && z.norm() < 0.9 + 1e-15));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct RandomStable {
    states: usize,
    inputs: usize,
    outputs: usize,
    radius: (f64, f64),
    dt: f64,
    feedthrough: bool,
    seed: u64,
}

impl RandomStable {
    /// `states` states, `inputs` inputs, `outputs` outputs; radius band 0.5–0.95, `dt` = 1 ms,
    /// with feedthrough, seed 0.
    pub fn new(states: usize, inputs: usize, outputs: usize) -> Self {
        Self { states, inputs, outputs, radius: DEFAULT_RADIUS, dt: DEFAULT_DT, feedthrough: true, seed: 0 }
    }

    /// The seed of the random numbers.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The band `[min, max]` of the pole radii (`0 < min ≤ max < 1`).
    pub fn radius(mut self, min: f64, max: f64) -> Self {
        self.radius = (min, max);
        self
    }

    /// The sample time in seconds.
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    /// Whether `D` is random (`true`) or zero.
    pub fn feedthrough(mut self, feedthrough: bool) -> Self {
        self.feedthrough = feedthrough;
        self
    }

    /// Checks the settings without drawing anything.
    pub fn validate(&self) -> Result<(), RandomError> {
        if self.states == 0 {
            return Err(RandomError::NoStates);
        }
        if self.inputs == 0 {
            return Err(RandomError::NoInputs);
        }
        if self.outputs == 0 {
            return Err(RandomError::NoOutputs);
        }
        let (min, max) = self.radius;
        // Written so that NaN fails too.
        if !(min > 0.0 && min <= max && max < 1.0) {
            return Err(RandomError::Radius { min, max });
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(RandomError::SampleTime(self.dt));
        }
        Ok(())
    }

    /// Draws the system (see the module documentation for the construction and the draw order).
    pub fn build(&self) -> Result<RandomSystem, RandomError> {
        self.validate()?;
        let (n, m, p) = (self.states, self.inputs, self.outputs);
        let (r_min, r_max) = self.radius;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);

        // 1, 2: the poles and the modal matrix M (row-major).
        let mut poles = Vec::with_capacity(n);
        let mut modal = vec![0.0; n * n];
        for k in 0..n / 2 {
            let r = uniform(&mut rng, r_min, r_max);
            let theta = uniform(&mut rng, ANGLE_BAND.0, ANGLE_BAND.1) * PI;
            let (re, im) = (r * theta.cos(), r * theta.sin());
            let i = 2 * k;
            modal[i * n + i] = re;
            modal[i * n + i + 1] = im;
            modal[(i + 1) * n + i] = -im;
            modal[(i + 1) * n + i + 1] = re;
            poles.push(c64::new(re, im));
            poles.push(c64::new(re, -im));
        }
        if n % 2 == 1 {
            let r = uniform(&mut rng, r_min, r_max);
            modal[(n - 1) * n + (n - 1)] = r;
            poles.push(c64::new(r, 0.0));
        }

        // 3: T = Q Σ, A = Q (Σ M Σ⁻¹) Qᵀ.
        let gaussian: Vec<f64> = (0..n * n).map(|_| StandardNormal.sample(&mut rng)).collect();
        let q = orthogonal_factor(&gaussian, n);
        let sigma: Vec<f64> = (0..n).map(|_| uniform(&mut rng, 0.5, 2.0)).collect();
        let scaled: Vec<f64> = (0..n * n).map(|ij| sigma[ij / n] * modal[ij] / sigma[ij % n]).collect();
        let qm = mul_block_diagonal(&q, &scaled, n);
        let a = mul_transposed(&qm, &q, n);
        let a = Mat::from_fn(n, n, |i, j| a[i * n + j]);

        // 4: B, C, D.
        let mut normal = |rows: usize, cols: usize| -> Mat<f64> {
            let v: Vec<f64> = (0..rows * cols).map(|_| StandardNormal.sample(&mut rng)).collect();
            Mat::from_fn(rows, cols, |i, j| v[i * cols + j])
        };
        let b = normal(n, m);
        let c = normal(p, n);
        let mut d = normal(p, m);
        if !self.feedthrough {
            d = Mat::zeros(p, m);
        }
        let system = StateSpace::discrete(a, b, c, d, self.dt)
            .expect("finite matrices of consistent sizes and a positive dt make a valid model");
        Ok(RandomSystem { system, poles })
    }
}

/// A number uniform in the open interval `(lo, hi)` (for `lo < hi`; `lo` when they are equal).
fn uniform(rng: &mut Xoshiro256PlusPlus, lo: f64, hi: f64) -> f64 {
    let u: f64 = Open01.sample(rng);
    lo + (hi - lo) * u
}

// The three O(n³) steps below (the orthogonal factor, `Q (Σ M Σ⁻¹)` and `(…) Qᵀ`) give the bits
// of the plain scalar loops they replaced (kept in the tests as `reference`): every entry is the
// same sequence of IEEE operations in the same order (sums from −0.0, as `Iterator::sum`, in
// ascending index order; no fused multiply-add). Only the order in which *independent* entries are
// computed changed, so that the loops stream through cache-sized blocks and run over contiguous
// memory (which the compiler vectorises) instead of striding through 72 MB at n = 3000.

/// `Q Y` for row-major `n × n` matrices where `Y` has at most a few nonzeros a row (the scaled
/// modal matrix): the terms `Q_ik · 0` that a dense product would add change nothing (a sum that
/// starts at +0.0 never becomes −0.0), so they are skipped: O(n²) instead of O(n³).
fn mul_block_diagonal(q: &[f64], y: &[f64], n: usize) -> Vec<f64> {
    let nonzeros: Vec<Vec<(usize, f64)>> = (0..n)
        .map(|k| (0..n).filter(|&j| y[k * n + j] != 0.0).map(|j| (j, y[k * n + j])).collect())
        .collect();
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        let row = &mut out[i * n..(i + 1) * n];
        for (k, entries) in nonzeros.iter().enumerate() {
            let qik = q[i * n + k];
            for &(j, ykj) in entries {
                row[j] += qik * ykj;
            }
        }
    }
    out
}

/// `X Qᵀ` for row-major `n × n` matrices: entry `(i, j)` is `Σ_k X_ik Q_jk`, summed from −0.0 in
/// ascending `k`, in blocks of `k` (outermost, ascending) and `j` so that a block of `Qᵀ` stays in
/// cache while every row of `X` passes it.
fn mul_transposed(x: &[f64], q: &[f64], n: usize) -> Vec<f64> {
    const KB: usize = 64;
    const JB: usize = 512;
    let mut qt = vec![0.0; n * n];
    for j in 0..n {
        for k in 0..n {
            qt[k * n + j] = q[j * n + k];
        }
    }
    let mut out = vec![-0.0; n * n];
    for k0 in (0..n).step_by(KB) {
        let k1 = (k0 + KB).min(n);
        for j0 in (0..n).step_by(JB) {
            let j1 = (j0 + JB).min(n);
            for i in 0..n {
                let row = &mut out[i * n + j0..i * n + j1];
                for k in k0..k1 {
                    let xik = x[i * n + k];
                    for (o, t) in row.iter_mut().zip(&qt[k * n + j0..k * n + j1]) {
                        *o += xik * t;
                    }
                }
            }
        }
    }
    out
}

/// The orthogonal factor `Q` of `G = Q R` (row-major `n × n`) by Householder reflections:
/// `Q = H₁ H₂ ⋯ Hₙ₋₁` with `Hₖ = I − 2 v vᵀ / (vᵀv)` zeroing column `k` of `R` below the diagonal.
/// A column that is already zero is skipped (`Hₖ = I`), so `Q` is orthogonal for any `G`.
///
/// Column `j` of `R` meets the reflectors `H₁, …` in order, and row `i` of `Q` too, but columns
/// (rows) are independent of each other: `R` is reduced a panel of columns at a time (each panel
/// first receives every earlier reflector, then makes its own), and `Q` is built a block of rows at
/// a time (each block receives all the reflectors), each panel or block held transposed so that the
/// innermost loop runs over its contiguous columns.
fn orthogonal_factor(g: &[f64], n: usize) -> Vec<f64> {
    const PANEL: usize = 32;
    // reflector k: (v[k..n], vᵀv), or None when skipped
    let mut reflectors: Vec<Option<(Vec<f64>, f64)>> = Vec::with_capacity(n.saturating_sub(1));
    let mut panel = vec![0.0; n * PANEL];
    let mut dots = [0.0; PANEL];
    // applies reflector k (v = v[k..n]) to the first `width` columns of a transposed block (row l
    // of the block at l·PANEL), only to its columns `from..width`
    let apply =
        |block: &mut [f64], k: usize, v: &[f64], vv: f64, from: usize, width: usize, dots: &mut [f64]| {
            let d = &mut dots[from..width];
            d.fill(-0.0);
            for (l, &vl) in (k..n).zip(v) {
                for (dc, x) in d.iter_mut().zip(&block[l * PANEL + from..l * PANEL + width]) {
                    *dc += vl * x;
                }
            }
            for dc in d.iter_mut() {
                *dc = 2.0 * *dc / vv;
            }
            for (l, &vl) in (k..n).zip(v) {
                for (x, s) in block[l * PANEL + from..l * PANEL + width].iter_mut().zip(d.iter()) {
                    *x -= s * vl;
                }
            }
        };
    let last = n.saturating_sub(1); // reflectors 0..n−1 come from columns 0..n−1
    for p0 in (0..last).step_by(PANEL) {
        let width = PANEL.min(last - p0);
        for i in 0..n {
            panel[i * PANEL..i * PANEL + width].copy_from_slice(&g[i * n + p0..i * n + p0 + width]);
        }
        for (k, refl) in reflectors.iter().enumerate() {
            if let Some((v, vv)) = refl {
                apply(&mut panel, k, v, *vv, 0, width, &mut dots);
            }
        }
        for c in 0..width {
            let k = p0 + c;
            let norm = (k..n).map(|i| panel[i * PANEL + c] * panel[i * PANEL + c]).sum::<f64>().sqrt();
            if norm == 0.0 {
                reflectors.push(None);
                continue;
            }
            // α = −sign(x₀)‖x‖ avoids cancellation in v₀ = x₀ − α.
            let alpha = if panel[k * PANEL + c] >= 0.0 { -norm } else { norm };
            let mut v: Vec<f64> = (k..n).map(|i| panel[i * PANEL + c]).collect();
            v[0] -= alpha;
            let vv = v.iter().map(|x| x * x).sum::<f64>();
            if vv == 0.0 {
                reflectors.push(None);
                continue;
            }
            // the column itself is not needed again; the later columns of the panel are
            apply(&mut panel, k, &v, vv, c + 1, width, &mut dots);
            reflectors.push(Some((v, vv)));
        }
    }
    // Q = I H₁ H₂ ⋯, a block of rows at a time (transposed: block[l·PANEL + r] = Q[i0 + r][l])
    let mut q = vec![0.0; n * n];
    let mut block = vec![0.0; n * PANEL];
    for i0 in (0..n).step_by(PANEL) {
        let rows = PANEL.min(n - i0);
        block.fill(0.0);
        for r in 0..rows {
            block[(i0 + r) * PANEL + r] = 1.0;
        }
        for (k, refl) in reflectors.iter().enumerate() {
            if let Some((v, vv)) = refl {
                apply(&mut block, k, v, *vv, 0, rows, &mut dots);
            }
        }
        for r in 0..rows {
            for l in 0..n {
                q[(i0 + r) * n + l] = block[l * PANEL + r];
            }
        }
    }
    q
}

/// The kind of excitation drawn by [`input_signal`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputSignal {
    /// Standard-normal white noise (mean 0, variance 1).
    White,
    /// Random binary signal: each sample `+1` or `−1` with probability ½, independently.
    Binary,
}

/// `samples × inputs` of the excitation `kind`, from a `Xoshiro256PlusPlus` seeded with `seed`,
/// drawn sample by sample (row by row), so a longer record starts with the shorter one.
pub fn input_signal(kind: InputSignal, samples: usize, inputs: usize, seed: u64) -> Mat<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut values = vec![0.0; samples * inputs];
    match kind {
        InputSignal::White => values.iter_mut().for_each(|v| *v = StandardNormal.sample(&mut rng)),
        InputSignal::Binary => values.iter_mut().for_each(|v| {
            let bit: bool = rand::RngExt::random(&mut rng);
            *v = if bit { 1.0 } else { -1.0 };
        }),
    }
    Mat::from_fn(samples, inputs, |i, j| values[i * inputs + j])
}

/// The population standard deviation of each column of `y`.
pub fn column_std(y: MatRef<'_, f64>) -> Vec<f64> {
    let n = y.nrows() as f64;
    (0..y.ncols())
        .map(|j| {
            let col = y.col(j);
            let mean = col.iter().sum::<f64>() / n;
            (col.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
        })
        .collect()
}

/// Adds `relative · std(y_j) · e_j` to each output column `y_j` (`e` standard-normal white from a
/// `Xoshiro256PlusPlus` seeded with `seed`, drawn sample by sample). Returns the standard deviation
/// of the noise added to each output. `relative = 0` leaves `y` untouched.
pub fn add_output_noise(y: &mut Mat<f64>, relative: f64, seed: u64) -> Result<Vec<f64>, RandomError> {
    if !(relative.is_finite() && relative >= 0.0) {
        return Err(RandomError::NoiseLevel(relative));
    }
    if relative == 0.0 {
        return Ok(vec![0.0; y.ncols()]);
    }
    if y.nrows() == 0 {
        return Err(RandomError::EmptyRecord(0));
    }
    let scale: Vec<f64> = column_std(y.as_ref()).into_iter().map(|s| relative * s).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for i in 0..y.nrows() {
        for (j, s) in scale.iter().enumerate() {
            let e: f64 = StandardNormal.sample(&mut rng);
            y[(i, j)] += s * e;
        }
    }
    Ok(scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poles::eigenvalues;

    /// The plain scalar loops the blocked ones replaced, for the bit-for-bit comparison.
    mod reference {
        /// `rows × inner` times `inner × cols`, all row-major, by plain loops (bitwise reproducible).
        pub(super) fn mul(x: &[f64], y: &[f64], rows: usize, inner: usize, cols: usize) -> Vec<f64> {
            let mut out = vec![0.0; rows * cols];
            for i in 0..rows {
                for k in 0..inner {
                    let xik = x[i * inner + k];
                    for j in 0..cols {
                        out[i * cols + j] += xik * y[k * cols + j];
                    }
                }
            }
            out
        }

        /// The orthogonal factor `Q` of `G = Q R` (row-major `n × n`) by Householder reflections:
        /// `Q = H₁ H₂ ⋯ Hₙ₋₁` with `Hₖ = I − 2 v vᵀ / (vᵀv)` zeroing column `k` of `R` below the diagonal.
        /// A column that is already zero is skipped (`Hₖ = I`), so `Q` is orthogonal for any `G`.
        pub(super) fn orthogonal_factor(g: &[f64], n: usize) -> Vec<f64> {
            let mut r = g.to_vec();
            let mut q = vec![0.0; n * n];
            for i in 0..n {
                q[i * n + i] = 1.0;
            }
            let mut v = vec![0.0; n];
            for k in 0..n.saturating_sub(1) {
                let norm = (k..n).map(|i| r[i * n + k] * r[i * n + k]).sum::<f64>().sqrt();
                if norm == 0.0 {
                    continue;
                }
                // α = −sign(x₀)‖x‖ avoids cancellation in v₀ = x₀ − α.
                let alpha = if r[k * n + k] >= 0.0 { -norm } else { norm };
                for i in k..n {
                    v[i] = r[i * n + k];
                }
                v[k] -= alpha;
                let vv = (k..n).map(|i| v[i] * v[i]).sum::<f64>();
                if vv == 0.0 {
                    continue;
                }
                // R ← Hₖ R on rows k.., columns k...
                for j in k..n {
                    let s = 2.0 * (k..n).map(|i| v[i] * r[i * n + j]).sum::<f64>() / vv;
                    for i in k..n {
                        r[i * n + j] -= s * v[i];
                    }
                }
                // Q ← Q Hₖ on columns k...
                for i in 0..n {
                    let s = 2.0 * (k..n).map(|l| q[i * n + l] * v[l]).sum::<f64>() / vv;
                    for l in k..n {
                        q[i * n + l] -= s * v[l];
                    }
                }
            }
            q
        }
    }

    /// The blocked, vectorised steps give every bit of the plain loops they replaced (so a seed
    /// still makes the model it made before, and the reference data in data/ stay valid).
    #[test]
    fn the_blocked_construction_gives_the_bits_of_the_plain_loops() {
        use rand::rngs::StdRng;
        use rand::{RngExt, SeedableRng};
        let mut rng = StdRng::seed_from_u64(17);
        for n in [1, 2, 3, 5, 31, 32, 33, 64, 65, 97, 130] {
            let g: Vec<f64> = (0..n * n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let q = orthogonal_factor(&g, n);
            let q_ref = reference::orthogonal_factor(&g, n);
            assert!(q.iter().zip(&q_ref).all(|(x, y)| x.to_bits() == y.to_bits()), "Q differs at n = {n}");
            // a block-diagonal Y like the scaled modal matrix
            let y: Vec<f64> = (0..n * n)
                .map(|ij| if (ij / n) / 2 == (ij % n) / 2 { rng.random_range(-1.0..1.0) } else { 0.0 })
                .collect();
            let qm = mul_block_diagonal(&q, &y, n);
            assert!(qm.iter().zip(&reference::mul(&q, &y, n, n, n)).all(|(x, y)| x.to_bits() == y.to_bits()));
            let a = mul_transposed(&qm, &q, n);
            for i in 0..n {
                for j in 0..n {
                    let want = (0..n).map(|k| qm[i * n + k] * q[j * n + k]).sum::<f64>();
                    assert_eq!(a[i * n + j].to_bits(), want.to_bits(), "A[{i}][{j}] differs at n = {n}");
                }
            }
        }
        // a zero column is skipped as before
        let mut g: Vec<f64> = (0..36).map(|k| (k as f64).sin()).collect();
        for i in 0..6 {
            g[i * 6 + 2] = 0.0;
        }
        let (q, q_ref) = (orthogonal_factor(&g, 6), reference::orthogonal_factor(&g, 6));
        assert!(q.iter().zip(&q_ref).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    /// The largest distance from a computed eigenvalue to its nearest recorded pole, and back.
    fn pole_distance(computed: &[c64], recorded: &[c64]) -> f64 {
        let one_way = |x: &[c64], y: &[c64]| {
            x.iter()
                .map(|a| y.iter().map(|b| (a - b).norm()).fold(f64::INFINITY, f64::min))
                .fold(0.0, f64::max)
        };
        one_way(computed, recorded).max(one_way(recorded, computed))
    }

    #[test]
    fn the_eigenvalues_of_a_are_the_recorded_poles() {
        for (n, m, p, seed) in [(1, 1, 1, 1), (4, 1, 1, 2), (7, 2, 3, 3), (48, 1, 1, 4)] {
            let drawn = RandomStable::new(n, m, p).seed(seed).build().unwrap();
            let eig = eigenvalues(drawn.system.a().as_ref()).unwrap();
            assert_eq!(drawn.poles.len(), n);
            let err = pole_distance(&eig, &drawn.poles);
            assert!(err < 1e-12, "n = {n}: {err}");
            assert_eq!((drawn.system.n_inputs(), drawn.system.n_outputs()), (m, p));
            assert_eq!(drawn.system.dt(), Some(DEFAULT_DT));
        }
    }

    #[test]
    fn poles_lie_in_the_radius_and_angle_bands_and_come_in_pairs() {
        let drawn = RandomStable::new(9, 1, 1).seed(11).radius(0.8, 0.98).build().unwrap();
        for z in &drawn.poles {
            assert!(z.norm() >= 0.8 - 1e-15 && z.norm() <= 0.98 + 1e-15, "{z:?}");
        }
        for pair in drawn.poles[..8].chunks(2) {
            assert_eq!(pair[0], pair[1].conj());
            let theta = pair[0].im.atan2(pair[0].re) / PI;
            assert!(theta > ANGLE_BAND.0 && theta < ANGLE_BAND.1, "{theta}");
        }
        assert_eq!(drawn.poles[8].im, 0.0);
        assert!(drawn.poles[8].re > 0.0);
        // A band of width zero puts every pole on one circle.
        let ring = RandomStable::new(4, 1, 1).radius(0.9, 0.9).build().unwrap();
        assert!(ring.poles.iter().all(|z| (z.norm() - 0.9).abs() < 1e-15));
    }

    #[test]
    fn the_same_seed_gives_the_same_bits_and_another_seed_another_system() {
        let one = RandomStable::new(6, 2, 2).seed(5).build().unwrap();
        let two = RandomStable::new(6, 2, 2).seed(5).build().unwrap();
        assert_eq!(one, two);
        let other = RandomStable::new(6, 2, 2).seed(6).build().unwrap();
        assert_ne!(one.poles, other.poles);
    }

    #[test]
    fn without_feedthrough_only_d_changes() {
        let with = RandomStable::new(5, 2, 3).seed(9).build().unwrap().system;
        let without = RandomStable::new(5, 2, 3).seed(9).feedthrough(false).build().unwrap().system;
        assert_eq!(with.a(), without.a());
        assert_eq!(with.b(), without.b());
        assert_eq!(with.c(), without.c());
        assert!(with.d().norm_max() > 0.0);
        assert_eq!(without.d().norm_max(), 0.0);
    }

    #[test]
    fn the_householder_factor_is_orthogonal() {
        let n = 30;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let g: Vec<f64> = (0..n * n).map(|_| StandardNormal.sample(&mut rng)).collect();
        let q = orthogonal_factor(&g, n);
        let mut qt = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                qt[j * n + i] = q[i * n + j];
            }
        }
        let qtq = reference::mul(&qt, &q, n, n, n);
        for i in 0..n {
            for j in 0..n {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((qtq[i * n + j] - want).abs() < 1e-13, "({i},{j}) {}", qtq[i * n + j]);
            }
        }
        // Qᵀ G is upper triangular (it is R).
        let r = reference::mul(&qt, &g, n, n, n);
        for i in 0..n {
            for j in 0..i {
                assert!(r[i * n + j].abs() < 1e-12, "R({i},{j}) = {}", r[i * n + j]);
            }
        }
        // A zero matrix (every column already reduced) still gives an orthogonal factor: I.
        assert_eq!(orthogonal_factor(&[0.0; 4], 2), vec![1.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn bad_settings_are_named() {
        let cases = [
            (RandomStable::new(0, 1, 1), RandomError::NoStates),
            (RandomStable::new(2, 0, 1), RandomError::NoInputs),
            (RandomStable::new(2, 1, 0), RandomError::NoOutputs),
            (RandomStable::new(2, 1, 1).radius(0.5, 1.2), RandomError::Radius { min: 0.5, max: 1.2 }),
            (RandomStable::new(2, 1, 1).radius(0.5, 1.0), RandomError::Radius { min: 0.5, max: 1.0 }),
            (RandomStable::new(2, 1, 1).radius(0.0, 0.5), RandomError::Radius { min: 0.0, max: 0.5 }),
            (RandomStable::new(2, 1, 1).radius(0.9, 0.5), RandomError::Radius { min: 0.9, max: 0.5 }),
            (RandomStable::new(2, 1, 1).dt(0.0), RandomError::SampleTime(0.0)),
        ];
        for (settings, want) in cases {
            assert_eq!(settings.build().unwrap_err(), want);
        }
        assert!(RandomStable::new(2, 1, 1).radius(f64::NAN, 0.5).build().is_err());
        assert!(RandomStable::new(2, 1, 1).dt(f64::INFINITY).build().is_err());
        assert!(RandomError::Radius { min: 0.5, max: 1.2 }.to_string().contains("max 1.2"));
    }

    #[test]
    fn white_input_has_unit_variance_and_binary_input_is_plus_minus_one() {
        let u = input_signal(InputSignal::White, 100_000, 2, 1);
        assert_eq!((u.nrows(), u.ncols()), (100_000, 2));
        for (j, s) in column_std(u.as_ref()).iter().enumerate() {
            let mean = u.col(j).iter().sum::<f64>() / 1e5;
            // Standard errors: 1/√N = 0.003 for the mean, 1/√(2N) = 0.0022 for the std.
            assert!(mean.abs() < 0.015 && (s - 1.0).abs() < 0.012, "{mean} {s}");
        }
        let b = input_signal(InputSignal::Binary, 10_000, 3, 1);
        assert!(b.col_iter().all(|c| c.iter().all(|v| *v == 1.0 || *v == -1.0)));
        let plus = b.col(0).iter().filter(|v| **v > 0.0).count();
        assert!((plus as f64 / 1e4 - 0.5).abs() < 0.025, "{plus}");
        // A longer record begins with the shorter one; the seed decides.
        let short = input_signal(InputSignal::White, 10, 2, 1);
        assert!((0..10).all(|i| (0..2).all(|j| short[(i, j)] == u[(i, j)])));
        assert_ne!(input_signal(InputSignal::White, 10, 2, 2), short);
    }

    #[test]
    fn output_noise_has_the_asked_ratio_per_output() {
        let mut y =
            Mat::from_fn(50_000, 2, |i, j| ((i as f64) * 0.01).sin() * if j == 0 { 1.0 } else { 5.0 });
        let clean = y.clone();
        let sd = add_output_noise(&mut y, 0.1, 3).unwrap();
        let clean_sd = column_std(clean.as_ref());
        for j in 0..2 {
            assert!((sd[j] - 0.1 * clean_sd[j]).abs() < 1e-15 * clean_sd[j].max(1.0));
            let diff = Mat::from_fn(y.nrows(), 1, |i, _| y[(i, j)] - clean[(i, j)]);
            let ratio = column_std(diff.as_ref())[0] / clean_sd[j];
            assert!((ratio - 0.1).abs() < 0.002, "output {j}: {ratio}");
        }
        let mut untouched = clean.clone();
        assert_eq!(add_output_noise(&mut untouched, 0.0, 3).unwrap(), vec![0.0, 0.0]);
        assert_eq!(untouched, clean);
        assert_eq!(add_output_noise(&mut untouched, -0.1, 3).unwrap_err(), RandomError::NoiseLevel(-0.1));
        assert!(add_output_noise(&mut untouched, f64::NAN, 3).is_err());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        #[test]
        fn any_seed_and_size_gives_a_stable_system_with_the_recorded_poles(
            seed in proptest::prelude::any::<u64>(),
            n in 1usize..20,
            lo in 0.05f64..0.9,
            width in 0.0f64..0.09,
        ) {
            let drawn = RandomStable::new(n, 1, 2).seed(seed).radius(lo, lo + width).build().unwrap();
            let eig = eigenvalues(drawn.system.a().as_ref()).unwrap();
            proptest::prop_assert!(pole_distance(&eig, &drawn.poles) < 1e-11);
            proptest::prop_assert!(drawn.poles.iter().all(|z| z.norm() >= lo - 1e-15 && z.norm() <= lo + width + 1e-15));
            proptest::prop_assert!(drawn.system.is_stable().unwrap());
        }
    }
}
