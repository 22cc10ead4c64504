//! The data options shared by `identify` and `validate`: columns, time base, range, detrending.

use crate::error::{CliError, CliResult};
use clap::{Args as ClapArgs, ValueEnum};
use std::path::PathBuf;
use subspace::data::{
    self, ColumnSpec, DataError, DataSet, Detrend, LoadOptions, SampleRange, TimeBase, parse_column_list,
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
    /// Input columns: header names or 1-based indices, comma-separated (`u` or `1,2`).
    #[arg(long, value_name = "COLS")]
    pub input: String,
    /// Output columns: header names or 1-based indices, comma-separated.
    #[arg(long, value_name = "COLS")]
    pub output: String,
    /// Sample rate in Hz (instead of a time column).
    #[arg(long, value_name = "HZ", conflicts_with = "time_column")]
    pub fs: Option<f64>,
    /// The column of time stamps in seconds (checked for uniform sampling).
    #[arg(long, value_name = "NAME")]
    pub time_column: Option<String>,
    /// Keep samples A to B (1-based, inclusive) of every file.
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
    /// The load options these flags describe; bad flag values are input errors naming the flag.
    pub fn load_options(&self) -> CliResult<LoadOptions> {
        let inputs = parse_column_list(&self.input).map_err(|e| CliError::input(format!("--input: {e}")))?;
        let outputs =
            parse_column_list(&self.output).map_err(|e| CliError::input(format!("--output: {e}")))?;
        let time = match (&self.fs, &self.time_column) {
            (Some(fs), None) => {
                if !(fs.is_finite() && *fs > 0.0) {
                    return Err(CliError::input(format!(
                        "--fs: expected a positive sample rate in Hz, got {fs}"
                    )));
                }
                TimeBase::SampleRate(*fs)
            }
            (None, Some(col)) => TimeBase::TimeColumn(
                col.parse::<ColumnSpec>().map_err(|e| CliError::input(format!("--time-column: {e}")))?,
            ),
            (None, None) => {
                return Err(CliError::input(
                    "the sample time is unknown: give --fs HZ or --time-column NAME",
                ));
            }
            (Some(_), Some(_)) => return Err(CliError::input("give either --fs or --time-column, not both")),
        };
        let range = match &self.range {
            None => None,
            Some(r) => Some(r.parse::<SampleRange>().map_err(|e| CliError::input(format!("--range: {e}")))?),
        };
        Ok(LoadOptions { inputs, outputs, time, range })
    }

    /// Loads and detrends the files.
    pub fn load(&self, files: &[PathBuf]) -> CliResult<DataSet> {
        let opts = self.load_options()?;
        let mut set = data::load_experiments(files, &opts).map_err(data_err)?;
        let how: Detrend = self.detrend.into();
        for e in &mut set.experiments {
            data::detrend(e, how);
        }
        Ok(set)
    }
}
