//! Hammarling's method: the Cholesky factor of the solution of a stable Lyapunov or Stein
//! equation, computed without forming the solution.
//!
//! # Why a factor
//!
//! For a stable `A` and a right-hand side `B Bᵀ ⪰ 0` the solution `X` of
//!
//! ```text
//! continuous:  A X + X Aᵀ + B Bᵀ = 0          discrete:  A X Aᵀ − X + B Bᵀ = 0
//! ```
//!
//! is positive semidefinite, so `X = U Uᵀ` for a triangular `U`. Balanced truncation needs only
//! such factors of the two Gramians ([`crate::reduce`]). Solving for `X` and then factoring it loses
//! the small eigenvalues of `X` (rounding makes them slightly negative, and a Cholesky factorisation
//! then fails); Hammarling (1982, "Numerical solution of the stable, non-negative definite Lyapunov
//! equation") computes `U` directly, so `U Uᵀ` is positive semidefinite by construction and its
//! small singular values are as accurate as the data allow. (SLICOT's `SB03OD`/`SB03OT`.)
//!
//! # The recursion
//!
//! In Schur coordinates `A = Q T Qᵀ` (`T` upper quasi-triangular) the equation is
//! `T X + X Tᵀ + F Fᵀ = 0` with `F = Qᵀ B`. Split off the last diagonal block `τ` of `T` (1×1, or
//! 2×2 for a complex pair), and rotate the columns of `F` (an orthogonal `F ← F H` does not change
//! `F Fᵀ`) so that its last rows vanish except in the last `p` columns:
//!
//! ```text
//! T = [T₁ t]    U = [U₁ u]    F = [G h]     (r: p×p upper triangular)
//!     [0  τ]        [0  υ]        [0 r]
//! ```
//!
//! The three block equations of `T U Uᵀ + U Uᵀ Tᵀ + F Fᵀ = 0` are
//!
//! ```text
//! (2,2)  τ υυᵀ + υυᵀ τᵀ + r rᵀ = 0                          a p×p equation for υ,
//! (1,2)  T₁ u + u S = −t υ − h αᵀ,   S = υᵀ τᵀ υ⁻ᵀ,  α = υ⁻¹ r      a Sylvester equation for u,
//! (1,1)  T₁ U₁U₁ᵀ + U₁U₁ᵀ T₁ᵀ + G Gᵀ + (h − u α)(h − u α)ᵀ = 0,
//! ```
//!
//! (the last because `S + Sᵀ = −α αᵀ` by (2,2)), and (1,1) is the same problem, one block smaller,
//! with the factor `F₁ = [G, h − u α]` of the same width. For a 1×1 block `υ = |r|/√(−2τ)`,
//! `α = sign(r)·√(−2τ)` and `S = τ`: no division by a small `υ`. The discrete equation
//! `T X Tᵀ − X + F Fᵀ = 0` gives in the same way
//!
//! ```text
//! (2,2)  τ υυᵀ τᵀ − υυᵀ + r rᵀ = 0,
//! (1,2)  T₁ u S − u = −t υ S − h αᵀ,   and with y = T₁ u + t υ:  u = y S + h αᵀ,
//! (1,1)  T₁ U₁U₁ᵀ T₁ᵀ − U₁U₁ᵀ + G Gᵀ + [y h] (I − W Wᵀ) [y h]ᵀ = 0,   W = [S; αᵀ],
//! ```
//!
//! where (2,2) says `Wᵀ W = Sᵀ S + α αᵀ = I`: the columns of `W` are orthonormal, `I − W Wᵀ =
//! W⊥ W⊥ᵀ` for an orthonormal complement `W⊥` (2p×p), and the new factor is `F₁ = [G, [y h] W⊥]`.
//! For a 1×1 block `υ = |r|/√(1−τ²)`, `α = sign(r)·√(1−τ²)`, `W⊥ = [−α; τ]`.
//!
//! The Sylvester equations for `u` are solved by back substitution over the blocks of `T₁`
//! (1×1 and 2×2 systems of at most 4 unknowns); each step costs `O(k²)` for a window of `k` rows,
//! `O(n³/3)` flops in all, a third of a Bartels–Stewart solve, and the factor never has more than
//! `max(m, 2)` columns (`m` the columns of `B`). The 2×2 block `υ` comes from the small equation
//! for `υυᵀ` (three unknowns) and its Cholesky factor; it is nonsingular whenever `r ≠ 0`, since a
//! complex pair is controllable from any nonzero vector.

