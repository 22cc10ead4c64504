//! Model reduction: Hankel singular values, balanced truncation, singular perturbation, and the
//! stable/unstable split for unstable models.
//!
//! # Hankel singular values
//!
//! For a stable model with controllability Gramian `P` and observability Gramian `Q`
//! ([`crate::lyapunov`]), the *Hankel singular values* `σ₁ ≥ σ₂ ≥ … ≥ σₙ ≥ 0` are the square roots of
//! the eigenvalues of `P Q`. They do not depend on the state basis (`P → T P Tᵀ`, `Q → T⁻ᵀ Q T⁻¹`
//! leaves `P Q`'s spectrum unchanged) and measure how much each state direction matters to the
//! input–output map: `σᵢ²` is the output energy obtained from the unit-energy past input that is best
//! at exciting direction `i`. Forming `P Q` squares the condition number, so we factor instead,
//! `P = L_c L_cᵀ`, `Q = L_o L_oᵀ`, and take the singular values of `L_oᵀ L_c`:
//! `(L_oᵀ L_c)ᵀ(L_oᵀ L_c) = L_cᵀ Q L_c`, which is similar to `P Q`. The factors are the triangular
//! Cholesky factors computed directly by Hammarling's method ([`crate::lyapunov`]), never from the
//! Gramians themselves: forming `P` and then factoring it would fail (Cholesky) or lose the small
//! Hankel singular values to rounding (eigendecomposition) when `P` is semidefinite or nearly so. As in
//! SLICOT's AB09AD, both factors come from one real Schur form `A = U T Uᵀ`: `L_c` is upper and `L_o`
//! lower triangular in its coordinates, so `L_oᵀ L_c` is upper triangular.
//!
//! # Balanced truncation
//!
//! With the SVD `L_oᵀ L_c = U Σ Vᵀ`, the state transformation `T = Σ^{-1/2} Uᵀ L_oᵀ`
//! (`T⁻¹ = L_c V Σ^{-1/2}`) makes both Gramians equal to `Σ`: the *balanced* realisation, where a state
//! is exactly as controllable as it is observable. Keeping the first `r` balanced states,
//!
//! ```text
//! A_r = W_lᵀ A W_r,  B_r = W_lᵀ B,  C_r = C W_r,  D_r = D,
//! W_lᵀ = Σ₁^{-1/2} U₁ᵀ L_oᵀ  (r×n),   W_r = L_c V₁ Σ₁^{-1/2}  (n×r),   W_lᵀ W_r = I ,
//! ```
//!
//! is the **square-root method** (Laub, Tombs–Postlethwaite). The reduced model is stable and
//! balanced with Hankel singular values `σ₁…σ_r`, and Glover's bound holds,
//!
//! ```text
//! ‖G − G_r‖∞ ≤ 2 (σ_{r+1} + … + σₙ)      (the `error_bound`).
//! ```
//!
//! When `σ₁/σ_r` is large, `Σ₁^{-1/2}` makes `W_l, W_r` badly conditioned. The **balancing-free
//! square-root method** (Varga) keeps the same projection subspaces but orthonormal bases: with
//! `X = orth(L_c V₁)` and `Y = orth(L_o U₁)` (QR factorisations), `W_r = X` and
//! `W_lᵀ = (Yᵀ X)⁻¹ Yᵀ`. The transfer function is the same; the realisation is not balanced.
//!
//! # Singular perturbation (balanced residualisation)
//!
//! Truncation matches the model at infinite frequency (`D_r = D`) but not in steady state.
//! Partition the balanced realisation `[A₁₁ A₁₂; A₂₁ A₂₂]`, `[B₁; B₂]`, `[C₁ C₂]` and, instead of
//! dropping the fast, weak states `x₂`, set them to their steady state: `ẋ₂ = 0` (continuous) or
//! `x₂[k+1] = x₂[k]` (discrete). Solving for `x₂` and substituting gives
//!
//! ```text
//! continuous:  A_r = A₁₁ − A₁₂ A₂₂⁻¹ A₂₁,  B_r = B₁ − A₁₂ A₂₂⁻¹ B₂,  C_r = C₁ − C₂ A₂₂⁻¹ A₂₁,  D_r = D − C₂ A₂₂⁻¹ B₂
//! discrete:    A_r = A₁₁ + A₁₂ M⁻¹ A₂₁,    B_r = B₁ + A₁₂ M⁻¹ B₂,    C_r = C₁ + C₂ M⁻¹ A₂₁,    D_r = D + C₂ M⁻¹ B₂,
//!              M = I − A₂₂ ,
//! ```
//!
//! which has exactly the DC gain of the full model, the same error bound, and is exact at `s = 0`
//! (`z = 1`) instead of at `s = ∞`. (Balanced truncation is exact at `s = ∞` and, in general, wrong
//! at DC.) States with `σᵢ` at rounding level are removed first (they are unobservable or
//! uncontrollable), so that the balanced realisation exists.
//!
//! # Unstable models
//!
//! Gramians exist only for stable models. An unstable model is split as SLICOT's AB09MD does: the
//! real Schur form reordered with the stable eigenvalues first, `Uᵀ A U = [T₁₁ T₁₂; 0 T₂₂]`
//! ([`crate::schur::reorder_stable_first`]), is block-diagonalised by `W = [I X; 0 I]` where `X`
//! solves the Sylvester equation `T₁₁ X − X T₂₂ + T₁₂ = 0` ([`crate::lyapunov`]). In the new
//! coordinates the model is the sum `G = G_s + G_u` of a stable part
//! `(T₁₁, B₁ − X B₂, C₁, D)` and an unstable part `(T₂₂, B₂, C₁ X + C₂, 0)`, with `[B₁; B₂] = Uᵀ B`,
//! `[C₁ C₂] = C U`. The stable part is reduced, the unstable part kept whole; the requested order
//! counts both, the Hankel singular values and the error bound are those of the stable part (the
//! error `G − G_r = G_s − G_{s,r}` is stable). Poles on the stability boundary count as unstable.

pub mod covariance;
pub mod frequency_limited;
mod svd;

use crate::error::{Error, Result};
use crate::lyapunov::{require_stable, schur_gramian_factors, solve_quasi_triangular_sylvester};
use crate::schur::{quasi_triangular_eigenvalues, real_schur, real_schur_applied, reorder_stable_first};
use crate::statespace::{SchurCoordinates, StateSpace};
use faer::Mat;
use faer::linalg::solvers::Solve;
use std::sync::Arc;
use svd::svd_leading;

/// How the truncating projection is built (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TruncationMethod {
    /// The square-root method: the reduced model is balanced.
    SquareRoot,
    /// The balancing-free square-root method: orthonormal projection bases, better conditioned
    /// when the kept Hankel singular values span many decades; the same transfer function.
    BalancingFreeSquareRoot,
}

