//! `recipe.sh`, which `hankel reproduce` writes beside its report, redoes the run by hand: run
//! in the output folder with the same binary, it writes the same simulated logs (byte for byte),
//! the same models (to 1e-9) and the same resonances (what `hankel bode --json` reports on the
//! grid reproduce searches) as summary.json, and in its FRF section the same FRFs (line counts),
//! refinements (fits and iterations) and peaks of the models from them; and the report shows
//! exactly that text.
use crate::common::*;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("a matrix")
        .iter()
        .map(|row| row.as_array().expect("a row").iter().map(|x| x.as_f64().expect("a number")).collect())
        .collect()
}

/// Largest `|a − b| / (1 + |a|)` over the entries of the four matrices of two model files.
fn model_difference(a: &Value, b: &Value) -> f64 {
    let mut worst = 0.0f64;
    for key in ["a", "b", "c", "d"] {
        let (ma, mb) = (matrix(&a[key]), matrix(&b[key]));
        assert_eq!(ma.len(), mb.len(), "`{key}` has {} rows against {}", ma.len(), mb.len());
        for (ra, rb) in ma.iter().zip(&mb) {
            assert_eq!(ra.len(), rb.len(), "`{key}` rows differ in length");
            for (x, y) in ra.iter().zip(rb) {
                worst = worst.max((x - y).abs() / (1.0 + x.abs()));
            }
        }
    }
    worst
}

/// The largest peak `hankel bode --json` reported for the one model of a file.
fn resonance(path: &Path) -> f64 {
    let v = json(path);
    let peaks = v["models"][0]["channels"][0]["peaks"].as_array().expect("peaks").clone();
    peaks
        .iter()
        .max_by(|a, b| a["magnitude_db"].as_f64().unwrap().total_cmp(&b["magnitude_db"].as_f64().unwrap()))
        .and_then(|p| p["freq_hz"].as_f64())
        .unwrap_or_else(|| panic!("{}: no peak", path.display()))
}

fn close(what: &str, got: f64, want: f64) {
    assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0), "{what}: recipe {got}, reproduce {want}");
}

fn unescape(html: &str) -> String {
    html.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&amp;", "&")
}

