//! The structured least-squares problem behind `B, D` (SLICOT IB01PX's formulation), solved
//! without forming its matrix.
//!
//! # The problem
//!
//! Given `f` blocks `N_j` (`r × r`, `r = n + l`), the lower-triangular `L11` (`m f × m f`, block
//! rows `L11_j = L11(j m … (j+1) m, :)`) and the data `E₁` (`r × m f`), find `θ` (`r × m`) with
//!
//! ```text
//!   min ‖ E₁ − Σ_j N_j θ L11_j ‖_F,   i.e.  min ‖ vec E₁ − T vec θ ‖,   T = Σ_j L11_jᵀ ⊗ N_j
//! ```
//!
//! (`r m f` equations in `r m` unknowns; only the rows `keep` of every column of `θ` may be
//! unknown, the others are zero). Forming `T` costs `r² m² f` values and its QR or SVD
//! `O(r³ m³ f)`, which dominates wide MIMO identification.
//!
//! # Normal equations from the Kronecker structure
//!
//! With `G = L11 L11ᵀ` (`m f` square) and the `f²` products `N_jᵀ N_k`,
//!
//! ```text
//!   TᵀT (block q1, q2) = Σ_{j,k} G(j m + q1, k m + q2) · N_jᵀ N_k      (r × r blocks, q = 0 … m−1)
//!   Tᵀ vec E₁ (block q) = Σ_j N_jᵀ W(:, j m + q),   W = E₁ L11ᵀ,
//! ```
//!
//! `O(f² m² r²)` for the matrix instead of `O(r³ m³ f)` for a factorisation of `T`, then a
//! Cholesky solve of size `r m`. The normal equations square the condition number, so they are
//! used only where that costs no accuracy that matters: when `cond(T)² = λ_max/λ_min(TᵀT) ≤ 1e10`
//! (exact eigenvalues up to 1000 unknowns, power and inverse iteration beyond)
//! (at most six digits lost, far below the statistical error of a subspace estimate, and the
//! threshold of the R factor's own Cholesky path in spirit). Otherwise, or when `TᵀT` is
//! singular, `T` is formed and solved through its SVD with the rank tolerance `1e-13`, as before;
//! that is also how a rank deficiency is found and reported.

use super::IdentifyError;
use super::linalg::{Lstsq, lstsq};
use faer::linalg::solvers::{Llt, Solve};
use faer::{Mat, MatRef, Side};
use std::ops::Range;

/// Above this `λ_max/λ_min` of `TᵀT` (`cond(T)²`) the dense SVD of `T` is used instead.
pub const NORMAL_CONDITION_MAX: f64 = 1e10;

/// One instance of the problem of the [module documentation](self).
pub struct KronLstsq<'a> {
    /// `N_0 … N_{f−1}`, each `r × r`.
    pub blocks: &'a [Mat<f64>],
    /// `L11`, `m f × m f` (only its lower triangle is read as nonzero).
    pub l11: MatRef<'a, f64>,
    /// `E₁`, `r × m f`.
    pub target: MatRef<'a, f64>,
    /// The rows of each column of `θ` that are unknown (the rest are zero).
    pub keep: Range<usize>,
}

/// Which way the problem was solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KronPath {
    /// Normal equations formed blockwise, Cholesky.
    Normal,
    /// `T` formed, thin SVD.
    Dense,
}

/// `θ` (`r × m`), the condition number of `T` restricted to the unknowns, its numerical rank
/// (full on the normal path) and the path taken.
pub struct KronSolution {
    pub theta: Mat<f64>,
    pub condition: f64,
    pub rank: usize,
    /// Read by the tests.
    #[cfg_attr(not(test), allow(dead_code))]
    pub path: KronPath,
}

