//! The discrete Fourier transform of any length: the one FFT of hankel.
//!
//! # The transform
//!
//! For `x[0..n)` the forward DFT is `X_b = Σ_j x_j e^{−2πi bj/n}` and the inverse
//! `x_j = Σ_b X_b e^{+2πi bj/n}`; both are *unnormalised* here (the inverse of the forward is the
//! inverse divided by `n`), so a caller chooses its own scaling (a periodogram, a multisine's peak).
//!
//! # Radix 2
//!
//! For `n = 2^k` the iterative Cooley–Tukey algorithm splits the sum into even and odd `j`,
//! `X_b = E_b + w^b O_b`, `X_{b+n/2} = E_b − w^b O_b` with `w = e^{∓2πi/n}`, recursively: after the
//! input is put in bit-reversed order, `k` passes of butterflies over blocks of length
//! `2, 4, …, n` cost `(n/2) log₂ n` complex multiplications. The twiddles `w^b` are computed once
//! per plan from the angle directly (not by repeated multiplication, which loses accuracy as
//! `O(n ε)`), so the error of a transform grows like `O(ε log n)`.
//!
//! # Any other length: Bluestein
//!
//! Writing `bj = (b² + j² − (b − j)²)/2` turns the DFT into a convolution,
//!
//! ```text
//! X_b = c̄_b Σ_j (x_j c̄_j) c_{b−j},     c_k = e^{±iπ k²/n}  (the chirp, sign of the direction),
//! ```
//!
//! and a convolution of length `n` is a product of two power-of-two FFTs of length
//! `m ≥ 2n − 1`, padded with zeros (the chirp wrapped round so that `c_{−k}` sits at `m − k`).
//! It is `O(n log n)` for every `n`, prime or not, at about three times the cost of a power of
//! two. `k²` is reduced modulo `2n` before the angle is formed, so the chirp stays accurate for
//! large `k` (the angle `πk²/n` itself would lose `log₂ k²` bits).
//!
//! A [`Fft`] is a *plan*: the twiddles (and for Bluestein the chirp and its transform) for one
//! length and direction, to transform many records of that length (Welch's segments, periods).

use faer::c64;
use std::f64::consts::PI;

/// The sign of the DFT's exponent: forward `e^{−2πi bj/n}`, inverse `e^{+2πi bj/n}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// `X_b = Σ_j x_j e^{−2πi bj/n}`.
    Forward,
    /// `x_j = Σ_b X_b e^{+2πi bj/n}` (unnormalised).
    Inverse,
}

impl Direction {
    fn sign(self) -> f64 {
        match self {
            Direction::Forward => -1.0,
            Direction::Inverse => 1.0,
        }
    }
}

/// A plan for the DFT of one length and direction (see the module docs).
#[derive(Debug, Clone)]
pub struct Fft {
    len: usize,
    kind: Kind,
}

#[derive(Debug, Clone)]
enum Kind {
    /// Lengths 0 and 1: the identity.
    Trivial,
    /// A power of two.
    Radix2(Radix2),
    /// Any other length, by a power-of-two convolution.
    Bluestein(Box<Bluestein>),
}

/// The radix-2 plan: `twiddles[k] = e^{sign·2πi k/n}`, `k < n/2`.
#[derive(Debug, Clone)]
struct Radix2 {
    twiddles: Vec<c64>,
}

/// Bluestein's plan: the chirp `c_k = e^{sign·iπ k²/n}`, the forward transform of its conjugate
/// wrapped to length `m`, and the radix-2 plans of length `m`.
#[derive(Debug, Clone)]
struct Bluestein {
    chirp: Vec<c64>,
    kernel: Vec<c64>,
    forward: Radix2,
    inverse: Radix2,
}

impl Radix2 {
    fn new(n: usize, direction: Direction) -> Radix2 {
        let twiddles =
            (0..n / 2).map(|k| from_angle(direction.sign() * 2.0 * PI * k as f64 / n as f64)).collect();
        Radix2 { twiddles }
    }

    fn process(&self, x: &mut [c64]) {
        let n = x.len();
        if n <= 1 {
            return;
        }
        let bits = n.trailing_zeros();
        for i in 0..n {
            let j = i.reverse_bits() >> (usize::BITS - bits);
            if j > i {
                x.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let half = len / 2;
            let stride = n / len;
            for block in x.chunks_exact_mut(len) {
                let (lo, hi) = block.split_at_mut(half);
                for (k, (a, b)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                    let t = *b * self.twiddles[k * stride];
                    *b = *a - t;
                    *a += t;
                }
            }
            len *= 2;
        }
    }
}

impl Bluestein {
    fn new(n: usize, direction: Direction) -> Bluestein {
        let two_n = 2 * n as u128;
        let chirp: Vec<c64> = (0..n as u128)
            .map(|k| from_angle(direction.sign() * PI * ((k * k) % two_n) as f64 / n as f64))
            .collect();
        let m = (2 * n - 1).next_power_of_two();
        let forward = Radix2::new(m, Direction::Forward);
        let inverse = Radix2::new(m, Direction::Inverse);
        let mut kernel = vec![c64::new(0.0, 0.0); m];
        kernel[0] = chirp[0].conj();
        for k in 1..n {
            kernel[k] = chirp[k].conj();
            kernel[m - k] = chirp[k].conj();
        }
        forward.process(&mut kernel);
        Bluestein { chirp, kernel, forward, inverse }
    }

