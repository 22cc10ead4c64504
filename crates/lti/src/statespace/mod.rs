//! The state-space model.
//!
//! A linear time-invariant model with `n` states, `m` inputs and `p` outputs is
//!
//! ```text
//! continuous (dt = None):     ẋ(t)    = A x(t) + B u(t),   y(t) = C x(t) + D u(t)
//! discrete   (dt = Some(T)):  x[k+1]  = A x[k] + B u[k],   y[k] = C x[k] + D u[k]
//! ```
//!
//! with `A: n×n`, `B: n×m`, `C: p×n`, `D: p×m`. [`StateSpace::new`] checks these sizes, that every
//! entry is finite, and that a sample time is positive, so that every other function may rely on a
//! well-formed model.

use crate::error::{Error, Result};
use faer::{Mat, MatRef};

/// A continuous- or discrete-time state-space model `(A, B, C, D, dt)`.
#[derive(Clone, Debug)]
pub struct StateSpace {
    a: Mat<f64>,
    b: Mat<f64>,
    c: Mat<f64>,
    d: Mat<f64>,
    dt: Option<f64>,
    /// The eigenvalues of `A`, computed once on first use ([`StateSpace::eigenvalues`]): the poles,
    /// the stability test and the spectral abscissa all need them, and at a few thousand states
    /// each computation takes seconds. The model is immutable, so they cannot go stale.
    eigenvalues: std::sync::OnceLock<Vec<faer::c64>>,
    /// The Hessenberg form of the model that frequency responses are evaluated on, computed once
    /// on first use: a Bode plot evaluates the grid and then refines each peak, and at a few
    /// thousand states each reduction takes seconds. Shared by clones; immutable like the model.
    hessenberg: std::sync::OnceLock<std::sync::Arc<HessenbergModel>>,
    /// The model in the coordinates of a real Schur form of `A`, computed once on first use
    /// (`reduce`): the stable/unstable test of `stable_part` and the balanced truncation after it
    /// share one Schur decomposition, which at a few thousand states takes tens of seconds.
    schur: std::sync::OnceLock<std::sync::Arc<SchurCoordinates>>,
}

/// A model's `(T, B̃, C̃) = (Qᵀ A Q, Qᵀ B, C Q)` in the coordinates of a real Schur form of `A`
/// (computed in `reduce`; kept here, beside the model it belongs to).
#[derive(Debug)]
pub(crate) struct SchurCoordinates {
    pub(crate) t: Mat<f64>,
    pub(crate) b: Mat<f64>,
    pub(crate) c: Mat<f64>,
}

/// The model with `A` in upper Hessenberg form, `H = QᵀAQ`, `B̃ = QᵀB`, `C̃ = CQ` (row-major), on
/// which `freq` evaluates frequency responses in `O(n²)` per frequency (computed there; kept here,
/// beside the model it belongs to).
#[derive(Debug)]
pub(crate) struct HessenbergModel {
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) p: usize,
    pub(crate) h: Vec<f64>,
    pub(crate) b: Vec<f64>,
    pub(crate) c: Vec<f64>,
    pub(crate) d: Vec<f64>,
    pub(crate) dt: Option<f64>,
}

/// Two models are equal when their matrices and sample times are (the cache does not count).
impl PartialEq for StateSpace {
    fn eq(&self, other: &Self) -> bool {
        self.a == other.a
            && self.b == other.b
            && self.c == other.c
            && self.d == other.d
            && self.dt == other.dt
    }
}

