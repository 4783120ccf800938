//! The `drive-bridge` process: the plant side of the smiarc stack for a CiA 402 drive in
//! cyclic synchronous torque mode behind UDP (a real drive's fieldbus master would sit
//! where the socket is). It follows docs/plant-contract.md exactly like `plant-sim`
//! (life-cycle, sample publication at t_k, validation, deadline, safe stop, re-arm on
//! ARM_REQUEST, `plant.json`), and in addition:
//!
//! * agrees on the cycle time with the drive first: every master image carries the
//!   stack's period (0x60C2), the drive answers with its own, and a drive with another
//!   cycle time is refused before it is enabled (`drive cycle time 1 ms ≠ stack period
//!   0.1 ms`, FAILED, exit 3);
//! * enables the drive through the 402 state machine *before* announcing READY (and keeps
//!   cycling it while waiting for START: a drive faults when cycles stop);
//! * per period k: publishes sample k from the drive's feedback at t_k (position and
//!   velocity in increments → m, m/s; torque actual in ‰ → N: `u_applied` is the force
//!   the drive actually applied, quantised), takes the controller's command, and sends
//!   the master image of cycle k (controlword, mode 10, target torque in ‰);
//! * a missed command applies the controller's horizon entry for the period, under the
//!   supervision of `smiarc_ipc::plant_side` (time budget, leaky miss counter);
//! * feedback that did not arrive by t_{k+1} (a lost or late datagram) is counted and the
//!   sample of that instant is **not published** (the stack sees a gap in k: the
//!   identifier restarts its filters, the controller counts a lost sample): a lost
//!   datagram is never silently replaced by a guess;
//! * an implausible encoder step (|Δx − v̄·Δt| > `--encoder-jump-m`) is an encoder fault:
//!   that sample is not published, the fault is latched (DRIVE_FAULT) and the bridge
//!   safe-stops;
//! * a drive fault (statusword fault) sets DRIVE_FAULT and safe-stops at once; the fault is
//!   reset (rising edge of controlword bit 7) only with `--fault-reset` or on a command
//!   with the FAULT_RESET status bit; the bridge then stays safe-stopped until re-armed;
//! * safe stop = torque 0 **and** a controlled disable (disable operation: operation
//!   enabled → switched on); re-arm on ARM_REQUEST re-enables the drive, and commands are
//!   applied again once it reports operation enabled. DRIVE_ENABLED is set while the drive
//!   reports operation enabled.

use crate::cia402::{cw, next_controlword, State, Target, MODE_CST};
use crate::cycle_time::CycleTime;
use crate::image::{RxImage, TxImage};
use crate::units::Units;
use clap::Parser;
use serde::Serialize;
use smiarc_contract::messages::{process_state, role, sample_status, Header, PlantSample, MAX_ORDER};
use smiarc_contract::validate::Limits;
use smiarc_ipc::clock::{now_ns, sleep_until};
use smiarc_ipc::latency::{Latency, Percentiles};
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::plant_side::{CommandIntake, SafeStopRule};
use smiarc_ipc::ports::{publisher, send, subscriber, StackPorts};
use smiarc_ipc::{rt, Domain, Mode};
use smiarc_plant::process::{PlantArgs, PlantReport};
use std::net::UdpSocket;

/// Command status bit (operator → bridge): reset a drive fault. Not set by the stack's
/// controller; an operator tool sets it.
pub use smiarc_contract::messages::command_status::FAULT_RESET;

#[derive(Debug, Parser)]
#[command(
    name = "drive-bridge",
    about = "Plant side of the smiarc stack for a CiA 402 drive (cyclic synchronous torque) behind UDP"
)]
pub struct BridgeArgs {
    #[command(flatten)]
    pub plant: PlantArgs,
    /// The drive (emulator) address, ADDR:PORT.
    #[arg(long)]
    pub drive: String,
    /// Local address to bind, ADDR:PORT (port 0 = any).
    #[arg(long, default_value = "0.0.0.0:0")]
    pub bind: String,
    /// Force constant, N/A.
    #[arg(long, default_value_t = 10.0)]
    pub force_constant: f64,
    /// Rated current, A (1000 ‰ of target torque).
    #[arg(long, default_value_t = 4.0)]
    pub rated_current: f64,
    /// Encoder increments per metre.
    #[arg(long, default_value_t = 1e7)]
    pub counts_per_m: f64,
    /// Reset drive faults (controlword bit 7). Without it a fault stays until a command
    /// carries the FAULT_RESET status bit (8).
    #[arg(long)]
    pub fault_reset: bool,
    /// Seconds to enable the drive before giving up (exit 3).
    #[arg(long, default_value_t = 2.0)]
    pub enable_timeout: f64,
    /// An answer not there at t_k is waited for this fraction of the period more (then the
    /// datagram is counted lost and sample k is not published).
    #[arg(long, default_value_t = 0.4)]
    pub feedback_grace: f64,
    /// Encoder plausibility: largest |Δx − mean velocity·h| between consecutive samples, m.
    #[arg(long, default_value_t = 1e-3)]
    pub encoder_jump_m: f64,
}

