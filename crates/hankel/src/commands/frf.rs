//! `hankel frf DATA... --input COLS --output COLS [--fs HZ | --time-column NAME] [--method welch|periodic]
//! ... --out FRF.csv [--svg FRF.svg]`: the nonparametric frequency response from time data
//! (`subspace::frequency`), written as an FRF file.
//!
//! Welch's H1 estimate for any input, with coherence and variance per line; or, for periodic
//! excitation (`--periods P`), the average over periods with the noise variance per line and the
//! nonlinear distortion at unexcited lines. Several files are several experiments and average.
//! Nothing is written on any error.

use super::data_args::DataArgs;
use super::{fmt_g, provenance};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, print_report, write_all_atomic};
use crate::plot::bode::{BodeCurve, bode_svg};
use clap::{Args as ClapArgs, ValueEnum};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use subspace::data::DataSet;
use subspace::frequency::{
    FrequencyError, Frf, PeriodicOptions, WelchOptions, Window, periodic, welch, write_frf,
};

/// The estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Welch's H1 estimate (any persistently exciting input): coherence and variance per line.
    Welch,
    /// Average over the periods of a periodic input (--periods): noise variance per line,
    /// nonlinear distortion at unexcited lines.
    Periodic,
}

/// The window of Welch's segments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WindowArg {
    /// sin²(πk/L).
    Hann,
    /// 0.54 − 0.46 cos(2πk/L).
    Hamming,
    /// No window.
    Rectangular,
}

impl From<WindowArg> for Window {
    fn from(w: WindowArg) -> Window {
        match w {
            WindowArg::Hann => Window::Hann,
            WindowArg::Hamming => Window::Hamming,
            WindowArg::Rectangular => Window::Rectangular,
        }
    }
}

/// The default Welch segment: 1024 samples, or the largest power of two that gives at least 8
/// half-overlapping segments of the shortest record.
const DEFAULT_NFFT: usize = 1024;

/// Arguments of `hankel frf`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Data files, one experiment each; they average.
    #[arg(required = true, value_name = "DATA")]
    pub data: Vec<PathBuf>,
    #[command(flatten)]
    pub columns: DataArgs,
    /// The estimator.
    #[arg(long, value_enum, default_value = "welch")]
    pub method: MethodArg,
    /// Welch: the segment length in samples (any length; a power of two is fastest) [default:
    /// 1024, or less so that at least 8 half-overlapping segments fit]
    #[arg(long, value_name = "N")]
    pub nfft: Option<usize>,
    /// Welch: the overlap of consecutive segments, a fraction in [0, 1).
    #[arg(long, value_name = "F", default_value_t = 0.5)]
    pub overlap: f64,
    /// Welch: the window of each segment.
    #[arg(long, value_enum, default_value = "hann")]
    pub window: WindowArg,
    /// Periodic: the number of whole periods in each record (the period is the record length / P).
    #[arg(long, value_name = "P")]
    pub periods: Option<usize>,
    /// Periodic: leading periods dropped as the transient [default: 1 when P >= 3, else 0].
    #[arg(long, value_name = "K")]
    pub discard_periods: Option<usize>,
    /// Keep lines at or above this frequency (Hz).
    #[arg(long, value_name = "HZ")]
    pub fmin: Option<f64>,
    /// Keep lines at or below this frequency (Hz).
    #[arg(long, value_name = "HZ")]
    pub fmax: Option<f64>,
    /// The FRF file (CSV: freq_hz, OUT_IN_re, OUT_IN_im, OUT_IN_var, [OUT_IN_coherence]).
    #[arg(long, value_name = "FRF.csv")]
    pub out: PathBuf,
    /// Also draw the FRF as an SVG Bode plot.
    #[arg(long, value_name = "FRF.svg")]
    pub svg: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// A frequency-domain error: bad options and data are the input's fault (exit 2), a numerical
/// failure the job's (exit 1).
pub fn frequency_err(e: FrequencyError) -> CliError {
    match e {
        FrequencyError::Numerical(_) => CliError::job(e.to_string()),
        _ => CliError::input(e.to_string()),
    }
}

