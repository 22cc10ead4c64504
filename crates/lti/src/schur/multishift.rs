//! The small-bulge multishift QR sweep (Braman, Byers and Mathias 2002, LAPACK `dlaqr5`), used by
//! [`super::francis_qr`] on large active windows.
//!
//! # Why
//!
//! A double-shift sweep chases one 3×3 bulge down the whole active window; every step applies a
//! 3×3 reflection to three rows and three columns of `H` that span the whole matrix. At a few
//! thousand states `H` (72 MB at n = 3000) is far larger than the caches, each step reads three
//! full rows with a column stride, and the iteration runs at the speed of memory, about 1 Gflop/s.
//!
//! # What
//!
//! With `2b` shifts `σ₁ … σ_{2b}` (the eigenvalues of the trailing `2b × 2b` block of the active
//! window) a sweep chases `b` bulges, one for each pair `(σ_{2j−1}, σ_{2j})` (a complex-conjugate
//! pair or two real shifts), as a *train*: bulge `j + 1` is introduced at the top as soon as bulge
//! `j` has moved out of its way and follows it three rows behind. Mathematically this is `b`
//! consecutive double-shift sweeps. Step `k` of a bulge reads column `k − 1` of `H` (rows `k..k+3`)
//! and changes rows and columns `k..k+3`, so bulge `j + 1` may take step `k` once bulge `j` has
//! taken step `k + 3`; taking, in each round, one step of every bulge from the lowest up keeps
//! exactly the order of the consecutive sweeps wherever two steps do not commute.
//!
//! The train is moved through a *window* `[w₀, w₁)` of the diagonal at a time. Inside the window
//! each reflection is applied as usual but only to the window's rows and columns, which stay in
//! cache, and is multiplied into a small orthogonal `U` (`w × w`). When no bulge can move further
//! without leaving the window, the rest of the matrix is updated at once by matrix products:
//! `H[w₀..w₁, w₁..n] ← Uᵀ H[w₀..w₁, w₁..n]`, `H[0..w₀, w₀..w₁] ← H[0..w₀, w₀..w₁] U`, and the
//! Schur vectors (or `QᵀX`) likewise. This is valid because a reflection acting on indices inside
//! the window changes the rows and columns outside it only through these two products. The
//! floating-point work is about that of the double-shift sweeps, but most of it is now in matrix
//! products that run near the processor's peak.

use super::{Transforms, householder};
use faer::{Accum, Mat, MatRef, Par};

/// Active windows of at least this order are swept with many shifts at once.
pub(super) const MULTISHIFT_MIN: usize = 96;

/// The number of shifts for an active window of order `active` (even; LAPACK `iparmq`'s choice).
pub(super) fn shift_count(active: usize) -> usize {
    let ns = match active {
        0..150 => 10,
        150..590 => 32,
        590..3000 => 64,
        _ => 128,
    };
    // the shifts come from the trailing block, which must leave room above it
    (ns.min(active / 3)).max(2) & !1
}

/// One bulge's pair of shifts as `(re₁, im₁, re₂, im₂)`: a complex pair `re ± j·im`, or two reals.
pub(super) type ShiftPair = (f64, f64, f64, f64);

/// Pairs eigenvalues (complex pairs adjacent, `+` first, as a quasi-triangular diagonal gives them)
/// into bulges: each complex pair alone, the real ones two by two (an odd real one is left out).
pub(super) fn pair_shifts(eigenvalues: &[faer::c64]) -> Vec<ShiftPair> {
    let mut pairs = Vec::new();
    let mut pending_real: Option<f64> = None;
    let mut i = 0;
    while i < eigenvalues.len() {
        let z = eigenvalues[i];
        if z.im != 0.0 && i + 1 < eigenvalues.len() {
            pairs.push((z.re, z.im.abs(), z.re, -z.im.abs()));
            i += 2;
            continue;
        }
        match pending_real.take() {
            Some(r) => pairs.push((r, 0.0, z.re, 0.0)),
            None => pending_real = Some(z.re),
        }
        i += 1;
    }
    pairs
}

