//! End-to-end hardening: every bad input gets one clear `error: ...` line and the right exit
//! status (2 bad input, 1 a job that cannot succeed on valid input), nothing panics, and no output
//! file appears or changes. Also: interrupts (SIGINT, SIGTERM) leave the old file and no
//! temporary, streamed identification equals the in-memory one, `subspace::identify` never
//! panics on arbitrary finite data (proptest), and the crashes the fuzzers found stay fixed.
use crate::common::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A deterministic uniform generator in [−1, 1) (xorshift64*), so the fixtures need no crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `t,u,y` of a lightly damped second-order system driven by `u(k)`, sampled at 1 kHz.
fn second_order_csv(n: usize, input: impl Fn(usize, &mut Rng) -> f64, output_gain: f64) -> String {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut y1, mut y2, mut u1) = (0.0, 0.0, 0.0);
    let mut s = String::from("t,u,y\n");
    for k in 0..n {
        let u = input(k, &mut rng);
        let y = 1.6 * y1 - 0.8 * y2 + 0.5 * u1;
        let noise = 1e-3 * rng.next();
        writeln!(s, "{},{u},{}", k as f64 * 1e-3, output_gain * (y + noise)).unwrap();
        (y2, y1, u1) = (y1, y, u);
    }
    s
}

/// The fixtures every case may use, written into a fresh scratch folder.
fn fixtures() -> Scratch {
    let s = Scratch::new("hardening");
    s.write("good.csv", &second_order_csv(2000, |_, r| r.next(), 1.0));
    s.write("const.csv", &second_order_csv(2000, |_, _| 1.0, 1.0));
    s.write("sine.csv", &second_order_csv(2000, |k, _| (0.3 * k as f64).sin(), 1.0));
    s.write("zero_out.csv", &second_order_csv(2000, |_, r| r.next(), 0.0));
    s.write("empty.csv", "");
    s.write("header.csv", "t,u,y\n");
    s.write("ragged.csv", "t,u,y\n0,1,2\n0.001,2\n0.002,3,4\n");
    s.write("text.csv", "t,u,y\n0,1,2\n0.001,abc,3\n0.002,3,4\n");
    s.write("nan.csv", "t,u,y\n0,1,2\n0.001,NaN,3\n0.002,3,4\n");
    s.write("inf.csv", "t,u,y\n0,1,2\n0.001,1,-inf\n0.002,3,4\n");
    s.write("dup.csv", "t,u,u\n0,1,2\n0.001,2,3\n");
    let mut uneven = String::from("t,u,y\n");
    let mut backwards = String::from("t,u,y\n");
    let mut rng = Rng(7);
    for k in 0..300 {
        let t = k as f64 * 1e-3 + if k == 100 { 4e-4 } else { 0.0 };
        writeln!(uneven, "{t},{},{}", rng.next(), rng.next()).unwrap();
        let t = if k == 100 { 0.05 } else { k as f64 * 1e-3 };
        writeln!(backwards, "{t},{},{}", rng.next(), rng.next()).unwrap();
    }
    s.write("uneven.csv", &uneven);
    s.write("backwards.csv", &backwards);

    let model = |a: &str, b: &str, c: &str, d: &str, dt: &str| {
        format!(
            "{{\"format\": \"hankel-model/1\", \"dt\": {dt}, \"a\": {a}, \"b\": {b}, \"c\": {c}, \"d\": {d}}}"
        )
    };
    s.write("m.json", &model("[[0.9, 0.2], [-0.2, 0.9]]", "[[1], [0]]", "[[1, 0]]", "[[0]]", "0.001"));
    s.write("m2in.json", &model("[[0.5]]", "[[1, 1]]", "[[1]]", "[[0, 0]]", "0.001"));
    s.write("bad_json.json", "{\"format\": \"hankel-model/1\",\n  \"a\": [[0.5]] \"b\": [[1]]}");
    s.write("bad_b.json", &model("[[0.5]]", "[[1], [2]]", "[[1]]", "[[0]]", "0.001"));
    s.write("bad_a.json", &model("[[0.5, 0.1]]", "[[1]]", "[[1]]", "[[0]]", "0.001"));
    s.write("null_entry.json", &model("[[null]]", "[[1]]", "[[1]]", "[[0]]", "0.001"));
    s.write("nan_entry.json", &model("[[NaN]]", "[[1]]", "[[1]]", "[[0]]", "0.001"));
    s.write(
        "format.json",
        &model("[[0.5]]", "[[1]]", "[[1]]", "[[0]]", "0.001").replace("model/1", "model/9"),
    );
    s.write("pole0.json", &model("[[0]]", "[[1]]", "[[1]]", "[[0]]", "0.001"));
    s.write("pole_neg.json", &model("[[-0.5]]", "[[1]]", "[[1]]", "[[0]]", "0.001"));
    s.write(
        "unstable.json",
        &model("[[1.5, 0, 0], [0, 1.2, 0], [0, 0, 0.3]]", "[[1], [1], [1]]", "[[1, 1, 1]]", "[[0]]", "0.001"),
    );
    s.write("all_unstable.json", &model("[[1.5, 0], [0, 1.2]]", "[[1], [1]]", "[[1, 1]]", "[[0]]", "0.001"));
    // Headerless and without a sidecar: the sample time is unknown.
    let body: String =
        second_order_csv(300, |_, r| r.next(), 1.0).lines().skip(1).map(|l| format!("{l}\n")).collect();
    s.write("noheader.dat", &body);
    s.write("continuous.json", &model("[[-1]]", "[[1]]", "[[1]]", "[[0]]", "null"));
    s.write("empty.json", "");
    s.write("params_bad.json", "{\"physical\": ");
    std::fs::copy(repo_root().join("data/linear.json"), s.file("preset.json")).unwrap();
    // The result file every case aims at exists beforehand and must come out byte-identical.
    s.write("out.json", "OLD RESULT\n");
    s.write("out.csv", "OLD RESULT\n");
    s.write("out.svg", "OLD RESULT\n");
    s
}

/// One bad invocation: arguments, exit status and a key part of the error line.
struct Case {
    args: &'static str,
    status: i32,
    needle: &'static str,
}

const fn case(args: &'static str, status: i32, needle: &'static str) -> Case {
    Case { args, status, needle }
}

const DATA: &str = "--input u --output y";

