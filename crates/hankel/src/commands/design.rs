//! `hankel design ...`: the design studies of `fwmav::design` with the linear model `P_T`.
//!
//! - `l3-sweep` (Figs 17, 18): damped resonance and characteristic wing velocity against the
//!   transmission length `L3` (`T = 1/L3`), and the velocity-optimal `L3` (Brent);
//! - `transmission` (Fig. 11): the fourbar's `φ(x)` against the lever `x/L3`, its linearity cost,
//!   optionally the Nelder–Mead optimised geometry;
//! - `drag` (Fig. 13): nonlinear against linearised drag over one flapping period;
//! - `damping` (Fig. 16): `P_T` linearised at α = 30°, 45°, 60°, DC-normalised Bode plots;
//! - `sensitivity`: the resonance's change for ±10 % in each parameter.

use super::bode::csv_header;
use super::{check_physical_flag, fmt_e, fmt_g, fwmav_err, load_params, lti_err};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_paths, finite_or_null, print_json, write_atomic, write_csv};
use crate::plot::bode::{BodeCurve, bode_svg};
use crate::plot::xy::{Axes, Curve, xy_svg};
use clap::{Args as ClapArgs, Subcommand};
use fwmav::Fourbar;
use fwmav::design::{
    StrokeKinematics, TransmissionProblem, damping_study, drag_over_period, l3_sweep, linearity_cost,
    optimal_l3, optimize_transmission, sensitivity, transmission_curve, unloaded_actuator_resonance_hz,
};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Arguments of `hankel design`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The study.
    #[command(subcommand)]
    pub study: Study,
}

/// The design studies.
#[derive(Debug, Subcommand)]
pub enum Study {
    /// Resonance and characteristic wing velocity against L3 (Figs 17, 18); the optimal L3.
    #[command(name = "l3-sweep")]
    L3Sweep(L3SweepArgs),
    /// Fourbar transmission against the linear lever (Fig. 11); optional linearity optimisation.
    Transmission(TransmissionArgs),
    /// Nonlinear against linearised drag over one period (Fig. 13).
    Drag(DragArgs),
    /// P_T linearised at alpha = 30, 45, 60 degrees (Fig. 16).
    Damping(DampingArgs),
    /// Sensitivity of the resonance to +-10 % in each parameter.
    Sensitivity(SensitivityArgs),
}