// the 2×2 and 4×2 algebra below is written index by index, as the formulas read
#![allow(clippy::needless_range_loop)]

use super::solve_tiny_with_floor;
use crate::error::{Error, Result};
use crate::schur::{block_eigenvalues, blocks, householder};
use faer::Mat;

/// Upper-triangular `U` with `X = U Uᵀ` solving `T X + X Tᵀ + F Fᵀ = 0` (`discrete = false`) or
/// `T X Tᵀ − X + F Fᵀ = 0` (`discrete = true`), `T` upper quasi-triangular with 2×2 blocks of complex
/// pairs. Errors with [`Error::Unstable`] when an eigenvalue of `T` is not strictly stable.
pub(crate) fn factor_quasi_triangular(t: &Mat<f64>, f: &Mat<f64>, discrete: bool) -> Result<Mat<f64>> {
    let n = t.nrows();
    let what = if discrete { "Stein" } else { "Lyapunov" };
    let bl = blocks(t.as_ref());
    for &(start, size) in &bl {
        for z in block_eigenvalues(t, start, size) {
            let stable = if discrete { z.norm() < 1.0 } else { z.re < 0.0 };
            if !stable {
                let detail = if discrete {
                    format!("eigenvalue {z} of A has modulus {:.6} ≥ 1", z.norm())
                } else {
                    format!("eigenvalue {z} of A has real part {:.6e} ≥ 0", z.re)
                };
                return Err(Error::Unstable(format!(
                    "the {what} equation has a positive semidefinite solution factor only for a stable A; {detail}"
                )));
            }
        }
    }
    let tv: Vec<f64> = (0..n * n).map(|p| t[(p % n, p / n)]).collect();
    let at = |i: usize, j: usize| tv[i + n * j];
    // the factor F, row-major with `w` columns: wider than n is never needed, narrower than 2
    // cannot hold the 2×2 r of a complex pair
    let (mut fv, w) = right_hand_factor(f, n, bl.iter().any(|b| b.1 == 2));
    let mut u = vec![0.0; n * n];
    if w == 0 || n == 0 {
        return Ok(Mat::zeros(n, n));
    }
    let mut z = vec![0.0; 2 * n]; // Z = t υ + Σ_{K>I} T_IK u_K, column-major, p columns
    let mut hx = vec![0.0; w]; // Householder vector
    let mut dots = vec![0.0; n];
    for (idx, &(k0, p)) in bl.iter().enumerate().rev() {
        let k = k0 + p;
        // 1. rotate the columns so that rows k0..k are zero outside the last p columns
        for (step, row) in (k0..k).rev().enumerate() {
            let nc = w - step;
            let alpha = fv[row * w + nc - 1];
            hx[..nc - 1].copy_from_slice(&fv[row * w..row * w + nc - 1]);
            let (beta, tau) = householder(alpha, &mut hx[..nc - 1]);
            hx[nc - 1] = 1.0;
            if tau != 0.0 {
                let v = &hx[..nc];
                for (i, d) in dots.iter_mut().enumerate().take(row) {
                    let frow = &fv[i * w..i * w + nc];
                    *d = tau * frow.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
                }
                for (i, &d) in dots.iter().enumerate().take(row) {
                    if d != 0.0 {
                        for (x, vv) in fv[i * w..i * w + nc].iter_mut().zip(v) {
                            *x -= d * vv;
                        }
                    }
                }
            }
            fv[row * w..row * w + nc - 1].fill(0.0);
            fv[row * w + nc - 1] = beta;
        }
        // r (p×p, upper triangular): r[a][b] = F[k0 + a, w − p + b]
        let mut r = [[0.0; 2]; 2];
        for (a, ra) in r.iter_mut().enumerate().take(p) {
            for (b, rab) in ra.iter_mut().enumerate().take(p) {
                *rab = fv[(k0 + a) * w + w - p + b];
            }
        }
        if r.iter().flatten().all(|&x| x == 0.0) {
            // nothing drives this block: υ = 0, u = 0, and F₁ = [G h] is F without its last rows
            continue;
        }
        let Small { upsilon, s, alpha, w_perp } = small_block(&tv, n, k0, p, &r, discrete, what)?;
        for a in 0..p {
            for b in 0..p {
                u[k0 + a + n * (k0 + b)] = upsilon[a][b];
            }
        }
        // 2. Z = t υ
        for c in 0..p {
            let zc = &mut z[c * n..c * n + k0];
            zc.fill(0.0);
            for d in 0..p {
                let coef = upsilon[d][c];
                if coef != 0.0 {
                    for (zi, ti) in zc.iter_mut().zip(&tv[n * (k0 + d)..n * (k0 + d) + k0]) {
                        *zi += coef * ti;
                    }
                }
            }
        }
        // 3. back substitution for u over the blocks of T₁, updating F's last p columns as we go
        for &(i0, ni) in bl[..idx].iter().rev() {
            let m = ni * p;
            let mut rhs = [0.0; 4];
            let mut kk = [[0.0; 4]; 4];
            for b in 0..p {
                for a in 0..ni {
                    let row = a + ni * b;
                    // − h αᵀ
                    let mut val = -(0..p).map(|d| fv[(i0 + a) * w + w - p + d] * alpha[b][d]).sum::<f64>();
                    val -= if discrete {
                        (0..p).map(|d| z[i0 + a + n * d] * s[d][b]).sum::<f64>()
                    } else {
                        z[i0 + a + n * b]
                    };
                    rhs[row] = val;
                    for dd in 0..p {
                        for c in 0..ni {
                            let col = c + ni * dd;
                            let (dac, dbd) = (f64::from(u8::from(a == c)), f64::from(u8::from(b == dd)));
                            kk[row][col] = if discrete {
                                at(i0 + a, i0 + c) * s[dd][b] - dac * dbd
                            } else {
                                at(i0 + a, i0 + c) * dbd + dac * s[dd][b]
                            };
                        }
                    }
                }
            }
            if m == 1 {
                if kk[0][0] == 0.0 {
                    return Err(super::singular(what));
                }
                rhs[0] /= kk[0][0];
            } else {
                solve_tiny_with_floor(&mut kk, &mut rhs, m, what, 1e3 * f64::EPSILON)?;
            }
            let ui = |a: usize, b: usize| rhs[a + ni * b];
            for b in 0..p {
                for a in 0..ni {
                    u[i0 + a + n * (k0 + b)] = ui(a, b);
                }
            }
            // new rows of F's last p columns
            let mut y = [[0.0; 2]; 2];
            if discrete {
                for (a, ya) in y.iter_mut().enumerate().take(ni) {
                    for (b, yab) in ya.iter_mut().enumerate().take(p) {
                        *yab =
                            z[i0 + a + n * b] + (0..ni).map(|c| at(i0 + a, i0 + c) * ui(c, b)).sum::<f64>();
                    }
                }
            }
            for a in 0..ni {
                let h: [f64; 2] =
                    std::array::from_fn(|d| if d < p { fv[(i0 + a) * w + w - p + d] } else { 0.0 });
                for b in 0..p {
                    fv[(i0 + a) * w + w - p + b] = if discrete {
                        (0..p).map(|d| y[a][d] * w_perp[d][b] + h[d] * w_perp[p + d][b]).sum::<f64>()
                    } else {
                        h[b] - (0..p).map(|d| ui(a, d) * alpha[d][b]).sum::<f64>()
                    };
                }
            }
            // Z[0..i0] += T[0..i0, I] u_I
            for b in 0..p {
                for c in 0..ni {
                    let coef = ui(c, b);
                    if coef != 0.0 {
                        let tcol = &tv[n * (i0 + c)..n * (i0 + c) + i0];
                        for (zi, ti) in z[b * n..b * n + i0].iter_mut().zip(tcol) {
                            *zi += coef * ti;
                        }
                    }
                }
            }
        }
    }
    Ok(Mat::from_fn(n, n, |i, j| u[i + n * j]))
}

