//! The bench harness's errors are the root crate's ([`smiarc::Error`]): the harness drives
//! the same stack, launcher and monitor, and meets the same kinds of failure (an iceoryx2
//! port, a launch, a file, a stack run, `smiarc top`); a partner that misbehaves is an
//! `Error::Run` with what it did. A case's error is reported as a line in its row.

pub use smiarc::Error as BenchError;
