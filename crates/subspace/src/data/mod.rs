//! Input/output data: experiments, loading from delimited text, detrending.
//!
//! An *experiment* is one record of `N` samples of `m` inputs `u[k]` and `l` outputs `y[k]`, taken
//! at a uniform sample time `dt`. Several experiments of the same system (several files) form a
//! [`DataSet`]; identification uses them together, but never joins the end of one to the start of
//! the next as if they were one record.
//!
//! ## Files
//!
//! Two kinds of delimited text are read ([`load_experiment`], [`for_each_sample`]):
//!
//! - CSV with a header row: columns are chosen by name (`--input u1,u2`) or by 1-based index. A
//!   header is detected when the first row that is not a comment has a field that is not a number.
//! - Headerless numeric text such as the DaISy `.dat` files: columns are chosen by 1-based index.
//!
//! The delimiter is found on the first row: a comma if it has one, else a semicolon if it has one,
//! else runs of spaces and tabs. Blank lines and lines starting with `#` or `%` are skipped. Fields
//! may be wrapped in double quotes as a spreadsheet writes them (RFC 4180: a quoted field may hold
//! the delimiter, `""` inside it is one quote; a field may not span lines), and a UTF-8 byte-order
//! mark at the start of the file is ignored. A line may have at most [`MAX_LINE_BYTES`] (1 MiB);
//! the file must be a regular file or a pipe (a folder or a device is refused before reading).
//!
//! The reader streams: it reads one line at a time and keeps only the selected columns, as `f64`,
//! so a long log costs the memory of its selected data and no more; [`for_each_sample`] keeps
//! nothing at all. The SHA-256 of the file's bytes is computed on the way, for provenance.
//!
//! ## Time base
//!
//! Either a sample rate (`--fs`), or a time column, which must be strictly increasing and uniform:
//! every step `t[k+1] − t[k]` within [`UNIFORM_SAMPLING_TOLERANCE`] (relative) of the median step.
//! The sample time is then `(t_last − t_first)/(N − 1)`, the least-squares slope's equal for a
//! uniform grid and less sensitive to the rounding of printed time stamps than one step.
//!
//! ## Detrending
//!
//! [`detrend`] removes from each channel its mean, or the least-squares straight line
//! `x̂[k] = a + b k` (`b = Σ(k − k̄)(x[k] − x̄) / Σ(k − k̄)²`, `a = x̄ − b k̄`), so the residual has zero
//! mean and is orthogonal to the time index. Subspace methods identify a linear model about an
//! operating point; offsets and drifts would otherwise appear as an extra slow mode.

mod detrend;
mod reader;
mod time_base;

use faer::Mat;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use thiserror::Error;

pub use detrend::{Trend, detrend};
pub use reader::{
    MAX_LINE_BYTES, ScanSummary, check_rereadable, for_each_leading_sample, for_each_sample, scan_samples,
};
pub use time_base::{InferredTimeBase, infer_time_base, sidecar_path};

/// One experiment: `N` samples of `m` inputs and `l` outputs, one row per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    /// Inputs, `N × m`.
    pub u: Mat<f64>,
    /// Outputs, `N × l`.
    pub y: Mat<f64>,
    /// Where the samples came from (file name and range), for messages and provenance.
    pub source: String,
}

impl Experiment {
    /// An experiment from its inputs (`N × m`) and outputs (`N × l`), one row per sample; `source`
    /// names it in messages.
    pub fn new(u: Mat<f64>, y: Mat<f64>, source: impl Into<String>) -> Self {
        Self { u, y, source: source.into() }
    }

    /// A single-input single-output experiment from two slices of samples (of equal length; the
    /// identification checks it).
    pub fn siso(u: &[f64], y: &[f64], source: impl Into<String>) -> Self {
        Self::new(Mat::from_fn(u.len(), 1, |k, _| u[k]), Mat::from_fn(y.len(), 1, |k, _| y[k]), source)
    }

