//! The real Schur decomposition `A = Q T Qᵀ` and the reordering of its diagonal blocks.
//!
//! # What it is
//!
//! Every real square matrix `A` can be written as `A = Q T Qᵀ` with `Q` orthogonal (`QᵀQ = I`) and
//! `T` *quasi-upper-triangular*: upper triangular except for 2×2 blocks on the diagonal, one for each
//! complex-conjugate pair of eigenvalues. The eigenvalues of `A` are those of the diagonal blocks.
//! We return the blocks *standardised* (as LAPACK's `dlanv2`): a 2×2 block is
//!
//! ```text
//! [ a  b ]    with  b·c < 0,   eigenvalues  a ± j·√|b·c| ,
//! [ c  a ]
//! ```
//!
//! so a 1×1 block is a real eigenvalue and a 2×2 block is exactly one complex pair. Unlike an
//! eigenvector basis, the Schur basis is orthogonal and so always well conditioned, which is why the
//! Lyapunov, Sylvester and Riccati solvers and the stable/unstable split all start from it.
//!
//! # How it is computed
//!
//! 1. **Hessenberg reduction.** Householder reflections `Pₖ = I − τ v vᵀ`, each zeroing column `k`
//!    below the subdiagonal, give `H = Q₀ᵀ A Q₀` with `H[i][j] = 0` for `i > j + 1`. A QR step keeps
//!    this shape, and costs O(n²) on it instead of O(n³).
//! 2. **Francis implicit double-shift QR.** With the shifts `σ, σ̄` the eigenvalues of the trailing
//!    2×2 block of the active window, the step `H ← Zᵀ H Z` is the QR step on
//!    `(H − σI)(H − σ̄I)`, which is real even for complex `σ`. By the implicit-Q theorem it suffices
//!    to compute the first column of `(H − σI)(H − σ̄I)` (three nonzeros), reflect it onto `e₁`, and
//!    "chase the bulge" that this creates down the subdiagonal with 3×3 reflections. The
//!    subdiagonal entries at the bottom converge to zero (quadratically), which *deflates* the
//!    problem: a 1×1 or 2×2 block at the bottom splits off and the window shrinks. A subdiagonal
//!    entry counts as zero when it is below the unit roundoff times its neighbours (the
//!    Ahues–Tisseur criterion used by LAPACK's `dlahqr`).
//! 3. **Exceptional shifts.** A QR iteration can cycle without converging (e.g. for a permutation
//!    matrix). After every 10 iterations without deflation an *ad hoc* shift built from the size of
//!    the last subdiagonal entries breaks the cycle; after `30·max(n, 10)` iterations in total we
//!    give up with [`Error::Numerical`] instead of looping for ever.
//! 4. **Standardisation.** Each 2×2 block that remains is rotated (Givens) to the standard form
//!    above; if its eigenvalues are real, the rotation makes it upper triangular instead.
//!
//! # Reordering
//!
//! The stable/unstable split of model reduction needs the stable eigenvalues in the leading block,
//! `T = [T₁₁ T₁₂; 0 T₂₂]`, because then the columns of `Q` belonging to `T₁₁` span the stable
//! invariant subspace. Two adjacent blocks `[A₁₁ A₁₂; 0 A₂₂]` are swapped (LAPACK `dlaexc`, the
//! direct swap of Bai and Demmel) by solving the small Sylvester equation `A₁₁ X − X A₂₂ = A₁₂`:
//! then `[A₁₁ A₁₂; 0 A₂₂]·[−X; I] = [−X; I]·A₂₂`, so the columns of `[−X; I]` span the invariant
//! subspace of `A₂₂`'s eigenvalues; an orthogonal `U` whose leading columns span the same space
//! (from a QR factorisation of `[−X; I]`) gives `Uᵀ [A₁₁ A₁₂; 0 A₂₂] U = [Ã₂₂ ∗; 0 Ã₁₁]`. The swap is
//! refused (error) when the new lower-left block is not negligible, which happens only when the two
//! blocks have (almost) the same eigenvalues. Two real eigenvalues are swapped by one Givens rotation.
//! Bubble-sorting the stable blocks upwards with such swaps gives [`reorder_stable_first`].

mod multishift;

use crate::error::{Error, Result};
use faer::{Mat, MatRef, c64};

/// A real Schur decomposition `A = Q T Qᵀ`.
#[derive(Clone, Debug, PartialEq)]
pub struct RealSchur {
    /// The orthogonal Schur vectors, `QᵀQ = I`.
    pub q: Mat<f64>,
    /// The quasi-upper-triangular Schur form with standardised 2×2 blocks.
    pub t: Mat<f64>,
}

impl RealSchur {
    /// The eigenvalues in the order of the diagonal of `T` (a complex pair: `+` then `−`).
    pub fn eigenvalues(&self) -> Vec<c64> {
        quasi_triangular_eigenvalues(&self.t)
    }

    /// The diagonal blocks as `(first index, size)` with size 1 or 2.
    pub fn blocks(&self) -> Vec<(usize, usize)> {
        blocks(self.t.as_ref())
    }
}

/// The real Schur decomposition `A = Q T Qᵀ` of a square matrix (see the module documentation).
///
/// Errors: `A` not square ([`Error::Dimension`]), a non-finite entry ([`Error::NotFinite`]), or the
/// QR iteration not converging within `30·max(n,10)` iterations ([`Error::Numerical`]).
pub fn real_schur(a: MatRef<'_, f64>) -> Result<RealSchur> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(Error::Dimension(format!(
            "the Schur form needs a square matrix, got {}×{}",
            n,
            a.ncols()
        )));
    }
    for j in 0..n {
        for i in 0..n {
            if !a[(i, j)].is_finite() {
                return Err(Error::NotFinite("A", i, j));
            }
        }
    }
    let mut tr = Transforms::identity(n);
    let mut h = hessenberg(a, &mut tr);
    francis_qr(&mut h, &mut tr)?;
    let Transforms::Vectors(q) = tr else { unreachable!("the transforms stay Schur vectors") };
    Ok(RealSchur { q: Mat::from_fn(n, n, |i, j| q[i + n * j]), t: h })
}

/// The Schur form `T` of `A = Q T Qᵀ` together with `Qᵀ X` for a given `X` (n×m), without forming
/// `Q`: each reflection and rotation is applied to the rows of `X` instead of the columns of `Q`.
/// That is all balanced truncation needs (`Qᵀ B` and `(C Q)ᵀ = Qᵀ Cᵀ`), at a fraction of the cost.
/// `A` is assumed square and finite (checked by the caller, as in [`real_schur`]).
pub(crate) fn real_schur_applied(a: &Mat<f64>, x: &Mat<f64>) -> Result<(Mat<f64>, Mat<f64>)> {
    let n = a.nrows();
    let m = x.ncols();
    let mut tr = Transforms::Applied((0..n * m).map(|p| x[(p % n, p / n)]).collect());
    let mut h = hessenberg(a.as_ref(), &mut tr);
    francis_qr(&mut h, &mut tr)?;
    let Transforms::Applied(xt) = tr else { unreachable!("the transforms stay applied to X") };
    Ok((h, Mat::from_fn(n, m, |i, j| xt[i + n * j])))
}

