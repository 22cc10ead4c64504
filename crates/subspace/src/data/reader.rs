//! The streaming reader of delimited text: one line at a time, selected columns only.

use super::{
    ColumnSpec, DataError, Experiment, FileRecord, LoadOptions, LoadedExperiment, SampleRange, TimeBase,
    TimeCheck, UNIFORM_SAMPLING_TOLERANCE, display_path,
};
use faer::Mat;
use lti::input::quote;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Delimiter {
    Comma,
    Semicolon,
    Whitespace,
}

impl Delimiter {
    /// A comma if the line has one outside double quotes, else a semicolon if it has one, else
    /// whitespace.
    pub(super) fn detect(line: &str) -> Self {
        let mut quoted = false;
        let (mut comma, mut semicolon) = (false, false);
        for c in line.bytes() {
            match c {
                b'"' => quoted = !quoted,
                b',' if !quoted => comma = true,
                b';' if !quoted => semicolon = true,
                _ => {}
            }
        }
        if comma {
            Delimiter::Comma
        } else if semicolon {
            Delimiter::Semicolon
        } else {
            Delimiter::Whitespace
        }
    }
}

/// Splits `line` into field byte ranges, as a spreadsheet writes them (RFC 4180): fields are
/// trimmed of spaces and tabs; a field that starts with `"` runs to the next `"` not doubled, so it
/// may hold the delimiter, and its range is what is between the quotes (a doubled `""` inside is
/// one quote: see [`unescape`]). A quote left open runs to the end of the line (fields spanning
/// lines are not supported). With whitespace as the delimiter, runs of spaces and tabs separate.
pub(super) fn split_fields(line: &str, delim: Delimiter, out: &mut Vec<(usize, usize)>) {
    out.clear();
    let b = line.as_bytes();
    let n = b.len();
    let is_space = |c: u8| c == b' ' || c == b'\t';
    let is_delim = |c: u8| match delim {
        Delimiter::Comma => c == b',',
        Delimiter::Semicolon => c == b';',
        Delimiter::Whitespace => is_space(c),
    };
    let mut i = 0;
    loop {
        while i < n && is_space(b[i]) {
            i += 1;
        }
        if delim == Delimiter::Whitespace && i == n {
            break;
        }
        if i < n && b[i] == b'"' {
            let first = i + 1;
            let mut j = first;
            while j < n {
                if b[j] == b'"' {
                    if j + 1 < n && b[j + 1] == b'"' {
                        j += 2;
                        continue;
                    }
                    break;
                }
                j += 1;
            }
            out.push((first, j.min(n)));
            i = (j + 1).min(n);
            // Anything between the closing quote and the delimiter is not part of the field.
            while i < n && !is_delim(b[i]) {
                i += 1;
            }
        } else {
            let first = i;
            while i < n && !is_delim(b[i]) {
                i += 1;
            }
            let mut last = i;
            while last > first && is_space(b[last - 1]) {
                last -= 1;
            }
            out.push((first, last));
        }
        if i >= n {
            break;
        }
        i += 1; // the delimiter
        if delim != Delimiter::Whitespace && i == n {
            out.push((n, n));
            break;
        }
    }
    // A trailing delimiter ("1,2,") does not make an extra, empty column.
    if delim != Delimiter::Whitespace && out.len() > 1 && out.last().is_some_and(|&(a, b)| a == b) {
        out.pop();
    }
}

/// A field's text as a spreadsheet meant it: a doubled quote `""` inside a quoted field is one `"`.
pub(super) fn unescape(field: &str) -> String {
    if field.contains("\"\"") { field.replace("\"\"", "\"") } else { field.to_string() }
}

