//! Frequency-limited balanced truncation (Gawronski & Juang 1990): balance and truncate with
//! respect to a band of frequencies only.
//!
//! # Why
//!
//! Balanced truncation keeps the states with the largest Hankel singular values, which weigh
//! every frequency alike. A model identified from data is only supported where the input put
//! power; outside that band it was fitted to noise, and a nearly undamped noise mode there (ζ =
//! 0.001 at 4.5 kHz from an input band-limited to 2 kHz) has a large Hankel singular value —
//! larger than a real, well-damped mode inside the band — so an ordinary truncation keeps it.
//! Weighing the Gramians over the band that matters ranks the states by what they do there.
//!
//! # The Gramians of a band
//!
//! The controllability Gramian is the integral of the state's response to white noise over all
//! frequencies; restricted to the band `[f₁, f₂]` (Hz) it is
//!
//! ```text
//!   P_Ω = 2 Δ ∫_{f₁}^{f₂} Re[ X(f) X(f)ᴴ ] df,   X(f) = (λ(f) I − A)⁻¹ B,
//! ```
//!
//! with `λ(f) = e^{j2πfΔ}`, `Δ = dt` for a discrete model and `λ(f) = j2πf`, `Δ = 1` for a
//! continuous one (the two-sided integral over `±[f₁, f₂]` folded onto the positive half, since
//! `X(−f) = X(f)̄`). Over the whole band (`[0, 1/(2dt)]`, or `[0, ∞)`) `P_Ω` is the ordinary
//! Gramian, the solution of the Stein or Lyapunov equation (tested). The observability Gramian
//! `Q_Ω` is the same for `(Aᵀ, Cᵀ)`.
//!
//! The integral is computed by composite 8-point Gauss–Legendre quadrature on panels whose edges
//! cluster geometrically around every pole inside the band (at `f_i ± w_i 2^j`, `w_i` the pole's
//! half-power bandwidth), so that lightly damped in-band resonances, where the integrand is a
//! narrow peak, are integrated accurately; `X(f)` costs one Hessenberg solve (see
//! [`crate::freq`]).
//!
//! # The truncation
//!
//! With `P_Ω = L_c L_cᵀ`, `Q_Ω = L_o L_oᵀ` (from their eigendecompositions, since they are only
//! semidefinite in general) and the SVD `L_oᵀ L_c = U Σ Wᵀ`, the square-root projection
//! `T = L_c W_r Σ_r^{−1/2}`, `T⁺ = Σ_r^{−1/2} U_rᵀ L_oᵀ` gives `(T⁺AT, T⁺B, CT, D)`. The `σ_i` are
//! the band's Hankel singular values. Unlike ordinary balanced truncation there is no a-priori
//! error bound, and stability of the reduced model is not guaranteed: it is checked, and an
//! unstable result is an error (reduce without the band then).

use crate::error::{Error, Result};
use crate::statespace::StateSpace;
use faer::{Mat, Side};

/// The 8-point Gauss–Legendre nodes and weights on `[−1, 1]`.
const GAUSS_8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_2, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_2, 0.101_228_536_290_376_26),
];

/// Uniform panels across the band, before the refinement around poles.
const UNIFORM_PANELS: usize = 64;
/// Geometric refinement steps around each in-band pole.
const POLE_REFINEMENT_STEPS: i32 = 10;

/// A frequency-limited balanced truncation.
#[derive(Clone, Debug, PartialEq)]
pub struct FrequencyLimitedReduction {
    /// The reduced model (same time domain and sample time).
    pub system: StateSpace,
    /// The band's Hankel singular values of the model, descending.
    pub singular_values: Vec<f64>,
    /// The band, in Hz.
    pub band_hz: (f64, f64),
}

/// The band's upper limit for a model: Nyquist for a discrete one, unbounded for a continuous one.
fn band_top(sys: &StateSpace) -> f64 {
    sys.dt().map_or(f64::INFINITY, |dt| 0.5 / dt)
}

