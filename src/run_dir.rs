//! Run folders: `runs/<id>/` by default (`--out DIR` picks another), id =
//! `<UTC date>-<time>-<scenario>-<controller>-<pid>` so runs never collide.

mod error;

pub use error::RunDirError;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The files of a run folder, by name, and typed reads of its JSON reports
/// (docs/run-folder.md lists them all).
pub mod files {
    use serde::de::DeserializeOwned;
    use smiarc_contract::messages::Role;
    use std::path::Path;

    /// The resolved scenario every process of the run read.
    pub const SCENARIO: &str = "scenario.toml";
    /// The run's results (see [`crate::summary::Summary`]).
    pub const SUMMARY: &str = "summary.json";
    /// The recording (docs/recording.md).
    pub const MCAP: &str = "run.mcap";
    /// The full-rate trace (`--csv`).
    pub const TRACE_CSV: &str = "trace.csv";
    pub const FIG1: &str = smiarc_plots::FIG1_FILE;
    pub const FIG2: &str = smiarc_plots::FIG2_FILE;
    pub const LATENCY_PNG: &str = smiarc_plots::LATENCY_FILE;
    /// The conformance suite's rows.
    pub const CONFORMANCE: &str = "conformance.json";

    /// A process's log: `<role>.log`.
    pub fn log(role: Role) -> String {
        format!("{}.log", role.name())
    }

    /// A process's report: `<role>.json`.
    pub fn report(role: Role) -> String {
        format!("{}.json", role.name())
    }

    /// Reads `<role>.json` as its typed report (`None`: missing or not that report).
    pub fn read_report<T: DeserializeOwned>(dir: &Path, role: Role) -> Option<T> {
        let text = std::fs::read_to_string(dir.join(report(role))).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Reads `summary.json`.
    pub fn read_summary(dir: &Path) -> Result<crate::summary::Summary, super::RunDirError> {
        let path = dir.join(SUMMARY);
        let text = std::fs::read_to_string(&path)
            .map_err(|source| super::RunDirError::ReadSummary { path: path.clone(), source })?;
        serde_json::from_str(&text).map_err(|source| super::RunDirError::ParseSummary { path, source })
    }
}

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

/// What wrote a folder: the kind of run `--out` may write into again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Simulate,
    Run,
    Compare,
    Conformance,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Simulate => "simulate",
            Kind::Run => "run",
            Kind::Compare => "compare",
            Kind::Conformance => "conformance",
        }
    }
}

/// The kind of run folder `dir` is, from what it holds (`None`: not a run folder).
pub fn kind_of(dir: &Path) -> Option<Kind> {
    let compare_run = |k: &smiarc_controller::ControllerKind| dir.join(k.as_str()).join("summary.json").is_file();
    if dir.join(crate::compare::TABLE_FILE).is_file() || smiarc_controller::ControllerKind::ALL.iter().any(compare_run)
    {
        return Some(Kind::Compare);
    }
    if dir.join(files::log(smiarc_contract::messages::Role::Controller)).is_file() {
        return Some(Kind::Run);
    }
    if dir.join(files::SUMMARY).is_file() {
        // a stack run's summary has the stack's fields (flattened into it)
        return files::read_summary(dir).ok().map(|s| if s.stack.is_some() { Kind::Run } else { Kind::Simulate });
    }
    dir.join("plant.log").is_file().then_some(Kind::Conformance)
}

/// Checks that a run of `kind` may write into `--out dir`: a new or empty folder, a run
/// folder of the same kind (written again), or anything with `force`.
pub fn check_out(dir: &Path, kind: Kind, force: bool) -> Result<(), RunDirError> {
    let mut entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(_) if dir.exists() && !dir.is_dir() => return Err(RunDirError::NotAFolder { dir: dir.into() }),
        Err(source) => return Err(RunDirError::Unreadable { dir: dir.into(), source }),
    };
    if force || entries.next().is_none() {
        return Ok(());
    }
    match kind_of(dir) {
        Some(k) if k == kind => Ok(()),
        found => Err(RunDirError::Occupied { dir: dir.into(), found, want: kind }),
    }
}

/// Checks `out` (see [`check_out`]) and creates the folder: `out`, or `default`.
pub fn prepare(out: Option<&Path>, default: PathBuf, kind: Kind, force: bool) -> Result<PathBuf, RunDirError> {
    if let Some(o) = out {
        check_out(o, kind, force)?;
    }
    let dir = out.map(Path::to_path_buf).unwrap_or(default);
    std::fs::create_dir_all(&dir).map_err(|source| RunDirError::Create { dir: dir.clone(), source })?;
    Ok(dir)
}

/// The default run folder `runs/<id>` of a run.
pub fn default_dir(scenario: &str, controller: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-{}-{}-{}", utc_stamp(), scenario, controller, std::process::id()))
}