    /// The number of samples `N`.
    pub fn n_samples(&self) -> usize {
        self.y.nrows()
    }
    /// The number of inputs `m`.
    pub fn n_inputs(&self) -> usize {
        self.u.ncols()
    }
    /// The number of outputs `l`.
    pub fn n_outputs(&self) -> usize {
        self.y.ncols()
    }
}

/// How the data were detrended before identification (recorded in the model's provenance).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Detrend {
    /// Used as they are.
    None,
    /// The mean of each channel removed, per experiment.
    Mean,
    /// A least-squares straight line removed from each channel, per experiment.
    Linear,
}

impl Detrend {
    /// The name used on the command line and in provenance: `none`, `mean` or `linear`.
    pub fn as_str(self) -> &'static str {
        match self {
            Detrend::None => "none",
            Detrend::Mean => "mean",
            Detrend::Linear => "linear",
        }
    }
}

impl FromStr for Detrend {
    type Err = DataError;
    fn from_str(s: &str) -> Result<Self, DataError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "none" => Ok(Detrend::None),
            "mean" => Ok(Detrend::Mean),
            "linear" => Ok(Detrend::Linear),
            _ => Err(DataError::InvalidDetrend(lti::input::quote(s))),
        }
    }
}

impl fmt::Display for Detrend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Relative tolerance of the uniform-sampling check of a time column: every step must lie within
/// 1 % of the median step (time stamps printed with few digits jitter by their rounding).
pub const UNIFORM_SAMPLING_TOLERANCE: f64 = 0.01;

/// Relative tolerance within which the sample times of several files count as equal.
pub const SAMPLE_TIME_TOLERANCE: f64 = 1e-3;

/// A column of a data file: by header name, or by 1-based index.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum ColumnSpec {
    /// The column whose header is this name.
    Name(String),
    /// The column at this 1-based position.
    Index(usize),
}

impl FromStr for ColumnSpec {
    type Err = DataError;
    /// `"3"` is the third column, anything else a header name (`"u1"`).
    fn from_str(s: &str) -> Result<Self, DataError> {
        let t = s.trim();
        if t.is_empty() {
            return Err(DataError::InvalidColumnSpec {
                text: lti::input::quote(s),
                reason: "a column name or 1-based index is empty".into(),
            });
        }
        if t.bytes().all(|b| b.is_ascii_digit()) {
            return match t.parse::<usize>() {
                Ok(0) => Err(DataError::InvalidColumnSpec {
                    text: lti::input::quote(s),
                    reason: "column indices are 1-based; the first column is 1".into(),
                }),
                Ok(i) => Ok(ColumnSpec::Index(i)),
                Err(_) => Err(DataError::InvalidColumnSpec {
                    text: lti::input::quote(s),
                    reason: "the column index is too large".into(),
                }),
            };
        }
        Ok(ColumnSpec::Name(t.to_string()))
    }
}

impl fmt::Display for ColumnSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ColumnSpec::Name(n) => write!(f, "`{n}`"),
            ColumnSpec::Index(i) => write!(f, "column {i}"),
        }
    }
}

/// Parses a comma-separated list of columns, `"u1,u2"` or `"2,3,4"` (names and indices may mix).
pub fn parse_column_list(s: &str) -> Result<Vec<ColumnSpec>, DataError> {
    if s.trim().is_empty() {
        return Err(DataError::InvalidColumnSpec {
            text: lti::input::quote(s),
            reason: "the column list is empty".into(),
        });
    }
    s.split(',').map(ColumnSpec::from_str).collect()
}

/// Where the sample time comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum TimeBase {
    /// A known sample rate in Hz (`--fs`); `dt = 1/fs`.
    SampleRate(f64),
    /// A column of time stamps in seconds, checked for uniform sampling.
    TimeColumn(ColumnSpec),
}

/// A 1-based, inclusive range of samples `first:last` (sample 1 is the first data row).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleRange {
    /// First sample kept, 1-based.
    pub first: usize,
    /// Last sample kept, 1-based, inclusive.
    pub last: usize,
}

