//! The messages `simulate` records: what the stack's processes would publish, built from
//! the one-process loop's state. There is no clock: header stamps are 0 (MCAP log and
//! publish times are then the plant time t_k), the run id is 0, seq counts from 1.

use super::StepMeta;
use smiarc_contract::messages::MAX_PARAMS;
use smiarc_contract::messages::{bounds_status, command_status, sample_status, telemetry_flags, Bounds, Header};
use smiarc_controller::ControlOutput;
use smiarc_identifier::smi::{SmiStatus, SmiStep};
use smiarc_identifier::SmiCore;

/// The meta of period k: the plant is armed throughout; flags from the output.
pub fn step_meta(k: u64, out: &ControlOutput, bounds_applied: bool) -> StepMeta {
    let sat = out.saturated;
    StepMeta {
        seq: k + 1,
        stamp_ns: 0,
        run_id: 0,
        k,
        compute_ns: 0,
        sample_stamp_ns: 0,
        flags: if sat { telemetry_flags::SATURATED } else { 0 }
            | if bounds_applied { telemetry_flags::BOUNDS_APPLIED } else { 0 },
        plant_status: sample_status::ARMED,
        command_status: if sat { command_status::SATURATED } else { 0 },
    }
}

fn pad(v: &[f64]) -> [f64; MAX_PARAMS] {
    let mut a = [0.0; MAX_PARAMS];
    a[..v.len()].copy_from_slice(v);
    a
}

/// The bounds message of SMI step `step`, computed at sample `sample_k`.
pub fn bounds(smi: &SmiCore, step: &SmiStep, sample_k: u64, residual: f64) -> Bounds {
    let (bl, bu) = smi.bounds();
    let p = bl.len();
    let c = smi.counters();
    let shape = smi.obe().shape();
    let mut diag = [0.0; MAX_PARAMS];
    for (i, d) in diag.iter_mut().enumerate().take(p) {
        *d = shape[(i, i)];
    }
    Bounds {
        header: Header { seq: step.k, stamp_ns: 0, run_id: 0 },
        smi_k: step.k,
        sample_k,
        p: p as u32,
        status: match step.status {
            SmiStatus::Updated => bounds_status::UPDATED,
            SmiStatus::Skipped => bounds_status::SKIPPED,
            SmiStatus::Diverged(_) => bounds_status::DIVERGED,
            SmiStatus::Reset(_) => bounds_status::RESET,
            SmiStatus::NoData => bounds_status::NO_DATA,
        },
        evidence: if step.consistent { smiarc_contract::messages::bounds_evidence::CONSISTENT } else { 0 },
        _reserved: 0,
        beta_l: pad(bl),
        beta_u: pad(bu),
        theta_c: pad(smi.obe().center().as_slice()),
        diag_p: diag,
        updates: c.updates,
        skipped: c.skipped,
        divergences: c.divergences,
        resets: c.resets,
        samples_lost: 0,
        residual_true: residual,
    }
}
