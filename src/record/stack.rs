//! What `smiarc run` records: the launcher's view of the stack. It subscribes to the
//! controller's telemetry, the identifier's bounds and the processes' status (as it did
//! before run.mcap), and to nothing on the loop's critical path: the sample and command
//! of each period are rebuilt from the telemetry, which carries the sample the
//! controller answered (`sample_k`, `t`, `xbar`, `u_applied`, `plant_status`) and the
//! command it sent (`u`, flags). Their header is the telemetry's (seq, stamp, run id).

use super::mcap::Channel;
use super::StepMeta;
use smiarc_contract::messages::{command_status, telemetry_flags, Command, PlantSample, Telemetry};

/// The channels of a `run` recording.
pub const CHANNELS: [Channel; 6] =
    [Channel::Sample, Channel::Command, Channel::Telemetry, Channel::Bounds, Channel::Status, Channel::Events];

/// The meta of a period from its telemetry.
pub fn telemetry_meta(t: &Telemetry) -> StepMeta {
    let mut cs = 0;
    if t.flags & telemetry_flags::SATURATED != 0 {
        cs |= command_status::SATURATED;
    }
    if t.flags & telemetry_flags::BOUNDS_STALE != 0 {
        cs |= command_status::BOUNDS_STALE;
    }
    StepMeta {
        seq: t.header.seq,
        stamp_ns: t.header.stamp_ns,
        run_id: t.header.run_id,
        k: t.sample_k,
        compute_ns: t.compute_ns,
        sample_stamp_ns: t.sample_stamp_ns,
        flags: t.flags,
        plant_status: t.plant_status,
        command_status: cs,
    }
}

/// The plant sample a telemetry message answered (its header is the telemetry's).
pub fn sample_of(t: &Telemetry) -> PlantSample {
    PlantSample {
        header: t.header,
        k: t.sample_k,
        t: t.t,
        xbar: t.xbar,
        u_applied: t.u_applied,
        order: t.order,
        status: t.plant_status,
    }
}

/// The command a telemetry message reports (its header is the telemetry's).
pub fn command_of(t: &Telemetry) -> Command {
    Command { header: t.header, sample_k: t.sample_k, u: t.u, status: telemetry_meta(t).command_status, _reserved: 0 }
}