/// The eigenvalues of an upper Hessenberg matrix (column-major `h`, order `n`; entries below the
/// subdiagonal are ignored) by the QR iteration of [`real_schur`] without its transformations:
/// for a model whose Hessenberg form is already at hand ([`StateSpace::eigenvalues`] at large
/// orders), which saves the reduction a general eigenvalue routine would repeat.
///
/// [`StateSpace::eigenvalues`]: crate::StateSpace::eigenvalues
pub(crate) fn hessenberg_eigenvalues(h: Mat<f64>) -> Result<Vec<c64>> {
    let mut h = h;
    francis_qr(&mut h, &mut Transforms::Applied(Vec::new()))?;
    Ok(quasi_triangular_eigenvalues(&h))
}

/// Where the orthogonal transformations of the Schur decomposition go: the columns of the Schur
/// vectors `Q` (`Vectors`, n×n), or the rows of `Qᵀ X` for a given `X` (`Applied`, n×m), both
/// column-major with `n` rows.
enum Transforms {
    Vectors(Vec<f64>),
    Applied(Vec<f64>),
}

impl Transforms {
    fn identity(n: usize) -> Self {
        let mut q = vec![0.0; n * n];
        for i in 0..n {
            q[i + n * i] = 1.0;
        }
        Transforms::Vectors(q)
    }

    /// Applies the reflector `I − τ v vᵀ` acting on indices `start..start + v.len()`.
    fn reflect(&mut self, n: usize, start: usize, v: &[f64], tau: f64, w: &mut [f64]) {
        match self {
            Transforms::Vectors(q) => {
                // Q ← Q P: w = Q[:, range] v, Q[:, range] −= τ w vᵀ
                w.fill(0.0);
                for (col, &vr) in q[n * start..].chunks_exact(n).zip(v) {
                    for (x, y) in w.iter_mut().zip(col) {
                        *x += vr * y;
                    }
                }
                for (col, &vr) in q[n * start..].chunks_exact_mut(n).zip(v) {
                    let f = tau * vr;
                    for (x, y) in col.iter_mut().zip(w.iter()) {
                        *x -= f * y;
                    }
                }
            }
            Transforms::Applied(x) => {
                for col in x.chunks_exact_mut(n) {
                    let part = &mut col[start..start + v.len()];
                    let s = tau * part.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
                    for (a, b) in part.iter_mut().zip(v) {
                        *a -= s * b;
                    }
                }
            }
        }
    }

    /// The bulge-chasing reflector at `k` with `v = [1, v2, v3]` (`[1, v2]` when `three` is false)
    /// and `t1 = τ, t2 = τ v2, t3 = τ v3`.
    #[allow(clippy::too_many_arguments)]
    fn reflect_small(
        &mut self,
        n: usize,
        k: usize,
        three: bool,
        v2: f64,
        v3: f64,
        t1: f64,
        t2: f64,
        t3: f64,
    ) {
        match self {
            Transforms::Vectors(q) => {
                if three {
                    let (c0, rest) = q[n * k..n * (k + 3)].split_at_mut(n);
                    let (c1, c2) = rest.split_at_mut(n);
                    for ((x, y), z) in c0.iter_mut().zip(c1.iter_mut()).zip(c2.iter_mut()) {
                        let sum = *x + v2 * *y + v3 * *z;
                        *x -= sum * t1;
                        *y -= sum * t2;
                        *z -= sum * t3;
                    }
                } else {
                    let (c0, c1) = q[n * k..n * (k + 2)].split_at_mut(n);
                    for (x, y) in c0.iter_mut().zip(c1.iter_mut()) {
                        let sum = *x + v2 * *y;
                        *x -= sum * t1;
                        *y -= sum * t2;
                    }
                }
            }
            Transforms::Applied(x) => {
                for col in x.chunks_exact_mut(n) {
                    if three {
                        let sum = col[k] + v2 * col[k + 1] + v3 * col[k + 2];
                        col[k] -= sum * t1;
                        col[k + 1] -= sum * t2;
                        col[k + 2] -= sum * t3;
                    } else {
                        let sum = col[k] + v2 * col[k + 1];
                        col[k] -= sum * t1;
                        col[k + 1] -= sum * t2;
                    }
                }
            }
        }
    }

    /// The plane rotation `[c s; −s c]` of indices `i, i + 1` (columns of `Q`, rows of `Qᵀ X`).
    fn rotate(&mut self, n: usize, i: usize, cs: f64, sn: f64) {
        let turn = |x: &mut f64, y: &mut f64| {
            let (a, b) = (*x, *y);
            *x = cs * a + sn * b;
            *y = cs * b - sn * a;
        };
        match self {
            Transforms::Vectors(q) => {
                let (c0, c1) = q[n * i..n * (i + 2)].split_at_mut(n);
                for (x, y) in c0.iter_mut().zip(c1.iter_mut()) {
                    turn(x, y);
                }
            }
            Transforms::Applied(x) => {
                for col in x.chunks_exact_mut(n) {
                    let (a, b) = col[i..i + 2].split_at_mut(1);
                    turn(&mut a[0], &mut b[0]);
                }
            }
        }
    }
}

/// Reorders a real Schur form so that the eigenvalues for which `is_stable` holds come first.
///
/// Returns the reordered decomposition (still `A = Q T Qᵀ`) and the number `k` of leading
/// eigenvalues that satisfy `is_stable`: `T[..k, ..k]` holds exactly those. A complex pair is tested
/// through its eigenvalue with positive imaginary part.
///
/// Errors: [`Error::Numerical`] when two blocks with (nearly) equal eigenvalues would have to be
/// swapped and the swap is ill conditioned.
pub fn reorder_stable_first(schur: RealSchur, is_stable: impl Fn(c64) -> bool) -> Result<(RealSchur, usize)> {
    let RealSchur { mut q, mut t } = schur;
    let n = t.nrows();
    let stable_block =
        |t: &Mat<f64>, start: usize, size: usize| is_stable(block_eigenvalues(t, start, size)[0]);
    // Each pass moves the first stable block below the settled prefix up by one position; the block
    // structure is recomputed after every swap because a swapped 2×2 block may come out split.
    let max_swaps = n * n + 10;
    let mut swaps = 0;
    loop {
        let bl = blocks(t.as_ref());
        let mut k = 0;
        let mut idx = 0;
        while idx < bl.len() && stable_block(&t, bl[idx].0, bl[idx].1) {
            k += bl[idx].1;
            idx += 1;
        }
        let next = (idx + 1..bl.len()).find(|&j| stable_block(&t, bl[j].0, bl[j].1));
        let Some(j) = next else {
            return Ok((RealSchur { q, t }, k));
        };
        let (prev_start, prev_size) = bl[j - 1];
        swap_adjacent_blocks(&mut t, &mut q, prev_start, prev_size, bl[j].1)?;
        swaps += 1;
        if swaps > max_swaps {
            return Err(Error::Numerical("reordering the Schur form did not terminate".into()));
        }
    }
}

/// The eigenvalues of a quasi-triangular matrix in the order of its diagonal (a complex pair: `+`
/// then `−`).
pub(crate) fn quasi_triangular_eigenvalues(t: &Mat<f64>) -> Vec<c64> {
    let mut out = Vec::with_capacity(t.nrows());
    for (start, size) in blocks(t.as_ref()) {
        out.extend(block_eigenvalues(t, start, size));
    }
    out
}

/// The diagonal blocks of a quasi-triangular matrix as `(start, size)`.
pub(crate) fn blocks(t: MatRef<'_, f64>) -> Vec<(usize, usize)> {
    let n = t.nrows();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            out.push((i, 2));
            i += 2;
        } else {
            out.push((i, 1));
            i += 1;
        }
    }
    out
}

