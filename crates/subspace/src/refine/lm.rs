//! The Levenberg–Marquardt core shared by the time-domain output-error refinement
//! ([`super::refine_output_error`]) and the frequency-domain refinement
//! ([`crate::frequency::refine::refine_frf`]).
//!
//! # The problem
//!
//! Minimise `V(θ) = ‖r(θ)‖²` over a real parameter vector `θ` (`P` numbers), where the residual
//! `r = data − model(θ)` has `N` real entries. A problem ([`LeastSquaresProblem`]) gives three
//! things: `V` at any `θ`; the augmented matrix `[J | r]` (`N × (P + 1)`) with
//! `J = ∂ model/∂θ`, so that `r(θ + δ) ≈ r(θ) − J δ`; and whether a trial `θ` is admissible
//! (both refinements refuse a step that makes a stable model unstable).
//!
//! # The step
//!
//! At `θ`, a step `δ` minimises the linearised cost plus a damping term,
//!
//! ```text
//! min_δ ‖r − J δ‖² + λ ‖S δ‖²,        S = diag(‖J e_i‖)   (Marquardt's scaling)
//! ```
//!
//! With the columns scaled to unit length, `J S⁻¹ = Q R` (one QR of `[J S⁻¹ | r]`, whose last
//! column gives `z = Qᵀ r`) and `R = U Σ Vᵀ` (singular values `s_q`, `c = Uᵀ z`), the step for any
//! `λ` is
//!
//! ```text
//! S δ = Σ_q v_q s_q c_q / (s_q² + λ),
//! ```
//!
//! and the decrease of `V` that the linear model predicts is `Σ_q c_q² (1 − (λ/(s_q² + λ))²)`.
//! One factorisation per Jacobian thus serves every trial damping. A redundant parametrisation
//! (a state-space model's similarity directions) gives `J` zero singular values; their `c_q` are
//! zero, so the step has no component along them and no canonical form is needed.
//!
//! # The damping (Nielsen's rule)
//!
//! `λ₀ = 10⁻³ max_q s_q²` at the first Jacobian; afterwards `λ` carries over. For a trial step,
//! the gain ratio `ρ = (V(θ) − V(θ + δ)) / predicted decrease`:
//!
//! - `ρ > 0` and `V` decreased: the step is taken, `λ ← λ·max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2`, and a
//!   new Jacobian is formed;
//! - otherwise (`V` did not decrease, or the trial is not admissible): `λ ← λν`, `ν ← 2ν`, and the
//!   step is recomputed from the same factorisation.
//!
//! # When it stops
//!
//! In this order of checking:
//!
//! 1. `V` is at or below the problem's rounding floor (the data are fitted to rounding);
//! 2. the most Jacobians ([`LmSettings::max_iterations`]) have been evaluated;
//! 3. the Jacobian cannot be formed (not finite) or is zero;
//! 4. a trial step is shorter than `tol·(‖θ‖ + tol)`;
//! 5. an accepted step decreased `V` by less than `tol` relative to `V`;
//! 6. no damping up to `10¹⁶ max_q s_q²` gives a decrease.
//!
//! `V` never increases: the result is the start or better. [`LmStop`] says which rule ended it
//! and, for 4 and 6, whether the last refused trial was refused as inadmissible (the optimum then
//! lies at or beyond the admissible region's boundary).
//!
//! # The linear sub-problem
//!
//! Parameters in which the model is linear (a state-space model's `B`, `D` for fixed `A`, `C`)
//! have an exact least-squares solution from the Jacobian's own columns:
//! [`linear_least_squares`] solves it through an SVD of the column-scaled columns, dropping
//! singular values below `10⁻¹²` of the largest; [`linear_step`] takes it when it lowers `V`.

use super::sensitivity::scale_to_unit_columns;
use faer::{Mat, MatRef};
use thiserror::Error;

