//! The system matrices from `Γ_f` and the `R` factor: `A, C` by shift invariance, `B, D` and the
//! noise covariances by the least-squares problem on the state sequences (all on `L = Rᵀ`, no
//! pass over the data), `x0` and, optionally, `B, D, x0` by simulation-error least squares (one
//! pass over each experiment).

use super::IdentifyError;
use super::hankel::RFactor;
use super::kron_lstsq::KronLstsq;
use super::linalg::{Lstsq, block, lstsq, vstack};
use super::weights::Blocks;
use crate::data::Experiment;
use faer::{Mat, MatRef, Side, c64};

/// `A, C` and the condition number of the shift-invariance least-squares problem.
pub struct AcEstimate {
    pub a: Mat<f64>,
    pub c: Mat<f64>,
    pub condition: f64,
}

/// `C = Γ(1:l, :)`, `A = Γ_↑⁺ Γ_↓` (`Γ_↑`: the first `l(f−1)` rows, `Γ_↓`: the last).
/// With `stable`, the shift equation is augmented by a zero block, `Γ A = [Γ_↓; 0]`
/// (Maciejowski 1995), whose solution is always stable.
pub fn a_c_from_observability(
    gamma: MatRef<'_, f64>,
    l: usize,
    stable: bool,
) -> Result<AcEstimate, IdentifyError> {
    let (lf, n) = (gamma.nrows(), gamma.ncols());
    let c = block(gamma, 0, 0, l, n);
    let down = block(gamma, l, 0, lf - l, n);
    let Lstsq { x: a, condition, rank } = if stable {
        let rhs = vstack(&[down.as_ref(), Mat::<f64>::zeros(l, n).as_ref()]);
        lstsq(gamma, rhs.as_ref(), 1e-13, "A from the augmented shift equation")?
    } else {
        let up = block(gamma, 0, 0, lf - l, n);
        lstsq(up.as_ref(), down.as_ref(), 1e-13, "A from the shift invariance of Γ")?
    };
    if rank < n {
        return Err(IdentifyError::Numerical(format!(
            "the upper part of the extended observability matrix has rank {rank} < n = {n} \
             (condition {condition:.2e}): the horizon is too short or the order too high for these data"
        )));
    }
    Ok(AcEstimate { a, c, condition })
}

/// `B, D` and the noise covariances.
pub struct BdEstimate {
    pub b: Mat<f64>,
    pub d: Mat<f64>,
    pub condition: f64,
    /// `[Q S; Sᵀ R]`, `(n+l) × (n+l)`, from the residuals divided by the number of samples.
    pub covariance: Mat<f64>,
}

#[cfg(test)]
/// The block lower-triangular Toeplitz matrix `H_f` (`l f × m f`) of Markov parameters
/// `D, CB, CAB, …`.
fn toeplitz(a: &Mat<f64>, b: &Mat<f64>, c: &Mat<f64>, d: &Mat<f64>, f: usize) -> Mat<f64> {
    let (l, m) = (c.nrows(), b.ncols());
    let mut markov = Vec::with_capacity(f);
    markov.push(d.clone());
    let mut cak = c.clone();
    for _ in 1..f {
        markov.push(&cak * b);
        cak = &cak * a;
    }
    let mut h = Mat::zeros(l * f, m * f);
    for i in 0..f {
        for j in 0..=i {
            h.submatrix_mut(i * l, j * m, l, m).copy_from(&markov[i - j]);
        }
    }
    h
}

/// What both `B, D` estimates take: the R factor and its block sizes, the observability matrix
/// from the SVD, the `A, C` found from it, the input count, whether `D` is estimated, and the
/// samples behind the R factor (for the covariances `ρρᵀ/N`).
#[derive(Clone, Copy)]
pub struct BdProblem<'a> {
    /// The R factor of the data.
    pub rf: &'a RFactor,
    /// Its block sizes.
    pub blocks: Blocks,
    /// `Γ_f` from the SVD (`l f × n`).
    pub gamma: MatRef<'a, f64>,
    /// `A` (`n × n`).
    pub a: &'a Mat<f64>,
    /// `C` (`l × n`).
    pub c: &'a Mat<f64>,
    /// Inputs `m`.
    pub m: usize,
    /// Whether `D` is estimated (`false`: `D = 0`).
    pub feedthrough: bool,
    /// Samples over all experiments.
    pub samples: usize,
}

/// `B, D` (and the residual covariances) given `A, C, Γ_f` from the state-sequence equation of
/// Van Overschee & De Moor (N4SID, as SLICOT IB01PD with METH='N'):
///
/// ```text
///   [Γ_{f−1}⁺ Z_{i+1}; Y_{i|i}] = [A; C] Γ_f⁺ Z_i + 𝒦(B, D) U_f + ρ,
///   𝒦 = [[B, Γ_{f−1}⁺ H_{f−1}] − A Γ_f⁺ H_f;  [D, 0] − C Γ_f⁺ H_f],
/// ```
///
/// where `Z_i = Y_f / [W_p; U_f]`, `Z_{i+1} = Y_f⁻ / [W_p⁺; U_f⁻]` (the window moved one step),
/// and `𝒦` is linear in `(B, D)`. On `L` the projections are truncations: `Z_i` keeps the first `k`
/// coordinates of the `Y_f` rows, `Z_{i+1}` the first `k + l` of the `Y_f⁻` rows.
pub fn b_d_from_states(problem: &BdProblem<'_>) -> Result<BdEstimate, IdentifyError> {
    b_d_from_states_by(problem, false)
}