/// The drive's part of `plant.json`.
#[derive(Debug, Clone, Serialize, Default)]
pub struct DriveReport {
    pub drive: String,
    pub datagrams_sent: u64,
    pub answers_received: u64,
    /// Master cycles whose answer never came in time (lost either way, or late).
    pub datagrams_lost: u64,
    /// Answers that arrived after their cycle (counted in `datagrams_lost` too).
    pub answers_late: u64,
    pub answers_invalid: u64,
    /// Samples not published because their feedback was lost.
    pub samples_skipped_feedback_lost: u64,
    /// Samples not published because the encoder step was implausible.
    pub samples_skipped_encoder: u64,
    pub encoder_faults: u64,
    pub drive_faults: u64,
    pub fault_resets_sent: u64,
    /// Error codes 0x603F seen, as hex strings, in order of appearance.
    pub error_codes: Vec<String>,
    pub enable_cycles: u64,
    pub cycles_enabled: u64,
    pub final_drive_state: String,
    pub final_error_code: String,
    pub force_resolution_n: f64,
    pub position_resolution_m: f64,
    /// Master image sent → drive answer received, ns.
    pub cycle_round_trip: Percentiles,
}

#[derive(Debug, Clone, Serialize, Default)]
struct Report {
    #[serde(flatten)]
    plant: PlantReport,
    #[serde(flatten)]
    drive: DriveReport,
}

/// The UDP link to the drive: one image out, one answer back per cycle.
struct Link {
    sock: UdpSocket,
    cycle: u32,
    sent_at: u64,
    answered: bool,
    last: Option<TxImage>,
    rtt: Latency,
    rep: DriveReport,
    last_cw: u16,
    /// The stack's period, sent in every image (0x60C2).
    cycle_time: CycleTime,
}

impl Link {
    fn open(bind: &str, drive: &str, cycle_time: CycleTime) -> Result<Self, String> {
        let sock = UdpSocket::bind(bind).map_err(|e| format!("cannot bind {bind}: {e}"))?;
        sock.connect(drive).map_err(|e| format!("cannot reach the drive at {drive}: {e}"))?;
        Ok(Link {
            sock,
            cycle: 0,
            sent_at: 0,
            answered: true,
            last: None,
            rtt: Latency::new("drive_cycle_round_trip"),
            rep: DriveReport { drive: drive.into(), ..Default::default() },
            last_cw: 0,
            cycle_time,
        })
    }

    /// Sends the next cycle's image.
    fn send(&mut self, controlword: u16, torque: i16) {
        if !self.answered {
            self.rep.datagrams_lost += 1;
        }
        self.cycle = self.cycle.wrapping_add(1);
        let img = RxImage {
            cycle: self.cycle,
            controlword,
            mode: MODE_CST,
            target_torque: torque,
            cycle_time: self.cycle_time,
        };
        self.last_cw = controlword;
        self.sent_at = now_ns();
        self.answered = false;
        // a send error (e.g. ICMP unreachable reported on a connected socket) is a lost cycle
        if self.sock.send(&img.encode()).is_ok() {
            self.rep.datagrams_sent += 1;
        }
    }

    fn take(&mut self, b: &[u8]) {
        match TxImage::decode(b) {
            Ok(tx) if tx.cycle == self.cycle && !self.answered => {
                self.answered = true;
                self.rep.answers_received += 1;
                self.rtt.record(now_ns().saturating_sub(self.sent_at));
                self.last = Some(tx);
            }
            Ok(_) => self.rep.answers_late += 1,
            Err(_) => self.rep.answers_invalid += 1,
        }
    }

