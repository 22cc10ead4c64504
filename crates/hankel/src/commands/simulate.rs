//! `hankel simulate [--preset NAME | --params FILE] [--excitation chirp|multisine|prbs|noise|sine]
//! [--amplitude V] [--duration S] [--fs HZ] [--seed N] --out LOG.csv`: one run of the virtual
//! flapper (`flapper::simulate_to`: the rows are written to the CSV as they are made, so a long
//! run needs memory only for its drive, 8 bytes a sample).
//!
//! With `--model MODEL.json --samples N [--input white|prbs] [--noise REL]` it simulates a
//! discrete-time model file instead (see [`super::simulate_model`]); the flapper options are then
//! refused.
//!
//! Writes `LOG.csv` (columns `t, u, y, ...`, see the sidecar) and the sidecar `LOG.csv.json` with
//! the preset, the excitation, the seed and the column descriptions, the command line, and the
//! log's length and SHA-256 (`csv_bytes`, `csv_sha256`), which tie the sidecar to this log: runs
//! to the same `--out` at once leave one run's pair, never a mix, and a reader of the sidecar
//! ignores it beside another log. The
//! same arguments give the same bytes. A progress bar on stderr accompanies long runs when stderr
//! is a terminal.
//!
//! An amplitude that drives the actuator tip out of the fourbar's range is refused, not limited:
//! the run stops at the first sample outside (leaving no file), and the error (exit 2) names the
//! amplitude used, where the tip left the range, and the largest amplitude of the same
//! experiment that stays inside (three significant figures, found by a few trial runs). Every
//! preset's default amplitudes stay inside with margin.

use super::{fmt_g, fwmav_err, lti_err, provenance, shown};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, commit_all, stage_with, stage_with_digest};
use clap::{Args as ClapArgs, ValueEnum};
use flapper::{ExcitationKind, Preset, SimulationConfig};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// The excitation signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExcitationArg {
    /// Swept sine.
    Chirp,
    /// Schroeder-phase multisine.
    Multisine,
    /// Pseudo-random binary sequence.
    Prbs,
    /// Band-limited Gaussian noise (amplitude is RMS).
    Noise,
    /// Single sine.
    Sine,
}

impl From<ExcitationArg> for ExcitationKind {
    fn from(e: ExcitationArg) -> Self {
        match e {
            ExcitationArg::Chirp => ExcitationKind::Chirp,
            ExcitationArg::Multisine => ExcitationKind::Multisine,
            ExcitationArg::Prbs => ExcitationKind::Prbs,
            ExcitationArg::Noise => ExcitationKind::Noise,
            ExcitationArg::Sine => ExcitationKind::Sine,
        }
    }
}

/// Arguments of `hankel simulate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// A built-in preset: hmf-2011, linear, actuator-bench (default: hmf-2011).
    #[arg(long, value_name = "NAME", conflicts_with = "params")]
    pub preset: Option<String>,
    /// A preset file (JSON).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// The drive signal (default: the preset's).
    #[arg(long, value_enum)]
    pub excitation: Option<ExcitationArg>,
    /// Amplitude at the D/A in volts, 0 < V <= 1000: peak, or RMS for noise (default: the
    /// preset's). One that drives the tip out of the fourbar's range is refused with the largest
    /// that stays inside.
    #[arg(long, value_name = "V")]
    pub amplitude: Option<f64>,
    /// Record length in seconds, 0 < S <= 3.2e7, at least 2 and at most 200000000 samples with
    /// --fs (default: the preset's).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Sampling frequency in Hz, 0 < HZ <= 1e9 (default: the preset's).
    #[arg(long, value_name = "HZ")]
    pub fs: Option<f64>,
    /// Seed of the excitation and the sensor noise, any whole number 0 to 2^64 − 1 (default: the
    /// preset's; 0 with --model).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Simulate this discrete-time model file (hankel-model/1) instead of the flapper.
    #[arg(long, value_name = "MODEL.json")]
    pub model: Option<PathBuf>,
    /// With --model: the record length in samples, 1 to 50000000 (and what the memory allows).
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
    /// With --model: the input signal (default white).
    #[arg(long, value_enum, value_name = "SIGNAL")]
    pub input: Option<InputArg>,
    /// With --model: output noise, relative to each output's standard deviation, 0 to 1e6
    /// (default 0).
    #[arg(long, value_name = "REL")]
    pub noise: Option<f64>,
    /// RK4 steps per sample, 1 to 1000 (default: the preset's).
    #[arg(long, value_name = "K")]
    pub substeps: Option<usize>,
    /// The log file (CSV); the sidecar is written beside it as LOG.csv.json.
    #[arg(long, value_name = "LOG.csv")]
    pub out: PathBuf,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Classifies a `flapper` error: presets, files and settings are the input's; a diverged
