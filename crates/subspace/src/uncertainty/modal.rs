//! The output-error Jacobian in modal coordinates: the same covariance for `O(N·P)` work.
//!
//! # Why
//!
//! In the full parametrisation the forward sensitivities cost `N n³(n + m)` multiply-adds
//! ([`super::output_error_covariance`]'s module docs): `1.8·10¹²` for the fly's order-48 `P_I` on
//! 10⁵ samples. When `A` has `n` distinct eigenvalues and well-conditioned eigenvectors, the model
//! is a sum of first-order modes, and the sensitivity of each mode is one or two more first-order
//! filters of signals it already has. The Jacobian then costs `O(N n (m + 2))` for its signals and
//! `2 N p P²` for its QR, `P = n(1 + m + p) + pm + nE` parameters.
//!
//! # The modal form
//!
//! `A = V Λ V⁻¹`, `Λ = diag(λ_i)`; `w_i` the rows of `V⁻¹`. In the coordinates `ξ = V⁻¹x` each
//! mode evolves alone:
//!
//! ```text
//! ξ_i[k+1] = λ_i ξ_i[k] + b_i u[k],     ŷ[k] = Σ_i c_i ξ_i[k] + D u[k],     ξ_i[0] = w_i x0,
//! b_i = w_i B (a row),  c_i = C v_i (a column).
//! ```
//!
//! A real eigenvalue gives a real mode. A complex pair `λ, λ̄` gives conjugate modes whose sum is
//! real, `2 Re(c_i ξ_i)`; only the one with `Im λ > 0` is kept, with the real and imaginary parts
//! of `λ_i`, `b_i`, `c_i` and `ξ_i[0]` as its real parameters. With `s_i` = 1 for a real mode and 2
//! for a pair, `ŷ_r[k] = Σ_i s_i Re(c_ri ξ_i[k]) + Σ_j D_rj u_j[k]`.
//!
//! # The sensitivities
//!
//! `ξ_i` is holomorphic in `λ_i`, `b_i` and `ξ_i[0]`, so a complex derivative gives both real
//! ones: a change `δ` of a real part moves `ŷ_r` by `s_i Re(c_ri ∂ξ_i) δ`, of an imaginary part by
//! `−s_i Im(c_ri ∂ξ_i) δ`. The derivatives of `ξ_i` are first-order filters:
//!
//! ```text
//! ∂ξ_i/∂b_ij = η_ij:     η_ij[k+1] = λ_i η_ij[k] + u_j[k],    η_ij[0] = 0,
//! ∂ξ_i/∂λ_i  = ζ_i:      ζ_i[k+1]  = λ_i ζ_i[k]  + ξ_i[k],    ζ_i[0]  = 0,
//! ∂ξ_i/∂ξ_i[0] = λ_i^k,
//! ```
//!
//! and `∂ŷ_r/∂c_ri = s_i ξ_i` (real part) or `−s_i Im ξ_i` (imaginary part), `∂ŷ_r/∂D_rj = u_j`.
//!
//! # Back to the model's own coordinates
//!
//! The covariance factor `F_φ` of the modal parameters `φ` is found exactly as in the full case
//! (per-output QR factors, the sandwich, the pseudo-inverse). The gauge is now the scaling of each
//! mode (`ξ_i → α ξ_i`, `b_i → α b_i`, `c_i → c_i/α`), `n` real directions instead of `n²`. The
//! model file's parametrisation is `θ = (vec A, vec B, vec C, vec D)`; with `V` held fixed,
//! `θ(φ)` is linear in each modal parameter, and its Jacobian `G = ∂θ/∂φ` maps the factor,
//! `F_θ = G F_φ`:
//!
//! ```text
//! ∂A/∂Re λ_i = s_i Re(v_i w_i),   ∂A/∂Im λ_i = −s_i Im(v_i w_i),
//! ∂B/∂Re b_ij = s_i Re(v_i) e_jᵀ, ∂B/∂Im b_ij = −s_i Im(v_i) e_jᵀ,
//! ∂C/∂Re c_ri = s_i e_r Re(w_i),  ∂C/∂Im c_ri = −s_i e_r Im(w_i).
//! ```
//!
//! By the chain rule `J_φ = J_θ G`, so every quantity that does not depend on the coordinates
//! (poles, responses, fits) has the same first-order variance from either factor; the tests check
//! this against the full Jacobian.
//!
//! # When it does not apply
//!
//! A defective or nearly defective `A` (repeated eigenvalues, eigenvectors with a condition
//! number above [`MODAL_CONDITION_LIMIT`]) has no reliable modal form; the full Jacobian is used
//! there ([`super::CovariancePlan`]).

