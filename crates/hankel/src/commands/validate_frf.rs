//! `hankel validate MODEL.json --frf FRF.csv [--svg OUT.svg]`: the model's frequency response
//! against a measured FRF, the fit per channel (`100 (1 − ‖G_model − Ĝ‖ / ‖Ĝ‖)` over the lines),
//! the largest error against the FRF's own standard deviation where it has one, and a Bode overlay.

use super::frf::{frequency_err, frf_curves};
use super::validate::Args;
use super::{fmt_g, load_model, model_label};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, print_report, write_atomic};
use crate::plot::bode::{BodeCurve, BodeStyle, bode_svg_styled};
use crate::plot::layout::LineStyle;
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;
use subspace::frequency::mckelvey::frf_fit_percent;
use subspace::frequency::{FrequencyError, read_frf};

/// Runs `hankel validate MODEL.json --frf FRF.csv`.
pub fn run(args: &Args, frf_path: &Path) -> CliResult<()> {
    for (flag, given) in [
        ("--input", !args.columns.input.is_empty()),
        ("--output", !args.columns.output.is_empty()),
        ("--fs", args.columns.fs.is_some()),
        ("--time-column", args.columns.time_column.is_some()),
        ("--range", args.columns.range.is_some()),
    ] {
        if given {
            return Err(CliError::input(format!(
                "{flag} cannot be used with --frf: it applies to time data"
            )));
        }
    }
    let outs: Vec<&Path> = args.svg.iter().map(|p| p.as_path()).collect();
    check_output_paths(&outs, &[&args.model, frf_path])?;
    let file = args.model.display().to_string();
    let model = load_model(&args.model)?;
    let label = model_label(&model, &args.model);
    let frf = read_frf(frf_path).map_err(frequency_err)?;
    let fit = frf_fit_percent(&model.system, &frf).map_err(|e| match e {
        FrequencyError::Numerical(_) => CliError::job(format!("{file}: {e}")),
        _ => CliError::input(format!("{file}: {e}")),
    })?;
    let response = model.system.freq_response(&frf.freqs_hz).map_err(|e| super::lti_err(&file, e))?;
    let (p, m) = (frf.n_outputs(), frf.n_inputs());
    let mut text = String::new();
    let _ = writeln!(
        text,
        "model {label} ({file}, {}) against {} ({} lines, {} to {} Hz)",
        super::describe_time(model.system.dt()),
        frf_path.display(),
        frf.len(),
        fmt_g(frf.freqs_hz[0]),
        fmt_g(*frf.freqs_hz.last().expect("an FRF file has a line"))
    );
    let mut channels = Vec::new();
    for (o, fit_row) in fit.iter().enumerate() {
        for (i, &channel_fit) in fit_row.iter().enumerate() {
            // Where the FRF has a variance: the share of lines whose error is within 3 σ.
            let within = frf.has_variance().then(|| {
                let inside = (0..frf.len())
                    .filter(|&k| {
                        let err = (response.value(k, o, i) - frf.value(k, o, i)).norm();
                        err <= 3.0 * frf.variance(k, o, i).expect("has variance").sqrt()
                    })
                    .count();
                100.0 * inside as f64 / frf.len() as f64
            });
            let _ =
                write!(text, "  {} <- {}: fit {:.2} %", frf.output_names[o], frf.input_names[i], channel_fit);
            if let Some(w) = within {
                let _ = write!(text, ", {w:.1} % of lines within 3 sigma of the FRF");
            }
            text.push('\n');
            channels.push(json!({
                "output": frf.output_names[o], "input": frf.input_names[i],
                "fit_percent": crate::output::finite_or_null(channel_fit),
                "within_3_sigma_percent": within,
            }));
        }
    }
    if let Some(path) = &args.svg {
        let stem = frf_path.file_stem().map_or("FRF".into(), |s| s.to_string_lossy().into_owned());
        let mut curves: Vec<BodeCurve> = frf_curves(&frf, &format!("{stem} (measured)"));
        let n_measured = curves.len();
        for (o, fit_row) in fit.iter().enumerate() {
            for (i, &channel_fit) in fit_row.iter().enumerate() {
                let values = response.channel(o, i);
                let keep: Vec<usize> = (0..frf.len()).filter(|&k| frf.freqs_hz[k] > 0.0).collect();
                let name = if p * m == 1 {
                    format!("{label}, fit {:.1} %", channel_fit)
                } else {
                    format!(
                        "{label} {}/{}, fit {:.1} %",
                        frf.output_names[o], frf.input_names[i], channel_fit
                    )
                };
                curves.push(BodeCurve {
                    label: name,
                    freq_hz: keep.iter().map(|&k| frf.freqs_hz[k]).collect(),
                    mag_db: keep.iter().map(|&k| 20.0 * values[k].norm().log10()).collect(),
                    phase_deg: super::frf::unwrapped_phase_deg(
                        &keep.iter().map(|&k| values[k]).collect::<Vec<_>>(),
                    ),
                    peaks_hz: Vec::new(),
                });
            }
        }
        let styles: Vec<BodeStyle> = (0..curves.len())
            .map(|c| {
                let mut s = BodeStyle::nth(c);
                if c >= n_measured {
                    s.line = LineStyle::dashed(crate::plot::color(c), 2, 8, 4);
                }
                s
            })
            .collect();
        let svg =
            bode_svg_styled(&format!("{label} against the measured FRF"), &curves, &styles, (1000, 800))
                .map_err(CliError::job)?;
        write_atomic(path, svg.as_bytes())?;
        let _ = writeln!(text, "wrote {}", path.display());
    }
    let worst = fit.iter().flatten().copied().fold(f64::INFINITY, f64::min);
    print_report(
        &text,
        args.json.then(|| {
            json!({
                "model": file, "label": label, "frf": frf_path.display().to_string(),
                "lines": frf.len(), "channels": channels,
                "worst_fit_percent": crate::output::finite_or_null(worst),
            })
        }),
    );
    Ok(())
}
