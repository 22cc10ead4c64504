//! Steps 2–5 of the [module documentation](super) on an `R` factor, one function a step:
//! persistence of excitation, the order, `A` and `C` (made stable when asked), `B`, `D` and `x0`,
//! and the noise model. [`Identification::finish`] runs them in that order and records each
//! step's numbers in the [`Explanation`].

use super::hankel::RFactor;
use super::system::{self, AcEstimate, BdEstimate, BdProblem};
use super::weights::{self, Blocks, WeightedProjection};
use super::{
    BdMethod, ExperimentSummary, Explanation, Identification, Identified, IdentifyError, Order, Warning,
    linalg, order,
};
use crate::data::Experiment;
use faer::{Mat, MatRef};
use lti::{NoiseCovariance, StateSpace};

/// The sizes every step needs: `m` inputs, `l` outputs, the past and future horizons.
#[derive(Clone, Copy, Debug)]
pub(super) struct Dims {
    pub m: usize,
    pub l: usize,
    pub past: usize,
    pub future: usize,
}

/// How an unstable `A` was made stable, if it was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stabilised {
    /// `A` was stable, or stability was not asked for.
    No,
    /// Only the unstable poles reflected into the unit circle (`B, D, x0` then by simulation error).
    Reflected,
    /// Maciejowski's stable shift equation, which moves every pole.
    Shifted,
}

/// `B`, `D`, each experiment's `x0` and the conditioning of their least squares.
struct InputModel {
    b: Mat<f64>,
    d: Mat<f64>,
    x0: Vec<Vec<f64>>,
    x0_conditions: Vec<f64>,
    condition: f64,
}

/// The noise covariances, the Kalman gain when the Riccati equation gives one, and both in words.
struct NoiseModel {
    covariance: NoiseCovariance,
    kalman_gain: Option<Mat<f64>>,
    description: String,
}

impl Identification {
    /// Steps 2–5 on the `R` factor `rf` of the experiments `summaries` describes. `data`: the
    /// experiments themselves when they are in memory (simulation-error `B, D`, reflected poles
    /// and `x0` need them); `None` for a stream.
    pub(super) fn finish(
        &self,
        rf: &RFactor,
        summaries: Vec<ExperimentSummary>,
        dims: Dims,
        dt: f64,
        data: Option<&[Experiment]>,
    ) -> Result<Identified, IdentifyError> {
        let Dims { m, l, past, future } = dims;
        let blocks = Blocks::new(m, l, past, future);
        let total_samples: usize = summaries.iter().map(|e| e.samples).sum();
        let mut warnings = Vec::new();

        let input_condition = persistence_of_excitation(rf, dims)?;
        let proj = weights::weighted_projection(rf, blocks, self.method)?;
        let sv = proj.singular_values.clone();
        let (n, order_reason) = self.choose_order(&proj, dims, &mut warnings)?;
        if sv[n - 1] <= 1e-12 * sv[0] {
            warnings.push(Warning::OrderAtRoundingLevel { order: n, sigma_n: sv[n - 1], sigma_1: sv[0] });
        }

        let gamma = proj.observability(n);
        let (ac, stabilised) = self.a_c(gamma.as_ref(), l, data.is_some(), &mut warnings)?;
        let (a, c) = (ac.a.clone(), ac.c.clone());

        // B, D and the residual covariances from the R factor: the structured least squares on
        // the given basis (States, also the covariances for SimulationError) or IB01PD's N4SID
        // branch (N4sid), which also gives its own covariances.
        let states = self.b_d(&BdProblem {
            rf,
            blocks,
            gamma: gamma.as_ref(),
            a: &a,
            c: &c,
            m,
            feedthrough: self.feedthrough,
            samples: total_samples,
        })?;
        let bd_method =
            if stabilised == Stabilised::Reflected { BdMethod::SimulationError } else { self.bd_method };
        let input_model = self.input_model(bd_method, data, &a, &c, &states, m)?;
        let noise = noise_model(&a, &c, &states.covariance, n, l, &mut warnings)?;

        let system = StateSpace::discrete(a, input_model.b, c, input_model.d, dt)
            .map_err(|e| IdentifyError::Numerical(e.to_string()))?;
        let explanation = Explanation {
            method: self.method,
            method_reason: None,
            inputs: m,
            outputs: l,
            past,
            future,
            experiments: summaries,
            columns: rf.columns,
            path: rf.path,
            cholesky_diagonal_ratio: rf.cholesky_diagonal_ratio,
            input_condition,
            weighting: proj.description.clone(),
            svd_matrix: proj.matrix_size,
            singular_values: sv.clone(),
            order: n,
            order_reason: order_reason.clone(),
            order_candidates: Vec::new(),
            ac_condition: ac.condition,
            stable_enforced: stabilised != Stabilised::No,
            bd_method: match (bd_method, data) {
                (BdMethod::SimulationError, None) => BdMethod::States,
                (bd, _) => bd,
            },
            bd_condition: input_model.condition,
            x0_conditions: input_model.x0_conditions,
            kalman: noise.description,
            warnings: warnings.clone(),
        };
        Ok(Identified {
            system,
            kalman_gain: noise.kalman_gain,
            noise_covariance: Some(noise.covariance),
            x0: input_model.x0,
            singular_values: sv,
            order: n,
            order_reason,
            path: rf.path,
            warnings,
            method: self.method,
            method_reason: None,
            explanation,
            offsets: None,
        })
    }

