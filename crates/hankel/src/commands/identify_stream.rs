//! Streamed identification: `hankel identify` on records too long to hold in memory.
//!
//! The subspace method needs the data only through the Gram matrix `H Hᵀ` of the block Hankel
//! data matrix `H` (`2W(m+l)` rows, `N − W + 1` columns, `W = past + future`), and
//! [`CorrelationAccumulator`] builds it sample by sample in `O(W (m+l)²)` memory. So a file is
//! read in passes, none of which stores it:
//!
//! 1. (only with `--detrend mean|linear`) the sums `Σ x_k` and `Σ k x_k` of every channel, which
//!    give its mean `x̄` and least-squares slope `b = (Σ k x_k − k̄ Σ x_k) / Σ (k − k̄)²`;
//! 2. the detrended samples into the accumulator; `A, C` and then `B, D` follow from its
//!    Cholesky factor alone ([`Identification::run_accumulated`]);
//! 3. the first `T` samples of each file for the initial state `x0`: its least-squares estimate
//!    uses `C Aᵗ` only until `‖C Aᵗ‖ < 10⁻¹² ‖C‖`, and `T` follows from `A, C` alone, so this pass
//!    keeps `T` samples (at most [`X0_MAX_SAMPLES`]) and gives the same `x0` as the in-memory path.
//!
//! Memory is then the accumulator plus `T` samples, independent of `N`. When the Cholesky factor
//! is unusable, the QR fallback needs the data: the files are then loaded after all.

use super::data_args::DataArgs;
use crate::error::{CliError, CliResult};
use faer::Mat;
use std::path::PathBuf;
use subspace::data::{
    self, DataError, Detrend, Experiment, FileRecord, LoadOptions, SAMPLE_TIME_TOLERANCE, scan_samples,
};
use subspace::identify::{CorrelationAccumulator, Identification, Identified, IdentifyError, Order};

/// Records of more bytes than this (all files together) are streamed by default.
pub const STREAM_THRESHOLD_BYTES: u64 = 64 << 20;

/// The most samples per file kept for the initial-state estimate.
pub const X0_MAX_SAMPLES: usize = 1_000_000;

/// What streaming produced, in the shape the command reports.
pub struct Streamed {
    /// The identification (with `x0` from pass 3).
    pub id: Identified,
    /// Sample time in seconds.
    pub dt: f64,
    /// The files.
    pub files: Vec<FileRecord>,
    /// Input names.
    pub input_names: Vec<String>,
    /// Output names.
    pub output_names: Vec<String>,
    /// Samples per file.
    pub samples: Vec<usize>,
    /// Where the sample time came from, in words.
    pub time_source: String,
}

/// The horizons `Identification` uses (its rule for a missing `--horizon`).
pub fn horizons(horizon: Option<usize>, order: &Order) -> (usize, usize) {
    if let Some(s) = horizon {
        return (s, s);
    }
    let s = match order {
        Order::Fixed(n) | Order::Auto { max: Some(n) } | Order::LargestGap { max: Some(n) } => {
            (n + 2).max(10)
        }
        Order::Auto { max: None } | Order::LargestGap { max: None } => 10,
    };
    (s, s)
}

/// Per-channel trend `x̄ + b (k − k̄)` of one file.
#[derive(Clone, Debug)]
struct Trend {
    mean: Vec<f64>,
    slope: Vec<f64>,
    kbar: f64,
}

impl Trend {
    fn none(p: usize) -> Self {
        Self { mean: vec![0.0; p], slope: vec![0.0; p], kbar: 0.0 }
    }

    /// Subtracts the trend from sample `k` (channels `[u; y]`, `w` of length `p`).
    fn apply(&self, k: usize, u: &[f64], y: &[f64], w: &mut [f64]) {
        let dk = k as f64 - self.kbar;
        for (i, x) in u.iter().chain(y).enumerate() {
            w[i] = x - self.mean[i] - self.slope[i] * dk;
        }
    }
}