/// Arguments of `hankel design l3-sweep`.
#[derive(Debug, ClapArgs)]
pub struct L3SweepArgs {
    /// Physical parameter file; default: Table I (hmf-2011).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Range of L3 in micrometres, 0 < FROM < TO, both in L3's physical range 1 to 1e6 µm.
    #[arg(long, value_name = "FROM:TO", default_value = "100:1500", allow_hyphen_values = true)]
    pub l3_um: String,
    /// Number of points of the sweep, 2 to 1000000.
    #[arg(long, value_name = "N", default_value_t = 281)]
    pub points: usize,
    /// Write the sweep as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Write fig17_l3_resonance.svg and fig18_l3_velocity.svg into this folder.
    #[arg(long, value_name = "DIR")]
    pub svg_dir: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `hankel design transmission`.
#[derive(Debug, ClapArgs)]
pub struct TransmissionArgs {
    /// Fourbar link lengths L1,L2,L3,L4 in micrometres, each 1 to 1e6 (default: the paper's
    /// 300,500,300,630).
    #[arg(long, value_name = "L1,L2,L3,L4")]
    pub geometry_um: Option<String>,
    /// Actuator positions in micrometres, FROM <= TO, STEP > 0, at most 1000000 points.
    #[arg(long, value_name = "FROM:TO:STEP", default_value = "-250:250:5", allow_hyphen_values = true)]
    pub x_um: String,
    /// Also optimise the geometry for linearity (Nelder–Mead, target ratio 1/(300 µm)).
    #[arg(long)]
    pub optimize: bool,
    /// Write the curve as CSV (x_um, phi_deg, phi_linear_deg[, phi_optimized_deg, phi_optimized_linear_deg]).
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Write the curves as SVG.
    #[arg(long, value_name = "OUT.svg")]
    pub svg: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `hankel design drag`.
#[derive(Debug, ClapArgs)]
pub struct DragArgs {
    /// Physical parameter file; default: Table I (hmf-2011).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Linearisation velocity in rad/s, 0.01 to 1e6 (default: the stroke's peak velocity).
    #[arg(long, value_name = "RAD_PER_S")]
    pub phidot: Option<f64>,
    /// Samples over the period, 2 to 1000000.
    #[arg(long, value_name = "N", default_value_t = 400)]
    pub points: usize,
    /// Write the samples as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Write the drag curves as SVG.
    #[arg(long, value_name = "OUT.svg")]
    pub svg: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `hankel design damping`.
#[derive(Debug, ClapArgs)]
pub struct DampingArgs {
    /// Physical parameter file; default: Table I (hmf-2011).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Write the normalised responses as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Write the Bode plot as SVG.
    #[arg(long, value_name = "OUT.svg")]
    pub svg: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `hankel design sensitivity`.
#[derive(Debug, ClapArgs)]
pub struct SensitivityArgs {
    /// Physical parameter file; default: Table I (hmf-2011).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Write the table as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `hankel design`.
pub fn run(args: &Args) -> CliResult<()> {
    match &args.study {
        Study::L3Sweep(a) => run_l3_sweep(a),
        Study::Transmission(a) => run_transmission(a),
        Study::Drag(a) => run_drag(a),
        Study::Damping(a) => run_damping(a),
        Study::Sensitivity(a) => run_sensitivity(a),
    }
}

/// Parses `A:B` or `A:B:C` of finite numbers for the flag `flag`.
fn parse_numbers(text: &str, sep: char, count: usize, flag: &str, form: &str) -> CliResult<Vec<f64>> {
    let parts: Vec<&str> = text.split(sep).collect();
    if parts.len() != count {
        return Err(CliError::input(format!("{flag}: expected {form}, got `{text}`")));
    }
    parts
        .iter()
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| CliError::input(format!("{flag}: `{p}` is not a number (expected {form})")))
        })
        .collect()
}

fn print_report(json_mode: bool, text: &str, summary: serde_json::Value) {
    if json_mode {
        eprint!("{text}");
        print_json(&summary);
    } else {
        crate::output::print_text(text);
    }
}

/// The most points one study evaluates (each point holds a few numbers; this bounds memory).
const MAX_POINTS: usize = 1_000_000;

fn check_points(n: usize) -> CliResult<()> {
    if n > MAX_POINTS {
        return Err(CliError::input(format!("--points: expected at most {MAX_POINTS}, got {n}")));
    }
    Ok(())
}

fn params_source(p: &Option<PathBuf>) -> String {
    p.as_ref().map_or("hmf-2011 (Table I)".to_string(), |p| p.display().to_string())
}

fn run_l3_sweep(args: &L3SweepArgs) -> CliResult<()> {
    let inputs: Vec<&Path> = args.params.iter().map(PathBuf::as_path).collect();
    let (fig17, fig18) = match &args.svg_dir {
        Some(dir) => {
            if !dir.is_dir() {
                let why = if dir.exists() { "is not a folder" } else { "does not exist" };
                return Err(CliError::input(format!("--svg-dir: {} {why}", dir.display())));
            }
            (Some(dir.join("fig17_l3_resonance.svg")), Some(dir.join("fig18_l3_velocity.svg")))
        }
        None => (None, None),
    };
    let outs: Vec<&Path> = [&args.csv, &fig17, &fig18].into_iter().flatten().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &inputs)?;
    let range = parse_numbers(&args.l3_um, ':', 2, "--l3-um", "FROM:TO in micrometres")?;
    if !(range[0] > 0.0 && range[1] > range[0]) {
        return Err(CliError::input(format!("--l3-um: expected 0 < FROM < TO, got {}", args.l3_um)));
    }
    for v in &range {
        check_physical_flag("--l3-um", "length", "fourbar_l3", *v, "µm", 1e6)?;
    }
    let params = load_params(args.params.as_deref())?;
    let source = params_source(&args.params);
    let l3_range = (range[0] * 1e-6, range[1] * 1e-6);
    check_points(args.points)?;
    let sweep = l3_sweep(&params, l3_range, args.points).map_err(|e| fwmav_err("--l3-um/--points", e))?;
    let best = optimal_l3(&params, l3_range).map_err(|e| fwmav_err(&source, e))?;
    let unloaded = unloaded_actuator_resonance_hz(&params);
    let table_l3 = 1.0 / params.transmission_ratio;
    let stated_l3 = params.fourbar.l3;