use super::colour::{ResidualNoise, RowFilter};
use super::{UncertaintyError, coloured_gram, factor_from_r_factors, upper_square};
use crate::data::Experiment;
use faer::{Mat, c64};
use lti::StateSpace;

/// The largest condition number of the (unit-column) eigenvector matrix for which the modal
/// Jacobian is used: beyond it, `G` amplifies rounding of the modal factor by as much.
pub const MODAL_CONDITION_LIMIT: f64 = 1e6;

/// Rows of each output's Jacobian absorbed into its QR factor at a time.
const BLOCK_ROWS: usize = 4096;

/// A model in modal form (module documentation): one entry per real mode or conjugate pair.
#[derive(Clone, Debug)]
pub(crate) struct Modes {
    n: usize,
    m: usize,
    p: usize,
    lambda: Vec<c64>,
    /// Whether the mode stands for a conjugate pair (`s_i = 2`, two real parameters each).
    pair: Vec<bool>,
    /// `v_i`, the eigenvector (a column of `V`).
    v: Vec<Vec<c64>>,
    /// `w_i`, the row of `V⁻¹`.
    w: Vec<Vec<c64>>,
    /// `b_i = w_i B`.
    b: Vec<Vec<c64>>,
    /// `c_i = C v_i`.
    c: Vec<Vec<c64>>,
}