/// `F` as a row-major `n × w` array with `w ≤ n` columns (a wider `F` is compressed by a QR
/// factorisation of `Fᵀ`, `F Fᵀ = Rᵀ R`) and at least 2 when `T` has a 2×2 block (zero columns
/// added in front).
fn right_hand_factor(f: &Mat<f64>, n: usize, has_pair: bool) -> (Vec<f64>, usize) {
    let compressed;
    let f = if f.ncols() > n {
        compressed = f.transpose().to_owned().qr().thin_R().transpose().to_owned();
        &compressed
    } else {
        f
    };
    let m = f.ncols();
    if m == 0 || f.norm_max() == 0.0 {
        return (vec![], 0);
    }
    let w = if has_pair { m.max(2) } else { m };
    let pad = w - m;
    let mut fv = vec![0.0; n * w];
    for i in 0..n {
        for j in 0..m {
            fv[i * w + pad + j] = f[(i, j)];
        }
    }
    (fv, w)
}

/// What the last block contributes: `υ` (p×p upper triangular), `S = υᵀ τᵀ υ⁻ᵀ`, `α = υ⁻¹ r`, and
/// for the discrete equation the orthonormal complement `W⊥` (2p×p) of `W = [S; αᵀ]`.
struct Small {
    upsilon: [[f64; 2]; 2],
    s: [[f64; 2]; 2],
    alpha: [[f64; 2]; 2],
    w_perp: [[f64; 2]; 4],
}

