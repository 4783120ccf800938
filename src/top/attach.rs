//! Finding running stacks and reading their health.

use smiarc_contract::health::StackHealth;
use smiarc_contract::messages::Header;
use smiarc_ipc::domain::{self, Domain, MONITOR_NODE};
use smiarc_ipc::ports::{open_health, recv, subscriber, Sub};
use std::time::{Duration, Instant};

use super::TopError;

/// The prefixes with a live stack on this machine (sorted).
pub fn stacks() -> Vec<String> {
    domain::known_prefixes().into_iter().filter(|p| domain::in_use_by(p).is_some()).collect()
}

/// A monitor's hold on one stack: a node named [`MONITOR_NODE`] and a subscriber to the
/// launcher's health service, nothing else. It opens them only once a stack runs on the
/// prefix (so watching a prefix where none runs makes nothing in shared memory), and when
/// it lets go it removes what the prefix left if no launcher holds it any more (the
/// launcher's own removal found the monitor's node and left them).
pub struct Attached {
    pub prefix: String,
    conn: Option<Conn>,
    /// When the prefix was last looked at for a stack (while not connected).
    looked: Option<Instant>,
    last: Option<Header>,
    /// Messages refused (not finite, or not newer than the last).
    pub rejected: u64,
}

/// The node and the subscriber (the subscriber goes first).
struct Conn {
    sub: Sub<StackHealth>,
    _domain: Domain,
}

/// How often a monitor that waits for a stack looks at the prefix.
const LOOK_EVERY: Duration = Duration::from_millis(500);

impl Attached {
    /// Attached to the stack running on `prefix`; an error if none runs there.
    pub fn open(prefix: &str) -> Result<Attached, TopError> {
        let mut a = Attached::waiting(prefix)?;
        if !a.connect()? {
            return Err(TopError::NotRunning(prefix.to_string()));
        }
        Ok(a)
    }

    /// A monitor of `prefix` that attaches once a stack runs there ([`Self::latest`] looks).
    pub fn waiting(prefix: &str) -> Result<Attached, TopError> {
        smiarc_contract::services::check_prefix(prefix).map_err(smiarc_ipc::IpcError::from)?;
        Ok(Attached { prefix: prefix.to_string(), conn: None, looked: None, last: None, rejected: 0 })
    }

    /// Whether a stack was found on the prefix (its health service opened).
    pub fn attached(&self) -> bool {
        self.conn.is_some()
    }

    /// Opens the node and the subscriber if a stack runs on the prefix; whether attached.
    fn connect(&mut self) -> Result<bool, TopError> {
        self.looked = Some(Instant::now());
        if self.conn.is_none() && domain::in_use_by(&self.prefix).is_some() {
            let d = Domain::open(&self.prefix, MONITOR_NODE)?;
            let sub = subscriber(&open_health(&d)?, 2)?;
            self.conn = Some(Conn { sub, _domain: d });
        }
        Ok(self.conn.is_some())
    }

    /// The newest valid health message received since the last call, if any. A new run on
    /// the prefix (another run id) starts over. Not attached yet: looks for the stack
    /// (every [`LOOK_EVERY`]).
    pub fn latest(&mut self) -> Option<StackHealth> {
        if self.conn.is_none() && !matches!(self.looked, Some(t) if t.elapsed() < LOOK_EVERY) {
            let _ = self.connect();
        }
        let conn = self.conn.as_ref()?;
        let mut newest = None;
        while let Ok(Some(h)) = recv(&conn.sub) {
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

impl Drop for Attached {
    fn drop(&mut self) {
        if self.conn.take().is_some() {
            smiarc_ipc::prefix_lock::remove_leftovers_if_unclaimed(&self.prefix);
        }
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
