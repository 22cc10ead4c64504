//! Output-error refinement of a discrete model: Levenberg–Marquardt on the simulation error.
//!
//! A subspace estimate ([`crate::identify`]) is consistent, but it is not the model that
//! simulates the data best: it minimises no criterion of the simulated output. The mature remedy
//! (MATLAB's `n4sid` with `Focus = 'simulation'`, then `pem`/`oe`) is to start from it and
//! minimise the **output-error criterion**
//!
//! ```text
//! V(θ) = Σ_experiments Σ_k Σ_r ( (y_r[k] − ŷ_r[k](θ)) / σ_r )²,
//! ŷ[k] = C x[k] + D u[k],   x[k+1] = A x[k] + B u[k],   x[0] = x0 (one per experiment),
//! ```
//!
//! over `θ = (A, B, C, D, x0₁, …, x0_E)` — every entry, `n² + n m + p n + p m + E n` numbers
//! (`D` stays as given with [`RefineOptions::feedthrough`] `= false`). `σ_r` is the sample standard
//! deviation of output `r` over all experiments when [`RefineOptions::scale_outputs`] is on (the
//! default), so that channels in different units weigh alike and `V/N` is a sum of squared
//! normalised errors; with it off, `σ_r = 1`.
//!
//! # First step: the linear part
//!
//! For fixed `A` and `C` the output is *linear* in `B`, `D` and the `x0`, so the best of these for
//! the start's `A`, `C` is a linear least-squares problem (SLICOT IB01CD's, here on the weighted
//! criterion). Its regressors are exactly the Jacobian's columns for `B`, `D`, `x0`, so it costs
//! one Jacobian; it is solved first (through an SVD of the column-scaled columns, dropping singular
//! values below `10⁻¹²` of the largest), and kept when it lowers `V`. It moves the start close to
//! the optimum in most of its coordinates and avoids some poor local minima of the full problem.
//!
//! # Levenberg–Marquardt
//!
//! With the residual `r(θ) = (y − ŷ(θ))/σ` and its Jacobian `J = ∂ŷ/∂θ / σ` (the `sensitivity` submodule
//! computes `J` by simulating the forward sensitivity equations, about one simulation per
//! parameter), a step `δ` minimises the linearised cost plus a damping term,
//!
//! ```text
//! min_δ ‖r − J δ‖² + λ ‖D δ‖²,        D = diag(‖J e_i‖)  (Marquardt's scaling)
//! ```
//!
//! Writing `J D⁻¹ = Q R` (QR of `[J D⁻¹ | r]`, which also gives `z = Qᵀ r`) and `R = U S Vᵀ`, the
//! step for any `λ` is `D δ = Σ_q v_q s_q (u_qᵀ z)/(s_q² + λ)`, and the decrease the linear model
//! predicts is `Σ_q (u_qᵀ z)² (1 − (λ/(s_q² + λ))²)`. One factorisation per Jacobian thus serves
//! every trial `λ`. The full parametrisation is redundant — a similarity `(T⁻¹AT, T⁻¹B, CT, D,
//! T⁻¹x0)` leaves `ŷ` unchanged, so `J` has `n²` (numerically) zero singular values. The
//! damping makes these directions harmless: their `u_qᵀ z` is zero and the step has no component
//! along them.
//!
//! The iteration is [`levenberg_marquardt`] (the [`lm`] module, shared with the frequency-domain
//! refinement [`crate::frequency::refine`]), whose docs state it in full. The damping follows
//! Nielsen's rule: `λ₀ = 10⁻³ max s_q²`; with the gain ratio
//! `ρ = (V(θ) − V(θ + δ)) / predicted decrease`, a step with `ρ > 0` is taken and
//! `λ ← λ·max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2`; otherwise `λ ← λν`, `ν ← 2ν`. When the start is
//! stable, a step whose `A` has spectral radius `≥ 1` is refused like a step that increases `V`,
//! so the refined model stays stable.
//!
//! It stops when an accepted step decreases `V` by less than [`RefineOptions::tolerance`]
//! (relative), when the step is smaller than `tolerance·(‖θ‖ + tolerance)`, when `V` is at the
//! rounding level of `Σ(y/σ)²`, when no damping gives a decrease (the stop reason says so when
//! the last refused step was one that left the unit circle: the output-error optimum then lies
//! at or beyond the stability boundary, and the result has a pole just inside it), or after
//! [`RefineOptions::max_iterations`] Jacobians. `V` never increases; the start's `x0` are the least-squares ones
//! ([`crate::validate::estimate_initial_state`]), so [`Refined::initial_cost`] is the best
//! the start model can do, and a refinement that finds nothing better returns the start.
//!
//! # On the DaISy sets
//!
//! Validation fit % per output (least-squares `x0` on the validation part, raw data), MOESP start
//! with the literature's order and horizon, default options; "peers" is the better of SLICOT and
//! SIPPY per output (`scripts/results/daisy_peers.md`); the tests check these numbers.
//!
//! ```text
//! set            output   peers   MOESP   refined
//! dryer          y1       89.16   88.97   91.28   (estimation = validation, 1:1000)
//! CD player arm  y1       67.55   57.88   68.29
//!                y2       76.41   69.92   79.36
//! glass furnace  y1…y6    40.94 39.68 40.86 72.14 72.99 46.15
//!                  MOESP  37.30 35.58 36.78 66.45 69.71 43.01
//!                refined  59.10 53.53 52.95 70.09 73.73 65.64
//! evaporator     y1…y3    56.85 52.11 54.22
//!                  MOESP  45.84 51.76 49.57
//!                refined  43.57 48.14 59.66
//! ```
//!
//! On the glass furnace and the evaporator every subspace start (MOESP, N4SID, CVA; `B`, `D` from
//! the states or by simulation least squares) converges to the same minimum, so the outputs that
//! lose (glass furnace y4, evaporator y1, y2) are the output-error criterion's verdict at this
//! order, not a failure of the search: that minimum fits the estimation part better on every
//! output (evaporator 55.7 / 52.1 / 52.4 % against 41.3 / 53.0 / 47.8 %) but validates worse on
//! those. The CD arm has several minima (from N4SID: 76.31 / 82.28 %), with a pole pressed against
//! the unit circle by the stability constraint.
//!
//! # Cost
//!
//! A Jacobian costs `N n³(n + m)` multiply-adds for the sensitivities and `2 N p P²` for the QR
//! (`P` parameters, `N p` residuals); for `n ≤ 10`, `N ≤ 10⁴` that is milliseconds per iteration.

