//! The stack side of the bridge (next to the plant and the controller; `smiarc run
//! --remote` starts it in place of the identifier). It takes every sample from
//! `<prefix>/plant/sample` and sends them in batches (≤ `--batch-ms`, and closed at each
//! SMI instant so that batching never delays the bounds), forwards the launcher's control
//! messages and health, and republishes what comes back (the identifier's bounds and
//! status) into the stack's own services, where the controller and the launcher take them
//! as they take a local identifier's. It is never on the 10 kHz path: the controller does
//! not wait for it, and holds ρ̂ when bounds are late (`--bounds-stale-s`).
//!
//! The thread that drains iceoryx2 never calls Zenoh to send: its puts go through
//! [`Outbox`] (a bounded queue to a sender thread), so a put that waits on a full Zenoh
//! queue (a link down, a slow far side) cannot stall it; it only polls Zenoh's
//! subscriber queues, which never wait.

use crate::args::BridgeArgs;
use crate::error::RemoteError;
use crate::journal::Journal;
use crate::keys::Keys;
use crate::link::{Counters, Heartbeat, LinkChange, LinkWatch, HEARTBEAT_MS};
use crate::outbox::{Outbox, Refused};
use crate::report::{BridgeReport, RunInfo};
use crate::wire::{self, Pod};
use crate::zio::{self, ZSub};
use smiarc_contract::health::StackHealth;
use smiarc_contract::messages::{control_command, sample_status, Bounds, PlantSample, ProcessStatus, RunControl};
use smiarc_contract::scenario::is_smi_instant;
use smiarc_contract::validate::SeqCheck;
use smiarc_contract::ExitCode;
use smiarc_contract::Scenario;
use smiarc_ipc::clock::{nap, now_ns};
use smiarc_ipc::ports::{open_health, publisher, recv, send, subscriber, Pub, StackPorts, Sub};
use smiarc_ipc::{signals, Domain};
use zenoh::qos::Priority;
use zenoh::Wait;

/// Largest batch, samples (a batch also closes after `--batch-ms`).
const MAX_BATCH: usize = 512;

/// The [`Outbox`] lanes: the publishers by index.
const SAMPLE: usize = 0;
const CONTROL: usize = 1;
const HEALTH: usize = 2;
const LINK: usize = 3;

struct Zenoh {
    /// Sample envelopes, control, health and heartbeats out (lanes [`SAMPLE`] …).
    out: Outbox,
    bounds: ZSub,
    status: ZSub,
    link_far: ZSub,
    report: ZSub,
    run_q: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    _session: zenoh::Session,
}

struct Local {
    _ports: StackPorts,
    _health: smiarc_ipc::ports::Factory<StackHealth>,
    sample: Sub<PlantSample>,
    control: Sub<RunControl>,
    health: Sub<StackHealth>,
    bounds: Pub<Bounds>,
    status: Pub<ProcessStatus>,
}

/// The stack side's state.
pub struct StackSide {
    z: Zenoh,
    io: Local,
    info: RunInfo,
    out: std::path::PathBuf,
    run_id: u64,
    ratio: u64,
    batch_ns: u64,
    batch: Vec<u8>,
    batch_len: usize,
    batch_opened_ns: u64,
    seq: u64,
    expected_k: Option<u64>,
    /// The far β's sequence numbers: their gaps are β lost on the way.
    bounds_seq: SeqCheck,
    stop_ns: Option<u64>,
    last_beat_ns: u64,
    link: LinkWatch,
    c: Counters,
    journal: Journal,
    far: Option<Heartbeat>,
    report_received: bool,
    /// The send queue refused sample envelopes since the last one it took.
    dropping: bool,
}

