//! Fuzzes the command line's argument and file handling through the `hankel` library's entry
//! points (`hankel::Cli` parsed by clap, then `hankel::run`), as the binary calls them.
//!
//! The input is split at its first two bytes: byte 0 picks a command template, byte 1 picks the
//! values of its numeric flags from a palette of awkward numbers (0, -1, 1.5, 1e308, NaN, inf,
//! 2^64, ...), and the rest is written as the command's input file (a data CSV, a model file or a
//! parameter file, whichever the template reads). Every run must end in `Ok` or a `CliError`,
//! never a panic; an error is one line, and an input error leaves no output file behind.
//! The palette holds no value that makes a legal but long job (thousands of states, millions of
//! samples), so the fuzzer stays fast.
#![no_main]

use clap::{CommandFactory, FromArgMatches};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

/// Numbers and near-numbers a flag may get.
const PALETTE: [&str; 16] = [
    "0", "-1", "1", "2", "3", "1.5", "1e-300", "1e308", "nan", "inf", "-inf", "0.001", "10",
    "1e12", "18446744073709551616", "abc",
];

/// Command templates: `{F}` is the fuzzed file, `{M}` a small valid model, `{N}`..`{Q}` palette
/// values (from byte 1's bits), `{O}` an output path in the scratch folder.
const TEMPLATES: [&str; 24] = [
    "show {F}",
    "bode {F} --points {N} --csv {O}.csv",
    "bode {M} --fmin {N} --fmax {P} --points 20 --csv {O}.csv",
    "convert {F} --to continuous --out {O}.json",
    "convert {F} --to discrete --dt {N} --out {O}.json",
    "reduce {F} --order {N} --out {O}.json",
    "reduce {M} --order 1 --band {N}:{P} --out {O}.json",
    "validate {M} {F} --input 1 --output 2 --fs {N}",
    "validate {M} {F} --input u --output y --time-column t",
    "identify {F} --input 1 --output 2 --fs {N} --order {P} --out {O}.json",
    "identify {F} --input 1 --output 2 --fs 1000 --horizon {N} --out {O}.json",
    "identify {F} --input u --output y --out {O}.json",
    "identify {F} --input 1 --output 2 --fs 1000 --order 2 --stream --out {O}.json",
    "identify {F} --input 1 --output 2 --fs 1000 --range {N}:{P} --out {O}.json",
    "simulate --params {F} --duration 0.01 --out {O}.csv",
    "simulate --preset linear --duration {N} --fs {P} --out {O}.csv",
    "simulate --preset linear --duration 0.01 --amplitude {N} --substeps {P} --out {O}.csv",
    "simulate --model {F} --samples {N} --out {O}.csv",
    "simulate --model {M} --samples 50 --noise {N} --seed {P} --out {O}.csv",
    "random-model --states {N} --inputs {P} --outputs 1 --out {O}.json",
    "theory --params {F} --out {O}.json",
    "theory --alpha {N} --phidot {P} --out {O}.json",
    "design l3-sweep --params {F} --points {N} --csv {O}.csv",
    "design drag --phidot {N} --points {P} --csv {O}.csv",
];

const SMALL_MODEL: &str = r#"{"format": "hankel-model/1", "dt": 0.001, "a": [[0.9, 0.2], [-0.2, 0.9]],
"b": [[1], [0]], "c": [[1, 0]], "d": [[0]]}"#;

/// Files in `dir` (names only), sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|it| it.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

fuzz_target!(|data: &[u8]| {
    let [template, values, body @ ..] = data else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("hankel-fuzz-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let file = dir.join("input.dat");
    std::fs::write(&file, body).expect("write the fuzzed file");
    let model = dir.join("model.json");
    std::fs::write(&model, SMALL_MODEL).expect("write the model");
    let out = dir.join("out");
    let v = *values as usize;
    let line = TEMPLATES[*template as usize % TEMPLATES.len()]
        .replace("{F}", &file.display().to_string())
        .replace("{M}", &model.display().to_string())
        .replace("{O}", &out.display().to_string())
        .replace("{N}", PALETTE[v % 16])
        .replace("{P}", PALETTE[(v / 16) % 16]);
    let mut argv: Vec<String> = vec!["hankel".into()];
    argv.extend(line.split_whitespace().map(String::from));
    let before = listing(&dir);
    // clap refuses what it cannot parse (the binary prints its usage and exits 2). Negative
    // numbers are values, as in the binary (main.rs).
    fn allow_negative_numbers(cmd: clap::Command) -> clap::Command {
        cmd.allow_negative_numbers(true).mut_subcommands(allow_negative_numbers)
    }
    let parsed = allow_negative_numbers(hankel::Cli::command())
        .try_get_matches_from(&argv)
        .ok()
        .and_then(|m| hankel::Cli::from_arg_matches(&m).ok());
    if let Some(cli) = parsed {
        if let Err(e) = hankel::run(&cli, &argv) {
            assert!(!e.message.contains('\n'), "a multi-line error: {:?}", e.message);
            assert!(!e.message.is_empty(), "an empty error for {line}");
            let after = listing(&dir);
            assert!(!after.iter().any(|f| f.ends_with(".tmp")), "a temporary left behind: {line}: {after:?}");
            if e.kind == hankel::ErrorKind::Input {
                assert_eq!(after, before, "an input error left files behind: {line}: {}", e.message);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
});
