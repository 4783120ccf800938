//! The root crate's error: one enum, [`Error`], with a variant per kind of failure the
//! commands meet (ethercrab's style: nested kinds, each keeping its own typed error).
//! `Display` gives the line `smiarc` prints after `error:`.

use smiarc_contract::ConfigError;
use smiarc_ipc::launch::LaunchError;
use smiarc_ipc::IpcError;

/// Why a command (`run`, `conformance`, `inject`, `top`, `identify`, …) failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scenario or an override is invalid (names the field).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run folder's `scenario.toml` is invalid.
    #[error("{}: {source}", path.display())]
    ScenarioFile { path: std::path::PathBuf, source: ConfigError },
    /// An iceoryx2 domain, service or port could not be opened, or the prefix is taken.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Another launcher or a stack started by hand holds the prefix.
    #[error("{0}: pass --prefix NAME for a second stack")]
    PrefixTaken(IpcError),
    /// `--controller` names no controller.
    #[error(transparent)]
    Controller(#[from] smiarc_controller::UnknownController),
    /// Starting the stack's processes failed.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The recording (`run.mcap`, `trace.csv`) could not be written or read.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// `--out` cannot be written into, or a run folder's summary read.
    #[error(transparent)]
    RunDir(#[from] crate::run_dir::RunDirError),
    /// The recording would not fit on the disk, or `--out` is not writable.
    #[error(transparent)]
    Space(#[from] crate::space::SpaceError),
    /// A plant-side command line names no program.
    #[error(transparent)]
    PlantCmd(#[from] crate::plant_cmd::PlantCmdError),
    /// `--live`: the Foxglove server could not serve.
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] smiarc_plots::PlotError),
    /// Offline identification on a trace failed (or its options are bad).
    #[error(transparent)]
    Identify(#[from] crate::identify::IdentifyError),
    /// `smiarc doctor`: `--seconds` out of range.
    #[error(transparent)]
    Doctor(#[from] crate::doctor::BadSeconds),
    /// `smiarc top` could not attach or draw.
    #[error(transparent)]
    Top(#[from] crate::top::TopError),
    /// A file or the OS refused a step (`what` says which, e.g. "cannot write the trace").
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
    /// The scenario could not be written for the processes (TOML).
    #[error("cannot write the scenario: {0}")]
    ScenarioToml(#[from] toml::ser::Error),
    /// A report could not be written as JSON.
    #[error("cannot write JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A command's own check or set-up step, in its words (a run folder, a file, a stack
    /// that failed during its run).
    #[error("{0}")]
    Run(String),
}

impl Error {
    /// What claiming a prefix failed on: a prefix someone holds gets the hint to pass
    /// another one; an invalid prefix is just that.
    pub fn claim(e: IpcError) -> Error {
        match e {
            IpcError::PrefixLocked { .. } | IpcError::PrefixInUse { .. } => Error::PrefixTaken(e),
            e => Error::Ipc(e),
        }
    }

    /// An [`Error::Io`] maker for `map_err`: `what` failed with the I/O error it gets.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Error {
        let what = what.into();
        move |source| Error::Io { what, source }
    }
}

impl From<String> for Error {
    fn from(s: String) -> Error {
        Error::Run(s)
    }
}

impl From<crate::identify::OptionError> for Error {
    fn from(e: crate::identify::OptionError) -> Error {
        Error::Identify(e.into())
    }
}

impl From<&str> for Error {
    fn from(s: &str) -> Error {
        Error::Run(s.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_prefix_gets_the_hint_and_a_bad_one_does_not() {
        let held = Error::claim(IpcError::PrefixInUse { prefix: "s".into(), pids: vec![42] });
        assert_eq!(held.to_string(), "prefix `s` is in use by PID 42: pass --prefix NAME for a second stack");
        let Err(e) = smiarc_ipc::prefix_lock::claim("a/b") else { panic!("a bad prefix was claimed") };
        let bad = Error::claim(e);
        assert!(matches!(bad, Error::Ipc(IpcError::Prefix(_))), "{bad:?}");
        assert_eq!(bad.to_string(), "prefix `a/b` may only hold letters, digits, `_` and `-` (found `/`)");
    }
}
