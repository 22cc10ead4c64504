//! Least-squares estimate of the initial state.
//!
//! For a discrete model the output is the sum of the zero-state response and the free response,
//! `y[k] = y₀[k] + C A^k x0`. Stacking the `N` samples,
//!
//! ```text
//! r = y − y₀ = Γ_N x0,      Γ_N = [C; C A; C A²; …; C A^{N−1}]   (N·p × n)
//! ```
//!
//! and `x0` is the least-squares solution. `Γ_N` is never formed: its rows `C A^k` are generated
//! by `M_{k+1} = M_k A` in blocks of rows, and each block is folded into the `(n+1) × (n+1)`
//! triangular factor of the augmented matrix `[Γ | r]` by a QR factorisation of
//! `[R_prev; block]` (a row-blocked, or "updating", QR: the triangular factor of a stacked matrix
//! is the triangular factor of the stacked triangular factors). At the end `R x0 = z` is solved
//! through the SVD of the `n × n` factor `R`, with singular values below `1e-12 σ_max` dropped, so
//! an unobservable model gives the minimum-norm `x0`. Memory is `O(n²)` beyond the data.
//!
//! For a stable `A` the rows `C A^k` decay geometrically; once `n` consecutive blocks are below
//! `1e-20` of the largest row seen, later rows (which by Cayley–Hamilton are combinations of the
//! last `n`) cannot change the solution in double precision and the loop stops early.

use super::ValidateError;
use crate::data::Experiment;
use faer::Mat;
use lti::StateSpace;

/// Rows of `Γ` folded into the factor at a time.
const BLOCK_SAMPLES: usize = 128;

/// Estimates `x0` of a discrete model from one experiment by least squares on
/// `y − y_sim(x0 = 0) = Γ_N x0`. See the module documentation.
pub fn estimate_initial_state(sys: &StateSpace, exp: &Experiment) -> Result<Vec<f64>, ValidateError> {
    super::check_model_and_data(sys, exp)?;
    let n = sys.order();
    if n == 0 {
        return Ok(Vec::new());
    }
    let zero_state = sys.simulate(exp.u.as_ref(), None)?;
    let residual = &exp.y - &zero_state;
    Ok(least_squares_free_response(sys, &residual))
}

/// The least-squares `x0` of `r[k] = C A^k x0` (`r`: `N × p`).
pub(super) fn least_squares_free_response(sys: &StateSpace, r: &Mat<f64>) -> Vec<f64> {
    let (a, c) = (sys.a(), sys.c());
    let (n, p, nsamp) = (sys.order(), sys.n_outputs(), r.nrows());
    // Triangular factor of [Γ | r] so far.
    let mut factor: Mat<f64> = Mat::zeros(n + 1, n + 1);
    let mut power: Mat<f64> = c.clone(); // C A^k
    let mut largest = 0.0f64;
    let mut tiny_run = 0usize;
    let mut k = 0usize;
    while k < nsamp {
        let samples = BLOCK_SAMPLES.min(nsamp - k);
        let mut stacked = Mat::<f64>::zeros(n + 1 + samples * p, n + 1);
        stacked.as_mut().subrows_mut(0, n + 1).copy_from(&factor);
        let mut block_norm = 0.0f64;
        for s in 0..samples {
            for i in 0..p {
                let row = n + 1 + s * p + i;
                for j in 0..n {
                    stacked[(row, j)] = power[(i, j)];
                }
                stacked[(row, n)] = r[(k + s, i)];
            }
            block_norm = block_norm.max(power.norm_l2());
            power = &power * a;
        }
        factor = stacked.qr().thin_R().to_owned();
        k += samples;
        largest = largest.max(block_norm);
        tiny_run = if block_norm <= 1e-20 * largest { tiny_run + 1 } else { 0 };
        if tiny_run * BLOCK_SAMPLES >= n.max(1) {
            break;
        }
    }
    // faer's SVD does not converge only on non-finite input, which the model and data exclude.
    solve_triangular_least_squares(factor.as_ref(), n).unwrap_or_else(|| vec![0.0; n])
}

/// Minimum-norm solution of `R x = z` from the factor `[R z; …]` (its first `n` rows, `R` the
/// `n × n` block, `z` column `n`), through the SVD of `R`, singular values below `10⁻¹²` of the
/// largest dropped; `None` when the SVD does not converge (only on non-finite input). Shared with
/// the Levenberg–Marquardt step ([`crate::refine::lm::linear_least_squares`]).
pub(crate) fn solve_triangular_least_squares(factor: faer::MatRef<'_, f64>, n: usize) -> Option<Vec<f64>> {
    let rmat = factor.submatrix(0, 0, n, n).to_owned();
    let svd = rmat.thin_svd().ok()?;
    let (u, v, s) = (svd.U(), svd.V(), svd.S().column_vector());
    let smax = if n > 0 { s[0] } else { 0.0 };
    let mut x = vec![0.0; n];
    for q in 0..n {
        if s[q] <= 1e-12 * smax || s[q] == 0.0 {
            continue;
        }
        let coef: f64 = (0..n).map(|i| u[(i, q)] * factor[(i, n)]).sum::<f64>() / s[q];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += v[(i, q)] * coef;
        }
    }
    Some(x)
}
