//! The `drive-bridge` process: the plant side of the smiarc stack for a CiA 402 drive in
//! cyclic synchronous torque mode, over UDP (`--drive`) or EtherCAT (`--ethercat IFACE`:
//! ethercrab as the master, `crate::ecat`); the link is a `crate::link::Transport`. It follows docs/plant-contract.md exactly like `plant-sim`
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

use crate::cia402::{cw, next_controlword, State, Target};
use crate::cycle_time::CycleTime;
use crate::ecat::pdo_map::PdoVariant;
use crate::emu_args::UnitsArgs;
use crate::error::DriveError;
use crate::link::{udp::Udp, Link, Transport};
use crate::units::Units;
use clap::Parser;
use serde::{Deserialize, Serialize};
use smiarc_contract::messages::{sample_status, MAX_ORDER};
use smiarc_contract::{ExitCode, Role};
use smiarc_ipc::clock::{now_ns, sleep_until};
use smiarc_ipc::latency::{Latency, Percentiles};
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::plant_side::{cia402_error_text, Answer, FaultKind, PlantReport, PlantSide, PlantSideArgs};
use smiarc_ipc::shell::{self, Context, Failure, Flow, Outcome, RoleStep, ShellError};
use smiarc_ipc::Mode;

/// Command status bit (operator → bridge): reset a drive fault. Not set by the stack's
/// controller; an operator tool sets it.
pub use smiarc_contract::messages::command_status::FAULT_RESET;

#[derive(Debug, Clone, Parser)]
#[command(
    name = "drive-bridge",
    about = "Plant side of the smiarc stack for a CiA 402 drive (cyclic synchronous torque) over UDP or EtherCAT"
)]
pub struct BridgeArgs {
    #[command(flatten)]
    pub plant: PlantSideArgs,
    /// The drive (emulator) address, ADDR:PORT: the UDP link.
    #[arg(long, required_unless_present = "ethercat", conflicts_with = "ethercat")]
    pub drive: Option<String>,
    /// The network interface of an EtherCAT segment with the drive (CAP_NET_RAW): the
    /// EtherCAT link, ethercrab as the master.
    #[arg(long, value_name = "IFACE")]
    pub ethercat: Option<String>,
    /// EtherCAT: the PDO mapping written to the drive in PRE-OP.
    #[arg(long, value_enum, default_value_t = PdoVariant::Cst)]
    pub pdo: PdoVariant,
    /// EtherCAT: seconds for the start-up (INIT → OP with the SDO set-up).
    #[arg(long, default_value_t = 10.0)]
    pub setup_timeout: f64,
    /// Local address to bind, ADDR:PORT (port 0 = any).
    #[arg(long, default_value = "0.0.0.0:0")]
    pub bind: String,
    #[command(flatten)]
    pub units: UnitsArgs,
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
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct DriveReport {
    /// The drive's address (UDP) or interface (EtherCAT).
    pub drive: String,
    /// "udp" or "ethercat".
    pub link: String,
    /// Cycles whose answer came back with a wrong working counter (lost: no sample).
    pub wkc_errors: u64,
    /// EtherCAT: frames out and back, frames that matched nothing (late), send errors,
    /// exchanges that failed in ethercrab.
    pub frames_sent: u64,
    pub frames_received: u64,
    pub frames_unmatched: u64,
    pub send_errors: u64,
    pub exchange_errors: u64,
    /// EtherCAT: the start-up (device, identity, SDO writes, time, PDI sizes).
    pub ethercat: Option<crate::ecat::master::Startup>,
    /// EtherCAT: the drive's AL state last seen, and the PDO mapping variant.
    pub al_state: String,
    pub pdo: String,
    /// A device fault beyond the statusword (EtherCAT: the drive left OP).
    pub device_fault: Option<String>,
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

/// `plant.json` of a drive bridge: the plant side's report and the drive's.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct Report {
    #[serde(flatten)]
    pub plant: PlantReport,
    #[serde(flatten)]
    pub drive: DriveReport,
}

/// The feedback of one instant t_k.
struct Feedback {
    /// The answer to the last cycle arrived (in time or within the grace) and is
    /// plausible: sample k is published.
    publish: bool,
    state: State,
    x: f64,
    v: f64,
    torque_actual: i16,
}

/// The bridge's step: one period of the drive.
struct Bridge {
    side: PlantSide,
    link: Link,
    units: Units,
    args: BridgeArgs,
    cycle_time: CycleTime,
    scenario: String,
    h: f64,
    grace_ns: u64,
    /// The drive was enabled (READY announced): it is disabled at the end.
    enabled: bool,
    /// Keep-alive cycles while waiting for START: the next one's time.
    next: u64,
    k: u64,
    /// An ARM_REQUEST came while the drive was not yet enabled: the re-arm waits for it.
    want_arm: bool,
    encoder_latched: bool,
    fault_latched: bool,
    /// The statusword's fault of this episode was recorded (with its 0x603F code), whether
    /// or not a device fault latched first.
    statusword_fault_seen: bool,
    reset_requested: bool,
    /// (k, x, v) of the last fresh feedback.
    prev_fb: Option<(u64, f64, f64)>,
    published_any: bool,
    final_x: [f64; 2],
}

impl Bridge {
    fn new(args: &BridgeArgs, ctx: &Context) -> Result<Self, ShellError> {
        let sc = &ctx.sc;
        if sc.model.order != 2 {
            return Err(ShellError::Config(format!(
                "a drive gives position and velocity: model.order must be 2 (got {})",
                sc.model.order
            )));
        }
        if ctx.args.mode != Mode::Realtime {
            return Err(ShellError::Config(
                "drive-bridge runs in --mode realtime only (a drive keeps its own time)".into(),
            ));
        }
        let units = args.units.units().map_err(ShellError::role)?;
        args.plant.schedule();
        let h = sc.rates.control_period_s;
        let cycle_time = CycleTime::from_seconds(h).ok_or_else(|| ShellError::role(DriveError::CycleTime(h)))?;
        let side = PlantSide::open(ctx, &args.plant, 10_000)?;
        let mut link = open_link(args, cycle_time)?;
        link.rep.force_resolution_n = units.force_resolution();
        link.rep.position_resolution_m = 1.0 / units.counts_per_m;
        Ok(Bridge {
            grace_ns: (args.feedback_grace.clamp(0.0, 0.5) * side.h_ns() as f64) as u64,
            side,
            link,
            units,
            args: args.clone(),
            cycle_time,
            scenario: sc.name.clone(),
            h,
            enabled: false,
            next: 0,
            k: 0,
            want_arm: false,
            encoder_latched: false,
            fault_latched: false,
            statusword_fault_seen: false,
            reset_requested: args.fault_reset,
            prev_fb: None,
            published_any: false,
            final_x: [0.0; 2],
        })
    }

