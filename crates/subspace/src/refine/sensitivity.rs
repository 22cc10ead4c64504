//! The parameter vector, the simulation it defines, and its Jacobian by forward sensitivities.
//!
//! `θ = [vec(A); vec(B); vec(C); vec(D); x0₁; …; x0_E]`, each matrix by rows (`D` only when it
//! is estimated). For one experiment the model output is `ŷ[k] = C x[k] + D u[k]` with
//! `x[k+1] = A x[k] + B u[k]`, `x[0] = x0`. Differentiating the recursion:
//!
//! ```text
//! ∂x[k+1]/∂A_ij = A ∂x[k]/∂A_ij + e_i x_j[k]     ∂ŷ[k]/∂A_ij = C ∂x[k]/∂A_ij
//! ∂x[k+1]/∂B_ij = A ∂x[k]/∂B_ij + e_i u_j[k]     ∂ŷ[k]/∂B_ij = C ∂x[k]/∂B_ij
//! ∂ŷ_r[k]/∂C_rj = x_j[k]        ∂ŷ_r[k]/∂D_rj = u_j[k]        ∂ŷ[k]/∂x0 = C A^k
//! ```
//!
//! (`∂x[0] = 0` for `A` and `B`). All `n(n + m)` sensitivities of `A` and `B` are one matrix
//! recursion `S[k+1] = A S[k] + F[k]`, `S` of size `n × n(n + m)`, whose column `j n + i` is driven
//! by `e_i w_j[k]` with `w = [x; u]`; a sample costs `n²·n(n + m)` multiply-adds.

use crate::data::Experiment;
use faer::Mat;

/// Where each parameter sits in `θ`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Layout {
    pub n: usize,
    pub m: usize,
    pub p: usize,
    pub feedthrough: bool,
    pub experiments: usize,
}

/// The model's matrices, row-major, for the inner loops.
#[derive(Clone, Debug)]
pub(crate) struct Matrices {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    pub d: Vec<f64>,
}

impl Layout {
    fn a_at(&self, i: usize, j: usize) -> usize {
        i * self.n + j
    }
    fn b_at(&self, i: usize, j: usize) -> usize {
        self.n * self.n + i * self.m + j
    }
    fn c_at(&self, i: usize, j: usize) -> usize {
        self.n * (self.n + self.m) + i * self.n + j
    }
    fn d_at(&self, i: usize, j: usize) -> usize {
        self.n * (self.n + self.m + self.p) + i * self.m + j
    }
    /// Parameters of `(A, B, C, D)`.
    pub fn system_len(&self) -> usize {
        self.n * (self.n + self.m + self.p) + if self.feedthrough { self.p * self.m } else { 0 }
    }
    fn x0_at(&self, e: usize) -> usize {
        self.system_len() + e * self.n
    }
    /// The parameters in which `ŷ` is linear when `A` and `C` are fixed: `B`, `D` and the `x0`.
    pub fn linear_parameters(&self) -> Vec<usize> {
        let (n, m, p) = (self.n, self.m, self.p);
        let b = n * n..n * (n + m);
        let d = if self.feedthrough { n * (n + m + p)..n * (n + m + p) + p * m } else { 0..0 };
        b.chain(d).chain(self.system_len()..self.len()).collect()
    }
    /// All parameters.
    pub fn len(&self) -> usize {
        self.system_len() + self.experiments * self.n
    }

    /// `θ` from the matrices and the initial states.
    pub fn pack(&self, mats: &Matrices, x0: &[Vec<f64>]) -> Vec<f64> {
        let mut theta = Vec::with_capacity(self.len());
        theta.extend_from_slice(&mats.a);
        theta.extend_from_slice(&mats.b);
        theta.extend_from_slice(&mats.c);
        if self.feedthrough {
            theta.extend_from_slice(&mats.d);
        }
        for x in x0 {
            theta.extend_from_slice(x);
        }
        theta
    }

