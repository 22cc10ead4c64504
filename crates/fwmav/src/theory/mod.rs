//! The theoretical linear model `P_T` (paper §III-D, eq. 11–20) and the paper's errata.
//!
//! ## The model
//!
//! With the lever `φ = T x` (eq. 6) and the linear damper `F_D = b φ̇`, every element of Fig. 6 maps
//! to the actuator coordinate `x` by energy equivalence:
//!
//! ```text
//! kinetic    ½ m_a ẋ² + ½ J_φ φ̇²  = ½ (m_a + T² J_φ) ẋ²      ⇒  m_eq = m_a + T² J_φ      (eq. 14)
//! potential  ½ k_a x² + ½ k_t φ²  = ½ (k_a + T² k_t) x²      ⇒  k_eq = k_a + T² k_t      (eq. 16)
//! power      ẋ · F_x = φ̇ · r_cp b φ̇ = T² r_cp b ẋ²           ⇒  b_eq = T² r_cp b         (eq. 15)
//! ```
//!
//! and the linearised drag coefficient is `b = ρ β C_D(α₀) φ̇₀` (eq. 12). The equation of motion is
//! `m_eq ẍ + b_eq ẋ + k_eq x = F` (eq. 13, printed without the `x`), so
//!
//! ```text
//! X/F (s) = 1 / (m_eq s² + b_eq s + k_eq)                                             (eq. 17)
//! ω_n = √(k_eq/m_eq),   ζ = b_eq / (2 √(k_eq m_eq)),   ω_d = ω_n √(1 − ζ²)          (eq. 18, 19)
//! |X/F| peaks at ω_p = ω_n √(1 − 2ζ²)   (only when ζ < 1/√2; otherwise it falls monotonically)
//! ```
//!
//! `ω_p` follows from minimising `|k − mω² + jbω|² = (k − mω²)² + b²ω²` over `ω²`:
//! the derivative `−2m(k − mω²) + b² = 0` gives `ω² = k/m − b²/(2m²) = ω_n²(1 − 2ζ²)`.
//!
//! With a voltage drive `F = (F_b/V_max) V` (the actuator is a force source), `X/V` is the same
//! second-order system scaled by `F_b/V_max`. The state is `(x, ẋ)`.
//!
//! ## Which numbers
//!
//! `P_T` uses Table I's `T = 2857 rad/m` (it reproduces Table I's `m_eq` and `k_eq`; the stated
//! fourbar gives `1/L3 = 3333 rad/m`), `r_cp` and `b` from Table I, so that `b_eq = T² r_cp b =
//! 0.2399 N·s/m`. Table I prints `b_eq = 0.2613 N·s/m`, which does not follow from eq. 15 with the
//! printed numbers; the paper's 133 Hz is the magnitude peak `ω_p/2π = 132.7 Hz` of `P_T` with
//! eq. 15's `b_eq`, whereas Table I's `b_eq` would give 129.3 Hz. See [`errata`].

use crate::aero;
use crate::error::{Error, Result};
use crate::fourbar::Fourbar;
use crate::params::PhysicalParams;
use lti::{StateSpace, mat};
use std::f64::consts::{FRAC_PI_2, PI};

/// Table I's printed equivalent mass `m_eq` (kg): 390 mg.
pub const TABLE_I_M_EQ: f64 = 390e-6;
/// Table I's printed equivalent damping `b_eq` (N·s/m).
pub const TABLE_I_B_EQ: f64 = 0.2613;
/// Table I's printed equivalent stiffness `k_eq` (N/m).
pub const TABLE_I_K_EQ: f64 = 344.8;
mod report;

/// The resonance of `P_T` stated in §IV and Fig. 15 (Hz).
pub const PAPER_PT_RESONANCE_HZ: f64 = 133.0;
/// The resonance of the identified model `P_I` stated in §II and §IV (Hz).
pub const PAPER_PI_RESONANCE_HZ: f64 = 127.0;

/// The state about which the aerodynamic drag is linearised (eq. 11).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatingPoint {
    /// Angle of attack `α₀` (rad).
    pub alpha_rad: f64,
    /// Flapping velocity `φ̇₀` (rad/s).
    pub phidot_rad_s: f64,
}

impl Default for OperatingPoint {
    /// The paper's point: `α₀ = 45°`, `φ̇₀ = 392 rad/s`.
    fn default() -> Self {
        Self { alpha_rad: 45f64.to_radians(), phidot_rad_s: 392.0 }
    }
}

impl OperatingPoint {
    /// The operating point stored in a parameter set.
    pub fn of(params: &PhysicalParams) -> Self {
        Self { alpha_rad: params.operating_alpha, phidot_rad_s: params.operating_phidot }
    }
}

/// The linearised damping `b = ρ β C_D(α₀) φ̇₀` (N·s/rad), eq. 12.
pub fn linearised_damping(params: &PhysicalParams, op: OperatingPoint) -> f64 {
    aero::linearised_damping(params.air_density, params.wing_coefficient, op.alpha_rad, op.phidot_rad_s)
}