impl SampleRange {
    /// The number of samples in the range.
    pub fn len(&self) -> usize {
        self.last - self.first + 1
    }
    /// Never true (a range holds at least one sample); for clippy's sake.
    pub fn is_empty(&self) -> bool {
        false
    }
    fn contains(&self, k: usize) -> bool {
        (self.first..=self.last).contains(&k)
    }
}

impl FromStr for SampleRange {
    type Err = DataError;
    /// `"A:B"`, 1-based and inclusive, `1 ≤ A ≤ B`.
    fn from_str(s: &str) -> Result<Self, DataError> {
        let bad =
            |reason: &str| DataError::InvalidRange { text: lti::input::quote(s), reason: reason.to_string() };
        let (a, b) = s.split_once(':').ok_or_else(|| bad("expected FIRST:LAST, e.g. 1:900"))?;
        let first: usize = a.trim().parse().map_err(|_| bad("FIRST is not a whole number"))?;
        let last: usize = b.trim().parse().map_err(|_| bad("LAST is not a whole number"))?;
        if first == 0 {
            return Err(bad("samples are numbered from 1"));
        }
        if last < first {
            return Err(bad("LAST is before FIRST"));
        }
        Ok(SampleRange { first, last })
    }
}

impl fmt::Display for SampleRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.first, self.last)
    }
}

/// What to read from a data file.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadOptions {
    /// Input columns (may be empty for output-only data).
    pub inputs: Vec<ColumnSpec>,
    /// Output columns (at least one).
    pub outputs: Vec<ColumnSpec>,
    /// Sample rate or time column.
    pub time: TimeBase,
    /// Samples to keep, 1-based inclusive; `None` keeps all.
    pub range: Option<SampleRange>,
}

/// A file that was read: its path, the SHA-256 of its bytes (lower-case hex) and its number of data
/// rows (samples in the whole file, whatever range was kept; header and comments not counted).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileRecord {
    /// The path as given.
    pub path: String,
    /// SHA-256 of the file's bytes, lower-case hex.
    pub sha256: String,
    /// Data rows in the file.
    pub rows: usize,
}

/// The result of checking a time column for uniform sampling.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeCheck {
    /// The largest `|t[k+1] − t[k] − h|` over the kept samples, in seconds, where `h` is the
    /// reference step (the median step for [`load_experiment`], the mean step for [`scan_samples`]).
    pub worst_deviation_s: f64,
    /// `worst_deviation_s / h`.
    pub worst_relative: f64,
    /// The reference step `h` in seconds.
    pub reference_step_s: f64,
    /// The file line (1-based) of the sample that ends the worst step.
    pub worst_row: usize,
}

/// One file read into memory.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedExperiment {
    /// The samples.
    pub experiment: Experiment,
    /// Sample time in seconds.
    pub dt: f64,
    /// The file.
    pub file: FileRecord,
    /// The uniform-sampling check, when the time base was a time column.
    pub time_check: Option<TimeCheck>,
    /// Names of the input columns (header names, or `col3` for column 3 of a headerless file).
    pub input_names: Vec<String>,
    /// Names of the output columns.
    pub output_names: Vec<String>,
}

/// Several experiments of one system (one per file), with a common sample time.
#[derive(Clone, Debug, PartialEq)]
pub struct DataSet {
    /// One experiment per file, in the order given.
    pub experiments: Vec<Experiment>,
    /// The common sample time in seconds (that of the first file).
    pub dt: f64,
    /// The files, in the order given.
    pub files: Vec<FileRecord>,
    /// Input names (from the first file).
    pub input_names: Vec<String>,
    /// Output names (from the first file).
    pub output_names: Vec<String>,
}

/// Reads one file into an [`Experiment`]. See the module documentation for the formats.
pub fn load_experiment(path: &Path, opts: &LoadOptions) -> Result<LoadedExperiment, DataError> {
    reader::load(path, opts)
}

