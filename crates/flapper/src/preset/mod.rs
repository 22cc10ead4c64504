//! Presets: every parameter of a virtual-flapper experiment, loaded from JSON.
//!
//! A preset file has the member `"physical"` (read by [`fwmav::PhysicalParams`]: masses,
//! stiffnesses, fourbar, aerodynamics; or the name of a built-in preset whose `"physical"` member
//! is to be used) and the members read here:
//!
//! | member | what |
//! |---|---|
//! | `name`, `description` | strings |
//! | `plant` | transmission (`fourbar` exact eq. 2, or `linear` `φ = T x`), drag (`quadratic` eq. 10 or `linear` eq. 11–12), wing rotation (`quasi-static` or `prescribed`), load (`wing` or `force-sensor`), actuator damping, and the optional actuator nonlinearities `saturation`, `hysteresis` (Bouc–Wen), `softening` |
//! | `mount` | the compliance of "mechanical ground" (mass, stiffness, damping), or `null` for rigid |
//! | `amplifier` | high-voltage amplifier: gain, voltage limit, bandwidth |
//! | `sensor` | the measured output: `laser` (tip displacement, m) or `force` (N): gain, noise, resolution, filter |
//! | `adc` | A/D converter: bits and range (V) |
//! | `lift_sensor` | the double-cantilever beam: natural frequency, damping ratio, noise |
//! | `simulation`, `excitation` | defaults for `hankel simulate` |
//!
//! A number is either plain or `{ "value": x, "unit": "...", "source": "..." }`; the unit, when
//! given, must be the SI unit the reader expects, and `source` says where the value comes from
//! (`Table I`, `paper text`, `assumed: why`). Unknown keys and out-of-range values are errors
//! that name the key.

mod reader;

use crate::error::{Error, Result};
use crate::excitation::{Excitation, ExcitationKind, Sweep};
use fwmav::PhysicalParams;
use reader::{Bound, ObjectReader};
use serde_json::Value;
use std::cell::RefCell;
use std::collections::BTreeMap;

/// The built-in presets: name and JSON text.
pub const BUILTIN: [(&str, &str); 3] = [
    ("hmf-2011", include_str!("../../../../data/hmf-2011.json")),
    ("linear", include_str!("../../../../data/linear.json")),
    ("actuator-bench", include_str!("../../../../data/actuator-bench.json")),
];

/// How the actuator tip's displacement `x` maps to the flapping angle `φ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Transmission {
    /// The exact fourbar kinematics `φ = g(x)` of eq. 2 (`fwmav::Fourbar`).
    Fourbar,
    /// The lever `φ = T x` of eq. 6 with the given ratio `T` (rad/m).
    Linear {
        /// Transmission ratio (rad/m).
        ratio: f64,
    },
}

/// The aerodynamic drag law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drag {
    /// `F_D = ½ρβ C_D(α) φ̇|φ̇|` (eq. 10 with the sign of `φ̇`).
    Quadratic,
    /// `F_D = b φ̇` (eq. 11–12), `b` in N·s/rad.
    Linear {
        /// Damping coefficient (N·s/rad).
        damping: f64,
    },
    /// No aerodynamic drag (for energy checks).
    Off,
}

/// How the angle of attack is obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WingRotation {
    /// Quasi-static balance of the hinge spring against the aerodynamic moment:
    /// `k_ψ (π/2 − α) = ½ρβ C_N(α) φ̇² d_cp` with `C_N = √(C_L² + C_D²)`.
    QuasiStatic,
    /// `α(t) = 90° − 45°·|cos(2π f t + θ)|`: 45° at mid-stroke, 90° at reversal of a stroke
    /// `φ ∝ sin(2π f t + θ)`.
    Prescribed {
        /// Flapping frequency (Hz).
        frequency_hz: f64,
        /// Phase `θ` (rad).
        phase_rad: f64,
    },
}

/// What the actuator tip drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Load {
    /// The transmission and wing.
    Wing,
    /// The tip pinned to a force sensor of the given stiffness (N/m), the bench of Fig. 8.
    ForceSensor {
        /// Stiffness of the pin/sensor (N/m).
        stiffness: f64,
    },
}

