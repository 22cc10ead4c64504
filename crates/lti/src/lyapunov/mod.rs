//! Lyapunov, Stein and Sylvester equations, and the controllability and observability Gramians.
//!
//! # The equations
//!
//! ```text
//! continuous Lyapunov:   A X + X Aᵀ + Q = 0
//! discrete Lyapunov
//!   (Stein equation):    A X Aᵀ − X + Q = 0
//! Sylvester:             S X + X T = C
//! ```
//!
//! The Lyapunov equation has a unique solution exactly when no two eigenvalues of `A` sum to zero
//! (`λᵢ + λⱼ ≠ 0`), the Stein equation when no two have product one (`λᵢ λⱼ ≠ 1`), the Sylvester
//! equation when `S` and `−T` share no eigenvalue. For a stable `A` (`Re λ < 0`, resp. `|λ| < 1`)
//! and `Q = Qᵀ ⪰ 0` the solution is symmetric positive semidefinite and has the integral (sum) form
//! `X = ∫₀^∞ e^{At} Q e^{Aᵀt} dt` (resp. `X = Σₖ Aᵏ Q (Aᵀ)ᵏ`).
//!
//! # Bartels–Stewart
//!
//! Writing `A = U T Uᵀ` (real Schur form, [`crate::schur`]) and `Y = Uᵀ X U`, `C = −Uᵀ Q U`, the
//! Lyapunov equation becomes `T Y + Y Tᵀ = C` with `T` quasi-upper-triangular. Split `Y` and `C`
//! into blocks following `T`'s 1×1 and 2×2 diagonal blocks. Block `(I, J)` of the equation reads
//!
//! ```text
//! T_II Y_IJ + Y_IJ T_JJᵀ = C_IJ − Σ_{K>I} T_IK Y_KJ − Σ_{L>J} Y_IL T_JLᵀ ,
//! ```
//!
//! so taking the block columns `J` from last to first and, inside each, the block rows `I` from
//! last to first, every right-hand side is known when it is needed, and each step is a linear system
//! of 1, 2 or 4 unknowns (its Kronecker form `(I ⊗ T_II + T_JJ ⊗ I) vec Y_IJ = vec R`). The cost is
//! O(n³) for the Schur form plus O(n³) for the substitution, and the method is backward stable,
//! whatever the spectral radius; this matters for identified, lightly damped models sampled fast,
//! whose poles sit just inside the unit circle, where Smith's iteration `X ← A X Aᵀ + Q` would need
//! thousands of steps.
//!
//! The Stein equation becomes `T Y Tᵀ − Y = C`, block `(I, J)`:
//!
//! ```text
//! T_II Y_IJ T_JJᵀ − Y_IJ = C_IJ − T_II V_IJ − Σ_{K>I} T_IK (Y_KJ T_JJᵀ + V_KJ),   V_:J = Σ_{L>J} Y_:L T_JLᵀ ,
//! ```
//!
//! with the same order of evaluation. The Sylvester equation with both `S` and `T` quasi-triangular
//! (used by the stable/unstable split of model reduction) is solved the same way, block columns first
//! to last: `S_II X_IJ + X_IJ T_JJ = C_IJ − Σ_{K>I} S_IK X_KJ − Σ_{L<J} X_IL T_LJ`.
//!
//! # Cholesky factors (Hammarling)
//!
//! With `Q = B Bᵀ ⪰ 0` and a stable `A` the solution is positive semidefinite, `X = S Sᵀ`, and
//! Hammarling's method computes the triangular `S` directly, block by block from the bottom of the
//! Schur form: the last diagonal block of `S` from a 1×1 or 2×2 equation, the column above it from
//! a quasi-triangular Sylvester equation, and what remains is the same problem one block smaller
//! with an updated factor of `B`'s width ([`solve_continuous_lyapunov_factor`],
//! [`solve_stein_factor`], [`controllability_gramian_factor`], [`observability_gramian_factor`]).
//! `S Sᵀ` is semidefinite by construction, and its small singular values, which decide the Hankel
//! singular values at the bottom, are not lost to rounding as they are when `X` is formed first and
//! factored afterwards. It costs about `n³/3` flops after the Schur form, a third of Bartels–Stewart.
//!
//! # Gramians
//!
//! For a stable model `(A, B, C)` the controllability Gramian `P` and the observability Gramian
//! `Q` solve
//!
//! ```text
//! continuous:  A P + P Aᵀ + B Bᵀ = 0,        Aᵀ Q + Q A + Cᵀ C = 0
//! discrete:    A P Aᵀ − P + B Bᵀ = 0,        Aᵀ Q A − Q + Cᵀ C = 0
//! ```
//!
//! `xᵀ P⁻¹ x` is the least input energy that steers the state from 0 to `x`, and `xᵀ Q x` the output
//! energy released from the initial state `x`; balanced truncation ([`crate::reduce`]) drops the states
//! that are both hard to reach and hard to observe.

mod hammarling;

use crate::error::{Error, Result};
use crate::schur::{block_eigenvalues, blocks, real_schur, solve_complete_pivoting};
use crate::statespace::StateSpace;
use faer::{Mat, MatRef};

