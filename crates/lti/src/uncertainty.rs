//! The uncertainty a model carries: the covariance of its parameters, and how it propagates to
//! poles, frequency responses and derived models.
//!
//! # The parametrisation
//!
//! The parameters are every entry of the model's own matrices,
//!
//! ```text
//! θ = [vec(A); vec(B); vec(C); vec(D)],   each matrix by rows,   P = n² + n m + p n + p m numbers,
//! ```
//!
//! in the coordinates the model file stores. This parametrisation is redundant: a similarity
//! `(T⁻¹AT, T⁻¹B, CT, D)` changes no input–output property, so the data determine `θ` only up to
//! these `n²` *gauge* directions. The covariance stored is therefore rank-deficient: it is the
//! covariance of the estimate with the gauge directions projected out (a pseudo-inverse of the
//! information matrix, see `subspace::uncertainty`), of rank at most `n(m + p) + p m`, the number
//! of numbers that do change the model's behaviour. Any quantity that does not depend on the
//! coordinates — a pole, a frequency response, a fit — has a gradient orthogonal to the gauge
//! directions, so its variance is the same whichever generalised inverse was used.
//!
//! The covariance is kept as a **factor** `F` (`P × r`, `r` its rank), `Cov(θ) = F Fᵀ`: small
//! (for `n = 48`, SISO, `P = 2401` but `r ≤ 97 + 48`), positive semi-definite by construction, and
//! the natural object for propagation.
//!
//! # Propagation
//!
//! A smooth function `g(θ)` (a pole's natural frequency, `|G(e^{jωT})|` in dB, the matrices of the
//! continuous equivalent) has, to first order, `Cov(g) = (∂g/∂θ) F Fᵀ (∂g/∂θ)ᵀ = G Gᵀ` with
//! `G = (∂g/∂θ) F`. Column `k` of `G` is the directional derivative of `g` along column `f_k` of
//! the factor, computed here by a central difference,
//!
//! ```text
//! G e_k ≈ (g(θ + ε f_k) − g(θ − ε f_k)) / (2ε),
//! ```
//!
//! with `ε = 10⁻³` (a thousandth of a standard deviation: deep in the linear regime, where the
//! truncation error is `O(ε²)` relative), raised where `ε ‖f_k‖` would fall below `10⁻⁹ ‖θ‖` and
//! rounding would dominate. It costs `2r` evaluations of `g` and needs no formula for `∂g/∂θ`;
//! the standard deviation of `g_i` is the norm of row `i` of `G`.
//!
//! - **Poles** ([`pole_uncertainty`]): each perturbed model's eigenvalues are matched to the
//!   nominal ones (nearest first); `g` is the real and imaginary part, natural frequency and
//!   damping ratio of each (for a discrete model those of `s = ln(z)/dt`, as [`crate::poles`]).
//! - **Frequency response** ([`frequency_response_uncertainty`]): `g` is `20 log₁₀|G_ij(jω)|` and
//!   the phase of `G_ij(jω)/G_ij⁰(jω)`, in degrees (relative to the nominal, so it never wraps).
//! - **Derived models** ([`ParameterCovariance::mapped`]): `g` is the parameter vector of a model
//!   computed from this one (`d2c`, `c2d`, a balanced truncation); the result is the factor of the
//!   derived model's covariance. The map must give coordinates that change smoothly with `θ`
//!   (d2c keeps the state basis; a balanced realisation is unique up to the sign of each state,
//!   which [`align_state_signs`] fixes).

use crate::error::{Error, Result};
use crate::poles::Pole;
use crate::statespace::StateSpace;
use faer::{Mat, MatRef, c64};

/// The name of the parametrisation [`ParameterCovariance`] refers to, as stored in model files.
pub const PARAMETRISATION: &str = "full";

/// The relative central-difference step (in standard deviations) of propagation.
const STEP: f64 = 1e-3;
/// The smallest perturbation relative to `‖θ‖`, so rounding stays below the difference.
const STEP_FLOOR: f64 = 1e-9;