    if let Some(p) = &args.csv {
        let rows: Vec<Vec<f64>> = sweep
            .iter()
            .map(|q| {
                vec![
                    q.l3_m * 1e6,
                    q.t_rad_per_m,
                    q.f_n_hz,
                    q.f_d_hz,
                    q.zeta,
                    q.dc_stroke_rad,
                    q.characteristic_velocity,
                ]
            })
            .collect();
        write_csv(
            p,
            &[
                "l3_um",
                "t_rad_per_m",
                "f_n_hz",
                "f_d_hz",
                "zeta",
                "dc_stroke_rad",
                "characteristic_velocity_rad_per_s",
            ],
            &rows,
        )?;
    }
    let x: Vec<f64> = sweep.iter().map(|q| q.l3_m * 1e6).collect();
    let markers = vec![
        (table_l3 * 1e6, format!("Table I T: {:.0} µm", table_l3 * 1e6)),
        (stated_l3 * 1e6, format!("stated L3: {:.0} µm", stated_l3 * 1e6)),
    ];
    if let Some(p) = &fig17 {
        let curves = [
            Curve {
                label: "damped natural frequency f_d".into(),
                x: x.clone(),
                y: sweep.iter().map(|q| q.f_d_hz).collect(),
            },
            Curve {
                label: "natural frequency f_n".into(),
                x: x.clone(),
                y: sweep.iter().map(|q| q.f_n_hz).collect(),
            },
            Curve {
                label: "unloaded actuator √(k_a/m_a)/2π".into(),
                x: x.clone(),
                y: vec![unloaded; x.len()],
            },
        ];
        let axes = Axes {
            title: "Fig. 17: resonance against L3 (T = 1/L3)",
            x_desc: "L3 [µm]",
            y_desc: "frequency [Hz]",
        };
        write_atomic(p, xy_svg(&axes, &curves, &markers, (900, 600)).map_err(CliError::job)?.as_bytes())?;
    }
    if let Some(p) = &fig18 {
        let curves = [Curve {
            label: "characteristic velocity |φ| ω_d".into(),
            x: x.clone(),
            y: sweep.iter().map(|q| q.characteristic_velocity).collect(),
        }];
        let mut m = markers.clone();
        m.push((best.l3_m * 1e6, format!("optimum {:.0} µm", best.l3_m * 1e6)));
        let axes = Axes {
            title: "Fig. 18: characteristic wing velocity against L3",
            x_desc: "L3 [µm]",
            y_desc: "velocity [rad/s]",
        };
        write_atomic(p, xy_svg(&axes, &curves, &m, (900, 600)).map_err(CliError::job)?.as_bytes())?;
    }