/// The eigenvalues of one diagonal block (positive imaginary part first).
pub(crate) fn block_eigenvalues(t: &Mat<f64>, start: usize, size: usize) -> Vec<c64> {
    if size == 1 {
        return vec![c64::new(t[(start, start)], 0.0)];
    }
    let (a, b, c, d) =
        (t[(start, start)], t[(start, start + 1)], t[(start + 1, start)], t[(start + 1, start + 1)]);
    let tr = 0.5 * (a + d);
    let disc = 0.25 * (a - d) * (a - d) + b * c;
    if disc >= 0.0 {
        let s = disc.sqrt();
        vec![c64::new(tr + s, 0.0), c64::new(tr - s, 0.0)]
    } else {
        let s = (-disc).sqrt();
        vec![c64::new(tr, s), c64::new(tr, -s)]
    }
}

/// Householder vector of `[alpha; x]` (LAPACK `dlarfg`): returns `(beta, tau)` and overwrites `x`
/// with `v[1..]` (with `v[0] = 1`) so that `(I − τ v vᵀ)[alpha; x] = [beta; 0]`.
///
/// `‖x‖` comes from the sum of squares where that can neither overflow nor underflow; otherwise
/// `[alpha; x]` is first scaled by a power of two (exact) into the safe range, as `dlarfg` and
/// `dnrm2` do. Without this, entries below about 1e-154, whose squares underflow, were taken for
/// zeros and dropped, and a vector below 1e-162 gave no reflection at all.
pub(crate) fn householder(alpha: f64, x: &mut [f64]) -> (f64, f64) {
    let sum_sq = x.iter().map(|v| v * v).sum::<f64>();
    if sum_sq > SAFE_SUM_SQ.0 && sum_sq < SAFE_SUM_SQ.1 && alpha.abs() < 1e150 {
        return householder_in_range(alpha, sum_sq.sqrt(), x);
    }
    let big = x.iter().fold(alpha.abs(), |m, v| m.max(v.abs()));
    let xmax = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if xmax == 0.0 || !big.is_finite() {
        // nothing to annihilate (or NaN / ∞, which the callers have excluded)
        return (alpha, 0.0);
    }
    // 2^(−e) with big·2^(−e) in [1, 2), at most 2^1000 so that it is finite
    let exponent = big.log2().floor().clamp(-1000.0, 1000.0);
    let scale = (-exponent).exp2();
    for v in x.iter_mut() {
        *v *= scale;
    }
    let sum_sq = x.iter().map(|v| v * v).sum::<f64>();
    let (beta, tau) = householder_in_range(alpha * scale, sum_sq.sqrt(), x);
    (beta / scale, tau)
}

/// The sums of squares `‖x‖²` that [`householder`] takes as they are: above the range the squares
/// may overflow, below it the small entries' squares underflow.
const SAFE_SUM_SQ: (f64, f64) = (1e-290, 1e290);

/// [`householder`] once `‖x‖ > 0` is known accurately.
fn householder_in_range(alpha: f64, xnorm: f64, x: &mut [f64]) -> (f64, f64) {
    // √(α² + ‖x‖²) without libm's slow `hypot` where the squares can neither overflow nor underflow
    let big = alpha.abs().max(xnorm);
    let norm =
        if big < 1e150 && big > 1e-150 { (alpha * alpha + xnorm * xnorm).sqrt() } else { alpha.hypot(xnorm) };
    let beta = -alpha.signum() * norm;
    let tau = (beta - alpha) / beta;
    let scale = 1.0 / (alpha - beta);
    for v in x.iter_mut() {
        *v *= scale;
    }
    (beta, tau)
}

/// From this order on the Hessenberg reduction is faer's blocked one ([`hessenberg_blocked`]).
pub(crate) const BLOCKED_HESSENBERG_MIN: usize = 128;

/// Householder reduction to upper Hessenberg form: returns `(H, Q)` with `A = Q H Qᵀ`.
///
/// Below [`BLOCKED_HESSENBERG_MIN`] it works on column-major copies; every update is an axpy or a
/// dot product over contiguous column slices (`P H` column by column, `H P` and `Q P` as
/// `w = Σ_r v_r h_{:,k+1+r}` followed by rank-one column updates). Each reflection reads the whole
/// trailing matrix twice, so at a few thousand states (72 MB at n = 3000) the reduction is bound by
/// memory traffic; from that order on the reflections are accumulated in blocks and applied as
/// matrix products (faer's `hessenberg_in_place`, the compact WY form of LAPACK's `dgehrd`).
fn hessenberg(a: MatRef<'_, f64>, tr: &mut Transforms) -> Mat<f64> {
    let n = a.nrows();
    if n < 3 {
        return a.to_owned();
    }
    if n >= BLOCKED_HESSENBERG_MIN {
        return match tr {
            Transforms::Vectors(q) => {
                let (h, q0) = hessenberg_blocked(a, None);
                for j in 0..n {
                    for i in 0..n {
                        q[i + n * j] = q0[(i, j)];
                    }
                }
                h
            }
            Transforms::Applied(x) => {
                let m = x.len() / n;
                let xm = Mat::from_fn(n, m, |i, j| x[i + n * j]);
                let (h, qx) = hessenberg_blocked(a, Some(&xm));
                for j in 0..m {
                    for i in 0..n {
                        x[i + n * j] = qx[(i, j)];
                    }
                }
                h
            }
        };
    }
    let mut h: Vec<f64> = (0..n * n).map(|p| a[(p % n, p / n)]).collect();
    let mut v = vec![0.0; n];
    let mut w = vec![0.0; n];
    for k in 0..n - 2 {
        let alpha = h[k + 1 + n * k];
        let (beta, tau) = householder(alpha, &mut h[k + 2 + n * k..n * (k + 1)]);
        if tau == 0.0 {
            continue;
        }
        let m = n - k - 1; // length of v, acting on rows/cols k+1..n
        v[0] = 1.0;
        v[1..m].copy_from_slice(&h[k + 2 + n * k..n * (k + 1)]);
        let v = &v[..m];
        // H ← P H (rows k+1.., columns k+1..; column k is set below)
        for col in h[n * (k + 1)..].chunks_exact_mut(n) {
            let part = &mut col[k + 1..];
            let s = tau * part.iter().zip(v).map(|(x, y)| x * y).sum::<f64>();
            for (x, y) in part.iter_mut().zip(v) {
                *x -= s * y;
            }
        }
        // H ← H P (columns k+1..), and Q ← Q P
        w.fill(0.0);
        for (col, &vr) in h[n * (k + 1)..].chunks_exact(n).zip(v) {
            for (x, y) in w.iter_mut().zip(col) {
                *x += vr * y;
            }
        }
        for (col, &vr) in h[n * (k + 1)..].chunks_exact_mut(n).zip(v) {
            let f = tau * vr;
            for (x, y) in col.iter_mut().zip(&w) {
                *x -= f * y;
            }
        }
        tr.reflect(n, k + 1, v, tau, &mut w);
        h[k + 1 + n * k] = beta;
        for x in &mut h[k + 2 + n * k..n * (k + 1)] {
            *x = 0.0;
        }
    }
    Mat::from_fn(n, n, |i, j| h[i + n * j])
}

