//! Finding running stacks and reading their health.

use smiarc_contract::health::StackHealth;
use smiarc_contract::messages::Header;
use smiarc_ipc::domain::{self, Domain, MONITOR_NODE};
use smiarc_ipc::ports::{open_health, recv, subscriber, Sub};

/// The prefixes with a live stack on this machine (sorted).
pub fn stacks() -> Vec<String> {
    domain::known_prefixes().into_iter().filter(|p| domain::in_use_by(p).is_some()).collect()
}

/// A monitor's hold on one stack: a node named [`MONITOR_NODE`] and a subscriber to the
/// launcher's health service, nothing else.
pub struct Attached {
    pub prefix: String,
    _domain: Domain,
    sub: Sub<StackHealth>,
    last: Option<Header>,
    /// Messages refused (not finite, or not newer than the last).
    pub rejected: u64,
}

impl Attached {
    pub fn open(prefix: &str) -> Result<Attached, smiarc_ipc::IpcError> {
        let d = Domain::open(prefix, MONITOR_NODE)?;
        let sub = subscriber(&open_health(&d)?, 2)?;
        Ok(Attached { prefix: prefix.to_string(), _domain: d, sub, last: None, rejected: 0 })
    }

    /// The newest valid health message received since the last call, if any. A new run on
    /// the prefix (another run id) starts over.
    pub fn latest(&mut self) -> Option<StackHealth> {
        let mut newest = None;
        while let Ok(Some(h)) = recv(&self.sub) {
            let same_run = self.last.is_some_and(|l| l.run_id == h.header.run_id);
            if (same_run && h.header.seq <= self.last.map_or(0, |l| l.seq)) || !valid(&h) {
                self.rejected += 1;
                continue;
            }
            self.last = Some(h.header);
            newest = Some(h);
        }
        newest
    }
}

/// The checks on receipt: finite where a number must be, sizes in range.
pub fn valid(h: &StackHealth) -> bool {
    let p = h.p as usize;
    p <= smiarc_contract::messages::MAX_PARAMS
        && h.t.is_finite()
        && h.rate_hz.is_finite()
        && h.control_period_s > 0.0
        && [&h.theta_hat, &h.rho_l, &h.rho_u, &h.rho_l0, &h.rho_u0].iter().all(|a| a[..p].iter().all(|v| v.is_finite()))
}
