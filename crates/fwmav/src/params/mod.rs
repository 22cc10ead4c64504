//! Physical parameters of the Harvard Microrobotic Fly's single-wing flapper (paper Table I).
//!
//! [`PhysicalParams`] holds every physical quantity the linear model (`theory`) and the nonlinear
//! plant (crate `flapper`) need, in SI units. The preset lives in `data/hmf-2011.json`, whose
//! top-level member `"physical"` maps each key to
//!
//! ```json
//! "actuator_mass": { "value": 2.0e-5, "unit": "kg", "source": "Table I: 20 mg" }
//! ```
//!
//! `value` is SI, `unit` must be exactly the SI unit listed in [`PARAMETERS`], and `source` says
//! where the number comes from: `Table I`, `paper text`, `derived: ...` or `assumed: why`. Other
//! top-level members of the file (`"nonlinearities"`, `"mount"`, `"sensors"`, ...) belong to other
//! crates and are ignored here; an unknown key *inside* `"physical"`, a missing key, a wrong unit
//! or a physically impossible value (negative mass, NaN, an angle of attack outside (0, π/2])
//! is rejected with a message naming the key.
//!
//! ## Decisions recorded in the preset
//!
//! * **Units of `b`.** Table I prints `b = 2.91 µN·s/m`. `b` multiplies `φ̇` (rad/s) to give the
//!   drag force (N), so its unit is N·s/rad, and eq. 15 `b_eq = T² r_cp b` then has units
//!   (rad/m)² · m · N·s/rad = N·s/m as required. The preset stores `b = 2.91e-6 N·s/rad`.
//! * **Wing coefficient β.** Not printed; backed out of Table I's `b` by eq. 12 at the paper's
//!   operating point `φ̇₀ = 392 rad/s`, `α₀ = 45°`: `β = b/(ρ C_D(45°) φ̇₀) = 3.631e-9 m⁴`
//!   (with `ρ = 1.2 kg/m³`, `C_D(45°) = 1.7037`). For a wing of span R and mean chord c̄,
//!   `β ≈ c̄R³/3`; 3.6e-9 m⁴ is a 15 mm × 3.2 mm wing, the right size.
//! * **Transmission ratio.** Table I's `T = 2857 rad/m` is kept (it reproduces Table I's `m_eq`
//!   and `k_eq`); the stated fourbar gives `1/L3 = 3333 rad/m`. Both are available.
//! * **Actuator drive.** The paper gives neither the blocked force nor the voltage; `F_b = 90 mN`
//!   at `V_max = 250 V` are assumed so that `P_T` flaps ±60° (the paper's 120° stroke) at 100 Hz.
//! * **Passive pitching.** `J_ψ = 1.7e-12 kg·m²` is from the text (§III-C-1). The hinge stiffness
//!   and the chordwise offset of the centre of pressure from the pitch axis are assumed: a 0.5 mm
//!   offset, and the stiffness that lets the quasi-steady normal force at the operating point
//!   rotate the wing from 90° to α = 45° (`k_ψ = 5.3e-7 N·m/rad`).

use crate::actuator::Actuator;
use crate::aero;
use crate::error::{Error, Result};
use crate::fourbar::Fourbar;
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// The preset file's text (`data/hmf-2011.json`).
pub const HMF_2011_JSON: &str = include_str!("../../../../data/hmf-2011.json");

/// The physical range a parameter must lie in.
///
/// The bounds span flapping-wing robots from insect to bird scale with a wide margin: about four
/// decades either side of Table I's value (more where a larger machine needs it). A value outside
/// is no physical flapper, and at the extremes the arithmetic itself breaks down (`φ̇₀ = 1e308`
/// makes `P_T` an integrator to rounding), so every reader refuses it: a parameter file
/// (`simulate`, `theory`, `design`) and the flags that set a parameter (`theory --phidot`,
/// `design drag --phidot`, `design l3-sweep --l3-um`, `design transmission --geometry-um`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// Within `[min, max]`, `0 < min`.
    Positive {
        /// Smallest physical value.
        min: f64,
        /// Largest physical value.
        max: f64,
    },
    /// Within `[0, max]`.
    NonNegative {
        /// Largest physical value.
        max: f64,
    },
    /// Strictly between 0 and π/2 (an angle of attack), inclusive of π/2.
    AngleOfAttack,
}