/// Every command, every kind of bad input. `{D}` stands for `--input u --output y`.
const CASES: &[Case] = &[
    // Data files.
    case("identify empty.csv {D} --fs 1000 --out out.json", 2, "empty.csv: the file is empty"),
    case("identify header.csv {D} --fs 1000 --out out.json", 2, "header row but no data"),
    case("identify ragged.csv {D} --fs 1000 --out out.json", 2, "ragged.csv, row 3: 2 fields, expected 3"),
    case(
        "identify text.csv {D} --fs 1000 --out out.json",
        2,
        "text.csv, row 3, column `u`: `abc` is not a number",
    ),
    case("identify nan.csv {D} --fs 1000 --out out.json", 2, "nan.csv, row 3, column `u`: NaN"),
    case(
        "identify inf.csv {D} --fs 1000 --out out.json",
        2,
        "inf.csv, row 3, column `y`: -Inf is not a valid sample",
    ),
    case("identify dup.csv {D} --fs 1000 --out out.json", 2, "names `u` twice"),
    case(
        "identify good.csv --input u --output z --fs 1000 --out out.json",
        2,
        "no column named `z`; the columns are `t`, `u`, `y`",
    ),
    case("identify good.csv {D} --time-column time --out out.json", 2, "no column named `time`"),
    case(
        "identify good.csv --input 9 --output y --fs 1000 --out out.json",
        2,
        "column 9 is out of range: the file has 3 columns",
    ),
    case("identify good.csv --input 0 --output y --fs 1000 --out out.json", 2, "1-based"),
    case("identify good.csv --input u --output u --fs 1000 --out out.json", 2, "used as"),
    case(
        "identify uneven.csv {D} --time-column t --out out.json",
        2,
        "uneven.csv, row 103, column `t`: sampling is not uniform",
    ),
    case("identify backwards.csv {D} --time-column t --out out.json", 2, "time must increase"),
    case("identify good.csv {D} --fs 0 --out out.json", 2, "--fs: expected a positive sample rate"),
    case(
        "identify good.csv {D} --fs -5 --out out.json",
        2,
        "--fs: expected a positive sample rate in Hz from 1e-9 to 1e12, got -5",
    ),
    case("identify good.csv {D} --fs nan --out out.json", 2, "--fs"),
    case("identify noheader.dat --input 2 --output 3 --out out.json", 2, "give --fs HZ or --time-column"),
    case(
        "identify good.csv {D} --fs 1000 --range 1500:2500 --out out.json",
        2,
        "outside the record, which has 2000 samples",
    ),
    case("identify good.csv {D} --fs 1000 --range 9:3 --out out.json", 2, "--range"),
    case("identify missing.csv {D} --fs 1000 --out out.json", 2, "missing.csv"),
    // Identification settings.
    case(
        "identify good.csv {D} --fs 1000 --order 0 --out out.json",
        2,
        "--order: expected a positive whole number",
    ),
    case(
        "identify good.csv {D} --fs 1000 --order 12 --horizon 6 --out out.json",
        2,
        "order 12 is more than the future horizon f = 6 allows",
    ),
    case(
        "identify good.csv {D} --fs 1000 --horizon 400 --out out.json",
        2,
        "2000 samples, but at least 2399 are needed",
    ),
    case("identify good.csv {D} --fs 1000 --horizon 0 --out out.json", 2, "--horizon"),
    case(
        "identify good.csv {D} --fs 1000 --order 2 --horizon 100000000000 --out out.json",
        2,
        "--horizon 100000000000 with 1 input and 1 output: would need",
    ),
    case("identify const.csv {D} --fs 1000 --order 2 --out out.json", 1, "not persistently exciting"),
    case("identify sine.csv {D} --fs 1000 --order 2 --out out.json", 1, "not persistently exciting"),
    case(
        "identify zero_out.csv {D} --fs 1000 --order 2 --out out.json",
        1,
        "output column `y` is zero in every sample",
    ),
    case(
        "identify zero_out.csv {D} --fs 1000 --order 2 --stream --out out.json",
        1,
        "output column `y` is zero in every sample",
    ),
    case(
        "identify const.csv {D} --fs 1000 --order 2 --stream --out out.json",
        1,
        "not persistently exciting",
    ),
    case("identify good.csv {D} --fs 1000 --stream --bd simulation-error --out out.json", 2, "--stream"),
    // Outputs.
    case("identify good.csv {D} --fs 1000 --out good.csv", 2, "refusing to overwrite an input"),
    case("identify good.csv {D} --fs 1000 --out ./good.csv", 2, "refusing to overwrite an input"),
    case(
        "identify good.csv {D} --fs 1000 --out no/such/folder/m.json",
        2,
        "folder no/such/folder does not exist",
    ),
    case(
        "identify good.csv {D} --fs 1000 --out /proc/hankel-m.json",
        2,
        "cannot create a file in folder /proc",
    ),
    case("identify good.csv {D} --fs 1000 --out out.json --svd-svg out.json", 2, "are the same file"),
    case("identify good.csv {D} --fs 1000 --out out.json --svd-svg no/out.svg", 2, "does not exist"),
    case("identify good.csv {D} --fs 1000 --order 2 --out /dev/full", 1, "writing /dev/full failed"),
    // Model files.
    case("show bad_json.json", 2, "bad_json.json: invalid JSON at line 2, column 16: expected `,` or `}`"),
    case("show bad_b.json", 2, "bad_b.json: key `b`: expected 1 rows"),
    case("show bad_a.json", 2, "bad_a.json: key `a`: must be square"),
    case("show null_entry.json", 2, "key `a`: entry at row 1, column 1 is not a finite number"),
    case("show nan_entry.json", 2, "nan_entry.json: invalid JSON at line 1"),
    case("show format.json", 2, "key `format`: expected \"hankel-model/1\", got \"hankel-model/9\""),
    case("show empty.json", 2, "empty.json: invalid JSON"),
    case("show missing.json", 2, "cannot read missing.json"),
    case("show good.csv", 2, "good.csv: invalid JSON"),
    case("reduce m.json --order 2 --out out.json", 2, "--order: expected 1 ≤ R < 2"),
    case("reduce m.json --order 5 --out out.json", 2, "--order"),
    case("reduce m.json --order 0 --out out.json", 2, "--order"),
    case("reduce unstable.json --order 1 --keep-unstable --out out.json", 2, "2 unstable poles"),
    case(
        "reduce unstable.json --order 1 --drop-unstable --out out.json",
        2,
        "stable part, 2 unstable pole(s) dropped",
    ),
    case("reduce all_unstable.json --order 1 --drop-unstable --out out.json", 2, "leaves nothing to reduce"),
    case("reduce m.json --order 1 --out m.json", 2, "refusing to overwrite an input"),
    case("reduce bad_b.json --order 1 --out out.json", 2, "key `b`"),
    case("convert pole0.json --to continuous --out out.json", 1, "no real ZOH equivalent"),
    case("convert pole_neg.json --to continuous --out out.json", 1, "negative real axis"),
    case("convert m.json --to discrete --dt 0.001 --out out.json", 2, "already discrete"),
    case("convert continuous.json --to discrete --out out.json", 2, "needs --dt"),
    case("convert continuous.json --to discrete --dt 0 --out out.json", 2, "--dt: expected a positive"),
    case("convert continuous.json --to discrete --dt -1 --out out.json", 2, "--dt: expected a positive"),
    case("convert m.json --to continuous --out m.json", 2, "refusing to overwrite an input"),
    case("convert format.json --to continuous --out out.json", 2, "key `format`"),
    case("bode bad_json.json --csv out.csv", 2, "invalid JSON at line 2"),
    case("bode m.json --fmin 0 --csv out.csv", 2, "--fmin: expected a positive frequency"),
    case("bode m.json --fmin 100 --fmax 10 --csv out.csv", 2, "--fmax: expected a frequency above"),
    case("bode m.json --points 1 --csv out.csv", 2, "--points: expected at least 2"),
    case("bode m.json --points 100000000000 --csv out.csv", 2, "--points: expected at most"),
    case("bode m.json --csv no/such/out.csv", 2, "does not exist"),
    case("bode m.json --csv out.csv --svg m.json", 2, "refusing to overwrite an input"),
    case("bode m.json --csv /dev/full", 1, "writing /dev/full failed"),
    case("validate bad_b.json good.csv {D} --fs 1000", 2, "key `b`"),
    case("validate m.json nan.csv {D} --fs 1000", 2, "nan.csv, row 3"),
    case("validate m2in.json good.csv {D} --fs 1000", 2, "input"),
    case("validate m.json good.csv {D} --fs 1000 --svg good.csv", 2, "refusing to overwrite an input"),
    case("validate m.json empty.csv {D} --fs 1000", 2, "empty.csv: the file is empty"),
    // The virtual flapper and the physics.
    case("simulate --preset no-such-preset --out out.csv", 2, "unknown preset 'no-such-preset'"),
    case("simulate --params params_bad.json --out out.csv", 2, "params_bad.json"),
    case("simulate --preset linear --duration 0 --out out.csv", 2, "--duration: expected a positive number"),
    case(
        "simulate --preset linear --duration -1 --out out.csv",
        2,
        "--duration: expected a positive number, at most 3.2e7 s, got -1",
    ),
    case("simulate --preset linear --duration 1e7 --fs 1e5 --out out.csv", 2, "samples is more than"),
    case("simulate --preset linear --fs 0 --out out.csv", 2, "--fs: expected a positive number"),
    case("simulate --preset linear --amplitude nan --out out.csv", 2, "--amplitude"),
    case("simulate --preset linear --out no/such/log.csv", 2, "does not exist"),
    case("simulate --preset linear --duration 0.05 --out /dev/full", 1, "writing /dev/full failed"),
    // A run that fails part way, its rows already streaming to the CSV, leaves no file.
    case(
        "simulate --preset hmf-2011 --excitation sine --amplitude 6 --duration 0.5 --out out.csv",
        2,
        "outside the fourbar's range",
    ),
    case("simulate --params preset.json --out preset.json", 2, "refusing to overwrite an input"),
    case("theory --params preset.json --out ./preset.json", 2, "refusing to overwrite an input"),
    case("design l3-sweep --params preset.json --csv preset.json", 2, "refusing to overwrite an input"),
    case("theory --params params_bad.json --out out.json", 2, "params_bad.json"),
    case("theory --params m.json --out out.json", 2, "m.json"),
    case("theory --alpha 100 --out out.json", 2, "--alpha: expected an angle of attack in (0, 90) degrees"),
    case("theory --phidot -5 --out out.json", 2, "--phidot: expected a positive"),
    case("theory --out no/such/pt.json", 2, "does not exist"),
    case("theory --out /dev/full", 1, "writing /dev/full failed"),
    case("design l3-sweep --l3-um 5:1 --csv out.csv", 2, "--l3-um: expected 0 < FROM < TO"),
    case("design l3-sweep --l3-um -100:100 --csv out.csv", 2, "--l3-um: expected 0 < FROM < TO"),
    case("design l3-sweep --l3-um abc --csv out.csv", 2, "--l3-um"),
    case("design l3-sweep --points 1 --csv out.csv", 2, "at least 2 points"),
    case("design l3-sweep --points 100000000000 --csv out.csv", 2, "--points: expected at most"),
    case("design l3-sweep --svg-dir good.csv", 2, "--svg-dir: good.csv is not a folder"),
    case("design l3-sweep --params params_bad.json --csv out.csv", 2, "params_bad.json"),
    case("design drag --phidot -1 --csv out.csv", 2, "--phidot"),
    case("design drag --points 100000000000 --csv out.csv", 2, "--points: expected at most"),
    case("design l3-sweep --csv /dev/full", 1, "writing /dev/full failed"),
    // The global thread count.
    case("--threads 0 show m.json", 2, "--threads: expected 1 to 256 threads, got 0"),
    case("show m.json --threads 257", 2, "--threads: expected 1 to 256 threads, got 257"),
];

