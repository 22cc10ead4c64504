//! The first try works: the flows a newcomer types, with the defaults only (issue "First try
//! works"). Each test runs the `hankel` binary as a user would.
use crate::common::*;
use serde_json::Value;

fn ok(o: &std::process::Output, what: &str) {
    assert!(o.status.success(), "{what} failed: {}{}", stdout(o), stderr(o));
}

fn json_of(o: &std::process::Output) -> Value {
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

/// The two tallest peaks (Hz) inside the band the model's data excited, from `bode --json`.
fn dominant_supported_peaks(bode: &Value, model: usize) -> Vec<f64> {
    let channel = &bode["models"][model]["channels"][0];
    let mut peaks: Vec<(f64, f64)> = channel["peaks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["in_excited_band"].as_bool() != Some(false))
        .map(|p| (p["freq_hz"].as_f64().unwrap(), p["magnitude_db"].as_f64().unwrap()))
        .collect();
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut top: Vec<f64> = peaks.iter().take(2).map(|p| p.0).collect();
    top.sort_by(f64::total_cmp);
    top
}

/// The paper's flow with defaults: simulate, identify at order 48, reduce to 4. Both models
/// resonate within 5 % of 127 Hz and 6 % of 750 Hz, for seeds that once failed (a crash in the
/// B, D least squares, a 4.5 kHz noise mode kept by the reduction, a spurious 100 Hz mode).
#[test]
fn the_papers_flow_with_defaults() {
    let s = Scratch::new("first-try-paper");
    for seed in ["1", "2", "5", "7", "8"] {
        ok(
            &run(s.path(), &["simulate", "--preset", "hmf-2011", "--seed", seed, "--out", "fly.csv"]),
            "simulate",
        );
        let id = run(
            s.path(),
            &["identify", "fly.csv", "--input", "u", "--output", "y", "--order", "48", "--out", "p48.json"],
        );
        ok(&id, "identify");
        assert!(stderr(&id).contains("from the time column `t`"), "{}", stderr(&id));
        let red = run(s.path(), &["reduce", "p48.json", "--order", "4", "--out", "p4.json"]);
        ok(&red, "reduce");
        let bode =
            run(s.path(), &["bode", "p48.json", "p4.json", "--normalize-dc", "--points", "3000", "--json"]);
        ok(&bode, "bode");
        let bode = json_of(&bode);
        for (k, name) in ["order 48", "order 4"].iter().enumerate() {
            let peaks = dominant_supported_peaks(&bode, k);
            assert_eq!(peaks.len(), 2, "seed {seed}, {name}: {peaks:?}");
            assert!((peaks[0] - 127.0).abs() / 127.0 < 0.05, "seed {seed}, {name}: {peaks:?}");
            assert!((peaks[1] - 750.0).abs() / 750.0 < 0.06, "seed {seed}, {name}: {peaks:?}");
        }
        std::fs::remove_file(s.file("fly.csv")).unwrap();
    }
}

/// A log written by `simulate --model` (columns u1, y1, no time column) identifies from its
/// sidecar; a headerless file without one is refused with the flags to give.
#[test]
fn the_sample_time_comes_from_the_sidecar_or_a_time_column() {
    let s = Scratch::new("first-try-dt");
    ok(
        &run(
            s.path(),
            &["random-model", "--states", "2", "--seed", "3", "--dt", "0.01", "--out", "true.json"],
        ),
        "random-model",
    );
    ok(
        &run(
            s.path(),
            &["simulate", "--model", "true.json", "--samples", "2000", "--seed", "4", "--out", "data.csv"],
        ),
        "simulate",
    );
    let id = run(
        s.path(),
        &[
            "identify", "data.csv", "--input", "u1", "--output", "y1", "--order", "2", "--out", "m.json",
            "--json",
        ],
    );
    ok(&id, "identify");
    assert!(stderr(&id).contains("sidecar") && stderr(&id).contains("data.csv.json"), "{}", stderr(&id));
    assert!((json_of(&id)["dt"].as_f64().unwrap() - 0.01).abs() < 1e-15);
    let text = std::fs::read_to_string(s.file("data.csv")).unwrap();
    let body: String = text.lines().skip(1).map(|l| format!("{}\n", l.replace(',', " "))).collect();
    s.write("plain.dat", &body);
    let e = run(
        s.path(),
        &["identify", "plain.dat", "--input", "1", "--output", "2", "--order", "2", "--out", "p.json"],
    );
    assert_eq!(e.status.code(), Some(2), "{}", stderr(&e));
    assert!(stderr(&e).contains("--fs") && stderr(&e).contains("plain.dat"), "{}", stderr(&e));
    assert!(!s.file("p.json").exists());
}

/// `reduce` of a model with unstable poles reduces its stable part and says what it dropped;
/// `--keep-unstable` keeps them whole; a model without states is refused plainly.
#[test]
fn reduce_handles_unstable_and_static_models() {
    let s = Scratch::new("first-try-reduce");
    // Poles 0.5, 0.8, 0.3 and 1.2 (unstable).
    s.write(
        "m.json",
        r#"{"a": [[0.5,0,0,0],[0,0.8,0,0],[0,0,0.3,0],[0,0,0,1.2]], "b": [[1],[1],[1],[1]], "c": [[1,1,1,1]], "d": [[0]], "dt": 1}"#,
    );
    let r = run(s.path(), &["reduce", "m.json", "--order", "2", "--out", "r.json", "--json"]);
    ok(&r, "reduce");
    assert!(stderr(&r).contains("warning: 1 unstable pole(s) dropped"), "{}", stderr(&r));
    assert_eq!(json_of(&r)["unstable_states_dropped"], 1);
    let k =
        run(s.path(), &["reduce", "m.json", "--order", "2", "--keep-unstable", "--out", "k.json", "--json"]);
    ok(&k, "reduce --keep-unstable");
    assert_eq!(json_of(&k)["unstable_states_kept"], 1);
    s.write("static.json", r#"{"a": [], "b": [], "c": [], "d": [[2]], "dt": 1}"#);
    let st = run(s.path(), &["reduce", "static.json", "--order", "1", "--out", "s.json"]);
    assert_eq!(st.status.code(), Some(2));
    assert!(stderr(&st).contains("no states"), "{}", stderr(&st));
}

/// `validate` names the channels by the data's columns; `bode` warns on an unstable model and
/// reports no peak at or above Nyquist (aliases of DC at multiples of fs).
#[test]
fn validate_names_and_bode_peaks() {
    let s = Scratch::new("first-try-names");
    ok(
        &run(
            s.path(),
            &["random-model", "--states", "2", "--seed", "5", "--dt", "0.01", "--out", "true.json"],
        ),
        "random-model",
    );
    ok(
        &run(
            s.path(),
            &["simulate", "--model", "true.json", "--samples", "1500", "--seed", "6", "--out", "est.csv"],
        ),
        "simulate",
    );
    let csv = std::fs::read_to_string(s.file("est.csv")).unwrap().replacen("u1,y1", "uVal,yVal", 1);
    s.write("val.csv", &csv);
    ok(
        &run(
            s.path(),
            &["identify", "est.csv", "--input", "u1", "--output", "y1", "--order", "2", "--out", "m.json"],
        ),
        "identify",
    );
    let v = run(
        s.path(),
        &["validate", "m.json", "val.csv", "--input", "uVal", "--output", "yVal", "--fs", "100", "--json"],
    );
    ok(&v, "validate");
    let out = stdout(&v);
    assert!(out.contains("yVal") && !out.contains("\"y1\""), "{out}");
    assert!(stderr(&v).contains("validated against the columns uVal -> yVal"), "{}", stderr(&v));
    // A lightly damped discrete model at fs = 100 Hz, asked up to 1 kHz.
    s.write(
        "lowfs.json",
        r#"{"a": [[1.8,-0.9],[1,0]], "b": [[1],[0]], "c": [[0,1]], "d": [[0]], "dt": 0.01}"#,
    );
    let b =
        run(s.path(), &["bode", "lowfs.json", "--fmin", "1", "--fmax", "1000", "--points", "2000", "--json"]);
    ok(&b, "bode");
    for p in json_of(&b)["models"][0]["channels"][0]["peaks"].as_array().unwrap() {
        assert!(p["freq_hz"].as_f64().unwrap() < 50.0, "peak at or above Nyquist: {p}");
    }
    s.write("unstable.json", r#"{"a": [[1.1]], "b": [[1]], "c": [[1]], "d": [[0]], "dt": 0.01}"#);
    let u = run(s.path(), &["bode", "unstable.json", "--fmax", "40"]);
    ok(&u, "bode unstable");
    assert!(stdout(&u).contains("warning") && stdout(&u).contains("unstable"), "{}", stdout(&u));
}

/// `--order auto` chooses by held-out validation a stable order whose validation fit on the
/// literature's split is within 5 points of the best order's (1..=12), and `--explain` says why
/// each candidate lost.
#[test]
fn order_auto_is_stable_and_close_to_the_best() {
    let s = Scratch::new("first-try-auto");
    let daisy = repo_root().join("data/daisy");
    // The evaporator is left out: its estimation record drifts, and the order that validates best
    // on the literature's split (60 %) is not the one its own last third favours (46 %).
    let cases: [(&str, &str, &str, &str, &str, &str); 2] = [
        ("dryer.dat", "1", "2", "15", "1:1000", "1:1000"),
        ("CD_player_arm.dat", "1,2", "3,4", "15", "1:1024", "1025:2048"),
    ];
    let fit = |model: &str, file: &str, inp: &str, out: &str, range: &str| -> f64 {
        let path = daisy.join(file);
        let v = run(
            s.path(),
            &[
                "validate",
                model,
                path.to_str().unwrap(),
                "--input",
                inp,
                "--output",
                out,
                "--fs",
                "1",
                "--range",
                range,
                "--json",
            ],
        );
        ok(&v, "validate");
        let fits: Vec<f64> = json_of(&v)["experiments"][0]["outputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["simulation_fit_percent"].as_f64().unwrap())
            .collect();
        fits.iter().sum::<f64>() / fits.len() as f64
    };
    for (file, inp, out, horizon, est, val) in cases {
        let path = daisy.join(file);
        let p = path.to_str().unwrap();
        let auto = run(
            s.path(),
            &[
                "identify",
                p,
                "--input",
                inp,
                "--output",
                out,
                "--fs",
                "1",
                "--horizon",
                horizon,
                "--range",
                est,
                "--explain",
                "--out",
                "auto.json",
                "--json",
            ],
        );
        ok(&auto, "identify --order auto");
        let j = json_of(&auto);
        assert_eq!(j["stable"], true, "{file}");
        let text = stderr(&auto);
        assert!(text.contains("rejected:") && text.contains("chosen:"), "{text}");
        let chosen = fit("auto.json", file, inp, out, val);
        let mut best = f64::NEG_INFINITY;
        for n in 1..=12 {
            let o = run(
                s.path(),
                &[
                    "identify",
                    p,
                    "--input",
                    inp,
                    "--output",
                    out,
                    "--fs",
                    "1",
                    "--horizon",
                    horizon,
                    "--range",
                    est,
                    "--order",
                    &n.to_string(),
                    "--out",
                    "n.json",
                ],
            );
            if o.status.success() {
                best = best.max(fit("n.json", file, inp, out, val));
            }
        }
        assert!(
            chosen >= best - 5.0,
            "{file}: order {} fits {chosen:.2} %, the best of 1..=12 {best:.2} %",
            j["order"]
        );
    }
}

/// `--refine` from an unstable start returns a stable model and says it stabilised the start.
#[test]
fn refine_stabilises_an_unstable_start() {
    let s = Scratch::new("first-try-refine");
    let dryer = repo_root().join("data/daisy/dryer.dat");
    let p = dryer.to_str().unwrap();
    let r = run(
        s.path(),
        &[
            "identify",
            p,
            "--input",
            "1",
            "--output",
            "2",
            "--fs",
            "12.5",
            "--horizon",
            "15",
            "--method",
            "pi-moesp",
            "--order",
            "4",
            "--allow-unstable",
            "--refine",
            "--out",
            "r.json",
            "--json",
        ],
    );
    ok(&r, "identify --refine");
    assert_eq!(json_of(&r)["stable"], true, "{}", stdout(&r));
    assert!(stderr(&r).contains("were reflected into the unit circle"), "{}", stderr(&r));
}

/// Every option with a value states its default in `--help`.
#[test]
fn help_states_the_defaults() {
    let s = Scratch::new("first-try-help");
    let h = run(s.path(), &["identify", "--help"]);
    ok(&h, "identify --help");
    let text = stdout(&h);
    assert!(text.contains("max(10, ceil(n/l) + 2)"), "{text}");
    assert!(text.contains("[default: auto]"), "{text}");
}

/// The simulation fit of the first output from `validate --json`.
fn validated_fit(o: &std::process::Output) -> f64 {
    let v = json_of(o);
    v["experiments"][0]["outputs"][0]["simulation_fit_percent"]
        .as_f64()
        .unwrap_or_else(|| panic!("no fit in {v}"))
}

/// A model identified with `--detrend` stores what was removed (`offsets`) and every consumer
/// applies it: validating the raw record scores what validating the detrended one scores, in
/// memory and streamed alike, and `simulate --model` writes a record about the operating point.
#[test]
fn detrending_offsets_travel_with_the_model() {
    let s = Scratch::new("first-try-offsets");
    let dryer = repo_root().join("data/daisy/dryer.dat");
    let p = dryer.to_str().unwrap();
    let cols = ["--input", "1", "--output", "2", "--fs", "12.5", "--range", "1:500"];
    for how in ["mean", "linear"] {
        let mut offsets = Vec::new();
        for stream in [false, true] {
            let mut args = vec!["identify", p];
            args.extend(cols);
            args.extend(["--order", "4", "--detrend", how, "--out", "m.json"]);
            if stream {
                args.push("--stream");
            }
            ok(&run(s.path(), &args), "identify --detrend");
            let model: Value =
                serde_json::from_str(&std::fs::read_to_string(s.file("m.json")).unwrap()).unwrap();
            let off = model["offsets"].clone();
            assert!(off["u0"][0].as_f64().is_some(), "{how}: no offsets in {model}");
            assert_eq!(off["u_slope"].is_array(), how == "linear", "{how}: {off}");
            offsets.push(off);

            let mut raw = vec!["validate", "m.json", p];
            raw.extend(cols);
            raw.push("--json");
            let raw_fit = validated_fit(&run(s.path(), &raw));
            let mut detrended = raw.clone();
            detrended.extend(["--detrend", how]);
            let detrended_fit = validated_fit(&run(s.path(), &detrended));
            assert!(
                (raw_fit - detrended_fit).abs() < 0.01,
                "{how}, stream {stream}: {raw_fit} against {detrended_fit}"
            );

            // Without its offsets the same model scores far worse on the raw record.
            let mut bare = model.clone();
            bare.as_object_mut().unwrap().remove("offsets");
            std::fs::write(s.file("bare.json"), bare.to_string()).unwrap();
            let mut raw_bare = raw.clone();
            raw_bare[1] = "bare.json";
            let bare_fit = validated_fit(&run(s.path(), &raw_bare));
            assert!(bare_fit < raw_fit - 5.0, "{how}: {bare_fit} without offsets, {raw_fit} with");
        }
        let (a, b) = (&offsets[0], &offsets[1]);
        for key in ["u0", "y0"] {
            let (x, y) = (a[key][0].as_f64().unwrap(), b[key][0].as_f64().unwrap());
            assert!((x - y).abs() < 1e-9 * x.abs(), "{how} {key}: in memory {x}, streamed {y}");
        }
    }
    // A mean-detrended model simulates about its operating point (the dryer's input is near 5 V).
    let mut args = vec!["identify", p];
    args.extend(cols);
    args.extend(["--order", "4", "--detrend", "mean", "--out", "m.json"]);
    ok(&run(s.path(), &args), "identify");
    ok(
        &run(s.path(), &["simulate", "--model", "m.json", "--samples", "4000", "--out", "sim.csv"]),
        "simulate",
    );
    let text = std::fs::read_to_string(s.file("sim.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let mean_u = rows.iter().map(|r| r[0]).sum::<f64>() / rows.len() as f64;
    assert!((mean_u - 5.0).abs() < 0.1, "mean input {mean_u}");
    let show = run(s.path(), &["show", "m.json"]);
    ok(&show, "show");
    assert!(stdout(&show).contains("operating point"), "{}", stdout(&show));
}

/// N4SID against MOESP on every DaISy set in data/, on the literature's splits, with the default
/// order rule: both stable, and N4SID's validation fit within 10 points of MOESP's (the account
/// of the fixed-order gaps is in `subspace::identify::weights`).
#[test]
fn n4sid_is_stable_and_close_to_moesp_on_the_daisy_sets() {
    let s = Scratch::new("first-try-n4sid");
    let daisy = repo_root().join("data/daisy");
    let cases = [
        ("dryer.dat", "1", "2", "15", "1:1000", "1:1000"),
        ("CD_player_arm.dat", "1,2", "3,4", "15", "1:1024", "1025:2048"),
        ("glassfurnace.dat", "2,3,4", "5,6,7,8,9,10", "10", "1:900", "901:1247"),
        ("evaporator.dat", "1,2,3", "4,5,6", "10", "1:3300", "3301:6305"),
        ("robot_arm.dat", "1", "2", "20", "1:800", "801:1024"),
    ];
    for (file, inp, out, horizon, est, val) in cases {
        let path = daisy.join(file);
        let p = path.to_str().unwrap();
        let mut fits = Vec::new();
        for method in ["moesp", "n4sid"] {
            let id = run(
                s.path(),
                &[
                    "identify",
                    p,
                    "--input",
                    inp,
                    "--output",
                    out,
                    "--fs",
                    "1",
                    "--horizon",
                    horizon,
                    "--range",
                    est,
                    "--method",
                    method,
                    "--out",
                    "m.json",
                    "--json",
                ],
            );
            ok(&id, "identify");
            assert_eq!(json_of(&id)["stable"], true, "{file} {method}: {}", stdout(&id));
            let v = run(
                s.path(),
                &[
                    "validate", "m.json", p, "--input", inp, "--output", out, "--fs", "1", "--range", val,
                    "--json",
                ],
            );
            ok(&v, "validate");
            let v = json_of(&v);
            let per_output: Vec<f64> = v["experiments"][0]["outputs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|o| o["simulation_fit_percent"].as_f64().unwrap())
                .collect();
            fits.push(per_output.iter().sum::<f64>() / per_output.len() as f64);
        }
        assert!(fits[1] > fits[0] - 10.0, "{file}: N4SID {:.1} % against MOESP {:.1} %", fits[1], fits[0]);
    }
}