/// The shifts for a sweep of the active window `l..=iu`: the eigenvalues of its trailing block of
/// [`shift_count`] rows (the double-shift QR of that small block), paired into bulges. Empty when
/// that small QR does not converge (the caller then takes a double-shift step).
pub(super) fn shifts(h: &[f64], n: usize, l: usize, iu: usize) -> Vec<ShiftPair> {
    let ns = shift_count(iu + 1 - l);
    let s0 = iu + 1 - ns;
    let mut block = Mat::from_fn(ns, ns, |i, j| h[s0 + i + n * (s0 + j)]);
    let mut nothing = Transforms::Applied(Vec::new());
    if super::francis_qr(&mut block, &mut nothing).is_err() {
        return Vec::new();
    }
    pair_shifts(&super::quasi_triangular_eigenvalues(&block))
}

/// One multishift sweep over the active window `l..=iu` of the column-major `h` (order `n`), one
/// bulge per shift pair, the transformations applied to `tr`. `h` stays upper Hessenberg.
pub(super) fn sweep(h: &mut [f64], n: usize, l: usize, iu: usize, shifts: &[ShiftPair], tr: &mut Transforms) {
    let bulges = shifts.len();
    if bulges == 0 || iu < l + 2 {
        return;
    }
    let last_step = iu - 1;
    // room for the train (three rows per bulge) and as much again to move it by
    let width = 6 * bulges + 8;
    // the next step of each bulge introduced so far; past `last_step` means it has left
    let mut next: Vec<usize> = Vec::with_capacity(bulges);
    let mut whole_rest = false;
    loop {
        let w0 = if next.len() < bulges {
            l
        } else {
            match next.iter().copied().filter(|&k| k <= last_step).min() {
                Some(k) => k,
                None => return,
            }
        };
        let w1 = if whole_rest { iu + 1 } else { (w0 + width).min(iu + 1) };
        let wn = w1 - w0;
        // the window's accumulated reflections, column-major wn × wn
        let mut u = vec![0.0; wn * wn];
        for d in 0..wn {
            u[d + wn * d] = 1.0;
        }
        let mut moved_any = false;
        loop {
            let mut moved = false;
            for j in 0..bulges {
                let introducing = j == next.len();
                if j > next.len() {
                    break;
                }
                let k = if introducing { l } else { next[j] };
                if k > last_step {
                    continue;
                }
                // the bulge ahead must have taken step k + 3
                if j > 0 && next[j - 1] <= last_step && next[j - 1] < k + 4 {
                    continue;
                }
                // the step's rows and its column update (rows up to k + 3) must lie inside the window
                if k < w0 || (k + 3).min(iu) >= w1 {
                    continue;
                }
                let shift = if introducing { Some(shifts[j]) } else { None };
                step(h, n, k, iu, w0, w1, shift, &mut u);
                if introducing {
                    next.push(k + 1);
                } else {
                    next[j] = k + 1;
                }
                moved = true;
                if introducing {
                    break;
                }
            }
            if !moved {
                break;
            }
            moved_any = true;
        }
        if moved_any {
            apply_outside_window(h, n, w0, w1, MatRef::from_column_major_slice(&u, wn, wn), tr);
            whole_rest = false;
        } else {
            // the window was too narrow for the train (cannot happen with `width` above): widen it
            // to the rest of the active window, where the lowest bulge can always move
            whole_rest = true;
        }
    }
}