impl StackSide {
    fn open(a: &BridgeArgs, sc: &Scenario, domain: &Domain, run_id: u64) -> Result<StackSide, RemoteError> {
        let ports = StackPorts::open_for(domain, sc, a.stack.mode == smiarc_ipc::Mode::Lockstep)?;
        let health = open_health(domain)?;
        let io = Local {
            sample: subscriber(&ports.sample, ports.sizing.stream)?,
            control: subscriber(&ports.control, ports.sizing.control)?,
            health: subscriber(&health, 2)?,
            bounds: publisher(&ports.bounds)?,
            status: publisher(&ports.status)?,
            _ports: ports,
            _health: health,
        };
        let keys = Keys::new(a.key_prefix());
        let session = crate::session::open(&a.zenoh)?;
        let z = Zenoh {
            out: Outbox::new(vec![
                zio::publisher(&session, &keys.sample, Priority::Data)?,
                zio::publisher(&session, &keys.control, Priority::InteractiveHigh)?,
                zio::publisher(&session, &keys.health, Priority::DataLow)?,
                zio::publisher(&session, &keys.link_stack, Priority::InteractiveLow)?,
            ])?,
            bounds: zio::subscriber(&session, &keys.bounds)?,
            status: zio::subscriber(&session, &keys.status)?,
            link_far: zio::subscriber(&session, &keys.link_identifier)?,
            report: zio::subscriber(&session, &keys.report_identifier)?,
            run_q: session
                .declare_queryable(keys.run.clone())
                .wait()
                .map_err(|e| RemoteError::zenoh(format!("cannot declare the zenoh queryable `{}`", keys.run), e))?,
            _session: session,
        };
        let info = RunInfo {
            run_id,
            stack_prefix: a.key_prefix().to_string(),
            mode: a.stack.mode.as_str().to_string(),
            peer_timeout: a.stack.peer_timeout,
            scenario_toml: toml::to_string(sc)
                .map_err(|e| RemoteError::Message { what: "cannot write the scenario", detail: e.to_string() })?,
        };
        Ok(StackSide {
            z,
            io,
            info,
            out: a.stack.out_dir(),
            run_id,
            ratio: sc.smi_ratio().max(1),
            batch_ns: (a.batch_ms * 1e6) as u64,
            batch: Vec::with_capacity(wire::HEAD + MAX_BATCH * std::mem::size_of::<PlantSample>()),
            batch_len: 0,
            batch_opened_ns: 0,
            seq: 0,
            expected_k: None,
            bounds_seq: SeqCheck::new(run_id),
            stop_ns: None,
            last_beat_ns: 0,
            link: LinkWatch::new((a.link_timeout_ms * 1e6) as u64),
            c: Counters::default(),
            journal: Journal::new("zenoh-bridge", ""),
            far: None,
            report_received: false,
            dropping: false,
        })
    }

    fn event(&mut self, now: u64, what: String) {
        self.journal.event(now, what);
    }

    /// Samples waiting in iceoryx2 into the batch; a batch goes out when full, at an SMI
    /// instant, at the last sample, or after `--batch-ms`.
    fn samples(&mut self, now: u64) -> bool {
        let mut any = false;
        while let Ok(Some(s)) = recv(&self.io.sample) {
            any = true;
            if s.header.run_id != self.run_id {
                self.c.foreign_run += 1;
                continue;
            }
            self.c.samples_in += 1;
            if let Some(e) = self.expected_k {
                if s.k > e {
                    self.c.samples_lost += s.k - e;
                    self.event(now, format!("{} samples lost before the bridge (k {e}..{})", s.k - e, s.k));
                }
            }
            self.expected_k = Some(s.k + 1);
            if self.batch_len == 0 {
                self.seq += 1;
                wire::begin::<PlantSample>(&mut self.batch, self.seq, self.run_id);
                self.batch_opened_ns = now;
            }
            wire::push(&mut self.batch, &s);
            self.batch_len += 1;
            let smi_instant = is_smi_instant(s.k, self.ratio);
            if smi_instant || s.status & sample_status::FINAL != 0 || self.batch_len >= MAX_BATCH {
                self.flush();
            }
        }
        if self.batch_len > 0 && now.saturating_sub(self.batch_opened_ns) >= self.batch_ns {
            self.flush();
        }
        any
    }

    /// The batch into the send queue (never waits); a full queue drops it, counted and
    /// reported (its sequence number then is a gap at the far side).
    fn flush(&mut self) {
        wire::finish::<PlantSample>(&mut self.batch);
        let n = self.batch_len as u64;
        self.batch_len = 0;
        match self.z.out.put(SAMPLE, n, self.batch.clone()) {
            Ok(()) => self.dropping = false,
            Err(r) => {
                self.c.batches_dropped += 1;
                self.c.samples_dropped += n;
                if !self.dropping {
                    self.dropping = true;
                    let why = if r == Refused::Full { "full (Zenoh held the sends back)" } else { "closed" };
                    let now = now_ns();
                    self.event(now, format!("zenoh send queue {why}: samples dropped (a gap for the identifier)"));
                }
            }
        }
        self.c.max_backlog = self.c.max_backlog.max(self.z.out.backlog() as u64);
    }