impl KronLstsq<'_> {
    fn sizes(&self) -> (usize, usize, usize) {
        let r = self.target.nrows();
        let f = self.blocks.len();
        let m = self.l11.nrows() / f.max(1);
        (r, m, f)
    }

    /// Solves by the normal equations where they are well enough conditioned, else densely.
    pub fn solve(&self, what: &str) -> Result<KronSolution, IdentifyError> {
        match self.solve_normal(what)? {
            Some(s) => Ok(s),
            None => self.solve_dense(what),
        }
    }

    /// The unknown `(q, row)` of `θ` at position `i` of the unknown vector (column by column).
    fn unknown(&self, i: usize) -> (usize, usize) {
        let per = self.keep.len();
        (i / per, self.keep.start + i % per)
    }

    /// The normal-equation path; `None` when `TᵀT` is too ill-conditioned for it.
    pub fn solve_normal(&self, what: &str) -> Result<Option<KronSolution>, IdentifyError> {
        let (r, m, f) = self.sizes();
        let per = self.keep.len();
        let p = per * m;
        if p == 0 {
            return Ok(None);
        }
        // N_jᵀ N_k restricted to the kept rows of θ (columns of N), and G = L11 L11ᵀ.
        let kept: Vec<Mat<f64>> =
            self.blocks.iter().map(|nj| nj.as_ref().subcols(self.keep.start, per).to_owned()).collect();
        let products: Vec<Vec<Mat<f64>>> =
            (0..f).map(|j| (0..f).map(|k| kept[j].transpose() * &kept[k]).collect()).collect();
        let l11 = lower_triangle(self.l11);
        let gram = &l11 * l11.transpose();
        let mut normal = Mat::<f64>::zeros(p, p);
        for q1 in 0..m {
            for q2 in q1..m {
                let mut acc = Mat::<f64>::zeros(per, per);
                for (j, row) in products.iter().enumerate() {
                    for (k, njk) in row.iter().enumerate() {
                        let g = gram[(j * m + q1, k * m + q2)];
                        if g != 0.0 {
                            acc += g * njk;
                        }
                    }
                }
                normal.as_mut().submatrix_mut(q1 * per, q2 * per, per, per).copy_from(&acc);
                if q2 > q1 {
                    normal.as_mut().submatrix_mut(q2 * per, q1 * per, per, per).copy_from(acc.transpose());
                }
            }
        }
        let w = self.target * l11.transpose();
        let mut rhs = Mat::<f64>::zeros(p, 1);
        for q in 0..m {
            let mut acc = Mat::<f64>::zeros(per, 1);
            for (j, nj) in kept.iter().enumerate() {
                acc += nj.transpose() * w.as_ref().subcols(j * m + q, 1);
            }
            rhs.as_mut().submatrix_mut(q * per, 0, per, 1).copy_from(&acc);
        }

        // Jacobi scaling before the Cholesky solve: the columns of T may differ in size.
        let scale: Vec<f64> = (0..p).map(|i| normal[(i, i)].sqrt().recip()).collect();
        if scale.iter().any(|x| !x.is_finite()) {
            return Ok(None);
        }
        let scaled = Mat::from_fn(p, p, |i, j| normal[(i, j)] * scale[i] * scale[j]);
        let Ok(llt) = scaled.llt(Side::Lower) else { return Ok(None) };
        let Some((lo, hi)) = extreme_eigenvalues(&normal, &llt, &scale, what)? else { return Ok(None) };
        if !(hi > 0.0 && lo > 0.0 && hi / lo <= NORMAL_CONDITION_MAX && hi.is_finite()) {
            return Ok(None);
        }
        let srhs = Mat::from_fn(p, 1, |i, _| rhs[(i, 0)] * scale[i]);
        let z = llt.solve(&srhs);
        let mut theta = Mat::<f64>::zeros(r, m);
        for (i, sc) in scale.iter().enumerate() {
            let (q, row) = self.unknown(i);
            theta[(row, q)] = z[(i, 0)] * sc;
        }
        Ok(Some(KronSolution { theta, condition: (hi / lo).sqrt(), rank: p, path: KronPath::Normal }))
    }

    /// `T` formed (columns: the unknowns column by column) and solved through its thin SVD.
    pub fn solve_dense(&self, what: &str) -> Result<KronSolution, IdentifyError> {
        let (r, m, f) = self.sizes();
        let per = self.keep.len();
        let p = per * m;
        let mf = m * f;
        let mut design = Mat::<f64>::zeros(r * mf, p);
        for col in 0..p {
            let (q, row) = self.unknown(col);
            // Unit θ at (row, q): block j contributes N_j[:, row] L11(j m + q, :).
            for (j, nj) in self.blocks.iter().enumerate() {
                for cc in 0..=(j * m + q) {
                    let w = self.l11[(j * m + q, cc)];
                    if w == 0.0 {
                        continue;
                    }
                    for i in 0..r {
                        design[(cc * r + i, col)] += nj[(i, row)] * w;
                    }
                }
            }
        }
        let rhs = Mat::from_fn(r * mf, 1, |i, _| self.target[(i % r, i / r)]);
        let Lstsq { x, condition, rank } = lstsq(design.as_ref(), rhs.as_ref(), 1e-13, what)?;
        let mut theta = Mat::<f64>::zeros(r, m);
        for i in 0..p {
            let (q, row) = self.unknown(i);
            theta[(row, q)] = x[(i, 0)];
        }
        Ok(KronSolution { theta, condition, rank, path: KronPath::Dense })
    }
}