/// The covariance of a model's parameters, `Cov(θ) = F Fᵀ` (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterCovariance {
    /// The factor `F`, `P × r`, rows in the order of `θ = [vec(A); vec(B); vec(C); vec(D)]`
    /// (row-major).
    pub factor: Mat<f64>,
    /// How it was obtained, in a sentence (stored in the model file).
    pub method: String,
    /// Samples of the data it was computed from (0 when derived from another model).
    pub samples: usize,
    /// The residual variance per output the covariance was scaled by (empty when not known).
    pub residual_variance: Vec<f64>,
}

/// The number of parameters `n² + n m + p n + p m` of an `n`-state model with `m` inputs and `p`
/// outputs.
pub fn parameter_count(n: usize, m: usize, p: usize) -> usize {
    n * n + n * m + p * n + p * m
}

/// `θ` of a model (row-major `A`, `B`, `C`, `D`).
pub fn parameters(sys: &StateSpace) -> Vec<f64> {
    let mut theta = Vec::with_capacity(parameter_count(sys.order(), sys.n_inputs(), sys.n_outputs()));
    for x in [sys.a(), sys.b(), sys.c(), sys.d()] {
        for i in 0..x.nrows() {
            for j in 0..x.ncols() {
                theta.push(x[(i, j)]);
            }
        }
    }
    theta
}

/// The model of `θ`, with the sizes and sample time of `like`.
pub fn from_parameters(like: &StateSpace, theta: &[f64]) -> Result<StateSpace> {
    let (n, m, p) = (like.order(), like.n_inputs(), like.n_outputs());
    if theta.len() != parameter_count(n, m, p) {
        return Err(Error::Dimension(format!(
            "{} parameters for a model with {n} states, {m} inputs and {p} outputs, which has {}",
            theta.len(),
            parameter_count(n, m, p)
        )));
    }
    let block = |offset: usize, rows: usize, cols: usize| {
        Mat::from_fn(rows, cols, |i, j| theta[offset + i * cols + j])
    };
    StateSpace::new(
        block(0, n, n),
        block(n * n, n, m),
        block(n * (n + m), p, n),
        block(n * (n + m + p), p, m),
        like.dt(),
    )
}

impl ParameterCovariance {
    /// Checks that the factor fits `sys` (its row count is `sys`'s parameter count) and is finite.
    pub fn check_fits(&self, sys: &StateSpace) -> Result<()> {
        let want = parameter_count(sys.order(), sys.n_inputs(), sys.n_outputs());
        if self.factor.nrows() != want {
            return Err(Error::Dimension(format!(
                "the covariance factor has {} rows but the model has {want} parameters (n² + nm + pn + pm)",
                self.factor.nrows()
            )));
        }
        for j in 0..self.factor.ncols() {
            for i in 0..self.factor.nrows() {
                if !self.factor[(i, j)].is_finite() {
                    return Err(Error::NotFinite("the covariance factor", i, j));
                }
            }
        }
        Ok(())
    }

    /// The rank `r` of the stored factor (its column count).
    pub fn rank(&self) -> usize {
        self.factor.ncols()
    }

    /// The standard deviation of each parameter (the row norms of the factor). Individual entries
    /// depend on the coordinates; only coordinate-free quantities are meaningful to users.
    pub fn parameter_std(&self) -> Vec<f64> {
        (0..self.factor.nrows())
            .map(|i| (0..self.factor.ncols()).map(|k| self.factor[(i, k)].powi(2)).sum::<f64>().sqrt())
            .collect()
    }

