//! Frequency-domain subspace identification: a state-space model from FRF data (McKelvey, Akçay &
//! Ljung, "Subspace-based multivariable system identification from frequency response data",
//! IEEE TAC 41(7), 1996).
//!
//! # The data equation
//!
//! For `G(z) = D + C (zI − A)⁻¹ B` and any `z`, `z G(z) = zD + CB + CA (zI − A)⁻¹ B`, and by
//! induction
//!
//! ```text
//! z^i G(z) = C A^i X(z) + Σ_{j<i} h_{i−j} z^j,   X(z) = (zI − A)⁻¹ B,   h_0 = D, h_k = C A^{k−1} B.
//! ```
//!
//! Stacking `i = 0 … q−1` and the lines `z_k = e^{j2π f_k dt}` side by side, with `W_k = [I; z_k I;
//! … ; z_k^{q−1} I]` (`qm × m`) and `𝒢_k = [G_k; z_k G_k; … ; z_k^{q−1} G_k]` (`qp × m`),
//!
//! ```text
//! 𝒢 = O_q 𝒳 + S_q 𝒲,     O_q = [C; CA; … ; CA^{q−1}]   (extended observability, qp × n),
//! ```
//!
//! `S_q` lower block-triangular Toeplitz in the Markov parameters. Real data are kept real by
//! putting real and imaginary parts side by side, `𝒢_r = [Re 𝒢, Im 𝒢]`, `𝒲_r = [Re 𝒲, Im 𝒲]`
//! (`2Mm` columns): a real model has real `O_q`, `S_q`.
//!
//! # The algorithm
//!
//! 1. Remove `𝒲_r` by projecting onto its orthogonal complement, through the LQ factorisation
//!    `[𝒲_r; 𝒢_r] = [L₁₁ 0; L₂₁ L₂₂] [Q₁; Q₂]`: `𝒢_r Π⊥ = L₂₂ Q₂ = O_q 𝒳_r Π⊥`.
//! 2. The SVD `L₂₂ = U Σ Vᵀ`: without noise exactly `n` singular values are nonzero, and the first
//!    `n` columns `U_s` span the range of `O_q`. The order is the number of significant singular
//!    values: chosen, or the largest logarithmic gap, or (as `identify`'s held-out validation for
//!    time data) by held-out lines: each order and horizon is identified on the even lines and
//!    scored by its fit on the odd ones, and the smallest stable order within one point of the
//!    best wins. On noisy data the gap is fragile (one dominant resonance makes the largest gap
//!    sit after order 2), and a long horizon on a grid that covers only part of the circle is
//!    ill-conditioned (the rows `z^i` become nearly dependent), which the held-out score sees.
//! 3. `Ĉ` = the first `p` rows of `U_s`, and `Â` from the shift invariance of `O_q`:
//!    `U_s[p:] = U_s[:−p] Â` in least squares.
//! 4. `B`, `D` enter `G` linearly once `A`, `C` are fixed: `min Σ_k ‖w_k (G_k − D − Ĉ(z_kI − Â)⁻¹B)‖²`
//!    over real `B`, `D`, one real least-squares problem (real and imaginary parts stacked) per
//!    input. Without feedthrough ([`FrfOptions::feedthrough`] off) the model is strictly proper:
//!    `D = 0` for a discrete model; for a continuous one `G_c(∞) = G_d(−1) = 0`, which fixes
//!    `D = −Ĉ(−I − Â)⁻¹B` and leaves `B` to fit `G_k ≈ Ĉ((z_kI − Â)⁻¹ − (−I − Â)⁻¹)B`.
//!
//! Without noise the model is exact (the algorithm is consistent for any grid of `M` distinct
//! lines with `2Mm ≥ q(m + p)`, `q > n`). With noise of known variance, `--weight variance` scales
//! each line's columns of `𝒢_r`, `𝒲_r` and its least-squares rows by `1/σ_k`: a column scaling
//! keeps the data equation, so the estimate stays consistent, and lines measured well count more.
//!
//! # Continuous time: the bilinear map
//!
//! A continuous-time FRF `G_c(j2πf)` on any grid is mapped to the unit circle by
//! `z = (1 + sT/2)/(1 − sT/2)`, `s = j2πf`, which sends `jω` to `e^{jω_d}`,
//! `ω_d = 2 atan(ωT/2)`. The discrete model identified on `z_k` is exact at every line,
//! `G_d(z_k) = G_c(j2πf_k)`, and the inverse map `s = (2/T)(z − 1)/(z + 1)` (Tustin without
//! prewarping, [`lti::convert`]) turns it into the continuous model. `T` is chosen so the
//! geometric mean of the band maps to `ω_d = π/2`, spreading the lines round the circle.

