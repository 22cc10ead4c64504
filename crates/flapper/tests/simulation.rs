//! End-to-end checks of the virtual flapper against independent references: lti's exact ZOH
//! simulation of the linear model, the paper's stroke and resonances, determinism.

use flapper::{
    ExcitationKind, Preset, SimulationConfig, equivalent_damping, linear_model, linear_model_with_damping,
    simulate,
};
use lti::faer::Mat;

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

fn csv_bytes(preset: &Preset, cfg: &SimulationConfig) -> Vec<u8> {
    let log = simulate(preset, cfg, &mut |_| {}).unwrap();
    let mut buf = Vec::new();
    log.to_csv(&mut buf).unwrap();
    buf
}

#[test]
fn same_seed_gives_the_same_bytes() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    for kind in [ExcitationKind::Noise, ExcitationKind::Prbs] {
        let mut cfg = SimulationConfig::for_kind(&preset, kind);
        cfg.duration_s = 0.05;
        let a = csv_bytes(&preset, &cfg);
        let b = csv_bytes(&preset, &cfg);
        assert_eq!(a, b, "{kind}");
        cfg.seed += 1;
        assert_ne!(a, csv_bytes(&preset, &cfg), "{kind}: another seed must differ");
    }
    let log = simulate(
        &preset,
        &SimulationConfig { duration_s: 0.01, ..SimulationConfig::from_preset(&preset) },
        &mut |_| {},
    )
    .unwrap();
    let names = log.names();
    assert_eq!(&names[..3], &["t", "u", "y"]);
    assert!(names.iter().any(|n| n == "x_true") && names.iter().any(|n| n == "lift_sensor"));
    assert_eq!(log.metadata["preset"], "hmf-2011");
    assert_eq!(log.metadata["generator"], format!("flapper {}", env!("CARGO_PKG_VERSION")));
    assert!(log.metadata["parameters"]["physical"]["actuator_mass"].is_object());
}

/// The `linear` preset is exactly linear: its noise-free output equals lti's exact ZOH
/// simulation of `linear_model` up to the integrator's error.
#[test]
fn linear_preset_matches_the_exact_zoh_simulation_of_linear_model() {
    let preset = Preset::builtin("linear").unwrap();
    for kind in [ExcitationKind::Multisine, ExcitationKind::Noise] {
        let mut previous = f64::INFINITY;
        for substeps in [2, 4] {
            let mut cfg = SimulationConfig::for_kind(&preset, kind);
            cfg.duration_s = 0.2;
            cfg.substeps = substeps;
            let log = simulate(&preset, &cfg, &mut |_| {}).unwrap();
            let u = log.column("u").unwrap();
            let y = log.column("y_clean").unwrap();
            let sys = linear_model(&preset).unwrap();
            let um = Mat::from_fn(u.len(), 1, |i, _| u[i]);
            let yl = sys.simulate_zoh(um.as_ref(), 1.0 / cfg.fs_hz, None).unwrap();
            let diff = (0..u.len()).map(|i| (y[i] - yl[(i, 0)]).abs()).fold(0.0, f64::max);
            let scale = rms(y);
            eprintln!(
                "{kind}, {substeps} substeps: max |y_sim - y_lti| = {diff:e} m, RMS y = {scale:e} m, ratio {:e}",
                diff / scale
            );
            assert!(diff < 1e-3 * scale, "{kind}: max difference {diff:e} vs RMS {scale:e}");
            // The difference is the integrator's: it shrinks at (nearly) 4th order.
            assert!(diff < previous / 8.0, "{kind}: {diff:e} after {previous:e}");
            previous = diff;
            // And the measured output y is y_clean plus noise of the stated size.
            let noise = rms(&log.column("y").unwrap().iter().zip(y).map(|(a, b)| a - b).collect::<Vec<_>>());
            assert!(noise > 0.2e-6 && noise < 1.0e-6, "noise RMS {noise:e}");
        }
    }
}

