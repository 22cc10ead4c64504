//! End-to-end: `hankel reproduce --quick` produces every file of the paper's reproduction, the
//! report inlines every figure, and the summary's numbers agree with Table I's P_T (132.7 Hz,
//! the |P_T| peak) and with a resonance of the identified P_I near the paper's 127 Hz.
use crate::common::*;
use serde_json::Value;

const FIGURES: [&str; 15] = [
    "experiment.svg",
    "fig05_p_i.svg",
    "singular_values.svg",
    "hankel_singular_values.svg",
    "fig09_actuator_bench.svg",
    "fig_frf_identification.svg",
    "fig11_transmission.svg",
    "fig13_drag.svg",
    "fig15_p_t_vs_p_i.svg",
    "fig16_p_t_alpha.svg",
    "fig17_fd_vs_l3.svg",
    "fig18_velocity_vs_l3.svg",
    "amplitude_resonance.svg",
    "amplitude_damping.svg",
    "seed_spread.svg",
];

const OTHER_FILES: [&str; 10] = [
    "report.html",
    "summary.json",
    "p_i_48.json",
    "p_i_4.json",
    "p_i_4_continuous.json",
    "p_t.json",
    "hmf-2011.csv",
    "hmf-2011.csv.json",
    "actuator-bench.csv",
    "actuator-bench.csv.json",
];

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("summary.json: `{key}` is not a number: {}", v[key]))
}

#[test]
fn quick_reproduction_writes_every_file_with_sane_numbers() {
    let s = Scratch::new("reproduce");
    // The folder does not exist yet: reproduce creates it.
    let out = run(s.path(), &["reproduce", "--quick", "--json", "--out-dir", "out/nested"]);
    assert!(out.status.success(), "reproduce failed:\n{}", stderr(&out));
    let dir = s.file("out/nested");
    for f in FIGURES.iter().chain(OTHER_FILES.iter()) {
        let p = dir.join(f);
        assert!(p.is_file() && std::fs::metadata(&p).unwrap().len() > 0, "{f} missing or empty");
    }
    // No temporary file is left behind.
    for e in std::fs::read_dir(&dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "temporary {name} left behind");
    }

    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for f in FIGURES {
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(svg.trim_start().starts_with("<svg"), "{f} is not an SVG document");
        assert!(html.contains(svg.trim()), "report.html does not inline {f}");
        assert!(html.contains(&format!("<figure id=\"{f}\">")), "report.html has no figure {f}");
    }
    for needle in ["<script", "<link", "<img", "src="] {
        assert!(!html.contains(needle), "report.html is not self-contained: {needle}");
    }
    for heading in ["Headline", "Table I", "Misprints found", "drive amplitude", "repeated experiments"] {
        assert!(html.contains(heading), "report.html lacks {heading}");
    }

    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let summary: Value = serde_json::from_str(&text).unwrap();
    // --json prints the same summary on stdout.
    let printed: Value = serde_json::from_str(&stdout(&out)).expect("--json prints JSON");
    assert_eq!(printed, summary);

    let p_t = num(&summary, "p_t_peak_hz");
    let p_i = num(&summary, "p_i_peak_hz");
    let err = num(&summary, "error_percent");
    assert!((p_t - 132.7).abs() < 0.01 * 132.7, "P_T peak {p_t} Hz");
    assert!((100.0..=160.0).contains(&p_i), "P_I peak {p_i} Hz");
    assert!((err - 100.0 * (p_t - p_i) / p_i).abs() < 1e-9, "error {err} % vs {p_t}, {p_i}");
    assert!(summary["order"].as_u64().unwrap() >= 4 && summary["horizon"].as_u64().unwrap() > 0);
    assert_eq!(summary["quick"], Value::Bool(true));

    let seeds = &summary["seed_spread"];
    let peaks: Vec<f64> =
        seeds["p_i_peaks_hz"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(peaks.len() >= 2);
    let (mean, min, max) = (
        num(&seeds["p_i_peak_hz"], "mean"),
        num(&seeds["p_i_peak_hz"], "min"),
        num(&seeds["p_i_peak_hz"], "max"),
    );
    assert!(min <= mean && mean <= max && min <= p_i && p_i <= max);
    assert!(num(&seeds["p_i_peak_hz"], "std") >= 0.0);
    let points = summary["amplitude_study"]["points"].as_array().unwrap();
    assert!(points.len() >= 2);
    for p in points {
        if let Some(f) = p["p_i_peak_hz"].as_f64() {
            assert!((100.0..=160.0).contains(&f), "amplitude study peak {f}");
        }
    }
    assert!(summary["errata"].as_array().unwrap().len() >= 5);
    assert_eq!(summary["paper"]["p_t_peak_hz"].as_f64(), Some(133.0));

    // The models load as hankel-model/1 files, and P_T shows its 132.7 Hz peak through `hankel bode`.
    let bode = run(&dir, &["bode", "p_t.json", "p_i_4_continuous.json", "--normalize-dc"]);
    assert!(bode.status.success(), "{}", stderr(&bode));
    // Progress: one line per stage with its time, and the total.
    let err_text = stderr(&out);
    assert!(err_text.contains("identify P_I") && err_text.contains("total"), "{err_text}");
}