/// The state equations' regression that both `B, D` solvers work on: `Γ⁺` and `Γ_{f−1}⁺`, the
/// residual `E = [X_{i+1}; Y_{i|i}] − [A; C] X_i` of the state sequences on the `R` factor, and
/// `L11`, the future inputs' block.
struct StateRegression {
    pinv_g: Mat<f64>,
    pinv_gu: Mat<f64>,
    e: Mat<f64>,
    l11: Mat<f64>,
}

impl StateRegression {
    fn of(problem: &BdProblem<'_>) -> Result<StateRegression, IdentifyError> {
        let BdProblem { rf, blocks, gamma, a, c, .. } = *problem;
        let lo = rf.lower.as_ref();
        let (mf, k, lf, total) = (blocks.mf, blocks.k(), blocks.lf, blocks.total());
        let (n, l) = (a.nrows(), c.nrows());
        let mut zi = Mat::zeros(lf, total);
        zi.submatrix_mut(0, 0, lf, k).copy_from(lo.submatrix(k, 0, lf, k));
        let mut zi1 = Mat::zeros(lf - l, total);
        zi1.submatrix_mut(0, 0, lf - l, k + l).copy_from(lo.submatrix(k + l, 0, lf - l, k + l));
        let gamma_up = block(gamma, 0, 0, lf - l, n);
        let xi = lstsq(gamma, zi.as_ref(), 1e-13, "the state sequence X_i = Γ⁺ Z_i")?.x;
        let xi1 = lstsq(gamma_up.as_ref(), zi1.as_ref(), 1e-13, "the state sequence X_{i+1}")?.x;
        let pinv_g = lstsq(gamma, Mat::<f64>::identity(lf, lf).as_ref(), 1e-13, "Γ⁺")?.x;
        let pinv_gu =
            lstsq(gamma_up.as_ref(), Mat::<f64>::identity(lf - l, lf - l).as_ref(), 1e-13, "Γ_{f-1}⁺")?.x;
        let yii = block(lo, k, 0, l, total);
        let ac = vstack(&[a.as_ref(), c.as_ref()]);
        let lhs = vstack(&[xi1.as_ref(), yii.as_ref()]);
        let e = &lhs - &ac * &xi;
        let l11 = block(lo, 0, 0, mf, mf);
        Ok(StateRegression { pinv_g, pinv_gu, e, l11 })
    }
}

/// `[Q S; Sᵀ Ry] = ρ ρᵀ / N`, `ρ` the residual `e` less `fitted` on its first columns.
fn residual_covariance(e: &Mat<f64>, fitted: &Mat<f64>, samples: usize) -> Mat<f64> {
    let mut rho = e.clone();
    for i in 0..fitted.nrows() {
        for j in 0..fitted.ncols() {
            rho[(i, j)] -= fitted[(i, j)];
        }
    }
    // Divided by the number of samples, as SLICOT IB01BD (NSMPL = NSMP), not by the J columns.
    (&rho * rho.transpose()) * (1.0 / samples as f64)
}

