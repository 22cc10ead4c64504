//! What the output folder holds: the figures, the model files, `summary.json` and the report's
//! text and tables, all built from [`Results`] (pure functions, no I/O).

use super::figures::{
    Figure, bode_curve, bode_figure, bode_figure_styled, curve, reference_style, xy_figure,
};
use super::frf_section::{self, FrfStudy};
use super::report::{Block, Table, render};
use super::study::{P_I_METHOD, Spread, error_percent};
use super::{AmplitudePoint, Results, Settings, log_file};
use crate::commands::{fmt_g, provenance};
use crate::error::{CliError, CliResult};
use crate::output::finite_or_null;
use crate::plot::PALETTE;
use crate::plot::bode::{BodeCurve, BodeStyle};
use crate::plot::layout::LineStyle;
use crate::plot::singular_values::singular_values_svg;
use crate::plot::time_series::{Panel, time_series_svg};
use lti::{Model, StateSpace};
use serde_json::{Value, json};

/// The paper's numbers (§I, §II, §IV).
pub const PAPER_P_T_HZ: f64 = 133.0;
/// The identified resonance the paper states.
pub const PAPER_P_I_HZ: f64 = 127.0;
/// The earlier model of [1]: predicted and measured (Hz).
pub const EARLIER_MODEL_HZ: (f64, f64) = (170.0, 110.0);

/// A file of the output folder: its name and its bytes.
pub type OutputFile = (String, Vec<u8>);

/// File names of the model files.
pub const MODEL_FILES: [&str; 4] = ["p_i_48.json", "p_i_4.json", "p_i_4_continuous.json", "p_t.json"];

fn f1(x: f64) -> String {
    if x.is_finite() { format!("{x:.1}") } else { "–".into() }
}

fn f2(x: f64) -> String {
    if x.is_finite() { format!("{x:.2}") } else { "–".into() }
}

fn f3(x: f64) -> String {
    if x.is_finite() { format!("{x:.3}") } else { "–".into() }
}

fn opt_hz(r: Option<super::study::Resonance>) -> f64 {
    r.map_or(f64::NAN, |r| r.freq_hz)
}

/// The headline comparison: `(quantity, this reproduction, the paper)` rows.
pub fn headline_rows(
    p_t_hz: f64,
    p_i_hz: f64,
    p_i_reduced_hz: f64,
    order: usize,
    reduced: usize,
) -> Vec<Vec<String>> {
    let (e_pred, e_meas) = EARLIER_MODEL_HZ;
    vec![
        vec!["resonance of P_T (|P_T| peak, Hz)".into(), f1(p_t_hz), fmt_g(PAPER_P_T_HZ)],
        vec![format!("resonance of P_I, order {order} (|P_I| peak, Hz)"), f1(p_i_hz), fmt_g(PAPER_P_I_HZ)],
        vec![format!("resonance of P_I, order {reduced}, continuous (Hz)"), f1(p_i_reduced_hz), "–".into()],
        vec![
            "error 100 (f_T − f_I)/f_I (%)".into(),
            format!("{:+.1}", error_percent(p_t_hz, p_i_hz)),
            format!("{:+.1} (\"approximately 5 %\")", error_percent(PAPER_P_T_HZ, PAPER_P_I_HZ)),
        ],
        vec![
            "earlier model [1]: predicted vs measured (Hz), error (%)".into(),
            "–".into(),
            format!(
                "{} vs {}: {:+.1} (\"roughly 50 %\")",
                fmt_g(e_pred),
                fmt_g(e_meas),
                error_percent(e_pred, e_meas)
            ),
        ],
    ]
}

/// A spread as JSON.
pub fn spread_json(s: &Spread) -> Value {
    json!({
        "n": s.n,
        "mean": finite_or_null(s.mean),
        "std": finite_or_null(s.std),
        "min": finite_or_null(s.min),
        "max": finite_or_null(s.max),
    })
}

/// The seed study's resonances and the errors of `P_T` against each.
pub fn seed_spreads(peaks_hz: &[f64], p_t_hz: f64) -> (Spread, Spread) {
    let errors: Vec<f64> = peaks_hz.iter().map(|&f| error_percent(p_t_hz, f)).collect();
    (Spread::of(peaks_hz), Spread::of(&errors))
}

fn amplitude_json(a: &AmplitudePoint) -> Value {
    match &a.outcome {
        Err(e) => json!({ "amplitude_v_rms": a.amplitude_v, "error": e }),
        Ok(o) => json!({
            "amplitude_v_rms": a.amplitude_v,
            "stroke_pp_deg": finite_or_null(o.stroke_pp_deg),
            "phidot_rms_rad_s": finite_or_null(o.phidot_rms),
            "p_i_peak_hz": o.peak.map(|r| r.freq_hz),
            "p_i_peak_rel_dc_db": o.peak.map(|r| r.rel_dc_db),
            "p_i_natural_frequency_hz": o.pole.map(|p| p.natural_frequency_hz),
            "p_i_damping_ratio": o.pole.map(|p| p.damping_ratio),
            "linearised_peak_hz": o.linearised_peak.map(|r| r.freq_hz),
            "linearised_damping_ratio": o.linearised_pole.map(|p| p.damping_ratio),
        }),
    }
}

/// What one experiment says of P_I's resonance, beside the seed spread.
fn confidence_note(r: &Results) -> String {
    let (h, p_t) = (&r.headline, r.design.p_t_peak.freq_hz);
    let p_i = h.peak.freq_hz;
    let peaks: Vec<f64> = r.seeds.iter().map(|sp| sp.peak_hz).collect();
    let (ps, _) = seed_spreads(&peaks, p_t);
    match h.peak_std_hz {
        Some(sd) => format!(
            "From this one experiment alone, P_I's resonance is {p_i:.2} ± {sd:.2} Hz (one standard deviation; the 95 % interval {:.2} .. {:.2} Hz): the output-error covariance of the order-{} reduction on the record, propagated to its peak (hankel identify stores such a covariance with every model; bode --confidence draws it). The {} seeds spread by {:.2} Hz, {}. P_T's {p_t:.1} Hz lies {} that interval: P_T − P_I = {:+.2} Hz, 95 % interval {:+.2} .. {:+.2} Hz, so the difference is {} the noise of one experiment explains.",
            p_i - 1.96 * sd,
            p_i + 1.96 * sd,
            r.settings.reduced_order,
            ps.n,
            ps.std,
            if ps.std > 1.5 * sd {
                format!(
                    "{:.1} times the one-experiment figure: one record's covariance holds its own residuals, their colour included, but not how the nonlinear plant's best linear approximation moves with a new excitation, which each seed draws; the seed spread is the figure to judge P_T − P_I by",
                    ps.std / sd
                )
            } else if ps.std < sd / 1.5 {
                "less than the one-experiment figure".to_string()
            } else {
                "close to the one-experiment figure".to_string()
            },
            if (p_t - p_i).abs() <= 1.96 * sd { "inside" } else { "outside" },
            p_t - p_i,
            p_t - p_i - 1.96 * sd,
            p_t - p_i + 1.96 * sd,
            if (p_t - p_i).abs() <= 1.96 * sd { "within what" } else { "more than" },
        ),
        None => {
            "P_I's resonance has no standard deviation from this experiment: a perturbed model lost the peak."
                .into()
        }
    }
}