/// Every file in `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap_or_default())
        })
        .collect()
}

#[test]
fn every_bad_input_is_one_error_line_and_leaves_every_file_as_it_was() {
    let s = fixtures();
    let before = snapshot(s.path());
    let mut failures = Vec::new();
    for c in CASES {
        let line = c.args.replace("{D}", DATA);
        let args: Vec<&str> = line.split_whitespace().collect();
        let out = run(s.path(), &args);
        let err = stderr(&out);
        let lines: Vec<&str> = err.lines().collect();
        let mut why = Vec::new();
        if out.status.code() != Some(c.status) {
            why.push(format!("status {:?}, expected {}", out.status.code(), c.status));
        }
        if lines.len() != 1 || !lines[0].starts_with("error: ") {
            why.push(format!("expected exactly one `error: ` line on stderr, got {} line(s)", lines.len()));
        }
        if !err.contains(c.needle) {
            why.push(format!("the message lacks `{}`", c.needle));
        }
        let after = snapshot(s.path());
        if after != before {
            let changed: Vec<&String> =
                after.keys().chain(before.keys()).filter(|k| after.get(*k) != before.get(*k)).collect();
            why.push(format!("files changed or appeared: {changed:?}"));
            // Restore, so that one failure does not spoil the following cases.
            for k in changed {
                match before.get(k) {
                    Some(b) => std::fs::write(s.file(k), b).unwrap(),
                    None => {
                        let _ = std::fs::remove_file(s.file(k));
                    }
                }
            }
        }
        if !why.is_empty() {
            failures.push(format!("hankel {line}\n    {}\n    stderr: {}", why.join("; "), err.trim()));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
    // /dev/full is still a device, not replaced by a regular file.
    if let Ok(m) = std::fs::metadata("/dev/full") {
        assert!(!m.is_file());
    }
}

#[test]
fn the_same_data_identify_successfully_so_the_cases_fail_for_their_stated_reason() {
    // Guards the table: the good fixtures and flags work, so each case fails only by its change.
    let s = fixtures();
    for args in [
        "identify good.csv --input u --output y --fs 1000 --order 2 --out new.json",
        "identify good.csv --input u --output y --time-column t --order 2 --out new2.json",
        "reduce unstable.json --order 2 --keep-unstable --out r.json",
        "convert pole_neg.json --to continuous --method tustin --out c.json",
        "show m.json",
        "validate m.json good.csv --input u --output y --fs 1000",
        "bode m.json --csv b.csv",
        "design l3-sweep --points 5 --csv l3.csv",
    ] {
        let out = run(s.path(), &args.split_whitespace().collect::<Vec<_>>());
        assert_eq!(out.status.code(), Some(0), "hankel {args}: {}", stderr(&out));
    }
}

/// Files in `dir` whose names look like the atomic writer's temporaries (`.NAME.PID.SEQ.tmp`).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.ok()?.file_name().to_string_lossy().into_owned();
            (name.starts_with('.') && name.ends_with(".tmp")).then_some(name)
        })
        .collect()
}

/// Runs a long `hankel simulate` into an existing `log.csv`, sends `signal` (when the temporary
/// exists if `during_write`, else after a moment of simulation) and checks the outcome.
fn interrupt_simulate(signal: &str, expected_status: i32, during_write: bool) {
    let s = Scratch::new(&format!("interrupt-{signal}"));
    let old = s.write("log.csv", "the old log\n");
    s.write("log.csv.json", "the old sidecar\n");
    let mut child = Command::new(hankel_bin())
        .args(["simulate", "--preset", "linear", "--duration", "200", "--out", "log.csv"])
        .current_dir(s.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn hankel simulate");
    let start = Instant::now();
    if during_write {
        while temporaries(s.path()).is_empty() {
            if let Some(status) = child.try_wait().unwrap() {
                panic!("simulate ended ({status}) before its temporary was seen");
            }
            assert!(start.elapsed() < Duration::from_secs(300), "no temporary appeared");
            std::thread::sleep(Duration::from_millis(5));
        }
    } else {
        std::thread::sleep(Duration::from_millis(300));
    }
    let kill = Command::new("kill").args([signal, &child.id().to_string()]).status().expect("run kill");
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(expected_status), "stderr: {}", stderr(&out));
    let err = stderr(&out);
    assert!(err.lines().any(|l| l.starts_with("error: interrupted by")), "stderr: {err}");
    assert_eq!(std::fs::read_to_string(&old).unwrap(), "the old log\n");
    assert_eq!(std::fs::read_to_string(s.file("log.csv.json")).unwrap(), "the old sidecar\n");
    assert_eq!(temporaries(s.path()), Vec::<String>::new());
    let mut names: Vec<String> = std::fs::read_dir(s.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into())
        .collect();
    names.sort();
    assert_eq!(names, ["log.csv", "log.csv.json"]);
}

#[test]
fn sigint_while_the_result_is_written_keeps_the_old_file_and_removes_the_temporary() {
    interrupt_simulate("-INT", 130, true);
}

#[test]
fn sigterm_while_the_result_is_written_keeps_the_old_file_and_removes_the_temporary() {
    interrupt_simulate("-TERM", 143, true);
}

#[test]
fn sigint_during_the_simulation_leaves_nothing() {
    interrupt_simulate("-INT", 130, false);
}

/// The numbers of a model file's key as one flat list.
fn flat(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(flat).collect(),
        serde_json::Value::Number(n) => vec![n.as_f64().unwrap()],
        _ => vec![],
    }
}

