//! The weighted projection whose SVD reveals the order and the extended observability matrix.
//!
//! With `L = Rᵀ` partitioned by the data rows `[U_f; W_p; Y_f]` (`W_p = [U_p; Y_p]`):
//!
//! ```text
//!   U_f = L11 Q1ᵀ
//!   W_p = L21 Q1ᵀ + L22 Q2ᵀ
//!   Y_f = L31 Q1ᵀ + L32 Q2ᵀ + L33 Q3ᵀ
//! ```
//!
//! `Q2ᵀ` spans the part of the past that the future inputs do not explain, so
//! `Y_f Π_{U_f⊥}` restricted to that part is `L32 Q2ᵀ`, and the oblique projection of `Y_f` along
//! `U_f` onto `W_p` is `O = L32 L22⁺ W_p`. Then (Van Overschee & De Moor's unifying theorem)
//! the order and `Γ_f` come from the SVD of `W1 O W2`:
//!
//! | method | `W1` | `W2` | matrix decomposed (coordinates) |
//! |---|---|---|---|
//! | MOESP (SLICOT METH='M') | `I` | `Π_{U_f⊥}` | `L32` (`l f × (m+l) p`) |
//! | PI-MOESP | `I` | `Π_{U_f⊥}`, instruments `U_p` only | the first `m p` columns of `L32` |
//! | N4SID | `I` | `I` | `[L32 L22⁺ L21, L32 L22⁺ L22]` (`l f × (2m+l)·…`) |
//! | CVA | `(Y_f Π_{U_f⊥} Y_fᵀ)^{−1/2}` | `Π_{U_f⊥}` | `W1 L32`, `W1⁻² = L32 L32ᵀ + L33 L33ᵀ` |
//!
//! PI-MOESP (Verhaegen 1992) keeps only the columns of `L32` that belong to `U_p`: because `U_p`
//! comes before `Y_p` in the factorisation, those columns are the part of `Y_f` that the past
//! *inputs* explain, and none of it is noise, whatever its colour, as long as the noise is
//! independent of the input. So `A` carries only the input-driven dynamics: an output-error
//! estimate. PO-MOESP (past outputs too) also sees noise with dynamics of its own (a resonance of
//! the test stand, nonlinear distortion) and spends states on it; its estimate is more efficient
//! when the noise is white, PI-MOESP's is the one to reduce when it is not.
//!
//! For MOESP the matrix is SLICOT IB01ND's `[R_24; R_34]ᵀ`, so the singular values are SLICOT's.
//! For CVA they are the canonical correlations between future outputs and the past (both with
//! the future inputs removed), numbers in `[0, 1]`. In every case `Γ_f = W1⁻¹ U₁ S₁^{1/2}`.
//!
//! # N4SID against the textbook, and where it trails MOESP
//!
//! Step by step against Van Overschee & De Moor (1996), ch. 4: the oblique projection
//! `O_i = Y_f /_{U_f} W_p` is `L32 L22⁺ [L21 L22] [Q1; Q2]ᵀ` (their eq. 4.23 with the LQ factor of
//! §6.1), and since `Q` is orthonormal the SVD of `O_i` is that of `[L32 L22⁺ L21, L32 L22⁺ L22]`,
//! which is what is decomposed here (`W1 = W2 = I`, their Table 4.1 row "N4SID"). `Γ_f = U₁ S₁^{1/2}`
//! (eq. 4.28), and `A, C` and `B, D` then follow their robust Algorithm 3 (Fig. 4.8): `A, C` from
//! the shift of `Γ_f`, `B, D` by the structured least squares on the state sequences, the same
//! route as SLICOT's MOESP. On the DaISy sets in `data/`, on the literature's splits, with
//! `--order auto` both weightings give stable models and N4SID's validation fit is within 10 points
//! of MOESP's (dryer 88.8 against 86.9 %, CD player 76.8/73.7, glass furnace 70.5/67.7, evaporator
//! 53.6/46.2, robot arm 95.4/95.8; `tests/first_try.rs` checks it). At a fixed, too-low order two
//! gaps remain, and they have different causes:
//!
//! - **`B, D`** (CD player arm at order 4: 13 and −91 % against 56 and 72 %). `A, C` are sound —
//!   with `B, D` by simulation error (`--bd simulation-error`) N4SID scores 65/74 against 66/75 —
//!   but the structured least squares builds its regressors from `Γ_f`'s block rows rather than
//!   from powers of `A`, and an unweighted `Γ_f` of an under-modelled system is far from shift
//!   invariant. `--bd simulation-error` closes this gap on every set.
//! - **`A, C`** (robot arm at orders 2 and 4: 9 and 74 % against 73 and 95 %, with simulation-error
//!   `B, D`). Its input is a periodic sine sweep: the input block `[U_f; U_p]` has condition number
//!   1.7·10⁶ at horizon 20, so `L22⁺` amplifies the directions of the past that the future inputs
//!   almost explain, and the unweighted projection spends its leading singular vectors on them.
//!   At order 4 it misses the 0.058 cycles/sample mode and puts two real poles there. MOESP's
//!   `W2 = Π_{U_f⊥}` drops exactly that part (it decomposes `L32`, not `L32 L22⁺ L21`). This is
//!   the known sensitivity of the unweighted oblique projection to coloured inputs (Chiuso and
//!   Picci 2004), not an error of the implementation; at the order `--order auto` picks (7) the
//!   gap is gone.

use super::hankel::RFactor;
use super::linalg::{block, lstsq};
use super::{IdentifyError, Method};
use faer::{Mat, Side};