/// [`b_d_from_states`]; `dense` forces the dense SVD of the least-squares matrix (for tests).
///
/// # The blocks of the least-squares problem
///
/// Block column `j` of `𝒦` is linear in `θ = [B; D]`: with `P_i` (`n × l`) the block columns of
/// `Γ_f⁺`, `M_i` those of `Γ_{f−1}⁺`, and the Markov parameters `D, C A^{k−1} B` of `H_f`,
///
/// ```text
///   Γ_f⁺ H_f (block j)       = P_j D + Σ_{k=1}^{f−1−j} P_{j+k} C A^{k−1} B  =: G^D_j D + G^B_j B,
///   Γ_{f−1}⁺ H_{f−1} (j − 1) = M_{j−1} D + Σ_{k=1}^{f−1−j} M_{j−1+k} C A^{k−1} B =: U^D_j D + U^B_j B,
///   𝒦_j = N_j θ,   N_j = [ [j=0] I + U^B_j − A G^B_j ,  U^D_j − A G^D_j ;
///                          −C G^B_j ,                  [j=0] I − C G^D_j ]      ((n+l) × (n+l)),
/// ```
///
/// (`U_0 = 0`), so `E₁ − 𝒦 L11 = E₁ − Σ_j N_j θ L11_j`, the problem [`KronLstsq`] solves.
pub(crate) fn b_d_from_states_by(problem: &BdProblem<'_>, dense: bool) -> Result<BdEstimate, IdentifyError> {
    let BdProblem { blocks, a, c, m, feedthrough, samples, .. } = *problem;
    let mf = blocks.mf;
    let (n, l) = (a.nrows(), c.nrows());
    let f = blocks.lf / l;
    let StateRegression { pinv_g, pinv_gu, e, l11 } = StateRegression::of(problem)?;

    // C A^k, k = 0 … f−2.
    let mut powers = Vec::with_capacity(f);
    let mut cak = c.clone();
    for _ in 0..f.saturating_sub(1) {
        let next = &cak * a;
        powers.push(std::mem::replace(&mut cak, next));
    }
    let p_blk = |i: usize| pinv_g.as_ref().subcols(i * l, l);
    let m_blk = |i: usize| pinv_gu.as_ref().subcols(i * l, l);
    let nblocks: Vec<Mat<f64>> = (0..f)
        .map(|j| {
            let mut gb = Mat::<f64>::zeros(n, n);
            for kk in 1..f - j {
                gb += p_blk(j + kk) * &powers[kk - 1];
            }
            let gd = p_blk(j).to_owned();
            let mut top_b = -(a * &gb);
            let mut top_d = -(a * &gd);
            if j == 0 {
                for i in 0..n {
                    top_b[(i, i)] += 1.0;
                }
            } else {
                top_d += m_blk(j - 1);
                for kk in 1..f - j {
                    top_b += m_blk(j - 1 + kk) * &powers[kk - 1];
                }
            }
            let bottom_b = -(c * &gb);
            let mut bottom_d = -(c * &gd);
            if j == 0 {
                for i in 0..l {
                    bottom_d[(i, i)] += 1.0;
                }
            }
            let mut nj = Mat::zeros(n + l, n + l);
            nj.submatrix_mut(0, 0, n, n).copy_from(&top_b);
            nj.submatrix_mut(0, n, n, l).copy_from(&top_d);
            nj.submatrix_mut(n, 0, l, n).copy_from(&bottom_b);
            nj.submatrix_mut(n, n, l, l).copy_from(&bottom_d);
            nj
        })
        .collect();

    let e1 = block(e.as_ref(), 0, 0, n + l, mf);
    let kron = KronLstsq {
        blocks: &nblocks,
        l11: l11.as_ref(),
        target: e1.as_ref(),
        keep: 0..if feedthrough { n + l } else { n },
    };
    let sol = if dense { kron.solve_dense("B and D")? } else { kron.solve("B and D")? };
    let n_theta = kron.keep.len() * m;
    if sol.rank < n_theta {
        return Err(IdentifyError::NotPersistentlyExciting(format!(
            "the least-squares problem for B and D has rank {} < {n_theta} unknowns (condition {:.2e}): \
             the future inputs do not excite every state",
            sol.rank, sol.condition
        )));
    }
    let b = block(sol.theta.as_ref(), 0, 0, n, m);
    let d = block(sol.theta.as_ref(), n, 0, l, m);
    // ρ = E − [N_0 θ, …, N_{f−1} θ] L11 on the first m f coordinates, E beyond them.
    let mut kmat = Mat::<f64>::zeros(n + l, mf);
    for (j, nj) in nblocks.iter().enumerate() {
        kmat.submatrix_mut(0, j * m, n + l, m).copy_from(nj * &sol.theta);
    }
    let covariance = residual_covariance(&e, &(kmat * &l11), samples);
    Ok(BdEstimate { b, d, condition: sol.condition, covariance })
}