/// The phase of one channel in degrees, unwrapped along the grid.
pub fn unwrapped_phase_deg(values: &[lti::faer::c64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(values.len());
    let mut previous = 0.0;
    for v in values {
        let raw = v.im.atan2(v.re).to_degrees();
        let next = match out.last() {
            None => raw,
            Some(&last) => {
                let mut step = raw - previous;
                step -= 360.0 * (step / 360.0).round();
                last + step
            }
        };
        previous = raw;
        out.push(next);
    }
    out
}

/// The Bode curves of every channel of an FRF, labelled `label OUT/IN` (`label` alone for SISO).
pub fn frf_curves(frf: &Frf, label: &str) -> Vec<BodeCurve> {
    let mut curves = Vec::new();
    for (o, out) in frf.output_names.iter().enumerate() {
        for (i, inp) in frf.input_names.iter().enumerate() {
            let values = frf.channel(o, i);
            let keep: Vec<usize> = (0..frf.len()).filter(|&k| frf.freqs_hz[k] > 0.0).collect();
            let name = if frf.n_outputs() * frf.n_inputs() == 1 {
                label.to_string()
            } else {
                format!("{label} {out}/{inp}")
            };
            curves.push(BodeCurve {
                label: name,
                freq_hz: keep.iter().map(|&k| frf.freqs_hz[k]).collect(),
                mag_db: keep.iter().map(|&k| 20.0 * values[k].norm().log10()).collect(),
                phase_deg: unwrapped_phase_deg(&keep.iter().map(|&k| values[k]).collect::<Vec<_>>()),
                peaks_hz: Vec::new(),
            });
        }
    }
    curves
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

/// Runs `hankel frf`.
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    check_args(args)?;
    let t_load = Instant::now();
    let (data, time_source, _) = args.columns.load(&args.data)?;
    let load_s = t_load.elapsed().as_secs_f64();
    let t_est = Instant::now();
    let mut report = data_line(&data, &time_source, load_s);
    let (frf, method_json) = match args.method {
        MethodArg::Welch => welch_estimate(args, &data, &mut report)?,
        MethodArg::Periodic => periodic_estimate(args, &data, &mut report)?,
    };
    let frf = frf.band(args.fmin, args.fmax);
    if frf.is_empty() {
        return Err(CliError::input(format!(
            "no line of the estimate lies in --fmin {} .. --fmax {} Hz",
            args.fmin.map_or("0".into(), fmt_g),
            args.fmax.map_or("Nyquist".into(), fmt_g)
        )));
    }
    let estimate_s = t_est.elapsed().as_secs_f64();
    let text = frf_file_text(argv, &data.files, &frf);
    let svg = match &args.svg {
        Some(_) => Some(frf_svg(args, &frf)?),
        None => None,
    };
    let mut files: Vec<(&Path, &[u8])> = vec![(&args.out, text.as_bytes())];
    if let (Some(path), Some(svg)) = (&args.svg, &svg) {
        files.push((path, svg.as_bytes()));
    }
    write_all_atomic(&files)?;
    let _ = writeln!(
        report,
        "{} lines from {} to {} Hz, {} output(s) x {} input(s) ({estimate_s:.3} s)",
        frf.len(),
        fmt_g(frf.freqs_hz[0]),
        fmt_g(*frf.freqs_hz.last().expect("not empty")),
        frf.n_outputs(),
        frf.n_inputs()
    );
    let _ = writeln!(report, "wrote {}", args.out.display());
    if let Some(s) = &args.svg {
        let _ = writeln!(report, "wrote {}", s.display());
    }
    let summary =
        args.json.then(|| json_summary(args, argv, &data.files, &frf, method_json, (load_s, estimate_s)));
    print_report(&report, summary);
    Ok(())
}

/// Checks the outputs, the band and the flags of the method before the data are read.
fn check_args(args: &Args) -> CliResult<()> {
    let inputs: Vec<&Path> = args.data.iter().map(PathBuf::as_path).collect();
    let mut outs: Vec<&Path> = vec![&args.out];
    if let Some(s) = &args.svg {
        outs.push(s);
    }
    check_output_paths(&outs, &inputs)?;
    for (flag, value) in [("--fmin", args.fmin), ("--fmax", args.fmax)] {
        if let Some(f) = value
            && !(f.is_finite() && f >= 0.0)
        {
            return Err(CliError::input(format!("{flag}: expected a frequency >= 0 Hz, got {f}")));
        }
    }
    if let (Some(lo), Some(hi)) = (args.fmin, args.fmax)
        && lo >= hi
    {
        return Err(CliError::input(format!("--fmin {lo} must be below --fmax {hi}")));
    }
    match args.method {
        MethodArg::Welch => {
            if args.periods.is_some() || args.discard_periods.is_some() {
                return Err(CliError::input("--periods and --discard-periods apply to --method periodic"));
            }
        }
        MethodArg::Periodic => {
            if args.periods.is_none() {
                return Err(CliError::input(
                    "--method periodic needs --periods P, the whole periods in each record",
                ));
            }
            if args.nfft.is_some() {
                return Err(CliError::input(
                    "--nfft applies to --method welch; a periodic record's lines are its periods'",
                ));
            }
        }
    }
    Ok(())
}

/// Welch's H1 estimate, its lines of the report and its `--json` record.
fn welch_estimate(args: &Args, data: &DataSet, report: &mut String) -> CliResult<(Frf, serde_json::Value)> {
    let shortest = data.experiments.iter().map(|e| e.n_samples()).min().unwrap_or(0);
    let nfft = args.nfft.unwrap_or_else(|| {
        let mut l = DEFAULT_NFFT;
        while l > 16 && (l / 2) * 9 > shortest {
            l /= 2;
        }
        l
    });
    let opts = WelchOptions { segment: nfft, overlap: args.overlap, window: args.window.into() };
    let est = welch(&data.experiments, data.dt, &opts, &data.output_names, &data.input_names)
        .map_err(frequency_err)?;
    // The coherence over the lines kept (--fmin, --fmax).
    let kept = est.frf.band(args.fmin, args.fmax);
    let coherence_where = |keep: &dyn Fn(f64) -> bool| -> Vec<f64> {
        (0..kept.len())
            .filter(|&k| keep(kept.freqs_hz[k]))
            .flat_map(|k| (0..kept.n_outputs()).map(move |o| (k, o)))
            .filter_map(|(k, o)| kept.coherence(k, o, 0))
            .collect()
    };
    let coherence = coherence_where(&|_| true);
    let min_coherence = coherence.iter().copied().fold(f64::INFINITY, f64::min);
    let median_coherence = median(coherence);
    // Outside the band the input excited the coherence is near zero by construction: its median
    // inside is the figure that says how good the estimate is.
    let band = subspace::spectrum::excited_band(&data.experiments, data.dt);
    let excited = band.map_or_else(Vec::new, |b| coherence_where(&|f| (b.low_hz..=b.high_hz).contains(&f)));
    let excited_lines = excited.len();
    let median_excited = median(excited);
    let _ = writeln!(
        report,
        "welch H1: {} segments of {nfft} samples ({} window, overlap {}), line spacing {} Hz",
        est.segments,
        opts.window.name(),
        fmt_g(args.overlap),
        fmt_g(1.0 / (nfft as f64 * data.dt))
    );
    let _ = writeln!(
        report,
        "coherence: median {:.4}, smallest {:.4} (over the lines kept and the outputs)",
        median_coherence, min_coherence
    );
    if let (Some(b), true) = (band, excited_lines > 0) {
        let _ = writeln!(
            report,
            "coherence inside the band the input excited ({} .. {} Hz, {} line(s) and output(s)): median {:.4}",
            fmt_g(b.low_hz),
            fmt_g(b.high_hz),
            excited_lines,
            median_excited
        );
    }
    let j = json!({
        "method": "welch", "nfft": nfft, "overlap": args.overlap, "window": opts.window.name(),
        "segments": est.segments, "coherence_median": median_coherence, "coherence_min": min_coherence,
        "excited_band_hz": band.map(|b| [b.low_hz, b.high_hz]),
        "coherence_median_excited": (excited_lines > 0).then_some(median_excited),
    });
    Ok((est.frf, j))
}

/// The periodic estimate, its lines of the report (noise and nonlinear distortion) and its
/// `--json` record.
fn periodic_estimate(
    args: &Args,
    data: &DataSet,
    report: &mut String,
) -> CliResult<(Frf, serde_json::Value)> {
    let periods = args.periods.expect("checked by check_args");
    let discard = args.discard_periods.unwrap_or(if periods >= 3 { 1 } else { 0 });
    let opts = PeriodicOptions { periods, discard };
    let est = periodic(&data.experiments, data.dt, &opts, &data.output_names, &data.input_names)
        .map_err(frequency_err)?;
    let _ = writeln!(
        report,
        "periodic: {} periods of {} samples ({} Hz lines), {discard} dropped as transient, {} excited lines",
        periods,
        est.period_samples,
        fmt_g(1.0 / (est.period_samples as f64 * data.dt)),
        est.frf.len()
    );
    match &est.noise_level_db {
        Some(levels) => {
            for (name, l) in data.output_names.iter().zip(levels) {
                let _ = writeln!(
                    report,
                    "noise on {name}: {l:.1} dB relative to the output at the excited lines"
                );
            }
        }
        None => {
            let _ = writeln!(report, "noise: one period averaged, no variance (give more periods)");
        }
    }
    match &est.distortion {
        Some(d) => {
            for (name, l) in data.output_names.iter().zip(&d.level_db) {
                let _ = writeln!(
                    report,
                    "nonlinear distortion on {name}: {l:.1} dB relative to the output at the excited lines ({} unexcited lines)",
                    d.freqs_hz.len()
                );
            }
        }
        None => {
            let _ = writeln!(
                report,
                "nonlinear distortion: not measurable, the excitation leaves no line unexcited inside its band"
            );
        }
    }
    let j = json!({
        "method": "periodic", "periods": periods, "discard_periods": discard,
        "period_samples": est.period_samples,
        "noise_level_db": est.noise_level_db,
        "distortion_level_db": est.distortion.as_ref().map(|d| d.level_db.clone()),
        "unexcited_lines": est.distortion.as_ref().map_or(0, |d| d.freqs_hz.len()),
    });
    Ok((est.frf, j))
}

/// The FRF file: `#` lines with the command and the data's SHA-256, then the table.
fn frf_file_text(argv: &[String], files: &[subspace::data::FileRecord], frf: &Frf) -> String {
    let mut text = format!("# hankel frf {}: {}\n", env!("CARGO_PKG_VERSION"), super::command_line(argv));
    for f in files {
        let _ = writeln!(text, "# data: {} sha256 {}", f.path, f.sha256);
    }
    text.push_str(&write_frf(frf));
    text
}

/// The `--svg` Bode plot of the estimate, labelled by the output file's stem.
fn frf_svg(args: &Args, frf: &Frf) -> CliResult<String> {
    let label = args.out.file_stem().map_or("FRF".into(), |s| s.to_string_lossy().into_owned());
    bode_svg("Frequency response estimate", &frf_curves(frf, &label), (1000, 800)).map_err(CliError::job)
}

/// The report's first line: what was loaded.
fn data_line(data: &DataSet, time_source: &str, load_s: f64) -> String {
    format!(
        "loaded {} experiment(s), {} samples, {} input(s), {} output(s), dt = {} s (from {}) ({load_s:.3} s)\n",
        data.experiments.len(),
        data.experiments.iter().map(|e| e.n_samples()).sum::<usize>(),
        data.input_names.len(),
        data.output_names.len(),
        fmt_g(data.dt),
        time_source
    )
}

/// The `--json` summary; `seconds` are loading and estimating.
fn json_summary(
    args: &Args,
    argv: &[String],
    files: &[subspace::data::FileRecord],
    frf: &Frf,
    method_json: serde_json::Value,
    (load_s, estimate_s): (f64, f64),
) -> serde_json::Value {
    let sources: Vec<serde_json::Value> =
        files.iter().map(|f| json!({"file": f.path, "sha256": f.sha256, "rows": f.rows})).collect();
    json!({
        "command": "frf",
        "out": args.out.display().to_string(),
        "lines": frf.len(),
        "freq_min_hz": frf.freqs_hz[0],
        "freq_max_hz": frf.freqs_hz.last(),
        "outputs": frf.output_names,
        "inputs": frf.input_names,
        "estimate": method_json,
        "seconds": {"load": load_s, "estimate": estimate_s},
        "provenance": provenance(argv, json!({"data": sources})),
    })
}
