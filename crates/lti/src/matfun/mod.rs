//! Matrix functions of a real square matrix: the exponential [`expm`], the principal logarithm
//! [`logm`] and the principal square root [`sqrtm`].
//!
//! # The exponential: scaling and squaring with a Padé approximant
//!
//! `e^A = Σ_k A^k / k!`. A truncated series is inaccurate when `‖A‖` is large, so we use the identity
//! `e^A = (e^{A/2^s})^{2^s}`: scale `A` by `2^{-s}` until its norm is below a threshold `θ_m`, replace
//! `e^X` by the diagonal Padé approximant `r_m(X) = q_m(X)⁻¹ p_m(X)` of degree `m`, and square the
//! result `s` times. Higham (2005, "The scaling and squaring method for the matrix exponential
//! revisited") chose the thresholds `θ_m` (for the 1-norm, `m ∈ {3, 5, 7, 9, 13}`) so that the backward
//! error of `r_m` is below the unit roundoff `2^{-53}`: `r_m(X) = e^{X + ΔX}` with `‖ΔX‖ ≤ u‖X‖`. The
//! smallest `m` whose `θ_m` covers `‖A‖₁` is used without scaling; otherwise `m = 13` with the least
//! `s` such that `‖A‖₁/2^s ≤ θ_13 = 5.37`. The numerator and denominator share their even and odd
//! parts, `p_m(X) = V + U` and `q_m(X) = V − U` with `U` odd and `V` even in `X`, so one linear solve
//! `(V − U) R = V + U` gives `r_m`.
//!
//! Badly scaled matrices (a mass–spring model has entries `1` and `k/m ≈ 10⁵`) have a 1-norm far larger
//! than their eigenvalues, which costs needless squarings and accuracy. Both `expm` and `logm` first
//! balance, `A' = D⁻¹ A D` with `D` diagonal of powers of two, and use `f(A) = D f(A') D⁻¹`: every
//! primary matrix function commutes with similarity.
//!
//! # The logarithm: inverse scaling and squaring
//!
//! A real matrix `A` with no eigenvalue on the closed negative real axis `(−∞, 0]` has a unique real
//! *principal* logarithm `L`, the one whose eigenvalues have imaginary parts in `(−π, π)`; `e^L = A`.
//! If an eigenvalue is `0` no logarithm exists; if a real eigenvalue is negative, logarithms exist only
//! in complex arithmetic (or, for some matrices, non-principal real ones) — we report an error.
//!
//! The method runs the exponential's trick backwards: `log A = 2^s log(A^{1/2^s})`. Repeated principal
//! square roots drive `A^{1/2^s}` towards `I`; once `X = A^{1/2^s} − I` has `‖X‖₁ ≤ 0.25`, `log(I + X)`
//! is approximated by the diagonal Padé approximant `r_m` of `log(1 + x)` of degree `m = 8`, whose
//! relative error for `‖X‖ ≤ 0.25` is below `10^{-16}` (Higham 2001, "Evaluating Padé approximants of
//! the matrix logarithm"). We evaluate `r_m` in its partial-fraction form
//!
//! ```text
//! r_m(X) = Σ_{j=1}^{m} w_j X (I + x_j X)⁻¹,
//! ```
//!
//! where `x_j`, `w_j` are the nodes and weights of `m`-point Gauss–Legendre quadrature on `[0, 1]`:
//! this is quadrature applied to `log(I + X) = ∫₀¹ X (I + tX)⁻¹ dt`, and it is exactly `r_m`.
//!
//! # The square root: the product-form Denman–Beavers iteration
//!
//! The principal square root `A^{1/2}` (eigenvalues in the open right half plane) is the limit of
//!
//! ```text
//! M₀ = A, Y₀ = A:   M_{k+1} = ½ (I + (μ² M_k + μ⁻² M_k⁻¹)/2),   Y_{k+1} = ½ μ Y_k (I + μ⁻² M_k⁻¹),
//! ```
//!
//! with `M_k → I` and `Y_k → A^{1/2}` quadratically (Higham, *Functions of Matrices*, §6.3). The
//! determinant scaling `μ = |det M_k|^{−1/(2n)}` speeds up the first steps and is switched off near
//! convergence. The iteration is the Newton iteration for `X² = A` rewritten to be numerically stable.

use crate::error::{Error, Result};
use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, MatRef};