    /// The matrices of `θ`; `d_fixed` (row-major) when `D` is not estimated.
    pub fn matrices(&self, theta: &[f64], d_fixed: &[f64]) -> Matrices {
        let (n, m, p) = (self.n, self.m, self.p);
        let a = theta[..n * n].to_vec();
        let b = theta[n * n..n * (n + m)].to_vec();
        let c = theta[n * (n + m)..n * (n + m + p)].to_vec();
        let d = if self.feedthrough {
            theta[n * (n + m + p)..n * (n + m + p) + p * m].to_vec()
        } else {
            d_fixed.to_vec()
        };
        Matrices { a, b, c, d }
    }

    /// The initial state of experiment `e` in `θ`.
    pub fn x0<'t>(&self, theta: &'t [f64], e: usize) -> &'t [f64] {
        &theta[self.x0_at(e)..self.x0_at(e) + self.n]
    }
}

/// Scales the first `count` columns of `x` to unit norm (Marquardt's scaling) and returns their
/// norms (1 for a zero or non-finite column, which is left as it is).
pub(crate) fn scale_to_unit_columns(x: &mut Mat<f64>, count: usize) -> Vec<f64> {
    let mut norms = vec![1.0; count];
    for (q, cn) in norms.iter_mut().enumerate() {
        let norm = x.col(q).norm_l2();
        if norm > 0.0 && norm.is_finite() {
            *cn = norm;
            x.col_mut(q).iter_mut().for_each(|v| *v /= norm);
        }
    }
    norms
}

/// Row-major copy of a matrix.
pub(crate) fn row_major(x: &Mat<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(x.nrows() * x.ncols());
    for i in 0..x.nrows() {
        for j in 0..x.ncols() {
            v.push(x[(i, j)]);
        }
    }
    v
}

/// `A` of row-major `a` as a matrix.
pub(crate) fn matrix(a: &[f64], rows: usize, cols: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| a[i * cols + j])
}