impl Modes {
    /// The modal form of `sys`, or why it has none that can be trusted.
    pub(crate) fn of(sys: &StateSpace) -> Result<Modes, UncertaintyError> {
        use faer::linalg::solvers::DenseSolveCore;
        let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
        let a = sys.a();
        let evd = a.eigen().map_err(|e| {
            UncertaintyError::Numerical(format!("the eigenvectors of A did not converge: {e:?}"))
        })?;
        let (u, s) = (evd.U(), evd.S().column_vector());
        let scale = (0..n).map(|i| s[i].norm()).fold(1.0, f64::max);
        let mut real = Vec::new();
        let mut upper = Vec::new();
        let mut lower = 0usize;
        for i in 0..n {
            if s[i].im.abs() <= 1e-13 * scale {
                real.push(i);
            } else if s[i].im > 0.0 {
                upper.push(i);
            } else {
                lower += 1;
            }
        }
        if lower != upper.len() {
            return Err(UncertaintyError::Numerical(
                "the eigenvalues of A do not come in conjugate pairs".into(),
            ));
        }
        let unit = |col: Vec<c64>| {
            let norm = col.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            col.into_iter().map(|z| z / norm).collect::<Vec<c64>>()
        };
        let mut lambda = Vec::new();
        let mut pair = Vec::new();
        let mut v = Vec::new();
        for &i in &real {
            // A real eigenvector up to a complex phase: turn its largest entry real.
            let col: Vec<c64> = (0..n).map(|r| u[(r, i)]).collect();
            let big = col
                .iter()
                .copied()
                .max_by(|x, y| x.norm().total_cmp(&y.norm()))
                .unwrap_or(c64::new(1.0, 0.0));
            let phase = big.conj() / big.norm().max(f64::MIN_POSITIVE);
            lambda.push(c64::new(s[i].re, 0.0));
            pair.push(false);
            v.push(unit(col.into_iter().map(|z| c64::new((z * phase).re, 0.0)).collect()));
        }
        for &i in &upper {
            lambda.push(s[i]);
            pair.push(true);
            v.push(unit((0..n).map(|r| u[(r, i)]).collect()));
        }
        // V with the conjugate partners, in the order real modes, then each pair's two columns.
        let mut columns: Vec<Vec<c64>> = Vec::with_capacity(n);
        for (vi, &is_pair) in v.iter().zip(&pair) {
            columns.push(vi.clone());
            if is_pair {
                columns.push(vi.iter().map(|z| z.conj()).collect());
            }
        }
        let full_v = Mat::<c64>::from_fn(n, n, |r, q| columns[q][r]);
        let sv = full_v
            .singular_values()
            .map_err(|e| UncertaintyError::Numerical(format!("the SVD of the eigenvectors failed: {e:?}")))?;
        let condition = sv[0] / sv[n - 1];
        if condition.is_nan() || condition > MODAL_CONDITION_LIMIT {
            return Err(UncertaintyError::Numerical(format!(
                "A's eigenvectors are nearly dependent (condition number {condition:.1e}, more than \
                 {MODAL_CONDITION_LIMIT:.0e}): the model has no reliable modal form"
            )));
        }
        let inverse = full_v.partial_piv_lu().inverse();
        let mut w = Vec::with_capacity(v.len());
        let mut row = 0;
        for &is_pair in &pair {
            w.push((0..n).map(|q| inverse[(row, q)]).collect::<Vec<c64>>());
            row += if is_pair { 2 } else { 1 };
        }
        let b: Vec<Vec<c64>> = w
            .iter()
            .map(|wi| (0..m).map(|j| (0..n).map(|t| wi[t] * sys.b()[(t, j)]).sum()).collect())
            .collect();
        let c: Vec<Vec<c64>> = v
            .iter()
            .map(|vi| (0..p).map(|r| (0..n).map(|t| vi[t] * sys.c()[(r, t)]).sum()).collect())
            .collect();
        let modes = Modes { n, m, p, lambda, pair, v, w, b, c };
        // The modal form must reproduce A: a defective A passes the conditioning test only by luck.
        let rebuilt = modes.matrix_a();
        let a_norm = a.norm_l2().max(f64::MIN_POSITIVE);
        let gap = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| (rebuilt[(i, j)] - a[(i, j)]).abs());
        if gap.fold(0.0, f64::max) > 1e-9 * a_norm {
            return Err(UncertaintyError::Numerical("A's modal form does not reproduce A".into()));
        }
        Ok(modes)
    }

    /// `V Λ V⁻¹` from the modes.
    fn matrix_a(&self) -> Mat<f64> {
        let n = self.n;
        let mut a = Mat::<f64>::zeros(n, n);
        for i in 0..self.lambda.len() {
            let s = self.weight(i);
            for r in 0..n {
                for q in 0..n {
                    a[(r, q)] += s * (self.lambda[i] * self.v[i][r] * self.w[i][q]).re;
                }
            }
        }
        a
    }

    fn weight(&self, i: usize) -> f64 {
        if self.pair[i] { 2.0 } else { 1.0 }
    }

    /// Real parameters of mode `i` (`λ`, `b`, `c`), 1 or 2 each.
    fn width(&self, i: usize) -> usize {
        (1 + self.m + self.p) * if self.pair[i] { 2 } else { 1 }
    }

    /// Real numbers of one experiment's modal initial state (`n`).
    fn state_len(&self) -> usize {
        self.pair.iter().map(|&q| if q { 2 } else { 1 }).sum()
    }

    /// Where each mode's parameters start, and the total of the modes' parameters.
    fn offsets(&self) -> (Vec<usize>, usize) {
        let mut at = Vec::with_capacity(self.lambda.len());
        let mut next = 0;
        for i in 0..self.lambda.len() {
            at.push(next);
            next += self.width(i);
        }
        (at, next)
    }
}

