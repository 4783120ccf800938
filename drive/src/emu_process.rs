//! The `drive-emu` process: a CiA 402 drive in cyclic synchronous torque mode behind UDP, with the
//! paper's linear motor inside (see `smiarc_drive::emu`). Prints `drive-emu: listening
//! on ADDR:PORT` on stdout once bound; SIGINT/SIGTERM end it (report written).
//!
//! One master at a time: while a master cycles (a datagram within the watchdog time),
//! datagrams from another address are not answered (`datagrams_foreign`). Once it has
//! been silent for the watchdog time, the next master is served (a new session: its cycle
//! counter starts afresh; a drive the watchdog faulted needs a fault reset).

use crate::emu::{DriveEmu, Faults};
use crate::emu_args::EmuDriveArgs;
use crate::error::DriveError;
use clap::Parser;
use smiarc_contract::ExitCode;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

#[derive(Debug, Parser)]
#[command(name = "drive-emu", about = "CiA 402 drive emulator (CST mode, the paper's linear motor) behind UDP")]
pub struct EmuArgs {
    /// Address to listen on, ADDR:PORT (port 0 = any; the bound address is printed).
    #[arg(long, default_value = "127.0.0.1:0")]
    pub listen: String,
    #[command(flatten)]
    pub drive: EmuDriveArgs,
    /// Watchdog: no datagram for this many periods while the power stage is on → fault 0x8130.
    #[arg(long, default_value_t = 50)]
    pub watchdog_periods: u64,
    /// Drop every N-th datagram received (no answer).
    #[arg(long)]
    pub drop_every: Option<u64>,
    /// Start dropping at this datagram.
    #[arg(long, default_value_t = 1)]
    pub drop_from: u64,
}

/// Runs the emulator until SIGINT/SIGTERM (or `--max-runtime`); returns the exit code.
pub fn run(a: EmuArgs) -> ExitCode {
    match run_inner(a) {
        Ok(()) => ExitCode::Ok,
        Err(e) => {
            eprintln!("drive-emu: error: {e}");
            ExitCode::Error
        }
    }
}

fn run_inner(a: EmuArgs) -> Result<(), DriveError> {
    a.drive.schedule();
    let link = Faults { drop_every: a.drop_every, drop_from: a.drop_from, ..Default::default() };
    let (sc, mut emu) = a.drive.drive(link)?;
    let units = emu.units;
    let sock = UdpSocket::bind(&a.listen).map_err(DriveError::io(format!("cannot bind {}", a.listen)))?;
    let h = Duration::from_secs_f64(sc.rates.control_period_s);
    sock.set_read_timeout(Some(h.max(Duration::from_micros(200)))).map_err(DriveError::io("socket read timeout"))?;
    let local = sock.local_addr().map_err(DriveError::io("socket address"))?;
    println!("drive-emu: listening on {local}");
    let _ = std::io::stdout().flush();
    eprintln!(
        "drive-emu: scenario {} (h = {} s), rated force {} N ({} N/‰), {} increments/m, watchdog {} periods, faults {:?}",
        sc.name,
        sc.rates.control_period_s,
        units.rated_force(),
        units.force_resolution(),
        units.counts_per_m,
        a.watchdog_periods,
        emu.faults
    );
    let started = Instant::now();
    let mut last_rx = Instant::now();
    let watchdog = h * a.watchdog_periods.max(1) as u32;
    let mut buf = [0u8; 256];
    let mut master: Option<SocketAddr> = None;
    while !smiarc_ipc::signals::stop_requested() {
        if a.drive.max_runtime.is_some_and(|m| started.elapsed().as_secs_f64() > m) {
            break;
        }
        match sock.recv_from(&mut buf) {
            Ok((n, from)) => {
                let gone = last_rx.elapsed() > watchdog;
                if !admit(&mut emu, &mut master, from, gone, &buf[..n]) {
                    continue;
                }
                last_rx = Instant::now();
                let mismatched = emu.counters.cycle_time_mismatch;
                if let Some(tx) = emu.on_datagram(&buf[..n]) {
                    let _ = sock.send_to(&tx.encode(), from);
                }
                if mismatched == 0 && emu.counters.cycle_time_mismatch == 1 {
                    eprintln!(
                        "drive-emu: master {from} cycles at {}, the drive at {}: not enabled",
                        crate::image::RxImage::decode(&buf[..n]).map(|r| r.cycle_time).unwrap_or_default(),
                        emu.cycle_time
                    );
                }
            }
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => {}
        }
        if emu.watchdog_armed() && last_rx.elapsed() > watchdog {
            emu.watchdog();
            eprintln!("drive-emu: watchdog: no cycle for {watchdog:?}: fault 0x8130");
        }
    }
    let c = &emu.counters;
    if c.sessions > 1 || c.datagrams_foreign > 0 {
        eprintln!("drive-emu: {} sessions, {} datagrams from a second master ignored", c.sessions, c.datagrams_foreign);
    }
    eprintln!(
        "drive-emu: {} datagrams, {} answered, {} dropped (injected), {} missing cycles, {} watchdog faults, {} trips, {} glitches, state {}",
        c.datagrams_received,
        c.datagrams_answered,
        c.datagrams_dropped_injected,
        c.master_cycles_missing,
        c.watchdog_faults,
        c.trips,
        c.encoder_glitches,
        emu.sm.state().name()
    );
    if let Some(p) = &a.drive.report {
        let mut v = serde_json::to_value(&emu.counters)?;
        v["final_state"] = serde_json::json!(emu.sm.state().name());
        v["final_error_code"] = serde_json::json!(format!("0x{:04X}", emu.sm.error_code()));
        std::fs::write(p, serde_json::to_string_pretty(&v)? + "\n")
            .map_err(DriveError::io(format!("cannot write {}", p.display())))?;
    }
    Ok(())
}

/// Whether a datagram from `from` is taken: from the current master, or from any address
/// once the current master is `gone` (silent for the watchdog time), which starts a new
/// session when it comes from another address or restarts the cycle counter.
fn admit(emu: &mut DriveEmu, master: &mut Option<SocketAddr>, from: SocketAddr, gone: bool, bytes: &[u8]) -> bool {
    match *master {
        None => {}
        Some(m) if m == from && (!gone || emu.continues_session(bytes)) => return true,
        Some(_) if gone => {
            emu.new_session();
            eprintln!("drive-emu: new master {from} (session {})", emu.counters.sessions);
        }
        Some(_) => {
            emu.counters.datagrams_foreign += 1;
            return false;
        }
    }
    *master = Some(from);
    true
}
