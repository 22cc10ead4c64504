//! Writing results: atomic files, checked output paths, the `--json` summary.
//!
//! A result file is never seen half-written. [`write_atomic_with`] writes a temporary file
//! `.NAME.PID.SEQ.tmp` in the destination's folder, `fsync`s it, renames it over the destination
//! (a rename within one file system is atomic) and `fsync`s the folder; on any failure the
//! temporary file is removed and the destination is untouched. A destination that exists and is
//! not a regular file (`/dev/null`, `/dev/stdout`, `/dev/full`, a FIFO) cannot be replaced by a
//! rename and is written directly instead; a failure is still reported.
//!
//! An interrupt (SIGINT, SIGTERM, SIGHUP) cannot leave a temporary behind either: every live
//! temporary is registered in [`interrupt`], whose handler (installed by the binary with
//! [`interrupt::install`]) removes them and exits with status 128 + the signal number (130 for
//! Ctrl-C). Creating, renaming and removing a temporary happen under the registry's lock, so the
//! handler sees each result either still a temporary (removed; the old file stays) or already in
//! place, complete; a multi-file result committed with [`commit_all`] is renamed as one step.
//!
//! A temporary left by a process that was killed outright (`kill -9`, a power cut) cannot be
//! removed by that process; the next run to the same destination removes it
//! ([`remove_stale_temporaries`]): a `.NAME.PID.SEQ.tmp` whose process no longer exists
//! (`/proc/PID` is gone), never one of a live process.
//!
//! A result of several files (a log and its sidecar) is one result even when several processes
//! write the same destinations at once: [`commit_all`] renames them while holding an exclusive
//! lock (`flock`) on each destination folder, so the renames of two runs never interleave, and a
//! reader never sees the log of one run beside the sidecar of another (the sidecar also records
//! the log's SHA-256, see `simulate`).
//!
//! [`check_output_path`] runs before any work: the folder must exist, the path must not be a
//! folder, and it must not be one of the command's inputs (compared as canonical paths, so
//! `./m.json`, `m.json` and a symlink to it are the same file).

use crate::error::{CliError, CliResult};
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static TEMP_SEQUENCE: AtomicU64 = AtomicU64::new(0);

/// The folder a path lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The canonical form of a path that may not exist yet: its folder canonicalised, plus its name.
fn canonical_destination(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = fs::canonicalize(path) {
        return Some(p);
    }
    let dir = fs::canonicalize(parent_dir(path)).ok()?;
    Some(dir.join(path.file_name()?))
}

/// Checks, before any work is done, that `out` can be a result file: its folder exists, it is not
/// a folder itself, and it is none of `inputs`. Every failure is an input error naming the path.
pub fn check_output_path(out: &Path, inputs: &[&Path]) -> CliResult<()> {
    let shown = out.display();
    if out.as_os_str().is_empty() {
        return Err(CliError::input("the output path is empty"));
    }
    if out.is_dir() {
        return Err(CliError::input(format!("output {shown} is a folder, expected a file name")));
    }
    let dir = parent_dir(out);
    match fs::metadata(&dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(CliError::input(format!("output {shown}: {} is not a folder", dir.display()))),
        Err(e) => {
            return Err(CliError::input(format!(
                "output {shown}: folder {} does not exist ({e})",
                dir.display()
            )));
        }
    }
    if out.file_name().is_none() {
        return Err(CliError::input(format!("output {shown} has no file name")));
    }
    let dest = canonical_destination(out);
    for input in inputs {
        if let (Some(d), Ok(i)) = (&dest, fs::canonicalize(input))
            && *d == i
        {
            return Err(CliError::input(format!(
                "output {shown} is the input file {}; refusing to overwrite an input",
                input.display()
            )));
        }
    }
    Ok(())
}

