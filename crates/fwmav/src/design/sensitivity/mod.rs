//! Sensitivity of `P_T`'s resonance to each physical parameter (±10 %).
//!
//! For each parameter `p` entering `P_T` (eq. 12–17) the model is rebuilt with `0.9 p` and
//! `1.1 p`, all else fixed, and the magnitude-peak frequency `f_p = ω_n√(1 − 2ζ²)/2π` and the
//! damped natural frequency `f_d = ω_n√(1 − ζ²)/2π` are reported. The *elasticity*
//! `∂ln f_p / ∂ln p ≈ (ln f_p(1.1p) − ln f_p(0.9p)) / (ln 1.1 − ln 0.9)` summarises each row: for the
//! undamped frequency `ω_n = √(k_eq/m_eq)` the elasticities of `k_eq` and `m_eq` would be ±½.
//!
//! The wing damping enters `P_T` through `b = ρβC_D(α₀)φ̇₀` (eq. 12), so `b` is varied through `β`
//! (`wing_coefficient`); `ρ` and `φ̇₀` have the same effect and are not listed separately.

use crate::error::Result;
use crate::params::PhysicalParams;
use crate::theory::TheoreticalModel;

/// One parameter's effect on the resonance.
#[derive(Clone, Debug, PartialEq)]
pub struct SensitivityRow {
    /// Parameter key (as in the preset).
    pub parameter: String,
    /// The paper's symbol.
    pub symbol: String,
    /// Nominal peak frequency (Hz).
    pub nominal_f_peak_hz: f64,
    /// Peak frequency with the parameter at 90 % (Hz); NaN if no peak.
    pub minus_10_percent_f_peak_hz: f64,
    /// Peak frequency with the parameter at 110 % (Hz); NaN if no peak.
    pub plus_10_percent_f_peak_hz: f64,
    /// Damped natural frequency at 90 % (Hz).
    pub minus_10_percent_f_d_hz: f64,
    /// Damped natural frequency at 110 % (Hz).
    pub plus_10_percent_f_d_hz: f64,
    /// `∂ln f_p/∂ln p` by the central difference over ±10 %.
    pub elasticity: f64,
}

/// The parameters varied, with their symbols.
pub const VARIED: &[(&str, &str)] = &[
    ("actuator_mass", "m_a"),
    ("actuator_stiffness", "k_a"),
    ("wing_inertia", "J_phi"),
    ("transmission_ratio", "T"),
    ("flexure_stiffness", "k_t"),
    ("r_cp", "r_cp"),
    ("wing_coefficient", "b (via beta)"),
    ("operating_alpha", "alpha_0"),
];

/// The ±10 % table at the parameter set's operating point.
pub fn sensitivity(params: &PhysicalParams) -> Result<Vec<SensitivityRow>> {
    let nominal = TheoreticalModel::from_params(params)?;
    let peak = |m: &TheoreticalModel| m.f_peak_hz.unwrap_or(f64::NAN);
    VARIED
        .iter()
        .map(|&(key, symbol)| {
            let at = |factor: f64| -> Result<TheoreticalModel> {
                let mut q = params.clone();
                let v = q.get(key).unwrap_or(f64::NAN);
                q.set(key, v * factor)?;
                TheoreticalModel::from_params(&q)
            };
            let (lo, hi) = (at(0.9)?, at(1.1)?);
            Ok(SensitivityRow {
                parameter: key.to_string(),
                symbol: symbol.to_string(),
                nominal_f_peak_hz: peak(&nominal),
                minus_10_percent_f_peak_hz: peak(&lo),
                plus_10_percent_f_peak_hz: peak(&hi),
                minus_10_percent_f_d_hz: lo.f_d_hz,
                plus_10_percent_f_d_hz: hi.f_d_hz,
                elasticity: (peak(&hi).ln() - peak(&lo).ln()) / (1.1f64.ln() - 0.9f64.ln()),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signs_and_sizes_of_the_sensitivities() {
        let rows = sensitivity(&PhysicalParams::hmf_2011()).unwrap();
        let e = |k: &str| rows.iter().find(|r| r.parameter == k).unwrap().elasticity;
        // stiffer → faster, heavier or more damped → slower
        assert!(e("actuator_stiffness") > 0.0 && e("flexure_stiffness") > 0.0);
        assert!(e("actuator_mass") < 0.0 && e("wing_inertia") < 0.0 && e("wing_coefficient") < 0.0);
        assert!(e("r_cp") < 0.0);
        // r_cp and β enter only through b_eq = T² r_cp ρβC_D φ̇₀: identical rows
        assert!((e("r_cp") - e("wing_coefficient")).abs() < 1e-12);
        // The wing dominates the mass (370 of 390 mg), the actuator the stiffness (300 of 345 N/m)
        assert!(e("wing_inertia").abs() > 5.0 * e("actuator_mass").abs());
        assert!(e("actuator_stiffness") > 3.0 * e("flexure_stiffness"));
        // undamped part bounded by ±½
        assert!(e("actuator_stiffness") < 0.5 + 0.1 && e("wing_inertia") > -0.5 - 0.2);
        // the transmission ratio lowers the resonance (Fig. 17)
        assert!(e("transmission_ratio") < 0.0);
        for r in &rows {
            assert!((r.nominal_f_peak_hz - 132.7).abs() < 0.1);
        }
    }
}