/// `summary.json`.
pub fn summary(r: &Results) -> Value {
    let s = &r.settings;
    let h = &r.headline;
    let d = &r.design;
    let p_t_hz = d.p_t_peak.freq_hz;
    let p_i_hz = h.peak.freq_hz;
    let peaks: Vec<f64> = r.seeds.iter().map(|sp| sp.peak_hz).collect();
    let (peak_spread, error_spread) = seed_spreads(&peaks, p_t_hz);
    json!({
        "format": "hankel-reproduce/1",
        "quick": s.quick,
        "p_t_peak_hz": p_t_hz,
        "p_i_peak_hz": p_i_hz,
        "error_percent": error_percent(p_t_hz, p_i_hz),
        "p_i_peak_hz_std": h.peak_std_hz,
        "p_i_peak_interval_95_hz": h.peak_std_hz.map(|sd| [p_i_hz - 1.96 * sd, p_i_hz + 1.96 * sd]),
        "p_t_inside_p_i_interval_95": h.peak_std_hz.map(|sd| (p_t_hz - p_i_hz).abs() <= 1.96 * sd),
        "p_t_minus_p_i_hz": p_t_hz - p_i_hz,
        "p_t_minus_p_i_interval_95_hz": h.peak_std_hz.map(|sd| [p_t_hz - p_i_hz - 1.96 * sd, p_t_hz - p_i_hz + 1.96 * sd]),
        "p_i_reduced_continuous_peak_hz": h.reduced_continuous_peak.map(|p| p.freq_hz),
        "p_i_reduced_peak_hz": h.reduced_peak.map(|p| p.freq_hz),
        "p_i_reduced_modes": modes_json(&h.reduction.system),
        "p_i_peaks_hz": h.peaks_hz,
        "p_i_reduced_peaks_hz": h.reduced_peaks_hz,
        "p_i_resonance_pole": h.pole.map(|p| json!({
            "natural_frequency_hz": p.natural_frequency_hz, "damping_ratio": p.damping_ratio })),
        "order": h.identified.order,
        "horizon": s.horizon,
        "method": P_I_METHOD.to_string(),
        "p_i_unstable_poles": {
            "count": h.unstable_count,
            "natural_frequencies_hz": h.unstable.iter().map(|p| p.natural_frequency_hz).collect::<Vec<_>>(),
            "damping_ratios": h.unstable.iter().map(|p| p.damping_ratio).collect::<Vec<_>>(),
        },
        "reduced_order": s.reduced_order,
        "paper": {
            "p_t_peak_hz": PAPER_P_T_HZ,
            "p_i_peak_hz": PAPER_P_I_HZ,
            "error_percent": error_percent(PAPER_P_T_HZ, PAPER_P_I_HZ),
            "earlier_model": {
                "predicted_hz": EARLIER_MODEL_HZ.0,
                "measured_hz": EARLIER_MODEL_HZ.1,
                "error_percent": error_percent(EARLIER_MODEL_HZ.0, EARLIER_MODEL_HZ.1),
            },
        },
        "experiment": {
            "preset": h.run.preset,
            "excitation": "noise",
            "amplitude_v_rms": h.run.config.amplitude_v,
            "duration_s": h.run.config.duration_s,
            "fs_hz": h.run.config.fs_hz,
            "seed": h.run.config.seed,
            "substeps": h.run.config.substeps,
            "samples": h.run.log.len(),
            "stroke_pp_deg": finite_or_null(h.stroke_pp_deg),
            "phidot_rms_rad_s": finite_or_null(h.phidot_rms),
        },
        "identification": {
            "method": P_I_METHOD.to_string(),
            "order": h.identified.order,
            "horizon": s.horizon,
            "feedthrough": false,
            "detrend": "mean",
            "r_factor_path": format!("{:?}", h.identified.path),
            "order_reason": h.identified.order_reason,
            "singular_values": h.identified.singular_values,
            "warnings": h.identified.warnings,
            "reduction": {
                "method": "balanced truncation (square root)",
                "order": s.reduced_order,
                "hankel_singular_values": h.reduction.hankel_singular_values,
                "error_bound": finite_or_null(h.reduction.error_bound),
            },
            "conversion": "ZOH d2c",
        },
        "p_t": {
            "m_eq_kg": d.p_t.m_eq,
            "b_eq_n_s_per_m": d.p_t.b_eq,
            "k_eq_n_per_m": d.p_t.k_eq,
            "zeta": d.p_t.zeta,
            "f_n_hz": d.p_t.f_n_hz,
            "f_d_hz": finite_or_null(d.p_t.f_d_hz),
            "f_peak_hz": d.p_t.f_peak_hz,
            "alpha_deg": [30, 45, 60],
            "alpha_peaks_hz": d.damping.iter().map(|(_, m)| m.f_peak_hz).collect::<Vec<_>>(),
            "alpha_zeta": d.damping.iter().map(|(_, m)| m.zeta).collect::<Vec<_>>(),
        },
        "amplitude_study": {
            "order": s.amplitude_order.0,
            "horizon": s.amplitude_order.1,
            "duration_s": s.amplitude_duration_s,
            "seed": s.seed,
            "points": r.amplitudes.iter().map(amplitude_json).collect::<Vec<_>>(),
        },
        "seed_spread": {
            "order": h.identified.order,
            "horizon": s.horizon,
            "duration_s": s.duration_s,
            "seeds": r.seeds.iter().map(|sp| sp.seed).collect::<Vec<_>>(),
            "p_i_peaks_hz": peaks,
            "p_i_peak_hz": spread_json(&peak_spread),
            "error_percent": spread_json(&error_spread),
        },
        "actuator_bench": {
            "order": s.bench_order.0,
            "horizon": s.bench_order.1,
            "duration_s": r.bench.run.config.duration_s,
            "fs_hz": r.bench.run.config.fs_hz,
            "flat_band_max_deviation_db_below_300_hz": r.bench.flat_band_dev_db,
            "phase_at_100_hz_deg": r.bench.phase_100hz_deg,
            "resonance_hz": r.bench.resonance.map(|p| p.freq_hz),
        },
        "frf_identification": frf_summary(r),
        "design": {
            "optimal_l3_um": d.l3_optimum.l3_m * 1e6,
            "optimal_l3_f_d_hz": d.l3_optimum.f_d_hz,
            "optimal_l3_characteristic_velocity_rad_s": d.l3_optimum.characteristic_velocity,
            "unloaded_actuator_resonance_hz": d.actuator_resonance_hz,
            "transmission_optimum_um": d.optimum.as_ref().map(|o| [o.fourbar.l1 * 1e6, o.fourbar.l2 * 1e6, o.fourbar.l3 * 1e6, o.fourbar.l4 * 1e6]),
        },
        "errata": d.errata.iter().map(|e| json!({
            "location": e.location, "printed": e.printed, "recomputed": e.recomputed, "note": e.note,
            "misprint": e.misprint })).collect::<Vec<_>>(),
        "errata_counts": {
            "entries": errata_counts(&d.errata).0,
            "misprints": errata_counts(&d.errata).1,
            "not_misprints": errata_counts(&d.errata).0 - errata_counts(&d.errata).1,
        },
    })
}

/// One FRF study's numbers for `summary.json`.
fn frf_study_json(f: &FrfStudy) -> Value {
    json!({
        "preset": f.settings.preset,
        "excitation": "Schroeder multisine, 1 Hz lines",
        "periods": frf_section::PERIODS,
        "discarded_periods": 1,
        "fs_hz": f.run.config.fs_hz,
        "band_hz": [f.settings.band_hz.0, f.settings.band_hz.1],
        "lines": f.estimate.frf.len(),
        "noise_level_db": f.estimate.noise_level_db.as_ref().and_then(|v| v.first().copied()).map(finite_or_null),
        "order": f.settings.order,
        "subspace_weighted_fit_percent": finite_or_null(f.refined.initial_fit_percent()),
        "refined_weighted_fit_percent": finite_or_null(f.refined.final_fit_percent()),
        "refine_iterations": f.refined.iterations,
        "refined_stable": f.refined.stable,
        "peaks_hz": f.peaks_hz,
    })
}

/// The `frf_identification` key of `summary.json`.
fn frf_summary(r: &Results) -> Value {
    let c = &r.frf_comparison;
    let (truth, subspace, refined) = c.bench_resonance_hz;
    let err = |x: Option<f64>| match (x, truth) {
        (Some(x), Some(t)) => Some(error_percent(x, t)),
        _ => None,
    };
    json!({
        "actuator_bench": frf_study_json(&r.frf_bench),
        "actuator_bench_resonance_hz": {
            "exact_linearisation": truth,
            "subspace": subspace,
            "refined": refined,
            "refined_error_percent": err(refined),
        },
        "p_i": frf_study_json(&r.frf_p_i),
        "p_i_peaks": c.p_i_peaks.iter().map(|(t, f, e)| json!({
            "time_domain_hz": t, "from_frf_hz": f, "error_percent": e })).collect::<Vec<_>>(),
        "p_i_peak_tolerance_percent": frf_section::PEAK_TOLERANCE_PERCENT,
        "p_i_peaks_agree": c.p_i_peaks_agree(),
    })
}

