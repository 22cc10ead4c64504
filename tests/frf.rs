//! End-to-end tests of the frequency-domain workflow: `hankel frf`, `identify --frf` and
//! `validate --frf`, against responses nobody on the project wrote: models' own frequency
//! responses (lti), and the virtual flapper's exact linearisation (flapper::linear).

use crate::common::{Scratch, run, stderr, stdout};
use lti::Model;
use lti::faer::c64;
use std::path::Path;
use subspace::frequency::{Frf, read_frf, write_frf};

fn ok(dir: &Path, args: &[&str]) -> String {
    let out = run(dir, args);
    assert!(out.status.success(), "hankel {args:?}: {}", stderr(&out));
    stdout(&out)
}

fn load(path: &Path) -> Model {
    Model::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The exact FRF of `system` on `freqs`, channels named as the model names them.
fn frf_of(model: &Model, freqs: &[f64]) -> Frf {
    let r = model.system.freq_response(freqs).unwrap();
    let (p, m) = (model.system.n_outputs(), model.system.n_inputs());
    let values = (0..freqs.len())
        .flat_map(|k| (0..p).flat_map(move |o| (0..m).map(move |i| (k, o, i))))
        .map(|(k, o, i)| r.value(k, o, i))
        .collect();
    Frf::new(freqs.to_vec(), model.outputs.clone(), model.inputs.clone(), values).unwrap()
}

/// The largest distance from each pole of `a` to the nearest of `b`, and back.
fn pole_distance(a: &[c64], b: &[c64]) -> f64 {
    let one_way = |x: &[c64], y: &[c64]| {
        x.iter().map(|p| y.iter().map(|q| (p - q).norm()).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max)
    };
    one_way(a, b).max(one_way(b, a))
}

/// A random stable 2 × 2 system of order 6, its exact FRF written as a file: `identify --frf`
/// recovers its poles (fixed order and the largest gap), `validate --frf` fits it, and the continuous
/// version (its ZOH d2c) comes back through the bilinear map on a log grid.
#[test]
fn identify_frf_recovers_a_random_mimo_system_discrete_and_continuous() {
    let s = Scratch::new("frf-mimo");
    ok(
        s.path(),
        &[
            "random-model",
            "--states",
            "6",
            "--inputs",
            "2",
            "--outputs",
            "2",
            "--seed",
            "11",
            "--out",
            "true.json",
        ],
    );
    let truth = load(&s.file("true.json"));
    let true_poles = truth.system.eigenvalues().unwrap();
    let freqs = lti::freq::lin_space(0.0, 499.0, 300);
    std::fs::write(s.file("true_frf.csv"), write_frf(&frf_of(&truth, &freqs))).unwrap();
    for order in ["6", "gap"] {
        let out = ok(
            s.path(),
            &[
                "identify",
                "--frf",
                "true_frf.csv",
                "--fs",
                "1000",
                "--order",
                order,
                "--json",
                "--out",
                "id.json",
            ],
        );
        let summary: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(summary["order"], 6, "--order {order}: {out}");
        let id = load(&s.file("id.json"));
        let d = pole_distance(&id.system.eigenvalues().unwrap(), &true_poles);
        assert!(d < 1e-8, "--order {order}: poles off by {d}");
        assert_eq!(id.provenance["frf"]["file"], "true_frf.csv");
        assert_eq!(id.provenance["frf"]["sha256"].as_str().unwrap().len(), 64);
    }
    let out =
        ok(s.path(), &["validate", "id.json", "--frf", "true_frf.csv", "--svg", "overlay.svg", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["worst_fit_percent"].as_f64().unwrap() > 100.0 - 1e-6, "{out}");
    assert!(std::fs::read_to_string(s.file("overlay.svg")).unwrap().contains("<svg"));

    // Continuous: the same system's ZOH equivalent, on a log grid far beyond the old Nyquist.
    let continuous = truth.system.d2c(lti::convert::Discretization::Zoh).unwrap();
    let mut c_model = Model::new(continuous.clone());
    c_model.inputs = truth.inputs.clone();
    c_model.outputs = truth.outputs.clone();
    let freqs = lti::freq::log_space(0.1, 20_000.0, 400);
    std::fs::write(s.file("c_frf.csv"), write_frf(&frf_of(&c_model, &freqs))).unwrap();
    ok(s.path(), &["identify", "--frf", "c_frf.csv", "--continuous", "--order", "6", "--out", "c_id.json"]);
    let id = load(&s.file("c_id.json"));
    assert_eq!(id.system.dt(), None);
    let want = continuous.eigenvalues().unwrap();
    let scale = want.iter().map(|p| p.norm()).fold(0.0, f64::max);
    let d = pole_distance(&id.system.eigenvalues().unwrap(), &want);
    assert!(d < 1e-8 * scale, "continuous poles off by {d} (largest |s| {scale})");
}

/// Welch's H1 of a noisy simulation of a known model: the error against the model's own response
/// is within 3 stated standard deviations on (nearly) every line, and the coherence is high.
#[test]
fn welch_frf_of_a_noisy_simulation_is_within_its_stated_sigma() {
    let s = Scratch::new("frf-welch");
    ok(
        s.path(),
        &["random-model", "--states", "4", "--seed", "5", "--radius", "0.5:0.8", "--out", "true.json"],
    );
    ok(
        s.path(),
        &[
            "simulate",
            "--model",
            "true.json",
            "--samples",
            "400000",
            "--noise",
            "0.2",
            "--seed",
            "3",
            "--out",
            "log.csv",
        ],
    );
    let truth = load(&s.file("true.json"));
    let (u, y) = (truth.inputs[0].clone(), truth.outputs[0].clone());
    ok(
        s.path(),
        &[
            "frf", "log.csv", "--input", &u, "--output", &y, "--nfft", "1024", "--out", "frf.csv", "--svg",
            "frf.svg",
        ],
    );
    let frf = read_frf(&s.file("frf.csv")).unwrap();
    assert_eq!(frf.len(), 512);
    let exact = truth.system.freq_response(&frf.freqs_hz).unwrap();
    let inside = (0..frf.len())
        .filter(|&k| {
            (frf.value(k, 0, 0) - exact.value(k, 0, 0)).norm() <= 3.0 * frf.variance(k, 0, 0).unwrap().sqrt()
        })
        .count();
    eprintln!("{inside} of {} lines within 3 sigma", frf.len());
    assert!(inside as f64 >= 0.99 * frf.len() as f64, "{inside} of {} lines within 3 sigma", frf.len());
    let median_coherence = {
        let mut c: Vec<f64> = (0..frf.len()).map(|k| frf.coherence(k, 0, 0).unwrap()).collect();
        c.sort_by(f64::total_cmp);
        c[c.len() / 2]
    };
    assert!(median_coherence > 0.9, "median coherence {median_coherence}");
}

/// Fig. 9: the actuator bench driven by a multisine, its FRF by periodic averaging, a discrete
/// model identified from it; the FRF and the model against the bench's exact linearisation.
#[test]
fn the_actuator_bench_by_multisine_frf_and_identify_frf() {
    let s = Scratch::new("frf-bench");
    ok(
        s.path(),
        &[
            "simulate",
            "--preset",
            "actuator-bench",
            "--excitation",
            "multisine",
            "--duration",
            "4",
            "--out",
            "bench.csv",
        ],
    );
    let out = ok(
        s.path(),
        &[
            "frf",
            "bench.csv",
            "--input",
            "u",
            "--output",
            "y",
            "--method",
            "periodic",
            "--periods",
            "4",
            "--fmin",
            "20",
            "--fmax",
            "4000",
            "--out",
            "bench_frf.csv",
            "--json",
        ],
    );
    eprintln!("{out}");
    let frf = read_frf(&s.file("bench_frf.csv")).unwrap();
    let preset = flapper::Preset::builtin("actuator-bench").unwrap();
    let linear = flapper::linear::linear_model(&preset).unwrap();
    let fs = 20_000.0;
    let sampled = linear.c2d(1.0 / fs, lti::convert::Discretization::Zoh).unwrap();
    let exact = sampled.freq_response(&frf.freqs_hz).unwrap();
    let error = |k: usize| (frf.value(k, 0, 0) - exact.value(k, 0, 0)).norm();
    let sigma = |k: usize| frf.variance(k, 0, 0).unwrap().sqrt();
    let inside = (0..frf.len()).filter(|&k| error(k) <= 3.0 * sigma(k)).count();
    // Where the response stands well above the noise (|G| > 20 σ, with the median σ over the lines:
    // each line's own σ comes from three periods and scatters), the relative error.
    let mut sigmas: Vec<f64> = (0..frf.len()).map(sigma).collect();
    sigmas.sort_by(f64::total_cmp);
    let typical = sigmas[sigmas.len() / 2];
    let clear: Vec<usize> =
        (0..frf.len()).filter(|&k| exact.value(k, 0, 0).norm() > 20.0 * typical).collect();
    let (worst, worst_hz) = clear
        .iter()
        .map(|&k| (error(k) / exact.value(k, 0, 0).norm(), frf.freqs_hz[k]))
        .fold((0.0, f64::NAN), |a, b| if b.0 > a.0 { b } else { a });
    eprintln!(
        "bench FRF: {inside} of {} lines within 3 sigma of the linearisation; worst relative error {worst:.3e} \
         (at {worst_hz} Hz) on the {} lines with |G| > 20 median sigma",
        frf.len(),
        clear.len()
    );
    assert!(inside as f64 >= 0.95 * frf.len() as f64, "{inside} of {} lines within 3 sigma", frf.len());
    // 3 sigma of a line with |G| > 20 sigma is at most 15 %.
    assert!(
        clear.len() > frf.len() / 4 && worst < 0.15,
        "worst relative error {worst} on {} lines",
        clear.len()
    );

    let out = ok(
        s.path(),
        &[
            "identify",
            "--frf",
            "bench_frf.csv",
            "--fs",
            "20000",
            "--order",
            "auto",
            "--json",
            "--out",
            "bench.json",
        ],
    );
    eprintln!("{out}");
    let id = load(&s.file("bench.json"));
    let fit = ok(s.path(), &["validate", "bench.json", "--frf", "bench_frf.csv", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&fit).unwrap();
    assert!(v["worst_fit_percent"].as_f64().unwrap() > 95.0, "{fit}");
    // The identified model's response against the exact linearisation on the FRF's band.
    let model_response = id.system.freq_response(&frf.freqs_hz).unwrap();
    let model_error: f64 =
        (0..frf.len()).map(|k| (model_response.value(k, 0, 0) - exact.value(k, 0, 0)).norm_sqr()).sum();
    let norm: f64 = (0..frf.len()).map(|k| exact.value(k, 0, 0).norm_sqr()).sum();
    let model_fit = 100.0 * (1.0 - (model_error / norm).sqrt());
    eprintln!("identified bench model: fit {model_fit:.2} % to the exact linearisation");
    assert!(model_fit > 95.0, "the identified bench model fits its linearisation {model_fit} %");
    // The pinned actuator's mode (the linearisation's lightly damped pair near 1.23 kHz) within 0.5 %.
    let modes = |poles: Vec<c64>, dt: Option<f64>| -> Vec<f64> {
        poles
            .iter()
            .filter(|p| p.im > 0.0)
            .map(|p| match dt {
                Some(dt) => p.ln().norm() / dt / (2.0 * std::f64::consts::PI),
                None => p.norm() / (2.0 * std::f64::consts::PI),
            })
            .collect()
    };
    let truth = modes(linear.eigenvalues().unwrap(), None);
    let found = modes(id.system.eigenvalues().unwrap(), id.system.dt());
    eprintln!("bench modes: linearisation {truth:?} Hz, identified {found:?} Hz");
    let actuator = truth.iter().copied().filter(|f| (1000.0..1500.0).contains(f)).fold(f64::NAN, f64::max);
    assert!(
        found.iter().any(|f| (f - actuator).abs() < 0.005 * actuator),
        "no identified mode within 0.5 % of the actuator's {actuator} Hz: {found:?}"
    );

    // Refined in the frequency domain, strictly proper (a ZOH-sampled plant has D = 0): the
    // variance-weighted fit does not get worse, D stays zero, the model stays stable and near the
    // linearisation, and the provenance records the refinement.
    let order = id.system.order().to_string();
    let out = ok(
        s.path(),
        &[
            "identify",
            "--frf",
            "bench_frf.csv",
            "--fs",
            "20000",
            "--order",
            &order,
            "--no-feedthrough",
            "--refine",
            "--json",
            "--out",
            "bench_refined.json",
        ],
    );
    eprintln!("{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let (before, after) = (
        v["refine"]["initial_fit_percent"].as_f64().unwrap(),
        v["refine"]["final_fit_percent"].as_f64().unwrap(),
    );
    assert!(after >= before, "refined fit {after} below the start's {before}");
    let refined = load(&s.file("bench_refined.json"));
    assert_eq!(refined.provenance["feedthrough"], false);
    assert_eq!(refined.provenance["refine"]["final_fit_percent"].as_f64(), Some(after));
    assert!(refined.system.d()[(0, 0)] == 0.0 && refined.system.is_stable().unwrap());
    let found = modes(refined.system.eigenvalues().unwrap(), refined.system.dt());
    assert!(
        found.iter().any(|f| (f - actuator).abs() < 0.005 * actuator),
        "no refined mode within 0.5 % of the actuator's {actuator} Hz: {found:?}"
    );
}

/// The peak frequencies (Hz) that `hankel bode --json` reports inside the model's band.
fn peaks(dir: &Path, model: &str, fmax: &str) -> Vec<f64> {
    let out = ok(dir, &["bode", model, "--fmin", "10", "--fmax", fmax, "--points", "4000", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["models"][0]["channels"][0]["peaks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["in_excited_band"].as_bool() != Some(false))
        .map(|p| p["freq_hz"].as_f64().unwrap())
        .collect()
}

/// hmf-2011's P_I from a periodic multisine FRF shows the same two peaks (wing near 129 Hz,
/// airframe near 751 Hz) as the time-domain P_I of the Fig. 5 experiment, within 2 %.
#[test]
fn hmf_2011_p_i_from_a_multisine_frf_has_the_time_domain_peaks() {
    let s = Scratch::new("frf-hmf");
    // The time-domain P_I, as the README's Fig. 5 recipe makes it.
    ok(
        s.path(),
        &[
            "simulate",
            "--preset",
            "hmf-2011",
            "--excitation",
            "noise",
            "--duration",
            "10",
            "--out",
            "fly.csv",
        ],
    );
    ok(
        s.path(),
        &[
            "identify",
            "fly.csv",
            "--input",
            "u",
            "--output",
            "y",
            "--method",
            "pi-moesp",
            "--order",
            "48",
            "--horizon",
            "60",
            "--no-feedthrough",
            "--out",
            "p_i.json",
        ],
    );
    // The frequency-domain P_I: six 1 s periods of the preset's multisine, the first dropped.
    ok(
        s.path(),
        &[
            "simulate",
            "--preset",
            "hmf-2011",
            "--excitation",
            "multisine",
            "--duration",
            "6",
            "--out",
            "ms.csv",
        ],
    );
    let out = ok(
        s.path(),
        &[
            "frf",
            "ms.csv",
            "--input",
            "u",
            "--output",
            "y",
            "--method",
            "periodic",
            "--periods",
            "6",
            "--fmin",
            "10",
            "--fmax",
            "2000",
            "--out",
            "ms_frf.csv",
        ],
    );
    eprintln!("{out}");
    let out = ok(
        s.path(),
        &["identify", "--frf", "ms_frf.csv", "--fs", "10000", "--order", "auto", "--out", "p_i_frf.json"],
    );
    eprintln!("{out}");
    let time = peaks(s.path(), "p_i.json", "2000");
    let freq = peaks(s.path(), "p_i_frf.json", "2000");
    eprintln!("time-domain P_I peaks {time:?}, FRF P_I peaks {freq:?}");
    for (lo, hi) in [(100.0, 160.0), (650.0, 850.0)] {
        let pick = |v: &[f64]| v.iter().copied().find(|f| (lo..=hi).contains(f));
        let (Some(t), Some(f)) = (pick(&time), pick(&freq)) else {
            panic!("no peak in {lo}..{hi} Hz: time {time:?}, FRF {freq:?}");
        };
        assert!((f - t).abs() <= 0.02 * t, "peak {t} Hz (time) vs {f} Hz (FRF)");
    }
}
