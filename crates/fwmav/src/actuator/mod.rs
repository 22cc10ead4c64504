//! The piezoelectric bimorph actuator as a quasi-static force source (paper §III-A, eq. 1).
//!
//! Driven by an ideal voltage source well below its own resonance (≳ 1 kHz), the actuator's
//! force is proportional to the voltage (the paper's Fig. 9: flat magnitude, zero phase):
//!
//! ```text
//! F_a(t) = F_b · V(t) / V_max ,        for V(t) = V_max sin(2π f t):  F_a = F_b sin(2π f t)  (eq. 1)
//! ```
//!
//! where `F_b` is the blocked force produced at the voltage amplitude `V_max`. Its elasticity is a
//! linear spring `k_a` and its mass `m_a` is lumped at the tip; its damping is neglected.

use crate::error::{Error, Result};

/// A linear, quasi-static piezoelectric actuator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuator {
    /// Blocked force `F_b` (N) at the voltage `V_max`.
    pub blocked_force: f64,
    /// The voltage `V_max` (V) at which the blocked force is produced.
    pub blocked_force_voltage: f64,
    /// Stiffness `k_a` (N/m).
    pub stiffness: f64,
    /// Effective tip mass `m_a` (kg).
    pub mass: f64,
}

impl Actuator {
    /// Builds an actuator, checking that every quantity is positive and finite.
    pub fn new(blocked_force: f64, blocked_force_voltage: f64, stiffness: f64, mass: f64) -> Result<Self> {
        for (name, v) in [
            ("blocked_force", blocked_force),
            ("blocked_force_voltage", blocked_force_voltage),
            ("stiffness", stiffness),
            ("mass", mass),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidArgument(format!(
                    "actuator {name} must be positive and finite, got {v}"
                )));
            }
        }
        Ok(Self { blocked_force, blocked_force_voltage, stiffness, mass })
    }

    /// Force per volt `F_b / V_max` (N/V).
    pub fn force_per_volt(&self) -> f64 {
        self.blocked_force / self.blocked_force_voltage
    }

    /// Force (N) at the voltage `volts` (V): `F = F_b V / V_max`.
    pub fn force(&self, volts: f64) -> f64 {
        self.force_per_volt() * volts
    }

    /// Eq. 1: the force of a sinusoidal drive of amplitude `V_max` at `freq_hz`, at time `t` (s).
    pub fn sinusoidal_force(&self, freq_hz: f64, t: f64) -> f64 {
        self.blocked_force * (2.0 * std::f64::consts::PI * freq_hz * t).sin()
    }

    /// Free (unloaded) tip displacement at DC for the voltage `volts`: `F / k_a` (m).
    pub fn free_displacement(&self, volts: f64) -> f64 {
        self.force(volts) / self.stiffness
    }

    /// The unloaded actuator's natural frequency `√(k_a/m_a)` (rad/s).
    pub fn natural_frequency(&self) -> f64 {
        (self.stiffness / self.mass).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_proportional_to_voltage() {
        let a = Actuator::new(0.06, 200.0, 300.0, 20e-6).unwrap();
        assert_eq!(a.force(200.0), 0.06);
        assert_eq!(a.force(-100.0), -0.03);
        assert!((a.sinusoidal_force(100.0, 0.0025) - 0.06).abs() < 1e-15);
        assert!((a.free_displacement(200.0) - 2e-4).abs() < 1e-15);
        // √(300/20e-6)/2π ≈ 616 Hz
        assert!((a.natural_frequency() / (2.0 * std::f64::consts::PI) - 616.4).abs() < 0.1);
        assert!(Actuator::new(-1.0, 1.0, 1.0, 1.0).is_err());
    }
}