/// A reduced model and what it cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Reduction {
    /// The reduced model (same time domain and sample time as the original).
    pub system: StateSpace,
    /// The Hankel singular values of the (stable part of the) original model, descending.
    pub hankel_singular_values: Vec<f64>,
    /// Glover's bound on `‖G − G_r‖∞`: twice the sum of the discarded Hankel singular values.
    pub error_bound: f64,
    /// The number of unstable states carried over unchanged (they count in the reduced order).
    pub unstable_states_kept: usize,
}

/// Hankel singular values below this fraction of the largest are treated as zero.
const NEGLIGIBLE_HSV: f64 = 1e-12;

/// The Hankel singular values of a stable model, descending: the singular values of `L_oᵀ L_c`
/// for the Gramian factors `P = L_c L_cᵀ`, `Q = L_o L_oᵀ`.
///
/// Errors with [`Error::Unstable`] for an unstable model (reduce it with [`balanced_truncation`],
/// which splits off the unstable part).
pub fn hankel_singular_values(sys: &StateSpace) -> Result<Vec<f64>> {
    let schur = SchurCoordinates::of(sys)?;
    if !schur.all_stable(sys) {
        require_stable(sys, "controllability Gramian")?;
        return Err(Error::Unstable("the Hankel singular values exist only for a stable model".into()));
    }
    Ok(BalancingFactors::new(&schur, sys.dt().is_some(), 0)?.sigma)
}

impl SchurCoordinates {
    /// One Schur decomposition that carries `[B Cᵀ]` along instead of forming `Q`.
    fn new(sys: &StateSpace) -> Result<Self> {
        let (n, m, p) = (sys.order(), sys.n_inputs(), sys.n_outputs());
        let (b, c) = (sys.b(), sys.c());
        let x = Mat::from_fn(n, m + p, |i, j| if j < m { b[(i, j)] } else { c[(j - m, i)] });
        let (t, xt) = real_schur_applied(sys.a(), &x)?;
        Ok(Self { t, b: Mat::from_fn(n, m, |i, j| xt[(i, j)]), c: Mat::from_fn(p, n, |i, j| xt[(j, m + i)]) })
    }

    /// The model's Schur coordinates, computed on first use and kept with the model
    /// ([`StateSpace::schur_cache`]).
    fn of(sys: &StateSpace) -> Result<Arc<Self>> {
        if let Some(coords) = sys.schur_cache().get() {
            return Ok(coords.clone());
        }
        let coords = Arc::new(Self::new(sys)?);
        Ok(sys.schur_cache().get_or_init(|| coords).clone())
    }

    /// Whether every eigenvalue of `T` is a stable pole of `sys`.
    fn all_stable(&self, sys: &StateSpace) -> bool {
        quasi_triangular_eigenvalues(&self.t).into_iter().all(|z| is_stable_pole(sys, z))
    }
}

/// Strict stability of one pole in the model's time domain (poles on the boundary are unstable).
fn is_stable_pole(sys: &StateSpace, z: faer::c64) -> bool {
    match sys.dt() {
        None => z.re < 0.0,
        Some(_) => z.norm() < 1.0,
    }
}

/// Balanced truncation to `order` states (the square-root or balancing-free square-root method).
///
/// Unstable models are split, their unstable part kept (see the module documentation). Errors with
/// [`Error::InvalidArgument`] when `order` is 0, not below the model's order, below the number of
/// unstable poles, or above the number of non-negligible Hankel singular values.
pub fn balanced_truncation(sys: &StateSpace, order: usize, method: TruncationMethod) -> Result<Reduction> {
    reduce(sys, order, Kind::Truncate(method))
}

/// Singular perturbation approximation (balanced residualisation) to `order` states: keeps the DC
/// gain exactly. Unstable models and errors as in [`balanced_truncation`].
pub fn singular_perturbation(sys: &StateSpace, order: usize) -> Result<Reduction> {
    reduce(sys, order, Kind::Residualise)
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    Truncate(TruncationMethod),
    Residualise,
}

/// The Gramian factors, all the singular values of `L_oᵀ L_c = U Σ Vᵀ` and its leading singular
/// vectors (the columns of `u`, `v`) of a stable model, all in the coordinates
/// of the real Schur form `A = Q_s T Q_sᵀ` (`L_c = Q_s L̃_c`, `L_o = Q_s L̃_o`, and
/// `L_oᵀ L_c = L̃_oᵀ L̃_c`: the SVD and the Hankel singular values are the same).
struct BalancingFactors {
    lc: Mat<f64>,
    lo: Mat<f64>,
    u: Mat<f64>,
    v: Mat<f64>,
    sigma: Vec<f64>,
}

impl BalancingFactors {
    /// `vectors`: how many leading singular vector pairs to compute.
    fn new(schur: &SchurCoordinates, discrete: bool, vectors: usize) -> Result<Self> {
        let n = schur.t.nrows();
        if n == 0 {
            let empty = Mat::zeros(0, 0);
            return Ok(Self {
                lc: empty.clone(),
                lo: empty.clone(),
                u: empty.clone(),
                v: empty,
                sigma: vec![],
            });
        }
        let (lc, lo) = schur_gramian_factors(&schur.t, &schur.b, &schur.c, discrete)?;
        let m = lo.transpose() * &lc;
        let (sigma, u, v) = svd_leading(&m, vectors)?;
        Ok(Self { lc, lo, u, v, sigma })
    }
}

/// A square root `L` with `G = L Lᵀ` of a symmetric positive semidefinite Gramian: `V Λ^{1/2}` from
/// its eigendecomposition, with rounding-level negative eigenvalues set to zero (the reference the
/// tests hold Hammarling's factors to).
#[cfg(test)]
fn gramian_factor(g: &Mat<f64>, which: &str) -> Result<Mat<f64>> {
    use faer::Side;
    let n = g.nrows();
    let evd = g
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| Error::Numerical(format!("eigendecomposition of the {which} Gramian failed: {e:?}")))?;
    let s = evd.S();
    let u = evd.U();
    Ok(Mat::from_fn(n, n, |i, j| u[(i, j)] * s[j].max(0.0).sqrt()))
}

