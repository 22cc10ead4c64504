//! Why a run diverged: the plant's fastest mechanical rate against the RK4 step.
//!
//! The mechanical states `(x, ẋ, z, ż)` are integrated by RK4 with the step `h = 1/(fs·substeps)`,
//! which is stable for an oscillatory mode `λ = ±iω` only while `ω h < 2√2 ≈ 2.83` (and for a
//! decay `λ = −r` while `r h < 2.79`). A parameter that makes a mode far faster than the
//! step (a stiff mount, a light actuator, a heavy damper) therefore blows the state up within a
//! few samples. [`suspect`] lists the rates the preset's parameters make — each with the
//! parameter that sets it — and returns the one with the largest `rate·h`: the parameter most
//! likely at fault, and the substeps that would resolve it.

use crate::preset::{Drag, Load, Preset, Transmission};

/// RK4's stability limit on the imaginary axis, `2√2`; a rate times the step above it diverges.
pub const RK4_LIMIT: f64 = 2.0 * std::f64::consts::SQRT_2;

/// One rate of the plant's mechanics and the parameter it comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct Rate {
    /// The rate (rad/s for a mode, 1/s for a decay).
    pub rate: f64,
    /// What it is ("the flapping mode", "the mount's mode", ...).
    pub what: &'static str,
    /// The parameter's path in the preset (`mount.stiffness`, `physical.actuator_stiffness`).
    pub parameter: &'static str,
    /// The parameter's value (SI).
    pub value: f64,
    /// Its unit.
    pub unit: &'static str,
}

/// The fastest rate of a run against its step: what most likely made it diverge.
#[derive(Clone, Debug, PartialEq)]
pub struct Suspect {
    /// The rate and its parameter.
    pub rate: Rate,
    /// The RK4 step `h = 1/(fs·substeps)` (s).
    pub step_s: f64,
    /// `rate · h`; above [`RK4_LIMIT`] the integration is unstable.
    pub rate_times_step: f64,
    /// The fewest substeps that bring `rate · h` below the limit with a margin (to 2).
    pub substeps_needed: f64,
}

/// The mechanical rates the preset's parameters make (see the module documentation).
pub fn rates(preset: &Preset) -> Vec<Rate> {
    let p = &preset.physical;
    let plant = &preset.plant;
    let mut out = Vec::new();
    let ratio = match plant.transmission {
        Transmission::Linear { ratio } => ratio,
        Transmission::Fourbar => p.fourbar.dphi_dx(0.0),
    };
    match plant.load {
        Load::Wing => {
            let mass = p.actuator_mass + p.wing_inertia * ratio * ratio;
            let (k_a, k_t) = (p.actuator_stiffness, p.flexure_stiffness * ratio * ratio);
            let omega = ((k_a + k_t) / mass).sqrt();
            // The stiffness that dominates names the mode; a tiny mass is named when it, not a
            // stiffness, is what sets the rate far above Table I's kind of flapper.
            let by_mass = p.actuator_mass >= p.wing_inertia * ratio * ratio;
            let (parameter, value, unit) = if p.actuator_mass < 1e-7 && by_mass {
                ("physical.actuator_mass", p.actuator_mass, "kg")
            } else if k_a >= k_t {
                ("physical.actuator_stiffness", k_a, "N/m")
            } else {
                ("physical.flexure_stiffness", p.flexure_stiffness, "N*m/rad")
            };
            out.push(Rate { rate: omega, what: "the flapping mode", parameter, value, unit });
            let damping = match plant.drag {
                Drag::Linear { damping } => Some((damping, "plant.linear_damping")),
                Drag::Quadratic => Some((
                    fwmav::aero::linearised_damping(
                        p.air_density,
                        p.wing_coefficient,
                        p.operating_alpha,
                        p.operating_phidot,
                    ),
                    "physical.wing_coefficient",
                )),
                Drag::Off => None,
            };
            if let Some((b, parameter)) = damping {
                let value = if parameter == "physical.wing_coefficient" { p.wing_coefficient } else { b };
                let unit = if parameter == "physical.wing_coefficient" { "m^4" } else { "N*s/rad" };
                out.push(Rate {
                    rate: ratio * ratio * p.r_cp * b / mass,
                    what: "the wing's drag",
                    parameter,
                    value,
                    unit,
                });
            }
        }
        Load::ForceSensor { stiffness } => {
            out.push(Rate {
                rate: ((p.actuator_stiffness + stiffness) / p.actuator_mass).sqrt(),
                what: "the actuator on the force sensor",
                parameter: if stiffness >= p.actuator_stiffness {
                    "plant.force_sensor_stiffness"
                } else {
                    "physical.actuator_stiffness"
                },
                value: stiffness.max(p.actuator_stiffness),
                unit: "N/m",
            });
        }
    }
    if plant.actuator_damping > 0.0 {
        out.push(Rate {
            rate: plant.actuator_damping / p.actuator_mass,
            what: "the actuator's damping",
            parameter: "plant.actuator_damping",
            value: plant.actuator_damping,
            unit: "N*s/m",
        });
    }
    if let Some(m) = &preset.mount {
        // The airframe carries the actuator: its mode sees both masses' reduced mass at most.
        let reduced = m.mass * p.actuator_mass / (m.mass + p.actuator_mass);
        out.push(Rate {
            rate: (m.stiffness / reduced).sqrt(),
            what: "the mount's mode",
            parameter: "mount.stiffness",
            value: m.stiffness,
            unit: "N/m",
        });
        out.push(Rate {
            rate: m.damping / reduced,
            what: "the mount's damping",
            parameter: "mount.damping",
            value: m.damping,
            unit: "N*s/m",
        });
    }
    out.retain(|r| !r.rate.is_nan());
    out
}

/// The rate with the largest `rate · h` for a run at `fs_hz` with `substeps` (see the module
/// documentation); `None` when the preset has no rate at all.
pub fn suspect(preset: &Preset, fs_hz: f64, substeps: usize) -> Option<Suspect> {
    let step_s = 1.0 / (fs_hz * substeps.max(1) as f64);
    let rate = rates(preset).into_iter().max_by(|a, b| a.rate.total_cmp(&b.rate))?;
    let rate_times_step = rate.rate * step_s;
    let substeps_needed = (rate.rate / (2.0 * fs_hz)).ceil().max(1.0);
    Some(Suspect { rate, step_s, rate_times_step, substeps_needed })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_presets_are_resolved_by_their_steps() {
        for name in Preset::builtin_names() {
            let p = Preset::builtin(name).unwrap();
            let s = suspect(&p, p.simulation.fs_hz, p.simulation.substeps).unwrap();
            assert!(s.rate_times_step < RK4_LIMIT, "{name}: {s:?}");
        }
    }

    #[test]
    fn a_stiff_mount_is_named() {
        let mut p = Preset::builtin("hmf-2011").unwrap();
        p.mount.as_mut().unwrap().stiffness = 1e14;
        let s = suspect(&p, 1e4, 1).unwrap();
        assert_eq!(s.rate.parameter, "mount.stiffness");
        assert!(s.rate_times_step > RK4_LIMIT, "{s:?}");
        assert!(s.substeps_needed > 1.0);
        let mut p = Preset::builtin("hmf-2011").unwrap();
        p.physical.actuator_stiffness = 1e6;
        assert_eq!(suspect(&p, 1e4, 1).unwrap().rate.parameter, "physical.actuator_stiffness");
    }
}
