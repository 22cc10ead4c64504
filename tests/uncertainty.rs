//! Models carry their uncertainty (issue "Uncertainty"): identify stores the covariance, and show,
//! bode --confidence, convert, reduce and validate use it. Each test runs the `hankel` binary.
use crate::common::*;
use serde_json::Value;

fn ok(o: &std::process::Output, what: &str) {
    assert!(o.status.success(), "{what} failed: {}{}", stdout(o), stderr(o));
}

fn json_of(o: &std::process::Output) -> Value {
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

/// A known system, a noisy record of it, and a refined model with its covariance.
fn identified(s: &Scratch) {
    ok(
        &run(s.path(), &["random-model", "--states", "4", "--seed", "3", "--out", "truth.json"]),
        "random-model",
    );
    for (file, seed) in [("rec.csv", "5"), ("val.csv", "9")] {
        ok(
            &run(
                s.path(),
                &[
                    "simulate",
                    "--model",
                    "truth.json",
                    "--samples",
                    "4000",
                    "--noise",
                    "0.1",
                    "--seed",
                    seed,
                    "--out",
                    file,
                ],
            ),
            "simulate --model",
        );
    }
    ok(
        &run(
            s.path(),
            &[
                "identify", "rec.csv", "--input", "u1", "--output", "y1", "--order", "4", "--refine",
                "--out", "m.json",
            ],
        ),
        "identify --refine",
    );
}

/// The pole with positive imaginary part nearest `f` Hz in `show --json`.
fn pole_near(show: &Value, f: f64) -> Value {
    show["poles"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["im"].as_f64().unwrap() > 0.0)
        .min_by(|a, b| {
            let da = (a["f_n_hz"].as_f64().unwrap() - f).abs();
            let db = (b["f_n_hz"].as_f64().unwrap() - f).abs();
            da.total_cmp(&db)
        })
        .unwrap()
        .clone()
}

#[test]
fn identify_stores_a_covariance_that_show_reads_and_the_truth_lies_within() {
    let s = Scratch::new("uncertainty-show");
    identified(&s);
    let model: Value = serde_json::from_str(&std::fs::read_to_string(s.file("m.json")).unwrap()).unwrap();
    assert_eq!(model["covariance"]["parametrisation"], "full");
    assert_eq!(model["covariance"]["factor"].as_array().unwrap().len(), 16 + 4 + 4 + 1);
    let truth = json_of(&run(s.path(), &["show", "truth.json", "--json"]));
    let shown = json_of(&run(s.path(), &["show", "m.json", "--json"]));
    for p in truth["poles"].as_array().unwrap().iter().filter(|p| p["im"].as_f64().unwrap() > 0.0) {
        let f_true = p["f_n_hz"].as_f64().unwrap();
        let est = pole_near(&shown, f_true);
        let (f, sd) = (est["f_n_hz"].as_f64().unwrap(), est["f_n_hz_std"].as_f64().unwrap());
        assert!(sd > 0.0 && sd < 0.05 * f, "std {sd} of {f}");
        // 4 standard deviations: fails by chance once in 16 000
        assert!((f - f_true).abs() < 4.0 * sd, "f_n {f} ± {sd} against the truth {f_true}");
        assert!(est["zeta_std"].as_f64().unwrap() > 0.0);
    }
    // without a covariance the keys are absent
    assert!(truth["poles"][0].get("f_n_hz_std").is_none());
    let text = stdout(&run(s.path(), &["show", "m.json"]));
    assert!(text.contains("± std"), "{text}");
}

#[test]
fn bode_confidence_adds_band_columns_that_hold_the_response() {
    let s = Scratch::new("uncertainty-bode");
    identified(&s);
    let o = run(s.path(), &["bode", "m.json", "--confidence", "--csv", "b.csv", "--svg", "b.svg", "--json"]);
    ok(&o, "bode --confidence");
    let summary = json_of(&o);
    let peak = &summary["models"][0]["channels"][0]["peaks"][0];
    assert!(peak["freq_hz_std"].as_f64().unwrap() > 0.0, "{peak}");
    let csv = std::fs::read_to_string(s.file("b.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "freq_hz",
            "m_mag_db",
            "m_phase_deg",
            "m_mag_db_lo",
            "m_mag_db_hi",
            "m_phase_deg_lo",
            "m_phase_deg_hi"
        ]
    );
    let mut strict = 0;
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        // at Nyquist the response is real and its phase exact, so the band may close there
        assert!(v[3] <= v[1] && v[1] <= v[4], "{line}");
        assert!(v[5] <= v[2] && v[2] <= v[6], "{line}");
        strict += usize::from(v[3] < v[1] && v[1] < v[4]);
    }
    assert!(strict > 400, "the band is open at only {strict} of 500 frequencies");
    let svg = std::fs::read_to_string(s.file("b.svg")).unwrap();
    assert!(svg.contains("polygon"), "no shaded band in the SVG");
    // a K out of range is refused
    let o = run(s.path(), &["bode", "m.json", "--confidence", "0", "--csv", "c.csv"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn convert_reduce_and_validate_carry_the_uncertainty() {
    let s = Scratch::new("uncertainty-carry");
    identified(&s);
    ok(&run(s.path(), &["convert", "m.json", "--to", "continuous", "--out", "mc.json"]), "convert");
    let d = json_of(&run(s.path(), &["show", "m.json", "--json"]));
    let c = json_of(&run(s.path(), &["show", "mc.json", "--json"]));
    for (pd, pc) in d["poles"].as_array().unwrap().iter().zip(c["poles"].as_array().unwrap()) {
        // d2c maps each pole's f_n and zeta exactly, so their deviations agree
        let (a, b) = (pd["f_n_hz_std"].as_f64().unwrap(), pc["f_n_hz_std"].as_f64().unwrap());
        assert!((a / b - 1.0).abs() < 1e-3, "{a} vs {b}");
    }
    ok(
        &run(
            s.path(),
            &["identify", "rec.csv", "--input", "u1", "--output", "y1", "--order", "6", "--out", "m6.json"],
        ),
        "identify order 6",
    );
    let o = run(s.path(), &["reduce", "m6.json", "--order", "4", "--out", "r4.json"]);
    ok(&o, "reduce");
    assert!(stdout(&o).contains("covariance carried"), "{}", stdout(&o));
    let r = json_of(&run(s.path(), &["show", "r4.json", "--json"]));
    assert!(r["poles"][0]["f_n_hz_std"].as_f64().is_some());
    // to an order whose parameters are fewer than the original covariance's rank: the stored
    // factor shrinks to the reduced model's rank and the file reads back
    ok(&run(s.path(), &["reduce", "m6.json", "--order", "2", "--out", "r2.json"]), "reduce to 2");
    let r = json_of(&run(s.path(), &["show", "r2.json", "--json"]));
    assert!(r["poles"][0]["f_n_hz_std"].as_f64().is_some(), "{r}");
    // and not when asked not to, with the reason said
    let o =
        run(s.path(), &["reduce", "m6.json", "--order", "4", "--covariance", "never", "--out", "rn.json"]);
    ok(&o, "reduce --covariance never");
    assert!(stdout(&o).contains("not carried over: --covariance never"), "{}", stdout(&o));
    let r = json_of(&run(s.path(), &["show", "rn.json", "--json"]));
    assert!(r["poles"][0]["f_n_hz_std"].is_null(), "{r}");
    let o = run(s.path(), &["validate", "m.json", "val.csv", "--input", "u1", "--output", "y1", "--json"]);
    ok(&o, "validate");
    let v = json_of(&o);
    let interval = &v["simulation_fit_percent_interval_95"][0][0];
    let (lo, hi) = (interval[0].as_f64().unwrap(), interval[1].as_f64().unwrap());
    assert!(lo < hi && hi <= 100.0, "{interval}");
}

#[test]
fn covariance_never_and_a_bad_factor() {
    let s = Scratch::new("uncertainty-never");
    identified(&s);
    ok(
        &run(
            s.path(),
            &[
                "identify",
                "rec.csv",
                "--input",
                "u1",
                "--output",
                "y1",
                "--order",
                "4",
                "--covariance",
                "never",
                "--out",
                "n.json",
            ],
        ),
        "identify --covariance never",
    );
    let model: Value = serde_json::from_str(&std::fs::read_to_string(s.file("n.json")).unwrap()).unwrap();
    assert!(model.get("covariance").is_none());
    // a factor with the wrong number of rows names the key
    let mut bad: Value = serde_json::from_str(&std::fs::read_to_string(s.file("m.json")).unwrap()).unwrap();
    bad["covariance"]["factor"].as_array_mut().unwrap().pop();
    s.write("bad.json", &bad.to_string());
    let o = run(s.path(), &["show", "bad.json"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("covariance.factor"), "{}", stderr(&o));
}
