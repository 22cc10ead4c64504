//! Design studies with the linear model `P_T` (paper §III-B, §III-C, §V):
//!
//! * [`l3_sweep()`]: resonance (Fig. 17) and characteristic wing velocity (Fig. 18) against `L3`,
//!   and the velocity-optimal `L3`;
//! * [`transmission`]: the fourbar's curve against the lever (Fig. 11) and a numerical
//!   optimisation of its linearity;
//! * [`drag`]: nonlinear against linearised drag over a period (Fig. 13);
//! * [`damping_study`]: `P_T` linearised at α = 30°, 45°, 60° (Fig. 16);
//! * [`sensitivity()`]: the resonance's sensitivity to every parameter (±10 %).

pub mod drag;
pub mod l3_sweep;
pub mod sensitivity;
pub mod transmission;

pub use drag::{DragSample, StrokeKinematics, drag_over_period};
pub use l3_sweep::{L3Point, l3_point, l3_sweep, optimal_l3, unloaded_actuator_resonance_hz};
pub use sensitivity::{SensitivityRow, sensitivity};
pub use transmission::{
    TransmissionOptimum, TransmissionProblem, linearity_cost, optimize_transmission, transmission_curve,
};

use crate::error::Result;
use crate::params::PhysicalParams;
use crate::theory::{OperatingPoint, TheoreticalModel};

/// Fig. 16: `P_T` linearised at `α₀` = 30°, 45° and 60° with `φ̇₀` = 392 rad/s (β fixed by
/// Table I's `b`), as `(α₀ in degrees, model)`. With these numbers ζ ≈ 0.18, 0.33, 0.48: all three
/// are underdamped, although the paper calls the 60° model overdamped.
pub fn damping_study(params: &PhysicalParams) -> Result<Vec<(f64, TheoreticalModel)>> {
    [30.0, 45.0, 60.0]
        .into_iter()
        .map(|deg: f64| {
            let op = OperatingPoint { alpha_rad: deg.to_radians(), phidot_rad_s: 392.0 };
            Ok((deg, TheoreticalModel::new(params, op)?))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fig_16_models() {
        let models = damping_study(&PhysicalParams::hmf_2011()).unwrap();
        assert_eq!(models.len(), 3);
        let z: Vec<f64> = models.iter().map(|(_, m)| m.zeta).collect();
        assert!(z[0] < z[1] && z[1] < z[2] && z[2] < 1.0);
        assert!((models[1].1.f_peak_hz.unwrap() - 132.7).abs() < 0.1);
    }
}