    /// Takes what arrived (without blocking); true once the current cycle is answered.
    fn poll(&mut self) -> bool {
        use std::os::fd::AsRawFd;
        let mut buf = [0u8; 64];
        loop {
            // SAFETY: valid buffer of the given length; MSG_DONTWAIT never blocks.
            let n =
                unsafe { libc::recv(self.sock.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len(), libc::MSG_DONTWAIT) };
            if n < 0 {
                return self.answered; // EAGAIN, or e.g. ECONNREFUSED: nothing listens (yet)
            }
            self.take(&buf[..n as usize]);
        }
    }

    /// Waits until the current cycle is answered or `until`, blocked in the kernel (the
    /// drive, or an emulator on the same core, gets the CPU at once).
    fn wait_answer(&mut self, until: u64) -> bool {
        let mut buf = [0u8; 64];
        loop {
            if self.poll() {
                return true;
            }
            let now = now_ns();
            if now + 5_000 >= until {
                return false;
            }
            let _ = self.sock.set_read_timeout(Some(std::time::Duration::from_nanos(until - now)));
            if let Ok(n) = self.sock.recv(&mut buf) {
                self.take(&buf[..n]);
            }
        }
    }

    fn state(&self) -> State {
        self.last.map(|t| State::from_statusword(t.statusword)).unwrap_or(State::NotReadyToSwitchOn)
    }

    fn note_error(&mut self, code: u16) {
        if code != 0 {
            let s = format!("0x{code:04X}");
            if self.rep.error_codes.last() != Some(&s) {
                self.rep.error_codes.push(s);
            }
        }
    }
}

fn limits(sc: &smiarc_contract::Scenario) -> Limits {
    Limits { state: 1e6, input: sc.controller.u_max * (1.0 + 1e-9), bound: 1e9 }
}

/// Runs the bridge; returns the exit code.
pub fn run(args: BridgeArgs) -> i32 {
    match run_inner(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("drive-bridge: error: {e}");
            2
        }
    }
}

