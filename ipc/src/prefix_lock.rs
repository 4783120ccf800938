//! One launcher per prefix: an advisory lock (`flock`) on `/tmp/smiarc-locks/<prefix>.lock`,
//! taken by `smiarc run` and `smiarc conformance` before they open the prefix's domain.
//!
//! Looking for live nodes alone ([`crate::domain::in_use_by`]) cannot tell two launchers
//! that start at the same instant apart: both look before either has a node. The lock can:
//! the kernel gives it to one of them, and releases it when its holder ends, also on
//! SIGKILL, so a stale file never blocks a later run. The holder writes its PID into the
//! file, and the refused launcher names it.
//!
//! The file is removed when the lock is dropped. A launcher that took the lock on a file
//! that another one removed in between (open, then unlink by the old holder, then lock)
//! checks that the path still names the inode it locked, and tries again if not.

use crate::error::IpcError;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::unix::fs::MetadataExt;
use std::os::unix::io::AsRawFd;
use std::path::PathBuf;

/// The folder of the lock files.
pub const LOCK_DIR: &str = "/tmp/smiarc-locks";

/// The lock file of a prefix.
pub fn lock_path(prefix: &str) -> PathBuf {
    PathBuf::from(LOCK_DIR).join(format!("{prefix}.lock"))
}

/// Why the lock was not taken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LockError {
    /// Another live process holds it (its PID, if it has written it yet).
    Held { pid: Option<u32> },
    /// The lock file could not be made or locked.
    Io(String),
}

impl std::fmt::Display for LockError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LockError::Held { pid: Some(p) } => write!(f, "in use by PID {p}"),
            LockError::Held { pid: None } => write!(f, "in use by another launcher"),
            LockError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for LockError {}

/// The held lock of a prefix; released (and its file removed) on drop.
#[derive(Debug)]
pub struct PrefixLock {
    file: File,
    path: PathBuf,
}

impl PrefixLock {
    /// Takes the prefix's lock without waiting.
    pub fn acquire(prefix: &str) -> Result<PrefixLock, LockError> {
        let io = |what: &str, e: std::io::Error| LockError::Io(format!("{what} {}: {e}", lock_path(prefix).display()));
        std::fs::create_dir_all(LOCK_DIR).map_err(|e| io("cannot make the folder of", e))?;
        let path = lock_path(prefix);
        for _ in 0..8 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| io("cannot open", e))?;
            if !try_flock(&file) {
                if !same_inode(&file, &path) {
                    continue; // a sweep removed it after we opened it
                }
                match holder_pid(&mut file, &path) {
                    // the holder let go while we read (it unlinks before it unlocks): again
                    None if !same_inode(&file, &path) => continue,
                    pid => return Err(LockError::Held { pid }),
                }
            }
            if same_inode(&file, &path) {
                write_pid(&mut file).map_err(|e| io("cannot write", e))?;
                return Ok(PrefixLock { file, path });
            }
            // the old holder removed the file after we opened it: take the new one
        }
        Err(LockError::Io(format!("{}: the lock file keeps changing", path.display())))
    }
}

impl Drop for PrefixLock {
    fn drop(&mut self) {
        // unlink while still holding the lock, so no one locks a file about to vanish
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.set_len(0);
    }
}

/// Claims a prefix for a launcher: its lock, and no live process of a stack started by
/// hand on it (monitors do not count). The error says who holds it, e.g.
/// "prefix `smiarc` is in use by PID 42".
pub fn claim(prefix: &str) -> Result<PrefixLock, IpcError> {
    // a bad prefix names no lock file: say so, not that the file cannot be opened
    smiarc_contract::services::check_prefix(prefix)?;
    let lock = PrefixLock::acquire(prefix).map_err(|lock| IpcError::PrefixLocked { prefix: prefix.into(), lock })?;
    match crate::domain::in_use_by(prefix) {
        None => Ok(lock),
        Some(pids) => Err(IpcError::PrefixInUse { prefix: prefix.into(), pids }),
    }
}

/// Removes the prefix's leftovers ([`crate::domain::remove_leftovers`]) if no launcher
/// holds the prefix (its lock is taken for the removal, so no launcher starts on it
/// meanwhile): for a process that only watched a stack and leaves after its launcher,
/// whose own removal found the watcher's node alive. Whether they were removed.
pub fn remove_leftovers_if_unclaimed(prefix: &str) -> bool {
    match PrefixLock::acquire(prefix) {
        Ok(_held) => crate::domain::remove_leftovers(prefix).unwrap_or(false),
        Err(_) => false,
    }
}

/// Removes the lock files no live process holds (what SIGKILLed launchers left); returns
/// how many.
pub fn remove_stale_locks() -> usize {
    sweep_stale_locks(false).len()
}

/// The lock files no live process holds, removed unless `dry_run` (sorted). Finding one
/// takes its lock for a moment, which changes nothing.
pub fn sweep_stale_locks(dry_run: bool) -> Vec<PathBuf> {
    let Ok(dir) = std::fs::read_dir(LOCK_DIR) else { return vec![] };
    let mut stale = vec![];
    for entry in dir.flatten() {
        let path = entry.path();
        let Ok(file) = OpenOptions::new().read(true).write(true).open(&path) else { continue };
        if try_flock(&file) && same_inode(&file, &path) && (dry_run || std::fs::remove_file(&path).is_ok()) {
            stale.push(path);
        }
    }
    stale.sort();
    stale
}

fn try_flock(file: &File) -> bool {
    // SAFETY: flock on a valid, open descriptor; no memory is passed.
    unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 }
}

fn same_inode(file: &File, path: &std::path::Path) -> bool {
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
        _ => false,
    }
}

fn write_pid(file: &mut File) -> std::io::Result<()> {
    file.set_len(0)?;
    file.seek(SeekFrom::Start(0))?;
    write!(file, "{}", std::process::id())?;
    file.flush()
}

/// The holder's PID: it writes it just after taking the lock, so a launcher that lost a
/// race by microseconds waits for it a little (at most 200 ms).
/// The holder's PID, waited for (bounded: it writes it right after it locks); none when the
/// file was unlinked meanwhile (the holder released it).
fn holder_pid(file: &mut File, path: &std::path::Path) -> Option<u32> {
    for _ in 0..100 {
        if let Some(p) = read_pid(file) {
            return Some(p);
        }
        if !same_inode(file, path) {
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    None
}

fn read_pid(file: &mut File) -> Option<u32> {
    let mut s = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.read_to_string(&mut s).ok()?;
    s.trim().parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_prefix_is_refused_with_the_holders_pid() {
        let p = format!("locktest{}", std::process::id());
        let held = PrefixLock::acquire(&p).expect("first");
        // a second open file description of the same file: flock conflicts within one
        // process too
        assert_eq!(PrefixLock::acquire(&p).unwrap_err(), LockError::Held { pid: Some(std::process::id()) });
        drop(held);
        assert!(!lock_path(&p).exists(), "the file goes with the lock");
        let again = PrefixLock::acquire(&p).expect("free again after drop");
        drop(again);
    }

    #[test]
    fn a_stale_lock_file_is_taken_and_swept() {
        let p = format!("lockstale{}", std::process::id());
        std::fs::create_dir_all(LOCK_DIR).unwrap();
        std::fs::write(lock_path(&p), "999999999").unwrap();
        let held = PrefixLock::acquire(&p).expect("a file no one locks is free");
        drop(held);
        std::fs::write(lock_path(&p), "1").unwrap();
        assert!(remove_stale_locks() >= 1);
        assert!(!lock_path(&p).exists());
    }
}
