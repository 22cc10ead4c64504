//! The discrete algebraic Riccati equation (DARE) and the steady-state Kalman gain.
//!
//! # The equation
//!
//! ```text
//! X = Aᵀ X A − (Aᵀ X B + S)(Bᵀ X B + R)⁻¹(Bᵀ X A + Sᵀ) + Q
//! ```
//!
//! with `A: n×n`, `B: n×m`, `Q = Qᵀ: n×n`, `R = Rᵀ ≻ 0: m×m`, `S: n×m`. Its *stabilising* solution
//! `X = Xᵀ` is the one for which the closed loop `A − B F`, `F = (Bᵀ X B + R)⁻¹(Bᵀ X A + Sᵀ)`, has
//! all eigenvalues inside the unit circle. In control, `X` is the cost-to-go matrix of the infinite
//! horizon LQ problem `min Σ xᵀQx + 2xᵀSu + uᵀRu`; in filtering, with `(A, B) → (Aᵀ, Cᵀ)`, it is the
//! steady-state covariance of the one-step prediction error.
//!
//! # Removing the cross term
//!
//! With `Ā = A − B R⁻¹ Sᵀ`, `Q̄ = Q − S R⁻¹ Sᵀ` and `G = B R⁻¹ Bᵀ`, the matrix inversion lemma turns the
//! equation into `X = Āᵀ X (I + G X)⁻¹ Ā + Q̄`, which has no `S` and no explicit `R`.
//!
//! # Structured doubling
//!
//! The structured doubling algorithm (SDA; Chu, Fan and Lin, 2005) iterates, from
//! `A₀ = Ā, G₀ = G, H₀ = Q̄`,
//!
//! ```text
//! Wₖ   = I + Gₖ Hₖ
//! Aₖ₊₁ = Aₖ Wₖ⁻¹ Aₖ
//! Gₖ₊₁ = Gₖ + Aₖ Wₖ⁻¹ Gₖ Aₖᵀ
//! Hₖ₊₁ = Hₖ + Aₖᵀ Hₖ Wₖ⁻¹ Aₖ .
//! ```
//!
//! Step `k` is the Riccati recursion run for `2ᵏ` steps at once (it squares the symplectic pencil),
//! so `Hₖ → X` with error `O(ρ^{2ᵏ⁺¹})`, `ρ` the spectral radius of the closed loop: quadratic
//! convergence, about 20 iterations even for `ρ = 0.9999`. Without a stabilising solution (a mode on
//! the unit circle that the input cannot move, or the noise not reach) the iteration does not
//! settle; we stop after 100 steps with an error. Every result is checked afterwards: the residual
//! of the original equation must be small and the closed loop stable.
//!
//! # The Kalman filter
//!
//! For `x[k+1] = A x[k] + B u[k] + w[k]`, `y[k] = C x[k] + D u[k] + v[k]` with
//! `E[w wᵀ] = Q`, `E[v vᵀ] = R`, `E[w vᵀ] = S`, the steady-state predictor
//! `x̂[k+1] = A x̂[k] + B u[k] + K (y[k] − C x̂[k] − D u[k])` has the prediction-error covariance `P`
//! solving the filter DARE (the DARE with `Aᵀ, Cᵀ`)
//!
//! ```text
//! P = A P Aᵀ − (A P Cᵀ + S)(C P Cᵀ + R)⁻¹(C P Aᵀ + Sᵀ) + Q ,
//! ```
//!
//! the gain `K = (A P Cᵀ + S)(C P Cᵀ + R)⁻¹` and the innovation covariance `C P Cᵀ + R`; the
//! innovations `e = y − C x̂ − D u` are then white. This is how subspace identification turns the
//! estimated noise covariances into the innovation form `(A, B, C, D, K)`.

use crate::error::{Error, Result};
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};

/// The steady-state Kalman predictor of [`kalman_gain`].
#[derive(Clone, Debug, PartialEq)]
pub struct KalmanFilter {
    /// The gain `K = (A P Cᵀ + S)(C P Cᵀ + R)⁻¹`, `n × p`.
    pub gain: Mat<f64>,
    /// The steady-state prediction-error covariance `P`, `n × n`.
    pub state_covariance: Mat<f64>,
    /// The innovation covariance `C P Cᵀ + R`, `p × p`.
    pub innovation_covariance: Mat<f64>,
}

const MAX_DOUBLING_STEPS: usize = 100;