impl Range {
    /// The range in words, with the unit: `[1e-9, 0.1] kg`.
    pub fn describe(self, unit: &str) -> String {
        match self {
            Range::Positive { min, max } => format!("[{}, {}] {unit}", bound(min), bound(max)),
            Range::NonNegative { max } => format!("[0, {}] {unit}", bound(max)),
            Range::AngleOfAttack => "(0, π/2] rad".into(),
        }
    }

    /// Whether `v` lies in the range (a non-finite value never does).
    pub fn contains(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Range::Positive { min, max } => (min..=max).contains(&v),
                Range::NonNegative { max } => (0.0..=max).contains(&v),
                Range::AngleOfAttack => v > 0.0 && v <= std::f64::consts::FRAC_PI_2,
            }
    }
}

/// A bound as people write it: `0.1`, `300`, `1e-9`, `1e6`.
fn bound(x: f64) -> String {
    if (1e-3..1e4).contains(&x.abs()) { format!("{x}") } else { format!("{x:e}") }
}

/// The physical range of the parameter `key` (see [`Range`]), `None` for an unknown key.
pub fn physical_range(key: &str) -> Option<(Range, &'static str)> {
    PARAMETERS.iter().find(|p| p.key == key).map(|p| (p.range, p.unit))
}

/// One row of the parameter table: JSON key, SI unit, symbol, meaning and admissible range.
#[derive(Clone, Copy, Debug)]
pub struct ParameterSpec {
    /// Key inside `"physical"`.
    pub key: &'static str,
    /// The SI unit the file must state.
    pub unit: &'static str,
    /// The paper's symbol.
    pub symbol: &'static str,
    /// What the parameter is.
    pub description: &'static str,
    /// Admissible values.
    pub range: Range,
}

const fn spec(
    key: &'static str,
    unit: &'static str,
    symbol: &'static str,
    description: &'static str,
    range: Range,
) -> ParameterSpec {
    ParameterSpec { key, unit, symbol, description, range }
}

/// Every key of the `"physical"` member, in file order.
pub const PARAMETERS: &[ParameterSpec] = &[
    spec(
        "actuator_mass",
        "kg",
        "m_a",
        "actuator mass lumped at the tip",
        Range::Positive { min: 1e-9, max: 0.1 },
    ),
    spec(
        "actuator_stiffness",
        "N/m",
        "k_a",
        "actuator stiffness",
        Range::Positive { min: 0.01, max: 1000000.0 },
    ),
    spec(
        "blocked_force",
        "N",
        "F_b",
        "actuator blocked force at the voltage V_max",
        Range::Positive { min: 1e-5, max: 1000.0 },
    ),
    spec(
        "blocked_force_voltage",
        "V",
        "V_max",
        "voltage at which the blocked force is produced",
        Range::Positive { min: 0.01, max: 100000.0 },
    ),
    spec(
        "wing_inertia",
        "kg*m^2",
        "J_phi",
        "wing moment of inertia about the flapping axis, added mass included",
        Range::Positive { min: 1e-15, max: 0.01 },
    ),
    spec("fourbar_l1", "m", "L1", "fourbar coupler length", Range::Positive { min: 1e-6, max: 1.0 }),
    spec("fourbar_l2", "m", "L2", "fourbar offset link", Range::Positive { min: 1e-6, max: 1.0 }),
    spec(
        "fourbar_l3",
        "m",
        "L3",
        "fourbar crank lever arm (T = 1/L3)",
        Range::Positive { min: 1e-6, max: 1.0 },
    ),
    spec("fourbar_l4", "m", "L4", "fourbar offset link", Range::Positive { min: 1e-6, max: 1.0 }),
    spec(
        "transmission_ratio",
        "rad/m",
        "T",
        "linear transmission ratio used by P_T",
        Range::Positive { min: 1.0, max: 1000000.0 },
    ),
    spec(
        "flexure_stiffness",
        "N*m/rad",
        "k_t",
        "transmission flexure stiffness",
        Range::Positive { min: 1e-10, max: 0.1 },
    ),
    spec(
        "r_cp",
        "m",
        "r_cp",
        "radius from the wing root to the centre of pressure",
        Range::Positive { min: 1e-6, max: 1.0 },
    ),
    spec(
        "aerodynamic_damping",
        "N*s/rad",
        "b",
        "linearised aerodynamic damping (drag per flapping velocity)",
        Range::Positive { min: 1e-10, max: 0.1 },
    ),
    spec("air_density", "kg/m^3", "rho", "air density", Range::Positive { min: 0.0001, max: 10000.0 }),
    spec(
        "wing_coefficient",
        "m^4",
        "beta",
        "wing planform coefficient of the quasi-steady forces",
        Range::Positive { min: 1e-13, max: 1.0 },
    ),
    spec(
        "operating_alpha",
        "rad",
        "alpha_0",
        "angle of attack of the linearisation point",
        Range::AngleOfAttack,
    ),
    spec(
        "operating_phidot",
        "rad/s",
        "phidot_0",
        "flapping velocity of the linearisation point",
        Range::Positive { min: 0.01, max: 1000000.0 },
    ),
    spec(
        "pitch_inertia",
        "kg*m^2",
        "J_psi",
        "wing moment of inertia about the pitch (spanwise) axis",
        Range::Positive { min: 1e-16, max: 0.01 },
    ),
    spec(
        "hinge_stiffness",
        "N*m/rad",
        "k_psi",
        "wing hinge (pitch) torsional stiffness",
        Range::Positive { min: 1e-11, max: 1.0 },
    ),
    spec(
        "hinge_cp_offset",
        "m",
        "d_cp",
        "chordwise offset of the centre of pressure behind the pitch axis",
        Range::NonNegative { max: 1.0 },
    ),
];

