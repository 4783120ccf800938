//! The identifier side of the bridge (on the identifier's host): it asks the stack side
//! for the run (id and scenario), opens a local iceoryx2 prefix of its own, republishes
//! the samples and control messages there, and sends back what the identifier publishes
//! there (bounds, its status). With `--spawn-identifier` it also starts `smiarc identifier`
//! on that prefix, starts it again if it dies during the run (each start reported), and
//! at the end sends the identifier's report back to the stack's run folder, and removes
//! its local prefix's iceoryx2 files.
//!
//! Sample envelopes carry sequence numbers and the samples their k: an envelope that
//! never arrived is counted (`batches_lost`), and so are its samples (`samples_lost`);
//! the identifier sees the same gap in k and restarts its filters (eq. 4 stays exact).
//!
//! As on the stack side, the loop that drains the Zenoh queues and iceoryx2 never waits
//! on a Zenoh put: bounds, status, heartbeats and the report go through an [`Outbox`].

use crate::args::BridgeArgs;
use crate::error::RemoteError;
use crate::journal::Journal;
use crate::keys::Keys;
use crate::link::{Counters, Heartbeat, LinkChange, LinkWatch, HEARTBEAT_MS};
use crate::outbox::Outbox;
use crate::report::{BridgeReport, RunInfo};
use crate::wire;
use crate::zio::{self, ZSub};
use iceoryx2::port::update_connections::UpdateConnections;
use smiarc_contract::messages::{control_command, role, Bounds, PlantSample, ProcessStatus, RunControl};
use smiarc_contract::ExitCode;
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::launch::{self, Output};
use smiarc_ipc::ports::{publisher, recv, send, subscriber, Pub, StackPorts, Sub};
use smiarc_ipc::{signals, Domain};
use std::path::{Path, PathBuf};
use std::process::Child;
use zenoh::qos::Priority;
use zenoh::Wait;

/// Asks the stack side for the run, retrying until `wait_s`.
fn ask_run(session: &zenoh::Session, keys: &Keys, wait_s: f64) -> Result<RunInfo, RemoteError> {
    let until = now_ns() + (wait_s * 1e9) as u64;
    while now_ns() < until && !signals::stop_requested() {
        let replies = session
            .get(keys.run.clone())
            .timeout(std::time::Duration::from_millis(500))
            .wait()
            .map_err(|e| RemoteError::zenoh(format!("zenoh get `{}`", keys.run), e))?;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                return serde_json::from_slice(&s.payload().to_bytes())
                    .map_err(|e| RemoteError::Message { what: "the stack side's run info", detail: e.to_string() });
            }
        }
        nap(200_000_000);
    }
    Err(RemoteError::NoStack { key: keys.run.clone(), wait_s })
}

/// The [`Outbox`] lanes: the publishers by index.
const BOUNDS: usize = 0;
const STATUS: usize = 1;
const LINK: usize = 2;
const REPORT: usize = 3;

struct Zenoh {
    sample: ZSub,
    control: ZSub,
    link_far: ZSub,
    /// Bounds, status, heartbeats and the report out (lanes [`BOUNDS`] …).
    out: Outbox,
    _session: zenoh::Session,
}

struct Local {
    _ports: StackPorts,
    sample: Pub<PlantSample>,
    control: Pub<RunControl>,
    bounds: Sub<Bounds>,
    status: Sub<ProcessStatus>,
}

/// The identifier side's state.
struct IdentifierSide {
    z: Zenoh,
    io: Local,
    run_id: u64,
    out: PathBuf,
    scenario_file: PathBuf,
    seq_in: Option<u64>,
    expected_k: Option<u64>,
    seq_out: u64,
    stop_ns: Option<u64>,
    last_beat_ns: u64,
    last_update_ns: u64,
    link: LinkWatch,
    c: Counters,
    journal: Journal,
    child: Option<Child>,
    restarts: u32,
}

impl IdentifierSide {
    fn event(&mut self, now: u64, what: String) {
        self.journal.event(now, what);
    }