/// Bouc–Wen rate-independent hysteresis of the actuator, in volts:
/// `F_a = F_b/V_max·(V − h)`, `ḣ = a V̇ − β|V̇| h − γ V̇ |h|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoucWen {
    /// `a` (dimensionless).
    pub a: f64,
    /// `β` (1/V).
    pub beta_per_v: f64,
    /// `γ` (1/V).
    pub gamma_per_v: f64,
}

/// Options of the mechanical plant.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Transmission kinematics.
    pub transmission: Transmission,
    /// Drag law.
    pub drag: Drag,
    /// Angle-of-attack model.
    pub wing_rotation: WingRotation,
    /// Load on the actuator tip.
    pub load: Load,
    /// Viscous damping of the actuator (N·s/m); the paper neglects it (0).
    pub actuator_damping: f64,
    /// Soft saturation of the actuator force, `F = F_s tanh(F_lin/F_s)` (N), if any.
    pub force_saturation: Option<f64>,
    /// Bouc–Wen hysteresis, if any.
    pub hysteresis: Option<BoucWen>,
    /// Field-dependent softening: `k_a(V) = k_a (1 − κ |V|/V_max)`, `κ` if any.
    pub softening: Option<f64>,
    /// Wing mass (kg), for the inertial part of the measured lift.
    pub wing_mass: f64,
    /// Chordwise distance of the wing's centre of mass behind the pitch axis (m).
    pub wing_cm_offset: f64,
}

/// The compliance of "mechanical ground": the airframe (actuator base and transmission ground)
/// as a mass on a spring and damper to the lab, moving along the actuator's stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// Mass (kg).
    pub mass: f64,
    /// Stiffness to the lab (N/m).
    pub stiffness: f64,
    /// Damping to the lab (N·s/m).
    pub damping: f64,
}

/// The high-voltage amplifier: `V̇ = 2π f_a (clip(G u) − V)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Amplifier {
    /// Gain `G` (V/V).
    pub gain: f64,
    /// Output limit (V), if any.
    pub voltage_limit: Option<f64>,
    /// First-order bandwidth `f_a` (Hz).
    pub bandwidth_hz: f64,
}

/// The measured quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Laser displacement sensor on the actuator tip, relative to the lab (m).
    Laser,
    /// Force sensor holding the tip (N): `k_s × (tip position relative to the lab)`.
    Force,
}

/// The output sensor: the measured physical quantity `q` (m or N) passes a low-pass filter,
/// gets white noise, the sensor's resolution, and is read by the A/D as the voltage `gain·q`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// What is measured.
    pub kind: SensorKind,
    /// Analog output gain (V per m, or V per N).
    pub gain: f64,
    /// White measurement noise, RMS (m or N).
    pub noise_rms: f64,
    /// Resolution (quantisation step, m or N); 0 for none.
    pub resolution: f64,
    /// Filter order: 1 (first-order) or 2 (Butterworth).
    pub filter_order: u32,
    /// Filter bandwidth (Hz).
    pub bandwidth_hz: f64,
}

/// A/D converter: `bits` over `±range_v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adc {
    /// Resolution in bits.
    pub bits: u32,
    /// Full scale: the input range is `[−range_v, range_v]` (V).
    pub range_v: f64,
}

/// The lift sensor (double-cantilever beam): `ÿ + 2ζω ẏ + ω² y = ω² F_v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftSensor {
    /// Natural frequency (Hz).
    pub natural_frequency_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// White noise on the reading, RMS (N).
    pub noise_rms: f64,
}

/// Default amplitude and parameters of each excitation kind.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcitationDefault {
    /// The signal.
    pub excitation: Excitation,
    /// Amplitude (V at the D/A; RMS for noise).
    pub amplitude_v: f64,
}

/// Defaults of `hankel simulate`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationDefaults {
    /// Sampling frequency (Hz).
    pub fs_hz: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// RK4 steps per sample.
    pub substeps: usize,
    /// Seed.
    pub seed: u64,
    /// The excitation used when none is named.
    pub excitation: ExcitationKind,
}

