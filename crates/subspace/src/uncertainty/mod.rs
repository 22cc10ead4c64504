//! How sure an identified model is: the covariance of its parameters from the data alone.
//!
//! # The asymptotic covariance of an output-error estimate
//!
//! Let `θ̂` minimise the output-error criterion of [`crate::refine`],
//! `V(θ) = Σ_k Σ_r ((y_r[k] − ŷ_r[k](θ))/σ_r)²`, and let the data be `y = ŷ(θ₀) + v` with `v`
//! white, of variance `λ_r` in output `r`. With `J = ∂ŷ/∂θ` scaled like the residuals (row
//! `(k, r)` divided by `σ_r`), the estimate's error is, to first order (Ljung, *System
//! Identification*, 2nd ed., §9.3),
//!
//! ```text
//! θ̂ − θ₀ ≈ (JᵀJ)⁻¹ Jᵀ v/σ,      Cov(θ̂) ≈ (JᵀJ)⁻¹ (Σ_r (λ_r/σ_r²) J_rᵀ J_r) (JᵀJ)⁻¹,
//! ```
//!
//! `J_r` the rows of output `r`. With one output, or equal noise-to-scale ratios, this is the
//! familiar `λ (JᵀJ)⁻¹`. `λ_r/σ_r²` is estimated from the residuals at `θ̂`,
//! `Σ_k r_r[k]² / (N − d/p)`, `d` the number of identifiable parameters.
//!
//! # The gauge directions
//!
//! `θ = (vec A, vec B, vec C, vec D, x0₁, …, x0_E)` is the full parametrisation of the model in
//! its own coordinates, in which refinement works. A similarity transformation
//! `(T⁻¹AT, T⁻¹B, CT, D, T⁻¹x0)` changes no output, so `J` has exactly `n²` zero singular values
//! and `JᵀJ` is singular. The covariance is computed with the pseudo-inverse, that is, with these
//! `n²` directions projected out:
//!
//! ```text
//! [R₁; …; R_p] = U S Vᵀ  (Rᵣ from the QR of Jᵣ, so JᵀJ = Σ RᵣᵀRᵣ = V S² Vᵀ),
//! keep the d = P − n² largest singular values: W = V_d S_d⁻²,
//! Cov(θ̂) = W (Σ_r λ̃_r (R_r V_d)ᵀ (R_r V_d)) Wᵀ = (W Tᵀ)(W Tᵀ)ᵀ,
//! ```
//!
//! `T` the triangular factor of the stacked `√λ̃_r R_r V_d`. The columns of `J` are scaled to unit
//! norm first (the pseudo-inverse is then taken in the scaled coordinates; for every quantity that
//! does not depend on the coordinates — poles, responses, fits — the variance is the same for any
//! generalised inverse, see [`lti::uncertainty`]). The rows of the initial states are then dropped
//! (their uncertainty stays in the marginal covariance of the model's parameters), and the factor
//! `W Tᵀ` is compressed by an SVD to its rank. The result is an [`lti::ParameterCovariance`], which
//! the model file stores.
//!
//! # Which estimate it describes
//!
//! At an output-error optimum ([`crate::refine::refine_output_error`]) this is the estimate's
//! asymptotic covariance: the estimate is the maximum-likelihood one for white Gaussian output
//! noise, and the covariance reaches the Cramér–Rao bound. At a subspace estimate (MOESP, N4SID,
//! CVA without refinement) the same expression, evaluated at that model with its residuals, is the
//! covariance the output-error estimate would have — an approximation: subspace estimates are
//! consistent but not efficient, so their actual spread is usually somewhat larger. The method
//! string stored with the covariance says which was done.
//!
//! Coloured output noise (an output-error model of a system with process noise, or a linear model
//! of a nonlinear plant) makes the white-noise expression optimistic where the residual is
//! concentrated. By default the residuals of each output are modelled by an autoregression chosen
//! by BIC, and the middle factor of the sandwich uses it ([`colour`]); white residuals give order
//! zero and the expression above exactly.
//!
//! # Cost
//!
//! One Jacobian (the forward sensitivities, `N n³ (n + m)` multiply-adds, as one iteration of
//! refinement), the QR of its `N p × P` rows (`2 N p P²`), and an SVD of `p P × P`. At high order
//! the sensitivities dominate, and a model whose `A` has distinct eigenvalues with
//! well-conditioned eigenvectors has a much cheaper Jacobian: that of its modal form, `O(N n m)`
//! for the signals and `2 N p P²` for the QR with `P ≈ n(1 + m + p)` ([`modal`], the same
//! covariance). [`CovariancePlan::for_model`] chooses the cheaper one and estimates the cost before
//! anything is allocated: at order 48 on 10⁵ samples, 1.8·10¹² multiply-adds for the full
//! Jacobian, 8·10⁹ (1.5 s) for the modal one, and 5·10⁹ more (0.7–2 s) for the coloured
//! residuals' filtered rows and Gram matrix.

