//! The data compression step: the correlation (Gram) matrix of the block Hankel matrices in one
//! pass over the data, and the triangular factor `R` of the data matrix.
//!
//! ## The Hankel matrices
//!
//! With `w_t = [u_t; y_t]` (`m + l` channels), past horizon `p` and future horizon `f` (window
//! `W = p + f`), every column `k = 0 … J−1` (`J = N − W + 1`) of the stacked Hankel matrix holds
//! the window `w_k, …, w_{k+W−1}`. Its Gram matrix, in time-major order, has the blocks
//!
//! ```text
//!   G(t1, t2) = Σ_{k=0}^{J−1} w_{k+t1} w_{k+t2}ᵀ        ((m+l) × (m+l), 0 ≤ t1, t2 < W)
//! ```
//!
//! Forming the `W(m+l) × J` matrix would cost `O(N (W(m+l))²)` flops and `O(N W (m+l))` memory.
//! The blocks only depend on the lag `d = t2 − t1` up to the ends of the record: with the lagged
//! sums over the whole record `S_d = Σ_t w_t w_{t+d}ᵀ`,
//!
//! ```text
//!   G(0, d)          = S_d − Σ_{t=J}^{N−1−d} w_t w_{t+d}ᵀ                  (drop the tail)
//!   G(t1+1, t2+1)    = G(t1, t2) − w_{t1} w_{t2}ᵀ + w_{t1+J} w_{t2+J}ᵀ     (slide the window)
//! ```
//!
//! (the second is the updating formula of SLICOT's IB01MD). So one pass that updates the `W` lagged
//! sums per sample — `W (m+l)²` multiply-adds, the whole hot path — plus the first and last `W − 1`
//! samples of the record give the exact Gram matrix. [`CorrelationAccumulator::push_sample`] keeps
//! the last `W` samples, so a record can be streamed; it collects [`BLOCK`] samples and adds their
//! products to the lagged sums as one matrix product (the windows of consecutive samples overlap,
//! so they are a strided view of the sample history, not a copy). The blocks are summed a chunk of
//! [`CHUNK`] samples at a time and the chunks' sums added in order, which lets worker threads sum
//! chunks while the caller reads on, with the same bits for any thread count. Each experiment
//! contributes its own `J_j` columns and is never joined to the next one.
//!
//! ## The R factor
//!
//! The rows of the Gram matrix are reordered as `[U_f; U_p; Y_p; Y_f]` (SLICOT's MOESP order) and
//! `R = chol(G)` (upper triangular, `G = RᵀR`), which is the `R` of a QR factorisation `H = QR`
//! of the data matrix `H` (samples as rows), up to the signs of its rows. Where the Cholesky
//! factorisation fails, or its diagonal shows that `G` is too ill-conditioned for the squared
//! problem (`min rᵢᵢ / max rᵢᵢ < 1e-7`, i.e. `cond(G) > 1e14`), the `R` factor is computed instead by a
//! QR factorisation of the data matrix, updated block by block (SLICOT's fallback in IB01MD). No
//! scaling by `1/√J` is applied, as in SLICOT, so singular values are comparable with SLICOT's.

use super::IdentifyError;
use crate::data::Experiment;
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};
use std::collections::VecDeque;
use std::thread::JoinHandle;

/// `acc += part`, element by element.
fn add_into(acc: &mut [f64], part: &[f64]) {
    for (a, v) in acc.iter_mut().zip(part) {
        *a += v;
    }
}

/// Samples per blocked update of the lagged sums: large enough for the matrix product to run at
/// speed, small enough for the rows one product reads (`(W + BLOCK)(m+l)` values) to stay in cache.
pub const BLOCK: usize = 256;

/// Which factorisation produced the `R` factor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RFactorPath {
    /// Cholesky factor of the one-pass correlation matrix (the fast path).
    Cholesky,
    /// QR factorisation of the data Hankel matrix (the fallback for ill-conditioned data).
    Qr,
}