#[test]
fn streamed_identification_equals_the_in_memory_one() {
    let s = fixtures();
    for detrend in ["none", "mean", "linear"] {
        let base = [
            "good.csv",
            "--input",
            "u",
            "--output",
            "y",
            "--fs",
            "1000",
            "--order",
            "2",
            "--method",
            "moesp",
            "--detrend",
            detrend,
        ];
        let mem: Vec<&str> =
            ["identify"].iter().chain(&base).chain(&["--out", "mem.json"]).copied().collect();
        let st: Vec<&str> =
            ["identify"].iter().chain(&base).chain(&["--stream", "--out", "stream.json"]).copied().collect();
        for args in [&mem, &st] {
            let out = run(s.path(), args);
            assert_eq!(out.status.code(), Some(0), "{args:?}: {}", stderr(&out));
        }
        let read = |f: &str| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(s.file(f)).unwrap()).unwrap()
        };
        let (a, b) = (read("mem.json"), read("stream.json"));
        assert_eq!(b["provenance"]["read"], "streamed");
        assert_eq!(a["provenance"]["read"], "loaded");
        for key in ["a", "b", "c", "d", "x0"] {
            let (x, y) = (flat(&a[key]), flat(&b[key]));
            assert_eq!(x.len(), y.len(), "{key}");
            let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
            for (p, q) in x.iter().zip(&y) {
                assert!((p - q).abs() <= 1e-8 * scale, "detrend {detrend}, {key}: {p} vs {q}");
            }
        }
        let (x, y) = (flat(&a["provenance"]["singular_values"]), flat(&b["provenance"]["singular_values"]));
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).abs() <= 1e-8 * p.abs(), "detrend {detrend}: singular values {p} vs {q}");
        }
    }
}

mod never_panics {
    use faer::Mat;
    use proptest::prelude::*;
    use subspace::data::Experiment;
    use subspace::identify::{BdMethod, Identification, Method, Order};

    /// 48 cases; `HARDENING_CASES=N` for a longer hunt.
    fn cases() -> u32 {
        std::env::var("HARDENING_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
    }

    fn experiment(m: usize, l: usize, values: &[f64], n: usize) -> Experiment {
        let at = |k: usize| values[k % values.len()];
        Experiment {
            u: Mat::from_fn(n, m, |t, j| at(t * (m + l) + j)),
            y: Mat::from_fn(n, l, |t, j| at(t * (m + l) + m + j)),
            source: "proptest".into(),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

        /// Arbitrary finite data (including constant, tiny and huge values) with arbitrary
        /// settings: `identify` returns a model or an error, never panics; a model is finite.
        #[test]
        fn identify_on_arbitrary_finite_data(
            m in 1usize..3,
            l in 1usize..3,
            n in prop_oneof![1 => 1usize..40, 4 => 40usize..600],
            experiments in 1usize..3,
            values in prop::collection::vec(
                prop_oneof![-1e3f64..1e3, Just(0.0), Just(1.0), -1e-200f64..1e-200, -1e150f64..1e150],
                1..200,
            ),
            order in prop_oneof![(0usize..10).prop_map(Order::Fixed), (0usize..6).prop_map(|k| Order::Auto { max: (k > 0).then_some(k) })],
            horizon in prop::option::of(1usize..14),
            method in prop_oneof![Just(Method::Moesp), Just(Method::N4sid), Just(Method::Cva)],
            simulation_error in any::<bool>(),
            stable in any::<bool>(),
            dt in prop_oneof![8 => Just(1e-3), 1 => Just(0.0), 1 => Just(-1.0), 1 => Just(f64::NAN)],
        ) {
            let exps: Vec<Experiment> =
                (0..experiments).map(|i| experiment(m, l, &values[i % values.len()..], n)).collect();
            let mut b = Identification::builder().method(method).order(order).stable(stable).bd_method(
                if simulation_error { BdMethod::SimulationError } else { BdMethod::States },
            );
            if let Some(s) = horizon {
                b = b.horizon(s);
            }
            if let Ok(settings) = b.build()
                && let Ok(id) = settings.run(&exps, dt)
            {
                let sys = &id.system;
                for mat in [sys.a(), sys.b(), sys.c(), sys.d()] {
                    for j in 0..mat.ncols() {
                        for i in 0..mat.nrows() {
                            prop_assert!(mat[(i, j)].is_finite(), "a non-finite model entry");
                        }
                    }
                }
            }
        }
    }
}

/// Model files the fuzzer (fuzz/fuzz_targets/model_loader.rs) or review turned up: each must load
/// or fail with an error, never panic.
#[test]
fn model_loader_regressions() {
    let cases: &[&str] = &[
        "",
        "[]",
        "null",
        "{}",
        "{\"format\": 1}",
        "{\"a\": [[1e308, 1e308], [1e308, 1e308]], \"b\": [[1], [1]], \"c\": [[1, 1]], \"d\": [[0]]}",
        "{\"a\": [], \"b\": [], \"c\": [], \"d\": []}",
        "{\"a\": [[]], \"b\": [[]], \"c\": [[]], \"d\": [[]]}",
        "{\"a\": [[0.5]], \"b\": [[1]], \"c\": [[1]], \"d\": [[0]], \"dt\": 1e-320}",
        "{\"a\": [[0.5]], \"b\": [[1]], \"c\": [[1]], \"d\": [[0]], \"x0\": [1, 2, 3]}",
        "{\"a\": [[0.5]], \"b\": [[1]], \"c\": [[1]], \"d\": [[0]], \"k\": [[1, 2]]}",
        "{\"a\": [[0.5]], \"b\": [[1]], \"c\": [[1]], \"d\": [[0]], \"inputs\": [1]}",
        "{\"a\": [[0.5]], \"b\": [[1]], \"c\": [[1]], \"d\": [[0]], \"noise_covariance\": {\"q\": 1}}",
    ];
    for text in cases {
        let result = std::panic::catch_unwind(|| lti::Model::from_json_str(text).map(|m| m.to_json_string()));
        assert!(result.is_ok(), "from_json_str panicked on {text:?}");
    }
}

/// Data files the fuzzer (fuzz/fuzz_targets/data_reader.rs) or review turned up.
#[test]
fn data_reader_regressions() {
    use subspace::data::{ColumnSpec, LoadOptions, TimeBase, load_experiment};
    let s = Scratch::new("reader-regressions");
    let cases: &[&[u8]] = &[
        b"",
        b"\n\n\n",
        b"#",
        b"u,y\n1,2\n\xff\xfe,3\n",
        b"1 2\n3 4\n",
        b"u,y\n\"1\",\"2\n",
        b"u,y\n1e999,1\n",
        b"u,y\n-0,+0\n",
        b"t,u,y\n0,1,2\n0,1,2\n",
        b"\"\"\"\n",
        b",,,\n,,,\n",
    ];
    for (i, bytes) in cases.iter().enumerate() {
        let path: PathBuf = s.file(&format!("case{i}.csv"));
        std::fs::write(&path, bytes).unwrap();
        for time in [TimeBase::SampleRate(1000.0), TimeBase::TimeColumn(ColumnSpec::Index(3))] {
            let opts = LoadOptions {
                inputs: vec![ColumnSpec::Index(1)],
                outputs: vec![ColumnSpec::Index(2)],
                time,
                range: None,
            };
            let result = std::panic::catch_unwind(|| load_experiment(&path, &opts).map(|e| e.dt));
            assert!(result.is_ok(), "load_experiment panicked on {bytes:?}");
        }
    }
}

/// For a constant input no horizon helps, so the advice must not suggest one (it once read "a
/// shorter horizon (at most 0 block rows here)").
#[test]
fn constant_input_advice_names_no_impossible_horizon() {
    use faer::Mat;
    use subspace::data::Experiment;
    use subspace::identify::{Identification, Order};
    let n = 500;
    let e = Experiment {
        u: Mat::from_fn(n, 1, |_, _| 1.0),
        y: Mat::from_fn(n, 1, |t, _| ((t * 7919) % 101) as f64 / 101.0),
        source: "constant".into(),
    };
    let err = Identification::builder().order(Order::Fixed(2)).build().unwrap().run(&[e], 1e-3).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("not persistently exciting"), "{text}");
    assert!(!text.contains("at most 0 block rows"), "{text}");
}

/// The bounded-memory figure: `hankel identify` (order 4, s = 10) on a 10⁷-sample SISO CSV
/// (about 280 MB, written under target/hardening/) must peak below 200 MB resident. Long and
/// large, so not in CI: `cargo test --release --test e2e -- --ignored ten_million`.
#[test]
#[ignore = "writes a 280 MB file and reads it three times; run by hand"]
fn ten_million_rows_are_identified_in_bounded_memory() {
    use std::io::{BufWriter, Write};
    if !Path::new("/usr/bin/time").exists() {
        eprintln!("/usr/bin/time is missing; skipped");
        return;
    }
    let dir = repo_root().join("target/hardening");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("ten_million.csv");
    if !csv.exists() {
        let part = dir.join("ten_million.csv.part");
        let mut w = BufWriter::new(std::fs::File::create(&part).unwrap());
        writeln!(w, "t,u,y").unwrap();
        // Two resonances (|z| = 0.98 at 0.3 rad, 0.95 at 1.1 rad) driven by white noise.
        let (a1, b1) = (2.0 * 0.98 * 0.3f64.cos(), -0.98f64 * 0.98);
        let (a2, b2) = (2.0 * 0.95 * 1.1f64.cos(), -0.95f64 * 0.95);
        let (mut p, mut q) = ([0.0f64; 2], [0.0f64; 2]);
        let mut rng = Rng(1);
        for k in 0..10_000_000u64 {
            let u = rng.next();
            let x1 = a1 * p[0] + b1 * p[1] + u;
            let x2 = a2 * q[0] + b2 * q[1] + u;
            p = [x1, p[0]];
            q = [x2, q[0]];
            let y = 0.05 * x1 + 0.2 * x2 + 0.01 * rng.next();
            writeln!(w, "{:.4},{u:.6},{y:.6}", k as f64 * 1e-4).unwrap();
        }
        w.flush().unwrap();
        drop(w);
        std::fs::rename(&part, &csv).unwrap();
    }
    let out = Command::new("/usr/bin/time")
        .arg("-v")
        .arg(hankel_bin())
        .args(["identify", csv.to_str().unwrap(), "--input", "u", "--output", "y", "--fs", "10000"])
        .args(["--order", "4", "--horizon", "10", "--out", dir.join("ten_million.json").to_str().unwrap()])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    let kb: u64 = err
        .lines()
        .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes): "))
        .and_then(|v| v.trim().parse().ok())
        .expect("peak RSS in /usr/bin/time's report");
    eprintln!("peak RSS {:.1} MB\n{err}", kb as f64 / 1024.0);
    assert!(kb < 200 * 1024, "peak RSS {kb} kB");
}