/// Checks several output paths: each one as [`check_output_path`], and no two the same file.
pub fn check_output_paths(outs: &[&Path], inputs: &[&Path]) -> CliResult<()> {
    for (i, out) in outs.iter().enumerate() {
        check_output_path(out, inputs)?;
        let d = canonical_destination(out);
        for other in &outs[..i] {
            if d.is_some() && canonical_destination(other) == d {
                return Err(CliError::input(format!(
                    "outputs {} and {} are the same file",
                    other.display(),
                    out.display()
                )));
            }
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically (see the module documentation).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> CliResult<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes the output of `fill` to `path` atomically: `fill` streams into a buffered temporary file
/// which replaces `path` only when `fill`, the flush and the `fsync` all succeeded.
///
/// A folder that is missing or refuses a new file is an input error naming the folder; a failure
/// while writing (a full disk) is a job error naming the file. Either way no partial file remains.
pub fn write_atomic_with<F>(path: &Path, fill: F) -> CliResult<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    stage_with(path, fill)?.commit()
}

/// Writes several files as one transaction: every file is written to its temporary and synced
/// first, and only when all of them succeeded are they renamed into place. A failure leaves
/// none of the new files (nor any temporary) behind.
pub fn write_all_atomic(files: &[(&Path, &[u8])]) -> CliResult<()> {
    let mut staged = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        staged.push(stage_with(path, |w| w.write_all(bytes))?);
    }
    commit_all(staged)
}

/// Commits staged results as one step: no interrupt can fall between their renames, and no other
/// process's [`commit_all`] into the same folders either (each destination folder is locked with
/// `flock` while the files are renamed; the lock goes with the process, so a killed process
/// leaves none behind).
pub fn commit_all(staged: Vec<Staged>) -> CliResult<()> {
    // Canonical, so that `.` and its absolute path are one folder: a second flock on another
    // handle of the same folder would wait for this very process.
    let mut folders: Vec<PathBuf> = staged
        .iter()
        .filter_map(|s| s.temp.as_ref().map(|(_, target)| parent_dir(target)))
        .map(|d| fs::canonicalize(&d).unwrap_or(d))
        .collect();
    // Always in the same order, so that two processes cannot each hold the folder the other waits for.
    folders.sort();
    folders.dedup();
    let _locks: Vec<File> = folders.iter().filter_map(|d| lock_folder(d)).collect();
    let mut live = interrupt::lock();
    for s in staged {
        s.commit_locked(&mut live)?;
    }
    Ok(())
}

/// An exclusive `flock` on a folder, held until the returned handle is dropped; `None` where the
/// file system cannot lock (the commit then proceeds unlocked, as before).
fn lock_folder(dir: &Path) -> Option<File> {
    let handle = File::open(dir).ok()?;
    handle.lock().ok()?;
    Some(handle)
}

/// Whether process `pid` exists, by `/proc/PID`; `None` where there is no `/proc` to ask.
fn process_alive(pid: u32) -> Option<bool> {
    if !Path::new("/proc/self").exists() {
        return None;
    }
    Some(Path::new("/proc").join(pid.to_string()).exists())
}

/// The process id in the name of one of `name`'s temporaries (`.NAME.PID.SEQ.tmp`).
fn temporary_pid(file_name: &str, name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?.strip_prefix(name)?.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (pid, seq) = rest.split_once('.')?;
    if pid.is_empty() || seq.is_empty() || !seq.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok().filter(|_| pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temporaries of destination `name` in `dir` that a dead process left behind (see
/// the module documentation) and returns how many. Temporaries of live processes, of this
/// process and of other destinations are left alone; so is everything where `/proc` is missing.
pub fn remove_stale_temporaries(dir: &Path, name: &str) -> usize {
    let Ok(entries) = fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name.to_str().and_then(|f| temporary_pid(f, name)) else { continue };
        if pid == std::process::id() || process_alive(pid) != Some(false) {
            continue;
        }
        // Only regular files: a folder or a link of that name is not ours.
        if entry.file_type().is_ok_and(|t| t.is_file()) && fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// A result written to its temporary file and synced, waiting for [`Staged::commit`]. Dropped
/// without a commit, it removes its temporary file.
#[derive(Debug)]
pub struct Staged {
    /// `(temporary, destination)`; `None` when the destination was written in place (a device).
    temp: Option<(PathBuf, PathBuf)>,
    shown: String,
}

impl Staged {
    /// Renames the temporary file over the destination and syncs the folder.
    pub fn commit(self) -> CliResult<()> {
        let mut live = interrupt::lock();
        self.commit_locked(&mut live)
    }

    fn commit_locked(mut self, live: &mut Vec<PathBuf>) -> CliResult<()> {
        let Some((temp, target)) = self.temp.take() else {
            return Ok(());
        };
        interrupt::forget(live, &temp);
        if let Err(e) = fs::rename(&temp, &target) {
            let _ = fs::remove_file(&temp);
            return Err(CliError::job(format!("cannot move the result into {}: {e}", self.shown)));
        }
        // Make the rename durable; a folder that cannot be fsynced is not worth failing on.
        if let Ok(d) = File::open(parent_dir(&target)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if let Some((temp, _)) = self.temp.take() {
            let mut live = interrupt::lock();
            interrupt::forget(&mut live, &temp);
            let _ = fs::remove_file(temp);
        }
    }
}

/// The registry of live temporary files and the signal handler that removes them.
pub mod interrupt {
    use std::path::{Path, PathBuf};
    use std::sync::{Mutex, MutexGuard};

    static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

    /// Locks the registry (a panic elsewhere does not disable the clean-up).
    pub(super) fn lock() -> MutexGuard<'static, Vec<PathBuf>> {
        LIVE.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(super) fn forget(live: &mut Vec<PathBuf>, temp: &Path) {
        live.retain(|p| p != temp);
    }

    /// The temporaries that exist right now (for tests).
    pub fn live_temporaries() -> Vec<PathBuf> {
        lock().clone()
    }

    /// Removes every registered temporary. The lock stays held by the caller, so no new one can
    /// appear and no rename can happen before the process exits.
    fn remove_all(live: &mut Vec<PathBuf>) {
        for p in live.drain(..) {
            let _ = std::fs::remove_file(p);
        }
    }

    /// Installs the handler of SIGINT, SIGTERM and SIGHUP: a thread that, on the first signal,
    /// removes the registered temporaries, prints `error: interrupted by SIG…; no output was
    /// written` (or completed) and exits with 128 + the signal number.
    pub fn install() {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
            return; // Without a handler the default action (terminate) still applies.
        };
        std::thread::spawn(move || {
            if let Some(sig) = signals.forever().next() {
                let mut live = lock();
                let removed = !live.is_empty();
                remove_all(&mut live);
                let name = match sig {
                    SIGINT => "SIGINT",
                    SIGTERM => "SIGTERM",
                    _ => "SIGHUP",
                };
                use std::io::Write;
                let _ = writeln!(
                    std::io::stderr(),
                    "error: interrupted by {name}; {}",
                    if removed {
                        "the unfinished output was removed and existing files are unchanged"
                    } else {
                        "no unfinished output was left"
                    }
                );
                // Exit while holding the lock: nothing may be created or renamed any more.
                std::process::exit(128 + sig);
            }
        });
    }
}

/// Writes `fill`'s output to a synced temporary file beside `path` (see [`write_atomic_with`]).
pub fn stage_with<F>(path: &Path, fill: F) -> CliResult<Staged>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let shown = path.display().to_string();
    // An existing non-regular file (a device, a FIFO) cannot be renamed over: write it in place.
    if let Ok(meta) = fs::metadata(path) {
        if meta.is_dir() {
            return Err(CliError::input(format!("output {shown} is a folder, expected a file name")));
        }
        if !meta.is_file() {
            let file = OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| CliError::input(format!("cannot open output {shown}: {e}")))?;
            write_and_sync(file, fill).map_err(|e| CliError::job(format!("writing {shown} failed: {e}")))?;
            return Ok(Staged { temp: None, shown });
        }
    }
    // Follow a symlink so that the file it points to is replaced, not the link.
    let target = fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let dir = parent_dir(&target);
    let name = target
        .file_name()
        .ok_or_else(|| CliError::input(format!("output {shown} has no file name")))?
        .to_string_lossy()
        .into_owned();
    // A replaced file keeps its permissions (a log kept private with mode 600 stays so).
    let old_permissions = fs::metadata(&target).ok().filter(|m| m.is_file()).map(|m| m.permissions());
    // What an earlier run to this destination left when it was killed outright.
    remove_stale_temporaries(&dir, &name);
    let seq = TEMP_SEQUENCE.fetch_add(1, Ordering::Relaxed);
    let temp = dir.join(format!(".{name}.{}.{seq}.tmp", std::process::id()));
    // Created and registered under the registry's lock, so an interrupt sees it.
    let file = {
        let mut live = interrupt::lock();
        let file = OpenOptions::new().write(true).create_new(true).open(&temp).map_err(|e| {
            CliError::input(format!(
                "cannot create a file in folder {} for output {shown}: {e}",
                dir.display()
            ))
        })?;
        live.push(temp.clone());
        file
    };
    if let Some(p) = old_permissions {
        let _ = file.set_permissions(p);
    }
    // From here on the temporary is owned by `staged`, which removes it on any early return.
    let staged = Staged { temp: Some((temp, target)), shown };
    write_and_sync(file, fill).map_err(|e| CliError::job(format!("writing {} failed: {e}", staged.shown)))?;
    Ok(staged)
}

/// What a staged file holds: its length and SHA-256, for a sidecar to name the file it belongs to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileDigest {
    /// Length in bytes.
    pub bytes: u64,
    /// SHA-256 as lowercase hex.
    pub sha256: String,
}

/// As [`stage_with`], and also returns the length and SHA-256 of the bytes `fill` wrote, so that
/// a sidecar can name the exact file it belongs to without reading it again.
pub fn stage_with_digest<F>(path: &Path, fill: F) -> CliResult<(Staged, FileDigest)>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    use sha2::{Digest, Sha256};
    struct Hashing<'a> {
        inner: &'a mut dyn Write,
        hasher: Sha256,
        bytes: u64,
    }
    impl Write for Hashing<'_> {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let k = self.inner.write(buf)?;
            self.hasher.update(&buf[..k]);
            self.bytes += k as u64;
            Ok(k)
        }
        fn flush(&mut self) -> io::Result<()> {
            self.inner.flush()
        }
    }
    let mut digest = None;
    let staged = stage_with(path, |w| {
        let mut h = Hashing { inner: w, hasher: Sha256::new(), bytes: 0 };
        fill(&mut h)?;
        let sha256 = h.hasher.finalize().iter().map(|b| format!("{b:02x}")).collect();
        digest = Some(FileDigest { bytes: h.bytes, sha256 });
        Ok(())
    })?;
    Ok((staged, digest.expect("a staged file was filled")))
}