/// A complete, validated experiment description.
#[derive(Debug, Clone)]
pub struct Preset {
    /// Name (the built-in name or the file's `name`).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Physical parameters (Table I and the rest), from fwmav.
    pub physical: PhysicalParams,
    /// Plant options.
    pub plant: PlantConfig,
    /// Compliant mount, or `None` for rigid ground.
    pub mount: Option<Mount>,
    /// Amplifier.
    pub amplifier: Amplifier,
    /// Output sensor.
    pub sensor: Sensor,
    /// A/D converter, if any.
    pub adc: Option<Adc>,
    /// Lift sensor, if any.
    pub lift_sensor: Option<LiftSensor>,
    /// Simulation defaults.
    pub simulation: SimulationDefaults,
    /// Excitation defaults, one per kind.
    pub excitation_defaults: Vec<ExcitationDefault>,
    /// `source` labels by parameter path.
    pub sources: BTreeMap<String, String>,
    /// The whole preset document, with `"physical"` resolved to an object (for the sidecar).
    pub document: Value,
}

const TOP_KEYS: [&str; 11] = [
    "physical",
    "name",
    "description",
    "plant",
    "mount",
    "amplifier",
    "sensor",
    "adc",
    "lift_sensor",
    "simulation",
    "excitation",
];

impl Preset {
    /// Names of the built-in presets.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// A built-in preset by name (`hmf-2011`, `linear`, `actuator-bench`).
    pub fn builtin(name: &str) -> Result<Preset> {
        let (n, text) = BUILTIN.iter().find(|(n, _)| *n == name).ok_or_else(|| Error::UnknownPreset {
            name: name.to_string(),
            known: Self::builtin_names().join(", "),
        })?;
        Self::from_json_str_named(text, &format!("data/{n}.json"), Some(n))
    }

