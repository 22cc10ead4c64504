//! What a job may ask of the machine, checked from its arguments before anything is allocated.
//!
//! A command whose memory grows with a flag (`--horizon`, `--states`, `--inputs`, `--substeps`,
//! `--samples`) estimates the bytes its arguments need with a formula stated beside the call, and
//! [`check_memory`] refuses the job (exit 2) when that is more than the machine has:
//! `MemAvailable` of `/proc/meminfo`, or [`FALLBACK_MEMORY_BYTES`] where that cannot be read. The
//! message names the flag, what it would need and what is available, so the user can choose a
//! smaller value instead of meeting an abort or the OOM killer minutes later.

use crate::error::{CliError, CliResult};

/// The memory assumed available when `/proc/meminfo` cannot be read (not Linux, no /proc): 4 GiB.
pub const FALLBACK_MEMORY_BYTES: u64 = 4 << 30;

/// The memory a job may use, and where the figure came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Available {
    /// Bytes.
    pub bytes: u64,
    /// Where the figure came from, in words.
    pub source: &'static str,
}

/// `MemAvailable` from `/proc/meminfo`, or [`FALLBACK_MEMORY_BYTES`].
pub fn available_memory() -> Available {
    let from_proc = std::fs::read_to_string("/proc/meminfo").ok().and_then(|text| mem_available(&text));
    match from_proc {
        Some(bytes) => Available { bytes, source: "available (MemAvailable, /proc/meminfo)" },
        None => Available {
            bytes: FALLBACK_MEMORY_BYTES,
            source: "allowed (a fixed cap: /proc/meminfo is unreadable)",
        },
    }
}

/// The `MemAvailable:` line of a `/proc/meminfo` text, in bytes.
fn mem_available(text: &str) -> Option<u64> {
    let line = text.lines().find_map(|l| l.strip_prefix("MemAvailable:"))?;
    let mut parts = line.split_whitespace();
    let value: u64 = parts.next()?.parse().ok()?;
    match parts.next() {
        Some("kB") | None => value.checked_mul(1024),
        Some(_) => None,
    }
}

/// Bytes in decimal units with three significant digits: `1.28 TB`, `80.0 GB`, `512 kB`.
pub fn fmt_bytes(bytes: f64) -> String {
    const UNITS: [&str; 7] = ["bytes", "kB", "MB", "GB", "TB", "PB", "EB"];
    if !bytes.is_finite() {
        return "more than can be counted".into();
    }
    let mut v = bytes.max(0.0);
    let mut unit = 0;
    while v >= 999.5 && unit + 1 < UNITS.len() {
        v /= 1000.0;
        unit += 1;
    }
    if unit == 0 {
        return format!("{v:.0} bytes");
    }
    let decimals = if v >= 99.95 {
        0
    } else if v >= 9.995 {
        1
    } else {
        2
    };
    if unit == UNITS.len() - 1 && v >= 999.5 {
        return format!("{v:.3e} EB");
    }
    format!("{v:.decimals$} {}", UNITS[unit])
}

/// Refuses a job whose estimated memory `bytes` exceeds what the machine has. `what` names the
/// flag and its value (`--horizon 100000 with 1 input and 1 output`); `how` says how the estimate
/// arises (`the 400000×400000 correlation matrix`).
pub fn check_memory(what: &str, how: &str, bytes: f64) -> CliResult<()> {
    check_memory_against(what, how, bytes, available_memory())
}

fn check_memory_against(what: &str, how: &str, bytes: f64, available: Available) -> CliResult<()> {
    if bytes.is_finite() && bytes <= available.bytes as f64 {
        return Ok(());
    }
    Err(CliError::input(format!(
        "{what}: would need about {} of memory ({how}), but the machine has {} {}; choose a smaller value",
        fmt_bytes(bytes),
        fmt_bytes(available.bytes as f64),
        available.source
    )))
}

/// `identify --horizon S`: the one-pass correlation (Gram) matrix of the block Hankel rows is
/// `p × p` with `p = 2·S·(m + l)` (past and future, inputs and outputs); with its R factor and the
/// copy the SVD works on, about `3 · 8 p²` bytes. `input` and `output` are the column lists as
/// given (a list that does not parse counts one column; it is reported when the data are read).
pub fn check_identify_horizon(horizon: usize, input: &str, output: &str) -> CliResult<()> {
    let count = |t: &str| subspace::data::parse_column_list(t).map_or(1, |v| v.len().max(1));
    let (m, l) = (count(input), count(output));
    let p = 2.0 * horizon as f64 * (m + l) as f64;
    check_memory(
        &format!(
            "--horizon {horizon} with {m} input{} and {l} output{}",
            if m == 1 { "" } else { "s" },
            if l == 1 { "" } else { "s" }
        ),
        &format!("the {p:.0}×{p:.0} correlation matrix of the block Hankel rows, its R factor and a copy"),
        24.0 * p * p,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_mem_available() {
        let text = "MemTotal:       24000000 kB\nMemFree:        18000000 kB\nMemAvailable:   21000000 kB\n";
        assert_eq!(mem_available(text), Some(21_000_000 * 1024));
        assert_eq!(mem_available("MemTotal: 5 kB\n"), None);
        assert!(available_memory().bytes > 0);
    }

    #[test]
    fn bytes_read_as_a_person_would() {
        assert_eq!(fmt_bytes(1.28e12), "1.28 TB");
        assert_eq!(fmt_bytes(8.0e10), "80.0 GB");
        assert_eq!(fmt_bytes(512_000.0), "512 kB");
        assert_eq!(fmt_bytes(12.0), "12 bytes");
        assert_eq!(fmt_bytes(f64::INFINITY), "more than can be counted");
    }

    #[test]
    fn refuses_more_than_is_available() {
        let avail = Available { bytes: 1 << 30, source: "test" };
        assert!(check_memory_against("--x 1", "y", 1e9, avail).is_ok());
        let e = check_memory_against("--states 100000", "the matrices", 8e10, avail).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message.contains("--states 100000: would need about 80.0 GB"), "{}", e.message);
        assert!(e.message.contains("1.07 GB test"), "{}", e.message);
        assert!(check_memory_against("--x", "y", f64::NAN, avail).is_err());
    }
}
