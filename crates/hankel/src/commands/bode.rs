//! `hankel bode MODEL.json... [--normalize-dc] [--fmin HZ --fmax HZ --points N] [--csv OUT.csv]
//! [--svg OUT.svg]`: frequency responses of several models on one log-spaced grid, their resonant
//! peaks, a CSV table and an SVG Bode plot.
//!
//! CSV columns: `freq_hz`, then for each model and channel `LABEL_mag_db` and `LABEL_phase_deg`,
//! where `LABEL` is the model's `label` or else its file stem; a MIMO model's channels are
//! suffixed with the output and input names (`P_I_y1_u2_mag_db`). Characters other than letters,
//! digits, `_`, `-` and `.` become `_`; a label used twice gets `_2`, `_3`, ...
//!
//! With `--confidence K` each model that carries a covariance (`identify` stores one) gets a band
//! of `K` standard deviations about its magnitude and phase (first-order propagation, see
//! `lti::uncertainty`): shaded in the SVG, as columns `LABEL_mag_db_lo`, `LABEL_mag_db_hi`,
//! `LABEL_phase_deg_lo`, `LABEL_phase_deg_hi` after the channel's own in the CSV, and each resonant
//! peak's frequency with its standard deviation in the summary.
//!
//! The default grid: `--points 500` log-spaced up to the lowest Nyquist frequency among the
//! discrete models (continuous models only: ten times the fastest pole), from a tenth of the
//! slowest pole (at most `fmax/100`).

use super::{fmt_g, load_model, lti_err, model_label};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, commit_all, finite_or_null, stage_with};
use crate::plot::bode::{BodeCurve, ConfidenceBand, bode_svg_with_bands};
use clap::Args as ClapArgs;
use lti::freq::{log_space, resonant_peaks};
use serde_json::json;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The most frequencies one Bode run evaluates.
pub const MAX_POINTS: usize = 1_000_000;
/// The range of `--fmin` and `--fmax` (Hz).
const MIN_FREQ_HZ: f64 = 1e-12;
const MAX_FREQ_HZ: f64 = 1e12;

/// Arguments of `hankel bode`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Model files to compare (hankel-model/1 JSON).
    #[arg(required = true, value_name = "MODEL.json")]
    pub models: Vec<PathBuf>,
    /// Divide every channel by its DC gain (each curve starts at 0 dB, 0 deg).
    #[arg(long)]
    pub normalize_dc: bool,
    /// Lowest frequency of the grid in Hz, 1e-12 to 1e12 (default: a tenth of the slowest pole's
    /// frequency, at most fmax/100).
    #[arg(long, value_name = "HZ")]
    pub fmin: Option<f64>,
    /// Highest frequency of the grid in Hz, above --fmin and at most 1e12 (default: the Nyquist
    /// frequency of the discrete models; for continuous ones ten times the fastest pole's frequency).
    #[arg(long, value_name = "HZ")]
    pub fmax: Option<f64>,
    /// Number of log-spaced frequencies, 2 to 1000000.
    #[arg(long, value_name = "N", default_value_t = 500)]
    pub points: usize,
    /// Shade a band of K standard deviations about each model that carries a covariance, and add
    /// its edges to the CSV (`--confidence` alone: 3, as MATLAB's showConfidence; K from 0.1 to 10)
    #[arg(long, value_name = "K", num_args = 0..=1, default_missing_value = "3")]
    pub confidence: Option<f64>,
    /// Write the responses as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Write a Bode plot as SVG.
    #[arg(long, value_name = "OUT.svg")]
    pub svg: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Replaces characters that would need quoting in a CSV header or a column name.
pub fn sanitize(name: &str) -> String {
    let s: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect();
    if s.is_empty() { "model".into() } else { s }
}

/// Makes labels unique by appending `_2`, `_3`, ... to repeats (after sanitising).
pub fn unique_labels(labels: &[String]) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = Vec::with_capacity(labels.len());
    for l in labels {
        let base = sanitize(l);
        let mut candidate = base.clone();
        let mut k = *seen.get(&base).unwrap_or(&0);
        while out.contains(&candidate) {
            k += 1;
            candidate = format!("{base}_{}", k + 1);
        }
        seen.insert(base, k);
        out.push(candidate);
    }
    out
}

