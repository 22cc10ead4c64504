//! Issue 17, first item: `hankel simulate` works at every preset's defaults, and an amplitude
//! that drives the actuator tip out of the fourbar's range is refused (exit 2) with the amplitude
//! used and the largest one that stays inside, which really does (and 5 % more really does not).
use crate::common::*;

const PRESETS: [&str; 3] = ["hmf-2011", "linear", "actuator-bench"];
const EXCITATIONS: [&str; 5] = ["chirp", "multisine", "prbs", "noise", "sine"];

/// The values of column `name` of a simulate log.
fn column(csv: &std::path::Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let c = header.iter().position(|&h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    lines.map(|l| l.split(',').nth(c).expect("a full row").parse::<f64>().expect("a number")).collect()
}

/// The numbers `[LO, HI] um` after "outside the fourbar's range" in a refusal, in metres.
fn range_in(message: &str) -> (f64, f64) {
    let rest = message.split("outside the fourbar's range [").nth(1).unwrap_or_else(|| panic!("{message}"));
    let inside = rest.split(']').next().unwrap();
    let mut it = inside.split(',').map(|v| v.trim().parse::<f64>().expect("a number") * 1e-6);
    (it.next().unwrap(), it.next().unwrap())
}

/// The largest amplitude a refusal names ("... is 1.79 V").
fn largest_in(message: &str) -> f64 {
    let tail = message.rsplit(" is ").next().unwrap_or_else(|| panic!("{message}"));
    tail.trim().trim_end_matches('V').trim().parse().unwrap_or_else(|_| panic!("no amplitude in: {message}"))
}

/// The fourbar's range of hmf-2011, as the tool states it when refusing a far too large drive.
fn fourbar_range(s: &Scratch) -> (f64, f64) {
    let o = run(
        s.path(),
        &[
            "simulate",
            "--preset",
            "hmf-2011",
            "--excitation",
            "sine",
            "--amplitude",
            "50",
            "--duration",
            "0.05",
            "--out",
            "r.csv",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    range_in(&stderr(&o))
}

/// The fraction of the range `x` used: max over the log of x/hi and x/lo.
fn range_fraction(x: &[f64], (lo, hi): (f64, f64)) -> f64 {
    x.iter().fold(0.0_f64, |m, &v| m.max(v / hi).max(v / lo))
}

#[test]
fn every_excitation_of_every_preset_runs_at_its_default_amplitude() {
    let s = Scratch::new("first-try-defaults");
    let range = fourbar_range(&s);
    assert!(range.0 < -1e-4 && range.1 > 1e-4, "{range:?}");
    for preset in PRESETS {
        for excitation in EXCITATIONS {
            let out = format!("{preset}-{excitation}.csv");
            let o = run(
                s.path(),
                &[
                    "simulate",
                    "--preset",
                    preset,
                    "--excitation",
                    excitation,
                    "--duration",
                    "1",
                    "--out",
                    &out,
                ],
            );
            assert!(o.status.success(), "{preset} {excitation}: exit {:?}: {}", o.status.code(), stderr(&o));
            let x = column(&s.file(&out), "x_true");
            let fs = if preset == "actuator-bench" { 20_000 } else { 10_000 };
            assert_eq!(x.len(), fs, "{preset} {excitation}: rows of 1 s");
            assert!(x.iter().all(|v| v.is_finite()), "{preset} {excitation}");
            assert!(x.iter().any(|&v| v != 0.0), "{preset} {excitation}: no motion");
            // hmf-2011 and its linearisation (the same drive) stay inside the fourbar's range
            // with margin; the actuator bench's tip is pinned to a force sensor.
            if preset != "actuator-bench" {
                let used = range_fraction(&x, range);
                eprintln!("{preset} {excitation}: {:.0} % of the fourbar's range", 100.0 * used);
                assert!(
                    used < 0.95,
                    "{preset} {excitation}: the log uses {:.1} % of the range",
                    100.0 * used
                );
            }
        }
    }
}

#[test]
fn an_over_large_amplitude_is_refused_with_the_largest_that_fits() {
    let s = Scratch::new("first-try-refusal");
    let range = fourbar_range(&s);
    // (excitation, amplitude too large, duration): the old 3 V defaults of chirp and multisine.
    for (excitation, amplitude, duration) in
        [("chirp", "3", "1"), ("multisine", "3", "0.5"), ("noise", "20", "0.5")]
    {
        let sim = |a: &str, out: &str| {
            run(
                s.path(),
                &[
                    "simulate",
                    "--preset",
                    "hmf-2011",
                    "--excitation",
                    excitation,
                    "--amplitude",
                    a,
                    "--duration",
                    duration,
                    "--out",
                    out,
                ],
            )
        };
        let o = sim(amplitude, "big.csv");
        let message = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{excitation}: {message}");
        assert_eq!(message.lines().count(), 1, "one line: {message}");
        assert!(message.contains(&format!("--amplitude {amplitude} V")), "the amplitude used: {message}");
        assert!(message.contains("outside the fourbar's range"), "{message}");
        assert!(!s.file("big.csv").exists(), "a refused run leaves no file");
        let largest = largest_in(&message);
        let given: f64 = amplitude.parse().unwrap();
        assert!(largest > 0.1 * given && largest < given, "{excitation}: {largest} V from {message}");
        // The largest amplitude named works, and stays in range...
        let o = sim(&largest.to_string(), "fits.csv");
        assert!(o.status.success(), "{excitation} at {largest} V: {}", stderr(&o));
        let used = range_fraction(&column(&s.file("fits.csv"), "x_true"), range);
        assert!(used <= 1.0 && used > 0.9, "{excitation} at {largest} V uses {used} of the range");
        // ...and 5 % more does not.
        let above = format!("{}", largest * 1.05);
        let o = sim(&above, "above.csv");
        assert_eq!(o.status.code(), Some(2), "{excitation} at {above} V: {}", stderr(&o));
        assert!(stderr(&o).contains("outside the fourbar's range"), "{}", stderr(&o));
    }
}

/// A preset file whose own default amplitude leaves the range: the refusal says it was the
/// preset's default, and names one that fits.
#[test]
fn a_preset_default_that_leaves_the_range_is_named_as_such() {
    let s = Scratch::new("first-try-preset-default");
    let text = std::fs::read_to_string(repo_root().join("data/hmf-2011.json")).unwrap();
    let mut preset: serde_json::Value = serde_json::from_str(&text).unwrap();
    preset["excitation"]["chirp"]["amplitude"]["value"] = serde_json::json!(3.0);
    s.write("loud.json", &serde_json::to_string_pretty(&preset).unwrap());
    let o = run(
        s.path(),
        &["simulate", "--params", "loud.json", "--excitation", "chirp", "--duration", "1", "--out", "x.csv"],
    );
    let message = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{message}");
    assert!(message.contains("the preset's default amplitude 3 V"), "{message}");
    let largest = largest_in(&message);
    assert!(largest > 0.3 && largest < 3.0, "{message}");
}