/// Step halving on the nonlinear preset: the difference is reported and small.
#[test]
fn halving_the_step_changes_the_output_little() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let mut cfg = SimulationConfig::from_preset(&preset);
    cfg.duration_s = 0.2;
    let r = flapper::step_halving_check(&preset, &cfg).unwrap();
    eprintln!(
        "hmf-2011 noise, substeps {} vs {}: max |dy| = {:e} m, RMS y = {:e} m, relative {:e}",
        cfg.substeps,
        2 * cfg.substeps,
        r.max_abs_difference,
        r.output_rms,
        r.relative
    );
    // The integration error is below the laser's own noise (0.5 µm RMS) and resolution (1 µm).
    assert!(r.max_abs_difference < preset.sensor.noise_rms, "{r:?}");
}

/// Peak-to-peak stroke in the second half of a 100 Hz sine run (steady state).
fn stroke_pp_deg(preset: &Preset, amplitude: f64) -> Option<f64> {
    let mut cfg = SimulationConfig::for_kind(preset, ExcitationKind::Sine);
    cfg.amplitude_v = amplitude;
    cfg.duration_s = 0.2;
    let log = simulate(preset, &cfg, &mut |_| {}).ok()?;
    let phi = log.column("phi_true").unwrap();
    let tail = &phi[phi.len() / 2..];
    let (lo, hi) = tail.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    Some((hi - lo).to_degrees())
}

/// The paper's typical kinematics: 120° peak-to-peak at 100 Hz. Bisection on the drive finds
/// the amplitude; the preset's default sine amplitude is that value (to 5 %).
#[test]
fn a_100_hz_sine_reaches_the_typical_120_degree_stroke() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let (mut lo, mut hi) = (0.5, 6.0);
    assert!(stroke_pp_deg(&preset, lo).unwrap() < 120.0);
    for _ in 0..14 {
        let mid = 0.5 * (lo + hi);
        match stroke_pp_deg(&preset, mid) {
            Some(s) if s < 120.0 => lo = mid,
            _ => hi = mid, // larger stroke, or beyond the fourbar's range
        }
    }
    let amplitude = 0.5 * (lo + hi);
    let gain = preset.amplifier.gain;
    eprintln!(
        "120 deg peak-to-peak at 100 Hz: drive {amplitude:.3} V at the D/A = {:.1} V at the actuator = {:.1} mN force amplitude",
        amplitude * gain,
        amplitude * gain * preset.physical.blocked_force / preset.physical.blocked_force_voltage * 1e3
    );
    let default = preset.excitation_default(ExcitationKind::Sine).amplitude_v;
    assert!((default - amplitude).abs() < 0.05 * amplitude, "default {default} V vs bisection {amplitude} V");
    let s = stroke_pp_deg(&preset, amplitude).unwrap();
    assert!((s - 120.0).abs() < 1.0, "{s}");
}

/// The Fig. 5 experiment's operating point: at the preset's default noise amplitude the
/// statistically linearised plant has its two resonances near the paper's 127 Hz and 750 Hz,
/// and the stroke stays realistic.
#[test]
fn default_noise_drive_linearises_to_the_two_peaks_of_fig_5() {
    let preset = Preset::builtin("hmf-2011").unwrap();
    let mut cfg = SimulationConfig::for_kind(&preset, ExcitationKind::Noise);
    cfg.duration_s = 2.0;
    let log = simulate(&preset, &cfg, &mut |_| {}).unwrap();
    let phidot = &log.column("phidot_true").unwrap()[2000..];
    let phi = &log.column("phi_true").unwrap()[2000..];
    let sigma = rms(phidot);
    let b = equivalent_damping(&preset, sigma).unwrap();
    let sys = linear_model_with_damping(&preset, b).unwrap();
    let freqs = lti::freq::log_space(20.0, 3000.0, 3000);
    let peaks = lti::freq::resonant_peaks(&sys, 0, 0, &freqs).unwrap();
    let max_phi = phi.iter().fold(0.0_f64, |m, v| m.max(v.abs())).to_degrees();
    eprintln!("RMS phidot {sigma:.1} rad/s, b_eq {b:e} N s/rad, max |phi| {max_phi:.1} deg, peaks {peaks:?}");
    assert!(peaks.iter().any(|p| (p.freq_hz - 127.0).abs() < 5.0), "{peaks:?}");
    assert!(peaks.iter().any(|p| (p.freq_hz - 750.0).abs() < 20.0), "{peaks:?}");
    assert!(max_phi < 60.0, "stroke {max_phi} deg beyond the realistic range");
}