impl std::fmt::Display for RFactorPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RFactorPath::Cholesky => write!(f, "Cholesky factor of the correlation matrix"),
            RFactorPath::Qr => write!(f, "QR factorisation of the data Hankel matrix"),
        }
    }
}

/// One-pass accumulator of the Gram matrix of the block Hankel data matrix.
///
/// Feed samples with [`push_sample`](Self::push_sample) and close each experiment with
/// [`end_experiment`](Self::end_experiment), or give whole experiments to
/// [`push_experiment`](Self::push_experiment). Memory is `O(W (m+l)²)` plus a chunk of
/// `CHUNK` (16384) samples per thread, independent of `N`.
///
/// The lagged sums are accumulated a chunk of `CHUNK` samples (counted from the experiment's
/// start) at a time: each chunk's contribution is summed block by block from zero, and the chunks'
/// sums are added in chunk order. With more than one thread ([`lti::parallel::threads`]) the
/// chunks are computed on worker threads while the caller keeps reading; the sums and their order
/// are the same, so the thread count changes no bit of the result.
#[derive(Debug)]
pub struct CorrelationAccumulator {
    m: usize,
    l: usize,
    past: usize,
    future: usize,
    /// `W + CHUNK` sample rows in time order: the last `W` samples before the current chunk
    /// (zeros before the experiment's start), then the `filled` samples of the chunk.
    buffer: Vec<f64>,
    /// Samples of the current chunk in `buffer`.
    filled: usize,
    /// Chunks being summed on worker threads, oldest first.
    in_flight: VecDeque<JoinHandle<Vec<f64>>>,
    /// Threads in use (the caller's included).
    threads: usize,
    /// The first `W − 1` samples of the current experiment.
    head: Vec<f64>,
    /// Lagged sums of the current experiment, one column (length `W p`) per channel `c2`:
    /// `lagged[c2][j p + c1] = Σ_t w_{t−(W−1−j)}[c1] w_t[c2]`, i.e. lag `d = W − 1 − j`.
    lagged: Vec<f64>,
    count: usize,
    gram: Vec<f64>,
    columns: usize,
    samples: usize,
    experiments: Vec<ExperimentSummary>,
}

/// Samples per chunk of the lagged sums (a multiple of [`BLOCK`]): the unit of work of a thread.
pub const CHUNK: usize = 64 * BLOCK;

/// One chunk's contribution to the lagged sums: `buffer` holds `W` samples of history, then
/// `filled` samples. With `H` the buffer rows, sample `k` of a block starting at `s` is row
/// `W + s + k` and its window (the `W` samples ending with it) rows `s + k + 1 ..= s + k + W`,
/// which are contiguous: the windows are the columns of a strided view `Ω` (`W p × b`, column
/// stride `p`), the samples the rows of `S` (`b × p`), and `lagged += Ω S` is one matrix product
/// per block of [`BLOCK`] samples instead of `b` rank-one updates.
fn chunk_lagged_sums(buffer: &[f64], filled: usize, w: usize, p: usize) -> Vec<f64> {
    let wp = w * p;
    let mut lagged = vec![0.0; wp * p];
    let mut start = 0;
    while start < filled {
        let b = BLOCK.min(filled - start);
        let windows = MatRef::from_column_major_slice_with_stride(
            &buffer[(start + 1) * p..(w + start + b) * p],
            wp,
            b,
            p,
        );
        let samples = MatRef::from_row_major_slice(&buffer[(w + start) * p..(w + start + b) * p], b, p);
        let view = MatMut::from_column_major_slice_mut(&mut lagged, wp, p).transpose_mut();
        matmul(view, Accum::Add, samples.transpose(), windows.transpose(), 1.0, Par::Seq);
        start += b;
    }
    lagged
}

/// What one experiment contributed to the correlation matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentSummary {
    /// The experiment's `source`, or `stream #k`.
    pub source: String,
    /// Samples `N_j`.
    pub samples: usize,
    /// Hankel columns `J_j = N_j − W + 1`.
    pub columns: usize,
}

