//! Small dense helpers: least squares through the SVD (with a rank tolerance and the condition
//! number it saw), sub-blocks, Kronecker-free vectorisation.

use super::IdentifyError;
use faer::{Mat, MatRef};

/// The solution of `min ‖A X − B‖_F` through the thin SVD of `A`, discarding singular values below
/// `rtol · σ_max`, with the condition number `σ_max / σ_min` of `A` (infinite when rank deficient)
/// and its numerical rank.
pub struct Lstsq {
    pub x: Mat<f64>,
    pub condition: f64,
    pub rank: usize,
}

pub fn lstsq(a: MatRef<'_, f64>, b: MatRef<'_, f64>, rtol: f64, what: &str) -> Result<Lstsq, IdentifyError> {
    let (nr, nc) = (a.nrows(), a.ncols());
    if nc == 0 {
        return Ok(Lstsq { x: Mat::zeros(0, b.ncols()), condition: 1.0, rank: 0 });
    }
    if nr == 0 {
        return Ok(Lstsq { x: Mat::zeros(nc, b.ncols()), condition: f64::INFINITY, rank: 0 });
    }
    let svd = a
        .thin_svd()
        .map_err(|e| IdentifyError::Numerical(format!("SVD for {what} did not converge: {e:?}")))?;
    let s: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let smax = s.first().copied().unwrap_or(0.0);
    let smin = if s.len() < nc { 0.0 } else { s.last().copied().unwrap_or(0.0) };
    let condition = if smin > 0.0 { smax / smin } else { f64::INFINITY };
    let rank = s.iter().filter(|&&x| x > rtol * smax && x > 0.0).count();
    // X = V S⁻¹ Uᵀ B over the kept singular values.
    let utb = svd.U().subcols(0, rank).transpose() * b;
    let scaled = Mat::from_fn(rank, b.ncols(), |i, j| utb[(i, j)] / s[i]);
    let x = svd.V().subcols(0, rank) * &scaled;
    Ok(Lstsq { x, condition, rank })
}

/// Singular values (nonincreasing).
pub fn singular_values(a: MatRef<'_, f64>, what: &str) -> Result<Vec<f64>, IdentifyError> {
    if a.nrows() == 0 || a.ncols() == 0 {
        return Ok(Vec::new());
    }
    a.singular_values()
        .map_err(|e| IdentifyError::Numerical(format!("SVD for {what} did not converge: {e:?}")))
}

/// An owned copy of a block.
pub fn block(a: MatRef<'_, f64>, r0: usize, c0: usize, nr: usize, nc: usize) -> Mat<f64> {
    a.submatrix(r0, c0, nr, nc).to_owned()
}

/// Stacks matrices with the same number of columns.
pub fn vstack(parts: &[MatRef<'_, f64>]) -> Mat<f64> {
    let nc = parts.first().map_or(0, |p| p.ncols());
    let nr: usize = parts.iter().map(|p| p.nrows()).sum();
    let mut out = Mat::zeros(nr, nc);
    let mut r = 0;
    for p in parts {
        out.submatrix_mut(r, 0, p.nrows(), nc).copy_from(*p);
        r += p.nrows();
    }
    out
}

/// Column-major vectorisation `vec(A)` (the dense reference of the B, D least squares).
#[cfg(test)]
pub fn vec_of(a: MatRef<'_, f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(a.nrows() * a.ncols());
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            v.push(a[(i, j)]);
        }
    }
    v
}