/// The prefix of one channel's columns: `LABEL` for SISO, `LABEL_OUT_IN` for MIMO.
pub fn channel_prefix(label: &str, outputs: &[String], inputs: &[String], out: usize, inp: usize) -> String {
    if outputs.len() == 1 && inputs.len() == 1 {
        label.to_string()
    } else {
        format!("{label}_{}_{}", sanitize(&outputs[out]), sanitize(&inputs[inp]))
    }
}

/// The CSV header for models given as `(label, output names, input names)`.
pub fn csv_header(models: &[(String, Vec<String>, Vec<String>)]) -> Vec<String> {
    let with: Vec<_> = models.iter().map(|(l, o, i)| (l.clone(), o.clone(), i.clone(), false)).collect();
    csv_header_with_bands(&with)
}

/// The CSV header for models given as `(label, output names, input names, with a band)`: a
/// model with a confidence band has `_lo` and `_hi` columns after each of its own.
pub fn csv_header_with_bands(models: &[(String, Vec<String>, Vec<String>, bool)]) -> Vec<String> {
    let mut h = vec!["freq_hz".to_string()];
    for (label, outputs, inputs, band) in models {
        for out in 0..outputs.len() {
            for inp in 0..inputs.len() {
                let p = channel_prefix(label, outputs, inputs, out, inp);
                h.push(format!("{p}_mag_db"));
                h.push(format!("{p}_phase_deg"));
                if *band {
                    for col in ["mag_db_lo", "mag_db_hi", "phase_deg_lo", "phase_deg_hi"] {
                        h.push(format!("{p}_{col}"));
                    }
                }
            }
        }
    }
    h
}

struct Loaded {
    path: PathBuf,
    label: String,
    model: lti::Model,
}

/// The default grid limits (see the module docs).
fn default_limits(models: &[Loaded], fmin: Option<f64>, fmax: Option<f64>) -> CliResult<(f64, f64)> {
    let nyquist =
        models.iter().filter_map(|m| m.model.system.dt()).map(|dt| 0.5 / dt).fold(f64::INFINITY, f64::min);
    let mut pole_freqs = Vec::new();
    for m in models {
        if let Ok(poles) = m.model.system.poles() {
            pole_freqs.extend(
                poles.iter().filter_map(|p| p.natural_frequency_hz).filter(|f| *f > 0.0 && f.is_finite()),
            );
        }
    }
    let slowest = pole_freqs.iter().copied().fold(f64::INFINITY, f64::min);
    let fastest = pole_freqs.iter().copied().fold(0.0f64, f64::max);
    let fmax = match fmax {
        Some(f) => f,
        None if nyquist.is_finite() => nyquist,
        None if fastest > 0.0 => 10.0 * fastest,
        None => fmin.map_or(1000.0, |f| 1000.0 * f),
    };
    let fmin = match fmin {
        Some(f) => f,
        None => {
            let guess = if slowest.is_finite() { slowest / 10.0 } else { fmax / 1000.0 };
            guess.min(fmax / 100.0)
        }
    };
    if !(fmin.is_finite() && fmin > 0.0) {
        return Err(CliError::input(format!("--fmin: expected a positive frequency in Hz, got {fmin}")));
    }
    if !(fmax.is_finite() && fmax > fmin) {
        return Err(CliError::input(format!(
            "--fmax: expected a frequency above fmin = {fmin} Hz, got {fmax}"
        )));
    }
    Ok((fmin, fmax))
}