/// `B, D` and the noise covariances as SLICOT's IB01BD with METH='C' computes them: `A, C` come
/// from MOESP (as everywhere in this module), then IB01PD's N4SID branch (METH='N', JOB='D')
/// gives `B, D` from the state sequences, and its covariance step gives `Q, Ry, S`.
///
/// # The state sequences on the `R` factor
///
/// With `H = L Qᵀ` every block row of the data is a row block of `L` in the orthonormal
/// coordinates `Qᵀ`. The future outputs `Y_f` (rows `k … k + lf` of `L`) truncated to their first
/// `k` coordinates are `Z_i = Y_f / [U_f; W_p]`, their projection on all the past and future
/// inputs and past outputs; the window shifted one step later gives `Z_{i+1}`, the last `l(f−1)`
/// rows of `Y_f` truncated to `k + l` coordinates (the row space now also holds `y_i`, the first
/// block row of `Y_f`). With `Γ` the extended observability matrix **in an orthonormal basis**
/// (SLICOT takes the left singular vectors `U₁`; this function takes the left singular vectors of
/// the given `Γ`, which span the same space, and maps the results back at the end) and
/// `Γ_↑` its first `l(f−1)` rows,
///
/// ```text
///   X_i = Γᵀ Z_i          (n × (k+l), zero beyond coordinate k),
///   X_{i+1} = Γ_↑⁺ Z_{i+1}  (n × (k+l)),
///   Y_{i|i} = rows k … k+l of L, first k + l coordinates.
/// ```
///
/// # Q, Ry, S: the residual of the unconstrained regression
///
/// The state equations read `[X_{i+1}; Y_{i|i}] = [A; C] X_i + 𝒦 U_f + ρ` with `U_f = [L11 0]` in
/// these coordinates. IB01PD solves this by least squares with `A, C` **and** `𝒦` free (`n + m f`
/// regressors, `k + l` observations per row), and takes the covariances from its residual:
/// `[Q S; Sᵀ Ry] = ρ ρᵀ / N` (`N` all samples). The residual is the projection of `[X_{i+1}; Y_{i|i}]`
/// onto the orthogonal complement of the rows of `[X_i; U_f]`, so it does not depend on the `A, C`
/// passed in.
///
/// # B, D: the structured least-squares problem
///
/// With the given `A, C`, the first `m f` coordinates of `E = [X_{i+1}; Y_{i|i}] − [A; C] X_i` are
/// what the future inputs must explain: `E₁ = 𝒦(B, D) L11`. The model part `𝒦` is linear in
/// `θ = [D; B]` (`(l+n) × m`). Writing `Γ⁺ = Γᵀ = [P_1 … P_f]` (`n × l` blocks),
/// `Γ_↑⁺ = [M_1 … M_{f−1}]`, and
///
/// ```text
///   𝒬 = [𝒬_1 … 𝒬_f] = [0  Γ_↑⁺; I_l  0] − [A; C] Γᵀ      ((n+l) × l f),
///   N_i = [ 𝒬_i ,  Σ_{j>i} 𝒬_j Γ_{j−i−1} ]                ((n+l) × (l+n)),
/// ```
///
/// where `Γ_q` is the `q`-th block row of `Γ_↑` (standing for `C A^q`: IB01PX uses the observability
/// matrix from the SVD, not powers of the estimated `A`), the `i`-th block column of `𝒦` is
/// `N_i θ`, and
///
/// ```text
///   min over θ  ‖ E₁ − [N_1 θ, …, N_f θ] L11 ‖_F      ((n+l) m f equations, (l+n) m unknowns),
/// ```
///
/// i.e. SLICOT's `T vec θ = vec K` with `T = Σ_i kron(L11(block i, :)ᵀ, N_i)` (IB01PX). The
/// least-squares weighting by `L11` and the basis of the states matter here (the problem is
/// overdetermined), which is why the basis is made orthonormal first: any orthogonal change of
/// basis leaves the residual norm, hence `D` and the Markov parameters, unchanged.
///
/// Without feedthrough the `D` columns are dropped (`D = 0` exactly), where SLICOT would solve
/// for both and discard `D`.
#[allow(clippy::too_many_arguments)]
pub fn b_d_n4sid(problem: &BdProblem<'_>) -> Result<BdEstimate, IdentifyError> {
    let BdProblem { rf, blocks, gamma, a, c, m, feedthrough, samples } = *problem;
    let lo = rf.lower.as_ref();
    let (mf, k, lf) = (blocks.mf, blocks.k(), blocks.lf);
    let (n, l) = (a.nrows(), c.nrows());
    let f = lf / l;
    let width = k + l;

    // Orthonormal basis: Γ = U Σ Vᵀ, Γ T = U with T = V Σ⁻¹; states x_u = T⁻¹ x = Σ Vᵀ x.
    let svd = gamma
        .thin_svd()
        .map_err(|e| IdentifyError::Numerical(format!("SVD of Γ for B and D did not converge: {e:?}")))?;
    let sig: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    if sig.last().is_none_or(|&s| s <= 1e-13 * sig[0]) {
        return Err(IdentifyError::Numerical(
            "the extended observability matrix is rank deficient: no state basis for B and D".into(),
        ));
    }
    let u = svd.U().to_owned();
    let v = svd.V().to_owned();
    let t = Mat::from_fn(n, n, |i, j| v[(i, j)] / sig[j]);
    let t_inv = Mat::from_fn(n, n, |i, j| sig[i] * v[(j, i)]);
    let a_u = &t_inv * a * &t;
    let c_u = c * &t;

    // State sequences and the one-step-ahead output row, all on k + l coordinates.
    let mut zi = Mat::zeros(lf, width);
    zi.submatrix_mut(0, 0, lf, k).copy_from(lo.submatrix(k, 0, lf, k));
    let zi1 = block(lo, k + l, 0, lf - l, width);
    let gamma_up = block(u.as_ref(), 0, 0, lf - l, n);
    let pinv_up = lstsq(gamma_up.as_ref(), Mat::<f64>::identity(lf - l, lf - l).as_ref(), 1e-13, "Γ_↑⁺")?;
    if pinv_up.rank < n {
        return Err(IdentifyError::Numerical(format!(
            "Γ_↑ has rank {} < n = {n} (condition {:.2e}): the horizon is too short for this order",
            pinv_up.rank, pinv_up.condition
        )));
    }
    let pinv_up = pinv_up.x;
    let xi = u.transpose() * &zi;
    let xi1 = &pinv_up * &zi1;
    let yii = block(lo, k, 0, l, width);
    let lhs = vstack(&[xi1.as_ref(), yii.as_ref()]);

    // Covariances: residual of [X_{i+1}; Y_{i|i}] regressed freely on [X_i; U_f].
    let mut uf = Mat::zeros(mf, width);
    uf.submatrix_mut(0, 0, mf, mf).copy_from(lo.submatrix(0, 0, mf, mf));
    let regressors = vstack(&[xi.as_ref(), uf.as_ref()]);
    let free = lstsq(regressors.transpose(), lhs.transpose(), 1e-13, "the covariance regression")?;
    let rho = &lhs - free.x.transpose() * &regressors;
    let cov_u = (&rho * rho.transpose()) * (1.0 / samples as f64);

    // The data side E₁ of the B, D problem.
    let ac = vstack(&[a_u.as_ref(), c_u.as_ref()]);
    let e = &lhs - &ac * &xi;
    let e1 = block(e.as_ref(), 0, 0, n + l, mf);

    // 𝒬 = [0 Γ_↑⁺; I 0] − [A; C] Γᵀ and the blocks N_i.
    let mut qcal = -(&ac * u.transpose());
    for j in 0..l {
        qcal[(n + j, j)] += 1.0;
    }
    for i in 0..n {
        for j in 0..lf - l {
            qcal[(i, l + j)] += pinv_up[(i, j)];
        }
    }
    let nblocks: Vec<Mat<f64>> = (0..f)
        .map(|i| {
            let mut ni = Mat::zeros(n + l, l + n);
            ni.submatrix_mut(0, 0, n + l, l).copy_from(qcal.as_ref().submatrix(0, i * l, n + l, l));
            let mut acc = Mat::<f64>::zeros(n + l, n);
            for j in i + 1..f {
                let q = j - i - 1;
                acc +=
                    qcal.as_ref().submatrix(0, j * l, n + l, l) * gamma_up.as_ref().submatrix(q * l, 0, l, n);
            }
            ni.submatrix_mut(0, l, n + l, n).copy_from(&acc);
            ni
        })
        .collect();

    // Unknowns: θ = [D; B] column by column; without feedthrough only the B rows.
    let first_row = if feedthrough { 0 } else { l };
    let l11 = block(lo, 0, 0, mf, mf);
    let kron = KronLstsq { blocks: &nblocks, l11: l11.as_ref(), target: e1.as_ref(), keep: first_row..l + n };
    let sol = kron.solve("B and D (N4SID)")?;
    let n_theta = kron.keep.len() * m;
    if sol.rank < n_theta {
        return Err(IdentifyError::NotPersistentlyExciting(format!(
            "the N4SID least-squares problem for B and D has rank {} < {n_theta} unknowns (condition {:.2e}): \
             the future inputs do not excite every state",
            sol.rank, sol.condition
        )));
    }
    let theta = sol.theta;
    let d = block(theta.as_ref(), 0, 0, l, m);
    let b_u = block(theta.as_ref(), l, 0, n, m);

    // Back to the basis of the given A, C: x = T x_u.
    let b = &t * &b_u;
    let mut tt = Mat::<f64>::zeros(n + l, n + l);
    tt.submatrix_mut(0, 0, n, n).copy_from(&t);
    for j in 0..l {
        tt[(n + j, n + j)] = 1.0;
    }
    let covariance = &tt * &cov_u * tt.transpose();
    Ok(BdEstimate { b, d, condition: sol.condition, covariance })
}