fn run_inner(args: BridgeArgs) -> Result<i32, String> {
    let pa = &args.plant;
    let sa = &pa.stack;
    let sc = sa.scenario()?;
    if sc.model.order != 2 {
        return Err(format!("a drive gives position and velocity: model.order must be 2 (got {})", sc.model.order));
    }
    if sa.mode != Mode::Realtime {
        return Err("drive-bridge runs in --mode realtime only (a drive keeps its own time)".into());
    }
    let units = Units {
        force_constant: args.force_constant,
        rated_current: args.rated_current,
        counts_per_m: args.counts_per_m,
    };
    units.validate()?;
    let run_id = sa.effective_run_id();
    let out = sa.out_dir();
    let cores =
        if pa.cores.is_empty() { rt::last_core().map(rt::other_cores).unwrap_or_default() } else { pa.cores.clone() };
    if !cores.is_empty() {
        rt::restrict_to_cores(&cores);
    }
    rt::set_timer_slack_ns(1);
    if pa.rt_priority > 0 {
        rt::realtime(pa.rt_priority);
    }
    let domain = Domain::open(&sa.prefix, "plant")?;
    let ports = StackPorts::open(&domain, &sc)?;
    let sample_pub = publisher(&ports.sample)?;
    let cmd_sub = subscriber(&ports.command, ports.sizing.command)?;
    let horizon_sub = subscriber(&ports.horizon, ports.sizing.horizon)?;
    let notifier = if pa.notify_samples {
        Some(ports.sample_ready.notifier_builder().create().map_err(|e| format!("cannot create notifier: {e:?}"))?)
    } else {
        None
    };
    let mut life = Lifecycle::new(&ports, role::PLANT, run_id)?;
    let h = sc.rates.control_period_s;
    let cycle_time = CycleTime::from_seconds(h).ok_or_else(|| {
        format!("rates.control_period_s = {h} s is not a drive cycle time (0x60C2: 1..=255 · 10^-9..0 s)")
    })?;
    let mut link = Link::open(&args.bind, &args.drive, cycle_time)?;
    link.rep.force_resolution_n = units.force_resolution();
    link.rep.position_resolution_m = 1.0 / units.counts_per_m;

    let h_ns = (h * 1e9).round() as u64;
    let steps = sc.steps();
    let lim = limits(&sc);
    let mut rep = PlantReport {
        role: "plant",
        mode: sa.mode.as_str().into(),
        rate_hz: 1.0 / h,
        steps_planned: steps,
        ..Default::default()
    };
    let mut rule = SafeStopRule::new(pa.supervision(&sc)?);
    rule.never_safe_stop = pa.never_safe_stop;
    let mut rtt = Latency::new("plant_round_trip");
    let mut wake = Latency::new("plant_wake_late");
    let mut reset_requested = args.fault_reset;

    // ---- enable the drive before READY
    let enable_target = |link: &Link, reset: bool| {
        if reset && link.state().is_fault() {
            Target::ResetAndEnable
        } else {
            Target::Enabled
        }
    };
    let t_en = now_ns();
    let until = t_en + (args.enable_timeout * 1e9) as u64;
    let mut next = t_en;
    loop {
        let st = link.state();
        if st == State::OperationEnabled {
            break;
        }
        if now_ns() > until || life.should_stop() {
            let e = link.last.map(|t| t.error_code).unwrap_or(0);
            let why = format!(
                "drive at {} not enabled within {} s: {} (error code 0x{e:04X}{})",
                args.drive,
                args.enable_timeout,
                if link.last.is_some() { st.name() } else { "no answer" },
                if st.is_fault() && !args.fault_reset { "; --fault-reset resets it" } else { "" }
            );
            rep.failure = Some(why.clone());
            eprintln!("drive-bridge: {why}");
            finish(&out, &rep, &link, &rtt, &wake, &mut life, process_state::FAILED);
            return Ok(3);
        }
        let c = next_controlword(st, enable_target(&link, args.fault_reset), link.last_cw);
        if c & cw::FAULT_RESET != 0 {
            link.rep.fault_resets_sent += 1;
        }
        link.send(c, 0);
        link.rep.enable_cycles += 1;
        next += h_ns;
        link.wait_answer(next);
        if let Some(t) = link.last {
            link.note_error(t.error_code);
            if !t.cycle_time.same_as(cycle_time) {
                let why = format!(
                    "drive at {}: drive cycle time {} ≠ stack period {cycle_time} (scenario {}); run the stack at the drive's period (e.g. --scenario paper-1khz) or set the drive's",
                    args.drive, t.cycle_time, sc.name
                );
                rep.failure = Some(why.clone());
                eprintln!("drive-bridge: error: {why}");
                finish(&out, &rep, &link, &rtt, &wake, &mut life, process_state::FAILED);
                return Ok(3);
            }
        }
        sleep_until(next, 0);
    }
    eprintln!("drive-bridge: drive at {} enabled after {} cycles", args.drive, link.rep.enable_cycles);

    // ---- READY, keep cycling until START
    life.announce(process_state::READY, 0);
    let until = now_ns() + (sa.peer_timeout * 1e9) as u64;
    let mut last_announce = now_ns();
    let mut next = now_ns();
    let start_ns = loop {
        if let Some(c) = life.poll() {
            if c.command == smiarc_contract::messages::control_command::START {
                break Some(if c.arg == 0 { now_ns() } else { c.arg });
            }
        }
        if life.should_stop() {
            break None;
        }
        let now = now_ns();
        if now > until {
            rep.failure = Some("no START within --peer-timeout".into());
            disable(&mut link, h_ns);
            finish(&out, &rep, &link, &rtt, &wake, &mut life, process_state::FAILED);
            return Ok(3);
        }
        if now - last_announce > 50_000_000 {
            life.announce(process_state::READY, 0);
            last_announce = now;
        }
        let st = link.state();
        link.send(next_controlword(st, Target::Enabled, link.last_cw), 0);
        next += h_ns;
        link.wait_answer(next);
        sleep_until(next, 0);
    };
    let Some(start_ns) = start_ns else {
        rep.stopped_early = true;
        disable(&mut link, h_ns);
        finish(&out, &rep, &link, &rtt, &wake, &mut life, process_state::FINISHED);
        return Ok(0);
    };
    life.announce(process_state::RUNNING, 0);
    // the keep-alive cycle in flight answers before t_0: its answer is sample 0's feedback
    link.wait_answer(start_ns.saturating_sub(20_000));

    let mut want_arm = false;
    let mut encoder_latched = false;
    let mut fault_latched = false;
    let mut prev_fb: Option<(u64, f64, f64)> = None; // (k, x, v) of the last fresh feedback
    let seq_base = smiarc_ipc::clock::seq_base();
    let deadline_ns = (pa.deadline_fraction.clamp(0.05, 1.0) * h_ns as f64) as u64;
    let spin_ns = pa.spin_us.map(|u| u * 1000).unwrap_or((h_ns * 6 / 10).min(60_000));
    let mut intake = CommandIntake::new(run_id, lim, spin_ns, 10_000);
    let grace_ns = (args.feedback_grace.clamp(0.0, 0.5) * h_ns as f64) as u64;
    let mut published_any = false;
    let mut final_x = [0.0; 2];

    for k in 0..steps {
        if life.should_stop() {
            rep.stopped_early = true;
            break;
        }
        let t_k = start_ns + k * h_ns;
        let late = sleep_until(t_k, spin_ns);
        wake.record(late);
        if late > h_ns / 2 {
            rep.overruns += 1;
        }
        // ---- feedback at t_k: the answer to the cycle sent in the last period (a late
        // one is waited for up to --feedback-grace of a period)
        let fresh = link.poll() || link.wait_answer(t_k + grace_ns);
        let mut publish = fresh;
        if !fresh {
            link.rep.samples_skipped_feedback_lost += 1;
        }
        let fb = link.last.unwrap_or_default();
        let dstate = State::from_statusword(fb.statusword);
        link.note_error(fb.error_code);
        let x = units.counts_to_m(fb.position);
        let v = units.counts_to_mps(fb.velocity);
        if fresh {
            // plausibility against the previous sample (consecutive samples only: across
            // a gap the mean-velocity estimate is not good enough)
            if let Some((kp, xp, vp)) = prev_fb.filter(|p| p.0 + 1 == k) {
                let _ = kp;
                if (x - xp - 0.5 * (v + vp) * h).abs() > args.encoder_jump_m {
                    publish = false;
                    link.rep.samples_skipped_encoder += 1;
                    if !encoder_latched {
                        encoder_latched = true;
                        link.rep.encoder_faults += 1;
                        eprintln!(
                            "drive-bridge: encoder step implausible at k = {k} (Δx = {:.6} m in one period)",
                            x - xp
                        );
                    }
                }
            }
            prev_fb = Some((k, x, v));
            if publish {
                final_x = [x, v];
            }
        }
        if dstate.is_fault() && !fault_latched {
            fault_latched = true;
            link.rep.drive_faults += 1;
            eprintln!("drive-bridge: drive fault at k = {k}: error code 0x{:04X}", fb.error_code);
        }
        let drive_fault = fault_latched || encoder_latched;
        if drive_fault && rule.armed() {
            rule.force_safe_stop();
            want_arm = false;
        }
        // ---- publish sample k
        if publish {
            let mut status = rule.status_bits();
            if drive_fault {
                status |= sample_status::DRIVE_FAULT;
            }
            if dstate == State::OperationEnabled {
                status |= sample_status::DRIVE_ENABLED;
            }
            if k + 1 == steps {
                status |= sample_status::FINAL;
            }
            let mut xbar = [0.0; MAX_ORDER];
            xbar[0] = x;
            xbar[1] = v;
            let t_pub = now_ns();
            let sample = PlantSample {
                header: Header { seq: seq_base + k + 1, stamp_ns: t_pub, run_id },
                k,
                t: k as f64 * h,
                xbar,
                // what the drive applied over [t_{k−1}, t_k], as it reports it
                u_applied: if k == 0 { 0.0 } else { units.permille_to_force(fb.torque_actual) },
                order: 2,
                status,
            };
            if send(&sample_pub, sample).is_some() {
                rep.samples_published += 1;
                published_any = true;
            } else {
                rep.publish_failures += 1;
            }
            if let Some(n) = &notifier {
                let _ = n.notify();
            }
            // ---- the command answering k
            let due = t_k.max(t_pub) + deadline_ns;
            match intake.wait_for(&cmd_sub, k, t_pub, due, || life.should_stop()) {
                Some(c) => {
                    rtt.record(now_ns() - t_pub);
                    rep.commands_received += 1;
                    if c.status & FAULT_RESET != 0 {
                        reset_requested = true;
                    }
                    if rule.on_command(&c) && !drive_fault {
                        want_arm = true;
                    }
                }
                None => {
                    let was_armed = rule.armed();
                    intake.take_horizons(&horizon_sub, &mut rule);
                    rule.on_miss(k);
                    if was_armed && !rule.armed() {
                        want_arm = false;
                    }
                }
            }
        }
        // ---- re-arm once the drive is enabled again
        if want_arm && !rule.armed() && dstate == State::OperationEnabled && !drive_fault {
            rule.rearm();
            want_arm = false;
        }
        // ---- faults: reset only when told
        if drive_fault && reset_requested && !dstate.is_fault() {
            fault_latched = false;
            encoder_latched = false;
            reset_requested = args.fault_reset;
        }
        let target = if fault_latched && reset_requested {
            Target::ResetAndEnable
        } else if rule.armed() || want_arm {
            Target::Enabled
        } else {
            Target::Disabled
        };
        let c = next_controlword(dstate, target, link.last_cw);
        if c & cw::FAULT_RESET != 0 && link.last_cw & cw::FAULT_RESET == 0 {
            link.rep.fault_resets_sent += 1;
        }
        let u = rule.input();
        if dstate == State::OperationEnabled {
            link.rep.cycles_enabled += 1;
        }
        link.send(c, units.force_to_permille(u));
        // off the critical path: the horizon that followed this period's command
        intake.take_horizons(&horizon_sub, &mut rule);
        // the answer is the feedback of t_{k+1}
        link.wait_answer(t_k + h_ns - spin_ns.min(h_ns / 4));
        if k.is_multiple_of(256) {
            life.poll();
        }
    }
    rep.completed = !rep.stopped_early && published_any;
    disable(&mut link, h_ns);
    if rep.completed {
        life.wait_for_stop(2.0);
    }
    rep.safe_stop = rule.counters.clone();
    rep.commands_late = intake.late;
    rep.invalid_messages = intake.rejected_total() + life.rejected;
    rep.invalid_by_reason = intake.rejected_by_reason();
    rep.final_state = final_x.to_vec();
    finish(&out, &rep, &link, &rtt, &wake, &mut life, process_state::FINISHED);
    Ok(0)
}