pub mod colour;
pub mod modal;
#[cfg(test)]
mod tests;

use crate::data::Experiment;
use crate::refine::sensitivity::{Layout, Matrices, jacobian_and_residual, row_major, scale_to_unit_columns};
use crate::refine::{check_problem, output_scale, weighted_initial_states};
use faer::Mat;
use lti::{ParameterCovariance, StateSpace};
use thiserror::Error;

/// Why no covariance could be computed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum UncertaintyError {
    /// The covariance is computed for discrete-time models.
    #[error("the model is continuous-time; the covariance is estimated for a discrete-time model")]
    Continuous,
    /// No dynamics.
    #[error("the model has no states")]
    NoStates,
    /// No data.
    #[error("no experiments to estimate the covariance from")]
    NoExperiments,
    /// Too few samples for the parameters.
    #[error(
        "{samples} samples per output cannot determine {parameters} parameters; the covariance needs more \
         samples than parameters"
    )]
    TooFewSamples {
        /// Samples per output, all experiments together.
        samples: usize,
        /// Identifiable parameters (`d`).
        parameters: usize,
    },
    /// Data that do not fit the model.
    #[error("the data do not fit the model: {0}")]
    Data(String),
    /// Most models the covariance admits are unstable, so they have no fit.
    #[error(
        "{unstable} of the {draws} models drawn from the covariance are unstable (modes near |z| = 1 whose \
         uncertainty reaches it)"
    )]
    UnstableDraws {
        /// Unstable draws.
        unstable: usize,
        /// Draws made.
        draws: usize,
    },
    /// A numerical method failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

impl From<crate::refine::RefineError> for UncertaintyError {
    fn from(e: crate::refine::RefineError) -> Self {
        use crate::refine::RefineError as R;
        match e {
            R::Continuous => UncertaintyError::Continuous,
            R::NoStates => UncertaintyError::NoStates,
            R::NoExperiments => UncertaintyError::NoExperiments,
            R::Data(s) => UncertaintyError::Data(s),
            R::InvalidOption(s) | R::Numerical(s) => UncertaintyError::Numerical(s),
        }
    }
}

/// What the covariance is computed for.
#[derive(Clone, Debug, PartialEq)]
pub struct CovarianceOptions {
    /// Whether `D` was estimated (otherwise it is exact, and has no variance).
    pub feedthrough: bool,
    /// Whether outputs were weighed by `1/σ_r` (as [`crate::refine::RefineOptions::scale_outputs`]).
    pub scale_outputs: bool,
    /// The sentence stored as [`ParameterCovariance::method`].
    pub method: String,
    /// The Jacobian to use (`None`: the cheaper one that applies, [`CovariancePlan::for_model`]).
    pub coordinates: Option<JacobianCoordinates>,
    /// How the residuals' spectrum enters the covariance.
    pub residuals: ResidualSpectrum,
}

/// How the residual noise of each output is modelled in the covariance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ResidualSpectrum {
    /// An autoregression per output, its order chosen by BIC (zero for white residuals): the
    /// sandwich of [`colour`].
    #[default]
    Estimated,
    /// White, whatever the residuals look like (the textbook expression).
    White,
}

