//! Frequency-domain refinement: Levenberg–Marquardt on the weighted complex fit to an FRF.
//!
//! The subspace estimate ([`super::mckelvey`]) is consistent but minimises no criterion of the fit;
//! the mature remedy (MATLAB's `ssest` on an `idfrd`, Pintelon & Schoukens ch. 9) is to start from
//! it and minimise the **weighted least-squares fit in the frequency domain**
//!
//! ```text
//! V(θ) = Σ_k Σ_{o,j} w²_{k,oj} |G_oj(θ, λ_k) − Ĝ_oj(f_k)|²,   G(θ, λ) = D + C (λI − A)⁻¹ B,
//! ```
//!
//! over the full parametrisation `θ = (A, B, C, D)` — every entry, `n² + nm + pn + pm` real
//! numbers (`D` stays as given without [`FrfRefineOptions::feedthrough`]). The point `λ_k` is the
//! model's own variable at the line: `z_k = e^{j2πf_k dt}` for a discrete model (any grid below
//! Nyquist), `s_k = j2πf_k` for a continuous one. The weight is `w = 1/σ` (so each term is
//! `|error|²/variance`) from the FRF's variance columns with [`FrfRefineOptions::weight_by_variance`],
//! else 1. With noise that is complex Gaussian of that variance, `V` is minus twice the
//! log-likelihood up to a constant: the minimiser is the maximum-likelihood estimate, and at the
//! true system `E V = Σ 1` = the number of complex values `Lpm`.
//!
//! # The Jacobian, analytically
//!
//! With the resolvent `R = (λI − A)⁻¹`, `∂R/∂A_ab = R e_a e_bᵀ R`, so
//!
//! ```text
//! ∂G/∂A_ab = (CR) e_a e_bᵀ (RB) = (CR)_{:,a} (RB)_{b,:},    ∂G/∂B_aj = (CR)_{:,a} e_jᵀ,
//! ∂G/∂C_oa = e_o (RB)_{a,:},                                ∂G/∂D_oj = e_o e_jᵀ.
//! ```
//!
//! Each line needs `CR` (`p × n`) and `RB` (`n × m`), two solves with `λ_k I − A`; the Jacobian of
//! the real residual `r = w (Ĝ − G)` (real and imaginary parts as separate rows, `2Lpm` of them) is
//! `J = w ∂G/∂θ`, and its columns are products of those two — no finite differences.
//!
//! # The iteration
//!
//! 1. An unstable start has its unstable poles reflected first (`z → 1/z̄`; for a continuous model
//!    through the bilinear map, which makes it `s → −s̄`: resonances kept, damping made positive);
//!    the fit is then minimised over stable models only.
//! 2. For fixed `A`, `C` the response is linear in `B`, `D`: the exact least-squares `B`, `D` (the
//!    Jacobian's own columns, [`crate::refine::linear_step`]) are taken first when they lower `V`.
//! 3. Levenberg–Marquardt, by the same core as the time-domain refinement,
//!    [`crate::refine::levenberg_marquardt`] (its module docs state the step, Nielsen's damping
//!    rule and the stopping rules): each step minimises `‖r − J δ‖² + λ ‖Sδ‖²` with Marquardt's
//!    scaling `S = diag(‖J e_i‖)`, one QR of `[J S⁻¹ | r]` and an SVD of its `R` serving every
//!    trial damping. A trial step that leaves the stability region (`|z| ≥ 1`, or `Re s ≥ 0`) is
//!    not admissible, and is refused like one that increases `V`, when the start was stable.
//!
//! The parametrisation is redundant: a similarity `(T⁻¹AT, T⁻¹B, CT, D)` leaves `G` unchanged, so
//! `J` has `n²` (numerically) zero singular values. The damping makes these gauge directions
//! harmless — the residual has no component along them and the step none either — so no canonical
//! form (whose conditioning can be poor) is needed. It stops on a relative decrease of `V` or a
//! relative step below [`FrfRefineOptions::tolerance`], `V` at the rounding level
//! `10⁻²⁶ Σ w²|Ĝ|²`, no damping giving a decrease, or [`FrfRefineOptions::max_iterations`]
//! Jacobians. `V` never increases from the (stabilised) start, so without an unstable start the
//! refined fit is never worse than the subspace one.
//!
//! # Cost
//!
//! Per iteration `L (n³ + n²(p + m))` for the resolvents, `L p m P` to fill the Jacobian and
//! `2 (2Lpm) P²` for its QR (`P` parameters): 2000 lines at order 8, one channel, is a few
//! milliseconds.