/// Reads several files, one experiment each. Their sample times must agree within
/// [`SAMPLE_TIME_TOLERANCE`] (relative) and their column names must agree.
pub fn load_experiments<P: AsRef<Path>>(paths: &[P], opts: &LoadOptions) -> Result<DataSet, DataError> {
    if paths.is_empty() {
        return Err(DataError::NoFiles);
    }
    let mut set: Option<DataSet> = None;
    for p in paths {
        let loaded = load_experiment(p.as_ref(), opts)?;
        match &mut set {
            None => {
                set = Some(DataSet {
                    experiments: vec![loaded.experiment],
                    dt: loaded.dt,
                    files: vec![loaded.file],
                    input_names: loaded.input_names,
                    output_names: loaded.output_names,
                })
            }
            Some(s) => {
                if (loaded.dt - s.dt).abs() > SAMPLE_TIME_TOLERANCE * s.dt {
                    return Err(DataError::SampleTimesDiffer {
                        first_file: s.files[0].path.clone(),
                        first_dt: s.dt,
                        file: loaded.file.path,
                        dt: loaded.dt,
                    });
                }
                let names = s.input_names.iter().chain(&s.output_names);
                let new_names = loaded.input_names.iter().chain(&loaded.output_names);
                if let Some((a, b)) = names.zip(new_names).find(|(a, b)| a != b) {
                    return Err(DataError::NamesDiffer {
                        first_file: s.files[0].path.clone(),
                        first_name: a.clone(),
                        file: loaded.file.path,
                        name: b.clone(),
                    });
                }
                s.experiments.push(loaded.experiment);
                s.files.push(loaded.file);
            }
        }
    }
    Ok(set.expect("at least one file was read"))
}

