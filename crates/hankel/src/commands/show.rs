//! `hankel show MODEL.json`: what a model is — order, inputs and outputs, time domain, poles
//! with natural frequency (Hz) and damping ratio (with their standard deviations when the model
//! carries a covariance), DC gain, stability.

use super::{describe_time, fmt_e, fmt_g, load_model, model_label};
use crate::error::{CliError, CliResult};
use crate::output::{finite_or_null, print_json};
use clap::Args as ClapArgs;
use lti::statespace::mat_to_rows;
use serde_json::json;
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
    // The poles' standard deviations, when the model carries a covariance.
    let uncertainty = match &model.covariance {
        Some(c) => Some(
            lti::uncertainty::pole_uncertainty(sys, c)
                .map_err(|e| CliError::job(format!("{file}: key `covariance`: {e}")))?,
        ),
        None => None,
    };
    let std_of = |i: usize| uncertainty.as_ref().map(|u| u[i]);

    if args.json {
        let poles_json = lti::uncertainty::poles_json(&poles, uncertainty.as_deref());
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
            "dc_gain": dc.as_ref().ok().map(|g| mat_to_rows(g.as_ref())),
            "has_kalman_gain": model.kalman_gain.is_some(),
            "covariance": model.covariance.as_ref().map(|c| json!({
                "method": c.method, "samples": c.samples, "rank": c.rank(),
            })),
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
            for (i, row) in mat_to_rows(g.as_ref()).iter().enumerate() {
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
        if uncertainty.is_some() {
            out.push_str(&format!(
                "    {:>3}  {:>14}  {:>14}  {:>12}  {:>10}  {:>10}  {:>8}\n",
                "#", "real", "imag", "f_n [Hz]", "± std", "zeta", "± std"
            ));
        } else {
            out.push_str(&format!(
                "    {:>3}  {:>14}  {:>14}  {:>12}  {:>10}\n",
                "#", "real", "imag", "f_n [Hz]", "zeta"
            ));
        }
        for (i, p) in poles.iter().enumerate() {
            let f = p.natural_frequency_hz.map_or("-".into(), fmt_g);
            let z = p.damping_ratio.map_or("-".into(), |z| format!("{z:.4}"));
            let (re, im) = (fmt_e(p.value.re, 6), fmt_e(p.value.im, 6));
            match std_of(i) {
                Some(u) => {
                    let fs = u.natural_frequency_hz_std.map_or("-".into(), three_significant);
                    let zs = u.damping_ratio_std.map_or("-".into(), |s| format!("{s:.4}"));
                    out.push_str(&format!(
                        "    {:>3}  {re:>14}  {im:>14}  {f:>12}  {fs:>10}  {z:>10}  {zs:>8}\n",
                        i + 1
                    ));
                }
                None => out.push_str(&format!("    {:>3}  {re:>14}  {im:>14}  {f:>12}  {z:>10}\n", i + 1)),
            }
        }
    }
    if let Some(c) = &model.covariance {
        out.push_str(&format!(
            "  covariance: {} ({} samples; ± is one standard deviation, first order)\n",
            c.method, c.samples
        ));
    }
    crate::output::print_text(&out);
    Ok(())
}

/// The oscillating poles (positive imaginary part) with their natural frequency and damping ratio
/// and one standard deviation each, one line per pole, for identify's report.
pub fn describe_lightly_damped(poles: &[lti::uncertainty::PoleUncertainty]) -> String {
    let mut out = String::new();
    for u in poles.iter().filter(|u| u.pole.value.im > 0.0) {
        if let (Some(f), Some(fs), Some(z), Some(zs)) = (
            u.pole.natural_frequency_hz,
            u.natural_frequency_hz_std,
            u.pole.damping_ratio,
            u.damping_ratio_std,
        ) {
            out.push_str(&format!(
                "  mode f_n = {} ± {} Hz, zeta = {z:.4} ± {zs:.4}\n",
                fmt_g(f),
                three_significant(fs)
            ));
        }
    }
    out
}

/// A standard deviation to three significant digits (`0.158`, `21.3`, `1.2e-5` as `0.0000120`).
pub fn three_significant(x: f64) -> String {
    if !(x.is_finite() && x > 0.0) {
        return format!("{x}");
    }
    let decimals = (2.0 - x.log10().floor()).clamp(0.0, 12.0) as usize;
    format!("{x:.decimals$}")
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}
