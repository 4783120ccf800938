//! `smiarc zenoh-bridge`'s options.

use crate::session::ZenohArgs;
use clap::{Parser, ValueEnum};
use smiarc_ipc::StackArgs;

/// Which end of the link a bridge is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Side {
    /// Next to the plant and the controller (started by `smiarc run --remote`): samples
    /// and control out, bounds and the identifier's status in.
    Stack,
    /// On the identifier's host: samples and control in (into a local iceoryx2 prefix),
    /// bounds and status out.
    Identifier,
}

#[derive(Debug, Parser)]
#[command(
    name = "zenoh-bridge",
    about = "Forwards a stack's identifier traffic between iceoryx2 and Zenoh (docs/distributed.md)"
)]
pub struct BridgeArgs {
    /// `--prefix` is the local iceoryx2 domain: the stack's own on the stack side, the
    /// identifier host's (another one) on the identifier side.
    #[command(flatten)]
    pub stack: StackArgs,
    #[arg(long, value_enum)]
    pub side: Side,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Identifier side: the stack's prefix, which names the Zenoh keys (default: --prefix).
    #[arg(long)]
    pub stack_prefix: Option<String>,
    /// Stack side: longest time a sample waits in a batch, ms (a batch also closes at each
    /// SMI instant, so that batching does not delay the bounds).
    #[arg(long, default_value_t = 5.0)]
    pub batch_ms: f64,
    /// The other side is reported silent (link down, peer gone) after this long without
    /// a message from it, ms (heartbeats come every 50 ms; on a loaded host a bridge's
    /// thread was measured waiting up to ~0.7 s for a core, which shorter timeouts report
    /// as outages).
    #[arg(long, default_value_t = 500.0)]
    pub link_timeout_ms: f64,
    /// Stack side, real time: the thread that drains the samples runs SCHED_FIFO at this
    /// priority (0 = default scheduler), below the plant's (60), above every
    /// default-scheduled process on the plant's core: measured on the loaded 2-core VM, the
    /// default-scheduled thread waited up to ~0.4 s for the core, most of the 0.5 s sample
    /// buffer. It naps when idle and uses ~1 % of a core. Zenoh's own threads stay on the
    /// default scheduler. Where not permitted it warns once and goes on.
    #[arg(long, default_value_t = 1)]
    pub rt_priority: i32,
    /// Identifier side: start `smiarc identifier` on --prefix with the run's id and
    /// scenario (asked from the stack side), and start it again if it dies during the run.
    #[arg(long)]
    pub spawn_identifier: bool,
    /// Identifier side: the spawned identifier's `--rt-priority` (SCHED_FIFO in real time;
    /// 0 = the default scheduler). 20, the identifier's own default, is for a host of its
    /// own; where the identifier side shares the stack's cores (a test on one machine) 0
    /// keeps it from taking the real-time budget of the plant's core.
    #[arg(long, default_value_t = 20)]
    pub identifier_rt_priority: i32,
    /// Identifier side: restarts of a dead identifier allowed per run.
    #[arg(long, default_value_t = 3)]
    pub max_restarts: u32,
    /// Identifier side: the spawned identifier reports the plant stale after this long
    /// without a sample, s (longer than locally: a link outage delays samples).
    #[arg(long, default_value_t = 10.0)]
    pub identifier_stale_s: f64,
    /// Identifier side: how long to wait for the stack side to answer, s.
    #[arg(long, default_value_t = 30.0)]
    pub wait_s: f64,
}

impl BridgeArgs {
    /// The prefix that names the Zenoh keys.
    pub fn key_prefix(&self) -> &str {
        self.stack_prefix.as_deref().unwrap_or(&self.stack.prefix)
    }
}