/// simulation is the job's.
fn flapper_err(e: flapper::Error) -> CliError {
    match e {
        flapper::Error::Diverged { .. } => CliError::job(e.to_string()),
        flapper::Error::Physics(inner) => fwmav_err("preset", inner),
        flapper::Error::Lti(inner) => lti_err("preset", inner),
        other => CliError::input(other.to_string()),
    }
}

/// The refusal of an amplitude that drives the actuator tip out of the fourbar's range: the
/// amplitude used, where the run left the range, and the largest amplitude of the same
/// experiment (excitation, duration, fs, seed, substeps) that stays inside, found by
/// [`flapper::excitation::largest_amplitude_in_range`]; and whether no amplitude stays inside.
fn out_of_range(
    preset: &Preset,
    config: &SimulationConfig,
    amplitude_given: bool,
    (t_s, x_m, (lo, hi)): (f64, f64, (f64, f64)),
) -> CliResult<(CliError, bool)> {
    let kind = config.excitation.kind();
    let what = if kind == ExcitationKind::Noise { "RMS amplitude" } else { "amplitude" };
    let used = if amplitude_given {
        format!("--amplitude {} V", fmt_g(config.amplitude_v))
    } else {
        format!("the preset's default {what} {} V", fmt_g(config.amplitude_v))
    };
    let (largest, none_inside) =
        match flapper::excitation::largest_amplitude_in_range(preset, config).map_err(flapper_err)? {
            Some(limit) if limit.largest_v > 0.0 => (
                format!(
                    "; the largest {what} that stays inside for this {} (this duration, fs and seed) is {} V",
                    kind.name(),
                    fmt_g(limit.largest_v)
                ),
                false,
            ),
            _ => ("; no amplitude of this excitation stays inside".to_string(), true),
        };
    let err = CliError::input(format!(
        "{used}: the {} drives the actuator tip to x = {:.1} um at t = {:.4} s, outside the fourbar's \
         range [{:.1}, {:.1}] um{largest}",
        kind.name(),
        x_m * 1e6,
        t_s,
        lo * 1e6,
        hi * 1e6
    ));
    Ok((err, none_inside))
}

/// The parameter most likely at fault when a run from a parameter file blew up (see
/// `flapper::simulate::diagnose`): `; the likeliest cause in FILE: ...`.
fn divergence_cause(preset: &Preset, config: &SimulationConfig, file: &str) -> String {
    use flapper::simulate::diagnose::{RK4_LIMIT, suspect};
    let Some(s) = suspect(preset, config.fs_hz, config.substeps) else { return String::new() };
    let r = &s.rate;
    let named = format!("{} = {} {}", r.parameter, shown(r.value), r.unit);
    if s.rate_times_step > RK4_LIMIT {
        let remedy = if s.substeps_needed <= flapper::simulate::MAX_SUBSTEPS as f64 {
            format!("change {} or give --substeps {} or more", r.parameter, shown(s.substeps_needed))
        } else {
            format!(
                "change {} (resolving it would take {} substeps, more than the {} allowed)",
                r.parameter,
                fmt_g(s.substeps_needed),
                flapper::simulate::MAX_SUBSTEPS
            )
        };
        format!(
            "; the likeliest cause in {file}: {named} gives {} a rate of {} per second, too fast for RK4 \
             steps of {} s (rate × step = {}, stable below {:.2}): {remedy}",
            r.what,
            fmt_g(r.rate),
            fmt_g(s.step_s),
            fmt_g(s.rate_times_step),
            RK4_LIMIT
        )
    } else {
        format!(
            "; no parameter in {file} is too fast for the step (the fastest, {named} for {}, has rate × step = \
             {}, stable below {:.2}), so the drive is the likelier cause",
            r.what,
            fmt_g(s.rate_times_step),
            RK4_LIMIT
        )
    }
}

/// The sidecar's path: `LOG.csv` → `LOG.csv.json`.
pub fn sidecar_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_os_string();
    s.push(".json");
    PathBuf::from(s)
}