    /// `G = (∂g/∂θ) F` of a function `g` of the model by central differences along the factor's
    /// columns (module documentation). Row `i` of the result belongs to `g_i`; its norm is `g_i`'s
    /// standard deviation and `G Gᵀ` their covariance. `g` must return as many values each call.
    /// The columns are computed on [`crate::parallel`] threads, each alone, and gathered in order.
    pub fn propagate<G>(&self, sys: &StateSpace, g: G) -> Result<Mat<f64>>
    where
        G: Fn(&StateSpace) -> Result<Vec<f64>> + Sync,
    {
        self.check_fits(sys)?;
        let theta = parameters(sys);
        let theta_norm = theta.iter().map(|t| t * t).sum::<f64>().sqrt();
        /// A column's step and `g` at `θ ± eps F_k`.
        struct Differences {
            eps: f64,
            plus: Vec<f64>,
            minus: Vec<f64>,
        }
        // `None` for a zero column.
        let column = |k: usize| -> Result<Option<Differences>> {
            let col: Vec<f64> = (0..theta.len()).map(|i| self.factor[(i, k)]).collect();
            let col_norm = col.iter().map(|t| t * t).sum::<f64>().sqrt();
            if col_norm == 0.0 {
                return Ok(None);
            }
            let eps = STEP.max(STEP_FLOOR * theta_norm / col_norm);
            let shifted =
                |sign: f64| -> Vec<f64> { theta.iter().zip(&col).map(|(t, c)| t + sign * eps * c).collect() };
            let plus = g(&from_parameters(sys, &shifted(1.0))?)?;
            let minus = g(&from_parameters(sys, &shifted(-1.0))?)?;
            Ok(Some(Differences { eps, plus, minus }))
        };
        let mut out: Option<Mat<f64>> = None;
        for (k, differences) in crate::parallel::map_indexed(self.rank(), column).into_iter().enumerate() {
            let Some(Differences { eps, plus, minus }) = differences? else { continue };
            if plus.len() != minus.len() {
                return Err(Error::Numerical(
                    "a propagated quantity changed its length between evaluations".into(),
                ));
            }
            let out = out.get_or_insert_with(|| Mat::zeros(plus.len(), self.rank()));
            if out.nrows() != plus.len() {
                return Err(Error::Numerical(
                    "a propagated quantity changed its length between evaluations".into(),
                ));
            }
            for (i, (a, b)) in plus.iter().zip(&minus).enumerate() {
                out[(i, k)] = (a - b) / (2.0 * eps);
            }
        }
        match out {
            Some(out) => Ok(out),
            // every column zero: the quantity has zero variance
            None => Ok(Mat::zeros(g(sys)?.len(), self.rank())),
        }
    }

    /// The covariance of a model derived from `sys` by `map` (a conversion, a reduction), to first
    /// order: the factor of the derived model's parameters, with `map(sys)` its nominal value.
    /// `map` must give coordinates that vary smoothly with the parameters (module documentation).
    pub fn mapped<M>(&self, sys: &StateSpace, method: &str, map: M) -> Result<ParameterCovariance>
    where
        M: Fn(&StateSpace) -> Result<StateSpace> + Sync,
    {
        let factor = self.propagate(sys, |s| Ok(parameters(&map(s)?)))?;
        Ok(ParameterCovariance {
            // a smaller model has fewer parameters than the factor has columns
            factor: compress(factor.as_ref())?,
            method: method.to_string(),
            samples: self.samples,
            residual_variance: self.residual_variance.clone(),
        })
    }

    /// [`ParameterCovariance::mapped`] with the method sentence extended to say so: `through`
    /// names the map (`"zoh"`, `"the reduction to order 4"`).
    pub fn carried_through<M>(&self, sys: &StateSpace, through: &str, map: M) -> Result<ParameterCovariance>
    where
        M: Fn(&StateSpace) -> Result<StateSpace> + Sync,
    {
        self.mapped(
            sys,
            &format!("{}, carried through {through} by first-order propagation", self.method),
            map,
        )
    }
}

