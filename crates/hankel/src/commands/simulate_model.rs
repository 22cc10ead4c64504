//! `hankel simulate --model MODEL.json --samples N [--input white|prbs] [--noise REL] [--seed S]
//! --out DATA.csv`: an input/output record of a discrete-time model file (MATLAB's `lsim` with a
//! random input), the synthetic data of identification tests and of the peer benchmark.
//!
//! From `x[0] = 0` the model runs `x[k+1] = A x[k] + B u[k]`, `y[k] = C x[k] + D u[k]` driven by
//! standard-normal white noise (`white`) or a random binary ±1 signal (`prbs`: every sample and
//! input an independent fair sign), drawn from the seed. Measurement noise is added per output:
//! `y_j = y_clean_j + REL · std(y_clean_j) · e_j`, `e` standard-normal white from a second stream of
//! the same seed, so records with different `--noise` share the same input. See
//! [`lti::random`] for the signals.
//!
//! Writes `DATA.csv` (header `u1,…,um,y1,…,yl`, one row per sample, numbers in the shortest form
//! that reads back to the same `f64`) and the sidecar `DATA.csv.json` (model file and its SHA-256,
//! seed, input, noise, samples, columns, command line, and the record's own length and SHA-256
//! `csv_bytes`, `csv_sha256`), both atomically and together. The same
//! arguments give the same bytes.

use super::random_model::numbered;
use super::simulate::{Args, InputArg, sidecar_path};
use super::{fmt_g, lti_err, provenance, sha256_file, shown};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, commit_all, stage_with, stage_with_digest};
use faer::Mat;
use lti::random::{InputSignal, add_output_noise, column_std, input_signal};
use serde_json::json;
use std::io::{self, Write};
use std::path::Path;

/// The noise stream's seed is the input's seed mixed with a constant (the first 64 bits of the
/// fractional part of √2), so that the two streams are independent.
const NOISE_SEED_MIX: u64 = 0x6a09_e667_f3bc_c908;

/// The largest `--noise` (a million times the signal is noise alone, for any purpose).
const MAX_NOISE: f64 = 1e6;

/// The most samples one record may have (the input and output are held in memory, twice).
const MAX_SAMPLES: usize = 50_000_000;

/// The flapper options that make no sense with `--model`, with their flags.
fn flapper_flags(args: &Args) -> Vec<&'static str> {
    let mut v = Vec::new();
    let present = [
        (args.preset.is_some(), "--preset"),
        (args.params.is_some(), "--params"),
        (args.excitation.is_some(), "--excitation"),
        (args.amplitude.is_some(), "--amplitude"),
        (args.duration.is_some(), "--duration"),
        (args.fs.is_some(), "--fs"),
        (args.substeps.is_some(), "--substeps"),
    ];
    for (yes, flag) in present {
        if yes {
            v.push(flag);
        }
    }
    v
}

/// Writes `u` and `y` side by side as CSV rows (shortest round-trip numbers), in large chunks.
fn write_record(w: &mut dyn Write, header: &str, u: &Mat<f64>, y: &Mat<f64>) -> io::Result<()> {
    let mut chunk: Vec<u8> = Vec::with_capacity(1 << 17);
    chunk.extend_from_slice(header.as_bytes());
    chunk.push(b'\n');
    let mut number = ryu::Buffer::new();
    let (m, p) = (u.ncols(), y.ncols());
    for i in 0..u.nrows() {
        for j in 0..m + p {
            if j > 0 {
                chunk.push(b',');
            }
            let v = if j < m { u[(i, j)] } else { y[(i, j - m)] };
            chunk.extend_from_slice(number.format(v).as_bytes());
        }
        chunk.push(b'\n');
        if chunk.len() >= 1 << 16 {
            w.write_all(&chunk)?;
            chunk.clear();
        }
    }
    w.write_all(&chunk)
}

