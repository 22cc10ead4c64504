//! Carrying a parameter covariance through a model reduction.
//!
//! A reduction is a map `θ ↦ ρ(θ)` from the full model's parameters (the entries of `A, B, C, D`)
//! to the reduced model's. To first order a covariance `P = F Fᵀ` of `θ` becomes `J P Jᵀ` with
//! `J = ∂ρ/∂θ`, and `J F` is obtained without forming `J`: one central difference of `ρ` along each
//! column of `F` ([`ParameterCovariance::carried_through`]), two reductions per column.
//!
//! For that the map must be smooth, which needs unique coordinates for the reduced model. A
//! balanced realisation (also over a band, and its singular perturbation) is unique up to the sign
//! of each state when the Hankel singular values are distinct; with the signs aligned to the
//! nominal reduced model ([`align_state_signs`]) the reduction of a perturbed model moves smoothly
//! with the parameters. There is no such uniqueness for a balancing-free reduction, nor when two
//! Hankel singular values up to the kept order coincide (the balanced basis of their pair may
//! rotate), nor for an unstable part carried over whole: those are refused with the reason
//! ([`NotCarried`]).

use super::frequency_limited::frequency_limited_truncation;
use super::{TruncationMethod, balanced_truncation, singular_perturbation, stable_part};
use crate::error::Error;
use crate::statespace::StateSpace;
use crate::uncertainty::{ParameterCovariance, align_state_signs};
use thiserror::Error;

/// The reduction that made the reduced model, to be repeated on perturbed models.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reducer {
    /// Square-root balanced truncation ([`TruncationMethod::SquareRoot`]).
    Truncation,
    /// Balancing-free square-root truncation: its coordinates are not unique, so a covariance is
    /// not carried through it.
    BalancingFree,
    /// Singular perturbation ([`singular_perturbation`]).
    SingularPerturbation,
    /// Frequency-limited balanced truncation over `low_hz ..= high_hz`.
    FrequencyLimited {
        /// The band's lower edge in Hz.
        low_hz: f64,
        /// The band's upper edge in Hz.
        high_hz: f64,
    },
}

/// What the reduction did, as [`reduced_covariance`] needs to know it.
#[derive(Clone, Copy, Debug)]
pub struct ReductionDone<'a> {
    /// The reduction used.
    pub reducer: Reducer,
    /// The reduced order.
    pub order: usize,
    /// Whether the unstable part was dropped first ([`stable_part`]) and the stable part reduced.
    pub drop_unstable: bool,
    /// The nominal reduced model: perturbed reductions take its state signs.
    pub reduced: &'a StateSpace,
    /// The Hankel singular values reduced over (descending).
    pub singular_values: &'a [f64],
    /// Unstable states carried over whole into the reduced model.
    pub unstable_states_kept: usize,
}

/// Why a covariance was not carried through a reduction.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum NotCarried {
    /// A balancing-free reduction has no unique coordinates.
    #[error("a balancing-free reduction has no unique coordinates to carry it in")]
    BalancingFree,
    /// The reduced model carries an unstable part over whole.
    #[error("the reduced model keeps an unstable part whole, which is not carried")]
    UnstablePartKept,
    /// Hankel singular values `k` and `k + 1` (1-based) coincide to 1e-6.
    #[error("Hankel singular values {0} and {next} are equal to 1e-6, so the balanced coordinates are not unique", next = .0 + 1)]
    EqualSingularValues(usize),
    /// The reduction of a perturbed model failed.
    #[error("propagating it through the reduction failed: {0}")]
    Failed(#[from] Error),
}

/// The most seconds a front end spends carrying a covariance without being asked
/// (`--covariance auto`): [`carry_cost`] times the nominal reduction's time, compared with this.
pub const AUTO_CARRY_SECONDS: f64 = 5.0;

/// How many reductions [`reduced_covariance`] makes for `cov`: two per column of its factor. The
/// cost to weigh before carrying it.
pub fn carry_cost(cov: &ParameterCovariance) -> usize {
    2 * cov.rank()
}

