//! The exact linear model of a preset: the plant linearised about rest, with the mount,
//! amplifier and sensor dynamics, as a continuous-time state space (input `u` in V at the D/A,
//! output the sensor's filtered reading `y_clean`, in m or N).
//!
//! With `g(x) ≈ T x` (`T = g'(0)`: `1/L3` for the exact fourbar, the preset's ratio for the
//! linear transmission) and `F_D ≈ b φ̇`, the mechanical part is
//!
//! ```text
//! M q̈ + C q̇ + K q = [k_F V, 0]ᵀ,   q = [x, z]
//! M = [m_a + J T²   m_a     ]   C = [b_a + T² r_cp b   0  ]   K = [k_a + T² k_t + k_s   k_s      ]
//!     [m_a          m_a + m_m]       [0                 c_m]       [k_s                 k_m + k_s]
//! ```
//!
//! (without a mount only the `x` row remains), `k_F = (F_b/V_max)(1 − a)` — the Bouc–Wen
//! variable starts as `ḣ = a V̇`, which takes the fraction `a` of the small-signal force — and
//! the amplifier `V̇ = ω_a (G u − V)`, the sensor `ṡ₁ = ω_s(m − s₁)` (first order) or
//! `s̈ + √2 ω_s ṡ + ω_s² s = ω_s² m` (Butterworth), `m = x + z` (laser) or `k_s (x + z)` (force).
//! Saturation and softening have unit slope at rest and drop out.
//!
//! For the `linear` preset (linear transmission, linear drag, no nonlinearities) this model is
//! *exactly* the simulated system without noise, so its ZOH discretisation reproduces the
//! simulation up to the integrator's error. For the nonlinear presets, the quadratic drag has no
//! slope at `φ̇ = 0`; [`linear_model`] then uses eq. 12 at the preset's operating point, and
//! [`linear_model_with_damping`] with [`equivalent_damping`] gives the statistical
//! linearisation for a random stroke of a given RMS velocity.

use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::preset::{Drag, Load, Preset, SensorKind, Transmission};
use lti::StateSpace;
use lti::faer::Mat;
use std::f64::consts::PI;

/// The linearisation of `preset` about rest (damping by eq. 12 for a quadratic drag).
pub fn linear_model(preset: &Preset) -> Result<StateSpace> {
    let p = &preset.physical;
    let b = match preset.plant.drag {
        Drag::Linear { damping } => damping,
        Drag::Off => 0.0,
        Drag::Quadratic => fwmav::aero::linearised_damping(
            p.air_density,
            p.wing_coefficient,
            p.operating_alpha,
            p.operating_phidot,
        ),
    };
    linear_model_with_damping(preset, b)
}

/// The transmission ratio of the linearisation, `g'(0)` (rad/m); 0 for the actuator bench.
pub fn small_signal_ratio(preset: &Preset) -> f64 {
    match (preset.plant.load, preset.plant.transmission) {
        (Load::ForceSensor { .. }, _) => 0.0,
        (Load::Wing, Transmission::Linear { ratio }) => ratio,
        (Load::Wing, Transmission::Fourbar) => preset.physical.fourbar.dphi_dx(0.0),
    }
}