/// The FRF figure: each measured FRF, its noise standard deviation per line, and the model
/// identified from it.
fn frf_figure(r: &Results) -> CliResult<Figure> {
    let mut curves = Vec::new();
    let mut styles = Vec::new();
    for (i, (name, f)) in [("actuator bench", &r.frf_bench), ("hmf-2011", &r.frf_p_i)].into_iter().enumerate()
    {
        let mut measured = crate::commands::frf::frf_curves(&f.estimate.frf, &format!("{name}: FRF"));
        let measured = measured.remove(0);
        let sigma = BodeCurve {
            label: format!("{name}: noise σ per line"),
            freq_hz: measured.freq_hz.clone(),
            mag_db: (0..f.estimate.frf.len())
                .map(|k| 10.0 * f.estimate.frf.variance(k, 0, 0).unwrap_or(f64::NAN).log10())
                .collect(),
            phase_deg: vec![f64::NAN; measured.freq_hz.len()],
            peaks_hz: Vec::new(),
        };
        let grid = lti::freq::log_space(f.settings.band_hz.0, f.settings.band_hz.1, 900);
        let model = bode_curve(
            &format!("{name}: model from the FRF (order {}, refined)", f.settings.order),
            &f.refined.system,
            &grid,
            false,
            f.peaks_hz.clone(),
        )?;
        let color = PALETTE[2 * i];
        styles.push(BodeStyle { line: LineStyle::solid(PALETTE[2 * i + 1], 1), ..BodeStyle::nth(0) });
        styles.push(BodeStyle { line: LineStyle::dashed(PALETTE[2 * i + 1], 1, 3, 3), ..BodeStyle::nth(0) });
        styles.push(BodeStyle { line: LineStyle::solid(color, 2), ..BodeStyle::nth(0) });
        curves.extend([measured, sigma, model]);
    }
    let c = &r.frf_comparison;
    let peaks: Vec<String> = c
        .p_i_peaks
        .iter()
        .map(|(t, f, e)| match (f, e) {
            (Some(f), Some(e)) => format!("{t:.1} Hz by time data, {f:.1} Hz from the FRF ({e:+.2} %)"),
            _ => format!("{t:.1} Hz by time data, none from the FRF"),
        })
        .collect();
    bode_figure_styled(
        "fig_frf_identification.svg",
        "Models from measured FRFs",
        format!(
            "Each preset driven by its Schroeder multisine (1 Hz lines) for {} periods; the FRF by the periodic method (the first period dropped as the transient; the noise standard deviation of each line from the scatter over the other {}), a model identified from it by frequency-domain subspace identification (variance-weighted, D = 0) and refined by Levenberg–Marquardt on the variance-weighted fit. Actuator bench, order {}: weighted fit {:.2} % → {:.2} %, resonance {} Hz (exact linearisation {} Hz). P_I from the FRF, order {}: weighted fit {:.2} % → {:.2} %; peaks {}.",
            frf_section::PERIODS,
            frf_section::PERIODS - 1,
            r.frf_bench.settings.order,
            r.frf_bench.refined.initial_fit_percent(),
            r.frf_bench.refined.final_fit_percent(),
            c.bench_resonance_hz.2.map_or("—".into(), |f| format!("{f:.1}")),
            c.bench_resonance_hz.0.map_or("—".into(), |f| format!("{f:.1}")),
            r.frf_p_i.settings.order,
            r.frf_p_i.refined.initial_fit_percent(),
            r.frf_p_i.refined.final_fit_percent(),
            peaks.join("; ")
        ),
        &curves,
        &styles,
    )
}

fn bode_grid(fs_hz: f64) -> Vec<f64> {
    lti::freq::log_space(10.0, 0.49 * fs_hz, 900)
}

/// Every figure of the report, in reading order.
pub fn figures(r: &Results) -> CliResult<Vec<Figure>> {
    let mut figs = Vec::new();
    figs.extend(experiment_figure(r)?);
    figs.push(fig05_p_i(r)?);
    figs.push(singular_values_figure(r)?);
    figs.push(hankel_singular_values_figure(r)?);
    figs.push(fig09_actuator_bench(r)?);
    figs.push(frf_figure(r)?);
    figs.push(fig11_transmission(r)?);
    figs.push(fig13_drag(r)?);
    figs.push(fig15_p_t_vs_p_i(r)?);
    figs.push(fig16_p_t_alpha(r)?);
    figs.extend(l3_figures(r)?);
    figs.extend(amplitude_figures(r)?);
    figs.push(seed_spread_figure(r)?);
    Ok(figs)
}

/// The first 0.2 s of the Fig. 5 experiment's signals (none when the log is too short).
fn experiment_figure(r: &Results) -> CliResult<Option<Figure>> {
    let s = &r.settings;
    let h = &r.headline;
    let t = h.run.log.column("t").unwrap_or(&[]);
    let show = t.len().min((0.2 * s.fs_hz) as usize).max(2).min(t.len());
    if show < 2 {
        return Ok(None);
    }
    let col = |name: &str, scale: f64| -> Vec<f64> {
        h.run.log.column(name).map(|v| v[..show].iter().map(|x| x * scale).collect()).unwrap_or_default()
    };
    let panels = vec![
        Panel { y_desc: "u at the D/A [V]".into(), curves: vec![("u".into(), col("u", 1.0))] },
        Panel {
            y_desc: "actuator tip [µm]".into(),
            curves: vec![("y (laser)".into(), col("y", 1e6)), ("x (true)".into(), col("x_true", 1e6))],
        },
        Panel {
            y_desc: "wing angle φ [deg]".into(),
            curves: vec![("φ".into(), col("phi_true", 180.0 / std::f64::consts::PI))],
        },
    ];
    Ok(Some(Figure::new(
        "experiment.svg",
        "The Fig. 5 experiment (first 0.2 s)",
        format!(
            "hmf-2011 virtual flapper driven by band-limited noise, {} V RMS at the D/A, {} s at {} Hz, seed {}; the laser reads the actuator tip (noise, 1 µm resolution, 16-bit A/D).",
            h.run.config.amplitude_v, h.run.config.duration_s, h.run.config.fs_hz, h.run.config.seed
        ),
        time_series_svg("The Fig. 5 experiment (first 0.2 s)", &t[..show], &panels, 900),
    )?))
}

/// The top of the excitation's band: above it P_I fits noise, and its phase means nothing.
fn excitation_band_top(r: &Results) -> f64 {
    let fs_hz = r.settings.fs_hz;
    match &r.headline.run.config.excitation {
        flapper::Excitation::Noise { f_max_hz, .. } => f_max_hz.min(0.49 * fs_hz),
        _ => 0.49 * fs_hz,
    }
}

/// Fig. 5: P_I at the full order and its reduction.
fn fig05_p_i(r: &Results) -> CliResult<Figure> {
    let s = &r.settings;
    let h = &r.headline;
    let (n, nr) = (h.identified.order, s.reduced_order);
    let grid = bode_grid(s.fs_hz);
    let band_top = excitation_band_top(r);
    bode_figure_styled(
        "fig05_p_i.svg",
        "Fig. 5: identified model P_I",
        format!(
            "P_I identified by {P_I_METHOD} (horizon {}, order {n}) and the balanced truncation of its stable part to order {nr}, both discrete (dt = {} s), normalised to 0 dB at DC. Peaks marked: order {n} at {} Hz; order {nr} at {} Hz. Modes kept at order {nr}: {}. The paper's P_I has its two prominent peaks near 127 Hz and 750 Hz. The phase is drawn up to {} Hz, the top of the excitation's band: above it the data hold only the laser's noise.",
            s.horizon,
            1.0 / s.fs_hz,
            h.peaks_hz.iter().map(|f| format!("{f:.0}")).collect::<Vec<_>>().join(", "),
            h.reduced_peaks_hz.iter().map(|f| format!("{f:.0}")).collect::<Vec<_>>().join(", "),
            mode_list(&h.reduction.system),
            fmt_g(band_top),
        ),
        &[
            bode_curve(&format!("P_I, order {n}"), &h.identified.system, &grid, true, h.peaks_hz.clone())?,
            bode_curve(
                &format!("P_I, order {nr}"),
                &h.reduction.system,
                &grid,
                true,
                h.reduced_peaks_hz.clone(),
            )?,
        ],
        &[
            BodeStyle {
                line: LineStyle::solid(PALETTE[5], 5),
                phase_up_to_hz: Some(band_top),
                peak_prefix: String::new(),
                peaks_in_legend: false,
            },
            BodeStyle {
                line: LineStyle::dashed(PALETTE[1], 2, 8, 4),
                phase_up_to_hz: Some(band_top),
                peak_prefix: String::new(),
                peaks_in_legend: false,
            },
        ],
    )
}