    /// Step 3: the order, fixed or by the largest gap among orders whose model is stable, and why.
    fn choose_order(
        &self,
        proj: &WeightedProjection,
        dims: Dims,
        warnings: &mut Vec<Warning>,
    ) -> Result<(usize, String), IdentifyError> {
        let Dims { l, future, .. } = dims;
        let sv = &proj.singular_values;
        let max_shift = l * (future - 1);
        let n_limit = max_shift.min(sv.len());
        match self.order {
            Order::Fixed(n) => {
                if n == 0 {
                    return Err(IdentifyError::InvalidOrder("order 0 has no dynamics to identify".into()));
                }
                if n > n_limit {
                    return Err(IdentifyError::InvalidOrder(format!(
                        "order {n} is more than the future horizon f = {future} allows with {l} output(s): \
                         the shift invariance needs n ≤ l(f−1) = {max_shift} (and n ≤ {} singular values); \
                         use a horizon of at least {}",
                        sv.len(),
                        n.div_ceil(l) + 1
                    )));
                }
                Ok((n, format!("order {n}: fixed by the user")))
            }
            Order::Auto { max } | Order::LargestGap { max } => {
                let cap = max.unwrap_or(n_limit).min(n_limit);
                if let Some(mx) = max
                    && mx > n_limit
                {
                    warnings.push(Warning::MaxOrderReduced { asked: mx, allowed: n_limit, future });
                }
                let (gap_order, gap_reason) = order::largest_log_gap(sv, cap).ok_or_else(|| {
                    IdentifyError::InvalidOrder(format!(
                        "no order can be chosen: {} singular value(s) and at most {cap} state(s) allowed",
                        sv.len()
                    ))
                })?;
                // The largest gap whose model is stable: an unstable model of the largest gap is
                // noise states, not the system (the gaps are tried from the largest down).
                let is_stable = |n: usize| -> bool {
                    system::a_c_from_observability(proj.observability(n).as_ref(), l, false)
                        .and_then(|ac| system::eigenvalues(&ac.a))
                        .is_ok_and(|poles| poles.iter().all(|z| z.norm() < 1.0))
                };
                let mut unstable = Vec::new();
                let mut chosen = None;
                for (n, _) in order::orders_by_gap(sv, cap) {
                    if is_stable(n) {
                        chosen = Some(n);
                        break;
                    }
                    unstable.push(n.to_string());
                }
                Ok(match chosen {
                    Some(n) if n == gap_order => (gap_order, gap_reason),
                    Some(n) => {
                        let (_, reason) = order::log_gap_at(sv, n);
                        (
                            n,
                            format!(
                                "{reason}; the larger drops at order(s) {} give unstable models",
                                unstable.join(", ")
                            ),
                        )
                    }
                    None => {
                        warnings.push(Warning::EveryOrderUnstable { max: cap });
                        (gap_order, gap_reason)
                    }
                })
            }
        }
    }