fn reduce(sys: &StateSpace, order: usize, kind: Kind) -> Result<Reduction> {
    let n = sys.order();
    if order == 0 {
        return Err(Error::InvalidArgument(
            "reduced order 0 would leave only the feedthrough D (a static gain); ask for at least 1 state"
                .into(),
        ));
    }
    if order >= n {
        return Err(Error::InvalidArgument(format!(
            "the reduced order ({order}) must be less than the model's order ({n})"
        )));
    }
    let stable = |z: faer::c64| is_stable_pole(sys, z);
    let coords = SchurCoordinates::of(sys)?;
    let n_unstable = quasi_triangular_eigenvalues(&coords.t).into_iter().filter(|z| !stable(*z)).count();
    if n_unstable == 0 {
        let (a, b, c, d, hsv, bound) = reduce_stable(&coords, sys.d(), sys.dt().is_some(), order, kind)?;
        let system = StateSpace::new(a, b, c, d, sys.dt())?;
        return Ok(Reduction {
            system,
            hankel_singular_values: hsv,
            error_bound: bound,
            unstable_states_kept: 0,
        });
    }
    if order < n_unstable {
        return Err(Error::InvalidArgument(format!(
            "the model has {n_unstable} unstable poles, which are kept whole; the reduced order ({order}) must be \
             at least {n_unstable}"
        )));
    }
    let Split { stable: stable_part, t22, b2, cu } = split(sys, stable)?;
    let (m, p, nu) = (sys.n_inputs(), sys.n_outputs(), t22.nrows());
    let (ar, br, cr, dr, hsv, bound) =
        reduce_stable(&stable_part, sys.d(), sys.dt().is_some(), order - nu, kind)?;
    let r = ar.nrows();
    let a_new = Mat::from_fn(r + nu, r + nu, |i, j| match (i < r, j < r) {
        (true, true) => ar[(i, j)],
        (false, false) => t22[(i - r, j - r)],
        _ => 0.0,
    });
    let b_new = Mat::from_fn(r + nu, m, |i, j| if i < r { br[(i, j)] } else { b2[(i - r, j)] });
    let c_new = Mat::from_fn(p, r + nu, |i, j| if j < r { cr[(i, j)] } else { cu[(i, j - r)] });
    let system = StateSpace::new(a_new, b_new, c_new, dr, sys.dt())?;
    Ok(Reduction { system, hankel_singular_values: hsv, error_bound: bound, unstable_states_kept: nu })
}

/// The additive decomposition `G = G_s + G_u` of the module docs: `G_s` in real Schur
/// coordinates (`T₁₁, B₁ − X B₂, C₁`), and `G_u`'s `T₂₂, B₂, C₁ X + C₂` (its `D` is zero).
struct Split {
    stable: SchurCoordinates,
    t22: Mat<f64>,
    b2: Mat<f64>,
    cu: Mat<f64>,
}

fn split(sys: &StateSpace, stable: impl Fn(faer::c64) -> bool) -> Result<Split> {
    // The split needs the Schur vectors themselves.
    let (schur, ns) = reorder_stable_first(real_schur(sys.a().as_ref())?, stable)?;
    let nu = sys.order() - ns;
    let (t, u) = (&schur.t, &schur.q);
    let t11 = Mat::from_fn(ns, ns, |i, j| t[(i, j)]);
    let t12 = Mat::from_fn(ns, nu, |i, j| t[(i, ns + j)]);
    let t22 = Mat::from_fn(nu, nu, |i, j| t[(ns + i, ns + j)]);
    // T11 X − X T22 + T12 = 0  ⇔  T11 X + X (−T22) = −T12
    let x = solve_quasi_triangular_sylvester(t11.as_ref(), (-&t22).as_ref(), (-&t12).as_ref())?;
    let bt = u.transpose() * sys.b();
    let ct = sys.c() * u;
    let (m, p) = (sys.n_inputs(), sys.n_outputs());
    let b1 = Mat::from_fn(ns, m, |i, j| bt[(i, j)]);
    let b2 = Mat::from_fn(nu, m, |i, j| bt[(ns + i, j)]);
    let c1 = Mat::from_fn(p, ns, |i, j| ct[(i, j)]);
    let c2 = Mat::from_fn(p, nu, |i, j| ct[(i, ns + j)]);
    let bs = &b1 - &x * &b2;
    let cu = &c1 * &x + &c2;
    // T11 is already in real Schur form.
    Ok(Split { stable: SchurCoordinates { t: t11, b: bs, c: c1 }, t22, b2, cu })
}

/// The stable part `G_s` of `G = G_s + G_u` (module docs, "Unstable models") and the number of
/// unstable poles left out; a model without unstable poles comes back as it is. For identified
/// models whose unstable poles are noise modes, which reduction would otherwise keep whole.
pub fn stable_part(sys: &StateSpace) -> Result<(StateSpace, usize)> {
    // The common case, a stable model, needs no Schur vectors: the Schur coordinates answer it, and
    // the reduction that usually follows reuses them (they are kept with the model and its clone).
    if SchurCoordinates::of(sys)?.all_stable(sys) {
        return Ok((sys.clone(), 0));
    }
    let Split { stable, t22, .. } = split(sys, |z| is_stable_pole(sys, z))?;
    if t22.nrows() == 0 {
        return Ok((sys.clone(), 0));
    }
    let g = StateSpace::new(stable.t, stable.b, stable.c, sys.d().clone(), sys.dt())?;
    Ok((g, t22.nrows()))
}

/// `(A, B, C, D)` of a realisation.
type Realisation = (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>);
/// A reduced realisation with the Hankel singular values and the error bound.
type Reduced = (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>, Vec<f64>, f64);

/// Reduces a stable model to `r` states (`r = 0` allowed: only the static part remains).
/// The model is given in real Schur coordinates; the projection is built and applied in them.
fn reduce_stable(
    schur: &SchurCoordinates,
    d: &Mat<f64>,
    discrete: bool,
    r: usize,
    kind: Kind,
) -> Result<Reduced> {
    let n = schur.t.nrows();
    // residualisation keeps all the non-negligible states in the balanced realisation first
    let vectors = if matches!(kind, Kind::Residualise) { n } else { r };
    let f = BalancingFactors::new(schur, discrete, vectors)?;
    let sigma1 = f.sigma.first().copied().unwrap_or(0.0);
    let n_min = f.sigma.iter().filter(|&&s| s > NEGLIGIBLE_HSV * sigma1).count();
    if r > n_min {
        return Err(Error::InvalidArgument(format!(
            "only {n_min} of the {n} Hankel singular values of the (stable part of the) model are non-negligible \
             (σ_{} = {:.3e}, σ₁ = {sigma1:.3e}); the rest are uncontrollable or unobservable states, so the \
             stable part can be reduced to at most {n_min} states",
            r,
            f.sigma[r - 1]
        )));
    }
    let bound = 2.0 * f.sigma[r..].iter().sum::<f64>();
    let hsv = f.sigma.clone();
    let (a, b, c) = (&schur.t, &schur.b, &schur.c);
    let (wl_t, wr) = match kind {
        Kind::Truncate(TruncationMethod::SquareRoot) => square_root_projection(&f, r),
        Kind::Truncate(TruncationMethod::BalancingFreeSquareRoot) => balancing_free_projection(&f, r)?,
        Kind::Residualise => square_root_projection(&f, n_min),
    };
    let ab = &wl_t * a * &wr;
    let bb = &wl_t * b;
    let cb = c * &wr;
    match kind {
        Kind::Truncate(_) => Ok((ab, bb, cb, d.clone(), hsv, bound)),
        Kind::Residualise => {
            let (ar, br, cr, dr) = residualise(&ab, &bb, &cb, d, r, discrete)?;
            Ok((ar, br, cr, dr, hsv, bound))
        }
    }
}

