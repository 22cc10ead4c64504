//! The prescribed wing rotation `α(t) = 90° − 45°·|cos(2πft + θ)|`: with θ the phase of the
//! stroke `φ ≈ Φ sin(2πft + θ)`, the wing is at 45° when the flapping speed peaks (mid-stroke)
//! and vertical (90°) at stroke reversal (`φ̇ = 0`).

use flapper::preset::WingRotation;
use flapper::{Excitation, ExcitationKind, Log, Preset, SimulationConfig, simulate};
use std::f64::consts::PI;

const F: f64 = 100.0;
const FS: f64 = 50_000.0;
const PERIODS: usize = 20;
const TAIL_PERIODS: usize = 5;

fn run(theta: f64) -> Log {
    let mut preset = Preset::builtin("hmf-2011").unwrap();
    preset.plant.wing_rotation = WingRotation::Prescribed { frequency_hz: F, phase_rad: theta };
    let mut cfg = SimulationConfig::for_kind(&preset, ExcitationKind::Sine);
    cfg.excitation = Excitation::Sine { frequency_hz: F };
    cfg.fs_hz = FS;
    cfg.duration_s = PERIODS as f64 / F;
    simulate(&preset, &cfg, &mut |_| {}).unwrap()
}

/// The phase θ of the stroke's fundamental `Φ sin(ωt + θ)` over the last periods.
fn stroke_phase(log: &Log) -> f64 {
    let (t, phi) = (log.column("t").unwrap(), log.column("phi_true").unwrap());
    let start = t.len() - TAIL_PERIODS * (FS / F) as usize;
    let w = 2.0 * PI * F;
    let (mut s, mut c) = (0.0, 0.0);
    for i in start..t.len() {
        s += phi[i] * (w * t[i]).sin();
        c += phi[i] * (w * t[i]).cos();
    }
    c.atan2(s)
}

#[test]
fn prescribed_alpha_is_45_degrees_at_mid_stroke_and_90_at_reversal() {
    // The drag depends on α and so shifts the stroke's phase a little: iterate θ to the stroke.
    let mut theta = 0.0;
    let mut log = run(theta);
    for _ in 0..6 {
        let next = stroke_phase(&log);
        let converged = (next - theta).abs() < 1e-9;
        theta = next;
        log = run(theta);
        if converged {
            break;
        }
    }
    assert!((stroke_phase(&log) - theta).abs() < 1e-6, "phase iteration did not settle");
    let phidot = log.column("phidot_true").unwrap();
    let alpha = log.column("alpha_true").unwrap();
    let n = phidot.len();
    let start = n - TAIL_PERIODS * (FS / F) as usize;
    let w = 2.0 * PI * F;
    let dt = 1.0 / FS;
    // Sampling tolerances. Near mid-stroke α − 45° ≈ (π/8)ψ² for a phase error ψ; near reversal
    // α has a cusp of slope (π/4)ω. The extremum or zero crossing of φ̇ lies within half a
    // sample of the nearest sample (ψ ≤ ω dt/2), and the stroke's harmonics (quadratic drag,
    // fourbar) move those instants from the fundamental's by a phase ε: the speed peaks by about
    // 0.04 rad here (their α reads up to 45.035°), bounded by 0.05 rad.
    let psi = w * dt / 2.0 + 0.05;
    let tol_mid = PI / 8.0 * psi * psi;
    let tol_reversal = PI / 4.0 * psi;
    let (mut mids, mut reversals) = (0, 0);
    let (mut worst_mid, mut worst_rev) = (0.0_f64, 0.0_f64);
    for i in start + 1..n - 1 {
        let (a, b, c) = (phidot[i - 1].abs(), phidot[i].abs(), phidot[i + 1].abs());
        if b > a && b >= c && b > 0.5 * phidot[start..].iter().fold(0.0_f64, |m, v| m.max(v.abs())) {
            mids += 1;
            let err = alpha[i] - PI / 4.0;
            worst_mid = worst_mid.max(err.abs());
            assert!(err.abs() <= tol_mid, "mid-stroke at sample {i}: alpha {}°", alpha[i].to_degrees());
        }
        if phidot[i] == 0.0 || phidot[i].signum() != phidot[i + 1].signum() {
            reversals += 1;
            // The sample nearer the crossing.
            let j = if phidot[i].abs() <= phidot[i + 1].abs() { i } else { i + 1 };
            let err = alpha[j] - PI / 2.0;
            worst_rev = worst_rev.max(err.abs());
            assert!(err.abs() <= tol_reversal, "reversal at sample {j}: alpha {}°", alpha[j].to_degrees());
        }
    }
    eprintln!(
        "theta {theta:.6} rad; {mids} mid-strokes off by <= {:.4}° (tolerance {:.4}°), {reversals} reversals off by <= {:.3}° (tolerance {:.3}°; ω dt/2 = {:.4} rad)",
        worst_mid.to_degrees(),
        tol_mid.to_degrees(),
        worst_rev.to_degrees(),
        tol_reversal.to_degrees(),
        w * dt / 2.0
    );
    assert_eq!(mids, 2 * TAIL_PERIODS, "one speed peak per half stroke");
    assert!((2 * TAIL_PERIODS - 1..=2 * TAIL_PERIODS).contains(&reversals), "{reversals} reversals");
}