use super::{FrequencyError, Frf, solve_right};
use crate::identify::order::largest_log_gap;
use faer::linalg::solvers::SolveLstsq;
use faer::{Mat, c64};
use lti::StateSpace;
use lti::convert::Discretization;
use std::f64::consts::PI;

/// Which model the FRF is of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// A discrete model with this sample time (s): `z = e^{j2πf dt}`.
    Discrete {
        /// The sample time (s).
        dt: f64,
    },
    /// A continuous model, through the bilinear map.
    Continuous,
}

/// How the order is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrfOrder {
    /// This order.
    Fixed(usize),
    /// The largest logarithmic gap of the singular values, orders `1..=max` (default `qp − 1`).
    LargestGap {
        /// The largest order considered.
        max: Option<usize>,
    },
    /// Held-out lines: every order `1..=max` and horizon of [`AUTO_HORIZONS`] (or the one given)
    /// is identified on the even lines and scored by its weighted fit on the odd lines; the
    /// smallest stable order within [`HELD_OUT_TOLERANCE_POINTS`] of the best wins, and the model
    /// is then identified from all lines.
    HeldOut {
        /// The largest order considered.
        max: Option<usize>,
    },
}

/// The settings of [`identify_frf`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrfOptions {
    /// Discrete (with `dt`) or continuous.
    pub domain: Domain,
    /// The order, or how to choose it.
    pub order: FrfOrder,
    /// The horizon `q` (block rows), `None` for the default: `max(2n, n + 2)` for a fixed order,
    /// [`AUTO_HORIZON`] for the largest gap, the best of [`AUTO_HORIZONS`] on held-out lines.
    pub horizon: Option<usize>,
    /// Weight each line by `1/σ` from the FRF's variance.
    pub weight_by_variance: bool,
    /// Estimate the feedthrough `D`; when off, `D = 0` and only `B` is fitted in step 4.
    pub feedthrough: bool,
}

/// The default horizon when the order is chosen from the singular values.
pub const AUTO_HORIZON: usize = 20;

/// The identified model and what the algorithm saw.
#[derive(Clone, Debug)]
pub struct FrfIdentified {
    /// The model (discrete with the FRF's `dt`, or continuous).
    pub system: StateSpace,
    /// The singular values of `L₂₂`, nonincreasing.
    pub singular_values: Vec<f64>,
    /// The order.
    pub order: usize,
    /// Why this order (fixed, or the gap).
    pub order_reason: String,
    /// The horizon `q` used.
    pub horizon: usize,
    /// The bilinear map's `T` (s) for a continuous model.
    pub bilinear_t: Option<f64>,
}

/// The points `z_k` on the unit circle and, for a continuous model, the map's `T`.
pub(crate) fn unit_circle_points(
    frf: &Frf,
    domain: Domain,
) -> Result<(Vec<c64>, Option<f64>), FrequencyError> {
    match domain {
        Domain::Discrete { dt } => {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(FrequencyError::Option(format!(
                    "--fs: the sample time must be positive, got {dt} s"
                )));
            }
            let nyquist = 0.5 / dt;
            if let Some(f) = frf.freqs_hz.iter().find(|f| **f > nyquist * (1.0 + 1e-12)) {
                return Err(FrequencyError::Option(format!(
                    "--fs: the FRF has a line at {f} Hz, above the Nyquist frequency {nyquist} Hz of a {} Hz model",
                    1.0 / dt
                )));
            }
            Ok((frf.freqs_hz.iter().map(|f| c64::from_polar(1.0, 2.0 * PI * f * dt)).collect(), None))
        }
        Domain::Continuous => {
            let t = bilinear_period(frf)?;
            let points = frf
                .freqs_hz
                .iter()
                .map(|f| {
                    let s = c64::new(0.0, 2.0 * PI * f * t / 2.0);
                    (c64::new(1.0, 0.0) + s) / (c64::new(1.0, 0.0) - s)
                })
                .collect();
            Ok((points, Some(t)))
        }
    }
}

/// The bilinear map's `T` (s) for an FRF: the geometric mean of its positive lines maps to
/// `ω_d = π/2`, `T = 2/(2π √(f_lo f_hi))`.
pub(crate) fn bilinear_period(frf: &Frf) -> Result<f64, FrequencyError> {
    let positive: Vec<f64> = frf.freqs_hz.iter().copied().filter(|f| *f > 0.0).collect();
    let (Some(lo), Some(hi)) = (positive.first().copied(), positive.last().copied()) else {
        return Err(FrequencyError::Data("a continuous model needs lines above 0 Hz".into()));
    };
    Ok(2.0 / (2.0 * PI * (lo * hi).sqrt()))
}