/// Padé degrees and the 1-norm thresholds `θ_m` of Higham (2005), Table 2.3.
const EXPM_THETA: [(usize, f64); 5] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068e0),
    (13, 5.371_920_351_148_152e0),
];

/// Coefficients `b_0 … b_m` of the degree-`m` diagonal Padé approximant of `e^x`.
fn expm_pade_coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0],
        9 => &[
            17643225600.0,
            8821612800.0,
            2075673600.0,
            302702400.0,
            30270240.0,
            2162160.0,
            110880.0,
            3960.0,
            90.0,
            1.0,
        ],
        _ => &[
            64764752532480000.0,
            32382376266240000.0,
            7771770303897600.0,
            1187353796428800.0,
            129060195264000.0,
            10559470521600.0,
            670442572800.0,
            33522128640.0,
            1323241920.0,
            40840800.0,
            960960.0,
            16380.0,
            182.0,
            1.0,
        ],
    }
}

/// The operator 1-norm: the largest absolute column sum.
pub fn norm_1(a: MatRef<'_, f64>) -> f64 {
    (0..a.ncols()).map(|j| (0..a.nrows()).map(|i| a[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max)
}

fn check_square_finite(name: &str, a: MatRef<'_, f64>) -> Result<()> {
    if a.nrows() != a.ncols() {
        return Err(Error::Dimension(format!(
            "{name} needs a square matrix, got {}×{}",
            a.nrows(),
            a.ncols()
        )));
    }
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if !a[(i, j)].is_finite() {
                return Err(Error::InvalidArgument(format!(
                    "{name}: the matrix has a non-finite entry at row {i}, column {j}"
                )));
            }
        }
    }
    Ok(())
}

fn all_finite(a: MatRef<'_, f64>) -> bool {
    (0..a.ncols()).all(|j| (0..a.nrows()).all(|i| a[(i, j)].is_finite()))
}

/// Diagonal balancing by powers of two (Parlett–Reinsch, as in LAPACK's `gebal` without permutation):
/// returns `(D⁻¹ A D, d)` with `D = diag(d)`, which makes row and column norms comparable. Powers of
/// two make the similarity exact in floating point.
pub fn balance(a: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>) {
    let n = a.nrows();
    let mut b = a.to_owned();
    let mut d = vec![1.0; n];
    const RADIX: f64 = 2.0;
    for _sweep in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let c: f64 = (0..n).filter(|&j| j != i).map(|j| b[(j, i)].abs()).sum();
            let r: f64 = (0..n).filter(|&j| j != i).map(|j| b[(i, j)].abs()).sum();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let (mut f, mut cs) = (1.0, c);
            while cs < r / RADIX {
                f *= RADIX;
                cs *= RADIX * RADIX;
            }
            while cs > r * RADIX {
                f /= RADIX;
                cs /= RADIX * RADIX;
            }
            if (c * f + r / f) < 0.95 * s {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    b[(i, j)] /= f;
                    b[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    (b, d)
}

/// `D X D⁻¹` for `D = diag(d)`: undoes [`balance`] on a function of the balanced matrix.
fn unbalance(x: &Mat<f64>, d: &[f64]) -> Mat<f64> {
    Mat::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] * d[i] / d[j])
}

/// The matrix exponential `e^A` by scaling and squaring with a Padé approximant (Higham 2005),
/// applied to the balanced matrix when balancing lowers the 1-norm (`e^{D⁻¹AD} = D⁻¹ e^A D`).
pub fn expm(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square_finite("expm", a)?;
    let n = a.nrows();
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    let (balanced, d) = balance(a);
    if norm_1(balanced.as_ref()) < norm_1(a) {
        return Ok(unbalance(&expm_unbalanced(balanced.as_ref())?, &d));
    }
    expm_unbalanced(a)
}