    /// Sample envelopes into the local prefix, gaps counted.
    fn samples(&mut self, now: u64) -> bool {
        let mut any = false;
        while let Some(b) = zio::next(&self.z.sample) {
            any = true;
            let (h, v) = match wire::decode::<PlantSample>(&b) {
                Ok(x) => x,
                Err(e) => {
                    self.c.rejected += 1;
                    self.event(now, format!("sample envelope rejected: {e}"));
                    continue;
                }
            };
            if !self.own_run(h.run_id, now) {
                continue;
            }
            if let Some(prev) = self.seq_in {
                if h.seq > prev + 1 {
                    self.c.batches_lost += h.seq - prev - 1;
                }
            }
            self.seq_in = Some(h.seq);
            self.c.batches += 1;
            for s in v {
                self.c.samples_in += 1;
                if let Some(e) = self.expected_k {
                    if s.k > e {
                        self.c.samples_lost += s.k - e;
                        self.event(now, format!("{} samples lost on the link (k {e}..{})", s.k - e, s.k));
                    }
                }
                self.expected_k = Some(s.k + 1);
                if send(&self.io.sample, s).is_some() {
                    self.c.samples_out += 1;
                }
            }
        }
        any
    }

    fn own_run(&mut self, run_id: u64, now: u64) -> bool {
        if run_id == self.run_id {
            if let Some(ch) = self.link.heard(now) {
                self.link_change(ch, now);
            }
            return true;
        }
        self.c.foreign_run += 1;
        if self.journal.first_foreign(run_id) {
            self.event(
                now,
                format!("messages of a foreign run id {run_id} (this side serves {}) ignored", self.run_id),
            );
        }
        false
    }

    fn link_change(&mut self, ch: LinkChange, now: u64) {
        self.c.link_change(ch);
        let what = match ch {
            LinkChange::Joined => "stack joined over zenoh".into(),
            LinkChange::Down { silent_ms } => format!("link down: nothing from the stack for {silent_ms:.0} ms"),
            LinkChange::Up { outage_ms } => format!("link up after {outage_ms:.0} ms"),
        };
        self.event(now, what);
    }

    /// Control in; bounds and status out; the heartbeat.
    fn relay(&mut self, now: u64) -> bool {
        let mut any = false;
        while let Some(b) = zio::next(&self.z.control) {
            any = true;
            let Ok((h, v)) = wire::decode::<RunControl>(&b) else {
                self.c.rejected += 1;
                continue;
            };
            if !self.own_run(h.run_id, now) {
                continue;
            }
            for c in v {
                if c.command == control_command::START {
                    self.journal.start_ns.get_or_insert(now);
                }
                if c.command == control_command::STOP {
                    self.stop_ns.get_or_insert(now);
                }
                if send(&self.io.control, c).is_some() {
                    self.c.control_forwarded += 1;
                }
            }
        }
        while let Some(b) = zio::next(&self.z.link_far) {
            match serde_json::from_slice::<Heartbeat>(&b) {
                Ok(hb) => {
                    self.own_run(hb.run_id, now);
                }
                Err(_) => self.c.rejected += 1,
            }
        }
        while let Ok(Some(m)) = recv(&self.io.bounds) {
            any = true;
            self.c.bounds_in += 1;
            self.seq_out += 1;
            if self.z.out.put(BOUNDS, 0, wire::single(&m, self.seq_out, self.run_id)).is_ok() {
                self.c.bounds_out += 1;
            } else {
                self.c.put_failures += 1;
            }
        }
        while let Ok(Some(st)) = recv(&self.io.status) {
            any = true;
            if st.role == role::IDENTIFIER && self.z.out.put(STATUS, 0, wire::single(&st, 0, self.run_id)).is_ok() {
                self.c.status_forwarded += 1;
            }
        }
        if now.saturating_sub(self.last_beat_ns) >= HEARTBEAT_MS * 1_000_000 {
            self.last_beat_ns = now;
            self.beat(now);
        }
        // a (re)started identifier gets START from the control service's history
        if now.saturating_sub(self.last_update_ns) > 50_000_000 {
            let _ = self.io.control.update_connections();
            self.last_update_ns = now;
        }
        if let Some(ch) = self.link.tick(now) {
            self.link_change(ch, now);
        }
        any
    }

