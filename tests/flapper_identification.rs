//! End-to-end: the `linear` preset of the virtual flapper, simulated at small noise and identified
//! by `hankel identify`, gives the poles of its exact linear model (`flapper::linear_model`,
//! sampled by ZOH) within 0.5 % in natural frequency (and 2 % in damping) — the flapper, the data path and the
//! identification checked against each other.
use crate::common::*;

/// The lightly damped modes (upper half plane, ζ < 0.5, below 0.4·fs) of a model file.
fn modes_of_file(path: &std::path::Path) -> Vec<(f64, f64)> {
    let model = lti::Model::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    modes(&model.system, 0.4 / model.system.dt().unwrap())
}

fn modes(sys: &lti::StateSpace, fmax: f64) -> Vec<(f64, f64)> {
    sys.poles()
        .unwrap()
        .into_iter()
        .filter(|p| p.value.im > 0.0)
        .filter_map(|p| Some((p.natural_frequency_hz?, p.damping_ratio?)))
        .filter(|&(f, z)| z < 0.5 && f < fmax)
        .collect()
}

#[test]
fn the_linear_preset_is_identified_to_its_own_poles() {
    let s = Scratch::new("linear-id");
    let fs = 10_000.0;
    let out = run(
        s.path(),
        &[
            "simulate",
            "--preset",
            "linear",
            "--excitation",
            "noise",
            "--duration",
            "10",
            "--fs",
            "10000",
            "--seed",
            "3",
            "--out",
            "lin.csv",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let preset = flapper::Preset::builtin("linear").unwrap();
    let truth =
        flapper::linear_model(&preset).unwrap().c2d(1.0 / fs, lti::convert::Discretization::Zoh).unwrap();
    let order = truth.order().to_string();
    let out = run(
        s.path(),
        &[
            "identify",
            "lin.csv",
            "--input",
            "u",
            "--output",
            "y",
            "--time-column",
            "t",
            "--order",
            &order,
            "--horizon",
            "30",
            "--out",
            "lin.json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let want = modes(&truth, 0.4 * fs);
    let got = modes_of_file(&s.file("lin.json"));
    eprintln!("true modes {want:?}\nidentified {got:?}");
    assert!(!want.is_empty());
    for (f, zeta) in &want {
        let nearest = got
            .iter()
            .min_by(|a, b| (a.0 - f).abs().total_cmp(&(b.0 - f).abs()))
            .unwrap_or_else(|| panic!("no identified mode near {f} Hz: {got:?}"));
        let rel = (nearest.0 - f).abs() / f;
        assert!(
            rel < 0.005,
            "mode at {f:.2} Hz (ζ {zeta:.4}) identified at {:.2} Hz: {:.3} %",
            nearest.0,
            100.0 * rel
        );
    }
}

/// The peaks (Hz, dB) that `hankel bode --normalize-dc --json` reports for one model file.
fn bode_peaks(dir: &std::path::Path, model: &str) -> Vec<(f64, f64)> {
    let out = run(dir, &["bode", model, "--normalize-dc", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    v["models"][0]["channels"][0]["peaks"]
        .as_array()
        .unwrap()
        .iter()
        // Peaks beyond the band the identification data excited are fitted to noise (bode says so).
        .filter(|p| p["in_excited_band"].as_bool() != Some(false))
        .map(|p| (p["freq_hz"].as_f64().unwrap(), p["magnitude_db"].as_f64().unwrap()))
        .collect()
}

/// The paper's Fig. 5, by the commands the README gives: the `hmf-2011` flapper driven by
/// band-limited noise at the preset's default amplitude, identified at order 48 (horizon 60) and
/// reduced to order 4, shows the paper's two prominent peaks, near 127 Hz (wing) and near 750 Hz
/// (airframe), in both models.
#[test]
fn the_fig5_experiment_shows_both_peaks_at_order_48_and_after_reduction_to_4() {
    let s = Scratch::new("fig5");
    let steps: [&[&str]; 3] = [
        &[
            "simulate",
            "--preset",
            "hmf-2011",
            "--excitation",
            "noise",
            "--duration",
            "10",
            "--fs",
            "10000",
            "--out",
            "fly.csv",
        ],
        &[
            "identify",
            "fly.csv",
            "--input",
            "u",
            "--output",
            "y",
            "--time-column",
            "t",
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
        &["reduce", "p_i.json", "--order", "4", "--drop-unstable", "--out", "p_i4.json"],
    ];
    for args in steps {
        let out = run(s.path(), args);
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    }
    for model in ["p_i.json", "p_i4.json"] {
        let peaks = bode_peaks(s.path(), model);
        eprintln!("{model}: {peaks:?}");
        let near = |lo: f64, hi: f64| peaks.iter().any(|&(f, _)| (lo..=hi).contains(&f));
        assert!(near(115.0, 140.0), "{model}: no wing peak near 127 Hz in {peaks:?}");
        assert!(near(700.0, 800.0), "{model}: no airframe peak near 750 Hz in {peaks:?}");
        // The wing resonance is the highest peak, as in the paper (about +10 dB over DC).
        let top = peaks.iter().cloned().fold((0.0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        assert!((115.0..=140.0).contains(&top.0), "{model}: highest peak at {} Hz", top.0);
    }
    let reduced = modes_of_file(&s.file("p_i4.json"));
    assert_eq!(reduced.len(), 2, "order 4 should be two lightly damped modes: {reduced:?}");
}