fn expm_unbalanced(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = a.nrows();
    let eye = Mat::<f64>::identity(n, n);
    let norm = norm_1(a);
    let a2 = a * a;
    for &(m, theta) in &EXPM_THETA[..4] {
        if norm <= theta {
            let b = expm_pade_coefficients(m);
            // U = A Σ b_{2k+1} A^{2k}, V = Σ b_{2k} A^{2k}, powers up to A^{m−1}.
            let mut u_sum = eye.clone() * b[1];
            let mut v = eye.clone() * b[0];
            let mut power = eye.clone();
            for k in 1..=m / 2 {
                power = &power * &a2;
                u_sum += &power * b[2 * k + 1];
                v += &power * b[2 * k];
            }
            let u = a * &u_sum;
            return pade_ratio(&u, &v);
        }
    }
    // m = 13 with scaling: ‖A/2^s‖₁ ≤ θ_13.
    let theta13 = EXPM_THETA[4].1;
    let s = if norm > theta13 { (norm / theta13).log2().ceil().max(0.0) as i32 } else { 0 };
    let scale = 2f64.powi(-s);
    let a1 = a * scale;
    let a2 = &a2 * (scale * scale);
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = expm_pade_coefficients(13);
    let u_inner = &a6 * b[13] + &a4 * b[11] + &a2 * b[9];
    let u_inner = &a6 * &u_inner + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + &eye * b[1];
    let u = &a1 * &u_inner;
    let v_inner = &a6 * b[12] + &a4 * b[10] + &a2 * b[8];
    let v = &a6 * &v_inner + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + &eye * b[0];
    let mut r = pade_ratio(&u, &v)?;
    for _ in 0..s {
        r = &r * &r;
    }
    if !all_finite(r.as_ref()) {
        return Err(Error::Numerical("expm overflowed: the matrix norm is too large".into()));
    }
    Ok(r)
}

/// `(V − U)⁻¹ (V + U)`.
fn pade_ratio(u: &Mat<f64>, v: &Mat<f64>) -> Result<Mat<f64>> {
    let q = v - u;
    let p = v + u;
    let r = q.partial_piv_lu().solve(&p);
    if !all_finite(r.as_ref()) {
        return Err(Error::Numerical("expm: the Padé denominator is singular".into()));
    }
    Ok(r)
}

/// Checks that no eigenvalue of `a` lies on the closed negative real axis `(−∞, 0]`, where neither the
/// principal logarithm nor the principal square root exists. `what` names the function for the message.
fn check_principal_branch(a: MatRef<'_, f64>, what: &str) -> Result<()> {
    let eig = crate::poles::eigenvalues(a)?;
    let scale = norm_1(a).max(f64::MIN_POSITIVE);
    for z in eig {
        let on_real_axis = z.im.abs() <= 1e-14 * z.norm().max(scale * 1e-300);
        if z.norm() <= 1e-14 * scale {
            return Err(Error::Numerical(format!(
                "{what}: the matrix has an eigenvalue at 0 ({:e}); no real principal {what} exists",
                z.re
            )));
        }
        if on_real_axis && z.re < 0.0 {
            return Err(Error::Numerical(format!(
                "{what}: the matrix has the negative real eigenvalue {:e}; no real principal {what} exists",
                z.re
            )));
        }
    }
    Ok(())
}

/// The principal square root by the scaled product-form Denman–Beavers iteration, without the
/// eigenvalue check (the caller has done it).
fn sqrtm_unchecked(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = a.nrows();
    let eye = Mat::<f64>::identity(n, n);
    let mut m = a.to_owned();
    let mut y = a.to_owned();
    let mut scaling = true;
    let tol = 1e-15 * (n as f64).sqrt().max(1.0);
    for _ in 0..100 {
        let m_inv = m.partial_piv_lu().inverse();
        if !all_finite(m_inv.as_ref()) {
            return Err(Error::Numerical("sqrtm: the Denman–Beavers iterate became singular".into()));
        }
        let mu = if scaling {
            let det = m.determinant().abs();
            if det.is_finite() && det > 0.0 { det.powf(-1.0 / (2.0 * n as f64)) } else { 1.0 }
        } else {
            1.0
        };
        let mu2 = mu * mu;
        let y_next = &y * (&eye + &m_inv * (1.0 / mu2)) * (0.5 * mu);
        let m_next = (&eye + (&m * mu2 + &m_inv * (1.0 / mu2)) * 0.5) * 0.5;
        let change = norm_1((&y_next - &y).as_ref()) / norm_1(y_next.as_ref()).max(f64::MIN_POSITIVE);
        let residual = norm_1((&m_next - &eye).as_ref());
        y = y_next;
        m = m_next;
        if residual < 1e-2 {
            scaling = false;
        }
        if residual <= tol || (change <= tol && residual <= 1e-12) {
            return Ok(y);
        }
    }
    Err(Error::Numerical("sqrtm: the Denman–Beavers iteration did not converge in 100 steps".into()))
}

