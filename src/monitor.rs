//! The launcher's health publisher: it digests what the launcher receives anyway
//! (telemetry, bounds, process status) into one [`StackHealth`] about every 100 ms on
//! `<prefix>/launcher/health`, for `smiarc top` and other monitors.
//!
//! Nothing here touches the loop's services: a monitor reads the launcher's message, so
//! attaching one adds no subscriber to the plant's or the controller's publishers. The
//! windows' buffers are allocated once; a window is sorted in place when it is published.

use smiarc_contract::health::{name_bytes, LatencyWindow, RoleHealth, StackHealth, HEALTH_ROLES};
use smiarc_contract::messages::{sample_status, Bounds, Header, ProcessStatus, Telemetry, MAX_PARAMS};
use smiarc_contract::scenario::Scenario;
use smiarc_contract::Role;
use smiarc_ipc::args::Mode;
use smiarc_ipc::clock::now_ns;
use smiarc_ipc::domain::Domain;
use smiarc_ipc::ports::{open_health, publisher, send, Pub};

/// How often a health message goes out, ns.
pub const HEALTH_PERIOD_NS: u64 = 100_000_000;
/// Latency samples kept per window (10 kHz × 0.1 s, with room for a burst).
const WINDOW_CAP: usize = 4096;

/// Builds and publishes [`StackHealth`].
pub struct HealthMonitor {
    publisher: Pub<StackHealth>,
    msg: StackHealth,
    /// When each process was last heard of (CLOCK_MONOTONIC ns, 0: never): its status,
    /// and the plant's samples and the controller's commands as the telemetry stamps them,
    /// the identifier's bounds when they arrive.
    last_heard_ns: [u64; HEALTH_ROLES],
    /// Samples lost to the controller (its telemetry says) and to the identifier (its
    /// bounds say): the summary's `samples_lost` so far.
    lost_controller: u64,
    lost_identifier: u64,
    round_trip: Vec<u64>,
    compute: Vec<u64>,
    window_start_ns: u64,
    window_start_k: u64,
    in_safe_stop: bool,
    armed_once: bool,
    next_ns: u64,
}

impl HealthMonitor {
    pub fn new(d: &Domain, sc: &Scenario, mode: Mode, run_id: u64) -> Result<Self, smiarc_ipc::IpcError> {
        let publisher = publisher(&open_health(d)?)?;
        Ok(HealthMonitor {
            publisher,
            msg: template(sc, mode, run_id),
            last_heard_ns: [0; HEALTH_ROLES],
            lost_controller: 0,
            lost_identifier: 0,
            round_trip: Vec::with_capacity(WINDOW_CAP),
            compute: Vec::with_capacity(WINDOW_CAP),
            window_start_ns: 0,
            window_start_k: 0,
            in_safe_stop: false,
            armed_once: false,
            next_ns: 0,
        })
    }

    /// One telemetry message (already validated by the launcher).
    pub fn telemetry(&mut self, t: &Telemetry) {
        self.heard(Role::Plant, t.sample_stamp_ns);
        self.heard(Role::Controller, t.header.stamp_ns);
        self.lost_controller = t.samples_lost;
        let m = &mut self.msg;
        m.t = t.t;
        m.sample_k = t.sample_k;
        let st = t.plant_status;
        m.late_periods += u64::from(st & sample_status::DEADLINE_MISSED != 0);
        m.periods_on_horizon += u64::from(st & sample_status::ON_HORIZON != 0);
        // SAFE_STOP before the first arming is the start-up, not a stop
        self.armed_once |= st & sample_status::ARMED != 0;
        let safe = st & sample_status::SAFE_STOP != 0 && self.armed_once;
        m.periods_in_safe_stop += u64::from(safe);
        m.safe_stops += u64::from(safe && !self.in_safe_stop);
        self.in_safe_stop = safe;
        m.e_abs_max = m.e_abs_max.max(t.e.abs());
        m.u_last = t.u;
        let p = (m.p as usize).min(MAX_PARAMS);
        m.theta_hat[..p].copy_from_slice(&t.theta_hat[..p]);
        m.rho_l[..p].copy_from_slice(&t.rho_l[..p]);
        m.rho_u[..p].copy_from_slice(&t.rho_u[..p]);
        m.beta_l[..p].copy_from_slice(&t.beta_l[..p]);
        m.beta_u[..p].copy_from_slice(&t.beta_u[..p]);
        if self.round_trip.len() < WINDOW_CAP {
            self.round_trip.push(t.header.stamp_ns.saturating_sub(t.sample_stamp_ns));
            self.compute.push(t.compute_ns);
        }
    }