/// The covariance of the reduced model `done.reduced` of `full`, carried by first-order
/// propagation of `cov` through the same reduction (see the module docs), or why it is not.
pub fn reduced_covariance(
    cov: &ParameterCovariance,
    full: &StateSpace,
    done: &ReductionDone<'_>,
) -> Result<ParameterCovariance, NotCarried> {
    if done.reducer == Reducer::BalancingFree {
        return Err(NotCarried::BalancingFree);
    }
    if done.unstable_states_kept > 0 {
        return Err(NotCarried::UnstablePartKept);
    }
    let sv = done.singular_values;
    let close =
        (0..done.order.min(sv.len().saturating_sub(1))).find(|&i| (sv[i] - sv[i + 1]).abs() <= 1e-6 * sv[i]);
    if let Some(i) = close {
        return Err(NotCarried::EqualSingularValues(i + 1));
    }
    let order = done.order;
    let reduce = |s: &StateSpace| -> crate::Result<StateSpace> {
        let part = if done.drop_unstable { stable_part(s)?.0 } else { s.clone() };
        let reduced = match done.reducer {
            Reducer::FrequencyLimited { low_hz, high_hz } => {
                frequency_limited_truncation(&part, order, low_hz, high_hz)?.system
            }
            Reducer::SingularPerturbation => singular_perturbation(&part, order)?.system,
            Reducer::Truncation => balanced_truncation(&part, order, TruncationMethod::SquareRoot)?.system,
            // Refused above; the arm repeats the reduction it names.
            Reducer::BalancingFree => {
                balanced_truncation(&part, order, TruncationMethod::BalancingFreeSquareRoot)?.system
            }
        };
        align_state_signs(&reduced, done.reduced)
    };
    Ok(cov.carried_through(full, &format!("the reduction to order {order}"), reduce)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::statespace::mat;
    use faer::Mat;

    /// Three well separated, lightly coupled modes: distinct Hankel singular values.
    fn three_modes() -> StateSpace {
        StateSpace::discrete(
            mat(&[&[0.9, 0.0, 0.0], &[0.0, 0.5, 0.0], &[0.0, 0.0, 0.1]]),
            mat(&[&[1.0], &[0.8], &[0.3]]),
            mat(&[&[1.0, 0.6, 0.2]]),
            mat(&[&[0.0]]),
            0.01,
        )
        .unwrap()
    }

    /// A covariance along a single direction of the parameters: `A[0][0]` by `sigma`.
    fn along_a00(sys: &StateSpace, sigma: f64) -> ParameterCovariance {
        let count = crate::uncertainty::parameter_count(sys.order(), sys.n_inputs(), sys.n_outputs());
        let mut factor = Mat::zeros(count, 1);
        factor[(0, 0)] = sigma;
        ParameterCovariance { factor, method: "test".into(), samples: 1000, residual_variance: vec![1.0] }
    }

    #[test]
    fn the_carried_covariance_matches_finite_differences_of_the_reduction() {
        let full = three_modes();
        let red = balanced_truncation(&full, 2, TruncationMethod::SquareRoot).unwrap();
        let done = ReductionDone {
            reducer: Reducer::Truncation,
            order: 2,
            drop_unstable: true,
            reduced: &red.system,
            singular_values: &red.hankel_singular_values,
            unstable_states_kept: 0,
        };
        let sigma = 1e-4;
        let carried = reduced_covariance(&along_a00(&full, sigma), &full, &done).unwrap();
        assert!(carried.method.contains("carried through the reduction to order 2"), "{}", carried.method);
        // The reduced A[0][0]'s spread: |∂ρ/∂a00| σ, by a one-sided difference of a bigger step.
        let h = 1e-6;
        let mut a = full.a().clone();
        a[(0, 0)] += h;
        let moved =
            StateSpace::discrete(a, full.b().clone(), full.c().clone(), full.d().clone(), 0.01).unwrap();
        let moved_red = balanced_truncation(&moved, 2, TruncationMethod::SquareRoot).unwrap().system;
        let moved_red = align_state_signs(&moved_red, &red.system).unwrap();
        let slope = (moved_red.a()[(0, 0)] - red.system.a()[(0, 0)]) / h;
        let spread = carried.factor.row(0).norm_l2();
        assert!(
            (spread - slope.abs() * sigma).abs() < 1e-3 * slope.abs() * sigma,
            "{spread} vs {}",
            slope * sigma
        );
    }

    #[test]
    fn refusals_name_their_reason() {
        let full = three_modes();
        let red = balanced_truncation(&full, 2, TruncationMethod::SquareRoot).unwrap();
        let cov = along_a00(&full, 1e-4);
        let done = |reducer, singular_values, unstable_states_kept| ReductionDone {
            reducer,
            order: 2,
            drop_unstable: true,
            reduced: &red.system,
            singular_values,
            unstable_states_kept,
        };
        let sv = red.hankel_singular_values.clone();
        assert!(matches!(
            reduced_covariance(&cov, &full, &done(Reducer::BalancingFree, &sv, 0)),
            Err(NotCarried::BalancingFree)
        ));
        assert!(matches!(
            reduced_covariance(&cov, &full, &done(Reducer::Truncation, &sv, 1)),
            Err(NotCarried::UnstablePartKept)
        ));
        let equal = [1.0, 1.0 - 1e-9, 0.1];
        let err = reduced_covariance(&cov, &full, &done(Reducer::Truncation, &equal, 0)).unwrap_err();
        assert!(matches!(err, NotCarried::EqualSingularValues(1)));
        assert!(err.to_string().contains("values 1 and 2"), "{err}");
        assert_eq!(carry_cost(&cov), 2);
    }
}