fn check_band(sys: &StateSpace, low_hz: f64, high_hz: f64) -> Result<()> {
    let top = band_top(sys);
    if !(low_hz.is_finite() && high_hz.is_finite() && low_hz >= 0.0 && high_hz > low_hz) {
        return Err(Error::InvalidArgument(format!(
            "the band must be 0 ≤ low < high, finite, in Hz; got {low_hz} .. {high_hz}"
        )));
    }
    if high_hz > top * (1.0 + 1e-12) {
        return Err(Error::InvalidArgument(format!(
            "the band's upper edge {high_hz} Hz is above the Nyquist frequency {top} Hz"
        )));
    }
    Ok(())
}

/// The panel edges of the quadrature over `[low, high]`: uniform, plus a geometric cluster around
/// every pole whose frequency lies inside the band.
fn panel_edges(sys: &StateSpace, low: f64, high: f64) -> Result<Vec<f64>> {
    let mut edges: Vec<f64> =
        (0..=UNIFORM_PANELS).map(|i| low + (high - low) * i as f64 / UNIFORM_PANELS as f64).collect();
    // Logarithmic panels too, 16 a decade, for the integrand's 1/f² tail over a wide band.
    let first = low.max(1e-9 * high);
    let decades = (high / first).log10();
    if decades > 1.0 {
        let count = (16.0 * decades).ceil() as usize;
        edges.extend((0..=count).map(|i| first * 10f64.powf(decades * i as f64 / count as f64)));
    }
    for z in crate::poles::eigenvalues(sys.a().as_ref())? {
        let (f, width) = match sys.dt() {
            Some(dt) => {
                let tau = 2.0 * std::f64::consts::PI * dt;
                (z.im.atan2(z.re).abs() / tau, (1.0 - z.norm()).abs().max(1e-12) / tau)
            }
            None => {
                let tau = 2.0 * std::f64::consts::PI;
                (z.im.abs() / tau, z.re.abs().max(1e-12 * (1.0 + z.norm())) / tau)
            }
        };
        if !(f.is_finite() && width.is_finite()) || f < low - 16.0 * width || f > high + 16.0 * width {
            continue;
        }
        edges.push(f);
        for j in 0..POLE_REFINEMENT_STEPS {
            let d = width * 2f64.powi(j);
            edges.push(f - d);
            edges.push(f + d);
        }
    }
    edges.retain(|e| *e >= low && *e <= high);
    edges.sort_by(f64::total_cmp);
    let tiny = 1e-12 * (high - low);
    edges.dedup_by(|a, b| (*a - *b).abs() <= tiny);
    Ok(edges)
}

/// `2Δ ∫ Re[X Xᴴ] df` over `[low, high]` for `X = (λI − A)⁻¹ B` (see the module docs).
fn band_gramian(a: &Mat<f64>, b: &Mat<f64>, dt: Option<f64>, edges: &[f64]) -> Result<Mat<f64>> {
    let n = a.nrows();
    let m = b.ncols();
    // (λI − A)⁻¹ B as the frequency response of (A, B, I, 0).
    let states = StateSpace::new(a.clone(), b.clone(), Mat::identity(n, n), Mat::zeros(n, m), dt)?;
    let mut freqs = Vec::with_capacity(8 * edges.len());
    let mut weights = Vec::with_capacity(8 * edges.len());
    for w in edges.windows(2) {
        let (mid, half) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]));
        for (x, wt) in GAUSS_8 {
            freqs.push(mid + half * x);
            weights.push(half * wt);
        }
    }
    let response = states.freq_response(&freqs)?;
    let scale = 2.0 * dt.unwrap_or(1.0);
    // P = Z Zᵀ with the columns √(scale·w)·Re X and √(scale·w)·Im X.
    let mut z = Mat::zeros(n, 2 * m * freqs.len());
    for (k, wt) in weights.iter().enumerate() {
        let s = (scale * wt).sqrt();
        for j in 0..m {
            for i in 0..n {
                let v = response.value(k, i, j);
                z[(i, 2 * (k * m + j))] = s * v.re;
                z[(i, 2 * (k * m + j) + 1)] = s * v.im;
            }
        }
    }
    Ok(&z * z.transpose())
}