impl CorrelationAccumulator {
    /// An empty accumulator for `m` inputs, `l` outputs and horizons `past`, `future`.
    pub fn new(m: usize, l: usize, past: usize, future: usize) -> Result<Self, IdentifyError> {
        if l == 0 {
            return Err(IdentifyError::InvalidData("at least one output is needed".into()));
        }
        if past == 0 || future < 2 {
            return Err(IdentifyError::InvalidHorizon(format!(
                "the past horizon must be at least 1 and the future horizon at least 2, got {past} and {future}"
            )));
        }
        let p = m + l;
        let w = past + future;
        Ok(Self {
            m,
            l,
            past,
            future,
            buffer: vec![0.0; (w + CHUNK) * p],
            filled: 0,
            in_flight: VecDeque::new(),
            threads: lti::parallel::threads(),
            head: Vec::with_capacity((w - 1) * p),
            lagged: vec![0.0; w * p * p],
            count: 0,
            gram: vec![0.0; w * p * w * p],
            columns: 0,
            samples: 0,
            experiments: Vec::new(),
        })
    }

    /// The window length `W = past + future`.
    pub fn window(&self) -> usize {
        self.past + self.future
    }

    /// Adds one sample (`u_row`: `m` inputs, `y_row`: `l` outputs) to the current experiment.
    /// `W (m+l)²` multiply-adds per sample, done a block of samples at a time as one matrix product.
    #[inline]
    pub fn push_sample(&mut self, u_row: &[f64], y_row: &[f64]) {
        debug_assert_eq!(u_row.len(), self.m);
        debug_assert_eq!(y_row.len(), self.l);
        let p = self.m + self.l;
        let at = (self.window() + self.filled) * p;
        // Element loops: a row is a few values, for which a `memcpy` call costs more than the copy.
        let row = &mut self.buffer[at..at + p];
        for (x, &v) in row.iter_mut().zip(u_row.iter().chain(y_row)) {
            *x = v;
        }
        if self.count < self.window() - 1 {
            self.head.extend_from_slice(&self.buffer[at..at + p]);
        }
        self.count += 1;
        self.filled += 1;
        if self.filled == CHUNK {
            self.dispatch();
        }
    }

    /// Sums the current chunk (on a worker thread when there are threads to spare) and starts the
    /// next one with the last `W` samples as its history.
    fn dispatch(&mut self) {
        let filled = self.filled;
        if filled == 0 {
            return;
        }
        let p = self.m + self.l;
        let w = self.window();
        if self.threads <= 1 {
            let part = chunk_lagged_sums(&self.buffer, filled, w, p);
            add_into(&mut self.lagged, &part);
            self.buffer.copy_within(filled * p..(w + filled) * p, 0);
        } else {
            if self.in_flight.len() + 1 >= self.threads {
                self.join_oldest();
            }
            let mut next = vec![0.0; self.buffer.len()];
            next[..w * p].copy_from_slice(&self.buffer[filled * p..(w + filled) * p]);
            let chunk = std::mem::replace(&mut self.buffer, next);
            self.in_flight.push_back(std::thread::spawn(move || chunk_lagged_sums(&chunk, filled, w, p)));
        }
        self.filled = 0;
    }

    /// Adds the oldest chunk in flight to the lagged sums (chunks are added in their order).
    fn join_oldest(&mut self) {
        if let Some(h) = self.in_flight.pop_front() {
            let part = h.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            add_into(&mut self.lagged, &part);
        }
    }