impl Default for CovarianceOptions {
    fn default() -> Self {
        CovarianceOptions {
            feedthrough: true,
            scale_outputs: true,
            method: "asymptotic output-error covariance (Jacobian and the residual noise of each output, \
                     similarity directions projected out)"
                .into(),
            coordinates: None,
            residuals: ResidualSpectrum::Estimated,
        }
    }
}

impl CovarianceOptions {
    /// The options for the covariance of an identified model: at the output-error optimum when
    /// `refined`, otherwise at the subspace estimate (the method sentence says which).
    pub fn for_estimate(refined: bool, feedthrough: bool) -> CovarianceOptions {
        let method = if refined {
            "asymptotic covariance of the output-error estimate: Jacobian at the optimum, the residual noise of \
             each output, similarity directions projected out"
        } else {
            "output-error covariance evaluated at the subspace estimate (Jacobian and the residual noise of each \
             output, similarity directions projected out): the spread the refined estimate would have, a lower \
             estimate for the subspace one"
        };
        CovarianceOptions {
            feedthrough,
            scale_outputs: true,
            method: method.into(),
            coordinates: None,
            residuals: ResidualSpectrum::Estimated,
        }
    }
}

/// Multiply-adds of [`output_error_covariance`] with the full Jacobian for an `n`-state, `m`-input, `p`-output model on
/// `samples` samples (all experiments) with `experiments` initial states.
pub fn covariance_cost(n: usize, m: usize, p: usize, samples: usize, experiments: usize) -> f64 {
    let params = (lti::uncertainty::parameter_count(n, m, p) + n * experiments) as f64;
    let (n, m, p, samples) = (n as f64, m as f64, p as f64, samples as f64);
    samples * n * n * n * (n + m)
        + 2.0 * samples * p * params * params
        + 4.0 * p * params.powi(3)
        + colour::coloured_cost(params, p, samples)
}

/// The longest an automatic covariance may take, in seconds of one core as
/// [`CovariancePlan::seconds`] estimates them ([`CovariancePlan::auto_skip_reason`]).
pub const AUTO_SECONDS_LIMIT: f64 = 5.0;

/// Multiply-adds per second of the full Jacobian's scalar sensitivity loops on one core (measured
/// on the project's 2-core machine: order 8, 10⁵ samples), for [`CovariancePlan::seconds`].
pub const FULL_RATE: f64 = 1e9;
/// The same for the modal Jacobian, whose work is mostly blocked QR factorisations (measured:
/// order 48, 10⁵ samples, 1.5 s for 8·10⁹ multiply-adds).
pub const MODAL_RATE: f64 = 5e9;
/// The most memory (bytes) an automatic covariance takes for its Jacobian.
pub const AUTO_MEMORY_LIMIT: f64 = 512e6;

/// Bytes of the full Jacobian [`output_error_covariance`] holds (twice, for several outputs), and
/// one output's rows filtered by its noise model when the residuals are coloured.
pub fn covariance_memory(n: usize, m: usize, p: usize, samples: usize, experiments: usize) -> f64 {
    let params = (lti::uncertainty::parameter_count(n, m, p) + n * experiments + 1) as f64;
    let copies = if p > 1 { 3.0 } else { 2.0 };
    8.0 * samples as f64 * p as f64 * params * copies
}

/// Which Jacobian the covariance is computed from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianCoordinates {
    /// The full parametrisation's forward sensitivities (any `A`).
    Full,
    /// The modal form's (distinct, well-conditioned eigenvectors): see [`modal`].
    Modal,
}

/// How a covariance will be computed, and what it will cost, decided from the model before
/// anything large is allocated.
#[derive(Clone, Debug, PartialEq)]
pub struct CovariancePlan {
    /// The cheaper Jacobian that applies to the model.
    pub coordinates: JacobianCoordinates,
    /// Multiply-adds.
    pub cost: f64,
    /// The time it is expected to take on one core (the cost at [`FULL_RATE`] or [`MODAL_RATE`]).
    pub seconds: f64,
    /// Bytes held at once.
    pub memory: f64,
    /// Why the modal Jacobian does not apply (`None` when it does).
    pub no_modal_form: Option<String>,
}

