//! Remote watching: the stacks' health over Zenoh (`smiarc/*/health`, forwarded by each
//! stack's bridge at the launcher's ~10 Hz), for `smiarc top --zenoh`.

use crate::keys;
use crate::session::ZenohArgs;
use crate::wire;
use crate::zio;
use smiarc_contract::health::StackHealth;
use smiarc_ipc::clock::{nap, now_ns};
use std::collections::BTreeMap;

/// The stacks seen over Zenoh, each with its latest health.
pub struct Watch {
    _session: zenoh::Session,
    sub: zio::ZSub,
    pub latest: BTreeMap<String, StackHealth>,
    /// Messages that were not a valid health envelope.
    pub rejected: u64,
}

impl Watch {
    pub fn open(z: &ZenohArgs) -> Result<Watch, crate::RemoteError> {
        let session = crate::session::open(z)?;
        let sub = zio::subscriber(&session, &keys::all_health())?;
        Ok(Watch { _session: session, sub, latest: BTreeMap::new(), rejected: 0 })
    }

    /// Takes what arrived; returns whether anything did.
    pub fn poll(&mut self) -> bool {
        let mut any = false;
        while let Some((key, b)) = zio::next_keyed(&self.sub) {
            match (keys::prefix_of_health(&key), wire::decode::<StackHealth>(&b)) {
                (Some(p), Ok((_, v))) if !v.is_empty() => {
                    self.latest.insert(p.to_string(), v[v.len() - 1]);
                    any = true;
                }
                _ => self.rejected += 1,
            }
        }
        any
    }

    /// Polls for `wait_s`, or until `prefix` (if given) was heard.
    pub fn gather(&mut self, wait_s: f64, prefix: Option<&str>) {
        let until = now_ns() + (wait_s * 1e9) as u64;
        while now_ns() < until {
            self.poll();
            if prefix.is_some_and(|p| self.latest.contains_key(p)) {
                return;
            }
            nap(20_000_000);
        }
    }
}
