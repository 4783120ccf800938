//! Command-line options every stack process takes. The launcher passes them; a person
//! starting a process alone gives them by hand (each process has `--help`).

use clap::{Args, ValueEnum};
use smiarc_contract::{load_scenario, ConfigError, Scenario};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// The plant integrates sample k only after the command answering k arrived: the same
    /// trajectory as `smiarc simulate`, bit for bit.
    Lockstep,
    /// The plant runs on the wall clock at the scenario rate, with deadlines.
    Realtime,
}

impl Mode {
    pub fn as_str(&self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WaitMode {
    /// Busy-poll on a pinned core (lowest latency; the core is the controller's alone).
    Spin,
    /// Block on the plant's sample-ready event (frees the core; tens of µs across cores).
    Event,
    /// After each command, sleep until shortly before the next sample is due (its
    /// timestamp + h − margin), then busy-poll. Meant for SCHED_FIFO (`--rt-priority`):
    /// the controller then preempts anything else on its core when a sample is due, yet
    /// uses only part of the core, so the kernel's RT throttling never stops it.
    Paced,
}

/// Options shared by plant-sim, controller and identifier.
#[derive(Debug, Clone, Args)]
pub struct StackArgs {
    /// Service-name prefix: isolates this stack from others on the machine.
    #[arg(long, default_value = "smiarc")]
    pub prefix: String,
    /// Run id: messages of other runs are rejected. 0 = pick one from the clock.
    #[arg(long, default_value_t = 0)]
    pub run_id: u64,
    /// Scenario: embedded name or TOML path.
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Scenario override KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Simulated duration, s (overrides duration_s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// lockstep or realtime.
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    pub mode: Mode,
    /// Folder for this process's report, histograms and log (default: the working directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Wait this long (s) for peers and for Start before giving up.
    #[arg(long, default_value_t = 10.0)]
    pub peer_timeout: f64,
}

impl StackArgs {
    pub fn scenario(&self) -> Result<Scenario, ConfigError> {
        let mut sets = self.set.clone();
        if let Some(d) = self.duration {
            sets.push(format!("duration_s={d}"));
        }
        load_scenario(&self.scenario, &sets)
    }

    pub fn out_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from("."))
    }

    /// The run id, or one derived from the clock and pid if 0 was given.
    pub fn effective_run_id(&self) -> u64 {
        if self.run_id != 0 {
            self.run_id
        } else {
            fresh_run_id()
        }
    }
}

/// A fresh non-zero run id (clock ⊕ pid, mixed).
pub fn fresh_run_id() -> u64 {
    let mut x = crate::clock::now_ns() ^ ((std::process::id() as u64) << 32) ^ 0x9E37_79B9_7F4A_7C15;
    // splitmix64 finaliser
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (x ^ (x >> 31)).max(1)
}