/// Runs `hankel bode`.
pub fn run(args: &Args) -> CliResult<()> {
    let outs = check_args(args)?;
    let models = load_models(&args.models)?;
    let labels = unique_labels(&models.iter().map(|m| m.label.clone()).collect::<Vec<_>>());
    let (fmin, fmax) = default_limits(&models, args.fmin, args.fmax)?;
    let freqs = log_space(fmin, fmax, args.points);
    let mut notes = nyquist_notes(&models, fmax);
    let mut report = String::new();
    let mut responses = Vec::new();
    for (m, label) in models.iter().zip(&labels) {
        responses.push(model_response(args, m, label, &freqs, (fmin, fmax), &mut report, &mut notes)?);
    }
    // Every channel of every model, in the CSV header's order.
    let curves: Vec<BodeCurve> = responses.iter_mut().flat_map(|r| std::mem::take(&mut r.curves)).collect();
    let bands: Vec<Option<ConfidenceBand>> =
        responses.iter_mut().flat_map(|r| std::mem::take(&mut r.bands)).collect();
    let svg = match &args.svg {
        Some(_) => Some(
            bode_svg_with_bands(&svg_title(args, &bands), &curves, &bands, (1000, 800))
                .map_err(CliError::job)?,
        ),
        None => None,
    };
    let header = csv_header_with_bands(
        &models
            .iter()
            .zip(&labels)
            .zip(&responses)
            .map(|((m, l), r)| (l.clone(), m.model.outputs.clone(), m.model.inputs.clone(), r.has_band))
            .collect::<Vec<_>>(),
    );
    write_outputs(args, &header, &freqs, &curves, &bands, svg.as_deref())?;
    crate::output::print_report(
        &report,
        args.json.then(|| {
            json!({
                "fmin_hz": fmin,
                "fmax_hz": fmax,
                "points": args.points,
                "normalize_dc": args.normalize_dc,
                "confidence_k": args.confidence,
                "models": responses.iter().map(|r| r.summary.clone()).collect::<Vec<_>>(),
                "csv": args.csv.as_ref().map(|p| p.display().to_string()),
                "svg": args.svg.as_ref().map(|p| p.display().to_string()),
                "timing": {"response_s": responses.iter().map(|r| r.response_s).sum::<f64>()},
            })
        }),
    );
    for n in &notes {
        eprintln!("{n}");
    }
    for p in outs {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Checks the output paths and the flags before any model is read; returns the outputs.
fn check_args(args: &Args) -> CliResult<Vec<&Path>> {
    let inputs: Vec<&Path> = args.models.iter().map(PathBuf::as_path).collect();
    let outs: Vec<&Path> = [&args.csv, &args.svg].into_iter().flatten().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &inputs)?;
    for (flag, f) in [("--fmin", args.fmin), ("--fmax", args.fmax)] {
        if let Some(f) = f {
            super::check_flag_range(flag, "a positive frequency in Hz", f, MIN_FREQ_HZ, MAX_FREQ_HZ)?;
        }
    }
    if args.points > MAX_POINTS {
        return Err(CliError::input(format!(
            "--points: expected at most {MAX_POINTS} frequencies, got {}",
            args.points
        )));
    }
    if args.points < 2 {
        return Err(CliError::input(format!(
            "--points: expected at least 2 frequencies, got {}",
            args.points
        )));
    }
    if let Some(k) = args.confidence {
        super::check_flag_range("--confidence", "a number of standard deviations", k, 0.1, 10.0)?;
    }
    Ok(outs)
}

fn load_models(paths: &[PathBuf]) -> CliResult<Vec<Loaded>> {
    let mut models = Vec::new();
    for p in paths {
        let model = load_model(p)?;
        let label = model_label(&model, p);
        models.push(Loaded { path: p.clone(), label, model });
    }
    Ok(models)
}

/// A note for each discrete model whose Nyquist frequency lies below `fmax`.
fn nyquist_notes(models: &[Loaded], fmax: f64) -> Vec<String> {
    let mut notes = Vec::new();
    for m in models {
        if let Some(dt) = m.model.system.dt()
            && fmax > 0.5 / dt * (1.0 + 1e-12)
        {
            notes.push(format!(
                "note: {} is discrete with Nyquist frequency {} Hz; above it the response repeats",
                m.label,
                fmt_g(0.5 / dt)
            ));
        }
    }
    notes
}

/// One model's response: a curve (and band) per channel, in the CSV header's order, and its
/// entry of the `--json` summary.
struct ModelResponse {
    curves: Vec<BodeCurve>,
    bands: Vec<Option<ConfidenceBand>>,
    has_band: bool,
    summary: serde_json::Value,
    /// The frequency-response evaluation alone, for benchmarks (no file reading or plotting).
    response_s: f64,
}

/// Evaluates one model on the grid, finds each channel's peaks and, when asked and possible, the
/// confidence band; its lines go to `report`, its notes to `notes`.
fn model_response(
    args: &Args,
    m: &Loaded,
    label: &str,
    freqs: &[f64],
    (fmin, fmax): (f64, f64),
    report: &mut String,
    notes: &mut Vec<String>,
) -> CliResult<ModelResponse> {
    let file = m.path.display().to_string();
    let sys = &m.model.system;
    let started = std::time::Instant::now();
    let mut resp = sys.freq_response(freqs).map_err(|e| lti_err(&file, e))?;
    let response_s = started.elapsed().as_secs_f64();
    let below_nyquist = match sys.dt() {
        Some(dt) => freqs.partition_point(|&f| f < 0.5 / dt * (1.0 - 1e-9)),
        None => freqs.len(),
    };
    if !sys.is_stable().map_err(|e| lti_err(&file, e))? {
        report.push_str(&format!(
            "warning: {} is unstable: its frequency response is not the steady-state response to a sine, \
             and its peaks are not resonances of a system at rest\n",
            m.label
        ));
    }
    let dc = if args.normalize_dc {
        let dc = sys.dc_gain().map_err(|e| CliError::input(format!("{file}: --normalize-dc: {e}")))?;
        resp = resp
            .normalized_by(dc.as_ref())
            .map_err(|e| CliError::input(format!("{file}: --normalize-dc: {e}")))?;
        Some(dc)
    } else {
        None
    };
    // The response's standard deviations, when asked for and the model carries a covariance.
    let uncertainty = match (args.confidence, &m.model.covariance) {
        (Some(_), Some(cov)) => Some((
            cov,
            if args.normalize_dc {
                lti::uncertainty::normalized_response_uncertainty(sys, cov, freqs)
            } else {
                lti::uncertainty::frequency_response_uncertainty(sys, cov, freqs)
            }
            .map_err(|e| lti_err(&file, e))?,
        )),
        (Some(_), None) => {
            notes.push(format!(
                "note: {} carries no covariance, so it has no confidence band (identify stores one and reduce carries it: see their --covariance)",
                m.label
            ));
            None
        }
        _ => None,
    };
    let k_std = args.confidence.unwrap_or(3.0);
    let mut out = ModelResponse {
        curves: Vec::new(),
        bands: Vec::new(),
        has_band: uncertainty.is_some(),
        summary: serde_json::Value::Null,
        response_s,
    };
    let mut channels = Vec::new();
    for o in 0..sys.n_outputs() {
        for i in 0..sys.n_inputs() {
            let shift_db = dc.as_ref().map_or(0.0, |g| 20.0 * g[(o, i)].abs().log10());
            // A discrete response repeats above Nyquist (its maxima there are aliases, e.g. of
            // DC at multiples of fs): peaks are sought below it only.
            let peaks = resonant_peaks(sys, o, i, &freqs[..below_nyquist]).map_err(|e| lti_err(&file, e))?;
            let prefix = channel_prefix(label, &m.model.outputs, &m.model.inputs, o, i);
            // A label shown twice is told apart by its unique CSV form (`P_T_2`).
            let shown = if label != sanitize(&m.label) { label.to_string() } else { m.label.clone() };
            let name = if sys.n_outputs() == 1 && sys.n_inputs() == 1 {
                shown
            } else {
                format!("{shown} {} <- {}", m.model.outputs[o], m.model.inputs[i])
            };
            if peaks.is_empty() {
                report.push_str(&format!(
                    "{name}: no resonant peak in {} .. {} Hz\n",
                    fmt_g(fmin),
                    fmt_g(fmax)
                ));
            }
            let band = super::excited_band(&m.model);
            let peak_std: Vec<Option<f64>> = match &uncertainty {
                Some((cov, _)) => peaks
                    .iter()
                    .map(|pk| lti::uncertainty::peak_frequency_std(sys, cov, o, i, pk.freq_hz))
                    .collect::<Result<_, _>>()
                    .map_err(|e| lti_err(&file, e))?,
                None => vec![None; peaks.len()],
            };
            let channel_peaks = ChannelPeaks { peaks: &peaks, std_hz: &peak_std, shift_db, band };
            report.push_str(&channel_peaks.lines(&name));
            channels.push(json!({
                "column_prefix": prefix,
                "output": m.model.outputs[o],
                "input": m.model.inputs[i],
                "peaks": channel_peaks.json(),
                "excited_band_hz": band.map(|(low, high)| json!([low, high])),
            }));
            let mag_db = resp.magnitude_db(o, i);
            let phase_deg = resp.phase_deg(o, i);
            out.bands.push(
                uncertainty
                    .as_ref()
                    .map(|(_, u)| confidence_band(&mag_db, &phase_deg, u, (o, i, sys.n_inputs()), k_std)),
            );
            out.curves.push(BodeCurve {
                label: name,
                freq_hz: freqs.to_vec(),
                mag_db,
                phase_deg,
                peaks_hz: peaks.iter().map(|p| p.freq_hz).collect(),
            });
        }
    }
    out.summary = json!({
        "file": file,
        "label": m.label,
        "dt": sys.dt(),
        "order": sys.order(),
        "confidence_band": out.has_band,
        "channels": channels,
    });
    Ok(out)
}

/// One channel's resonant peaks, their standard deviations, the dB shift of `--normalize-dc`
/// and the band the model's data excited.
struct ChannelPeaks<'a> {
    peaks: &'a [lti::freq::Peak],
    std_hz: &'a [Option<f64>],
    shift_db: f64,
    band: Option<(f64, f64)>,
}