    /// One cycle of the enabling: the controlword of the 402 state machine towards
    /// "operation enabled" (resetting a fault with `--fault-reset`). A drive that runs
    /// another cycle time is refused.
    fn enable_cycle(&mut self, next: u64) -> Result<(), Failure> {
        let link = &mut self.link;
        let st = link.state();
        let target = if self.args.fault_reset && st.is_fault() { Target::ResetAndEnable } else { Target::Enabled };
        let c = next_controlword(st, target, link.last_cw);
        if c & cw::FAULT_RESET != 0 {
            link.rep.fault_resets_sent += 1;
        }
        link.send(c, 0);
        link.rep.enable_cycles += 1;
        link.wait_answer(next);
        if let Some(t) = link.last {
            link.note_error(t.error_code);
            if !t.cycle_time.same_as(self.cycle_time) {
                return Err(Failure::no_peer(format!(
                    "drive at {}: drive cycle time {} ≠ stack period {} (scenario {}); run the stack at the drive's period (e.g. --scenario paper-1khz) or set the drive's cycle time (its object 0x60C2, interpolation time period) to the stack's period",
                    self.link.rep.drive, t.cycle_time, self.cycle_time, self.scenario
                )));
            }
        }
        Ok(())
    }

    /// Why the drive is not enabled (after `--enable-timeout`).
    fn not_enabled(&self) -> Failure {
        let st = self.link.state();
        let e = self.link.last.map(|t| t.error_code).unwrap_or(0);
        Failure::no_peer(format!(
            "drive at {} not enabled within {} s: {} (error code 0x{e:04X}{})",
            self.link.rep.drive,
            self.args.enable_timeout,
            if self.link.last.is_some() { st.name() } else { "no answer" },
            if st.is_fault() && !self.args.fault_reset { "; --fault-reset resets it" } else { "" }
        ))
    }

