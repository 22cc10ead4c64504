//! Resonance and characteristic wing velocity against the transmission length `L3`
//! (paper §V, eq. 18–21, Figs 17 and 18).
//!
//! ## What changes and what is held fixed
//!
//! The sweep sets `T = 1/L3` (eq. 6) and keeps every other physical parameter fixed: the actuator
//! (`m_a`, `k_a`, `F_b`), the wing (`J_φ`, `r_cp`, and the linearised damping `b` of Table I, i.e.
//! the same operating point `α₀ = 45°`, `φ̇₀ = 392 rad/s`), and the flexure stiffness `k_t`. The
//! equivalent parameters then scale as
//!
//! ```text
//! m_eq = m_a + T² J_φ,    k_eq = k_a + T² k_t,    b_eq = T² r_cp b   (all three grow with T²)
//! ```
//!
//! and eq. 20, with the square root's ratio corrected, is
//!
//! ```text
//! ω_d(T) = √((k_a + T² k_t)/(m_a + T² J_φ)) · √(1 − (T² r_cp b)² / (4 (m_a + T² J_φ)(k_a + T² k_t))).
//! ```
//!
//! As `L3 → ∞` (`T → 0`) the wing decouples and `ω_d → √(k_a/m_a)`, the unloaded actuator's
//! resonance ([`unloaded_actuator_resonance_hz`]); as `L3 → 0`, `ω_n → √(k_t/J_φ)` and
//! `ζ → r_cp b / (2√(k_t J_φ))`.
//!
//! ## Characteristic velocity (eq. 21)
//!
//! The actuator is a force source, so the DC stroke is `|φ| = T F_b / k_eq` and the
//! characteristic wing velocity is `φ̇_char = |φ| ω_d`. It vanishes at both ends — small `T` gives
//! no stroke, large `T` gives a slow, heavy wing — so it has an interior maximum, found here with
//! Brent's method ([`optimal_l3`]). Without damping (`b = 0`) the maximum of
//! `T/√((k_a + T²k_t)(m_a + T²J_φ))` is at `T⁴ = k_a m_a/(k_t J_φ)` (tested).
//!
//! For Table I (with `F_b = 90 mN` assumed) the optimum is `L3 = 534 µm` (`T = 1874 rad/m`,
//! `f_d = 207.5 Hz`, `ζ = 0.22`, DC stroke 0.53 rad), against `L3 = 350 µm` for Table I's `T`
//! and 300 µm for the stated fourbar; the undamped closed form gives 451 µm. The position of
//! the optimum does not depend on `F_b` (the velocity is proportional to it).

use crate::error::{Error, Result};
use crate::params::PhysicalParams;
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentOpt;
use std::f64::consts::PI;

/// One point of the sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct L3Point {
    /// Crank lever arm `L3` (m).
    pub l3_m: f64,
    /// `T = 1/L3` (rad/m).
    pub t_rad_per_m: f64,
    /// Damped natural frequency `ω_d/2π` (Hz); NaN if overdamped.
    pub f_d_hz: f64,
    /// Undamped natural frequency `ω_n/2π` (Hz).
    pub f_n_hz: f64,
    /// Damping ratio `ζ`.
    pub zeta: f64,
    /// DC stroke amplitude `|φ| = T F_b / k_eq` (rad).
    pub dc_stroke_rad: f64,
    /// Characteristic wing velocity `|φ| ω_d` (rad/s); NaN if overdamped.
    pub characteristic_velocity: f64,
}

/// The sweep's quantities at one `L3` (m).
pub fn l3_point(params: &PhysicalParams, l3: f64) -> L3Point {
    let p = params;
    let t = 1.0 / l3;
    let m = p.actuator_mass + t * t * p.wing_inertia;
    let k = p.actuator_stiffness + t * t * p.flexure_stiffness;
    let b = t * t * p.r_cp * p.aerodynamic_damping;
    let wn = (k / m).sqrt();
    let zeta = b / (2.0 * (k * m).sqrt());
    let wd = if zeta < 1.0 { wn * (1.0 - zeta * zeta).sqrt() } else { f64::NAN };
    let stroke = t * p.blocked_force / k;
    L3Point {
        l3_m: l3,
        t_rad_per_m: t,
        f_d_hz: wd / (2.0 * PI),
        f_n_hz: wn / (2.0 * PI),
        zeta,
        dc_stroke_rad: stroke,
        characteristic_velocity: stroke * wd,
    }
}

/// `n` points with `L3` evenly spaced over `l3_range = (from, to)` (m), both ends included.
pub fn l3_sweep(params: &PhysicalParams, l3_range: (f64, f64), n: usize) -> Result<Vec<L3Point>> {
    let (a, b) = l3_range;
    if !(a.is_finite() && b.is_finite() && a > 0.0 && b > a) {
        return Err(Error::InvalidArgument(format!("L3 range must be 0 < from < to, got {a:e} .. {b:e} m")));
    }
    if n < 2 {
        return Err(Error::InvalidArgument(format!("the sweep needs at least 2 points, got {n}")));
    }
    Ok((0..n).map(|i| l3_point(params, a + (b - a) * i as f64 / (n - 1) as f64)).collect())
}