#[test]
fn the_recipe_remakes_the_logs_models_and_resonances() {
    let s = Scratch::new("recipe");
    let out = run(s.path(), &["reproduce", "--quick", "--out-dir", "out"]);
    assert!(out.status.success(), "reproduce failed:\n{}", stderr(&out));
    let dir = s.file("out");
    let recipe = std::fs::read_to_string(dir.join("recipe.sh")).expect("recipe.sh written");

    // The report shows the recipe verbatim.
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let shown = html
        .split("<pre>")
        .skip(1)
        .filter_map(|p| p.split("</pre>").next())
        .map(unescape)
        .find(|p| p.contains("\"$HANKEL\" identify"))
        .expect("the report shows the recipe");
    assert_eq!(shown.trim_end(), recipe.trim_end(), "the report's recipe differs from recipe.sh");

    // What ran is recorded as what ran.
    let p_i = json(&dir.join("p_i_48.json"));
    assert_eq!(p_i["provenance"]["method"], "pi-moesp");
    assert!(recipe.contains("--method pi-moesp") && recipe.contains("--drop-unstable"), "{recipe}");
    let summary = json(&dir.join("summary.json"));
    assert_eq!(summary["method"], "PI-MOESP");

    let ran = Command::new("sh")
        .arg("recipe.sh")
        .current_dir(&dir)
        .env("HANKEL", hankel_bin())
        .output()
        .expect("run sh");
    assert!(ran.status.success(), "recipe.sh failed:\n{}", String::from_utf8_lossy(&ran.stderr));
    let by_hand = dir.join("by-hand");

    for log in ["hmf-2011.csv", "actuator-bench.csv"] {
        let (a, b) = (std::fs::read(dir.join(log)).unwrap(), std::fs::read(by_hand.join(log)).unwrap());
        assert!(a == b, "{log}: the recipe's log differs from reproduce's");
    }
    for model in ["p_i_48.json", "p_i_4.json", "p_i_4_continuous.json", "p_t.json"] {
        let d = model_difference(&json(&dir.join(model)), &json(&by_hand.join(model)));
        assert!(d < 1e-9, "{model}: the recipe's model differs by {d:e}");
    }

    close(
        "P_I resonance",
        resonance(&by_hand.join("p_i_48.peaks.json")),
        summary["p_i_peak_hz"].as_f64().unwrap(),
    );
    close(
        "reduced P_I resonance",
        resonance(&by_hand.join("p_i_4.peaks.json")),
        summary["p_i_reduced_peak_hz"].as_f64().unwrap(),
    );
    close(
        "reduced continuous P_I resonance",
        resonance(&by_hand.join("p_i_4_continuous.peaks.json")),
        summary["p_i_reduced_continuous_peak_hz"].as_f64().unwrap(),
    );
    close(
        "P_T resonance",
        resonance(&by_hand.join("p_t.peaks.json")),
        summary["p_t_peak_hz"].as_f64().unwrap(),
    );
    close(
        "actuator bench resonance",
        resonance(&by_hand.join("bench.peaks.json")),
        summary["actuator_bench"]["resonance_hz"].as_f64().unwrap(),
    );
    let seeds = &summary["seed_spread"];
    for (seed, peak) in
        seeds["seeds"].as_array().unwrap().iter().zip(seeds["p_i_peaks_hz"].as_array().unwrap()).skip(1)
    {
        let file = by_hand.join(format!("seed_{}.peaks.json", seed.as_u64().unwrap()));
        close(&format!("seed {seed}"), resonance(&file), peak.as_f64().unwrap());
    }
    for point in summary["amplitude_study"]["points"].as_array().unwrap() {
        let a = point["amplitude_v_rms"].as_f64().unwrap();
        let file = by_hand.join(format!("amplitude_{a}.peaks.json"));
        close(&format!("amplitude {a} V"), resonance(&file), point["p_i_peak_hz"].as_f64().unwrap());
    }
    // The FRF section: the FRFs, the models from them and their peaks, by hand, are reproduce's.
    let frf = &summary["frf_identification"];
    for (key, preset) in [("actuator_bench", "actuator-bench"), ("p_i", "hmf-2011")] {
        let study = &frf[key];
        let text = std::fs::read_to_string(by_hand.join(format!("frf_{preset}_frf.csv"))).unwrap();
        let lines = text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("freq_hz")).count();
        assert_eq!(Some(lines as u64), study["lines"].as_u64(), "{preset}: lines of the FRF");
        let refined = json(&by_hand.join(format!("frf_{preset}_refined.json")));
        let refine = &refined["provenance"]["refine"];
        assert!(refine.is_object(), "{preset}: the refined model records no refinement");
        for (ours, theirs) in [
            ("initial_fit_percent", "subspace_weighted_fit_percent"),
            ("final_fit_percent", "refined_weighted_fit_percent"),
        ] {
            close(
                &format!("{preset} {ours}"),
                refine[ours].as_f64().unwrap(),
                study[theirs].as_f64().unwrap(),
            );
        }
        assert_eq!(refine["iterations"], study["refine_iterations"], "{preset}: refinement iterations");
    }
    let bench_resonance = &frf["actuator_bench_resonance_hz"];
    for (model, key) in [("subspace", "subspace"), ("refined", "refined")] {
        close(
            &format!("bench FRF model ({model}) resonance"),
            resonance(&by_hand.join(format!("frf_actuator-bench_{model}.peaks.json"))),
            bench_resonance[key].as_f64().unwrap(),
        );
    }
    let peaks = json(&by_hand.join("frf_hmf-2011_refined.peaks.json"));
    let peaks = peaks["models"][0]["channels"][0]["peaks"].as_array().expect("peaks").clone();
    let top = peaks.iter().map(|p| p["magnitude_db"].as_f64().unwrap()).fold(f64::NEG_INFINITY, f64::max);
    let prominent: Vec<f64> = peaks
        .iter()
        .filter(|p| p["magnitude_db"].as_f64().unwrap() >= top - 30.0)
        .map(|p| p["freq_hz"].as_f64().unwrap())
        .collect();
    let want: Vec<f64> =
        frf["p_i"]["peaks_hz"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(prominent.len(), want.len(), "P_I from the FRF: peaks {prominent:?}, reproduce {want:?}");
    for (got, want) in prominent.iter().zip(&want) {
        close("P_I from the FRF, peak", *got, *want);
    }

    let sweep = json(&by_hand.join("l3_sweep.json"));
    close(
        "optimal L3",
        sweep["optimal_l3_m"].as_f64().unwrap() * 1e6,
        summary["design"]["optimal_l3_um"].as_f64().unwrap(),
    );
}
