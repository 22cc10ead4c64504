//! `hankel identify --frf FRF.csv --order N|auto [--horizon Q] [--fs HZ | --continuous]
//! [--weight variance|none] [--no-feedthrough] [--refine] --out MODEL.json`: a state-space model
//! from an FRF file by frequency-domain subspace identification (`subspace::frequency::mckelvey`,
//! McKelvey, Akçay & Ljung 1996), optionally refined by Levenberg–Marquardt on the weighted fit
//! (`subspace::frequency::refine`).
//!
//! Prints the singular values, the chosen order, with `--refine` the weighted fit before and
//! after, and the model's fit to the FRF per channel; `--explain` also teaches the steps. The
//! model's provenance records the FRF file and its SHA-256, and the refinement. Nothing is
//! written on any error.

use super::frf::frequency_err;
use super::identify::{Args, WeightArg};
use super::{fmt_e, fmt_g, provenance, sha256_file, write_model_and_singular_values};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, print_report};
use lti::Model;
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;
use subspace::frequency::mckelvey::{
    Domain, FrfIdentified, FrfOptions, FrfOrder, frf_fit_percent, identify_frf,
};
use subspace::frequency::refine::{FrfRefineOptions, FrfRefined, refine_frf};
use subspace::frequency::{Frf, read_frf};

/// The flags of `identify` that only time data use, with whether each was given.
fn time_data_flags(args: &Args) -> [(&'static str, bool); 6] {
    [
        ("--input", !args.columns.input.is_empty()),
        ("--output", !args.columns.output.is_empty()),
        ("--time-column", args.columns.time_column.is_some()),
        ("--range", args.columns.range.is_some()),
        ("--stream", args.stream),
        ("--stable", args.stable),
    ]
}

/// Runs `hankel identify --frf FRF.csv`.
pub fn run(args: &Args, frf_path: &Path, argv: &[String]) -> CliResult<()> {
    let (domain, order) = check_args(args, frf_path)?;
    let fitted = identify_and_refine(args, frf_path, domain, order)?;
    let model = model_file(args, argv, frf_path, domain, &fitted);
    let id = &fitted.id;
    write_model_and_singular_values(
        &model,
        &args.out,
        args.svd_svg.as_deref(),
        &format!("Singular values (frequency-domain subspace, q = {}), order {}", id.horizon, id.order),
        &id.singular_values,
        id.order,
    )?;
    print_report(
        &text_report(args, frf_path, domain, &fitted),
        args.json.then(|| {
            json!({
                "order": id.order,
                "order_reason": id.order_reason,
                "singular_values": id.singular_values,
                "horizon": id.horizon,
                "stable": fitted.stable,
                "fit_percent": fitted.fit,
                "weight": fitted.weight_name(),
                "feedthrough": !args.no_feedthrough,
                "refine": fitted.refine_json(),
                "domain": domain_json(domain, id),
                "out": args.out.display().to_string(),
                "timing": {"identify_s": fitted.identify_s, "refine_s": args.refine.then_some(fitted.refine_s)},
            })
        }),
    );
    Ok(())
}

/// Refuses time-data flags, checks the outputs, and reads the model's domain and the order rule.
fn check_args(args: &Args, frf_path: &Path) -> CliResult<(Domain, FrfOrder)> {
    if let Some((flag, _)) = time_data_flags(args).iter().find(|(_, given)| *given) {
        return Err(CliError::input(format!("{flag} cannot be used with --frf: it applies to time data")));
    }
    let mut outs: Vec<&Path> = vec![&args.out];
    if let Some(s) = &args.svd_svg {
        outs.push(s);
    }
    check_output_paths(&outs, &[frf_path])?;
    let domain = match (args.columns.fs, args.continuous) {
        (Some(fs), false) => {
            if !(fs.is_finite() && fs > 0.0) {
                return Err(CliError::input(format!(
                    "--fs: expected a positive sample rate in Hz, got {fs}"
                )));
            }
            Domain::Discrete { dt: 1.0 / fs }
        }
        (None, true) => Domain::Continuous,
        (Some(_), true) => {
            return Err(CliError::input("give either --fs HZ (a discrete model) or --continuous, not both"));
        }
        (None, false) => {
            return Err(CliError::input(
                "identify --frf needs --fs HZ (a discrete model of that sample rate) or --continuous",
            ));
        }
    };
    let order = match args.order.trim().to_ascii_lowercase().as_str() {
        "auto" => FrfOrder::HeldOut { max: args.order_max },
        "gap" => FrfOrder::LargestGap { max: args.order_max },
        text => match text.parse::<usize>() {
            Ok(n) if n > 0 && args.order_max.is_none() => FrfOrder::Fixed(n),
            Ok(n) if n > 0 => return Err(CliError::input("--order-max applies only to --order auto or gap")),
            _ => {
                return Err(CliError::input(format!(
                    "--order: expected a positive whole number, `auto` or `gap`, got `{}`",
                    args.order
                )));
            }
        },
    };
    Ok((domain, order))
}

/// The FRF, the model identified from it (refined on request) and its fit.
struct Fitted {
    frf: Frf,
    sha256: String,
    id: FrfIdentified,
    refined: Option<FrfRefined>,
    /// The final model's fit to the FRF per output and input (%).
    fit: Vec<Vec<f64>>,
    stable: Option<bool>,
    weight_by_variance: bool,
    identify_s: f64,
    refine_s: f64,
}

impl Fitted {
    /// The refined model, else the subspace one.
    fn system(&self) -> &lti::StateSpace {
        self.refined.as_ref().map_or(&self.id.system, |r| &r.system)
    }

    fn weight_name(&self) -> &'static str {
        if self.weight_by_variance { "variance" } else { "none" }
    }

    /// The refinement as the provenance and `--json` record it.
    fn refine_json(&self) -> Option<serde_json::Value> {
        self.refined.as_ref().map(|r| {
            json!({
                "criterion": format!(
                    "weighted least squares in the frequency domain, sum over lines of w^2 |G - G_frf|^2, w = {}",
                    if self.weight_by_variance { "1/sigma from the FRF's variance" } else { "1" }
                ),
                "initial_cost": r.initial_cost,
                "final_cost": r.final_cost,
                "initial_fit_percent": r.initial_fit_percent(),
                "final_fit_percent": r.final_fit_percent(),
                "iterations": r.iterations,
                "stop_reason": r.stop_reason,
                "stabilised_start_poles": r.stabilised_start,
                "stable": r.stable,
            })
        })
    }
}

