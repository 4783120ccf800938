//! Run folders: `runs/<id>/` by default (`--out DIR` picks another), id =
//! `<UTC date>-<time>-<scenario>-<controller>-<pid>` so runs never collide.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// UTC "YYYYMMDD-HHMMSS" of now.
pub fn utc_stamp() -> String {
    let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // civil-from-days (H. Hinnant)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, (rem / 60) % 60, rem % 60)
}

/// Creates and returns the run folder: `out` if given, else `runs/<id>`.
pub fn create(out: Option<&Path>, scenario: &str, controller: &str) -> std::io::Result<PathBuf> {
    let dir = match out {
        Some(p) => p.to_path_buf(),
        None => {
            PathBuf::from("runs").join(format!("{}-{}-{}-{}", utc_stamp(), scenario, controller, std::process::id()))
        }
    };
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}