/// One step at `k` of a bulge, inside the window `[w0, w1)`: the reflection from column `k − 1`
/// (or, when `shift` is given, the bulge's introduction from the first column of
/// `(H − σ₁I)(H − σ₂I)`), applied to the window's part of `h` and multiplied into `u`.
#[allow(clippy::too_many_arguments)]
fn step(
    h: &mut [f64],
    n: usize,
    k: usize,
    iu: usize,
    w0: usize,
    w1: usize,
    shift: Option<ShiftPair>,
    u: &mut [f64],
) {
    let nr = 3.min(iu - k + 1);
    let mut v = [0.0f64; 3];
    match shift {
        Some((rt1r, rt1i, rt2r, rt2i)) => {
            // first column of (H − σ₁I)(H − σ₂I), scaled against overflow (as `dlaqr1`)
            let m = k;
            let mut h21s = h[m + 1 + n * m];
            let s = (h[m + n * m] - rt2r).abs() + rt2i.abs() + h21s.abs();
            if s == 0.0 {
                return;
            }
            h21s /= s;
            v[0] = h21s * h[m + n * (m + 1)] + (h[m + n * m] - rt1r) * ((h[m + n * m] - rt2r) / s)
                - rt1i * (rt2i / s);
            v[1] = h21s * (h[m + n * m] + h[m + 1 + n * (m + 1)] - rt1r - rt2r);
            v[2] = h21s * h[m + 2 + n * (m + 1)];
        }
        None => {
            for r in 0..nr {
                v[r] = h[k + r + n * (k - 1)];
            }
        }
    }
    let (beta, t1) = householder(v[0], &mut v[1..nr]);
    if shift.is_none() {
        h[k + n * (k - 1)] = beta;
        h[k + 1 + n * (k - 1)] = 0.0;
        if nr == 3 {
            h[k + 2 + n * (k - 1)] = 0.0;
        }
    }
    if t1 == 0.0 {
        return;
    }
    let (v2, v3) = (v[1], if nr == 3 { v[2] } else { 0.0 });
    let (t2, t3) = (t1 * v2, t1 * v3);
    // rows k..k+nr, columns k..w1 (the columns right of the window wait for Uᵀ)
    for col in h[n * k..n * w1].chunks_exact_mut(n) {
        let part = &mut col[k..k + nr];
        let sum = part[0] + v2 * part[1] + if nr == 3 { v3 * part[2] } else { 0.0 };
        part[0] -= sum * t1;
        part[1] -= sum * t2;
        if nr == 3 {
            part[2] -= sum * t3;
        }
    }
    // columns k..k+nr, rows w0..=min(k+3, iu) (the rows above the window wait for U)
    let rows = w0..(k + 3).min(iu) + 1;
    reflect_columns(&mut h[n * k..n * (k + nr)], n, rows, nr, v2, v3, t1, t2, t3);
    // U ← U P on the window's local indices
    let wn = w1 - w0;
    let local = k - w0;
    reflect_columns(&mut u[wn * local..wn * (local + nr)], wn, 0..wn, nr, v2, v3, t1, t2, t3);
}

/// Applies the reflection `I − τ v vᵀ` (`v = [1, v2, v3]`, `t = τ v`) from the right to `nr`
/// consecutive columns (stored one after another, `n` long each) over `rows`.
#[allow(clippy::too_many_arguments)]
fn reflect_columns(
    cols: &mut [f64],
    n: usize,
    rows: std::ops::Range<usize>,
    nr: usize,
    v2: f64,
    v3: f64,
    t1: f64,
    t2: f64,
    t3: f64,
) {
    let (c0, rest) = cols.split_at_mut(n);
    let (c1, c2) = rest.split_at_mut(n.min(rest.len()));
    if nr == 3 {
        for ((x, y), z) in c0[rows.clone()].iter_mut().zip(&mut c1[rows.clone()]).zip(&mut c2[rows]) {
            let sum = *x + v2 * *y + v3 * *z;
            *x -= sum * t1;
            *y -= sum * t2;
            *z -= sum * t3;
        }
    } else {
        for (x, y) in c0[rows.clone()].iter_mut().zip(&mut c1[rows]) {
            let sum = *x + v2 * *y;
            *x -= sum * t1;
            *y -= sum * t2;
        }
    }
}

/// The updates a window's reflections owe the rest: `H[w0..w1, w1..n] ← Uᵀ (…)`,
/// `H[0..w0, w0..w1] ← (…) U`, and the transforms (`Q[:, w0..w1] ← (…) U` or
/// `X[w0..w1, :] ← Uᵀ (…)`), each as one matrix product.
fn apply_outside_window(
    h: &mut [f64],
    n: usize,
    w0: usize,
    w1: usize,
    u: MatRef<'_, f64>,
    tr: &mut Transforms,
) {
    let wn = w1 - w0;
    if w1 < n {
        let right = MatRef::from_column_major_slice_with_stride(&h[w0 + n * w1..], wn, n - w1, n);
        let mut product = Mat::<f64>::zeros(wn, n - w1);
        faer::linalg::matmul::matmul(product.as_mut(), Accum::Replace, u.transpose(), right, 1.0, Par::Seq);
        copy_into(h, n, w0, w1, &product);
    }
    if w0 > 0 {
        let above = MatRef::from_column_major_slice_with_stride(&h[n * w0..], w0, wn, n);
        let mut product = Mat::<f64>::zeros(w0, wn);
        faer::linalg::matmul::matmul(product.as_mut(), Accum::Replace, above, u, 1.0, Par::Seq);
        copy_into(h, n, 0, w0, &product);
    }
    match tr {
        Transforms::Vectors(q) => {
            let block = MatRef::from_column_major_slice_with_stride(&q[n * w0..], n, wn, n);
            let mut product = Mat::<f64>::zeros(n, wn);
            faer::linalg::matmul::matmul(product.as_mut(), Accum::Replace, block, u, 1.0, Par::Seq);
            copy_into(q, n, 0, w0, &product);
        }
        Transforms::Applied(x) => {
            let m = x.len() / n.max(1);
            if m > 0 {
                let block = MatRef::from_column_major_slice_with_stride(&x[w0..], wn, m, n);
                let mut product = Mat::<f64>::zeros(wn, m);
                faer::linalg::matmul::matmul(
                    product.as_mut(),
                    Accum::Replace,
                    u.transpose(),
                    block,
                    1.0,
                    Par::Seq,
                );
                copy_into(x, n, w0, 0, &product);
            }
        }
    }
}