    pub fn bounds(&mut self, b: &Bounds) {
        // on arrival: a remote identifier's stamps are another host's clock
        self.heard(Role::Identifier, now_ns());
        self.lost_identifier = b.samples_lost;
        self.msg.bounds_received += 1;
        self.msg.obe_updates = b.updates;
        self.msg.obe_divergences = b.divergences;
    }

    pub fn status(&mut self, st: &ProcessStatus, now: u64) {
        // a role or state that names none is not shown
        let (Ok(role), Ok(state)) = (st.role(), st.state()) else { return };
        let Some(i) = slot(role) else { return };
        let r = &mut self.msg.roles[i];
        r.state = state.wire();
        r.pid = st.pid;
        self.last_heard_ns[i] = self.last_heard_ns[i].max(now);
    }

    /// `role` was heard of at `at_ns` (a time never goes back).
    fn heard(&mut self, role: Role, at_ns: u64) {
        if let Some(i) = slot(role) {
            self.last_heard_ns[i] = self.last_heard_ns[i].max(at_ns);
        }
    }

    /// Publishes when the period is over.
    pub fn tick(&mut self, now: u64) {
        if now < self.next_ns {
            return;
        }
        let dt = now.saturating_sub(self.window_start_ns);
        let m = &mut self.msg;
        m.rate_hz = if self.window_start_ns > 0 && dt > 0 {
            (m.sample_k.saturating_sub(self.window_start_k)) as f64 / (dt as f64 * 1e-9)
        } else {
            0.0
        };
        m.samples_lost = self.lost_controller + self.lost_identifier;
        m.round_trip = window(&mut self.round_trip);
        m.compute = window(&mut self.compute);
        for (r, last) in m.roles.iter_mut().zip(self.last_heard_ns) {
            r.silent_ns = if last == 0 { u64::MAX } else { now.saturating_sub(last) };
        }
        m.header.seq += 1;
        m.header.stamp_ns = now;
        let _ = send(&self.publisher, *m);
        m.e_abs_max = 0.0;
        self.window_start_ns = now;
        self.window_start_k = m.sample_k;
        self.next_ns = now + HEALTH_PERIOD_NS;
    }
}

/// The message's fixed part: what the scenario says.
fn template(sc: &Scenario, mode: Mode, run_id: u64) -> StackHealth {
    let p = sc.n_params().min(MAX_PARAMS);
    let units = sc.model.units();
    let mut m = StackHealth {
        header: Header { seq: 0, stamp_ns: 0, run_id },
        duration_s: sc.duration_s,
        control_period_s: sc.rates.control_period_s,
        steps: sc.steps(),
        mode: u32::from(mode == Mode::Lockstep),
        p: p as u32,
        u_max: sc.controller.u_max,
        theta_true: [f64::NAN; MAX_PARAMS],
        ..Default::default()
    };
    for (i, r) in m.roles.iter_mut().enumerate() {
        *r = RoleHealth {
            role: [Role::Plant, Role::Controller, Role::Identifier][i].wire(),
            silent_ns: u64::MAX,
            ..Default::default()
        };
    }
    for i in 0..p {
        m.rho_l0[i] = sc.controller.rho_lower0[i];
        m.rho_u0[i] = sc.controller.rho_upper0[i];
        m.rho_l[i] = m.rho_l0[i];
        m.rho_u[i] = m.rho_u0[i];
        m.theta_hat[i] = sc.controller.theta_hat0.get(i).copied().unwrap_or(f64::NAN);
        m.theta_true[i] = sc.plant.theta.get(i).copied().unwrap_or(f64::NAN);
        m.names[i] = name_bytes(&sc.model.parameter_names[i]);
        m.units[i] = name_bytes(units.get(i).map(String::as_str).unwrap_or(""));
    }
    m
}

fn slot(r: Role) -> Option<usize> {
    match r {
        Role::Plant => Some(0),
        Role::Controller => Some(1),
        Role::Identifier => Some(2),
        // the stack-side Zenoh bridge: the identifier's own status comes over it
        Role::Launcher | Role::Bridge => None,
    }
}

/// Percentiles of a window (sorted in place), then emptied.
fn window(v: &mut Vec<u64>) -> LatencyWindow {
    if v.is_empty() {
        return LatencyWindow::default();
    }
    v.sort_unstable();
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let w = LatencyWindow { p50: at(0.5), p90: at(0.9), p99: at(0.99), max: v[v.len() - 1], count: v.len() as u64 };
    v.clear();
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_percentiles_by_rank() {
        let mut v: Vec<u64> = (1..=100).rev().collect();
        let w = window(&mut v);
        assert_eq!((w.p50, w.p90, w.p99, w.max, w.count), (51, 90, 99, 100, 100));
        assert!(v.is_empty());
        assert_eq!(window(&mut v), LatencyWindow::default());
    }
}