/// Symmetric part, eigenvalues clipped at zero (a covariance estimate must be semidefinite).
pub fn nearest_semidefinite(s: &Mat<f64>) -> Result<Mat<f64>, IdentifyError> {
    let n = s.nrows();
    let sym = Mat::from_fn(n, n, |i, j| 0.5 * (s[(i, j)] + s[(j, i)]));
    let evd = sym.self_adjoint_eigen(Side::Lower).map_err(|e| {
        IdentifyError::Numerical(format!("eigen-decomposition of a covariance failed: {e:?}"))
    })?;
    let lam: Vec<f64> = evd.S().column_vector().iter().map(|&x| x.max(0.0)).collect();
    let v = evd.U();
    Ok(Mat::from_fn(n, n, |i, j| (0..n).map(|q| v[(i, q)] * lam[q] * v[(j, q)]).sum()))
}

/// Initial state of each experiment by least squares, `y_k − ŷ_k(x0 = 0) = C A^k x0`, with the
/// condition number of each problem. The regressor rows `C A^k` are generated on the fly; rows
/// after `‖C A^k‖` has decayed below `1e-12 ‖C‖` cannot change `x0` and are skipped. For an
/// unstable `A` (a high-order estimate may have noise poles just outside the unit circle) the
/// rows grow instead; the fit stops once they exceed `1e6 ‖C‖`, before the free response and the
/// simulated state overflow, so `x0` is fitted on the stretch where the model is still usable.
pub fn initial_states(
    experiments: &[Experiment],
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    d: &Mat<f64>,
) -> Result<(Vec<Vec<f64>>, Vec<f64>), IdentifyError> {
    let (n, m, l) = (a.nrows(), b.ncols(), c.nrows());
    let mut states = Vec::new();
    let mut conditions = Vec::new();
    let cnorm = c.norm_l2().max(f64::MIN_POSITIVE);
    for e in experiments {
        let nsamp = e.u.nrows();
        let mut x = vec![0.0; n];
        let mut xn = vec![0.0; n];
        let mut cak = c.clone();
        let mut normal = Mat::<f64>::zeros(n, n);
        let mut rhs = Mat::<f64>::zeros(n, 1);
        for t in 0..nsamp {
            // Residual r = y − (C x + D u).
            for i in 0..l {
                let mut yhat = 0.0;
                for j in 0..n {
                    yhat += c[(i, j)] * x[j];
                }
                for q in 0..m {
                    yhat += d[(i, q)] * e.u[(t, q)];
                }
                let r = e.y[(t, i)] - yhat;
                for p in 0..n {
                    rhs[(p, 0)] += cak[(i, p)] * r;
                    for q in 0..n {
                        normal[(p, q)] += cak[(i, p)] * cak[(i, q)];
                    }
                }
            }
            for i in 0..n {
                let mut v = 0.0;
                for j in 0..n {
                    v += a[(i, j)] * x[j];
                }
                for q in 0..m {
                    v += b[(i, q)] * e.u[(t, q)];
                }
                xn[i] = v;
            }
            std::mem::swap(&mut x, &mut xn);
            cak = &cak * a;
            if !row_informs(&cak, cnorm) {
                break;
            }
        }
        let sol = solve_normal(&normal, &rhs, "the initial state")?;
        states.push((0..n).map(|i| sol.x[(i, 0)]).collect());
        conditions.push(sol.condition);
    }
    Ok((states, conditions))
}