/// The singular values that chose P_I's order.
fn singular_values_figure(r: &Results) -> CliResult<Figure> {
    let h = &r.headline;
    let n = h.identified.order;
    Figure::new(
        "singular_values.svg",
        "Singular values of the identification",
        format!(
            "Singular values of the weighted projection ({P_I_METHOD}, horizon {}): the first {n} states are kept (the paper's order); {}",
            r.settings.horizon, h.identified.order_reason
        ),
        singular_values_svg(
            &format!("Singular values ({P_I_METHOD})"),
            &h.identified.singular_values,
            Some(n),
            (900, 520),
        ),
    )
}

/// The Hankel singular values behind the reduction.
fn hankel_singular_values_figure(r: &Results) -> CliResult<Figure> {
    let h = &r.headline;
    let (n, nr) = (h.identified.order, r.settings.reduced_order);
    Figure::new(
        "hankel_singular_values.svg",
        "Hankel singular values of P_I",
        format!(
            "Hankel singular values of the order-{n} P_I; balanced truncation keeps {nr}. Glover's bound on the H∞ error: {}.",
            fmt_g(h.reduction.error_bound)
        ),
        singular_values_svg(
            "Hankel singular values of P_I",
            &h.reduction.hankel_singular_values,
            Some(nr),
            (900, 520),
        ),
    )
}

/// Fig. 9: the actuator bench, identified against its exact linear model.
fn fig09_actuator_bench(r: &Results) -> CliResult<Figure> {
    let s = &r.settings;
    let pk = |x: Option<super::study::Resonance>| x.map(|r| vec![r.freq_hz]).unwrap_or_default();
    let bg = bode_grid(r.bench.run.config.fs_hz);
    bode_figure(
        "fig09_actuator_bench.svg",
        "Fig. 9: the actuator bench",
        format!(
            "actuator-bench preset (actuator tip pinned to a force sensor, clamp resonance): identified (MOESP, order {}, horizon {}, {} s at {} Hz) against the preset's exact linear model sampled by ZOH at the same rate, DC-normalised. Flat within {:.2} dB below 300 Hz, phase {:.1}° at 100 Hz.",
            s.bench_order.0,
            s.bench_order.1,
            r.bench.run.config.duration_s,
            r.bench.run.config.fs_hz,
            r.bench.flat_band_dev_db,
            r.bench.phase_100hz_deg
        ),
        &[
            bode_curve("identified", &r.bench.identified.system, &bg, true, pk(r.bench.resonance))?,
            bode_curve("exact linear model (ZOH)", &r.bench.truth, &bg, true, vec![])?,
        ],
    )
}

/// Fig. 11: each geometry's eq. 2, and the nominal lever (the optimised levers differ from it by
/// < 4 %).
fn fig11_transmission(r: &Results) -> CliResult<Figure> {
    let d = &r.design;
    let mut tcurves = Vec::new();
    for (i, (name, fb, pts)) in d.transmission.iter().enumerate() {
        tcurves.push(curve(&format!("{name}: eq. 2"), pts.iter().map(|p| (p.0 * 1e6, p.1.to_degrees()))));
        if i == 0 {
            tcurves.push(curve(
                &format!("{name}: lever x/L3 (L3 = {:.0} µm)", fb.l3 * 1e6),
                pts.iter().map(|p| (p.0 * 1e6, p.2.to_degrees())),
            ));
        }
    }
    xy_figure(
        "fig11_transmission.svg",
        "Fig. 11: fourbar transmission, exact and linear",
        ("actuator displacement x [µm]", "wing angle φ [deg]"),
        format!(
            "φ(x) from eq. 2 (atan2 form) against the lever φ = x/L3 over ±250 µm, for the paper's nominal geometry (300, 500, 300, 630 µm), the paper's optimised one (312, 400, 291, 498 µm){}.",
            d.optimum.as_ref().map_or(String::new(), |o| format!(
                " and this program's Nelder–Mead optimum ({:.0}, {:.0}, {:.0}, {:.0} µm; cost {} against the nominal's {})",
                o.fourbar.l1 * 1e6, o.fourbar.l2 * 1e6, o.fourbar.l3 * 1e6, o.fourbar.l4 * 1e6, fmt_g(o.cost), fmt_g(o.start_cost)))
        ),
        &tcurves,
        None,
        &[],
    )
}

/// Fig. 13: the drag over a period, nonlinear and linearised.
fn fig13_drag(r: &Results) -> CliResult<Figure> {
    let d = &r.design;
    xy_figure(
        "fig13_drag.svg",
        "Fig. 13: nonlinear and linearised drag over a period",
        ("time [ms]", "drag force [µN]"),
        "120° stroke at 100 Hz, α = 45° at mid-stroke and 90° at reversal; eq. 10 (nonlinear) against eq. 11 linearised at the peak velocity and α = 45° (magnitudes, as the paper plots them).".into(),
        &[
            curve("nonlinear (eq. 10)", d.drag.iter().map(|p| (p.t * 1e3, p.nonlinear * 1e6))),
            curve("linearised (eq. 11)", d.drag.iter().map(|p| (p.t * 1e3, p.linearised * 1e6))),
        ],
        None,
        &[],
    )
}

/// Fig. 15: P_T against P_I and its continuous reduction.
fn fig15_p_t_vs_p_i(r: &Results) -> CliResult<Figure> {
    let s = &r.settings;
    let h = &r.headline;
    let d = &r.design;
    let (n, nr) = (h.identified.order, s.reduced_order);
    let grid = bode_grid(s.fs_hz);
    let band_top = excitation_band_top(r);
    let reduced_label = match h.reduced_continuous_peak {
        Some(p) => format!("P_I, order {nr}, continuous (peak {:.1} Hz)", p.freq_hz),
        None => format!("P_I, order {nr}, continuous"),
    };
    bode_figure_styled(
        "fig15_p_t_vs_p_i.svg",
        "Fig. 15: P_T against P_I",
        format!(
            "P_T from Table I (eq. 17, b_eq from eq. 15) against P_I (order {n}, discrete) and its order-{nr} reduction in continuous time, all DC-normalised. Resonances marked: P_T {:.1} Hz, P_I (order {n}, the headline's) {:.1} Hz; the order-{nr} model's peak is in the legend. P_I's phase is drawn up to {} Hz, the top of the excitation's band.",
            d.p_t_peak.freq_hz,
            h.peak.freq_hz,
            fmt_g(band_top)
        ),
        &[
            bode_curve("P_T (theory)", &d.p_t_system, &grid, true, vec![d.p_t_peak.freq_hz])?,
            bode_curve(&format!("P_I, order {n}"), &h.identified.system, &grid, true, vec![h.peak.freq_hz])?,
            bode_curve(&reduced_label, &h.reduced_continuous, &grid, true, vec![])?,
        ],
        &[
            BodeStyle {
                line: LineStyle::solid(PALETTE[6], 2),
                phase_up_to_hz: None,
                peak_prefix: "P_T ".into(),
                peaks_in_legend: false,
            },
            BodeStyle {
                line: LineStyle::solid(PALETTE[5], 5),
                phase_up_to_hz: Some(band_top),
                peak_prefix: "P_I ".into(),
                peaks_in_legend: false,
            },
            BodeStyle {
                line: LineStyle::dashed(PALETTE[1], 2, 8, 4),
                phase_up_to_hz: Some(band_top),
                peak_prefix: String::new(),
                peaks_in_legend: false,
            },
        ],
    )
}

/// Fig. 16: P_T with the drag linearised at three angles of attack.
fn fig16_p_t_alpha(r: &Results) -> CliResult<Figure> {
    let grid = bode_grid(r.settings.fs_hz);
    let mut dcurves = Vec::new();
    for (alpha, m) in &r.design.damping {
        let sys = m.state_space_dc_normalised().map_err(|e| CliError::job(format!("Fig. 16: {e}")))?;
        dcurves.push(bode_curve(
            &format!("α = {alpha:.0}° (ζ = {:.3})", m.zeta),
            &sys,
            &grid,
            false,
            m.f_peak_hz.into_iter().collect(),
        )?);
    }
    bode_figure(
        "fig16_p_t_alpha.svg",
        "Fig. 16: P_T linearised at α = 30°, 45°, 60°",
        "P_T with the drag linearised at φ̇₀ = 392 rad/s and α₀ = 30°, 45°, 60° (β fixed by Table I's b), DC-normalised.".into(),
        &dcurves,
    )
}

