//! `P_T` as the front ends hand it out: a model file's model with its provenance, and the JSON
//! summary of `hankel theory --json` and the Python package's `theory()`, written once here so
//! that both say the same of the same parameters.

use super::{OperatingPoint, TheoreticalModel, derived_values, errata_for};
use crate::error::Result;
use crate::params::PhysicalParams;
use lti::Model;
use serde_json::{Value, json};

/// NaN and infinities (an overdamped `f_d`, an unset `T`) as JSON `null`, which has no NaN.
fn finite_or_null(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

impl TheoreticalModel {
    /// `X/V` (see [`Self::state_space_voltage`]) as a model named for a model file: input
    /// `voltage`, output `tip_displacement`, label `P_T`, and the provenance keys of
    /// [`Self::provenance`] (the front end adds the command that ran).
    pub fn voltage_model(&self, op: OperatingPoint, source: &str) -> Result<Model> {
        let mut model = Model::new(self.state_space_voltage()?);
        model.inputs = vec!["voltage".into()];
        model.outputs = vec!["tip_displacement".into()];
        model.label = Some("P_T".into());
        model.provenance = self.provenance(op, source);
        Ok(model)
    }

    /// How this `P_T` was made, for a model file's provenance: the parameter set (`source`), the
    /// operating point `op` it was linearised at, `T` and the equivalent parameters.
    pub fn provenance(&self, op: OperatingPoint, source: &str) -> Value {
        json!({
            "operation": "theory",
            "parameters": source,
            "alpha_deg": op.alpha_rad.to_degrees(),
            "phidot_rad_per_s": op.phidot_rad_s,
            "transmission_ratio_rad_per_m": self.transmission_ratio,
            "m_eq_kg": self.m_eq,
            "b_eq_n_s_per_m": self.b_eq,
            "k_eq_n_per_m": self.k_eq,
            "units": "input V, output m",
        })
    }

    /// Everything `hankel theory` reports, as one JSON object: the operating point `op`, `T`, the
    /// linearised damping, the equivalent parameters, `ω_n`, `ζ`, the frequencies, the poles,
    /// Table I's derived values beside the recomputed ones (of `params`) and the errata.
    pub fn summary_json(&self, params: &PhysicalParams, op: OperatingPoint, source: &str) -> Value {
        json!({
            "parameters": source,
            "alpha_deg": op.alpha_rad.to_degrees(),
            "phidot_rad_per_s": op.phidot_rad_s,
            "transmission_ratio_rad_per_m": finite_or_null(self.transmission_ratio),
            "damping_b_n_s_per_rad": finite_or_null(self.damping_b),
            "m_eq_kg": self.m_eq,
            "b_eq_n_s_per_m": self.b_eq,
            "k_eq_n_per_m": self.k_eq,
            "omega_n_rad_per_s": self.omega_n,
            "zeta": self.zeta,
            "f_n_hz": self.f_n_hz,
            "f_d_hz": finite_or_null(self.f_d_hz),
            "f_peak_hz": self.f_peak_hz,
            "dc_compliance_m_per_n": self.dc_compliance,
            "force_per_volt_n_per_v": self.force_per_volt,
            "poles": self.poles().iter().map(|(re, im)| json!({"re": re, "im": im})).collect::<Vec<_>>(),
            "table_i": derived_values(params).iter().map(|d| json!({
                "name": d.name, "symbol": d.symbol, "unit": d.unit,
                "table_value": d.table_value, "recomputed": d.recomputed,
                "relative_difference": d.relative_difference,
            })).collect::<Vec<_>>(),
            "errata": errata_for(params).iter().map(|e| json!({
                "location": e.location, "printed": e.printed, "recomputed": e.recomputed, "note": e.note,
            })).collect::<Vec<_>>(),
        })
    }
}
