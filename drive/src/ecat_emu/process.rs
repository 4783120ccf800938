//! The `ecat-emu` process: the emulated EtherCAT CiA 402 drive on a raw socket at the far
//! end of a link (e.g. a veth pair into a network namespace: loopback cannot carry raw
//! EtherCAT frames). Prints `ecat-emu: listening on IFACE` on stdout once the socket is
//! open; SIGINT/SIGTERM end it (report written).

use super::app::App;
use super::faults::{Every, LinkFaults};
use super::{al, Esc};
use crate::cycle_time::CycleTime;
use crate::ecat::raw_socket::RawSocket;
use crate::emu::{DriveEmu, Faults};
use crate::units::Units;
use clap::Parser;
use smiarc_ipc::clock::now_ns;
use smiarc_plant::ClassOnePlant;
use std::io::Write;

#[derive(Debug, Parser)]
#[command(name = "ecat-emu", about = "Emulated EtherCAT CiA 402 drive (CST, the scenario's motor) on a raw socket")]
pub struct EcatEmuArgs {
    /// The network interface to serve (the far end of the master's segment).
    pub iface: String,
    /// Scenario of the motor (plant, x0, h: the drive's cycle time 0x60C2).
    #[arg(long, default_value = "paper-1khz")]
    pub scenario: String,
    /// Override a scenario field by dotted path (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long, default_value_t = 10.0)]
    pub force_constant: f64,
    #[arg(long, default_value_t = 4.0)]
    pub rated_current: f64,
    #[arg(long, default_value_t = 1e7)]
    pub counts_per_m: f64,
    /// SM watchdog time, ms (register 0x0420 at power-on; 100 ms as real drives have).
    #[arg(long, default_value_t = 100.0)]
    pub sm_watchdog_ms: f64,
    /// Inject an encoder glitch at this drive cycle.
    #[arg(long)]
    pub glitch_at: Option<u64>,
    #[arg(long, default_value_t = 1 << 20)]
    pub glitch_counts: i32,
    /// Inject an over-current trip (0x2310) at this drive cycle.
    #[arg(long)]
    pub trip_at: Option<u64>,
    /// Lose every N-th process data frame on its way back.
    #[arg(long)]
    pub drop_every: Option<u64>,
    #[arg(long, default_value_t = 1)]
    pub drop_from: u64,
    /// A wrong working counter (outputs not taken) on every N-th process data frame.
    #[arg(long)]
    pub wkc_every: Option<u64>,
    #[arg(long, default_value_t = 1)]
    pub wkc_from: u64,
    /// Link down (the interface set down) this many seconds after OP was entered …
    #[arg(long)]
    pub link_down_at: Option<f64>,
    /// … for this many seconds (then up again).
    #[arg(long, default_value_t = 0.5)]
    pub link_down_for: f64,
    /// SCHED_FIFO priority (0 = default scheduler).
    #[arg(long, default_value_t = 65)]
    pub rt_priority: i32,
    /// Write the counters here (JSON) at exit.
    #[arg(long)]
    pub report: Option<std::path::PathBuf>,
    /// Exit after this many seconds (a safety net for tests).
    #[arg(long)]
    pub max_runtime: Option<f64>,
}

pub fn run(a: EcatEmuArgs) -> i32 {
    match run_inner(a) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("ecat-emu: error: {e}");
            2
        }
    }
}

fn build(a: &EcatEmuArgs) -> Result<Esc, String> {
    let sc = smiarc_contract::load_scenario(&a.scenario, &a.set).map_err(|e| e.to_string())?;
    let units =
        Units { force_constant: a.force_constant, rated_current: a.rated_current, counts_per_m: a.counts_per_m };
    units.validate()?;
    let h = sc.rates.control_period_s;
    let ct = CycleTime::from_seconds(h)
        .ok_or_else(|| format!("rates.control_period_s = {h} s is not a drive cycle time (0x60C2)"))?;
    let faults = Faults {
        encoder_glitch_at: a.glitch_at,
        glitch_counts: a.glitch_counts,
        trip_at: a.trip_at,
        ..Default::default()
    };
    let drive = DriveEmu::new(ClassOnePlant::from_scenario(&sc), units, faults, ct);
    let link = LinkFaults {
        drop: Every { every: a.drop_every, from: a.drop_from },
        wrong_wkc: Every { every: a.wkc_every, from: a.wkc_from },
    };
    let mut esc = Esc::new(App::new(drive), link);
    if !(a.sm_watchdog_ms.is_finite() && (0.0..=6553.5).contains(&a.sm_watchdog_ms)) {
        return Err(format!("--sm-watchdog-ms {} is not 0..=6553.5", a.sm_watchdog_ms));
    }
    esc.regs.set_u16(super::registers::reg::SM_WATCHDOG, (a.sm_watchdog_ms * 10.0).round() as u16);
    Ok(esc)
}

/// The injected link loss: down at `at` s after OP, up `for_s` later.
struct LinkDown {
    at: Option<f64>,
    for_s: f64,
    op_since: Option<u64>,
    down_since: Option<u64>,
    done: bool,
    count: u64,
}

