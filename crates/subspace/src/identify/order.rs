//! Choosing the order.
//!
//! # The singular values
//!
//! Without noise, the weighted projection has rank exactly `n` (it is `W1 Γ_f X W2`, a product
//! through the `n`-dimensional state), so `n` singular values are nonzero and the rest vanish.
//! With noise the tail is lifted to a floor, and the order is where the values fall from the
//! "signal" level to that floor: SLICOT's rule for `TOL < 0` takes the index of the largest gap
//! between consecutive singular values on a logarithmic scale, `argmax_i log10(σ_i / σ_{i+1})`
//! ([`largest_log_gap`]).
//!
//! # Held-out validation
//!
//! On real data the largest gap alone is fragile: the floor is not flat, a nonlinear plant or a
//! short record puts the largest gap after a few noise states, and the model of that order can be
//! unstable. What a user wants of the order is a model that predicts data it was not fitted to.
//! So, when the data are at hand, [`Order::Auto`](super::Order::Auto) holds out the last third of
//! every experiment, identifies on the first two thirds (one `R` factor, one SVD: every candidate
//! order `1..=max` truncates the same `Γ_f`), and scores each candidate by its simulation fit on
//! the held-out part (the initial state fitted by least squares, as `validate` does):
//!
//! 1. an unstable candidate is mended as the final model would be (its unstable poles reflected,
//!    `B`, `D` by simulation error on the first two thirds) when stabilisation is on, and
//!    rejected otherwise (its simulation diverges);
//! 2. among the stable ones, the best held-out fit `F*` (mean over outputs and experiments);
//! 3. the order chosen is the smallest whose fit is within [`FIT_TOLERANCE_POINTS`] of `F*`:
//!    parsimony, as long as it costs less than that.
//!
//! Without a given `max` the scan does not need to reach the horizon's limit `l(f−1)` (180 orders
//! for 20 outputs at `f = 10`, each a model to identify and simulate): orders are scored in
//! increasing order and the scan stops once it has scored twice the order it would choose, and at
//! least [`PLATEAU_ORDERS`] orders beyond it, without the choice changing ([`scan_until_settled`]).
//! A larger order whose fit is more than the tolerance better moves the choice up and so extends
//! the scan; what the stop gives up is an order that is better again only after a plateau longer
//! than the order it would choose and than [`PLATEAU_ORDERS`]. A scan of at most
//! `PLATEAU_ORDERS + 1` orders is always whole: one or two outputs at the default horizon `f = 10`
//! (9 and 18 orders). With `max` given every order `1..=max` is scored.
//!
//! The model is then identified at that order from all the data. Records too short to split
//! (fewer than the horizons need in two thirds, or fewer than [`MIN_HELD_OUT`] held-out samples),
//! and streamed records, fall back to the largest gap among orders whose model is stable.

/// How far (in fit percentage points) below the best held-out fit a smaller order may be.
pub const FIT_TOLERANCE_POINTS: f64 = 1.0;

/// The fewest held-out samples per experiment for a validation of the order.
pub const MIN_HELD_OUT: usize = 30;

/// Without a given `max`, the fewest orders beyond the order it would choose that the scan
/// scores before it stops (see [`scan_until_settled`]).
pub const PLATEAU_ORDERS: usize = 20;

/// The order the rule of the module docs chooses among `fits` (`fits[k]`: order `k + 1`'s
/// held-out fit, `None` when unstable or not computable): the smallest order within
/// [`FIT_TOLERANCE_POINTS`] of the best. `None` when no order has a fit.
pub fn smallest_within_tolerance(fits: &[Option<f64>]) -> Option<usize> {
    let best = fits.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
    fits.iter().position(|f| f.is_some_and(|f| f >= best - FIT_TOLERANCE_POINTS)).map(|k| k + 1)
}

/// Scores orders `1, 2, …` with `score` (its result's held-out fit read by `fit`) until `cap`, or
/// until the scan has reached twice the order [`smallest_within_tolerance`] would choose among those
/// scored, and at least [`PLATEAU_ORDERS`] beyond it. Orders are scored in batches of
/// [`lti::parallel::threads`]; the orders of a batch past the stop are dropped, so the result does
/// not depend on the thread count. Returns the scored candidates, in order.
pub fn scan_until_settled<T: Send>(
    cap: usize,
    score: impl Fn(usize) -> T + Sync,
    fit: impl Fn(&T) -> Option<f64>,
) -> Vec<T> {
    let mut scored: Vec<T> = Vec::new();
    let mut fits: Vec<Option<f64>> = Vec::new();
    let settled = |fits: &[Option<f64>]| {
        smallest_within_tolerance(fits).is_some_and(|n| fits.len() >= (2 * n).max(n + PLATEAU_ORDERS))
    };
    while scored.len() < cap {
        let first = scored.len() + 1;
        let batch = lti::parallel::threads().clamp(1, cap - scored.len());
        for candidate in lti::parallel::map_indexed(batch, |k| score(first + k)) {
            fits.push(fit(&candidate));
            scored.push(candidate);
            if settled(&fits) {
                return scored;
            }
        }
    }
    scored
}