use super::mckelvey::{Domain, bilinear_period, unit_circle_points, weights};
use super::{FrequencyError, Frf, solve_right};
use crate::refine::{LeastSquaresProblem, LmSettings, StopWording, levenberg_marquardt, linear_step};
use faer::{Mat, c64};
use lti::StateSpace;
use lti::convert::Discretization;
use std::f64::consts::PI;

/// Settings of [`refine_frf`]. `Default`: no variance weighting, `D` estimated, 100 iterations,
/// tolerance `1e-10`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrfRefineOptions {
    /// Weigh each line and channel by `1/σ` from the FRF's variance (the FRF must have one).
    pub weight_by_variance: bool,
    /// Estimate `D`; when off, `D` stays as in the start (a strictly proper start stays so).
    pub feedthrough: bool,
    /// The most Jacobians evaluated; at least 1.
    pub max_iterations: usize,
    /// Relative decrease of `V`, and relative step size, below which it stops; in `(0, 1)`.
    pub tolerance: f64,
}

impl Default for FrfRefineOptions {
    fn default() -> Self {
        FrfRefineOptions {
            weight_by_variance: false,
            feedthrough: true,
            max_iterations: 100,
            tolerance: 1e-10,
        }
    }
}

/// The refined model and the course of the fit.
#[derive(Clone, Debug)]
pub struct FrfRefined {
    /// The refined model, in the start's time domain (same `dt`).
    pub system: StateSpace,
    /// `V` of the start as given.
    pub initial_cost: f64,
    /// `V` of the refined model (`≤ initial_cost` unless the start was unstable and stabilised).
    pub final_cost: f64,
    /// `Σ w²|Ĝ|²`: the cost of the zero model, the scale of the fit.
    pub signal: f64,
    /// Jacobians evaluated.
    pub iterations: usize,
    /// Why it stopped.
    pub stop_reason: String,
    /// `V` after stabilisation and each accepted step (non-increasing).
    pub cost_history: Vec<f64>,
    /// When the start was unstable: how many poles were reflected before the refinement.
    pub stabilised_start: Option<usize>,
    /// Whether the refined model is stable.
    pub stable: bool,
}

impl FrfRefined {
    /// The weighted fit `100 (1 − √(V/Σ w²|Ĝ|²))` of a cost, in %.
    pub fn fit_percent(&self, cost: f64) -> f64 {
        100.0 * (1.0 - (cost / self.signal).sqrt())
    }
    /// The weighted fit of the start, %.
    pub fn initial_fit_percent(&self) -> f64 {
        self.fit_percent(self.initial_cost)
    }
    /// The weighted fit of the refined model, %.
    pub fn final_fit_percent(&self) -> f64 {
        self.fit_percent(self.final_cost)
    }
}

/// The FRF, its points in the model's variable, the weights, and the parameter layout.
struct Problem<'a> {
    frf: &'a Frf,
    /// `λ_k`: `z_k` or `s_k`.
    points: Vec<c64>,
    /// `w` per line and channel, `(k·p + o)·m + j`.
    w: Vec<f64>,
    n: usize,
    m: usize,
    p: usize,
    feedthrough: bool,
    /// Stability region: the unit disc (discrete) or the left half plane (continuous).
    discrete: bool,
}