/// The controllability and observability Gramians of the band `[low_hz, high_hz]` (Hz) of a
/// stable model (see the module docs).
pub fn frequency_limited_gramians(
    sys: &StateSpace,
    low_hz: f64,
    high_hz: f64,
) -> Result<(Mat<f64>, Mat<f64>)> {
    check_band(sys, low_hz, high_hz)?;
    if !sys.is_stable()? {
        return Err(Error::Unstable("frequency-limited Gramians need a stable model".into()));
    }
    let edges = panel_edges(sys, low_hz, high_hz)?;
    let p = band_gramian(sys.a(), sys.b(), sys.dt(), &edges)?;
    let q = band_gramian(&sys.a().transpose().to_owned(), &sys.c().transpose().to_owned(), sys.dt(), &edges)?;
    Ok((p, q))
}

/// A factor `L` with `G = L Lᵀ` of a symmetric semidefinite `G` (negative rounding clipped).
fn semidefinite_factor(g: &Mat<f64>, which: &str) -> Result<Mat<f64>> {
    let sym = Mat::from_fn(g.nrows(), g.ncols(), |i, j| 0.5 * (g[(i, j)] + g[(j, i)]));
    let evd = sym.self_adjoint_eigen(Side::Lower).map_err(|e| {
        Error::Numerical(format!("the eigendecomposition of the {which} Gramian failed: {e:?}"))
    })?;
    let lam = evd.S().column_vector();
    let u = evd.U();
    Ok(Mat::from_fn(g.nrows(), g.ncols(), |i, j| u[(i, j)] * lam[j].max(0.0).sqrt()))
}

