//! `hankel identify DATA... --input COLS --output COLS [--fs HZ | --time-column NAME] ... --out MODEL.json`:
//! subspace identification with `subspace::identify`.
//!
//! Prints the singular values, the chosen order and why; `--explain` prints every intermediate
//! (Hankel sizes, the R-factor path, conditioning, weights). The model file records in its
//! provenance the command line, version, method, horizons, order, detrending, the data files
//! with their SHA-256 and the singular values. Nothing is written on any error: all outputs are
//! checked before the data are read and written only once identification has succeeded.

use super::data_args::{DataArgs, data_err};
use super::{fmt_e, provenance, write_model_and_singular_values};
use crate::error::{CliError, CliResult};
use crate::output::check_output_paths;
use clap::{Args as ClapArgs, ValueEnum};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;
use subspace::identify::{
    BdMethod, Identification, IdentifyError, Method, Order, ReadPath, StreamError,
    check_experiment_outputs_not_zero,
};
use subspace::refine::{RefineOptions, refine_output_error};

/// How the lines of an FRF are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WeightArg {
    /// By 1/σ from the FRF's OUT_IN_var columns (when it has them; else no weighting).
    Variance,
    /// Every line alike.
    None,
}

/// Whether the parameters' covariance is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CovarianceArg {
    /// When it is cheap (identify: the data in memory, an estimated 5 s of work and 512 MB at
    /// most; reduce: an estimated 5 s of reductions at most).
    Auto,
    /// Always (the data must be in memory; refused when the machine lacks the memory).
    Always,
    /// Never.
    Never,
}

/// The weighting of the subspace method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// MOESP or PI-MOESP, whichever simulates held-out data (the last third) better.
    Auto,
    /// MOESP (SLICOT IB01AD METH='M').
    Moesp,
    /// MOESP with past inputs only as instruments (PI-MOESP): output-error, no noise states.
    PiMoesp,
    /// N4SID, the unweighted oblique projection.
    N4sid,
    /// Canonical variate analysis.
    Cva,
}

impl MethodArg {
    fn method(self) -> Method {
        match self {
            MethodArg::Auto | MethodArg::Moesp => Method::Moesp,
            MethodArg::PiMoesp => Method::PiMoesp,
            MethodArg::N4sid => Method::N4sid,
            MethodArg::Cva => Method::Cva,
        }
    }
    fn name(self) -> &'static str {
        match self {
            MethodArg::Auto => "auto",
            MethodArg::Moesp => "moesp",
            MethodArg::PiMoesp => "pi-moesp",
            MethodArg::N4sid => "n4sid",
            MethodArg::Cva => "cva",
        }
    }
}

/// How B and D are estimated once A and C are known.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BdArg {
    /// Least squares on the state sequences (no second pass over the data).
    States,
    /// Simulation-error least squares jointly with x0 (SLICOT IB01CD).
    SimulationError,
    /// B, D by SLICOT IB01BD METH='C' / IB01PD's N4SID least squares (no second pass over the data).
    N4sid,
}

impl BdArg {
    fn bd_method(self) -> BdMethod {
        match self {
            BdArg::States => BdMethod::States,
            BdArg::SimulationError => BdMethod::SimulationError,
            BdArg::N4sid => BdMethod::N4sid,
        }
    }
}

