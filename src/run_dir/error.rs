//! Why a run folder cannot be written into, or its summary read.

use super::Kind;
use std::path::PathBuf;

/// What `--out` or a run folder's summary failed on.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("--out {}: not a folder", dir.display())]
    NotAFolder { dir: PathBuf },
    #[error("--out {}: {source}", dir.display())]
    Unreadable { dir: PathBuf, source: std::io::Error },
    /// `--out` is not empty and holds no run of this kind (`found`: the kind it holds).
    #[error("--out {}: the folder is not empty and {}; give a new or empty folder, or --force", dir.display(), holds(*found, *want))]
    Occupied { dir: PathBuf, found: Option<Kind>, want: Kind },
    #[error("cannot create the run folder {}: {source}", dir.display())]
    Create { dir: PathBuf, source: std::io::Error },
    #[error("cannot read {}: {source}", path.display())]
    ReadSummary { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    ParseSummary { path: PathBuf, source: serde_json::Error },
}

fn holds(found: Option<Kind>, want: Kind) -> String {
    match found {
        Some(k) => format!("holds a `{}` run, not a `{}` one", k.name(), want.name()),
        None => "is not a run folder".into(),
    }
}