/// `A`, `B`, `C`, `D` row-major.
#[derive(Clone)]
struct Matrices {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

impl Problem<'_> {
    fn n_params(&self) -> usize {
        let (n, m, p) = (self.n, self.m, self.p);
        n * n + n * m + p * n + if self.feedthrough { p * m } else { 0 }
    }
    fn n_residuals(&self) -> usize {
        2 * self.frf.len() * self.p * self.m
    }
    /// The indices of `B`'s and (with feedthrough) `D`'s entries in `θ`: the linear parameters.
    fn linear_parameters(&self) -> Vec<usize> {
        let (b_at, c_at, d_at) = (self.n * self.n, self.n * self.n + self.n * self.m, self.n_params());
        (b_at..c_at).chain(c_at + self.p * self.n..d_at).collect()
    }
    fn pack(&self, x: &Matrices) -> Vec<f64> {
        let mut theta = [x.a.as_slice(), &x.b, &x.c].concat();
        if self.feedthrough {
            theta.extend_from_slice(&x.d);
        }
        theta
    }
    fn unpack(&self, theta: &[f64], d_fixed: &[f64]) -> Matrices {
        let (n, m, p) = (self.n, self.m, self.p);
        let (a, rest) = theta.split_at(n * n);
        let (b, rest) = rest.split_at(n * m);
        let (c, rest) = rest.split_at(p * n);
        Matrices {
            a: a.to_vec(),
            b: b.to_vec(),
            c: c.to_vec(),
            d: if self.feedthrough { rest.to_vec() } else { d_fixed.to_vec() },
        }
    }

    /// `C R` (`p × n`) and, when asked, `(R B)ᵀ` (`m × n`) at `λ`, row-major; `None` at a pole.
    fn resolvents(&self, x: &Matrices, lambda: c64, with_rb: bool) -> Option<(Vec<c64>, Vec<c64>)> {
        let (n, m, p) = (self.n, self.m, self.p);
        let shifted: Vec<c64> = (0..n * n)
            .map(|ij| {
                let diag = if ij / n == ij % n { lambda } else { c64::new(0.0, 0.0) };
                diag - x.a[ij]
            })
            .collect();
        let c_rows: Vec<c64> = x.c.iter().map(|v| c64::new(*v, 0.0)).collect();
        let cr = solve_right(&shifted, n, &c_rows, p)?;
        if !with_rb {
            return Some((cr, Vec::new()));
        }
        // (λI − A) X = B  ⇔  Xᵀ (λI − A)ᵀ = Bᵀ.
        let shifted_t: Vec<c64> = (0..n * n).map(|ij| shifted[(ij % n) * n + ij / n]).collect();
        let b_t: Vec<c64> = (0..m * n).map(|ji| c64::new(x.b[(ji % n) * m + ji / n], 0.0)).collect();
        let rb_t = solve_right(&shifted_t, n, &b_t, m)?;
        Some((cr, rb_t))
    }

    /// The model's response at line `k` from `C R`: `G_oj = D_oj + Σ_a (CR)_oa B_aj`.
    fn response(&self, x: &Matrices, cr: &[c64], o: usize, j: usize) -> c64 {
        let (n, m) = (self.n, self.m);
        (0..n).map(|a| cr[o * n + a] * x.b[a * m + j]).sum::<c64>() + x.d[o * m + j]
    }

    /// `V(θ)`, `∞` when a line is a pole.
    fn cost(&self, x: &Matrices) -> f64 {
        let (m, p) = (self.m, self.p);
        let mut v = 0.0;
        for (k, &lambda) in self.points.iter().enumerate() {
            let Some((cr, _)) = self.resolvents(x, lambda, false) else { return f64::INFINITY };
            for o in 0..p {
                for j in 0..m {
                    let w = self.w[(k * p + o) * m + j];
                    v += w * w * (self.frf.value(k, o, j) - self.response(x, &cr, o, j)).norm_sqr();
                }
            }
        }
        if v.is_finite() { v } else { f64::INFINITY }
    }