/// Arguments of `hankel identify`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Data files, one experiment each (CSV with header, or headerless text such as DaISy .dat).
    #[arg(required_unless_present = "frf", value_name = "DATA")]
    pub data: Vec<PathBuf>,
    /// Identify from an FRF file instead of time data (frequency-domain subspace, McKelvey et al.
    /// 1996); with --fs HZ for a discrete model or --continuous.
    #[arg(long, value_name = "FRF.csv", conflicts_with = "data")]
    pub frf: Option<PathBuf>,
    /// With --frf: identify a continuous-time model (through the bilinear map).
    #[arg(long, requires = "frf")]
    pub continuous: bool,
    /// With --frf: weight each line by 1/sigma from the FRF's variance columns, or not.
    #[arg(long, value_enum, default_value = "variance", requires = "frf")]
    pub weight: WeightArg,
    #[command(flatten)]
    pub columns: DataArgs,
    /// Model order: a number; `auto`, by held-out validation (the first two thirds identify, the
    /// last third scores every order; the smallest stable order within 1 point of the best); or
    /// `gap`, the largest logarithmic gap of the singular values among stable orders (SLICOT's rule)
    #[arg(long, value_name = "N|auto|gap", default_value = "auto")]
    pub order: String,
    /// Largest order `auto` or `gap` may choose, at least 1 (default: l(f-1), the most the horizon
    /// allows).
    #[arg(long, value_name = "N")]
    pub order_max: Option<usize>,
    /// Past and future horizon s in samples, the block rows of the Hankel matrices: at least 2,
    /// at most what the record's length and the memory allow, both checked before any work
    /// (default, with l outputs: max(10, ceil(n/l) + 2) for --order n or --order-max n, else 10;
    /// less when the shortest record cannot support it).
    #[arg(long, value_name = "S")]
    pub horizon: Option<usize>,
    /// Weighting of the projection. `auto` (the default) identifies with MOESP and with PI-MOESP on
    /// the first two thirds of the data and keeps the one that simulates the last third better
    /// (records too short to split: MOESP); the others fix it
    #[arg(long, value_enum, default_value = "auto")]
    pub method: MethodArg,
    /// How B and D are estimated.
    #[arg(long = "bd", value_enum, default_value = "states")]
    pub bd: BdArg,
    /// Identify without feedthrough (D = 0; with --frf --continuous, the model vanishes at
    /// infinite frequency).
    #[arg(long)]
    pub no_feedthrough: bool,
    /// Make an unstable A stable also when the data are streamed (the stable shift equation,
    /// which moves every pole); with the data in memory this is the default
    #[arg(long, conflicts_with = "allow_unstable")]
    pub stable: bool,
    /// Keep an unstable estimate as it is. By default an unstable A (noise states of an order
    /// above what the data show) has its unstable poles reflected into the unit circle
    /// (z -> 1/conj(z), resonances kept) and B, D, x0 re-estimated by simulation error, with a warning
    #[arg(long)]
    pub allow_unstable: bool,
    /// Print every step of the identification (Hankel sizes, R factor, weights, conditioning).
    #[arg(long)]
    pub explain: bool,
    /// Write the singular values as an SVG plot with the chosen order marked.
    #[arg(long, value_name = "FILE")]
    pub svd_svg: Option<PathBuf>,
    /// Label of the model, for legends and CSV column names (default: the output file's stem).
    #[arg(long, value_name = "NAME")]
    pub label: Option<String>,
    /// Refine the subspace estimate by minimising the simulation (output) error with
    /// Levenberg–Marquardt over A, B, C, D and x0 (MATLAB's Focus 'simulation' followed by `oe`);
    /// the Kalman gain of the subspace model no longer fits and is dropped. With --frf: minimise
    /// the weighted fit to the FRF (sum of w^2 |G - G_frf|^2, w = 1/sigma with --weight variance)
    /// over A, B, C, D instead.
    #[arg(long)]
    pub refine: bool,
    /// Estimate the covariance of the model's parameters from the data (stored in the model
    /// file; `show` and `bode --confidence` use it): the asymptotic output-error covariance from
    /// the Jacobian at the model, with the residual variance per output
    #[arg(long, value_enum, default_value_t = CovarianceArg::Auto, value_name = "WHEN")]
    pub covariance: CovarianceArg,
    /// Read the data in passes without holding them in memory (automatic for records over
    /// 64 MB; not with `--bd simulation-error` or `--refine`, which need the data).
    #[arg(long)]
    pub stream: bool,
    /// The identified model file.
    #[arg(long, value_name = "MODEL.json")]
    pub out: PathBuf,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What the command reports about the data, however they were read.
struct DataSummary {
    experiments: usize,
    /// The band the inputs excite (in memory only: a stream is not analysed).
    band: Option<subspace::spectrum::ExcitedBand>,
    samples: usize,
    dt: f64,
    time_source: String,
    files: Vec<subspace::data::FileRecord>,
    input_names: Vec<String>,
    output_names: Vec<String>,
}