/// The longest line a data file may have: 1 MiB, room for thousands of columns; a longer "line"
/// (a binary file, `/dev/zero`, a sparse file) is refused after reading that much, not held whole.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Reads one line (with its `\n`) into `buf`, at most [`MAX_LINE_BYTES`] bytes: `Ok(false)` at
/// the end of the file, `Err(None)` for a longer line.
fn read_line_bounded<R: BufRead>(reader: &mut R, buf: &mut Vec<u8>) -> Result<bool, Option<std::io::Error>> {
    buf.clear();
    loop {
        let chunk = match reader.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Some(e)),
        };
        if chunk.is_empty() {
            return Ok(!buf.is_empty());
        }
        let (take, done) = match chunk.iter().position(|&c| c == b'\n') {
            Some(k) => (k + 1, true),
            None => (chunk.len(), false),
        };
        if buf.len() + take > MAX_LINE_BYTES + 1 {
            return Err(None);
        }
        buf.extend_from_slice(&chunk[..take]);
        reader.consume(take);
        if done {
            return Ok(true);
        }
    }
}

/// Refuses, without reading it, a path that streaming cannot read in several passes: a pipe (or
/// anything but a regular file) can be read once only.
pub fn check_rereadable(path: &Path) -> Result<(), DataError> {
    let file = display_path(path);
    let meta =
        std::fs::metadata(path).map_err(|e| DataError::Io { file: file.clone(), message: e.to_string() })?;
    if meta.is_file() {
        return Ok(());
    }
    Err(DataError::NotRereadable { file })
}

/// The most header names an error lists.
const LISTED_COLUMNS: usize = 20;

/// The header's names for an error: each quoted, at most [`LISTED_COLUMNS`] of them.
fn list_columns(header: &[String]) -> String {
    let mut names: Vec<String> =
        header.iter().take(LISTED_COLUMNS).map(|s| format!("`{}`", quote(s))).collect();
    if header.len() > LISTED_COLUMNS {
        names.push(format!("… ({} columns)", header.len()));
    }
    names.join(", ")
}

/// The columns chosen, resolved to 0-based positions.
struct Selection {
    inputs: Vec<usize>,
    outputs: Vec<usize>,
    time: Option<usize>,
    /// For messages: `` `name` `` with a header, the 1-based index without.
    labels: Vec<String>,
    /// For models: the header name, or `colK`.
    names: Vec<String>,
}

fn resolve(
    file: &str,
    header: Option<&[String]>,
    ncols: usize,
    opts: &LoadOptions,
) -> Result<Selection, DataError> {
    let mut positions: HashMap<&str, usize> = HashMap::new();
    if let Some(h) = header {
        for (j, name) in h.iter().enumerate() {
            if let Some(&first) = positions.get(name.as_str()) {
                return Err(DataError::DuplicateColumn {
                    file: file.into(),
                    name: quote(name),
                    first: first + 1,
                    second: j + 1,
                });
            }
            positions.insert(name, j);
        }
    }
    let find = |spec: &ColumnSpec| -> Result<usize, DataError> {
        match spec {
            ColumnSpec::Index(i) => {
                if *i == 0 || *i > ncols {
                    Err(DataError::IndexOutOfRange { file: file.into(), index: *i, columns: ncols })
                } else {
                    Ok(i - 1)
                }
            }
            ColumnSpec::Name(n) => match header {
                None => Err(DataError::NoHeader { file: file.into(), name: quote(n), columns: ncols }),
                Some(h) => positions.get(n.as_str()).copied().ok_or_else(|| DataError::UnknownColumn {
                    file: file.into(),
                    name: quote(n),
                    available: list_columns(h),
                }),
            },
        }
    };
    let labels: Vec<String> = (0..ncols)
        .map(|j| match header {
            Some(h) => format!("`{}`", quote(&h[j])),
            None => (j + 1).to_string(),
        })
        .collect();
    let names: Vec<String> = (0..ncols)
        .map(|j| match header {
            Some(h) => h[j].clone(),
            None => format!("col{}", j + 1),
        })
        .collect();
    let inputs = opts.inputs.iter().map(find).collect::<Result<Vec<_>, _>>()?;
    let outputs = opts.outputs.iter().map(find).collect::<Result<Vec<_>, _>>()?;
    let time = match &opts.time {
        TimeBase::TimeColumn(spec) => Some(find(spec)?),
        TimeBase::SampleRate(_) => None,
    };
    // Each column at most once: an input that is also an output (or the time) is a mistake.
    let mut used: HashMap<usize, &'static str> = HashMap::new();
    let roles = inputs
        .iter()
        .map(|&j| (j, "an input"))
        .chain(outputs.iter().map(|&j| (j, "an output")))
        .chain(time.iter().map(|&j| (j, "the time column")));
    for (j, role) in roles {
        if let Some(first) = used.insert(j, role) {
            return Err(DataError::ColumnReused {
                file: file.into(),
                column: labels[j].clone(),
                first,
                second: role,
            });
        }
    }
    Ok(Selection { inputs, outputs, time, labels, names })
}