/// Initial damping relative to the largest `s_q²` (Nielsen's τ).
const INITIAL_DAMPING: f64 = 1e-3;
/// Damping, relative to the largest `s_q²`, past which no step is worth trying.
const DAMPING_LIMIT: f64 = 1e16;

/// A nonlinear least-squares problem `min ‖r(θ)‖²` as Levenberg–Marquardt sees it.
pub trait LeastSquaresProblem {
    /// `[J | r]` at `θ` (`N × (P + 1)`, `J = ∂ model/∂θ`), or `None` when it cannot be formed.
    fn jacobian_and_residual(&self, theta: &[f64]) -> Option<Mat<f64>>;
    /// `V(θ) = ‖r(θ)‖²`; `∞` when it cannot be computed.
    fn cost(&self, theta: &[f64]) -> f64;
    /// Whether a trial `θ` may be taken at all (e.g. the model it stands for is stable).
    fn admissible(&self, _theta: &[f64]) -> bool {
        true
    }
}

/// The settings of [`levenberg_marquardt`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmSettings {
    /// The most Jacobians evaluated.
    pub max_iterations: usize,
    /// Relative decrease of `V`, and relative step size, below which it stops.
    pub tolerance: f64,
    /// `V` at or below which the fit is at the rounding level of the data.
    pub rounding_floor: f64,
}

/// Why [`levenberg_marquardt`] stopped (see the module docs' stopping rules).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LmStop {
    /// `V` reached the rounding floor.
    RoundingLevel {
        /// `V` then.
        cost: f64,
    },
    /// The most Jacobians were evaluated.
    MaxIterations {
        /// That number.
        max: usize,
    },
    /// The problem could not form the Jacobian.
    JacobianNotFinite,
    /// The Jacobian is zero: the model does not depend on the parameters.
    JacobianZero,
    /// A trial step below the tolerance relative to `‖θ‖`.
    SmallStep {
        /// Its length.
        step: f64,
        /// Whether the last refused trial was inadmissible.
        refused_inadmissible: bool,
    },
    /// An accepted step whose relative decrease of `V` is below the tolerance.
    SmallDecrease {
        /// That relative decrease.
        relative: f64,
    },
    /// No damping gave a decrease.
    DampingLimit {
        /// Whether the last refused trial was inadmissible.
        refused_inadmissible: bool,
    },
}

/// The words a refinement uses in its stop reasons: what was fitted, what the model gives, and
/// what the admissible region is.
#[derive(Clone, Copy, Debug)]
pub struct StopWording {
    /// What was fitted (`"the data"`, `"the FRF"`).
    pub data: &'static str,
    /// What the model gives (`"output"`, `"response"`).
    pub model: &'static str,
    /// Why a Jacobian could not be formed (`" (a pole on a line)"`, or empty).
    pub not_finite_because: &'static str,
    /// The note on a last refused trial that was inadmissible, starting with `"; "`.
    pub boundary_note: &'static str,
}

impl LmStop {
    /// The stop reason as one line, in a refinement's words.
    pub fn describe(&self, words: &StopWording) -> String {
        let note = |refused: bool| if refused { words.boundary_note } else { "" };
        match *self {
            LmStop::RoundingLevel { cost } => {
                format!("the cost is at the rounding level of {} ({cost:.3e})", words.data)
            }
            LmStop::MaxIterations { max } => format!("the maximum of {max} iterations was reached"),
            LmStop::JacobianNotFinite => format!("the Jacobian is not finite{}", words.not_finite_because),
            LmStop::JacobianZero => {
                format!("the Jacobian is zero: the {} does not depend on the parameters", words.model)
            }
            LmStop::SmallStep { step, refused_inadmissible } => format!(
                "the step ({step:.3e}) is below the tolerance relative to ‖θ‖{}",
                note(refused_inadmissible)
            ),
            LmStop::SmallDecrease { relative } => {
                format!("the relative cost decrease ({relative:.3e}) is below the tolerance")
            }
            LmStop::DampingLimit { refused_inadmissible } => format!(
                "no step decreases the cost (the damping reached its limit){}",
                note(refused_inadmissible)
            ),
        }
    }
}