/// Multiply-adds of the modal covariance: the filters and Jacobian rows (`N` samples), the QR of
/// each output's rows, absorbed a block at a time, and for coloured residuals the rows filtered by
/// the noise model and their Gram matrix (counted always: whether the residuals are coloured is
/// known only once they are computed).
pub fn modal_cost(n: usize, m: usize, p: usize, samples: usize, experiments: usize) -> f64 {
    let params = (n * (1 + m + p) + p * m + n * experiments) as f64;
    let (n, m, p, samples) = (n as f64, m as f64, p as f64, samples as f64);
    let rows_per_block = BLOCK_ROWS as f64;
    samples * (4.0 * n * (m + 3.0) + 2.0 * p * params)
        + 2.0 * samples * p * params * params * (1.0 + params / rows_per_block)
        + 4.0 * p * params.powi(3)
        + super::colour::coloured_cost(params, p, samples)
}

/// Bytes the modal covariance holds: each output's QR factor and block of rows, and for coloured
/// residuals a block of filtered rows and a Gram matrix.
pub fn modal_memory(n: usize, m: usize, p: usize, experiments: usize) -> f64 {
    let params = (n * (1 + m + p) + p * m + n * experiments) as f64;
    8.0 * p as f64 * params * (3.0 * params + 2.0 * BLOCK_ROWS as f64)
}