/// Up to this many unknowns the extreme eigenvalues of `TᵀT` are computed exactly (a
/// tridiagonalisation, `4p³/3`); beyond, by power and inverse iteration (`O(p²)` a step).
const EXACT_EIGENVALUES_MAX: usize = 1000;
/// Steps of the power and inverse iterations.
const ITERATIONS: usize = 60;

/// `(λ_min, λ_max)` of the normal matrix `N` (`None`: not positive). Large `N`: the Rayleigh
/// quotients of power iteration on `N` and inverse iteration through its Cholesky factor
/// (`N⁻¹ = S (S N S)⁻¹ S`, `S` the Jacobi scaling), from a fixed start, so deterministic. After
/// 60 steps every eigencomponent more than twice as far from the extreme is damped by `2⁻⁶⁰`, so
/// the estimate is within a small factor of the truth even without a gap — enough for the
/// threshold and the reported condition number.
fn extreme_eigenvalues(
    normal: &Mat<f64>,
    llt: &Llt<f64>,
    scale: &[f64],
    what: &str,
) -> Result<Option<(f64, f64)>, IdentifyError> {
    let p = normal.nrows();
    if p <= EXACT_EIGENVALUES_MAX {
        let eig = normal.self_adjoint_eigenvalues(Side::Lower).map_err(|e| {
            IdentifyError::Numerical(format!("eigenvalues of the normal equations for {what}: {e:?}"))
        })?;
        return Ok(eig.first().copied().zip(eig.last().copied()));
    }
    let start = || Mat::from_fn(p, 1, |i, _| 1.0 + (i % 7) as f64 / 7.0);
    let unit = |v: Mat<f64>| -> Option<Mat<f64>> {
        let norm = v.norm_l2();
        (norm > 0.0 && norm.is_finite()).then(|| v * (1.0 / norm))
    };
    let rayleigh = |v: &Mat<f64>, w: &Mat<f64>| (v.transpose() * w)[(0, 0)];
    let (mut v, mut hi) = (unit(start()), 0.0);
    for _ in 0..ITERATIONS {
        let Some(x) = v else { return Ok(None) };
        let w = normal * &x;
        hi = rayleigh(&x, &w);
        v = unit(w);
    }
    let inverse = |x: &Mat<f64>| -> Mat<f64> {
        let sx = Mat::from_fn(p, 1, |i, _| x[(i, 0)] * scale[i]);
        let y = llt.solve(&sx);
        Mat::from_fn(p, 1, |i, _| y[(i, 0)] * scale[i])
    };
    let (mut v, mut inv_lo) = (unit(start()), 0.0);
    for _ in 0..ITERATIONS {
        let Some(x) = v else { return Ok(None) };
        let w = inverse(&x);
        inv_lo = rayleigh(&x, &w);
        v = unit(w);
    }
    Ok((inv_lo > 0.0 && hi > 0.0).then(|| (1.0 / inv_lo, hi)))
}