/// `√(k_a/m_a)/2π` (Hz): the limit of the resonance as `L3 → ∞`.
pub fn unloaded_actuator_resonance_hz(params: &PhysicalParams) -> f64 {
    (params.actuator_stiffness / params.actuator_mass).sqrt() / (2.0 * PI)
}

struct NegativeVelocity<'a> {
    params: &'a PhysicalParams,
}

impl CostFunction for NegativeVelocity<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, l3: &f64) -> std::result::Result<f64, argmin::core::Error> {
        let v = l3_point(self.params, *l3).characteristic_velocity;
        // overdamped: no oscillation, treat as zero velocity
        Ok(if v.is_finite() { -v } else { 0.0 })
    }
}

/// The `L3` (within `l3_range`, m) that maximises the characteristic velocity, by Brent's method.
/// The range must bracket a single maximum (the function is unimodal for physical parameters).
pub fn optimal_l3(params: &PhysicalParams, l3_range: (f64, f64)) -> Result<L3Point> {
    let (a, b) = l3_range;
    if !(a.is_finite() && b.is_finite() && a > 0.0 && b > a) {
        return Err(Error::InvalidArgument(format!("L3 range must be 0 < from < to, got {a:e} .. {b:e} m")));
    }
    // Brent in micrometres keeps its absolute tolerance meaningful.
    struct Scaled<'a>(NegativeVelocity<'a>);
    impl CostFunction for Scaled<'_> {
        type Param = f64;
        type Output = f64;
        fn cost(&self, l3_um: &f64) -> std::result::Result<f64, argmin::core::Error> {
            self.0.cost(&(l3_um * 1e-6))
        }
    }
    let solver = BrentOpt::new(a * 1e6, b * 1e6).set_tolerance(1e-10, 1e-6);
    let res = Executor::new(Scaled(NegativeVelocity { params }), solver)
        .configure(|s| s.max_iters(200))
        .run()
        .map_err(|e| Error::Optimizer(e.to_string()))?;
    let l3_um =
        *res.state().get_best_param().ok_or_else(|| Error::Optimizer("Brent found no point".into()))?;
    Ok(l3_point(params, l3_um * 1e-6))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_reproduces_p_t_at_table_one_ratio() {
        // At L3 = 1/2857 m the sweep must equal P_T.
        let p = PhysicalParams::hmf_2011();
        let pt = crate::theory::TheoreticalModel::from_params(&p).unwrap();
        let q = l3_point(&p, 1.0 / p.transmission_ratio);
        assert!(
            (q.f_d_hz - pt.f_d_hz).abs() < 1e-6 * pt.f_d_hz
                && (q.f_n_hz - pt.f_n_hz).abs() < 1e-9 * pt.f_n_hz
        );
        assert!((q.dc_stroke_rad - p.transmission_ratio * p.blocked_force / pt.k_eq).abs() < 1e-12);
    }

    #[test]
    fn resonance_rises_with_l3_towards_the_unloaded_actuator() {
        let p = PhysicalParams::hmf_2011();
        let s = l3_sweep(&p, (100e-6, 1000e-6), 91).unwrap();
        assert!(s.windows(2).all(|w| w[1].f_d_hz > w[0].f_d_hz), "Fig. 17: f_d increases with L3");
        let far = l3_point(&p, 1.0);
        let limit = unloaded_actuator_resonance_hz(&p);
        assert!((far.f_d_hz - limit).abs() / limit < 1e-4, "{} vs {}", far.f_d_hz, limit);
        assert!((limit - 616.4).abs() < 0.1);
        // L3 → 0: ω_n → √(k_t/J_φ)
        let near = l3_point(&p, 1e-9);
        assert!((near.f_n_hz - (p.flexure_stiffness / p.wing_inertia).sqrt() / (2.0 * PI)).abs() < 1e-3);
    }

    #[test]
    fn undamped_optimum_matches_the_closed_form() {
        let mut p = PhysicalParams::hmf_2011();
        p.aerodynamic_damping = 1e-30;
        let opt = optimal_l3(&p, (100e-6, 2000e-6)).unwrap();
        let t4 = p.actuator_stiffness * p.actuator_mass / (p.flexure_stiffness * p.wing_inertia);
        let l3 = 1.0 / t4.powf(0.25);
        assert!((opt.l3_m - l3).abs() / l3 < 1e-5, "{} vs {}", opt.l3_m, l3);
    }

    #[test]
    fn damped_optimum_is_an_interior_maximum() {
        let p = PhysicalParams::hmf_2011();
        let opt = optimal_l3(&p, (100e-6, 2000e-6)).unwrap();
        assert!(opt.l3_m > 150e-6 && opt.l3_m < 1500e-6);
        for d in [-20e-6, 20e-6] {
            assert!(l3_point(&p, opt.l3_m + d).characteristic_velocity < opt.characteristic_velocity);
        }
        let s = l3_sweep(&p, (100e-6, 2000e-6), 400).unwrap();
        let best = s.iter().map(|q| q.characteristic_velocity).fold(f64::MIN, f64::max);
        assert!(opt.characteristic_velocity >= best - 1e-9);
        assert!(l3_sweep(&p, (1e-3, 1e-4), 10).is_err() && l3_sweep(&p, (1e-4, 1e-3), 1).is_err());
    }
}