    let mut text = format!(
        "L3 sweep from {} to {} µm ({} points), parameters {source}\n",
        fmt_g(range[0]),
        fmt_g(range[1]),
        sweep.len()
    );
    text.push_str(&format!(
        "  optimal L3 = {:.1} µm (T = {} rad/m): f_d = {} Hz, zeta = {:.3}, DC stroke {:.3} rad, velocity {} rad/s\n",
        best.l3_m * 1e6,
        fmt_g(best.t_rad_per_m),
        fmt_g(best.f_d_hz),
        best.zeta,
        best.dc_stroke_rad,
        fmt_g(best.characteristic_velocity)
    ));
    text.push_str(&format!(
        "  as L3 → ∞ the resonance tends to the unloaded actuator's {} Hz\n",
        fmt_g(unloaded)
    ));
    text.push_str(&format!(
        "  Table I's T = {} rad/m is L3 = {:.0} µm; the stated fourbar has L3 = {:.0} µm\n",
        fmt_g(params.transmission_ratio),
        table_l3 * 1e6,
        stated_l3 * 1e6
    ));
    let svgs: Vec<String> =
        [&fig17, &fig18].iter().filter_map(|p| p.as_ref().map(|p| p.display().to_string())).collect();
    let summary = json!({
        "parameters": source,
        "optimal_l3_m": best.l3_m,
        "optimal": {
            "l3_m": best.l3_m, "t_rad_per_m": best.t_rad_per_m, "f_d_hz": finite_or_null(best.f_d_hz),
            "f_n_hz": best.f_n_hz, "zeta": best.zeta, "dc_stroke_rad": best.dc_stroke_rad,
            "characteristic_velocity_rad_per_s": finite_or_null(best.characteristic_velocity),
        },
        "unloaded_actuator_resonance_hz": unloaded,
        "table_i_l3_m": table_l3,
        "stated_l3_m": stated_l3,
        "points": sweep.len(),
        "csv": args.csv.as_ref().map(|p| p.display().to_string()),
        "svg": svgs,
    });
    print_report(args.json, &text, summary);
    Ok(())
}

fn run_transmission(args: &TransmissionArgs) -> CliResult<()> {
    let outs: Vec<&Path> = [&args.csv, &args.svg].into_iter().flatten().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &[])?;
    let fourbar = match &args.geometry_um {
        None => Fourbar::nominal(),
        Some(g) => {
            let l = parse_numbers(g, ',', 4, "--geometry-um", "L1,L2,L3,L4 in micrometres")?;
            for (v, key) in l.iter().zip(["fourbar_l1", "fourbar_l2", "fourbar_l3", "fourbar_l4"]) {
                check_physical_flag("--geometry-um", "length", key, *v, "µm", 1e6)?;
            }
            Fourbar::new(l[0] * 1e-6, l[1] * 1e-6, l[2] * 1e-6, l[3] * 1e-6)
                .map_err(|e| fwmav_err("--geometry-um", e))?
        }
    };
    let xr = parse_numbers(&args.x_um, ':', 3, "--x-um", "FROM:TO:STEP in micrometres")?;
    if !(xr[1] >= xr[0] && xr[2] > 0.0) {
        return Err(CliError::input(format!("--x-um: expected FROM <= TO and STEP > 0, got {}", args.x_um)));
    }
    let points = (xr[1] - xr[0]) / xr[2] + 1.0;
    if points > MAX_POINTS as f64 {
        return Err(CliError::input(format!(
            "--x-um: {} gives {} points, expected at most {MAX_POINTS}; use a larger STEP",
            args.x_um,
            fmt_g(points.floor())
        )));
    }
    let curve = transmission_curve(&fourbar, xr[0] * 1e-6, xr[1] * 1e-6, xr[2] * 1e-6)
        .map_err(|e| fwmav_err("--x-um", e))?;
    let problem = TransmissionProblem::default();
    let cost = linearity_cost(&fourbar, problem.half_stroke, problem.target_ratio, problem.intervals);
    let optimum = if args.optimize {
        Some(optimize_transmission(&fourbar, problem).map_err(|e| fwmav_err("--optimize", e))?)
    } else {
        None
    };
    let opt_curve = match &optimum {
        Some(o) => Some(
            transmission_curve(&o.fourbar, xr[0] * 1e-6, xr[1] * 1e-6, xr[2] * 1e-6)
                .map_err(|e| fwmav_err("the optimised fourbar", e))?,
        ),
        None => None,
    };
    let um = |v: f64| v * 1e6;
    if let Some(p) = &args.csv {
        let mut header = vec!["x_um", "phi_deg", "phi_linear_deg"];
        if opt_curve.is_some() {
            header.extend(["phi_optimized_deg", "phi_optimized_linear_deg"]);
        }
        let rows: Vec<Vec<f64>> = curve
            .iter()
            .enumerate()
            .map(|(i, (x, phi, lin))| {
                let mut r = vec![um(*x), phi.to_degrees(), lin.to_degrees()];
                if let Some(oc) = &opt_curve {
                    r.push(oc[i].1.to_degrees());
                    r.push(oc[i].2.to_degrees());
                }
                r
            })
            .collect();
        write_csv(p, &header, &rows)?;
    }
    if let Some(p) = &args.svg {
        let x: Vec<f64> = curve.iter().map(|c| um(c.0)).collect();
        let mut curves = vec![
            Curve {
                label: "fourbar φ(x), eq. 2".into(),
                x: x.clone(),
                y: curve.iter().map(|c| c.1.to_degrees()).collect(),
            },
            Curve {
                label: "lever x/L3".into(),
                x: x.clone(),
                y: curve.iter().map(|c| c.2.to_degrees()).collect(),
            },
        ];
        if let Some(oc) = &opt_curve {
            curves.push(Curve {
                label: "optimised fourbar".into(),
                x: x.clone(),
                y: oc.iter().map(|c| c.1.to_degrees()).collect(),
            });
            curves.push(Curve {
                label: "optimised lever".into(),
                x,
                y: oc.iter().map(|c| c.2.to_degrees()).collect(),
            });
        }
        let axes = Axes {
            title: "Fig. 11: fourbar transmission against the linear lever",
            x_desc: "actuator tip x [µm]",
            y_desc: "wing angle φ [deg]",
        };
        write_atomic(p, xy_svg(&axes, &curves, &[], (900, 600)).map_err(CliError::job)?.as_bytes())?;
    }