/// The linear second-order model `P_T` and its characteristic frequencies.
#[derive(Clone, Debug, PartialEq)]
pub struct TheoreticalModel {
    /// Transmission ratio `T` used (rad/m).
    pub transmission_ratio: f64,
    /// Linearised wing damping `b` (N·s/rad).
    pub damping_b: f64,
    /// Equivalent mass `m_eq = m_a + T² J_φ` (kg).
    pub m_eq: f64,
    /// Equivalent damping `b_eq = T² r_cp b` (N·s/m).
    pub b_eq: f64,
    /// Equivalent stiffness `k_eq = k_a + T² k_t` (N/m).
    pub k_eq: f64,
    /// Actuator force per volt `F_b/V_max` (N/V).
    pub force_per_volt: f64,
    /// Undamped natural frequency `ω_n` (rad/s).
    pub omega_n: f64,
    /// Damping ratio `ζ`.
    pub zeta: f64,
    /// Damped natural frequency `ω_d = ω_n√(1−ζ²)` (rad/s); NaN when `ζ ≥ 1`.
    pub omega_d: f64,
    /// `ω_n/2π` (Hz).
    pub f_n_hz: f64,
    /// `ω_d/2π` (Hz); NaN when `ζ ≥ 1`.
    pub f_d_hz: f64,
    /// Frequency of the magnitude peak `ω_n√(1−2ζ²)/2π` (Hz); `None` when `ζ ≥ 1/√2`.
    pub f_peak_hz: Option<f64>,
    /// DC compliance `1/k_eq` (m/N).
    pub dc_compliance: f64,
}

impl TheoreticalModel {
    /// `P_T` of a parameter set linearised at `op`, with the parameter set's `T`.
    pub fn new(params: &PhysicalParams, op: OperatingPoint) -> Result<Self> {
        Self::with_transmission_ratio(params, op, params.transmission_ratio)
    }

    /// `P_T` at the parameter set's own operating point (for Table I: 45°, 392 rad/s).
    pub fn from_params(params: &PhysicalParams) -> Result<Self> {
        Self::new(params, OperatingPoint::of(params))
    }

    /// `P_T` with an explicit transmission ratio `t` (rad/m), e.g. `1/L3`.
    pub fn with_transmission_ratio(params: &PhysicalParams, op: OperatingPoint, t: f64) -> Result<Self> {
        if !(op.alpha_rad.is_finite() && op.phidot_rad_s.is_finite() && op.phidot_rad_s > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "operating point needs a finite angle of attack and a positive flapping velocity, got α = {} rad, φ̇ = {} rad/s",
                op.alpha_rad, op.phidot_rad_s
            )));
        }
        let b = linearised_damping(params, op);
        let m_eq = params.actuator_mass + t * t * params.wing_inertia;
        let b_eq = t * t * params.r_cp * b;
        let k_eq = params.actuator_stiffness + t * t * params.flexure_stiffness;
        let mut m = Self::from_equivalents(m_eq, b_eq, k_eq)?;
        m.transmission_ratio = t;
        m.damping_b = b;
        m.force_per_volt = params.blocked_force / params.blocked_force_voltage;
        Ok(m)
    }

    /// A second-order model from `m_eq`, `b_eq`, `k_eq` directly (e.g. Table I's printed values);
    /// `transmission_ratio`, `damping_b` are NaN and `force_per_volt` is 1.
    pub fn from_equivalents(m_eq: f64, b_eq: f64, k_eq: f64) -> Result<Self> {
        for (name, v) in [("m_eq", m_eq), ("k_eq", k_eq)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidArgument(format!("{name} must be positive and finite, got {v}")));
            }
        }
        if !(b_eq.is_finite() && b_eq >= 0.0) {
            return Err(Error::InvalidArgument(format!("b_eq must be non-negative and finite, got {b_eq}")));
        }
        let omega_n = (k_eq / m_eq).sqrt();
        let zeta = b_eq / (2.0 * (k_eq * m_eq).sqrt());
        let omega_d = if zeta < 1.0 { omega_n * (1.0 - zeta * zeta).sqrt() } else { f64::NAN };
        let f_peak_hz =
            (2.0 * zeta * zeta < 1.0).then(|| omega_n * (1.0 - 2.0 * zeta * zeta).sqrt() / (2.0 * PI));
        Ok(Self {
            transmission_ratio: f64::NAN,
            damping_b: f64::NAN,
            m_eq,
            b_eq,
            k_eq,
            force_per_volt: 1.0,
            omega_n,
            zeta,
            omega_d,
            f_n_hz: omega_n / (2.0 * PI),
            f_d_hz: omega_d / (2.0 * PI),
            f_peak_hz,
            dc_compliance: 1.0 / k_eq,
        })
    }

    /// Whether the model is underdamped (`ζ < 1`: complex poles).
    pub fn is_underdamped(&self) -> bool {
        self.zeta < 1.0
    }

    /// `|X/F(j2πf)|` (m/N), evaluated in closed form.
    pub fn compliance_magnitude(&self, freq_hz: f64) -> f64 {
        let w = 2.0 * PI * freq_hz;
        1.0 / (self.k_eq - self.m_eq * w * w).hypot(self.b_eq * w)
    }

    /// Phase of `X/F(j2πf)` (rad), in `[−π, 0]`.
    pub fn compliance_phase(&self, freq_hz: f64) -> f64 {
        let w = 2.0 * PI * freq_hz;
        -(self.b_eq * w).atan2(self.k_eq - self.m_eq * w * w)
    }

    /// The two poles `−ζω_n ± ω_n√(ζ²−1)` as `(re, im)` pairs.
    pub fn poles(&self) -> [(f64, f64); 2] {
        let (wn, z) = (self.omega_n, self.zeta);
        if z < 1.0 {
            let im = wn * (1.0 - z * z).sqrt();
            [(-z * wn, im), (-z * wn, -im)]
        } else {
            let r = wn * (z * z - 1.0).sqrt();
            [(-z * wn + r, 0.0), (-z * wn - r, 0.0)]
        }
    }

    fn second_order(&self, gain: f64) -> Result<StateSpace> {
        let a = mat(&[&[0.0, 1.0], &[-self.k_eq / self.m_eq, -self.b_eq / self.m_eq]]);
        let b = mat(&[&[0.0], &[gain / self.m_eq]]);
        let c = mat(&[&[1.0, 0.0]]);
        let d = mat(&[&[0.0]]);
        Ok(StateSpace::continuous(a, b, c, d)?)
    }

    /// `X/F = 1/(m_eq s² + b_eq s + k_eq)` (m/N), state `(x, ẋ)`.
    pub fn state_space_force(&self) -> Result<StateSpace> {
        self.second_order(1.0)
    }

    /// `X/V = (F_b/V_max)/(m_eq s² + b_eq s + k_eq)` (m/V), state `(x, ẋ)`.
    pub fn state_space_voltage(&self) -> Result<StateSpace> {
        self.second_order(self.force_per_volt)
    }

    /// `k_eq/(m_eq s² + b_eq s + k_eq)`: unit DC gain, as the paper's normalised Bode plots.
    pub fn state_space_dc_normalised(&self) -> Result<StateSpace> {
        self.second_order(self.k_eq)
    }
}