/// The most samples one run may have (the drive, 1.6 GB, is held in memory; the CSV would be
/// about 60 GB).
const MAX_SAMPLES: usize = 200_000_000;
/// The largest `--amplitude` (V at the D/A; a D/A gives some ±10 V, and every preset's
/// amplifier multiplies it).
const MAX_AMPLITUDE_V: f64 = 1e3;
/// The largest `--duration` (s): a year of flapping.
const MAX_DURATION_S: f64 = 3.2e7;
/// The largest `--fs` (Hz).
const MAX_FS_HZ: f64 = 1e9;
/// Samples above which a progress bar is shown (on a terminal).
const PROGRESS_THRESHOLD: usize = 20_000;

/// The rows written to the CSV as they come, and the sum of `y²` for the report.
struct CsvWithOutputPower<W: std::io::Write> {
    csv: flapper::CsvRows<W>,
    y_column: usize,
    sum_of_squares: f64,
}

impl<W: std::io::Write> flapper::RowSink for CsvWithOutputPower<W> {
    fn write_rows(&mut self, first: usize, columns: &[&[f64]]) -> std::io::Result<()> {
        self.sum_of_squares += columns[self.y_column].iter().map(|v| v * v).sum::<f64>();
        self.csv.write_rows(first, columns)
    }
}

/// The input signal of `simulate --model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InputArg {
    /// Standard-normal white noise.
    White,
    /// Random binary signal, ±1 with independent fair signs.
    Prbs,
}

impl InputArg {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            InputArg::White => "white",
            InputArg::Prbs => "prbs",
        }
    }
}

/// The `--model`-only options given without `--model` (an error for the flapper run).
pub fn model_only_flags(args: &Args) -> Vec<&'static str> {
    let present = [
        (args.samples.is_some(), "--samples"),
        (args.input.is_some(), "--input"),
        (args.noise.is_some(), "--noise"),
    ];
    present.into_iter().filter(|(yes, _)| *yes).map(|(_, f)| f).collect()
}