    let (first, last) = (curve[0], curve[curve.len() - 1]);
    let geometry = |f: &Fourbar| vec![um(f.l1), um(f.l2), um(f.l3), um(f.l4)];
    let mut text = format!(
        "fourbar L1,L2,L3,L4 = {:.1}, {:.1}, {:.1}, {:.1} µm; lever ratio 1/L3 = {} rad/m\n",
        um(fourbar.l1),
        um(fourbar.l2),
        um(fourbar.l3),
        um(fourbar.l4),
        fmt_g(fourbar.linear_ratio())
    );
    text.push_str(&format!(
        "  φ({} µm) = {:.2}° (lever {:.2}°), φ({} µm) = {:.2}° (lever {:.2}°)\n",
        fmt_g(um(first.0)),
        first.1.to_degrees(),
        first.2.to_degrees(),
        fmt_g(um(last.0)),
        last.1.to_degrees(),
        last.2.to_degrees()
    ));
    let target = problem.target_ratio;
    let rms = |c: f64| fwmav::design::transmission::rms_relative_slope_error(c, problem.half_stroke, target);
    match cost {
        Some(c) => text.push_str(&format!(
            "  linearity cost ∫(dφ/dx − T*)² dx over ±{} µm with T* = {} rad/m: {} rad²/m (RMS slope error {:.2} %)\n",
            fmt_g(um(problem.half_stroke)),
            fmt_g(target),
            fmt_g(c),
            100.0 * rms(c)
        )),
        None => text.push_str("  the fourbar does not assemble over the whole ±250 µm stroke\n"),
    }
    if let Some(o) = &optimum {
        text.push_str(&format!(
            "  optimised: L1,L2,L3,L4 = {:.1}, {:.1}, {:.1}, {:.1} µm (L2 − L4 = {:.1} µm), cost {} rad²/m from {} in {} iterations, RMS slope error {:.2} %\n",
            um(o.fourbar.l1),
            um(o.fourbar.l2),
            um(o.fourbar.l3),
            um(o.fourbar.l4),
            um(o.fourbar.l2 - o.fourbar.l4),
            fmt_g(o.cost),
            fmt_g(o.start_cost),
            o.iterations,
            100.0 * o.rms_relative_slope_error
        ));
        if let Some(pc) = o.paper_optimum_cost {
            text.push_str(&format!(
                "  the paper's optimum (312, 400, 291, 498 µm) costs {} rad²/m under the same target\n",
                fmt_g(pc)
            ));
        }
    }
    let summary = json!({
        "geometry_um": geometry(&fourbar),
        "linear_ratio_rad_per_m": fourbar.linear_ratio(),
        "target_ratio_rad_per_m": target,
        "linearity_cost_rad2_per_m": cost,
        "rms_relative_slope_error": cost.map(rms),
        "points": curve.len(),
        "optimized": optimum.as_ref().map(|o| json!({
            "geometry_um": geometry(&o.fourbar),
            "cost_rad2_per_m": o.cost,
            "start_cost_rad2_per_m": o.start_cost,
            "paper_optimum_cost_rad2_per_m": o.paper_optimum_cost,
            "rms_relative_slope_error": o.rms_relative_slope_error,
            "iterations": o.iterations,
        })),
        "csv": args.csv.as_ref().map(|p| p.display().to_string()),
        "svg": args.svg.as_ref().map(|p| p.display().to_string()),
    });
    print_report(args.json, &text, summary);
    Ok(())
}