impl CovariancePlan {
    /// The plan for `sys` on `samples` samples (all experiments) with `experiments` initial
    /// states: the modal Jacobian when `A` has a reliable modal form and it is the cheaper one.
    pub fn for_model(sys: &StateSpace, samples: usize, experiments: usize) -> CovariancePlan {
        let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
        let full_cost = covariance_cost(n, m, p, samples, experiments);
        let full = CovariancePlan {
            coordinates: JacobianCoordinates::Full,
            cost: full_cost,
            seconds: full_cost / FULL_RATE,
            memory: covariance_memory(n, m, p, samples, experiments),
            no_modal_form: None,
        };
        if n == 0 || !sys.is_discrete() {
            return full;
        }
        match modal::Modes::of(sys) {
            Ok(_) => {
                let cost = modal::modal_cost(n, m, p, samples, experiments);
                if cost / MODAL_RATE < full.seconds {
                    CovariancePlan {
                        coordinates: JacobianCoordinates::Modal,
                        cost,
                        seconds: cost / MODAL_RATE,
                        memory: modal::modal_memory(n, m, p, experiments),
                        no_modal_form: None,
                    }
                } else {
                    full
                }
            }
            Err(e) => CovariancePlan { no_modal_form: Some(e.to_string()), ..full },
        }
    }

    /// Why an automatic covariance is not computed for this job (`None`: it is affordable): its
    /// memory above [`AUTO_MEMORY_LIMIT`], or its time above [`AUTO_SECONDS_LIMIT`] — unless the
    /// model was `refined` and the Jacobian is the full one, which the refinement already
    /// evaluated at least once (the covariance then costs at most one more iteration).
    pub fn auto_skip_reason(&self, order: usize, refined: bool) -> Option<String> {
        let (cost, seconds, bytes) = (self.cost, self.seconds, self.memory);
        let what = match self.coordinates {
            JacobianCoordinates::Full => format!("N n³(n + m) for the sensitivities at order {order}"),
            JacobianCoordinates::Modal => "the modal Jacobian's QR factors".to_string(),
        };
        let already_paid = refined && self.coordinates == JacobianCoordinates::Full;
        if seconds > AUTO_SECONDS_LIMIT && !already_paid {
            let modal = match &self.no_modal_form {
                Some(why) => format!("; the cheaper modal Jacobian does not apply: {why}"),
                None => String::new(),
            };
            Some(format!(
                "it would take about {seconds:.0} s ({cost:.1e} multiply-adds: {what}), more than the \
                 {AUTO_SECONDS_LIMIT:.0} s spent automatically{modal}"
            ))
        } else if bytes > AUTO_MEMORY_LIMIT {
            Some(format!(
                "its Jacobian would take {:.0} MB, more than the {:.0} MB spent automatically",
                bytes / 1e6,
                AUTO_MEMORY_LIMIT / 1e6
            ))
        } else {
            None
        }
    }
}