pub mod lm;
pub(crate) mod sensitivity;

#[cfg(test)]
mod tests;

use crate::data::Experiment;
use crate::validate::{ValidateError, estimate_initial_state};
use faer::Mat;
pub use lm::{
    LeastSquaresProblem, LmError, LmOutcome, LmSettings, LmStop, StopWording, levenberg_marquardt,
    linear_least_squares, linear_step,
};
use lti::StateSpace;
use sensitivity::{Layout, Matrices, jacobian_and_residual, matrix, residuals, row_major};
use thiserror::Error;

/// Why a model cannot be refined.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RefineError {
    /// Refinement simulates in discrete time.
    #[error("the model is continuous-time; output-error refinement needs a discrete-time model")]
    Continuous,
    /// No dynamics to refine.
    #[error("the model has no states; output-error refinement needs at least one")]
    NoStates,
    /// No experiments given.
    #[error("no experiments to refine on")]
    NoExperiments,
    /// Model and data do not fit together (input/output counts, lengths, empty records).
    #[error("the data do not fit the model: {0}")]
    Data(String),
    /// An option out of range.
    #[error("invalid refinement option: {0}")]
    InvalidOption(String),
    /// A numerical method failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

impl From<ValidateError> for RefineError {
    fn from(e: ValidateError) -> Self {
        match e {
            ValidateError::Continuous => RefineError::Continuous,
            ValidateError::NoExperiments => RefineError::NoExperiments,
            ValidateError::Lti(err) => RefineError::Numerical(err.to_string()),
            other => RefineError::Data(other.to_string()),
        }
    }
}

/// Settings of [`refine_output_error`]. `Default`: 50 iterations, tolerance `1e-8`, outputs
/// scaled by their standard deviation, `D` estimated.
#[derive(Clone, Debug, PartialEq)]
pub struct RefineOptions {
    /// The most Jacobians evaluated (iterations of Levenberg–Marquardt); at least 1.
    pub max_iterations: usize,
    /// Relative decrease of the cost, and relative step size, below which it stops; in `(0, 1)`.
    pub tolerance: f64,
    /// Weigh each output by `1/σ` (its sample standard deviation), so channels of different units
    /// count alike. On by default.
    pub scale_outputs: bool,
    /// Estimate `D`; when off, `D` stays as given (usually zero).
    pub feedthrough: bool,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions { max_iterations: 50, tolerance: 1e-8, scale_outputs: true, feedthrough: true }
    }
}

impl RefineOptions {
    /// A builder starting from the defaults.
    pub fn builder() -> RefineOptionsBuilder {
        RefineOptionsBuilder { options: RefineOptions::default() }
    }