    /// Closes the current experiment: turns its lagged sums into its Gram matrix (exactly its
    /// `J = N − W + 1` columns) and adds that to the total. `source` names it in messages.
    pub fn end_experiment(&mut self, source: &str) -> Result<(), IdentifyError> {
        let p = self.m + self.l;
        let w = self.window();
        let n = self.count;
        let index = self.experiments.len();
        if n < w {
            return Err(IdentifyError::TooFewSamples {
                experiment: format!("{} (experiment {})", source, index + 1),
                have: n,
                need: w,
            });
        }
        self.dispatch();
        while !self.in_flight.is_empty() {
            self.join_oldest();
        }
        let j = n - w + 1;
        let wp = w * p;
        // The last W samples: window[i] = w_{N−W+i}.
        let window = self.buffer[..w * p].to_vec();
        let tail = |t: usize| -> &[f64] {
            let i = t - (n - w);
            &window[i * p..(i + 1) * p]
        };
        let head = &self.head;
        let first = |t: usize| -> &[f64] { &head[t * p..(t + 1) * p] };
        // Block (t1, t2) of this experiment's Gram matrix, time-major.
        let mut g = vec![0.0; wp * wp];
        let at = |t1: usize, t2: usize, c1: usize, c2: usize| (t1 * p + c1) * wp + t2 * p + c2;
        for d in 0..w {
            let jcol = w - 1 - d;
            for c1 in 0..p {
                for c2 in 0..p {
                    let mut v = self.lagged[c2 * wp + jcol * p + c1];
                    // Drop the tail pairs t = J ..= N−1−d.
                    for t in j..n - d {
                        v -= tail(t)[c1] * tail(t + d)[c2];
                    }
                    g[at(0, d, c1, c2)] = v;
                }
            }
        }
        for t1 in 0..w - 1 {
            for t2 in t1..w - 1 {
                let (a, b) = (first(t1), first(t2));
                let (a2, b2) = (tail(t1 + j), tail(t2 + j));
                for c1 in 0..p {
                    for c2 in 0..p {
                        g[at(t1 + 1, t2 + 1, c1, c2)] =
                            g[at(t1, t2, c1, c2)] - a[c1] * b[c2] + a2[c1] * b2[c2];
                    }
                }
            }
        }
        for t1 in 0..w {
            for t2 in t1..w {
                for c1 in 0..p {
                    for c2 in 0..p {
                        let v = g[at(t1, t2, c1, c2)];
                        self.gram[at(t1, t2, c1, c2)] += v;
                        if t2 > t1 {
                            self.gram[at(t2, t1, c2, c1)] += v;
                        }
                    }
                }
            }
        }
        self.columns += j;
        self.samples += n;
        self.experiments.push(ExperimentSummary { source: source.to_string(), samples: n, columns: j });
        self.count = 0;
        self.head.clear();
        self.buffer.iter_mut().for_each(|x| *x = 0.0);
        self.filled = 0;
        self.lagged.iter_mut().for_each(|x| *x = 0.0);
        Ok(())
    }

    /// Adds a whole experiment (its rows in time order) and closes it.
    pub fn push_experiment(&mut self, e: &Experiment) -> Result<(), IdentifyError> {
        check_experiment(e, self.m, self.l, self.experiments.len())?;
        let n = e.u.nrows();
        let ucols: Vec<&[f64]> = (0..self.m).map(|i| col_slice(e.u.as_ref(), i)).collect();
        let ycols: Vec<&[f64]> = (0..self.l).map(|i| col_slice(e.y.as_ref(), i)).collect();
        let mut urow = vec![0.0; self.m];
        let mut yrow = vec![0.0; self.l];
        for t in 0..n {
            for (x, c) in urow.iter_mut().zip(&ucols) {
                *x = c[t];
            }
            for (x, c) in yrow.iter_mut().zip(&ycols) {
                *x = c[t];
            }
            self.push_sample(&urow, &yrow);
        }
        self.end_experiment(&e.source)
    }

    /// Total Hankel columns `J = Σ_j (N_j − W + 1)` accumulated so far.
    pub fn columns(&self) -> usize {
        self.columns
    }

    /// The closed experiments.
    pub fn experiments(&self) -> &[ExperimentSummary] {
        &self.experiments
    }

    /// The Gram matrix in the row order `[U_f; U_p; Y_p; Y_f]` (each block in time order, channels inside a
    /// time step).
    pub fn gram(&self) -> Mat<f64> {
        let order = data_row_order(self.m, self.l, self.past, self.future);
        let wp = self.window() * (self.m + self.l);
        Mat::from_fn(order.len(), order.len(), |i, k| self.gram[order[i] * wp + order[k]])
    }