fn small_block(
    tv: &[f64],
    n: usize,
    k0: usize,
    p: usize,
    r: &[[f64; 2]; 2],
    discrete: bool,
    what: &str,
) -> Result<Small> {
    let tau = |a: usize, b: usize| tv[k0 + a + n * (k0 + b)];
    let mut out =
        Small { upsilon: [[0.0; 2]; 2], s: [[0.0; 2]; 2], alpha: [[0.0; 2]; 2], w_perp: [[0.0; 2]; 4] };
    if p == 1 {
        let t = tau(0, 0);
        // −2τ (continuous) or 1 − τ² = (1 − τ)(1 + τ) (discrete), positive for a stable block
        let g = if discrete { (1.0 - t) * (1.0 + t) } else { -2.0 * t };
        let sg = g.sqrt();
        out.upsilon[0][0] = r[0][0].abs() / sg;
        out.alpha[0][0] = sg.copysign(r[0][0]);
        out.s[0][0] = t;
        out.w_perp[0][0] = -out.alpha[0][0];
        out.w_perp[1][0] = t;
        return Ok(out);
    }
    // υ is linear in r and S, α, W⊥ do not depend on its scale: solve with r scaled (by a power
    // of two, exactly) to max |r| ∈ [1, 2) and scale υ back at the end. The factor's rows decay with
    // the Gramian's eigenvalues (to 1e-80 and below for a few hundred states), and unscaled the
    // entries of X22 ~ r² and the products x11·x22 ~ r⁴ underflow: X22 then looks singular, S comes
    // out huge, and the next Sylvester step is refused as singular.
    let r_max = r.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let r_scale = r_max.log2().floor().clamp(-1000.0, 1000.0).exp2();
    let r = &r.map(|row| row.map(|v| v / r_scale));
    // X22 = υυᵀ from τ X + X τᵀ = −r rᵀ (or τ X τᵀ − X = −r rᵀ); unknown X[c][d] ↔ c + 2d
    let mut kk = [[0.0; 4]; 4];
    let mut rhs = [0.0; 4];
    for b in 0..2 {
        for a in 0..2 {
            let row = a + 2 * b;
            rhs[row] = -(r[a][0] * r[b][0] + r[a][1] * r[b][1]);
            for d in 0..2 {
                for c in 0..2 {
                    let (dac, dbd) = (f64::from(u8::from(a == c)), f64::from(u8::from(b == d)));
                    kk[row][c + 2 * d] = if discrete {
                        tau(a, c) * tau(b, d) - dac * dbd
                    } else {
                        tau(a, c) * dbd + dac * tau(b, d)
                    };
                }
            }
        }
    }
    solve_tiny_with_floor(&mut kk, &mut rhs, 4, what, 1e3 * f64::EPSILON)?;
    let (x11, x12, x22) = (rhs[0], 0.5 * (rhs[1] + rhs[2]), rhs[3]);
    // upper Cholesky: [x11 x12; x12 x22] = [a b; 0 c][a 0; b c]
    let c = x22.max(0.0).sqrt();
    let scale = x11.abs().max(x22.abs()).sqrt();
    if c <= f64::EPSILON * scale || scale == 0.0 {
        return Err(Error::Numerical(format!(
            "the {what} factor: the 2×2 block at row {} gave a singular diagonal block (x22 = {x22:.3e})",
            k0 + 1
        )));
    }
    let b = x12 / c;
    let a = ((x11 * x22 - x12 * x12) / x22).max(0.0).sqrt().max(f64::EPSILON * scale);
    out.upsilon = [[a, b], [0.0, c]];
    let inv = [[1.0 / a, -b / (a * c)], [0.0, 1.0 / c]];
    // α = υ⁻¹ r
    for i in 0..2 {
        for j in 0..2 {
            out.alpha[i][j] = (0..2).map(|k| inv[i][k] * r[k][j]).sum();
        }
    }
    // S = υᵀ τᵀ υ⁻ᵀ: S[i][j] = Σ υ[k][i] τ[l][k] inv[j][l]
    for i in 0..2 {
        for j in 0..2 {
            let mut acc = 0.0;
            for k in 0..2 {
                for l in 0..2 {
                    acc += out.upsilon[k][i] * tau(l, k) * inv[j][l];
                }
            }
            out.s[i][j] = acc;
        }
    }
    out.upsilon = out.upsilon.map(|row| row.map(|v| v * r_scale));
    if discrete {
        let wmat: [[f64; 2]; 4] =
            [out.s[0], out.s[1], [out.alpha[0][0], out.alpha[1][0]], [out.alpha[0][1], out.alpha[1][1]]];
        out.w_perp = orthogonal_complement(&wmat);
    }
    Ok(out)
}