    fn process(&self, x: &mut [c64]) {
        let m = self.kernel.len();
        let mut a = vec![c64::new(0.0, 0.0); m];
        for ((a, &x), &w) in a.iter_mut().zip(x.iter()).zip(&self.chirp) {
            *a = x * w;
        }
        self.forward.process(&mut a);
        for (a, k) in a.iter_mut().zip(&self.kernel) {
            *a *= *k;
        }
        self.inverse.process(&mut a);
        let inv_m = 1.0 / m as f64;
        for ((x, a), w) in x.iter_mut().zip(&a).zip(&self.chirp) {
            *x = *a * *w * inv_m;
        }
    }
}

impl Fft {
    /// The plan for length `len` in `direction`: radix 2 for a power of two, Bluestein otherwise.
    pub fn new(len: usize, direction: Direction) -> Fft {
        let kind = if len <= 1 {
            Kind::Trivial
        } else if len.is_power_of_two() {
            Kind::Radix2(Radix2::new(len, direction))
        } else {
            Kind::Bluestein(Box::new(Bluestein::new(len, direction)))
        };
        Fft { len, kind }
    }

    /// The length this plan transforms.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the plan is for length 0.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Transforms `x` in place (unnormalised). Panics when `x.len()` is not the plan's length,
    /// like slice indexing: a programming error, not a user's.
    pub fn process(&self, x: &mut [c64]) {
        assert_eq!(x.len(), self.len, "an FFT plan of length {} given {} values", self.len, x.len());
        match &self.kind {
            Kind::Trivial => {}
            Kind::Radix2(plan) => plan.process(x),
            Kind::Bluestein(plan) => plan.process(x),
        }
    }
}

/// The DFT of `x` in place, of any length, in `direction` (unnormalised); a one-off [`Fft`].
pub fn dft(x: &mut [c64], direction: Direction) {
    Fft::new(x.len(), direction).process(x);
}

fn from_angle(theta: f64) -> c64 {
    let (im, re) = theta.sin_cos();
    c64::new(re, im)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The DFT by its definition, O(n²), with the angle reduced mod n (independent of the FFT).
    fn naive(x: &[c64], direction: Direction) -> Vec<c64> {
        let n = x.len();
        (0..n)
            .map(|b| {
                x.iter()
                    .enumerate()
                    .map(|(j, v)| {
                        *v * from_angle(direction.sign() * 2.0 * PI * ((b * j) % n) as f64 / n as f64)
                    })
                    .sum()
            })
            .collect()
    }

    fn signal(n: usize) -> Vec<c64> {
        (0..n).map(|j| c64::new(((j * j + 3) % 11) as f64 - 5.0, ((7 * j + 2) % 5) as f64 - 2.0)).collect()
    }

    #[test]
    fn every_length_matches_the_definition_both_ways() {
        for n in [0usize, 1, 2, 3, 4, 7, 16, 100, 127, 256, 1000] {
            for direction in [Direction::Forward, Direction::Inverse] {
                let x = signal(n);
                let mut got = x.clone();
                dft(&mut got, direction);
                let scale = x.iter().map(|v| v.norm()).sum::<f64>().max(1.0);
                for (b, (g, w)) in got.iter().zip(naive(&x, direction)).enumerate() {
                    assert!((g - w).norm() < 1e-12 * scale, "n = {n}, line {b}: {g} vs {w}");
                }
            }
        }
    }

    #[test]
    fn inverse_after_forward_is_n_times_the_identity() {
        for n in [8usize, 12, 97] {
            let x = signal(n);
            let mut y = x.clone();
            let (forward, inverse) = (Fft::new(n, Direction::Forward), Fft::new(n, Direction::Inverse));
            forward.process(&mut y);
            inverse.process(&mut y);
            for (a, b) in x.iter().zip(&y) {
                assert!((a * n as f64 - b).norm() < 1e-11 * n as f64, "n = {n}");
            }
        }
    }

    /// A cosine on line 5 of 64 samples has exactly two nonzero lines of height n/2.
    #[test]
    fn a_cosine_has_two_lines() {
        let n = 64;
        let mut x: Vec<c64> =
            (0..n).map(|j| c64::new((2.0 * PI * 5.0 * j as f64 / n as f64).cos(), 0.0)).collect();
        dft(&mut x, Direction::Forward);
        for (b, v) in x.iter().enumerate() {
            let want = if b == 5 || b == n - 5 { n as f64 / 2.0 } else { 0.0 };
            assert!((v.norm() - want).abs() < 1e-12 * n as f64, "line {b}: {v}");
        }
    }
}