#[test]
fn actuator_bench_is_flat_at_low_frequency_with_a_resonance_just_over_1_khz() {
    let preset = Preset::builtin("actuator-bench").unwrap();
    let sys = linear_model(&preset).unwrap();
    let p = &preset.physical;
    let k_s = match preset.plant.load {
        flapper::preset::Load::ForceSensor { stiffness } => stiffness,
        _ => unreachable!(),
    };
    // DC: force = G·F_b/V_max·u · k_s/(k_a + k_s) — the clamp's spring is in series but the
    // force on a statically balanced chain is the same everywhere... except the share taken by
    // the actuator's own spring.
    let dc = sys.dc_gain().unwrap()[(0, 0)];
    let freqs = lti::freq::log_space(10.0, 8000.0, 4000);
    let peaks = lti::freq::resonant_peaks(&sys, 0, 0, &freqs).unwrap();
    eprintln!("bench DC gain {dc:e} N/V, peaks {peaks:?}");
    assert!(dc > 0.0);
    assert!(peaks.iter().any(|q| (1000.0..1400.0).contains(&q.freq_hz)), "{peaks:?}");
    let resp = sys.freq_response(&[10.0, 100.0]).unwrap();
    let flat = (resp.value(1, 0, 0).norm() / resp.value(0, 0, 0).norm() - 1.0).abs();
    assert!(flat < 0.05, "not flat below 100 Hz: {flat}");
    let _ = (p, k_s);
    let mut cfg = SimulationConfig::from_preset(&preset);
    cfg.duration_s = 0.05;
    let log = simulate(&preset, &cfg, &mut |_| {}).unwrap();
    assert!(rms(log.column("y").unwrap()) > 0.0);
    assert_eq!(log.metadata["output_unit"], "N");
}

#[test]
fn preset_errors_name_the_problem() {
    let e = Preset::load("no-such-preset").unwrap_err().to_string();
    assert!(e.contains("hmf-2011") && e.contains("linear") && e.contains("actuator-bench"), "{e}");
    let base: serde_json::Value = serde_json::from_str(include_str!("../../../data/linear.json")).unwrap();
    let mut bad = base.clone();
    bad["mount"]["mass"]["value"] = serde_json::json!(-1.0);
    let e = Preset::from_json_str(&bad.to_string()).unwrap_err().to_string();
    assert!(e.contains("mount.mass") && e.contains("-1"), "{e}");
    let mut bad = base.clone();
    bad["amplifier"]["gian"] = serde_json::json!(3.0);
    let e = Preset::from_json_str(&bad.to_string()).unwrap_err().to_string();
    assert!(e.contains("amplifier.gian"), "{e}");
    let mut bad = base.clone();
    bad["sensor"]["bandwidth"]["unit"] = serde_json::json!("kHz");
    let e = Preset::from_json_str(&bad.to_string()).unwrap_err().to_string();
    assert!(e.contains("sensor.bandwidth") && e.contains("Hz"), "{e}");
    let mut bad = base.clone();
    bad["physical"] = serde_json::json!("nope");
    assert!(Preset::from_json_str(&bad.to_string()).unwrap_err().to_string().contains("physical"));
    let mut bad: serde_json::Value =
        serde_json::from_str(include_str!("../../../data/hmf-2011.json")).unwrap();
    bad["physical"]["actuator_mass"]["value"] = serde_json::json!(-2e-5);
    let e = Preset::from_json_str(&bad.to_string()).unwrap_err().to_string();
    assert!(e.contains("actuator_mass"), "{e}");
    for name in Preset::builtin_names() {
        let p = Preset::builtin(name).unwrap();
        assert_eq!(p.name, name);
    }
    // Every value of the built-in presets carries a source label.
    let p = Preset::builtin("hmf-2011").unwrap();
    assert!(p.sources.len() > 30, "{}", p.sources.len());
}