/// The covariance of the model identify writes (refined or subspace) when `--covariance` asks
/// for it: `Ok(Ok((covariance, seconds)))`, or `Ok(Err(why not))` (`None`: not asked for).
fn estimate_covariance(
    args: &Args,
    id: &subspace::identify::Identified,
    refined: Option<&subspace::refine::Refined>,
    experiments: &[subspace::data::Experiment],
) -> CliResult<Result<(lti::ParameterCovariance, f64), Option<String>>> {
    use subspace::uncertainty::{CovarianceOptions, CovariancePlan, output_error_covariance};
    if args.covariance == CovarianceArg::Never {
        return Ok(Err(None));
    }
    let sys = refined.map_or(&id.system, |r| &r.system);
    let n = sys.order();
    if n == 0 {
        return Ok(Err(Some("the model has no states".into())));
    }
    let samples: usize = experiments.iter().map(|e| e.n_samples()).sum();
    let plan = CovariancePlan::for_model(sys, samples, experiments.len());
    match args.covariance {
        CovarianceArg::Auto => {
            if let Some(why) = plan.auto_skip_reason(n, refined.is_some()) {
                return Ok(Err(Some(format!("{why}; --covariance always computes it anyway"))));
            }
        }
        _ => crate::limits::check_memory(
            "--covariance always",
            "the Jacobian of every sample and output",
            plan.memory,
        )?,
    }
    let options = CovarianceOptions {
        coordinates: Some(plan.coordinates),
        ..CovarianceOptions::for_estimate(refined.is_some(), !args.no_feedthrough)
    };
    let t = Instant::now();
    let x0 = refined.map(|r| r.x0.as_slice());
    match output_error_covariance(sys, experiments, x0, &options) {
        Ok(c) => Ok(Ok((c, t.elapsed().as_secs_f64()))),
        Err(e) => Ok(Err(Some(e.to_string()))),
    }
}

/// Classifies an identification error: data that cannot support the job on valid settings
/// (not persistently exciting, a numerical failure) exit 1; bad settings or data exit 2.
pub fn identify_err(e: IdentifyError) -> CliError {
    match e {
        IdentifyError::NotPersistentlyExciting(_)
        | IdentifyError::Numerical(_)
        | IdentifyError::CholeskyUnusable { .. }
        | IdentifyError::ZeroOutput { .. } => CliError::job(e.to_string()),
        _ => CliError::input(e.to_string()),
    }
}

/// Records of more bytes than this (all files together) are streamed by default.
pub const STREAM_THRESHOLD_BYTES: u64 = 64 << 20;

fn parse_order(text: &str, max: Option<usize>) -> CliResult<Order> {
    let t = text.trim();
    if max == Some(0) {
        return Err(CliError::input("--order-max: expected a whole number of at least 1, got 0"));
    }
    if t.eq_ignore_ascii_case("auto") {
        return Ok(Order::Auto { max });
    }
    if t.eq_ignore_ascii_case("gap") {
        return Ok(Order::LargestGap { max });
    }
    if max.is_some() {
        return Err(CliError::input("--order-max applies only to --order auto or gap"));
    }
    match t.parse::<usize>() {
        Ok(n) if n > 0 => Ok(Order::Fixed(n)),
        _ => Err(CliError::input(format!(
            "--order: expected a positive whole number, `auto` or `gap`, got `{text}`"
        ))),
    }
}

/// Runs `hankel identify` from time data (`--frf` runs `identify_frf::run`).
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    let plan = plan(args)?;
    let started = Instant::now();
    let estimate =
        if plan.streaming { identify_streamed(args, &plan)? } else { identify_loaded(args, &plan)? };
    let identify_s = started.elapsed().as_secs_f64() - estimate.load_s;
    // Messages wait until the job has succeeded: a failure prints exactly one line.
    let loaded = data_line(&estimate);
    let model = model_file(args, argv, &plan, &estimate);
    let id = &estimate.id;
    write_model_and_singular_values(
        &model,
        &args.out,
        args.svd_svg.as_deref(),
        &format!("Singular values ({}, s = {}), order {}", id.method, id.explanation.future, id.order),
        &id.singular_values,
        id.order,
    )?;
    let stable = model.system.is_stable().ok();
    crate::output::print_report(
        &text_report(args, &estimate, &model, stable),
        args.json.then(|| json_summary(args, &estimate, stable, identify_s)),
    );
    eprintln!("{loaded}");
    eprintln!("wrote {} (identification {identify_s:.3} s)", args.out.display());
    Ok(())
}