/// The SVD of the weighted projection.
pub struct WeightedProjection {
    /// All singular values of the weighted matrix (at most `l f`).
    pub singular_values: Vec<f64>,
    /// Left singular vectors (`l f × r`).
    u: Mat<f64>,
    /// `W1⁻¹` (CVA), `None` for the identity.
    w1_inverse: Option<Mat<f64>>,
    /// Rows × columns of the matrix that was decomposed.
    pub matrix_size: (usize, usize),
    /// The weighting, in words.
    pub description: String,
}

/// Row offsets of the blocks `U_f, U_p, Y_p, Y_f` in `L` and their sizes.
#[derive(Clone, Copy, Debug)]
pub struct Blocks {
    pub mf: usize,
    pub mp: usize,
    pub lp: usize,
    pub lf: usize,
}

impl Blocks {
    pub fn new(m: usize, l: usize, past: usize, future: usize) -> Self {
        Self { mf: m * future, mp: m * past, lp: l * past, lf: l * future }
    }
    /// Start of `Y_f` (= rows of `[U_f; W_p]`).
    pub fn k(&self) -> usize {
        self.mf + self.mp + self.lp
    }
    pub fn total(&self) -> usize {
        self.k() + self.lf
    }
}

pub fn weighted_projection(
    rf: &RFactor,
    blocks: Blocks,
    method: Method,
) -> Result<WeightedProjection, IdentifyError> {
    let l = rf.lower.as_ref();
    let (mf, k, lf) = (blocks.mf, blocks.k(), blocks.lf);
    let wp = k - mf;
    let l32 = block(l, k, mf, lf, wp);
    let (matrix, w1_inverse, description) = match method {
        Method::Moesp => (
            l32,
            None,
            "MOESP (past inputs and outputs as instruments, SLICOT METH='M'): W1 = I, W2 = Π⊥(U_f); \
             the SVD is of L32, the part of the future outputs Y_f that is explained by the past W_p = [U_p; Y_p] \
             once the future inputs U_f are projected out"
                .to_string(),
        ),
        Method::PiMoesp => (
            block(l, k, mf, lf, blocks.mp),
            None,
            "PI-MOESP (past inputs only as instruments, Verhaegen 1992): W1 = I, W2 = Π⊥(U_f) restricted to U_p; \
             the SVD is of the first m·p columns of L32, the part of the future outputs Y_f that the past inputs U_p \
             explain once the future inputs U_f are projected out. Output noise of any colour is uncorrelated with \
             U_p, so only the input-driven (deterministic) dynamics stand above the noise floor"
                .to_string(),
        ),
        Method::N4sid => {
            let l21 = block(l, mf, 0, wp, mf);
            let l22 = block(l, mf, mf, wp, wp);
            // X = L32 L22⁺ (solve X L22 = L32, i.e. L22ᵀ Xᵀ = L32ᵀ).
            let xt = lstsq(l22.transpose(), l32.transpose(), 1e-12, "the N4SID oblique projection")?.x;
            let x = xt.transpose().to_owned();
            let mut o = Mat::zeros(lf, k);
            o.submatrix_mut(0, 0, lf, mf).copy_from(&x * &l21);
            o.submatrix_mut(0, mf, lf, wp).copy_from(&x * &l22);
            (
                o,
                None,
                "N4SID: W1 = I, W2 = I; the SVD is of the oblique projection O = Y_f /_{U_f} W_p = L32 L22⁺ W_p \
                 of the future outputs along the future inputs onto the past"
                    .to_string(),
            )
        }
        Method::Cva => {
            let l33 = block(l, k, k, lf, lf);
            let sigma = &l32 * l32.transpose() + &l33 * l33.transpose();
            let evd = sigma
                .self_adjoint_eigen(Side::Lower)
                .map_err(|e| IdentifyError::Numerical(format!("CVA weighting: eigen-decomposition failed: {e:?}")))?;
            let lam: Vec<f64> = evd.S().column_vector().iter().copied().collect();
            let v = evd.U().to_owned();
            let top = lam.iter().cloned().fold(0.0, f64::max);
            // A floor keeps the weighting finite for (nearly) noise-free data, where Y_f Π⊥ has rank n.
            let floor = top * 1e-12 * lf as f64;
            let root = |p: f64| Mat::from_fn(lf, lf, |i, j| (0..lf).map(|q| v[(i, q)] * (lam[q].max(0.0) + floor).powf(p) * v[(j, q)]).sum());
            let w1 = root(-0.5);
            (
                &w1 * &l32,
                Some(root(0.5)),
                "CVA (canonical variate analysis): W1 = (Y_f Π⊥(U_f) Y_fᵀ)^(-1/2), W2 = Π⊥(U_f); \
                 the singular values are the canonical correlations between the future outputs and the past"
                    .to_string(),
            )
        }
    };
    let svd = matrix.thin_svd().map_err(|e| {
        IdentifyError::Numerical(format!("SVD of the weighted projection did not converge: {e:?}"))
    })?;
    let singular_values: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    Ok(WeightedProjection {
        singular_values,
        u: svd.U().to_owned(),
        w1_inverse,
        matrix_size: (matrix.nrows(), matrix.ncols()),
        description,
    })
}

impl WeightedProjection {
    /// The extended observability matrix `Γ_f = W1⁻¹ U₁ S₁^{1/2}` (`l f × n`).
    pub fn observability(&self, n: usize) -> Mat<f64> {
        let lf = self.u.nrows();
        let g = Mat::from_fn(lf, n, |i, j| self.u[(i, j)] * self.singular_values[j].sqrt());
        match &self.w1_inverse {
            Some(w) => w * &g,
            None => g,
        }
    }
}