/// Figs 17 and 18: the damped resonance and the characteristic wing velocity against L3.
fn l3_figures(r: &Results) -> CliResult<[Figure; 2]> {
    let d = &r.design;
    let s = &r.settings;
    let l3 = |f: fn(&fwmav::design::L3Point) -> f64| d.l3_sweep.iter().map(move |p| (p.l3_m * 1e6, f(p)));
    let opt = d.l3_optimum.l3_m * 1e6;
    let table_l3 = 1e6 / d.params.transmission_ratio;
    let (lo, hi) = (s.l3_range.0 * 1e6, s.l3_range.1 * 1e6);
    let fig17 = xy_figure(
        "fig17_fd_vs_l3.svg",
        "Fig. 17: damped resonance against L3",
        ("L3 [µm] (T = 1/L3)", "frequency [Hz]"),
        format!(
            "Eq. 20 with the square root's ratio the right way up: f_d = ω_d/2π of P_T against L3; the unloaded actuator's {:.0} Hz is the asymptote. Marked: Table I's T (L3 = {:.0} µm) and the velocity-optimal L3.",
            d.actuator_resonance_hz, table_l3
        ),
        &[
            curve("f_d (eq. 19-20)", l3(|p| p.f_d_hz)),
            curve("f_n (eq. 18)", l3(|p| p.f_n_hz)),
            curve("unloaded actuator", [(lo, d.actuator_resonance_hz), (hi, d.actuator_resonance_hz)]),
        ],
        Some(&[LineStyle::nth(0), LineStyle::nth(1), reference_style()]),
        &[(table_l3, "Table I".into()), (opt, format!("optimum {opt:.0} µm"))],
    )?;
    let fig18 = xy_figure(
        "fig18_velocity_vs_l3.svg",
        "Fig. 18: characteristic wing velocity against L3",
        ("L3 [µm] (T = 1/L3)", "φ̇_char = |φ|·ω_d [rad/s]"),
        format!(
            "Eq. 21 with the DC stroke amplitude at the blocked force: maximal at L3 = {opt:.1} µm (φ̇_char = {:.0} rad/s, f_d = {:.1} Hz).",
            d.l3_optimum.characteristic_velocity, d.l3_optimum.f_d_hz
        ),
        &[curve("φ̇_char", l3(|p| p.characteristic_velocity))],
        None,
        &[(table_l3, "Table I".into()), (opt, format!("optimum {opt:.0} µm"))],
    )?;
    Ok([fig17, fig18])
}

/// Beyond the paper: the resonance and its damping against the drive amplitude.
fn amplitude_figures(r: &Results) -> CliResult<[Figure; 2]> {
    let s = &r.settings;
    let d = &r.design;
    let ok: Vec<(f64, &super::AmplitudeOutcome)> =
        r.amplitudes.iter().filter_map(|a| a.outcome.as_ref().ok().map(|o| (a.amplitude_v, o))).collect();
    let (a0, a1) = r.amplitudes.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), a| {
        (lo.min(a.amplitude_v), hi.max(a.amplitude_v))
    });
    let flat = |v: f64| vec![(a0, v), (a1, v)];
    let marker = [(r.headline.run.config.amplitude_v, "Fig. 5 run".to_string())];
    let (ao, ah) = s.amplitude_order;
    let resonance = xy_figure(
        "amplitude_resonance.svg",
        "Resonance against drive amplitude",
        ("noise drive [V RMS at the D/A]", "resonance [Hz]"),
        format!(
            "P_I ({P_I_METHOD}, order {ao}, horizon {ah}: enough to read the first resonance) at each drive level, {} s records, seed {}; beside P_T and the flapper linearised at each run's RMS wing velocity (statistical linearisation of the quadratic drag).",
            s.amplitude_duration_s, s.seed
        ),
        &[
            curve("P_I (identified)", ok.iter().filter_map(|(a, o)| o.peak.map(|p| (*a, p.freq_hz)))),
            curve(
                "flapper linearised at RMS φ̇",
                ok.iter().filter_map(|(a, o)| o.linearised_peak.map(|p| (*a, p.freq_hz))),
            ),
            curve("P_T (Table I)", flat(d.p_t_peak.freq_hz)),
        ],
        Some(&[LineStyle::nth(0), LineStyle::nth(1), reference_style()]),
        &marker,
    )?;
    let damping = xy_figure(
        "amplitude_damping.svg",
        "Damping of the resonance against drive amplitude",
        ("noise drive [V RMS at the D/A]", "damping ratio ζ"),
        "Damping ratio of the pole pair behind the resonance: P_I's, the statistically linearised flapper's, and P_T's ζ (constant: linearised once at α = 45°, φ̇ = 392 rad/s).".into(),
        &[
            curve("P_I (identified)", ok.iter().filter_map(|(a, o)| o.pole.map(|p| (*a, p.damping_ratio)))),
            curve("flapper linearised at RMS φ̇", ok.iter().filter_map(|(a, o)| o.linearised_pole.map(|p| (*a, p.damping_ratio)))),
            curve("P_T (Table I)", flat(d.p_t.zeta)),
        ],
        Some(&[LineStyle::nth(0), LineStyle::nth(1), reference_style()]),
        &marker,
    )?;
    Ok([resonance, damping])
}

/// The seed study overlay: P_T black and dashed, each seed its own colour; the peaks in the
/// legend, since they crowd within a hertz of each other.
fn seed_spread_figure(r: &Results) -> CliResult<Figure> {
    let d = &r.design;
    let band = lti::freq::log_space(40.0, 400.0, 500);
    let mut scurves = vec![bode_curve("P_T", &d.p_t_system, &band, true, vec![d.p_t_peak.freq_hz])?];
    let mut sstyles = vec![BodeStyle {
        line: reference_style(),
        phase_up_to_hz: None,
        peak_prefix: String::new(),
        peaks_in_legend: true,
    }];
    let seed_colours = [
        PALETTE[0],
        PALETTE[1],
        PALETTE[2],
        PALETTE[3],
        PALETTE[4],
        PALETTE[5],
        crate::plot::GREY,
        PALETTE[7],
    ];
    for (k, sp) in r.seeds.iter().enumerate() {
        scurves.push(bode_curve(
            &format!("P_I seed {}", sp.seed),
            &sp.system,
            &band,
            true,
            vec![sp.peak_hz],
        )?);
        let line = match seed_colours.get(k) {
            Some(&c) => LineStyle::solid(c, 2),
            None => LineStyle::nth(k),
        };
        sstyles.push(BodeStyle {
            line,
            phase_up_to_hz: None,
            peak_prefix: String::new(),
            peaks_in_legend: true,
        });
    }
    bode_figure_styled(
        "seed_spread.svg",
        "P_I over repeated experiments",
        format!(
            "P_I (order {}, horizon {}) from {} experiments that differ only in the noise seed (excitation and sensor noise), DC-normalised, 40-400 Hz, with P_T; each peak is marked and its frequency given in the legend.",
            r.headline.identified.order,
            r.settings.horizon,
            r.seeds.len()
        ),
        &scurves,
        &sstyles,
    )
}

fn model_file(system: &StateSpace, label: &str, argv: &[String], what: Value) -> Vec<u8> {
    let mut m = Model::new(system.clone());
    m.inputs = vec!["u".into()];
    m.outputs = vec!["y".into()];
    m.label = Some(label.into());
    m.provenance = provenance(argv, what);
    let mut text = m.to_json_string();
    text.push('\n');
    text.into_bytes()
}