    /// The feedback at t_k: the answer to the cycle sent in the last period (a late one is
    /// waited for up to --feedback-grace of a period), checked for plausibility against
    /// the previous sample (consecutive samples only: across a gap the mean-velocity
    /// estimate is not good enough).
    fn feedback(&mut self, k: u64, t_k: u64) -> Feedback {
        let mut faults: Vec<(FaultKind, Option<u16>, String)> = Vec::new();
        let link = &mut self.link;
        let fresh = link.poll() || link.wait_answer(t_k + self.grace_ns);
        if !fresh {
            link.rep.samples_skipped_feedback_lost += 1;
        }
        let fb = link.last.unwrap_or_default();
        link.note_error(fb.error_code);
        let (x, v) = (self.units.counts_to_m(fb.position), self.units.counts_to_mps(fb.velocity));
        let mut publish = fresh;
        if fresh {
            if let Some((_, xp, vp)) = self.prev_fb.filter(|p| p.0 + 1 == k) {
                if (x - xp - 0.5 * (v + vp) * self.h).abs() > self.args.encoder_jump_m {
                    publish = false;
                    link.rep.samples_skipped_encoder += 1;
                    if !self.encoder_latched {
                        self.encoder_latched = true;
                        link.rep.encoder_faults += 1;
                        let what = format!("position step of {:.6} m in one period", x - xp);
                        eprintln!("drive-bridge: encoder step implausible at k = {k} ({what})");
                        faults.push((FaultKind::Encoder, None, what));
                    }
                }
            }
            self.prev_fb = Some((k, x, v));
            if publish {
                self.final_x = [x, v];
            }
        }
        let state = State::from_statusword(fb.statusword);
        if let Some(why) = link.t.device_fault() {
            if link.rep.device_fault.is_none() {
                link.rep.device_fault = Some(why.to_string());
                eprintln!("drive-bridge: device fault at k = {k}: {why}");
                if !self.fault_latched {
                    link.rep.drive_faults += 1;
                }
                self.fault_latched = true;
                faults.push((FaultKind::Device, None, why.to_string()));
            }
        }
        if state.is_fault() && !self.statusword_fault_seen {
            // recorded with its code also when a device fault (the drive left OP) came first
            self.statusword_fault_seen = true;
            if !self.fault_latched {
                self.fault_latched = true;
                link.rep.drive_faults += 1;
            }
            let text = cia402_error_text(fb.error_code);
            eprintln!("drive-bridge: drive fault at k = {k}: error code 0x{:04X} ({text})", fb.error_code);
            faults.push((FaultKind::Drive, Some(fb.error_code), text.to_string()));
        }
        for (kind, code, text) in faults {
            self.side.fault(kind, k, code, &text);
        }
        Feedback { publish, state, x, v, torque_actual: fb.torque_actual }
    }

    fn drive_fault(&self) -> bool {
        self.fault_latched || self.encoder_latched
    }

    /// Sample k from the feedback, and the command answering it (or its stand-in).
    /// Returns whether the command came in time.
    fn publish_and_answer(&mut self, k: u64, t_k: u64, fb: &Feedback, life: &mut Lifecycle) -> bool {
        let drive_fault = self.drive_fault();
        let mut extra = if drive_fault { sample_status::DRIVE_FAULT } else { 0 };
        if fb.state == State::OperationEnabled {
            extra |= sample_status::DRIVE_ENABLED;
        }
        let mut xbar = [0.0; MAX_ORDER];
        xbar[0] = fb.x;
        xbar[1] = fb.v;
        // what the drive applied over [t_{k−1}, t_k], as it reports it
        let u_applied = if k == 0 { 0.0 } else { self.units.permille_to_force(fb.torque_actual) };
        let before = self.side.rep.samples_published;
        let t_pub = self.side.publish(k, xbar, 2, u_applied, extra);
        self.published_any |= self.side.rep.samples_published > before;
        let answer = self.side.await_command(k, t_k, t_pub, life);
        let fresh = matches!(answer, Answer::Fresh { .. });
        match answer {
            Answer::Fresh { cmd, rearm } => {
                if cmd.status & FAULT_RESET != 0 {
                    self.reset_requested = true;
                }
                if rearm && !drive_fault {
                    self.want_arm = true;
                }
            }
            Answer::Missed { stopped: true } => self.want_arm = false,
            Answer::Missed { stopped: false } | Answer::End(_) => {}
        }
        fresh
    }