fn run_drag(args: &DragArgs) -> CliResult<()> {
    let inputs: Vec<&Path> = args.params.iter().map(PathBuf::as_path).collect();
    let outs: Vec<&Path> = [&args.csv, &args.svg].into_iter().flatten().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &inputs)?;
    if let Some(w) = args.phidot {
        check_physical_flag("--phidot", "flapping velocity", "operating_phidot", w, "rad/s", 1.0)?;
    }
    check_points(args.points)?;
    let params = load_params(args.params.as_deref())?;
    let kin = StrokeKinematics::default();
    let samples =
        drag_over_period(&params, kin, args.phidot, args.points).map_err(|e| fwmav_err("--points", e))?;
    if let Some(p) = &args.csv {
        let rows: Vec<Vec<f64>> = samples
            .iter()
            .map(|s| vec![s.t, s.phi.to_degrees(), s.phidot, s.alpha.to_degrees(), s.nonlinear, s.linearised])
            .collect();
        write_csv(
            p,
            &["t_s", "phi_deg", "phidot_rad_per_s", "alpha_deg", "drag_nonlinear_n", "drag_linearised_n"],
            &rows,
        )?;
    }
    if let Some(p) = &args.svg {
        let t: Vec<f64> = samples.iter().map(|s| s.t * 1e3).collect();
        let curves = [
            Curve {
                label: "nonlinear ½ρβC_D(α)φ̇², eq. 10".into(),
                x: t.clone(),
                y: samples.iter().map(|s| s.nonlinear * 1e3).collect(),
            },
            Curve {
                label: "linearised b|φ̇|, eq. 11".into(),
                x: t,
                y: samples.iter().map(|s| s.linearised * 1e3).collect(),
            },
        ];
        let axes = Axes {
            title: "Fig. 13: drag over one flapping period",
            x_desc: "time [ms]",
            y_desc: "drag magnitude [mN]",
        };
        write_atomic(p, xy_svg(&axes, &curves, &[], (900, 600)).map_err(CliError::job)?.as_bytes())?;
    }
    let peak_nl = samples.iter().map(|s| s.nonlinear).fold(0.0, f64::max);
    let peak_lin = samples.iter().map(|s| s.linearised).fold(0.0, f64::max);
    let mean = |f: &dyn Fn(&fwmav::design::DragSample) -> f64| {
        samples.iter().map(f).sum::<f64>() / samples.len() as f64
    };
    let (mean_nl, mean_lin) = (mean(&|s| s.nonlinear), mean(&|s| s.linearised));
    let text = format!(
        "drag over one period ({} Hz, stroke ±{:.0}°, α {:.0}° mid-stroke to {:.0}° at reversal)\n  peak: nonlinear {} N, linearised {} N\n  mean: nonlinear {} N, linearised {} N (ratio {:.3})\n",
        fmt_g(kin.freq_hz),
        kin.amplitude_rad.to_degrees(),
        kin.alpha_mid_rad.to_degrees(),
        kin.alpha_reversal_rad.to_degrees(),
        fmt_e(peak_nl, 4),
        fmt_e(peak_lin, 4),
        fmt_e(mean_nl, 4),
        fmt_e(mean_lin, 4),
        mean_lin / mean_nl
    );
    let summary = json!({
        "freq_hz": kin.freq_hz,
        "points": samples.len(),
        "peak_nonlinear_n": peak_nl,
        "peak_linearised_n": peak_lin,
        "mean_nonlinear_n": mean_nl,
        "mean_linearised_n": mean_lin,
        "csv": args.csv.as_ref().map(|p| p.display().to_string()),
        "svg": args.svg.as_ref().map(|p| p.display().to_string()),
    });
    print_report(args.json, &text, summary);
    Ok(())
}