    /// A built-in name, or else the path of a preset file.
    pub fn load(name_or_path: &str) -> Result<Preset> {
        if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
            return Self::builtin(name_or_path);
        }
        let path = std::path::Path::new(name_or_path);
        if !path.exists() {
            return Err(Error::UnknownPreset {
                name: name_or_path.to_string(),
                known: format!("{} (or the path of a preset JSON file)", Self::builtin_names().join(", ")),
            });
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Io { path: name_or_path.to_string(), reason: e.to_string() })?;
        Self::from_json_str_named(&text, name_or_path, None)
    }

    /// A preset from JSON text (e.g. `--params FILE`).
    pub fn from_json_str(text: &str) -> Result<Preset> {
        Self::from_json_str_named(text, "parameters", None)
    }

    /// A preset from JSON text; `source_name` names it in errors.
    pub fn from_json_str_named(text: &str, source_name: &str, builtin_name: Option<&str>) -> Result<Preset> {
        // Strict: a key given twice is refused (naming it), not silently the last one.
        let mut document: Value = lti::input::parse_strict(text).map_err(|e| Error::Json {
            source_name: source_name.to_string(),
            reason: format!("at line {}, column {}: {}", e.line, e.column, e.message),
        })?;
        // "physical": "hmf-2011" borrows a built-in preset's physical parameters.
        if let Some(Value::String(base)) = document.get("physical") {
            let base = base.clone();
            let (_, base_text) =
                BUILTIN.iter().find(|(n, _)| *n == base).ok_or_else(|| Error::Parameter {
                    source_name: source_name.to_string(),
                    path: "physical".into(),
                    reason: format!(
                        "\"{base}\" is not a built-in preset (known: {})",
                        Self::builtin_names().join(", ")
                    ),
                })?;
            let base_doc: Value = serde_json::from_str(base_text)
                .map_err(|e| Error::Json { source_name: base.clone(), reason: format!(": {e}") })?;
            let physical = base_doc.get("physical").cloned().ok_or_else(|| Error::Parameter {
                source_name: base.clone(),
                path: "physical".into(),
                reason: "missing".into(),
            })?;
            document["physical"] = physical;
        }
        let physical = PhysicalParams::from_json_str_named(&document.to_string(), source_name)?;
        let sources = RefCell::new(BTreeMap::new());
        let top = ObjectReader::new(source_name, String::new(), &document, &sources)?;
        top.skip("physical");
        let name = match builtin_name {
            Some(n) => {
                top.skip("name");
                n.to_string()
            }
            None => top.string("name")?.unwrap_or_else(|| "custom".into()),
        };
        let description = top.string("description")?.unwrap_or_default();
        let plant = read_plant(&top.required_object("plant")?, &physical)?;
        let mount = match top.object("mount")? {
            None => None,
            Some(m) => {
                let mount = Mount {
                    mass: m.required_quantity("mass", "kg", Bound::Positive)?,
                    stiffness: m.required_quantity("stiffness", "N/m", Bound::Positive)?,
                    damping: m.required_quantity("damping", "N*s/m", Bound::NonNegative)?,
                };
                m.finish(&["mass", "stiffness", "damping"])?;
                Some(mount)
            }
        };
        let amplifier = {
            let a = top.required_object("amplifier")?;
            let amp = Amplifier {
                gain: a.required_quantity("gain", "V/V", Bound::Positive)?,
                voltage_limit: a.quantity("voltage_limit", "V", Bound::Positive)?,
                bandwidth_hz: a.required_quantity("bandwidth", "Hz", Bound::Positive)?,
            };
            a.finish(&["gain", "voltage_limit", "bandwidth"])?;
            amp
        };
        let sensor = {
            let s = top.required_object("sensor")?;
            let kind = match s.choice("kind", &["laser", "force"])?.as_deref() {
                Some("force") => SensorKind::Force,
                Some(_) => SensorKind::Laser,
                None => return Err(s.error("kind", "missing (expected \"laser\" or \"force\")")),
            };
            let unit = if kind == SensorKind::Laser { "m" } else { "N" };
            let order = s.required_quantity("filter_order", "1", Bound::Integer(1.0, 2.0))?;
            let sensor = Sensor {
                kind,
                gain: s.required_quantity("gain", &format!("V/{unit}"), Bound::Positive)?,
                noise_rms: s.quantity("noise_rms", unit, Bound::NonNegative)?.unwrap_or(0.0),
                resolution: s.quantity("resolution", unit, Bound::NonNegative)?.unwrap_or(0.0),
                filter_order: order as u32,
                bandwidth_hz: s.required_quantity("bandwidth", "Hz", Bound::Positive)?,
            };
            s.finish(&["kind", "gain", "noise_rms", "resolution", "filter_order", "bandwidth"])?;
            if kind == SensorKind::Force && !matches!(plant.load, Load::ForceSensor { .. }) {
                return Err(s.error("kind", "a force sensor needs plant.load = \"force-sensor\""));
            }
            sensor
        };
        let adc = match top.object("adc")? {
            None => None,
            Some(a) => {
                let bits = a.required_quantity("bits", "1", Bound::Integer(1.0, 32.0))?;
                let adc =
                    Adc { bits: bits as u32, range_v: a.required_quantity("range", "V", Bound::Positive)? };
                a.finish(&["bits", "range"])?;
                Some(adc)
            }
        };
        let lift_sensor = match top.object("lift_sensor")? {
            None => None,
            Some(l) => {
                let ls = LiftSensor {
                    natural_frequency_hz: l.required_quantity("natural_frequency", "Hz", Bound::Positive)?,
                    damping_ratio: l.required_quantity("damping_ratio", "1", Bound::Positive)?,
                    noise_rms: l.quantity("noise_rms", "N", Bound::NonNegative)?.unwrap_or(0.0),
                };
                l.finish(&["natural_frequency", "damping_ratio", "noise_rms"])?;
                Some(ls)
            }
        };
        let simulation = {
            let s = top.required_object("simulation")?;
            let substeps = s.required_quantity("substeps", "1", Bound::Integer(1.0, 1000.0))?;
            // Up to 2^53, the largest whole number every JSON reader keeps exactly.
            let seed = s.quantity("seed", "1", Bound::Integer(0.0, 9.007_199_254_740_992e15))?.unwrap_or(0.0);
            let excitation = s
                .choice("excitation", &["chirp", "multisine", "prbs", "noise", "sine"])?
                .unwrap_or_else(|| "noise".into());
            let d = SimulationDefaults {
                fs_hz: s.required_quantity("fs", "Hz", Bound::Positive)?,
                duration_s: s.required_quantity("duration", "s", Bound::Positive)?,
                substeps: substeps as usize,
                seed: seed as u64,
                excitation: excitation.parse()?,
            };
            s.finish(&["fs", "duration", "substeps", "seed", "excitation"])?;
            d
        };
        let excitation_defaults = read_excitations(&top.required_object("excitation")?, simulation.fs_hz)?;
        top.finish(&TOP_KEYS)?;
        drop(top);
        Ok(Preset {
            name,
            description,
            physical,
            plant,
            mount,
            amplifier,
            sensor,
            adc,
            lift_sensor,
            simulation,
            excitation_defaults,
            sources: sources.into_inner(),
            document,
        })
    }

    /// The preset's default parameters for an excitation kind.
    pub fn excitation_default(&self, kind: ExcitationKind) -> &ExcitationDefault {
        // Every kind is read (or defaulted) by `read_excitations`.
        self.excitation_defaults
            .iter()
            .find(|d| d.excitation.kind() == kind)
            .expect("every excitation kind has a default")
    }

    /// The unit of the measured output `y`.
    pub fn output_unit(&self) -> &'static str {
        match self.sensor.kind {
            SensorKind::Laser => "m",
            SensorKind::Force => "N",
        }
    }
}