    /// Re-arm once the drive is enabled again, on a period whose command came in time (a
    /// re-arm on a missed period would apply the held command of an earlier period that
    /// was never applied); reset a fault only when told; the master image of the next cycle
    /// (controlword, target torque). `fresh`: this period's command came in time.
    fn command_drive(&mut self, fb: &Feedback, fresh: bool) {
        let drive_fault = self.drive_fault();
        let may = self.side.may_rearm();
        let rule = &mut self.side.rule;
        if self.want_arm && fresh && !rule.armed() && fb.state == State::OperationEnabled && !drive_fault && may {
            rule.rearm();
            self.want_arm = false;
        }
        if drive_fault && self.reset_requested && !fb.state.is_fault() && self.link.t.device_fault().is_none() {
            self.fault_latched = false;
            self.statusword_fault_seen = false;
            self.encoder_latched = false;
            self.reset_requested = self.args.fault_reset;
        }
        let target = if self.fault_latched && self.reset_requested {
            Target::ResetAndEnable
        } else if rule.armed() || self.want_arm {
            Target::Enabled
        } else {
            Target::Disabled
        };
        let link = &mut self.link;
        let c = next_controlword(fb.state, target, link.last_cw);
        if c & cw::FAULT_RESET != 0 && link.last_cw & cw::FAULT_RESET == 0 {
            link.rep.fault_resets_sent += 1;
        }
        let u = self.side.input();
        if fb.state == State::OperationEnabled {
            link.rep.cycles_enabled += 1;
        }
        link.send(c, self.units.force_to_permille(u));
    }
}

impl RoleStep for Bridge {
    type Report = Report;

    /// Enables the drive through the 402 state machine (a drive faults when cycles stop:
    /// READY only once it is enabled, and the cycles go on while waiting for START).
    fn before_ready(&mut self, life: &mut Lifecycle) -> Result<(), Failure> {
        let h_ns = self.side.h_ns();
        let t_en = now_ns();
        let until = t_en + (self.args.enable_timeout * 1e9) as u64;
        let mut next = t_en;
        while self.link.state() != State::OperationEnabled {
            if now_ns() > until || life.should_stop() {
                return Err(self.not_enabled());
            }
            next += h_ns;
            self.enable_cycle(next)?;
            sleep_until(next, 0);
        }
        eprintln!(
            "drive-bridge: drive at {} enabled after {} cycles",
            self.link.rep.drive, self.link.rep.enable_cycles
        );
        self.enabled = true;
        Ok(())
    }

    /// The keep-alive cycle while waiting for START.
    fn while_waiting(&mut self) {
        let link = &mut self.link;
        if self.next == 0 {
            self.next = now_ns();
        }
        link.send(next_controlword(link.state(), Target::Enabled, link.last_cw), 0);
        self.next += self.side.h_ns();
        link.wait_answer(self.next);
        sleep_until(self.next, 0);
    }

    fn started(&mut self, start_ns: u64) {
        self.side.started(start_ns);
        // the keep-alive cycle in flight answers before t_0: its answer is sample 0's feedback
        self.link.wait_answer(start_ns.saturating_sub(20_000));
    }

    /// Period k: the feedback at t_k, sample k and its command, the next master image.
    fn step(&mut self, life: &mut Lifecycle) -> Flow {
        let k = self.k;
        if k >= self.side.steps() {
            return if self.published_any { Flow::Completed } else { Flow::Ended };
        }
        let t_k = self.side.wait_for_instant(k);
        let fb = self.feedback(k, t_k);
        if self.drive_fault() && self.side.rule.armed() {
            self.side.rule.force_safe_stop();
            self.want_arm = false;
        }
        let fresh = if fb.publish {
            self.publish_and_answer(k, t_k, &fb, life)
        } else {
            if k > 0 {
                // no sample, so no command for this period: a miss (the horizon stands in;
                // a link that stays silent safe-stops within the budget)
                self.side.rule.on_miss(k);
            }
            false
        };
        self.command_drive(&fb, fresh);
        // off the critical path: the horizon that followed this period's command
        self.side.after_period(k, life);
        // the answer is the feedback of t_{k+1}
        let (h_ns, spin_ns) = (self.side.h_ns(), self.side.spin_ns());
        self.link.wait_answer(t_k + h_ns - spin_ns.min(h_ns / 4));
        self.k += 1;
        Flow::Continue
    }

