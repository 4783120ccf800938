//! The program of a plant-side command line (`run --plant-cmd`, `conformance --plant`):
//! a leading word `smiarc` is this executable (so `cargo run -- run --plant-cmd "smiarc
//! drive-bridge …"` works without `smiarc` on PATH); a word with a `/` is a path; any
//! other word is looked up on PATH. A program that is not there is an error naming it,
//! before anything is started or written.

use std::path::{Path, PathBuf};

/// Why a plant-side command line names no program.
#[derive(Debug, thiserror::Error)]
pub enum PlantCmdError {
    #[error("cannot find this executable (for `smiarc`): {0}")]
    ThisExecutable(std::io::Error),
    #[error("`{0}`: no such executable file")]
    NoFile(String),
    #[error("`{0}`: no such program on PATH (give a path, or `smiarc …` for this executable)")]
    NotOnPath(String),
    /// The option (`--plant`, `--plant-cmd`) is empty.
    #[error("{0} is empty")]
    Empty(String),
    /// The option's program, as [`program`] found it not.
    #[error("{what}: {source}")]
    Option { what: String, source: Box<PlantCmdError> },
}

/// The executable `word` names (see the module documentation).
pub fn program(word: &str) -> Result<PathBuf, PlantCmdError> {
    if word == "smiarc" {
        return std::env::current_exe().map_err(PlantCmdError::ThisExecutable);
    }
    if word.contains('/') {
        let p = PathBuf::from(word);
        return if is_executable(&p) { Ok(p) } else { Err(PlantCmdError::NoFile(word.into())) };
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(word))
        .find(|p| is_executable(p))
        .ok_or_else(|| PlantCmdError::NotOnPath(word.into()))
}

/// The words of a command line (separated by spaces, no quoting) with the first resolved
/// by [`program`]; `what` names the option in errors.
pub fn resolve(line: &str, what: &str) -> Result<(PathBuf, Vec<String>), PlantCmdError> {
    let mut words = line.split_whitespace().map(String::from);
    let first = words.next().ok_or_else(|| PlantCmdError::Empty(what.into()))?;
    let prog = program(&first).map_err(|e| PlantCmdError::Option { what: what.into(), source: Box::new(e) })?;
    Ok((prog, words.collect()))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smiarc_is_this_executable_and_missing_programs_are_named() {
        assert_eq!(program("smiarc").unwrap(), std::env::current_exe().unwrap());
        assert!(program("sh").is_ok());
        let e = program("no-such-program-17").unwrap_err();
        assert!(matches!(&e, PlantCmdError::NotOnPath(w) if w == "no-such-program-17"), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("no-such-program-17") && !e.contains('\n'), "{e}");
        assert!(matches!(program("/no/such/file"), Err(PlantCmdError::NoFile(_))));
        let (p, rest) = resolve("smiarc drive-bridge --drive 1.2.3.4:5", "--plant-cmd").unwrap();
        assert_eq!(p, std::env::current_exe().unwrap());
        assert_eq!(rest, ["drive-bridge", "--drive", "1.2.3.4:5"]);
        assert_eq!(resolve("  ", "--plant").unwrap_err().to_string(), "--plant is empty");
    }
}