/// Pass 1: the trend of every channel of one file (see [`data::detrend`] for the formulas).
fn trend_of(path: &std::path::Path, opts: &LoadOptions, how: Detrend, p: usize) -> Result<Trend, DataError> {
    let mut sum = vec![0.0; p];
    let mut sum_k = vec![0.0; p];
    let mut k = 0usize;
    scan_samples(path, opts, |u, y| {
        for (i, x) in u.iter().chain(y).enumerate() {
            sum[i] += x;
            sum_k[i] += k as f64 * x;
        }
        k += 1;
    })?;
    let n = k as f64;
    let mut t = Trend::none(p);
    if k == 0 {
        return Ok(t);
    }
    t.mean = sum.iter().map(|s| s / n).collect();
    if how == Detrend::Linear && k >= 2 {
        t.kbar = (n - 1.0) / 2.0;
        let skk = n * (n * n - 1.0) / 12.0;
        t.slope = (0..p).map(|i| (sum_k[i] - t.kbar * sum[i]) / skk).collect();
    }
    Ok(t)
}

fn data_err(e: DataError) -> CliError {
    CliError::input(e.to_string())
}

/// Identifies from `files` in passes (see the module documentation). `Ok(None)` means the
/// Cholesky factor of the streamed correlations is unusable and the caller must load the data.
pub fn identify_streamed(
    files: &[PathBuf],
    columns: &DataArgs,
    settings: &Identification,
    horizon: Option<usize>,
    order: &Order,
    identify_err: fn(IdentifyError) -> CliError,
) -> CliResult<Option<Streamed>> {
    // Every pass reopens the files: a pipe would give its data to the first pass only.
    for path in files {
        data::check_rereadable(path).map_err(data_err)?;
    }
    let (opts, time_source) = columns.load_options(files)?;
    let how: Detrend = columns.detrend.into();
    let (m, l) = (opts.inputs.len(), opts.outputs.len());
    let p = m + l;
    let (past, future) = horizons(horizon, order);
    let need = (m + l + 1) * (past + future) - 1;
    let mut acc = CorrelationAccumulator::new(m, l, past, future).map_err(identify_err)?;
    let mut trends = Vec::with_capacity(files.len());
    let mut records: Vec<FileRecord> = Vec::new();
    let mut samples = Vec::new();
    let mut first: Option<(f64, Vec<String>, Vec<String>)> = None;
    // Largest |sample| of every output channel over all files (an all-zero output is no data).
    let mut out_peak = vec![0.0f64; l];
    for path in files {
        let trend = match how {
            Detrend::None => Trend::none(p),
            _ => trend_of(path, &opts, how, p).map_err(data_err)?,
        };
        let mut w = vec![0.0; p];
        let mut k = 0usize;
        let summary = scan_samples(path, &opts, |u, y| {
            trend.apply(k, u, y, &mut w);
            for (pk, x) in out_peak.iter_mut().zip(&w[m..]) {
                *pk = pk.max(x.abs());
            }
            acc.push_sample(&w[..m], &w[m..]);
            k += 1;
        })
        .map_err(data_err)?;
        match &first {
            None => first = Some((summary.dt, summary.input_names.clone(), summary.output_names.clone())),
            Some((dt, inputs, outputs)) => {
                if (summary.dt - dt).abs() > SAMPLE_TIME_TOLERANCE * dt {
                    return Err(data_err(DataError::SampleTimesDiffer {
                        first_file: records[0].path.clone(),
                        first_dt: *dt,
                        file: summary.file.path,
                        dt: summary.dt,
                    }));
                }
                let names = inputs.iter().chain(outputs);
                let new_names = summary.input_names.iter().chain(&summary.output_names);
                if let Some((a, b)) = names.zip(new_names).find(|(a, b)| a != b) {
                    return Err(data_err(DataError::NamesDiffer {
                        first_file: records[0].path.clone(),
                        first_name: a.clone(),
                        file: summary.file.path,
                        name: b.clone(),
                    }));
                }
            }
        }
        if summary.samples < need {
            return Err(identify_err(IdentifyError::TooFewSamples {
                experiment: format!("{} (experiment {})", summary.file.path, records.len() + 1),
                have: summary.samples,
                need,
            }));
        }
        acc.end_experiment(&summary.file.path).map_err(identify_err)?;
        samples.push(summary.samples);
        records.push(summary.file);
        trends.push(trend);
    }
    let (dt, input_names, output_names) = first.ok_or_else(|| CliError::input("no data files given"))?;
    check_outputs_not_zero(&output_names, &out_peak, how)?;

    // Pass 2's result: A, C, B, D from the correlations.
    let mut id = match settings.run_accumulated(&acc, dt) {
        Ok(id) => id,
        Err(IdentifyError::Numerical(msg)) if msg.contains("Cholesky") => return Ok(None),
        Err(e) => return Err(identify_err(e)),
    };

    // Pass 3: x0 from the first T samples of each file.
    let sys = &id.system;
    let (a, b, c, d) = (sys.a().clone(), sys.b().clone(), sys.c().clone(), sys.d().clone());
    let keep = x0_samples(&a, &c);
    let mut experiments = Vec::with_capacity(files.len());
    for ((path, trend), rec) in files.iter().zip(&trends).zip(&records) {
        let t = keep.min(X0_MAX_SAMPLES);
        let mut rows: Vec<f64> = Vec::with_capacity(t.min(1 << 20) * p);
        let mut w = vec![0.0; p];
        let mut k = 0usize;
        data::for_each_sample(path, &opts, |u, y| {
            if k < t {
                trend.apply(k, u, y, &mut w);
                rows.extend_from_slice(&w);
            }
            k += 1;
        })
        .map_err(data_err)?;
        let nk = rows.len() / p;
        experiments.push(Experiment {
            u: Mat::from_fn(nk, m, |r, j| rows[r * p + j]),
            y: Mat::from_fn(nk, l, |r, j| rows[r * p + m + j]),
            source: rec.path.clone(),
        });
    }
    // Only a file longer than the cap had samples left out of its x0 estimate.
    if keep > X0_MAX_SAMPLES && records.iter().any(|r| r.rows > X0_MAX_SAMPLES) {
        id.warnings.push(format!(
            "x0 was estimated from the first {X0_MAX_SAMPLES} samples of each file (C Aᵗ decays slowly)"
        ));
    }
    let (x0, conds) =
        subspace::identify::system::initial_states(&experiments, &a, &b, &c, &d).map_err(identify_err)?;
    id.x0 = x0;
    id.explanation.x0_conditions = conds;
    Ok(Some(Streamed { id, dt, files: records, input_names, output_names, samples, time_source }))
}

