//! `hankel reduce MODEL.json --order R [--method truncation|balancing-free|singular-perturbation]
//! --out OUT.json`: model reduction with `lti::reduce`.
//!
//! Prints the Hankel singular values of the (stable part of the) model, which states are kept,
//! and Glover's bound `‖G − G_r‖∞ ≤ 2 Σ_{i>r} σᵢ`. Truncation is exact at `s = ∞`, singular
//! perturbation (residualisation) keeps the DC gain.
//!
//! A model with unstable poles is split additively, `G = G_s + G_u`, and by default its stable
//! part `G_s` alone is reduced: the unstable poles are dropped and listed in a warning line. An
//! identified high-order model's unstable poles are almost always noise states fitted outside the
//! band the experiment excited (the paper's order-48 `P_I` has several), and Hankel singular
//! values and the error bound are defined for the stable part only. `--keep-unstable` keeps the
//! unstable part whole instead (SLICOT AB09MD, MATLAB's `balred`): it counts in `R`.
//!
//! A model identified by `hankel identify` records the band its input excited. Outside it the
//! model was fitted to noise, and a nearly undamped noise mode there can outrank a real mode in
//! Hankel singular value; so by default (`--band auto`) truncation balances over that band
//! (frequency-limited balanced truncation, `lti::reduce::frequency_limited`) when it is narrower
//! than `[0, Nyquist]`. `--band all` balances over every frequency (the ordinary Gramians, with
//! Glover's bound), `--band LO:HI` over a band in Hz. The reduced
//! model keeps names, label and offsets; a Kalman gain, noise covariances and `x0` belong to the
//! full state and are not carried over.

use super::{fmt_e, fmt_g, load_model, lti_err, model_label, provenance, sha256_file};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, write_all_atomic};
use crate::plot::singular_values::singular_values_svg;
use clap::{Args as ClapArgs, ValueEnum};
use lti::reduce::frequency_limited::frequency_limited_truncation;
use lti::reduce::{TruncationMethod, balanced_truncation, singular_perturbation, stable_part};
use lti::{Model, StateSpace};
use serde_json::json;
use std::path::{Path, PathBuf};

/// The reduction method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Balanced truncation, square-root method (the reduced model is balanced).
    Truncation,
    /// Balanced truncation, balancing-free square-root method (better conditioned).
    BalancingFree,
    /// Singular perturbation approximation (keeps the DC gain).
    SingularPerturbation,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Truncation => "truncation",
            Method::BalancingFree => "balancing-free",
            Method::SingularPerturbation => "singular-perturbation",
        }
    }
}