    fn beat(&mut self, now: u64) {
        use std::sync::atomic::Ordering::Relaxed;
        self.c.longest_put_ms = self.z.out.sent.longest_put_us.load(Relaxed) as f64 / 1e3;
        self.c.put_failures = self.c.put_failures.max(self.z.out.sent.failures.load(Relaxed));
        self.c.max_backlog = self.c.max_backlog.max(self.z.out.backlog() as u64);
        let hb = Heartbeat {
            side: "identifier".into(),
            run_id: self.run_id,
            seq: now,
            counters: self.c,
            events: self.journal.events.clone(),
        };
        if let Ok(j) = serde_json::to_vec(&hb) {
            let _ = self.z.out.put(LINK, 0, j);
        }
    }
}

/// The identifier process the bridge starts (`--spawn-identifier`), through the launcher's
/// `spawn` (PR_SET_PDEATHSIG, a session of its own), its output appended to identifier.log.
fn spawn_identifier(a: &BridgeArgs, info: &RunInfo, run_id: u64, scenario: &Path) -> Result<Child, RemoteError> {
    let exe = std::env::current_exe().map_err(|e| RemoteError::io("cannot find this executable", e))?;
    let out = a.stack.out_dir();
    let words = [
        ("--prefix", a.stack.prefix.clone()),
        ("--run-id", run_id.to_string()),
        ("--scenario", scenario.display().to_string()),
        ("--mode", info.mode.clone()),
        ("--out", out.display().to_string()),
        ("--peer-timeout", info.peer_timeout.to_string()),
        ("--stale-s", a.identifier_stale_s.to_string()),
        ("--rt-priority", a.identifier_rt_priority.to_string()),
    ];
    let words: Vec<String> = std::iter::once("identifier".to_string())
        .chain(words.into_iter().flat_map(|(k, v)| [k.to_string(), v]))
        .collect();
    Ok(launch::spawn(&exe, &words, Output::Append(&out.join("identifier.log")))?)
}

impl IdentifierSide {
    /// Starts the identifier if asked and none runs; restarts a dead one during the run.
    fn supervise(&mut self, a: &BridgeArgs, info: &RunInfo, now: u64) {
        if !a.spawn_identifier || self.stop_ns.is_some() {
            return;
        }
        let exited = match self.child.as_mut() {
            None => None,
            Some(c) => match c.try_wait() {
                Ok(Some(st)) => Some(st),
                _ => return,
            },
        };
        if let Some(st) = exited {
            self.child = None;
            if self.restarts >= a.max_restarts {
                if self.restarts == a.max_restarts {
                    self.event(now, format!("identifier exited ({st}); no restarts left"));
                    self.restarts += 1;
                }
                return;
            }
            self.restarts += 1;
            self.event(now, format!("identifier exited ({st}); started again (restart {})", self.restarts));
        }
        match spawn_identifier(a, info, self.run_id, &self.scenario_file) {
            Ok(c) => {
                self.c.identifier_starts += 1;
                self.child = Some(c);
            }
            Err(e) => self.event(now, e.to_string()),
        }
    }

    /// After STOP: the identifier's end (bounded), its report sent back.
    fn finish(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let until = now_ns() + 2_000_000_000;
            while matches!(c.try_wait(), Ok(None)) && now_ns() < until {
                nap(10_000_000);
            }
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
        // the identifier's last messages (FINISHED, its last bounds)
        self.relay(now_ns());
        if let Ok(rep) = std::fs::read(self.out.join("identifier.json")) {
            let _ = self.z.out.put(REPORT, 0, rep);
        }
        self.beat(now_ns());
    }
}