fn read_plant(p: &ObjectReader<'_>, physical: &PhysicalParams) -> Result<PlantConfig> {
    let transmission = match p.choice("transmission", &["fourbar", "linear"])?.as_deref() {
        Some("linear") | None => Transmission::Linear {
            ratio: p
                .quantity("transmission_ratio", "rad/m", Bound::Positive)?
                .unwrap_or(physical.transmission_ratio),
        },
        Some(_) => {
            p.skip("transmission_ratio");
            if p.has("transmission_ratio") {
                return Err(p.error("transmission_ratio", "only used with transmission = \"linear\""));
            }
            Transmission::Fourbar
        }
    };
    let drag = match p.choice("drag", &["quadratic", "linear", "off"])?.as_deref() {
        Some("quadratic") | None => Drag::Quadratic,
        Some("off") => Drag::Off,
        Some(_) => Drag::Linear {
            // eq. 12: b = ρβ C_D(α₀) φ̇₀ unless given.
            damping: p.quantity("linear_damping", "N*s/rad", Bound::NonNegative)?.unwrap_or_else(|| {
                fwmav::aero::linearised_damping(
                    physical.air_density,
                    physical.wing_coefficient,
                    physical.operating_alpha,
                    physical.operating_phidot,
                )
            }),
        },
    };
    if !matches!(drag, Drag::Linear { .. }) && p.has("linear_damping") {
        p.skip("linear_damping");
        return Err(p.error("linear_damping", "only used with drag = \"linear\""));
    }
    p.skip("linear_damping");
    let wing_rotation = match p.choice("wing_rotation", &["quasi-static", "prescribed"])?.as_deref() {
        Some("prescribed") => WingRotation::Prescribed {
            frequency_hz: p.required_quantity("prescribed_frequency", "Hz", Bound::Positive)?,
            phase_rad: p.quantity("prescribed_phase", "rad", Bound::Finite)?.unwrap_or(0.0),
        },
        _ => {
            for k in ["prescribed_frequency", "prescribed_phase"] {
                if p.has(k) {
                    return Err(p.error(k, "only used with wing_rotation = \"prescribed\""));
                }
                p.skip(k);
            }
            WingRotation::QuasiStatic
        }
    };
    let load = match p.choice("load", &["wing", "force-sensor"])?.as_deref() {
        Some("force-sensor") => Load::ForceSensor {
            stiffness: p.required_quantity("force_sensor_stiffness", "N/m", Bound::Positive)?,
        },
        _ => {
            if p.has("force_sensor_stiffness") {
                return Err(p.error("force_sensor_stiffness", "only used with load = \"force-sensor\""));
            }
            p.skip("force_sensor_stiffness");
            Load::Wing
        }
    };
    let hysteresis = match p.object("hysteresis")? {
        None => None,
        Some(h) => {
            let bw = BoucWen {
                a: h.required_quantity("a", "1", Bound::NonNegative)?,
                beta_per_v: h.required_quantity("beta", "1/V", Bound::NonNegative)?,
                gamma_per_v: h.required_quantity("gamma", "1/V", Bound::Finite)?,
            };
            h.finish(&["a", "beta", "gamma"])?;
            if bw.gamma_per_v.abs() > bw.beta_per_v {
                return Err(h.error("gamma", "|gamma| must not exceed beta (the loop would not close)"));
            }
            Some(bw)
        }
    };
    let cfg = PlantConfig {
        transmission,
        drag,
        wing_rotation,
        load,
        actuator_damping: p.quantity("actuator_damping", "N*s/m", Bound::NonNegative)?.unwrap_or(0.0),
        force_saturation: p.quantity("force_saturation", "N", Bound::Positive)?,
        hysteresis,
        softening: p.quantity("softening", "1", Bound::Within(0.0, 0.9))?,
        wing_mass: p.quantity("wing_mass", "kg", Bound::NonNegative)?.unwrap_or(0.0),
        wing_cm_offset: p.quantity("wing_cm_offset", "m", Bound::NonNegative)?.unwrap_or(0.0),
    };
    p.finish(&[
        "transmission",
        "transmission_ratio",
        "drag",
        "linear_damping",
        "wing_rotation",
        "prescribed_frequency",
        "prescribed_phase",
        "load",
        "force_sensor_stiffness",
        "actuator_damping",
        "force_saturation",
        "hysteresis",
        "softening",
        "wing_mass",
        "wing_cm_offset",
    ])?;
    Ok(cfg)
}