/// The lower triangle of a square matrix (the strict upper part set to zero).
fn lower_triangle(a: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| if j <= i { a[(i, j)] } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pseudo_random(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    #[test]
    fn normal_equations_agree_with_the_dense_svd() {
        let mut s = 7u64;
        let (r, m, f) = (7, 3, 4);
        let blocks: Vec<Mat<f64>> =
            (0..f).map(|_| Mat::from_fn(r, r, |_, _| pseudo_random(&mut s))).collect();
        let l11 = Mat::from_fn(m * f, m * f, |i, j| {
            if j < i {
                pseudo_random(&mut s)
            } else if j == i {
                2.0 + pseudo_random(&mut s)
            } else {
                0.0
            }
        });
        let target = Mat::from_fn(r, m * f, |_, _| pseudo_random(&mut s));
        for keep in [0..r, 2..r, 0..4] {
            let problem =
                KronLstsq { blocks: &blocks, l11: l11.as_ref(), target: target.as_ref(), keep: keep.clone() };
            let normal = problem.solve_normal("test").unwrap().expect("well conditioned");
            let dense = problem.solve_dense("test").unwrap();
            assert_eq!(normal.path, KronPath::Normal);
            assert_eq!(dense.rank, keep.len() * m);
            let scale = dense.theta.norm_max();
            assert!((&normal.theta - &dense.theta).norm_max() <= 1e-12 * scale, "keep {keep:?}");
            assert!((normal.condition / dense.condition - 1.0).abs() < 1e-6);
        }
    }

    /// The iterative extreme eigenvalues agree with the exact ones on a normal matrix beyond the
    /// exact method's size.
    #[test]
    fn the_iterated_extreme_eigenvalues_are_close_to_the_exact_ones() {
        let mut s = 11u64;
        let p = EXACT_EIGENVALUES_MAX + 20;
        let t = Mat::from_fn(p + 400, p, |_, _| pseudo_random(&mut s));
        let normal = t.transpose() * &t;
        let scale: Vec<f64> = (0..p).map(|i| normal[(i, i)].sqrt().recip()).collect();
        let scaled = Mat::from_fn(p, p, |i, j| normal[(i, j)] * scale[i] * scale[j]);
        let llt = scaled.llt(Side::Lower).unwrap();
        let (lo, hi) = extreme_eigenvalues(&normal, &llt, &scale, "test").unwrap().unwrap();
        let exact = normal.self_adjoint_eigenvalues(Side::Lower).unwrap();
        let (elo, ehi) = (exact[0], exact[p - 1]);
        // A random Gram matrix has no gap at either end, the worst case: a fraction of a percent.
        assert!(hi <= ehi * (1.0 + 1e-9) && hi > 0.99 * ehi, "{hi} vs {ehi}");
        assert!(lo >= elo * (1.0 - 1e-9) && lo < 1.01 * elo, "{lo} vs {elo}");
    }

    #[test]
    fn a_rank_deficient_problem_takes_the_dense_path() {
        let (r, m, f) = (4, 2, 3);
        // Column 0 of every N_j is zero: θ's row 0 is not determined.
        let blocks: Vec<Mat<f64>> = (0..f)
            .map(|j| Mat::from_fn(r, r, |i, k| if k == 0 { 0.0 } else { (1 + i + 2 * k + j) as f64 % 5.0 }))
            .collect();
        let l11 = Mat::from_fn(m * f, m * f, |i, j| if j <= i { 1.0 + (i * j) as f64 % 3.0 } else { 0.0 });
        let target = Mat::from_fn(r, m * f, |i, j| (i + j) as f64);
        let problem = KronLstsq { blocks: &blocks, l11: l11.as_ref(), target: target.as_ref(), keep: 0..r };
        let sol = problem.solve("test").unwrap();
        assert_eq!(sol.path, KronPath::Dense);
        assert!(sol.rank < r * m);
    }
}
