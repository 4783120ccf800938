//! Each process leaves `<role>.json` in the run folder when it ends: its counters and
//! latency percentiles. The launcher merges them into `summary.json`.

use serde::Serialize;
use std::path::Path;

/// Writes `value` as pretty JSON to `<dir>/<role>.json` (atomically: temp file + rename).
pub fn write_report<T: Serialize>(dir: &Path, role: &str, value: &T) -> std::io::Result<()> {
    let json = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    let tmp = dir.join(format!(".{role}.json.tmp"));
    std::fs::write(&tmp, json + "\n")?;
    std::fs::rename(tmp, dir.join(format!("{role}.json")))
}

/// Reads `<dir>/<role>.json`.
pub fn read_report(dir: &Path, role: &str) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join(format!("{role}.json"))).ok()?;
    serde_json::from_str(&text).ok()
}