/// `F` with as few columns as its rank: `U Σ` of its thin SVD, singular values below `10⁻¹²` of
/// the largest dropped. `F Fᵀ` is unchanged to rounding, and the columns never outnumber the rows.
pub fn compress(f: MatRef<'_, f64>) -> Result<Mat<f64>> {
    if f.ncols() == 0 || f.nrows() == 0 {
        return Ok(Mat::zeros(f.nrows(), 0));
    }
    let svd = f
        .thin_svd()
        .map_err(|e| Error::Numerical(format!("the SVD of a covariance factor failed: {e:?}")))?;
    let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let keep = s.iter().take_while(|&&x| x > 1e-12 * s[0] && x > 0.0).count();
    let u = svd.U();
    Ok(Mat::from_fn(f.nrows(), keep, |i, q| u[(i, q)] * s[q]))
}

/// Row norms of `G`: the standard deviations of the propagated quantities.
pub fn row_std(g: MatRef<'_, f64>) -> Vec<f64> {
    (0..g.nrows()).map(|i| (0..g.ncols()).map(|k| g[(i, k)].powi(2)).sum::<f64>().sqrt()).collect()
}

/// A pole with the standard deviations of its characteristics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoleUncertainty {
    /// The nominal pole ([`StateSpace::poles`]).
    pub pole: Pole,
    /// Standard deviation of the pole's real part.
    pub re_std: f64,
    /// Standard deviation of the pole's imaginary part.
    pub im_std: f64,
    /// Standard deviation of the natural frequency, Hz (`None` where the frequency is).
    pub natural_frequency_hz_std: Option<f64>,
    /// Standard deviation of the damping ratio (`None` where the ratio is).
    pub damping_ratio_std: Option<f64>,
}

/// Each pole of `sys` (in the order of [`StateSpace::poles`]) with its standard deviations.
pub fn pole_uncertainty(sys: &StateSpace, cov: &ParameterCovariance) -> Result<Vec<PoleUncertainty>> {
    let nominal = sys.poles()?;
    let values: Vec<c64> = nominal.iter().map(|p| p.value).collect();
    let dt = sys.dt();
    let g = cov.propagate(sys, |s| {
        let eig = s.eigenvalues()?;
        let matched = match_nearest(&values, &eig);
        let mut out = Vec::with_capacity(4 * values.len());
        for (z0, z) in values.iter().zip(matched) {
            let (p, p0) = (Pole::new(z, dt), Pole::new(*z0, dt));
            let f = p.natural_frequency_hz.or(p0.natural_frequency_hz).unwrap_or(0.0);
            let zeta = p.damping_ratio.or(p0.damping_ratio).unwrap_or(0.0);
            out.extend([z.re, z.im, f, zeta]);
        }
        Ok(out)
    })?;
    let std = row_std(g.as_ref());
    Ok(nominal
        .iter()
        .enumerate()
        .map(|(i, p)| PoleUncertainty {
            pole: *p,
            re_std: std[4 * i],
            im_std: std[4 * i + 1],
            natural_frequency_hz_std: p.natural_frequency_hz.map(|_| std[4 * i + 2]),
            damping_ratio_std: p.damping_ratio.map(|_| std[4 * i + 3]),
        })
        .collect())
}