/// The blocked Hessenberg reduction `A = Q₀ H Q₀ᵀ` (faer, sequential): returns `H` (zero below the
/// subdiagonal) and `Q₀ᵀ X` when `x` is given, `Q₀` itself otherwise. `A` square, `n ≥ 3`.
pub(crate) fn hessenberg_blocked(a: MatRef<'_, f64>, x: Option<&Mat<f64>>) -> (Mat<f64>, Mat<f64>) {
    use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
    use faer::linalg::{evd::hessenberg, householder};
    use faer::{Conj, Par};
    let n = a.nrows();
    let bs = faer::linalg::qr::no_pivoting::factor::recommended_block_size::<f64>(n - 1, n - 1);
    let cols = x.map_or(n, |x| x.ncols());
    let mut buffer = MemBuffer::new(StackReq::any_of(&[
        hessenberg::hessenberg_in_place_scratch::<f64>(n, bs, Par::Seq, Default::default()),
        householder::apply_block_householder_sequence_transpose_on_the_left_in_place_scratch::<f64>(
            n - 1,
            bs,
            cols,
        ),
        householder::apply_block_householder_sequence_on_the_right_in_place_scratch::<f64>(n - 1, bs, n - 1),
    ]));
    let stack = MemStack::new(&mut buffer);
    let mut h = a.to_owned();
    let mut factor = Mat::<f64>::zeros(bs, n - 1);
    hessenberg::hessenberg_in_place(h.as_mut(), factor.as_mut(), Par::Seq, stack, Default::default());
    // the reflectors are stored below the subdiagonal and act on rows/columns 1..n
    let out = match x {
        Some(x) => {
            let mut qx = x.clone();
            householder::apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj(
                h.as_ref().submatrix(1, 0, n - 1, n - 1),
                factor.as_ref(),
                Conj::No,
                qx.as_mut().submatrix_mut(1, 0, n - 1, cols),
                Par::Seq,
                stack,
            );
            qx
        }
        None => {
            let mut q = Mat::<f64>::identity(n, n);
            householder::apply_block_householder_sequence_on_the_right_in_place_with_conj(
                h.as_ref().submatrix(1, 0, n - 1, n - 1),
                factor.as_ref(),
                Conj::No,
                q.as_mut().submatrix_mut(1, 1, n - 1, n - 1),
                Par::Seq,
                stack,
            );
            q
        }
    };
    for j in 0..n {
        for i in j + 2..n {
            h[(i, j)] = 0.0;
        }
    }
    (h, out)
}

/// Applies the plane rotation `[c s; −s c]` to rows `r1, r2` of `m` over columns `cols`.
fn rotate_rows(m: &mut Mat<f64>, r1: usize, r2: usize, cols: std::ops::Range<usize>, c: f64, s: f64) {
    for j in cols {
        let (x, y) = (m[(r1, j)], m[(r2, j)]);
        m[(r1, j)] = c * x + s * y;
        m[(r2, j)] = c * y - s * x;
    }
}

/// Applies the plane rotation to columns `c1, c2` of `m` over rows `rows`.
fn rotate_cols(m: &mut Mat<f64>, c1: usize, c2: usize, rows: std::ops::Range<usize>, c: f64, s: f64) {
    for i in rows {
        let (x, y) = (m[(i, c1)], m[(i, c2)]);
        m[(i, c1)] = c * x + s * y;
        m[(i, c2)] = c * y - s * x;
    }
}

/// The Schur factorisation of a real 2×2 matrix in standard form (LAPACK `dlanv2`):
/// `[a b; c d] = [cs −sn; sn cs] [aa bb; cc dd] [cs sn; −sn cs]` with either `cc = 0` (real
/// eigenvalues) or `aa = dd` and `bb·cc < 0` (a complex pair). Returns `(aa, bb, cc, dd, cs, sn)`.
fn standardise_2x2(mut a: f64, mut b: f64, mut c: f64, mut d: f64) -> (f64, f64, f64, f64, f64, f64) {
    let eps = f64::EPSILON * 0.5;
    let (mut cs, mut sn);
    if c == 0.0 {
        cs = 1.0;
        sn = 0.0;
    } else if b == 0.0 {
        // swap rows and columns
        cs = 0.0;
        sn = 1.0;
        std::mem::swap(&mut a, &mut d);
        b = -c;
        c = 0.0;
    } else if a - d == 0.0 && b.signum() != c.signum() {
        cs = 1.0;
        sn = 0.0;
    } else {
        let temp = a - d;
        let mut p = 0.5 * temp;
        let bcmax = b.abs().max(c.abs());
        let bcmis = b.abs().min(c.abs()) * b.signum() * c.signum();
        let scale = p.abs().max(bcmax);
        let mut z = p / scale * p + bcmax / scale * bcmis;
        if z >= 4.0 * eps {
            // real eigenvalues: make it upper triangular
            z = p + p.signum() * scale.sqrt() * z.sqrt();
            a = d + z;
            d -= bcmax / z * bcmis;
            let tau = c.hypot(z);
            cs = z / tau;
            sn = c / tau;
            b -= c;
            c = 0.0;
        } else {
            // complex or nearly equal real eigenvalues: make the diagonal equal
            let sigma = b + c;
            let tau = sigma.hypot(temp);
            cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
            sn = -(p / (tau * cs)) * if sigma >= 0.0 { 1.0 } else { -1.0 };
            let aa = a * cs + b * sn;
            let bb = -a * sn + b * cs;
            let cc = c * cs + d * sn;
            let dd = -c * sn + d * cs;
            a = aa * cs + cc * sn;
            b = bb * cs + dd * sn;
            c = -aa * sn + cc * cs;
            d = -bb * sn + dd * cs;
            let temp = 0.5 * (a + d);
            a = temp;
            d = temp;
            if c != 0.0 {
                if b != 0.0 {
                    if b.signum() == c.signum() {
                        // real eigenvalues after all: reduce to upper triangular
                        let sab = b.abs().sqrt();
                        let sac = c.abs().sqrt();
                        p = (sab * sac).copysign(c);
                        let tau = 1.0 / (b + c).abs().sqrt();
                        a = temp + p;
                        d = temp - p;
                        b -= c;
                        c = 0.0;
                        let cs1 = sab * tau;
                        let sn1 = sac * tau;
                        let t = cs * cs1 - sn * sn1;
                        sn = cs * sn1 + sn * cs1;
                        cs = t;
                    }
                } else {
                    b = -c;
                    c = 0.0;
                    let t = cs;
                    cs = -sn;
                    sn = t;
                }
            }
        }
    }
    (a, b, c, d, cs, sn)
}

/// Standardises the 2×2 block at `(i, i)` of `t` in place, updating the rest of `t` and `q`.
fn standardise_block(t: &mut Mat<f64>, q: &mut Mat<f64>, i: usize) {
    let (cs, sn) = standardise_block_of_t(t, i);
    let n = t.nrows();
    rotate_cols(q, i, i + 1, 0..n, cs, sn);
}