impl ChannelPeaks<'_> {
    /// Beyond the band its identification data excited a model was fitted to noise: its peaks
    /// there are said to be unsupported rather than called resonances.
    fn supported(&self, f: f64) -> bool {
        self.band.is_none_or(|(low, high)| f >= low && f <= high)
    }

    /// The report's line for each peak.
    fn lines(&self, name: &str) -> String {
        let mut text = String::new();
        for (pk, sd) in self.peaks.iter().zip(self.std_hz) {
            if self.supported(pk.freq_hz) {
                let pm = sd.map_or(String::new(), |sd| format!(" ± {sd:.2e} Hz (one standard deviation)"));
                text.push_str(&format!(
                    "{name}: resonant peak at {} Hz{pm}, {:.2} dB\n",
                    fmt_g(pk.freq_hz),
                    pk.magnitude_db - self.shift_db
                ));
            } else if let Some((low, high)) = self.band {
                text.push_str(&format!(
                    "{name}: peak at {} Hz, {:.2} dB, outside the band its data excited ({} .. {} Hz): not supported by the data\n",
                    fmt_g(pk.freq_hz),
                    pk.magnitude_db - self.shift_db,
                    fmt_g(low),
                    fmt_g(high)
                ));
            }
        }
        text
    }

    /// The peaks as the `--json` summary lists them.
    fn json(&self) -> Vec<serde_json::Value> {
        self.peaks
            .iter()
            .zip(self.std_hz)
            .map(|(p, sd)| {
                json!({
                    "freq_hz": p.freq_hz,
                    "freq_hz_std": sd,
                    "magnitude_db": finite_or_null(p.magnitude_db - self.shift_db),
                    "in_excited_band": self.band.map(|_| self.supported(p.freq_hz)),
                })
            })
            .collect()
    }
}

