//! The sample time of a file when neither a sample rate nor a time column was given.
//!
//! A log should identify as it was written. Two sources are read, in this order:
//!
//! 1. a column named `t` or `time` (any case) in the header: the file is sampled by it, checked
//!    for uniform steps like any time column;
//! 2. a sidecar `FILE.json` beside the file (as `hankel simulate` writes it) whose top level
//!    states `fs_hz` (Hz) or `dt` (s). A sidecar that names its log (`csv_bytes`, `csv_sha256`, as
//!    `hankel simulate` writes them) is used only beside that very log: one left beside another
//!    file (a log replaced by hand, a copy of another run's) is ignored, and the error says so.
//!
//! A file with neither (a headerless `.dat` without a sidecar) needs the sample rate from the user.
//! The source is returned in words, so that the caller can say where the sample time came from.

use super::reader::{Delimiter, split_fields};
use super::{ColumnSpec, DataError, TimeBase, display_path};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// The longest first line read to look for a header (a longer line is not a header one can use).
const HEADER_PEEK_BYTES: u64 = 1 << 20;
/// The largest sidecar read.
const SIDECAR_MAX_BYTES: u64 = 16 << 20;

/// A time base found in a file or beside it, and where it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct InferredTimeBase {
    /// The time base to read the file with.
    pub time: TimeBase,
    /// Where it came from, in words ("the time column `t`", "the sidecar fly.csv.json (fs_hz = 10000)").
    pub source: String,
}

/// The sidecar of a data file: the file's path with `.json` appended.
pub fn sidecar_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(".json");
    PathBuf::from(s)
}

/// Finds the sample time of `path` from a `t`/`time` column or its sidecar (see the module docs).
pub fn infer_time_base(path: &Path) -> Result<InferredTimeBase, DataError> {
    let file = display_path(path);
    // A folder or a device is refused as the data reader would; a pipe cannot be peeked at
    // without consuming what the reader needs.
    if let Ok(meta) = std::fs::metadata(path) {
        lti::input::check_metadata_kind(&meta)
            .map_err(|e| DataError::NotAFile { file: file.clone(), what: e.to_string() })?;
        if !meta.is_file() {
            return Err(DataError::PipeTimeBase { file });
        }
    }
    if let Some(name) = time_column_name(path, &file)? {
        return Ok(InferredTimeBase {
            source: format!("the time column `{name}`"),
            time: TimeBase::TimeColumn(ColumnSpec::Name(name)),
        });
    }
    let side = sidecar_path(path);
    if let Some((fs, key, value, log)) = sidecar_rate(&side)? {
        if let Some(why) = log.mismatch(path)? {
            return Err(DataError::SidecarMismatch { file, sidecar: display_path(&side), why });
        }
        return Ok(InferredTimeBase {
            time: TimeBase::SampleRate(fs),
            source: format!("the sidecar {} ({key} = {value})", display_path(&side)),
        });
    }
    Err(DataError::UnknownSampleTime { file })
}

/// The name of the header's `t` or `time` column, if the first data line is a header with one.
fn time_column_name(path: &Path, file: &str) -> Result<Option<String>, DataError> {
    let io_err = |e: std::io::Error| DataError::Io { file: file.into(), message: e.to_string() };
    let mut reader = BufReader::new(File::open(path).map_err(io_err)?.take(HEADER_PEEK_BYTES));
    let mut buf = Vec::new();
    loop {
        buf.clear();
        if reader.read_until(b'\n', &mut buf).map_err(io_err)? == 0 {
            return Ok(None);
        }
        if buf.last() != Some(&b'\n') && reader.get_ref().limit() == 0 {
            // A first line longer than the peek is no header one can use.
            return Ok(None);
        }
        let Ok(text) = std::str::from_utf8(&buf) else { return Ok(None) };
        let line = text.trim_start_matches('\u{feff}').trim_matches(|c: char| c.is_ascii_whitespace());
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') {
            continue;
        }
        let mut ranges = Vec::new();
        split_fields(line, Delimiter::detect(line), &mut ranges);
        let fields: Vec<&str> = ranges.iter().map(|&(a, b)| &line[a..b]).collect();
        if fields.iter().all(|f| f.parse::<f64>().is_ok()) {
            return Ok(None);
        }
        return Ok(fields
            .iter()
            .find(|f| f.eq_ignore_ascii_case("t") || f.eq_ignore_ascii_case("time"))
            .map(|f| f.to_string()));
    }
}

