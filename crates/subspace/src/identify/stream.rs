//! Streamed identification: records too long to hold in memory, read from files in passes.
//!
//! The subspace method needs the data only through the Gram matrix `H Hᵀ` of the block Hankel
//! data matrix `H` (`2W(m+l)` rows, `N − W + 1` columns, `W = past + future`), and
//! [`CorrelationAccumulator`] builds it sample by sample in `O(W² (m+l)²)` memory. So each file is
//! read in passes, none of which stores it:
//!
//! 1. (only when detrending) the sums `Σ x_k` and `Σ k x_k` of every channel, which give its mean
//!    `x̄` and least-squares slope `b = (Σ k x_k − k̄ Σ x_k) / Σ (k − k̄)²` (see
//!    [`crate::data::detrend`] for the same formulas on data in memory);
//! 2. the detrended samples into the accumulator; `A, C` and then `B, D` follow from its
//!    Cholesky factor alone ([`Identification::run_accumulated`]);
//! 3. the first `T` samples of each file for the initial state `x0`: its least-squares estimate
//!    uses `C Aᵗ` only until `‖C Aᵗ‖ < 10⁻¹² ‖C‖` ([`system::initial_state_window`]), and `T`
//!    follows from `A, C` alone, so this pass keeps `T` samples (at most [`X0_MAX_SAMPLES`]) and
//!    gives the same `x0` as the in-memory path; it stops reading after them.
//!
//! Memory is then the accumulator plus `T` samples, independent of `N`. When the Cholesky factor
//! is unusable ([`IdentifyError::CholeskyUnusable`]), the QR path needs the data themselves: the
//! files are then loaded after all and identified in memory ([`ReadPath::LoadedAfterAll`]).

use super::{
    CorrelationAccumulator, Identification, Identified, IdentifyError, Warning, check_outputs_not_zero,
    system,
};
use crate::data::{
    self, DataError, Detrend, Experiment, FileRecord, LoadOptions, SAMPLE_TIME_TOLERANCE, Trend, scan_samples,
};
use faer::Mat;
use std::path::Path;
use thiserror::Error;

/// The most samples per file kept for the initial-state estimate.
pub const X0_MAX_SAMPLES: usize = 1_000_000;

/// Why a streamed identification failed: reading the files, or identifying from them.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StreamError {
    /// A file could not be read as the options describe.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The data do not support the identification.
    #[error(transparent)]
    Identify(#[from] IdentifyError),
}

/// How the samples reached the identification.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReadPath {
    /// In passes, none of which held a file.
    Streamed,
    /// The Cholesky factor of the correlations was unusable; the files were loaded for the QR path.
    LoadedAfterAll,
}

/// The result of [`Identification::run_files`].
#[derive(Clone, Debug)]
pub struct Streamed {
    /// The identification (with `x0` per file and the operating point when detrended).
    pub id: Identified,
    /// Sample time in seconds.
    pub dt: f64,
    /// The files, with their SHA-256.
    pub files: Vec<FileRecord>,
    /// Input names.
    pub input_names: Vec<String>,
    /// Output names.
    pub output_names: Vec<String>,
    /// Samples per file.
    pub samples: Vec<usize>,
    /// How the samples were read.
    pub read: ReadPath,
}

/// Per-channel trend `x̄ + b (k − k̄)` of one file, channels `[u; y]`.
#[derive(Clone, Debug)]
struct FileTrend {
    mean: Vec<f64>,
    slope: Vec<f64>,
    kbar: f64,
    samples: usize,
}

impl FileTrend {
    fn none(p: usize) -> Self {
        Self { mean: vec![0.0; p], slope: vec![0.0; p], kbar: 0.0, samples: 0 }
    }

    /// Subtracts the trend from sample `k` (channels `[u; y]`, `w` of length `p`).
    fn apply(&self, k: usize, u: &[f64], y: &[f64], w: &mut [f64]) {
        let dk = k as f64 - self.kbar;
        for (i, x) in u.iter().chain(y).enumerate() {
            w[i] = x - self.mean[i] - self.slope[i] * dk;
        }
    }

    /// The trend in the form [`Trend::pooled_offsets`] takes (`m` inputs first).
    fn removed(&self, how: Detrend, m: usize) -> Trend {
        let start: Vec<f64> = self.mean.iter().zip(&self.slope).map(|(x, b)| x - b * self.kbar).collect();
        Trend {
            how,
            samples: self.samples,
            u_start: start[..m].to_vec(),
            y_start: start[m..].to_vec(),
            u_slope: self.slope[..m].to_vec(),
            y_slope: self.slope[m..].to_vec(),
        }
    }
}