/// Runs `hankel simulate` of the flapper (`--model` runs `simulate_model::run`).
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    let model_only = model_only_flags(args);
    if !model_only.is_empty() {
        return Err(CliError::input(format!(
            "{} appl{} only with --model MODEL.json (simulating a model file), not to the flapper",
            model_only.join(", "),
            if model_only.len() == 1 { "ies" } else { "y" }
        )));
    }
    let sidecar = sidecar_path(&args.out);
    let inputs: Vec<&Path> = args.params.iter().map(PathBuf::as_path).collect();
    check_output_paths(&[&args.out, &sidecar], &inputs)?;
    let preset = match (&args.preset, &args.params) {
        (_, Some(p)) => {
            let text = super::read_text(p)?;
            Preset::from_json_str_named(&text, &p.display().to_string(), None).map_err(flapper_err)?
        }
        (Some(name), None) => Preset::builtin(name).map_err(flapper_err)?,
        (None, None) => Preset::builtin("hmf-2011").map_err(flapper_err)?,
    };
    let mut config = match args.excitation {
        Some(kind) => SimulationConfig::for_kind(&preset, kind.into()),
        None => SimulationConfig::from_preset(&preset),
    };
    let positive = |flag: &str, v: f64, max: f64, unit: &str| {
        if v.is_finite() && v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(CliError::input(format!(
                "{flag}: expected a positive number, at most {} {unit}, got {}",
                shown(max),
                shown(v)
            )))
        }
    };
    if let Some(a) = args.amplitude {
        config.amplitude_v = positive("--amplitude", a, MAX_AMPLITUDE_V, "V")?;
    }
    if let Some(d) = args.duration {
        config.duration_s = positive("--duration", d, MAX_DURATION_S, "s")?;
    }
    if let Some(f) = args.fs {
        config.fs_hz = positive("--fs", f, MAX_FS_HZ, "Hz")?;
    }
    if let Some(s) = args.seed {
        config.seed = s;
    }
    if let Some(k) = args.substeps {
        if !(1..=flapper::simulate::MAX_SUBSTEPS).contains(&k) {
            return Err(CliError::input(format!(
                "--substeps: expected 1 to {} RK4 steps a sample, got {k}",
                flapper::simulate::MAX_SUBSTEPS
            )));
        }
        config.substeps = k;
    }
    let samples = config.samples();
    if samples < 2 {
        return Err(CliError::input(format!(
            "--duration × --fs: {} s at {} Hz is {samples} sample(s); a log needs at least 2",
            shown(config.duration_s),
            shown(config.fs_hz)
        )));
    }
    if samples > MAX_SAMPLES {
        return Err(CliError::input(format!(
            "--duration × --fs: {samples} samples is more than the {MAX_SAMPLES} one run may have \
             (its drive is held in memory, 8 bytes a sample); simulate in shorter runs (different \
             --seed) or at a lower --fs"
        )));
    }
    let bar = if samples >= PROGRESS_THRESHOLD && std::io::stderr().is_terminal() {
        let bar = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("simulating {bar:40} {percent:>3}% (eta {eta})")
                .expect("a valid progress template"),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut progress = |fraction: f64| bar.set_position((fraction.clamp(0.0, 1.0) * 1000.0) as u64);
    // The rows go to the staged CSV as the run makes them; a failed run leaves no file.
    let mut failure = None;
    let mut finished = None;
    let staged = stage_with_digest(&args.out, |w| {
        let y_column = flapper::COLUMNS.iter().position(|&c| c == "y").expect("a y column");
        let csv = flapper::CsvRows::new(w, &flapper::COLUMNS)?;
        let mut sink = CsvWithOutputPower { csv, y_column, sum_of_squares: 0.0 };
        match flapper::simulate_to(&preset, &config, &mut sink, &mut progress) {
            Ok(metadata) => {
                finished = Some((metadata, sink.sum_of_squares));
                Ok(())
            }
            Err(flapper::Error::Sink { source, .. }) => Err(source),
            Err(e) => {
                failure = Some(e);
                Err(std::io::Error::other("the simulation failed"))
            }
        }
    });
    bar.finish_and_clear();
    if let Some(e) = failure {
        // A run that blew up (it diverged, or no amplitude stays inside the fourbar's range).
        let (mut err, blew_up) = match e {
            flapper::Error::OutOfRange { t_s, x_m, range_m } => {
                out_of_range(&preset, &config, args.amplitude.is_some(), (t_s, x_m, range_m))?
            }
            e @ flapper::Error::Diverged { .. } => (flapper_err(e), true),
            e => (flapper_err(e), false),
        };
        // With a parameter file in use: name the parameter most likely at fault.
        if let (true, Some(file)) = (blew_up, &args.params) {
            err.message.push_str(&divergence_cause(&preset, &config, &file.display().to_string()));
        }
        return Err(err);
    }
    let (csv, digest) = staged?;
    let (mut metadata, sum_of_squares) = finished.expect("a finished run");
    if let Some(obj) = metadata.as_object_mut() {
        obj.insert("provenance".into(), provenance(argv, json!({"operation": "simulate"})));
        obj.insert("csv".into(), json!(args.out.file_name().map(|n| n.to_string_lossy().into_owned())));
        // Ties the sidecar to this very log (readers ignore a sidecar whose log is another).
        obj.insert("csv_bytes".into(), json!(digest.bytes));
        obj.insert("csv_sha256".into(), json!(digest.sha256));
    }
    let mut meta = flapper::log::sidecar_json(&metadata);
    meta.push('\n');
    // The log and its sidecar are written together or not at all.
    let side = stage_with(&sidecar, |w| w.write_all(meta.as_bytes()))?;
    commit_all(vec![csv, side])?;

    let y_rms = (sum_of_squares / samples as f64).sqrt();
    let unit = preset.output_unit();
    let text = format!(
        "{}: {} excitation, amplitude {} V, {} s at {} Hz ({} samples, seed {}); output y in {unit}, RMS {}\n",
        preset.name,
        config.excitation.kind().name(),
        fmt_g(config.amplitude_v),
        fmt_g(config.duration_s),
        fmt_g(config.fs_hz),
        samples,
        config.seed,
        fmt_g(y_rms)
    );
    crate::output::print_report(
        &text,
        args.json.then(|| {
            json!({
                "out": args.out.display().to_string(),
                "sidecar": sidecar.display().to_string(),
                "preset": preset.name,
                "excitation": config.excitation.kind().name(),
                "amplitude_v": config.amplitude_v,
                "duration_s": config.duration_s,
                "fs_hz": config.fs_hz,
                "seed": config.seed,
                "samples": samples,
                "columns": flapper::COLUMNS,
                "output_unit": unit,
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
    fn the_sidecar_sits_beside_the_log() {
        assert_eq!(sidecar_path(Path::new("out/run.csv")), PathBuf::from("out/run.csv.json"));
    }
}