/// The log a sidecar says it belongs to: its length and SHA-256, when the sidecar states them.
#[derive(Debug, Default)]
struct LogIdentity {
    bytes: Option<u64>,
    sha256: Option<String>,
}

impl LogIdentity {
    /// Why `path` is not the log the sidecar describes, or `None` when it is (or the sidecar does
    /// not say). The length is compared first, so that most mismatches cost no reading.
    fn mismatch(&self, path: &Path) -> Result<Option<String>, DataError> {
        let file = display_path(path);
        let io_err = |e: std::io::Error| DataError::Io { file: file.clone(), message: e.to_string() };
        if let Some(bytes) = self.bytes {
            let actual = std::fs::metadata(path).map_err(io_err)?.len();
            if actual != bytes {
                return Ok(Some(format!("it describes a log of {bytes} bytes; this file has {actual}")));
            }
        }
        if let Some(expected) = &self.sha256 {
            use sha2::{Digest, Sha256};
            let mut hasher = Sha256::new();
            let mut f = File::open(path).map_err(io_err)?;
            let mut buf = vec![0u8; 1 << 16];
            loop {
                let k = f.read(&mut buf).map_err(io_err)?;
                if k == 0 {
                    break;
                }
                hasher.update(&buf[..k]);
            }
            let actual: String = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect();
            if !actual.eq_ignore_ascii_case(expected) {
                return Ok(Some(format!(
                    "its csv_sha256 is {}, this file's SHA-256 is {actual}",
                    lti::input::quote(expected)
                )));
            }
        }
        Ok(None)
    }
}