fn settings_table(s: &Settings, r: &Results) -> Table {
    let h = &r.headline;
    let c = &h.run.config;
    let rows = vec![
        vec![
            "experiment".into(),
            format!(
                "hmf-2011 virtual flapper, band-limited noise (0–{} Hz) at {} V RMS (the preset's default), {} s at {} Hz = {} samples, seed {}, {} RK4 steps per sample",
                match &c.excitation {
                    flapper::Excitation::Noise { f_max_hz, .. } => fmt_g(*f_max_hz),
                    _ => "?".into(),
                },
                c.amplitude_v,
                c.duration_s,
                c.fs_hz,
                h.run.log.len(),
                c.seed,
                c.substeps
            ),
        ],
        vec![
            "run".into(),
            format!(
                "stroke {:.0}° peak to peak, RMS wing velocity {:.0} rad/s",
                h.stroke_pp_deg, h.phidot_rms
            ),
        ],
        vec![
            "identification".into(),
            format!(
                "{P_I_METHOD} (past inputs as instruments: the distortion of the quadratic drag and the fourbar is output noise with dynamics, which past outputs would carry into the model), past = future horizon {}, order {} (fixed, as the paper), no feedthrough (the A/D samples y before u acts), means removed; R factor by the {:?} path",
                s.horizon, h.identified.order, h.identified.path
            ),
        ],
        vec![
            "reduction".into(),
            format!(
                "balanced truncation (square root) to order {} of P_I's stable part{}; Glover's bound 2Σ discarded HSV = {}",
                s.reduced_order,
                if h.unstable_count == 0 {
                    String::new()
                } else {
                    let lo = h.unstable.iter().map(|p| p.natural_frequency_hz).fold(f64::INFINITY, f64::min);
                    format!(
                        " (the order-48 fit has {} unstable poles, all at {:.0} Hz or above with |ζ| ≤ {:.3}: noise modes where the 0–2 kHz excitation has little power; they are dropped by a stable/unstable additive decomposition)",
                        h.unstable_count,
                        lo,
                        h.unstable.iter().map(|p| p.damping_ratio.abs()).fold(0.0, f64::max)
                    )
                },
                fmt_g(h.reduction.error_bound)
            ),
        ],
        vec!["conversion".into(), "zero-order-hold d2c (matrix logarithm)".into()],
        vec![
            "resonance".into(),
            "frequency of the largest |G| peak in 40–400 Hz (refined between grid points)".into(),
        ],
        vec![
            "variant".into(),
            if s.quick {
                "--quick: shorter records, lower order, fewer seeds and amplitudes".into()
            } else {
                "full".into()
            },
        ],
    ];
    Table::new("How the headline numbers were made", &["step", "settings"], rows)
}

fn table_i(r: &Results) -> Table {
    let p = &r.design.params;
    let mut rows: Vec<Vec<String>> = vec![
        vec![
            "actuator mass".into(),
            "m_a".into(),
            fmt_g(p.actuator_mass * 1e6),
            "mg".into(),
            "20".into(),
            "–".into(),
        ],
        vec![
            "wing inertia".into(),
            "J_φ".into(),
            fmt_g(p.wing_inertia * 1e12),
            "mg·mm²".into(),
            "45.3".into(),
            "–".into(),
        ],
        vec![
            "transmission ratio".into(),
            "T".into(),
            fmt_g(p.transmission_ratio),
            "rad/m".into(),
            "2,857".into(),
            format!("1/L3 = {:.1}", 1.0 / p.fourbar.l3),
        ],
        vec![
            "radius to centre of pressure".into(),
            "r_cp".into(),
            fmt_g(p.r_cp * 1e3),
            "mm".into(),
            "10.1".into(),
            "–".into(),
        ],
        vec![
            "aerodynamic damping".into(),
            "b".into(),
            fmt_g(p.aerodynamic_damping * 1e6),
            "µN·s/rad".into(),
            "2.91 µN·s/m".into(),
            "unit: see errata".into(),
        ],
        vec![
            "actuator stiffness".into(),
            "k_a".into(),
            fmt_g(p.actuator_stiffness),
            "N/m".into(),
            "300".into(),
            "–".into(),
        ],
        vec![
            "transmission stiffness".into(),
            "k_t".into(),
            fmt_g(p.flexure_stiffness * 1e6),
            "µN·m/rad".into(),
            "5.4872".into(),
            "–".into(),
        ],
    ];
    for d in &r.design.derived {
        let (scale, unit) = match d.symbol.as_str() {
            "m_eq" => (1e6, "mg"),
            _ => (1.0, d.unit.as_str()),
        };
        rows.push(vec![
            d.name.clone(),
            d.symbol.clone(),
            format!("{:.4}", d.recomputed * scale),
            unit.into(),
            fmt_g(d.table_value * scale),
            format!("{:+.2} %", 100.0 * d.relative_difference),
        ]);
    }
    Table::new(
        "Table I (physical parameters) with the equivalent parameters recomputed from eq. 14–16",
        &["parameter", "symbol", "used here", "unit", "printed", "recomputed vs printed"],
        rows,
    )
}

fn pt_table(r: &Results) -> Table {
    let d = &r.design;
    let mut rows = Vec::new();
    for (alpha, m) in &d.damping {
        rows.push(vec![
            if *alpha == 45.0 {
                "45° (Table I; Figs 15, 16)".to_string()
            } else {
                format!("{alpha:.0}° (Fig. 16)")
            },
            format!("{:.4}", m.b_eq),
            f3(m.zeta),
            f1(m.f_n_hz),
            f1(m.f_d_hz),
            m.f_peak_hz.map_or("–".into(), f1),
        ]);
    }
    Table::new(
        "P_T at φ̇₀ = 392 rad/s: natural (eq. 18), damped (eq. 19) and peak frequency ω_n√(1−2ζ²)",
        &["α₀", "b_eq [N·s/m]", "ζ", "f_n [Hz]", "f_d [Hz]", "|P_T| peak [Hz]"],
        rows,
    )
}

fn amplitude_table(r: &Results) -> Table {
    let p_t = r.design.p_t_peak.freq_hz;
    let rows = r
        .amplitudes
        .iter()
        .map(|a| match &a.outcome {
            Err(e) => vec![
                fmt_g(a.amplitude_v),
                format!("not identified: {e}"),
                "".into(),
                "".into(),
                "".into(),
                "".into(),
                "".into(),
                "".into(),
            ],
            Ok(o) => {
                let f = opt_hz(o.peak);
                vec![
                    fmt_g(a.amplitude_v),
                    f1(o.stroke_pp_deg),
                    f1(o.phidot_rms),
                    f1(f),
                    o.pole.map_or("–".into(), |p| f3(p.damping_ratio)),
                    f1(opt_hz(o.linearised_peak)),
                    o.linearised_pole.map_or("–".into(), |p| f3(p.damping_ratio)),
                    format!("{:+.1}", error_percent(p_t, f)),
                ]
            }
        })
        .collect();
    let (o, h) = r.settings.amplitude_order;
    Table::new(
        &format!(
            "P_I against drive amplitude (order {o}, horizon {h}); P_T: {p_t:.1} Hz, ζ = {:.3}",
            r.design.p_t.zeta
        ),
        &[
            "drive [V RMS]",
            "stroke [° p-p]",
            "RMS φ̇ [rad/s]",
            "P_I resonance [Hz]",
            "P_I ζ",
            "linearised flapper [Hz]",
            "linearised ζ",
            "P_T error vs P_I [%]",
        ],
        rows,
    )
}

/// The amplitude study's order against the headline order at the Fig. 5 amplitude.
fn low_order_check(r: &Results) -> String {
    let h = &r.headline;
    let (o, hz) = r.settings.amplitude_order;
    let same = r.amplitudes.iter().find(|a| a.amplitude_v == h.run.config.amplitude_v);
    match same.and_then(|a| a.outcome.as_ref().ok()).and_then(|o| o.peak) {
        Some(p) => {
            let diff = p.freq_hz - h.peak.freq_hz;
            let peaks: Vec<f64> = r.seeds.iter().map(|sp| sp.peak_hz).collect();
            let std = Spread::of(&peaks).std;
            let verdict = if diff.abs() <= 2.0 * std {
                "within twice the seed study's standard deviation, so the low order is enough to read the first resonance"
            } else {
                "more than twice the seed study's standard deviation: read the amplitude trend, not the absolute value"
            };
            format!(
                "At the Fig. 5 amplitude ({} V RMS) the order-{o} model (horizon {hz}, {} s) puts the resonance at {:.2} Hz, the order-{} model (horizon {}, {} s) at {:.2} Hz: a difference of {diff:+.2} Hz, {verdict} (σ = {std:.2} Hz).",
                h.run.config.amplitude_v,
                r.settings.amplitude_duration_s,
                p.freq_hz,
                h.identified.order,
                r.settings.horizon,
                r.settings.duration_s,
                h.peak.freq_hz,
            )
        }
        None => "The amplitude study has no identified point at the Fig. 5 amplitude.".into(),
    }
}