/// What the arguments ask for, checked before any data are read.
struct Plan {
    /// Read the data in passes rather than loading them.
    streaming: bool,
    /// Whether an unstable estimate is made stable.
    stable: bool,
    /// The identification of loaded data (detrended on loading).
    loaded: Identification,
    /// The identification of a stream, which the library detrends as it reads.
    streamed: Identification,
}

/// Checks the outputs and the settings and chooses how the data are read.
fn plan(args: &Args) -> CliResult<Plan> {
    let inputs: Vec<&Path> = args.data.iter().map(PathBuf::as_path).collect();
    let mut outs: Vec<&Path> = vec![&args.out];
    if let Some(s) = &args.svd_svg {
        outs.push(s);
    }
    check_output_paths(&outs, &inputs)?;
    let order = parse_order(&args.order, args.order_max)?;
    if let Some(s @ (0 | 1)) = args.horizon {
        return Err(CliError::input(format!("--horizon: expected at least 2 block rows, got {s}")));
    }
    if let Some(s) = args.horizon {
        crate::limits::check_identify_horizon(s, &args.columns.input, &args.columns.output)?;
    }
    let bytes: u64 = args.data.iter().filter_map(|p| std::fs::metadata(p).ok()).map(|m| m.len()).sum();
    let streamable = args.bd != BdArg::SimulationError && !args.refine;
    let streaming = streamable && (args.stream || bytes > STREAM_THRESHOLD_BYTES);
    // In memory an unstable estimate is mended by default (reflection keeps every stable pole);
    // from a stream only on request, since the stable shift equation moves every pole.
    let stable = args.stable || (!streaming && !args.allow_unstable);
    let mut builder = Identification::builder().method(args.method.method());
    if args.method == MethodArg::Auto {
        builder = builder.auto_method();
    }
    let mut builder =
        builder.order(order).feedthrough(!args.no_feedthrough).stable(stable).bd_method(args.bd.bd_method());
    if let Some(s) = args.horizon {
        builder = builder.horizon(s);
    }
    let loaded = builder.clone().build().map_err(identify_err)?;
    let streamed = builder.detrend(args.columns.detrend.into()).build().map_err(identify_err)?;
    if args.stream && !streamable {
        return Err(CliError::input("--stream: --bd simulation-error and --refine need the data in memory"));
    }
    Ok(Plan { streaming, stable, loaded, streamed })
}

/// The identified model and what came with it, however the data were read.
struct Estimate {
    id: subspace::identify::Identified,
    data: DataSummary,
    /// `streamed` or `loaded`.
    how_read: &'static str,
    /// What detrending removed.
    offsets: Option<lti::Offsets>,
    refined: Option<subspace::refine::Refined>,
    /// The covariance and the seconds it took, or (`covariance_note`) why there is none.
    covariance: Option<(lti::ParameterCovariance, f64)>,
    covariance_note: Option<String>,
    /// Seconds spent loading the data (0 for a stream).
    load_s: f64,
}

/// Identifies from the files read in passes (the library may still load a short record).
fn identify_streamed(args: &Args, plan: &Plan) -> CliResult<Estimate> {
    let (opts, time_source) = args.columns.load_options(&args.data)?;
    let s = plan.streamed.run_files(&args.data, &opts).map_err(|e| match e {
        StreamError::Data(e) => data_err(e),
        StreamError::Identify(e) => identify_err(e),
    })?;
    let data = DataSummary {
        band: None,
        experiments: s.samples.len(),
        samples: s.samples.iter().sum(),
        dt: s.dt,
        time_source,
        files: s.files,
        input_names: s.input_names,
        output_names: s.output_names,
    };
    let how_read = match s.read {
        ReadPath::Streamed => "streamed",
        ReadPath::LoadedAfterAll => "loaded",
    };
    let covariance_note = (args.covariance != CovarianceArg::Never)
        .then(|| "the data were streamed; the covariance needs them in memory".to_string());
    Ok(Estimate {
        offsets: s.id.offsets.clone(),
        id: s.id,
        data,
        how_read,
        refined: None,
        covariance: None,
        covariance_note,
        load_s: 0.0,
    })
}

