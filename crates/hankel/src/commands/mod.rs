//! One module per subcommand; each has an `Args` (clap derive) and a `run`.
//!
//! Helpers shared by the commands live here: reading input files with errors that name them,
//! loading model files, and the label a model is shown under.

pub mod bode;
pub mod convert;
pub mod data_args;
pub mod design;
pub mod frf;
pub mod identify;
pub mod identify_frf;
pub mod random_model;
pub mod reduce;
pub mod show;
pub mod simulate;
pub mod simulate_model;
pub mod theory;
pub mod validate;
pub mod validate_frf;

use crate::error::{CliError, CliResult};
use lti::Model;
use std::path::Path;

/// Reads a JSON text file (a model, a parameter set, a preset): a regular file or a pipe of at
/// most [`lti::input::MAX_JSON_BYTES`] (1 GiB); anything else is an input error naming it.
pub fn read_text(path: &Path) -> CliResult<String> {
    lti::input::read_text_file(path, lti::input::MAX_JSON_BYTES)
        .map_err(|e| CliError::input(format!("cannot read {}: {e}", path.display())))
}

/// Loads a `hankel-model/1` file; every problem is an input error naming the file and the key.
pub fn load_model(path: &Path) -> CliResult<Model> {
    let text = read_text(path)?;
    Model::from_json_str(&text).map_err(|e| CliError::input(format!("{}: {e}", path.display())))
}

/// The name a model is shown under: its `label`, else its file stem.
pub fn model_label(model: &Model, path: &Path) -> String {
    model.label.clone().unwrap_or_else(|| {
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "model".into())
    })
}

/// Classifies an `lti` error: a numerical failure or an unstable model is the job's (exit 1),
/// everything else (sizes, arguments, sample times, time domain) is the input's (exit 2).
pub fn lti_err(context: impl std::fmt::Display, e: lti::Error) -> CliError {
    let message = format!("{context}: {e}");
    match e {
        lti::Error::Numerical(_) | lti::Error::Unstable(_) => CliError::job(message),
        _ => CliError::input(message),
    }
}

