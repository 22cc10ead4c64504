//! One number for each fact: the README's numbers about the full reproduction (read by pattern)
//! are summary.json's, rounded as printed; `hankel theory --json` gives the same P_T and the same
//! errata; the report states the same misprint count.
use crate::common::*;
use serde_json::Value;

/// The text after the first occurrence of `prefix` (README lines are rewrapped: whitespace runs
/// count as one space).
fn after<'a>(text: &'a str, prefix: &str) -> &'a str {
    let i = text.find(prefix).unwrap_or_else(|| panic!("README: `{prefix}` not found"));
    &text[i + prefix.len()..]
}

/// The numbers at the start of `text`, separated by `, `, up to the first character that is not
/// part of the list.
fn list(text: &str) -> Vec<f64> {
    let end = text.find(|c: char| !(c.is_ascii_digit() || ".,+- ".contains(c))).unwrap_or(text.len());
    text[..end].split(',').filter_map(|w| w.trim().parse().ok()).collect()
}

fn first(text: &str) -> f64 {
    *list(text).first().unwrap_or_else(|| panic!("no number at `{}`", &text[..text.len().min(40)]))
}

fn same(what: &str, printed: f64, value: f64, decimals: i32) {
    let scale = 10f64.powi(decimals);
    assert!(
        ((value * scale).round() - printed * scale).abs() < 0.5,
        "{what}: the README says {printed}, the run gives {value}"
    );
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn the_readme_the_report_theory_and_summary_agree() {
    let readme = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    let readme = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    let s = Scratch::new("numbers");
    let out = run(s.path(), &["reproduce", "--out-dir", "out"]);
    assert!(out.status.success(), "reproduce failed:\n{}", stderr(&out));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(s.file("out").join("summary.json")).unwrap()).unwrap();
    let theory = run(s.path(), &["theory", "--json"]);
    assert!(theory.status.success(), "{}", stderr(&theory));
    let theory: Value = serde_json::from_str(&stdout(&theory)).unwrap();

    // The tour's last line and table.
    let line = after(&readme, "P_T resonance ");
    same("P_T resonance", first(line), f(&summary["p_t_peak_hz"]), 1);
    same("P_I resonance", first(after(line, "P_I resonance ")), f(&summary["p_i_peak_hz"]), 1);
    same("error", first(after(line, "error ")), f(&summary["error_percent"]), 1);
    let row = after(&readme, "| `P_T` resonance (magnitude peak) | 133 Hz | ");
    same("P_T in the table", first(row), f(&summary["p_t_peak_hz"]), 1);
    let row = after(&readme, "| `P_I` resonance | 127 Hz | ");
    same("P_I in the table", first(row), f(&summary["p_i_peak_hz"]), 1);
    let seeds = &summary["seed_spread"];
    let n = seeds["p_i_peak_hz"]["n"].as_u64().unwrap();
    let spread = after(row, &format!("({n} seeds: "));
    same("seed mean", first(spread), f(&seeds["p_i_peak_hz"]["mean"]), 2);
    same("seed std", first(after(spread, "± ")), f(&seeds["p_i_peak_hz"]["std"]), 2);
    // What one experiment says (the README's section on how sure a model is).
    let line = after(&readme, "from the one Fig. 5 experiment, P_I's resonance is ");
    same("P_I with its std", first(line), f(&summary["p_i_peak_hz"]), 2);
    same("P_I's std from one experiment", first(after(line, "± ")), f(&summary["p_i_peak_hz_std"]), 3);
    same("P_T − P_I", first(after(line, "P_T − P_I = ")), f(&summary["p_t_minus_p_i_hz"]), 2);
    same(
        "seed spread beside it",
        first(after(line, "the spread over 8 seeds is ")),
        f(&seeds["p_i_peak_hz"]["std"]),
        2,
    );
    let row = after(&readme, "| error | ≈ 5 % | ");
    same("error in the table", first(row), f(&summary["error_percent"]), 1);
    let spread = after(row, &format!("({n} seeds: "));
    same("seed error mean", first(spread), f(&seeds["error_percent"]["mean"]), 2);
    same("seed error std", first(after(spread, "± ")), f(&seeds["error_percent"]["std"]), 2);

    // P_T, in the README, summary.json and `hankel theory`.
    let p_t = &summary["p_t"];
    for (key, theory_key) in [
        ("f_peak_hz", "f_peak_hz"),
        ("f_n_hz", "f_n_hz"),
        ("zeta", "zeta"),
        ("b_eq_n_s_per_m", "b_eq_n_s_per_m"),
    ] {
        assert!((f(&p_t[key]) - f(&theory[theory_key])).abs() < 1e-12 * f(&p_t[key]).abs(), "{key}");
    }
    same("f_n", first(after(&readme, "not ω_n (")), f(&p_t["f_n_hz"]), 1);
    same("f_d", first(after(&readme, "or ω_d (")), f(&p_t["f_d_hz"]), 1);
    same("b_eq", first(after(&readme, "(that gives ")), f(&p_t["b_eq_n_s_per_m"]), 4);
    same("zeta", first(after(&readme, "linearisation point (ζ = ")), f(&p_t["zeta"]), 3);

    // The errata: one count everywhere.
    let counts = &summary["errata_counts"];
    let (entries, misprints) = (f(&counts["entries"]), f(&counts["misprints"]));
    assert_eq!(theory["errata"].as_array().unwrap().len() as f64, entries);
    let errata = after(&readme, "The errata list has ");
    same("errata entries", first(errata), entries, 0);
    same("misprints", first(after(errata, "entries: ")), misprints, 0);
    same("not misprints", first(after(errata, "values, and ")), entries - misprints, 0);
    let html = std::fs::read_to_string(s.file("out").join("report.html")).unwrap();
    let stated = format!("{entries} entries: {misprints} misprints");
    assert!(html.contains(&stated), "the report does not say `{stated}`");

    // The amplitude study: every level, stroke, resonance and damping ratio.
    let points = summary["amplitude_study"]["points"].as_array().unwrap();
    let levels = list(after(&readme, "eight drive levels ("));
    let strokes = list(after(&readme, "V RMS; stroke "));
    let peaks = list(after(&readme, "resonance stays within 3 Hz ("));
    let zetas = list(after(&readme, "damping ratio rises from 0.052 to 0.175 ("));
    assert_eq!(points.len(), 8, "the README speaks of eight drive levels");
    for (what, printed, key, decimals) in [
        ("drive level", &levels, "amplitude_v_rms", 2),
        ("stroke", &strokes, "stroke_pp_deg", 1),
        ("resonance", &peaks, "p_i_peak_hz", 1),
        ("damping ratio", &zetas, "p_i_damping_ratio", 3),
    ] {
        assert_eq!(printed.len(), points.len(), "README: {printed:?} for the {what}s");
        for (p, v) in printed.iter().zip(points) {
            same(what, *p, f(&v[key]), decimals);
        }
    }
    let spread = peaks.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
        - peaks.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    assert!(spread <= 3.0, "the README says within 3 Hz: {spread}");
    same(
        "headline stroke",
        first(after(&readme, "The headline run at 1.8 V strokes ")),
        f(&summary["experiment"]["stroke_pp_deg"]),
        0,
    );
}