    /// `[J | r]`: the Jacobian of the response, weighted, beside the weighted residual
    /// `w (Ĝ − G)`; `None` when a line is a pole.
    fn jacobian_and_residual(&self, x: &Matrices) -> Option<Mat<f64>> {
        let (n, m, p) = (self.n, self.m, self.p);
        let params = self.n_params();
        let (b_at, c_at, d_at) = (n * n, n * n + n * m, n * n + n * m + p * n);
        let mut aug = Mat::<f64>::zeros(self.n_residuals(), params + 1);
        for (k, &lambda) in self.points.iter().enumerate() {
            let (cr, rb_t) = self.resolvents(x, lambda, true)?;
            for o in 0..p {
                for j in 0..m {
                    let at = (k * p + o) * m + j;
                    let w = self.w[at];
                    let (re, im) = (2 * at, 2 * at + 1);
                    let mut put = |col: usize, v: c64| {
                        aug[(re, col)] = v.re * w;
                        aug[(im, col)] = v.im * w;
                    };
                    for a in 0..n {
                        let cr_oa = cr[o * n + a];
                        for b in 0..n {
                            put(a * n + b, cr_oa * rb_t[j * n + b]);
                        }
                        put(b_at + a * m + j, cr_oa);
                        put(c_at + o * n + a, rb_t[j * n + a]);
                    }
                    if self.feedthrough {
                        put(d_at + o * m + j, c64::new(1.0, 0.0));
                    }
                    put(params, self.frf.value(k, o, j) - self.response(x, &cr, o, j));
                }
            }
        }
        (0..aug.ncols()).all(|q| aug.col(q).iter().all(|v| v.is_finite())).then_some(aug)
    }

    /// Whether `a` is inside the stability region, or `None` if its eigenvalues fail.
    fn is_stable(&self, a: &[f64]) -> Option<bool> {
        let eig = lti::poles::eigenvalues(matrix(a, self.n, self.n).as_ref()).ok()?;
        Some(if self.discrete { eig.iter().all(|z| z.norm() < 1.0) } else { eig.iter().all(|s| s.re < 0.0) })
    }
}

/// The weighted fit as a least-squares problem in `θ = (A, B, C[, D])`.
struct FrfFit<'a> {
    problem: &'a Problem<'a>,
    /// `D` when it is not estimated.
    d_fixed: &'a [f64],
    /// Refuse trials outside the stability region (the start was stable).
    keep_stable: bool,
}

impl LeastSquaresProblem for FrfFit<'_> {
    fn jacobian_and_residual(&self, theta: &[f64]) -> Option<Mat<f64>> {
        self.problem.jacobian_and_residual(&self.problem.unpack(theta, self.d_fixed))
    }
    fn cost(&self, theta: &[f64]) -> f64 {
        self.problem.cost(&self.problem.unpack(theta, self.d_fixed))
    }
    fn admissible(&self, theta: &[f64]) -> bool {
        !self.keep_stable || self.problem.is_stable(&self.problem.unpack(theta, self.d_fixed).a) == Some(true)
    }
}

fn matrix(v: &[f64], rows: usize, cols: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| v[i * cols + j])
}
fn row_major(x: &Mat<f64>) -> Vec<f64> {
    (0..x.nrows() * x.ncols()).map(|ij| x[(ij / x.ncols(), ij % x.ncols())]).collect()
}