/// A derived value of Table I recomputed from its formula.
#[derive(Clone, Debug, PartialEq)]
pub struct DerivedValue {
    /// What it is.
    pub name: String,
    /// The paper's symbol.
    pub symbol: String,
    /// Recomputed from the formula and the table's inputs (SI).
    pub recomputed: f64,
    /// As printed in Table I (SI).
    pub table_value: f64,
    /// SI unit.
    pub unit: String,
    /// `(recomputed − table_value)/table_value`.
    pub relative_difference: f64,
}

fn derived(name: &str, symbol: &str, recomputed: f64, table_value: f64, unit: &str) -> DerivedValue {
    DerivedValue {
        name: name.into(),
        symbol: symbol.into(),
        recomputed,
        table_value,
        unit: unit.into(),
        relative_difference: (recomputed - table_value) / table_value,
    }
}

/// Table I's equivalent parameters (eq. 14–16) recomputed from the table's inputs (the parameter
/// set's `T`, `J_φ`, `r_cp`, `b`, `k_a`, `k_t`), each beside the printed value.
pub fn derived_values(params: &PhysicalParams) -> Vec<DerivedValue> {
    let t = params.transmission_ratio;
    let p = params;
    vec![
        derived("equivalent mass", "m_eq", p.actuator_mass + t * t * p.wing_inertia, TABLE_I_M_EQ, "kg"),
        derived("equivalent damping", "b_eq", t * t * p.r_cp * p.aerodynamic_damping, TABLE_I_B_EQ, "N*s/m"),
        derived(
            "equivalent spring constant",
            "k_eq",
            p.actuator_stiffness + t * t * p.flexure_stiffness,
            TABLE_I_K_EQ,
            "N/m",
        ),
    ]
}

/// Maximum kinetic energies of the two wing rotations (eq. 7–9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KineticEnergies {
    /// `K_φ = ½ J_φ φ̇²_max` (J).
    pub k_phi: f64,
    /// `K_ψ = ½ J_ψ ψ̇²_max` (J).
    pub k_psi: f64,
    /// `K_φ / K_ψ`.
    pub ratio: f64,
}

/// Eq. 7–9 for inertias `j_phi`, `j_psi` (kg·m²) and peak rates (rad/s).
pub fn kinetic_energies(j_phi: f64, phidot_max: f64, j_psi: f64, psidot_max: f64) -> KineticEnergies {
    let k_phi = 0.5 * j_phi * phidot_max * phidot_max;
    let k_psi = 0.5 * j_psi * psidot_max * psidot_max;
    KineticEnergies { k_phi, k_psi, ratio: k_phi / k_psi }
}

/// The rates of §III-C-1's "typical kinematics" (120° stroke at 100 Hz; α from 45° to 90° in a
/// quarter period): the constant-rate (triangle-wave) values `2Φf = 418.9 rad/s` and
/// `(π/4)/(T/4) = 314.2 rad/s`, which are the paper's 418 and 314 rad/s.
pub fn typical_rates(stroke_amplitude_rad: f64, freq_hz: f64, pitch_change_rad: f64) -> (f64, f64) {
    (2.0 * stroke_amplitude_rad * freq_hz, pitch_change_rad / (0.25 / freq_hz))
}

/// A misprint or inconsistency of the paper, with the printed and the recomputed value.
#[derive(Clone, Debug, PartialEq)]
pub struct Erratum {
    /// Where in the paper.
    pub location: String,
    /// As printed.
    pub printed: String,
    /// As recomputed here.
    pub recomputed: String,
    /// Explanation.
    pub note: String,
    /// Whether the paper is wrong here: `false` for a check that found it right (the note then
    /// begins "not a misprint").
    pub misprint: bool,
}