/// The linearisation of `preset` about rest with aerodynamic damping `b` (N·s/rad).
pub fn linear_model_with_damping(preset: &Preset, b: f64) -> Result<StateSpace> {
    if !(b.is_finite() && b >= 0.0) {
        return Err(Error::Config(format!("damping b = {b} must be >= 0")));
    }
    let p = &preset.physical;
    let cfg = &preset.plant;
    let t = small_signal_ratio(preset);
    let wing = matches!(cfg.load, Load::Wing);
    let (j, k_t, b_aero) = if wing { (p.wing_inertia, p.flexure_stiffness, b) } else { (0.0, 0.0, 0.0) };
    let k_s = match cfg.load {
        Load::ForceSensor { stiffness } => stiffness,
        Load::Wing => 0.0,
    };
    let m_a = p.actuator_mass;
    let m11 = m_a + j * t * t;
    let c11 = cfg.actuator_damping + t * t * p.r_cp * b_aero;
    let k11 = p.actuator_stiffness + t * t * k_t + k_s;
    let hysteresis_a = cfg.hysteresis.map_or(0.0, |h| h.a);
    let k_f = p.blocked_force / p.blocked_force_voltage * (1.0 - hysteresis_a);
    // Mechanical coordinates q (1 or 2), then V, then the sensor states.
    let nq = if preset.mount.is_some() { 2 } else { 1 };
    let sensor_states = preset.sensor.filter_order as usize;
    let n = 2 * nq + 1 + sensor_states;
    let iv = 2 * nq;
    let is = iv + 1;
    // M, C, K (nq × nq).
    let (mm, cc, kk): (Vec<f64>, Vec<f64>, Vec<f64>) = match preset.mount {
        None => (vec![m11], vec![c11], vec![k11]),
        Some(m) => (
            vec![m11, m_a, m_a, m_a + m.mass],
            vec![c11, 0.0, 0.0, m.damping],
            vec![k11, k_s, k_s, m.stiffness + k_s],
        ),
    };
    let minv = if nq == 1 {
        vec![1.0 / mm[0]]
    } else {
        let det = mm[0] * mm[3] - mm[1] * mm[2];
        vec![mm[3] / det, -mm[1] / det, -mm[2] / det, mm[0] / det]
    };
    let mul = |a: &[f64], b: &[f64]| -> Vec<f64> {
        (0..nq * nq)
            .map(|e| {
                let (r, c) = (e / nq, e % nq);
                (0..nq).map(|k| a[r * nq + k] * b[k * nq + c]).sum()
            })
            .collect()
    };
    let mk = mul(&minv, &kk);
    let mc = mul(&minv, &cc);
    let mut a = Mat::<f64>::zeros(n, n);
    // State order: [q₁, q̇₁, q₂, q̇₂, V, s...].
    for r in 0..nq {
        a[(2 * r, 2 * r + 1)] = 1.0;
        for c in 0..nq {
            a[(2 * r + 1, 2 * c)] = -mk[r * nq + c];
            a[(2 * r + 1, 2 * c + 1)] = -mc[r * nq + c];
        }
        // The actuator force acts on the x row of M q̈ = ...: column r of M⁻¹ row 0.
        a[(2 * r + 1, iv)] = minv[r * nq] * k_f;
    }
    let w_a = 2.0 * PI * preset.amplifier.bandwidth_hz;
    a[(iv, iv)] = -w_a;
    let mut bm = Mat::<f64>::zeros(n, 1);
    bm[(iv, 0)] = w_a * preset.amplifier.gain;
    // The measured quantity m = c_m · (x + z).
    let scale = match preset.sensor.kind {
        SensorKind::Laser => 1.0,
        SensorKind::Force => k_s,
    };
    let w_s = 2.0 * PI * preset.sensor.bandwidth_hz;
    let add_measured = |a: &mut Mat<f64>, row: usize, gain: f64| {
        for r in 0..nq {
            a[(row, 2 * r)] += gain * scale;
        }
    };
    if sensor_states == 1 {
        add_measured(&mut a, is, w_s);
        a[(is, is)] = -w_s;
    } else {
        a[(is, is + 1)] = 1.0;
        add_measured(&mut a, is + 1, w_s * w_s);
        a[(is + 1, is)] = -w_s * w_s;
        a[(is + 1, is + 1)] = -std::f64::consts::SQRT_2 * w_s;
    }
    let mut c = Mat::<f64>::zeros(1, n);
    c[(0, is)] = 1.0;
    let d = Mat::<f64>::zeros(1, 1);
    Ok(StateSpace::continuous(a, bm, c, d)?)
}

/// Statistical linearisation of the preset's drag for a Gaussian flapping velocity of RMS
/// `sigma_phidot` (rad/s): the `b` minimising `E[(F_D(φ̇) − b φ̇)²]`, i.e.
/// `b = E[φ̇ F_D(φ̇)] / σ²` (for `F_D = c φ̇|φ̇|` with constant `c` this is `2√(2/π) c σ`).
pub fn equivalent_damping(preset: &Preset, sigma_phidot: f64) -> Result<f64> {
    if !(sigma_phidot.is_finite() && sigma_phidot > 0.0) {
        return Err(Error::Config(format!("sigma_phidot = {sigma_phidot} must be > 0")));
    }
    let plant = Plant::new(preset)?;
    // Simpson's rule on [−8σ, 8σ].
    let m = 4000;
    let lim = 8.0 * sigma_phidot;
    let h = 2.0 * lim / m as f64;
    let mut acc = 0.0;
    for i in 0..=m {
        let v = -lim + i as f64 * h;
        let w = if i == 0 || i == m {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let pdf = (-0.5 * (v / sigma_phidot).powi(2)).exp() / (sigma_phidot * (2.0 * PI).sqrt());
        acc += w * v * plant.drag_at(0.0, v) * pdf;
    }
    Ok(acc * h / 3.0 / (sigma_phidot * sigma_phidot))
}