fn seed_table(r: &Results) -> Table {
    let p_t = r.design.p_t_peak.freq_hz;
    let mut rows: Vec<Vec<String>> = r
        .seeds
        .iter()
        .map(|sp| {
            vec![sp.seed.to_string(), f2(sp.peak_hz), format!("{:+.2}", error_percent(p_t, sp.peak_hz))]
        })
        .collect();
    let peaks: Vec<f64> = r.seeds.iter().map(|sp| sp.peak_hz).collect();
    let (ps, es) = seed_spreads(&peaks, p_t);
    for (name, a, b) in [
        ("mean", ps.mean, es.mean),
        ("std (n − 1)", ps.std, es.std),
        ("min", ps.min, es.min),
        ("max", ps.max, es.max),
    ] {
        rows.push(vec![name.into(), f2(a), format!("{b:+.2}")]);
    }
    Table::new(
        &format!(
            "Resonance of P_I (order {}, horizon {}) over {} noise seeds, and P_T's error against each",
            r.headline.identified.order,
            r.settings.horizon,
            r.seeds.len()
        ),
        &["seed", "P_I resonance [Hz]", "error of P_T [%]"],
        rows,
    )
}

/// `(entries, misprints)` of the errata list.
pub fn errata_counts(errata: &[fwmav::theory::Erratum]) -> (usize, usize) {
    (errata.len(), errata.iter().filter(|e| e.misprint).count())
}

/// The sentence that states the errata list's counts (the README says the same).
pub fn errata_sentence(errata: &[fwmav::theory::Erratum]) -> String {
    let (n, m) = errata_counts(errata);
    format!(
        "{n} entries: {m} misprints or inconsistencies of the paper, and {} checks that found the paper right (\"not a misprint\").",
        n - m
    )
}

/// Why the stroke at the Fig. 5 amplitude differs between the headline run and the amplitude
/// study: the peak to peak of a random response grows with the record's length.
fn stroke_note(r: &Results) -> String {
    let h = &r.headline;
    let same = r.amplitudes.iter().find(|a| a.amplitude_v == h.run.config.amplitude_v);
    match same.and_then(|a| a.outcome.as_ref().ok()) {
        Some(o) => format!(
            "The strokes are peak to peak over each record after its first 5 %: at {} V RMS the headline's {} s record reaches {:.1}°, this study's {} s record {:.1}°. Under a random drive the extremes grow with the record's length (a longer record holds rarer peaks), while the RMS wing velocity does not ({:.0} against {:.0} rad/s); the stroke is a property of the record, the RMS velocity of the drive level.",
            h.run.config.amplitude_v,
            r.settings.duration_s,
            h.stroke_pp_deg,
            r.settings.amplitude_duration_s,
            o.stroke_pp_deg,
            h.phidot_rms,
            o.phidot_rms
        ),
        None => String::new(),
    }
}

fn errata_table(r: &Results) -> Table {
    Table::new(
        "Misprints and inconsistencies of the paper (values recomputed from Table I by fwmav::theory::errata_for)",
        &["where", "printed", "recomputed", "note"],
        r.design
            .errata
            .iter()
            .map(|e| vec![e.location.clone(), e.printed.clone(), e.recomputed.clone(), e.note.clone()])
            .collect(),
    )
}

/// The report's blocks.
pub fn blocks(r: &Results) -> Vec<Block> {
    let s = &r.settings;
    let h = &r.headline;
    let d = &r.design;
    let p_t = d.p_t_peak.freq_hz;
    let p_i = h.peak.freq_hz;
    let peaks: Vec<f64> = r.seeds.iter().map(|sp| sp.peak_hz).collect();
    let (ps, es) = seed_spreads(&peaks, p_t);
    let mut b = vec![
        Block::Paragraph(
            "Reproduction of B. M. Finio, N. O. Pérez-Arancibia and R. J. Wood, \"System identification and a linear time-invariant model of an insect-sized flapping-wing micro air vehicle\" (2011), with the virtual flapper in place of the robot. Question: does the linear lumped-parameter model P_T (Table I) predict the resonance of the nonlinear actuator-transmission-wing system as identified from input/output data (P_I)?".into(),
        ),
        Block::Heading("Headline".into()),
        Block::Table(Table::new(
            "Resonance of P_T and of P_I",
            &["quantity", "this reproduction", "paper"],
            headline_rows(p_t, p_i, opt_hz(h.reduced_continuous_peak), h.identified.order, s.reduced_order),
        )),
        Block::Paragraph(format!(
            "P_T's resonance is the frequency of its magnitude peak, ω_n√(1−2ζ²)/2π = {:.1} Hz (ζ = {:.3}; f_n = {:.1} Hz, f_d = {:.1} Hz), which is the paper's 133 Hz. P_I's is {:.1} Hz, so P_T is off by {:+.1} %. Over {} noise seeds P_I's resonance is {:.2} ± {:.2} Hz (min {:.2}, max {:.2}), and P_T's error {:+.2} ± {:.2} %: the error is read against that spread.",
            p_t, d.p_t.zeta, d.p_t.f_n_hz, d.p_t.f_d_hz, p_i, error_percent(p_t, p_i), ps.n, ps.mean, ps.std, ps.min, ps.max, es.mean, es.std
        )),
        Block::Paragraph(confidence_note(r)),
        Block::Table(settings_table(s, r)),
        Block::Heading("How it was made".into()),
        Block::Paragraph(
            "hankel reproduce computes everything in one process (the seed and amplitude experiments on two threads). recipe.sh, written beside this report and shown below, does the same by hand with the hankel commands, every setting given as a flag; run in this folder (sh recipe.sh, with HANKEL=/path/to/hankel if hankel is not on PATH) it writes into by-hand/ the same logs, the same models and the resonances of each (hankel bode --json on the grid searched here).".into(),
        ),
        Block::Commands(super::recipe::lines(r)),
        Block::Heading("The experiment and the identified model P_I".into()),
        Block::Figure("experiment.svg".into()),
        Block::Figure("fig05_p_i.svg".into()),
        Block::Figure("singular_values.svg".into()),
        Block::Figure("hankel_singular_values.svg".into()),
        Block::Heading("The actuator".into()),
        Block::Figure("fig09_actuator_bench.svg".into()),
        Block::Heading("Models from measured frequency responses".into()),
        Block::Paragraph(
            "A lab measures hardware like the actuator bench with a multisine and an analyser's FRF. Here the same is done on the virtual flapper: the FRF from a periodic multisine, with the noise variance of each line, and a state-space model identified from the FRF alone (hankel frf --method periodic, then hankel identify --frf --refine). For hmf-2011 this gives P_I a second way, from the frequency domain; its peaks are compared with those of the time-domain P_I above.".into(),
        ),
        Block::Figure("fig_frf_identification.svg".into()),
        Block::Heading("The theoretical model P_T".into()),
        Block::Table(table_i(r)),
        Block::Table(pt_table(r)),
        Block::Figure("fig11_transmission.svg".into()),
        Block::Figure("fig13_drag.svg".into()),
        Block::Heading("Comparison".into()),
        Block::Figure("fig15_p_t_vs_p_i.svg".into()),
        Block::Figure("fig16_p_t_alpha.svg".into()),
        Block::Heading("Implications for design".into()),
        Block::Figure("fig17_fd_vs_l3.svg".into()),
        Block::Figure("fig18_velocity_vs_l3.svg".into()),
        Block::Heading("Beyond the paper: drive amplitude".into()),
        Block::Paragraph(
            "The drag is quadratic in the wing velocity, so the damping that a linear model sees grows with the stroke. P_I is identified at each drive level (up to about the 120° stroke of the paper's typical kinematics; a higher level drives the fourbar out of its range) and compared with P_T, which is linearised once, and with the flapper linearised at each run's RMS wing velocity.".into(),
        ),
        Block::Table(amplitude_table(r)),
        Block::Paragraph(low_order_check(r)),
        Block::Paragraph(stroke_note(r)),
        Block::Figure("amplitude_resonance.svg".into()),
        Block::Figure("amplitude_damping.svg".into()),
        Block::Heading("Beyond the paper: repeated experiments".into()),
        Block::Table(seed_table(r)),
        Block::Figure("seed_spread.svg".into()),
        Block::Heading("Misprints found".into()),
        Block::Paragraph(format!("The list has {}", errata_sentence(&d.errata))),
        Block::Table(errata_table(r)),
        Block::Heading("Files".into()),
        Block::Paragraph(format!(
            "Models (hankel-model/1): {}. Simulated logs: {} and {} with their .json sidecars. Every figure is also a separate .svg; summary.json holds the key numbers.",
            MODEL_FILES.join(", "),
            log_file("hmf-2011"),
            log_file("actuator-bench")
        )),
    ];
    if !h.identified.warnings.is_empty() {
        b.push(Block::Paragraph(format!(
            "Identification warnings: {}",
            h.identified.warnings.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
        )));
    }
    b
}