    /// `(m, l, past, future)`.
    pub fn dims(&self) -> (usize, usize, usize, usize) {
        (self.m, self.l, self.past, self.future)
    }
}

/// For each row of the data matrix in the order `[U_f; U_p; Y_p; Y_f]` (each block in time order,
/// channels inside a time step), its time-major index `t (m+l) + c` in the window.
pub fn data_row_order(m: usize, l: usize, past: usize, future: usize) -> Vec<usize> {
    let p = m + l;
    let w = past + future;
    let mut order = Vec::with_capacity(w * p);
    for t in past..w {
        order.extend((0..m).map(|c| t * p + c));
    }
    for t in 0..past {
        order.extend((0..m).map(|c| t * p + c));
    }
    for t in 0..past {
        order.extend((m..p).map(|c| t * p + c));
    }
    for t in past..w {
        order.extend((m..p).map(|c| t * p + c));
    }
    order
}

fn col_slice(m: MatRef<'_, f64>, j: usize) -> &[f64] {
    m.col(j).try_as_col_major().expect("faer columns of an owned matrix are contiguous").as_slice()
}

/// Checks sizes and finiteness of one experiment (index from 0, named from 1 in messages).
pub(crate) fn check_experiment(
    e: &Experiment,
    m: usize,
    l: usize,
    index: usize,
) -> Result<(), IdentifyError> {
    let name = format!("{} (experiment {})", e.source, index + 1);
    if e.u.ncols() != m || e.y.ncols() != l {
        return Err(IdentifyError::InvalidData(format!(
            "{name}: expected {m} input and {l} output columns, got {} and {}",
            e.u.ncols(),
            e.y.ncols()
        )));
    }
    if e.u.nrows() != e.y.nrows() {
        return Err(IdentifyError::InvalidData(format!(
            "{name}: {} input rows but {} output rows",
            e.u.nrows(),
            e.y.nrows()
        )));
    }
    for (what, mat) in [("input", &e.u), ("output", &e.y)] {
        for c in 0..mat.ncols() {
            if let Some(r) = col_slice(mat.as_ref(), c).iter().position(|x| !x.is_finite()) {
                return Err(IdentifyError::InvalidData(format!(
                    "{name}: {what} column {} has a non-finite value (NaN or Inf) at sample {}",
                    c + 1,
                    r + 1
                )));
            }
        }
    }
    Ok(())
}

/// The triangular factor of the data matrix, kept as `L = Rᵀ` (lower triangular): row `i` of `L`
/// holds the coordinates of data row `i` (order `[U_f; U_p; Y_p; Y_f]`) in an orthonormal basis
/// of the row space, so every projection of data rows onto other data rows can be computed on `L`.
#[derive(Clone, Debug)]
pub struct RFactor {
    /// `L = Rᵀ`, `K × K` with `K = (m+l)(p+f)`.
    pub lower: Mat<f64>,
    /// Which factorisation produced it.
    pub path: RFactorPath,
    /// `min rᵢᵢ / max rᵢᵢ` of the Cholesky attempt (0 when it failed outright).
    pub cholesky_diagonal_ratio: f64,
    /// Total Hankel columns `J`.
    pub columns: usize,
}

/// Below this ratio of the smallest to the largest diagonal entry of the Cholesky factor, the
/// squared problem has lost about half the digits and the QR path is taken.
pub const CHOLESKY_DIAGONAL_RATIO_MIN: f64 = 1e-7;