/// Balanced truncation of a stable model to `order` states with respect to the band
/// `[low_hz, high_hz]` (see the module docs).
pub fn frequency_limited_truncation(
    sys: &StateSpace,
    order: usize,
    low_hz: f64,
    high_hz: f64,
) -> Result<FrequencyLimitedReduction> {
    let n = sys.order();
    if order == 0 || order >= n {
        return Err(Error::InvalidArgument(format!("the reduced order must be 1 ≤ r < {n}, got {order}")));
    }
    let (p, q) = frequency_limited_gramians(sys, low_hz, high_hz)?;
    let lc = semidefinite_factor(&p, "controllability")?;
    let lo = semidefinite_factor(&q, "observability")?;
    let product = lo.transpose() * &lc;
    let svd =
        product.thin_svd().map_err(|e| Error::Numerical(format!("the SVD of L_oᵀ L_c failed: {e:?}")))?;
    let sigma: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    if sigma[order - 1] <= 1e-14 * sigma[0] {
        return Err(Error::InvalidArgument(format!(
            "only {} of the band's Hankel singular values are above the rounding level; reduce to at most that",
            sigma.iter().filter(|s| **s > 1e-14 * sigma[0]).count()
        )));
    }
    let (u, w) = (svd.U(), svd.V());
    let t =
        Mat::from_fn(n, order, |i, j| (0..n).map(|k| lc[(i, k)] * w[(k, j)]).sum::<f64>() / sigma[j].sqrt());
    let ut_lo = u.subcols(0, order).transpose() * lo.transpose();
    let ti = Mat::from_fn(order, n, |i, j| ut_lo[(i, j)] / sigma[i].sqrt());
    let a = &ti * sys.a() * &t;
    let b = &ti * sys.b();
    let c = sys.c() * &t;
    let reduced = StateSpace::new(a, b, c, sys.d().clone(), sys.dt())?;
    if !reduced.is_stable()? {
        return Err(Error::Numerical(format!(
            "the frequency-limited truncation to order {order} over {low_hz} .. {high_hz} Hz is unstable; \
             reduce over the whole band instead"
        )));
    }
    Ok(FrequencyLimitedReduction { system: reduced, singular_values: sigma, band_hz: (low_hz, high_hz) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lyapunov::{controllability_gramian, observability_gramian};

    fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        (a - b).norm_l2() / b.norm_l2()
    }

    /// Two lightly damped modes, 100 Hz (ζ 0.05) and 3 kHz (ζ 0.002), in real modal form (each
    /// block `[σ ω; −ω σ]` is normal, so the Gramians are well conditioned); discrete by ZOH at
    /// fs = 10 kHz.
    fn two_modes(dt: Option<f64>) -> StateSpace {
        let mode = |f: f64, zeta: f64| {
            let w = 2.0 * std::f64::consts::PI * f;
            let (sigma, wd) = (-zeta * w, w * (1.0 - zeta * zeta).sqrt());
            [[sigma, wd], [-wd, sigma]]
        };
        let (m1, m2) = (mode(100.0, 0.05), mode(3000.0, 0.002));
        let a = Mat::from_fn(4, 4, |i, j| match (i / 2, j / 2) {
            (0, 0) => m1[i][j],
            (1, 1) => m2[i - 2][j - 2],
            _ => 0.0,
        });
        let b = Mat::from_fn(4, 1, |i, _| if i % 2 == 1 { 1.0 } else { 0.0 });
        // Output gains that make the 3 kHz mode the larger over all frequencies (|c|/|σ|), the
        // 100 Hz one within 0–1 kHz.
        let c = Mat::from_fn(1, 4, |_, j| [200.0, 0.0, 400.0, 0.0][j]);
        let sys = StateSpace::continuous(a, b, c, Mat::zeros(1, 1)).unwrap();
        match dt {
            Some(dt) => sys.c2d(dt, crate::convert::Discretization::Zoh).unwrap(),
            None => sys,
        }
    }

    #[test]
    fn over_the_whole_band_the_gramians_are_the_ordinary_ones() {
        let sys = two_modes(Some(1e-4));
        let (p, q) = frequency_limited_gramians(&sys, 0.0, 5000.0).unwrap();
        let (p0, q0) = (controllability_gramian(&sys).unwrap(), observability_gramian(&sys).unwrap());
        assert!(rel(&p, &p0) < 1e-9, "P: {}", rel(&p, &p0));
        assert!(rel(&q, &q0) < 1e-9, "Q: {}", rel(&q, &q0));
        // Continuous time: the band [0, ∞) is approached by a wide band.
        let cont = two_modes(None);
        // The tail beyond 10⁸ Hz holds about 1/(2π·10⁸·|σ|) of a mode's energy.
        let (p, _) = frequency_limited_gramians(&cont, 0.0, 1e8).unwrap();
        let p0 = controllability_gramian(&cont).unwrap();
        assert!(rel(&p, &p0) < 1e-5, "continuous P: {}", rel(&p, &p0));
    }

    #[test]
    fn the_band_decides_which_mode_is_kept() {
        let sys = two_modes(Some(1e-4));
        // Over the whole band the nearly undamped 3 kHz mode dominates; over 0–1 kHz the 100 Hz one.
        let whole =
            super::super::balanced_truncation(&sys, 2, super::super::TruncationMethod::SquareRoot).unwrap();
        let low = frequency_limited_truncation(&sys, 2, 0.0, 1000.0).unwrap();
        let freq_of = |s: &StateSpace| {
            let z = crate::poles::eigenvalues(s.a().as_ref()).unwrap()[0];
            z.im.atan2(z.re).abs() / (2.0 * std::f64::consts::PI * 1e-4)
        };
        assert!((freq_of(&whole.system) - 3000.0).abs() < 30.0, "{}", freq_of(&whole.system));
        assert!((freq_of(&low.system) - 100.0).abs() < 2.0, "{}", freq_of(&low.system));
        assert!(low.singular_values[0] > low.singular_values[2]);
    }

    #[test]
    fn bad_bands_are_refused() {
        let sys = two_modes(Some(1e-4));
        assert!(frequency_limited_gramians(&sys, 10.0, 5.0).is_err());
        assert!(frequency_limited_gramians(&sys, 0.0, 6000.0).is_err());
        assert!(frequency_limited_truncation(&sys, 4, 0.0, 100.0).is_err());
    }
}