/// Everything that can be wrong with a data file or the options to read it.
// The variants' fields are what their `#[error]` messages name; a doc line each would repeat them.
#[allow(missing_docs)]
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DataError {
    /// The file cannot be opened or read.
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    /// A folder, a device or a socket given as a data file.
    #[error("{file}: {what}")]
    NotAFile { file: String, what: String },
    /// A line longer than [`MAX_LINE_BYTES`].
    #[error(
        "{file}, row {row}: the line is longer than {limit} bytes, the most a data row may have (is this a text data file?)"
    )]
    LineTooLong { file: String, row: usize, limit: usize },
    /// A pipe whose sample time would have to be looked for in its header.
    #[error(
        "{file}: a pipe, which cannot be searched for a time column without consuming it; give --fs HZ or --time-column NAME"
    )]
    PipeTimeBase { file: String },
    /// A pipe given where the file is read in several passes.
    #[error(
        "{file}: a pipe can be read only once, but streaming reads the file in several passes; give a regular file, or read it into memory once (without --stream)"
    )]
    NotRereadable { file: String },
    /// A line that is not UTF-8 text.
    #[error("{file}, row {row}: not UTF-8 text")]
    NotText { file: String, row: usize },
    /// No rows at all (only blank or comment lines).
    #[error("{file}: the file is empty (no data rows)")]
    Empty { file: String },
    /// A header row and no data.
    #[error("{file}: the file has a header row but no data rows")]
    HeaderOnly { file: String },
    /// A row with a different number of fields than the first.
    #[error("{file}, row {row}: {found} fields, expected {expected} like the first row")]
    Ragged { file: String, row: usize, found: usize, expected: usize },
    /// A cell that is not a number.
    #[error("{file}, row {row}, column {column}: `{text}` is not a number")]
    Unparsable { file: String, row: usize, column: String, text: String },
    /// A NaN or infinite cell.
    #[error("{file}, row {row}, column {column}: {what} is not a valid sample")]
    NotFinite { file: String, row: usize, column: String, what: &'static str },
    /// Two header columns with the same name.
    #[error("{file}: the header names `{name}` twice (columns {first} and {second}); names must be unique")]
    DuplicateColumn { file: String, name: String, first: usize, second: usize },
    /// A column name the header does not have.
    #[error("{file}: no column named `{name}`; the columns are {available}")]
    UnknownColumn { file: String, name: String, available: String },
    /// A column name asked of a file without header.
    #[error(
        "{file}: no column named `{name}`: the file has no header row, choose columns by 1-based index (it has {columns} columns)"
    )]
    NoHeader { file: String, name: String, columns: usize },
    /// A 1-based column index past the last column.
    #[error("{file}: column {index} is out of range: the file has {columns} columns")]
    IndexOutOfRange { file: String, index: usize, columns: usize },
    /// The same column used twice.
    #[error("{file}: column {column} is used as {first} and as {second}; each column may be used once")]
    ColumnReused { file: String, column: String, first: &'static str, second: &'static str },
    /// No output columns chosen.
    #[error("no output columns given: at least one output is needed")]
    NoOutputs,
    /// A column list or column that cannot be parsed.
    #[error("invalid column `{text}`: {reason}")]
    InvalidColumnSpec { text: String, reason: String },
    /// A sample range that cannot be parsed.
    #[error("invalid sample range `{text}`: {reason}")]
    InvalidRange { text: String, reason: String },
    /// A detrend name that is not `none`, `mean` or `linear`.
    #[error("invalid detrend `{0}`: expected none, mean or linear")]
    InvalidDetrend(String),
    /// `--fs` not a positive finite number.
    #[error("the sample rate must be a positive finite number of Hz, got {0}")]
    InvalidSampleRate(f64),
    /// A range past the end of the record.
    #[error("{file}: the range {first}:{last} is outside the record, which has {samples} samples")]
    RangeOutside { file: String, first: usize, last: usize, samples: usize },
    /// A time column that does not increase.
    #[error(
        "{file}, row {row}, column {column}: time {value} s is not after the previous {previous} s; time must increase"
    )]
    TimeNotIncreasing { file: String, row: usize, column: String, value: f64, previous: f64 },
    /// A time column whose steps are not uniform.
    #[error(
        "{file}, row {row}, column {column}: sampling is not uniform: a step of {step} s deviates {percent:.3} % from the {reference_name} step {reference} s (tolerance {tolerance_percent} %)"
    )]
    TimeNotUniform {
        file: String,
        row: usize,
        column: String,
        step: f64,
        reference: f64,
        reference_name: &'static str,
        percent: f64,
        tolerance_percent: f64,
    },
    /// A time column needs two samples to give a sample time.
    #[error(
        "{file}: a time column needs at least 2 samples to give the sample time, the record has {samples}"
    )]
    TooFewSamples { file: String, samples: usize },
    /// Files with different sample times.
    #[error(
        "{file} has sample time {dt} s, but {first_file} has {first_dt} s; experiments must share one sample time"
    )]
    SampleTimesDiffer { first_file: String, first_dt: f64, file: String, dt: f64 },
    /// Files whose selected columns have different names.
    #[error(
        "{file} has column `{name}` where {first_file} has `{first_name}`; experiments must have the same channels"
    )]
    NamesDiffer { first_file: String, first_name: String, file: String, name: String },
    /// `load_experiments` with no files.
    #[error("no data files given")]
    NoFiles,
    /// Neither a time column nor a sidecar gives the sample time.
    #[error(
        "{file}: the sample time is unknown: the file has no column named `t` or `time` and no sidecar {file}.json \
         stating `fs_hz` or `dt`; give --fs HZ or --time-column NAME"
    )]
    UnknownSampleTime { file: String },
    /// A sidecar that cannot be used.
    #[error("{file}: {message}")]
    Sidecar { file: String, message: String },
    /// The file's sidecar was written for another log (its `csv_bytes` / `csv_sha256` differ), so
    /// its sample time was ignored; no other source gives one.
    #[error(
        "{file}: the sample time is unknown: the sidecar {sidecar} belongs to another log ({why}) and was \
         ignored; give --fs HZ or --time-column NAME"
    )]
    SidecarMismatch { file: String, sidecar: String, why: String },
}

fn display_path(path: &Path) -> String {
    PathBuf::from(path).display().to_string()
}

#[cfg(test)]
mod tests;