/// The SHA-256 of a file's bytes, as lowercase hex.
pub fn sha256_file(path: &Path) -> CliResult<String> {
    use sha2::{Digest, Sha256};
    use std::io::Read;
    let mut f = std::fs::File::open(path)
        .map_err(|e| CliError::input(format!("cannot read {}: {e}", path.display())))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let k =
            f.read(&mut buf).map_err(|e| CliError::input(format!("cannot read {}: {e}", path.display())))?;
        if k == 0 {
            break;
        }
        hasher.update(&buf[..k]);
    }
    Ok(hasher.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The command line as one string, arguments with spaces or quotes quoted for a POSIX shell.
pub fn command_line(argv: &[String]) -> String {
    argv.iter()
        .map(|a| {
            if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c)) {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// A provenance record: the command line, the program version, and `extra`'s keys.
pub fn provenance(argv: &[String], extra: serde_json::Value) -> serde_json::Value {
    let mut obj = serde_json::Map::new();
    obj.insert("command".into(), command_line(argv).into());
    obj.insert("program".into(), "hankel".into());
    obj.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    if let serde_json::Value::Object(more) = extra {
        obj.extend(more);
    }
    serde_json::Value::Object(obj)
}

/// The band of frequencies (Hz) that a model's identification data excited, as `identify`
/// records it in the provenance (`excited_band_hz`), found through the `source` of models made
/// from it by `reduce` or `convert`.
pub fn excited_band(model: &Model) -> Option<(f64, f64)> {
    model.excited_band_hz()
}

/// Loads a physical parameter set (`--params FILE`: its `"physical"` member, or a flapper preset
/// file), or Table I's
/// `hmf-2011` when no file is given. A bad file is an input error naming it and the key.
pub fn load_params(path: Option<&Path>) -> CliResult<fwmav::PhysicalParams> {
    match path {
        None => Ok(fwmav::PhysicalParams::hmf_2011()),
        Some(p) => {
            let text = read_text(p)?;
            let name = p.display().to_string();
            // A flapper preset may derive its physical parameters from another preset; read it
            // as a preset when it is not a plain parameter file.
            fwmav::PhysicalParams::from_json_str_named(&text, &name).or_else(|e| {
                flapper::Preset::from_json_str_named(&text, &name, None)
                    .map(|preset| preset.physical)
                    .map_err(|_| CliError::input(e.to_string()))
            })
        }
    }
}

/// Checks a flag that sets a physical parameter against the parameter's physical range
/// (`fwmav::params::Range`, the same range a parameter file is checked against) and returns it
/// in SI. `value` is in the flag's `unit`, `per_si` of which make one SI unit (1e6 for µm). The
/// error names the flag, the value and the range in the flag's unit.
pub fn check_physical_flag(
    flag: &str,
    what: &str,
    key: &str,
    value: f64,
    unit: &str,
    per_si: f64,
) -> CliResult<f64> {
    let (range, _) = fwmav::params::physical_range(key).expect("a known parameter key");
    let si = value / per_si;
    if range.contains(si) {
        return Ok(si);
    }
    let within = match range {
        fwmav::params::Range::Positive { min, max } => {
            format!("[{}, {}]", shown(min * per_si), shown(max * per_si))
        }
        fwmav::params::Range::NonNegative { max } => format!("[0, {}]", shown(max * per_si)),
        fwmav::params::Range::AngleOfAttack => {
            format!("(0, {}]", shown(std::f64::consts::FRAC_PI_2 * per_si))
        }
    };
    Err(CliError::input(format!(
        "{flag}: expected a positive {what} within the physical range {within} {unit} (of {key}), got {}",
        shown(value)
    )))
}

/// Classifies a `fwmav` error: files, parameters and arguments are input errors, a failed
/// optimiser or numerical method is the job's.
pub fn fwmav_err(context: impl std::fmt::Display, e: fwmav::Error) -> CliError {
    match e {
        fwmav::Error::Optimizer(_) => CliError::job(format!("{context}: {e}")),
        fwmav::Error::Lti(inner) => lti_err(context, inner),
        other => CliError::input(format!("{context}: {other}")),
    }
}

/// Writes an identified model file and, when asked, its singular-value plot (titled `title`, the
/// chosen `order` marked) together: both or neither (`write_all_atomic`).
pub fn write_model_and_singular_values(
    model: &Model,
    out: &Path,
    svd_svg: Option<&Path>,
    title: &str,
    singular_values: &[f64],
    order: usize,
) -> CliResult<()> {
    let svg = match svd_svg {
        Some(_) => Some(
            crate::plot::singular_values::singular_values_svg(
                title,
                singular_values,
                Some(order),
                (900, 550),
            )
            .map_err(CliError::job)?,
        ),
        None => None,
    };
    let text = model.to_json_string();
    let mut files: Vec<(&Path, &[u8])> = vec![(out, text.as_bytes())];
    if let (Some(p), Some(svg)) = (svd_svg, &svg) {
        files.push((p, svg.as_bytes()));
    }
    crate::output::write_all_atomic(&files)
}

/// A short description of the time domain: `continuous` or `discrete, dt = … s (fs = … Hz)`.
pub fn describe_time(dt: Option<f64>) -> String {
    match dt {
        None => "continuous time".into(),
        Some(dt) => format!("discrete time, dt = {} s (fs = {} Hz)", fmt_g(dt), fmt_g(1.0 / dt)),
    }
}

/// A number as the user wrote it, short: `1e308`, `-5`, `0.001`, `NaN` (for echoing a flag's value;
/// `{}` would print 1e308 as 309 digits).
pub fn shown(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        return format!("{x:e}");
    }
    let s = format!("{x:?}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

/// Checks that a flag's number lies in `[lo, hi]` (finite), naming the flag, the value and the
/// range in the error; `what` says what the number is ("a sample time in seconds").
pub fn check_flag_range(flag: &str, what: &str, value: f64, lo: f64, hi: f64) -> CliResult<f64> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        return Ok(value);
    }
    Err(CliError::input(format!(
        "{flag}: expected {what} from {} to {}, got {}",
        shown(lo),
        shown(hi),
        shown(value)
    )))
}

/// A number with up to 6 significant digits, without trailing zeros.
pub fn fmt_g(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{x:.5e}");
    }
    let decimals = (5 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// Scientific notation with `digits` decimals and a signed two-digit exponent: `-1.671000e+02`.
pub fn fmt_e(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let s = format!("{x:.digits$e}");
    match s.split_once('e') {
        Some((mantissa, exp)) => {
            let e: i32 = exp.parse().unwrap_or(0);
            format!("{mantissa}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
        }
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn general_number_format() {
        assert_eq!(fmt_g(10000.0), "10000");
        assert_eq!(fmt_g(133.04567), "133.046");
        assert_eq!(fmt_g(0.25), "0.25");
        assert_eq!(fmt_g(1e-9), "1.00000e-9");
        assert_eq!(fmt_e(-167.1, 6), "-1.671000e+02");
        assert_eq!(fmt_e(1.5e-6, 2), "1.50e-06");
        let argv: Vec<String> =
            ["hankel", "identify", "my data.csv", "--input", "u"].map(String::from).into();
        assert_eq!(command_line(&argv), "hankel identify 'my data.csv' --input u");
    }
}
