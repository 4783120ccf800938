//! The `ecat-emu` process: the emulated EtherCAT CiA 402 drive on a raw socket at the far
//! end of a link (e.g. a veth pair into a network namespace: loopback cannot carry raw
//! EtherCAT frames). Prints `ecat-emu: listening on IFACE` on stdout once the socket is
//! open; SIGINT/SIGTERM end it (report written).

use super::app::App;
use super::faults::{Every, LinkFaults};
use super::{al, Esc};
use crate::ecat::raw_socket::RawSocket;
use crate::emu::Faults;
use crate::emu_args::EmuDriveArgs;
use crate::error::DriveError;
use clap::Parser;
use smiarc_contract::ExitCode;
use smiarc_ipc::clock::now_ns;
use std::io::Write;

#[derive(Debug, Parser)]
#[command(name = "ecat-emu", about = "Emulated EtherCAT CiA 402 drive (CST, the scenario's motor) on a raw socket")]
pub struct EcatEmuArgs {
    /// The network interface to serve (the far end of the master's segment).
    pub iface: String,
    #[command(flatten)]
    pub drive: EmuDriveArgs,
    /// SM watchdog time, ms (register 0x0420 at power-on; 100 ms as real drives have).
    #[arg(long, default_value_t = 100.0)]
    pub sm_watchdog_ms: f64,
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
}

/// Runs the EtherCAT emulator until SIGINT/SIGTERM (or `--max-runtime`); returns its exit code.
pub fn run(a: EcatEmuArgs) -> ExitCode {
    match run_inner(a) {
        Ok(()) => ExitCode::Ok,
        Err(e) => {
            eprintln!("ecat-emu: error: {e}");
            ExitCode::Error
        }
    }
}

fn build(a: &EcatEmuArgs) -> Result<Esc, DriveError> {
    let (_, drive) = a.drive.drive(Faults::default())?;
    let link = LinkFaults {
        drop: Every { every: a.drop_every, from: a.drop_from },
        wrong_wkc: Every { every: a.wkc_every, from: a.wkc_from },
    };
    let mut esc = Esc::new(App::new(drive), link);
    if !(a.sm_watchdog_ms.is_finite() && (0.0..=6553.5).contains(&a.sm_watchdog_ms)) {
        return Err(DriveError::Watchdog(a.sm_watchdog_ms));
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

fn run_inner(a: EcatEmuArgs) -> Result<(), DriveError> {
    a.drive.schedule();
    let mut esc = build(&a)?;
    let sock = RawSocket::open(&a.iface).map_err(DriveError::io(a.iface.clone()))?;
    println!("ecat-emu: listening on {}", a.iface);
    let _ = std::io::stdout().flush();
    eprintln!(
        "ecat-emu: {} on {}: scenario {}, cycle time {}, SM watchdog {} ms, faults {:?} {:?}",
        super::sii::DEVICE_NAME,
        a.iface,
        a.drive.scenario,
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
        if a.drive.max_runtime.is_some_and(|m| (now - t0) as f64 > m * 1e9) {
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

fn report(a: &EcatEmuArgs, esc: &Esc, link_downs: u64) -> Result<(), DriveError> {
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
    let Some(p) = &a.drive.report else { return Ok(()) };
    let mut v = serde_json::to_value(c)?;
    let d = serde_json::to_value(&esc.app.drive.counters)?;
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
    std::fs::write(p, serde_json::to_string_pretty(&v)? + "\n")
        .map_err(DriveError::io(format!("cannot write {}", p.display())))
}