/// The covariance of `sys`'s parameters, estimated on `experiments` (see the module
/// documentation). `x0`: the initial state of each experiment (the least-squares ones when
/// `None`).
pub fn output_error_covariance(
    sys: &StateSpace,
    experiments: &[Experiment],
    x0: Option<&[Vec<f64>]>,
    options: &CovarianceOptions,
) -> Result<ParameterCovariance, UncertaintyError> {
    let (n, _, p) = check_problem(sys, experiments)?;
    let scale = output_scale(experiments, p, options.scale_outputs);
    let x0 = match x0 {
        Some(x) if x.len() == experiments.len() && x.iter().all(|v| v.len() == n) => x.to_vec(),
        Some(_) => {
            return Err(UncertaintyError::Data(format!(
                "expected one initial state of {n} entries per experiment ({})",
                experiments.len()
            )));
        }
        None => weighted_initial_states(sys, experiments, &scale)?,
    };
    let samples: usize = experiments.iter().map(Experiment::n_samples).sum();
    let coordinates = options
        .coordinates
        .unwrap_or_else(|| CovariancePlan::for_model(sys, samples, experiments.len()).coordinates);
    let noise = match options.residuals {
        ResidualSpectrum::Estimated => {
            colour::residual_noise(sys, experiments, &x0, &scale, colour::MAX_AR_ORDER)?
        }
        ResidualSpectrum::White => vec![colour::ResidualNoise::default(); p],
    };
    let (factor, lambda, mut method) = match coordinates {
        JacobianCoordinates::Full => {
            let (factor, lambda) = full_factor(sys, experiments, &x0, &scale, &noise, options.feedthrough)?;
            (factor, lambda, options.method.clone())
        }
        JacobianCoordinates::Modal => {
            let modes = modal::Modes::of(sys)?;
            let (factor, lambda, _) =
                modal::modal_factor(sys, &modes, experiments, &x0, &scale, &noise, options.feedthrough)?;
            (factor, lambda, format!("{}; Jacobian in modal coordinates", options.method))
        }
    };
    method.push_str(&noise_sentence(&noise, options.residuals));
    let compact = lti::uncertainty::compress(factor.as_ref())
        .map_err(|e| UncertaintyError::Numerical(e.to_string()))?;
    Ok(ParameterCovariance {
        factor: compact,
        method,
        samples,
        residual_variance: lambda.iter().zip(&scale).map(|(l, s)| l * s * s).collect(),
    })
}

/// What the stored method says of the residual noise.
fn noise_sentence(noise: &[colour::ResidualNoise], how: ResidualSpectrum) -> String {
    if how == ResidualSpectrum::White {
        "; residuals taken as white".into()
    } else if noise.iter().all(colour::ResidualNoise::is_white) {
        "; residuals white (BIC chose no autoregression)".into()
    } else {
        let orders: Vec<String> = noise.iter().map(|n| n.ar.len().to_string()).collect();
        format!(
            "; residuals coloured: an autoregression of order {} per output (BIC) in the sandwich \
             (JᵀJ)⁻¹ JᵀΣJ (JᵀJ)⁻¹",
            orders.join(", ")
        )
    }
}

/// The sandwich's middle factor `Σ_r λ_e,r Z_rᵀ Z_r` in the unit-column coordinates, `Z_r` output
/// `r`'s Jacobian rows filtered by its noise model ([`colour`]); `None` when every output's
/// residuals are white (the white expression then applies). `lambda`: the residual variance per
/// output with the degrees of freedom taken off, which the innovation variances are scaled like.
pub(crate) fn coloured_gram(
    noise: &[colour::ResidualNoise],
    lambda: &[f64],
    grams: Vec<Option<Mat<f64>>>,
    r_factors: &[Mat<f64>],
    col_norm: &[f64],
) -> Option<Mat<f64>> {
    if noise.iter().all(colour::ResidualNoise::is_white) {
        return None;
    }
    let params = col_norm.len();
    let mut meat = Mat::<f64>::zeros(params, params);
    for (r, gram) in grams.into_iter().enumerate() {
        match gram {
            Some(g) => {
                // Innovation variance in the units of lambda (its degrees-of-freedom correction).
                let ratio = if noise[r].variance > 0.0 { lambda[r] / noise[r].variance } else { 1.0 };
                let weight = noise[r].innovation_variance * ratio;
                for i in 0..params {
                    for j in 0..params {
                        meat[(i, j)] += weight * g[(i, j)] / (col_norm[i] * col_norm[j]);
                    }
                }
            }
            None => {
                let rr = r_factors[r].transpose() * &r_factors[r];
                for i in 0..params {
                    for j in 0..params {
                        meat[(i, j)] += lambda[r] * rr[(i, j)];
                    }
                }
            }
        }
    }
    Some(meat)
}