/// Cholesky factor of a Gram matrix, if it exists and is well enough conditioned.
pub fn cholesky_factor(gram: &Mat<f64>) -> (Option<Mat<f64>>, f64) {
    let scale = (0..gram.nrows()).map(|i| gram[(i, i)]).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 {
        return (None, 0.0);
    }
    match gram.llt(Side::Lower) {
        Ok(llt) => {
            let l = llt.L().to_owned();
            let diag: Vec<f64> = (0..l.nrows()).map(|i| l[(i, i)].abs()).collect();
            let max = diag.iter().cloned().fold(0.0, f64::max);
            let min = diag.iter().cloned().fold(f64::INFINITY, f64::min);
            let ratio = if max > 0.0 { min / max } else { 0.0 };
            if ratio.is_finite() && ratio >= CHOLESKY_DIAGONAL_RATIO_MIN {
                (Some(l), ratio)
            } else {
                (None, ratio)
            }
        }
        Err(_) => (None, 0.0),
    }
}

impl RFactor {
    /// From an accumulator: the Cholesky factor, or `Err` naming why when it is unusable (the
    /// caller then needs the data for the QR path).
    pub fn from_accumulator(acc: &CorrelationAccumulator) -> Result<Self, (IdentifyError, f64)> {
        let gram = acc.gram();
        match cholesky_factor(&gram) {
            (Some(lower), ratio) => Ok(Self {
                lower,
                path: RFactorPath::Cholesky,
                cholesky_diagonal_ratio: ratio,
                columns: acc.columns(),
            }),
            (None, ratio) => Err((IdentifyError::CholeskyUnusable { diagonal_ratio: ratio }, ratio)),
        }
    }