    /// Checks the ranges (`max_iterations ≥ 1`, `0 < tolerance < 1`).
    pub fn validate(&self) -> Result<(), RefineError> {
        if self.max_iterations == 0 {
            return Err(RefineError::InvalidOption("max_iterations must be at least 1".into()));
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(RefineError::InvalidOption(format!(
                "the tolerance must lie strictly between 0 and 1, got {}",
                self.tolerance
            )));
        }
        Ok(())
    }
}

/// Builder for [`RefineOptions`]; [`RefineOptionsBuilder::build`] validates.
#[derive(Clone, Debug)]
pub struct RefineOptionsBuilder {
    options: RefineOptions,
}

impl RefineOptionsBuilder {
    /// The most iterations (Jacobian evaluations).
    pub fn max_iterations(mut self, k: usize) -> Self {
        self.options.max_iterations = k;
        self
    }
    /// The stopping tolerance (relative cost decrease and step size).
    pub fn tolerance(mut self, tol: f64) -> Self {
        self.options.tolerance = tol;
        self
    }
    /// Whether outputs are weighed by `1/σ`.
    pub fn scale_outputs(mut self, on: bool) -> Self {
        self.options.scale_outputs = on;
        self
    }
    /// Whether `D` is estimated.
    pub fn feedthrough(mut self, on: bool) -> Self {
        self.options.feedthrough = on;
        self
    }
    /// The options, checked.
    pub fn build(self) -> Result<RefineOptions, RefineError> {
        self.options.validate()?;
        Ok(self.options)
    }
}

/// The refined model.
#[derive(Clone, Debug)]
pub struct Refined {
    /// The model (same sample time as the start).
    pub system: StateSpace,
    /// Initial state per experiment, estimated jointly with the model.
    pub x0: Vec<Vec<f64>>,
    /// `V` of the start model with its least-squares `x0`.
    pub initial_cost: f64,
    /// `V` of the refined model (`≤ initial_cost`).
    pub final_cost: f64,
    /// Jacobians evaluated.
    pub iterations: usize,
    /// Why it stopped.
    pub stop_reason: String,
    /// The weight `σ_r` of each output (all 1 without scaling).
    pub output_scale: Vec<f64>,
    /// `V` at the start and after each accepted step (non-increasing).
    pub cost_history: Vec<f64>,
    /// The spectral radius of the refined `A` (below 1 when the start was stable or stabilised).
    pub spectral_radius: f64,
    /// When the start was unstable: how many of its poles were reflected into the unit circle
    /// before the refinement (`None`: the start was stable, or could not be stabilised).
    pub stabilised_start: Option<usize>,
}

impl Refined {
    /// Whether the refined model has a pole within `1e-4` of the unit circle: the output-error
    /// optimum then lies at or beyond the stability boundary, and the model is barely stable.
    pub fn on_stability_boundary(&self) -> bool {
        self.spectral_radius < 1.0 && self.spectral_radius > 1.0 - 1e-4
    }
}