/// `(W_lᵀ, W_r)` of the square-root method for `r` states.
fn square_root_projection(f: &BalancingFactors, r: usize) -> (Mat<f64>, Mat<f64>) {
    let n = f.lc.nrows();
    let inv_sqrt: Vec<f64> = f.sigma[..r].iter().map(|s| 1.0 / s.sqrt()).collect();
    let u1 = Mat::from_fn(n, r, |i, j| f.u[(i, j)] * inv_sqrt[j]);
    let v1 = Mat::from_fn(n, r, |i, j| f.v[(i, j)] * inv_sqrt[j]);
    let wl_t = u1.transpose() * f.lo.transpose();
    let wr = &f.lc * &v1;
    (wl_t, wr)
}

/// `(W_lᵀ, W_r)` of the balancing-free square-root method for `r` states.
fn balancing_free_projection(f: &BalancingFactors, r: usize) -> Result<(Mat<f64>, Mat<f64>)> {
    let n = f.lc.nrows();
    if r == 0 {
        return Ok((Mat::zeros(0, n), Mat::zeros(n, 0)));
    }
    let v1 = Mat::from_fn(n, r, |i, j| f.v[(i, j)]);
    let u1 = Mat::from_fn(n, r, |i, j| f.u[(i, j)]);
    let x = (&f.lc * &v1).qr().compute_thin_Q();
    let y = (&f.lo * &u1).qr().compute_thin_Q();
    let ytx = y.transpose() * &x;
    let wl_t = ytx.partial_piv_lu().solve(y.transpose());
    if !wl_t.norm_max().is_finite() {
        return Err(Error::Numerical("the balancing-free projection is singular (Yᵀ X)".into()));
    }
    Ok((wl_t, x))
}