    /// The QR path: `R` of the stacked data matrices of all experiments, updated block by block
    /// (`[R; H_block] = Q' R'`), so that no more than a few thousand rows are held at once.
    pub fn from_qr(
        experiments: &[Experiment],
        m: usize,
        l: usize,
        past: usize,
        future: usize,
        cholesky_diagonal_ratio: f64,
    ) -> Result<Self, IdentifyError> {
        let p = m + l;
        let w = past + future;
        let k = w * p;
        let order = data_row_order(m, l, past, future);
        let block = (4 * k).max(2048);
        let mut r = Mat::<f64>::zeros(k, k);
        let mut columns = 0;
        for e in experiments {
            let n = e.u.nrows();
            if n < w {
                continue;
            }
            let j = n - w + 1;
            columns += j;
            let value = |col: usize, idx: usize| -> f64 {
                let (t, c) = (idx / p, idx % p);
                if c < m { e.u[(col + t, c)] } else { e.y[(col + t, c - m)] }
            };
            let mut start = 0;
            while start < j {
                let rows = block.min(j - start);
                let stack =
                    Mat::from_fn(
                        k + rows,
                        k,
                        |i, c| {
                            if i < k { r[(i, c)] } else { value(start + i - k, order[c]) }
                        },
                    );
                let qr = stack.qr();
                let thin = qr.thin_R();
                r = Mat::from_fn(k, k, |i, c| if i <= c { thin[(i, c)] } else { 0.0 });
                start += rows;
            }
        }
        if r.norm_max() == 0.0 || !r.norm_max().is_finite() {
            return Err(IdentifyError::Numerical(
                "the QR factor of the data matrix is zero or not finite".into(),
            ));
        }
        Ok(Self { lower: r.transpose().to_owned(), path: RFactorPath::Qr, cholesky_diagonal_ratio, columns })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn explicit_gram(u: &[Vec<f64>], y: &[Vec<f64>], past: usize, future: usize) -> Mat<f64> {
        // Builds H column by column (the slow definition) and returns Hᵀ H in the data order.
        let (m, l) = (u[0].len(), y[0].len());
        let w = past + future;
        let order = data_row_order(m, l, past, future);
        let p = m + l;
        let n = u.len();
        let j = n - w + 1;
        let k = w * p;
        let h = Mat::from_fn(j, k, |col, r| {
            let (t, c) = (order[r] / p, order[r] % p);
            if c < m { u[col + t][c] } else { y[col + t][c - m] }
        });
        h.transpose() * &h
    }

    fn pseudo_random(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            })
            .collect()
    }

    #[test]
    fn one_pass_gram_equals_the_explicit_hankel_product() {
        for (m, l, past, future, n) in [(1, 1, 3, 3, 40), (2, 3, 2, 4, 31), (1, 2, 5, 2, 7)] {
            let a = pseudo_random(n * m, 1);
            let b = pseudo_random(n * l, 2);
            let u: Vec<Vec<f64>> = (0..n).map(|t| a[t * m..(t + 1) * m].to_vec()).collect();
            let y: Vec<Vec<f64>> = (0..n).map(|t| b[t * l..(t + 1) * l].to_vec()).collect();
            let mut acc = CorrelationAccumulator::new(m, l, past, future).unwrap();
            for t in 0..n {
                acc.push_sample(&u[t], &y[t]);
            }
            acc.end_experiment("test").unwrap();
            let g = acc.gram();
            let e = explicit_gram(&u, &y, past, future);
            let diff = (&g - &e).norm_max();
            assert!(diff < 1e-12 * e.norm_max().max(1.0), "m={m} l={l} p={past} f={future}: {diff}");
            assert_eq!(acc.columns(), n - past - future + 1);
        }
    }

    #[test]
    fn experiments_add_their_own_columns_without_being_joined() {
        let (m, l, past, future) = (1, 1, 2, 3);
        let a = pseudo_random(60, 3);
        let u: Vec<Vec<f64>> = a[..30].iter().map(|&x| vec![x]).collect();
        let y: Vec<Vec<f64>> = a[30..].iter().map(|&x| vec![x]).collect();
        let mut acc = CorrelationAccumulator::new(m, l, past, future).unwrap();
        for t in 0..12 {
            acc.push_sample(&u[t], &y[t]);
        }
        acc.end_experiment("first").unwrap();
        for t in 12..30 {
            acc.push_sample(&u[t], &y[t]);
        }
        acc.end_experiment("second").unwrap();
        let e =
            explicit_gram(&u[..12], &y[..12], past, future) + explicit_gram(&u[12..], &y[12..], past, future);
        assert!((&acc.gram() - &e).norm_max() < 1e-12);
        assert_eq!(acc.columns(), (12 - 4) + (18 - 4));
        // Too short an experiment is an error naming it.
        acc.push_sample(&u[0], &y[0]);
        let err = acc.end_experiment("tiny.csv").unwrap_err().to_string();
        assert!(err.contains("tiny.csv") && err.contains("experiment 3"), "{err}");
    }

    #[test]
    fn cholesky_and_qr_paths_give_the_same_factor_up_to_signs() {
        let (m, l, past, future, n) = (1, 1, 3, 3, 200);
        let a = pseudo_random(2 * n, 9);
        let e = Experiment {
            u: Mat::from_fn(n, 1, |t, _| a[t]),
            y: Mat::from_fn(n, 1, |t, _| a[n + t] + 0.5 * a[t]),
            source: "random".into(),
        };
        let mut acc = CorrelationAccumulator::new(m, l, past, future).unwrap();
        acc.push_experiment(&e).unwrap();
        let chol = RFactor::from_accumulator(&acc).unwrap();
        assert_eq!(chol.path, RFactorPath::Cholesky);
        let qr = RFactor::from_qr(std::slice::from_ref(&e), m, l, past, future, 1.0).unwrap();
        for i in 0..chol.lower.nrows() {
            let sign = chol.lower[(i, i)].signum() * qr.lower[(i, i)].signum();
            for c in 0..=i {
                assert!((chol.lower[(i, c)] - sign * qr.lower[(i, c)]).abs() < 1e-9, "row {i} col {c}");
            }
        }
    }

    #[test]
    fn a_rank_deficient_gram_has_no_usable_cholesky_factor() {
        // y = u exactly: the Gram matrix is singular.
        let n = 100;
        let a = pseudo_random(n, 4);
        let mut acc = CorrelationAccumulator::new(1, 1, 2, 2).unwrap();
        for &x in &a {
            acc.push_sample(&[x], &[x]);
        }
        acc.end_experiment("s").unwrap();
        assert!(RFactor::from_accumulator(&acc).is_err());
    }
}