/// Reads the FRF, identifies, refines on request and scores the model against the FRF.
fn identify_and_refine(args: &Args, frf_path: &Path, domain: Domain, order: FrfOrder) -> CliResult<Fitted> {
    let frf = read_frf(frf_path).map_err(frequency_err)?;
    let sha256 = sha256_file(frf_path)?;
    let weight_by_variance = args.weight == WeightArg::Variance && frf.has_variance();
    let feedthrough = !args.no_feedthrough;
    let opts = FrfOptions { domain, order, horizon: args.horizon, weight_by_variance, feedthrough };
    let t_id = Instant::now();
    let id = identify_frf(&frf, &opts).map_err(frequency_err)?;
    let identify_s = t_id.elapsed().as_secs_f64();
    let t_refine = Instant::now();
    let refined = if args.refine {
        let options = FrfRefineOptions { weight_by_variance, feedthrough, ..FrfRefineOptions::default() };
        Some(
            refine_frf(&id.system, &frf, &options)
                .map_err(|e| CliError::job(format!("frequency-domain refinement: {e}")))?,
        )
    } else {
        None
    };
    let refine_s = t_refine.elapsed().as_secs_f64();
    let system = refined.as_ref().map_or(&id.system, |r| &r.system);
    let fit = frf_fit_percent(system, &frf).map_err(frequency_err)?;
    let stable = system.is_stable().ok();
    Ok(Fitted { frf, sha256, id, refined, fit, stable, weight_by_variance, identify_s, refine_s })
}

fn domain_json(domain: Domain, id: &FrfIdentified) -> serde_json::Value {
    match domain {
        Domain::Discrete { dt } => json!({"time": "discrete", "dt": dt}),
        Domain::Continuous => json!({"time": "continuous", "bilinear_t": id.bilinear_t}),
    }
}

/// The model file: the final model, the FRF's names, and the provenance.
fn model_file(args: &Args, argv: &[String], frf_path: &Path, domain: Domain, f: &Fitted) -> Model {
    let (frf, id) = (&f.frf, &f.id);
    let mut model = Model::new(f.system().clone());
    model.inputs = frf.input_names.clone();
    model.outputs = frf.output_names.clone();
    model.label = args.label.clone();
    model.provenance = provenance(
        argv,
        json!({
            "operation": "identify",
            "method": if f.refined.is_some() {
                "frequency-domain subspace (McKelvey, Akcay & Ljung 1996), refined by Levenberg-Marquardt on the FRF fit"
            } else {
                "frequency-domain subspace (McKelvey, Akcay & Ljung 1996)"
            },
            "frf": {
                "file": frf_path.display().to_string(),
                "sha256": f.sha256,
                "lines": frf.len(),
                "freq_min_hz": frf.freqs_hz[0],
                "freq_max_hz": frf.freqs_hz.last(),
            },
            "domain": domain_json(domain, id),
            "horizon": id.horizon,
            "order": id.order,
            "order_selection": args.order.trim().to_ascii_lowercase(),
            "order_reason": id.order_reason,
            "weight": f.weight_name(),
            "feedthrough": !args.no_feedthrough,
            "singular_values": id.singular_values,
            "refine": f.refine_json(),
            "fit_percent": f.fit,
        }),
    );
    model
}