/// Per line and channel, `1/σ` (or 1 without weighting), at `(k·p + out)·m + inp`.
pub(crate) fn weights(frf: &Frf, by_variance: bool) -> Result<Vec<f64>, FrequencyError> {
    let len = frf.values().len();
    if !by_variance {
        return Ok(vec![1.0; len]);
    }
    if !frf.has_variance() {
        return Err(FrequencyError::Option(
            "--weight variance: the FRF has no variance columns (OUT_IN_var)".into(),
        ));
    }
    let (p, m) = (frf.n_outputs(), frf.n_inputs());
    let var: Vec<f64> = (0..frf.len())
        .flat_map(|k| (0..p).flat_map(move |o| (0..m).map(move |i| (k, o, i))))
        .map(|(k, o, i)| frf.variance(k, o, i).expect("checked"))
        .collect();
    // A zero variance (noise-free line) would be an infinite weight: floor at a small fraction of
    // the median, so such lines count most without breaking the scaling.
    let mut sorted: Vec<f64> = var.iter().copied().filter(|v| *v > 0.0).collect();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted.get(sorted.len() / 2).map_or(1.0, |median| median * 1e-6);
    Ok(var.iter().map(|v| 1.0 / v.max(floor).sqrt()).collect())
}

/// Identifies a state-space model from `frf` (see the module docs).
pub fn identify_frf(frf: &Frf, opts: &FrfOptions) -> Result<FrfIdentified, FrequencyError> {
    let (p, m, lines) = (frf.n_outputs(), frf.n_inputs(), frf.len());
    let (z, bilinear_t) = unit_circle_points(frf, opts.domain)?;
    let w = weights(frf, opts.weight_by_variance)?;
    // A line's weight in the subspace step: the root mean square over its channels.
    let line_weight: Vec<f64> = (0..lines)
        .map(|k| (w[k * p * m..(k + 1) * p * m].iter().map(|v| v * v).sum::<f64>() / (p * m) as f64).sqrt())
        .collect();
    let all: Vec<usize> = (0..lines).collect();
    let data = Lines {
        frf,
        z: &z,
        w: &w,
        line_weight: &line_weight,
        feedthrough: opts.feedthrough,
        continuous: bilinear_t.is_some(),
    };
    if opts.horizon.is_some_and(|q| q < 2) {
        return Err(FrequencyError::Option("--horizon: expected at least 2 block rows".into()));
    }
    let (q, n, order_reason) = match opts.order {
        FrfOrder::Fixed(n) => {
            if n == 0 {
                return Err(FrequencyError::Option("--order: expected an order of at least 1".into()));
            }
            let q = opts.horizon.unwrap_or((2 * n).max(n + 2));
            if q * p <= n {
                return Err(FrequencyError::Option(format!(
                    "--horizon {q}: {q} block rows of {p} outputs cannot hold order {n}; use a horizon above {}",
                    n / p
                )));
            }
            (q, n, format!("order {n}: fixed by --order"))
        }
        FrfOrder::LargestGap { max } => {
            let q = opts.horizon.unwrap_or(AUTO_HORIZON);
            let (_, sv) = data.basis(&all, q)?;
            let max = max.unwrap_or(q * p - 1).min(q * p - 1);
            let (n, reason) = largest_log_gap(&sv, max).ok_or_else(|| {
                FrequencyError::Numerical("no singular values to choose an order from".into())
            })?;
            (q, n, reason)
        }
        FrfOrder::HeldOut { max } => data.held_out_order(opts.horizon, max)?,
    };
    let (basis, sv) = data.basis(&all, q)?;
    if n >= q * p {
        return Err(FrequencyError::Option(format!("--order {n}: at most {} with horizon {q}", q * p - 1)));
    }
    let (a, c) = a_c_from_basis(&basis, n, q, p);
    let (b, d) = data.estimate_bd(&all, &a, &c)?;
    let system = match bilinear_t {
        None => {
            let Domain::Discrete { dt } = opts.domain else { unreachable!("a discrete domain has no T") };
            StateSpace::discrete(a, b, c, d, dt)
        }
        Some(t) => StateSpace::discrete(a, b, c, d, t)
            .and_then(|sd| sd.d2c(Discretization::Tustin { prewarp_hz: None }))
            .and_then(|sc| {
                if opts.feedthrough {
                    Ok(sc)
                } else {
                    // G_c(∞) = G_d(−1) = 0 up to rounding: make it exact.
                    let d = Mat::zeros(p, m);
                    StateSpace::continuous(sc.a().clone(), sc.b().clone(), sc.c().clone(), d)
                }
            }),
    }
    .map_err(|e| FrequencyError::Numerical(format!("the identified model is not valid: {e}")))?;
    Ok(FrfIdentified { system, singular_values: sv, order: n, order_reason, horizon: q, bilinear_t })
}