/// What one pass over a file found, besides the samples it handed out.
pub(super) struct PassSummary {
    pub file: FileRecord,
    pub kept: usize,
    pub input_names: Vec<String>,
    pub output_names: Vec<String>,
    pub time_label: Option<String>,
}

/// One pass over the file: calls `on_sample(u, y, t, line)` for each kept sample, in order.
fn pass<F>(path: &Path, opts: &LoadOptions, on_sample: F) -> Result<PassSummary, DataError>
where
    F: FnMut(&[f64], &[f64], Option<f64>, usize) -> Result<(), DataError>,
{
    pass_until(path, opts, usize::MAX, on_sample)
}

/// [`pass`] that stops after `stop_after` kept samples; a pass stopped early skips the checks of
/// the whole file (the range's end) and its summary's hash and row count cover only what it read.
fn pass_until<F>(
    path: &Path,
    opts: &LoadOptions,
    stop_after: usize,
    mut on_sample: F,
) -> Result<PassSummary, DataError>
where
    F: FnMut(&[f64], &[f64], Option<f64>, usize) -> Result<(), DataError>,
{
    let file = display_path(path);
    if opts.outputs.is_empty() {
        return Err(DataError::NoOutputs);
    }
    if let TimeBase::SampleRate(fs) = opts.time
        && !(fs.is_finite() && fs > 0.0)
    {
        return Err(DataError::InvalidSampleRate(fs));
    }
    let io_err = |e: std::io::Error| DataError::Io { file: file.clone(), message: e.to_string() };
    let opened = File::open(path).map_err(io_err)?;
    lti::input::check_input_kind(&opened)
        .map_err(|e| DataError::NotAFile { file: file.clone(), what: e.to_string() })?;
    let mut reader = BufReader::with_capacity(1 << 16, opened);
    let mut hasher = Sha256::new();
    let mut buf: Vec<u8> = Vec::with_capacity(256);
    let mut ranges: Vec<(usize, usize)> = Vec::new();
    let mut line_no = 0usize;
    let mut delim = None;
    let mut header_seen = false;
    let mut ncols = 0usize;
    let mut sel: Option<Selection> = None;
    let mut rows = 0usize;
    let mut kept = 0usize;
    let mut urow: Vec<f64> = Vec::new();
    let mut yrow: Vec<f64> = Vec::new();
    let range = opts.range.unwrap_or(SampleRange { first: 1, last: usize::MAX });
    let mut prev_t: Option<f64> = None;
    loop {
        match read_line_bounded(&mut reader, &mut buf) {
            Ok(true) => {}
            Ok(false) => break,
            Err(Some(e)) => return Err(io_err(e)),
            Err(None) => {
                return Err(DataError::LineTooLong { file, row: line_no + 1, limit: MAX_LINE_BYTES });
            }
        }
        hasher.update(&buf);
        line_no += 1;
        let text =
            std::str::from_utf8(&buf).map_err(|_| DataError::NotText { file: file.clone(), row: line_no })?;
        // A spreadsheet's UTF-8 byte-order mark is no part of the first header name.
        let text = if line_no == 1 { text.strip_prefix('\u{feff}').unwrap_or(text) } else { text };
        let line = text.trim_matches(|c: char| c.is_ascii_whitespace());
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') {
            continue;
        }
        let d = *delim.get_or_insert_with(|| Delimiter::detect(line));
        split_fields(line, d, &mut ranges);
        let field = |k: usize| -> &str { &line[ranges[k].0..ranges[k].1] };
        if sel.is_none() {
            ncols = ranges.len();
            let is_header = (0..ncols).any(|k| field(k).parse::<f64>().is_err());
            let header: Option<Vec<String>> =
                is_header.then(|| (0..ncols).map(|k| unescape(field(k))).collect());
            let s = resolve(&file, header.as_deref(), ncols, opts)?;
            urow = vec![0.0; s.inputs.len()];
            yrow = vec![0.0; s.outputs.len()];
            sel = Some(s);
            if is_header {
                header_seen = true;
                continue;
            }
        }
        let s = sel.as_ref().expect("selection resolved on the first row");
        if ranges.len() != ncols {
            return Err(DataError::Ragged {
                file: file.clone(),
                row: line_no,
                found: ranges.len(),
                expected: ncols,
            });
        }
        rows += 1;
        if !range.contains(rows) {
            continue;
        }
        let cell = |j: usize| -> Result<f64, DataError> {
            let t = field(j);
            let v: f64 = t.parse().map_err(|_| DataError::Unparsable {
                file: file.clone(),
                row: line_no,
                column: s.labels[j].clone(),
                text: quote(t),
            })?;
            if !v.is_finite() {
                let what = if v.is_nan() {
                    "NaN"
                } else if v > 0.0 {
                    "Inf"
                } else {
                    "-Inf"
                };
                return Err(DataError::NotFinite {
                    file: file.clone(),
                    row: line_no,
                    column: s.labels[j].clone(),
                    what,
                });
            }
            Ok(v)
        };
        for (slot, &j) in urow.iter_mut().zip(&s.inputs) {
            *slot = cell(j)?;
        }
        for (slot, &j) in yrow.iter_mut().zip(&s.outputs) {
            *slot = cell(j)?;
        }
        let t = match s.time {
            Some(j) => {
                let t = cell(j)?;
                if let Some(p) = prev_t
                    && t <= p
                {
                    return Err(DataError::TimeNotIncreasing {
                        file: file.clone(),
                        row: line_no,
                        column: s.labels[j].clone(),
                        value: t,
                        previous: p,
                    });
                }
                prev_t = Some(t);
                Some(t)
            }
            None => None,
        };
        kept += 1;
        on_sample(&urow, &yrow, t, line_no)?;
        if kept >= stop_after {
            break;
        }
    }
    let Some(s) = sel else {
        return Err(DataError::Empty { file });
    };
    if rows == 0 {
        return Err(if header_seen { DataError::HeaderOnly { file } } else { DataError::Empty { file } });
    }
    if let Some(r) = opts.range
        && r.last > rows
        && kept < stop_after
    {
        return Err(DataError::RangeOutside { file, first: r.first, last: r.last, samples: rows });
    }
    let sha256 = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect::<String>();
    Ok(PassSummary {
        file: FileRecord { path: file, sha256, rows },
        kept,
        input_names: s.inputs.iter().map(|&j| s.names[j].clone()).collect(),
        output_names: s.outputs.iter().map(|&j| s.names[j].clone()).collect(),
        time_label: s.time.map(|j| s.labels[j].clone()),
    })
}

