//! SVG figures drawn with plotters' SVG backend.
//!
//! The SVG backend writes text as `<text>` elements and estimates label sizes without loading a
//! font (plotters' "naive" font path, used when neither `ttf` nor `ab_glyph` is enabled), so the
//! figures need no system font library; the viewer picks a sans-serif font. Each function returns
//! the SVG document as a string, which the command writes atomically.
//!
//! - [`bode`]: magnitude (dB) and phase (deg) against log frequency, several models with a legend;
//! - [`singular_values`]: the singular values of identification on a log axis, the order marked;
//! - [`time_series`]: measured against simulated signals, one panel per channel;
//! - [`xy`]: a plain line chart of one or more curves (design studies).

pub mod bode;
pub mod layout;
pub mod singular_values;
pub mod time_series;
pub mod xy;

use plotters::style::RGBColor;

/// The Okabe–Ito palette (distinguishable with the common colour-vision deficiencies), yellow
/// last because it is faint on white.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

/// A ninth colour, for the figure that needs one more than [`PALETTE`] has.
pub const GREY: RGBColor = RGBColor(120, 120, 120);

/// The `i`-th colour of [`PALETTE`], cycling.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Formats any plotters error as a one-line message.
pub(crate) fn plot_err<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing the figure failed: {e:?}")
}

/// `(min, max)` of the finite values, widened by `pad` of the span (or ±1 when flat); `None`
/// when there is no finite value.
pub(crate) fn finite_range<'a>(values: impl IntoIterator<Item = &'a f64>, pad: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return None;
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        let w = if hi.abs() > 0.0 { 0.05 * hi.abs() } else { 1.0 };
        return Some((lo - w, hi + w));
    }
    Some((lo - pad * span, hi + pad * span))
}

/// Splits a polyline at non-finite values so gaps are drawn as gaps.
pub(crate) fn finite_segments(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            cur.push((a, b));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Thins a long signal for drawing: keeps the first and last sample and, in each of about
/// `max_points/2` buckets, the minimum and the maximum (so peaks survive). Short signals pass.
pub(crate) fn decimate(x: &[f64], y: &[f64], max_points: usize) -> (Vec<f64>, Vec<f64>) {
    let n = x.len().min(y.len());
    if n <= max_points || max_points < 4 {
        return (x[..n].to_vec(), y[..n].to_vec());
    }
    let buckets = max_points / 2;
    let (mut xs, mut ys) = (Vec::with_capacity(max_points + 2), Vec::with_capacity(max_points + 2));
    for b in 0..buckets {
        let lo = b * n / buckets;
        let hi = ((b + 1) * n / buckets).max(lo + 1);
        let (mut imin, mut imax) = (lo, lo);
        for i in lo..hi {
            if y[i] < y[imin] {
                imin = i;
            }
            if y[i] > y[imax] {
                imax = i;
            }
        }
        let (first, second) = if imin <= imax { (imin, imax) } else { (imax, imin) };
        xs.push(x[first]);
        ys.push(y[first]);
        if second != first {
            xs.push(x[second]);
            ys.push(y[second]);
        }
    }
    if xs.last() != Some(&x[n - 1]) {
        xs.push(x[n - 1]);
        ys.push(y[n - 1]);
    }
    (xs, ys)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_ignore_non_finite_values() {
        assert_eq!(finite_range(&[1.0, f64::NAN, 3.0, f64::NEG_INFINITY], 0.0), Some((1.0, 3.0)));
        assert_eq!(finite_range(&[f64::NAN], 0.1), None);
        let (lo, hi) = finite_range(&[2.0, 2.0], 0.1).unwrap();
        assert!(lo < 2.0 && hi > 2.0);
    }

    #[test]
    fn decimation_keeps_the_extremes() {
        let x: Vec<f64> = (0..10_000).map(f64::from).collect();
        let mut y = vec![0.0; 10_000];
        y[5_123] = 7.0;
        y[8_000] = -3.0;
        let (xs, ys) = decimate(&x, &y, 200);
        assert!(xs.len() <= 202);
        assert!(ys.contains(&7.0) && ys.contains(&-3.0));
        assert!(xs.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(segments_len(&finite_segments(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 2.0])), 2);
    }

    fn segments_len(s: &[Vec<(f64, f64)>]) -> usize {
        s.len()
    }
}