/// The horizons an automatic choice tries (those the lines can hold).
pub const AUTO_HORIZONS: [usize; 7] = [4, 6, 8, 10, 12, 16, 20];

/// How far (fit points) below the best held-out fit the automatic choice may go for a smaller order.
pub const HELD_OUT_TOLERANCE_POINTS: f64 = 1.0;

/// `Ĉ` and `Â` from the leading `n` columns of the basis (steps 3 of the module docs).
fn a_c_from_basis(basis: &Mat<f64>, n: usize, q: usize, p: usize) -> (Mat<f64>, Mat<f64>) {
    let us = basis.subcols(0, n);
    let c = us.subrows(0, p).to_owned();
    let upper = us.subrows(0, (q - 1) * p).to_owned();
    let lower = us.subrows(p, (q - 1) * p).to_owned();
    (upper.as_ref().qr().solve_lstsq(lower.as_ref()), c)
}

/// `C (zI − A)⁻¹` (`p × n`, row-major), `None` when `z` is a pole.
pub(crate) fn resolvent_rows(a: &Mat<f64>, c: &Mat<f64>, z: c64) -> Option<Vec<c64>> {
    let (n, p) = (a.nrows(), c.nrows());
    let c_rows: Vec<c64> = (0..p * n).map(|ij| c64::new(c[(ij / n, ij % n)], 0.0)).collect();
    let s: Vec<c64> = (0..n * n)
        .map(|ij| {
            let (i, j) = (ij / n, ij % n);
            let diag = if i == j { z } else { c64::new(0.0, 0.0) };
            diag - a[(i, j)]
        })
        .collect();
    solve_right(&s, n, &c_rows, p)
}

/// The FRF with its points on the unit circle and weights: what every step reads.
struct Lines<'a> {
    frf: &'a Frf,
    z: &'a [c64],
    /// Per line and channel.
    w: &'a [f64],
    /// Per line.
    line_weight: &'a [f64],
    /// Whether `D` is estimated (else the model is strictly proper).
    feedthrough: bool,
    /// Whether the points are the bilinear image of a continuous model's `jω`.
    continuous: bool,
}

