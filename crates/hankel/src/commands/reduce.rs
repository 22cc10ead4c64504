//! `hankel reduce MODEL.json --order R [--method truncation|balancing-free|singular-perturbation]
//! --out OUT.json`: model reduction with `lti::reduce`.
//!
//! Prints the Hankel singular values of the (stable part of the) model, which states are kept,
//! and Glover's bound `‖G − G_r‖∞ ≤ 2 Σ_{i>r} σᵢ`. Truncation is exact at `s = ∞`, singular
//! perturbation (residualisation) keeps the DC gain. An unstable part is kept whole and counts in
//! `R`. The reduced model keeps names and label (unless `--label`); a Kalman gain, noise
//! covariances and `x0` belong to the full state and are not carried over.

use super::{fmt_e, load_model, lti_err, model_label, provenance, sha256_file};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, print_json, write_all_atomic};
use crate::plot::singular_values::singular_values_svg;
use clap::{Args as ClapArgs, ValueEnum};
use lti::Model;
use lti::reduce::{TruncationMethod, balanced_truncation, singular_perturbation};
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
    /// The order of the reduced model.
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
    /// The reduced model file.
    #[arg(long, value_name = "OUT.json")]
    pub out: PathBuf,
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
    let sys = &model.system;
    if args.order == 0 || args.order >= sys.order() {
        return Err(CliError::input(format!(
            "--order: expected 1 ≤ R < {} (the order of {file}), got {}",
            sys.order(),
            args.order
        )));
    }
    let reduction = match args.method {
        Method::Truncation => balanced_truncation(sys, args.order, TruncationMethod::SquareRoot),
        Method::BalancingFree => {
            balanced_truncation(sys, args.order, TruncationMethod::BalancingFreeSquareRoot)
        }
        Method::SingularPerturbation => singular_perturbation(sys, args.order),
    }
    .map_err(|e| lti_err(&file, e))?;
    let hsv = &reduction.hankel_singular_values;
    let stable_kept = args.order - reduction.unstable_states_kept;

    let mut out = Model::new(reduction.system.clone());
    out.inputs = model.inputs.clone();
    out.outputs = model.outputs.clone();
    out.label = args.label.clone().or_else(|| model.label.clone());
    out.provenance = provenance(
        argv,
        json!({
            "operation": "reduce",
            "method": args.method.name(),
            "order": args.order,
            "original_order": sys.order(),
            "hankel_singular_values": hsv,
            "error_bound": reduction.error_bound,
            "unstable_states_kept": reduction.unstable_states_kept,
            "source": {"file": file, "sha256": sha256_file(&args.model)?, "provenance": model.provenance},
        }),
    );
    let svg = match &args.svg {
        Some(_) => Some(
            singular_values_svg(
                &format!(
                    "Hankel singular values of {}, order {stable_kept} kept",
                    model_label(&model, &args.model)
                ),
                hsv,
                Some(stable_kept),
                (900, 550),
            )
            .map_err(CliError::job)?,
        ),
        None => None,
    };
    let text = out.to_json_string();
    let mut files: Vec<(&Path, &[u8])> = vec![(&args.out, text.as_bytes())];
    if let (Some(p), Some(svg)) = (&args.svg, &svg) {
        files.push((p, svg.as_bytes()));
    }
    write_all_atomic(&files)?;

    let mut text = String::new();
    text.push_str(&format!(
        "{}: order {} -> {} by {}\n",
        model_label(&model, &args.model),
        sys.order(),
        args.order,
        args.method.name()
    ));
    if reduction.unstable_states_kept > 0 {
        text.push_str(&format!(
            "  {} unstable state(s) kept unchanged; the Hankel singular values are those of the stable part\n",
            reduction.unstable_states_kept
        ));
    }
    text.push_str("  Hankel singular values:\n");
    for (i, s) in hsv.iter().enumerate() {
        text.push_str(&format!(
            "    {:>3}  {}{}\n",
            i + 1,
            fmt_e(*s, 6),
            if i < stable_kept { "  kept" } else { "" }
        ));
    }
    text.push_str(&format!(
        "  error bound ‖G − G_r‖∞ ≤ 2 Σ discarded σ = {}\n",
        fmt_e(reduction.error_bound, 6)
    ));
    if args.json {
        eprint!("{text}");
        print_json(&json!({
            "order": args.order,
            "original_order": sys.order(),
            "method": args.method.name(),
            "hankel_singular_values": hsv,
            "error_bound": reduction.error_bound,
            "unstable_states_kept": reduction.unstable_states_kept,
            "out": args.out.display().to_string(),
        }));
    } else {
        crate::output::print_text(&text);
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
