//! `hankel validate MODEL.json DATA... --input COLS --output COLS [--fs|--time-column] [--range A:B]
//! [--detrend ...] [--svg OUT.svg]`: how well a model explains data, with `subspace::validate`.
//!
//! Per experiment and output: the simulation fit % `100·(1 − ‖y − ŷ‖/‖y − ȳ‖)` with the initial
//! state estimated, the one-step prediction fit when the model has a Kalman gain, the whiteness of
//! the residual and its cross-correlation with each input against the 99 % band `±2.576/√N`.
//! A continuous-time model is first discretised by ZOH at the data's sample time (a note says so);
//! a discrete model must have the data's sample time.

use super::data_args::{DataArgs, DetrendArg};
use super::{fmt_g, load_model, lti_err, model_label};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, write_atomic};
use crate::plot::time_series::{Panel, time_series_svg};
use clap::Args as ClapArgs;
use lti::convert::Discretization;
use serde_json::json;
use std::path::{Path, PathBuf};
use subspace::data::DataSet;
use subspace::validate::{CorrelationTest, ResidualKind, ValidateError, ValidationReport, validate};

/// Arguments of `hankel validate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The model file.
    #[arg(value_name = "MODEL.json")]
    pub model: PathBuf,
    /// Data files, one experiment each.
    #[arg(required_unless_present = "frf", value_name = "DATA")]
    pub data: Vec<PathBuf>,
    /// Validate against an FRF file instead of time data: fit per channel, Bode overlay (--svg).
    #[arg(long, value_name = "FRF.csv", conflicts_with = "data")]
    pub frf: Option<PathBuf>,
    #[command(flatten)]
    pub columns: DataArgs,
    /// Write measured against simulated outputs as SVG.
    #[arg(long, value_name = "OUT.svg")]
    pub svg: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Largest number of panels in the SVG (experiments × outputs).
const MAX_PANELS: usize = 8;

fn validate_err(file: &str, e: ValidateError) -> CliError {
    match e {
        ValidateError::Lti(inner) => lti_err(file, inner),
        other => CliError::input(format!("{file}: {other}")),
    }
}

/// `u = 1.5, y = -0.2` (and the slopes per second, when a line was removed).
pub fn describe_offsets(off: &lti::Offsets, inputs: &[String], outputs: &[String]) -> String {
    let mut parts = Vec::new();
    let name = |names: &[String], i: usize, prefix: &str| {
        names.get(i).cloned().unwrap_or_else(|| format!("{prefix}{}", i + 1))
    };
    for (j, v) in off.u0.iter().enumerate() {
        parts.push(format!("{} = {}", name(inputs, j, "u"), fmt_g(*v)));
    }
    for (i, v) in off.y0.iter().enumerate() {
        parts.push(format!("{} = {}", name(outputs, i, "y"), fmt_g(*v)));
    }
    if let (Some(su), Some(sy)) = (&off.u_slope, &off.y_slope) {
        let slopes: Vec<String> = su.iter().chain(sy).map(|s| fmt_g(*s)).collect();
        parts.push(format!("at the first sample, slopes {} per second", slopes.join(", ")));
    }
    parts.join(", ")
}

fn describe_test(t: &CorrelationTest) -> String {
    if t.negligible_signal {
        return "negligible signal (passes)".into();
    }
    format!(
        "{} of {} lags outside ±{:.4} ({}; at most {} allowed)",
        t.outside,
        t.lags.len(),
        t.band,
        if t.passes { "pass" } else { "FAIL" },
        t.allowed_outside
    )
}