/// The principal square root `A^{1/2}`: the unique real square root whose eigenvalues have positive
/// real parts. Fails when an eigenvalue lies on the closed negative real axis.
pub fn sqrtm(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square_finite("sqrtm", a)?;
    if a.nrows() == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    check_principal_branch(a, "square root")?;
    sqrtm_unchecked(a)
}

/// Nodes and weights of `m`-point Gauss–Legendre quadrature on `[0, 1]` (Newton on `P_m`).
fn gauss_legendre_01(m: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(m);
    for i in 0..m {
        // Chebyshev-like initial guess for the i-th root on [−1, 1].
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (m as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            // P_m(x) and P_m'(x) by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=m {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let p = if m == 0 { 1.0 } else { p1 };
            let pm1 = if m == 1 { 1.0 } else { p0 };
            dp = m as f64 * (x * p - pm1) / (x * x - 1.0);
            let dx = p / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push(((x + 1.0) / 2.0, w / 2.0));
    }
    out
}

/// The real principal logarithm by inverse scaling and squaring: repeated square roots until
/// `‖A^{1/2^s} − I‖₁ ≤ 0.25`, then the degree-8 Padé approximant of `log(I + X)`; on the balanced
/// matrix when balancing lowers the 1-norm.
///
/// Fails with a clear message when an eigenvalue is zero or real negative.
pub fn logm(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square_finite("logm", a)?;
    let n = a.nrows();
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    check_principal_branch(a, "logarithm")?;
    // log(D⁻¹AD) = D⁻¹ log(A) D; the balanced matrix needs fewer square roots.
    let (balanced, d) = balance(a);
    if norm_1(balanced.as_ref()) < norm_1(a) {
        return Ok(unbalance(&logm_unbalanced(balanced.as_ref())?, &d));
    }
    logm_unbalanced(a)
}

fn logm_unbalanced(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = a.nrows();
    let eye = Mat::<f64>::identity(n, n);
    let mut root = a.to_owned();
    let mut s = 0;
    while norm_1((&root - &eye).as_ref()) > 0.25 {
        if s >= 64 {
            return Err(Error::Numerical("logm: the square roots did not approach I".into()));
        }
        root = sqrtm_unchecked(root.as_ref())?;
        s += 1;
    }
    let x = &root - &eye;
    let mut log = Mat::<f64>::zeros(n, n);
    for (node, weight) in gauss_legendre_01(8) {
        let denom = &eye + &x * node;
        log += denom.partial_piv_lu().solve(&x) * weight;
    }
    let log = log * 2f64.powi(s);
    if !all_finite(log.as_ref()) {
        return Err(Error::Numerical("logm: a Padé denominator was singular".into()));
    }
    Ok(log)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::statespace::mat;
    use proptest::prelude::*;

    fn max_abs_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        (a - b).norm_max()
    }

    #[test]
    fn exp_of_a_rotation_generator_is_a_rotation() {
        for theta in [0.001f64, 0.3, 1.0, 2.5, 10.0, 100.0] {
            let g = mat(&[&[0.0, -theta], &[theta, 0.0]]);
            let r = expm(g.as_ref()).unwrap();
            let expect = mat(&[&[theta.cos(), -theta.sin()], &[theta.sin(), theta.cos()]]);
            assert!(max_abs_diff(&r, &expect) < 1e-13 * theta.max(1.0), "θ = {theta}");
        }
    }

    #[test]
    fn exp_of_a_jordan_block_and_a_diagonal() {
        // exp([[λ, 1], [0, λ]] t) = e^{λt} [[1, t], [0, 1]]
        for (lambda, t) in [(-3.0f64, 0.7f64), (0.5, 4.0), (-40.0, 0.1)] {
            let a = mat(&[&[lambda * t, t], &[0.0, lambda * t]]);
            let e = (lambda * t).exp();
            let expect = mat(&[&[e, e * t], &[0.0, e]]);
            let r = expm(a.as_ref()).unwrap();
            assert!(max_abs_diff(&r, &expect) < 1e-14 * e.max(1.0) * (1.0 + t), "λ={lambda}");
        }
        let d = mat(&[&[1e-9, 0.0, 0.0], &[0.0, -20.0, 0.0], &[0.0, 0.0, 3.0]]);
        let r = expm(d.as_ref()).unwrap();
        for (i, v) in [1e-9f64, -20.0, 3.0].into_iter().enumerate() {
            assert!((r[(i, i)] - v.exp()).abs() <= 2e-15 * v.exp().max(1.0));
        }
    }

    #[test]
    fn exp_of_a_nilpotent_matrix_is_the_finite_series() {
        let n = mat(&[&[0.0, 2.0, 3.0], &[0.0, 0.0, 5.0], &[0.0, 0.0, 0.0]]);
        let expect = Mat::<f64>::identity(3, 3) + &n + (&n * &n) * 0.5;
        assert!(max_abs_diff(&expm(n.as_ref()).unwrap(), &expect) < 1e-14);
    }

    #[test]
    fn square_root_and_log_of_known_matrices() {
        let a = mat(&[&[4.0, 0.0], &[0.0, 9.0]]);
        assert!(max_abs_diff(&sqrtm(a.as_ref()).unwrap(), &mat(&[&[2.0, 0.0], &[0.0, 3.0]])) < 1e-14);
        // sqrt([[1, 1], [0, 1]]) = [[1, 1/2], [0, 1]]; log of it is [[0, 1], [0, 0]].
        let j = mat(&[&[1.0, 1.0], &[0.0, 1.0]]);
        assert!(max_abs_diff(&sqrtm(j.as_ref()).unwrap(), &mat(&[&[1.0, 0.5], &[0.0, 1.0]])) < 1e-14);
        assert!(max_abs_diff(&logm(j.as_ref()).unwrap(), &mat(&[&[0.0, 1.0], &[0.0, 0.0]])) < 1e-14);
        // log of a rotation by θ < π is the generator.
        let theta: f64 = 2.9;
        let r = mat(&[&[theta.cos(), -theta.sin()], &[theta.sin(), theta.cos()]]);
        let l = logm(r.as_ref()).unwrap();
        assert!(max_abs_diff(&l, &mat(&[&[0.0, -theta], &[theta, 0.0]])) < 1e-13);
        let big = mat(&[&[1e6, 0.0], &[0.0, 1e-6]]);
        let l = logm(big.as_ref()).unwrap();
        assert!((l[(0, 0)] - 1e6f64.ln()).abs() < 1e-12 && (l[(1, 1)] - 1e-6f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn no_real_principal_log_for_zero_or_negative_eigenvalues() {
        let neg = mat(&[&[-2.0, 0.0], &[1.0, 3.0]]);
        let err = logm(neg.as_ref()).unwrap_err().to_string();
        assert!(err.contains("negative real eigenvalue"), "{err}");
        let sing = mat(&[&[1.0, 2.0], &[2.0, 4.0]]);
        let err = logm(sing.as_ref()).unwrap_err().to_string();
        assert!(err.contains("eigenvalue at 0"), "{err}");
        assert!(sqrtm(neg.as_ref()).is_err());
        assert!(expm(mat(&[&[1.0, 2.0]]).as_ref()).is_err());
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let rule = gauss_legendre_01(8);
        for deg in 0..16 {
            let q: f64 = rule.iter().map(|(x, w)| w * x.powi(deg)).sum();
            assert!((q - 1.0 / (deg as f64 + 1.0)).abs() < 1e-15, "degree {deg}");
        }
    }

    fn matrix(n: usize, scale: f64) -> impl Strategy<Value = Mat<f64>> {
        prop::collection::vec(-1.0f64..1.0, n * n)
            .prop_map(move |v| Mat::from_fn(n, n, |i, j| v[i * n + j] * scale / n as f64))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn log_inverts_exp_for_small_norm(a in (1usize..9).prop_flat_map(|n| matrix(n, 2.0))) {
            let n = a.nrows();
            let l = logm(expm(a.as_ref()).unwrap().as_ref()).unwrap();
            prop_assert!(max_abs_diff(&l, &a) < 1e-13 * (n as f64), "error {}", max_abs_diff(&l, &a));
        }

        #[test]
        fn exp_of_log_is_identity_map(a in (1usize..9).prop_flat_map(|n| matrix(n, 0.8))) {
            // I + A with ‖A‖ < 1 has no eigenvalue on the negative real axis.
            let n = a.nrows();
            let m = &a + Mat::<f64>::identity(n, n);
            let back = expm(logm(m.as_ref()).unwrap().as_ref()).unwrap();
            prop_assert!(max_abs_diff(&back, &m) < 1e-13);
            let r = sqrtm(m.as_ref()).unwrap();
            prop_assert!(max_abs_diff(&(&r * &r), &m) < 1e-13);
        }
    }
}