impl Lines<'_> {
    /// The left singular vectors and singular values of `L₂₂` over the lines `keep` (steps 1–2).
    fn basis(&self, keep: &[usize], q: usize) -> Result<(Mat<f64>, Vec<f64>), FrequencyError> {
        let (p, m) = (self.frf.n_outputs(), self.frf.n_inputs());
        let rows = q * (m + p);
        let cols = 2 * keep.len() * m;
        if cols < rows {
            return Err(FrequencyError::Data(format!(
                "{} lines of {m} inputs give {cols} real columns, fewer than the {rows} rows of horizon {q} \
                 (--horizon); give more lines or a smaller horizon",
                keep.len()
            )));
        }
        // The transpose of [𝒲_r; 𝒢_r]: one row per real column (line, input, re/im).
        let mut data_t = Mat::<f64>::zeros(cols, rows);
        for (at, &k) in keep.iter().enumerate() {
            let mut zi = c64::new(1.0, 0.0);
            let lw = self.line_weight[k];
            for i in 0..q {
                for j in 0..m {
                    let (r_re, r_im) = (at * m + j, (keep.len() + at) * m + j);
                    data_t[(r_re, i * m + j)] = zi.re * lw;
                    data_t[(r_im, i * m + j)] = zi.im * lw;
                    for o in 0..p {
                        let g = zi * self.frf.value(k, o, j) * lw;
                        data_t[(r_re, q * m + i * p + o)] = g.re;
                        data_t[(r_im, q * m + i * p + o)] = g.im;
                    }
                }
                zi *= self.z[k];
            }
        }
        let r = data_t.qr().thin_R().to_owned();
        // L₂₂ = R₂₂ᵀ.
        let l22 = Mat::from_fn(q * p, q * p, |a, b| r[(q * m + b, q * m + a)]);
        let svd = l22.thin_svd().map_err(|e| {
            FrequencyError::Numerical(format!("the SVD of the projected FRF data did not converge: {e:?}"))
        })?;
        Ok((svd.U().to_owned(), svd.S().column_vector().iter().copied().collect()))
    }

    /// `B`, `D` by weighted least squares over the lines `keep` with `A`, `C` fixed (step 4).
    fn estimate_bd(
        &self,
        keep: &[usize],
        a: &Mat<f64>,
        c: &Mat<f64>,
    ) -> Result<(Mat<f64>, Mat<f64>), FrequencyError> {
        let (p, m, n) = (self.frf.n_outputs(), self.frf.n_inputs(), a.nrows());
        let mut phi = Vec::with_capacity(keep.len() * p * n);
        for &k in keep {
            phi.extend(resolvent_rows(a, c, self.z[k]).ok_or_else(|| {
                FrequencyError::Numerical(format!(
                    "z I − A is singular at the line {} Hz: a pole of the model on the unit circle",
                    self.frf.freqs_hz[k]
                ))
            })?);
        }
        // Without feedthrough the model must vanish at infinity: `D = 0` for a discrete model, and
        // for the discrete image of a continuous one `G_d(−1) = G_c(∞) = 0`, i.e.
        // `D = −C(−I − A)⁻¹B`, so `G_d(z) = (C(zI − A)⁻¹ − C(−I − A)⁻¹) B`: the regressors are the
        // resolvent rows less their value at the pin `z = −1`, and `D = −φ_pin B`.
        let phi_pin: Vec<c64> = match (self.feedthrough, self.continuous) {
            (false, true) => resolvent_rows(a, c, c64::new(-1.0, 0.0)).ok_or_else(|| {
                FrequencyError::Numerical(
                    "the model has a pole at z = −1 (s = ∞); it cannot be made strictly proper".into(),
                )
            })?,
            _ => vec![c64::new(0.0, 0.0); p * n],
        };
        for (at, _) in keep.iter().enumerate() {
            for (v, pin) in phi[at * p * n..(at + 1) * p * n].iter_mut().zip(&phi_pin) {
                *v -= pin;
            }
        }
        let mut b = Mat::zeros(n, m);
        let mut d = Mat::zeros(p, m);
        // The columns: B's n entries of this input, then (with feedthrough) D's p.
        let unknowns = if self.feedthrough { n + p } else { n };
        for j in 0..m {
            let mut design = Mat::<f64>::zeros(2 * keep.len() * p, unknowns);
            let mut rhs = Mat::<f64>::zeros(2 * keep.len() * p, 1);
            for (at, &k) in keep.iter().enumerate() {
                for o in 0..p {
                    let wk = self.w[(k * p + o) * m + j];
                    let (re, im) = (2 * (at * p + o), 2 * (at * p + o) + 1);
                    for s in 0..n {
                        let v = phi[(at * p + o) * n + s] * wk;
                        design[(re, s)] = v.re;
                        design[(im, s)] = v.im;
                    }
                    if self.feedthrough {
                        design[(re, n + o)] = wk;
                    }
                    let g = self.frf.value(k, o, j) * wk;
                    rhs[(re, 0)] = g.re;
                    rhs[(im, 0)] = g.im;
                }
            }
            let x = design.as_ref().qr().solve_lstsq(rhs.as_ref());
            if (0..unknowns).any(|i| !x[(i, 0)].is_finite()) {
                return Err(FrequencyError::Numerical(
                    "the least-squares problem for B and D is singular".into(),
                ));
            }
            for s in 0..n {
                b[(s, j)] = x[(s, 0)];
            }
            for o in 0..p {
                d[(o, j)] = if self.feedthrough {
                    x[(n + o, 0)]
                } else {
                    -(0..n).map(|s| phi_pin[o * n + s] * x[(s, 0)]).sum::<c64>().re
                };
            }
        }
        Ok((b, d))
    }

    /// The weighted fit (%) of the model `a, b, c, d` on the lines `keep`:
    /// `100 (1 − √(Σ w²|G_model − Ĝ|² / Σ w²|Ĝ|²))`; `None` when a line is a pole.
    fn weighted_fit(
        &self,
        keep: &[usize],
        a: &Mat<f64>,
        b: &Mat<f64>,
        c: &Mat<f64>,
        d: &Mat<f64>,
    ) -> Option<f64> {
        let (p, m, n) = (self.frf.n_outputs(), self.frf.n_inputs(), a.nrows());
        let (mut err, mut norm) = (0.0, 0.0);
        for &k in keep {
            let phi = resolvent_rows(a, c, self.z[k])?;
            for o in 0..p {
                for j in 0..m {
                    let g: c64 = (0..n).map(|s| phi[o * n + s] * b[(s, j)]).sum::<c64>() + d[(o, j)];
                    let wk = self.w[(k * p + o) * m + j];
                    err += wk * wk * (g - self.frf.value(k, o, j)).norm_sqr();
                    norm += wk * wk * self.frf.value(k, o, j).norm_sqr();
                }
            }
        }
        (norm > 0.0).then(|| 100.0 * (1.0 - (err / norm).sqrt()))
    }

    /// The automatic choice of order and horizon: every candidate identified on the even lines
    /// and scored on the odd ones (see [`FrfOrder::HeldOut`]).
    fn held_out_order(
        &self,
        horizon: Option<usize>,
        max: Option<usize>,
    ) -> Result<(usize, usize, String), FrequencyError> {
        let (p, m) = (self.frf.n_outputs(), self.frf.n_inputs());
        let lines = self.frf.len();
        let even: Vec<usize> = (0..lines).step_by(2).collect();
        let odd: Vec<usize> = (1..lines).step_by(2).collect();
        let horizons: Vec<usize> = match horizon {
            Some(q) => vec![q],
            None => AUTO_HORIZONS.iter().copied().filter(|q| 2 * even.len() * m >= q * (m + p)).collect(),
        };
        if horizons.is_empty() || odd.is_empty() {
            return Err(FrequencyError::Data(format!(
                "{lines} lines are too few to choose the order on held-out lines; give --order N"
            )));
        }
        // (q, n, held-out fit, stable)
        let mut scored: Vec<(usize, usize, f64, bool)> = Vec::new();
        for &q in &horizons {
            let (basis, _) = self.basis(&even, q)?;
            let top = max.unwrap_or(q * p - 1).min(q * p - 1);
            for n in 1..=top {
                let (a, c) = a_c_from_basis(&basis, n, q, p);
                let Ok((b, d)) = self.estimate_bd(&even, &a, &c) else { continue };
                let Some(fit) = self.weighted_fit(&odd, &a, &b, &c, &d) else { continue };
                let stable =
                    lti::poles::eigenvalues(a.as_ref()).is_ok_and(|e| e.iter().all(|z| z.norm() < 1.0));
                if fit.is_finite() {
                    scored.push((q, n, fit, stable));
                }
            }
        }
        let any_stable = scored.iter().any(|s| s.3);
        let pool: Vec<&(usize, usize, f64, bool)> = scored.iter().filter(|s| s.3 || !any_stable).collect();
        let best = pool.iter().map(|s| s.2).fold(f64::NEG_INFINITY, f64::max);
        let chosen = pool
            .iter()
            .filter(|s| s.2 >= best - HELD_OUT_TOLERANCE_POINTS)
            .min_by(|x, y| x.1.cmp(&y.1).then(y.2.total_cmp(&x.2)))
            .ok_or_else(|| FrequencyError::Numerical("no candidate order gave a model".into()))?;
        let reason = format!(
            "order {} (horizon {}): the smallest {}order whose model, fitted to the even lines, fits the odd lines \
             within {HELD_OUT_TOLERANCE_POINTS} point of the best ({best:.2} %): {:.2} % ({} candidates, horizons {:?})",
            chosen.1,
            chosen.0,
            if any_stable { "stable " } else { "" },
            chosen.2,
            scored.len(),
            horizons
        );
        Ok((chosen.0, chosen.1, reason))
    }
}