/// Every misprint and inconsistency found in the paper, recomputed from the preset
/// [`PhysicalParams::hmf_2011`] (the numbers in the entries are computed, not typed in).
pub fn errata() -> Vec<Erratum> {
    errata_for(&PhysicalParams::hmf_2011())
}

/// [`errata`] for a given parameter set (normally Table I's).
pub fn errata_for(p: &PhysicalParams) -> Vec<Erratum> {
    let found = Findings::of(p);
    ERRATA
        .iter()
        .filter_map(|row| {
            let (recomputed, note) = (row.finds)(&found)?;
            Some(Erratum {
                location: row.location.into(),
                printed: row.printed.into(),
                recomputed,
                note,
                misprint: row.misprint,
            })
        })
        .collect()
}

/// One erratum: where, what is printed, and what recomputing it from a parameter set finds (the
/// recomputed value and the note), `None` where that parameter set cannot give it.
struct ErratumRow {
    location: &'static str,
    printed: &'static str,
    finds: fn(&Findings<'_>) -> Option<(String, String)>,
    /// `false` for a check that found the paper right.
    misprint: bool,
}

/// The paper's errata in the order of [`errata`].
const ERRATA: &[ErratumRow] = &[
    ErratumRow {
        location: "eq. 3",
        printed: "L_u = L1 + L2 − L4, then again L_y = L1 + L2 − L4",
        finds: eq_3,
        misprint: true,
    },
    ErratumRow {
        location: "eq. 4",
        printed: "C1 = L3² + (L2 − L4)² − L1² + L3² (L3² twice)",
        finds: eq_4,
        misprint: false,
    },
    ErratumRow { location: "eq. 2", printed: "tan⁻¹(L3/(L_y − x))", finds: eq_2, misprint: true },
    ErratumRow {
        location: "Table I, T; eq. 6",
        printed: "T = 2,857 rad/m with T = 1/L3 and L3 = 300 µm",
        finds: transmission_ratio,
        misprint: true,
    },
    ErratumRow { location: "Table I, b", printed: "2.91 µN·s/m", finds: unit_of_b, misprint: true },
    ErratumRow { location: "Table I, b_eq", printed: "b_eq = 0.2613 N·s/m", finds: b_eq, misprint: true },
    ErratumRow {
        location: "eq. 13", printed: "m_eq ẍ + b_eq ẋ + k_eq = F", finds: eq_13, misprint: true
    },
    ErratumRow {
        location: "eq. 15",
        printed: "b_eq = T² r_cp b printed twice",
        finds: eq_15,
        misprint: true,
    },
    ErratumRow {
        location: "§IV, Fig. 15",
        printed: "P_T resonance 133 Hz",
        finds: resonance_133,
        misprint: true,
    },
    ErratumRow {
        location: "eq. 20",
        printed: "ω_d = √((m_a + T²J_φ)/(k_a + T²k_t)) · √(1 − b_eq²/(4 m_eq k_eq))",
        finds: eq_20,
        misprint: true,
    },
    ErratumRow {
        location: "eq. 19, Fig. 17",
        printed: "ω_d = ω_n√(1 − ζ²) called the \"damped resonant frequency\"",
        finds: eq_19,
        misprint: true,
    },
    ErratumRow {
        location: "Fig. 16 caption",
        printed: "α = 30° underdamped, α = 60° overdamped",
        finds: fig_16,
        misprint: true,
    },
    ErratumRow {
        location: "§III-C-1, eq. 7–9",
        printed: "φ̇_max = 418 rad/s, ψ̇_max = 314 rad/s; K_φ = 3.96 µJ, K_ψ = 0.084 µJ, ratio ≈ 47",
        finds: eq_7,
        misprint: false,
    },
    ErratumRow {
        location: "Fig. 11 caption",
        printed: "over ±250 µm the kinematics deviate from the lever \"as wing angles approach ±60°\"",
        finds: fig_11,
        misprint: true,
    },
    ErratumRow {
        location: "§II",
        printed: "P_I peaks \"around 127 Hz and 750 Hz\" ... \"the 120 Hz peak\"",
        finds: section_2,
        misprint: true,
    },
    ErratumRow {
        location: "eq. 10–12",
        printed: "F_D = ½ρβC_D φ̇², linearised as F_D = ρβC_D(α₀)φ̇₀ Δφ̇ and used as F_D = b φ̇",
        finds: eq_10,
        misprint: true,
    },
];

const UM: f64 = 1e-6;

/// What the errata's recomputations draw on, computed once from a parameter set.
struct Findings<'a> {
    p: &'a PhysicalParams,
    fb: Fourbar,
    /// The parameter set's `T` (rad/m).
    t: f64,
    /// The fourbar's small-angle lever `1/L3` (rad/m).
    lever: f64,
    op: OperatingPoint,
    /// Table I's derived values recomputed.
    derived: Vec<DerivedValue>,
    /// `P_T` of the parameter set, and of Table I's printed `m_eq, b_eq, k_eq` (when they exist).
    models: Option<(TheoreticalModel, TheoreticalModel)>,
}