/// Loads the data, identifies, refines on request and estimates the covariance.
fn identify_loaded(args: &Args, plan: &Plan) -> CliResult<Estimate> {
    let t_load = Instant::now();
    let (data, time_source, offsets) = args.columns.load(&args.data)?;
    let load_s = t_load.elapsed().as_secs_f64();
    check_experiment_outputs_not_zero(&data.output_names, &data.experiments, args.columns.detrend.into())
        .map_err(identify_err)?;
    let id = plan.loaded.run(&data.experiments, data.dt).map_err(identify_err)?;
    let refined = if args.refine {
        let options = RefineOptions { feedthrough: !args.no_feedthrough, ..RefineOptions::default() };
        Some(
            refine_output_error(&id.system, &data.experiments, &options)
                .map_err(|e| CliError::job(format!("output-error refinement: {e}")))?,
        )
    } else {
        None
    };
    let (covariance, covariance_note) =
        match estimate_covariance(args, &id, refined.as_ref(), &data.experiments)? {
            Ok(found) => (Some(found), None),
            Err(why) => (None, why),
        };
    let summary = DataSummary {
        band: subspace::spectrum::excited_band(&data.experiments, data.dt),
        experiments: data.experiments.len(),
        samples: data.experiments.iter().map(|e| e.n_samples()).sum(),
        dt: data.dt,
        time_source,
        files: data.files,
        input_names: data.input_names,
        output_names: data.output_names,
    };
    Ok(Estimate {
        id,
        data: summary,
        how_read: "loaded",
        offsets,
        refined,
        covariance,
        covariance_note,
        load_s,
    })
}

/// The line that says how the data were read.
fn data_line(e: &Estimate) -> String {
    let set = &e.data;
    format!(
        "{} {} experiment(s), {} samples, {} input(s), {} output(s), dt = {} s (from {}){}",
        e.how_read,
        set.experiments,
        set.samples,
        set.input_names.len(),
        set.output_names.len(),
        super::fmt_g(set.dt),
        set.time_source,
        if e.how_read == "loaded" { format!(" ({:.3} s)", e.load_s) } else { String::new() }
    )
}

/// The model file: the identified (or refined) model, its names and its provenance.
fn model_file(args: &Args, argv: &[String], plan: &Plan, e: &Estimate) -> lti::Model {
    let (id, set) = (&e.id, &e.data);
    let mut model = id.model();
    model.offsets = e.offsets.clone().or_else(|| id.offsets.clone());
    if let Some(r) = &e.refined {
        model.system = r.system.clone();
        model.x0 = r.x0.first().cloned();
        // K and the noise covariances belong to the subspace (A, C); after refinement they would
        // describe another model.
        model.kalman_gain = None;
        model.noise_covariance = None;
    }
    model.covariance = e.covariance.as_ref().map(|(c, _)| c.clone());
    model.inputs = set.input_names.clone();
    model.outputs = set.output_names.clone();
    model.label = args.label.clone();
    let order_selection = args.order.trim().to_ascii_lowercase();
    let mut identified = id.provenance(&subspace::provenance::Request {
        method_selection: args.method.name(),
        order_selection: &order_selection,
        detrend: args.columns.detrend.into(),
        feedthrough: !args.no_feedthrough,
        stable: plan.stable,
        read: e.how_read,
        bd_method: args.bd.bd_method(),
        dt: set.dt,
        band: set.band,
    });
    identified["range"] = json!(args.columns.range);
    identified["data"] =
        set.files.iter().map(|f| json!({"file": f.path, "sha256": f.sha256, "rows": f.rows})).collect();
    identified["x0_per_experiment"] = json!(id.x0);
    identified["warnings"] = json!(id.warnings);
    identified["covariance"] = match &e.covariance {
        Some((c, seconds)) => json!({"estimated": true, "method": c.method, "seconds": seconds}),
        None => json!({"estimated": false, "reason": e.covariance_note}),
    };
    identified["refine"] = json!(e.refined.as_ref().map(|r| r.provenance()));
    model.provenance = provenance(argv, identified);
    model
}

