//! `hankel convert MODEL.json --to continuous|discrete [--method zoh|tustin] [--dt S]
//! [--prewarp HZ] --out OUT.json`: d2c / c2d with `lti::convert`.
//!
//! The converted model keeps the names and label of the original. A Kalman gain, noise
//! covariances and an initial state belong to the original sampling and are not carried over.

use super::{describe_time, load_model, lti_err, model_label, provenance, sha256_file};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_path, print_json, write_atomic};
use clap::{Args as ClapArgs, ValueEnum};
use lti::Model;
use lti::convert::Discretization;
use serde_json::json;
use std::path::PathBuf;

/// The target time domain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Domain {
    /// d2c: a continuous-time model.
    Continuous,
    /// c2d: a discrete-time model with sample time `--dt`.
    Discrete,
}

/// The conversion method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Zero-order hold (exact for piecewise-constant inputs).
    Zoh,
    /// Bilinear (trapezoidal) transform, optionally prewarped with --prewarp.
    Tustin,
}

impl Method {
    /// The name as written on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Zoh => "zoh",
            Method::Tustin => "tustin",
        }
    }
}

/// Arguments of `hankel convert`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The model file to convert.
    pub model: PathBuf,
    /// The time domain to convert to.
    #[arg(long, value_enum)]
    pub to: Domain,
    /// Conversion method.
    #[arg(long, value_enum, default_value = "zoh")]
    pub method: Method,
    /// Sample time in seconds, 1e-12 to 1e9 (required with --to discrete).
    #[arg(long, value_name = "S")]
    pub dt: Option<f64>,
    /// Tustin prewarp frequency in Hz, above 0 and below the Nyquist frequency 1/(2 dt) (discrete
    /// and continuous responses agree there; default: none).
    #[arg(long, value_name = "HZ")]
    pub prewarp: Option<f64>,
    /// The converted model file.
    #[arg(long, value_name = "OUT.json")]
    pub out: PathBuf,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The range of `--dt` (s): a picosecond to some thirty years; a subnormal sample time would make
/// the sample rate infinite.
const MIN_DT: f64 = 1e-12;
const MAX_DT: f64 = 1e9;

/// Runs `hankel convert`.
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    check_output_path(&args.out, &[&args.model])?;
    if args.prewarp.is_some() && args.method != Method::Tustin {
        return Err(CliError::input("--prewarp applies only to --method tustin"));
    }
    if let Some(f) = args.prewarp
        && !(f.is_finite() && f > 0.0)
    {
        return Err(CliError::input(format!(
            "--prewarp: expected a positive frequency in Hz below the Nyquist frequency, got {}",
            super::shown(f)
        )));
    }
    let model = load_model(&args.model)?;
    let file = args.model.display().to_string();
    let sys = &model.system;
    let method = match args.method {
        Method::Zoh => Discretization::Zoh,
        Method::Tustin => Discretization::Tustin { prewarp_hz: args.prewarp },
    };
    let converted = match args.to {
        Domain::Continuous => {
            if !sys.is_discrete() {
                return Err(CliError::input(format!("{file}: the model is already continuous-time")));
            }
            if args.dt.is_some() {
                return Err(CliError::input(
                    "--dt applies only to --to discrete (d2c uses the model's own dt)",
                ));
            }
            if let (Some(f), Some(dt)) = (args.prewarp, sys.dt())
                && f >= 0.5 / dt
            {
                return Err(CliError::input(format!(
                    "--prewarp: expected a frequency below the Nyquist frequency {} Hz of {file} (dt = {} s), got {}",
                    super::shown(0.5 / dt),
                    super::shown(dt),
                    super::shown(f)
                )));
            }
            sys.d2c(method).map_err(|e| lti_err(&file, e))?
        }
        Domain::Discrete => {
            if sys.is_discrete() {
                return Err(CliError::input(format!(
                    "{file}: the model is already discrete-time (dt = {} s); convert to continuous first",
                    sys.dt().unwrap_or(f64::NAN)
                )));
            }
            let dt = args
                .dt
                .ok_or_else(|| CliError::input("--to discrete needs --dt S (the sample time in seconds)"))?;
            if !(dt.is_finite() && (MIN_DT..=MAX_DT).contains(&dt)) {
                return Err(CliError::input(format!(
                    "--dt: expected a positive number of seconds from {} to {}, got {}",
                    super::shown(MIN_DT),
                    super::shown(MAX_DT),
                    super::shown(dt)
                )));
            }
            if let Some(f) = args.prewarp
                && f >= 0.5 / dt
            {
                return Err(CliError::input(format!(
                    "--prewarp: expected a frequency below the Nyquist frequency {} Hz of --dt {}, got {}",
                    super::shown(0.5 / dt),
                    super::shown(dt),
                    super::shown(f)
                )));
            }
            sys.c2d(dt, method).map_err(|e| lti_err(&file, e))?
        }
    };
    let source_sha = sha256_file(&args.model)?;
    // d2c and c2d keep the state basis, so the covariance maps through them smoothly.
    let covariance = match &model.covariance {
        Some(cov) => {
            let how = args.method.name();
            let mapped = match args.to {
                Domain::Continuous => cov.carried_through(sys, how, |s| s.d2c(method)),
                Domain::Discrete => {
                    let dt = converted.dt().unwrap_or(1.0);
                    cov.carried_through(sys, how, |s| s.c2d(dt, method))
                }
            };
            Some(mapped.map_err(|e| lti_err(&file, e))?)
        }
        None => None,
    };
    let mut out = Model::new(converted);
    out.covariance = covariance;
    out.inputs = model.inputs.clone();
    out.outputs = model.outputs.clone();
    out.label = model.label.clone();
    // The operating point is that of the signals, whatever the time domain of the model.
    out.offsets = model.offsets.clone();
    out.provenance = provenance(
        argv,
        json!({
            "operation": match args.to { Domain::Continuous => "d2c", Domain::Discrete => "c2d" },
            "method": args.method.name(),
            "prewarp_hz": args.prewarp,
            "source": {"file": file, "sha256": source_sha, "provenance": model.provenance},
        }),
    );
    write_atomic(&args.out, out.to_json_string().as_bytes())?;

    let stable = out.system.is_stable().ok();
    let label = model_label(&model, &args.model);
    if args.json {
        print_json(&json!({
            "out": args.out.display().to_string(),
            "label": label,
            "to": match args.to { Domain::Continuous => "continuous", Domain::Discrete => "discrete" },
            "method": args.method.name(),
            "dt": out.system.dt(),
            "order": out.system.order(),
            "stable": stable,
        }));
    } else {
        eprintln!(
            "{label}: {} -> {} by {}; wrote {}{}",
            describe_time(sys.dt()),
            describe_time(out.system.dt()),
            args.method.name(),
            args.out.display(),
            if model.kalman_gain.is_some() || model.x0.is_some() {
                " (K, noise covariance and x0 not carried over)"
            } else {
                ""
            }
        );
    }
    Ok(())
}