/// Physical parameters in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct PhysicalParams {
    /// Actuator mass `m_a` (kg).
    pub actuator_mass: f64,
    /// Actuator stiffness `k_a` (N/m).
    pub actuator_stiffness: f64,
    /// Blocked force `F_b` (N) produced at `blocked_force_voltage`.
    pub blocked_force: f64,
    /// Voltage `V_max` (V) at which `F_b` is produced: `F = F_b V / V_max`.
    pub blocked_force_voltage: f64,
    /// Wing inertia `J_φ` about the flapping axis (kg·m²), added mass included.
    pub wing_inertia: f64,
    /// Fourbar geometry (m).
    pub fourbar: Fourbar,
    /// Table I's transmission ratio `T` (rad/m) used by `P_T`.
    pub transmission_ratio: f64,
    /// Flexure stiffness `k_t` (N·m/rad).
    pub flexure_stiffness: f64,
    /// Centre-of-pressure radius `r_cp` (m).
    pub r_cp: f64,
    /// Table I's aerodynamic damping `b` (N·s/rad).
    pub aerodynamic_damping: f64,
    /// Air density `ρ` (kg/m³).
    pub air_density: f64,
    /// Wing coefficient `β` (m⁴) of `F = ½ρβC φ̇²`.
    pub wing_coefficient: f64,
    /// Operating-point angle of attack `α₀` (rad).
    pub operating_alpha: f64,
    /// Operating-point flapping velocity `φ̇₀` (rad/s).
    pub operating_phidot: f64,
    /// Wing inertia about the pitch axis `J_ψ` (kg·m²).
    pub pitch_inertia: f64,
    /// Wing hinge stiffness `k_ψ` (N·m/rad), assumed.
    pub hinge_stiffness: f64,
    /// Chordwise offset of the centre of pressure behind the pitch axis (m), assumed.
    pub hinge_cp_offset: f64,
    /// Where each value comes from, by key (written back by [`PhysicalParams::to_json_value`]).
    pub sources: BTreeMap<String, String>,
}

impl PhysicalParams {
    /// The paper's flapper (`data/hmf-2011.json`).
    pub fn hmf_2011() -> Self {
        // The preset is part of the crate and tested; failing to parse it is a build defect.
        Self::from_json_str_named(HMF_2011_JSON, "data/hmf-2011.json")
            .expect("data/hmf-2011.json is a valid preset")
    }

    /// Parses a parameter file's text (its `"physical"` member).
    pub fn from_json_str(text: &str) -> Result<Self> {
        Self::from_json_str_named(text, "parameters")
    }