/// Whether the regressor row `C Aᵗ` still informs the initial-state fit: `1e-12 ≤ ‖C Aᵗ‖/‖C‖ ≤ 1e6`.
fn row_informs(cak: &Mat<f64>, cnorm: f64) -> bool {
    (1e-12..=1e6).contains(&(cak.norm_l2() / cnorm))
}

/// The number of samples [`initial_states`] uses of a record longer than `cap`: up to the first
/// `t` whose row `C Aᵗ⁺¹` no longer informs the fit, plus one; `cap + 1` when that is beyond `cap`
/// (a streamed record keeps only these samples for `x0`).
pub fn initial_state_window(a: &Mat<f64>, c: &Mat<f64>, cap: usize) -> usize {
    let cnorm = c.norm_l2().max(f64::MIN_POSITIVE);
    let mut cak = c.clone();
    for t in 0..=cap {
        cak = &cak * a;
        if !row_informs(&cak, cnorm) {
            return t + 1;
        }
    }
    cap + 1
}

/// Solves normal equations `N θ = r` after Jacobi scaling, reporting `√cond(N)` (the condition of
/// the underlying least-squares problem).
fn solve_normal(normal: &Mat<f64>, rhs: &Mat<f64>, what: &str) -> Result<Lstsq, IdentifyError> {
    let p = normal.nrows();
    let scale: Vec<f64> = (0..p).map(|i| normal[(i, i)].max(f64::MIN_POSITIVE).sqrt().recip()).collect();
    let scaled = Mat::from_fn(p, p, |i, j| normal[(i, j)] * scale[i] * scale[j]);
    let srhs = Mat::from_fn(p, 1, |i, _| rhs[(i, 0)] * scale[i]);
    let mut sol = lstsq(scaled.as_ref(), srhs.as_ref(), 1e-15, what)?;
    for (i, sc) in scale.iter().enumerate() {
        sol.x[(i, 0)] *= sc;
    }
    sol.condition = sol.condition.sqrt();
    Ok(sol)
}

/// `B, D` and every experiment's `x0` by simulation-error least squares given `A, C` (SLICOT
/// IB01CD, COMUSE='C', JOBX0='X'):
///
/// ```text
///   y_k = C A^k x0 + Σ_{j<k} C A^{k−1−j} B u_j + D u_k,
/// ```
///
/// linear in `θ = [x0 (per experiment); vec B; vec D]`. The regressors for `vec B` are the outputs
/// `R_q(k) = C Ξ_q(k)` of `Ξ_q(k+1) = A Ξ_q(k) + u_q(k) I`; since `Ξ_q(k)` is a polynomial in `A`
/// they follow `R_q(k+1) = R_q(k) A + u_q(k) C`, so the cost is `O(N m l n²)` for the regressors
/// plus `O(N l (n + nm)²)` for the normal equations, accumulated block by block.
pub fn simulation_least_squares(
    experiments: &[Experiment],
    a: &Mat<f64>,
    c: &Mat<f64>,
    m: usize,
    feedthrough: bool,
) -> Result<SimulationFit, IdentifyError> {
    let (n, l) = (a.nrows(), c.nrows());
    let ne = experiments.len();
    let nb = n * m;
    let nd = if feedthrough { l * m } else { 0 };
    let nt = ne * n + nb + nd;
    let mut normal = Mat::<f64>::zeros(nt, nt);
    let mut rhs = Mat::<f64>::zeros(nt, 1);
    // Regressor rows are collected `ROWS` at a time and the normal equations updated by one matrix
    // product per block (`ΦᵀΦ`, `Φᵀy`).
    const ROWS: usize = 128;
    let mut phi = Mat::<f64>::zeros(ROWS, nt);
    let mut ys = Mat::<f64>::zeros(ROWS, 1);
    let mut filled = 0;
    let flush = |phi: &Mat<f64>, ys: &Mat<f64>, rows: usize, normal: &mut Mat<f64>, rhs: &mut Mat<f64>| {
        use faer::linalg::matmul::matmul;
        let (p, y) = (phi.as_ref().subrows(0, rows), ys.as_ref().subrows(0, rows));
        matmul(normal.as_mut(), faer::Accum::Add, p.transpose(), p, 1.0, faer::Par::Seq);
        matmul(rhs.as_mut(), faer::Accum::Add, p.transpose(), y, 1.0, faer::Par::Seq);
    };
    // Aᵀ row-major (= A column-major): row p of Aᵀ is column p of A, so `v A` is n dot products
    // over contiguous memory. Plain loops: a library matrix product per sample costs more in
    // dispatch than the l n² multiply-adds themselves.
    let at: Vec<f64> = (0..n).flat_map(|p| (0..n).map(move |j| a[(j, p)])).collect();
    let times_a = |v: &[f64], out: &mut [f64]| {
        for (p, o) in out.iter_mut().enumerate() {
            *o = v.iter().zip(&at[p * n..(p + 1) * n]).map(|(x, y)| x * y).sum();
        }
    };
    let c_rows: Vec<Vec<f64>> = (0..l).map(|i| (0..n).map(|p| c[(i, p)]).collect()).collect();
    let c_size = c_rows.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
    for (ei, e) in experiments.iter().enumerate() {
        // Rows of C A^k (the x0 regressors), and R_q(k) = C Ξ_q(k), Ξ_q(k) = Σ_{j<k} A^{k−1−j} u_q(j):
        // Ξ_q is a polynomial in A, so it commutes with A and R_q(k+1) = R_q(k) A + u_q(k) C
        // (l n² per input and sample, not n³).
        let mut cak: Vec<Vec<f64>> = c_rows.clone();
        let mut x0_live = true;
        let mut r: Vec<Vec<Vec<f64>>> = (0..m).map(|_| vec![vec![0.0; n]; l]).collect();
        let mut next = vec![0.0; n];
        for t in 0..e.u.nrows() {
            for i in 0..l {
                for p in 0..n {
                    phi[(filled, ei * n + p)] = cak[i][p];
                }
                for (q, rq) in r.iter().enumerate() {
                    for p in 0..n {
                        phi[(filled, ne * n + q * n + p)] = rq[i][p];
                    }
                }
                if feedthrough {
                    for q in 0..m {
                        phi[(filled, ne * n + nb + q * l + i)] = e.u[(t, q)];
                    }
                }
                ys[(filled, 0)] = e.y[(t, i)];
                filled += 1;
                if filled == ROWS {
                    flush(&phi, &ys, filled, &mut normal, &mut rhs);
                    phi.fill(0.0);
                    filled = 0;
                }
            }
            for (q, rq) in r.iter_mut().enumerate() {
                let uq = e.u[(t, q)];
                for (row, ci) in rq.iter_mut().zip(&c_rows) {
                    times_a(row, &mut next);
                    for ((x, nx), cv) in row.iter_mut().zip(&next).zip(ci) {
                        *x = nx + uq * cv;
                    }
                }
            }
            // Once C A^k has decayed below 1e-13 ‖C‖ its rows cannot change x0: they stay zero from
            // then on (updating them would soon run into subnormal numbers, a hundred times slower).
            if x0_live {
                for row in cak.iter_mut() {
                    times_a(row, &mut next);
                    row.copy_from_slice(&next);
                }
                let size = cak.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
                if size < 1e-13 * c_size {
                    cak.iter_mut().flatten().for_each(|v| *v = 0.0);
                    x0_live = false;
                }
            }
        }
        // The next experiment's rows have their x0 in other columns.
        flush(&phi, &ys, filled, &mut normal, &mut rhs);
        phi.fill(0.0);
        filled = 0;
    }
    let sol = solve_normal(&normal, &rhs, "B, D and x0 by simulation-error least squares")?;
    if sol.rank < nt {
        return Err(IdentifyError::NotPersistentlyExciting(format!(
            "the simulation-error least-squares problem for B, D and x0 has rank {} < {nt} unknowns",
            sol.rank
        )));
    }
    let x0 = (0..ne).map(|ei| (0..n).map(|p| sol.x[(ei * n + p, 0)]).collect()).collect();
    let b = Mat::from_fn(n, m, |p, q| sol.x[(ne * n + q * n + p, 0)]);
    let d = if feedthrough {
        Mat::from_fn(l, m, |i, q| sol.x[(ne * n + nb + q * l + i, 0)])
    } else {
        Mat::zeros(l, m)
    };
    Ok(SimulationFit { b, d, x0, condition: sol.condition })
}