/// Runs `hankel simulate --model`.
pub fn run(args: &Args, model_path: &Path, argv: &[String]) -> CliResult<()> {
    let flapper = flapper_flags(args);
    if !flapper.is_empty() {
        return Err(CliError::input(format!(
            "--model simulates a model file and cannot be combined with the flapper option{} {}",
            if flapper.len() == 1 { "" } else { "s" },
            flapper.join(", ")
        )));
    }
    let samples = match args.samples {
        None => return Err(CliError::input("--model needs --samples N (the record length in samples)")),
        Some(0) => return Err(CliError::input("--samples: expected at least 1, got 0")),
        Some(n) if n > MAX_SAMPLES => {
            return Err(CliError::input(format!(
                "--samples: {n} is more than the {MAX_SAMPLES} one record may have; write several shorter \
                 records (different --seed)"
            )));
        }
        Some(n) => n,
    };
    let noise = args.noise.unwrap_or(0.0);
    if !(noise.is_finite() && (0.0..=MAX_NOISE).contains(&noise)) {
        return Err(CliError::input(format!(
            "--noise: expected a relative noise level from 0 to {} (0.1 = 10 % of each output's standard \
             deviation), got {}",
            shown(MAX_NOISE),
            shown(noise)
        )));
    }
    let input = args.input.unwrap_or(InputArg::White);
    let seed = args.seed.unwrap_or(0);
    let sidecar = sidecar_path(&args.out);
    check_output_paths(&[&args.out, &sidecar], &[model_path])?;

    let model = super::load_model(model_path)?;
    let file = model_path.display().to_string();
    let sys = &model.system;
    let Some(dt) = sys.dt() else {
        return Err(CliError::input(format!(
            "{file}: a continuous-time model; discretise it first (hankel convert --to discrete --dt S)"
        )));
    };
    let (m, p) = (sys.n_inputs(), sys.n_outputs());
    if m == 0 || p == 0 {
        return Err(CliError::input(format!(
            "{file}: the model has {m} inputs and {p} outputs; a record needs at least one of each"
        )));
    }
    // u and y are held in memory (8 bytes a value), y twice while the noise is added, plus the
    // simulation's state trajectory work (n values a sample in blocks, not counted).
    crate::limits::check_memory(
        &format!("--samples {samples} of a model with {m} input(s) and {p} output(s)"),
        "the input and output records, 8 bytes a value, the output twice",
        8.0 * samples as f64 * (m + 2 * p) as f64,
    )?;

    let kind = match input {
        InputArg::White => InputSignal::White,
        InputArg::Prbs => InputSignal::Binary,
    };
    let mut u = input_signal(kind, samples, m, seed);
    let mut y = sys.simulate(u.as_ref(), None).map_err(|e| lti_err(&file, e))?;
    let clean_std = column_std(y.as_ref());
    let noise_std = add_output_noise(&mut y, noise, seed ^ NOISE_SEED_MIX)
        .map_err(|e| CliError::input(format!("--noise: {e}")))?;
    // A model identified from detrended data relates deviations: the record is written about the
    // operating point it was identified at, as the logged data were.
    if let Some(off) = &model.offsets {
        off.add_to_inputs(&mut u, dt);
        off.add_to_outputs(&mut y, dt);
    }
    if let Some(j) = (0..p).find(|&j| y.col(j).iter().any(|v| !v.is_finite())) {
        return Err(CliError::job(format!(
            "{file}: output y{} is not finite; the model is unstable for this input",
            j + 1
        )));
    }

    let u_names = numbered("u", m);
    let y_names = numbered("y", p);
    let header = [u_names.clone(), y_names.clone()].concat().join(",");
    let input_meaning = match input {
        InputArg::White => "standard-normal white noise",
        InputArg::Prbs => "random binary signal, +1 or -1 with independent fair signs",
    };
    let mut columns = Vec::new();
    for name in &u_names {
        columns.push(json!({"name": name, "description": format!("input ({input_meaning})")}));
    }
    for (j, name) in y_names.iter().enumerate() {
        columns.push(json!({
            "name": name,
            "description": format!(
                "output {} of the model ({}){}",
                j + 1,
                model.outputs[j],
                if noise > 0.0 { ", plus noise" } else { ", noise-free" }
            ),
        }));
    }
    let meta = json!({
        "format": "hankel-simulation/1",
        "generator": format!("hankel {}", env!("CARGO_PKG_VERSION")),
        "model": {"file": file, "sha256": sha256_file(model_path)?},
        "seed": seed,
        "noise_seed": seed ^ NOISE_SEED_MIX,
        "input": input.name(),
        "input_meaning": input_meaning,
        "noise": noise,
        "noise_meaning": "y_j = y_clean_j + noise * std(y_clean_j) * e_j, e standard-normal white",
        "output_std_clean": clean_std,
        "noise_std": noise_std,
        "samples": samples,
        "dt": dt,
        "fs_hz": 1.0 / dt,
        "x0": "zero",
        "operating_point": model.offsets.as_ref().map(|off| {
            let mut point = off.to_json();
            point["meaning"] =
                "the model's offsets (what detrending removed before identification), added to the input and output".into();
            point
        }),
        "columns": columns,
        "csv": args.out.file_name().map(|n| n.to_string_lossy().into_owned()),
        "provenance": provenance(argv, json!({"operation": "simulate-model"})),
    });
    // The record and its sidecar are written together or not at all; the sidecar names the
    // record by its length and SHA-256.
    let (csv, digest) = stage_with_digest(&args.out, |w| write_record(w, &header, &u, &y))?;
    let mut meta = meta;
    if let Some(obj) = meta.as_object_mut() {
        obj.insert("csv_bytes".into(), json!(digest.bytes));
        obj.insert("csv_sha256".into(), json!(digest.sha256));
    }
    let mut meta_text = serde_json::to_string_pretty(&meta).expect("a JSON value serialises");
    meta_text.push('\n');
    let side = stage_with(&sidecar, |w| w.write_all(meta_text.as_bytes()))?;
    commit_all(vec![csv, side])?;

    let text = format!(
        "{file}: {samples} samples at {} Hz, {} input (seed {seed}), noise {} of each output's std\n",
        fmt_g(1.0 / dt),
        input.name(),
        fmt_g(noise)
    );
    crate::output::print_report(
        &text,
        args.json.then(|| {
            json!({
                "out": args.out.display().to_string(),
                "sidecar": sidecar.display().to_string(),
                "model": file,
                "samples": samples,
                "seed": seed,
                "input": input.name(),
                "noise": noise,
                "dt": dt,
                "columns": header.split(',').collect::<Vec<_>>(),
                "output_std_clean": clean_std,
            })
        }),
    );
    eprintln!("wrote {} and {}", args.out.display(), sidecar.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_record_is_written_as_shortest_round_trip_numbers() {
        let u = Mat::from_fn(2, 1, |i, _| [1.0, -0.1][i]);
        let y = Mat::from_fn(2, 2, |i, j| [[1e-7, 2.5], [1.0 / 3.0, -0.0]][i][j]);
        let mut out = Vec::new();
        write_record(&mut out, "u1,y1,y2", &u, &y).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, "u1,y1,y2\n1.0,1e-7,2.5\n-0.1,0.3333333333333333,-0.0\n");
        for line in text.lines().skip(1) {
            for v in line.split(',') {
                assert!(v.parse::<f64>().is_ok(), "{v}");
            }
        }
    }
}
