//! Runs the built `hankel` binary on small hand-written inputs: exit statuses and one-line errors.

use std::path::PathBuf;
use std::process::{Command, Output};

fn hankel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hankel")).args(args).output().expect("the hankel binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hankel-smoke-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// ẍ + 2ζω ẋ + ω² x = u with ω = 2π·133 Hz, ζ = 0.2: written by hand, only a, b, c, d.
const OSCILLATOR: &str =
    r#"{"a": [[0, 1], [-698296.0, -334.2]], "b": [[0], [1]], "c": [[1, 0]], "d": [[0]], "label": "P_T"}"#;

#[test]
fn show_reports_order_poles_and_dc_gain() {
    let dir = scratch("show");
    let model = dir.join("osc.json");
    std::fs::write(&model, OSCILLATOR).unwrap();
    let out = hankel(&["show", model.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("continuous"), "{text}");
    assert!(text.contains("order 2"), "{text}");
    // ω_n = √698296 rad/s = 132.996 Hz; ζ = 334.2 / (2 √698296) = 0.2000.
    assert!(text.contains("132.996"), "{text}");
    assert!(text.contains("0.2000"), "{text}");
    assert!(text.contains("stable: yes"), "{text}");

    let out = hankel(&["show", model.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["order"], 2);
    assert_eq!(v["continuous"], true);
    let dc = v["dc_gain"][0][0].as_f64().unwrap();
    assert!((dc - 1.0 / 698296.0).abs() < 1e-15, "{dc}");
    let f = v["poles"][0]["f_n_hz"].as_f64().unwrap();
    assert!((f - 698296f64.sqrt() / (2.0 * std::f64::consts::PI)).abs() < 1e-9);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_input_exits_2_with_one_line_naming_the_file() {
    let dir = scratch("bad");
    let missing = dir.join("missing.json");
    let out = hankel(&["show", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains("missing.json"), "{err}");

    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"a": [[1, 2]], "b": [[1]], "c": [[1]], "d": [[0]]}"#).unwrap();
    let out = hankel(&["show", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("bad.json") && err.contains("key `a`"), "{err}");

    // clap's own usage errors also exit 2.
    assert_eq!(hankel(&["show", "--no-such-flag"]).status.code(), Some(2));
    std::fs::remove_dir_all(dir).unwrap();
}

fn repo_data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

#[test]
fn reduce_reproduces_slicot_ab09ad() {
    // SLICOT AB09AD's example (7 states, 2 inputs, 3 outputs); its documented results: HSV
    // 2.5139 2.0846 1.9178 0.7666 0.5473 0.0253 0.0246, reduced order 5.
    let dir = scratch("reduce");
    let model = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/ab09ad.json");
    let out = dir.join("r5.json");
    let o = hankel(&[
        "reduce",
        model.to_str().unwrap(),
        "--order",
        "5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["order"], 5);
    let hsv: Vec<f64> =
        v["hankel_singular_values"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let slicot = [2.5139, 2.0846, 1.9178, 0.7666, 0.5473, 0.0253, 0.0246];
    assert_eq!(hsv.len(), 7);
    for (a, b) in hsv.iter().zip(slicot) {
        assert!((a - b).abs() < 6e-5, "{hsv:?}");
    }
    let bound = v["error_bound"].as_f64().unwrap();
    assert!((bound - 2.0 * (hsv[5] + hsv[6])).abs() < 1e-12);
    let reduced: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(reduced["a"].as_array().unwrap().len(), 5);
    // An order the model cannot be reduced to is bad input, and nothing is written.
    let bad = dir.join("bad.json");
    let o = hankel(&["reduce", model.to_str().unwrap(), "--order", "9", "--out", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!bad.exists());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn identify_reproduces_slicot_ib01ad_singular_values() {
    // The DaISy dryer data = SLICOT IB01AD's example: NOBR = 15, singular values
    // 69.8841 14.9963 3.6675 1.9677 0.3000 ..., order 4.
    let data = repo_data("data/daisy/dryer.dat");
    if !data.exists() {
        return;
    }
    let dir = scratch("identify");
    let out = dir.join("dryer.json");
    let svg = dir.join("sv.svg");
    let o = hankel(&[
        "identify",
        data.to_str().unwrap(),
        "--input",
        "1",
        "--output",
        "2",
        "--fs",
        "12.5",
        "--horizon",
        "15",
        "--method",
        "moesp",
        "--order",
        "gap",
        "--out",
        out.to_str().unwrap(),
        "--svd-svg",
        svg.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["order"], 4);
    let sv: Vec<f64> = v["singular_values"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    for (a, b) in sv.iter().zip([69.8841, 14.9963, 3.6675, 1.9677, 0.3000]) {
        assert!((a - b).abs() < 6e-4, "{sv:?}");
    }
    let model: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let prov = &model["provenance"];
    assert_eq!(prov["method"], "moesp");
    assert_eq!(prov["data"][0]["sha256"].as_str().unwrap().len(), 64);
    assert!(prov["command"].as_str().unwrap().contains("identify"));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("order 4"));

    // A missing column is a data error: exit 2, one line naming the file, nothing written.
    let out2 = dir.join("none.json");
    let o = hankel(&[
        "identify",
        data.to_str().unwrap(),
        "--input",
        "7",
        "--output",
        "2",
        "--fs",
        "12.5",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("dryer.dat"), "{err}");
    assert!(!out2.exists());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn theory_reproduces_table_i_and_the_133_hz_resonance() {
    let dir = scratch("theory");
    let pt = dir.join("pt.json");
    let o = hankel(&["theory", "--json", "--out", pt.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // Table I: m_eq = 390 mg, k_eq = 344.8 N/m; the paper's P_T resonance: 133 Hz.
    assert!((v["m_eq_kg"].as_f64().unwrap() - 390e-6).abs() / 390e-6 < 0.002);
    assert!((v["k_eq_n_per_m"].as_f64().unwrap() - 344.8).abs() / 344.8 < 0.001);
    assert!((v["f_peak_hz"].as_f64().unwrap() - 133.0).abs() < 0.5);
    for key in ["b_eq_n_s_per_m", "zeta", "f_n_hz", "f_d_hz"] {
        assert!(v[key].as_f64().is_some(), "{key}");
    }
    // The written P_T shows the same resonance through `bode`.
    let o = hankel(&["bode", pt.to_str().unwrap(), "--fmin", "10", "--fmax", "1000", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = b["models"][0]["channels"][0]["peaks"][0]["freq_hz"].as_f64().unwrap();
    assert!((f - v["f_peak_hz"].as_f64().unwrap()).abs() < 1e-6, "{f}");
    // A bad operating point is bad input.
    assert_eq!(hankel(&["theory", "--alpha", "120"]).status.code(), Some(2));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn design_transmission_finds_the_papers_l1_and_writes_the_contract_columns() {
    let dir = scratch("design");
    let csv = dir.join("tr.csv");
    let o = hankel(&["design", "transmission", "--optimize", "--csv", csv.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let g: Vec<f64> =
        v["optimized"]["geometry_um"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    // The paper's optimum: L1 = 312 µm, L2 − L4 = 400 − 498 = −98 µm (L2, L4 enter only as a difference).
    assert!((g[0] - 312.0).abs() < 1.0, "{g:?}");
    assert!((g[1] - g[3] + 98.0).abs() < 1.0, "{g:?}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("x_um,phi_deg,phi_linear_deg"), "{}", &text[..60]);
    // 101 samples from −250 to 250 µm in steps of 5; the lever is x/L3 = ±47.75° at the ends.
    assert_eq!(text.lines().count(), 102);
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|c| c.parse().unwrap()).collect();
    assert_eq!(last[0], 250.0);
    assert!((last[2] - (250e-6f64 / 300e-6).to_degrees()).abs() < 1e-9);

    let o = hankel(&["design", "l3-sweep", "--json", "--svg-dir", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let l3 = v["optimal_l3_m"].as_f64().unwrap();
    assert!(l3 > 100e-6 && l3 < 1500e-6, "{l3}");
    assert!(dir.join("fig17_l3_resonance.svg").exists() && dir.join("fig18_l3_velocity.svg").exists());
    // Bad geometry is bad input.
    assert_eq!(hankel(&["design", "transmission", "--geometry-um", "300,500"]).status.code(), Some(2));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn simulate_is_deterministic_and_writes_the_sidecar() {
    let dir = scratch("simulate");
    let a = dir.join("a.csv");
    let b = dir.join("b.csv");
    for out in [&a, &b] {
        let o = hankel(&[
            "simulate",
            "--preset",
            "linear",
            "--excitation",
            "chirp",
            "--duration",
            "0.2",
            "--seed",
            "7",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ta, tb, "same seed, same bytes");
    let text = String::from_utf8(ta).unwrap();
    assert!(text.starts_with("t,u,y"), "{}", &text[..40]);
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a.csv.json")).unwrap()).unwrap();
    assert_eq!(sidecar["seed"], 7);
    assert!(sidecar["provenance"]["command"].as_str().unwrap().contains("simulate"));
    // Unknown preset: bad input, nothing written.
    let c = dir.join("c.csv");
    let o = hankel(&["simulate", "--preset", "no-such", "--out", c.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!c.exists());
    std::fs::remove_dir_all(dir).unwrap();
}