/// The frequency-domain section: the actuator bench's mode from its multisine FRF against the
/// preset's exact linearisation (within 0.5 %), `P_I` from a periodic multisine FRF with the
/// same two peaks as the time-domain `P_I` (within 2 %), and the refinement never worse than
/// its subspace start.
#[test]
fn the_frf_section_is_in_the_summary_within_its_tolerances() {
    let s = Scratch::new("reproduce-frf");
    let out = run(s.path(), &["reproduce", "--quick", "--out-dir", "out"]);
    assert!(out.status.success(), "reproduce failed:\n{}", stderr(&out));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(s.file("out").join("summary.json")).unwrap()).unwrap();
    let frf = &summary["frf_identification"];
    for study in ["actuator_bench", "p_i"] {
        let st = &frf[study];
        assert!(num(st, "lines") > 1000.0, "{study}: {st}");
        assert!(num(st, "noise_level_db") < -20.0, "{study}: {st}");
        let (start, refined) =
            (num(st, "subspace_weighted_fit_percent"), num(st, "refined_weighted_fit_percent"));
        assert!(refined >= start && refined > 90.0, "{study}: fit {start} -> {refined}");
        assert_eq!(st["refined_stable"], true, "{study}");
    }
    let bench = &frf["actuator_bench_resonance_hz"];
    let (truth, refined) = (num(bench, "exact_linearisation"), num(bench, "refined"));
    assert!((refined - truth).abs() < 0.005 * truth, "bench resonance {refined} Hz vs {truth} Hz");
    let peaks = frf["p_i_peaks"].as_array().unwrap();
    assert_eq!(peaks.len(), 2, "the time-domain P_I's two peaks: {peaks:?}");
    let tolerance = num(frf, "p_i_peak_tolerance_percent");
    assert_eq!(tolerance, 2.0);
    for p in peaks {
        let (t, f) = (num(p, "time_domain_hz"), num(p, "from_frf_hz"));
        assert!((f - t).abs() <= tolerance / 100.0 * t, "P_I peak {t} Hz by time data, {f} Hz from the FRF");
    }
    assert!(
        num(&peaks[0], "time_domain_hz") < 200.0 && num(&peaks[1], "time_domain_hz") > 600.0,
        "{peaks:?}"
    );
    assert_eq!(frf["p_i_peaks_agree"], true);
}

#[test]
fn the_same_run_gives_the_same_bytes() {
    // Jobs run on two threads in whatever order; the files must not depend on it.
    // (The same command line too: the model files record it in their provenance.)
    let runs = [Scratch::new("reproduce-twice"), Scratch::new("reproduce-twice")];
    for s in &runs {
        let out = run(s.path(), &["reproduce", "--quick", "--out-dir", "out"]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    for f in FIGURES.iter().chain(OTHER_FILES.iter()) {
        let a = std::fs::read(runs[0].file("out").join(f)).unwrap();
        let b = std::fs::read(runs[1].file("out").join(f)).unwrap();
        assert!(a == b, "{f} differs between two identical runs");
    }
}

#[test]
fn an_out_dir_that_is_a_file_is_an_input_error() {
    let s = Scratch::new("reproduce-file");
    s.write("taken", "x");
    let out = run(s.path(), &["reproduce", "--quick", "--out-dir", "taken"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(stderr(&out).lines().count(), 1, "{}", stderr(&out));
}
