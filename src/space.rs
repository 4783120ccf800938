//! Disk space a run's trace will need, checked before the run starts: a long `--duration`
//! at full trace rate is a disk filled, not a run (the trace is written as it goes).

use smiarc_contract::Scenario;
use std::path::Path;

/// Bytes a trace row takes, at least: every column in shortest round-trip form is rarely
/// under 16 bytes with its comma (an estimate on the low side: a run is refused only when
/// it surely does not fit).
const BYTES_PER_COLUMN: u64 = 16;

/// The trace's size in bytes, estimated from below: (rows, bytes).
pub fn trace_bytes(sc: &Scenario, trace_every: u64) -> (u64, u64) {
    if trace_every == 0 {
        return (0, 0);
    }
    let rows = sc.steps() / trace_every + 1;
    let columns = (1 + sc.model.order + 3 + 5 * sc.n_params()) as u64;
    (rows, rows.saturating_mul(columns * BYTES_PER_COLUMN))
}

/// The nearest existing folder of `dir` (itself, or the parent a run folder would be
/// made in).
fn nearest_existing(dir: &Path) -> &Path {
    let mut p = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    while !p.exists() {
        p = p.parent().filter(|q| !q.as_os_str().is_empty()).unwrap_or(Path::new("."));
    }
    p
}

/// What statvfs says of a file system.
struct Fs {
    /// Bytes free to an unprivileged user.
    free: u64,
    /// Its size in blocks (0: a virtual file system such as /proc or /sys).
    blocks: u64,
    read_only: bool,
}

fn statvfs(p: &Path) -> Option<Fs> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
    // SAFETY: a valid NUL-terminated path and a zeroed out-struct of the right type.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(Fs {
        free: (st.f_bavail as u64).saturating_mul(st.f_frsize as u64),
        blocks: st.f_blocks as u64,
        read_only: st.f_flag & libc::ST_RDONLY != 0,
    })
}

/// Free bytes on the file system of `dir` (or of its nearest existing parent).
pub fn free_bytes(dir: &Path) -> Option<u64> {
    statvfs(nearest_existing(dir)).map(|f| f.free)
}

/// Why nothing can be written in `p`, if so (read-only, no permission).
fn not_writable(p: &Path, fs: &Fs) -> Option<String> {
    use std::os::unix::ffi::OsStrExt;
    if fs.read_only {
        return Some("it is on a read-only file system".into());
    }
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
    // SAFETY: a valid NUL-terminated path.
    if unsafe { libc::access(c.as_ptr(), libc::W_OK) } != 0 {
        return Some(format!("{}", std::io::Error::last_os_error()));
    }
    None
}

/// Bytes a period takes in run.mcap, at least (measured: ~180 with protobuf + zstd, see
/// docs/recording.md; an estimate on the low side).
const MCAP_BYTES_PER_PERIOD: u64 = 16;

/// Why the recording cannot be written into `dir`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpaceError {
    /// A recording that surely does not fit on the disk of `dir` (bytes).
    #[error(
        "the recording of duration_s = {} s would need at least {} ({rows} rows) and {} has {} free; give --trace-every N, a shorter --duration or another --out",
        smiarc_contract::text::secs(*duration_s),
        human(*need),
        dir.display(),
        human(*free)
    )]
    NoSpace { duration_s: f64, need: u64, rows: u64, dir: std::path::PathBuf, free: u64 },
    /// `dir` (in `folder`, its nearest existing folder) cannot be written.
    #[error("--out {}: {} is not writable ({why}); give another --out", dir.display(), folder.display())]
    NotWritable { dir: std::path::PathBuf, folder: std::path::PathBuf, why: String },
}

/// An error (one line) when the recording cannot be written into `dir`: its folder is not
/// writable, or the recording surely does not fit on its disk.
pub fn check_trace(dir: &Path, sc: &Scenario, rec: &crate::record::Recording) -> Result<(), SpaceError> {
    let (rows, csv) = trace_bytes(sc, rec.every);
    let need = if rec.csv { csv } else { 0 } + if rec.mcap { rows.saturating_mul(MCAP_BYTES_PER_PERIOD) } else { 0 };
    let folder = nearest_existing(dir);
    let Some(fs) = statvfs(folder) else { return Ok(()) };
    let unwritable =
        |why: String| SpaceError::NotWritable { dir: dir.to_path_buf(), folder: folder.to_path_buf(), why };
    if let Some(why) = not_writable(folder, &fs) {
        return Err(unwritable(why));
    }
    if need > fs.free {
        if fs.blocks == 0 {
            // /proc, /sys: no storage behind them (they report 0 bytes free)
            return Err(unwritable("a virtual file system without storage, such as /proc or /sys".into()));
        }
        return Err(SpaceError::NoSpace {
            duration_s: sc.duration_s,
            need,
            rows,
            dir: dir.to_path_buf(),
            free: fs.free,
        });
    }
    Ok(())
}

fn human(b: u64) -> String {
    let gb = b as f64 / 1e9;
    if gb >= 1.0 {
        format!("{gb:.1} GB")
    } else {
        format!("{:.1} MB", b as f64 / 1e6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_is_estimated_from_its_columns_and_rows() {
        let sc = smiarc_contract::load_scenario("paper", &[]).unwrap();
        let (rows, bytes) = trace_bytes(&sc, 1);
        assert_eq!(rows, sc.steps() + 1);
        assert_eq!(bytes, rows * (1 + 2 + 3 + 5 * 4) * 16);
        assert_eq!(trace_bytes(&sc, 0), (0, 0));
        assert!(free_bytes(Path::new("no/such/dir/here")).is_some());
    }

    #[test]
    fn a_folder_on_proc_is_not_writable_not_full() {
        let sc = smiarc_contract::load_scenario("paper", &[]).unwrap();
        let e = check_trace(Path::new("/proc/smiarc-no/run"), &sc, &crate::record::Recording::default()).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, SpaceError::NotWritable { .. }), "{text}");
        assert!(text.starts_with("--out /proc/smiarc-no/run: /proc is not writable ("), "{text}");
        assert!(!text.contains("MB free"), "{text}");
        assert_eq!(check_trace(Path::new("target"), &sc, &crate::record::Recording::default()), Ok(()));
    }
}
