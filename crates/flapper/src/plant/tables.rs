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

/// Quintic Hermite interpolants of `K` functions on one uniform grid, stored per cell as the
/// coefficients of the value and of the slope in the local coordinate `t = p − i ∈ [−½, ½]`,
/// where `p = x/h − origin` is the position in cells and cell `i` is centred on `p = i`.
///
/// The grid is the lattice of half-integer multiples of `h` (nodes at `x = (k − ½)h`) and
/// `origin` an integer, so that the cell is the nearest integer of `x/h − origin`, which one
/// multiply-add with `ROUNDER − origin` (exact) gives: the lookup's chain from `x` to the cell
/// is one operation shorter than with cells starting at an arbitrary `x₀`.
#[derive(Debug, Clone)]
pub(crate) struct QuinticTable<const K: usize> {
    inv_h: f64,
    /// `origin` (an integer), and `ROUNDER − origin` (exact).
    origin: f64,
    bias: f64,
    x_end: f64,
    cells: Vec<Cell<K>>,
}

/// One cell: per function, `p = Σ value[j] tʲ` and `p' = Σ slope[j] tʲ` (slope in units of `x`).
#[derive(Debug, Clone, Copy)]
struct Cell<const K: usize> {
    value: [[f64; 6]; K],
    slope: [[f64; 5]; K],
}

/// `1.5·2⁵²`: adding it to `|u| < 2⁵¹` rounds `u` to the nearest integer (ties to even), since
/// the sum's last place is 1, and leaves that integer in the low bits of the sum.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

impl<const K: usize> QuinticTable<K> {
    /// Tabulates `f(x) -> [(f, f', f''); K]` over `[x0, x1]` with cells of `(x1 − x0)/cells`:
    /// the nodes are the lattice points `(k − ½)h` from the last at or below `x0` to the first at
    /// or above `x1`, so `f` is also evaluated up to a cell beyond either end.
    pub fn new(x0: f64, x1: f64, cells: usize, f: impl Fn(f64) -> [(f64, f64, f64); K]) -> Self {
        assert!((1..1 << 30).contains(&cells), "a table needs at least one cell");
        let h = (x1 - x0) / cells as f64;
        assert!(h > 0.0 && (x0 / h).abs() < (1u64 << 50) as f64, "a table needs x0 < x1 near the origin");
        // Node j of the table is the lattice point (first + j − ½)h.
        let first = (x0 / h + 0.5).floor();
        let last = (x1 / h + 0.5).ceil().max(first + 1.0);
        let count = (last - first) as usize;
        let nodes: Vec<[(f64, f64, f64); K]> = (0..=count).map(|j| f((first + j as f64 - 0.5) * h)).collect();
        let cells: Vec<Cell<K>> = nodes
            .windows(2)
            .map(|w| {
                let value: [[f64; 6]; K] = std::array::from_fn(|k| {
                    let (g0, d0, s0) = w[0][k];
                    let (g1, d1, s1) = w[1][k];
                    // The quintic in `u = t + ½ ∈ [0, 1]` from the Hermite data at both ends...
                    let c0 = g0;
                    let c1 = h * d0;
                    let c2 = 0.5 * h * h * s0;
                    let a = g1 - (c0 + c1 + c2);
                    let b = h * d1 - (c1 + 2.0 * c2);
                    let c = h * h * s1 - 2.0 * c2;
                    let in_u = [
                        c0,
                        c1,
                        c2,
                        10.0 * a - 4.0 * b + 0.5 * c,
                        -15.0 * a + 7.0 * b - c,
                        6.0 * a - 3.0 * b + 0.5 * c,
                    ];
                    // ...written in `t = u − ½`: Σ_j c_j (t + ½)^j = Σ_m (Σ_{j≥m} C(j,m) c_j 2^{m−j}) t^m.
                    std::array::from_fn(|m| {
                        (m..6).map(|j| binomial(j, m) * in_u[j] * 0.5f64.powi((j - m) as i32)).sum()
                    })
                });
                let slope =
                    std::array::from_fn(|k| std::array::from_fn(|j| (j + 1) as f64 * value[k][j + 1] / h));
                Cell { value, slope }
            })
            .collect();
        QuinticTable { inv_h: 1.0 / h, origin: first, bias: ROUNDER - first, x_end: x1, cells }
    }

    /// Upper end of the table.
    pub fn x_end(&self) -> f64 {
        self.x_end
    }

    /// The cell holding `x` (the end cells beyond the range) and the local coordinate `t` in it.
    #[inline(always)]
    fn cell(&self, x: f64) -> (&Cell<K>, f64) {
        let last = self.cells.len() - 1;
        // `r = ROUNDER + i` with `i` the nearest integer of the position `x/h − origin`, in one
        // multiply-add (its addend is exact). For |i| < 2⁵¹, `r` has ROUNDER's exponent and its
        // bits are ROUNDER's plus `i`; anything else (far beyond the table, ±∞, NaN) leaves the
        // difference of the bits far outside `0..cells`. So the index is one integer subtraction
        // away from `r` (a conversion to an integer, range checks included, took the mechanics
        // from 670 to 889 instructions a sample). A branch, not a clamp: predicted, it keeps the
        // drag's lookup, on the critical path, shorter (a clamp by min/max was 5 % slower).
        let r = x.mul_add(self.inv_h, self.bias);
        let offset = r.to_bits().wrapping_sub(ROUNDER.to_bits());
        let (i, t) = if offset < self.cells.len() as u64 {
            // `r − bias = i + origin` exactly (both are integers near ROUNDER).
            (offset as usize, x.mul_add(self.inv_h, -(r - self.bias)))
        } else {
            // Beyond either end (or NaN): the end cell, extrapolated.
            let i = if x.mul_add(self.inv_h, -self.origin) > 0.0 { last } else { 0 };
            (i, x.mul_add(self.inv_h, -(i as f64 + self.origin)))
        };
        debug_assert!(i <= last);
        // Unchecked: indexed with a check (in this form, or with one index per branch, or after
        // asserting a non-empty table), the mechanics took 732–764 instructions a sample instead
        // of 670, the lookups' second `t` being computed on every call.
        #[allow(unsafe_code)]
        // SAFETY: `i ≤ last < cells.len()` on both paths (the table has at least one cell, see
        // `new`; tested at the edges below).
        (unsafe { self.cells.get_unchecked(i) }, t)
    }