/// Runs `hankel` with `args` (any bytes) in `cwd`; kills it and fails if it has not finished
/// within `limit` (generous: the point is that it finishes at all, not how fast).
fn run_bounded(cwd: &Path, args: &[&std::ffi::OsStr], limit: Duration) -> std::process::Output {
    let mut child = Command::new(hankel_bin())
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn hankel");
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!("hankel {args:?} did not finish within {limit:?}; stderr: {}", stderr(&out));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn os(args: &str) -> Vec<std::ffi::OsString> {
    args.split_whitespace().map(std::ffi::OsString::from).collect()
}

/// Checks exit status 2 and one `error: ` line containing every needle.
fn assert_refused(out: &std::process::Output, what: &str, needles: &[&str]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: expected one line, got {err}");
    assert!(lines[0].starts_with("error: "), "{what}: {err}");
    for n in needles {
        assert!(err.contains(n), "{what}: the message lacks `{n}`: {err}");
    }
}

/// Class: memory asked for before it is checked. What is not a regular file or a pipe is refused
/// before a byte is read; a line longer than 1 MiB (a sparse 2 GB file, /dev/zero) is refused
/// after 1 MiB; flags whose memory grows (--horizon, --states, --inputs, --samples, --substeps)
/// are refused before allocating, naming the flag, the need and what the machine has.
#[test]
fn inputs_and_flags_that_would_exhaust_memory_are_refused_at_once() {
    let s = fixtures();
    let limit = Duration::from_secs(60);
    // A sparse 2 GB file of zero bytes: one endless "line".
    let sparse = std::fs::File::create(s.file("sparse.csv")).unwrap();
    sparse.set_len(2 << 30).unwrap();
    drop(sparse);
    let mut long_line = "u,y\n".to_string();
    long_line.push_str(&"1".repeat(1_100_000));
    long_line.push_str(",2\n");
    s.write("long_line.csv", &long_line);
    std::fs::create_dir(s.file("folder.json")).unwrap();
    let cases: &[(&str, &[&str])] = &[
        ("show /dev/zero", &["/dev/zero", "character device"]),
        ("show folder.json", &["folder.json", "a folder"]),
        ("bode /dev/zero --csv out.csv", &["/dev/zero", "character device"]),
        ("theory --params /dev/zero --out out.json", &["/dev/zero", "character device"]),
        ("simulate --params /dev/zero --out out.csv", &["/dev/zero", "character device"]),
        (
            "identify /dev/zero --input 1 --output 2 --fs 1000 --out out.json",
            &["/dev/zero", "character device"],
        ),
        ("identify /dev/zero --input 1 --output 2 --out out.json", &["/dev/zero", "character device"]),
        ("identify . --input 1 --output 2 --fs 1000 --out out.json", &["a folder"]),
        ("validate m.json /dev/zero --input 1 --output 2 --fs 1000", &["/dev/zero", "character device"]),
        (
            "identify sparse.csv --input 1 --output 2 --fs 1000 --out out.json",
            &["sparse.csv, row 1: the line is longer than 1048576 bytes"],
        ),
        (
            "identify long_line.csv --input u --output y --fs 1000 --out out.json",
            &["long_line.csv, row 2: the line is longer"],
        ),
        (
            "identify good.csv --input u --output y --fs 1000 --horizon 100000 --out out.json",
            &["--horizon 100000 with 1 input and 1 output: would need about 3.84 TB", "the machine has"],
        ),
        ("random-model --states 100000 --out out.json", &["--states 100000", "would need about 1.20 TB"]),
        ("random-model --states 2 --inputs 100000000 --out out.json", &["--inputs 100000000", "would need"]),
        ("random-model --states 1 --outputs 100000000000 --out out.json", &["--outputs 100000000000"]),
        ("simulate --preset linear --substeps 1000000 --out out.csv", &["--substeps: expected 1 to 1000"]),
        (
            "simulate --model wide.json --samples 50000000 --out out.csv",
            &["--samples 50000000 of a model with 400 input(s) and 1 output(s): would need"],
        ),
    ];
    // A model with 400 inputs: 50 million samples of it would be 160 GB.
    let b = format!("[[{}]]", vec!["1"; 400].join(", "));
    let d = format!("[[{}]]", vec!["0"; 400].join(", "));
    s.write("wide.json", &format!("{{\"dt\": 1, \"a\": [[0.5]], \"b\": {b}, \"c\": [[1]], \"d\": {d}}}"));
    for (args, needles) in cases {
        let out = run_bounded(s.path(), &os(args).iter().map(|a| a.as_os_str()).collect::<Vec<_>>(), limit);
        assert_refused(&out, args, needles);
    }
    // The old results are untouched.
    for f in ["out.json", "out.csv"] {
        assert_eq!(std::fs::read_to_string(s.file(f)).unwrap(), "OLD RESULT\n", "{f}");
    }
}

/// Class: a non-UTF-8 argument. A path may be any bytes (it is then simply a file that does not
/// exist here); any other flag's value gets one error line naming the argument.
#[test]
#[cfg(unix)]
fn non_utf8_arguments_are_one_error_line_not_a_panic() {
    use std::os::unix::ffi::OsStrExt;
    let s = fixtures();
    let bad = std::ffi::OsStr::from_bytes(b"\xff\xfe.json");
    let limit = Duration::from_secs(60);
    let out = run_bounded(s.path(), &["show".as_ref(), bad], limit);
    assert_refused(&out, "show <non-UTF-8>", &["cannot read", ".json"]);
    let out = run_bounded(
        s.path(),
        &["reduce".as_ref(), "m.json".as_ref(), "--order".as_ref(), "1".as_ref(), "--out".as_ref(), bad],
        limit,
    );
    assert_eq!(out.status.code(), Some(0), "a non-UTF-8 output path is a path: {}", stderr(&out));
    let mut args = os("identify good.csv --output y --fs 1000 --out out.json");
    args.push("--input".into());
    args.push(std::ffi::OsString::from(std::ffi::OsStr::from_bytes(b"u\xff")));
    let out = run_bounded(s.path(), &args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>(), limit);
    assert_refused(&out, "identify --input <non-UTF-8>", &["argument 10 (after --input)", "is not UTF-8"]);
}

/// Class: a non-seekable input read twice. `--stream` reads its files in several passes: a pipe
/// is refused at once with the reason; read into memory, a pipe is read once and works.
#[test]
#[cfg(unix)]
fn a_pipe_is_read_once_or_refused_at_once() {
    let s = fixtures();
    let fifo = s.file("fifo.csv");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|st| st.success()) {
        eprintln!("mkfifo is unavailable; skipped");
        return;
    }
    let limit = Duration::from_secs(60);
    let args = os("identify fifo.csv --input u --output y --fs 1000 --order 2 --stream --out out.json");
    let out = run_bounded(s.path(), &args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>(), limit);
    assert_refused(&out, "identify FIFO --stream", &["fifo.csv: a pipe can be read only once", "--stream"]);
    // Without --fs the time base would have to be looked for in the pipe: refused too.
    let args = os("identify fifo.csv --input u --output y --order 2 --out out.json");
    let out = run_bounded(s.path(), &args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>(), limit);
    assert_refused(&out, "identify FIFO without a time base", &["fifo.csv: a pipe", "--fs"]);
    // Read into memory, once.
    let data = std::fs::read(s.file("good.csv")).unwrap();
    let writer_path = fifo.clone();
    let writer = std::thread::spawn(move || {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new().write(true).open(writer_path).unwrap();
        let _ = f.write_all(&data);
    });
    let args = os("identify fifo.csv --input u --output y --fs 1000 --order 2 --out new.json");
    let out = run_bounded(s.path(), &args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>(), limit);
    writer.join().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

/// Class: files. Overwriting an output keeps the old file's mode (600 stays 600).
#[test]
#[cfg(unix)]
fn a_replaced_output_keeps_its_mode() {
    use std::os::unix::fs::PermissionsExt;
    let s = fixtures();
    let out = s.file("private.json");
    std::fs::write(&out, "old").unwrap();
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o600)).unwrap();
    let r = run(s.path(), &["reduce", "m.json", "--order", "1", "--out", "private.json"]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    assert_ne!(std::fs::read_to_string(&out).unwrap(), "old");
    assert_eq!(std::fs::metadata(&out).unwrap().permissions().mode() & 0o777, 0o600);
}