/// The covariance factor of the modal parameters' system part mapped to the model's own
/// `θ = (vec A, vec B, vec C, vec D)` (`P_θ × d`, not yet compressed), and the residual variance
/// per output (scaled units). `x0`: the initial state of each experiment in the model's
/// coordinates; `scale`: each output's `σ_r`.
pub(crate) fn modal_factor(
    sys: &StateSpace,
    modes: &Modes,
    experiments: &[Experiment],
    x0: &[Vec<f64>],
    scale: &[f64],
    noise: &[ResidualNoise],
    feedthrough: bool,
) -> Result<(Mat<f64>, Vec<f64>, usize), UncertaintyError> {
    let (n, m, p) = (modes.n, modes.m, modes.p);
    let count = modes.lambda.len();
    let (at, modes_len) = modes.offsets();
    let d_len = if feedthrough { p * m } else { 0 };
    let system_len = modes_len + d_len;
    let state_len = modes.state_len();
    let params = system_len + state_len * experiments.len();
    let gauge = n;
    let identifiable = params - gauge;
    let samples: usize = experiments.iter().map(Experiment::n_samples).sum();
    if samples * p <= identifiable || samples as f64 <= identifiable as f64 / p as f64 + 1.0 {
        return Err(UncertaintyError::TooFewSamples { samples, parameters: identifiable });
    }

    let mut r_factors: Vec<Mat<f64>> = vec![Mat::zeros(0, params); p];
    let mut block: Vec<Mat<f64>> = (0..p).map(|_| Mat::zeros(BLOCK_ROWS, params)).collect();
    let mut filled = 0;
    let mut row_vals = vec![0.0; params];
    let state_at: Vec<usize> = (0..count).map(|i| state_index(modes, i)).collect();
    let mut squares = vec![0.0; p];
    // The coloured outputs' rows filtered by their noise models, and the Gram matrices of those.
    let mut filters: Vec<Option<RowFilter>> =
        noise.iter().map(|nm| (!nm.is_white()).then(|| RowFilter::new(&nm.ar, params))).collect();
    let mut filtered: Vec<Option<Mat<f64>>> =
        filters.iter().map(|f| f.as_ref().map(|_| Mat::zeros(BLOCK_ROWS, params))).collect();
    let mut grams: Vec<Option<Mat<f64>>> =
        filters.iter().map(|f| f.as_ref().map(|_| Mat::zeros(params, params))).collect();
    let mut filtered_row = vec![0.0; params];
    let absorb =
        |r_factors: &mut Vec<Mat<f64>>,
         grams: &mut Vec<Option<Mat<f64>>>,
         block: &Vec<Mat<f64>>,
         filtered: &Vec<Option<Mat<f64>>>,
         rows: usize| {
            for (r, rf) in r_factors.iter_mut().enumerate() {
                let top = rf.nrows();
                let stacked = Mat::from_fn(top + rows, params, |i, q| {
                    if i < top { rf[(i, q)] } else { block[r][(i - top, q)] }
                });
                *rf = upper_square(stacked.qr().thin_R().to_owned(), params);
                if let (Some(g), Some(z)) = (grams[r].as_mut(), filtered[r].as_ref()) {
                    let z = z.as_ref().submatrix(0, 0, rows, params);
                    *g += z.transpose() * z;
                }
            }
        };
    for (e, exp) in experiments.iter().enumerate() {
        let x0_at = system_len + e * state_len;
        filters.iter_mut().flatten().for_each(RowFilter::restart);
        // ξ, η (m per mode), ζ and λ^k of every mode.
        let mut xi: Vec<c64> = modes.w.iter().map(|wi| (0..n).map(|t| wi[t] * x0[e][t]).sum()).collect();
        let mut eta = vec![c64::new(0.0, 0.0); count * m];
        let mut zeta = vec![c64::new(0.0, 0.0); count];
        let mut power = vec![c64::new(1.0, 0.0); count];
        for k in 0..exp.n_samples() {
            for r in 0..p {
                let inv = 1.0 / scale[r];
                row_vals.iter_mut().for_each(|v| *v = 0.0);
                let mut yhat = 0.0;
                for i in 0..count {
                    let s = modes.weight(i);
                    let c = modes.c[i][r];
                    let base = at[i];
                    yhat += s * (c * xi[i]).re;
                    let dl = c * zeta[i];
                    let dx0 = c * power[i];
                    let x0col = x0_at + state_at[i];
                    if modes.pair[i] {
                        row_vals[base] = s * dl.re * inv;
                        row_vals[base + 1] = -s * dl.im * inv;
                        for j in 0..m {
                            let db = c * eta[i * m + j];
                            row_vals[base + 2 + 2 * j] = s * db.re * inv;
                            row_vals[base + 3 + 2 * j] = -s * db.im * inv;
                        }
                        let cbase = base + 2 + 2 * m + 2 * r;
                        row_vals[cbase] = s * xi[i].re * inv;
                        row_vals[cbase + 1] = -s * xi[i].im * inv;
                        row_vals[x0col] = s * dx0.re * inv;
                        row_vals[x0col + 1] = -s * dx0.im * inv;
                    } else {
                        row_vals[base] = dl.re * inv;
                        for j in 0..m {
                            row_vals[base + 1 + j] = (c * eta[i * m + j]).re * inv;
                        }
                        row_vals[base + 1 + m + r] = xi[i].re * inv;
                        row_vals[x0col] = dx0.re * inv;
                    }
                }
                for j in 0..m {
                    let u = exp.u[(k, j)];
                    yhat += sys.d()[(r, j)] * u;
                    if feedthrough {
                        row_vals[modes_len + r * m + j] = u * inv;
                    }
                }
                let residual = (exp.y[(k, r)] - yhat) * inv;
                squares[r] += residual * residual;
                for (q, &v) in row_vals.iter().enumerate() {
                    block[r][(filled, q)] = v;
                }
                if let (Some(f), Some(z)) = (filters[r].as_mut(), filtered[r].as_mut()) {
                    f.push(&row_vals, &mut filtered_row);
                    for (q, &v) in filtered_row.iter().enumerate() {
                        z[(filled, q)] = v;
                    }
                }
            }
            // Advance every filter by one sample (ζ and η use ξ[k], u[k] before ξ moves).
            for i in 0..count {
                let l = modes.lambda[i];
                zeta[i] = l * zeta[i] + xi[i];
                let mut drive = c64::new(0.0, 0.0);
                for j in 0..m {
                    let u = exp.u[(k, j)];
                    eta[i * m + j] = l * eta[i * m + j] + u;
                    drive += modes.b[i][j] * u;
                }
                xi[i] = l * xi[i] + drive;
                power[i] *= l;
            }
            filled += 1;
            if filled == BLOCK_ROWS {
                absorb(&mut r_factors, &mut grams, &block, &filtered, filled);
                filled = 0;
            }
        }
    }
    if filled > 0 {
        absorb(&mut r_factors, &mut grams, &block, &filtered, filled);
    }
    drop(block);
    drop(filtered);
    let dof = samples as f64 - identifiable as f64 / p as f64;
    let lambda: Vec<f64> = squares.iter().map(|s| s / dof).collect();
    if lambda.iter().any(|l| !l.is_finite()) {
        return Err(UncertaintyError::Numerical("the model's simulation overflows on these data".into()));
    }
    // Unit columns over all outputs: ‖J e_q‖² = Σ_r ‖R_r e_q‖².
    let col_norm: Vec<f64> = (0..params)
        .map(|q| {
            let norm = r_factors.iter().map(|rf| rf.col(q).squared_norm_l2()).sum::<f64>().sqrt();
            if norm > 0.0 && norm.is_finite() { norm } else { 1.0 }
        })
        .collect();
    for rf in &mut r_factors {
        for (q, cn) in col_norm.iter().enumerate() {
            rf.col_mut(q).iter_mut().for_each(|x| *x /= cn);
        }
    }
    let meat = coloured_gram(noise, &lambda, grams, &r_factors, &col_norm);
    let factor = factor_from_r_factors(&r_factors, &lambda, meat.as_ref(), gauge, &col_norm)?;
    // G: the modal system parameters' directions in θ.
    let theta_len = lti::uncertainty::parameter_count(n, m, p);
    let mut g = Mat::<f64>::zeros(theta_len, system_len);
    let a_at = |i: usize, j: usize| i * n + j;
    let b_at = |i: usize, j: usize| n * n + i * m + j;
    let c_at = |r: usize, j: usize| n * (n + m) + r * n + j;
    let d_at = |r: usize, j: usize| n * (n + m + p) + r * m + j;
    for (i, &base) in at.iter().enumerate() {
        let s = modes.weight(i);
        let (vi, wi) = (&modes.v[i], &modes.w[i]);
        let parts: &[(f64, f64)] = if modes.pair[i] { &[(1.0, 0.0), (0.0, 1.0)] } else { &[(1.0, 0.0)] };
        let k = parts.len();
        for (h, &(re, im)) in parts.iter().enumerate() {
            // A change δ(re + i·im) of a complex parameter z moves θ by s Re((re + i im) ∂θ/∂z) δ.
            let unit = c64::new(re, im);
            for r in 0..n {
                for q in 0..n {
                    g[(a_at(r, q), base + h)] = s * (unit * vi[r] * wi[q]).re;
                }
            }
            for j in 0..m {
                for r in 0..n {
                    g[(b_at(r, j), base + k + k * j + h)] = s * (unit * vi[r]).re;
                }
            }
            for r in 0..p {
                for q in 0..n {
                    g[(c_at(r, q), base + k + k * m + k * r + h)] = s * (unit * wi[q]).re;
                }
            }
        }
    }
    if feedthrough {
        for r in 0..p {
            for j in 0..m {
                g[(d_at(r, j), modes_len + r * m + j)] = 1.0;
            }
        }
    }
    let system_factor = factor.as_ref().submatrix(0, 0, system_len, identifiable);
    Ok((&g * system_factor, lambda, samples))
}

/// The offset of mode `i`'s initial state within an experiment's modal initial state.
fn state_index(modes: &Modes, i: usize) -> usize {
    modes.pair[..i].iter().map(|&q| if q { 2 } else { 1 }).sum()
}