/// For each of `nominal`, the nearest unused value of `perturbed`, taking the pairs closest
/// first (so two close nominal poles each keep their own).
fn match_nearest(nominal: &[c64], perturbed: &[c64]) -> Vec<c64> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(nominal.len() * perturbed.len());
    for (i, a) in nominal.iter().enumerate() {
        for (j, b) in perturbed.iter().enumerate() {
            pairs.push(((a - b).norm(), i, j));
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out: Vec<Option<c64>> = vec![None; nominal.len()];
    let mut used = vec![false; perturbed.len()];
    for (_, i, j) in pairs {
        if out[i].is_none() && !used[j] {
            out[i] = Some(perturbed[j]);
            used[j] = true;
        }
    }
    out.into_iter().zip(nominal).map(|(z, z0)| z.unwrap_or(*z0)).collect()
}

/// Each pole (in the order of [`StateSpace::poles`]) as `show --json` and the Python package
/// report it: `{re, im, f_n_hz, zeta}`, and with `uncertainty` ([`pole_uncertainty`], the same
/// order) the standard deviations `re_std`, `im_std`, `f_n_hz_std`, `zeta_std` (`null` where a
/// number is not finite or not defined).
pub fn poles_json(poles: &[Pole], uncertainty: Option<&[PoleUncertainty]>) -> Vec<serde_json::Value> {
    use serde_json::{Value, json};
    let finite = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    let optional = |x: Option<f64>| x.map_or(Value::Null, finite);
    poles
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut pole = json!({
                "re": p.value.re,
                "im": p.value.im,
                "f_n_hz": optional(p.natural_frequency_hz),
                "zeta": optional(p.damping_ratio),
            });
            if let Some(u) = uncertainty.map(|u| u[i]) {
                pole["re_std"] = finite(u.re_std);
                pole["im_std"] = finite(u.im_std);
                pole["f_n_hz_std"] = optional(u.natural_frequency_hz_std);
                pole["zeta_std"] = optional(u.damping_ratio_std);
            }
            pole
        })
        .collect()
}

/// Standard deviations of a frequency response, per frequency and channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ResponseUncertainty {
    /// The frequencies, Hz.
    pub freqs_hz: Vec<f64>,
    /// `mag_db_std[k][out * m + inp]`: standard deviation of `20 log₁₀ |G|`, dB.
    pub mag_db_std: Vec<Vec<f64>>,
    /// `phase_deg_std[k][out * m + inp]`: standard deviation of the phase, degrees.
    pub phase_deg_std: Vec<Vec<f64>>,
}

impl ResponseUncertainty {
    /// Standard deviation of the magnitude (dB) of channel `out ← inp` at every frequency.
    pub fn magnitude_db_std(&self, out: usize, inp: usize, n_inputs: usize) -> Vec<f64> {
        self.mag_db_std.iter().map(|row| row[out * n_inputs + inp]).collect()
    }
    /// Standard deviation of the phase (degrees) of channel `out ← inp` at every frequency.
    pub fn phase_deg_std(&self, out: usize, inp: usize, n_inputs: usize) -> Vec<f64> {
        self.phase_deg_std.iter().map(|row| row[out * n_inputs + inp]).collect()
    }
}

/// The standard deviations of `sys`'s magnitude (dB) and phase (degrees) at `freqs_hz`.
pub fn frequency_response_uncertainty(
    sys: &StateSpace,
    cov: &ParameterCovariance,
    freqs_hz: &[f64],
) -> Result<ResponseUncertainty> {
    response_uncertainty(sys, cov, freqs_hz, false)
}

/// The same for the response divided by the DC gain, channel by channel (the DC gain is
/// uncertain too, so this is not [`frequency_response_uncertainty`] shifted).
pub fn normalized_response_uncertainty(
    sys: &StateSpace,
    cov: &ParameterCovariance,
    freqs_hz: &[f64],
) -> Result<ResponseUncertainty> {
    response_uncertainty(sys, cov, freqs_hz, true)
}

