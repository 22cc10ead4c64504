//! Nonlinear against linearised drag over one flapping period (paper Fig. 13, eq. 10–11).
//!
//! Kinematics ("typical", §III-C-2): a sinusoidal stroke `φ(t) = Φ sin(2πft)` of amplitude
//! `Φ = 60°` (120° peak to peak) at `f = 100 Hz`, and an angle of attack that is `α_mid = 45°` at
//! mid-stroke (`φ = 0`, fastest) and `α_rev = 90°` at the reversals, varying as
//!
//! ```text
//! α(t) = α_rev − (α_rev − α_mid) |cos(2πft)|
//! ```
//!
//! (a smooth profile with the stated end values; the paper does not give the shape). The drag
//! magnitudes (Fig. 13 plots them positive) are
//!
//! ```text
//! nonlinear (eq. 10):   |F_D| = ½ ρ β C_D(α(t)) φ̇²
//! linearised (eq. 11):  |F_D| = b |φ̇|,   b = ρ β C_D(α₀) φ̇₀
//! ```
//!
//! linearised at the point of maximum drag, mid-stroke: `α₀ = α_mid` and `φ̇₀ = Φ 2πf` (the
//! stroke's peak velocity) unless another `φ̇₀` is given. Since `b φ̇ = 2 F_D(φ̇₀)` at `φ̇ = φ̇₀` and
//! the quadratic grows more slowly below `φ̇₀`, the linear drag lies above the nonlinear one
//! throughout: their ratio `C_D(α)|φ̇| / (2 C_D(α₀) φ̇₀)` stays below 1, because `C_D(α)` nears
//! `2 C_D(45°) = 3.41` only close to the reversals, where `|φ̇| ≪ φ̇₀`.

use crate::aero;
use crate::error::{Error, Result};
use crate::params::PhysicalParams;
use std::f64::consts::PI;

/// One sample of Fig. 13.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DragSample {
    /// Time (s).
    pub t: f64,
    /// Stroke angle (rad).
    pub phi: f64,
    /// Flapping velocity (rad/s).
    pub phidot: f64,
    /// Angle of attack (rad).
    pub alpha: f64,
    /// Nonlinear drag magnitude (N), eq. 10.
    pub nonlinear: f64,
    /// Linearised drag magnitude (N), eq. 11.
    pub linearised: f64,
}

/// Kinematics of the drag comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrokeKinematics {
    /// Stroke amplitude `Φ` (rad), half the peak-to-peak stroke.
    pub amplitude_rad: f64,
    /// Flapping frequency (Hz).
    pub freq_hz: f64,
    /// Angle of attack at mid-stroke (rad).
    pub alpha_mid_rad: f64,
    /// Angle of attack at the reversals (rad).
    pub alpha_reversal_rad: f64,
}

impl Default for StrokeKinematics {
    /// 120° stroke (Φ = 60°) at 100 Hz, α = 45° at mid-stroke and 90° at reversal.
    fn default() -> Self {
        Self {
            amplitude_rad: 60f64.to_radians(),
            freq_hz: 100.0,
            alpha_mid_rad: 45f64.to_radians(),
            alpha_reversal_rad: 90f64.to_radians(),
        }
    }
}

/// `n` samples over one period of the nonlinear and linearised drag; `phidot0` (rad/s) is the
/// linearisation velocity, `None` for the stroke's peak velocity `Φ 2πf`.
pub fn drag_over_period(
    params: &PhysicalParams,
    kin: StrokeKinematics,
    phidot0: Option<f64>,
    n: usize,
) -> Result<Vec<DragSample>> {
    if n < 2 {
        return Err(Error::InvalidArgument(format!("need at least 2 samples per period, got {n}")));
    }
    if !(kin.freq_hz > 0.0 && kin.amplitude_rad > 0.0) {
        return Err(Error::InvalidArgument(format!(
            "need positive stroke amplitude and frequency, got {kin:?}"
        )));
    }
    let w = 2.0 * PI * kin.freq_hz;
    let w0 = phidot0.unwrap_or(kin.amplitude_rad * w);
    let b = aero::linearised_damping(params.air_density, params.wing_coefficient, kin.alpha_mid_rad, w0);
    let period = 1.0 / kin.freq_hz;
    Ok((0..n)
        .map(|i| {
            let t = period * i as f64 / n as f64;
            let phi = kin.amplitude_rad * (w * t).sin();
            let phidot = kin.amplitude_rad * w * (w * t).cos();
            let alpha =
                kin.alpha_reversal_rad - (kin.alpha_reversal_rad - kin.alpha_mid_rad) * (w * t).cos().abs();
            DragSample {
                t,
                phi,
                phidot,
                alpha,
                nonlinear: params.drag_force(alpha, phidot).abs(),
                linearised: b * phidot.abs(),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linearised_drag_is_twice_the_nonlinear_at_mid_stroke_and_above_it_almost_everywhere() {
        let p = PhysicalParams::hmf_2011();
        let s = drag_over_period(&p, StrokeKinematics::default(), None, 400).unwrap();
        let mid = s[0];
        assert!((mid.alpha - 45f64.to_radians()).abs() < 1e-12);
        assert!((mid.phidot - 60f64.to_radians() * 2.0 * PI * 100.0).abs() < 1e-9);
        assert!((mid.linearised / mid.nonlinear - 2.0).abs() < 1e-12);
        let rev = s[100]; // t = T/4
        assert!((rev.alpha - 90f64.to_radians()).abs() < 1e-9 && rev.phidot.abs() < 1e-9);
        // C_D(α)|cos| < 2 C_D(45°) along the profile, so the linear drag is never below the quadratic one
        assert!(s.iter().all(|q| q.linearised >= q.nonlinear));
        // the period's energy dissipated: linear exceeds nonlinear
        let e_lin: f64 = s.iter().map(|q| q.linearised * q.phidot.abs()).sum();
        let e_nl: f64 = s.iter().map(|q| q.nonlinear * q.phidot.abs()).sum();
        assert!(e_lin > e_nl);
    }
}
