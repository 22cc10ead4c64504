//! `hankel show MODEL.json`: what a model is — order, inputs and outputs, time domain, poles
//! with natural frequency (Hz) and damping ratio, DC gain, stability.

use super::{describe_time, fmt_e, fmt_g, load_model, model_label};
use crate::error::{CliError, CliResult};
use crate::output::{finite_or_null, print_json};
use clap::Args as ClapArgs;
use lti::statespace::mat_to_rows;
use serde_json::{Value, json};
use std::path::PathBuf;

/// Arguments of `hankel show`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The model file (hankel-model/1 JSON).
    pub model: PathBuf,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `hankel show`.
pub fn run(args: &Args) -> CliResult<()> {
    let model = load_model(&args.model)?;
    let sys = &model.system;
    let label = model_label(&model, &args.model);
    let file = args.model.display();
    let poles = sys.poles().map_err(|e| CliError::job(format!("{file}: {e}")))?;
    let stable = sys.is_stable().map_err(|e| CliError::job(format!("{file}: {e}")))?;
    let abscissa = sys.spectral_abscissa().map_err(|e| CliError::job(format!("{file}: {e}")))?;
    let dc = sys.dc_gain();

    if args.json {
        let poles_json: Vec<Value> = poles
            .iter()
            .map(|p| {
                json!({
                    "re": p.value.re,
                    "im": p.value.im,
                    "natural_frequency_hz": p.natural_frequency_hz.map(finite_or_null),
                    "damping_ratio": p.damping_ratio.map(finite_or_null),
                })
            })
            .collect();
        print_json(&json!({
            "file": args.model.display().to_string(),
            "label": label,
            "order": sys.order(),
            "n_inputs": sys.n_inputs(),
            "n_outputs": sys.n_outputs(),
            "inputs": model.inputs,
            "outputs": model.outputs,
            "dt": sys.dt(),
            "continuous": !sys.is_discrete(),
            "stable": stable,
            "spectral_abscissa": finite_or_null(abscissa),
            "poles": poles_json,
            "dc_gain": dc.as_ref().ok().map(mat_to_rows),
            "has_kalman_gain": model.kalman_gain.is_some(),
            "offsets": model.offsets.as_ref().map(lti::Offsets::to_json),
        }));
        return Ok(());
    }

    let mut out = String::new();
    out.push_str(&format!("model {label} ({file})\n"));
    out.push_str(&format!("  {}\n", describe_time(sys.dt())));
    out.push_str(&format!(
        "  order {}, {} input{} ({}), {} output{} ({})\n",
        sys.order(),
        sys.n_inputs(),
        plural(sys.n_inputs()),
        model.inputs.join(", "),
        sys.n_outputs(),
        plural(sys.n_outputs()),
        model.outputs.join(", ")
    ));
    let margin = if sys.is_discrete() {
        format!("largest pole magnitude |z| = {}", fmt_g(abscissa))
    } else {
        format!("largest real part Re s = {}", fmt_g(abscissa))
    };
    if sys.order() == 0 {
        out.push_str("  stable: yes (a static gain, no poles)\n");
    } else {
        out.push_str(&format!("  stable: {} ({margin})\n", if stable { "yes" } else { "no" }));
    }
    if model.kalman_gain.is_some() {
        out.push_str("  Kalman gain K: present (one-step prediction available)\n");
    }
    if let Some(off) = &model.offsets {
        out.push_str(&format!(
            "  operating point (removed by detrending; the model relates deviations from it): {}\n",
            super::validate::describe_offsets(off, &model.inputs, &model.outputs)
        ));
    }
    match &dc {
        Ok(g) => {
            out.push_str("  DC gain:\n");
            for (i, row) in mat_to_rows(g).iter().enumerate() {
                let cells: Vec<String> = row.iter().map(|v| format!("{:>14}", fmt_e(*v, 6))).collect();
                out.push_str(&format!("    {:<8} {}\n", model.outputs[i], cells.join(" ")));
            }
        }
        Err(e) => out.push_str(&format!("  DC gain: none ({e})\n")),
    }
    if !poles.is_empty() {
        let plane = if sys.is_discrete() { "z" } else { "s" };
        out.push_str(&format!(
            "  poles ({plane}-plane{}):\n",
            if sys.is_discrete() {
                "; frequency and damping of the continuous equivalent s = ln(z)/dt"
            } else {
                ""
            }
        ));
        out.push_str(&format!(
            "    {:>3}  {:>14}  {:>14}  {:>12}  {:>10}\n",
            "#", "real", "imag", "f_n [Hz]", "zeta"
        ));
        for (i, p) in poles.iter().enumerate() {
            let f = p.natural_frequency_hz.map_or("-".into(), fmt_g);
            let z = p.damping_ratio.map_or("-".into(), |z| format!("{z:.4}"));
            out.push_str(&format!(
                "    {:>3}  {:>14}  {:>14}  {:>12}  {:>10}\n",
                i + 1,
                fmt_e(p.value.re, 6),
                fmt_e(p.value.im, 6),
                f,
                z
            ));
        }
    }
    crate::output::print_text(&out);
    Ok(())
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}