    /// The sender thread's counts into the counters.
    fn sync_sent(&mut self) {
        use std::sync::atomic::Ordering::Relaxed;
        let s = &self.z.out.sent;
        self.c.batches = s.batches.load(Relaxed);
        self.c.samples_out = s.samples.load(Relaxed);
        self.c.put_failures = s.failures.load(Relaxed);
        self.c.longest_put_ms = s.longest_put_us.load(Relaxed) as f64 / 1e3;
    }

    /// Control and health out.
    fn outward(&mut self, now: u64) -> bool {
        let mut any = false;
        while let Ok(Some(c)) = recv(&self.io.control) {
            any = true;
            if c.header.run_id != self.run_id {
                self.c.foreign_run += 1;
                continue;
            }
            if c.command == control_command::START {
                self.journal.start_ns.get_or_insert(if c.arg == 0 { now } else { c.arg });
            }
            if c.command == control_command::STOP {
                self.stop_ns.get_or_insert(now);
            }
            self.put_single(&c, true);
        }
        let mut last = None;
        while let Ok(Some(h)) = recv(&self.io.health) {
            last = Some(h);
        }
        if let Some(h) = last {
            any = true;
            self.put_single(&h, false);
        }
        any
    }

    fn put_single<T: Pod>(&mut self, v: &T, control: bool) {
        let lane = if control { CONTROL } else { HEALTH };
        match self.z.out.put(lane, 0, wire::single(v, 0, self.run_id)) {
            Ok(()) if control => self.c.control_forwarded += 1,
            Ok(()) => self.c.health_forwarded += 1,
            Err(_) => self.c.put_failures += 1,
        }
    }

    /// Checks an envelope from the far side: its kind and layout, and its run id.
    fn accept<T: Pod>(&mut self, bytes: &[u8], now: u64) -> Option<Vec<T>> {
        match wire::decode::<T>(bytes) {
            Err(e) => {
                self.c.rejected += 1;
                if self.c.rejected == 1 {
                    self.event(now, format!("envelope rejected: {e}"));
                }
                None
            }
            Ok((h, v)) => self.own_run(h.run_id, now).then_some(v),
        }
    }

    /// Whether `run_id` is this run's; a foreign one is counted and reported once per id.
    fn own_run(&mut self, run_id: u64, now: u64) -> bool {
        if run_id == self.run_id {
            if let Some(ch) = self.link.heard(now) {
                self.link_change(ch, now);
            }
            return true;
        }
        self.c.foreign_run += 1;
        if self.journal.first_foreign(run_id) {
            self.event(now, format!("a peer with a foreign run id {run_id} (this run: {}) ignored", self.run_id));
        }
        false
    }

    /// Bounds, status, heartbeats and the identifier's report from the far side.
    fn inward(&mut self, now: u64) -> bool {
        let mut any = false;
        while let Some(b) = zio::next(&self.z.bounds) {
            any = true;
            for m in self.accept::<Bounds>(&b, now).unwrap_or_default() {
                self.c.bounds_in += 1;
                self.c.bounds_lost += self.bounds_seq.gap(&m.header);
                self.bounds_seq.accept(&m.header);
                self.c.last_bounds_k = self.c.last_bounds_k.max(m.sample_k);
                if send(&self.io.bounds, m).is_some() {
                    self.c.bounds_out += 1;
                }
            }
        }
        while let Some(b) = zio::next(&self.z.status) {
            any = true;
            for m in self.accept::<ProcessStatus>(&b, now).unwrap_or_default() {
                if send(&self.io.status, m).is_some() {
                    self.c.status_forwarded += 1;
                }
            }
        }
        while let Some(b) = zio::next(&self.z.link_far) {
            any = true;
            match serde_json::from_slice::<Heartbeat>(&b) {
                Ok(hb) if self.own_run(hb.run_id, now) => self.far = Some(hb),
                Ok(_) => {}
                Err(_) => self.c.rejected += 1,
            }
        }
        while let Some(b) = zio::next(&self.z.report) {
            if std::fs::write(self.out.join("identifier.json"), &b).is_ok() {
                self.report_received = true;
            }
        }
        any
    }

