//! The slider-crank fourbar transmission (paper §III-B, Fig. 10, eq. 2–6).
//!
//! The fourbar maps the actuator tip's linear displacement `x` to the wing's flapping angle `φ`.
//!
//! ## Geometry
//!
//! Put the crank's fixed pivot `O` at the origin, `v` along the actuator's line of motion and `u`
//! across it. At rest (`x = 0`)
//!
//! * the crank end `B` sits at `(L3, L2 − L4)` from `O`, so the crank's length is
//!   `a = √(L3² + (L2 − L4)²)`;
//! * the coupler of length `L1` runs from `B` along `v` to the actuator tip `P = (L3, L_y)`, with
//!   `L_y = L1 + L2 − L4` (eq. 3).
//!
//! When the actuator moves by `x`, `P = (L3, L_y − x)`. Write `y = L_y − x` and
//! `d = |OP| = √(L3² + y²)`. The triangle `O B P` has sides `a`, `d`, `L1`; its angle at `O` is,
//! by the law of cosines,
//!
//! ```text
//! θ(x) = acos( (d² + a² − L1²) / (2 a d) ) = acos( (y² + C1) / (C2 d) ),
//! C1 = L3² + (L2 − L4)² − L1² + L3²   (eq. 4: the second L3² is d² − y², so eq. 4 is right),
//! C2 = 2 √(L3² + (L2 − L4)²)          (eq. 5, = 2a),
//! ```
//!
//! and `OP` makes the angle `ψ(x) = atan2(L3, y)` with the `v` axis. The crank's angle from `v` is
//! `ψ + θ`, which at rest equals `atan2(L3, L2 − L4) = π/2 − atan((L2 − L4)/L3)`. The flapping
//! angle is the crank's rotation from rest (eq. 2):
//!
//! ```text
//! φ(x) = θ(x) + atan2(L3, L_y − x) + atan((L2 − L4)/L3) − π/2 ,      φ(0) = 0 exactly.
//! ```
//!
//! Eq. 2 prints `tan⁻¹(L3/(L_y − x))`; `L_y − x` changes sign at `x = L_y` (170 µm for the stated
//! geometry), where `atan` jumps by π, so the two-argument `atan2` is used. The triangle exists
//! (the fourbar *assembles*) while `|(y² + C1)/(C2 d)| ≤ 1`; outside, [`Fourbar::phi`] is NaN and
//! [`Fourbar::try_phi`] an error.
//!
//! ## Small motions (eq. 6)
//!
//! At rest the coupler is parallel to `v`, so `B` moves along `v` with `P`; `B` moves
//! perpendicular to `OB`, whose `u` component is `L3`, hence `dφ/dx(0) = 1/L3` exactly: the
//! transmission is a lever of ratio `T = 1/L3` (eq. 6). For the stated geometry this is
//! 3333 rad/m, not Table I's 2857 rad/m (see `theory::errata`).
//!
//! ## Derivatives (used by the nonlinear plant's Lagrangian)
//!
//! With `y' = −1`, `K = 2 L3² − C1 = L1² − (L2 − L4)²`, `c = (y² + C1)/(C2 d)`, `s = √(1 − c²)`:
//!
//! ```text
//! dψ/dx  = L3 / d²                     d²ψ/dx² = 2 L3 y / d⁴
//! dc/dy  = y (y² + K) / (C2 d³)         d²c/dy² = (3 L3² y² + K L3² − 2 K y²) / (C2 d⁵)
//! dθ/dx  = (dc/dy) / s                  d²θ/dx² = −(d²c/dy²)/s − c (dc/dy)² / s³
//! ```

use crate::error::{Error, Result};

/// Link lengths of one slider-crank fourbar (metres), named as in the paper's Fig. 10.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fourbar {
    /// Coupler, from the actuator tip to the crank end (m).
    pub l1: f64,
    /// Offset link (m); `L2 − L4` is the crank end's offset along the actuator's motion.
    pub l2: f64,
    /// Crank lever arm across the actuator's motion (m); `T = 1/L3`.
    pub l3: f64,
    /// Offset link (m).
    pub l4: f64,
}

/// Intermediate quantities of the closing triangle at one actuator position.
struct Triangle {
    y: f64,
    d2: f64,
    c: f64,
}

impl Fourbar {
    /// The single-wing flapper's transmission (paper §III-B): L1 = 300, L2 = 500, L3 = 300,
    /// L4 = 630 µm.
    pub fn nominal() -> Self {
        Self { l1: 300e-6, l2: 500e-6, l3: 300e-6, l4: 630e-6 }
    }