    /// Parses a parameter file's text; `name` (e.g. the path) prefixes error messages.
    pub fn from_json_str_named(text: &str, name: &str) -> Result<Self> {
        // Strict: a key given twice is refused (naming it), not silently the last one.
        let value: Value = lti::input::parse_strict(text)
            .map_err(|e| Error::ParamsFile { source_name: name.to_string(), message: e.to_string() })?;
        Self::from_value_named(&value, name)
    }

    /// Reads the `"physical"` member of an already-parsed preset (other members are ignored).
    pub fn from_preset_value(value: &Value) -> Result<Self> {
        Self::from_value_named(value, "parameters")
    }

    fn from_value_named(value: &Value, name: &str) -> Result<Self> {
        let file_err = |message: String| Error::ParamsFile { source_name: name.to_string(), message };
        let top =
            value.as_object().ok_or_else(|| file_err("expected a JSON object at the top level".into()))?;
        let physical = top
            .get("physical")
            .ok_or_else(|| file_err("missing top-level member \"physical\"".into()))?
            .as_object()
            .ok_or_else(|| file_err("\"physical\" must be an object of parameters".into()))?;
        for key in physical.keys() {
            if !PARAMETERS.iter().any(|p| p.key == key) {
                let known: Vec<&str> = PARAMETERS.iter().map(|p| p.key).collect();
                return Err(file_err(format!(
                    "unknown key \"physical.{key}\" (known keys: {})",
                    known.join(", ")
                )));
            }
        }
        let mut values = BTreeMap::new();
        let mut sources = BTreeMap::new();
        for p in PARAMETERS {
            let entry =
                physical.get(p.key).ok_or_else(|| file_err(format!("missing key \"physical.{}\"", p.key)))?;
            let (v, src) =
                read_entry(p, entry).map_err(|m| file_err(format!("\"physical.{}\": {m}", p.key)))?;
            values.insert(p.key, v);
            sources.insert(p.key.to_string(), src);
        }
        let g = |k: &str| values[k];
        let params = Self {
            actuator_mass: g("actuator_mass"),
            actuator_stiffness: g("actuator_stiffness"),
            blocked_force: g("blocked_force"),
            blocked_force_voltage: g("blocked_force_voltage"),
            wing_inertia: g("wing_inertia"),
            fourbar: Fourbar {
                l1: g("fourbar_l1"),
                l2: g("fourbar_l2"),
                l3: g("fourbar_l3"),
                l4: g("fourbar_l4"),
            },
            transmission_ratio: g("transmission_ratio"),
            flexure_stiffness: g("flexure_stiffness"),
            r_cp: g("r_cp"),
            aerodynamic_damping: g("aerodynamic_damping"),
            air_density: g("air_density"),
            wing_coefficient: g("wing_coefficient"),
            operating_alpha: g("operating_alpha"),
            operating_phidot: g("operating_phidot"),
            pitch_inertia: g("pitch_inertia"),
            hinge_stiffness: g("hinge_stiffness"),
            hinge_cp_offset: g("hinge_cp_offset"),
            sources,
        };
        params.validate().map_err(|e| match e {
            Error::InvalidParameter { key, reason } => file_err(format!("\"physical.{key}\": {reason}")),
            other => other,
        })?;
        Ok(params)
    }

    /// The value of a parameter by its JSON key.
    pub fn get(&self, key: &str) -> Option<f64> {
        Some(match key {
            "actuator_mass" => self.actuator_mass,
            "actuator_stiffness" => self.actuator_stiffness,
            "blocked_force" => self.blocked_force,
            "blocked_force_voltage" => self.blocked_force_voltage,
            "wing_inertia" => self.wing_inertia,
            "fourbar_l1" => self.fourbar.l1,
            "fourbar_l2" => self.fourbar.l2,
            "fourbar_l3" => self.fourbar.l3,
            "fourbar_l4" => self.fourbar.l4,
            "transmission_ratio" => self.transmission_ratio,
            "flexure_stiffness" => self.flexure_stiffness,
            "r_cp" => self.r_cp,
            "aerodynamic_damping" => self.aerodynamic_damping,
            "air_density" => self.air_density,
            "wing_coefficient" => self.wing_coefficient,
            "operating_alpha" => self.operating_alpha,
            "operating_phidot" => self.operating_phidot,
            "pitch_inertia" => self.pitch_inertia,
            "hinge_stiffness" => self.hinge_stiffness,
            "hinge_cp_offset" => self.hinge_cp_offset,
            _ => return None,
        })
    }