fn write_and_sync<F>(file: File, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let mut w = BufWriter::with_capacity(1 << 16, file);
    fill(&mut w)?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    file.sync_all().or_else(|e| {
        // Devices such as /dev/null do not support fsync; that is no failure of the write.
        if e.kind() == io::ErrorKind::InvalidInput || e.raw_os_error() == Some(22) { Ok(()) } else { Err(e) }
    })
}

/// Writes a numeric table as CSV atomically: `header`, then one row per entry of `rows`, numbers
/// in Rust's shortest round-trip form (`1e-6`, `0.25`); non-finite values as empty cells.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> CliResult<()> {
    write_atomic_with(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(header)?;
        for row in rows {
            csv.write_record(
                row.iter().map(|v| if v.is_finite() { format!("{v:?}") } else { String::new() }),
            )?;
        }
        csv.flush()?;
        Ok(())
    })
}

/// Prints the one machine-readable summary of a `--json` run on stdout.
pub fn print_json(value: &serde_json::Value) {
    let text = serde_json::to_string_pretty(value).expect("a JSON value serialises");
    let mut out = io::stdout().lock();
    // A closed pipe (`| head`) is not worth a panic.
    let _ = writeln!(out, "{text}");
    let _ = out.flush();
}

/// Prints a human report on stdout; a closed pipe (`| head`) is silently ignored.
pub fn print_text(text: &str) {
    let mut out = io::stdout().lock();
    let _ = out.write_all(text.as_bytes());
    let _ = out.flush();
}