/// Arguments of `hankel reduce`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The model file to reduce.
    #[arg(value_name = "MODEL.json")]
    pub model: PathBuf,
    /// The order of the reduced model, 1 <= R < the order of the (stable part of the) model.
    #[arg(long, value_name = "R")]
    pub order: usize,
    /// Reduction method.
    #[arg(long, value_enum, default_value = "truncation")]
    pub method: Method,
    /// Label of the reduced model (default: the original's).
    #[arg(long, value_name = "NAME")]
    pub label: Option<String>,
    /// Write the Hankel singular values as an SVG plot with the order marked.
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// Reduce the stable part only, dropping the unstable part of G = G_s + G_u (the default;
    /// the flag is kept so that scripts may say so)
    #[arg(long, conflicts_with = "keep_unstable")]
    pub drop_unstable: bool,
    /// Keep the unstable part whole (it counts in R) and reduce the stable part beside it
    /// (SLICOT AB09MD, MATLAB balred); default: the unstable part is dropped, with a warning
    #[arg(long)]
    pub keep_unstable: bool,
    /// The band the truncation balances over: `auto` (the band the identification data excited,
    /// when the model records one narrower than [0, Nyquist]; else all), `all`, or `LO:HI` in Hz
    /// with 0 <= LO < HI <= the Nyquist frequency
    #[arg(long, value_name = "auto|all|LO:HI", default_value = "auto", allow_hyphen_values = true)]
    pub band: String,
    /// The reduced model file.
    #[arg(long, value_name = "OUT.json")]
    pub out: PathBuf,
    /// Carry the model's covariance to the reduced model (first-order propagation: two
    /// reductions of a perturbed model per direction of its factor). `auto` carries it when that
    /// is estimated, from the nominal reduction's time, to take at most 5 s
    #[arg(long, value_enum, default_value_t = super::identify::CovarianceArg::Auto, value_name = "WHEN")]
    pub covariance: super::identify::CovarianceArg,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `hankel reduce`.
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    let mut outs: Vec<&Path> = vec![&args.out];
    if let Some(s) = &args.svg {
        outs.push(s);
    }
    check_output_paths(&outs, &[&args.model])?;
    let model = load_model(&args.model)?;
    let file = args.model.display().to_string();
    let part = part_to_reduce(args, &model, &file)?;
    let band = band_for(args, &model, &part.system)?;
    let started = std::time::Instant::now();
    let outcome = reduce(args, &part.system, band, &file)?;
    // The reduction alone (stable/unstable split excluded), for benchmarks.
    let reduce_s = started.elapsed().as_secs_f64();
    let label = model_label(&model, &args.model);
    let (covariance, covariance_note) = match &model.covariance {
        None => (None, None),
        Some(cov) => carry_covariance(cov, &model.system, args, &outcome, reduce_s),
    };
    let out = reduced_model_file(args, argv, &model, &part, &outcome, covariance)?;
    let svg = match &args.svg {
        Some(_) => Some(singular_values_plot(args, &label, &outcome)?),
        None => None,
    };
    let text = out.to_json_string();
    let mut files: Vec<(&Path, &[u8])> = vec![(&args.out, text.as_bytes())];
    if let (Some(p), Some(svg)) = (&args.svg, &svg) {
        files.push((p, svg.as_bytes()));
    }
    write_all_atomic(&files)?;
    crate::output::print_report(
        &text_report(args, &label, &model, &part, &outcome, &out, covariance_note.as_deref()),
        args.json.then(|| json_summary(args, &model, &part, &outcome, reduce_s)),
    );
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

/// What is reduced: the whole model with `--keep-unstable`, else its stable part.
struct PartToReduce {
    system: StateSpace,
    /// How many unstable poles were dropped, and the list of them.
    dropped: usize,
    dropped_poles: String,
}

/// The part of the model to reduce, refused when it cannot be reduced to `--order`.
fn part_to_reduce(args: &Args, model: &Model, file: &str) -> CliResult<PartToReduce> {
    if model.system.order() == 0 {
        return Err(CliError::input(format!(
            "{file}: the model has no states; nothing to reduce (it is a static gain)"
        )));
    }
    let (system, dropped) = if args.keep_unstable {
        (model.system.clone(), 0)
    } else {
        stable_part(&model.system).map_err(|e| lti_err(file, e))?
    };
    let dropped_poles = if dropped > 0 { unstable_pole_list(&model.system, file)? } else { String::new() };
    if system.order() == 0 {
        return Err(CliError::input(format!(
            "{file}: dropping the unstable part leaves nothing to reduce: all {dropped} poles are unstable \
             ({dropped_poles}); --keep-unstable keeps the model whole"
        )));
    }
    if dropped > 0 && system.order() == 1 {
        return Err(CliError::input(format!(
            "{file}: its stable part, {dropped} unstable pole(s) dropped, has 1 state: there is nothing to reduce \
             (--keep-unstable keeps the unstable part whole: {dropped_poles})"
        )));
    }
    if args.order == 0 || args.order >= system.order() {
        return Err(CliError::input(format!(
            "--order: expected 1 ≤ R < {} (the order of {file}{}), got {}",
            system.order(),
            if dropped > 0 {
                format!("'s stable part, {dropped} unstable pole(s) dropped")
            } else {
                String::new()
            },
            args.order
        )));
    }
    Ok(PartToReduce { system, dropped, dropped_poles })
}

/// The band `--band` chooses for `sys`, refused with a method other than truncation.
fn band_for(args: &Args, model: &Model, sys: &StateSpace) -> CliResult<Option<(f64, f64, String)>> {
    // The unstable part kept whole has no band Gramians: `auto` then balances over every frequency.
    let band = if args.keep_unstable && args.band.trim() == "auto" {
        None
    } else {
        chosen_band(&args.band, model, sys)?
    };
    if band.is_some() && args.method != Method::Truncation {
        return Err(CliError::input(format!(
            "--band: a band applies to --method truncation only; give --band all with --method {}",
            args.method.name()
        )));
    }
    Ok(band)
}