impl StateSpace {
    /// Builds a model, checking the sizes of the four matrices, that they are finite, and that `dt`
    /// (when given) is a positive finite number of seconds. `dt = None` is continuous time.
    pub fn new(a: Mat<f64>, b: Mat<f64>, c: Mat<f64>, d: Mat<f64>, dt: Option<f64>) -> Result<Self> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(Error::Dimension(format!("A must be square, got {}×{}", a.nrows(), a.ncols())));
        }
        if b.nrows() != n {
            return Err(Error::Dimension(format!(
                "B must have {n} rows (the order of A), got {}",
                b.nrows()
            )));
        }
        if c.ncols() != n {
            return Err(Error::Dimension(format!(
                "C must have {n} columns (the order of A), got {}",
                c.ncols()
            )));
        }
        if d.nrows() != c.nrows() || d.ncols() != b.ncols() {
            return Err(Error::Dimension(format!(
                "D must be {}×{} (outputs × inputs), got {}×{}",
                c.nrows(),
                b.ncols(),
                d.nrows(),
                d.ncols()
            )));
        }
        for (name, m) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            check_finite(name, m)?;
        }
        if let Some(t) = dt
            && !(t.is_finite() && t > 0.0)
        {
            return Err(Error::InvalidSampleTime(t));
        }
        Ok(Self {
            a,
            b,
            c,
            d,
            dt,
            eigenvalues: std::sync::OnceLock::new(),
            hessenberg: std::sync::OnceLock::new(),
            schur: std::sync::OnceLock::new(),
        })
    }

    /// A continuous-time model.
    pub fn continuous(a: Mat<f64>, b: Mat<f64>, c: Mat<f64>, d: Mat<f64>) -> Result<Self> {
        Self::new(a, b, c, d, None)
    }

    /// A discrete-time model with sample time `dt` seconds.
    pub fn discrete(a: Mat<f64>, b: Mat<f64>, c: Mat<f64>, d: Mat<f64>, dt: f64) -> Result<Self> {
        Self::new(a, b, c, d, Some(dt))
    }

    /// The state matrix `A` (n×n).
    pub fn a(&self) -> &Mat<f64> {
        &self.a
    }
    /// Where [`StateSpace::eigenvalues`] keeps the eigenvalues of `A`.
    pub(crate) fn eigenvalue_cache(&self) -> &std::sync::OnceLock<Vec<faer::c64>> {
        &self.eigenvalues
    }
    /// The cache of the Hessenberg form `(QᵀAQ, QᵀB, CQ, D)` that `freq` fills on first use.
    pub(crate) fn hessenberg_cache(&self) -> &std::sync::OnceLock<std::sync::Arc<HessenbergModel>> {
        &self.hessenberg
    }
    /// The cache of the Schur coordinates `(QᵀAQ, QᵀB, CQ)` that `reduce` fills on first use.
    pub(crate) fn schur_cache(&self) -> &std::sync::OnceLock<std::sync::Arc<SchurCoordinates>> {
        &self.schur
    }
    /// The input matrix `B` (n×m).
    pub fn b(&self) -> &Mat<f64> {
        &self.b
    }
    /// The output matrix `C` (p×n).
    pub fn c(&self) -> &Mat<f64> {
        &self.c
    }
    /// The feedthrough matrix `D` (p×m).
    pub fn d(&self) -> &Mat<f64> {
        &self.d
    }
    /// The sample time in seconds, `None` for continuous time.
    pub fn dt(&self) -> Option<f64> {
        self.dt
    }
    /// Whether the model is discrete-time.
    pub fn is_discrete(&self) -> bool {
        self.dt.is_some()
    }
    /// The number of states `n`.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }
    /// The number of inputs `m`.
    pub fn n_inputs(&self) -> usize {
        self.b.ncols()
    }
    /// The number of outputs `p`.
    pub fn n_outputs(&self) -> usize {
        self.c.nrows()
    }
    /// The four matrices and the sample time, moved out.
    #[allow(clippy::type_complexity)] // the five parts of the model, in their conventional order
    pub fn into_parts(self) -> (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>, Option<f64>) {
        (self.a, self.b, self.c, self.d, self.dt)
    }
}

fn check_finite(name: &'static str, m: &Mat<f64>) -> Result<()> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if !m[(i, j)].is_finite() {
                return Err(Error::NotFinite(name, i, j));
            }
        }
    }
    Ok(())
}

/// Builds a matrix from rows; `rows` may be empty (then the matrix is `0 × ncols`).
///
/// Returns an error when the rows have different lengths.
pub fn mat_from_rows(rows: &[Vec<f64>], ncols: usize) -> Result<Mat<f64>> {
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(Error::Dimension(format!("row {i} has {} entries, expected {ncols}", r.len())));
    }
    Ok(Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
}

/// The rows of a matrix as nested vectors (row-major), the model file's layout.
pub fn mat_to_rows(m: MatRef<'_, f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

/// Builds a matrix from a literal list of rows; panics on ragged rows (for tests and constants).
pub fn mat(rows: &[&[f64]]) -> Mat<f64> {
    let ncols = rows.first().map_or(0, |r| r.len());
    assert!(rows.iter().all(|r| r.len() == ncols), "ragged matrix literal");
    Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_checked() {
        let a = mat(&[&[0.0, 1.0], &[-1.0, -0.1]]);
        let b = mat(&[&[0.0], &[1.0]]);
        let c = mat(&[&[1.0, 0.0]]);
        let d = mat(&[&[0.0]]);
        assert!(StateSpace::continuous(a.clone(), b.clone(), c.clone(), d.clone()).is_ok());
        let bad_b = mat(&[&[0.0]]);
        let err = StateSpace::continuous(a.clone(), bad_b, c.clone(), d.clone()).unwrap_err();
        assert!(err.to_string().contains("B must have 2 rows"), "{err}");
        let bad_d = mat(&[&[0.0, 0.0]]);
        assert!(StateSpace::continuous(a.clone(), b.clone(), c.clone(), bad_d).is_err());
        assert_eq!(
            StateSpace::discrete(a.clone(), b.clone(), c.clone(), d.clone(), -1.0).unwrap_err(),
            Error::InvalidSampleTime(-1.0)
        );
        let mut nan_a = a;
        nan_a[(1, 0)] = f64::NAN;
        assert_eq!(StateSpace::continuous(nan_a, b, c, d).unwrap_err(), Error::NotFinite("A", 1, 0));
    }

    #[test]
    fn a_static_gain_has_order_zero() {
        let sys =
            StateSpace::discrete(Mat::zeros(0, 0), Mat::zeros(0, 1), Mat::zeros(1, 0), mat(&[&[2.0]]), 0.1)
                .unwrap();
        assert_eq!((sys.order(), sys.n_inputs(), sys.n_outputs()), (0, 1, 1));
    }
}