/// Refines `sys` by minimising the output error on `experiments` (see the module documentation).
///
/// Errors on a continuous or zero-order model, data that do not fit the model, and invalid
/// options. The returned cost never exceeds that of the start.
pub fn refine_output_error(
    sys: &StateSpace,
    experiments: &[Experiment],
    options: &RefineOptions,
) -> Result<Refined, RefineError> {
    options.validate()?;
    let (n, m, p) = check_problem(sys, experiments)?;
    let scale = output_scale(experiments, p, options.scale_outputs);
    let x0_start = weighted_initial_states(sys, experiments, &scale)?;
    let lay = Layout { n, m, p, feedthrough: options.feedthrough, experiments: experiments.len() };
    let d_fixed = row_major(sys.d());
    let start =
        Matrices { a: row_major(sys.a()), b: row_major(sys.b()), c: row_major(sys.c()), d: d_fixed.clone() };
    // An unstable start is stabilised first: its unstable poles are reflected into the unit
    // circle (z → 1/z̄, the resonances stay where they are), and the exact least-squares B, D, x0
    // below then fit the reflected A. Output error is then minimised over stable models only, so
    // data that support a stable model give one.
    let mut start = start;
    let mut x0_start = x0_start;
    let mut stabilised_start = None;
    if spectral_radius(&start.a, n)? >= 1.0 {
        let a_start = matrix(&start.a, n, n);
        let reflected = crate::identify::system::reflect_unstable_poles(&a_start)
            .map_err(|e| RefineError::Numerical(e.to_string()))?;
        if let Some(a) = reflected {
            let before = lti::poles::eigenvalues(a_start.as_ref())
                .map_err(|e| RefineError::Numerical(e.to_string()))?;
            let after =
                lti::poles::eigenvalues(a.as_ref()).map_err(|e| RefineError::Numerical(e.to_string()))?;
            let moved = crate::identify::system::match_poles(&before, &after)
                .into_iter()
                .filter(|(z, w)| (z - w).norm() > 1e-9 * z.norm().max(1.0))
                .count();
            start.a = row_major(&a);
            let reflected_sys = StateSpace::discrete(
                a,
                matrix(&start.b, n, m),
                matrix(&start.c, p, n),
                matrix(&start.d, p, m),
                sys.dt().unwrap_or(1.0),
            )
            .map_err(|e| RefineError::Numerical(e.to_string()))?;
            x0_start = weighted_initial_states(&reflected_sys, experiments, &scale)?;
            stabilised_start = Some(moved);
        }
    }
    let mut theta = lay.pack(&start, &x0_start);
    let start_stable = spectral_radius(&start.a, n)? < 1.0;

    let (_, initial_cost) = residuals(&lay, &start, &theta, experiments, &scale);
    if !initial_cost.is_finite() {
        return Err(RefineError::Numerical(
            "the start model's simulation overflows on these data; refine from a stable model".into(),
        ));
    }
    let signal: f64 = experiments
        .iter()
        .map(|e| {
            (0..p)
                .map(|r| e.y.col_as_slice(r).iter().map(|v| (v / scale[r]).powi(2)).sum::<f64>())
                .sum::<f64>()
        })
        .sum();
    let rounding_floor = 1e-26 * signal;

    let problem =
        OutputError { lay: &lay, d_fixed: &d_fixed, experiments, scale: &scale, keep_stable: start_stable };
    let mut cost = initial_cost;
    let mut cost_history = vec![initial_cost];
    // First the exact least-squares B, D and x0 for the start's A and C (a linear problem).
    if let Some((better, better_cost)) = lm::linear_step(&problem, &theta, cost, &lay.linear_parameters()) {
        theta = better;
        cost = better_cost;
        cost_history.push(cost);
    }
    let settings =
        LmSettings { max_iterations: options.max_iterations, tolerance: options.tolerance, rounding_floor };
    let outcome = levenberg_marquardt(&problem, theta, cost, &settings)
        .map_err(|e| RefineError::Numerical(e.to_string()))?;
    let (theta, cost, iterations) = (outcome.theta, outcome.cost, outcome.iterations);
    cost_history.extend(outcome.accepted_costs);
    let stop_reason = outcome.stop.describe(&StopWording {
        data: "the data",
        model: "output",
        not_finite_because: "",
        boundary_note: "; the last refused step left the unit circle: the optimum lies at or beyond the stability boundary",
    });

    let mats = lay.matrices(&theta, &d_fixed);
    let dt = sys.dt().ok_or(RefineError::Continuous)?;
    let system = StateSpace::discrete(
        matrix(&mats.a, n, n),
        matrix(&mats.b, n, m),
        matrix(&mats.c, p, n),
        matrix(&mats.d, p, m),
        dt,
    )
    .map_err(|e| RefineError::Numerical(e.to_string()))?;
    let x0 = (0..experiments.len()).map(|e| lay.x0(&theta, e).to_vec()).collect();
    let spectral_radius = spectral_radius(&mats.a, n)?;
    Ok(Refined {
        system,
        x0,
        initial_cost,
        final_cost: cost,
        iterations,
        stop_reason,
        output_scale: scale,
        cost_history,
        spectral_radius,
        stabilised_start,
    })
}

/// The output-error criterion as a least-squares problem in `θ = (A, B, C, D, x0₁, …)`.
struct OutputError<'a> {
    lay: &'a Layout,
    d_fixed: &'a [f64],
    experiments: &'a [Experiment],
    scale: &'a [f64],
    /// Refuse trials whose `A` has spectral radius `≥ 1` (the start was stable).
    keep_stable: bool,
}

impl LeastSquaresProblem for OutputError<'_> {
    fn jacobian_and_residual(&self, theta: &[f64]) -> Option<Mat<f64>> {
        let mats = self.lay.matrices(theta, self.d_fixed);
        Some(jacobian_and_residual(self.lay, &mats, theta, self.experiments, self.scale))
    }
    fn cost(&self, theta: &[f64]) -> f64 {
        residuals(self.lay, &self.lay.matrices(theta, self.d_fixed), theta, self.experiments, self.scale).1
    }
    fn admissible(&self, theta: &[f64]) -> bool {
        !self.keep_stable
            || spectral_radius(&self.lay.matrices(theta, self.d_fixed).a, self.lay.n)
                .is_ok_and(|rho| rho < 1.0)
    }
}

