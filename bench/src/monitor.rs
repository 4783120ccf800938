//! The observer of the `stack-spin-top` case: `smiarc top` attached to the running
//! stack, in a process of its own (`latency top --prefix P --seconds S`), with the same
//! attach, read and draw code as the interactive monitor (`smiarc::top::observe`), drawn
//! into an off-screen ratatui `TestBackend` (a benchmark has no terminal). Comparing the
//! case with `stack-spin` (the same stack, nothing attached), in the same rounds, shows
//! what attaching a monitor costs the loop.

use crate::error::BenchError;
use ratatui::backend::TestBackend;
use ratatui::Terminal;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long the observer waits for the stack's launcher to appear.
const WAIT_FOR_STACK: Duration = Duration::from_secs(30);

/// The observer process: waits for the stack on `prefix`, then watches it until it is
/// gone or `seconds` have passed; prints the health messages it received.
pub fn observer_main(prefix: &str, seconds: f64) -> Result<(), BenchError> {
    let until = Instant::now() + WAIT_FOR_STACK;
    while smiarc_ipc::domain::in_use_by(prefix).is_none() {
        if Instant::now() > until {
            return Err(format!("no stack on `{prefix}` within {WAIT_FOR_STACK:?}").into());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // the size of a terminal a person would watch it in
    let mut term =
        Terminal::new(TestBackend::new(120, 40)).map_err(BenchError::io("cannot make the off-screen terminal"))?;
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut frames = 0u64;
    // until the stack is gone (checked every 10 frames, ~1 s) or the time is up
    let go = || {
        frames += 1;
        Instant::now() < end && (!frames.is_multiple_of(10) || smiarc_ipc::domain::in_use_by(prefix).is_some())
    };
    let received = smiarc::top::observe(&mut term, prefix, go)?;
    println!("{received}");
    Ok(())
}

/// An observer process started by the case.
pub struct Observer(Child);

impl Observer {
    /// Starts `latency top` (this executable) on `prefix` for `seconds`.
    pub fn start(prefix: &str, seconds: f64) -> Result<Self, BenchError> {
        let exe = std::env::current_exe().map_err(BenchError::io("cannot find this executable"))?;
        let child = Command::new(exe)
            .args(["top", "--prefix", prefix, "--seconds", &seconds.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(BenchError::io("cannot start the monitor"))?;
        Ok(Observer(child))
    }

    /// Ends the observer (bounded: killed after `grace`); the health messages it
    /// received, or why it failed.
    pub fn finish(mut self, grace: Duration) -> Result<u64, BenchError> {
        let until = Instant::now() + grace;
        while self.0.try_wait().map_err(BenchError::io("cannot wait for the monitor"))?.is_none() {
            if Instant::now() > until {
                let _ = self.0.kill();
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let out = self.0.wait_with_output().map_err(BenchError::io("cannot read the monitor's output"))?;
        let text = String::from_utf8_lossy(&out.stdout);
        match text.trim().parse::<u64>() {
            Ok(n) if out.status.success() => Ok(n),
            _ => {
                Err(format!("the monitor failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim())
                    .into())
            }
        }
    }
}