    fn link_change(&mut self, ch: LinkChange, now: u64) {
        self.c.link_change(ch);
        let what = match ch {
            LinkChange::Joined => "identifier host joined over zenoh".into(),
            LinkChange::Down { silent_ms } => {
                format!("link down: nothing from the identifier host for {silent_ms:.0} ms (ρ̂ held)")
            }
            LinkChange::Up { outage_ms } => {
                let lost = self.far.as_ref().map_or(0, |f| f.counters.samples_lost);
                format!("link up after {outage_ms:.0} ms; identifier rejoined ({lost} samples lost on the link so far)")
            }
        };
        self.event(now, what);
    }

    /// Run-info queries, the heartbeat, the link check.
    fn housekeeping(&mut self, now: u64) {
        while let Ok(Some(q)) = self.z.run_q.try_recv() {
            if let Ok(j) = serde_json::to_vec(&self.info) {
                let _ = q.reply(q.key_expr().clone(), j).wait();
            }
        }
        if now.saturating_sub(self.last_beat_ns) >= HEARTBEAT_MS * 1_000_000 {
            self.last_beat_ns = now;
            self.sync_sent();
            let hb = Heartbeat {
                side: "stack".into(),
                run_id: self.run_id,
                seq: now,
                counters: self.c,
                events: self.journal.events.clone(),
            };
            if let Ok(j) = serde_json::to_vec(&hb) {
                let _ = self.z.out.put(LINK, 0, j);
            }
        }
        if let Some(ch) = self.link.tick(now) {
            self.link_change(ch, now);
        }
    }

    fn report(&self, failure: Option<String>, a: &BridgeArgs) -> BridgeReport {
        BridgeReport {
            side: "stack".into(),
            prefix: a.stack.prefix.clone(),
            key_prefix: a.key_prefix().to_string(),
            run_id: self.run_id,
            listen: a.zenoh.listen.clone(),
            connect: a.zenoh.connect.clone(),
            counters: self.c,
            events: self.journal.events.clone(),
            far: self.far.clone(),
            peer_seen: self.link.ever_heard(),
            identifier_report_received: self.report_received,
            failure,
        }
    }
}

/// Runs the stack side until STOP (then until the identifier's report is back, ≤ 2.5 s) or
/// a signal. Returns the exit code.
pub fn run(a: &BridgeArgs) -> ExitCode {
    let sc = match a.stack.scenario() {
        Ok(s) => s,
        Err(e) => return crate::fail(&format!("scenario: {e}")),
    };
    let domain = match Domain::open(&a.stack.prefix, "zenoh-bridge") {
        Ok(d) => d,
        Err(e) => return crate::fail(&e),
    };
    let run_id = a.stack.effective_run_id();
    let mut b = match StackSide::open(a, &sc, &domain, run_id) {
        Ok(b) => b,
        Err(e) => return crate::fail(&e),
    };
    if a.rt_priority > 0 && a.stack.mode == smiarc_ipc::Mode::Realtime {
        // this thread only: Zenoh's threads and the sender thread already run
        smiarc_ipc::rt::fifo(a.rt_priority);
    }
    loop {
        let now = now_ns();
        let switches = crate::link::thread_switches();
        let mut any = b.samples(now);
        any |= b.outward(now);
        any |= b.inward(now);
        b.housekeeping(now);
        b.c.pass_done(now, switches);
        if signals::stop_requested() {
            break;
        }
        if b.stop_ns.is_some_and(|s| b.report_received || now.saturating_sub(s) > 2_500_000_000) {
            break;
        }
        if !any {
            nap(200_000);
        }
    }
    if b.batch_len > 0 {
        b.flush();
    }
    if !b.z.out.close(2_000_000_000) {
        let now = now_ns();
        b.event(now, "zenoh sender still waiting after 2 s at the end: the last messages may not have gone".into());
    }
    b.sync_sent();
    let rep = b.report(None, a);
    let _ = smiarc_ipc::report::write_report(&a.stack.out_dir(), "bridge", &rep);
    let c = &rep.counters;
    eprintln!(
        "zenoh-bridge: {} samples in {} batches out ({} dropped), {} bounds back ({} lost), {} outages, {} foreign-run messages; longest put {:.1} ms, longest pass {:.1} ms, backlog ≤ {}",
        c.samples_out, c.batches, c.samples_dropped, c.bounds_out, c.bounds_lost, c.link_outages, c.foreign_run,
        c.longest_put_ms, c.longest_pass_ms, c.max_backlog
    );
    drop(b);
    drop(domain);
    ExitCode::Ok
}