fn sample_time_from_rate(opts: &LoadOptions) -> Option<f64> {
    match opts.time {
        TimeBase::SampleRate(fs) => Some(1.0 / fs),
        TimeBase::TimeColumn(_) => None,
    }
}

pub(super) fn load(path: &Path, opts: &LoadOptions) -> Result<LoadedExperiment, DataError> {
    let (m, l) = (opts.inputs.len(), opts.outputs.len());
    let mut ucols: Vec<Vec<f64>> = vec![Vec::new(); m];
    let mut ycols: Vec<Vec<f64>> = vec![Vec::new(); l];
    let mut times: Vec<f64> = Vec::new();
    let mut line_runs: Vec<(usize, usize)> = Vec::new();
    let summary = pass(path, opts, |u, y, t, line| {
        for (c, &v) in ucols.iter_mut().zip(u) {
            c.push(v);
        }
        for (c, &v) in ycols.iter_mut().zip(y) {
            c.push(v);
        }
        if let Some(t) = t {
            // Remember the file line of each sample as runs of constant `line − sample`.
            let offset = line - times.len();
            if line_runs.last().is_none_or(|&(_, o)| o != offset) {
                line_runs.push((times.len(), offset));
            }
            times.push(t);
        }
        Ok(())
    })?;
    let n = summary.kept;
    let file = summary.file.path.clone();
    let (dt, time_check) = match sample_time_from_rate(opts) {
        Some(dt) => (dt, None),
        None => {
            let label = summary.time_label.clone().unwrap_or_default();
            let line_of = |k: usize| {
                let run = line_runs.partition_point(|&(start, _)| start <= k) - 1;
                line_runs[run].1 + k
            };
            let check = check_uniform_median(&file, &label, &times, line_of)?;
            ((times[n - 1] - times[0]) / (n - 1) as f64, Some(check))
        }
    };
    drop(times);
    let u = columns_into_mat(n, ucols);
    let y = columns_into_mat(n, ycols);
    let source = match opts.range {
        Some(r) => format!("{file}[{r}]"),
        None => file,
    };
    Ok(LoadedExperiment {
        experiment: Experiment { u, y, source },
        dt,
        file: summary.file,
        time_check,
        input_names: summary.input_names,
        output_names: summary.output_names,
    })
}