fn response_uncertainty(
    sys: &StateSpace,
    cov: &ParameterCovariance,
    freqs_hz: &[f64],
    normalize_dc: bool,
) -> Result<ResponseUncertainty> {
    let (m, p) = (sys.n_inputs(), sys.n_outputs());
    let response = |s: &StateSpace| -> Result<crate::freq::FrequencyResponse> {
        let fr = s.freq_response(freqs_hz)?;
        if normalize_dc { fr.normalized_by(s.dc_gain()?.as_ref()) } else { Ok(fr) }
    };
    let nominal = response(sys)?;
    let channels = m * p;
    let g = cov.propagate(sys, |s| {
        let fr = response(s)?;
        let mut out = Vec::with_capacity(2 * channels * freqs_hz.len());
        for k in 0..freqs_hz.len() {
            for o in 0..p {
                for i in 0..m {
                    let v = fr.value(k, o, i);
                    let v0 = nominal.value(k, o, i);
                    out.push(20.0 * v.norm().log10());
                    let ratio = if v0.norm() > 0.0 { v / v0 } else { c64::new(1.0, 0.0) };
                    out.push(ratio.arg().to_degrees());
                }
            }
        }
        Ok(out)
    })?;
    let std = row_std(g.as_ref());
    let mut mag_db_std = Vec::with_capacity(freqs_hz.len());
    let mut phase_deg_std = Vec::with_capacity(freqs_hz.len());
    for k in 0..freqs_hz.len() {
        let base = 2 * channels * k;
        mag_db_std.push((0..channels).map(|c| std[base + 2 * c]).collect());
        phase_deg_std.push((0..channels).map(|c| std[base + 2 * c + 1]).collect());
    }
    Ok(ResponseUncertainty { freqs_hz: freqs_hz.to_vec(), mag_db_std, phase_deg_std })
}