/// Simulates one experiment: the states `x[0..N]` (`N × n` row-major) and outputs (`N × p`
/// row-major).
pub(crate) fn simulate(lay: &Layout, mats: &Matrices, exp: &Experiment, x0: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (n, m, p) = (lay.n, lay.m, lay.p);
    let samples = exp.n_samples();
    let mut states = vec![0.0; samples * n];
    let mut outputs = vec![0.0; samples * p];
    let mut x = x0.to_vec();
    let mut next = vec![0.0; n];
    let mut u = vec![0.0; m];
    for k in 0..samples {
        for (j, uj) in u.iter_mut().enumerate() {
            *uj = exp.u[(k, j)];
        }
        states[k * n..(k + 1) * n].copy_from_slice(&x);
        for r in 0..p {
            let cr = &mats.c[r * n..(r + 1) * n];
            let dr = &mats.d[r * m..(r + 1) * m];
            outputs[k * p + r] = dot(cr, &x) + dot(dr, &u);
        }
        for (i, xi) in next.iter_mut().enumerate() {
            *xi = dot(&mats.a[i * n..(i + 1) * n], &x) + dot(&mats.b[i * m..(i + 1) * m], &u);
        }
        std::mem::swap(&mut x, &mut next);
    }
    (states, outputs)
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The scaled residuals `(y − ŷ)/σ` of all experiments, stacked sample by sample, and their sum
/// of squares. Non-finite when the simulation overflows.
pub(crate) fn residuals(
    lay: &Layout,
    mats: &Matrices,
    theta: &[f64],
    exps: &[Experiment],
    scale: &[f64],
) -> (Vec<f64>, f64) {
    let p = lay.p;
    let mut res = Vec::with_capacity(exps.iter().map(|e| e.n_samples() * p).sum());
    for (e, exp) in exps.iter().enumerate() {
        let (_, yhat) = simulate(lay, mats, exp, lay.x0(theta, e));
        for k in 0..exp.n_samples() {
            for r in 0..p {
                res.push((exp.y[(k, r)] - yhat[k * p + r]) / scale[r]);
            }
        }
    }
    let cost = res.iter().map(|v| v * v).sum();
    (res, cost)
}

/// The matrix `[J | r]`: `J = ∂ŷ/∂θ` scaled like the residuals (one row per sample and output),
/// and the scaled residual `r` in the last column.
pub(crate) fn jacobian_and_residual(
    lay: &Layout,
    mats: &Matrices,
    theta: &[f64],
    exps: &[Experiment],
    scale: &[f64],
) -> Mat<f64> {
    let (n, m, p) = (lay.n, lay.m, lay.p);
    let params = lay.len();
    let rows: usize = exps.iter().map(|e| e.n_samples() * p).sum();
    let mut jac = Mat::<f64>::zeros(rows, params + 1);
    let width = n * (n + m); // columns of S
    let mut row0 = 0;
    for (e, exp) in exps.iter().enumerate() {
        let samples = exp.n_samples();
        let x0 = lay.x0(theta, e);
        let (states, yhat) = simulate(lay, mats, exp, x0);
        // S[k] (n × width, row-major) and Φ[k] = A^k (n × n, row-major).
        let mut s = vec![0.0; n * width];
        let mut s_next = vec![0.0; n * width];
        let mut phi = vec![0.0; n * n];
        for i in 0..n {
            phi[i * n + i] = 1.0;
        }
        let mut phi_next = vec![0.0; n * n];
        let mut cs = vec![0.0; width];
        let mut w = vec![0.0; n + m];
        for k in 0..samples {
            let xk = &states[k * n..(k + 1) * n];
            for r in 0..p {
                let row = row0 + k * p + r;
                let inv = 1.0 / scale[r];
                jac[(row, params)] = (exp.y[(k, r)] - yhat[k * p + r]) * inv;
                // A and B: C S[k].
                let cr = &mats.c[r * n..(r + 1) * n];
                cs.iter_mut().for_each(|v| *v = 0.0);
                for (t, &ct) in cr.iter().enumerate() {
                    if ct != 0.0 {
                        for (acc, &st) in cs.iter_mut().zip(&s[t * width..(t + 1) * width]) {
                            *acc += ct * st;
                        }
                    }
                }
                for j in 0..n + m {
                    for i in 0..n {
                        let col = if j < n { lay.a_at(i, j) } else { lay.b_at(i, j - n) };
                        jac[(row, col)] = cs[j * n + i] * inv;
                    }
                }
                for j in 0..n {
                    jac[(row, lay.c_at(r, j))] = xk[j] * inv;
                }
                if lay.feedthrough {
                    for j in 0..m {
                        jac[(row, lay.d_at(r, j))] = exp.u[(k, j)] * inv;
                    }
                }
                // x0: C A^k.
                let x0col = lay.x0_at(e);
                for i in 0..n {
                    let v: f64 = (0..n).map(|t| cr[t] * phi[t * n + i]).sum();
                    jac[(row, x0col + i)] = v * inv;
                }
            }
            // S[k+1] = A S[k] + F[k], F's column j n + i = e_i w_j[k].
            w[..n].copy_from_slice(xk);
            for j in 0..m {
                w[n + j] = exp.u[(k, j)];
            }
            for i in 0..n {
                let out = &mut s_next[i * width..(i + 1) * width];
                out.iter_mut().for_each(|v| *v = 0.0);
                for (t, &ait) in mats.a[i * n..(i + 1) * n].iter().enumerate() {
                    if ait != 0.0 {
                        for (o, &st) in out.iter_mut().zip(&s[t * width..(t + 1) * width]) {
                            *o += ait * st;
                        }
                    }
                }
                for (j, &wj) in w.iter().enumerate() {
                    out[j * n + i] += wj;
                }
            }
            std::mem::swap(&mut s, &mut s_next);
            for i in 0..n {
                for q in 0..n {
                    phi_next[i * n + q] = (0..n).map(|t| mats.a[i * n + t] * phi[t * n + q]).sum();
                }
            }
            std::mem::swap(&mut phi, &mut phi_next);
        }
        row0 += samples * p;
    }
    jac
}