    /// `[(p, p')]` at `x` (cheaper than [`QuinticTable::eval`] when `p''` is not needed).
    #[inline(always)]
    pub fn eval_first(&self, x: f64) -> [(f64, f64); K] {
        let (cell, t) = self.cell(x);
        let (t2, t4) = powers(t);
        std::array::from_fn(|k| (value(&cell.value[k], t, t2, t4), slope(&cell.slope[k], t, t2, t4)))
    }

    /// The value of function `k` alone at `x` (the same arithmetic as its entry in
    /// [`QuinticTable::eval_first`]).
    #[inline(always)]
    pub fn eval_value(&self, x: f64, k: usize) -> f64 {
        let (cell, t) = self.cell(x);
        let (t2, t4) = powers(t);
        value(&cell.value[k], t, t2, t4)
    }

    /// `[(p, p', p'')]` at `x`; outside the range the end cells are extrapolated.
    #[inline(always)]
    pub fn eval(&self, x: f64) -> [(f64, f64, f64); K] {
        let (cell, t) = self.cell(x);
        let (t2, t4) = powers(t);
        std::array::from_fn(|k| {
            let b = &cell.slope[k];
            let curvature = t2.mul_add((4.0 * b[4]).mul_add(t, 3.0 * b[3]), (2.0 * b[2]).mul_add(t, b[1]));
            (value(&cell.value[k], t, t2, t4), slope(b, t, t2, t4), curvature * self.inv_h)
        })
    }
}

// The polynomials are evaluated by Estrin's scheme (pairs of terms, then powers of t) rather
// than Horner's, with fused multiply-adds: the same work, but a dependency chain of three
// multiply-adds instead of five, and these lookups sit on the critical path of every RK4 stage.

/// The binomial coefficient `C(n, k)` (small arguments).
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |c, j| c * (n - j) as f64 / (j + 1) as f64)
}

/// `(t², t⁴)`.
#[inline(always)]
fn powers(t: f64) -> (f64, f64) {
    let t2 = t * t;
    (t2, t2 * t2)
}

/// `c₀ + c₁t + … + c₅t⁵`.
#[inline(always)]
fn value(c: &[f64; 6], t: f64, t2: f64, t4: f64) -> f64 {
    t4.mul_add(c[5].mul_add(t, c[4]), t2.mul_add(c[3].mul_add(t, c[2]), c[1].mul_add(t, c[0])))
}

/// `b₀ + b₁t + … + b₄t⁴`.
#[inline(always)]
fn slope(b: &[f64; 5], t: f64, t2: f64, t4: f64) -> f64 {
    t4.mul_add(b[4], t2.mul_add(b[3].mul_add(t, b[2]), b[1].mul_add(t, b[0])))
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
        // Beyond the range the end cells are extrapolated: the same polynomial again.
        for x in [-1.4, -1.0 - 1e-9, 2.0 + 1e-9, 2.3] {
            let ([(p, dp, _)], [(g, dg, _)]) = (t.eval(x), f(x));
            assert!((p - g).abs() < 1e-11 && (dp - dg).abs() < 1e-10, "x = {x}: {p} vs {g}");
        }
        assert!(t.eval(f64::NAN)[0].0.is_nan());
    }

    /// The cell index is taken without a clamp: it must stay in the table at the edges of the
    /// in-range test (the positions around `−½` and `cells − ½`, and the rounding ties).
    #[test]
    fn the_cell_index_stays_in_the_table_at_the_edges() {
        let f = |x: f64| [(x.sin(), x.cos(), -x.sin())];
        for cells in [1, 2, 7, 1000] {
            let t = QuinticTable::<1>::new(-0.3, 1.7, cells, f);
            let h = 2.0 / cells as f64;
            let index = |x: f64| {
                let (cell, _) = t.cell(x);
                (cell as *const Cell<1> as usize - t.cells.as_ptr() as usize) / std::mem::size_of::<Cell<1>>()
            };
            let mut probes = vec![-0.3, 1.7, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
            for i in 0..=cells {
                let x = -0.3 + i as f64 * h;
                probes.extend([x, x + 0.5 * h]);
            }
            for x in probes.clone() {
                let (mut below, mut above) = (x, x);
                for _ in 0..4 {
                    below = below.next_down();
                    above = above.next_up();
                    probes.extend([below, above]);
                }
            }
            for x in probes {
                assert!(index(x) < t.cells.len(), "{} cells: x = {x} gave cell {}", t.cells.len(), index(x));
            }
        }
    }
}