/// The standard deviation (Hz) of the frequency of the resonant peak of channel `out ← inp` found
/// at `peak_hz` ([`crate::freq::resonant_peaks`]): each perturbed model's peak is sought within
/// ±5 % of it. `None` when a perturbed model has no peak there.
pub fn peak_frequency_std(
    sys: &StateSpace,
    cov: &ParameterCovariance,
    out: usize,
    inp: usize,
    peak_hz: f64,
) -> Result<Option<f64>> {
    let grid = crate::freq::log_space(peak_hz * 0.95, peak_hz * 1.05, 41);
    let lost = std::sync::atomic::AtomicBool::new(false);
    let g = cov.propagate(sys, |s| {
        let peaks = crate::freq::resonant_peaks(s, out, inp, &grid)?;
        let nearest = peaks
            .iter()
            .map(|p| p.freq_hz)
            .min_by(|a, b| (a - peak_hz).abs().total_cmp(&(b - peak_hz).abs()));
        if nearest.is_none() {
            lost.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(vec![nearest.unwrap_or(peak_hz)])
    })?;
    Ok((!lost.into_inner()).then(|| row_std(g.as_ref())[0]))
}

/// `sys` with each state's sign chosen to agree with `reference` (same sizes): state `i` is
/// flipped when its rows of `B` and columns of `C` point against the reference's. A balanced
/// realisation is unique up to these signs, so this makes a balanced truncation a smooth function
/// of the parameters, as [`ParameterCovariance::mapped`] needs.
pub fn align_state_signs(sys: &StateSpace, reference: &StateSpace) -> Result<StateSpace> {
    let n = sys.order();
    if reference.order() != n
        || reference.n_inputs() != sys.n_inputs()
        || reference.n_outputs() != sys.n_outputs()
    {
        return Err(Error::Dimension("aligning state signs needs models of the same sizes".into()));
    }
    let sign: Vec<f64> = (0..n)
        .map(|i| {
            let b: f64 = (0..sys.n_inputs()).map(|j| sys.b()[(i, j)] * reference.b()[(i, j)]).sum();
            let c: f64 = (0..sys.n_outputs()).map(|r| sys.c()[(r, i)] * reference.c()[(r, i)]).sum();
            if b + c < 0.0 { -1.0 } else { 1.0 }
        })
        .collect();
    let a = Mat::from_fn(n, n, |i, j| sign[i] * sys.a()[(i, j)] * sign[j]);
    let b = Mat::from_fn(n, sys.n_inputs(), |i, j| sign[i] * sys.b()[(i, j)]);
    let c = Mat::from_fn(sys.n_outputs(), n, |r, j| sys.c()[(r, j)] * sign[j]);
    StateSpace::new(a, b, c, sys.d().clone(), sys.dt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A continuous second-order system `ω²/(s² + 2ζω s + ω²)` in companion form.
    fn second_order(f_n: f64, zeta: f64) -> StateSpace {
        let w = 2.0 * PI * f_n;
        StateSpace::continuous(
            Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-w * w, -2.0 * zeta * w]][i][j]),
            Mat::from_fn(2, 1, |i, _| [0.0, 1.0][i]),
            Mat::from_fn(1, 2, |_, j| [w * w, 0.0][j]),
            Mat::zeros(1, 1),
        )
        .unwrap()
    }

    /// A factor with one column: only `A[1][0] = −ω²` uncertain, with standard deviation `sd`.
    fn only_stiffness(sd: f64) -> ParameterCovariance {
        let mut factor = Mat::zeros(parameter_count(2, 1, 1), 1);
        factor[(2, 0)] = sd; // A[1][0], row-major
        ParameterCovariance { factor, method: "test".into(), samples: 0, residual_variance: vec![] }
    }

    #[test]
    fn the_natural_frequency_std_is_the_analytic_derivative() {
        // ω_n = √k with k = −A[1][0]: dω_n/dk = 1/(2ω_n), so σ(f_n) = σ_k / (2 ω_n · 2π).
        let (f_n, zeta, sd) = (127.0, 0.2, 1e3);
        let sys = second_order(f_n, zeta);
        let poles = pole_uncertainty(&sys, &only_stiffness(sd)).unwrap();
        let w = 2.0 * PI * f_n;
        let expected = sd / (2.0 * w) / (2.0 * PI);
        for p in &poles {
            let got = p.natural_frequency_hz_std.unwrap();
            assert!((got / expected - 1.0).abs() < 1e-6, "{got} vs {expected}");
            // ζ = c/(2ω_n) with c fixed: dζ/dk = −ζ/(2k)
            let zeta_expected = zeta / (2.0 * w * w) * sd;
            let zeta_got = p.damping_ratio_std.unwrap();
            assert!((zeta_got / zeta_expected - 1.0).abs() < 1e-6, "{zeta_got} vs {zeta_expected}");
        }
    }

    #[test]
    fn the_dc_gain_std_follows_the_stiffness() {
        // G(0) = ω²/k = w²/(−A10): d(20 log₁₀ G)/dk = −20/(k ln 10) at k = ω².
        let (f_n, zeta, sd) = (50.0, 0.5, 10.0);
        let sys = second_order(f_n, zeta);
        let unc = frequency_response_uncertainty(&sys, &only_stiffness(sd), &[1e-6]).unwrap();
        let w2 = (2.0 * PI * f_n).powi(2);
        let expected = 20.0 / (w2 * std::f64::consts::LN_10) * sd;
        let got = unc.magnitude_db_std(0, 0, 1)[0];
        assert!((got / expected - 1.0).abs() < 1e-5, "{got} vs {expected}");
    }

    #[test]
    fn the_peak_frequency_std_is_the_analytic_derivative() {
        // The peak of ω²/(s² + 2ζω s + ω²) is at ω√(1 − 2ζ²); with only k = ω² uncertain and
        // c = 2ζω fixed, f_peak = √(k − c²/2)/2π, so d f_peak/dk = 1/(2π · 2 √(k − c²/2)).
        let (f_n, zeta, sd) = (127.0, 0.2, 1e3);
        let sys = second_order(f_n, zeta);
        let w = 2.0 * PI * f_n;
        let (k, c) = (w * w, 2.0 * zeta * w);
        // the numerator ω² is the C entry and stays: with k perturbed alone the peak moves by
        // the denominator only, f_peak = √(k − c²/2)/2π
        let f_peak = (k - c * c / 2.0).sqrt() / (2.0 * PI);
        let peaks =
            crate::freq::resonant_peaks(&sys, 0, 0, &crate::freq::log_space(50.0, 300.0, 400)).unwrap();
        assert!((peaks[0].freq_hz / f_peak - 1.0).abs() < 1e-6);
        let got = peak_frequency_std(&sys, &only_stiffness(sd), 0, 0, peaks[0].freq_hz).unwrap().unwrap();
        let expected = sd / (2.0 * PI * 2.0 * (k - c * c / 2.0).sqrt());
        assert!((got / expected - 1.0).abs() < 1e-4, "{got} vs {expected}");
    }

    /// The factor's columns are differenced on any thread and gathered in column order: 1, 2 and
    /// 3 threads give the same bits of the response's, the poles' and a peak's deviations.
    #[test]
    fn the_thread_count_changes_no_bit_of_a_propagation() {
        let sys = crate::random::RandomStable::new(8, 2, 2).seed(3).build().unwrap().system;
        let rows = parameter_count(8, 2, 2);
        // Column 3 zero: it is skipped, whichever thread has it.
        let factor =
            Mat::from_fn(rows, 9, |i, k| if k == 3 { 0.0 } else { 1e-3 * ((i * 7 + k * 13) as f64).sin() });
        let cov =
            ParameterCovariance { factor, method: "test".into(), samples: 0, residual_variance: vec![] };
        let freqs = crate::freq::log_space(1.0, 400.0, 300);
        let peak_hz = crate::freq::resonant_peaks(&sys, 0, 0, &freqs).unwrap()[0].freq_hz;
        let at = |threads: usize| {
            crate::parallel::with_threads(threads, || {
                let response = frequency_response_uncertainty(&sys, &cov, &freqs).unwrap();
                let poles = pole_uncertainty(&sys, &cov).unwrap();
                let peak = peak_frequency_std(&sys, &cov, 0, 0, peak_hz).unwrap();
                let mut bits: Vec<u64> = response
                    .mag_db_std
                    .iter()
                    .chain(&response.phase_deg_std)
                    .flatten()
                    .map(|x| x.to_bits())
                    .collect();
                bits.extend(poles.iter().flat_map(|p| [p.re_std.to_bits(), p.im_std.to_bits()]));
                bits.extend(peak.map(f64::to_bits));
                bits
            })
        };
        let one = at(1);
        assert_eq!(one.len(), 2 * 300 * 4 + 2 * 8 + 1);
        assert_eq!(one, at(2));
        assert_eq!(one, at(3));
    }

    #[test]
    fn gauge_directions_change_no_pole() {
        // A factor along a similarity direction (A X − X A, −X B, C X, 0) has no effect on the
        // poles or the response, whatever its size.
        let sys = second_order(30.0, 0.1);
        let x = Mat::from_fn(2, 2, |i, j| [[0.3, -1.0], [2.0, 0.5]][i][j]);
        let da = sys.a() * &x - &x * sys.a();
        let db = -(&x * sys.b());
        let dc = sys.c() * &x;
        let dir = parameters(&StateSpace::continuous(da, db, dc, Mat::zeros(1, 1)).unwrap());
        let factor = Mat::from_fn(dir.len(), 1, |i, _| 1e-2 * dir[i]);
        let cov =
            ParameterCovariance { factor, method: "gauge".into(), samples: 0, residual_variance: vec![] };
        for p in pole_uncertainty(&sys, &cov).unwrap() {
            assert!(p.natural_frequency_hz_std.unwrap() < 1e-9 * 30.0, "{p:?}");
        }
        let unc = frequency_response_uncertainty(&sys, &cov, &[1.0, 30.0, 300.0]).unwrap();
        assert!(unc.mag_db_std.iter().flatten().all(|v| *v < 1e-8), "{unc:?}");
    }

    #[test]
    fn signs_are_aligned_to_the_reference() {
        let sys = second_order(10.0, 0.3);
        let flip = Mat::from_fn(2, 2, |i, j| if i == j { [1.0, -1.0][i] } else { 0.0 });
        let flipped = StateSpace::continuous(
            &flip * sys.a() * &flip,
            &flip * sys.b(),
            sys.c() * &flip,
            sys.d().clone(),
        )
        .unwrap();
        let aligned = align_state_signs(&flipped, &sys).unwrap();
        assert_eq!(parameters(&aligned), parameters(&sys));
    }
}