/// Where [`levenberg_marquardt`] ended.
#[derive(Clone, Debug)]
pub struct LmOutcome {
    /// The parameters (the start's when no step was taken).
    pub theta: Vec<f64>,
    /// `V(θ)`, never above the start's.
    pub cost: f64,
    /// `V` after each accepted step, decreasing.
    pub accepted_costs: Vec<f64>,
    /// Jacobians evaluated.
    pub iterations: usize,
    /// Why it stopped.
    pub stop: LmStop,
}

/// How the Levenberg–Marquardt core can fail.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LmError {
    /// The SVD of the Jacobian's R factor did not converge.
    #[error("the SVD of the Jacobian's R factor failed: {0}")]
    Svd(String),
}

/// Minimises `problem`'s `V` from `theta` (whose cost is `cost`) by Levenberg–Marquardt with
/// Nielsen's damping (see the module docs).
pub fn levenberg_marquardt(
    problem: &impl LeastSquaresProblem,
    theta: Vec<f64>,
    cost: f64,
    settings: &LmSettings,
) -> Result<LmOutcome, LmError> {
    let mut theta = theta;
    let mut cost = cost;
    let mut accepted_costs = Vec::new();
    let params = theta.len();
    let tol = settings.tolerance;
    let mut lambda: Option<f64> = None;
    let mut nu = 2.0;
    // Whether the last refused trial was refused as inadmissible rather than for its cost.
    let mut refused_inadmissible = false;
    let mut iterations = 0;
    let stop = 'outer: loop {
        if cost <= settings.rounding_floor {
            break LmStop::RoundingLevel { cost };
        }
        if iterations >= settings.max_iterations {
            break LmStop::MaxIterations { max: settings.max_iterations };
        }
        iterations += 1;
        let Some(mut aug) = problem.jacobian_and_residual(&theta) else {
            break LmStop::JacobianNotFinite;
        };
        let col_norm = scale_to_unit_columns(&mut aug, params);
        let r_factor = aug.qr().thin_R().to_owned();
        // Fewer residuals than parameters give a short R: its missing rows are zero.
        let rows = r_factor.nrows().min(params);
        let rj = Mat::from_fn(params, params, |i, j| if i < rows { r_factor[(i, j)] } else { 0.0 });
        let z: Vec<f64> = (0..params).map(|i| if i < rows { r_factor[(i, params)] } else { 0.0 }).collect();
        let svd = rj.thin_svd().map_err(|e| LmError::Svd(format!("{e:?}")))?;
        let (u, v) = (svd.U(), svd.V());
        let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
        let c: Vec<f64> = (0..params).map(|q| (0..params).map(|i| u[(i, q)] * z[i]).sum()).collect();
        let s_max2 = s.first().map_or(0.0, |v| v * v);
        if s_max2 == 0.0 {
            break LmStop::JacobianZero;
        }
        let lam = lambda.get_or_insert(INITIAL_DAMPING * s_max2);
        let theta_norm = theta.iter().map(|t| t * t).sum::<f64>().sqrt();
        loop {
            let coef: Vec<f64> = (0..params).map(|q| s[q] * c[q] / (s[q] * s[q] + *lam)).collect();
            let predicted: f64 = (0..params)
                .map(|q| {
                    let f = *lam / (s[q] * s[q] + *lam);
                    c[q] * c[q] * (1.0 - f * f)
                })
                .sum();
            let delta: Vec<f64> = (0..params)
                .map(|i| (0..params).map(|q| v[(i, q)] * coef[q]).sum::<f64>() / col_norm[i])
                .collect();
            let step = delta.iter().map(|t| t * t).sum::<f64>().sqrt();
            if step <= tol * (theta_norm + tol) {
                break 'outer LmStop::SmallStep { step, refused_inadmissible };
            }
            let trial: Vec<f64> = theta.iter().zip(&delta).map(|(t, d)| t + d).collect();
            let admissible = problem.admissible(&trial);
            let trial_cost = if admissible { problem.cost(&trial) } else { f64::INFINITY };
            let gain = if trial_cost.is_finite() && predicted > 0.0 {
                (cost - trial_cost) / predicted
            } else {
                -1.0
            };
            if gain > 0.0 && trial_cost < cost {
                let relative = (cost - trial_cost) / cost;
                theta = trial;
                cost = trial_cost;
                accepted_costs.push(cost);
                *lam *= (1.0 - (2.0 * gain - 1.0).powi(3)).max(1.0 / 3.0);
                nu = 2.0;
                refused_inadmissible = false;
                if relative < tol {
                    break 'outer LmStop::SmallDecrease { relative };
                }
                break;
            }
            refused_inadmissible = !admissible;
            *lam *= nu;
            nu *= 2.0;
            if *lam > DAMPING_LIMIT * s_max2 {
                break 'outer LmStop::DampingLimit { refused_inadmissible };
            }
        }
    };
    Ok(LmOutcome { theta, cost, accepted_costs, iterations, stop })
}