/// Prints a command's report: with `--json` (a `summary`) the summary on stdout and the human
/// report on stderr, so a pipe gets only the JSON; without it the report on stdout.
pub fn print_report(text: &str, summary: Option<serde_json::Value>) {
    match summary {
        Some(value) => {
            eprint!("{text}");
            print_json(&value);
        }
        None => print_text(text),
    }
}

/// Replaces non-finite numbers by `null` so a summary stays valid JSON.
pub fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() { serde_json::json!(x) } else { serde_json::Value::Null }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A fresh scratch folder under the system temp folder (removed by the caller if it cares).
    pub(crate) fn scratch(name: &str) -> PathBuf {
        let seq = TEMP_SEQUENCE.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("hankel-test-{name}-{}-{seq}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_replaces_a_file_leaving_no_temporary() {
        let dir = scratch("atomic");
        let out = dir.join("out.json");
        write_atomic(&out, b"first").unwrap();
        write_atomic(&out, b"second").unwrap();
        assert_eq!(fs::read(&out).unwrap(), b"second");
        assert_eq!(entries(&dir), vec!["out.json"]);
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_failing_write_leaves_the_old_file_and_no_temporary() {
        let dir = scratch("failing");
        let out = dir.join("log.csv");
        write_atomic(&out, b"old").unwrap();
        let err = write_atomic_with(&out, |w| {
            w.write_all(&[b'x'; 100_000])?;
            Err(io::Error::other("simulated failure"))
        })
        .unwrap_err();
        assert_eq!(err.kind, crate::error::ErrorKind::Job);
        assert!(err.message.contains("log.csv"), "{}", err.message);
        assert_eq!(fs::read(&out).unwrap(), b"old");
        assert_eq!(entries(&dir), vec!["log.csv"]);
        // A first write that fails leaves nothing at all.
        let fresh = dir.join("fresh.csv");
        assert!(write_atomic_with(&fresh, |_| Err(io::Error::other("no"))).is_err());
        assert!(!fresh.exists());
        assert_eq!(entries(&dir), vec!["log.csv"]);
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_transaction_writes_all_files_or_none() {
        let dir = scratch("batch");
        let (a, b) = (dir.join("a.json"), dir.join("b.svg"));
        write_all_atomic(&[(&a, b"model"), (&b, b"figure")]).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"model");
        assert_eq!(fs::read(&b).unwrap(), b"figure");
        // The second file's folder is missing: the first is not replaced either.
        let bad = dir.join("missing/c.svg");
        assert!(write_all_atomic(&[(&a, b"new model"), (&bad, b"x")]).is_err());
        assert_eq!(fs::read(&a).unwrap(), b"model");
        assert_eq!(entries(&dir), vec!["a.json", "b.svg"]);
        // /dev/full as the second file: the first is neither replaced nor left as a temporary.
        if Path::new("/dev/full").exists() {
            assert!(write_all_atomic(&[(&a, b"newer"), (Path::new("/dev/full"), &[1u8; 1 << 17])]).is_err());
            assert_eq!(fs::read(&a).unwrap(), b"model");
            assert_eq!(entries(&dir), vec!["a.json", "b.svg"]);
        }
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn dev_full_reports_the_failure_and_stays_a_device() {
        let full = Path::new("/dev/full");
        if !full.exists() {
            return;
        }
        let err = write_atomic(full, &[0u8; 1 << 17]).unwrap_err();
        assert!(err.message.contains("/dev/full"), "{}", err.message);
        assert!(!fs::metadata(full).unwrap().is_file(), "/dev/full must stay a device");
        // /dev/null accepts everything (and cannot be fsynced).
        write_atomic(Path::new("/dev/null"), b"anything").unwrap();
    }

    #[test]
    fn csv_tables_round_trip() {
        let dir = scratch("csv");
        let out = dir.join("t.csv");
        write_csv(&out, &["x_um", "phi_deg"], &[vec![-250.0, -45.0], vec![0.1, f64::NAN]]).unwrap();
        assert_eq!(fs::read_to_string(&out).unwrap(), "x_um,phi_deg\n-250.0,-45.0\n0.1,\n");
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_an_input_error_naming_it() {
        let dir = scratch("missing");
        let out = dir.join("no/such/folder/m.json");
        let err = check_output_path(&out, &[]).unwrap_err();
        assert_eq!(err.kind, crate::error::ErrorKind::Input);
        assert!(err.message.contains("no/such/folder"), "{}", err.message);
        let err = write_atomic(&out, b"x").unwrap_err();
        assert_eq!(err.kind, crate::error::ErrorKind::Input);
        assert!(err.message.contains("no/such/folder"), "{}", err.message);
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn an_input_is_never_an_output() {
        let dir = scratch("same");
        let input = dir.join("m.json");
        fs::write(&input, "{}").unwrap();
        let spelled_differently = dir.join(".").join("m.json");
        let err = check_output_path(&spelled_differently, &[&input]).unwrap_err();
        assert!(err.message.contains("refusing"), "{}", err.message);
        assert!(check_output_path(&dir.join("other.json"), &[&input]).is_ok());
        assert!(check_output_path(&dir, &[&input]).is_err());
        let a = dir.join("a.svg");
        assert!(check_output_paths(&[&a, &dir.join(".").join("a.svg")], &[]).is_err());
        fs::remove_dir_all(dir).unwrap();
    }
}