    /// Sets a parameter by its JSON key (no validation; call [`PhysicalParams::validate`]).
    pub fn set(&mut self, key: &str, value: f64) -> Result<()> {
        let slot = match key {
            "actuator_mass" => &mut self.actuator_mass,
            "actuator_stiffness" => &mut self.actuator_stiffness,
            "blocked_force" => &mut self.blocked_force,
            "blocked_force_voltage" => &mut self.blocked_force_voltage,
            "wing_inertia" => &mut self.wing_inertia,
            "fourbar_l1" => &mut self.fourbar.l1,
            "fourbar_l2" => &mut self.fourbar.l2,
            "fourbar_l3" => &mut self.fourbar.l3,
            "fourbar_l4" => &mut self.fourbar.l4,
            "transmission_ratio" => &mut self.transmission_ratio,
            "flexure_stiffness" => &mut self.flexure_stiffness,
            "r_cp" => &mut self.r_cp,
            "aerodynamic_damping" => &mut self.aerodynamic_damping,
            "air_density" => &mut self.air_density,
            "wing_coefficient" => &mut self.wing_coefficient,
            "operating_alpha" => &mut self.operating_alpha,
            "operating_phidot" => &mut self.operating_phidot,
            "pitch_inertia" => &mut self.pitch_inertia,
            "hinge_stiffness" => &mut self.hinge_stiffness,
            "hinge_cp_offset" => &mut self.hinge_cp_offset,
            _ => {
                return Err(Error::InvalidParameter {
                    key: key.to_string(),
                    reason: "no such parameter".into(),
                });
            }
        };
        *slot = value;
        Ok(())
    }

    /// Checks every value against its physical range. (Any positive L1..L4 assemble at rest: the
    /// coupler then spans exactly `L_y − (L2 − L4) = L1`.)
    pub fn validate(&self) -> Result<()> {
        for p in PARAMETERS {
            let v = self.get(p.key).unwrap_or(f64::NAN);
            if let Some(reason) = range_violation(p, v) {
                return Err(Error::InvalidParameter { key: p.key.to_string(), reason });
            }
        }
        Ok(())
    }

    /// The `{"physical": {...}}` object, each entry `{value, unit, source}`.
    pub fn to_json_value(&self) -> Value {
        let mut physical = Map::new();
        for p in PARAMETERS {
            let mut e = Map::new();
            e.insert("value".into(), Value::from(self.get(p.key).unwrap_or(f64::NAN)));
            e.insert("unit".into(), Value::from(p.unit));
            let src = self.sources.get(p.key).cloned().unwrap_or_else(|| "assumed: set in code".to_string());
            e.insert("source".into(), Value::from(src));
            physical.insert(p.key.into(), Value::Object(e));
        }
        let mut top = Map::new();
        top.insert("physical".into(), Value::Object(physical));
        Value::Object(top)
    }

    /// The actuator as a force source.
    pub fn actuator(&self) -> Actuator {
        Actuator {
            blocked_force: self.blocked_force,
            blocked_force_voltage: self.blocked_force_voltage,
            stiffness: self.actuator_stiffness,
            mass: self.actuator_mass,
        }
    }

    /// The damping `b = ρβC_D(α₀)φ̇₀` recomputed from β by eq. 12 at the stored operating point.
    pub fn damping_from_wing_coefficient(&self) -> f64 {
        aero::linearised_damping(
            self.air_density,
            self.wing_coefficient,
            self.operating_alpha,
            self.operating_phidot,
        )
    }

    /// Signed quasi-steady drag `½ρβC_D(α)φ̇|φ̇|` (N) of this wing (see [`aero::drag_force`]).
    pub fn drag_force(&self, alpha_rad: f64, phidot: f64) -> f64 {
        aero::drag_force(self.air_density, self.wing_coefficient, alpha_rad, phidot)
    }

    /// Quasi-steady lift `½ρβC_L(α)φ̇²` (N) of this wing.
    pub fn lift_force(&self, alpha_rad: f64, phidot: f64) -> f64 {
        aero::lift_force(self.air_density, self.wing_coefficient, alpha_rad, phidot)
    }
}