/// The band of `k_std` standard deviations about one channel's magnitude and phase;
/// `(out, inp, n_inputs)` picks the channel.
fn confidence_band(
    mag_db: &[f64],
    phase_deg: &[f64],
    u: &lti::uncertainty::ResponseUncertainty,
    (out, inp, n_inputs): (usize, usize, usize),
    k_std: f64,
) -> ConfidenceBand {
    let (ms, ps) = (u.magnitude_db_std(out, inp, n_inputs), u.phase_deg_std(out, inp, n_inputs));
    let edge = |x: &[f64], sd: &[f64], sign: f64| -> Vec<f64> {
        x.iter().zip(sd).map(|(v, s)| v + sign * k_std * s).collect()
    };
    ConfidenceBand {
        mag_db_lo: edge(mag_db, &ms, -1.0),
        mag_db_hi: edge(mag_db, &ms, 1.0),
        phase_deg_lo: edge(phase_deg, &ps, -1.0),
        phase_deg_hi: edge(phase_deg, &ps, 1.0),
    }
}

fn svg_title(args: &Args, bands: &[Option<ConfidenceBand>]) -> String {
    let mut title =
        if args.normalize_dc { "Bode plot (normalised to the DC gain)" } else { "Bode plot" }.to_string();
    if bands.iter().any(Option::is_some) {
        title.push_str(&format!(", shaded ±{} standard deviations", fmt_g(args.confidence.unwrap_or(3.0))));
    }
    title
}