/// The human report: the FRF read, the identification (with `--explain`, its steps), the
/// refinement and the fit per channel.
fn text_report(args: &Args, frf_path: &Path, domain: Domain, f: &Fitted) -> String {
    let (frf, id) = (&f.frf, &f.id);
    let weight_by_variance = f.weight_by_variance;
    let mut report = String::new();
    let _ = writeln!(
        report,
        "read {}: {} lines from {} to {} Hz, {} output(s) x {} input(s){}",
        frf_path.display(),
        frf.len(),
        fmt_g(frf.freqs_hz[0]),
        fmt_g(*frf.freqs_hz.last().expect("an FRF file has a line")),
        frf.n_outputs(),
        frf.n_inputs(),
        if frf.has_variance() { ", with variance" } else { "" }
    );
    if args.weight == WeightArg::Variance && !frf.has_variance() {
        let _ = writeln!(report, "note: the FRF has no OUT_IN_var columns; every line weighs the same");
    }
    if args.explain {
        let _ = writeln!(
            report,
            "each line k gives z_k = {}; the block rows G_k, z_k G_k, ..., z_k^(q-1) G_k (q = {}) are stacked beside\n\
             the input rows I, z_k I, ..., z_k^(q-1) I, real and imaginary parts side by side ({} x {} real matrix);\n\
             an LQ factorisation removes the input rows, and the SVD of what is left spans the observability matrix:",
            match domain {
                Domain::Discrete { .. } => "exp(j 2 pi f_k dt)".to_string(),
                Domain::Continuous => format!(
                    "(1 + s T/2)/(1 - s T/2), s = j 2 pi f_k, T = {} s (the bilinear map)",
                    fmt_g(id.bilinear_t.unwrap_or(f64::NAN))
                ),
            },
            id.horizon,
            id.horizon * (frf.n_inputs() + frf.n_outputs()),
            2 * frf.len() * frf.n_inputs()
        );
    } else {
        let _ = writeln!(
            report,
            "frequency-domain subspace, horizon q = {}, weight {}",
            id.horizon,
            f.weight_name()
        );
    }
    report.push_str("singular values:\n");
    for (i, chunk) in id.singular_values.chunks(6).enumerate() {
        let cells: Vec<String> = chunk.iter().map(|s| fmt_e(*s, 4)).collect();
        let _ = writeln!(report, "  {:>3}: {}", i * 6 + 1, cells.join("  "));
    }
    let _ = writeln!(report, "chosen {}", id.order_reason);
    if args.explain {
        let _ = writeln!(
            report,
            "C is the first block row of the leading {} singular vectors, A solves their shift equation in least squares,\n\
             and B, D minimise the {}squared error to the FRF, a linear least-squares problem{}",
            id.order,
            if weight_by_variance { "variance-weighted " } else { "" },
            if matches!(domain, Domain::Continuous) {
                "; the discrete model maps back by s = (2/T)(z - 1)/(z + 1)"
            } else {
                ""
            }
        );
    }
    if let Some(r) = &f.refined {
        if let Some(moved) = r.stabilised_start {
            let _ = writeln!(
                report,
                "the subspace model was unstable: {moved} pole(s) reflected into the stability region before the refinement"
            );
        }
        let _ = writeln!(
            report,
            "refined in the frequency domain: {}weighted fit {:.4} % -> {:.4} % (cost {} -> {}) in {} iteration(s), {:.3} s ({})",
            if weight_by_variance { "variance-" } else { "" },
            r.initial_fit_percent(),
            r.final_fit_percent(),
            fmt_e(r.initial_cost, 4),
            fmt_e(r.final_cost, 4),
            r.iterations,
            f.refine_s,
            r.stop_reason
        );
    }
    for (o, row) in f.fit.iter().enumerate() {
        for (i, fit) in row.iter().enumerate() {
            let _ = writeln!(
                report,
                "fit to the FRF {} <- {}: {:.2} %",
                frf.output_names[o], frf.input_names[i], fit
            );
        }
    }
    if f.stable == Some(false) {
        let _ = writeln!(report, "note: the identified model is unstable (try another order or horizon)");
    }
    let _ = writeln!(report, "wrote {} (identification {:.3} s)", args.out.display(), f.identify_s);
    report
}
