//! Progress bars and logs of the `smiarc` command.
//!
//! * [`Progress`]: an indicatif bar on stderr for runs that take more than about 2 s of
//!   wall time; never shown when stdout or stderr is not a terminal, with `--json` or with
//!   `--quiet`. It is fed from the runs' progress hooks, which only observe.
//! * [`init_logging`]: `tracing` events to stderr, filtered by `RUST_LOG` (nothing without it).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Runs projected to take less wall time than this get no bar.
pub const MIN_WALL: Duration = Duration::from_secs(2);

/// Whether a bar may be drawn at all (stdout and stderr are terminals, no --json/--quiet).
pub fn wanted(json: bool, quiet: bool) -> bool {
    !json && !quiet && std::io::stdout().is_terminal() && std::io::stderr().is_terminal()
}

/// A progress bar that appears only once the run is projected to last longer than
/// [`MIN_WALL`].
pub struct Progress {
    enabled: bool,
    started: Instant,
    total: u64,
    offset: u64,
    label: String,
    bar: Option<ProgressBar>,
}

impl Progress {
    /// `total`: units (control periods) of the whole job; `enabled`: see [`wanted`].
    pub fn new(label: &str, total: u64, enabled: bool) -> Self {
        Progress { enabled, started: Instant::now(), total: total.max(1), offset: 0, label: label.into(), bar: None }
    }

    /// A bar that is never drawn.
    pub fn hidden() -> Self {
        Self::new("", 1, false)
    }

    /// Counts later updates from `offset` (for jobs made of several runs) under `label`.
    pub fn stage(&mut self, label: &str, offset: u64) {
        self.offset = offset;
        self.label = label.to_string();
        if let Some(b) = &self.bar {
            b.set_message(self.label.clone());
        }
    }

    /// `done` units of the current stage are done.
    pub fn update(&mut self, done: u64) {
        if !self.enabled {
            return;
        }
        let pos = (self.offset + done).min(self.total);
        if self.bar.is_none() {
            let el = self.started.elapsed();
            let projected = if pos > 0 {
                el.mul_f64(self.total as f64 / pos as f64)
            } else if el >= MIN_WALL {
                MIN_WALL
            } else {
                Duration::ZERO
            };
            if el < Duration::from_millis(250) || projected < MIN_WALL {
                return;
            }
            let bar = ProgressBar::with_draw_target(Some(self.total), ProgressDrawTarget::stderr());
            let style = ProgressStyle::with_template("{msg:>12} [{wide_bar}] {percent:>3}% {elapsed} (eta {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> ");
            bar.set_style(style);
            bar.set_message(self.label.clone());
            self.bar = Some(bar);
        }
        if let Some(b) = &self.bar {
            b.set_position(pos);
        }
    }

    /// Removes the bar (also on drop).
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Logs (`tracing`) to stderr, filtered by `RUST_LOG` (e.g. `RUST_LOG=smiarc=debug`);
/// without `RUST_LOG` nothing is logged (errors are printed as one line by `main`).
pub fn init_logging() {
    use tracing_subscriber::filter::{EnvFilter, LevelFilter};
    let filter = EnvFilter::builder().with_default_directive(LevelFilter::OFF.into()).from_env_lossy();
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(true)
        .try_init();
}
