//! The optional actuator nonlinearities (drive saturation, Bouc–Wen hysteresis, field-dependent
//! softening of `k_a`), each checked against a result that does not come from this crate's
//! code: the saturation's limit, the Bouc–Wen loop's closed-form bound and its homogeneity in
//! `a`, and the harmonic oscillator's `ω = √(k/m)`.

use flapper::integrator::rk4_step;
use flapper::plant::{Drive, Plant, STATES, idx};
use flapper::preset::{BoucWen, Drag};
use flapper::{Excitation, ExcitationKind, Log, Preset, SimulationConfig, simulate};

/// A quasi-static sine on the actuator bench (no transmission, so any amplitude is allowed):
/// `f` Hz, `amplitude` V at the D/A, two periods at 20 kHz.
fn bench_sine(preset: &Preset, f: f64, amplitude: f64) -> Log {
    let mut cfg = SimulationConfig::for_kind(preset, ExcitationKind::Sine);
    cfg.excitation = Excitation::Sine { frequency_hz: f };
    cfg.amplitude_v = amplitude;
    cfg.fs_hz = 20_000.0;
    cfg.duration_s = 2.0 / f;
    simulate(preset, &cfg, &mut |_| {}).unwrap()
}

/// The `linear` preset is linear: no saturation, hysteresis or softening, and the logged
/// actuator force is exactly `F_b/V_max · V` with `h ≡ 0`.
#[test]
fn every_nonlinearity_is_off_in_the_linear_preset() {
    let preset = Preset::builtin("linear").unwrap();
    assert_eq!(preset.plant.force_saturation, None);
    assert_eq!(preset.plant.hysteresis, None);
    assert_eq!(preset.plant.softening, None);
    let mut cfg = SimulationConfig::from_preset(&preset);
    cfg.duration_s = 0.05;
    let log = simulate(&preset, &cfg, &mut |_| {}).unwrap();
    let p = &preset.physical;
    let k_f = p.blocked_force / p.blocked_force_voltage;
    let (v, fa, h) = (
        log.column("voltage").unwrap(),
        log.column("actuator_force").unwrap(),
        log.column("hysteresis").unwrap(),
    );
    assert!(h.iter().all(|&x| x == 0.0));
    assert!(v.iter().any(|&x| x.abs() > 10.0), "the drive must be non-trivial");
    // (The force is evaluated from the amplifier's exact exponential at the sample instant, which
    // may differ from the logged state voltage by rounding.)
    let scale = fa.iter().fold(0.0_f64, |m, f| m.max(f.abs()));
    for (v, f) in v.iter().zip(fa) {
        assert!((f - k_f * v).abs() <= 1e-12 * scale, "{f} vs {}", k_f * v);
    }
}

/// Saturation `F = F_s tanh(F_lin/F_s)`: the force never passes the named limit `F_s`, reaches it
/// (to `1 − tanh 4 ≈ 7e-4`) when the linear force is four times larger, and has unit slope
/// for small forces.
#[test]
fn saturation_clips_the_force_at_the_named_limit() {
    let mut preset = Preset::builtin("actuator-bench").unwrap();
    let p = &preset.physical;
    let k_f = p.blocked_force / p.blocked_force_voltage;
    let amplitude = 4.0; // V at the D/A: 200 V at the actuator
    let peak_linear = k_f * amplitude * preset.amplifier.gain;
    let limit = peak_linear / 4.0;
    preset.plant.force_saturation = Some(limit);
    let log = bench_sine(&preset, 5.0, amplitude);
    let (v, fa) = (log.column("voltage").unwrap(), log.column("actuator_force").unwrap());
    let peak = fa.iter().fold(0.0_f64, |m, f| m.max(f.abs()));
    eprintln!("F_s {limit:e} N, linear peak {peak_linear:e} N, saturated peak {peak:e} N");
    assert!(peak <= limit, "{peak} > {limit}");
    assert!(peak > limit * (1.0 - 1e-3), "peak {peak} short of the limit {limit}");
    // Small forces pass unchanged: F/F_lin = tanh(r)/r ≈ 1 − r²/3 for r = F_lin/F_s.
    let mut small = 0;
    for (v, f) in v.iter().zip(fa) {
        let r = k_f * v / limit;
        if r.abs() < 0.01 && r != 0.0 {
            small += 1;
            assert!((f / (k_f * v) - 1.0).abs() < 4e-5, "{f} vs {}", k_f * v);
        }
    }
    assert!(small > 10, "too few small-force samples ({small})");
}

/// Signed area `∮ h dV` of the `(V, h)` loop over the second period (trapezoids), V². It is
/// positive for Bouc–Wen: after a reversal `|dh/dV| = a + (β−γ)|h|` exceeds the slope
/// `a − (β+γ)|h|` of the branch that arrived, so the falling branch lies below the rising one.
fn loop_area(log: &Log) -> f64 {
    let (v, h) = (log.column("voltage").unwrap(), log.column("hysteresis").unwrap());
    let half = v.len() / 2;
    let (v, h) = (&v[half..], &h[half..]);
    let mut area = 0.0;
    for i in 1..v.len() {
        area += 0.5 * (h[i] + h[i - 1]) * (v[i] - v[i - 1]);
    }
    // Close the loop (the last sample is one step short of the first).
    area + 0.5 * (h[0] + h[v.len() - 1]) * (v[0] - v[v.len() - 1])
}

fn hysteretic_bench(bw: Option<BoucWen>) -> Preset {
    let mut preset = Preset::builtin("actuator-bench").unwrap();
    preset.plant.hysteresis = bw;
    preset
}