/// Moves columns into a matrix, freeing each column once copied. The matrix's storage is reserved
/// untouched and written a column at a time, so the peak memory stays near one copy of the data
/// (plus one column) rather than two.
fn columns_into_mat(n: usize, columns: Vec<Vec<f64>>) -> Mat<f64> {
    let mut x = Mat::with_capacity(n, columns.len());
    x.resize_with(n, 0, |_, _| 0.0);
    for (j, c) in columns.into_iter().enumerate() {
        x.resize_with(n, j + 1, |i, _| c[i]);
    }
    x
}

/// Uniformity against the median step; `times` strictly increasing (checked while reading),
/// `line_of(k)` the file line of sample `k` (0-based).
fn check_uniform_median(
    file: &str,
    label: &str,
    times: &[f64],
    line_of: impl Fn(usize) -> usize,
) -> Result<TimeCheck, DataError> {
    if times.len() < 2 {
        return Err(DataError::TooFewSamples { file: file.into(), samples: times.len() });
    }
    let step = |k: usize| times[k + 1] - times[k];
    let median = {
        let mut steps: Vec<f64> = (0..times.len() - 1).map(step).collect();
        let mid = steps.len() / 2;
        *steps.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    let (k, dev) = (0..times.len() - 1)
        .map(|k| (k, (step(k) - median).abs()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one step");
    let check = TimeCheck {
        worst_deviation_s: dev,
        worst_relative: dev / median,
        reference_step_s: median,
        worst_row: line_of(k + 1),
    };
    if check.worst_relative > UNIFORM_SAMPLING_TOLERANCE {
        return Err(DataError::TimeNotUniform {
            file: file.into(),
            row: check.worst_row,
            column: label.into(),
            step: step(k),
            reference: median,
            reference_name: "median",
            percent: 100.0 * check.worst_relative,
            tolerance_percent: 100.0 * UNIFORM_SAMPLING_TOLERANCE,
        });
    }
    Ok(check)
}

/// What [`scan_samples`] found: the file, the sample time and the columns' names.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanSummary {
    /// The file.
    pub file: FileRecord,
    /// Samples handed to the callback (the range's length, or all rows).
    pub samples: usize,
    /// Sample time in seconds.
    pub dt: f64,
    /// The uniform-sampling check (against the mean step), when the time base was a time column.
    pub time_check: Option<TimeCheck>,
    /// Input names.
    pub input_names: Vec<String>,
    /// Output names.
    pub output_names: Vec<String>,
}

/// Reads a file in one pass without storing it, calling `f(u_row, y_row)` for each kept sample.
///
/// The same checks as [`super::load_experiment`]; since no sample is stored, the uniform-sampling
/// check compares each step with the mean step `(t_last − t_first)/(N − 1)` instead of the median,
/// and is made at the end, after `f` has seen the samples (the error then tells the caller to
/// discard what it accumulated).
pub fn scan_samples(
    path: &Path,
    opts: &LoadOptions,
    mut f: impl FnMut(&[f64], &[f64]),
) -> Result<ScanSummary, DataError> {
    // Streaming extremes of the step, with the lines where they occur.
    let mut first_t = None;
    let mut last_t = f64::NAN;
    let mut min_step = (f64::INFINITY, 0usize);
    let mut max_step = (f64::NEG_INFINITY, 0usize);
    let summary = pass(path, opts, |u, y, t, line| {
        if let Some(t) = t {
            if first_t.is_none() {
                first_t = Some(t);
            } else {
                let step = t - last_t;
                if step < min_step.0 {
                    min_step = (step, line);
                }
                if step > max_step.0 {
                    max_step = (step, line);
                }
            }
            last_t = t;
        }
        f(u, y);
        Ok(())
    })?;
    let n = summary.kept;
    let (dt, time_check) = match sample_time_from_rate(opts) {
        Some(dt) => (dt, None),
        None => {
            let file = summary.file.path.clone();
            if n < 2 {
                return Err(DataError::TooFewSamples { file, samples: n });
            }
            let mean = (last_t - first_t.expect("n ≥ 2")) / (n - 1) as f64;
            let ((step, row), dev) = if max_step.0 - mean >= mean - min_step.0 {
                (max_step, max_step.0 - mean)
            } else {
                (min_step, mean - min_step.0)
            };
            let check = TimeCheck {
                worst_deviation_s: dev,
                worst_relative: dev / mean,
                reference_step_s: mean,
                worst_row: row,
            };
            if check.worst_relative > UNIFORM_SAMPLING_TOLERANCE {
                return Err(DataError::TimeNotUniform {
                    file,
                    row,
                    column: summary.time_label.unwrap_or_default(),
                    step,
                    reference: mean,
                    reference_name: "mean",
                    percent: 100.0 * check.worst_relative,
                    tolerance_percent: 100.0 * UNIFORM_SAMPLING_TOLERANCE,
                });
            }
            (mean, Some(check))
        }
    };
    Ok(ScanSummary {
        file: summary.file,
        samples: n,
        dt,
        time_check,
        input_names: summary.input_names,
        output_names: summary.output_names,
    })
}

/// Reads a file in one pass without storing it, calling `f(u_row, y_row)` for each kept sample;
/// returns the file's record. [`scan_samples`] also returns the sample time and names.
pub fn for_each_sample(
    path: &Path,
    opts: &LoadOptions,
    f: impl FnMut(&[f64], &[f64]),
) -> Result<FileRecord, DataError> {
    scan_samples(path, opts, f).map(|s| s.file)
}

/// The first `count` kept samples of a file, `f(u_row, y_row)` for each, without reading the rest
/// (the x0 pass of a stream, after a full pass has checked the file); returns how many it saw.
pub fn for_each_leading_sample(
    path: &Path,
    opts: &LoadOptions,
    count: usize,
    mut f: impl FnMut(&[f64], &[f64]),
) -> Result<usize, DataError> {
    if count == 0 {
        return Ok(0);
    }
    pass_until(path, opts, count, |u, y, _, _| {
        f(u, y);
        Ok(())
    })
    .map(|s| s.kept)
}
