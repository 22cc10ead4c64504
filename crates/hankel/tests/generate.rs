//! `hankel random-model` and `hankel simulate --model`, run as the built binary: deterministic
//! bytes, the recorded poles against the eigenvalues of the written `A`, identification of the
//! generated records recovering those poles, and one-line errors for bad arguments.

use faer::c64;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hankel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hankel")).args(args).output().expect("the hankel binary runs")
}

fn ok(args: &[&str]) -> Output {
    let out = hankel(args);
    assert!(out.status.success(), "hankel {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hankel-generate-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn recorded_poles(model: &Path) -> Vec<c64> {
    json(model)["provenance"]["poles"]
        .as_array()
        .expect("provenance.poles")
        .iter()
        .map(|p| c64::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

fn eigenvalues(model: &Path) -> Vec<c64> {
    let m = lti::Model::from_json_str(&std::fs::read_to_string(model).unwrap()).unwrap();
    lti::poles::eigenvalues(m.system.a().as_ref()).unwrap()
}

/// The largest distance from a pole of either set to the nearest pole of the other.
fn pole_distance(x: &[c64], y: &[c64]) -> f64 {
    assert_eq!(x.len(), y.len());
    let one_way = |x: &[c64], y: &[c64]| {
        x.iter().map(|a| y.iter().map(|b| (a - b).norm()).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max)
    };
    one_way(x, y).max(one_way(y, x))
}

/// The columns of a CSV record written by `simulate --model`.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut cols = vec![Vec::new(); header.len()];
    for line in lines {
        for (c, v) in cols.iter_mut().zip(line.split(',')) {
            c.push(v.parse::<f64>().unwrap());
        }
    }
    (header, cols)
}

fn std_dev(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let dir = scratch("bytes");
    let (model, data) = (dir.join("true.json"), dir.join("data.csv"));
    let sidecar = dir.join("data.csv.json");
    let run = |seed: &str| {
        ok(&[
            "random-model",
            "--states",
            "5",
            "--inputs",
            "2",
            "--outputs",
            "2",
            "--seed",
            seed,
            "--out",
            s(&model),
        ]);
        ok(&[
            "simulate",
            "--model",
            s(&model),
            "--samples",
            "500",
            "--noise",
            "0.1",
            "--seed",
            "9",
            "--out",
            s(&data),
        ]);
        (std::fs::read(&model).unwrap(), std::fs::read(&data).unwrap(), std::fs::read(&sidecar).unwrap())
    };
    let first = run("3");
    let second = run("3");
    assert_eq!(first, second);
    let other = run("4");
    assert_ne!(first.0, other.0);
    assert_ne!(first.1, other.1);
    // No temporaries left beside the results.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["data.csv", "data.csv.json", "true.json"]);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_written_model_has_the_recorded_poles_in_the_radius_band() {
    let dir = scratch("poles");
    for (n, m, p, seed) in [("7", "2", "3", "1"), ("48", "1", "1", "2"), ("1", "1", "1", "3")] {
        let model = dir.join(format!("n{n}.json"));
        ok(&[
            "random-model",
            "--states",
            n,
            "--inputs",
            m,
            "--outputs",
            p,
            "--seed",
            seed,
            "--radius",
            "0.6:0.9",
            "--dt",
            "1e-4",
            "--out",
            s(&model),
        ]);
        let recorded = recorded_poles(&model);
        assert_eq!(recorded.len(), n.parse::<usize>().unwrap());
        let err = pole_distance(&eigenvalues(&model), &recorded);
        assert!(err < 1e-10, "n = {n}: eigenvalues differ from the recorded poles by {err}");
        for z in &recorded {
            assert!(z.norm() > 0.6 - 1e-12 && z.norm() < 0.9 + 1e-12, "n = {n}: |{z:?}| outside [0.6, 0.9]");
        }
        let v = json(&model);
        assert_eq!(v["format"], "hankel-model/1");
        assert_eq!(v["dt"], 1e-4);
        assert_eq!(v["d"].as_array().unwrap().len(), p.parse::<usize>().unwrap());
        // Every command can load it.
        let shown = ok(&["show", s(&model), "--json"]);
        let shown: serde_json::Value = serde_json::from_slice(&shown.stdout).unwrap();
        assert_eq!(shown["order"].as_u64().unwrap(), n.parse::<u64>().unwrap());
        assert_eq!(shown["stable"], true);
    }
    // Without feedthrough D is zero.
    let model = dir.join("nod.json");
    ok(&["random-model", "--states", "3", "--outputs", "2", "--no-feedthrough", "--out", s(&model)]);
    let d = json(&model)["d"].clone();
    assert_eq!(d, serde_json::json!([[0.0], [0.0]]));
    std::fs::remove_dir_all(dir).unwrap();
}

/// Identifies a noise-free record of a random model of known order and compares the poles.
fn identify_recovers(name: &str, n: &str, m: usize, p: usize) {
    let dir = scratch(name);
    let (model, data, found) = (dir.join("true.json"), dir.join("data.csv"), dir.join("found.json"));
    let (m_s, p_s) = (m.to_string(), p.to_string());
    ok(&[
        "random-model",
        "--states",
        n,
        "--inputs",
        &m_s,
        "--outputs",
        &p_s,
        "--seed",
        "42",
        "--out",
        s(&model),
    ]);
    ok(&["simulate", "--model", s(&model), "--samples", "3000", "--seed", "1", "--out", s(&data)]);
    let (header, cols) = read_csv(&data);
    let want: Vec<String> =
        (1..=m).map(|i| format!("u{i}")).chain((1..=p).map(|i| format!("y{i}"))).collect();
    assert_eq!(header, want);
    assert_eq!(cols[0].len(), 3000);
    let ins = want[..m].join(",");
    let outs = want[m..].join(",");
    ok(&[
        "identify",
        s(&data),
        "--input",
        &ins,
        "--output",
        &outs,
        "--fs",
        "1000",
        "--order",
        n,
        "--horizon",
        "10",
        "--detrend",
        "none",
        "--out",
        s(&found),
    ]);
    let err = pole_distance(&eigenvalues(&found), &recorded_poles(&model));
    assert!(err < 1e-6, "{name}: identified poles differ from the true ones by {err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn identification_of_a_noise_free_siso_record_recovers_the_poles() {
    identify_recovers("siso", "4", 1, 1);
}

#[test]
fn identification_of_a_noise_free_2x2_record_recovers_the_poles() {
    identify_recovers("mimo", "6", 2, 2);
}

#[test]
fn noise_is_relative_to_each_output_and_the_input_is_shared() {
    let dir = scratch("noise");
    let model = dir.join("true.json");
    let (clean, noisy) = (dir.join("clean.csv"), dir.join("noisy.csv"));
    ok(&[
        "random-model",
        "--states",
        "4",
        "--inputs",
        "1",
        "--outputs",
        "2",
        "--seed",
        "8",
        "--out",
        s(&model),
    ]);
    ok(&["simulate", "--model", s(&model), "--samples", "20000", "--seed", "5", "--out", s(&clean)]);
    ok(&[
        "simulate",
        "--model",
        s(&model),
        "--samples",
        "20000",
        "--seed",
        "5",
        "--noise",
        "0.2",
        "--out",
        s(&noisy),
    ]);
    let (_, c) = read_csv(&clean);
    let (_, y) = read_csv(&noisy);
    assert_eq!(c[0], y[0], "the same seed drives the same input whatever the noise");
    let side = json(&dir.join("noisy.csv.json"));
    for j in 1..3 {
        let e: Vec<f64> = y[j].iter().zip(&c[j]).map(|(a, b)| a - b).collect();
        let ratio = std_dev(&e) / std_dev(&c[j]);
        // Standard error of a standard deviation from N = 20000 samples: 0.2/√(2N) = 0.001.
        assert!((ratio - 0.2).abs() < 0.006, "output {j}: noise/signal {ratio}");
        let sd = side["noise_std"][j - 1].as_f64().unwrap();
        assert!((sd - 0.2 * std_dev(&c[j])).abs() < 1e-9 * sd, "{sd}");
    }
    assert_eq!(side["samples"], 20000);
    assert_eq!(side["seed"], 5);
    assert_eq!(side["noise"], 0.2);
    assert_eq!(side["model"]["file"], s(&model));
    assert_eq!(side["model"]["sha256"].as_str().unwrap().len(), 64);
    // A binary input is ±1.
    let prbs = dir.join("prbs.csv");
    ok(&["simulate", "--model", s(&model), "--samples", "1000", "--input", "prbs", "--out", s(&prbs)]);
    let (_, b) = read_csv(&prbs);
    assert!(b[0].iter().all(|v| *v == 1.0 || *v == -1.0));
    assert!(b[0].contains(&1.0) && b[0].contains(&-1.0));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_arguments_exit_2_with_one_line_and_write_nothing() {
    let dir = scratch("bad");
    let model = dir.join("true.json");
    ok(&["random-model", "--states", "2", "--out", s(&model)]);
    let out = dir.join("x.json");
    let csv = dir.join("x.csv");
    let continuous = dir.join("cont.json");
    std::fs::write(&continuous, r#"{"a": [[-1]], "b": [[1]], "c": [[1]], "d": [[0]]}"#).unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["random-model", "--states", "3", "--radius", "0.5:1.2", "--out", s(&out)], "--radius"),
        (vec!["random-model", "--states", "3", "--radius", "1.2", "--out", s(&out)], "--radius"),
        (vec!["random-model", "--states", "3", "--radius", "0.5-0.9", "--out", s(&out)], "--radius"),
        (vec!["random-model", "--states", "0", "--out", s(&out)], "--states"),
        (vec!["random-model", "--states", "2", "--inputs", "0", "--out", s(&out)], "--inputs"),
        (vec!["random-model", "--states", "2", "--dt", "0", "--out", s(&out)], "--dt"),
        (
            vec![
                "simulate",
                "--model",
                s(&model),
                "--preset",
                "hmf-2011",
                "--samples",
                "10",
                "--out",
                s(&csv),
            ],
            "--preset",
        ),
        (vec!["simulate", "--model", s(&model), "--fs", "1000", "--samples", "10", "--out", s(&csv)], "--fs"),
        (vec!["simulate", "--model", s(&model), "--out", s(&csv)], "--samples"),
        (vec!["simulate", "--model", s(&model), "--samples", "0", "--out", s(&csv)], "--samples"),
        (
            vec!["simulate", "--model", s(&model), "--samples", "10", "--noise", "-1", "--out", s(&csv)],
            "--noise",
        ),
        (vec!["simulate", "--samples", "10", "--out", s(&csv)], "--model"),
        (vec!["simulate", "--model", s(&continuous), "--samples", "10", "--out", s(&csv)], "continuous"),
        (vec!["simulate", "--model", s(&model), "--samples", "10", "--out", s(&model)], "input"),
    ];
    for (args, needle) in cases {
        let o = hankel(&args);
        let err = String::from_utf8(o.stderr).unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: ") && err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists() && !csv.exists(), "{args:?} wrote a file");
    }
    // The model file it refused to overwrite is intact.
    assert_eq!(eigenvalues(&model).len(), 2);
    std::fs::remove_dir_all(dir).unwrap();
}
