//! The data options shared by `identify` and `validate`: columns, time base, range, detrending.

use crate::error::{CliError, CliResult};
use clap::{Args as ClapArgs, ValueEnum};
use std::path::PathBuf;
use subspace::data::{
    self, ColumnSpec, DataError, DataSet, Detrend, LoadOptions, SampleRange, TimeBase, Trend,
    parse_column_list,
};

/// How to detrend each channel of each experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DetrendArg {
    /// Use the samples as they are.
    None,
    /// Remove each channel's mean.
    Mean,
    /// Remove each channel's least-squares straight line.
    Linear,
}

impl From<DetrendArg> for Detrend {
    fn from(d: DetrendArg) -> Self {
        match d {
            DetrendArg::None => Detrend::None,
            DetrendArg::Mean => Detrend::Mean,
            DetrendArg::Linear => Detrend::Linear,
        }
    }
}

/// Data files and how to read them.
#[derive(Debug, ClapArgs)]
pub struct DataArgs {
    /// Input columns: header names or 1-based indices, comma-separated (`u` or `1,2`); required
    /// with data files.
    #[arg(long, value_name = "COLS", default_value = "", hide_default_value = true)]
    pub input: String,
    /// Output columns: header names or 1-based indices, comma-separated; required with data files.
    #[arg(long, value_name = "COLS", default_value = "", hide_default_value = true)]
    pub output: String,
    /// Sample rate in Hz, 1e-9 to 1e12 (default: from a column named t or time, else from the
    /// sidecar FILE.json that `hankel simulate` writes; a headerless file needs it).
    #[arg(long, value_name = "HZ", conflicts_with = "time_column")]
    pub fs: Option<f64>,
    /// The column of time stamps in seconds, checked for uniform sampling (default: a column named
    /// t or time, when there is one).
    #[arg(long, value_name = "NAME")]
    pub time_column: Option<String>,
    /// Keep samples A to B of every file: whole numbers, 1 <= A <= B <= the record's length
    /// (1-based, inclusive; default: all).
    #[arg(long, value_name = "A:B")]
    pub range: Option<String>,
    /// Detrending of every channel, per experiment.
    #[arg(long, value_enum, default_value = "none")]
    pub detrend: DetrendArg,
}

/// A data error is always the input's fault: it names the file, row or column.
pub fn data_err(e: DataError) -> CliError {
    CliError::input(e.to_string())
}

impl DataArgs {
    /// The load options these flags describe, and where the sample time comes from in words;
    /// bad flag values are input errors naming the flag. Without `--fs` or `--time-column` the
    /// sample time is read from the files (a `t`/`time` column, or the sidecar `FILE.json`).
    pub fn load_options(&self, files: &[PathBuf]) -> CliResult<(LoadOptions, String)> {
        for (flag, value) in [("--input", &self.input), ("--output", &self.output)] {
            if value.is_empty() {
                return Err(CliError::input(format!(
                    "{flag} COLS is required with data files: the columns by header name or 1-based index"
                )));
            }
        }
        let inputs = parse_column_list(&self.input).map_err(|e| CliError::input(format!("--input: {e}")))?;
        let outputs =
            parse_column_list(&self.output).map_err(|e| CliError::input(format!("--output: {e}")))?;
        let (time, source) = match (&self.fs, &self.time_column) {
            (Some(fs), None) => {
                // Bounded so that the sample time 1/fs is a normal, finite number.
                if !(fs.is_finite() && *fs > 0.0 && (1e-9..=1e12).contains(fs)) {
                    return Err(CliError::input(format!(
                        "--fs: expected a positive sample rate in Hz from 1e-9 to 1e12, got {}",
                        super::shown(*fs)
                    )));
                }
                (TimeBase::SampleRate(*fs), "--fs".to_string())
            }
            (None, Some(col)) => (
                TimeBase::TimeColumn(
                    col.parse::<ColumnSpec>().map_err(|e| CliError::input(format!("--time-column: {e}")))?,
                ),
                format!("the time column `{col}`"),
            ),
            (None, None) => inferred_time_base(files)?,
            (Some(_), Some(_)) => return Err(CliError::input("give either --fs or --time-column, not both")),
        };
        let range = match &self.range {
            None => None,
            Some(r) => Some(r.parse::<SampleRange>().map_err(|e| CliError::input(format!("--range: {e}")))?),
        };
        Ok((LoadOptions { inputs, outputs, time, range }, source))
    }

    /// Loads and detrends the files; also says where the sample time came from and returns the
    /// operating point detrending removed (`None` with `--detrend none`).
    pub fn load(&self, files: &[PathBuf]) -> CliResult<(DataSet, String, Option<lti::Offsets>)> {
        let (opts, time_source) = self.load_options(files)?;
        let mut set = data::load_experiments(files, &opts).map_err(data_err)?;
        let how: Detrend = self.detrend.into();
        let trends: Vec<Trend> = set.experiments.iter_mut().map(|e| data::detrend(e, how)).collect();
        let offsets = Trend::pooled_offsets(&trends, set.dt);
        Ok((set, time_source, offsets))
    }
}

/// The sample time read from the files themselves: every file must give the same one.
fn inferred_time_base(files: &[PathBuf]) -> CliResult<(TimeBase, String)> {
    let mut first: Option<data::InferredTimeBase> = None;
    for f in files {
        let found = data::infer_time_base(f).map_err(data_err)?;
        match &first {
            None => first = Some(found),
            Some(one) if one.time != found.time => {
                return Err(CliError::input(format!(
                    "{}: its sample time comes from {}, but that of {} from {}; give --fs HZ or --time-column NAME",
                    f.display(),
                    found.source,
                    files[0].display(),
                    one.source
                )));
            }
            Some(_) => {}
        }
    }
    let found = first.ok_or_else(|| CliError::input("no data files given"))?;
    Ok((found.time, found.source))
}