fn read_excitations(e: &ObjectReader<'_>, fs_hz: f64) -> Result<Vec<ExcitationDefault>> {
    let nyq = 0.5 * fs_hz;
    let band_top = (0.25 * fs_hz).min(2000.0);
    let mut out = Vec::new();
    for kind in ExcitationKind::ALL {
        let o = e.object(kind.name())?;
        let amp = |o: &Option<ObjectReader<'_>>| -> Result<f64> {
            Ok(match o {
                Some(o) => o.quantity("amplitude", "V", Bound::NonNegative)?.unwrap_or(1.0),
                None => 1.0,
            })
        };
        let q = |key: &str, unit: &str, default: f64| -> Result<f64> {
            Ok(match &o {
                Some(o) => o.quantity(key, unit, Bound::NonNegative)?.unwrap_or(default),
                None => default,
            })
        };
        let whole = |key: &str, lo: f64, hi: f64, default: f64| -> Result<f64> {
            Ok(match &o {
                Some(o) => o.quantity(key, "1", Bound::Integer(lo, hi))?.unwrap_or(default),
                None => default,
            })
        };
        let excitation = match kind {
            ExcitationKind::Sine => Excitation::Sine { frequency_hz: q("frequency", "Hz", 100.0)? },
            ExcitationKind::Chirp => Excitation::Chirp {
                f_start_hz: q("f_start", "Hz", 1.0)?,
                f_end_hz: q("f_end", "Hz", band_top)?,
                sweep: match o
                    .as_ref()
                    .map(|o| o.choice("sweep", &["linear", "logarithmic"]))
                    .transpose()?
                    .flatten()
                    .as_deref()
                {
                    Some("linear") => Sweep::Linear,
                    _ => Sweep::Logarithmic,
                },
            },
            ExcitationKind::Multisine => Excitation::Multisine {
                f_min_hz: q("f_min", "Hz", 1.0)?,
                f_max_hz: q("f_max", "Hz", band_top)?,
                period_s: q("period", "s", 1.0)?,
            },
            ExcitationKind::Prbs => Excitation::Prbs {
                register_bits: whole("register_bits", 2.0, 32.0, 15.0)? as u32,
                clock_divider: whole("clock_divider", 1.0, 1e6, 1.0)? as u32,
            },
            ExcitationKind::Noise => Excitation::Noise {
                f_min_hz: q("f_min", "Hz", 0.0)?,
                f_max_hz: q("f_max", "Hz", band_top.min(0.9 * nyq))?,
            },
        };
        let amplitude_v = amp(&o)?;
        if let Some(o) = &o {
            let keys: &[&str] = match kind {
                ExcitationKind::Sine => &["amplitude", "frequency"],
                ExcitationKind::Chirp => &["amplitude", "f_start", "f_end", "sweep"],
                ExcitationKind::Multisine => &["amplitude", "f_min", "f_max", "period"],
                ExcitationKind::Prbs => &["amplitude", "register_bits", "clock_divider"],
                ExcitationKind::Noise => &["amplitude", "f_min", "f_max"],
            };
            o.finish(keys)?;
        }
        excitation.validate(fs_hz).map_err(|err| e.error(kind.name(), err.to_string()))?;
        out.push(ExcitationDefault { excitation, amplitude_v });
    }
    e.finish(&["chirp", "multisine", "prbs", "noise", "sine"])?;
    Ok(out)
}