/// An orthonormal basis of the orthogonal complement of the columns of a 4×2 matrix (the last two
/// columns of the `Q` of its Householder QR factorisation).
fn orthogonal_complement(wm: &[[f64; 2]; 4]) -> [[f64; 2]; 4] {
    let mut a = *wm;
    // reflectors H_j = I − τ_j v_j v_jᵀ, v_j[j] = 1, v_j[..j] = 0
    let mut vs = [[0.0; 4]; 2];
    let mut taus = [0.0; 2];
    for j in 0..2 {
        let mut x: Vec<f64> = (j + 1..4).map(|i| a[i][j]).collect();
        let (beta, tau) = householder(a[j][j], &mut x);
        vs[j][j] = 1.0;
        for (i, xi) in (j + 1..4).zip(&x) {
            vs[j][i] = *xi;
        }
        taus[j] = tau;
        a[j][j] = beta;
        for col in j + 1..2 {
            let dot: f64 = (j..4).map(|i| vs[j][i] * a[i][col]).sum();
            for i in j..4 {
                a[i][col] -= taus[j] * dot * vs[j][i];
            }
        }
    }
    // Q e_{2}, Q e_{3} with Q = H_0 H_1
    let mut out = [[0.0; 2]; 4];
    for (c, e) in [2usize, 3].into_iter().enumerate() {
        let mut q = [0.0; 4];
        q[e] = 1.0;
        for j in (0..2).rev() {
            let dot: f64 = (0..4).map(|i| vs[j][i] * q[i]).sum();
            for i in 0..4 {
                q[i] -= taus[j] * dot * vs[j][i];
            }
        }
        for i in 0..4 {
            out[i][c] = q[i];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::{
        controllability_gramian, observability_gramian, solve_continuous_lyapunov,
        solve_continuous_lyapunov_factor, solve_stein, solve_stein_factor,
    };
    use crate::error::Error;
    use crate::schur::tests::random_matrix;
    use crate::statespace::{StateSpace, mat};
    use faer::Mat;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// A random matrix moved to the stable region: spectral abscissa `−margin` or spectral radius
    /// `radius`; random matrices have several complex pairs, so the Schur form has 2×2 blocks.
    fn random_stable(rng: &mut StdRng, n: usize, discrete: bool, level: f64) -> Mat<f64> {
        let a0 = random_matrix(rng, n, n);
        let eig = a0.eigenvalues().unwrap();
        if discrete {
            let rho = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);
            Mat::from_fn(n, n, |i, j| a0[(i, j)] * level / rho)
        } else {
            let abscissa = eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            Mat::from_fn(n, n, |i, j| a0[(i, j)] - if i == j { abscissa + level } else { 0.0 })
        }
    }

    fn assert_upper_triangular(s: &Mat<f64>) {
        for j in 0..s.ncols() {
            for i in j + 1..s.nrows() {
                assert_eq!(s[(i, j)], 0.0, "S[{i}][{j}] below the diagonal");
            }
            assert!(s[(j, j)] >= 0.0);
        }
    }

    #[test]
    fn scalar_closed_forms() {
        // a x + x a + b² = 0 ⇒ s = |b|/√(−2a);   a² x − x + b² = 0 ⇒ s = |b|/√(1 − a²)
        let s = solve_continuous_lyapunov_factor(mat(&[&[-0.5]]).as_ref(), mat(&[&[-3.0]]).as_ref()).unwrap();
        assert!((s[(0, 0)] - 3.0).abs() < 1e-15);
        let s = solve_stein_factor(mat(&[&[0.6]]).as_ref(), mat(&[&[0.8, 0.0]]).as_ref()).unwrap();
        assert!((s[(0, 0)] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn factor_matches_bartels_stewart_on_random_stable_matrices() {
        let mut rng = StdRng::seed_from_u64(31);
        for discrete in [false, true] {
            for (n, m, level) in [
                (2, 1, 0.5),
                (3, 1, 0.3),
                (6, 2, 0.9),
                (11, 3, 0.2),
                (24, 1, 0.95),
                (40, 4, 0.7),
                (48, 1, 0.99),
                (9, 12, 0.8),
            ] {
                let a = random_stable(&mut rng, n, discrete, level);
                let b = random_matrix(&mut rng, n, m);
                let bbt = &b * b.transpose();
                let (s, x) = if discrete {
                    (
                        solve_stein_factor(a.as_ref(), b.as_ref()).unwrap(),
                        solve_stein(a.as_ref(), bbt.as_ref()).unwrap(),
                    )
                } else {
                    (
                        solve_continuous_lyapunov_factor(a.as_ref(), b.as_ref()).unwrap(),
                        solve_continuous_lyapunov(a.as_ref(), bbt.as_ref()).unwrap(),
                    )
                };
                let schur = crate::schur::real_schur(a.as_ref()).unwrap();
                assert!(
                    n < 6 || schur.blocks().iter().any(|b| b.1 == 2),
                    "the test wants complex pairs (n = {n})"
                );
                assert_upper_triangular(&s);
                let diff = (&s * s.transpose() - &x).norm_max() / x.norm_max();
                assert!(diff < 1e-12, "‖S Sᵀ − X‖/‖X‖ = {diff:e} (n = {n}, m = {m}, discrete = {discrete})");
            }
        }
    }

    #[test]
    fn gramian_factors_of_a_model() {
        let mut rng = StdRng::seed_from_u64(32);
        for discrete in [false, true] {
            let n = 10;
            let a = random_stable(&mut rng, n, discrete, 0.4);
            let sys = StateSpace::new(
                a,
                random_matrix(&mut rng, n, 2),
                random_matrix(&mut rng, 3, n),
                Mat::zeros(3, 2),
                discrete.then_some(0.1),
            )
            .unwrap();
            let s = super::super::controllability_gramian_factor(&sys).unwrap();
            let r = super::super::observability_gramian_factor(&sys).unwrap();
            let p = controllability_gramian(&sys).unwrap();
            let q = observability_gramian(&sys).unwrap();
            assert!((&s * s.transpose() - &p).norm_max() < 1e-12 * p.norm_max());
            assert!((&r * r.transpose() - &q).norm_max() < 1e-12 * q.norm_max());
        }
    }

    /// `X = S Sᵀ` is quadratic in `B`, so `S` is linear: `B·2^k` must give `S·2^k` (to rounding)
    /// however small or large the scale. Unscaled, the 2×2 blocks' `X22 ~ r²` and `x11·x22 ~ r⁴`
    /// underflowed for `r` below about 1e-80, as the factor's rows do deep into the recursion of a
    /// model with a few hundred states.
    #[test]
    fn the_factor_scales_with_the_right_hand_side() {
        let mut rng = StdRng::seed_from_u64(33);
        for discrete in [true, false] {
            let a = random_stable(&mut rng, 12, discrete, 0.8);
            let b = random_matrix(&mut rng, 12, 1);
            let solve = |b: &Mat<f64>| {
                if discrete {
                    solve_stein_factor(a.as_ref(), b.as_ref()).unwrap()
                } else {
                    solve_continuous_lyapunov_factor(a.as_ref(), b.as_ref()).unwrap()
                }
            };
            let s = solve(&b);
            for k in [-900, -600, -300, -200, 200, 600, 900] {
                let scale = f64::from(k).exp2();
                let sk = solve(&Mat::from_fn(12, 1, |i, j| b[(i, j)] * scale));
                let err = (0..12)
                    .flat_map(|i| (0..12).map(move |j| (i, j)))
                    .map(|(i, j)| (sk[(i, j)] / scale - s[(i, j)]).abs())
                    .fold(0.0, f64::max);
                assert!(
                    err < 1e-12 * s.norm_max(),
                    "B·2^{k}: S/2^{k} differs by {err:e} (discrete = {discrete})"
                );
            }
        }
    }

    /// The Stein factor of the 600-state seeded random model (where the unscaled 2×2 blocks
    /// underflowed), checked by its residual relative to the data.
    #[test]
    fn stein_factor_residual_at_600_states() {
        let sys = crate::random::RandomStable::new(600, 1, 1).seed(1).build().unwrap().system;
        let (a, at) = (sys.a(), sys.a().transpose().to_owned());
        for (a, b) in [(a, sys.b().clone()), (&at, sys.c().transpose().to_owned())] {
            let s = solve_stein_factor(a.as_ref(), b.as_ref()).unwrap();
            assert_upper_triangular(&s);
            let x = &s * s.transpose();
            let res = (a * &x * a.transpose() - &x + &b * b.transpose()).norm_max();
            let scale = a.norm_max().powi(2) * x.norm_max() * 600.0 + b.norm_max().powi(2);
            assert!(res < 1e-14 * scale, "‖A X Aᵀ − X + B Bᵀ‖ = {res:e}, scale {scale:e}");
        }
    }

    #[test]
    fn a_rank_deficient_right_hand_side() {
        // B = 0 gives S = 0; a B that reaches only the first of two decoupled modes gives a singular P
        let a = mat(&[&[-1.0, 0.0], &[0.0, -2.0]]);
        let s = solve_continuous_lyapunov_factor(a.as_ref(), Mat::zeros(2, 1).as_ref()).unwrap();
        assert_eq!(s, Mat::<f64>::zeros(2, 2));
        let s = solve_continuous_lyapunov_factor(a.as_ref(), mat(&[&[1.0], &[0.0]]).as_ref()).unwrap();
        let x = &s * s.transpose();
        assert!((x[(0, 0)] - 0.5).abs() < 1e-15 && x[(1, 1)].abs() < 1e-15 && x[(0, 1)].abs() < 1e-15);
    }

    #[test]
    fn unstable_and_misshapen_inputs_are_errors() {
        let b = mat(&[&[1.0], &[1.0]]);
        // a complex pair 0.1 ± 2j in continuous time, a real pole 1.2 in discrete time
        let err = solve_continuous_lyapunov_factor(mat(&[&[0.1, 2.0], &[-2.0, 0.1]]).as_ref(), b.as_ref())
            .unwrap_err();
        assert!(matches!(err, Error::Unstable(_)) && err.to_string().contains("real part"), "{err}");
        let err = solve_stein_factor(mat(&[&[1.2, 0.0], &[0.3, 0.5]]).as_ref(), b.as_ref()).unwrap_err();
        assert!(matches!(err, Error::Unstable(_)) && err.to_string().contains("modulus 1.2"), "{err}");
        // on the boundary: a pole at z = −1
        let err = solve_stein_factor(mat(&[&[-1.0]]).as_ref(), mat(&[&[1.0]]).as_ref()).unwrap_err();
        assert!(matches!(err, Error::Unstable(_)), "{err}");
        assert_eq!(
            solve_stein_factor(Mat::zeros(0, 0).as_ref(), Mat::zeros(0, 1).as_ref()).unwrap().nrows(),
            0
        );
        let err = solve_stein_factor(Mat::identity(3, 3).as_ref(), b.as_ref()).unwrap_err();
        assert!(matches!(err, Error::Dimension(_)), "{err}");
        let mut bad = b.clone();
        bad[(1, 0)] = f64::NAN;
        assert_eq!(
            solve_continuous_lyapunov_factor(mat(&[&[-1.0, 0.0], &[0.0, -2.0]]).as_ref(), bad.as_ref())
                .unwrap_err(),
            Error::NotFinite("B", 1, 0)
        );
    }
}