/// Reduces `sys` to `--order` over the band, or by `--method` over every frequency.
fn reduce(args: &Args, sys: &StateSpace, band: Option<(f64, f64, String)>, file: &str) -> CliResult<Outcome> {
    Ok(match band {
        Some((low, high, why)) => {
            let r = frequency_limited_truncation(sys, args.order, low, high).map_err(|e| lti_err(file, e))?;
            Outcome {
                system: r.system,
                singular_values: r.singular_values,
                unstable_states_kept: 0,
                error_bound: None,
                band: Some((low, high, why)),
            }
        }
        None => {
            let r = match args.method {
                Method::Truncation => balanced_truncation(sys, args.order, TruncationMethod::SquareRoot),
                Method::BalancingFree => {
                    balanced_truncation(sys, args.order, TruncationMethod::BalancingFreeSquareRoot)
                }
                Method::SingularPerturbation => singular_perturbation(sys, args.order),
            }
            .map_err(|e| lti_err(file, e))?;
            Outcome {
                system: r.system,
                singular_values: r.hankel_singular_values,
                unstable_states_kept: r.unstable_states_kept,
                error_bound: Some(r.error_bound),
                band: None,
            }
        }
    })
}

/// The reduced model with the original's names, label and offsets, and its provenance.
fn reduced_model_file(
    args: &Args,
    argv: &[String],
    model: &Model,
    part: &PartToReduce,
    outcome: &Outcome,
    covariance: Option<lti::ParameterCovariance>,
) -> CliResult<Model> {
    let sv = &outcome.singular_values;
    let mut out = Model::new(outcome.system.clone());
    out.covariance = covariance;
    out.inputs = model.inputs.clone();
    out.outputs = model.outputs.clone();
    out.label = args.label.clone().or_else(|| model.label.clone());
    // The reduced model relates the same deviations, about the same operating point.
    out.offsets = model.offsets.clone();
    let file = args.model.display().to_string();
    let source = json!({"file": file, "sha256": sha256_file(&args.model)?, "provenance": model.provenance});
    out.provenance = provenance(
        argv,
        match (&outcome.band, outcome.error_bound) {
            (Some((low, high, why)), _) => json!({
                "operation": "reduce",
                "method": "frequency-limited truncation",
                "band_hz": {"low": low, "high": high, "why": why},
                "order": args.order,
                "original_order": model.system.order(),
                "band_hankel_singular_values": sv,
                "unstable_states_dropped": part.dropped,
                "source": source,
            }),
            (None, bound) => json!({
                "operation": "reduce",
                "method": args.method.name(),
                "order": args.order,
                "original_order": model.system.order(),
                "hankel_singular_values": sv,
                "error_bound": bound,
                "unstable_states_kept": outcome.unstable_states_kept,
                "unstable_states_dropped": part.dropped,
                "source": source,
            }),
        },
    );
    Ok(out)
}

/// The stable states the reduced model keeps.
fn stable_kept(args: &Args, outcome: &Outcome) -> usize {
    args.order - outcome.unstable_states_kept
}

/// The `--svg` plot of the Hankel singular values, the kept ones marked.
fn singular_values_plot(args: &Args, label: &str, outcome: &Outcome) -> CliResult<String> {
    let kept = stable_kept(args, outcome);
    let title = match &outcome.band {
        Some((low, high, _)) => format!(
            "Hankel singular values over {} .. {} Hz of {label}, order {} kept",
            fmt_g(*low),
            fmt_g(*high),
            args.order
        ),
        None => format!("Hankel singular values of {label}, order {kept} kept"),
    };
    singular_values_svg(&title, &outcome.singular_values, Some(kept), (900, 550)).map_err(CliError::job)
}