/// The stabilising solution of `X = AᵀXA − (AᵀXB + S)(BᵀXB + R)⁻¹(BᵀXA + Sᵀ) + Q`.
///
/// `s = None` means `S = 0`. Errors: sizes that do not fit ([`Error::Dimension`]); `R` not
/// symmetric positive definite ([`Error::InvalidArgument`]); no stabilising solution, or a
/// solution that fails the residual or closed-loop check ([`Error::Numerical`]).
pub fn solve_dare(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    s: Option<MatRef<'_, f64>>,
) -> Result<Mat<f64>> {
    let n = a.nrows();
    let m = b.ncols();
    let zero_s;
    let s = match s {
        Some(s) => s,
        None => {
            zero_s = Mat::<f64>::zeros(n, m);
            zero_s.as_ref()
        }
    };
    check_size("A", a, n, n)?;
    check_size("B", b, n, m)?;
    check_size("Q", q, n, n)?;
    check_size("R", r, m, m)?;
    check_size("S", s, n, m)?;
    let r = symmetrise(r);
    let q = symmetrise(q);
    let r_llt = r.llt(Side::Lower).map_err(|_| {
        Error::InvalidArgument(format!(
            "the Riccati weight R ({m}×{m}) must be symmetric positive definite; its Cholesky factorisation failed"
        ))
    })?;
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    // remove the cross term: Ā = A − B R⁻¹ Sᵀ, Q̄ = Q − S R⁻¹ Sᵀ, G = B R⁻¹ Bᵀ
    let r_inv_st = r_llt.solve(s.transpose());
    let r_inv_bt = r_llt.solve(b.transpose());
    let mut ak = a - b * &r_inv_st;
    let mut hk = symmetrise((&q - s * &r_inv_st).as_ref());
    let mut gk = symmetrise((b * &r_inv_bt).as_ref());
    let identity = Mat::<f64>::identity(n, n);
    let mut converged = false;
    for _ in 0..MAX_DOUBLING_STEPS {
        let w = &identity + &gk * &hk;
        let lu = w.partial_piv_lu();
        let w_inv_a = lu.solve(&ak);
        let w_inv_g = lu.solve(&gk);
        if !(w_inv_a.norm_max().is_finite() && w_inv_g.norm_max().is_finite()) {
            return Err(no_stabilising("I + G H became singular in the doubling iteration"));
        }
        let h_next = symmetrise((&hk + ak.transpose() * &hk * &w_inv_a).as_ref());
        let g_next = symmetrise((&gk + &ak * &w_inv_g * ak.transpose()).as_ref());
        let a_next = &ak * &w_inv_a;
        let change = (&h_next - &hk).norm_max();
        let size = h_next.norm_max();
        if !size.is_finite() {
            return Err(no_stabilising("the doubling iteration diverged"));
        }
        hk = h_next;
        gk = g_next;
        ak = a_next;
        if change <= 1e-15 * size || size == 0.0 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(no_stabilising(&format!(
            "the doubling iteration did not converge in {MAX_DOUBLING_STEPS} steps"
        )));
    }
    let x = hk;
    check_solution(a, b, q.as_ref(), r.as_ref(), s, x.as_ref())?;
    Ok(x)
}

/// The steady-state Kalman predictor for `(A, C)` with noise covariances `Q = E[wwᵀ]`,
/// `R = E[vvᵀ]`, `S = E[wvᵀ]`: `P` solves the filter DARE (the DARE with `Aᵀ, Cᵀ, Q, R, S`),
/// `K = (A P Cᵀ + S)(C P Cᵀ + R)⁻¹`, for the predictor
/// `x̂[k+1] = A x̂[k] + B u[k] + K (y[k] − C x̂[k] − D u[k])`.
///
/// Errors as [`solve_dare`]: `R` not positive definite, no stabilising solution (`A − K C` must
/// have all eigenvalues inside the unit circle).
pub fn kalman_gain(
    a: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    s: MatRef<'_, f64>,
) -> Result<KalmanFilter> {
    let n = a.nrows();
    let p = c.nrows();
    check_size("A", a, n, n)?;
    check_size("C", c, p, n)?;
    let at = a.transpose().to_owned();
    let ct = c.transpose().to_owned();
    let pcov = solve_dare(at.as_ref(), ct.as_ref(), q, r, Some(s))?;
    let innovation = symmetrise((c * &pcov * &ct + r).as_ref());
    let llt = innovation.llt(Side::Lower).map_err(|_| {
        Error::Numerical("the innovation covariance C P Cᵀ + R is not positive definite".into())
    })?;
    // K = (A P Cᵀ + S) Re⁻¹  ⇔  Kᵀ = Re⁻¹ (C P Aᵀ + Sᵀ)
    let rhs = c * &pcov * &at + s.transpose();
    let gain = llt.solve(&rhs).transpose().to_owned();
    Ok(KalmanFilter { gain, state_covariance: pcov, innovation_covariance: innovation })
}