/// Refines `start` to minimise the weighted fit to `frf` (see the module docs). The model's time
/// domain is the start's: discrete with its `dt` (the FRF's lines below its Nyquist frequency),
/// or continuous.
///
/// Errors, each one line: a start without states or of another size than the FRF, options out of
/// range, `weight_by_variance` on an FRF without variance, a start with a pole on a line.
pub fn refine_frf(
    start: &StateSpace,
    frf: &Frf,
    opts: &FrfRefineOptions,
) -> Result<FrfRefined, FrequencyError> {
    if opts.max_iterations == 0 {
        return Err(FrequencyError::Option("the refinement needs at least 1 iteration".into()));
    }
    if !(opts.tolerance > 0.0 && opts.tolerance < 1.0) {
        return Err(FrequencyError::Option(format!(
            "the refinement's tolerance must lie strictly between 0 and 1, got {}",
            opts.tolerance
        )));
    }
    let (n, m, p) = (start.order(), start.n_inputs(), start.n_outputs());
    if n == 0 {
        return Err(FrequencyError::Data(
            "the model has no states; the refinement needs at least one".into(),
        ));
    }
    if (p, m) != (frf.n_outputs(), frf.n_inputs()) {
        return Err(FrequencyError::Data(format!(
            "the model has {p} outputs and {m} inputs, the FRF {} and {}",
            frf.n_outputs(),
            frf.n_inputs()
        )));
    }
    let points = match start.dt() {
        Some(dt) => unit_circle_points(frf, Domain::Discrete { dt })?.0,
        None => frf.freqs_hz.iter().map(|f| c64::new(0.0, 2.0 * PI * f)).collect(),
    };
    let problem = Problem {
        frf,
        points,
        w: weights(frf, opts.weight_by_variance)?,
        n,
        m,
        p,
        feedthrough: opts.feedthrough,
        discrete: start.is_discrete(),
    };
    let given = Matrices {
        a: row_major(start.a()),
        b: row_major(start.b()),
        c: row_major(start.c()),
        d: row_major(start.d()),
    };
    let d_fixed = given.d.clone();
    let initial_cost = problem.cost(&given);
    if !initial_cost.is_finite() {
        return Err(FrequencyError::Numerical(
            "the start model has a pole on a line of the FRF; refine from another model".into(),
        ));
    }
    let signal: f64 = (0..frf.len())
        .flat_map(|k| (0..p).flat_map(move |o| (0..m).map(move |j| (k, o, j))))
        .map(|(k, o, j)| problem.w[(k * p + o) * m + j].powi(2) * frf.value(k, o, j).norm_sqr())
        .sum();
    if signal.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(FrequencyError::Data("the FRF is zero on every line; there is nothing to fit".into()));
    }

    // 1. Stabilise an unstable start.
    let mut current = given.clone();
    let mut stabilised_start = None;
    if problem.is_stable(&current.a) == Some(false)
        && let Some(a) = reflected(start, frf)?
    {
        let before = start.eigenvalues().map_err(|e| FrequencyError::Numerical(e.to_string()))?;
        let after =
            lti::poles::eigenvalues(a.as_ref()).map_err(|e| FrequencyError::Numerical(e.to_string()))?;
        let moved = crate::identify::system::match_poles(&before, &after)
            .into_iter()
            .filter(|(z, w)| (z - w).norm() > 1e-9 * z.norm().max(1.0))
            .count();
        current.a = row_major(&a);
        stabilised_start = Some(moved);
    }
    let start_stable = problem.is_stable(&current.a) == Some(true);
    let mut theta = problem.pack(&current);
    let mut cost = problem.cost(&current);
    let mut cost_history = Vec::new();
    if cost.is_finite() {
        cost_history.push(cost);
    }

    // 2. The exact least-squares B, D for the start's A, C.
    let fit = FrfFit { problem: &problem, d_fixed: &d_fixed, keep_stable: start_stable };
    if let Some((better, better_cost)) = linear_step(&fit, &theta, cost, &problem.linear_parameters()) {
        theta = better;
        cost = better_cost;
        cost_history.push(cost);
    }
    if !cost.is_finite() {
        return Err(FrequencyError::Numerical(
            "the stabilised start has a pole on a line of the FRF; refine from another model".into(),
        ));
    }

    // 3. Levenberg–Marquardt.
    let settings = LmSettings {
        max_iterations: opts.max_iterations,
        tolerance: opts.tolerance,
        rounding_floor: 1e-26 * signal,
    };
    let outcome = levenberg_marquardt(&fit, theta, cost, &settings)
        .map_err(|e| FrequencyError::Numerical(e.to_string()))?;
    let (theta, cost, iterations) = (outcome.theta, outcome.cost, outcome.iterations);
    cost_history.extend(outcome.accepted_costs);
    let stop_reason = outcome.stop.describe(&StopWording {
        data: "the FRF",
        model: "response",
        not_finite_because: " (a pole on a line)",
        boundary_note: "; the last refused step left the stability region: the optimum lies at or beyond its boundary",
    });

    let x = problem.unpack(&theta, &d_fixed);
    let stable = problem.is_stable(&x.a) == Some(true);
    let system = StateSpace::new(
        matrix(&x.a, n, n),
        matrix(&x.b, n, m),
        matrix(&x.c, p, n),
        matrix(&x.d, p, m),
        start.dt(),
    )
    .map_err(|e| FrequencyError::Numerical(format!("the refined model is not valid: {e}")))?;
    Ok(FrfRefined {
        system,
        initial_cost,
        final_cost: cost,
        signal,
        iterations,
        stop_reason,
        cost_history,
        stabilised_start,
        stable,
    })
}