/// Controlled disable at the end: disable operation, shutdown, disable voltage (a few
/// cycles each, until the drive reports it).
fn disable(link: &mut Link, h_ns: u64) {
    for c in [cw::DISABLE_OPERATION, cw::SHUTDOWN, cw::DISABLE_VOLTAGE] {
        link.poll();
        link.send(c, 0);
        let t = now_ns() + h_ns;
        link.wait_answer(t);
        sleep_until(t, 0);
    }
}

fn finish(
    out: &std::path::Path,
    rep: &PlantReport,
    link: &Link,
    rtt: &Latency,
    wake: &Latency,
    life: &mut Lifecycle,
    state: u32,
) {
    let mut r = Report { plant: rep.clone(), drive: link.rep.clone() };
    r.plant.round_trip = rtt.percentiles();
    r.plant.wake_late = wake.percentiles();
    r.drive.cycle_round_trip = link.rtt.percentiles();
    r.drive.final_drive_state = link.state().name().into();
    r.drive.final_error_code = format!("0x{:04X}", link.last.map(|t| t.error_code).unwrap_or(0));
    let _ = rtt.save(out);
    let _ = wake.save(out);
    let _ = link.rtt.save(out);
    if let Err(e) = smiarc_ipc::report::write_report(out, "plant", &r) {
        eprintln!("drive-bridge: cannot write plant.json: {e}");
    }
    eprintln!("drive-bridge: {}", rtt.line());
    eprintln!("drive-bridge: {}", link.rtt.line());
    eprintln!(
        "drive-bridge: published {} samples, {} commands, {} deadline misses, {} safe stops, {} invalid; {} datagrams sent, {} lost, {} drive faults, {} encoder faults, drive {}",
        r.plant.samples_published,
        r.plant.commands_received,
        r.plant.safe_stop.deadline_misses,
        r.plant.safe_stop.safe_stops,
        r.plant.invalid_messages,
        r.drive.datagrams_sent,
        r.drive.datagrams_lost,
        r.drive.drive_faults,
        r.drive.encoder_faults,
        r.drive.final_drive_state
    );
    life.announce(state, 0);
}