/// The full Jacobian's covariance factor of the model's parameters `θ` (`P_θ × d`, D's rows zero
/// when D was not estimated) and the residual variance per output (scaled units).
fn full_factor(
    sys: &StateSpace,
    experiments: &[Experiment],
    x0: &[Vec<f64>],
    scale: &[f64],
    noise: &[colour::ResidualNoise],
    feedthrough: bool,
) -> Result<(Mat<f64>, Vec<f64>), UncertaintyError> {
    let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
    let lay = Layout { n, m, p, feedthrough, experiments: experiments.len() };
    let mats = Matrices {
        a: row_major(sys.a()),
        b: row_major(sys.b()),
        c: row_major(sys.c()),
        d: row_major(sys.d()),
    };
    let theta = lay.pack(&mats, x0);
    let params = lay.len();
    let gauge = n * n;
    let identifiable = params - gauge;
    let samples: usize = experiments.iter().map(Experiment::n_samples).sum();
    if samples * p <= identifiable || samples as f64 <= identifiable as f64 / p as f64 + 1.0 {
        return Err(UncertaintyError::TooFewSamples { samples, parameters: identifiable });
    }

    let mut aug = jacobian_and_residual(&lay, &mats, &theta, experiments, scale);
    // The residual variance per output (in the scaled units), with the parameters' share of the
    // degrees of freedom taken off.
    let dof = samples as f64 - identifiable as f64 / p as f64;
    let lambda: Vec<f64> =
        (0..p).map(|r| (0..samples).map(|k| aug[(k * p + r, params)].powi(2)).sum::<f64>() / dof).collect();
    if lambda.iter().any(|l| !l.is_finite()) {
        return Err(UncertaintyError::Numerical("the model's simulation overflows on these data".into()));
    }
    // The coloured outputs' filtered Jacobians' Gram matrices (unscaled columns).
    let grams: Vec<Option<Mat<f64>>> = (0..p)
        .map(|r| {
            (!noise[r].is_white()).then(|| {
                let mut filter = colour::RowFilter::new(&noise[r].ar, params);
                let mut z = Mat::<f64>::zeros(samples, params);
                let (mut row, mut out) = (vec![0.0; params], vec![0.0; params]);
                let mut k = 0;
                for exp in experiments {
                    filter.restart();
                    for _ in 0..exp.n_samples() {
                        row.iter_mut().enumerate().for_each(|(q, v)| *v = aug[(k * p + r, q)]);
                        filter.push(&row, &mut out);
                        out.iter().enumerate().for_each(|(q, v)| z[(k, q)] = *v);
                        k += 1;
                    }
                }
                z.transpose() * &z
            })
        })
        .collect();
    // Unit columns: the pseudo-inverse is taken in these coordinates (module documentation).
    let col_norm = scale_to_unit_columns(&mut aug, params);
    // R_r of each output's rows.
    let r_factors: Vec<Mat<f64>> = if p == 1 {
        let j = aug.as_ref().submatrix(0, 0, samples, params).to_owned();
        vec![upper_square(j.qr().thin_R().to_owned(), params)]
    } else {
        (0..p)
            .map(|r| {
                let j = Mat::from_fn(samples, params, |k, q| aug[(k * p + r, q)]);
                upper_square(j.qr().thin_R().to_owned(), params)
            })
            .collect()
    };
    drop(aug);
    let meat = coloured_gram(noise, &lambda, grams, &r_factors, &col_norm);
    let factor = factor_from_r_factors(&r_factors, &lambda, meat.as_ref(), gauge, &col_norm)?;
    // The model's own parameters; D's rows are zero when D was not estimated.
    let system_rows = lti::uncertainty::parameter_count(n, m, p);
    let estimated = lay.system_len();
    let sys_factor =
        Mat::from_fn(system_rows, identifiable, |i, q| if i < estimated { factor[(i, q)] } else { 0.0 });
    Ok((sys_factor, lambda))
}