    /// Step 4: `A` and `C` from the shift invariance of `Γ_f`, made stable when asked. With the
    /// data at hand (`in_memory`) an unstable `A` is mended by reflecting only its unstable poles
    /// (and `B, D, x0` are then re-estimated for it by simulation error); from a stream, or when
    /// the reflection is ill-conditioned, by Maciejowski's stable shift equation.
    fn a_c(
        &self,
        gamma: MatRef<'_, f64>,
        l: usize,
        in_memory: bool,
        warnings: &mut Vec<Warning>,
    ) -> Result<(AcEstimate, Stabilised), IdentifyError> {
        let mut ac = system::a_c_from_observability(gamma, l, false)?;
        let poles = system::eigenvalues(&ac.a)?;
        let mend = self.stable && poles.iter().any(|z| z.norm() >= 1.0);
        let reflection = if mend && in_memory { system::reflect_unstable_poles(&ac.a)? } else { None };
        if let Some(a_reflected) = reflection {
            let moved = moved_poles(&poles, &system::eigenvalues(&a_reflected)?);
            warnings.push(Warning::UnstablePolesReflected { moved });
            ac.a = a_reflected;
            return Ok((ac, Stabilised::Reflected));
        }
        if mend {
            let shifted = system::a_c_from_observability(gamma, l, true)?;
            let moved = moved_poles(&poles, &system::eigenvalues(&shifted.a)?);
            warnings.push(Warning::UnstablePolesShifted { moved });
            return Ok((shifted, Stabilised::Shifted));
        }
        Ok((ac, Stabilised::No))
    }

    /// Step 5: `B`, `D` and `x0` by `bd_method`: from the state sequences (`states`, with each
    /// `x0` fitted afterwards when the data are at hand), or by simulation error jointly with `x0`.
    fn input_model(
        &self,
        bd_method: BdMethod,
        data: Option<&[Experiment]>,
        a: &Mat<f64>,
        c: &Mat<f64>,
        states: &BdEstimate,
        m: usize,
    ) -> Result<InputModel, IdentifyError> {
        Ok(match (bd_method, data) {
            (BdMethod::SimulationError, Some(exps)) => {
                let fit = system::simulation_least_squares(exps, a, c, m, self.feedthrough)?;
                InputModel {
                    b: fit.b,
                    d: fit.d,
                    x0: fit.x0,
                    x0_conditions: Vec::new(),
                    condition: fit.condition,
                }
            }
            (_, Some(exps)) if self.initial_state => {
                let (x0, x0_conditions) = system::initial_states(exps, a, &states.b, c, &states.d)?;
                InputModel {
                    b: states.b.clone(),
                    d: states.d.clone(),
                    x0,
                    x0_conditions,
                    condition: states.condition,
                }
            }
            (_, _) => InputModel {
                b: states.b.clone(),
                d: states.d.clone(),
                x0: Vec::new(),
                x0_conditions: Vec::new(),
                condition: states.condition,
            },
        })
    }
}