/// The fit of a model's response to an FRF per channel, in %:
/// `100 (1 − ‖G_model − Ĝ‖ / ‖Ĝ‖)` over the lines, indexed `[out][inp]`.
pub fn frf_fit_percent(system: &StateSpace, frf: &Frf) -> Result<Vec<Vec<f64>>, FrequencyError> {
    if system.n_outputs() != frf.n_outputs() || system.n_inputs() != frf.n_inputs() {
        return Err(FrequencyError::Data(format!(
            "the model has {} outputs and {} inputs, the FRF {} and {}",
            system.n_outputs(),
            system.n_inputs(),
            frf.n_outputs(),
            frf.n_inputs()
        )));
    }
    if let Some(dt) = system.dt()
        && let Some(f) = frf.freqs_hz.iter().find(|f| **f > 0.5 / dt * (1.0 + 1e-12))
    {
        return Err(FrequencyError::Data(format!(
            "the FRF has a line at {f} Hz, above the model's Nyquist frequency {} Hz",
            0.5 / dt
        )));
    }
    let response = system
        .freq_response(&frf.freqs_hz)
        .map_err(|e| FrequencyError::Numerical(format!("the model's frequency response: {e}")))?;
    Ok((0..frf.n_outputs())
        .map(|o| {
            (0..frf.n_inputs())
                .map(|i| {
                    let (mut err, mut norm) = (0.0, 0.0);
                    for k in 0..frf.len() {
                        err += (response.value(k, o, i) - frf.value(k, o, i)).norm_sqr();
                        norm += frf.value(k, o, i).norm_sqr();
                    }
                    if norm > 0.0 { 100.0 * (1.0 - (err / norm).sqrt()) } else { f64::NEG_INFINITY }
                })
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use lti::random::RandomStable;
    use proptest::prelude::*;

    fn frf_of(system: &StateSpace, freqs: &[f64]) -> Frf {
        let r = system.freq_response(freqs).unwrap();
        let (p, m) = (system.n_outputs(), system.n_inputs());
        let values = (0..freqs.len())
            .flat_map(|k| (0..p).flat_map(move |o| (0..m).map(move |i| (k, o, i))))
            .map(|(k, o, i)| r.value(k, o, i))
            .collect();
        Frf::new(
            freqs.to_vec(),
            (1..=p).map(|i| format!("y{i}")).collect(),
            (1..=m).map(|i| format!("u{i}")).collect(),
            values,
        )
        .unwrap()
    }

    /// The largest distance from each true pole to the nearest identified one, and back.
    fn pole_distance(found: &[c64], truth: &[c64]) -> f64 {
        let one_way = |a: &[c64], b: &[c64]| {
            a.iter()
                .map(|x| b.iter().map(|y| (x - y).norm()).fold(f64::INFINITY, f64::min))
                .fold(0.0, f64::max)
        };
        one_way(found, truth).max(one_way(truth, found))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// Noise-free FRFs of random stable MIMO systems on a uniform or log-spaced grid: the
        /// poles and the response come back to 1e-8.
        #[test]
        fn noise_free_discrete_mimo_is_recovered(
            seed in 0u64..10_000, n in 1usize..7, m in 1usize..3, p in 1usize..3, log_grid in any::<bool>()
        ) {
            let drawn = RandomStable::new(n, m, p).seed(seed).radius(0.3, 0.9).build().unwrap();
            let dt = drawn.system.dt().unwrap();
            let nyquist = 0.5 / dt;
            let freqs = if log_grid {
                lti::freq::log_space(nyquist * 1e-3, nyquist * 0.999, 120)
            } else {
                lti::freq::lin_space(0.0, nyquist * 0.999, 120)
            };
            let frf = frf_of(&drawn.system, &freqs);
            let opts = FrfOptions {
                domain: Domain::Discrete { dt }, order: FrfOrder::Fixed(n), horizon: None, weight_by_variance: false, feedthrough: true,
            };
            let id = identify_frf(&frf, &opts).unwrap();
            let poles = id.system.eigenvalues().unwrap();
            let distance = pole_distance(&poles, &drawn.poles);
            prop_assert!(distance < 1e-8, "pole error {distance}: {poles:?} vs {:?}", drawn.poles);
            let fit = frf_fit_percent(&id.system, &frf).unwrap();
            for row in &fit {
                for f in row {
                    prop_assert!(*f > 100.0 - 1e-6, "fit {f}");
                }
            }
            // The order from the gap is the true order.
            let auto = identify_frf(&frf, &FrfOptions { order: FrfOrder::LargestGap { max: None }, ..opts }).unwrap();
            prop_assert_eq!(auto.order, n);
        }
    }

    /// A continuous second-order system `ω²/(s² + 2ζωs + ω²)` from its analytic FRF on a log grid:
    /// the poles `−ζω ± jω√(1−ζ²)` come back to 1e-8 relative.
    #[test]
    fn a_continuous_second_order_system_through_the_bilinear_map() {
        let (f0, zeta) = (129.0, 0.05);
        let w0 = 2.0 * PI * f0;
        let freqs = lti::freq::log_space(1.0, 5000.0, 400);
        let values = freqs
            .iter()
            .map(|f| {
                let s = c64::new(0.0, 2.0 * PI * f);
                c64::new(w0 * w0, 0.0) / (s * s + s * (2.0 * zeta * w0) + w0 * w0)
            })
            .collect();
        let frf = Frf::new(freqs, vec!["x".into()], vec!["v".into()], values).unwrap();
        let opts = FrfOptions {
            domain: Domain::Continuous,
            order: FrfOrder::Fixed(2),
            horizon: None,
            weight_by_variance: false,
            feedthrough: true,
        };
        let id = identify_frf(&frf, &opts).unwrap();
        assert!(!id.system.is_discrete());
        let want = c64::new(-zeta * w0, w0 * (1.0 - zeta * zeta).sqrt());
        let poles = id.system.eigenvalues().unwrap();
        let d = pole_distance(&poles, &[want, want.conj()]);
        assert!(d < 1e-8 * w0, "poles {poles:?}, want {want}");
        let fit = frf_fit_percent(&id.system, &frf).unwrap();
        assert!(fit[0][0] > 100.0 - 1e-6, "fit {}", fit[0][0]);
    }

    /// The ZOH discretisation of `1/(s + a)` is `(1 − e^{−aT})/(a (z − e^{−aT}))`: from its exact
    /// FRF the pole `e^{−aT}` and the gain come back.
    #[test]
    fn a_zoh_discretised_first_order_system() {
        let (a, dt) = (200.0_f64, 1e-3_f64);
        let pole = (-a * dt).exp();
        let gain = (1.0 - pole) / a;
        let freqs = lti::freq::lin_space(1.0, 499.0, 200);
        let values = freqs
            .iter()
            .map(|f| c64::new(gain, 0.0) / (c64::from_polar(1.0, 2.0 * PI * f * dt) - pole))
            .collect();
        let frf = Frf::new(freqs, vec!["y".into()], vec!["u".into()], values).unwrap();
        let opts = FrfOptions {
            domain: Domain::Discrete { dt },
            order: FrfOrder::Fixed(1),
            horizon: Some(4),
            weight_by_variance: false,
            feedthrough: true,
        };
        let id = identify_frf(&frf, &opts).unwrap();
        let found = id.system.eigenvalues().unwrap();
        assert!((found[0] - c64::new(pole, 0.0)).norm() < 1e-12, "{found:?} vs {pole}");
        assert!(id.system.d()[(0, 0)].abs() < 1e-12);
        let dc = id.system.dc_gain().unwrap()[(0, 0)];
        assert!((dc - 1.0 / a).abs() < 1e-12, "dc gain {dc}");
    }

    /// Without feedthrough the model is strictly proper, discrete (`D = 0`) and continuous (the
    /// discrete image pinned to `G_d(−1) = 0`), and a strictly proper truth is still recovered.
    #[test]
    fn without_feedthrough_the_model_is_strictly_proper() {
        let drawn = RandomStable::new(3, 2, 2).seed(5).radius(0.4, 0.9).feedthrough(false).build().unwrap();
        let dt = drawn.system.dt().unwrap();
        let freqs = lti::freq::log_space(0.5 / dt * 1e-3, 0.5 / dt * 0.99, 150);
        let continuous = drawn.system.d2c(Discretization::Zoh).unwrap();
        for (truth, domain) in [(&drawn.system, Domain::Discrete { dt }), (&continuous, Domain::Continuous)] {
            let frf = frf_of(truth, &freqs);
            let opts = FrfOptions {
                domain,
                order: FrfOrder::Fixed(3),
                horizon: None,
                weight_by_variance: false,
                feedthrough: false,
            };
            let id = identify_frf(&frf, &opts).unwrap();
            assert!(id.system.d().col_iter().all(|c| c.iter().all(|v| *v == 0.0)), "{:?}", id.system.d());
            for row in frf_fit_percent(&id.system, &frf).unwrap() {
                for f in row {
                    assert!(f > 100.0 - 1e-6, "{domain:?}: fit {f}");
                }
            }
        }
    }

    #[test]
    fn bad_options_name_the_flag() {
        let frf = Frf::new(vec![1.0, 2.0], vec!["y".into()], vec!["u".into()], vec![c64::new(1.0, 0.0); 2])
            .unwrap();
        let opts = FrfOptions {
            domain: Domain::Discrete { dt: 1e-3 },
            order: FrfOrder::Fixed(4),
            horizon: None,
            weight_by_variance: false,
            feedthrough: true,
        };
        let e = identify_frf(&frf, &opts).unwrap_err().to_string();
        assert!(e.contains("--horizon"), "{e}");
        let e = identify_frf(
            &frf,
            &FrfOptions { weight_by_variance: true, order: FrfOrder::Fixed(1), horizon: Some(2), ..opts },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--weight variance"), "{e}");
        let e = identify_frf(&frf, &FrfOptions { domain: Domain::Discrete { dt: 1.0 }, ..opts })
            .unwrap_err()
            .to_string();
        assert!(e.contains("Nyquist"), "{e}");
    }
}