/// The covariance factor `W Tᵀ` (module documentation) in the Jacobian's unscaled coordinates,
/// `P × d`: from each output's R factor of the unit-column Jacobian, the residual variance per
/// output, the sandwich's middle factor when the residuals are coloured (`meat`, unit-column
/// coordinates; [`colour`]), the number of gauge directions to drop, and the columns' norms.
pub(crate) fn factor_from_r_factors(
    r_factors: &[Mat<f64>],
    lambda: &[f64],
    meat: Option<&Mat<f64>>,
    gauge: usize,
    col_norm: &[f64],
) -> Result<Mat<f64>, UncertaintyError> {
    let p = r_factors.len();
    let params = col_norm.len();
    let identifiable = params - gauge;
    let stacked = Mat::from_fn(p * params, params, |i, q| r_factors[i / params][(i % params, q)]);
    let svd = stacked.thin_svd().map_err(|e| {
        UncertaintyError::Numerical(format!("the SVD of the Jacobian's R factors failed: {e:?}"))
    })?;
    let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let v = svd.V();
    let s_max = s.first().copied().unwrap_or(0.0);
    if s_max == 0.0 || s[identifiable - 1] <= 1e-13 * s_max {
        return Err(UncertaintyError::Numerical(format!(
            "the data do not determine the model: the Jacobian has more than the {gauge} zero singular values a \
             change of coordinates explains (the smallest kept is {:.1e} of the largest)",
            s[identifiable - 1] / s_max
        )));
    }
    // W = V_d S_d⁻² and the stacked √λ_r R_r V_d.
    let w = Mat::from_fn(params, identifiable, |i, q| v[(i, q)] / (s[q] * s[q]));
    let v_d = v.submatrix(0, 0, params, identifiable);
    if let Some(meat) = meat {
        // Coloured: V_dᵀ M V_d = Q Λ Qᵀ, and the factor W Q Λ^½.
        let projected = v_d.transpose() * meat * v_d;
        let symmetric =
            Mat::from_fn(identifiable, identifiable, |i, j| 0.5 * (projected[(i, j)] + projected[(j, i)]));
        let eig = symmetric.self_adjoint_eigen(faer::Side::Lower).map_err(|e| {
            UncertaintyError::Numerical(format!(
                "the eigendecomposition of the sandwich's middle factor failed: {e:?}"
            ))
        })?;
        let values: Vec<f64> = eig.S().column_vector().iter().map(|x| x.max(0.0).sqrt()).collect();
        let root = Mat::from_fn(identifiable, identifiable, |i, q| eig.U()[(i, q)] * values[q]);
        let mut factor = &w * root;
        for (i, cn) in col_norm.iter().enumerate() {
            factor.row_mut(i).iter_mut().for_each(|x| *x /= cn);
        }
        return Ok(factor);
    }
    let mut weighted = Mat::<f64>::zeros(p * params, identifiable);
    for (r, rf) in r_factors.iter().enumerate() {
        let block = rf * v_d;
        let root = lambda[r].sqrt();
        for i in 0..params {
            for q in 0..identifiable {
                weighted[(r * params + i, q)] = root * block[(i, q)];
            }
        }
    }
    let t = upper_square(weighted.qr().thin_R().to_owned(), identifiable);
    let mut factor = &w * t.transpose();
    // Back to unscaled parameters.
    for (i, cn) in col_norm.iter().enumerate() {
        factor.row_mut(i).iter_mut().for_each(|x| *x /= cn);
    }
    Ok(factor)
}

/// Models drawn from the covariance for [`fit_interval`].
pub const FIT_DRAWS: usize = 100;

/// The fit's interval from the models a covariance admits ([`fit_interval`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FitInterval {
    /// `[experiment][output]`: the `(low, high)` fit % that holds 95 % of the stable draws.
    pub bounds: Vec<Vec<(f64, f64)>>,
    /// Draws left out because they are unstable (their simulation diverges: no fit).
    pub unstable_draws: usize,
    /// Draws made ([`FIT_DRAWS`]).
    pub draws: usize,
}