/// The start's `A` with its unstable poles reflected (`z → 1/z̄`; a continuous model through the
/// bilinear map of the FRF's band, where this is `s → −s̄`); `None` if they cannot be.
fn reflected(start: &StateSpace, frf: &Frf) -> Result<Option<Mat<f64>>, FrequencyError> {
    let numerical = |e: lti::Error| FrequencyError::Numerical(format!("stabilising the start: {e}"));
    let reflect = |a: &Mat<f64>| {
        crate::identify::system::reflect_unstable_poles(a)
            .map_err(|e| FrequencyError::Numerical(e.to_string()))
    };
    if start.is_discrete() {
        return reflect(start.a());
    }
    let t = bilinear_period(frf)?;
    let tustin = Discretization::Tustin { prewarp_hz: None };
    let image = start.c2d(t, tustin).map_err(numerical)?;
    let Some(a_d) = reflect(image.a())? else { return Ok(None) };
    let back = StateSpace::discrete(a_d, image.b().clone(), image.c().clone(), image.d().clone(), t)
        .and_then(|sd| sd.d2c(tustin))
        .map_err(numerical)?;
    Ok(Some(back.a().clone()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frequency::mckelvey::{FrfOptions, FrfOrder, identify_frf};
    use lti::random::RandomStable;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_distr::StandardNormal;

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

    /// The largest relative error `|G − Ĝ| / max|Ĝ|` over lines and channels.
    fn response_error(system: &StateSpace, frf: &Frf) -> f64 {
        let r = system.freq_response(&frf.freqs_hz).unwrap();
        let scale = frf.values().iter().fold(0.0_f64, |a, v| a.max(v.norm()));
        let (p, m) = (frf.n_outputs(), frf.n_inputs());
        (0..frf.len())
            .flat_map(|k| (0..p).flat_map(move |o| (0..m).map(move |j| (k, o, j))))
            .map(|(k, o, j)| (r.value(k, o, j) - frf.value(k, o, j)).norm() / scale)
            .fold(0.0, f64::max)
    }

    fn pole_distance(found: &[c64], truth: &[c64]) -> f64 {
        let one_way = |a: &[c64], b: &[c64]| {
            a.iter()
                .map(|x| b.iter().map(|y| (x - y).norm()).fold(f64::INFINITY, f64::min))
                .fold(0.0, f64::max)
        };
        one_way(found, truth).max(one_way(truth, found))
    }

    /// Every entry of the model times `1 + ε g`, `g` standard normal.
    fn perturbed(system: &StateSpace, relative: f64, seed: u64) -> StateSpace {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut jitter = |x: &Mat<f64>| {
            Mat::from_fn(x.nrows(), x.ncols(), |i, j| {
                let g: f64 = rng.sample(StandardNormal);
                x[(i, j)] * (1.0 + relative * g)
            })
        };
        let (a, b, c, d) = (jitter(system.a()), jitter(system.b()), jitter(system.c()), jitter(system.d()));
        StateSpace::new(a, b, c, d, system.dt()).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        /// Noise-free FRFs of random stable MIMO systems, discrete on a log grid and continuous on
        /// a log grid: from a start with every entry perturbed by 2 %, the refinement recovers the
        /// response and the poles to 1e-8.
        #[test]
        fn noise_free_frf_is_recovered_from_a_perturbed_start(
            seed in 0u64..10_000, n in 1usize..6, m in 1usize..3, p in 1usize..3, continuous in any::<bool>()
        ) {
            let drawn = RandomStable::new(n, m, p).seed(seed).radius(0.3, 0.9).build().unwrap();
            let dt = drawn.system.dt().unwrap();
            let truth = if continuous { drawn.system.d2c(Discretization::Zoh).unwrap() } else { drawn.system.clone() };
            let poles = truth.eigenvalues().unwrap();
            let nyquist = 0.5 / dt;
            let freqs = lti::freq::log_space(nyquist * 1e-3, nyquist * 0.999, 150);
            let frf = frf_of(&truth, &freqs);
            let start = perturbed(&truth, 0.02, seed + 1);
            let refined = refine_frf(&start, &frf, &FrfRefineOptions::default()).unwrap();
            prop_assert_eq!(refined.system.is_discrete(), !continuous);
            let error = response_error(&refined.system, &frf);
            prop_assert!(error < 1e-8, "response error {error:e} ({})", refined.stop_reason);
            let found = refined.system.eigenvalues().unwrap();
            let scale = poles.iter().fold(1.0_f64, |a, z| a.max(z.norm()));
            let distance = pole_distance(&found, &poles) / scale;
            prop_assert!(distance < 1e-8, "pole error {distance:e}: {found:?} vs {poles:?}");
            prop_assert!(refined.final_cost <= refined.initial_cost);
            prop_assert!(refined.cost_history.windows(2).all(|w| w[1] <= w[0]));
        }
    }

    /// Complex Gaussian noise of a known, line-dependent variance on the FRF of a lightly damped
    /// random system, the variance in the file: from the weighted subspace estimate, the weighted
    /// fit never gets worse, the model stays stable, and the cost lands where the theory says —
    /// at or below the true system's (the true system is one of the candidates), near its
    /// expectation `Lpm` (each weighted complex residual has unit variance), and below the true
    /// system's by `χ²_P'/2` on average, `P' = n(m + p) + pm` the parameters that are not gauge
    /// (each fitted real parameter absorbs one real noise component of variance 1/2).
    #[test]
    fn noisy_frf_weighted_fit_never_worse_than_the_start() {
        let seeds = 0..8u64;
        let mut gained = Vec::new();
        for seed in seeds.clone() {
            let drawn = RandomStable::new(4, 1, 2).seed(seed).radius(0.8, 0.98).build().unwrap();
            let dt = drawn.system.dt().unwrap();
            let freqs = lti::freq::lin_space(0.5 / dt * 0.002, 0.5 / dt * 0.998, 400);
            let clean = frf_of(&drawn.system, &freqs);
            let mut rng = rand::rngs::StdRng::seed_from_u64(100 + seed);
            let scale = clean.values().iter().map(|v| v.norm()).sum::<f64>() / clean.values().len() as f64;
            let variance: Vec<f64> =
                (0..clean.values().len()).map(|i| (0.02 * scale * (1.0 + (i % 7) as f64)).powi(2)).collect();
            let noisy: Vec<c64> = clean
                .values()
                .iter()
                .zip(&variance)
                .map(|(v, var)| {
                    let (g1, g2): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
                    v + c64::new(g1, g2) * (var / 2.0).sqrt()
                })
                .collect();
            let frf = Frf::new(freqs.clone(), clean.output_names.clone(), clean.input_names.clone(), noisy)
                .unwrap()
                .with_variance(variance)
                .unwrap();
            let opts = FrfOptions {
                domain: Domain::Discrete { dt },
                order: FrfOrder::Fixed(4),
                horizon: None,
                weight_by_variance: true,
                feedthrough: true,
            };
            let start = identify_frf(&frf, &opts).unwrap().system;
            let ropts = FrfRefineOptions { weight_by_variance: true, ..FrfRefineOptions::default() };
            let refined = refine_frf(&start, &frf, &ropts).unwrap();
            let truth_cost =
                refine_frf(&drawn.system, &frf, &FrfRefineOptions { max_iterations: 1, ..ropts })
                    .unwrap()
                    .initial_cost;
            let values = (frf.len() * 2) as f64;
            eprintln!(
                "seed {seed}: V start {:.1}, refined {:.1}, truth {truth_cost:.1}, Lpm {values}; {}",
                refined.initial_cost, refined.final_cost, refined.stop_reason
            );
            assert!(refined.final_cost <= refined.initial_cost);
            assert!(refined.final_fit_percent() >= refined.initial_fit_percent());
            assert!(refined.stable && refined.system.is_stable().unwrap());
            assert!(refined.final_cost <= truth_cost * (1.0 + 1e-9), "{} > {truth_cost}", refined.final_cost);
            let sd = values.sqrt();
            assert!((refined.final_cost - values).abs() < 5.0 * sd, "V {} vs {values}", refined.final_cost);
            gained.push(truth_cost - refined.final_cost);
        }
        // E = P'/2 = 7, standard deviation √P'/2 per seed.
        let free = (4 * (1 + 2) + 2) as f64;
        let mean = gained.iter().sum::<f64>() / gained.len() as f64;
        let sd = free.sqrt() / 2.0 / (gained.len() as f64).sqrt();
        assert!(
            (mean - free / 2.0).abs() < 4.0 * sd,
            "mean gain over the truth {mean}, expected {}",
            free / 2.0
        );
    }

    /// An unstable start (the true model's poles reflected outside the circle) is stabilised
    /// first, and the refinement then finds the stable truth exactly.
    #[test]
    fn an_unstable_start_is_reflected_and_refined_to_the_stable_truth() {
        let drawn = RandomStable::new(3, 1, 1).seed(7).radius(0.5, 0.9).build().unwrap();
        let dt = drawn.system.dt().unwrap();
        let freqs = lti::freq::lin_space(1.0, 0.5 / dt * 0.99, 200);
        let frf = frf_of(&drawn.system, &freqs);
        let a = drawn.system.a();
        // A⁻¹ has the poles 1/z: all outside.
        let a_inv = {
            use faer::linalg::solvers::Solve;
            a.partial_piv_lu().solve(Mat::<f64>::identity(3, 3))
        };
        let start = StateSpace::discrete(
            a_inv,
            drawn.system.b().clone(),
            drawn.system.c().clone(),
            drawn.system.d().clone(),
            dt,
        )
        .unwrap();
        let refined = refine_frf(&start, &frf, &FrfRefineOptions::default()).unwrap();
        assert_eq!(refined.stabilised_start, Some(3));
        assert!(refined.stable);
        assert!(response_error(&refined.system, &frf) < 1e-8, "{}", refined.stop_reason);
    }

    /// Without feedthrough `D` stays at the start's zero, for a discrete and a continuous model.
    #[test]
    fn without_feedthrough_d_stays_zero() {
        let drawn = RandomStable::new(3, 1, 1).seed(3).radius(0.5, 0.9).feedthrough(false).build().unwrap();
        let freqs = lti::freq::log_space(1.0, 0.5 / drawn.system.dt().unwrap() * 0.99, 100);
        for truth in [drawn.system.clone(), drawn.system.d2c(Discretization::Zoh).unwrap()] {
            let frf = frf_of(&truth, &freqs);
            let mut start = perturbed(&truth, 0.02, 11);
            start = StateSpace::new(
                start.a().clone(),
                start.b().clone(),
                start.c().clone(),
                Mat::zeros(1, 1),
                start.dt(),
            )
            .unwrap();
            let refined =
                refine_frf(&start, &frf, &FrfRefineOptions { feedthrough: false, ..Default::default() })
                    .unwrap();
            assert_eq!(refined.system.d()[(0, 0)], 0.0);
            assert!(response_error(&refined.system, &frf) < 1e-8, "{}", refined.stop_reason);
        }
    }

    #[test]
    fn bad_input_is_one_clear_error() {
        let drawn = RandomStable::new(2, 1, 1).seed(1).build().unwrap();
        let frf = frf_of(&drawn.system, &[1.0, 2.0, 3.0]);
        let e =
            refine_frf(&drawn.system, &frf, &FrfRefineOptions { max_iterations: 0, ..Default::default() });
        assert!(e.unwrap_err().to_string().contains("at least 1 iteration"));
        let e = refine_frf(
            &drawn.system,
            &frf,
            &FrfRefineOptions { weight_by_variance: true, ..Default::default() },
        );
        assert!(e.unwrap_err().to_string().contains("variance"));
        let two = RandomStable::new(2, 2, 1).seed(1).build().unwrap();
        let e = refine_frf(&two.system, &frf, &FrfRefineOptions::default());
        assert!(e.unwrap_err().to_string().contains("2 inputs"));
    }
}