/// Runs `hankel validate` on time data (`--frf` runs `validate_frf::run`).
pub fn run(args: &Args) -> CliResult<()> {
    let mut inputs: Vec<&Path> = args.data.iter().map(PathBuf::as_path).collect();
    inputs.push(&args.model);
    let outs: Vec<&Path> = args.svg.iter().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &inputs)?;
    let file = args.model.display().to_string();
    let mut model = load_model(&args.model)?;
    let label = model_label(&model, &args.model);
    let (set, _time_source, _) = args.columns.load(&args.data)?;
    let mut notes = match_model_to_data(args, &mut model, &set, &label, &file)?;
    let report = validate(&model, &set.experiments).map_err(|e| validate_err(&file, e))?;
    // The fit's spread from the model's own uncertainty, when it carries a covariance.
    let fit_std = match &model.covariance {
        Some(_) => match subspace::uncertainty::fit_interval(&model, &set.experiments) {
            Ok(s) => Some(s),
            Err(e) => {
                notes.push(format!("note: no interval for the fit: {e}"));
                None
            }
        },
        None => None,
    };
    if let Some(p) = &args.svg {
        let svg = outputs_svg(&label, &report, &set)?;
        write_atomic(p, svg.as_bytes())?;
    }
    crate::output::print_report(
        &text_report(&label, &file, &notes, &report, fit_std.as_ref()),
        args.json.then(|| {
            let mut summary = report.summary_json();
            if let Some(obj) = summary.as_object_mut() {
                obj.insert("model".into(), json!(file));
                obj.insert("label".into(), json!(label));
                obj.insert("dt".into(), json!(set.dt));
                obj.insert(
                    "worst_simulation_fit_percent".into(),
                    json!(report.worst_simulation_fit_percent()),
                );
                obj.insert(
                    "simulation_fit_percent_interval_95".into(),
                    json!(fit_std.as_ref().map(|s| {
                        s.bounds
                            .iter()
                            .map(|e| e.iter().map(|(l, h)| [*l, *h]).collect::<Vec<_>>())
                            .collect::<Vec<_>>()
                    })),
                );
                obj.insert(
                    "simulation_fit_interval_unstable_draws".into(),
                    json!(fit_std.as_ref().map(|s| s.unstable_draws)),
                );
                obj.insert("svg".into(), json!(args.svg.as_ref().map(|p| p.display().to_string())));
                obj.insert("notes".into(), json!(notes));
            }
            summary
        }),
    );
    if let Some(p) = &args.svg {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Makes the model fit the data as validated: its operating point applied or not, a continuous
/// model discretised at the data's dt (a discrete one must have it), its channels named by the
/// data's columns. Returns the notes that say so.
fn match_model_to_data(
    args: &Args,
    model: &mut lti::Model,
    set: &DataSet,
    label: &str,
    file: &str,
) -> CliResult<Vec<String>> {
    let mut notes = Vec::new();
    if let Some(off) = &model.offsets {
        if args.columns.detrend == DetrendArg::None {
            notes.push(format!(
                "note: {label} relates deviations from its operating point ({}); it is removed from the data first",
                describe_offsets(off, &set.input_names, &set.output_names)
            ));
        } else {
            // The data are deviations from their own trend already; the model's would count twice.
            model.offsets = None;
            notes.push(format!(
                "note: the data were detrended by --detrend; {label}'s stored operating point is not applied"
            ));
        }
    }
    match model.system.dt() {
        None => {
            model.system = model.system.c2d(set.dt, Discretization::Zoh).map_err(|e| lti_err(file, e))?;
            // K and x0 of a continuous model have no meaning in the discretised one.
            model.kalman_gain = None;
            model.x0 = None;
            notes.push(format!(
                "note: {label} is continuous-time; validated after ZOH discretisation at the data's dt = {} s",
                fmt_g(set.dt)
            ));
        }
        Some(dt) => {
            if (dt - set.dt).abs() > 1e-6 * set.dt.max(dt) {
                return Err(CliError::input(format!(
                    "{file}: the model's sample time is {} s but the data's is {} s",
                    fmt_g(dt),
                    fmt_g(set.dt)
                )));
            }
        }
    }
    // The channels are named by the columns validated; the model's own names may differ (a model
    // identified on `uEst, yEst` is validated on `uVal, yVal`).
    let renamed = |ours: &[String], theirs: &[String]| !ours.is_empty() && ours != theirs;
    if renamed(&model.inputs, &set.input_names) || renamed(&model.outputs, &set.output_names) {
        notes.push(format!(
            "note: {label}'s channels {} -> {} are validated against the columns {} -> {}",
            model.inputs.join(","),
            model.outputs.join(","),
            set.input_names.join(","),
            set.output_names.join(",")
        ));
    }
    model.inputs = set.input_names.clone();
    model.outputs = set.output_names.clone();
    Ok(notes)
}

/// The `--svg` plot: measured and simulated outputs, a panel per output and experiment (at most
/// `MAX_PANELS`).
fn outputs_svg(label: &str, report: &ValidationReport, set: &DataSet) -> CliResult<String> {
    let mut panels = Vec::new();
    let single = report.experiments.len() == 1;
    for (ev, exp) in report.experiments.iter().zip(&set.experiments) {
        for (i, o) in ev.outputs.iter().enumerate() {
            if panels.len() == MAX_PANELS {
                break;
            }
            let measured = exp.y.col_as_slice(i).to_vec();
            let simulated = ev.simulated.col_as_slice(i).to_vec();
            let desc = if single { o.name.clone() } else { format!("{} ({})", o.name, ev.source) };
            panels.push(Panel {
                y_desc: desc,
                curves: vec![
                    ("measured".into(), measured),
                    (format!("simulated, fit {:.1} %", o.simulation_fit_percent), simulated),
                ],
            });
        }
    }
    let longest = set.experiments.iter().map(|e| e.n_samples()).max().unwrap_or(0);
    let t: Vec<f64> = (0..longest).map(|k| k as f64 * set.dt).collect();
    // Panels of shorter experiments are padded with gaps so all share one time axis.
    for p in &mut panels {
        for (_, v) in &mut p.curves {
            v.resize(longest, f64::NAN);
        }
    }
    time_series_svg(&format!("{label}: measured and simulated outputs"), &t, &panels, 1000)
        .map_err(CliError::job)
}

/// The human report: the notes, then per experiment and output the fits and the residual tests.
fn text_report(
    label: &str,
    file: &str,
    notes: &[String],
    report: &ValidationReport,
    fit_std: Option<&subspace::uncertainty::FitInterval>,
) -> String {
    let mut text = String::new();
    for n in notes {
        text.push_str(n);
        text.push('\n');
    }
    text.push_str(&format!("model {label} ({file}) on {} experiment(s)\n", report.experiments.len()));
    for (e, ev) in report.experiments.iter().enumerate() {
        text.push_str(&format!("{} ({} samples):\n", ev.source, ev.samples));
        let kind = match ev.residuals {
            ResidualKind::Prediction => "one-step prediction residual",
            ResidualKind::Simulation => "simulation residual (no Kalman gain)",
        };
        for (j, o) in ev.outputs.iter().enumerate() {
            text.push_str(&format!("  {}: simulation fit {:.2} %", o.name, o.simulation_fit_percent));
            if let Some(s) = fit_std {
                let (low, high) = s.bounds[e][j];
                let which = if s.unstable_draws > 0 {
                    format!(
                        " stable models its covariance admits; {} of {} drawn were unstable",
                        s.unstable_draws, s.draws
                    )
                } else {
                    " models its covariance admits".to_string()
                };
                text.push_str(&format!(" ({low:.2} .. {high:.2} % for 95 % of the{which})"));
            }
            if let Some(p) = o.prediction_fit_percent {
                text.push_str(&format!(", one-step prediction fit {p:.2} %"));
            }
            text.push('\n');
            text.push_str(&format!(
                "    whiteness of the {kind}: {}\n",
                describe_test(&o.residual_autocorrelation)
            ));
            for (name, t) in report.input_names.iter().zip(&o.input_residual_cross_correlation) {
                text.push_str(&format!("    cross-correlation with input {name}: {}\n", describe_test(t)));
            }
        }
    }
    text.push_str(&format!(
        "residual tests: {}\n",
        if report.residual_tests_pass() { "pass" } else { "some fail" }
    ));
    text
}