/// The part of [`standardise_block`] that acts on `t`; returns the rotation `(cs, sn)`.
fn standardise_block_of_t(t: &mut Mat<f64>, i: usize) -> (f64, f64) {
    let n = t.nrows();
    let (a, b, c, d, cs, sn) = standardise_2x2(t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
    t[(i, i)] = a;
    t[(i, i + 1)] = b;
    t[(i + 1, i)] = c;
    t[(i + 1, i + 1)] = d;
    rotate_rows(t, i, i + 1, i + 2..n, cs, sn);
    rotate_cols(t, i, i + 1, 0..i, cs, sn);
    (cs, sn)
}

/// Francis double-shift QR on an upper Hessenberg `h` (LAPACK `dlahqr` with `wantt = wantz = true`),
/// applying the transformations to `tr`. On return `h` is the standardised Schur form.
fn francis_qr(hm: &mut Mat<f64>, tr: &mut Transforms) -> Result<()> {
    let n = hm.nrows();
    // column-major working copies: `h[i + n * j]` (no per-access stride arithmetic or double bounds check)
    let mut h: Vec<f64> = (0..n * n).map(|p| hm[(p % n, p / n)]).collect();
    let mut blocks_2x2 = Vec::new();
    if n == 0 {
        return Ok(());
    }
    if n == 1 {
        return Ok(());
    }
    for j in 0..n.saturating_sub(3) {
        h[j + 2 + n * (j)] = 0.0;
        h[j + 3 + n * (j)] = 0.0;
    }
    if n >= 3 {
        h[n - 1 + n * (n - 3)] = 0.0;
    }
    const DAT1: f64 = 0.75;
    const DAT2: f64 = -0.4375;
    const KEXSH: usize = 10;
    let ulp = f64::EPSILON;
    let smlnum = f64::MIN_POSITIVE * (n as f64 / ulp);
    let itmax = 30 * n.max(10);
    let mut kdefl = 0usize;
    // `i` is the bottom row of the active window (inclusive); signed so the loop can end at −1.
    let mut i = n as isize - 1;
    while i >= 0 {
        let iu = i as usize;
        let mut l = 0usize;
        let mut converged = false;
        for _its in 0..=itmax {
            // look for a single small subdiagonal element
            let mut k = iu;
            while k > l {
                if h[k + n * (k - 1)].abs() <= smlnum {
                    break;
                }
                let mut tst = h[k - 1 + n * (k - 1)].abs() + h[k + n * (k)].abs();
                if tst == 0.0 {
                    if k >= l + 2 {
                        tst += h[k - 1 + n * (k - 2)].abs();
                    }
                    if k < iu {
                        tst += h[k + 1 + n * (k)].abs();
                    }
                }
                if h[k + n * (k - 1)].abs() <= ulp * tst {
                    let ab = h[k + n * (k - 1)].abs().max(h[k - 1 + n * (k)].abs());
                    let ba = h[k + n * (k - 1)].abs().min(h[k - 1 + n * (k)].abs());
                    let aa = h[k + n * (k)].abs().max((h[k - 1 + n * (k - 1)] - h[k + n * (k)]).abs());
                    let bb = h[k + n * (k)].abs().min((h[k - 1 + n * (k - 1)] - h[k + n * (k)]).abs());
                    let s = aa + ab;
                    if ba * (ab / s) <= smlnum.max(ulp * (bb * (aa / s))) {
                        break;
                    }
                }
                k -= 1;
            }
            l = k;
            if l > 0 {
                h[l + n * (l - 1)] = 0.0;
            }
            if l + 1 >= iu {
                converged = true;
                break;
            }
            kdefl += 1;
            // a large active window: many shifts at once, the updates as matrix products (every
            // KEXSH-th iteration without deflation takes the exceptional double shift below instead)
            let active = iu + 1 - l;
            if active >= multishift::MULTISHIFT_MIN && !kdefl.is_multiple_of(KEXSH) {
                // aggressive early deflation first; when it deflated enough, look again before sweeping
                let nw = multishift::deflation_window(active).min(active);
                let aed = multishift::aggressive_early_deflation(&mut h, n, l, iu, nw, tr);
                let bottom = iu + 1 - aed.deflated; // one past the bottom row left to sweep
                if aed.deflated > 0 && (aed.deflated * 100 > nw * 14 || bottom < l + 3) {
                    continue;
                }
                let bottom = bottom - 1;
                // the shifts: the window's undeflated eigenvalues nearest the bottom
                let wanted = multishift::shift_count(active) / 2;
                let mut shifts = multishift::pair_shifts(&aed.shifts);
                if shifts.len() > wanted {
                    shifts.drain(..shifts.len() - wanted);
                }
                if shifts.len() < wanted / 2 {
                    shifts = multishift::shifts(&h, n, l, bottom);
                }
                if !shifts.is_empty() {
                    multishift::sweep(&mut h, n, l, bottom, &shifts, tr);
                    continue;
                }
            }
            // shifts
            let (h11, h12, h21, h22);
            if kdefl.is_multiple_of(2 * KEXSH) {
                let s = h[iu + n * (iu - 1)].abs() + h[iu - 1 + n * (iu - 2)].abs();
                h11 = DAT1 * s + h[iu + n * (iu)];
                h12 = DAT2 * s;
                h21 = s;
                h22 = h11;
            } else if kdefl.is_multiple_of(KEXSH) {
                let s = h[l + 1 + n * (l)].abs() + h[l + 2 + n * (l + 1)].abs();
                h11 = DAT1 * s + h[l + n * (l)];
                h12 = DAT2 * s;
                h21 = s;
                h22 = h11;
            } else {
                h11 = h[iu - 1 + n * (iu - 1)];
                h21 = h[iu + n * (iu - 1)];
                h12 = h[iu - 1 + n * (iu)];
                h22 = h[iu + n * (iu)];
            }
            let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
            let (rt1r, rt1i, rt2r, rt2i);
            if s == 0.0 {
                (rt1r, rt1i, rt2r, rt2i) = (0.0, 0.0, 0.0, 0.0);
            } else {
                let (h11, h12, h21, h22) = (h11 / s, h12 / s, h21 / s, h22 / s);
                let tr = (h11 + h22) / 2.0;
                let det = (h11 - tr) * (h22 - tr) - h12 * h21;
                let rtdisc = det.abs().sqrt();
                if det >= 0.0 {
                    rt1r = tr * s;
                    rt2r = rt1r;
                    rt1i = rtdisc * s;
                    rt2i = -rt1i;
                } else {
                    let r1 = tr + rtdisc;
                    let r2 = tr - rtdisc;
                    // use the real shift closer to h22 twice
                    let r = if (r1 - h22).abs() <= (r2 - h22).abs() { r1 * s } else { r2 * s };
                    rt1r = r;
                    rt2r = r;
                    rt1i = 0.0;
                    rt2i = 0.0;
                }
            }
            // look for two consecutive small subdiagonal elements
            let mut m = iu - 2;
            let mut v = [0.0f64; 3];
            loop {
                let mut h21s = h[m + 1 + n * (m)];
                let s = (h[m + n * (m)] - rt2r).abs() + rt2i.abs() + h21s.abs();
                h21s /= s;
                v[0] = h21s * h[m + n * (m + 1)] + (h[m + n * (m)] - rt1r) * ((h[m + n * (m)] - rt2r) / s)
                    - rt1i * (rt2i / s);
                v[1] = h21s * (h[m + n * (m)] + h[m + 1 + n * (m + 1)] - rt1r - rt2r);
                v[2] = h21s * h[m + 2 + n * (m + 1)];
                let s = v[0].abs() + v[1].abs() + v[2].abs();
                v[0] /= s;
                v[1] /= s;
                v[2] /= s;
                if m == l {
                    break;
                }
                let h00 = h[m + n * (m - 1)].abs() * (v[1].abs() + v[2].abs());
                let h11 = v[0].abs()
                    * (h[m - 1 + n * (m - 1)].abs() + h[m + n * (m)].abs() + h[m + 1 + n * (m + 1)].abs());
                if h00 <= ulp * h11 {
                    break;
                }
                m -= 1;
            }
            // double-shift QR sweep: chase the bulge from row m to the bottom of the window
            for k in m..iu {
                let nr = 3.min(iu - k + 1);
                if k > m {
                    for r in 0..nr {
                        v[r] = h[k + r + n * (k - 1)];
                    }
                }
                let (beta, t1) = householder(v[0], &mut v[1..nr]);
                v[0] = beta;
                if k > m {
                    h[k + n * (k - 1)] = beta;
                    h[k + 1 + n * (k - 1)] = 0.0;
                    if k + 2 <= iu {
                        h[k + 2 + n * (k - 1)] = 0.0;
                    }
                } else if m > l {
                    h[k + n * (k - 1)] *= 1.0 - t1;
                }
                let v2 = v[1];
                let t2 = t1 * v2;
                if nr == 3 {
                    let v3 = v[2];
                    let t3 = t1 * v3;
                    for col in h[n * k..].chunks_exact_mut(n) {
                        let sum = col[k] + v2 * col[k + 1] + v3 * col[k + 2];
                        col[k] -= sum * t1;
                        col[k + 1] -= sum * t2;
                        col[k + 2] -= sum * t3;
                    }
                    let rows = (k + 3).min(iu) + 1;
                    tr.reflect_small(n, k, true, v2, v3, t1, t2, t3);
                    {
                        let (c0, rest) = h[n * k..n * (k + 3)].split_at_mut(n);
                        let (c1, c2) = rest.split_at_mut(n);
                        for ((x, y), z) in c0[..rows].iter_mut().zip(&mut c1[..rows]).zip(&mut c2[..rows]) {
                            let sum = *x + v2 * *y + v3 * *z;
                            *x -= sum * t1;
                            *y -= sum * t2;
                            *z -= sum * t3;
                        }
                    }
                } else {
                    for col in h[n * k..].chunks_exact_mut(n) {
                        let sum = col[k] + v2 * col[k + 1];
                        col[k] -= sum * t1;
                        col[k + 1] -= sum * t2;
                    }
                    tr.reflect_small(n, k, false, v2, 0.0, t1, t2, 0.0);
                    {
                        let rows = iu + 1;
                        let (c0, c1) = h[n * k..n * (k + 2)].split_at_mut(n);
                        for (x, y) in c0[..rows].iter_mut().zip(&mut c1[..rows]) {
                            let sum = *x + v2 * *y;
                            *x -= sum * t1;
                            *y -= sum * t2;
                        }
                    }
                }
            }
        }
        if !converged {
            return Err(Error::Numerical(format!(
                "the QR iteration for the Schur form did not converge in {itmax} iterations (eigenvalue {} of {n})",
                iu + 1
            )));
        }
        if l + 1 == iu {
            blocks_2x2.push(l);
        }
        kdefl = 0;
        i = l as isize - 1;
    }
    // clean the strictly lower part below the block structure
    for j in 0..n {
        for i in j + 2..n {
            h[i + n * j] = 0.0;
        }
    }
    *hm = Mat::from_fn(n, n, |i, j| h[i + n * j]);
    // Standardising a deflated 2×2 block acts on its two rows and columns only, so it commutes
    // with the later sweeps (which act on rows and columns above it) and can be done last.
    for l in blocks_2x2 {
        let (cs, sn) = standardise_block_of_t(hm, l);
        tr.rotate(n, l, cs, sn);
    }
    Ok(())
}

/// Solves `A₁₁ X − X A₂₂ = A₁₂` for blocks of size `n1, n2 ∈ {1, 2}` by Gaussian elimination with
/// complete pivoting on the Kronecker form; tiny pivots are perturbed (as LAPACK `dlasy2`), the swap
/// test that follows decides whether the result is good enough.
fn small_sylvester(a11: &Mat<f64>, a22: &Mat<f64>, a12: &Mat<f64>) -> Mat<f64> {
    let (n1, n2) = (a11.nrows(), a22.nrows());
    let m = n1 * n2;
    // unknown index: x[(i, j)] ↔ i + n1·j
    let mut k = vec![vec![0.0; m]; m];
    let mut rhs = vec![0.0; m];
    for j in 0..n2 {
        for i in 0..n1 {
            let row = i + n1 * j;
            rhs[row] = a12[(i, j)];
            for p in 0..n1 {
                k[row][p + n1 * j] += a11[(i, p)];
            }
            for p in 0..n2 {
                k[row][i + n1 * p] -= a22[(p, j)];
            }
        }
    }
    let kmax = k.iter().flatten().fold(0.0f64, |acc, v| acc.max(v.abs()));
    let smin = (f64::EPSILON * kmax).max(f64::MIN_POSITIVE * 1e3);
    // a perturbed pivot is fine here: the swap test afterwards judges the result
    let _ = solve_complete_pivoting(&mut k, &mut rhs, smin);
    Mat::from_fn(n1, n2, |i, j| rhs[i + n1 * j])
}

/// Gaussian elimination with complete pivoting on a small dense system, in place; pivots below
/// `smin` are replaced by `smin`. The solution is left in `rhs`; returns whether a pivot was replaced.
pub(crate) fn solve_complete_pivoting(k: &mut [Vec<f64>], rhs: &mut [f64], smin: f64) -> bool {
    let mut perturbed = false;
    let m = rhs.len();
    let mut col_perm: Vec<usize> = (0..m).collect();
    for step in 0..m {
        let (mut pi, mut pj, mut best) = (step, step, -1.0);
        for (i, row) in k.iter().enumerate().skip(step) {
            for (j, v) in row.iter().enumerate().skip(step) {
                if v.abs() > best {
                    best = v.abs();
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
        if k[step][step].abs() < smin {
            perturbed = true;
            k[step][step] = smin.copysign(if k[step][step] == 0.0 { 1.0 } else { k[step][step] });
        }
        let piv = k[step][step];
        let (top, below) = k.split_at_mut(step + 1);
        let pivot_row = &top[step];
        for (offset, row) in below.iter_mut().enumerate() {
            let f = row[step] / piv;
            if f != 0.0 {
                for (x, p) in row[step..].iter_mut().zip(&pivot_row[step..]) {
                    *x -= f * p;
                }
                rhs[step + 1 + offset] -= f * rhs[step];
            }
        }
    }
    let mut x = vec![0.0; m];
    for i in (0..m).rev() {
        let s: f64 = (i + 1..m).map(|j| k[i][j] * x[j]).sum();
        x[i] = (rhs[i] - s) / k[i][i];
    }
    for (pos, &orig) in col_perm.iter().enumerate() {
        rhs[orig] = x[pos];
    }
    perturbed
}

/// Swaps the adjacent diagonal blocks of sizes `n1` (at `j1`) and `n2` (at `j1 + n1`) of the Schur
/// form `t`, updating `q` (LAPACK `dlaexc`).
fn swap_adjacent_blocks(t: &mut Mat<f64>, q: &mut Mat<f64>, j1: usize, n1: usize, n2: usize) -> Result<()> {
    let n = t.nrows();
    let j2 = j1 + 1;
    if n1 == 1 && n2 == 1 {
        // a Givens rotation that maps the eigenvector of t22 onto e1
        let (t11, t22) = (t[(j1, j1)], t[(j2, j2)]);
        let f = t[(j1, j2)];
        let g = t22 - t11;
        let r = f.hypot(g);
        if r == 0.0 {
            return Ok(()); // equal eigenvalues with zero coupling: swapping changes nothing
        }
        let (cs, sn) = (f / r, g / r);
        rotate_rows(t, j1, j2, j2 + 1..n, cs, sn);
        rotate_cols(t, j1, j2, 0..j1, cs, sn);
        t[(j1, j1)] = t22;
        t[(j2, j2)] = t11;
        rotate_cols(q, j1, j2, 0..n, cs, sn);
        return Ok(());
    }
    let nd = n1 + n2;
    let d = Mat::from_fn(nd, nd, |i, j| t[(j1 + i, j1 + j)]);
    let dnorm = d.norm_max();
    let thresh = (10.0 * f64::EPSILON * dnorm).max(f64::MIN_POSITIVE * 1e3);
    let a11 = Mat::from_fn(n1, n1, |i, j| d[(i, j)]);
    let a22 = Mat::from_fn(n2, n2, |i, j| d[(n1 + i, n1 + j)]);
    let a12 = Mat::from_fn(n1, n2, |i, j| d[(i, n1 + j)]);
    let x = small_sylvester(&a11, &a22, &a12);
    // the columns of [−X; I] span the invariant subspace of a22's eigenvalues
    let basis = Mat::from_fn(nd, n2, |i, j| {
        if i < n1 {
            -x[(i, j)]
        } else if i - n1 == j {
            1.0
        } else {
            0.0
        }
    });
    let u = basis.qr().compute_Q();
    let swapped = u.transpose() * &d * &u;
    let lower = (0..n1)
        .flat_map(|i| (0..n2).map(move |j| (n2 + i, j)))
        .fold(0.0f64, |acc, (i, j)| acc.max(swapped[(i, j)].abs()));
    if lower > thresh {
        return Err(Error::Numerical(format!(
            "swapping two Schur blocks at rows {}..{} failed (eigenvalues too close; residual {lower:.2e})",
            j1 + 1,
            j1 + nd
        )));
    }
    // apply U to the whole of T and Q
    let rows_t = Mat::from_fn(nd, n - j1, |i, j| t[(j1 + i, j1 + j)]);
    let new_rows = u.transpose() * &rows_t;
    for i in 0..nd {
        for j in 0..n - j1 {
            t[(j1 + i, j1 + j)] = new_rows[(i, j)];
        }
    }
    let cols_t = Mat::from_fn(j1 + nd, nd, |i, j| t[(i, j1 + j)]);
    let new_cols = &cols_t * &u;
    for i in 0..j1 + nd {
        for j in 0..nd {
            t[(i, j1 + j)] = new_cols[(i, j)];
        }
    }
    let cols_q = Mat::from_fn(n, nd, |i, j| q[(i, j1 + j)]);
    let new_q = &cols_q * &u;
    for i in 0..n {
        for j in 0..nd {
            q[(i, j1 + j)] = new_q[(i, j)];
        }
    }
    for i in n2..nd {
        for j in 0..n2 {
            t[(j1 + i, j1 + j)] = 0.0;
        }
    }
    // the swapped blocks: standardise 2×2 ones (a block may also come out upper triangular)
    if n2 == 2 {
        standardise_block(t, q, j1);
    }
    if n1 == 2 {
        standardise_block(t, q, j1 + n2);
    }
    for j in j1..j1 + nd {
        for i in j + 2..n {
            t[(i, j)] = 0.0;
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    pub(crate) fn random_matrix(rng: &mut StdRng, nrows: usize, ncols: usize) -> Mat<f64> {
        Mat::from_fn(nrows, ncols, |_, _| rng.random_range(-1.0..1.0))
    }

    fn check_decomposition(a: &Mat<f64>, s: &RealSchur) {
        let n = a.nrows();
        let scale = a.norm_max().max(1.0);
        let recon = &s.q * &s.t * s.q.transpose();
        let err = (&recon - a).norm_max() / scale;
        assert!(err < 1e-13 * (n as f64).max(1.0), "‖A − QTQᵀ‖ = {err:e} (n = {n})");
        let orth = (s.q.transpose() * &s.q - Mat::<f64>::identity(n, n)).norm_max();
        assert!(orth < 1e-13 * (n as f64).max(1.0), "‖QᵀQ − I‖ = {orth:e} (n = {n})");
        // quasi-triangular with standardised blocks
        for j in 0..n {
            for i in j + 2..n {
                assert_eq!(s.t[(i, j)], 0.0);
            }
        }
        for i in 0..n.saturating_sub(1) {
            if s.t[(i + 1, i)] != 0.0 {
                assert_eq!(s.t[(i, i)], s.t[(i + 1, i + 1)], "2×2 block at {i} has unequal diagonal");
                assert!(s.t[(i, i + 1)] * s.t[(i + 1, i)] < 0.0, "2×2 block at {i} has real eigenvalues");
                if i + 2 < n {
                    assert_eq!(s.t[(i + 2, i + 1)], 0.0, "two overlapping blocks at {i}");
                }
            }
        }
    }

    /// Matches two lists of eigenvalues greedily by distance; returns the largest mismatch.
    pub(crate) fn eigen_mismatch(a: &[c64], b: &[c64]) -> f64 {
        assert_eq!(a.len(), b.len());
        let mut used = vec![false; b.len()];
        let mut worst = 0.0f64;
        for x in a {
            let (j, d) = b
                .iter()
                .enumerate()
                .filter(|(j, _)| !used[*j])
                .map(|(j, y)| (j, (x - y).norm()))
                .min_by(|p, q| p.1.total_cmp(&q.1))
                .unwrap();
            used[j] = true;
            worst = worst.max(d);
        }
        worst
    }

    #[test]
    fn random_matrices_up_to_order_60() {
        let mut rng = StdRng::seed_from_u64(7);
        for n in [0, 1, 2, 3, 4, 5, 7, 10, 16, 25, 40, 60] {
            for _ in 0..3 {
                let a = random_matrix(&mut rng, n, n);
                let s = real_schur(a.as_ref()).unwrap();
                check_decomposition(&a, &s);
                if n > 0 {
                    let reference = a.eigenvalues().unwrap();
                    let mismatch = eigen_mismatch(&s.eigenvalues(), &reference);
                    assert!(mismatch < 1e-10, "eigenvalues differ from faer's by {mismatch:e} (n = {n})");
                }
            }
        }
    }

    /// Orders 200–500 run the multishift sweeps (`multishift::MULTISHIFT_MIN`): the decomposition
    /// holds to 1e-12·‖A‖, `Q` is orthogonal, `T` quasi-triangular, and the eigenvalues are faer's.
    #[test]
    fn multishift_sweeps_at_orders_200_to_500() {
        let mut rng = StdRng::seed_from_u64(11);
        for n in [200, 333, 500] {
            let a = random_matrix(&mut rng, n, n);
            let s = real_schur(a.as_ref()).unwrap();
            let scale = a.norm_max();
            let err = (&s.q * &s.t * s.q.transpose() - &a).norm_max();
            assert!(err < 1e-12 * scale, "‖A − QTQᵀ‖ = {err:e} (n = {n})");
            check_decomposition(&a, &s);
            let mismatch = eigen_mismatch(&s.eigenvalues(), &a.eigenvalues().unwrap());
            assert!(mismatch < 1e-9, "eigenvalues differ from faer's by {mismatch:e} (n = {n})");
            let x = random_matrix(&mut rng, n, 2);
            let (t, qtx) = real_schur_applied(&a, &x).unwrap();
            assert_eq!(t, s.t, "n = {n}");
            let err = (&qtx - s.q.transpose() * &x).norm_max();
            assert!(err < 1e-12 * n as f64, "‖Qᵀ X − applied‖ = {err:e} (n = {n})");
        }
    }

    /// Structured matrices at a multishift order: a stable model's `A` (eigenvalues clustered inside
    /// the unit circle), a scaled cyclic shift (all eigenvalues of one modulus) and a matrix with
    /// a repeated eigenvalue of high multiplicity.
    #[test]
    fn multishift_sweeps_on_structured_matrices() {
        let n = 240;
        let mut rng = StdRng::seed_from_u64(12);
        let random = random_matrix(&mut rng, n, n);
        let stable = Mat::from_fn(n, n, |i, j| random[(i, j)] * 0.9 / (n as f64).sqrt());
        let cyclic = Mat::from_fn(n, n, |i, j| if (i + 1) % n == j { 2.0 } else { 0.0 });
        let repeated = Mat::from_fn(n, n, |i, j| match (i, j) {
            _ if i == j => 0.5,
            _ if i == j + 1 => 1.0,
            _ if j > i + 1 => 1e-3 * random[(i, j)],
            _ => 0.0,
        });
        for (name, a) in [("stable", &stable), ("cyclic", &cyclic), ("repeated", &repeated)] {
            let s = real_schur(a.as_ref()).unwrap_or_else(|e| panic!("{name}: {e}"));
            let err = (&s.q * &s.t * s.q.transpose() - a).norm_max();
            assert!(err < 1e-12 * a.norm_max() * 10.0, "{name}: ‖A − QTQᵀ‖ = {err:e}");
            check_decomposition(a, &s);
        }
    }

    #[test]
    fn applying_the_transforms_equals_multiplying_by_the_schur_vectors() {
        let mut rng = StdRng::seed_from_u64(9);
        for n in [1, 2, 3, 8, 25, 48] {
            let a = random_matrix(&mut rng, n, n);
            let x = random_matrix(&mut rng, n, 3);
            let s = real_schur(a.as_ref()).unwrap();
            let (t, qtx) = real_schur_applied(&a, &x).unwrap();
            // the same reflections in the same order: the same T to the last bit
            assert_eq!(t, s.t, "n = {n}");
            let err = (&qtx - s.q.transpose() * &x).norm_max();
            assert!(err < 1e-13 * n as f64, "‖Qᵀ X − applied‖ = {err:e} (n = {n})");
        }
    }

    #[test]
    fn hard_cases_converge() {
        // a cyclic permutation needs the exceptional shifts; a Jordan block and a matrix with
        // repeated eigenvalues test deflation; a diagonal matrix is already in Schur form
        for n in [2, 3, 6, 12] {
            let perm = Mat::from_fn(n, n, |i, j| if (i + 1) % n == j { 1.0 } else { 0.0 });
            let s = real_schur(perm.as_ref()).unwrap();
            check_decomposition(&perm, &s);
            for z in s.eigenvalues() {
                assert!((z.norm() - 1.0).abs() < 1e-12);
            }
            let jordan = Mat::from_fn(n, n, |i, j| {
                if i == j {
                    2.0
                } else if j == i + 1 {
                    1.0
                } else {
                    0.0
                }
            });
            check_decomposition(&jordan, &real_schur(jordan.as_ref()).unwrap());
            let diag = Mat::from_fn(n, n, |i, j| if i == j { i as f64 } else { 0.0 });
            check_decomposition(&diag, &real_schur(diag.as_ref()).unwrap());
        }
    }

    /// A reflection of a vector whose squares underflow (or overflow) annihilates it all the same:
    /// it was taken for zero below about 1e-162 and left unreflected.
    #[test]
    fn householder_vectors_of_any_scale() {
        for k in [-1070, -1000, -600, -540, -300, 0, 300, 600, 1000] {
            let scale = f64::from(k).exp2();
            let (alpha, mut x) = (3.0 * scale, [4.0 * scale, -12.0 * scale]);
            let (beta, tau) = householder(alpha, &mut x);
            // ‖[3, 4, −12]‖ = 13; β takes the opposite sign of α
            assert!((beta / scale + 13.0).abs() < 1e-14, "2^{k}: β = {beta:e}");
            let v = [1.0, x[0], x[1]];
            let orig = [3.0, 4.0, -12.0];
            let dot: f64 = v.iter().zip(&orig).map(|(a, b)| a * b).sum();
            for (i, (vi, oi)) in v.iter().zip(&orig).enumerate() {
                let reflected = oi - tau * dot * vi;
                let want = if i == 0 { -13.0 } else { 0.0 };
                assert!((reflected - want).abs() < 1e-13, "2^{k}: component {i} = {reflected:e}");
            }
        }
        // only zeros to annihilate: no reflection
        assert_eq!(householder(2.0, &mut [0.0, 0.0]), (2.0, 0.0));
    }

    #[test]
    fn a_known_rotation_block() {
        // [[0, 1], [−4, 0]] has eigenvalues ±2j
        let a = crate::statespace::mat(&[&[0.0, 1.0], &[-4.0, 0.0]]);
        let s = real_schur(a.as_ref()).unwrap();
        check_decomposition(&a, &s);
        let eig = s.eigenvalues();
        assert!((eig[0] - c64::new(0.0, 2.0)).norm() < 1e-14);
        assert!((eig[1] - c64::new(0.0, -2.0)).norm() < 1e-14);
    }

    #[test]
    fn non_square_and_non_finite_are_rejected() {
        assert!(matches!(real_schur(Mat::zeros(2, 3).as_ref()), Err(Error::Dimension(_))));
        let mut a = Mat::<f64>::zeros(2, 2);
        a[(1, 0)] = f64::NAN;
        assert_eq!(real_schur(a.as_ref()).unwrap_err(), Error::NotFinite("A", 1, 0));
    }

    #[test]
    fn reordering_puts_stable_eigenvalues_first_and_keeps_the_spectrum() {
        let mut rng = StdRng::seed_from_u64(11);
        for n in [1, 2, 3, 5, 8, 13, 20, 30] {
            for _ in 0..4 {
                let a = random_matrix(&mut rng, n, n);
                let s = real_schur(a.as_ref()).unwrap();
                let before = s.eigenvalues();
                // "stable" = left half plane; random matrices mix both kinds
                let (r, k) = reorder_stable_first(s, |z| z.re < 0.0).unwrap();
                check_decomposition(&a, &r);
                let after = r.eigenvalues();
                assert!(eigen_mismatch(&before, &after) < 1e-10);
                let n_stable = before.iter().filter(|z| z.re < 0.0).count();
                assert_eq!(k, n_stable);
                for (i, z) in after.iter().enumerate() {
                    assert_eq!(z.re < 0.0, i < k, "eigenvalue {i} = {z} on the wrong side (k = {k})");
                }
            }
        }
    }

    #[test]
    fn reordering_by_modulus_for_discrete_time() {
        let mut rng = StdRng::seed_from_u64(3);
        let r0 = random_matrix(&mut rng, 15, 15);
        let a = Mat::from_fn(15, 15, |i, j| 0.5 * r0[(i, j)]); // some |z| > 1, some < 1
        let (r, k) = reorder_stable_first(real_schur(a.as_ref()).unwrap(), |z| z.norm() < 1.0).unwrap();
        check_decomposition(&a, &r);
        let eig = r.eigenvalues();
        assert!(k > 0 && k < 15, "expected a mix, got k = {k}");
        assert!(eig[..k].iter().all(|z| z.norm() < 1.0) && eig[k..].iter().all(|z| z.norm() >= 1.0));
    }
}
