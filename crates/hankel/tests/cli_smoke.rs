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
    let f = v["poles"][0]["natural_frequency_hz"].as_f64().unwrap();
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
