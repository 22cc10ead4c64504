//! `hankel theory [--params FILE] [--alpha DEG] [--phidot RAD_PER_S] [--out PT.json]`: the
//! theoretical model `P_T` (paper eq. 12–19) from physical parameters, with `fwmav::theory`.
//!
//! Prints the operating point, the linearised damping `b`, the equivalent mass, damping and
//! stiffness, `ω_n`, `ζ`, `f_d` and the magnitude peak `f_peak`; Table I's printed derived values
//! beside the recomputed ones; and the paper's errata. `--out` writes `P_T` from voltage to
//! actuator tip displacement, `X/V = (F_b/V_max)/(m_eq s² + b_eq s + k_eq)` in m/V.

use super::{check_physical_flag, fmt_e, fmt_g, fwmav_err, load_params, provenance};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_path, write_atomic};
use clap::Args as ClapArgs;
use fwmav::theory::{OperatingPoint, TheoreticalModel, derived_values, errata_for};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Arguments of `hankel theory`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Physical parameter file (JSON with a "physical" member); default: Table I (hmf-2011).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Angle of attack of the operating point, degrees, 0 < DEG < 90 (default: the parameter
    /// set's, 45°).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub alpha: Option<f64>,
    /// Flapping velocity of the operating point, rad/s, in the physical range 0.01 to 1e6
    /// (default: the parameter set's, 392).
    #[arg(long, value_name = "RAD_PER_S")]
    pub phidot: Option<f64>,
    /// Write P_T (voltage to actuator tip displacement, m/V) as a model file.
    #[arg(long, value_name = "PT.json")]
    pub out: Option<PathBuf>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `hankel theory`.
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    let inputs: Vec<&Path> = args.params.iter().map(PathBuf::as_path).collect();
    if let Some(out) = &args.out {
        check_output_path(out, &inputs)?;
    }
    let params = load_params(args.params.as_deref())?;
    let source = args.params.as_ref().map_or("hmf-2011 (Table I)".to_string(), |p| p.display().to_string());
    let mut op = OperatingPoint::of(&params);
    if let Some(a) = args.alpha {
        if !(a.is_finite() && a > 0.0 && a < 90.0) {
            return Err(CliError::input(format!(
                "--alpha: expected an angle of attack in (0, 90) degrees, got {a}"
            )));
        }
        op.alpha_rad = a.to_radians();
    }
    if let Some(w) = args.phidot {
        op.phidot_rad_s =
            check_physical_flag("--phidot", "flapping velocity", "operating_phidot", w, "rad/s", 1.0)?;
    }
    let pt = TheoreticalModel::new(&params, op).map_err(|e| fwmav_err(&source, e))?;
    let derived = derived_values(&params);
    let errata = errata_for(&params);
    let poles = pt.poles();

    if let Some(out) = &args.out {
        let mut model = pt.voltage_model(op, &source).map_err(|e| fwmav_err(&source, e))?;
        model.provenance = provenance(argv, std::mem::take(&mut model.provenance));
        write_atomic(out, model.to_json_string().as_bytes())?;
    }

    let mut text = String::new();
    text.push_str(&format!("P_T from {source}\n"));
    text.push_str(&format!(
        "  operating point: alpha = {} deg, phidot = {} rad/s\n",
        fmt_g(op.alpha_rad.to_degrees()),
        fmt_g(op.phidot_rad_s)
    ));
    text.push_str(&format!("  transmission ratio T = {} rad/m\n", fmt_g(pt.transmission_ratio)));
    text.push_str(&format!(
        "  linearised wing damping b = rho beta C_D(alpha) phidot = {} N*s/rad\n",
        fmt_e(pt.damping_b, 4)
    ));
    text.push_str(&format!("  m_eq = m_a + T^2 J_phi   = {} kg\n", fmt_e(pt.m_eq, 4)));
    text.push_str(&format!("  b_eq = T^2 r_cp b        = {} N*s/m\n", fmt_e(pt.b_eq, 4)));
    text.push_str(&format!("  k_eq = k_a + T^2 k_t     = {} N/m\n", fmt_e(pt.k_eq, 4)));
    text.push_str(&format!(
        "  omega_n = sqrt(k_eq/m_eq) = {} rad/s, f_n = {} Hz\n",
        fmt_g(pt.omega_n),
        fmt_g(pt.f_n_hz)
    ));
    text.push_str(&format!("  zeta = b_eq / (2 sqrt(k_eq m_eq)) = {}\n", fmt_g(pt.zeta)));
    text.push_str(&format!(
        "  f_d = f_n sqrt(1 - zeta^2) = {} Hz; magnitude peak f_peak = f_n sqrt(1 - 2 zeta^2) = {}\n",
        if pt.f_d_hz.is_finite() { fmt_g(pt.f_d_hz) } else { "none (overdamped)".into() },
        pt.f_peak_hz.map_or("none (zeta >= 1/sqrt 2)".into(), |f| format!("{} Hz", fmt_g(f)))
    ));
    text.push_str(&format!(
        "  poles: {} rad/s; DC compliance 1/k_eq = {} m/N, force per volt {} N/V\n",
        poles
            .iter()
            .map(|(re, im)| format!(
                "{} {} {}j",
                fmt_g(*re),
                if *im < 0.0 { '-' } else { '+' },
                fmt_g(im.abs())
            ))
            .collect::<Vec<_>>()
            .join(", "),
        fmt_e(pt.dc_compliance, 4),
        fmt_e(pt.force_per_volt, 4)
    ));
    text.push_str(
        "Table I's derived values (printed) beside the recomputed ones (from the table's inputs):\n",
    );
    text.push_str(&format!("  {:<32} {:>14} {:>14} {:>9}\n", "", "Table I", "recomputed", "diff"));
    for d in &derived {
        text.push_str(&format!(
            "  {:<32} {:>14} {:>14} {:>8.2}%  {}\n",
            format!("{} {}", d.name, d.symbol),
            fmt_e(d.table_value, 4),
            fmt_e(d.recomputed, 4),
            100.0 * d.relative_difference,
            d.unit
        ));
    }
    text.push_str(&format!("Errata ({}):\n", errata.len()));
    for e in &errata {
        text.push_str(&format!(
            "  [{}] printed: {}; recomputed: {}. {}\n",
            e.location, e.printed, e.recomputed, e.note
        ));
    }

    crate::output::print_report(
        &text,
        args.json.then(|| {
            let mut summary = pt.summary_json(&params, op, &source);
            // The angle as given, not its round trip through radians.
            summary["alpha_deg"] = json!(args.alpha.unwrap_or(op.alpha_rad.to_degrees()));
            summary["out"] = json!(args.out.as_ref().map(|p| p.display().to_string()));
            summary
        }),
    );
    if let Some(out) = &args.out {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
