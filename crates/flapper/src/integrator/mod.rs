//! Fixed-step classical Runge–Kutta (RK4) with a zero-order-hold input.
//!
//! For `ẋ = f(t, x)` and step `h`, one RK4 step is
//!
//! ```text
//! k1 = f(t,       x)
//! k2 = f(t + h/2, x + h/2·k1)
//! k3 = f(t + h/2, x + h/2·k2)
//! k4 = f(t + h,   x + h·k3)
//! x(t+h) ≈ x + h/6·(k1 + 2k2 + 2k3 + k4)
//! ```
//!
//! with local error `O(h⁵)` and global error `O(h⁴)` when `f` is smooth: halving `h` divides
//! the error by about 16. The simulation holds the drive constant over each sample interval
//! (zero-order hold, as a D/A converter does) and takes `substeps` RK4 steps inside it, so
//! the right-hand side is smooth inside every step and the 4th order is kept. A fixed step
//! makes the result a deterministic function of the input: the same input, the same bytes.
//!
//! The updates are written with `mul_add` (`x + c·k` rounded once), which is correctly rounded
//! with or without a fused multiply-add instruction: the bits do not depend on the CPU, and the
//! simulation's engine, which unrolls these stages, reproduces them exactly.

/// A right-hand side `ẋ = f(t, x)` on a fixed-size state.
pub trait Dynamics<const N: usize> {
    /// Writes `ẋ` for state `x` at time `t` into `dx`.
    fn derivative(&self, t: f64, x: &[f64; N], dx: &mut [f64; N]);
}

impl<const N: usize, F: Fn(f64, &[f64; N], &mut [f64; N])> Dynamics<N> for F {
    fn derivative(&self, t: f64, x: &[f64; N], dx: &mut [f64; N]) {
        self(t, x, dx)
    }
}

/// One classical RK4 step of length `h` from `(t, x)`; `x` is overwritten with `x(t + h)`.
#[inline]
pub fn rk4_step<const N: usize, D: Dynamics<N> + ?Sized>(system: &D, t: f64, h: f64, x: &mut [f64; N]) {
    let mut k1 = [0.0; N];
    let mut k2 = [0.0; N];
    let mut k3 = [0.0; N];
    let mut k4 = [0.0; N];
    let mut stage = [0.0; N];
    system.derivative(t, x, &mut k1);
    for i in 0..N {
        stage[i] = (0.5 * h).mul_add(k1[i], x[i]);
    }
    system.derivative(t + 0.5 * h, &stage, &mut k2);
    for i in 0..N {
        stage[i] = (0.5 * h).mul_add(k2[i], x[i]);
    }
    system.derivative(t + 0.5 * h, &stage, &mut k3);
    for i in 0..N {
        stage[i] = h.mul_add(k3[i], x[i]);
    }
    system.derivative(t + h, &stage, &mut k4);
    for i in 0..N {
        // x + h/6·(k1 + 2k2 + 2k3 + k4)
        x[i] = (h / 6.0).mul_add(2.0f64.mul_add(k3[i], 2.0f64.mul_add(k2[i], k1[i])) + k4[i], x[i]);
    }
}

/// Integrates over `[t, t + interval]` in `substeps` equal RK4 steps.
#[inline]
pub fn rk4_interval<const N: usize, D: Dynamics<N> + ?Sized>(
    system: &D,
    t: f64,
    interval: f64,
    substeps: usize,
    x: &mut [f64; N],
) {
    let h = interval / substeps as f64;
    for j in 0..substeps {
        rk4_step(system, t + j as f64 * h, h, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator ẍ = −ω²x: the exact solution is known, so the error is measurable.
    fn oscillator_error(steps: usize) -> f64 {
        let omega = 2.0 * std::f64::consts::PI * 3.0;
        let f = move |_t: f64, x: &[f64; 2], dx: &mut [f64; 2]| {
            dx[0] = x[1];
            dx[1] = -omega * omega * x[0];
        };
        let mut x = [1.0, 0.0];
        let duration = 1.3;
        rk4_interval(&f, 0.0, duration, steps, &mut x);
        let exact = (omega * duration).cos();
        (x[0] - exact).abs()
    }

    #[test]
    fn rk4_is_fourth_order_on_the_oscillator() {
        let e1 = oscillator_error(200);
        let e2 = oscillator_error(400);
        let ratio = e1 / e2;
        assert!((ratio - 16.0).abs() < 1.0, "error ratio {ratio} (e1 {e1:e}, e2 {e2:e})");
    }

    #[test]
    fn rk4_is_exact_for_a_cubic_in_time() {
        // ẋ = 3t² + 2t + 1: RK4 (Simpson's rule here) integrates it exactly.
        let f = |t: f64, _x: &[f64; 1], dx: &mut [f64; 1]| dx[0] = 3.0 * t * t + 2.0 * t + 1.0;
        let mut x = [0.0];
        rk4_interval(&f, 0.0, 2.0, 3, &mut x);
        assert!((x[0] - (8.0 + 4.0 + 2.0)).abs() < 1e-12);
    }
}