/// The human report: what was reduced how, the Hankel singular values, the covariance and the
/// error bound.
fn text_report(
    args: &Args,
    label: &str,
    model: &Model,
    part: &PartToReduce,
    outcome: &Outcome,
    out: &Model,
    covariance_note: Option<&str>,
) -> String {
    let dropped = part.dropped;
    let mut text = match &outcome.band {
        Some((low, high, why)) => format!(
            "{label}: order {} -> {} by balanced truncation over {} .. {} Hz ({why})\n",
            model.system.order(),
            args.order,
            fmt_g(*low),
            fmt_g(*high)
        ),
        None => {
            format!("{label}: order {} -> {} by {}\n", model.system.order(), args.order, args.method.name())
        }
    };
    if dropped > 0 {
        text.push_str(&format!(
            "warning: {dropped} unstable pole(s) dropped, the stable part reduced (--keep-unstable keeps them; \
             pairs listed once): {}\n",
            part.dropped_poles
        ));
    }
    if outcome.unstable_states_kept > 0 {
        text.push_str(&format!(
            "  {} unstable state(s) kept unchanged; the Hankel singular values are those of the stable part\n",
            outcome.unstable_states_kept
        ));
    }
    text.push_str(if outcome.band.is_some() {
        "  Hankel singular values over the band:\n"
    } else {
        "  Hankel singular values:\n"
    });
    let kept = stable_kept(args, outcome);
    for (i, s) in outcome.singular_values.iter().enumerate() {
        text.push_str(&format!(
            "    {:>3}  {}{}\n",
            i + 1,
            fmt_e(*s, 6),
            if i < kept { "  kept" } else { "" }
        ));
    }
    match (&out.covariance, covariance_note) {
        (Some(_), _) => text.push_str(
            "  covariance carried to the reduced model by first-order propagation (the reduction of each \
             perturbed model, its states' signs aligned)\n",
        ),
        (None, Some(why)) => text.push_str(&format!("note: the covariance is not carried over: {why}\n")),
        (None, None) => {}
    }
    match outcome.error_bound {
        Some(bound) => {
            text.push_str(&format!("  error bound ‖G − G_r‖∞ ≤ 2 Σ discarded σ = {}\n", fmt_e(bound, 6)))
        }
        None => text.push_str(
            "  (frequency-limited truncation has no a-priori error bound; bode compares the models)\n",
        ),
    }
    text
}

/// The `--json` summary.
fn json_summary(
    args: &Args,
    model: &Model,
    part: &PartToReduce,
    outcome: &Outcome,
    reduce_s: f64,
) -> serde_json::Value {
    let sv = &outcome.singular_values;
    match &outcome.band {
        Some((low, high, _)) => json!({
            "order": args.order,
            "original_order": model.system.order(),
            "unstable_states_dropped": part.dropped,
            "method": "frequency-limited truncation",
            "band_hz": [low, high],
            "band_hankel_singular_values": sv,
            "error_bound": null,
            "unstable_states_kept": 0,
            "out": args.out.display().to_string(),
            "timing": {"reduce_s": reduce_s},
        }),
        None => json!({
            "order": args.order,
            "original_order": model.system.order(),
            "unstable_states_dropped": part.dropped,
            "method": args.method.name(),
            "hankel_singular_values": sv,
            "error_bound": outcome.error_bound,
            "unstable_states_kept": outcome.unstable_states_kept,
            "out": args.out.display().to_string(),
            "timing": {"reduce_s": reduce_s},
        }),
    }
}