/// Every in-memory file of the output folder (`name`, bytes) and the summary.
pub fn build(r: &Results, argv: &[String]) -> CliResult<(Vec<OutputFile>, Value)> {
    let s = &r.settings;
    let h = &r.headline;
    let figs = figures(r)?;
    let summary = summary(r);
    let html =
        render("hankel reproduce: a linear model of an insect-sized flapping-wing robot", &blocks(r), &figs)
            .map_err(CliError::job)?;
    let mut files: Vec<OutputFile> = Vec::new();
    for f in &figs {
        let mut svg = super::report::inline_svg(&f.svg).to_string();
        svg.push('\n');
        files.push((f.file.clone(), svg.into_bytes()));
    }
    let data = json!([{ "file": log_file("hmf-2011") }]);
    files.push((
        MODEL_FILES[0].into(),
        model_file(
            &h.identified.system,
            &format!("P_I (order {})", h.identified.order),
            argv,
            json!({
            "method": super::recipe::method_flag(P_I_METHOD), "order": h.identified.order, "horizon": s.horizon, "detrend": "mean",
            "feedthrough": false, "data": data, "singular_values": h.identified.singular_values }),
        ),
    ));
    files.push((
        MODEL_FILES[1].into(),
        model_file(
            &h.reduction.system,
            &format!("P_I (order {})", s.reduced_order),
            argv,
            json!({
            "reduced_from": MODEL_FILES[0], "method": "balanced truncation (square root)",
            "hankel_singular_values": h.reduction.hankel_singular_values,
            "error_bound": finite_or_null(h.reduction.error_bound) }),
        ),
    ));
    files.push((
        MODEL_FILES[2].into(),
        model_file(
            &h.reduced_continuous,
            &format!("P_I (order {}, continuous)", s.reduced_order),
            argv,
            json!({
            "converted_from": MODEL_FILES[1], "method": "zoh" }),
        ),
    ));
    files.push((
        MODEL_FILES[3].into(),
        model_file(
            &r.design.p_t_system,
            "P_T",
            argv,
            json!({
            "model": "P_T = (F_b/V_max)/(m_eq s^2 + b_eq s + k_eq), m/V", "params": "hmf-2011 (Table I)",
            "alpha_deg": 45, "phidot_rad_s": 392 }),
        ),
    ));
    let mut text =
        serde_json::to_string_pretty(&summary).map_err(|e| CliError::job(format!("summary.json: {e}")))?;
    text.push('\n');
    files.push(("summary.json".into(), text.into_bytes()));
    files.push(("recipe.sh".into(), super::recipe::text(r).into_bytes()));
    files.push(("report.html".into(), html.into_bytes()));
    Ok((files, summary))
}

/// The oscillatory modes of a model (upper-half-plane poles): natural frequency and damping.
fn modes(sys: &StateSpace) -> Vec<(f64, f64)> {
    sys.poles()
        .map(|poles| {
            poles
                .into_iter()
                .filter(|p| p.value.im > 0.0)
                .filter_map(|p| Some((p.natural_frequency_hz?, p.damping_ratio?)))
                .collect()
        })
        .unwrap_or_default()
}

/// "132 Hz (ζ 0.160), 467 Hz (ζ 0.000)" for a caption.
fn mode_list(sys: &StateSpace) -> String {
    let list: Vec<String> = modes(sys).iter().map(|(f, z)| format!("{f:.0} Hz (ζ {z:.4})")).collect();
    if list.is_empty() { "none oscillatory".into() } else { list.join(", ") }
}

fn modes_json(sys: &StateSpace) -> serde_json::Value {
    serde_json::Value::Array(
        modes(sys)
            .into_iter()
            .map(|(f, z)| serde_json::json!({"natural_frequency_hz": f, "damping_ratio": z}))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_headline_table_states_both_errors() {
        let rows = headline_rows(132.7, 128.0, 130.0, 48, 4);
        assert_eq!(rows.len(), 5);
        assert_eq!(rows[0][1], "132.7");
        assert_eq!(rows[1][2], "127");
        // (132.7 − 128)/128 = +3.7 %; the paper's (133 − 127)/127 = +4.7 %; [1]'s (170 − 110)/110 = +54.5 %.
        assert_eq!(rows[3][1], "+3.7");
        assert!(rows[3][2].starts_with("+4.7"), "{}", rows[3][2]);
        assert!(rows[4][2].contains("+54.5"), "{}", rows[4][2]);
        assert_eq!(headline_rows(f64::NAN, 1.0, f64::NAN, 48, 4)[0][1], "–");
    }

    #[test]
    fn seed_spreads_are_of_the_peaks_and_of_the_errors() {
        let (p, e) = seed_spreads(&[125.0, 130.0, 135.0], 132.0);
        assert!((p.mean - 130.0).abs() < 1e-12 && (p.std - 5.0).abs() < 1e-12);
        assert_eq!((p.min, p.max), (125.0, 135.0));
        // Errors 100(132 − f)/f: +5.6 %, +1.54 %, −2.22 %.
        assert!((e.max - 100.0 * 7.0 / 125.0).abs() < 1e-12);
        assert!((e.min - 100.0 * -3.0 / 135.0).abs() < 1e-12);
        let j = spread_json(&Spread::of(&[]));
        assert!(j["mean"].is_null() && j["n"] == 0);
    }

    #[test]
    fn a_short_run_builds_every_file_and_a_consistent_summary() {
        let settings = Settings {
            duration_s: 1.0,
            order: 12,
            horizon: 20,
            seeds: 2,
            amplitudes_v: vec![0.5, 1.0],
            amplitude_duration_s: 1.0,
            amplitude_order: (8, 20),
            bench_duration_s: 0.5,
            bench_order: (6, 15),
            l3_points: 41,
            ..Settings::quick()
        };
        let r = super::super::compute(&settings).unwrap();
        let argv: Vec<String> = ["hankel", "reproduce", "--quick"].map(String::from).into();
        let (files, summary) = build(&r, &argv).unwrap();
        let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
        for want in MODEL_FILES
            .iter()
            .chain(["summary.json", "report.html", "fig05_p_i.svg", "fig15_p_t_vs_p_i.svg"].iter())
        {
            assert!(names.contains(want), "{want} missing from {names:?}");
        }
        // summary.json is the printed summary, and its numbers hang together.
        let (_, text) = files.iter().find(|(n, _)| n == "summary.json").unwrap();
        assert_eq!(
            std::str::from_utf8(text).unwrap(),
            format!("{}\n", serde_json::to_string_pretty(&summary).unwrap())
        );
        let (p_t, p_i) = (summary["p_t_peak_hz"].as_f64().unwrap(), summary["p_i_peak_hz"].as_f64().unwrap());
        assert!((p_t - 132.70).abs() < 0.01, "{p_t}");
        assert_eq!(summary["error_percent"].as_f64().unwrap(), error_percent(p_t, p_i));
        assert_eq!(summary["order"], 12);
        assert_eq!(summary["seed_spread"]["seeds"], json!([1, 2]));
        assert_eq!(summary["seed_spread"]["p_i_peaks_hz"][0].as_f64(), Some(p_i));
        // The two levels and the Fig. 5 amplitude (the preset's default).
        let want = 2 + usize::from(![0.5, 1.0].contains(&r.headline.run.config.amplitude_v));
        assert_eq!(summary["amplitude_study"]["points"].as_array().unwrap().len(), want);
        assert_eq!(summary["errata"].as_array().unwrap().len(), r.design.errata.len());
        // The report shows every figure that was drawn, and each model file loads.
        let (_, html) = files.iter().find(|(n, _)| n == "report.html").unwrap();
        let html = std::str::from_utf8(html).unwrap();
        for (name, bytes) in &files {
            if name.ends_with(".svg") {
                assert!(html.contains(std::str::from_utf8(bytes).unwrap().trim()), "{name} not inlined");
            }
            if MODEL_FILES.contains(&name.as_str()) {
                let m = Model::from_json_str(std::str::from_utf8(bytes).unwrap()).unwrap();
                assert_eq!(m.provenance["command"], "hankel reproduce --quick");
            }
        }
    }
}
