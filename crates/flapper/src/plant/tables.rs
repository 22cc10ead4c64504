//! Interpolation tables that make the right-hand side cheap and smooth.
//!
//! The fourbar `φ = g(x)` and the quasi-static wing (angle of attack, drag and lift as functions of
//! `|φ̇|`) cost several transcendental functions and, for the wing, a root search per evaluation.
//! They are tabulated once from the exact functions (fwmav) and interpolated:
//!
//! - the fourbar by **quintic Hermite** interpolation of `(g, g', g'')` at the nodes, so the
//!   interpolant `p` is C² and its own derivatives `p'`, `p''` are used in the equation of motion.
//!   The mechanical energy built from `p` is then conserved exactly by the continuous dynamics
//!   (the Lagrangian is that of the interpolated kinematics), and the interpolation error is
//!   `O(h⁶)` in `g` (checked against the exact function in the tests);
//! - the wing the same way in `s = |φ̇|` (second derivatives by central differences of the
//!   analytic first derivatives), so the right-hand side stays C² and RK4 keeps its 4th order.

/// Quintic Hermite interpolants of `K` functions on one uniform grid, stored as per-cell
/// polynomial coefficients in the local coordinate `t = (x − x_i)/h ∈ [0, 1]`.
#[derive(Debug, Clone)]
pub(crate) struct QuinticTable<const K: usize> {
    x0: f64,
    x_end: f64,
    inv_h: f64,
    coefs: Vec<[[f64; 6]; K]>,
}

impl<const K: usize> QuinticTable<K> {
    /// Tabulates `f(x) -> [(f, f', f''); K]` on `[x0, x1]` with `cells` cells.
    pub fn new(x0: f64, x1: f64, cells: usize, f: impl Fn(f64) -> [(f64, f64, f64); K]) -> Self {
        let h = (x1 - x0) / cells as f64;
        let nodes: Vec<[(f64, f64, f64); K]> = (0..=cells).map(|i| f(x0 + i as f64 * h)).collect();
        let coefs = nodes
            .windows(2)
            .map(|w| {
                std::array::from_fn(|k| {
                    let (g0, d0, s0) = w[0][k];
                    let (g1, d1, s1) = w[1][k];
                    let c0 = g0;
                    let c1 = h * d0;
                    let c2 = 0.5 * h * h * s0;
                    let a = g1 - (c0 + c1 + c2);
                    let b = h * d1 - (c1 + 2.0 * c2);
                    let c = h * h * s1 - 2.0 * c2;
                    [
                        c0,
                        c1,
                        c2,
                        10.0 * a - 4.0 * b + 0.5 * c,
                        -15.0 * a + 7.0 * b - c,
                        6.0 * a - 3.0 * b + 0.5 * c,
                    ]
                })
            })
            .collect();
        QuinticTable { x0, x_end: x1, inv_h: 1.0 / h, coefs }
    }

    /// Upper end of the table.
    pub fn x_end(&self) -> f64 {
        self.x_end
    }

    /// The cell holding `x` (the end cells beyond the range) and the local coordinate `t` in it.
    #[inline(always)]
    fn cell(&self, x: f64) -> (&[[f64; 6]; K], f64) {
        let u = (x - self.x0) * self.inv_h;
        let last = self.coefs.len() - 1;
        // Through i64: the baseline x86-64 target converts f64 ↔ i64 in one instruction but
        // f64 ↔ u64 (usize) in several. Same values (u ≥ 0 here; NaN gives cell 0 either way).
        let i = if u <= 0.0 { 0 } else { ((u as i64) as usize).min(last) };
        (&self.coefs[i], u - i as i64 as f64)
    }

    /// `[(p, p')]` at `x` (cheaper than [`QuinticTable::eval`] when `p''` is not needed).
    #[inline(always)]
    pub fn eval_first(&self, x: f64) -> [(f64, f64); K] {
        let (cell, t) = self.cell(x);
        let ih = self.inv_h;
        let (t2, t4) = powers(t);
        std::array::from_fn(|k| {
            let c = &cell[k];
            (value(c, t, t2, t4), slope(c, t, t2, t4) * ih)
        })
    }

    /// `[(p, p', p'')]` at `x`; outside the range the end cells are extrapolated.
    #[inline(always)]
    pub fn eval(&self, x: f64) -> [(f64, f64, f64); K] {
        let (cell, t) = self.cell(x);
        let ih = self.inv_h;
        let (t2, t4) = powers(t);
        std::array::from_fn(|k| {
            let c = &cell[k];
            let ddp = (2.0 * c[2] + 6.0 * c[3] * t) + t2 * (12.0 * c[4] + 20.0 * c[5] * t);
            (value(c, t, t2, t4), slope(c, t, t2, t4) * ih, ddp * ih * ih)
        })
    }
}

// The polynomials are evaluated by Estrin's scheme (pairs of terms, then powers of t) rather
// than Horner's: the same work, but a dependency chain of three multiply-adds instead of five,
// and these lookups sit on the critical path of every RK4 stage.

/// `(t², t⁴)`.
#[inline(always)]
fn powers(t: f64) -> (f64, f64) {
    let t2 = t * t;
    (t2, t2 * t2)
}

/// `c₀ + c₁t + … + c₅t⁵`.
#[inline(always)]
fn value(c: &[f64; 6], t: f64, t2: f64, t4: f64) -> f64 {
    (c[0] + c[1] * t) + t2 * (c[2] + c[3] * t) + t4 * (c[4] + c[5] * t)
}

/// `d/dt (c₀ + c₁t + … + c₅t⁵)`.
#[inline(always)]
fn slope(c: &[f64; 6], t: f64, t2: f64, t4: f64) -> f64 {
    (c[1] + 2.0 * c[2] * t) + t2 * (3.0 * c[3] + 4.0 * c[4] * t) + t4 * (5.0 * c[5])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_reproduces_a_quintic_polynomial_exactly() {
        let f = |x: f64| {
            [(
                1.0 + x - 2.0 * x.powi(3) + 0.5 * x.powi(5),
                1.0 - 6.0 * x * x + 2.5 * x.powi(4),
                -12.0 * x + 10.0 * x.powi(3),
            )]
        };
        let t = QuinticTable::<1>::new(-1.0, 2.0, 7, f);
        for i in 0..=100 {
            let x = -1.0 + 3.0 * i as f64 / 100.0;
            let [(p, dp, ddp)] = t.eval(x);
            let [(g, dg, ddg)] = f(x);
            assert!((p - g).abs() < 1e-12 && (dp - dg).abs() < 1e-11 && (ddp - ddg).abs() < 1e-10);
        }
    }
}