/// Solves the continuous Lyapunov equation `A X + X Aᵀ + Q = 0` (Bartels–Stewart).
///
/// `X` is returned exactly symmetric when `Q` is symmetric. Errors: sizes that do not fit
/// ([`Error::Dimension`]); `A` with two eigenvalues summing to (nearly) zero, for which the solution
/// is not unique ([`Error::Numerical`]).
pub fn solve_continuous_lyapunov(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square_pair(a, q, "Lyapunov")?;
    let schur = real_schur(a)?;
    let u = &schur.q;
    let c = -(u.transpose() * q * u);
    let y = solve_quasi_triangular_lyapunov(&schur.t, &c)?;
    Ok(finish(u * &y * u.transpose(), q))
}

/// Solves the Stein (discrete Lyapunov) equation `A X Aᵀ − X + Q = 0` (Bartels–Stewart).
///
/// Errors: sizes that do not fit ([`Error::Dimension`]); `A` with two eigenvalues whose product is
/// (nearly) one, for which the solution is not unique ([`Error::Numerical`]).
pub fn solve_stein(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>> {
    check_square_pair(a, q, "Stein")?;
    let schur = real_schur(a)?;
    let u = &schur.q;
    let c = -(u.transpose() * q * u);
    let y = solve_quasi_triangular_stein(&schur.t, &c)?;
    Ok(finish(u * &y * u.transpose(), q))
}

/// The controllability Gramian `P` of a stable model: `A P + P Aᵀ + B Bᵀ = 0` in continuous time,
/// `A P Aᵀ − P + B Bᵀ = 0` in discrete time. Errors with [`Error::Unstable`] for an unstable `A`.
pub fn controllability_gramian(sys: &StateSpace) -> Result<Mat<f64>> {
    require_stable(sys, "controllability Gramian")?;
    let bbt = sys.b() * sys.b().transpose();
    match sys.dt() {
        None => solve_continuous_lyapunov(sys.a().as_ref(), bbt.as_ref()),
        Some(_) => solve_stein(sys.a().as_ref(), bbt.as_ref()),
    }
}

/// The observability Gramian `Q` of a stable model: `Aᵀ Q + Q A + Cᵀ C = 0` in continuous time,
/// `Aᵀ Q A − Q + Cᵀ C = 0` in discrete time. Errors with [`Error::Unstable`] for an unstable `A`.
pub fn observability_gramian(sys: &StateSpace) -> Result<Mat<f64>> {
    require_stable(sys, "observability Gramian")?;
    let ctc = sys.c().transpose() * sys.c();
    let at = sys.a().transpose().to_owned();
    match sys.dt() {
        None => solve_continuous_lyapunov(at.as_ref(), ctc.as_ref()),
        Some(_) => solve_stein(at.as_ref(), ctc.as_ref()),
    }
}

/// Hammarling's method for `A X + X Aᵀ + B Bᵀ = 0` with a stable `A` (`Re λ < 0`): the upper-triangular
/// `S` with `X = S Sᵀ`, computed without forming `X` (see the module documentation).
///
/// Errors: sizes that do not fit ([`Error::Dimension`]), a non-finite entry ([`Error::NotFinite`]), an
/// unstable `A` ([`Error::Unstable`]).
pub fn solve_continuous_lyapunov_factor(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>> {
    solve_factor(a, b, false)
}

/// Hammarling's method for the Stein equation `A X Aᵀ − X + B Bᵀ = 0` with a stable `A` (`|λ| < 1`): the
/// upper-triangular `S` with `X = S Sᵀ`. Errors as [`solve_continuous_lyapunov_factor`].
pub fn solve_stein_factor(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>> {
    solve_factor(a, b, true)
}

/// The upper-triangular Cholesky factor `S` of the controllability Gramian, `P = S Sᵀ`, by
/// Hammarling's method. Errors with [`Error::Unstable`] for an unstable model.
pub fn controllability_gramian_factor(sys: &StateSpace) -> Result<Mat<f64>> {
    solve_factor(sys.a().as_ref(), sys.b().as_ref(), sys.dt().is_some())
}

/// The upper-triangular Cholesky factor `R` of the observability Gramian, `Q = R Rᵀ`, by
/// Hammarling's method on `Aᵀ` and `Cᵀ`. Errors with [`Error::Unstable`] for an unstable model.
pub fn observability_gramian_factor(sys: &StateSpace) -> Result<Mat<f64>> {
    let (at, ct) = (sys.a().transpose().to_owned(), sys.c().transpose().to_owned());
    solve_factor(at.as_ref(), ct.as_ref(), sys.dt().is_some())
}

fn solve_factor(a: MatRef<'_, f64>, b: MatRef<'_, f64>, discrete: bool) -> Result<Mat<f64>> {
    let n = a.nrows();
    let name = if discrete { "Stein" } else { "Lyapunov" };
    if a.ncols() != n || b.nrows() != n {
        return Err(Error::Dimension(format!(
            "the {name} factor needs A square and B with as many rows, got A {}×{} and B {}×{}",
            a.nrows(),
            a.ncols(),
            b.nrows(),
            b.ncols()
        )));
    }
    for j in 0..b.ncols() {
        for i in 0..n {
            if !b[(i, j)].is_finite() {
                return Err(Error::NotFinite("B", i, j));
            }
        }
    }
    let schur = real_schur(a)?;
    let u = hammarling::factor_quasi_triangular(&schur.t, &(schur.q.transpose() * b), discrete)?;
    // X = (Q U)(Q U)ᵀ; make the factor triangular again: with J the reversal, J (Q U)ᵀ J = Q₂ R gives
    // Q U = (J Rᵀ J)(J Q₂ᵀ J), and J Rᵀ J is upper triangular
    let m = &schur.q * &u;
    let flipped = Mat::from_fn(n, n, |i, j| m[(n - 1 - j, n - 1 - i)]);
    let qr = flipped.qr();
    let r = qr.thin_R();
    Ok(Mat::from_fn(n, n, |i, j| {
        // (J Rᵀ J)[i][j] = R[n−1−j][n−1−i], with the sign making the diagonal nonnegative
        let (ri, rj) = (n - 1 - j, n - 1 - i);
        let sign = if r[(ri, ri)] < 0.0 { -1.0 } else { 1.0 };
        if ri <= rj { sign * r[(ri, rj)] } else { 0.0 }
    }))
}

/// The Cholesky factors of both Gramians of a stable model in the coordinates of one real Schur
/// form `A = U T Uᵀ`, given `B̃ = Uᵀ B` and `C̃ = C U`: upper-triangular `S` with `P̃ = S Sᵀ` and
/// lower-triangular `R` with `Q̃ = R Rᵀ`.
///
/// The observability equation `Tᵀ Q̃ T − Q̃ + C̃ᵀ C̃ = 0` (resp. `Tᵀ Q̃ + Q̃ T + C̃ᵀ C̃ = 0`) has the lower
/// quasi-triangular `Tᵀ`; with the reversal permutation `J` (`J² = I`), `T' = J Tᵀ J` is upper
/// quasi-triangular again and `Q' = J Q̃ J` solves the same kind of equation with `T'` and the factor
/// `J C̃ᵀ`, so no second Schur form is needed: `Q' = U' U'ᵀ` gives `R = J U' J`. Stability is checked
/// on the diagonal blocks of `T` ([`Error::Unstable`]).
pub(crate) fn schur_gramian_factors(
    t: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    discrete: bool,
) -> Result<(Mat<f64>, Mat<f64>)> {
    let n = t.nrows();
    // The two factors are independent: on two threads when there are (the same bits either way).
    let mut factors = crate::parallel::map_indexed(2, |which| {
        if which == 0 {
            hammarling::factor_quasi_triangular(t, b, discrete)
        } else {
            let t_rev = Mat::from_fn(n, n, |i, j| t[(n - 1 - j, n - 1 - i)]);
            let ct_rev = Mat::from_fn(n, c.nrows(), |i, j| c[(j, n - 1 - i)]);
            let u_rev = hammarling::factor_quasi_triangular(&t_rev, &ct_rev, discrete)?;
            Ok(Mat::from_fn(n, n, |i, j| u_rev[(n - 1 - i, n - 1 - j)]))
        }
    });
    let r = factors.pop().expect("two factors");
    let s = factors.pop().expect("two factors");
    Ok((s?, r?))
}

pub(crate) fn require_stable(sys: &StateSpace, what: &str) -> Result<()> {
    if sys.is_stable()? {
        return Ok(());
    }
    let margin = sys.spectral_abscissa()?;
    let detail = match sys.dt() {
        None => format!("the largest real part of a pole is {margin:.6e} ≥ 0"),
        Some(_) => format!("the largest pole magnitude is {margin:.6} ≥ 1"),
    };
    Err(Error::Unstable(format!("the {what} exists only for a stable model; {detail}")))
}

fn check_square_pair(a: MatRef<'_, f64>, q: MatRef<'_, f64>, name: &str) -> Result<()> {
    let n = a.nrows();
    if a.ncols() != n || q.nrows() != n || q.ncols() != n {
        return Err(Error::Dimension(format!(
            "the {name} equation needs A and Q square of the same order, got A {}×{} and Q {}×{}",
            a.nrows(),
            a.ncols(),
            q.nrows(),
            q.ncols()
        )));
    }
    for j in 0..n {
        for i in 0..n {
            if !q[(i, j)].is_finite() {
                return Err(Error::NotFinite("Q", i, j));
            }
        }
    }
    Ok(())
}

/// Symmetrises `x` when `q` is symmetric (the rounding errors of the back-transformation are not).
fn finish(x: Mat<f64>, q: MatRef<'_, f64>) -> Mat<f64> {
    let n = q.nrows();
    let symmetric = (0..n).all(|j| (0..j).all(|i| q[(i, j)] == q[(j, i)]));
    if symmetric { Mat::from_fn(n, n, |i, j| 0.5 * (x[(i, j)] + x[(j, i)])) } else { x }
}

/// Solves a small linear system given as a dense matrix; errors when a pivot is negligible.
fn solve_small(mut k: Vec<Vec<f64>>, mut rhs: Vec<f64>, what: &str) -> Result<Vec<f64>> {
    let kmax = k.iter().flatten().fold(0.0f64, |acc, v| acc.max(v.abs()));
    let smin = (1e3 * f64::EPSILON * kmax).max(f64::MIN_POSITIVE * 1e3);
    if solve_complete_pivoting(&mut k, &mut rhs, smin) {
        return Err(singular(what));
    }
    Ok(rhs)
}

fn singular(what: &str) -> Error {
    Error::Numerical(format!(
        "the {what} equation is singular or nearly so: {}",
        match what {
            "Lyapunov" => "two eigenvalues of A sum to zero (λᵢ + λⱼ ≈ 0)",
            "Stein" => "two eigenvalues of A have product one (λᵢ λⱼ ≈ 1)",
            _ => "the two coefficient matrices share an eigenvalue (S and −T)",
        }
    ))
}

fn block(m: MatRef<'_, f64>, (r0, nr): (usize, usize), (c0, nc): (usize, usize)) -> Mat<f64> {
    Mat::from_fn(nr, nc, |i, j| m[(r0 + i, c0 + j)])
}

/// Kronecker matrix of `X ↦ P X Rᵀ` for small blocks (vec is column-major: `x[(i,j)] ↔ i + nr·j`),
/// added with weight `w` into `k`.
fn add_kron(k: &mut [Vec<f64>], p: &Mat<f64>, r: &Mat<f64>, w: f64) {
    let (n1, n2) = (p.nrows(), r.nrows());
    for j in 0..n2 {
        for i in 0..n1 {
            for l in 0..n2 {
                for m in 0..n1 {
                    // (P X Rᵀ)_{ij} = Σ_{m,l} P_im X_ml R_jl
                    k[i + n1 * j][m + n1 * l] += w * p[(i, m)] * r[(j, l)];
                }
            }
        }
    }
}

/// `T Y + Y Tᵀ = C` with `T` upper quasi-triangular.
pub(crate) fn solve_quasi_triangular_lyapunov(t: &Mat<f64>, c: &Mat<f64>) -> Result<Mat<f64>> {
    solve_quasi_triangular(t, c, Equation::Lyapunov)
}

/// `T Y Tᵀ − Y = C` with `T` upper quasi-triangular.
pub(crate) fn solve_quasi_triangular_stein(t: &Mat<f64>, c: &Mat<f64>) -> Result<Mat<f64>> {
    solve_quasi_triangular(t, c, Equation::Stein)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Equation {
    Lyapunov,
    Stein,
}

/// Bartels–Stewart back substitution for both equations, on column-major slices without
/// allocations in the loops. Block column `J` (last to first) starts from
/// `V_:J = Σ_{L>J} Y_:L T_JLᵀ` (axpys of known columns of `Y`) and a work column block `W = C_:J`;
/// each solved block `Y_IJ` is then pushed upwards into `W` (`W_0..I,J −= T_0..I,I Z_IJ`, with
/// `Z_IJ = Y_IJ` for Lyapunov and `Z_IJ = Y_IJ T_JJᵀ + V_IJ` for Stein), so that when block row `I` is
/// reached `W_IJ` already holds `C_IJ − Σ_{K>I} T_IK Z_KJ`.
fn solve_quasi_triangular(t: &Mat<f64>, c: &Mat<f64>, eq: Equation) -> Result<Mat<f64>> {
    let n = t.nrows();
    let bl = blocks(t.as_ref());
    let tv: Vec<f64> = (0..n * n).map(|p| t[(p % n, p / n)]).collect();
    let mut y = vec![0.0; n * n];
    let mut v = vec![0.0; 2 * n];
    let mut w = vec![0.0; 2 * n];
    let what = if eq == Equation::Stein { "Stein" } else { "Lyapunov" };
    // a symmetric C gives a symmetric Y: the blocks below the diagonal are the transposes of blocks
    // of block columns already solved
    let symmetric = (0..n).all(|j| (0..j).all(|i| c[(i, j)] == c[(j, i)]));
    let eig: Vec<Vec<faer::c64>> =
        bl.iter().map(|&(start, size)| block_eigenvalues(t, start, size)).collect();
    let mut index_of = vec![0usize; n];
    for (idx, &(start, _)) in bl.iter().enumerate() {
        index_of[start] = idx;
    }
    let block_index = |start: usize| index_of[start];
    for &(j0, nj) in bl.iter().rev() {
        let tjj = |a: usize, b: usize| tv[j0 + a + n * (j0 + b)];
        for jj in 0..nj {
            let vcol = &mut v[jj * n..(jj + 1) * n];
            vcol.fill(0.0);
            for l in j0 + nj..n {
                let coef = tv[j0 + jj + n * l];
                if coef != 0.0 {
                    for (vr, yr) in vcol.iter_mut().zip(&y[l * n..(l + 1) * n]) {
                        *vr += coef * yr;
                    }
                }
            }
            let wcol = &mut w[jj * n..(jj + 1) * n];
            for (r, wr) in wcol.iter_mut().enumerate() {
                *wr = c[(r, j0 + jj)];
            }
            if eq == Equation::Lyapunov {
                for (wr, vr) in wcol.iter_mut().zip(&v[jj * n..(jj + 1) * n]) {
                    *wr -= vr;
                }
            }
        }
        for &(i0, ni) in bl.iter().rev() {
            let tii = |a: usize, b: usize| tv[i0 + a + n * (i0 + b)];
            let m = ni * nj;
            let mut rhs = [0.0; 4];
            let mut k = [[0.0; 4]; 4];
            let mirrored = symmetric && i0 > j0;
            for jj in (0..nj).filter(|_| !mirrored) {
                for ii in 0..ni {
                    let p = ii + ni * jj;
                    rhs[p] = w[i0 + ii + n * jj];
                    if eq == Equation::Stein {
                        for kk in 0..ni {
                            rhs[p] -= tii(ii, kk) * v[i0 + kk + n * jj];
                        }
                    }
                    for ll in 0..nj {
                        for mm in 0..ni {
                            let q = mm + ni * ll;
                            let (dii, djj) = (f64::from(u8::from(ii == mm)), f64::from(u8::from(jj == ll)));
                            k[p][q] = match eq {
                                // (T_II X T_JJᵀ − X)_{ii,jj} = Σ T_II[ii,mm] X[mm,ll] T_JJ[jj,ll] − X[ii,jj]
                                Equation::Stein => tii(ii, mm) * tjj(jj, ll) - dii * djj,
                                Equation::Lyapunov => tii(ii, mm) * djj + dii * tjj(jj, ll),
                            };
                        }
                    }
                }
            }
            if mirrored {
                for jj in 0..nj {
                    for ii in 0..ni {
                        rhs[ii + ni * jj] = y[j0 + jj + n * (i0 + ii)];
                    }
                }
            } else {
                if block_pair_singular(&eig[block_index(i0)], &eig[block_index(j0)], eq) {
                    return Err(singular(what));
                }
                solve_tiny(&mut k, &mut rhs, m, what)?;
            }
            let mut z = [[0.0; 2]; 2];
            for jj in 0..nj {
                for ii in 0..ni {
                    y[i0 + ii + n * (j0 + jj)] = rhs[ii + ni * jj];
                }
            }
            for jj in 0..nj {
                for ii in 0..ni {
                    z[ii][jj] = match eq {
                        Equation::Lyapunov => rhs[ii + ni * jj],
                        Equation::Stein => {
                            (0..nj).map(|l| rhs[ii + ni * l] * tjj(jj, l)).sum::<f64>() + v[i0 + ii + n * jj]
                        }
                    };
                }
            }
            for jj in 0..nj {
                let wcol = &mut w[jj * n..jj * n + i0];
                for (ii, zrow) in z.iter().enumerate().take(ni) {
                    let coef = zrow[jj];
                    if coef != 0.0 {
                        let tcol = &tv[n * (i0 + ii)..n * (i0 + ii) + i0];
                        for (wr, tr) in wcol.iter_mut().zip(tcol) {
                            *wr -= coef * tr;
                        }
                    }
                }
            }
        }
    }
    Ok(Mat::from_fn(n, n, |i, j| y[i + n * j]))
}

/// Solves the `m × m` (m ≤ 4) system `K x = rhs` in place by Gaussian elimination with complete
/// pivoting; errors only when a pivot is exactly zero or the solution is not finite.
///
/// Whether the equation is singular is decided from the eigenvalues of the blocks by the caller
/// ([`block_pair_singular`]), not here: a pivot threshold relative to `max|K|` (`1e3·ε·max|K|`, as
/// before) refused well-posed equations whose 2×2 blocks are far from normal, e.g. the ZOH of a
/// lightly damped 3 kHz mode at 10 kHz, whose block has off-diagonal entries 5e-5 and −1.8e4 and so
/// a Kronecker matrix with entries from 1e-9 to 3e8.
fn solve_tiny(k: &mut [[f64; 4]; 4], rhs: &mut [f64; 4], m: usize, what: &str) -> Result<()> {
    solve_tiny_with_floor(k, rhs, m, what, 0.0)
}

/// [`solve_tiny`] that also refuses a pivot below `relative_floor·max|K|`: Hammarling's steps keep
/// the old test (`1e3·ε`), so that a step made from an ill-conditioned 2×2 factor fails loudly
/// instead of returning a wrong factor.
pub(super) fn solve_tiny_with_floor(
    k: &mut [[f64; 4]; 4],
    rhs: &mut [f64; 4],
    m: usize,
    what: &str,
    relative_floor: f64,
) -> Result<()> {
    let kmax = k.iter().take(m).flat_map(|row| row[..m].iter()).fold(0.0f64, |acc, v| acc.max(v.abs()));
    let smin = (relative_floor * kmax).max(f64::MIN_POSITIVE);
    if m == 2 {
        // the same elimination written out: pivot on the largest entry, then the other one
        let (pi, pj) = [(0, 0), (0, 1), (1, 0), (1, 1)]
            .into_iter()
            .fold((0, 0), |best, (i, j)| if k[i][j].abs() > k[best.0][best.1].abs() { (i, j) } else { best });
        let (oi, oj) = (1 - pi, 1 - pj);
        let piv = k[pi][pj];
        if piv.abs() < smin {
            return Err(singular(what));
        }
        let l = k[oi][pj] / piv;
        let s22 = k[oi][oj] - l * k[pi][oj];
        if s22.abs() < smin {
            return Err(singular(what));
        }
        let x_oj = (rhs[oi] - l * rhs[pi]) / s22;
        let x_pj = (rhs[pi] - k[pi][oj] * x_oj) / piv;
        rhs[pj] = x_pj;
        rhs[oj] = x_oj;
        return if x_pj.is_finite() && x_oj.is_finite() { Ok(()) } else { Err(singular(what)) };
    }
    let mut col_perm = [0usize, 1, 2, 3];
    for step in 0..m {
        let (mut pi, mut pj, mut best) = (step, step, -1.0);
        for (i, row) in k.iter().enumerate().take(m).skip(step) {
            for (j, val) in row.iter().enumerate().take(m).skip(step) {
                if val.abs() > best {
                    best = val.abs();
                    pi = i;
                    pj = j;
                }
            }
        }
        k.swap(step, pi);
        rhs.swap(step, pi);
        if pj != step {
            for row in k.iter_mut() {
                row.swap(step, pj);
            }
            col_perm.swap(step, pj);
        }
        let piv = k[step][step];
        if piv.abs() < smin {
            return Err(singular(what));
        }
        for i in step + 1..m {
            let f = k[i][step] / piv;
            if f != 0.0 {
                let pivot_row = k[step];
                for (x, p) in k[i][step..m].iter_mut().zip(&pivot_row[step..m]) {
                    *x -= f * p;
                }
                rhs[i] -= f * rhs[step];
            }
        }
    }
    let mut x = [0.0; 4];
    for i in (0..m).rev() {
        let s: f64 = (i + 1..m).map(|j| k[i][j] * x[j]).sum();
        x[i] = (rhs[i] - s) / k[i][i];
    }
    for (pos, &orig) in col_perm.iter().enumerate().take(m) {
        rhs[orig] = x[pos];
    }
    if rhs[..m].iter().all(|v| v.is_finite()) { Ok(()) } else { Err(singular(what)) }
}

/// Whether the Stein (`λ μ = 1`) or Lyapunov (`λ + μ = 0`) operator of two diagonal blocks with
/// eigenvalues `li`, `lj` is singular to working precision: `|λμ − 1| ≤ 1e3·ε·(1 + |λ||μ|)`, resp.
/// `|λ + μ| ≤ 1e3·ε·(|λ| + |μ|)` — the eigenvalues of the small Kronecker operator are exactly these.
fn block_pair_singular(li: &[faer::c64], lj: &[faer::c64], eq: Equation) -> bool {
    let tol = 1e3 * f64::EPSILON;
    li.iter().any(|&a| {
        lj.iter().any(|&b| match eq {
            Equation::Stein => (a * b - 1.0).norm() <= tol * (1.0 + a.norm() * b.norm()),
            Equation::Lyapunov => (a + b).norm() <= tol * (a.norm() + b.norm()),
        })
    })
}

/// Solves `S X + X T = C` with `S` (m×m) and `T` (n×n) both upper quasi-triangular (e.g. Schur
/// forms). Errors with [`Error::Numerical`] when `S` and `−T` share an eigenvalue.
pub fn solve_quasi_triangular_sylvester(
    s: MatRef<'_, f64>,
    t: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
) -> Result<Mat<f64>> {
    let (m, n) = (s.nrows(), t.nrows());
    let bs = blocks(s);
    let bt = blocks(t);
    let mut x = Mat::<f64>::zeros(m, n);
    for &bj in &bt {
        let (j0, nj) = bj;
        let tjj = block(t, bj, bj);
        for &bi in bs.iter().rev() {
            let (i0, ni) = bi;
            let sii = block(s, bi, bi);
            let mut rhs = block(c, bi, bj);
            for jj in 0..nj {
                for ii in 0..ni {
                    let mut acc = 0.0;
                    for k in i0 + ni..m {
                        acc += s[(i0 + ii, k)] * x[(k, j0 + jj)];
                    }
                    for l in 0..j0 {
                        acc += x[(i0 + ii, l)] * t[(l, j0 + jj)];
                    }
                    rhs[(ii, jj)] -= acc;
                }
            }
            let size = ni * nj;
            let mut k = vec![vec![0.0; size]; size];
            add_kron(&mut k, &sii, &Mat::<f64>::identity(nj, nj), 1.0);
            // X T_JJ = I X (T_JJᵀ)ᵀ
            add_kron(&mut k, &Mat::<f64>::identity(ni, ni), &tjj.transpose().to_owned(), 1.0);
            let sol = solve_small(k, (0..size).map(|p| rhs[(p % ni, p / ni)]).collect(), "Sylvester")?;
            for p in 0..size {
                x[(i0 + p % ni, j0 + p / ni)] = sol[p];
            }
        }
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schur::tests::random_matrix;
    use crate::statespace::mat;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn shifted(a: &Mat<f64>, shift: f64) -> Mat<f64> {
        let n = a.nrows();
        Mat::from_fn(n, n, |i, j| a[(i, j)] + if i == j { shift } else { 0.0 })
    }

    fn spd(rng: &mut StdRng, n: usize, k: usize) -> Mat<f64> {
        let b = random_matrix(rng, n, k);
        &b * b.transpose()
    }

    fn assert_spd(x: &Mat<f64>) {
        let n = x.nrows();
        for j in 0..n {
            for i in 0..n {
                assert_eq!(x[(i, j)], x[(j, i)], "not symmetric");
            }
        }
        let eig = x.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        assert!(eig[0] > 0.0, "smallest eigenvalue {} ≤ 0", eig[0]);
    }

    #[test]
    fn scalar_closed_forms() {
        // a x + x a + q = 0  ⇒  x = −q / (2a);   a x a − x + q = 0  ⇒  x = q / (1 − a²)
        let x = solve_continuous_lyapunov(mat(&[&[-0.5]]).as_ref(), mat(&[&[3.0]]).as_ref()).unwrap();
        assert!((x[(0, 0)] - 3.0).abs() < 1e-15);
        let x = solve_stein(mat(&[&[0.9]]).as_ref(), mat(&[&[0.19]]).as_ref()).unwrap();
        assert!((x[(0, 0)] - 1.0).abs() < 1e-14);
    }

    #[test]
    fn continuous_residuals_on_random_stable_matrices() {
        let mut rng = StdRng::seed_from_u64(21);
        for n in [1, 2, 3, 6, 11, 24, 40] {
            let a0 = random_matrix(&mut rng, n, n);
            // shift the spectrum into the left half plane
            let abscissa = a0.eigenvalues().unwrap().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            let a = shifted(&a0, -abscissa - 0.1);
            let q = spd(&mut rng, n, n);
            let x = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap();
            let res = (&a * &x + &x * a.transpose() + &q).norm_max();
            let scale = a.norm_max() * x.norm_max() + q.norm_max();
            assert!(res < 1e-12 * scale * n as f64, "residual {res:e} (n = {n})");
            assert_spd(&x);
        }
    }

    #[test]
    fn stein_residuals_near_the_unit_circle() {
        let mut rng = StdRng::seed_from_u64(22);
        for (n, radius) in [(1, 0.5), (2, 0.9), (5, 0.99), (12, 0.999), (30, 0.9999), (48, 0.9995)] {
            let a0 = random_matrix(&mut rng, n, n);
            let rho = a0.eigenvalues().unwrap().iter().map(|z| z.norm()).fold(0.0, f64::max);
            let a = Mat::from_fn(n, n, |i, j| a0[(i, j)] * radius / rho);
            let q = spd(&mut rng, n, 1.max(n / 3));
            let x = solve_stein(a.as_ref(), q.as_ref()).unwrap();
            let res = (&a * &x * a.transpose() - &x + &q).norm_max();
            let scale = x.norm_max() * a.norm_max().powi(2) + q.norm_max();
            assert!(res < 1e-12 * scale * n as f64, "residual {res:e} (n = {n}, ρ = {radius})");
        }
    }

    /// Bartels–Stewart on the 600-state seeded random model (`hankel random-model --states 600
    /// --seed 1`), whose Gramians span hundreds of decades: the residual relative to the data.
    #[test]
    fn stein_residual_at_600_states() {
        let sys = crate::random::RandomStable::new(600, 1, 1).seed(1).build().unwrap().system;
        let a = sys.a();
        let q = sys.b() * sys.b().transpose();
        let x = solve_stein(a.as_ref(), q.as_ref()).unwrap();
        let res = (a * &x * a.transpose() - &x + &q).norm_max();
        let scale = a.norm_max().powi(2) * x.norm_max() * 600.0 + q.norm_max();
        assert!(res < 1e-14 * scale, "‖A X Aᵀ − X + Q‖ = {res:e}, scale {scale:e}");
        assert_spd_diagonal(&x);
    }

    /// A positive semidefinite `X` has a nonnegative diagonal (its small eigenvalues are below
    /// rounding here, so the full test of `assert_spd` does not apply).
    fn assert_spd_diagonal(x: &Mat<f64>) {
        for i in 0..x.nrows() {
            assert!(x[(i, i)] > 0.0, "X[{i}][{i}] = {} ≤ 0", x[(i, i)]);
        }
    }

    #[test]
    fn non_symmetric_right_hand_side() {
        let mut rng = StdRng::seed_from_u64(23);
        let a = shifted(&random_matrix(&mut rng, 7, 7), -3.0);
        let q = random_matrix(&mut rng, 7, 7);
        let x = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).unwrap();
        assert!((&a * &x + &x * a.transpose() + &q).norm_max() < 1e-12);
        let a = Mat::from_fn(7, 7, |i, j| a[(i, j)] * 0.1);
        let x = solve_stein(a.as_ref(), q.as_ref()).unwrap();
        assert!((&a * &x * a.transpose() - &x + &q).norm_max() < 1e-12);
    }

    #[test]
    fn sylvester_on_quasi_triangular_factors() {
        let mut rng = StdRng::seed_from_u64(24);
        let s = real_schur(shifted(&random_matrix(&mut rng, 6, 6), -2.0).as_ref()).unwrap().t;
        let t = real_schur(shifted(&random_matrix(&mut rng, 5, 5), 2.0).as_ref()).unwrap().t;
        let c = random_matrix(&mut rng, 6, 5);
        let x = solve_quasi_triangular_sylvester(s.as_ref(), t.as_ref(), c.as_ref()).unwrap();
        assert!((&s * &x + &x * &t - &c).norm_max() < 1e-12);
    }

    #[test]
    fn singular_equations_are_reported() {
        // eigenvalues ±1 sum to zero
        let a = mat(&[&[1.0, 0.0], &[0.0, -1.0]]);
        let err = solve_continuous_lyapunov(a.as_ref(), Mat::identity(2, 2).as_ref()).unwrap_err();
        assert!(matches!(err, Error::Numerical(_)), "{err}");
        let err = solve_stein(mat(&[&[1.0]]).as_ref(), mat(&[&[1.0]]).as_ref()).unwrap_err();
        assert!(err.to_string().contains("product one"), "{err}");
        assert!(matches!(solve_stein(a.as_ref(), Mat::zeros(3, 3).as_ref()), Err(Error::Dimension(_))));
    }

    #[test]
    fn gramians_of_a_second_order_system() {
        // ẋ = [0 1; −k −c] x + [0; 1] u, y = x₁: P = diag(1/(2kc), 1/(2c)) (closed form)
        let (k, c) = (4.0, 0.5);
        let sys = StateSpace::continuous(
            mat(&[&[0.0, 1.0], &[-k, -c]]),
            mat(&[&[0.0], &[1.0]]),
            mat(&[&[1.0, 0.0]]),
            mat(&[&[0.0]]),
        )
        .unwrap();
        let p = controllability_gramian(&sys).unwrap();
        assert!((p[(0, 0)] - 1.0 / (2.0 * k * c)).abs() < 1e-14);
        assert!((p[(1, 1)] - 1.0 / (2.0 * c)).abs() < 1e-14);
        assert!(p[(0, 1)].abs() < 1e-14);
        let q = observability_gramian(&sys).unwrap();
        let at = sys.a().transpose().to_owned();
        assert!((&at * &q + &q * sys.a() + sys.c().transpose() * sys.c()).norm_max() < 1e-13);
        assert_spd(&q);

        let unstable =
            StateSpace::discrete(mat(&[&[1.01]]), mat(&[&[1.0]]), mat(&[&[1.0]]), mat(&[&[0.0]]), 0.1)
                .unwrap();
        let err = controllability_gramian(&unstable).unwrap_err();
        assert!(matches!(err, Error::Unstable(_)), "{err}");
    }

    #[test]
    fn discrete_gramian_is_the_sum_of_the_series() {
        let mut rng = StdRng::seed_from_u64(25);
        let a0 = random_matrix(&mut rng, 5, 5);
        let rho = a0.eigenvalues().unwrap().iter().map(|z| z.norm()).fold(0.0, f64::max);
        let a = Mat::from_fn(5, 5, |i, j| a0[(i, j)] * 0.6 / rho);
        let b = random_matrix(&mut rng, 5, 2);
        let c = random_matrix(&mut rng, 1, 5);
        let sys = StateSpace::discrete(a.clone(), b.clone(), c, Mat::zeros(1, 2), 0.01).unwrap();
        let p = controllability_gramian(&sys).unwrap();
        // Σ Aᵏ B Bᵀ (Aᵀ)ᵏ, 200 terms (0.6²⁰⁰ is far below rounding)
        let mut series = Mat::<f64>::zeros(5, 5);
        let mut ak_b = b;
        for _ in 0..200 {
            series += &ak_b * ak_b.transpose();
            ak_b = &a * &ak_b;
        }
        assert!((&p - &series).norm_max() < 1e-12 * series.norm_max());
        assert_spd(&p);
    }

    #[test]
    fn the_two_gramian_factors_are_the_same_on_one_thread_and_on_two() {
        let mut rng = StdRng::seed_from_u64(11);
        let n = 40;
        let t = crate::schur::real_schur(
            (faer::Scale(0.4 / (n as f64).sqrt()) * random_matrix(&mut rng, n, n)).as_ref(),
        )
        .unwrap()
        .t;
        let (b, c) = (random_matrix(&mut rng, n, 2), random_matrix(&mut rng, 3, n));
        let at = |threads| {
            crate::parallel::with_threads(threads, || schur_gramian_factors(&t, &b, &c, true).unwrap())
        };
        assert_eq!(at(1), at(2));
    }
}