impl<'a> Findings<'a> {
    fn of(p: &'a PhysicalParams) -> Self {
        let op = OperatingPoint::of(p);
        let model = TheoreticalModel::new(p, op).ok();
        let table = TheoreticalModel::from_equivalents(TABLE_I_M_EQ, TABLE_I_B_EQ, TABLE_I_K_EQ).ok();
        Self {
            p,
            fb: p.fourbar,
            t: p.transmission_ratio,
            lever: p.fourbar.linear_ratio(),
            op,
            derived: derived_values(p),
            models: model.zip(table),
        }
    }
}

fn eq_3(f: &Findings<'_>) -> Option<(String, String)> {
    Some((
        format!("one definition, L_y = L1 + L2 − L4 = {:.0} µm", f.fb.l_y() / UM),
        "eq. 3 is printed twice, the first time with the symbol L_u, which appears nowhere else".into(),
    ))
}

/// Both readings of C1: as printed (L3² twice) and with a single L3².
fn eq_4(f: &Findings<'_>) -> Option<(String, String)> {
    let fb = f.fb;
    let e = fb.l2 - fb.l4;
    let c1_single = fb.l3 * fb.l3 + e * e - fb.l1 * fb.l1;
    let phi0_single = {
        let y = fb.l_y();
        let d = fb.l3.hypot(y);
        ((y * y + c1_single) / (fb.c2() * d)).acos() + fb.l3.atan2(y) + (e / fb.l3).atan() - FRAC_PI_2
    };
    Some((
        format!(
            "correct as printed: φ(0) = {:.1e}° with it, φ(0) = {:.1}° with a single L3²",
            fb.phi(0.0).to_degrees(),
            phi0_single.to_degrees()
        ),
        "not a misprint: eq. 2's numerator has (L_y − x)² instead of the squared distance L3² + (L_y − x)², \
         and the second L3² makes up the difference (law of cosines in the triangle pivot–crank end–actuator tip)"
            .into(),
    ))
}

/// atan against atan2.
fn eq_2(f: &Findings<'_>) -> Option<(String, String)> {
    let fb = f.fb;
    let x = 250.0 * UM;
    let y = fb.l_y() - x;
    let phi_atan = fb.phi(x) - fb.l3.atan2(y) + (fb.l3 / y).atan();
    Some((
        format!(
            "atan2(L3, L_y − x): φ(250 µm) = {:.2}°; the one-argument tan⁻¹ gives {:.2}° (a jump of 180° at x = L_y = {:.0} µm)",
            fb.phi(x).to_degrees(),
            phi_atan.to_degrees(),
            fb.l_y() / UM
        ),
        "L_y − x changes sign inside the ±250 µm stroke".into(),
    ))
}

fn transmission_ratio(f: &Findings<'_>) -> Option<(String, String)> {
    let (p, t, lever) = (f.p, f.t, f.lever);
    Some((
        format!(
            "1/L3 = {:.1} rad/m ({:+.1} % from Table I); 2857 rad/m is 1/L3 for L3 = {:.0} µm",
            lever,
            100.0 * (lever - t) / t,
            1.0 / t / UM
        ),
        format!(
            "P_T here uses Table I's T = 2857 rad/m, which reproduces Table I's m_eq and k_eq; with 1/L3 they would be \
             m_eq = {:.1} mg and k_eq = {:.1} N/m",
            (p.actuator_mass + lever * lever * p.wing_inertia) * 1e6,
            p.actuator_stiffness + lever * lever * p.flexure_stiffness
        ),
    ))
}

fn unit_of_b(_: &Findings<'_>) -> Option<(String, String)> {
    Some((
        "2.91 µN·s/rad (= 2.91e-6 N·s per rad/s)".into(),
        "b multiplies φ̇ (rad/s) to give the drag force (N) in eq. 11–12; only then does eq. 15, \
         b_eq = T² r_cp b, come out in N·s/m"
            .into(),
    ))
}

fn b_eq(f: &Findings<'_>) -> Option<(String, String)> {
    let dv = &f.derived;
    let beq = &dv[1];
    let r_cp_fit = TABLE_I_B_EQ / (f.t * f.t * f.p.aerodynamic_damping);
    Some((
        format!(
            "T² r_cp b = {:.4} N·s/m ({:+.1} %); r_cp = {:.2} mm would give 0.2613",
            beq.recomputed,
            100.0 * beq.relative_difference,
            r_cp_fit * 1e3
        ),
        format!(
            "m_eq ({:+.2} %) and k_eq ({:+.3} %) are reproduced by eq. 14 and 16 with the printed numbers, b_eq is not; \
             P_T uses eq. 15's value",
            100.0 * dv[0].relative_difference,
            100.0 * dv[2].relative_difference
        ),
    ))
}

fn eq_13(_: &Findings<'_>) -> Option<(String, String)> {
    Some(("m_eq ẍ + b_eq ẋ + k_eq x = F".into(), "the spring force is k_eq x".into()))
}

fn eq_15(_: &Findings<'_>) -> Option<(String, String)> {
    Some(("once".into(), "typesetting duplicate (also of the equation number)".into()))
}