/// Before step 2: the input rows `[U_f; U_p]` of `L` must have full rank (the input persistently
/// exciting over the window); their condition number, or why no horizon would do.
fn persistence_of_excitation(rf: &RFactor, dims: Dims) -> Result<f64, IdentifyError> {
    let Dims { m, past, future, .. } = dims;
    let nu = m * (past + future);
    let input_sv = linalg::singular_values(rf.lower.as_ref().submatrix(0, 0, nu, nu), "the input block")?;
    let smax = input_sv.first().copied().unwrap_or(0.0);
    let rank = input_sv.iter().filter(|&&s| s > 1e-10 * smax).count();
    let input_condition = match input_sv.last() {
        Some(&s) if s > 0.0 => smax / s,
        _ => f64::INFINITY,
    };
    if rank == nu {
        return Ok(input_condition);
    }
    // A window of 2s' samples is supported when the input is persistently exciting of
    // order 2s', i.e. when 2s'·m ≤ rank; a shorter horizon helps only if such an s' ≥ 1 exists.
    let supported_horizon = (rank / m.max(1)) / 2;
    let advice = if supported_horizon >= 1 {
        format!("Use a richer input or a shorter horizon (at most {supported_horizon} block rows here).")
    } else {
        "No horizon helps: the input carries (almost) no excitation (e.g. it is constant); use a richer input."
            .to_string()
    };
    Err(IdentifyError::NotPersistentlyExciting(format!(
        "the input block [U_f; U_p] of the R factor ({nu}×{nu}, {m} input(s) over a window of {} samples) \
         has numerical rank {rank} (condition {input_condition:.2e}); the input must be persistently exciting \
         of order {} (e.g. not constant, not a single sinusoid). {advice}",
        past + future,
        past + future,
    )))
}

/// Step 5's noise model: the covariances `Q, R, S = ρρᵀ/N` (the nearest semidefinite matrix to the
/// residual covariance `residual`) and the Kalman gain of the discrete Riccati equation.
fn noise_model(
    a: &Mat<f64>,
    c: &Mat<f64>,
    residual: &Mat<f64>,
    n: usize,
    l: usize,
    warnings: &mut Vec<Warning>,
) -> Result<NoiseModel, IdentifyError> {
    let cov = system::nearest_semidefinite(residual)?;
    let q = linalg::block(cov.as_ref(), 0, 0, n, n);
    let s = linalg::block(cov.as_ref(), 0, n, n, l);
    let r = linalg::block(cov.as_ref(), n, n, l, l);
    let (kalman_gain, description) = match lti::riccati::kalman_gain(
        a.as_ref(),
        c.as_ref(),
        q.as_ref(),
        r.as_ref(),
        s.as_ref(),
    ) {
        Ok(kf) => {
            let text = format!(
                "covariances Q ({n}×{n}), R ({l}×{l}), S ({n}×{l}) = ρρᵀ/N from the residuals ρ of the state equations; \
                 the Kalman gain K ({n}×{l}) from the discrete Riccati equation, innovation covariance trace {:.4e}.",
                (0..l).map(|i| kf.innovation_covariance[(i, i)]).sum::<f64>()
            );
            (Some(kf.gain), text)
        }
        Err(e) => {
            warnings.push(Warning::NoKalmanGain { reason: e.to_string() });
            (
                None,
                format!(
                    "covariances Q, R, S = ρρᵀ/N from the residuals of the state equations; the Riccati equation \
                     for the Kalman gain failed: {e}"
                ),
            )
        }
    };
    Ok(NoiseModel { covariance: NoiseCovariance { q, r, s }, kalman_gain, description })
}

/// The poles that moved from `before` to `after` (each matched to its nearest), as
/// "z (|z| = r) → w (|z| = r')" joined by "; ".
fn moved_poles(before: &[faer::c64], after: &[faer::c64]) -> String {
    system::match_poles(before, after)
        .into_iter()
        .filter(|(z, w)| (z - w).norm() > 1e-9 * z.norm().max(1.0))
        .map(|(z, w)| format!("{} (|z| = {:.4}) → {} (|z| = {:.4})", fmt_c(z), z.norm(), fmt_c(w), w.norm()))
        .collect::<Vec<_>>()
        .join("; ")
}

fn fmt_c(z: faer::c64) -> String {
    if z.im.abs() < 1e-12 { format!("{:.4}", z.re) } else { format!("{:.4}{:+.4}j", z.re, z.im) }
}