/// The reduced model's covariance, carried through the same reduction by first-order propagation
/// ([`lti::reduce::covariance`]), or why it is not: `--covariance never`, the time it would take
/// (2 reductions per direction of the factor) beyond [`CARRY_SECONDS_LIMIT`] with `auto`, or the
/// library's reason.
fn carry_covariance(
    cov: &lti::ParameterCovariance,
    full: &StateSpace,
    args: &Args,
    outcome: &Outcome,
    reduce_s: f64,
) -> (Option<lti::ParameterCovariance>, Option<String>) {
    use super::identify::CovarianceArg;
    use lti::reduce::covariance::{NotCarried, Reducer, ReductionDone, carry_cost, reduced_covariance};
    if args.covariance == CovarianceArg::Never {
        return (None, Some("--covariance never".into()));
    }
    let reductions = carry_cost(cov);
    let estimate_s = reductions as f64 * reduce_s;
    if args.covariance == CovarianceArg::Auto && estimate_s > CARRY_SECONDS_LIMIT {
        return (
            None,
            Some(format!(
                "carrying it would take about {estimate_s:.0} s ({reductions} reductions of the order-{} model, \
                 {:.0} ms each), more than the {CARRY_SECONDS_LIMIT:.0} s spent automatically; --covariance \
                 always carries it anyway",
                full.order(),
                1e3 * reduce_s
            )),
        );
    }
    let reducer = match (&outcome.band, args.method) {
        (Some((low, high, _)), _) => Reducer::FrequencyLimited { low_hz: *low, high_hz: *high },
        (None, Method::Truncation) => Reducer::Truncation,
        (None, Method::BalancingFree) => Reducer::BalancingFree,
        (None, Method::SingularPerturbation) => Reducer::SingularPerturbation,
    };
    let done = ReductionDone {
        reducer,
        order: args.order,
        drop_unstable: !args.keep_unstable,
        reduced: &outcome.system,
        singular_values: &outcome.singular_values,
        unstable_states_kept: outcome.unstable_states_kept,
    };
    match reduced_covariance(cov, full, &done) {
        Ok(c) => (Some(c), None),
        Err(NotCarried::UnstablePartKept) => {
            (None, Some("the model keeps an unstable part (--keep-unstable)".into()))
        }
        Err(e) => (None, Some(e.to_string())),
    }
}

/// `--covariance auto` carries the covariance when it takes at most this many seconds.
const CARRY_SECONDS_LIMIT: f64 = lti::reduce::covariance::AUTO_CARRY_SECONDS;

/// A reduction by either route: ordinary balancing (with Glover's bound) or over a band.
struct Outcome {
    system: StateSpace,
    /// The Hankel singular values of the stable part (over the band, for a band).
    singular_values: Vec<f64>,
    unstable_states_kept: usize,
    /// Glover's bound; a frequency-limited truncation has none.
    error_bound: Option<f64>,
    /// The band balanced over, and why.
    band: Option<(f64, f64, String)>,
}

/// The band to balance over, from `--band` and the model's record: `None` for all frequencies.
fn chosen_band(flag: &str, model: &Model, sys: &StateSpace) -> CliResult<Option<(f64, f64, String)>> {
    let top = sys.dt().map_or(f64::INFINITY, |dt| 0.5 / dt);
    match flag.trim() {
        "all" => Ok(None),
        "auto" => Ok(super::excited_band(model).and_then(|(low, high)| {
            let whole = low <= 0.01 * top && high >= 0.99 * top;
            (!whole).then(|| {
                (
                    low,
                    high.min(top),
                    "the band the identification data excited; --band all balances over every frequency"
                        .to_string(),
                )
            })
        })),
        text => {
            let parsed = text
                .split_once(':')
                .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)));
            match parsed {
                Some((low, high))
                    if low.is_finite()
                        && high.is_finite()
                        && 0.0 <= low
                        && low < high
                        && high <= top * (1.0 + 1e-12) =>
                {
                    Ok(Some((low, high.min(top), "--band".to_string())))
                }
                _ => Err(CliError::input(format!(
                    "--band: expected auto, all or LO:HI in Hz with 0 <= LO < HI <= {} (the model's Nyquist frequency), got `{text}`",
                    fmt_g(top)
                ))),
            }
        }
    }
}

/// The unstable poles of a model as "f Hz (ζ z)" (or the pole itself when it has no frequency).
fn unstable_pole_list(sys: &StateSpace, file: &str) -> CliResult<String> {
    let poles = sys.poles().map_err(|e| lti_err(file, e))?;
    let unstable = |z: lti::faer::c64| match sys.dt() {
        None => z.re >= 0.0,
        Some(_) => z.norm() >= 1.0,
    };
    let list: Vec<String> = poles
        .iter()
        .filter(|p| unstable(p.value) && p.value.im >= 0.0)
        .map(|p| match (p.natural_frequency_hz, p.damping_ratio) {
            (Some(f), Some(z)) => format!("{f:.1} Hz (ζ {z:.4})"),
            _ => format!("{:.4}{:+.4}j", p.value.re, p.value.im),
        })
        .collect();
    Ok(list.join(", "))
}