/// An output that is zero in every sample of every file carries no information about the system:
/// a job error naming the column (`peaks`: the largest |sample| of each output).
pub fn check_outputs_not_zero(
    names: &[String],
    peaks: &[f64],
    how: subspace::data::Detrend,
) -> CliResult<()> {
    let after = if how == subspace::data::Detrend::None { "" } else { " after detrending" };
    match names.iter().zip(peaks).find(|(_, p)| **p == 0.0) {
        Some((name, _)) => Err(CliError::job(format!(
            "output column `{name}` is zero in every sample{after}: there is no response to identify a model from"
        ))),
        None => Ok(()),
    }
}

/// The samples the initial-state estimate uses: up to the first `t` with `‖C Aᵗ‖ < 10⁻¹² ‖C‖`
/// (the stopping rule of `subspace::identify::system::initial_states`), plus one.
fn x0_samples(a: &Mat<f64>, c: &Mat<f64>) -> usize {
    let cnorm = c.norm_l2().max(f64::MIN_POSITIVE);
    let mut cak = c.clone();
    for t in 0..=X0_MAX_SAMPLES {
        cak = &cak * a;
        let norm = cak.norm_l2();
        if !norm.is_finite() {
            return X0_MAX_SAMPLES + 1;
        }
        if norm < 1e-12 * cnorm {
            return t + 1;
        }
    }
    X0_MAX_SAMPLES + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_horizons_follow_the_order() {
        assert_eq!(horizons(Some(7), &Order::Fixed(2)), (7, 7));
        assert_eq!(horizons(None, &Order::Fixed(4)), (10, 10));
        assert_eq!(horizons(None, &Order::Fixed(12)), (14, 14));
        assert_eq!(horizons(None, &Order::Auto { max: None }), (10, 10));
    }

    #[test]
    fn the_initial_state_window_ends_where_c_a_t_vanishes() {
        // A = 0.1: ‖C Aᵗ‖ = 10⁻ᵗ < 10⁻¹² first at t = 13 (cak after the update is A^(t+1)).
        let a = Mat::from_fn(1, 1, |_, _| 0.1);
        let c = Mat::from_fn(1, 1, |_, _| 1.0);
        let t = x0_samples(&a, &c);
        assert!((12..=14).contains(&t), "{t}");
        let one = Mat::from_fn(1, 1, |_, _| 1.0);
        assert_eq!(x0_samples(&one, &c), X0_MAX_SAMPLES + 1);
    }
}