/// The interval of the simulation fit % of `model` on each experiment and output that holds 95 %
/// of the models drawn from its covariance (`θ̂ + F z`, `z` standard normal, [`FIT_DRAWS`] draws
/// from a fixed seed, each validated with its own least-squares initial state). The fit is near
/// its maximum at the estimate, so its change is of second order in the parameters' error and a
/// first-order propagation would report almost none; drawing the models shows the spread the
/// model's uncertainty gives on these data. A lightly damped mode near the unit circle can make a
/// draw unstable: such draws have no fit, are left out and counted; when more than half are, no
/// interval is given.
pub fn fit_interval(model: &lti::Model, experiments: &[Experiment]) -> Result<FitInterval, UncertaintyError> {
    let cov = model
        .covariance
        .as_ref()
        .ok_or_else(|| UncertaintyError::Data("the model carries no covariance".into()))?;
    cov.check_fits(&model.system).map_err(|e| UncertaintyError::Data(e.to_string()))?;
    let theta = lti::uncertainty::parameters(&model.system);
    // All the deviates are drawn first, in one serial stream, so a draw's model does not depend on
    // which thread validates it.
    let z = lti::random::input_signal(lti::random::InputSignal::White, FIT_DRAWS, cov.rank().max(1), 0x0f17);
    let p = model.system.n_outputs();
    // Draw `d`'s fits `[experiment * p + output]`, `None` when it is unstable.
    let draw_fits = |d: usize| -> Result<Option<Vec<f64>>, UncertaintyError> {
        let drawn: Vec<f64> = (0..theta.len())
            .map(|i| theta[i] + (0..cov.rank()).map(|k| cov.factor[(i, k)] * z[(d, k)]).sum::<f64>())
            .collect();
        let mut perturbed = model.clone();
        perturbed.system = lti::uncertainty::from_parameters(&model.system, &drawn)
            .map_err(|e| UncertaintyError::Numerical(e.to_string()))?;
        perturbed.covariance = None;
        let stable = perturbed.system.poles().is_ok_and(|poles| poles.iter().all(|q| q.value.norm() < 1.0));
        if !stable {
            return Ok(None);
        }
        let report = crate::validate::validate(&perturbed, experiments)
            .map_err(|e| UncertaintyError::Numerical(e.to_string()))?;
        Ok(Some(
            report
                .experiments
                .iter()
                .flat_map(|ev| ev.outputs.iter().map(|o| o.simulation_fit_percent))
                .collect(),
        ))
    };
    let mut fits: Vec<Vec<f64>> = vec![Vec::with_capacity(FIT_DRAWS); experiments.len() * p];
    let mut unstable_draws = 0;
    for draw in lti::parallel::map_indexed(FIT_DRAWS, draw_fits) {
        match draw? {
            Some(f) => fits.iter_mut().zip(f).for_each(|(v, x)| v.push(x)),
            None => unstable_draws += 1,
        }
    }
    if 2 * unstable_draws > FIT_DRAWS {
        return Err(UncertaintyError::UnstableDraws { unstable: unstable_draws, draws: FIT_DRAWS });
    }
    let quantile = |v: &mut Vec<f64>, q: f64| {
        v.sort_by(f64::total_cmp);
        let at = q * (v.len() - 1) as f64;
        let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
        v[lo] + (at - lo as f64) * (v[hi] - v[lo])
    };
    let bounds = (0..experiments.len())
        .map(|e| {
            (0..p)
                .map(|j| {
                    let v = &mut fits[e * p + j];
                    (quantile(v, 0.025), quantile(v, 0.975))
                })
                .collect()
        })
        .collect();
    Ok(FitInterval { bounds, unstable_draws, draws: FIT_DRAWS })
}

/// The square upper-triangular `k × k` part of a thin R (padded with zero rows when the QR had
/// fewer rows than columns).
fn upper_square(r: Mat<f64>, k: usize) -> Mat<f64> {
    Mat::from_fn(k, k, |i, j| if i < r.nrows() && j >= i { r[(i, j)] } else { 0.0 })
}