/// Residualises the states `r..` of a (balanced) realisation.
fn residualise(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    d: &Mat<f64>,
    r: usize,
    discrete: bool,
) -> Result<Realisation> {
    let n = a.nrows();
    let k = n - r;
    let (m, p) = (b.ncols(), c.nrows());
    let sub = |mat: &Mat<f64>, r0: usize, nr: usize, c0: usize, nc: usize| {
        Mat::from_fn(nr, nc, |i, j| mat[(r0 + i, c0 + j)])
    };
    let a11 = sub(a, 0, r, 0, r);
    let a12 = sub(a, 0, r, r, k);
    let a21 = sub(a, r, k, 0, r);
    let a22 = sub(a, r, k, r, k);
    let b1 = sub(b, 0, r, 0, m);
    let b2 = sub(b, r, k, 0, m);
    let c1 = sub(c, 0, p, 0, r);
    let c2 = sub(c, 0, p, r, k);
    // continuous: x₂ = −A₂₂⁻¹(A₂₁x₁ + B₂u); discrete: x₂ = (I − A₂₂)⁻¹(A₂₁x₁ + B₂u)
    let m22 = if discrete { Mat::<f64>::identity(k, k) - &a22 } else { -&a22 };
    let lu = m22.partial_piv_lu();
    let s_a21 = lu.solve(&a21);
    let s_b2 = lu.solve(&b2);
    if !(s_a21.norm_max().is_finite() && s_b2.norm_max().is_finite()) {
        return Err(Error::Numerical("singular perturbation: the residualised block is singular".into()));
    }
    Ok((&a11 + &a12 * &s_a21, &b1 + &a12 * &s_b2, &c1 + &c2 * &s_a21, d + &c2 * &s_b2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lyapunov::{controllability_gramian, observability_gramian};
    use crate::schur::tests::{eigen_mismatch, random_matrix};
    use faer::c64;
    use proptest::prelude::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    /// `G(s) = C (sI − A)⁻¹ B + D` at a complex point (a small dense complex solve of our own).
    fn transfer_at(sys: &StateSpace, s: c64) -> Mat<c64> {
        let n = sys.order();
        let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
        let cx = |m: &Mat<f64>| Mat::from_fn(m.nrows(), m.ncols(), |i, j| c64::new(m[(i, j)], 0.0));
        let si_a =
            Mat::from_fn(n, n, |i, j| if i == j { s } else { c64::new(0.0, 0.0) } - c64::new(a[(i, j)], 0.0));
        let x = si_a.partial_piv_lu().solve(cx(b));
        cx(c) * x + cx(d)
    }

    /// The largest singular value, from the eigenvalues of `GᴴG` when `G` has at most two columns.
    fn sigma_max(g: &Mat<c64>) -> f64 {
        let col = |j: usize| (0..g.nrows()).map(move |i| g[(i, j)]);
        match g.ncols() {
            1 => col(0).map(|z| z.norm_sqr()).sum::<f64>().sqrt(),
            2 => {
                let a: f64 = col(0).map(|z| z.norm_sqr()).sum();
                let d: f64 = col(1).map(|z| z.norm_sqr()).sum();
                let b: c64 = col(0).zip(col(1)).map(|(x, y)| x.conj() * y).sum();
                (0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b.norm_sqr()).sqrt()).sqrt()
            }
            _ => g.singular_values().unwrap()[0],
        }
    }

    /// A model in real Schur coordinates, `(T, Uᵀ B, C U, D)`, so that `(sI − T)⁻¹` costs one
    /// quasi-triangular back substitution per frequency (fast even in unoptimised test builds).
    struct SchurModel {
        t: Mat<f64>,
        b: Mat<f64>,
        c: Mat<f64>,
        d: Mat<f64>,
        blocks: Vec<(usize, usize)>,
    }

    impl SchurModel {
        fn new(sys: &StateSpace) -> Self {
            let schur = real_schur(sys.a().as_ref()).unwrap();
            let blocks = schur.blocks();
            let b = schur.q.transpose() * sys.b();
            let c = sys.c() * &schur.q;
            Self { t: schur.t, b, c, d: sys.d().clone(), blocks }
        }

        fn at(&self, s: c64) -> Mat<c64> {
            let (n, m, p) = (self.t.nrows(), self.b.ncols(), self.c.nrows());
            let mut x = vec![vec![c64::new(0.0, 0.0); m]; n];
            for &(i0, size) in self.blocks.iter().rev() {
                for j in 0..m {
                    let mut rhs = [c64::new(0.0, 0.0); 2];
                    for (r, v) in rhs.iter_mut().enumerate().take(size) {
                        let row = i0 + r;
                        let mut acc = c64::new(self.b[(row, j)], 0.0);
                        for (k, xk) in x.iter().enumerate().skip(i0 + size) {
                            acc += xk[j] * self.t[(row, k)];
                        }
                        *v = acc;
                    }
                    // (sI − T_II) x_I = rhs
                    if size == 1 {
                        x[i0][j] = rhs[0] / (s - self.t[(i0, i0)]);
                    } else {
                        let m11 = s - self.t[(i0, i0)];
                        let m12 = c64::new(-self.t[(i0, i0 + 1)], 0.0);
                        let m21 = c64::new(-self.t[(i0 + 1, i0)], 0.0);
                        let m22 = s - self.t[(i0 + 1, i0 + 1)];
                        let det = m11 * m22 - m12 * m21;
                        x[i0][j] = (rhs[0] * m22 - m12 * rhs[1]) / det;
                        x[i0 + 1][j] = (m11 * rhs[1] - m21 * rhs[0]) / det;
                    }
                }
            }
            Mat::from_fn(p, m, |i, j| {
                let mut acc = c64::new(self.d[(i, j)], 0.0);
                for (k, xk) in x.iter().enumerate() {
                    acc += xk[j] * self.c[(i, k)];
                }
                acc
            })
        }
    }

    /// The points of the imaginary axis (continuous) or the unit circle (discrete) where the H∞ norm
    /// is sampled: a log grid over the poles' frequency range plus the pole frequencies themselves.
    fn frequency_grid(systems: &[&StateSpace]) -> Vec<c64> {
        let discrete = systems[0].is_discrete();
        let mut marks: Vec<f64> = Vec::new();
        for sys in systems {
            for z in crate::poles::eigenvalues(sys.a().as_ref()).unwrap() {
                marks.push(if discrete { z.arg().abs() } else { z.norm() });
                marks.push(z.im.abs());
            }
        }
        let mut w: Vec<f64> = vec![0.0];
        if discrete {
            w.extend((0..=800).map(|k| std::f64::consts::PI * (k as f64 / 800.0).powi(2)));
        } else {
            let lo = marks.iter().copied().filter(|&m| m > 0.0).fold(f64::INFINITY, f64::min).min(1.0) * 1e-3;
            let hi = marks.iter().copied().fold(1.0, f64::max) * 1e3;
            w.extend((0..=800).map(|k| lo * (hi / lo).powf(k as f64 / 800.0)));
        }
        // refine around every pole frequency, where the peaks are
        for &m in &marks {
            for f in [0.98, 0.99, 0.995, 1.0, 1.005, 1.01, 1.02] {
                w.push(m * f);
            }
        }
        w.into_iter().map(|w| if discrete { c64::new(w.cos(), w.sin()) } else { c64::new(0.0, w) }).collect()
    }

    /// max over the grid of σ_max(G − G_r), evaluated on the realisation of the difference
    /// `(diag(A, A_r), [B; B_r], [C −C_r], D − D_r)` (one solve per point).
    fn hinf_error(g: &StateSpace, gr: &StateSpace) -> f64 {
        let (n, r) = (g.order(), gr.order());
        let a = Mat::from_fn(n + r, n + r, |i, j| match (i < n, j < n) {
            (true, true) => g.a()[(i, j)],
            (false, false) => gr.a()[(i - n, j - n)],
            _ => 0.0,
        });
        let b =
            Mat::from_fn(n + r, g.n_inputs(), |i, j| if i < n { g.b()[(i, j)] } else { gr.b()[(i - n, j)] });
        let c = Mat::from_fn(
            g.n_outputs(),
            n + r,
            |i, j| if j < n { g.c()[(i, j)] } else { -gr.c()[(i, j - n)] },
        );
        let diff = StateSpace::new(a, b, c, g.d() - gr.d(), g.dt()).unwrap();
        let model = SchurModel::new(&diff);
        frequency_grid(&[g, gr]).into_iter().map(|s| sigma_max(&model.at(s))).fold(0.0, f64::max)
    }

    // ---------- SLICOT AB09AD ----------

    fn slicot_file(name: &str) -> String {
        let path = format!("{}/../../data/slicot/{name}", env!("CARGO_MANIFEST_DIR"));
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
    }

    /// The AB09AD example system and its TOL, read from data/slicot/AB09AD.dat (free format:
    /// N M P NR TOL DICO JOB EQUIL ORDSEL, then A, B, C row by row).
    fn ab09ad_system() -> (StateSpace, f64) {
        let text = slicot_file("AB09AD.dat");
        let mut lines = text.lines().skip(1);
        let header: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
        let n: usize = header[0].parse().unwrap();
        let m: usize = header[1].parse().unwrap();
        let p: usize = header[2].parse().unwrap();
        let tol: f64 = header[4].parse().unwrap();
        assert_eq!(header[5], "C", "the example is continuous-time");
        let numbers: Vec<f64> =
            lines.flat_map(|l| l.split_whitespace().map(|x| x.parse::<f64>().unwrap())).collect();
        assert_eq!(numbers.len(), n * n + n * m + p * n);
        let a = Mat::from_fn(n, n, |i, j| numbers[i * n + j]);
        let b = Mat::from_fn(n, m, |i, j| numbers[n * n + i * m + j]);
        let c = Mat::from_fn(p, n, |i, j| numbers[n * n + n * m + i * n + j]);
        (StateSpace::continuous(a, b, c, Mat::zeros(p, m)).unwrap(), tol)
    }

    /// The expected results of data/slicot/AB09AD.res: order, HSVs and the reduced Ar, Br, Cr.
    fn ab09ad_results() -> (usize, Vec<f64>, StateSpace) {
        let text = slicot_file("AB09AD.res");
        let lines: Vec<&str> = text.lines().collect();
        let order: usize = lines
            .iter()
            .find(|l| l.contains("order of reduced model"))
            .unwrap()
            .split('=')
            .nth(1)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        let after = |title: &str, rows: usize| -> Vec<Vec<f64>> {
            let at = lines.iter().position(|l| l.contains(title)).unwrap();
            lines[at + 1..at + 1 + rows]
                .iter()
                .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
                .collect()
        };
        let hsv = after("Hankel singular values", 1).remove(0);
        let ar = after("matrix Ar", order);
        let br = after("matrix Br", order);
        let cr = after("matrix Cr", 3);
        let to_mat = |rows: &Vec<Vec<f64>>| Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j]);
        let sys = StateSpace::continuous(to_mat(&ar), to_mat(&br), to_mat(&cr), Mat::zeros(3, 2)).unwrap();
        (order, hsv, sys)
    }

    #[test]
    fn slicot_ab09ad_hankel_singular_values() {
        let (sys, tol) = ab09ad_system();
        let (order, expected, _) = ab09ad_results();
        let hsv = hankel_singular_values(&sys).unwrap();
        assert_eq!(hsv.len(), 7);
        for (i, (got, want)) in hsv.iter().zip(&expected).enumerate() {
            assert!((got - want).abs() <= 0.5e-4 + 1e-12, "σ{} = {got:.6}, SLICOT {want:.4}", i + 1);
        }
        // ORDSEL = 'A': the order is the number of Hankel singular values above TOL
        assert_eq!(hsv.iter().filter(|&&s| s > tol).count(), order);
    }

    #[test]
    fn slicot_ab09ad_reduced_model() {
        let (sys, _) = ab09ad_system();
        let (order, expected_hsv, slicot) = ab09ad_results();
        for method in [TruncationMethod::BalancingFreeSquareRoot, TruncationMethod::SquareRoot] {
            let red = balanced_truncation(&sys, order, method).unwrap();
            let ours = &red.system;
            assert_eq!(ours.order(), 5);
            assert_eq!(ours.d(), &Mat::<f64>::zeros(3, 2));
            assert_eq!(red.unstable_states_kept, 0);
            let bound: f64 = 2.0 * expected_hsv[5..].iter().sum::<f64>();
            assert!((red.error_bound - bound).abs() < 2e-4, "bound {} vs {bound}", red.error_bound);
            // poles: SLICOT's printed Ar has 4 decimals
            let mismatch = eigen_mismatch(
                &crate::poles::eigenvalues(ours.a().as_ref()).unwrap(),
                &crate::poles::eigenvalues(slicot.a().as_ref()).unwrap(),
            );
            assert!(mismatch < 2e-3, "{method:?}: poles differ by {mismatch:e}");
            // Markov parameters C Aᵏ B, k = 0..3 (basis independent)
            let (mut ours_k, mut slicot_k) = (ours.b().clone(), slicot.b().clone());
            for k in 0..4 {
                let (mo, ms) = (ours.c() * &ours_k, slicot.c() * &slicot_k);
                let scale = ms.norm_max();
                assert!((&mo - &ms).norm_max() < 2e-3 * scale, "{method:?}: Markov parameter {k} differs");
                ours_k = ours.a() * &ours_k;
                slicot_k = slicot.a() * &slicot_k;
            }
            // frequency response
            for w in [0.0, 0.01, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 100.0] {
                let s = c64::new(0.0, w);
                let (go, gs) = (transfer_at(ours, s), transfer_at(&slicot, s));
                let diff = sigma_max(&(&go - &gs));
                assert!(diff < 2e-3 * sigma_max(&gs), "{method:?}: G(j{w}) differs by {diff:e}");
            }
            // Glover's bound on the true error
            let err = hinf_error(&sys, ours);
            assert!(err <= red.error_bound + 1e-8, "‖G − Gr‖∞ ≈ {err} > bound {}", red.error_bound);
            assert!(err > 0.5 * expected_hsv[5], "the error cannot be below σ₆");
        }
    }

    #[test]
    fn square_root_result_is_balanced_and_equals_the_balancing_free_one() {
        let (sys, _) = ab09ad_system();
        let sr = balanced_truncation(&sys, 5, TruncationMethod::SquareRoot).unwrap();
        let bf = balanced_truncation(&sys, 5, TruncationMethod::BalancingFreeSquareRoot).unwrap();
        let p = controllability_gramian(&sr.system).unwrap();
        let q = observability_gramian(&sr.system).unwrap();
        let sigma = Mat::from_fn(5, 5, |i, j| if i == j { sr.hankel_singular_values[i] } else { 0.0 });
        assert!((&p - &sigma).norm_max() < 1e-10, "P is not Σ");
        assert!((&q - &sigma).norm_max() < 1e-10, "Q is not Σ");
        for w in [0.0, 0.3, 3.0, 30.0] {
            let s = c64::new(0.0, w);
            assert!(sigma_max(&(transfer_at(&sr.system, s) - transfer_at(&bf.system, s))) < 1e-10);
        }
    }

    #[test]
    fn singular_perturbation_keeps_the_dc_gain_and_truncation_does_not() {
        let (sys, _) = ab09ad_system();
        let g0 = sys.dc_gain().unwrap();
        let spa = singular_perturbation(&sys, 5).unwrap();
        let bt = balanced_truncation(&sys, 5, TruncationMethod::SquareRoot).unwrap();
        assert!((spa.system.dc_gain().unwrap() - &g0).norm_max() < 1e-10 * g0.norm_max());
        let bt_dc_error = (bt.system.dc_gain().unwrap() - &g0).norm_max();
        assert!(bt_dc_error > 1e-3, "truncation happened to keep DC: {bt_dc_error:e}");
        let err = hinf_error(&sys, &spa.system);
        assert!(err <= spa.error_bound + 1e-8);
        assert!(spa.system.is_stable().unwrap());
    }

    /// The one-Schur-form path (observability equation through the reversed transpose) agrees with
    /// Gramians solved separately from the public solvers (a second Schur form, of `Aᵀ`), on an
    /// order-48 discrete model with poles near the unit circle.
    #[test]
    fn hankel_singular_values_match_separately_solved_gramians() {
        let mut rng = StdRng::seed_from_u64(48);
        let n = 48;
        let a0 = random_matrix(&mut rng, n, n);
        let rho = a0.eigenvalues().unwrap().iter().map(|z| z.norm()).fold(0.0, f64::max);
        let a = Mat::from_fn(n, n, |i, j| a0[(i, j)] * 0.99 / rho);
        let sys = StateSpace::discrete(
            a,
            random_matrix(&mut rng, n, 1),
            random_matrix(&mut rng, 1, n),
            Mat::zeros(1, 1),
            0.1,
        )
        .unwrap();
        let hsv = hankel_singular_values(&sys).unwrap();
        let lc = gramian_factor(&controllability_gramian(&sys).unwrap(), "c").unwrap();
        let lo = gramian_factor(&observability_gramian(&sys).unwrap(), "o").unwrap();
        let reference = (lo.transpose() * &lc).singular_values().unwrap();
        for i in 0..n {
            assert!(
                (hsv[i] - reference[i]).abs() <= 1e-9 * reference[0],
                "σ{} = {} vs {}",
                i + 1,
                hsv[i],
                reference[i]
            );
        }
        assert!(hsv[3] > 1e-3 * hsv[0]);
    }

    /// A continuous SISO model in balanced form with prescribed Hankel singular values:
    /// `A_ij = −b_i b_j / (σ_i + σ_j)`, `B = b`, `C = bᵀ` gives `A Σ + Σ Aᵀ + B Bᵀ = 0` and
    /// `Aᵀ Σ + Σ A + Cᵀ C = 0` entry by entry (`A` is symmetric), so `P = Q = Σ`, and `A` is negative
    /// definite (a Cauchy matrix scaled by `b`). A random orthogonal change of basis hides the
    /// structure; Tustin's bilinear transform keeps the Hankel singular values, so the discrete
    /// model must give the same ones.
    #[test]
    fn prescribed_hankel_singular_values_are_recovered() {
        let mut rng = StdRng::seed_from_u64(77);
        let sigma = [4.0, 2.0, 1.0, 0.3, 0.1, 0.03, 1e-2, 3e-3, 1e-3, 1e-4];
        let n = sigma.len();
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..1.5)).collect();
        let a = Mat::from_fn(n, n, |i, j| -b[i] * b[j] / (sigma[i] + sigma[j]));
        let q = random_matrix(&mut rng, n, n).qr().compute_Q();
        let sys = StateSpace::continuous(
            q.transpose() * &a * &q,
            q.transpose() * Mat::from_fn(n, 1, |i, _| b[i]),
            Mat::from_fn(1, n, |_, j| b[j]) * &q,
            Mat::zeros(1, 1),
        )
        .unwrap();
        let discrete = sys.c2d(0.05, crate::convert::Discretization::Tustin { prewarp_hz: None }).unwrap();
        for model in [&sys, &discrete] {
            let hsv = hankel_singular_values(model).unwrap();
            for (i, (got, want)) in hsv.iter().zip(&sigma).enumerate() {
                assert!(
                    (got - want).abs() <= 1e-12 * sigma[0] + 1e-9 * want,
                    "σ{} = {got:e}, prescribed {want:e} (dt = {:?})",
                    i + 1,
                    model.dt()
                );
            }
            let red = balanced_truncation(model, 3, TruncationMethod::SquareRoot).unwrap();
            let bound = 2.0 * sigma[3..].iter().sum::<f64>();
            assert!((red.error_bound - bound).abs() < 1e-10 * bound);
        }
    }

    // ---------- unstable models, arguments ----------

    fn random_stable(rng: &mut StdRng, n: usize, m: usize, p: usize, discrete: bool) -> StateSpace {
        let a0 = random_matrix(rng, n, n);
        let eig = a0.eigenvalues().unwrap();
        let a = if discrete {
            let rho = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);
            let target = rng.random_range(0.3..0.95);
            Mat::from_fn(n, n, |i, j| a0[(i, j)] * target / rho)
        } else {
            let abscissa = eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            let shift = abscissa + rng.random_range(0.05..1.0);
            Mat::from_fn(n, n, |i, j| a0[(i, j)] - if i == j { shift } else { 0.0 })
        };
        let dt = discrete.then_some(0.01);
        StateSpace::new(a, random_matrix(rng, n, m), random_matrix(rng, p, n), random_matrix(rng, p, m), dt)
            .unwrap()
    }

    #[test]
    fn unstable_part_is_kept_whole() {
        let mut rng = StdRng::seed_from_u64(51);
        for discrete in [false, true] {
            // a stable model of order 8 plus two unstable modes, mixed by a random basis change
            let stable = random_stable(&mut rng, 8, 2, 2, discrete);
            let unstable_a = if discrete {
                crate::statespace::mat(&[&[1.2, 0.5], &[-0.5, 1.2]])
            } else {
                crate::statespace::mat(&[&[0.3, 2.0], &[-2.0, 0.3]])
            };
            let n = 10;
            let a_block = Mat::from_fn(n, n, |i, j| match (i < 8, j < 8) {
                (true, true) => stable.a()[(i, j)],
                (false, false) => unstable_a[(i - 8, j - 8)],
                (true, false) => 0.3 * ((i + j) as f64).sin(),
                _ => 0.0,
            });
            let t = random_matrix(&mut rng, n, n) + Mat::<f64>::identity(n, n).as_ref() * faer::Scale(3.0);
            let t_inv = t.partial_piv_lu().solve(Mat::<f64>::identity(n, n));
            let a = &t * &a_block * &t_inv;
            let b = &t * Mat::from_fn(n, 2, |i, j| if i < 8 { stable.b()[(i, j)] } else { 1.0 + j as f64 });
            let c =
                Mat::from_fn(2, n, |i, j| if j < 8 { stable.c()[(i, j)] } else { 0.5 - i as f64 }) * &t_inv;
            let sys = StateSpace::new(a, b, c, stable.d().clone(), stable.dt()).unwrap();
            assert!(matches!(hankel_singular_values(&sys), Err(Error::Unstable(_))));
            let err = balanced_truncation(&sys, 1, TruncationMethod::SquareRoot).unwrap_err();
            assert!(err.to_string().contains("2 unstable poles"), "{err}");
            for red in [
                balanced_truncation(&sys, 5, TruncationMethod::BalancingFreeSquareRoot).unwrap(),
                balanced_truncation(&sys, 2, TruncationMethod::SquareRoot).unwrap(),
                singular_perturbation(&sys, 6).unwrap(),
            ] {
                assert_eq!(red.unstable_states_kept, 2);
                assert_eq!(red.hankel_singular_values.len(), 8);
                let poles = crate::poles::eigenvalues(red.system.a().as_ref()).unwrap();
                for z in crate::poles::eigenvalues(unstable_a.as_ref()).unwrap() {
                    let closest = poles.iter().map(|p| (p - z).norm()).fold(f64::INFINITY, f64::min);
                    assert!(closest < 1e-9, "unstable pole {z} lost ({closest:e})");
                }
                let err = hinf_error(&sys, &red.system);
                assert!(err <= red.error_bound + 1e-8, "‖G − Gr‖ ≈ {err} > {}", red.error_bound);
            }
        }
    }

    #[test]
    fn invalid_orders_are_explained() {
        let (sys, _) = ab09ad_system();
        let err = balanced_truncation(&sys, 7, TruncationMethod::SquareRoot).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument(_)) && err.to_string().contains("less than"), "{err}");
        let err = singular_perturbation(&sys, 9).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument(_)), "{err}");
        let err = balanced_truncation(&sys, 0, TruncationMethod::SquareRoot).unwrap_err();
        assert!(err.to_string().contains("feedthrough D"), "{err}");
        // a non-minimal model: the second state is unobservable, so only one HSV is nonzero
        let a = crate::statespace::mat(&[&[-1.0, 0.0, 0.0], &[0.0, -2.0, 0.0], &[0.0, 0.0, -3.0]]);
        let b = crate::statespace::mat(&[&[1.0], &[1.0], &[0.0]]);
        let c = crate::statespace::mat(&[&[1.0, 0.0, 1.0]]);
        let nonminimal = StateSpace::continuous(a, b, c, Mat::zeros(1, 1)).unwrap();
        let err = balanced_truncation(&nonminimal, 2, TruncationMethod::SquareRoot).unwrap_err();
        assert!(err.to_string().contains("only 1 of the 3"), "{err}");
        let red = balanced_truncation(&nonminimal, 1, TruncationMethod::SquareRoot).unwrap();
        assert!(red.error_bound < 1e-12);
        assert!((red.system.a()[(0, 0)] + 1.0).abs() < 1e-10);
    }

    // ---------- properties ----------

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

        #[test]
        fn glover_bound_holds_and_the_reduced_model_is_stable(
            seed in any::<u64>(),
            n in 2usize..=12,
            mimo in any::<bool>(),
            discrete in any::<bool>(),
            fraction in 0.0f64..1.0,
        ) {
            let mut rng = StdRng::seed_from_u64(seed);
            let io = if mimo { 2 } else { 1 };
            let sys = random_stable(&mut rng, n, io, io, discrete);
            let r = 1 + ((n - 1) as f64 * fraction) as usize % (n - 1);
            let hsv = hankel_singular_values(&sys).unwrap();
            prop_assert!(hsv.windows(2).all(|w| w[0] >= w[1]));
            // a (numerically) non-minimal random model cannot be reduced to r states meaningfully
            prop_assume!(hsv[r - 1] > 1e-8 * hsv[0]);
            for method in [TruncationMethod::SquareRoot, TruncationMethod::BalancingFreeSquareRoot] {
                let red = balanced_truncation(&sys, r, method).unwrap();
                prop_assert_eq!(red.system.order(), r);
                prop_assert!(red.system.is_stable().unwrap(), "{:?} gave an unstable model", method);
                let err = hinf_error(&sys, &red.system);
                prop_assert!(err <= red.error_bound + 1e-8, "{:?}: ‖G − Gr‖∞ ≈ {} > {}", method, err, red.error_bound);
            }
            let spa = singular_perturbation(&sys, r).unwrap();
            prop_assert!(spa.system.is_stable().unwrap());
            let err = hinf_error(&sys, &spa.system);
            prop_assert!(err <= spa.error_bound + 1e-8, "SPA: ‖G − Gr‖∞ ≈ {} > {}", err, spa.error_bound);
            let g0 = sys.dc_gain().unwrap();
            let dc_error = (spa.system.dc_gain().unwrap() - &g0).norm_max();
            prop_assert!(dc_error <= 1e-8 * (1.0 + g0.norm_max()), "SPA DC gain off by {}", dc_error);
        }
    }

    // ---------- large models against SLICOT AB09AD ----------

    /// Checks the Hankel singular values of `hankel random-model --states n --seed 1` against
    /// data/hsv_reference/seed1_n{n}.json (SLICOT AB09AD, checked against SciPy; made by
    /// scripts/hsv_reference.py): the leading 20 to 1e-8 relative, the rest below them.
    fn hsv_against_slicot(n: usize) {
        let path = format!("{}/../../data/hsv_reference/seed1_n{n}.json", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
        let number = |v: &serde_json::Value| v.as_f64().unwrap();
        // the same settings as `hankel random-model --states n --seed 1`
        let sys = crate::random::RandomStable::new(n, 1, 1).seed(1).build().unwrap().system;
        let fp = &reference["fingerprint"];
        let a_sum: f64 = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| sys.a()[(i, j)]).sum();
        assert_eq!(sys.a()[(0, 0)], number(&fp["a00"]), "the generator no longer makes the reference model");
        assert_eq!(sys.b()[(0, 0)], number(&fp["b00"]));
        assert_eq!(sys.c()[(0, 0)], number(&fp["c00"]));
        assert!((a_sum - number(&fp["a_sum"])).abs() < 1e-10 * n as f64);
        let want: Vec<f64> = reference["hsv_slicot_ab09ad"].as_array().unwrap().iter().map(number).collect();
        let hsv = hankel_singular_values(&sys).unwrap();
        assert_eq!(hsv.len(), n);
        for (i, (got, want)) in hsv.iter().zip(&want).enumerate() {
            let rel = (got - want).abs() / want;
            assert!(rel < 1e-8, "n = {n}: σ{} = {got:.15e}, SLICOT {want:.15e} (relative {rel:.1e})", i + 1);
        }
        assert!(hsv[want.len()..].iter().all(|&s| s <= want[want.len() - 1] * (1.0 + 1e-8)));
        // and the reduction that failed as "singular" before goes through
        let red = balanced_truncation(&sys, 10, TruncationMethod::SquareRoot).unwrap();
        assert_eq!(red.system.order(), 10);
        assert!(red.system.is_stable().unwrap());
        assert!((red.error_bound - 2.0 * hsv[10..].iter().sum::<f64>()).abs() < 1e-12 * red.error_bound);
    }

    #[test]
    fn hankel_singular_values_of_600_states_match_slicot() {
        hsv_against_slicot(600);
    }

    /// About 15 s in release: `cargo test --release -p lti -- --ignored hankel_singular_values_of_1000`
    #[test]
    #[ignore]
    fn hankel_singular_values_of_1000_states_match_slicot() {
        hsv_against_slicot(1000);
    }

    /// About 2 minutes in release: `cargo test --release -p lti -- --ignored hankel_singular_values_of_2000`
    #[test]
    #[ignore]
    fn hankel_singular_values_of_2000_states_match_slicot() {
        hsv_against_slicot(2000);
    }

    #[test]
    fn the_stable_part_of_a_parallel_connection_is_its_stable_branch() {
        // G = 1/(s + 1) + 2/(s − 3) + 1 in a coupled (non-diagonal) basis.
        let a = crate::mat(&[&[-1.0, 0.0], &[0.0, 3.0]]);
        let t = crate::mat(&[&[1.0, 2.0], &[0.5, 1.5]]);
        let t_inv = crate::mat(&[&[3.0, -4.0], &[-1.0, 2.0]]);
        let g = StateSpace::continuous(
            &t * &a * &t_inv,
            &t * crate::mat(&[&[1.0], &[2.0]]),
            crate::mat(&[&[1.0, 1.0]]) * &t_inv,
            crate::mat(&[&[1.0]]),
        )
        .unwrap();
        let (gs, dropped) = stable_part(&g).unwrap();
        assert_eq!((dropped, gs.order()), (1, 1));
        let want = StateSpace::continuous(
            crate::mat(&[&[-1.0]]),
            crate::mat(&[&[1.0]]),
            crate::mat(&[&[1.0]]),
            crate::mat(&[&[1.0]]),
        )
        .unwrap();
        let f = [0.01, 0.3, 2.0, 40.0];
        let (a, b) = (gs.freq_response(&f).unwrap(), want.freq_response(&f).unwrap());
        for k in 0..f.len() {
            assert!((a.value(k, 0, 0) - b.value(k, 0, 0)).norm() < 1e-12);
        }
        assert_eq!(stable_part(&want).unwrap().1, 0);
    }

    #[test]
    fn the_stable_part_of_a_stable_model_shares_its_schur_form_with_the_reduction() {
        let mut rng = StdRng::seed_from_u64(41);
        let sys = random_stable(&mut rng, 14, 2, 1, true);
        let (part, dropped) = stable_part(&sys).unwrap();
        assert_eq!(dropped, 0);
        assert!(part.schur_cache().get().is_some(), "the clone carries the Schur coordinates");
        // The same reduction, to the bit, as from a model built afresh (no cache).
        let fresh =
            StateSpace::new(sys.a().clone(), sys.b().clone(), sys.c().clone(), sys.d().clone(), sys.dt())
                .unwrap();
        let shared = balanced_truncation(&part, 5, TruncationMethod::SquareRoot).unwrap();
        let alone = balanced_truncation(&fresh, 5, TruncationMethod::SquareRoot).unwrap();
        assert_eq!(shared.system, alone.system);
        assert_eq!(shared.hankel_singular_values, alone.hankel_singular_values);
    }
}