fn open(a: &BridgeArgs) -> Result<(IdentifierSide, RunInfo, Domain), RemoteError> {
    let keys = Keys::new(a.key_prefix());
    let session = crate::session::open(&a.zenoh)?;
    let info = ask_run(&session, &keys, a.wait_s)?;
    // --run-id given: serve that run (a peer with a foreign run id, for fault tests)
    let run_id = if a.stack.run_id != 0 { a.stack.run_id } else { info.run_id };
    let out = a.stack.out_dir();
    std::fs::create_dir_all(&out).map_err(|e| RemoteError::io(format!("cannot create {}", out.display()), e))?;
    let scenario_file = out.join("scenario.toml");
    std::fs::write(&scenario_file, &info.scenario_toml).map_err(|e| RemoteError::io("cannot write the scenario", e))?;
    let sc = smiarc_contract::load_scenario(&scenario_file.display().to_string(), &[])?;
    let domain = Domain::open(&a.stack.prefix, "zenoh-bridge")?;
    let ports = StackPorts::open_for(&domain, &sc, info.mode == "lockstep")?;
    let io = Local {
        sample: publisher(&ports.sample)?,
        control: publisher(&ports.control)?,
        bounds: subscriber(&ports.bounds, ports.sizing.bounds)?,
        status: subscriber(&ports.status, ports.sizing.status)?,
        _ports: ports,
    };
    let z = Zenoh {
        sample: zio::subscriber(&session, &keys.sample)?,
        control: zio::subscriber(&session, &keys.control)?,
        link_far: zio::subscriber(&session, &keys.link_stack)?,
        out: Outbox::new(vec![
            zio::publisher(&session, &keys.bounds, Priority::InteractiveHigh)?,
            zio::publisher(&session, &keys.status, Priority::InteractiveHigh)?,
            zio::publisher(&session, &keys.link_identifier, Priority::InteractiveLow)?,
            zio::publisher(&session, &keys.report_identifier, Priority::DataLow)?,
        ])?,
        _session: session,
    };
    let side = IdentifierSide {
        z,
        io,
        run_id,
        out,
        scenario_file,
        seq_in: None,
        expected_k: None,
        seq_out: smiarc_ipc::clock::seq_base(),
        stop_ns: None,
        last_beat_ns: 0,
        last_update_ns: 0,
        link: LinkWatch::new((a.link_timeout_ms * 1e6) as u64),
        c: Counters::default(),
        journal: Journal::new("zenoh-bridge (identifier side)", "identifier host, "),
        child: None,
        restarts: 0,
    };
    Ok((side, info, domain))
}

/// Runs the identifier side until STOP has come and the identifier ended, or a signal.
pub fn run(a: &BridgeArgs) -> ExitCode {
    let (mut b, info, domain) = match open(a) {
        Ok(x) => x,
        Err(e) => return crate::fail(&e),
    };
    if !a.spawn_identifier {
        eprintln!(
            "zenoh-bridge: run {} of stack `{}`; start: smiarc identifier --prefix {} --run-id {} --scenario {}",
            b.run_id,
            info.stack_prefix,
            a.stack.prefix,
            b.run_id,
            b.scenario_file.display()
        );
    }
    loop {
        let now = now_ns();
        let switches = crate::link::thread_switches();
        b.supervise(a, &info, now);
        let mut any = b.samples(now);
        any |= b.relay(now);
        b.c.pass_done(now, switches);
        if signals::stop_requested() || b.stop_ns.is_some() {
            break;
        }
        if !any {
            nap(200_000);
        }
    }
    b.finish();
    b.z.out.close(2_000_000_000);
    let rep = BridgeReport {
        side: "identifier".into(),
        prefix: a.stack.prefix.clone(),
        key_prefix: a.key_prefix().to_string(),
        run_id: b.run_id,
        listen: a.zenoh.listen.clone(),
        connect: a.zenoh.connect.clone(),
        counters: b.c,
        events: b.journal.events.clone(),
        far: None,
        peer_seen: b.link.ever_heard(),
        identifier_report_received: false,
        failure: None,
    };
    let _ = smiarc_ipc::report::write_report(&b.out, "bridge-identifier", &rep);
    // let Zenoh's own queue send the report before the session closes
    nap(300_000_000);
    drop(b);
    drop(domain);
    // the local prefix is this side's own: its identifier has ended (finish), and nothing
    // of it is left for the next run (nothing is removed while a node of it lives)
    let _ = smiarc_ipc::domain::remove_leftovers(&a.stack.prefix);
    ExitCode::Ok
}