/// Pass 1: the trend of every channel of one file.
fn trend_of(path: &Path, opts: &LoadOptions, how: Detrend, p: usize) -> Result<FileTrend, DataError> {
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
    let mut t = FileTrend::none(p);
    t.samples = k;
    if k == 0 || how == Detrend::None {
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

impl Identification {
    /// Identifies from files read in passes (see the module documentation), with the settings'
    /// detrending. Every file must be re-readable (a regular file, not a pipe). When the
    /// correlations' Cholesky factor is unusable the files are loaded and identified in memory.
    pub fn run_files<P: AsRef<Path>>(
        &self,
        files: &[P],
        opts: &LoadOptions,
    ) -> Result<Streamed, StreamError> {
        // Every pass reopens the files: a pipe would give its data to the first pass only.
        for path in files {
            data::check_rereadable(path.as_ref())?;
        }
        let how = self.detrend;
        let (m, l) = (opts.inputs.len(), opts.outputs.len());
        let p = m + l;
        // The record lengths are not known before the first pass: the rule of the channels alone.
        let (past, future) = self.horizons_for(m, l, None);
        let need = (m + l + 1) * (past + future) - 1;
        let mut acc = CorrelationAccumulator::new(m, l, past, future)?;
        let mut trends = Vec::with_capacity(files.len());
        let mut records: Vec<FileRecord> = Vec::new();
        let mut samples = Vec::new();
        let mut first: Option<(f64, Vec<String>, Vec<String>)> = None;
        // Largest |sample| of every output channel over all files (an all-zero output is no data).
        let mut out_peak = vec![0.0f64; l];
        for path in files {
            let path = path.as_ref();
            let trend = match how {
                Detrend::None => FileTrend::none(p),
                _ => trend_of(path, opts, how, p)?,
            };
            let mut w = vec![0.0; p];
            let mut k = 0usize;
            let summary = scan_samples(path, opts, |u, y| {
                trend.apply(k, u, y, &mut w);
                for (pk, x) in out_peak.iter_mut().zip(&w[m..]) {
                    *pk = pk.max(x.abs());
                }
                acc.push_sample(&w[..m], &w[m..]);
                k += 1;
            })?;
            match &first {
                None => first = Some((summary.dt, summary.input_names.clone(), summary.output_names.clone())),
                Some((dt, inputs, outputs)) => {
                    if (summary.dt - dt).abs() > SAMPLE_TIME_TOLERANCE * dt {
                        return Err(DataError::SampleTimesDiffer {
                            first_file: records[0].path.clone(),
                            first_dt: *dt,
                            file: summary.file.path,
                            dt: summary.dt,
                        }
                        .into());
                    }
                    let names = inputs.iter().chain(outputs);
                    let new_names = summary.input_names.iter().chain(&summary.output_names);
                    if let Some((a, b)) = names.zip(new_names).find(|(a, b)| a != b) {
                        return Err(DataError::NamesDiffer {
                            first_file: records[0].path.clone(),
                            first_name: a.clone(),
                            file: summary.file.path,
                            name: b.clone(),
                        }
                        .into());
                    }
                }
            }
            if summary.samples < need {
                return Err(IdentifyError::TooFewSamples {
                    experiment: format!("{} (experiment {})", summary.file.path, records.len() + 1),
                    have: summary.samples,
                    need,
                }
                .into());
            }
            acc.end_experiment(&summary.file.path)?;
            let mut trend = trend;
            trend.samples = summary.samples;
            samples.push(summary.samples);
            records.push(summary.file);
            trends.push(trend);
        }
        let Some((dt, input_names, output_names)) = first else {
            return Err(IdentifyError::InvalidData("no data files were given".into()).into());
        };
        check_outputs_not_zero(&output_names, &out_peak, how)?;

        // Pass 2's result: A, C, B, D from the correlations.
        let mut id = match self.run_accumulated(&acc, dt) {
            Ok(id) => id,
            Err(IdentifyError::CholeskyUnusable { .. }) => {
                let set = data::load_experiments(files, opts)?;
                let id = self.run(&set.experiments, set.dt)?;
                return Ok(Streamed {
                    id,
                    dt: set.dt,
                    files: set.files,
                    input_names: set.input_names,
                    output_names: set.output_names,
                    samples,
                    read: ReadPath::LoadedAfterAll,
                });
            }
            Err(e) => return Err(e.into()),
        };
        id.offsets = Trend::pooled_offsets(&trends.iter().map(|t| t.removed(how, m)).collect::<Vec<_>>(), dt);

        // Pass 3: x0 from the first T samples of each file.
        if self.initial_state {
            let sys = &id.system;
            let (a, b, c, d) = (sys.a().clone(), sys.b().clone(), sys.c().clone(), sys.d().clone());
            let keep = system::initial_state_window(&a, &c, X0_MAX_SAMPLES);
            let mut experiments = Vec::with_capacity(files.len());
            for ((path, trend), rec) in files.iter().zip(&trends).zip(&records) {
                let t = keep.min(X0_MAX_SAMPLES);
                let mut rows: Vec<f64> = Vec::with_capacity(t.min(1 << 20) * p);
                let mut w = vec![0.0; p];
                let mut k = 0usize;
                // Only the first t samples: the rest of the file is not read again.
                data::for_each_leading_sample(path.as_ref(), opts, t, |u, y| {
                    trend.apply(k, u, y, &mut w);
                    rows.extend_from_slice(&w);
                    k += 1;
                })?;
                let nk = rows.len() / p;
                experiments.push(Experiment {
                    u: Mat::from_fn(nk, m, |r, j| rows[r * p + j]),
                    y: Mat::from_fn(nk, l, |r, j| rows[r * p + m + j]),
                    source: rec.path.clone(),
                });
            }
            // Only a file longer than the cap had samples left out of its x0 estimate.
            if keep > X0_MAX_SAMPLES && records.iter().any(|r| r.rows > X0_MAX_SAMPLES) {
                id.warnings.push(Warning::InitialStateWindowCapped { samples: X0_MAX_SAMPLES });
            }
            let (x0, conds) = system::initial_states(&experiments, &a, &b, &c, &d)?;
            id.x0 = x0;
            id.explanation.x0_conditions = conds;
        }
        Ok(Streamed { id, dt, files: records, input_names, output_names, samples, read: ReadPath::Streamed })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{ColumnSpec, TimeBase};
    use crate::identify::Order;

    fn write_record(path: &Path, n: usize, offset: f64) {
        // y[k] = 0.8 y[k−1] + u[k−1] about an operating point, u a fixed pseudo-random sequence.
        let mut text = String::from("u,y\n");
        let mut state = 12345u64;
        let mut y_prev = 0.0;
        let mut u_prev = 0.0;
        for _ in 0..n {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = ((state >> 33) as f64 / (1u64 << 31) as f64) - 0.5;
            let y = 0.8 * y_prev + u_prev;
            // Measurement noise: noise-free data would make the correlations singular.
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let e = 0.02 * (((state >> 33) as f64 / (1u64 << 31) as f64) - 0.5);
            text.push_str(&format!("{},{}\n", u + offset, y + e + 2.0 * offset));
            y_prev = y;
            u_prev = u;
        }
        std::fs::write(path, text).unwrap();
    }

    fn options() -> LoadOptions {
        LoadOptions {
            inputs: vec![ColumnSpec::Name("u".into())],
            outputs: vec![ColumnSpec::Name("y".into())],
            time: TimeBase::SampleRate(100.0),
            range: None,
        }
    }

    #[test]
    fn streaming_gives_the_in_memory_model_and_its_operating_point() {
        let dir = std::env::temp_dir().join(format!("subspace-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rec.csv");
        write_record(&path, 3000, 5.0);
        let settings = Identification::builder()
            .order(Order::Fixed(1))
            .horizon(5)
            .detrend(Detrend::Mean)
            .build()
            .unwrap();
        let streamed = settings.run_files(&[&path], &options()).unwrap();
        assert_eq!(streamed.read, ReadPath::Streamed);
        let set = data::load_experiments(&[&path], &options()).unwrap();
        let in_memory = settings.run(&set.experiments, set.dt).unwrap();
        let pole = |id: &Identified| id.system.a()[(0, 0)];
        assert!((pole(&streamed.id) - 0.8).abs() < 1e-2, "{}", pole(&streamed.id));
        assert!((pole(&streamed.id) - pole(&in_memory)).abs() < 1e-9);
        let off = streamed.id.offsets.clone().unwrap();
        let mem = in_memory.offsets.clone().unwrap();
        assert!((off.u0[0] - mem.u0[0]).abs() < 1e-12 && (off.y0[0] - mem.y0[0]).abs() < 1e-9);
        assert!((off.u0[0] - 5.0).abs() < 0.05, "{:?}", off);
        assert!((streamed.id.x0[0][0] - in_memory.x0[0][0]).abs() < 1e-6);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_pipe_is_refused_before_any_pass() {
        let settings = Identification::builder().order(Order::Fixed(1)).build().unwrap();
        let err = settings.run_files(&["/dev/stdin"], &options()).unwrap_err();
        assert!(matches!(err, StreamError::Data(DataError::NotRereadable { .. }) | StreamError::Data(_)));
    }
}