fn resonance_133(f: &Findings<'_>) -> Option<(String, String)> {
    let (m, tb) = f.models.as_ref()?;
    Some((
        format!(
            "|P_T| peaks at {:.1} Hz with eq. 15's b_eq (ζ = {:.3}); f_n = ω_n/2π = {:.1} Hz, f_d = ω_d/2π = {:.1} Hz. \
             With Table I's printed m_eq, b_eq, k_eq: peak {:.1} Hz (ζ = {:.3}), f_n {:.1} Hz, f_d {:.1} Hz",
            m.f_peak_hz.unwrap_or(f64::NAN),
            m.zeta,
            m.f_n_hz,
            m.f_d_hz,
            tb.f_peak_hz.unwrap_or(f64::NAN),
            tb.zeta,
            tb.f_n_hz,
            tb.f_d_hz
        ),
        "the stated 133 Hz is the frequency of the magnitude peak ω_n√(1−2ζ²) computed with b_eq = T² r_cp b, \
         not ω_n (eq. 18) nor ω_d (eq. 19); Table I's b_eq would give a lower peak"
            .into(),
    ))
}

fn eq_20(f: &Findings<'_>) -> Option<(String, String)> {
    let (m, _) = f.models.as_ref()?;
    let (p, t) = (f.p, f.t);
    let printed20 = ((p.actuator_mass + t * t * p.wing_inertia)
        / (p.actuator_stiffness + t * t * p.flexure_stiffness))
        .sqrt()
        * (1.0 - m.zeta * m.zeta).sqrt();
    Some((
        format!(
            "ω_d = √((k_a + T²k_t)/(m_a + T²J_φ)) · √(1 − b_eq²/(4 m_eq k_eq)) = {:.1} rad/s ({:.1} Hz); \
             the printed ratio gives {:.3e} s/rad",
            m.omega_d, m.f_d_hz, printed20
        ),
        "the square root's ratio is upside down (ω_n = √(k_eq/m_eq), eq. 18)".into(),
    ))
}

fn eq_19(f: &Findings<'_>) -> Option<(String, String)> {
    let (m, _) = f.models.as_ref()?;
    Some((
        format!(
            "ω_d/2π = {:.1} Hz is the damped natural frequency (imaginary part of the poles); \
             the magnitude response peaks at ω_n√(1 − 2ζ²)/2π = {:.1} Hz",
            m.f_d_hz,
            m.f_peak_hz.unwrap_or(f64::NAN)
        ),
        "Fig. 17 plots ω_d, which is not the frequency of maximum response that §IV compares".into(),
    ))
}

fn fig_16(f: &Findings<'_>) -> Option<(String, String)> {
    let phidot = f.op.phidot_rad_s;
    let z = |deg: f64| {
        TheoreticalModel::new(f.p, OperatingPoint { alpha_rad: deg.to_radians(), phidot_rad_s: phidot })
            .map(|m| m.zeta)
            .unwrap_or(f64::NAN)
    };
    Some((
        format!(
            "ζ(30°) = {:.3}, ζ(45°) = {:.3}, ζ(60°) = {:.3} at φ̇₀ = {:.0} rad/s",
            z(30.0),
            z(45.0),
            z(60.0),
            phidot
        ),
        "with β fixed by Table I's b, all three are underdamped (ζ < 1) and all keep a resonant peak \
         (ζ < 1/√2); \"overdamped\" can only mean more damped than the identified model"
            .into(),
    ))
}

/// The rates and kinetic energies of eq. 7–9.
fn eq_7(f: &Findings<'_>) -> Option<(String, String)> {
    let (phidot_tri, psidot_tri) = typical_rates(120f64.to_radians(), 100.0, 45f64.to_radians());
    let phidot_sine = 60f64.to_radians() * 2.0 * PI * 100.0;
    let ke = kinetic_energies(f.p.wing_inertia, 418.0, f.p.pitch_inertia, 314.0);
    Some((
        format!(
            "K_φ = {:.2} µJ, K_ψ = {:.3} µJ, ratio {:.1} (confirmed); 418 and 314 rad/s are the constant-rate values \
             2Φf = {:.1} rad/s and (π/4)/(T/4) = {:.1} rad/s; a sinusoidal 120° stroke peaks at {:.0} rad/s",
            ke.k_phi * 1e6,
            ke.k_psi * 1e6,
            ke.ratio,
            phidot_tri,
            psidot_tri,
            phidot_sine
        ),
        "not a misprint: the \"maximum\" velocities are mean (triangle-wave) rates; the conclusion (the flapping \
         mode holds nearly all the kinetic energy) does not depend on it"
            .into(),
    ))
}

fn fig_11(f: &Findings<'_>) -> Option<(String, String)> {
    let (fb, lever) = (f.fb, f.lever);
    let (lo, hi) = (fb.phi(-250.0 * UM), fb.phi(250.0 * UM));
    Some((
        format!(
            "eq. 2 gives φ(−250 µm) = {:.1}°, φ(+250 µm) = {:.1}°; the lever x/L3 gives ±{:.1}°",
            lo.to_degrees(),
            hi.to_degrees(),
            (250.0 * UM * lever).to_degrees()
        ),
        format!(
            "with the stated geometry and eq. 2 the stroke over ±250 µm is about ±46°, not ±60° (doubtful: the figure \
             may use other axes or a longer stroke); the largest slope error is at the end, dφ/dx(250 µm) = {:.0} rad/m \
             ({:+.0} % from 1/L3)",
            fb.dphi_dx(250.0 * UM),
            100.0 * (fb.dphi_dx(250.0 * UM) / lever - 1.0)
        ),
    ))
}