    /// The paper's numerically optimised (most linear) geometry: L1 = 312, L2 = 400, L3 = 291,
    /// L4 = 498 µm.
    pub fn paper_optimum() -> Self {
        Self { l1: 312e-6, l2: 400e-6, l3: 291e-6, l4: 498e-6 }
    }

    /// Builds a fourbar, checking that every length is positive and finite.
    pub fn new(l1: f64, l2: f64, l3: f64, l4: f64) -> Result<Self> {
        for (name, v) in [("L1", l1), ("L2", l2), ("L3", l3), ("L4", l4)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidArgument(format!(
                    "fourbar link {name} must be a positive finite length in metres, got {v}"
                )));
            }
        }
        Ok(Self { l1, l2, l3, l4 })
    }

    /// `L_y = L1 + L2 − L4` (eq. 3): the actuator tip's rest offset along its line of motion.
    pub fn l_y(&self) -> f64 {
        self.l1 + self.l2 - self.l4
    }

    /// `C1 = L3² + (L2 − L4)² − L1² + L3²` (eq. 4).
    pub fn c1(&self) -> f64 {
        let e = self.l2 - self.l4;
        self.l3 * self.l3 + e * e - self.l1 * self.l1 + self.l3 * self.l3
    }

    /// `C2 = 2 √(L3² + (L2 − L4)²)` (eq. 5): twice the crank length.
    pub fn c2(&self) -> f64 {
        2.0 * self.l3.hypot(self.l2 - self.l4)
    }

    fn triangle(&self, x: f64) -> Triangle {
        let y = self.l_y() - x;
        let d2 = self.l3 * self.l3 + y * y;
        let c = (y * y + self.c1()) / (self.c2() * d2.sqrt());
        Triangle { y, d2, c }
    }

    /// Whether the fourbar assembles at actuator position `x` (m).
    pub fn assembles(&self, x: f64) -> bool {
        let c = self.triangle(x).c;
        c.is_finite() && c.abs() <= 1.0
    }

    /// Flapping angle `φ(x)` in radians (eq. 2, with `atan2`); NaN where the fourbar does not
    /// assemble.
    pub fn phi(&self, x: f64) -> f64 {
        let t = self.triangle(x);
        let theta = t.c.acos();
        theta + self.l3.atan2(t.y) + ((self.l2 - self.l4) / self.l3).atan() - std::f64::consts::FRAC_PI_2
    }

    /// `φ(x)`, or an error naming the geometry and position where the fourbar does not assemble.
    pub fn try_phi(&self, x: f64) -> Result<f64> {
        let p = self.phi(x);
        if p.is_finite() { Ok(p) } else { Err(self.not_assembled(x)) }
    }

    fn not_assembled(&self, x: f64) -> Error {
        Error::DoesNotAssemble { l1: self.l1, l2: self.l2, l3: self.l3, l4: self.l4, x }
    }

    /// `dc/dy` and `d²c/dy²` of the cosine argument.
    fn c_derivatives(&self, t: &Triangle) -> (f64, f64) {
        let k = 2.0 * self.l3 * self.l3 - self.c1();
        let d = t.d2.sqrt();
        let c2 = self.c2();
        let y = t.y;
        let l3s = self.l3 * self.l3;
        let cy = y * (y * y + k) / (c2 * d * t.d2);
        let cyy = (3.0 * l3s * y * y + k * l3s - 2.0 * k * y * y) / (c2 * t.d2 * t.d2 * d);
        (cy, cyy)
    }

    /// The local transmission ratio `dφ/dx` (rad/m), analytic; NaN where the fourbar does not
    /// assemble (infinite at the boundary, where the triangle flattens).
    pub fn dphi_dx(&self, x: f64) -> f64 {
        let t = self.triangle(x);
        let s = (1.0 - t.c * t.c).sqrt();
        let (cy, _) = self.c_derivatives(&t);
        self.l3 / t.d2 + cy / s
    }

    /// `d²φ/dx²` (rad/m²), analytic; NaN where the fourbar does not assemble.
    pub fn d2phi_dx2(&self, x: f64) -> f64 {
        let t = self.triangle(x);
        let s2 = 1.0 - t.c * t.c;
        let s = s2.sqrt();
        let (cy, cyy) = self.c_derivatives(&t);
        2.0 * self.l3 * t.y / (t.d2 * t.d2) - cyy / s - t.c * cy * cy / (s2 * s)
    }

    /// The small-motion ratio `T = 1/L3` (rad/m) of eq. 6, equal to `dφ/dx(0)`.
    pub fn linear_ratio(&self) -> f64 {
        1.0 / self.l3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UM: f64 = 1e-6;

    #[test]
    fn rest_angle_is_zero_and_slope_is_one_over_l3() {
        for fb in [Fourbar::nominal(), Fourbar::paper_optimum()] {
            assert!(fb.phi(0.0).abs() < 1e-12, "φ(0) = {}", fb.phi(0.0));
            let rel = (fb.dphi_dx(0.0) - fb.linear_ratio()) / fb.linear_ratio();
            assert!(rel.abs() < 1e-10, "dφ/dx(0) = {} vs 1/L3 = {}", fb.dphi_dx(0.0), fb.linear_ratio());
        }
        assert!((Fourbar::nominal().linear_ratio() - 3333.333).abs() < 1e-2);
    }

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1e-9;
        for fb in [Fourbar::nominal(), Fourbar::paper_optimum()] {
            let mut x = -250.0 * UM;
            while x <= 250.0 * UM {
                let fd1 = (fb.phi(x + h) - fb.phi(x - h)) / (2.0 * h);
                let fd2 = (fb.dphi_dx(x + h) - fb.dphi_dx(x - h)) / (2.0 * h);
                let d1 = fb.dphi_dx(x);
                let d2 = fb.d2phi_dx2(x);
                assert!((fd1 - d1).abs() <= 1e-6 * d1.abs().max(1.0), "x={x}: {fd1} vs {d1}");
                assert!((fd2 - d2).abs() <= 1e-5 * d2.abs().max(1e4), "x={x}: {fd2} vs {d2}");
                x += 10.0 * UM;
            }
        }
    }

    #[test]
    fn atan2_keeps_phi_continuous_where_ly_minus_x_changes_sign() {
        let fb = Fourbar::nominal();
        let ly = fb.l_y();
        assert!((ly - 170.0 * UM).abs() < 1e-12);
        let below = fb.phi(ly - 1e-9);
        let above = fb.phi(ly + 1e-9);
        assert!((above - below).abs() < 1e-5, "jump {below} -> {above}");
        // monotone over the whole stroke
        let mut prev = fb.phi(-250.0 * UM);
        for i in 1..=500 {
            let p = fb.phi(-250.0 * UM + i as f64 * UM);
            assert!(p > prev);
            prev = p;
        }
    }

    #[test]
    fn nominal_stroke_reaches_about_sixty_degrees() {
        // Fig. 11: the nonlinear curve approaches ±60° at ±250 µm and beats the lever near x = 0.
        let fb = Fourbar::nominal();
        let lo = fb.phi(-250.0 * UM).to_degrees();
        let hi = fb.phi(250.0 * UM).to_degrees();
        assert!((-70.0..-40.0).contains(&lo) && (40.0..70.0).contains(&hi), "{lo} {hi}");
        // within ±20° the lever is accurate to a few degrees
        let x20 = 20f64.to_radians() / fb.linear_ratio();
        assert!((fb.phi(x20) - 20f64.to_radians()).abs() < 3f64.to_radians());
    }

    #[test]
    fn non_assembling_positions_are_reported() {
        let fb = Fourbar::nominal();
        assert!(fb.assembles(0.0));
        assert!(!fb.assembles(-5e-3));
        assert!(fb.phi(-5e-3).is_nan());
        assert!(matches!(fb.try_phi(-5e-3), Err(Error::DoesNotAssemble { .. })));
        assert!(Fourbar::new(1.0, -1.0, 1.0, 1.0).is_err());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        #[test]
        fn derivatives_hold_for_random_geometries(
            l1 in 150e-6..800e-6f64, l2 in 150e-6..800e-6f64, l3 in 150e-6..800e-6f64, l4 in 150e-6..800e-6f64,
            frac in -0.8..0.8f64,
        ) {
            let fb = Fourbar { l1, l2, l3, l4 };
            proptest::prop_assert!(fb.phi(0.0).abs() < 1e-12);
            proptest::prop_assert!((fb.dphi_dx(0.0) * l3 - 1.0).abs() < 1e-9);
            let x = frac * l3;
            let h = 1e-9;
            // only where the triangle is comfortably non-degenerate
            if fb.assembles(x - 2e-8) && fb.assembles(x + 2e-8) {
                let y = fb.l_y() - x;
                let c = (y * y + fb.c1()) / (fb.c2() * l3.hypot(y));
                if c.abs() < 0.99 {
                    let fd1 = (fb.phi(x + h) - fb.phi(x - h)) / (2.0 * h);
                    let fd2 = (fb.dphi_dx(x + h) - fb.dphi_dx(x - h)) / (2.0 * h);
                    let (d1, d2) = (fb.dphi_dx(x), fb.d2phi_dx2(x));
                    proptest::prop_assert!((fd1 - d1).abs() <= 1e-5 * d1.abs().max(1.0 / l3));
                    proptest::prop_assert!((fd2 - d2).abs() <= 1e-4 * d2.abs().max(1.0 / (l3 * l3)));
                }
            }
        }
    }
}