/// The result of [`simulation_least_squares`].
pub struct SimulationFit {
    pub b: Mat<f64>,
    pub d: Mat<f64>,
    /// One initial state per experiment.
    pub x0: Vec<Vec<f64>>,
    /// Condition number of the least-squares problem.
    pub condition: f64,
}

/// Eigenvalues of `A`.
pub fn eigenvalues(a: &Mat<f64>) -> Result<Vec<c64>, IdentifyError> {
    lti::poles::eigenvalues(a.as_ref()).map_err(|e| IdentifyError::Numerical(e.to_string()))
}

/// `A` with its unstable poles reflected into the unit circle, `z → 1/z̄`, and the stable ones
/// (and the invariant subspaces) untouched; `None` if `A` is stable or the unstable block's
/// eigenvectors are too ill-conditioned to reflect reliably.
///
/// The real Schur form is reordered stable-first, `A = Q [T₁₁ T₁₂; 0 T₂₂] Qᵀ`; the small unstable
/// block `T₂₂ = V Λ V⁻¹` becomes `V Λ̄⁻¹ V⁻¹` (real, since conjugate pairs map to conjugate pairs),
/// which keeps `|G(e^{jω})|`'s resonances where they were and makes them decay instead of grow.
pub fn reflect_unstable_poles(a: &Mat<f64>) -> Result<Option<Mat<f64>>, IdentifyError> {
    use faer::linalg::solvers::Solve;
    let err = |e: lti::Error| IdentifyError::Numerical(format!("reflecting the unstable poles: {e}"));
    let schur = lti::schur::real_schur(a.as_ref()).map_err(err)?;
    let (schur, ns) = lti::schur::reorder_stable_first(schur, |z| z.norm() < 1.0).map_err(err)?;
    let n = a.nrows();
    let k = n - ns;
    if k == 0 {
        return Ok(None);
    }
    let t22 = Mat::from_fn(k, k, |i, j| schur.t[(ns + i, ns + j)]);
    let Ok(evd) = t22.eigen() else { return Ok(None) };
    let (v, lam) = (evd.U(), evd.S().column_vector());
    let cond = match v.singular_values() {
        Ok(sv) if sv.last().is_some_and(|&x| x > 0.0) => sv[0] / sv[sv.len() - 1],
        _ => return Ok(None),
    };
    if cond > 1e8 {
        return Ok(None);
    }
    // T₂₂' V = V Λ' with Λ' = diag(1/λ̄): solve Vᵀ T₂₂'ᵀ = (V Λ')ᵀ.
    let v_lam = Mat::from_fn(k, k, |i, j| v[(i, j)] * (c64::new(1.0, 0.0) / lam[j].conj()));
    let rhs = v_lam.transpose().to_owned();
    let t22_reflected = v.transpose().to_owned().partial_piv_lu().solve(&rhs).transpose().to_owned();
    let scale = t22_reflected.norm_l2().max(f64::MIN_POSITIVE);
    if (0..k).any(|i| (0..k).any(|j| t22_reflected[(i, j)].im.abs() > 1e-8 * scale)) {
        return Ok(None);
    }
    let mut t = schur.t.clone();
    for i in 0..k {
        for j in 0..k {
            t[(ns + i, ns + j)] = t22_reflected[(i, j)].re;
        }
    }
    Ok(Some(&schur.q * &t * schur.q.transpose()))
}