/// The SHA-256 of a file, as lowercase hex.
fn sha256_hex(path: &Path) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(std::fs::read(path).unwrap()).iter().map(|b| format!("{b:02x}")).collect()
}

/// Class: files. A log and its sidecar are one result: four `simulate --model --seed i` to the
/// same `--out` at once leave the CSV and the sidecar of one run (the sidecar names its log by
/// length and SHA-256, and the renames of the pair are done under a lock of the folder), and the
/// CSV is that run's, byte for byte. Repeated, since a race shows only sometimes.
#[test]
fn simultaneous_runs_to_one_output_leave_a_matching_log_and_sidecar() {
    let s = fixtures();
    let samples = "20000";
    let mut reference: BTreeMap<u64, Vec<u8>> = BTreeMap::new();
    for trial in 0..12 {
        let children: Vec<std::process::Child> = (0..4u64)
            .map(|i| {
                Command::new(hankel_bin())
                    .args(["simulate", "--model", "m.json", "--samples", samples, "--seed"])
                    .arg((trial * 4 + i).to_string())
                    .args(["--out", "same.csv"])
                    .current_dir(s.path())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        // Bounded: a lock that waits for itself once hung these runs.
        let start = Instant::now();
        for mut c in children {
            while c.try_wait().unwrap().is_none() {
                if start.elapsed() > Duration::from_secs(120) {
                    let _ = c.kill();
                    panic!("trial {trial}: a simulate did not finish within 120 s");
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let out = c.wait_with_output().unwrap();
            assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        }
        let side: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(s.file("same.csv.json")).unwrap()).unwrap();
        let seed = side["seed"].as_u64().unwrap();
        assert_eq!(side["csv_sha256"].as_str().unwrap(), sha256_hex(&s.file("same.csv")), "trial {trial}");
        let expected = reference.entry(seed).or_insert_with(|| {
            let name = format!("ref{seed}.csv");
            let args = ["simulate", "--model", "m.json", "--samples", samples, "--seed", &seed.to_string()];
            let out = run(s.path(), &[&args[..], &["--out", &name]].concat());
            assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
            std::fs::read(s.file(&name)).unwrap()
        });
        assert!(
            *expected == std::fs::read(s.file("same.csv")).unwrap(),
            "trial {trial}: same.csv is not the log of seed {seed}, whose sidecar survived"
        );
        assert_eq!(temporaries(s.path()), Vec::<String>::new());
    }
    // A reader ignores a sidecar beside another log: the sample time is then unknown, and the
    // message says why.
    let out = run(
        s.path(),
        &["simulate", "--model", "m.json", "--samples", samples, "--seed", "999", "--out", "foreign.csv"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let args = ["identify", "same.csv", "--input", "u1", "--output", "y1", "--order", "2", "--out", "x.json"];
    let out = run(s.path(), &args);
    assert_eq!(out.status.code(), Some(0), "the matching pair identifies: {}", stderr(&out));
    std::fs::copy(s.file("foreign.csv"), s.file("same.csv")).unwrap();
    let out = run(s.path(), &args);
    assert_refused(
        &out,
        "identify beside a foreign sidecar",
        &["same.csv.json belongs to another log", "--fs"],
    );
}

/// Class: stale temporaries. `kill -9` during a long `simulate` leaves its temporary
/// `.log.csv.PID.N.tmp`; the next run to the same output removes it, but never a temporary of a
/// live process nor one of another output.
#[test]
#[cfg(unix)]
fn the_next_run_removes_the_temporaries_of_killed_runs_only() {
    let s = Scratch::new("stale-temporaries");
    let mut child = Command::new(hankel_bin())
        .args(["simulate", "--preset", "linear", "--duration", "200", "--out", "log.csv"])
        .current_dir(s.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while temporaries(s.path()).is_empty() {
        assert!(child.try_wait().unwrap().is_none(), "simulate ended before its temporary was seen");
        assert!(start.elapsed() < Duration::from_secs(300), "no temporary appeared");
        std::thread::sleep(Duration::from_millis(5));
    }
    let dead = child.id();
    child.kill().unwrap(); // SIGKILL: no handler runs.
    child.wait().unwrap();
    let left = temporaries(s.path());
    assert_eq!(left.len(), 1, "{left:?}");
    assert!(left[0].starts_with(&format!(".log.csv.{dead}.")), "{left:?}");
    // A live process's temporary of the same output, and a dead one's of another output.
    let mut live = Command::new("sleep").arg("60").spawn().unwrap();
    let live_temp = format!(".log.csv.{}.0.tmp", live.id());
    s.write(&live_temp, "being written");
    let other = format!(".other.csv.{dead}.0.tmp");
    s.write(&other, "someone else's");
    let out = run(s.path(), &["simulate", "--preset", "linear", "--duration", "0.05", "--out", "log.csv"]);
    let _ = live.kill();
    let _ = live.wait();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let mut left = temporaries(s.path());
    left.sort();
    let mut expected = vec![live_temp, other];
    expected.sort();
    assert_eq!(left, expected);
}

/// The hmf-2011 preset as JSON, to be changed by a case.
fn preset_json() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(repo_root().join("data/hmf-2011.json")).unwrap()).unwrap()
}

/// Class: parameter and preset files. A non-integer where a whole number is expected, a key given
/// twice and a physical parameter outside its physical range are refused naming the key, by
/// every command that reads the file (simulate, theory, design), and so is a flag that sets a
/// physical parameter (theory --phidot 1e308 once wrote an integrator). A run that diverges
/// names the parameter most likely at fault.
#[test]
fn parameter_files_and_physical_flags_are_checked_alike_everywhere() {
    let s = fixtures();
    let write = |name: &str, v: &serde_json::Value| s.write(name, &serde_json::to_string_pretty(v).unwrap());
    let mut p = preset_json();
    p["simulation"]["seed"] = serde_json::json!(1.5);
    write("seed.json", &p);
    let mut p = preset_json();
    p["excitation"]["prbs"] = serde_json::json!({"register_bits": 10.5});
    write("bits.json", &p);
    let mut p = preset_json();
    p["physical"]["operating_phidot"]["value"] = serde_json::json!(1e308);
    write("phidot.json", &p);
    let mut p = preset_json();
    p["physical"]["actuator_mass"]["value"] = serde_json::json!(1e-300);
    write("mass.json", &p);
    let text = std::fs::read_to_string(repo_root().join("data/hmf-2011.json")).unwrap();
    s.write("dup.json", &text.replacen("\"air_density\"", "\"air_density\": 3, \"air_density\"", 1));
    let mut p = preset_json();
    p["mount"]["stiffness"]["value"] = serde_json::json!(1e14);
    write("stiff.json", &p);
    let cases: &[(&str, &[&str])] = &[
        (
            "simulate --params seed.json --out out.csv",
            &["seed.json", "simulation.seed", "1.5", "whole number"],
        ),
        ("simulate --params bits.json --out out.csv", &["excitation.prbs.register_bits", "whole number"]),
        ("simulate --params dup.json --out out.csv", &["dup.json", "physical.air_density", "twice"]),
        ("theory --params dup.json --out out.json", &["dup.json", "physical.air_density", "twice"]),
        ("design l3-sweep --params dup.json --csv out.csv", &["physical.air_density", "twice"]),
        (
            "simulate --params phidot.json --out out.csv",
            &["phidot.json", "physical.operating_phidot", "outside the physical range"],
        ),
        ("theory --params phidot.json --out out.json", &["physical.operating_phidot", "physical range"]),
        ("design drag --params phidot.json --csv out.csv", &["physical.operating_phidot", "physical range"]),
        ("theory --params mass.json --out out.json", &["physical.actuator_mass", "[1e-9, 0.1] kg"]),
        ("theory --phidot 1e308 --out out.json", &["--phidot", "1e308", "physical range [0.01, 1e6] rad/s"]),
        ("design drag --phidot 1e308 --csv out.csv", &["--phidot", "physical range"]),
        ("design l3-sweep --l3-um 1:1e9 --csv out.csv", &["--l3-um", "physical range [1, 1e6] µm"]),
        (
            "design transmission --geometry-um 300,500,300,1e12 --csv out.csv",
            &["--geometry-um", "fourbar_l4"],
        ),
    ];
    for (args, needles) in cases {
        let out = run(s.path(), &args.split_whitespace().collect::<Vec<_>>());
        assert_refused(&out, args, needles);
    }
    // Diverged: the stiff mount is named, with what would resolve it.
    let out =
        run(s.path(), &["simulate", "--params", "stiff.json", "--duration", "0.05", "--out", "out.csv"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("diverged") && err.contains("stiff.json: mount.stiffness = 1e14 N/m"), "{err}");
    for f in ["out.json", "out.csv"] {
        assert_eq!(std::fs::read_to_string(s.file(f)).unwrap(), "OLD RESULT\n", "{f}");
    }
    // The unchanged preset works, so each case fails by its change.
    write("ok.json", &preset_json());
    for args in
        ["theory --params ok.json --out ok_pt.json", "simulate --params ok.json --duration 0.05 --out ok.csv"]
    {
        let out = run(s.path(), &args.split_whitespace().collect::<Vec<_>>());
        assert_eq!(out.status.code(), Some(0), "{args}: {}", stderr(&out));
    }
}

/// Class: records too short for the model, and models with nothing to reduce. `validate` of 1 or
/// 2 samples (or fewer than the initial state and the residual tests need) is an error naming
/// what is needed, not "fit 100 %" or "fit -inf %"; `reduce` of a model without states says so.
#[test]
fn too_short_records_and_stateless_models_are_refused_plainly() {
    let s = fixtures();
    let good = std::fs::read_to_string(s.file("good.csv")).unwrap();
    for n in [1usize, 2, 50, 101] {
        let text: String = good.lines().take(n + 1).map(|l| format!("{l}\n")).collect();
        s.write("short.csv", &text);
        let out = run(
            s.path(),
            &["validate", "m.json", "short.csv", "--input", "u", "--output", "y", "--fs", "1000"],
        );
        assert_refused(
            &out,
            &format!("validate on {n} samples"),
            &[&format!("{n} sample(s) are too few"), "model of 2 state(s) and 1 output(s)", "at least 102"],
        );
    }
    let text: String = good.lines().take(103).map(|l| format!("{l}\n")).collect();
    s.write("enough.csv", &text);
    let out =
        run(s.path(), &["validate", "m.json", "enough.csv", "--input", "u", "--output", "y", "--fs", "1000"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    s.write("static.json", "{\"dt\": 0.001, \"a\": [], \"b\": [], \"c\": [], \"d\": [[2]]}");
    let out = run(s.path(), &["reduce", "static.json", "--order", "1", "--out", "out.json"]);
    assert_refused(
        &out,
        "reduce of a static gain",
        &["static.json: the model has no states; nothing to reduce"],
    );
    assert!(!stderr(&out).contains("unstable"), "{}", stderr(&out));
}

/// Class: every numeric flag has a documented, checked range. Each row: a command with one flag
/// out of its range, the phrase of the range its `--help` states, and what the error must name
/// (the flag, the value, the range). Exit 2, one line, no file written.
#[test]
fn every_numeric_flag_states_its_range_and_refuses_values_outside() {
    let s = fixtures();
    let rows: &[(&str, &str, &str, &[&str])] = &[
        ("bode", "bode m.json --fmin 1e-20 --csv out.csv", "1e-12 to 1e12", &["--fmin", "1e-20", "1e-12"]),
        ("bode", "bode m.json --fmax 1e300 --csv out.csv", "at most 1e12", &["--fmax", "1e300"]),
        ("bode", "bode m.json --points 1 --csv out.csv", "2 to 1000000", &["--points", "at least 2"]),
        (
            "convert",
            "convert continuous.json --to discrete --dt 1e-320 --out out.json",
            "1e-12 to 1e9",
            &["--dt", "1e-320"],
        ),
        (
            "convert",
            "convert m.json --to continuous --method tustin --prewarp 1e308 --out out.json",
            "below the Nyquist",
            &["--prewarp", "1e308", "500"],
        ),
        (
            "identify",
            "identify good.csv --input u --output y --fs 1e-300 --out out.json",
            "1e-9 to 1e12",
            &["--fs", "1e-300"],
        ),
        (
            "identify",
            "identify good.csv --input u --output y --fs 1000 --horizon 1 --out out.json",
            "at least 2",
            &["--horizon", "got 1"],
        ),
        (
            "identify",
            "identify good.csv --input u --output y --fs 1000 --order-max 0 --out out.json",
            "at least 1",
            &["--order-max", "got 0"],
        ),
        (
            "identify",
            "identify good.csv --input u --output y --fs 1000 --range 0:5 --out out.json",
            "1 <= A <= B",
            &["--range"],
        ),
        (
            "random-model",
            "random-model --states 2 --dt 1e-320 --out out.json",
            "1e-12 to 1e9",
            &["--dt", "1e-320"],
        ),
        ("random-model", "random-model --states 0 --out out.json", "at least 1", &["--states", "0"]),
        (
            "random-model",
            "random-model --states 2 --radius 1:2 --out out.json",
            "0 < MIN <= MAX < 1",
            &["--radius"],
        ),
        ("reduce", "reduce m.json --order 0 --out out.json", "1 <= R <", &["--order", "got 0"]),
        (
            "reduce",
            "reduce m.json --order 1 --band -5:10 --out out.json",
            "0 <= LO < HI",
            &["--band", "-5:10"],
        ),
        (
            "simulate",
            "simulate --preset linear --amplitude 1e308 --out out.csv",
            "0 < V <= 1000",
            &["--amplitude", "1e308", "1000"],
        ),
        (
            "simulate",
            "simulate --preset linear --duration 1e300 --out out.csv",
            "0 < S <= 3.2e7",
            &["--duration", "1e300"],
        ),
        (
            "simulate",
            "simulate --preset linear --fs 1e300 --out out.csv",
            "0 < HZ <= 1e9",
            &["--fs", "1e300"],
        ),
        (
            "simulate",
            "simulate --preset linear --duration 1e-9 --out out.csv",
            "at least 2",
            &["--duration", "1e-9", "at least 2"],
        ),
        (
            "simulate",
            "simulate --preset linear --substeps 0 --out out.csv",
            "1 to 1000",
            &["--substeps", "got 0"],
        ),
        (
            "simulate",
            "simulate --model m.json --samples 10 --noise 1e300 --out out.csv",
            "0 to 1e6",
            &["--noise", "1e300"],
        ),
        (
            "simulate",
            "simulate --model m.json --samples 0 --out out.csv",
            "1 to 50000000",
            &["--samples", "0"],
        ),
        ("theory", "theory --alpha 90 --out out.json", "0 < DEG < 90", &["--alpha", "90"]),
        ("theory", "theory --phidot 0 --out out.json", "0.01 to 1e6", &["--phidot", "0.01"]),
        ("design l3-sweep", "design l3-sweep --points 1 --csv out.csv", "2 to 1000000", &["points"]),
        ("design drag", "design drag --points 1 --csv out.csv", "2 to 1000000", &["--points"]),
        ("design drag", "design drag --phidot 1e9 --csv out.csv", "0.01 to 1e6", &["--phidot", "1e9"]),
        (
            "design transmission",
            "design transmission --x-um 0:1:1e-9 --csv out.csv",
            "at most 1000000 points",
            &["--x-um"],
        ),
    ];
    let mut failures = Vec::new();
    for (command, args, help_phrase, needles) in rows {
        let mut help_args: Vec<&str> = command.split_whitespace().collect();
        help_args.push("--help");
        let help = stdout(&run(s.path(), &help_args)).split_whitespace().collect::<Vec<_>>().join(" ");
        if !help.contains(help_phrase) {
            failures.push(format!("hankel {command} --help does not state `{help_phrase}`"));
        }
        let out = run(s.path(), &args.split_whitespace().collect::<Vec<_>>());
        let err = stderr(&out);
        let one_line = err.lines().count() == 1 && err.starts_with("error: ");
        if out.status.code() != Some(2) || !one_line || !needles.iter().all(|n| err.contains(n)) {
            failures.push(format!("hankel {args}: status {:?}, {err}", out.status.code()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    for f in ["out.json", "out.csv"] {
        assert_eq!(std::fs::read_to_string(s.file(f)).unwrap(), "OLD RESULT\n", "{f}");
    }
}

/// `--threads` changes no byte of a result: the correlation pass of a record longer than one
/// chunk (16384 samples), with 2 inputs and 2 outputs, and a frequency grid large enough to be
/// split, on 1, 2 and 3 threads (the provenance's command line and recorded times aside).
#[test]
fn the_thread_count_changes_no_byte_of_identify_or_bode() {
    let s = Scratch::new("threads");
    let out = run(
        s.path(),
        &[
            "random-model",
            "--states",
            "40",
            "--inputs",
            "2",
            "--outputs",
            "2",
            "--seed",
            "5",
            "--out",
            "m.json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let out = run(
        s.path(),
        &["simulate", "--model", "m.json", "--samples", "40000", "--noise", "0.1", "--out", "d.csv"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let without_command = |name: &str| -> String {
        let text = std::fs::read_to_string(s.file(name)).unwrap();
        // The command line names the flag, and the covariance's time is recorded.
        let varies = |l: &str| ["\"command\"", "\"seconds\""].iter().any(|k| l.trim_start().starts_with(k));
        text.lines().filter(|l| !varies(l)).collect::<Vec<_>>().join("\n")
    };
    let mut first: Option<(String, String)> = None;
    for t in ["1", "2", "3"] {
        let model = format!("id{t}.json");
        let csv = format!("bode{t}.csv");
        let out = run(
            s.path(),
            &[
                "--threads",
                t,
                "identify",
                "d.csv",
                "--input",
                "u1,u2",
                "--output",
                "y1,y2",
                "--order",
                "8",
                "--method",
                "moesp",
                "--out",
                &model,
            ],
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let out = run(s.path(), &["bode", "m.json", "--points", "3000", "--csv", &csv, "--threads", t]);
        assert!(out.status.success(), "{}", stderr(&out));
        let got = (without_command(&model), std::fs::read_to_string(s.file(&csv)).unwrap());
        match &first {
            None => first = Some(got),
            Some(one) => assert!(*one == got, "--threads {t} gave other bytes than --threads 1"),
        }
    }
}

/// `--threads` changes no byte of the Monte Carlo and perturbation sweeps: `validate`'s fit
/// interval (100 models drawn from the covariance), `bode --confidence` (the covariance's columns
/// differenced) and a design sweep, on 1 and 2 threads.
#[test]
fn the_thread_count_changes_no_byte_of_the_fit_interval_the_band_or_a_design_sweep() {
    let s = Scratch::new("threads-sweeps");
    let setup: [&[&str]; 3] = [
        &[
            "random-model",
            "--states",
            "6",
            "--inputs",
            "1",
            "--outputs",
            "2",
            "--seed",
            "9",
            "--out",
            "m.json",
        ],
        &["simulate", "--model", "m.json", "--samples", "3000", "--noise", "0.1", "--out", "d.csv"],
        &["identify", "d.csv", "--input", "u1", "--output", "y1,y2", "--order", "6", "--out", "id.json"],
    ];
    for args in setup {
        let out = run(s.path(), args);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let mut first: Option<Vec<String>> = None;
    for t in ["1", "2"] {
        // One CSV name, so that bode's report names the same file.
        let band = "band.csv";
        let runs: [&[&str]; 3] = [
            &["--threads", t, "validate", "id.json", "d.csv", "--input", "u1", "--output", "y1,y2", "--json"],
            &["--threads", t, "bode", "id.json", "--confidence", "--points", "400", "--csv", band],
            &["--threads", t, "design", "l3-sweep", "--points", "2000", "--json"],
        ];
        let mut got = Vec::new();
        for args in runs {
            let out = run(s.path(), args);
            assert!(out.status.success(), "{}", stderr(&out));
            got.push(String::from_utf8(out.stdout).unwrap());
        }
        assert!(got[0].contains("simulation_fit_percent_interval_95"), "{}", got[0]);
        got.push(std::fs::read_to_string(s.file(band)).unwrap());
        match &first {
            None => first = Some(got),
            Some(one) => assert!(*one == got, "--threads {t} gave other bytes than --threads 1"),
        }
    }
}