/// The sample rate a sidecar states: `(fs, key, the value as written, the log it names)`.
fn sidecar_rate(side: &Path) -> Result<Option<(f64, &'static str, String, LogIdentity)>, DataError> {
    let Ok(meta) = std::fs::metadata(side) else { return Ok(None) };
    let file = display_path(side);
    if !meta.is_file() {
        return Ok(None);
    }
    if meta.len() > SIDECAR_MAX_BYTES {
        return Err(DataError::Sidecar {
            file,
            message: format!("{} bytes, more than a sidecar may have ({SIDECAR_MAX_BYTES})", meta.len()),
        });
    }
    let text = std::fs::read_to_string(side)
        .map_err(|e| DataError::Sidecar { file: file.clone(), message: e.to_string() })?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| DataError::Sidecar { file: file.clone(), message: format!("not JSON: {e}") })?;
    let positive = |v: &serde_json::Value| v.as_f64().filter(|x| x.is_finite() && *x > 0.0);
    let mut log = LogIdentity::default();
    if let Some(v) = value.get("csv_bytes") {
        log.bytes = Some(v.as_u64().ok_or_else(|| DataError::Sidecar {
            file: file.clone(),
            message: format!("key `csv_bytes`: expected the log's length in bytes, got {v}"),
        })?);
    }
    if let Some(v) = value.get("csv_sha256") {
        log.sha256 = Some(v.as_str().map(str::to_string).ok_or_else(|| DataError::Sidecar {
            file: file.clone(),
            message: format!("key `csv_sha256`: expected the log's SHA-256 as hex text, got {v}"),
        })?);
    }
    if let Some(v) = value.get("fs_hz") {
        let fs = positive(v).ok_or_else(|| DataError::Sidecar {
            file: file.clone(),
            message: format!("key `fs_hz`: expected a positive sample rate in Hz, got {v}"),
        })?;
        return Ok(Some((fs, "fs_hz", v.to_string(), log)));
    }
    if let Some(v) = value.get("dt") {
        let dt = positive(v).ok_or_else(|| DataError::Sidecar {
            file: file.clone(),
            message: format!("key `dt`: expected a positive sample time in seconds, got {v}"),
        })?;
        return Ok(Some((1.0 / dt, "dt", v.to_string(), log)));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("subspace-time-base-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_time_column_is_found_by_name() {
        let dir = scratch("column");
        let p = dir.join("log.csv");
        std::fs::write(&p, "# comment\n\u{feff}Time,u,y\n0,1,2\n").unwrap();
        let got = infer_time_base(&p).unwrap();
        assert_eq!(got.time, TimeBase::TimeColumn(ColumnSpec::Name("Time".into())));
        assert!(got.source.contains("`Time`"), "{}", got.source);
    }

    #[test]
    fn a_sidecar_states_the_rate() {
        let dir = scratch("sidecar");
        let p = dir.join("data.csv");
        std::fs::write(&p, "u1,y1\n1,2\n").unwrap();
        std::fs::write(sidecar_path(&p), r#"{"dt": 0.001, "samples": 1}"#).unwrap();
        let got = infer_time_base(&p).unwrap();
        assert_eq!(got.time, TimeBase::SampleRate(1000.0));
        assert!(got.source.contains("dt = 0.001"), "{}", got.source);
        std::fs::write(sidecar_path(&p), r#"{"fs_hz": 250.0, "dt": 1}"#).unwrap();
        assert_eq!(infer_time_base(&p).unwrap().time, TimeBase::SampleRate(250.0));
        std::fs::write(sidecar_path(&p), r#"{"fs_hz": -3}"#).unwrap();
        let e = infer_time_base(&p).unwrap_err().to_string();
        assert!(e.contains("fs_hz") && e.contains("data.csv.json"), "{e}");
    }

    #[test]
    fn a_sidecar_of_another_log_is_ignored() {
        use sha2::{Digest, Sha256};
        let dir = scratch("mismatch");
        let p = dir.join("data.csv");
        let body = "u1,y1\n1,2\n";
        std::fs::write(&p, body).unwrap();
        let sha: String = Sha256::digest(body.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
        let side = |bytes: usize, sha: &str| {
            format!(r#"{{"dt": 0.001, "csv_bytes": {bytes}, "csv_sha256": "{sha}"}}"#)
        };
        std::fs::write(sidecar_path(&p), side(body.len(), &sha)).unwrap();
        assert_eq!(infer_time_base(&p).unwrap().time, TimeBase::SampleRate(1000.0));
        // Same length, other bytes: the hash tells.
        std::fs::write(&p, "u1,y1\n3,4\n").unwrap();
        let e = infer_time_base(&p).unwrap_err();
        assert!(matches!(e, DataError::SidecarMismatch { .. }), "{e}");
        assert!(e.to_string().contains("belongs to another log") && e.to_string().contains("--fs"), "{e}");
        // Another length: refused before reading.
        std::fs::write(&p, "u1,y1\n1,2\n5,6\n").unwrap();
        let e = infer_time_base(&p).unwrap_err().to_string();
        assert!(e.contains("bytes"), "{e}");
        // A bad identity is an error naming the key.
        std::fs::write(sidecar_path(&p), r#"{"dt": 0.001, "csv_sha256": 7}"#).unwrap();
        let e = infer_time_base(&p).unwrap_err().to_string();
        assert!(e.contains("csv_sha256"), "{e}");
    }

    #[test]
    fn headerless_data_without_a_sidecar_is_unknown() {
        let dir = scratch("unknown");
        let p = dir.join("plain.dat");
        std::fs::write(&p, "0.1 0.2\n0.3 0.4\n").unwrap();
        let e = infer_time_base(&p).unwrap_err().to_string();
        assert!(e.contains("plain.dat") && e.contains("--fs"), "{e}");
        // A header without a time column is not enough either.
        std::fs::write(&p, "u,y\n1,2\n").unwrap();
        assert!(matches!(infer_time_base(&p), Err(DataError::UnknownSampleTime { .. })));
    }
}