/// The least-squares `x0` of each experiment for the weighted criterion: that of the model and
/// data with each output divided by `σ_r`.
pub(crate) fn weighted_initial_states(
    sys: &StateSpace,
    exps: &[Experiment],
    scale: &[f64],
) -> Result<Vec<Vec<f64>>, RefineError> {
    let weigh = |x: &Mat<f64>| Mat::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] / scale[i]);
    let weighed = StateSpace::new(sys.a().clone(), sys.b().clone(), weigh(sys.c()), weigh(sys.d()), sys.dt())
        .map_err(|e| RefineError::Numerical(e.to_string()))?;
    exps.iter()
        .map(|e| {
            let y = Mat::from_fn(e.y.nrows(), e.y.ncols(), |k, r| e.y[(k, r)] / scale[r]);
            let exp = Experiment { u: e.u.clone(), y, source: e.source.clone() };
            Ok(estimate_initial_state(&weighed, &exp)?)
        })
        .collect()
}

/// `σ_r` per output over all experiments (1 when scaling is off or the output is constant).
pub(crate) fn output_scale(exps: &[Experiment], p: usize, on: bool) -> Vec<f64> {
    if !on {
        return vec![1.0; p];
    }
    (0..p)
        .map(|r| {
            let count: usize = exps.iter().map(|e| e.n_samples()).sum();
            let mean =
                exps.iter().map(|e| e.y.col_as_slice(r).iter().sum::<f64>()).sum::<f64>() / count as f64;
            let ss: f64 = exps
                .iter()
                .map(|e| e.y.col_as_slice(r).iter().map(|v| (v - mean).powi(2)).sum::<f64>())
                .sum();
            let sd = (ss / (count.max(2) - 1) as f64).sqrt();
            if sd > 0.0 && sd.is_finite() { sd } else { 1.0 }
        })
        .collect()
}

/// The sizes `(n, m, p)` of a discrete model with states whose output error can be formed on
/// `experiments`: finite data of the model's input and output counts.
pub(crate) fn check_problem(
    sys: &StateSpace,
    experiments: &[Experiment],
) -> Result<(usize, usize, usize), RefineError> {
    if !sys.is_discrete() {
        return Err(RefineError::Continuous);
    }
    if experiments.is_empty() {
        return Err(RefineError::NoExperiments);
    }
    let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
    if n == 0 {
        return Err(RefineError::NoStates);
    }
    check_finite(experiments)?;
    for e in experiments {
        check_shapes(sys, e)?;
    }
    Ok((n, m, p))
}

fn check_shapes(sys: &StateSpace, exp: &Experiment) -> Result<(), RefineError> {
    let src = &exp.source;
    if exp.u.nrows() != exp.y.nrows() {
        return Err(RefineError::Data(format!(
            "{src}: {} input samples but {} output samples",
            exp.u.nrows(),
            exp.y.nrows()
        )));
    }
    if exp.u.ncols() != sys.n_inputs() {
        return Err(RefineError::Data(format!(
            "the model has {} inputs but {src} has {}",
            sys.n_inputs(),
            exp.u.ncols()
        )));
    }
    if exp.y.ncols() != sys.n_outputs() {
        return Err(RefineError::Data(format!(
            "the model has {} outputs but {src} has {}",
            sys.n_outputs(),
            exp.y.ncols()
        )));
    }
    if exp.y.nrows() == 0 {
        return Err(RefineError::Data(format!("{src}: no samples")));
    }
    Ok(())
}

fn check_finite(exps: &[Experiment]) -> Result<(), RefineError> {
    for exp in exps {
        for (name, x) in [("input", &exp.u), ("output", &exp.y)] {
            for j in 0..x.ncols() {
                if let Some(k) = x.col_as_slice(j).iter().position(|v| !v.is_finite()) {
                    return Err(RefineError::Data(format!(
                        "{}: {name} {} at sample {} is not finite",
                        exp.source,
                        j + 1,
                        k + 1
                    )));
                }
            }
        }
    }
    Ok(())
}

/// The spectral radius of row-major `a` (`n × n`).
fn spectral_radius(a: &[f64], n: usize) -> Result<f64, RefineError> {
    let eig = lti::poles::eigenvalues(matrix(a, n, n).as_ref())
        .map_err(|e| RefineError::Numerical(e.to_string()))?;
    Ok(eig.iter().map(|z| z.norm()).fold(0.0, f64::max))
}