impl LinkDown {
    fn step(&mut self, esc: &Esc, sock: &RawSocket, now: u64) {
        let Some(at) = self.at else { return };
        if esc.al.state == al::state::OP && self.op_since.is_none() {
            self.op_since = Some(now);
        }
        match (self.op_since, self.down_since) {
            (Some(op), None) if !self.done && now.saturating_sub(op) as f64 >= at * 1e9 => {
                match sock.set_link(false) {
                    Ok(()) => eprintln!("ecat-emu: link down (injected)"),
                    Err(e) => eprintln!("ecat-emu: cannot set {} down: {e}", sock.iface),
                }
                self.down_since = Some(now);
                self.count += 1;
            }
            (_, Some(d)) if now.saturating_sub(d) as f64 >= self.for_s * 1e9 => {
                let _ = sock.set_link(true);
                eprintln!("ecat-emu: link up again");
                self.down_since = None;
                self.done = true;
            }
            _ => {}
        }
    }
}

fn run_inner(a: EcatEmuArgs) -> Result<(), String> {
    smiarc_ipc::signals::install();
    if let Some(c) = smiarc_ipc::rt::last_core() {
        smiarc_ipc::rt::restrict_to_cores(&smiarc_ipc::rt::other_cores(c));
    }
    if a.rt_priority > 0 {
        smiarc_ipc::rt::realtime(a.rt_priority);
    }
    let mut esc = build(&a)?;
    let sock = RawSocket::open(&a.iface).map_err(|e| format!("{}: {e}", a.iface))?;
    println!("ecat-emu: listening on {}", a.iface);
    let _ = std::io::stdout().flush();
    eprintln!(
        "ecat-emu: {} on {}: scenario {}, cycle time {}, SM watchdog {} ms, faults {:?} {:?}",
        super::sii::DEVICE_NAME,
        a.iface,
        a.scenario,
        esc.app.drive.cycle_time,
        a.sm_watchdog_ms,
        esc.app.drive.faults,
        esc.faults
    );
    let t0 = now_ns();
    let mut down = LinkDown {
        at: a.link_down_at,
        for_s: a.link_down_for,
        op_since: None,
        down_since: None,
        done: false,
        count: 0,
    };
    let mut buf = vec![0u8; 1600];
    let mut al_seen = esc.al.state;
    while !smiarc_ipc::signals::stop_requested() {
        let now = now_ns();
        if a.max_runtime.is_some_and(|m| (now - t0) as f64 > m * 1e9) {
            break;
        }
        down.step(&esc, &sock, now);
        match sock.recv(&mut buf, 1_000_000) {
            Ok(Some(n)) => {
                if esc.on_frame(&mut buf[..n], now_ns()) {
                    let _ = sock.send(&buf[..n]);
                }
            }
            Ok(None) => {}
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(1)), // link down
        }
        esc.tick(now_ns());
        if esc.al.state != al_seen {
            eprintln!("ecat-emu: AL {} → {} (code 0x{:04X})", al::name(al_seen), al::name(esc.al.state), esc.al.code);
            al_seen = esc.al.state;
        }
    }
    if down.down_since.is_some() {
        let _ = sock.set_link(true);
    }
    report(&a, &esc, down.count)
}

fn report(a: &EcatEmuArgs, esc: &Esc, link_downs: u64) -> Result<(), String> {
    let c = &esc.counters;
    eprintln!(
        "ecat-emu: {} frames, {} answered, {} lost (injected), {} wrong WKC (injected), {} SM watchdog trips, AL {}, drive {}",
        c.frames_received,
        c.frames_answered,
        c.frames_dropped_injected,
        c.wkc_errors_injected,
        c.sm_watchdog_trips,
        al::name(esc.al.state),
        esc.app.drive.sm.state().name()
    );
    let Some(p) = &a.report else { return Ok(()) };
    let mut v = serde_json::to_value(c).map_err(|e| e.to_string())?;
    let d = serde_json::to_value(&esc.app.drive.counters).map_err(|e| e.to_string())?;
    v["drive"] = d;
    v["link_downs_injected"] = serde_json::json!(link_downs);
    v["al_state"] = serde_json::json!(al::name(esc.al.state));
    v["al_status_code"] = serde_json::json!(format!("0x{:04X}", esc.al.code));
    v["al_errors"] = serde_json::json!(esc.al.errors.iter().map(|e| format!("0x{e:04X}")).collect::<Vec<_>>());
    v["al_transitions"] = serde_json::json!(esc.al.transitions);
    v["sii_reads"] = serde_json::json!(esc.sii.reads);
    v["mailbox_requests"] = serde_json::json!(esc.mbx.requests);
    v["sdo_downloads"] = serde_json::json!(esc.od.downloads);
    v["sdo_uploads"] = serde_json::json!(esc.od.uploads);
    v["sdo_aborts"] = serde_json::json!(esc.od.aborts);
    v["sdo_written"] = serde_json::json!(esc
        .od
        .written
        .iter()
        .map(|(i, s, x)| format!("0x{i:04X}:{s} = 0x{x:X}"))
        .collect::<Vec<_>>());
    v["mode_of_operation"] = serde_json::json!(esc.od.mode);
    v["final_state"] = serde_json::json!(esc.app.drive.sm.state().name());
    v["final_error_code"] = serde_json::json!(format!("0x{:04X}", esc.app.drive.sm.error_code()));
    std::fs::write(p, serde_json::to_string_pretty(&v).map_err(|e| e.to_string())? + "\n")
        .map_err(|e| format!("cannot write {}: {e}", p.display()))
}