/// Writes `block` into the column-major `dst` (leading dimension `n`) at row `row`, column `col`.
fn copy_into(dst: &mut [f64], n: usize, row: usize, col: usize, block: &Mat<f64>) {
    for j in 0..block.ncols() {
        let start = row + n * (col + j);
        dst[start..start + block.nrows()].copy_from_slice(block.col_as_slice(j));
    }
}

/// The order of the deflation window for an active window of order `active` (LAPACK `iparmq`:
/// as many as the shifts up to order 500, half as many again above).
pub(super) fn deflation_window(active: usize) -> usize {
    let ns = shift_count(active);
    if active <= 500 { ns } else { 3 * ns / 2 }
}

/// What aggressive early deflation found: how many eigenvalues at the bottom of the active window
/// deflated, and the eigenvalues of the rest of the deflation window (good shifts for a sweep).
pub(super) struct EarlyDeflation {
    pub(super) deflated: usize,
    pub(super) shifts: Vec<faer::c64>,
}

/// Aggressive early deflation (Braman, Byers and Mathias 2002, part II; LAPACK `dlaqr3`) on the
/// trailing `nw × nw` window of the active window `l..=iu`.
///
/// With the window's own Schur form `W = V S Vᵀ`, the similarity `diag(I, V)` turns the one
/// subdiagonal entry `β = h[k, k−1]` left of the window into a *spike* `β·V[0, :]ᵀ` in column
/// `k − 1`. A diagonal block of `S` whose spike entries are below the unit roundoff times its
/// size is converged, even though no subdiagonal entry of `H` is small yet: its spike is set to
/// zero, a backward error of the same size as the deflation criterion's. Blocks that do not
/// deflate are moved to the top of `S` (block swaps, as `dtrexc`) so that the next one can be
/// tried; a swap that is refused ends the search. The remaining spike is reflected onto its first
/// entry and the undeflated part of `S` reduced back to Hessenberg form, and the window's
/// transformation is applied to the rest of `H` and to `tr` by matrix products.
pub(super) fn aggressive_early_deflation(
    h: &mut [f64],
    n: usize,
    l: usize,
    iu: usize,
    nw: usize,
    tr: &mut Transforms,
) -> EarlyDeflation {
    let none = EarlyDeflation { deflated: 0, shifts: Vec::new() };
    let nw = nw.min(iu + 1 - l);
    if nw < 3 {
        return none;
    }
    let kwtop = iu + 1 - nw;
    let beta = if kwtop > l { h[kwtop + n * (kwtop - 1)] } else { 0.0 };
    let mut t = Mat::from_fn(nw, nw, |i, j| if i <= j + 1 { h[kwtop + i + n * (kwtop + j)] } else { 0.0 });
    let mut vectors = Transforms::identity(nw);
    if super::francis_qr(&mut t, &mut vectors).is_err() {
        return none;
    }
    let Transforms::Vectors(vq) = vectors else { unreachable!("the window's transforms stay Schur vectors") };
    let mut v = Mat::from_fn(nw, nw, |i, j| vq[i + nw * j]);
    let ulp = f64::EPSILON;
    let smlnum = f64::MIN_POSITIVE * (n as f64 / ulp);
    // [0, top): undeflatable blocks moved up; [top, ns): not yet tried; [ns, nw): deflated
    let mut ns = nw;
    let mut top = 0;
    while top < ns {
        let size = if ns >= 2 && t[(ns - 1, ns - 2)] != 0.0 { 2 } else { 1 };
        let k = ns - size;
        let mut size_of_block = t[(k, k)].abs()
            + if size == 2 { t[(k, k + 1)].abs().sqrt() * t[(k + 1, k)].abs().sqrt() } else { 0.0 };
        if size_of_block == 0.0 {
            size_of_block = beta.abs();
        }
        let spike = (k..ns).map(|j| (beta * v[(0, j)]).abs()).fold(0.0, f64::max);
        if spike <= smlnum.max(ulp * size_of_block) {
            ns = k;
            continue;
        }
        if k < top {
            break; // a 2×2 block straddling the moved ones (cannot happen): stop
        }
        // move the block from k up to `top`, one swap with the block above it at a time
        let mut pos = k;
        let mut sz = size;
        let mut refused = false;
        while pos > top {
            let above = if pos >= top + 2 && t[(pos - 1, pos - 2)] != 0.0 { 2 } else { 1 };
            if super::swap_adjacent_blocks(&mut t, &mut v, pos - above, above, sz).is_err() {
                refused = true;
                break;
            }
            pos -= above;
            // a 2×2 block with real eigenvalues may come out of the swap split in two
            sz = if pos + 1 < nw && t[(pos + 1, pos)] != 0.0 { 2 } else { 1 };
            if sz != size {
                refused = true;
                break;
            }
        }
        if refused {
            break;
        }
        top += size;
    }
    let deflated = nw - ns;
    if deflated == 0 {
        // nothing deflated: H is unchanged, and the window's eigenvalues are the shifts
        return EarlyDeflation { deflated: 0, shifts: super::quasi_triangular_eigenvalues(&t) };
    }
    let shifts = super::quasi_triangular_eigenvalues(&Mat::from_fn(ns, ns, |i, j| t[(i, j)]));
    // the spike of the undeflated part, reflected onto its first entry
    let mut new_beta = 0.0;
    if ns > 0 && beta != 0.0 {
        let mut w: Vec<f64> = (0..ns).map(|j| beta * v[(0, j)]).collect();
        let (b, tau) = householder(w[0], &mut w[1..]);
        new_beta = b;
        if tau != 0.0 {
            w[0] = 1.0;
            // rows 0..ns of T from the left, columns 0..ns of T and V from the right
            for j in 0..nw {
                let s = tau * (0..ns).map(|i| w[i] * t[(i, j)]).sum::<f64>();
                for i in 0..ns {
                    t[(i, j)] -= s * w[i];
                }
            }
            for m in [&mut t, &mut v] {
                for i in 0..nw {
                    let s = tau * (0..ns).map(|j| m[(i, j)] * w[j]).sum::<f64>();
                    for j in 0..ns {
                        m[(i, j)] -= s * w[j];
                    }
                }
            }
        }
        if ns > 2 {
            // back to Hessenberg form; its reflections act on 1..ns and keep the spike's shape
            let lead = Mat::from_fn(ns, ns, |i, j| t[(i, j)]);
            let mut q2 = Transforms::identity(ns);
            let hess = super::hessenberg(lead.as_ref(), &mut q2);
            let Transforms::Vectors(q2) = q2 else { unreachable!("the transforms stay Schur vectors") };
            let q2 = Mat::from_fn(ns, ns, |i, j| q2[i + ns * j]);
            let right = Mat::from_fn(ns, nw - ns, |i, j| t[(i, ns + j)]);
            let right = q2.transpose() * &right;
            let v_lead = Mat::from_fn(nw, ns, |i, j| v[(i, j)]) * &q2;
            for j in 0..ns {
                for i in 0..ns {
                    t[(i, j)] = hess[(i, j)];
                }
                for i in 0..nw {
                    v[(i, j)] = v_lead[(i, j)];
                }
            }
            for j in 0..nw - ns {
                for i in 0..ns {
                    t[(i, ns + j)] = right[(i, j)];
                }
            }
        }
    }
    // write the window back, with the spike in column kwtop − 1
    for j in 0..nw {
        for i in 0..nw {
            h[kwtop + i + n * (kwtop + j)] = if i <= j + 1 { t[(i, j)] } else { 0.0 };
        }
    }
    if kwtop > l {
        h[kwtop + n * (kwtop - 1)] = new_beta;
        for i in kwtop + 1..=iu {
            h[i + n * (kwtop - 1)] = 0.0;
        }
    }
    let vc: Vec<f64> = (0..nw * nw).map(|p| v[(p % nw, p / nw)]).collect();
    apply_outside_window(h, n, kwtop, iu + 1, MatRef::from_column_major_slice(&vc, nw, nw), tr);
    EarlyDeflation { deflated, shifts }
}