fn section_2(_: &Findings<'_>) -> Option<(String, String)> {
    Some((
        format!("{PAPER_PI_RESONANCE_HZ} Hz"),
        "the same peak is called 127 Hz and 120 Hz in consecutive sentences; §IV uses 127 Hz".into(),
    ))
}

fn eq_10(_: &Findings<'_>) -> Option<(String, String)> {
    Some((
        "F_D = ½ρβC_D φ̇|φ̇| opposing the motion; b φ̇₀ = 2 F_D(φ̇₀)".into(),
        "eq. 10 has no sign (Fig. 13 plots magnitudes); the linear damper b φ̇ is the tangent's slope through the \
         origin, which is twice the quadratic drag at φ̇₀, hence the overestimate the paper notes"
            .into(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table_i() -> PhysicalParams {
        PhysicalParams::hmf_2011()
    }

    #[test]
    fn recomputed_table_one_equivalents() {
        let dv = derived_values(&table_i());
        // m_eq = 20e-6 + 2857²·45.3e-12 = 389.76 mg ≈ 390 mg
        assert_eq!(dv[0].symbol, "m_eq");
        assert!((dv[0].recomputed - 389.7589e-6).abs() < 1e-9);
        assert!(dv[0].relative_difference.abs() < 1e-3);
        // k_eq = 300 + 2857²·5.4872e-6 = 344.789 N/m ≈ 344.8
        assert!((dv[2].recomputed - 344.789).abs() < 1e-3);
        assert!(dv[2].relative_difference.abs() < 1e-4);
        // b_eq = 2857²·10.1e-3·2.91e-6 = 0.23990 N·s/m ≠ 0.2613 (−8.2 %)
        assert!((dv[1].recomputed - 0.23990).abs() < 1e-5);
        assert!((dv[1].relative_difference + 0.0819).abs() < 1e-3);
    }

    #[test]
    fn characteristic_frequencies_at_table_one() {
        let m = TheoreticalModel::from_params(&table_i()).unwrap();
        assert!((m.b_eq - 0.23990).abs() < 1e-4, "β reproduces Table I's b at 45°, 392 rad/s");
        assert!((m.f_n_hz - 149.65).abs() < 0.05, "{}", m.f_n_hz);
        assert!((m.zeta - 0.3272).abs() < 1e-3, "{}", m.zeta);
        assert!((m.f_peak_hz.unwrap() - 132.7).abs() < 0.1, "{:?}", m.f_peak_hz);
        assert!((m.f_peak_hz.unwrap() - PAPER_PT_RESONANCE_HZ).abs() / PAPER_PT_RESONANCE_HZ < 0.005);
        // With Table I's printed b_eq the numbers of the brief: f_n 149.6, ζ 0.356, f_d 140, peak 129.
        let tb = TheoreticalModel::from_equivalents(TABLE_I_M_EQ, TABLE_I_B_EQ, TABLE_I_K_EQ).unwrap();
        assert!((tb.f_n_hz - 149.6).abs() < 0.1);
        assert!((tb.zeta - 0.356).abs() < 1e-3);
        assert!((tb.f_d_hz - 139.8).abs() < 0.2);
        assert!((tb.f_peak_hz.unwrap() - 129.3).abs() < 0.1);
    }

    #[test]
    fn peak_of_the_closed_form_magnitude_is_at_omega_n_sqrt_one_minus_two_zeta_squared() {
        for (m, b, k) in [(1.0, 0.3, 4.0), (3.9e-4, 0.24, 344.8), (2.0, 1.0, 1.0)] {
            let model = TheoreticalModel::from_equivalents(m, b, k).unwrap();
            let peak = model.f_peak_hz.unwrap();
            // dense scan of the magnitude around the peak
            let (mut best_f, mut best) = (0.0, 0.0);
            for i in 1..200_000 {
                let f = peak * 2.0 * i as f64 / 200_000.0;
                let g = model.compliance_magnitude(f);
                if g > best {
                    best = g;
                    best_f = f;
                }
            }
            assert!((best_f - peak).abs() / peak < 1e-4, "{best_f} vs {peak}");
            // peak value 1/(2ζ√(1−ζ²)) relative to DC
            let z = model.zeta;
            let expect = 1.0 / (2.0 * z * (1.0 - z * z).sqrt());
            assert!((best * k - expect).abs() / expect < 1e-6);
        }
        // no peak beyond ζ = 1/√2
        let over = TheoreticalModel::from_equivalents(1.0, 1.5, 1.0).unwrap();
        assert!(over.f_peak_hz.is_none());
        assert!(over.compliance_magnitude(0.01) > over.compliance_magnitude(0.02));
    }

    #[test]
    fn state_space_matches_the_transfer_function() {
        let m = TheoreticalModel::from_params(&table_i()).unwrap();
        let ss = m.state_space_force().unwrap();
        let dc = ss.dc_gain().unwrap();
        assert!((dc[(0, 0)] - 1.0 / m.k_eq).abs() < 1e-12 / m.k_eq);
        let ssv = m.state_space_voltage().unwrap();
        assert!((ssv.dc_gain().unwrap()[(0, 0)] - m.force_per_volt / m.k_eq).abs() < 1e-15);
        let ssn = m.state_space_dc_normalised().unwrap();
        assert!((ssn.dc_gain().unwrap()[(0, 0)] - 1.0).abs() < 1e-12);
        // poles: −ζω_n ± jω_d
        let mut poles = ss.poles().unwrap();
        poles.sort_by(|a, b| a.value.im.partial_cmp(&b.value.im).unwrap());
        let p = poles[1].value;
        assert!((p.re + m.zeta * m.omega_n).abs() < 1e-6 * m.omega_n);
        assert!((p.im - m.omega_d).abs() < 1e-6 * m.omega_n);
        let cf = m.poles();
        assert!((cf[0].1 - m.omega_d).abs() < 1e-9);
    }

    #[test]
    fn lti_frequency_response_matches_the_closed_form() {
        let m = TheoreticalModel::from_params(&table_i()).unwrap();
        let freqs = [1.0, 50.0, 100.0, 132.7, 149.6, 300.0, 1000.0];
        let fr = m.state_space_force().unwrap().freq_response(&freqs).unwrap();
        for (k, &f) in freqs.iter().enumerate() {
            let h = fr.value(k, 0, 0);
            let mag = h.re.hypot(h.im);
            assert!((mag - m.compliance_magnitude(f)).abs() < 1e-9 * mag, "{f} Hz");
            assert!((h.im.atan2(h.re) - m.compliance_phase(f)).abs() < 1e-9, "{f} Hz");
        }
    }

    #[test]
    fn fig_16_damping_at_three_angles() {
        let p = table_i();
        let at = |deg: f64| {
            TheoreticalModel::new(&p, OperatingPoint { alpha_rad: deg.to_radians(), phidot_rad_s: 392.0 })
                .unwrap()
        };
        let (m30, m45, m60) = (at(30.0), at(45.0), at(60.0));
        assert!(m30.zeta < m45.zeta && m45.zeta < m60.zeta);
        // ζ scales with C_D(α): 0.327·C_D(α)/C_D(45°)
        let s =
            |deg: f64| aero::drag_coefficient(deg.to_radians()) / aero::drag_coefficient(45f64.to_radians());
        assert!((m30.zeta - m45.zeta * s(30.0)).abs() < 1e-12);
        assert!((m30.zeta - 0.183).abs() < 2e-3, "{}", m30.zeta);
        assert!((m60.zeta - 0.483).abs() < 2e-3, "{}", m60.zeta);
        assert!(m60.is_underdamped(), "the paper calls 60° overdamped; it is not (ζ ≈ 0.48)");
        assert_eq!(m30.m_eq, m60.m_eq);
    }

    #[test]
    fn kinetic_energies_of_eq_7_to_9() {
        let p = table_i();
        let ke = kinetic_energies(p.wing_inertia, 418.0, p.pitch_inertia, 314.0);
        assert!((ke.k_phi * 1e6 - 3.96).abs() < 0.005, "{}", ke.k_phi);
        assert!((ke.k_psi * 1e6 - 0.084).abs() < 0.0005, "{}", ke.k_psi);
        assert!((ke.ratio - 47.0).abs() < 0.5, "{}", ke.ratio);
        let (phidot, psidot) = typical_rates(120f64.to_radians(), 100.0, 45f64.to_radians());
        assert!((phidot - 418.9).abs() < 0.1 && (psidot - 314.16).abs() < 0.01);
    }

    #[test]
    fn assumed_blocked_force_gives_a_sixty_degree_stroke_at_100_hz() {
        // The preset's documented assumption: F_b drives P_T to ±60° at 100 Hz.
        let p = table_i();
        let m = TheoreticalModel::from_params(&p).unwrap();
        let amplitude = m.transmission_ratio * p.blocked_force * m.compliance_magnitude(100.0);
        assert!((amplitude.to_degrees() - 60.0).abs() < 1.0, "{}", amplitude.to_degrees());
    }

    #[test]
    fn errata_are_computed_and_cover_the_known_misprints() {
        let e = errata();
        let locs: Vec<&str> = e.iter().map(|x| x.location.as_str()).collect();
        for needle in [
            "eq. 3",
            "eq. 4",
            "eq. 13",
            "eq. 20",
            "Table I, T; eq. 6",
            "Table I, b",
            "Table I, b_eq",
            "§IV, Fig. 15",
        ] {
            assert!(locs.contains(&needle), "missing {needle}: {locs:?}");
        }
        // The flag and the note say the same: a check that found the paper right says so.
        for x in &e {
            assert_eq!(x.misprint, !x.note.starts_with("not a misprint"), "{}", x.location);
        }
        let t = e.iter().find(|x| x.location.starts_with("Table I, T")).unwrap();
        assert!(t.recomputed.contains("3333.3"), "{}", t.recomputed);
        let f = e.iter().find(|x| x.location == "§IV, Fig. 15").unwrap();
        assert!(f.recomputed.starts_with("|P_T| peaks at 132.7 Hz"), "{}", f.recomputed);
        let beq = e.iter().find(|x| x.location == "Table I, b_eq").unwrap();
        assert!(
            beq.recomputed.contains("0.2399") && beq.recomputed.contains("11.00 mm"),
            "{}",
            beq.recomputed
        );
    }
}