/// The exact least-squares step in the parameters `cols` alone: `θ` with `δ` of
/// [`linear_least_squares`] added there, and its cost, when that cost is below `cost`.
pub fn linear_step(
    problem: &impl LeastSquaresProblem,
    theta: &[f64],
    cost: f64,
    cols: &[usize],
) -> Option<(Vec<f64>, f64)> {
    let aug = problem.jacobian_and_residual(theta)?;
    let delta = linear_least_squares(aug.as_ref(), cols)?;
    let mut trial = theta.to_vec();
    for (&q, d) in cols.iter().zip(&delta) {
        trial[q] += d;
    }
    let trial_cost = problem.cost(&trial);
    (trial_cost < cost).then_some((trial, trial_cost))
}

/// The least-squares `δ` of `r ≈ J_S δ` for the columns `S` of `[J | r]` (minimum norm; singular
/// values below `10⁻¹²` of the largest of the column-scaled `J_S` dropped); `None` if there are
/// fewer rows than columns or the SVD fails.
pub fn linear_least_squares(aug: MatRef<'_, f64>, cols: &[usize]) -> Option<Vec<f64>> {
    let k = cols.len();
    let rhs = aug.ncols() - 1;
    let mut sub = Mat::from_fn(aug.nrows(), k + 1, |i, j| aug[(i, if j < k { cols[j] } else { rhs })]);
    let norms = scale_to_unit_columns(&mut sub, k);
    if sub.nrows() < k + 1 {
        return None;
    }
    let r = sub.qr().thin_R().to_owned();
    let mut delta = crate::validate::solve_triangular_least_squares(r.as_ref(), k)?;
    delta.iter_mut().zip(&norms).for_each(|(d, n)| *d /= n);
    Some(delta)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `r_i = y_i − a e^{b t_i}`: exponential decay, nonlinear in `b`.
    struct Exponential {
        t: Vec<f64>,
        y: Vec<f64>,
        /// Refuse trials with `b ≥ 0` (a growing exponential).
        decaying_only: bool,
    }

    impl LeastSquaresProblem for Exponential {
        fn jacobian_and_residual(&self, theta: &[f64]) -> Option<Mat<f64>> {
            let (a, b) = (theta[0], theta[1]);
            Some(Mat::from_fn(self.t.len(), 3, |i, j| {
                let e = (b * self.t[i]).exp();
                match j {
                    0 => e,
                    1 => a * self.t[i] * e,
                    _ => self.y[i] - a * e,
                }
            }))
        }
        fn cost(&self, theta: &[f64]) -> f64 {
            self.t.iter().zip(&self.y).map(|(t, y)| (y - theta[0] * (theta[1] * t).exp()).powi(2)).sum()
        }
        fn admissible(&self, theta: &[f64]) -> bool {
            !self.decaying_only || theta[1] < 0.0
        }
    }

    fn settings() -> LmSettings {
        LmSettings { max_iterations: 100, tolerance: 1e-12, rounding_floor: 0.0 }
    }

    #[test]
    fn an_exact_fit_is_found_and_the_cost_never_increases() {
        let t: Vec<f64> = (0..20).map(|i| 0.1 * i as f64).collect();
        let y = t.iter().map(|t| 2.0 * (-1.5 * t).exp()).collect();
        let problem = Exponential { t, y, decaying_only: false };
        let start = vec![1.0, -0.2];
        let cost = problem.cost(&start);
        let out = levenberg_marquardt(&problem, start, cost, &settings()).unwrap();
        assert!((out.theta[0] - 2.0).abs() < 1e-8 && (out.theta[1] + 1.5).abs() < 1e-8, "{out:?}");
        let mut history = vec![cost];
        history.extend(&out.accepted_costs);
        assert!(history.windows(2).all(|w| w[1] < w[0]));
        assert_eq!(out.cost, *history.last().unwrap());
    }

    /// Data of a growing exponential, trials restricted to decaying ones: the result stays
    /// admissible and the stop says the boundary was in the way.
    #[test]
    fn inadmissible_trials_are_refused() {
        let t: Vec<f64> = (0..20).map(|i| 0.1 * i as f64).collect();
        let y = t.iter().map(|t| (0.5 * t).exp()).collect();
        let problem = Exponential { t, y, decaying_only: true };
        let start = vec![1.0, -0.5];
        let cost = problem.cost(&start);
        let out = levenberg_marquardt(&problem, start, cost, &settings()).unwrap();
        assert!(out.theta[1] < 0.0);
        assert!(out.cost <= cost);
        assert!(matches!(
            out.stop,
            LmStop::SmallStep { refused_inadmissible: true, .. }
                | LmStop::DampingLimit { refused_inadmissible: true }
                | LmStop::SmallDecrease { .. }
                | LmStop::MaxIterations { .. }
        ));
    }

    #[test]
    fn the_linear_step_solves_the_linear_parameters_exactly() {
        let t: Vec<f64> = (0..10).map(|i| 0.2 * i as f64).collect();
        let y = t.iter().map(|t| 3.0 * (-1.0 * t).exp()).collect();
        let problem = Exponential { t, y, decaying_only: false };
        let theta = [1.0, -1.0];
        let (found, cost) = linear_step(&problem, &theta, problem.cost(&theta), &[0]).unwrap();
        assert!((found[0] - 3.0).abs() < 1e-12 && found[1] == -1.0);
        assert!(cost < 1e-20);
        assert!(linear_step(&problem, &found, cost, &[0]).is_none_or(|(_, c)| c < cost));
    }

    #[test]
    fn the_iteration_limit_and_the_rounding_floor_stop_it() {
        let t: Vec<f64> = (0..20).map(|i| 0.1 * i as f64).collect();
        let y = t.iter().map(|t| 2.0 * (-1.5 * t).exp()).collect();
        let problem = Exponential { t, y, decaying_only: false };
        let start = vec![1.0, -0.2];
        let cost = problem.cost(&start);
        let one = LmSettings { max_iterations: 1, ..settings() };
        let out = levenberg_marquardt(&problem, start.clone(), cost, &one).unwrap();
        assert_eq!((out.iterations, out.stop), (1, LmStop::MaxIterations { max: 1 }));
        let floor = LmSettings { rounding_floor: cost, ..settings() };
        let out = levenberg_marquardt(&problem, start, cost, &floor).unwrap();
        assert_eq!((out.iterations, out.stop), (0, LmStop::RoundingLevel { cost }));
    }
}