/// For each eigenvalue of `before`, the nearest unused one of `after`.
pub fn match_poles(before: &[c64], after: &[c64]) -> Vec<(c64, c64)> {
    let mut used = vec![false; after.len()];
    before
        .iter()
        .map(|&z| {
            let (best, _) = after
                .iter()
                .enumerate()
                .filter(|(i, _)| !used[*i])
                .map(|(i, w)| (i, (w - z).norm()))
                .fold((usize::MAX, f64::INFINITY), |acc, x| if x.1 < acc.1 { x } else { acc });
            if best == usize::MAX {
                (z, z)
            } else {
                used[best] = true;
                (z, after[best])
            }
        })
        .collect()
}

/// The dense formulation [`b_d_from_states`] had before the structured solver: `T` built column
/// by column from `𝒦(unit θ) L11` through the Toeplitz matrix of Markov parameters.
#[cfg(test)]
pub(crate) fn b_d_from_states_reference(problem: &BdProblem<'_>) -> Result<BdEstimate, IdentifyError> {
    use super::linalg::vec_of;
    let BdProblem { blocks, a, c, m, feedthrough, samples, .. } = *problem;
    let mf = blocks.mf;
    let (n, l) = (a.nrows(), c.nrows());
    let f = blocks.lf / l;
    let StateRegression { pinv_g, pinv_gu, e, l11 } = StateRegression::of(problem)?;
    let kmat = |b: &Mat<f64>, d: &Mat<f64>| -> Mat<f64> {
        let h = toeplitz(a, b, c, d, f);
        let gh = &pinv_g * &h; // n × mf
        let mut top = Mat::zeros(n, mf);
        top.submatrix_mut(0, 0, n, m).copy_from(b);
        if f > 1 {
            let hu = block(h.as_ref(), 0, 0, l * (f - 1), m * (f - 1));
            top.submatrix_mut(0, m, n, m * (f - 1)).copy_from(&pinv_gu * &hu);
        }
        let top = top - a * &gh;
        let mut bottom = Mat::zeros(l, mf);
        bottom.submatrix_mut(0, 0, l, m).copy_from(d);
        let bottom = bottom - c * &gh;
        vstack(&[top.as_ref(), bottom.as_ref()])
    };
    let n_theta = n * m + if feedthrough { l * m } else { 0 };
    let unit = |idx: usize| -> (Mat<f64>, Mat<f64>) {
        let mut b = Mat::zeros(n, m);
        let mut d = Mat::zeros(l, m);
        if idx < n * m {
            b[(idx % n, idx / n)] = 1.0;
        } else {
            let j = idx - n * m;
            d[(j % l, j / l)] = 1.0;
        }
        (b, d)
    };
    let rows = (n + l) * mf;
    let mut design = Mat::zeros(rows, n_theta);
    for idx in 0..n_theta {
        let (b, d) = unit(idx);
        let col = vec_of((kmat(&b, &d) * &l11).as_ref());
        for (r, v) in col.into_iter().enumerate() {
            design[(r, idx)] = v;
        }
    }
    let e1 = block(e.as_ref(), 0, 0, n + l, mf);
    let target = vec_of(e1.as_ref());
    let rhs = Mat::from_fn(rows, 1, |i, _| target[i]);
    let sol = lstsq(design.as_ref(), rhs.as_ref(), 1e-13, "B and D")?;
    if sol.rank < n_theta {
        return Err(IdentifyError::NotPersistentlyExciting(format!(
            "the least-squares problem for B and D has rank {} < {n_theta} unknowns (condition {:.2e}): \
             the future inputs do not excite every state",
            sol.rank, sol.condition
        )));
    }
    let mut b = Mat::zeros(n, m);
    let mut d = Mat::zeros(l, m);
    for idx in 0..n_theta {
        let v = sol.x[(idx, 0)];
        if idx < n * m {
            b[(idx % n, idx / n)] = v;
        } else {
            let j = idx - n * m;
            d[(j % l, j / l)] = v;
        }
    }
    let covariance = residual_covariance(&e, &(kmat(&b, &d) * &l11), samples);
    Ok(BdEstimate { b, d, condition: sol.condition, covariance })
}