    /// Controlled disable at the end: disable operation, shutdown, disable voltage (a few
    /// cycles each, until the drive reports it).
    fn wind_down(&mut self) {
        if !self.enabled {
            return;
        }
        let h_ns = self.side.h_ns();
        for c in [cw::DISABLE_OPERATION, cw::SHUTDOWN, cw::DISABLE_VOLTAGE] {
            self.link.poll();
            self.link.send(c, 0);
            let t = now_ns() + h_ns;
            self.link.wait_answer(t);
            sleep_until(t, 0);
        }
        self.link.t.close();
    }

    fn report(&mut self, outcome: &Outcome) -> Report {
        let link = &self.link;
        let mut r = Report { plant: self.side.report(outcome, &self.final_x), drive: link.rep.clone() };
        if let Some((code, text)) = link.t.device_fault_code() {
            // read at the close: the device fault's AL status code, and what it means
            for f in r.plant.faults.iter_mut().filter(|f| f.kind == FaultKind::Device && f.code.is_none()) {
                f.code = Some(format!("0x{code:04X}"));
                f.text = format!("{}: AL status code {text}", f.text);
            }
        }
        link.t.report(&mut r.drive);
        r.drive.cycle_round_trip = link.rtt.percentiles();
        r.drive.final_drive_state = link.state().name().into();
        r.drive.final_error_code = format!("0x{:04X}", link.last.map(|t| t.error_code).unwrap_or(0));
        r
    }

    fn histograms(&self) -> Vec<&Latency> {
        let mut h = self.side.histograms();
        h.push(&self.link.rtt);
        h
    }

    fn log_lines(&self, r: &Report) -> Vec<String> {
        let mut lines = PlantSide::log_lines(&r.plant, &self.side.rtt);
        lines.insert(1, self.link.rtt.line());
        let d = &r.drive;
        lines.push(format!(
            "{} link: {} cycles sent, {} lost, {} wrong working counters, {} drive faults, {} encoder faults, drive {}",
            d.link,
            d.datagrams_sent,
            d.datagrams_lost,
            d.wkc_errors,
            d.drive_faults,
            d.encoder_faults,
            d.final_drive_state
        ));
        lines
    }
}

/// The link the arguments name: UDP to `--drive`, or EtherCAT on `--ethercat` (the drive
/// brought to OP with its CiA 402 set-up first).
fn open_link(args: &BridgeArgs, ct: CycleTime) -> Result<Link, ShellError> {
    let (t, drive, kind): (Box<dyn Transport>, String, &str) = match (&args.ethercat, &args.drive) {
        (Some(iface), _) => {
            let sock = crate::ecat::raw_socket::RawSocket::open(iface)
                .map_err(|e| ShellError::Device(format!("EtherCAT on {iface}: {e}")))?;
            let m = crate::ecat::master::Master::open(Box::new(sock), ct, args.pdo, args.setup_timeout)
                .map_err(|e| ShellError::Device(format!("{iface}: {e}")))?;
            let st = &m.startup;
            eprintln!(
                "drive-bridge: EtherCAT on {iface}: {} (vendor {}, product {}) in OP after {:.0} ms, {} SDO writes, PDO {} ({} bytes out, {} in)",
                st.device, st.vendor_id, st.product_code, st.setup_ms, st.sdo_writes, args.pdo.name(), st.output_bytes, st.input_bytes
            );
            (crate::ecat::link::transport(m, ct), iface.clone(), "ethercat")
        }
        (None, Some(d)) => (Box::new(Udp::open(&args.bind, d)?), d.clone(), "udp"),
        (None, None) => return Err(ShellError::Config("drive-bridge: --drive ADDR:PORT or --ethercat IFACE".into())),
    };
    Ok(Link::new(t, DriveReport { drive, link: kind.into(), ..Default::default() }, ct))
}

/// Runs the bridge; returns its exit code.
pub fn run(args: BridgeArgs) -> ExitCode {
    shell::run("drive-bridge", Role::Plant, &args.plant.stack, |ctx| Bridge::new(&args, ctx))
}
