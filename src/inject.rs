//! `smiarc inject`: a fault-injecting publisher, for tests and for people checking a
//! bridge. It joins a running stack (same prefix and scenario) and publishes deliberately
//! bad samples, commands or bounds; every one must be rejected and counted by its
//! receivers, and none applied.

use smiarc_contract::messages::{Bounds, Command, Header, PlantSample, MAX_PARAMS};
use smiarc_contract::Scenario;
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::ports::{publisher, send, StackPorts};
use smiarc_ipc::Domain;

/// What is wrong with the injected messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Fault {
    /// NaN in the payload.
    Nan,
    /// +∞ in the payload.
    Inf,
    /// A finite but absurd magnitude (1e12).
    Absurd,
    /// Another run's id.
    ForeignRun,
    /// A sequence number that was already used (1).
    OldSeq,
}

/// Which service is attacked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    Sample,
    Command,
    Bounds,
}

/// Publishes `count` bad messages, `interval_us` apart. Returns how many were delivered
/// to at least one receiver.
pub fn inject(
    prefix: &str,
    sc: &Scenario,
    run_id: u64,
    target: Target,
    fault: Fault,
    count: u64,
    interval_us: u64,
) -> Result<u64, crate::Error> {
    let d = Domain::open(prefix, "injector")?;
    let ports = StackPorts::open(&d, sc)?;
    let p = sc.n_params();
    let n = sc.model.order;
    let rid = if fault == Fault::ForeignRun { run_id ^ 0xDEAD_BEEF } else { run_id };
    let bad = match fault {
        Fault::Nan => f64::NAN,
        Fault::Inf => f64::INFINITY,
        Fault::Absurd => 1e12,
        Fault::ForeignRun | Fault::OldSeq => 0.01,
    };
    // a very high seq would pass the sequence check if the payload were valid; it is not
    let seq_of = |i: u64| if fault == Fault::OldSeq { 1 } else { u64::MAX / 2 + i };
    let mut delivered = 0;
    match target {
        Target::Sample => {
            let pb = publisher(&ports.sample)?;
            for i in 0..count {
                let mut xbar = [0.0; smiarc_contract::messages::MAX_ORDER];
                xbar[0] = bad;
                let s = PlantSample {
                    header: Header { seq: seq_of(i), stamp_ns: now_ns(), run_id: rid },
                    order: n as u32,
                    k: u64::MAX / 2,
                    xbar,
                    ..Default::default()
                };
                if send(&pb, s).is_some_and(|r| r > 0) {
                    delivered += 1;
                }
                nap(interval_us * 1000);
            }
        }
        Target::Command => {
            let pb = publisher(&ports.command)?;
            for i in 0..count {
                let c = Command {
                    header: Header { seq: seq_of(i), stamp_ns: now_ns(), run_id: rid },
                    sample_k: 0,
                    u: bad,
                    status: 0,
                    _reserved: 0,
                };
                if send(&pb, c).is_some_and(|r| r > 0) {
                    delivered += 1;
                }
                nap(interval_us * 1000);
            }
        }
        Target::Bounds => {
            let pb = publisher(&ports.bounds)?;
            for i in 0..count {
                let b = Bounds {
                    header: Header { seq: seq_of(i), stamp_ns: now_ns(), run_id: rid },
                    p: p as u32,
                    beta_l: [bad.min(0.0); MAX_PARAMS],
                    beta_u: [bad; MAX_PARAMS],
                    ..Default::default()
                };
                if send(&pb, b).is_some_and(|r| r > 0) {
                    delivered += 1;
                }
                nap(interval_us * 1000);
            }
        }
    }
    Ok(delivered)
}
