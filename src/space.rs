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

/// Free bytes on the file system of `dir` (or of its nearest existing parent).
pub fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let mut p = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    while !p.exists() {
        p = p.parent().filter(|q| !q.as_os_str().is_empty()).unwrap_or(Path::new("."));
    }
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
    // SAFETY: a valid NUL-terminated path and a zeroed out-struct of the right type.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
}

/// Bytes a period takes in run.mcap, at least (measured: ~180 with protobuf + zstd, see
/// docs/recording.md; an estimate on the low side).
const MCAP_BYTES_PER_PERIOD: u64 = 16;

/// A recording that surely does not fit on the disk of `dir` (bytes).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the recording of duration_s = {duration_s} s would need at least {} ({rows} rows) and {} has {} free; give --trace-every N, a shorter --duration or another --out",
    human(*need),
    dir.display(),
    human(*free)
)]
pub struct NoSpace {
    pub duration_s: f64,
    pub need: u64,
    pub rows: u64,
    pub dir: std::path::PathBuf,
    pub free: u64,
}

/// An error (one line) when the recording surely does not fit on the disk of `dir`.
pub fn check_trace(dir: &Path, sc: &Scenario, rec: &crate::record::Recording) -> Result<(), NoSpace> {
    let (rows, csv) = trace_bytes(sc, rec.every);
    let need = if rec.csv { csv } else { 0 } + if rec.mcap { rows.saturating_mul(MCAP_BYTES_PER_PERIOD) } else { 0 };
    match free_bytes(dir) {
        Some(free) if need > free => {
            Err(NoSpace { duration_s: sc.duration_s, need, rows, dir: dir.to_path_buf(), free })
        }
        _ => Ok(()),
    }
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
}
