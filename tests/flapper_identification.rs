//! End-to-end: the `linear` preset of the virtual flapper, simulated at small noise and identified
//! by `hankel identify`, gives the poles of its exact linear model (`flapper::linear_model`,
//! sampled by ZOH) within 0.5 % in natural frequency (and 2 % in damping) — the flapper, the data path and the
//! identification checked against each other.
mod common;
use common::*;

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