/// Writes the CSV and the SVG asked for: both files or neither.
fn write_outputs(
    args: &Args,
    header: &[String],
    freqs: &[f64],
    curves: &[BodeCurve],
    bands: &[Option<ConfidenceBand>],
    svg: Option<&str>,
) -> CliResult<()> {
    let mut staged = Vec::new();
    if let Some(path) = &args.csv {
        // `curves` holds the channels in the header's order, phases already unwrapped.
        staged.push(stage_with(path, |w| {
            let mut csv = csv::Writer::from_writer(w);
            csv.write_record(header)?;
            for (k, f) in freqs.iter().enumerate() {
                let mut row = Vec::with_capacity(header.len());
                row.push(format!("{f:e}"));
                for (c, b) in curves.iter().zip(bands) {
                    row.push(format!("{:e}", c.mag_db[k]));
                    row.push(format!("{:e}", c.phase_deg[k]));
                    if let Some(b) = b {
                        for x in [b.mag_db_lo[k], b.mag_db_hi[k], b.phase_deg_lo[k], b.phase_deg_hi[k]] {
                            row.push(format!("{x:e}"));
                        }
                    }
                }
                csv.write_record(&row)?;
            }
            csv.flush()?;
            Ok(())
        })?);
    }
    if let (Some(p), Some(svg)) = (&args.svg, svg) {
        staged.push(stage_with(p, |w| w.write_all(svg.as_bytes()))?);
    }
    commit_all(staged)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn siso_and_mimo_column_names() {
        let h = csv_header(&[
            ("P_I".into(), s(&["y"]), s(&["u"])),
            ("P_T".into(), s(&["y1", "y2"]), s(&["u1", "u2"])),
        ]);
        assert_eq!(
            h,
            s(&[
                "freq_hz",
                "P_I_mag_db",
                "P_I_phase_deg",
                "P_T_y1_u1_mag_db",
                "P_T_y1_u1_phase_deg",
                "P_T_y1_u2_mag_db",
                "P_T_y1_u2_phase_deg",
                "P_T_y2_u1_mag_db",
                "P_T_y2_u1_phase_deg",
                "P_T_y2_u2_mag_db",
                "P_T_y2_u2_phase_deg",
            ])
        );
    }

    #[test]
    fn labels_are_sanitised_and_made_unique() {
        assert_eq!(unique_labels(&s(&["P I", "P_I", "P,I", "x"])), s(&["P_I", "P_I_2", "P_I_3", "x"]));
        assert_eq!(sanitize("tip [m]"), "tip__m_");
        assert_eq!(sanitize(""), "model");
    }
}
