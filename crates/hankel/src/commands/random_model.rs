//! `hankel random-model --states N [--inputs M] [--outputs L] [--seed S] [--radius MIN:MAX]
//! [--dt S] [--no-feedthrough] --out TRUE.json`: a random stable discrete-time model with known
//! poles (MATLAB's `drss`), built by [`lti::random::RandomStable`].
//!
//! The poles are complex pairs `r e^{±jθ}` with `r` uniform in `[MIN, MAX]` and `θ` uniform in
//! `(0.05π, 0.95π)`, plus one real pole `r` when `N` is odd; `A = T M T⁻¹` with `M` their real modal
//! form and `T` a random well-conditioned matrix (`κ(T) ≤ 4`); `B`, `C`, `D` standard normal. The
//! model file (`hankel-model/1`, loadable by every command) records the exact poles as `[re, im]`
//! pairs in `provenance.poles`, with the seed and the settings. The same arguments give the same
//! bytes.

use super::{describe_time, fmt_g, provenance};
use crate::error::{CliError, CliResult};
use crate::output::{check_output_path, write_atomic};
use clap::Args as ClapArgs;
use lti::Model;
use lti::random::{ANGLE_BAND, RandomError, RandomStable};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `hankel random-model`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Number of states (the model order): at least 1; at most what the memory allows, about
    /// 120 bytes per entry of A, B, C and D (3000 states: 1.1 GB), checked before anything is drawn.
    #[arg(long, value_name = "N")]
    pub states: usize,
    /// Number of inputs: at least 1; the memory check of --states counts B and D.
    #[arg(long, value_name = "M", default_value_t = 1)]
    pub inputs: usize,
    /// Number of outputs: at least 1; the memory check of --states counts C and D.
    #[arg(long, value_name = "L", default_value_t = 1)]
    pub outputs: usize,
    /// Seed of the random numbers: any whole number 0 to 2^64 − 1.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Band of the pole radii, MIN:MAX with 0 < MIN <= MAX < 1 (one number: every pole on that circle).
    #[arg(long, value_name = "MIN:MAX", default_value = "0.5:0.95")]
    pub radius: String,
    /// Sample time in seconds, 1e-12 to 1e9.
    #[arg(long, value_name = "S", default_value_t = lti::random::DEFAULT_DT)]
    pub dt: f64,
    /// Make D zero (no direct feedthrough from input to output).
    #[arg(long)]
    pub no_feedthrough: bool,
    /// The model file to write (hankel-model/1 JSON).
    #[arg(long, value_name = "TRUE.json")]
    pub out: PathBuf,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Parses `MIN:MAX` (or a single radius) into the band.
fn parse_radius(text: &str) -> CliResult<(f64, f64)> {
    let bad = || {
        CliError::input(format!(
            "--radius: expected MIN:MAX with 0 < MIN <= MAX < 1 (e.g. 0.5:0.95), got `{text}`"
        ))
    };
    let number = |s: &str| s.trim().parse::<f64>().map_err(|_| bad());
    match text.split_once(':') {
        Some((lo, hi)) => Ok((number(lo)?, number(hi)?)),
        None => {
            let r = number(text)?;
            Ok((r, r))
        }
    }
}

/// The flag a settings error is about, for the one-line message.
fn random_err(e: RandomError) -> CliError {
    let flag = match e {
        RandomError::NoStates => "--states",
        RandomError::NoInputs => "--inputs",
        RandomError::NoOutputs => "--outputs",
        RandomError::Radius { .. } => "--radius",
        RandomError::SampleTime(_) => "--dt",
        RandomError::NoiseLevel(_) | RandomError::EmptyRecord(_) => "--noise",
    };
    CliError::input(format!("{flag}: {e}"))
}

/// Input or output names `u1, u2, ...` (numbered even when there is one, like the data columns).
pub fn numbered(prefix: &str, count: usize) -> Vec<String> {
    (1..=count).map(|i| format!("{prefix}{i}")).collect()
}