fn run_damping(args: &DampingArgs) -> CliResult<()> {
    let inputs: Vec<&Path> = args.params.iter().map(PathBuf::as_path).collect();
    let outs: Vec<&Path> = [&args.csv, &args.svg].into_iter().flatten().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &inputs)?;
    let params = load_params(args.params.as_deref())?;
    let source = params_source(&args.params);
    let models = damping_study(&params).map_err(|e| fwmav_err(&source, e))?;
    let freqs = lti::freq::log_space(10.0, 1000.0, 400);
    let mut curves = Vec::new();
    let mut text = String::from("P_T linearised at three angles of attack (phidot = 392 rad/s):\n");
    let mut entries = Vec::new();
    for (deg, m) in &models {
        let sys = m.state_space_dc_normalised().map_err(|e| fwmav_err(&source, e))?;
        let resp = sys.freq_response(&freqs).map_err(|e| lti_err(&source, e))?;
        text.push_str(&format!(
            "  alpha = {deg:.0}°: zeta = {:.3}, f_n = {} Hz, f_d = {} Hz, peak {}\n",
            m.zeta,
            fmt_g(m.f_n_hz),
            fmt_g(m.f_d_hz),
            m.f_peak_hz.map_or("none".into(), |f| format!("{} Hz", fmt_g(f)))
        ));
        entries.push(json!({
            "alpha_deg": deg, "zeta": m.zeta, "f_n_hz": m.f_n_hz, "f_d_hz": finite_or_null(m.f_d_hz),
            "f_peak_hz": m.f_peak_hz, "b_eq_n_s_per_m": m.b_eq,
        }));
        curves.push(BodeCurve {
            label: format!("alpha_{deg:.0}"),
            freq_hz: freqs.clone(),
            mag_db: resp.magnitude_db(0, 0),
            phase_deg: resp.phase_deg(0, 0),
            peaks_hz: m.f_peak_hz.into_iter().collect(),
        });
    }
    if let Some(p) = &args.csv {
        let one = vec!["y".to_string()];
        let u = vec!["u".to_string()];
        let header =
            csv_header(&curves.iter().map(|c| (c.label.clone(), one.clone(), u.clone())).collect::<Vec<_>>());
        let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
        let rows: Vec<Vec<f64>> = (0..freqs.len())
            .map(|k| {
                let mut r = vec![freqs[k]];
                for c in &curves {
                    r.push(c.mag_db[k]);
                    r.push(c.phase_deg[k]);
                }
                r
            })
            .collect();
        write_csv(p, &header_refs, &rows)?;
    }
    if let Some(p) = &args.svg {
        let svg = bode_svg("Fig. 16: P_T at α = 30°, 45°, 60° (normalised to DC)", &curves, (1000, 800))
            .map_err(CliError::job)?;
        write_atomic(p, svg.as_bytes())?;
    }
    let summary = json!({
        "models": entries,
        "csv": args.csv.as_ref().map(|p| p.display().to_string()),
        "svg": args.svg.as_ref().map(|p| p.display().to_string()),
    });
    print_report(args.json, &text, summary);
    Ok(())
}

