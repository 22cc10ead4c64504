//! Choosing the order from the singular values.
//!
//! Without noise, the weighted projection has rank exactly `n` (it is `W1 Γ_f X W2`, a product
//! through the `n`-dimensional state), so `n` singular values are nonzero and the rest vanish.
//! With noise the tail is lifted to a floor, and the order is where the values fall from the
//! "signal" level to that floor: SLICOT's rule for `TOL < 0` takes the index of the largest gap
//! between consecutive singular values on a logarithmic scale, `argmax_i log10(σ_i / σ_{i+1})`.

/// The chosen order and a sentence saying why.
pub fn largest_log_gap(sv: &[f64], max_order: usize) -> Option<(usize, String)> {
    if sv.len() < 2 || max_order == 0 {
        return None;
    }
    let floor = sv[0] * f64::EPSILON;
    let lg = |x: f64| x.max(floor).max(f64::MIN_POSITIVE).log10();
    let last = max_order.min(sv.len() - 1);
    let mut best = (1, f64::NEG_INFINITY);
    for i in 1..=last {
        let gap = lg(sv[i - 1]) - lg(sv[i]);
        if gap > best.1 {
            best = (i, gap);
        }
    }
    let (n, gap) = best;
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