/// Runs `hankel random-model`.
pub fn run(args: &Args, argv: &[String]) -> CliResult<()> {
    let (r_min, r_max) = parse_radius(&args.radius)?;
    // A subnormal sample time would make the sample rate infinite.
    super::check_flag_range("--dt", "a sample time in seconds", args.dt, 1e-12, 1e9)?;
    let settings = RandomStable::new(args.states, args.inputs, args.outputs)
        .seed(args.seed)
        .radius(r_min, r_max)
        .dt(args.dt)
        .feedthrough(!args.no_feedthrough);
    settings.validate().map_err(random_err)?;
    // A, the modal form, T, T⁻¹ and the QR's work (about 6 n×n matrices), the matrices as rows
    // and JSON values, and the pretty-printed text: about 120 bytes an entry of A, B, C, D.
    let (n, m, l) = (args.states as f64, args.inputs as f64, args.outputs as f64);
    let entries = n * n + n * (m + l) + l * m;
    crate::limits::check_memory(
        &format!("--states {} --inputs {} --outputs {}", args.states, args.inputs, args.outputs),
        &format!("{entries:.3e} matrix entries at about 120 bytes each"),
        120.0 * entries,
    )?;
    check_output_path(&args.out, &[])?;
    let drawn = settings.build().map_err(random_err)?;

    let poles: Vec<[f64; 2]> = drawn.poles.iter().map(|z| [z.re, z.im]).collect();
    let mut model = Model::new(drawn.system);
    model.inputs = numbered("u", args.inputs);
    model.outputs = numbered("y", args.outputs);
    model.label = Some(format!("random-model seed {}", args.seed));
    model.provenance = provenance(
        argv,
        json!({
            "operation": "random-model",
            "seed": args.seed,
            "states": args.states,
            "radius": [r_min, r_max],
            "angle_band_pi": [ANGLE_BAND.0, ANGLE_BAND.1],
            "feedthrough": !args.no_feedthrough,
            "construction": "A = T M T^-1: M real modal form of the poles, T = Q diag(s), Q orthogonal \
                             (Householder QR of a standard-normal matrix), s uniform in [0.5, 2]; \
                             B, C, D standard normal; Xoshiro256PlusPlus seeded with `seed`",
            "poles": poles,
        }),
    );
    write_atomic(&args.out, model.to_json_string().as_bytes())?;

    let sys = &model.system;
    let spectral_radius = drawn.poles.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let text = format!(
        "random model: order {}, {} input{}, {} output{}, {}, seed {}; pole radii in [{}, {}], \
         spectral radius {}{}\n",
        sys.order(),
        sys.n_inputs(),
        if sys.n_inputs() == 1 { "" } else { "s" },
        sys.n_outputs(),
        if sys.n_outputs() == 1 { "" } else { "s" },
        describe_time(sys.dt()),
        args.seed,
        fmt_g(r_min),
        fmt_g(r_max),
        fmt_g(spectral_radius),
        if args.no_feedthrough { ", D = 0" } else { "" }
    );
    crate::output::print_report(
        &text,
        args.json.then(|| {
            json!({
                "out": args.out.display().to_string(),
                "order": sys.order(),
                "n_inputs": sys.n_inputs(),
                "n_outputs": sys.n_outputs(),
                "dt": sys.dt(),
                "seed": args.seed,
                "radius": [r_min, r_max],
                "spectral_radius": spectral_radius,
                "poles": poles,
            })
        }),
    );
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radius_band_parses() {
        assert_eq!(parse_radius("0.5:0.95").unwrap(), (0.5, 0.95));
        assert_eq!(parse_radius("0.9").unwrap(), (0.9, 0.9));
        assert!(parse_radius("0.5-0.9").unwrap_err().message.contains("--radius"));
        assert!(parse_radius("a:b").is_err());
        assert_eq!(numbered("u", 1), vec!["u1"]);
    }
}