/// The human report: the identification (or its full explanation), the refinement, the
/// covariance and stability.
fn text_report(args: &Args, e: &Estimate, model: &lti::Model, stable: Option<bool>) -> String {
    let id = &e.id;
    let mut report = String::new();
    if args.explain {
        report.push_str(&id.explanation.to_string());
    } else {
        report.push_str(&format!(
            "{} weighting, horizons past {} / future {}, R factor by {}\n",
            id.method,
            id.explanation.past,
            id.explanation.future,
            id.path.as_str()
        ));
        if let Some(why) = &id.method_reason {
            report.push_str(&format!("weighting chosen: {why}\n"));
        }
        report.push_str("singular values:\n");
        for (i, chunk) in id.singular_values.chunks(6).enumerate() {
            let cells: Vec<String> = chunk.iter().map(|s| fmt_e(*s, 4)).collect();
            report.push_str(&format!("  {:>3}: {}\n", i * 6 + 1, cells.join("  ")));
        }
        report.push_str(&format!("{}\n", id.order_reason));
        for w in &id.warnings {
            report.push_str(&format!("warning: {w}\n"));
        }
    }
    if let Some(r) = &e.refined {
        report.push_str(&refinement_report(r));
    }
    match (&e.covariance, &e.covariance_note) {
        (Some((c, seconds)), _) => {
            report.push_str(&format!("covariance: {} ({seconds:.3} s)\n", c.method));
            if let Ok(poles) = lti::uncertainty::pole_uncertainty(&model.system, c) {
                report.push_str(&super::show::describe_lightly_damped(&poles));
            }
        }
        (None, Some(why)) => report.push_str(&format!("note: no covariance: {why}\n")),
        (None, None) => {}
    }
    if stable == Some(false) {
        report.push_str(if args.allow_unstable {
            "note: the identified model is unstable (--allow-unstable kept it so; without it the unstable poles are reflected)\n"
        } else {
            "note: the identified model is unstable (from a stream, --stable makes it stable; or try another order)\n"
        });
    }
    report
}

/// The refinement's lines of the report: a stabilised start, the cost, and a model on or beyond
/// the stability boundary.
fn refinement_report(r: &subspace::refine::Refined) -> String {
    let mut report = String::new();
    if let Some(moved) = r.stabilised_start {
        report.push_str(&format!(
            "note: the subspace model was unstable; {moved} of its poles were reflected into the unit circle \
             (z -> 1/conj(z)) before the refinement, which then kept the model stable\n"
        ));
    }
    report.push_str(&format!(
        "refined by output error: cost {} -> {} in {} iteration(s) ({})\n",
        super::fmt_g(r.initial_cost),
        super::fmt_g(r.final_cost),
        r.iterations,
        r.stop_reason
    ));
    if r.on_stability_boundary() {
        report.push_str(&format!(
            "warning: the refined model is barely stable (largest |z| = {:.7}): the output-error optimum lies \
             at or beyond the stability boundary; a lower order or more data may serve better\n",
            r.spectral_radius
        ));
    } else if r.spectral_radius >= 1.0 {
        report.push_str(&format!(
            "warning: the refined model is unstable (largest |z| = {:.4}): its start could not be stabilised\n",
            r.spectral_radius
        ));
    }
    report
}

/// The `--json` summary.
fn json_summary(args: &Args, e: &Estimate, stable: Option<bool>, identify_s: f64) -> serde_json::Value {
    let id = &e.id;
    json!({
        "order": id.order,
        "singular_values": id.singular_values,
        "method": id.method.as_str(),
        "method_reason": id.method_reason,
        "path": id.path.as_str(),
        "horizon": {"past": id.explanation.past, "future": id.explanation.future},
        "order_reason": id.order_reason,
        "stable": stable,
        "dt": e.data.dt,
        "samples": e.data.samples,
        "out": args.out.display().to_string(),
        "warnings": id.warnings,
        "covariance": e.covariance.is_some(),
        "refined": e.refined.as_ref().map(|r| json!({"initial_cost": r.initial_cost, "final_cost": r.final_cost, "iterations": r.iterations})),
        "timing": {"load_s": e.load_s, "identify_s": identify_s},
    })
}
