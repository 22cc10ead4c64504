//! End-to-end: `hankel identify --refine` on the DaISy dryer beats the best peer's validation fit.
//!
//! The best of SLICOT (IB01AD + IB01BD/IB01CD) and SIPPY on this set, order 4, s = 15, whole
//! record, x0 by least squares, is 89.16 % (scripts/results/daisy_peers.md); the unrefined MOESP
//! estimate gives 88.97 %.
use crate::common::*;

fn fit_of(s: &Scratch, model: &str) -> f64 {
    let data = repo_root().join("data/daisy/dryer.dat");
    let out = run(
        s.path(),
        &[
            "validate",
            model,
            data.to_str().unwrap(),
            "--input",
            "1",
            "--output",
            "2",
            "--fs",
            "12.5",
            "--json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    v["experiments"][0]["outputs"][0]["simulation_fit_percent"].as_f64().expect("simulation_fit_percent")
}

/// Runs `hankel identify` on the dryer (order 4) with `extra` flags, writing `out`.
fn identify_dryer(s: &Scratch, out: &str, extra: &[&str]) -> std::process::Output {
    let data = repo_root().join("data/daisy/dryer.dat");
    let mut args = vec![
        "identify",
        data.to_str().unwrap(),
        "--input",
        "1",
        "--output",
        "2",
        "--fs",
        "12.5",
        "--order",
        "4",
    ];
    args.extend(extra);
    args.extend(["--out", out]);
    run(s.path(), &args)
}

#[test]
fn refinement_lifts_the_dryer_fit_above_the_peers() {
    let s = Scratch::new("refine");
    for (name, extra) in
        [("plain.json", &["--horizon", "15"][..]), ("refined.json", &["--horizon", "15", "--refine"])]
    {
        let out = identify_dryer(&s, name, extra);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let plain = fit_of(&s, "plain.json");
    let refined = fit_of(&s, "refined.json");
    assert!(refined > plain, "refined {refined} vs plain {plain}");
    assert!(refined >= 89.16, "refined fit {refined} % is below the best peer's 89.16 %");
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s.file("refined.json")).unwrap()).unwrap();
    assert!(
        model["provenance"]["refine"]["final_cost"].as_f64().unwrap()
            < model["provenance"]["refine"]["initial_cost"].as_f64().unwrap()
    );
    assert!(model.get("k").is_none(), "a refined model must not carry the subspace model's Kalman gain");
}

#[test]
fn refinement_needs_the_data_in_memory() {
    let s = Scratch::new("refine-stream");
    let out = identify_dryer(&s, "m.json", &["--refine", "--stream"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--refine"), "{}", stderr(&out));
    assert!(!s.file("m.json").exists());
}