fn run_sensitivity(args: &SensitivityArgs) -> CliResult<()> {
    let inputs: Vec<&Path> = args.params.iter().map(PathBuf::as_path).collect();
    let outs: Vec<&Path> = args.csv.iter().map(PathBuf::as_path).collect();
    check_output_paths(&outs, &inputs)?;
    let params = load_params(args.params.as_deref())?;
    let source = params_source(&args.params);
    let rows = sensitivity(&params).map_err(|e| fwmav_err(&source, e))?;
    let mut text = format!("resonance (magnitude peak of P_T) for ±10 % in each parameter, {source}:\n");
    text.push_str(&format!(
        "  {:<34} {:>12} {:>12} {:>12} {:>11}\n",
        "parameter", "-10 % [Hz]", "nominal", "+10 % [Hz]", "elasticity"
    ));
    for r in &rows {
        text.push_str(&format!(
            "  {:<34} {:>12.2} {:>12.2} {:>12.2} {:>11.3}\n",
            format!("{} ({})", r.symbol, r.parameter),
            r.minus_10_percent_f_peak_hz,
            r.nominal_f_peak_hz,
            r.plus_10_percent_f_peak_hz,
            r.elasticity
        ));
    }
    if let Some(p) = &args.csv {
        // CSV cells are numbers; the parameter names go in a first text column.
        crate::output::write_atomic_with(p, |w| {
            let mut csv = csv::Writer::from_writer(w);
            csv.write_record([
                "parameter",
                "symbol",
                "nominal_f_peak_hz",
                "minus_10_percent_f_peak_hz",
                "plus_10_percent_f_peak_hz",
                "minus_10_percent_f_d_hz",
                "plus_10_percent_f_d_hz",
                "elasticity",
            ])?;
            for r in &rows {
                csv.write_record([
                    r.parameter.clone(),
                    r.symbol.clone(),
                    format!("{:?}", r.nominal_f_peak_hz),
                    format!("{:?}", r.minus_10_percent_f_peak_hz),
                    format!("{:?}", r.plus_10_percent_f_peak_hz),
                    format!("{:?}", r.minus_10_percent_f_d_hz),
                    format!("{:?}", r.plus_10_percent_f_d_hz),
                    format!("{:?}", r.elasticity),
                ])?;
            }
            csv.flush()
        })?;
    }
    let summary = json!({
        "parameters": source,
        "rows": rows.iter().map(|r| json!({
            "parameter": r.parameter, "symbol": r.symbol,
            "nominal_f_peak_hz": r.nominal_f_peak_hz,
            "minus_10_percent_f_peak_hz": r.minus_10_percent_f_peak_hz,
            "plus_10_percent_f_peak_hz": r.plus_10_percent_f_peak_hz,
            "minus_10_percent_f_d_hz": r.minus_10_percent_f_d_hz,
            "plus_10_percent_f_d_hz": r.plus_10_percent_f_d_hz,
            "elasticity": r.elasticity,
        })).collect::<Vec<_>>(),
        "csv": args.csv.as_ref().map(|p| p.display().to_string()),
    });
    print_report(args.json, &text, summary);
    Ok(())
}