/// Bouc–Wen `ḣ = a V̇ − β|V̇|h − γV̇|h|` (n = 1) under a quasi-static sine: the loop in the
/// `(V, h)` plane has positive area `∮ h dV`, none when the model is off, the area is
/// proportional to `a` (the equation is homogeneous of degree one in `(a, h)` and `V(t)` does
/// not depend on `h`), and a swing much larger than `1/(β+γ)` drives `h` to the classical bound
/// `z_max = (a/(β+γ))^{1/n}`.
#[test]
fn bouc_wen_loop_has_positive_area_that_grows_with_a_and_the_classical_bound() {
    let (f, amplitude) = (2.0, 4.0); // 2 Hz, 200 V peak at the actuator: quasi-static
    let (beta, gamma) = (0.03, 0.01);
    let off = loop_area(&bench_sine(&hysteretic_bench(None), f, amplitude));
    assert_eq!(off, 0.0);
    let mut areas = Vec::new();
    for a in [0.05, 0.1, 0.2] {
        let log = bench_sine(
            &hysteretic_bench(Some(BoucWen { a, beta_per_v: beta, gamma_per_v: gamma })),
            f,
            amplitude,
        );
        let area = loop_area(&log);
        let h = log.column("hysteresis").unwrap();
        let h_max = h[h.len() / 2..].iter().fold(f64::MIN, |m, &x| m.max(x));
        let h_min = h[h.len() / 2..].iter().fold(f64::MAX, |m, &x| m.min(x));
        let bound = a / (beta + gamma);
        eprintln!(
            "a = {a}: loop area {area:e} V^2, h in [{h_min:.6}, {h_max:.6}] V, a/(beta+gamma) = {bound:.6} V"
        );
        assert!(area > 0.0, "a = {a}: area {area}");
        // 200 V swing × (β+γ) = 8 e-foldings past the turning point: within e^-8 of the bound.
        assert!(h_max <= bound * (1.0 + 1e-9) && h_max > bound * (1.0 - 1e-3), "{h_max} vs {bound}");
        assert!((h_min + h_max).abs() < 1e-3 * bound, "the loop is symmetric: {h_min} vs {h_max}");
        areas.push(area);
    }
    assert!(areas[0] < areas[1] && areas[1] < areas[2], "{areas:?}");
    for (k, scale) in [(1, 2.0), (2, 4.0)] {
        let ratio = areas[k] / areas[0];
        assert!((ratio - scale).abs() < 1e-9 * scale, "area ratio {ratio} for a ×{scale}");
    }
}

/// Period of the free oscillation of `x` under the constant voltage `v` (s): the linear
/// transmission without drag, flexure, wing inertia or mount leaves the actuator alone, a mass
/// `m_a` on the spring `k_a(V)`. Measured from the upward zero crossings of `ẋ`.
fn free_period(v: f64) -> f64 {
    let mut preset = Preset::builtin("linear").unwrap();
    preset.plant.drag = Drag::Off;
    preset.plant.softening = Some(0.5);
    preset.physical.flexure_stiffness = 0.0;
    preset.physical.wing_inertia = 0.0;
    preset.mount = None;
    preset.lift_sensor = None;
    let plant = Plant::new(&preset).unwrap();
    let drive = Drive::constant(v);
    let rhs = |t: f64, s: &[f64; STATES], ds: &mut [f64; STATES]| {
        plant.evaluate(t, &drive, s, ds);
    };
    let mut s = plant.rest_state();
    s[idx::V] = v;
    s[idx::XD] = 0.01; // a small kick about the (biased) equilibrium
    let omega0 = (preset.physical.actuator_stiffness / preset.physical.actuator_mass).sqrt();
    let h = 2.0 * std::f64::consts::PI / omega0 / 400.0;
    let mut crossings = Vec::new();
    let mut t = 0.0;
    while crossings.len() < 21 {
        let before = s[idx::XD];
        rk4_step(&rhs, t, h, &mut s);
        t += h;
        if before < 0.0 && s[idx::XD] >= 0.0 {
            // Linear interpolation of the crossing: error O(h²) in the slope's curvature, far
            // below the 1e-6 asked for at 400 steps per period.
            crossings.push(t - h * s[idx::XD] / (s[idx::XD] - before));
        }
    }
    (crossings[20] - crossings[0]) / 20.0
}

/// Softening `k_a(V) = k_a (1 − κ|V|/V_max)`: the small-signal frequency under a bias `V`
/// drops as `√(k_a(V)/k_a)` (here κ = 0.5, V = V_max/2 and V_max: ratios √0.75 and √0.5).
#[test]
fn softening_lowers_the_resonance_as_the_square_root_of_the_stiffness() {
    let preset = Preset::builtin("linear").unwrap();
    let v_max = preset.physical.blocked_force_voltage;
    let p0 = free_period(0.0);
    let omega0 = (preset.physical.actuator_stiffness / preset.physical.actuator_mass).sqrt();
    assert!((2.0 * std::f64::consts::PI / p0 / omega0 - 1.0).abs() < 1e-6, "unbiased: {p0} s");
    for (v, expected) in [(0.5 * v_max, 0.75_f64.sqrt()), (-v_max, 0.5_f64.sqrt())] {
        let ratio = p0 / free_period(v);
        eprintln!("V = {v} V: f(V)/f(0) = {ratio:.8}, sqrt(k_a(V)/k_a) = {expected:.8}");
        assert!((ratio - expected).abs() < 1e-6, "V = {v}: {ratio} vs {expected}");
    }
}