/// One candidate order of an automatic choice and how it fared.
#[derive(Clone, Debug, PartialEq)]
pub struct OrderCandidate {
    /// The order.
    pub order: usize,
    /// The largest pole modulus of its `A` (`None` when its model could not be computed).
    pub largest_pole_modulus: Option<f64>,
    /// Its held-out simulation fit, mean over outputs and experiments, in % (stable candidates).
    pub held_out_fit_percent: Option<f64>,
    /// Why it was chosen or rejected, in words.
    pub verdict: String,
}

/// The log10 drop after each order `1..=min(max_order, len − 1)`, tiny values floored at
/// `σ1·ε` so that exact zeros do not give infinite drops.
fn log_gaps(sv: &[f64], max_order: usize) -> Vec<(usize, f64)> {
    if sv.len() < 2 || max_order == 0 {
        return Vec::new();
    }
    let floor = sv[0] * f64::EPSILON;
    let lg = |x: f64| x.max(floor).max(f64::MIN_POSITIVE).log10();
    let last = max_order.min(sv.len() - 1);
    (1..=last).map(|i| (i, lg(sv[i - 1]) - lg(sv[i]))).collect()
}

/// The orders `1..=max_order` sorted by the drop after them, largest first (ties: smaller order first).
pub fn orders_by_gap(sv: &[f64], max_order: usize) -> Vec<(usize, f64)> {
    let mut gaps = log_gaps(sv, max_order);
    gaps.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    gaps
}

/// The drop after order `n` and a sentence describing it.
pub fn log_gap_at(sv: &[f64], n: usize) -> (f64, String) {
    let gap = log_gaps(sv, n).last().map_or(0.0, |g| g.1);
    let reason = format!(
        "order {n}: the drop between σ{n} = {:.4e} and σ{} = {:.4e} is a factor {:.3} ({gap:.3} decades)",
        sv[n - 1],
        n + 1,
        sv.get(n).copied().unwrap_or(0.0),
        10f64.powf(gap)
    );
    (gap, reason)
}

/// The chosen order and a sentence saying why.
pub fn largest_log_gap(sv: &[f64], max_order: usize) -> Option<(usize, String)> {
    let gaps = log_gaps(sv, max_order);
    let last = gaps.len();
    // The first of equal maxima.
    let &(n, gap) = gaps.iter().fold(None, |best: Option<&(usize, f64)>, g| match best {
        Some(b) if b.1 >= g.1 => Some(b),
        _ => Some(g),
    })?;
    let reason = format!(
        "order {n}: the largest drop between consecutive singular values (log10 scale, orders 1..={last} considered) \
         is between σ{n} = {:.4e} and σ{} = {:.4e}, a factor {:.3} ({gap:.3} decades)",
        sv[n - 1],
        n + 1,
        sv[n],
        10f64.powf(gap)
    );
    Some((n, reason))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A held-out fit curve that rises to 90 % at order 20 and stays there.
    fn plateau(n: usize) -> Option<f64> {
        Some(if n < 20 { 4.5 * n as f64 } else { 90.0 - 0.001 * (n - 20) as f64 })
    }

    #[test]
    fn the_scan_stops_at_twice_the_settled_order_whatever_the_thread_count() {
        for threads in [1, 2, 3] {
            let scored = lti::parallel::with_threads(threads, || scan_until_settled(180, plateau, |f| *f));
            assert_eq!(scored.len(), 40, "{threads} threads");
            assert_eq!(smallest_within_tolerance(&scored), Some(20));
        }
        // A small order is scanned at least PLATEAU_ORDERS beyond; the cap bounds every scan.
        let low = |n: usize| Some(if n >= 3 { 80.0 } else { 10.0 });
        assert_eq!(scan_until_settled(100, low, |f| *f).len(), 3 + PLATEAU_ORDERS);
        assert_eq!(scan_until_settled(9, low, |f| *f).len(), 9);
        // Nothing stable: every order up to the cap.
        assert_eq!(scan_until_settled(30, |_| None, |f: &Option<f64>| *f).len(), 30);
    }

    #[test]
    fn a_better_order_after_a_plateau_moves_the_choice_and_extends_the_scan() {
        // 80 % from order 4, 95 % from order 12 (real records step like this: DaISy's CD player
        // arm is flat at 67 % over orders 1–10 and reaches 76 % at 15): scanned to 32, not to 24.
        let steps = |n: usize| {
            Some(if n >= 12 {
                95.0
            } else if n >= 4 {
                80.0
            } else {
                10.0
            })
        };
        let scored = scan_until_settled(200, steps, |f| *f);
        assert_eq!(smallest_within_tolerance(&scored), Some(12));
        assert_eq!(scored.len(), 32);
    }

    #[test]
    fn picks_the_largest_logarithmic_gap() {
        let sv = [69.8841, 14.9963, 3.6675, 1.9677, 0.3000, 0.2078, 0.1651];
        let (n, why) = largest_log_gap(&sv, 6).unwrap();
        assert_eq!(n, 4, "{why}");
        assert!(why.contains("σ4") && why.contains("σ5"), "{why}");
        // The cap is respected.
        assert_eq!(largest_log_gap(&sv, 3).unwrap().0, 1);
        // Exact zeros (noise-free data) are floored, not -inf.
        assert_eq!(largest_log_gap(&[3.0, 2.0, 1.0, 0.0, 0.0], 4).unwrap().0, 3);
    }
}