fn no_stabilising(why: &str) -> Error {
    Error::Numerical(format!(
        "the Riccati equation has no stabilising solution ({why}); typically a mode on or outside the unit \
         circle that is not stabilisable by B (or not detectable from C)"
    ))
}

fn check_size(name: &str, m: MatRef<'_, f64>, rows: usize, cols: usize) -> Result<()> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(Error::Dimension(format!(
            "Riccati equation: {name} must be {rows}×{cols}, got {}×{}",
            m.nrows(),
            m.ncols()
        )));
    }
    for j in 0..cols {
        for i in 0..rows {
            if !m[(i, j)].is_finite() {
                return Err(Error::Dimension(format!(
                    "Riccati equation: {name} has a non-finite entry at row {i}, column {j}"
                )));
            }
        }
    }
    Ok(())
}

fn symmetrise(m: MatRef<'_, f64>) -> Mat<f64> {
    let n = m.nrows();
    Mat::from_fn(n, n, |i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// Checks the residual of the original equation and that the closed loop `A − B F` is stable.
fn check_solution(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    s: MatRef<'_, f64>,
    x: MatRef<'_, f64>,
) -> Result<()> {
    let btxb_r = b.transpose() * x * b + r;
    let btxa_st = b.transpose() * x * a + s.transpose();
    let f = btxb_r.partial_piv_lu().solve(&btxa_st);
    let atxa = a.transpose() * x * a;
    let correction = btxa_st.transpose() * &f;
    let residual = (&atxa - &correction + q - x).norm_max();
    let scale = atxa.norm_max() + correction.norm_max() + q.norm_max() + x.norm_max();
    let acceptable = residual <= 1e-8 * scale.max(f64::MIN_POSITIVE);
    if !acceptable {
        return Err(Error::Numerical(format!(
            "the Riccati solution fails its check: relative residual {:.2e}",
            residual / scale
        )));
    }
    let closed_loop = a - b * &f;
    let rho = crate::poles::eigenvalues(closed_loop.as_ref())?.iter().map(|z| z.norm()).fold(0.0, f64::max);
    if rho >= 1.0 {
        return Err(no_stabilising(&format!("the closed loop has spectral radius {rho:.6} ≥ 1")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schur::tests::random_matrix;
    use crate::statespace::mat;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    fn dare_residual(
        a: &Mat<f64>,
        b: &Mat<f64>,
        q: &Mat<f64>,
        r: &Mat<f64>,
        s: &Mat<f64>,
        x: &Mat<f64>,
    ) -> f64 {
        let btxb_r = b.transpose() * x * b + r;
        let btxa_st = b.transpose() * x * a + s.transpose();
        let f = btxb_r.partial_piv_lu().solve(&btxa_st);
        (a.transpose() * x * a - btxa_st.transpose() * &f + q - x).norm_max()
    }

    #[test]
    fn scalar_closed_form() {
        // a = b = q = r = 1: x = x − x²/(x + 1) + 1  ⇔  x² − x − 1 = 0, x = golden ratio
        let one = mat(&[&[1.0]]);
        let x = solve_dare(one.as_ref(), one.as_ref(), one.as_ref(), one.as_ref(), None).unwrap();
        assert!((x[(0, 0)] - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-14, "{}", x[(0, 0)]);
        // general scalar: b²x² + (r − a²r − qb²) x − qr = 0, positive root
        let (a, b, q, r) = (1.3f64, 0.7f64, 2.0f64, 0.5f64);
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let root = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        let x = solve_dare(
            mat(&[&[a]]).as_ref(),
            mat(&[&[b]]).as_ref(),
            mat(&[&[q]]).as_ref(),
            mat(&[&[r]]).as_ref(),
            None,
        )
        .unwrap();
        assert!((x[(0, 0)] - root).abs() < 1e-13 * root);
    }

    #[test]
    fn agrees_with_the_riccati_recursion_and_stabilises() {
        let mut rng = StdRng::seed_from_u64(31);
        for (n, m) in [(2, 1), (4, 2), (8, 3), (15, 2)] {
            let a = random_matrix(&mut rng, n, n); // typically unstable
            let b = random_matrix(&mut rng, n, m);
            let cq = random_matrix(&mut rng, n, n);
            let q = &cq * cq.transpose();
            let r = Mat::<f64>::identity(m, m);
            let s0 = random_matrix(&mut rng, n, m);
            let s = Mat::from_fn(n, m, |i, j| 0.1 * s0[(i, j)]);
            let x = solve_dare(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), Some(s.as_ref())).unwrap();
            let res = dare_residual(&a, &b, &q, &r, &s, &x);
            assert!(res < 1e-9 * x.norm_max(), "residual {res:e} (n = {n})");
            // the Riccati difference equation from X₀ = 0 converges to the stabilising solution
            let mut xk = Mat::<f64>::zeros(n, n);
            for _ in 0..3000 {
                let btxb_r = b.transpose() * &xk * &b + &r;
                let btxa_st = b.transpose() * &xk * &a + s.transpose();
                let f = btxb_r.partial_piv_lu().solve(&btxa_st);
                xk = a.transpose() * &xk * &a - btxa_st.transpose() * &f + &q;
            }
            assert!((&xk - &x).norm_max() < 1e-8 * x.norm_max(), "recursion and doubling disagree (n = {n})");
        }
    }

    /// SLICOT IB01BD example results (SLICOT-Reference examples/results/IB01BD.res): the dryer model
    /// identified by MOESP/N4SID, the noise covariances Q, Ry, S and the Kalman gain K that SLICOT
    /// computes from them (with SB02RD), all printed with 4 decimals.
    type Ib01bd = (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>, [f64; 4]);

    fn ib01bd() -> Ib01bd {
        let a = mat(&[
            &[0.8924, 0.3887, 0.1285, 0.1716],
            &[-0.0837, 0.6186, -0.6273, -0.4582],
            &[0.0052, 0.1307, 0.6685, -0.6755],
            &[0.0055, 0.0734, -0.2148, 0.4788],
        ]);
        let c = mat(&[&[-0.4442, 0.6663, 0.3961, 0.4102]]);
        let q = mat(&[
            &[0.0052, 0.0005, -0.0017, 0.0009],
            &[0.0005, 0.0000, -0.0002, 0.0001],
            &[-0.0017, -0.0002, 0.0006, -0.0003],
            &[0.0009, 0.0001, -0.0003, 0.0002],
        ]);
        let ry = mat(&[&[0.0012]]);
        let s = mat(&[&[-0.0025], &[-0.0002], &[0.0008], &[-0.0005]]);
        (a, c, q, ry, s, [-1.9513, -0.1867, 0.6348, -0.3486])
    }

    #[test]
    fn slicot_ib01bd_kalman_gain_lies_within_the_rounding_of_its_covariances() {
        // The printed covariances have one or two significant digits (Q₂₂ = 0.0000, Ry = 0.0012), and
        // the dryer's noise is nearly in innovation form, Q − S Ry⁻¹ Sᵀ ≈ 0 (its eigenvalues, ±2·10⁻⁴, are
        // of the size of the rounding). K is therefore very sensitive to the rounding: moving every
        // printed covariance entry within ±0.5·10⁻⁴ moves K₁ between about −2.7 and −1.8, so K cannot
        // be reproduced to 10⁻² from the printed numbers. What we can check, and what fails for a wrong
        // filter equation or gain formula, is that SLICOT's K lies inside the set of gains reachable by
        // that rounding (sampled), and that the nominal gain is close to it.
        let (a, c, q, ry, s, k_slicot) = ib01bd();
        let nominal = kalman_gain(a.as_ref(), c.as_ref(), q.as_ref(), ry.as_ref(), s.as_ref()).unwrap();
        let mut rng = StdRng::seed_from_u64(41);
        let mut lo = [f64::INFINITY; 4];
        let mut hi = [f64::NEG_INFINITY; 4];
        let h = 0.5e-4;
        for _ in 0..400 {
            let mut qp = q.clone();
            for i in 0..4 {
                for j in 0..=i {
                    let d = rng.random_range(-h..h);
                    qp[(i, j)] += d;
                    if i != j {
                        qp[(j, i)] += d;
                    }
                }
            }
            let rp = mat(&[&[ry[(0, 0)] + rng.random_range(-h..h)]]);
            let sp = Mat::from_fn(4, 1, |i, _| s[(i, 0)] + rng.random_range(-h..h));
            let kf = kalman_gain(a.as_ref(), c.as_ref(), qp.as_ref(), rp.as_ref(), sp.as_ref()).unwrap();
            for i in 0..4 {
                lo[i] = lo[i].min(kf.gain[(i, 0)]);
                hi[i] = hi[i].max(kf.gain[(i, 0)]);
            }
        }
        for i in 0..4 {
            assert!(
                lo[i] < k_slicot[i] && k_slicot[i] < hi[i],
                "K[{i}]: SLICOT {} outside [{}, {}]",
                k_slicot[i],
                lo[i],
                hi[i]
            );
            // the nominal gain sits closer to SLICOT's than half the width of the rounding envelope
            let got = nominal.gain[(i, 0)];
            let half_width = 0.5 * (hi[i] - lo[i]);
            assert!((got - k_slicot[i]).abs() < half_width, "K[{i}] = {got:.4}, SLICOT {:.4}", k_slicot[i]);
        }
        // the predictor is stable and the innovation variance is at least Ry
        let acl = &a - &nominal.gain * &c;
        let rho =
            crate::poles::eigenvalues(acl.as_ref()).unwrap().iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!(rho < 1.0);
        assert!(nominal.innovation_covariance[(0, 0)] >= 0.0012);
    }

    #[test]
    fn an_innovation_model_gives_back_its_own_gain() {
        // x[k+1] = A x + K e, y = C x + e with E[eeᵀ] = Re has Q = K Re Kᵀ, S = K Re, R = Re; the
        // filter then knows the state exactly (P = 0) and its gain is K. SLICOT's dryer K and Ry.
        let (a, c, _, ry, _, k_slicot) = ib01bd();
        let k = Mat::from_fn(4, 1, |i, _| k_slicot[i]);
        let q = &k * &ry * k.transpose();
        let s = &k * &ry;
        let kf = kalman_gain(a.as_ref(), c.as_ref(), q.as_ref(), ry.as_ref(), s.as_ref()).unwrap();
        assert!((&kf.gain - &k).norm_max() < 1e-10, "{:?}", kf.gain);
        assert!(kf.state_covariance.norm_max() < 1e-14);
        assert!((kf.innovation_covariance[(0, 0)] - 0.0012).abs() < 1e-15);
    }

    #[test]
    fn kalman_filter_of_a_scalar_random_walk_plus_noise() {
        // x[k+1] = x[k] + w, y = x + v, Q = q, R = r, S = 0: P² − qP − qr = 0, K = P/(P + r)
        let (q, r) = (0.04f64, 1.0f64);
        let p = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        let kf = kalman_gain(
            mat(&[&[1.0]]).as_ref(),
            mat(&[&[1.0]]).as_ref(),
            mat(&[&[q]]).as_ref(),
            mat(&[&[r]]).as_ref(),
            mat(&[&[0.0]]).as_ref(),
        )
        .unwrap();
        assert!((kf.state_covariance[(0, 0)] - p).abs() < 1e-14);
        assert!((kf.gain[(0, 0)] - p / (p + r)).abs() < 1e-14);
        assert!((kf.innovation_covariance[(0, 0)] - (p + r)).abs() < 1e-14);
    }

    #[test]
    fn bad_inputs_are_rejected() {
        let one = mat(&[&[1.0]]);
        let err =
            solve_dare(one.as_ref(), one.as_ref(), one.as_ref(), mat(&[&[-1.0]]).as_ref(), None).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument(_)), "{err}");
        // an unstable mode that B cannot reach: no stabilising solution
        let a = mat(&[&[2.0, 0.0], &[0.0, 0.5]]);
        let b = mat(&[&[0.0], &[1.0]]);
        let err =
            solve_dare(a.as_ref(), b.as_ref(), Mat::identity(2, 2).as_ref(), one.as_ref(), None).unwrap_err();
        assert!(err.to_string().contains("no stabilising solution"), "{err}");
        assert!(matches!(
            solve_dare(a.as_ref(), one.as_ref(), one.as_ref(), one.as_ref(), None),
            Err(Error::Dimension(_))
        ));
    }
}