/// Why `v` is no value of a parameter with this range and unit, or `None` when it is one.
pub fn range_violation_of(range: Range, unit: &str, v: f64) -> Option<String> {
    if range.contains(v) {
        return None;
    }
    let within = range.describe(unit);
    Some(if !v.is_finite() {
        format!("must be a finite number in the physical range {within}, got {v}")
    } else {
        match range {
            Range::Positive { .. } if v <= 0.0 => {
                format!("must be positive (physical range {within}), got {v}")
            }
            Range::NonNegative { .. } if v < 0.0 => {
                format!("must not be negative (physical range {within}), got {v}")
            }
            Range::AngleOfAttack => format!("must be an angle of attack in (0, π/2] rad, got {v} rad"),
            _ => format!("{v} {unit} is outside the physical range {within}"),
        }
    })
}

fn range_violation(p: &ParameterSpec, v: f64) -> Option<String> {
    range_violation_of(p.range, p.unit, v)
}

fn read_entry(p: &ParameterSpec, entry: &Value) -> std::result::Result<(f64, String), String> {
    let obj = entry.as_object().ok_or("expected an object {\"value\", \"unit\", \"source\"}")?;
    for k in obj.keys() {
        if !matches!(k.as_str(), "value" | "unit" | "source") {
            return Err(format!("unknown field \"{k}\" (expected value, unit, source)"));
        }
    }
    let value = obj.get("value").ok_or("missing \"value\"")?;
    let v = value.as_f64().ok_or_else(|| format!("\"value\" must be a number, got {value}"))?;
    let unit = obj.get("unit").and_then(Value::as_str).ok_or("missing \"unit\" string")?;
    if unit != p.unit {
        return Err(format!("unit must be \"{}\" (SI), got \"{unit}\"", p.unit));
    }
    let source = obj.get("source").and_then(Value::as_str).ok_or("missing \"source\" string")?;
    let ok = ["Table I", "paper text", "derived:", "assumed:"].iter().any(|s| source.starts_with(s));
    if !ok {
        return Err(format!(
            "\"source\" must start with \"Table I\", \"paper text\", \"derived:\" or \"assumed:\", got \"{source}\""
        ));
    }
    if let Some(reason) = range_violation(p, v) {
        return Err(reason);
    }
    Ok((v, source.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aero::drag_coefficient;

    #[test]
    fn preset_holds_table_one_in_si() {
        let p = PhysicalParams::hmf_2011();
        assert_eq!(p.actuator_mass, 20e-6);
        assert_eq!(p.wing_inertia, 45.3e-12);
        assert_eq!(p.transmission_ratio, 2857.0);
        assert_eq!(p.r_cp, 10.1e-3);
        assert_eq!(p.aerodynamic_damping, 2.91e-6);
        assert_eq!(p.actuator_stiffness, 300.0);
        assert_eq!(p.flexure_stiffness, 5.4872e-6);
        assert_eq!(p.fourbar, Fourbar::nominal());
        assert!((p.operating_alpha - 45f64.to_radians()).abs() < 1e-12);
        assert_eq!(p.operating_phidot, 392.0);
        for spec in PARAMETERS {
            assert!(p.sources.contains_key(spec.key), "{}", spec.key);
        }
    }

    #[test]
    fn wing_coefficient_reproduces_table_damping_by_eq_12() {
        let p = PhysicalParams::hmf_2011();
        let b = p.damping_from_wing_coefficient();
        assert!((b - 2.91e-6).abs() / 2.91e-6 < 1e-5, "b = {b}");
        // and by hand: β = b/(ρ C_D φ̇₀)
        let beta = 2.91e-6 / (1.2 * drag_coefficient(45f64.to_radians()) * 392.0);
        assert!((p.wing_coefficient - beta).abs() / beta < 1e-5);
    }

    #[test]
    fn hinge_stiffness_pitches_the_wing_to_the_operating_angle() {
        // The documented assumption: normal force ½ρβ√(C_L²+C_D²)φ̇₀² at d_cp twists the hinge by 90° − α₀.
        let p = PhysicalParams::hmf_2011();
        let a = p.operating_alpha;
        let cn = crate::aero::lift_coefficient(a).hypot(drag_coefficient(a));
        let torque =
            0.5 * p.air_density * p.wing_coefficient * cn * p.operating_phidot.powi(2) * p.hinge_cp_offset;
        let k = torque / (std::f64::consts::FRAC_PI_2 - a);
        assert!((k - p.hinge_stiffness).abs() / k < 0.01, "{k} vs {}", p.hinge_stiffness);
    }

    #[test]
    fn json_round_trip() {
        let p = PhysicalParams::hmf_2011();
        let v = p.to_json_value();
        let q = PhysicalParams::from_preset_value(&v).unwrap();
        assert_eq!(p, q);
    }

    fn preset_with(key: &str, field: &str, val: Value) -> Value {
        let mut v: Value = serde_json::from_str(HMF_2011_JSON).unwrap();
        v["physical"][key][field] = val;
        v
    }

    #[test]
    fn bad_input_is_rejected_naming_the_key() {
        let e = PhysicalParams::from_preset_value(&preset_with("actuator_mass", "value", Value::from(-1.0)))
            .unwrap_err();
        assert!(
            e.to_string().contains("physical.actuator_mass") && e.to_string().contains("positive"),
            "{e}"
        );
        let e =
            PhysicalParams::from_preset_value(&preset_with("r_cp", "unit", Value::from("mm"))).unwrap_err();
        assert!(e.to_string().contains("physical.r_cp") && e.to_string().contains("unit"), "{e}");
        let e =
            PhysicalParams::from_preset_value(&preset_with("r_cp", "value", Value::from("ten"))).unwrap_err();
        assert!(e.to_string().contains("physical.r_cp"), "{e}");
        let e = PhysicalParams::from_preset_value(&preset_with("r_cp", "source", Value::from("my guess")))
            .unwrap_err();
        assert!(e.to_string().contains("source"), "{e}");

        let mut v: Value = serde_json::from_str(HMF_2011_JSON).unwrap();
        v["physical"]["wing_span"] = serde_json::json!({"value": 1.0, "unit": "m", "source": "assumed: x"});
        let e = PhysicalParams::from_preset_value(&v).unwrap_err();
        assert!(e.to_string().contains("physical.wing_span"), "{e}");

        let mut v: Value = serde_json::from_str(HMF_2011_JSON).unwrap();
        v["physical"].as_object_mut().unwrap().remove("air_density");
        let e = PhysicalParams::from_preset_value(&v).unwrap_err();
        assert!(e.to_string().contains("missing key \"physical.air_density\""), "{e}");

        assert!(PhysicalParams::from_json_str("{not json").is_err());
        assert!(PhysicalParams::from_json_str("[]").is_err());
        assert!(PhysicalParams::from_json_str("{}").unwrap_err().to_string().contains("physical"));
    }

    #[test]
    fn values_outside_the_physical_range_and_duplicate_keys_are_refused() {
        let e =
            PhysicalParams::from_preset_value(&preset_with("operating_phidot", "value", Value::from(1e308)))
                .unwrap_err()
                .to_string();
        assert!(e.contains("physical.operating_phidot") && e.contains("outside the physical range"), "{e}");
        let e =
            PhysicalParams::from_preset_value(&preset_with("actuator_mass", "value", Value::from(1e-300)))
                .unwrap_err()
                .to_string();
        assert!(e.contains("physical.actuator_mass") && e.contains("[1e-9, 0.1] kg"), "{e}");
        // Table I lies inside every range, and so do the ±10 % of the sensitivity study.
        let p = PhysicalParams::hmf_2011();
        for spec in PARAMETERS {
            let v = p.get(spec.key).unwrap();
            for f in [0.9, 1.0, 1.1] {
                assert!(spec.range.contains(v * f) || spec.key == "operating_alpha", "{} {v}", spec.key);
            }
        }
        let text = HMF_2011_JSON.replacen("\"actuator_mass\"", "\"actuator_mass\": 1, \"actuator_mass\"", 1);
        let e = PhysicalParams::from_json_str_named(&text, "p.json").unwrap_err().to_string();
        assert!(e.contains("p.json") && e.contains("physical.actuator_mass") && e.contains("twice"), "{e}");
    }

    #[test]
    fn other_top_level_members_are_ignored() {
        let mut v: Value = serde_json::from_str(HMF_2011_JSON).unwrap();
        v["sensors"] = serde_json::json!({"laser_noise": 1.0});
        v["drive"] = serde_json::json!([1, 2, 3]);
        assert!(PhysicalParams::from_preset_value(&v).is_ok());
    }
}
