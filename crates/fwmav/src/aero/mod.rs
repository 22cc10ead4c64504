//! Quasi-steady aerodynamics of a flapping wing (paper §III-C-2, eq. 10–12).
//!
//! The force coefficients are the fits of Dickinson, Lehmann & Sane (1999, the paper's ref. \[7\])
//! to a robotic fly wing, with the angle of attack `α` **in degrees inside the formulas**:
//!
//! ```text
//! C_D(α) = 1.92 − 1.55 cos(2.04 α − 9.82°)
//! C_L(α) = 0.225 + 1.58 sin(2.13 α − 7.20°)
//! ```
//!
//! The drag on the wing (eq. 10) is `F_D = ½ ρ β C_D(α) φ̇²`, where `ρ` is the air density and
//! `β = ∫ c(r) r² dr` (m⁴) a coefficient of the wing's planform, so that `F_D` is a force (N)
//! when `φ̇` is in rad/s. It acts at the centre of pressure, `r_cp` from the wing root.
//!
//! **Sign convention.** [`drag_force`] returns the signed magnitude `½ρβC_D φ̇|φ̇|`, which has the
//! sign of `φ̇`; the force the air exerts on the wing *opposes* the motion, so an equation of
//! motion uses `−drag_force(..)`. [`lift_force`] is `½ρβC_L φ̇²`, independent of the stroke's
//! direction (the wing pitches over at reversal so that lift stays upward). The paper's Fig. 13
//! plots the (positive) magnitude `|F_D|`.
//!
//! **Linearisation (eq. 11–12).** About an operating point `(φ̇₀, α₀)`,
//! `∂F_D/∂φ̇ = ρβC_D(α₀)φ̇₀`, so the linear damper is `F_D ≈ b φ̇` with `b = ρβC_D(α₀)φ̇₀` (N·s/rad).
//! Note that the linear damper `b φ̇` is the *tangent* at `φ̇₀`, which equals twice the secant
//! `F_D(φ̇₀)/φ̇₀`; at `|φ̇| ≤ φ̇₀` it overestimates the quadratic drag, as the paper says.

/// Drag coefficient `C_D(α) = 1.92 − 1.55 cos(2.04 α − 9.82°)`, α given in radians.
pub fn drag_coefficient(alpha_rad: f64) -> f64 {
    let a = alpha_rad.to_degrees();
    1.92 - 1.55 * (2.04 * a - 9.82).to_radians().cos()
}

/// Lift coefficient `C_L(α) = 0.225 + 1.58 sin(2.13 α − 7.20°)`, α given in radians.
pub fn lift_coefficient(alpha_rad: f64) -> f64 {
    let a = alpha_rad.to_degrees();
    0.225 + 1.58 * (2.13 * a - 7.20).to_radians().sin()
}

/// Signed quasi-steady drag `½ ρ β C_D(α) φ̇ |φ̇|` (N), with the sign of `φ̇`: the force on the wing
/// is the negative of this (it opposes the motion).
///
/// `rho` air density (kg/m³), `beta` wing coefficient (m⁴), `alpha_rad` angle of attack (rad),
/// `phidot` flapping velocity (rad/s).
pub fn drag_force(rho: f64, beta: f64, alpha_rad: f64, phidot: f64) -> f64 {
    0.5 * rho * beta * drag_coefficient(alpha_rad) * phidot * phidot.abs()
}

/// Quasi-steady lift `½ ρ β C_L(α) φ̇²` (N), the same on up- and downstroke.
pub fn lift_force(rho: f64, beta: f64, alpha_rad: f64, phidot: f64) -> f64 {
    0.5 * rho * beta * lift_coefficient(alpha_rad) * phidot * phidot
}

/// Linearised drag coefficient `b = ρ β C_D(α₀) φ̇₀` (N·s/rad), eq. 12.
pub fn linearised_damping(rho: f64, beta: f64, alpha0_rad: f64, phidot0: f64) -> f64 {
    rho * beta * drag_coefficient(alpha0_rad) * phidot0
}

/// The wing coefficient `β = b / (ρ C_D(α₀) φ̇₀)` (m⁴) that makes eq. 12 give the damping `b`.
pub fn wing_coefficient_from_damping(b: f64, rho: f64, alpha0_rad: f64, phidot0: f64) -> f64 {
    b / (rho * drag_coefficient(alpha0_rad) * phidot0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_at_known_angles() {
        // Hand evaluation of the fits: C_D(45°) = 1.92 − 1.55 cos(81.98°), C_D(90°) = 1.92 − 1.55 cos(173.78°).
        let cd45 = 1.92 - 1.55 * 81.98f64.to_radians().cos();
        assert!((drag_coefficient(45f64.to_radians()) - cd45).abs() < 1e-12);
        assert!((cd45 - 1.7037).abs() < 1e-3);
        assert!((drag_coefficient(90f64.to_radians()) - 3.4609).abs() < 1e-3);
        assert!((lift_coefficient(45f64.to_radians()) - 1.8046).abs() < 1e-3);
        // C_D is smallest near α ≈ 4.8° (where the cosine's argument is 0) and equals 0.37 there.
        assert!((drag_coefficient((9.82f64 / 2.04).to_radians()) - 0.37).abs() < 1e-12);
    }

    #[test]
    fn drag_is_odd_lift_is_even() {
        let (rho, beta, a) = (1.2, 3.6e-9, 0.7);
        for w in [0.0, 10.0, 392.0] {
            assert_eq!(drag_force(rho, beta, a, -w), -drag_force(rho, beta, a, w));
            assert_eq!(lift_force(rho, beta, a, -w), lift_force(rho, beta, a, w));
        }
    }

    #[test]
    fn linearisation_is_the_tangent() {
        let (rho, beta, a, w0) = (1.2, 3.6e-9, 45f64.to_radians(), 392.0);
        let h = 1e-3;
        let slope = (drag_force(rho, beta, a, w0 + h) - drag_force(rho, beta, a, w0 - h)) / (2.0 * h);
        let b = linearised_damping(rho, beta, a, w0);
        assert!((slope - b).abs() < 1e-9 * b.abs().max(1e-12) + 1e-15);
        let beta_back = wing_coefficient_from_damping(b, rho, a, w0);
        assert!((beta_back - beta).abs() < 1e-20);
    }
}
