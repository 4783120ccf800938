//! The `drive-emu` process: a CiA 402 drive in cyclic synchronous torque mode behind UDP, with the
//! paper's linear motor inside (see `smiarc_drive::emu`). Prints `drive-emu: listening
//! on ADDR:PORT` on stdout once bound; SIGINT/SIGTERM end it (report written).
//!
//! One master at a time: while a master cycles (a datagram within the watchdog time),
//! datagrams from another address are not answered (`datagrams_foreign`). Once it has
//! been silent for the watchdog time, the next master is served (a new session: its cycle
//! counter starts afresh; a drive the watchdog faulted needs a fault reset).

use crate::cycle_time::CycleTime;
use crate::emu::{DriveEmu, Faults};
use crate::units::Units;
use clap::Parser;
use smiarc_plant::ClassOnePlant;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

#[derive(Debug, Parser)]
#[command(name = "drive-emu", about = "CiA 402 drive emulator (CST mode, the paper's linear motor) behind UDP")]
pub struct EmuArgs {
    /// Address to listen on, ADDR:PORT (port 0 = any; the bound address is printed).
    #[arg(long, default_value = "127.0.0.1:0")]
    pub listen: String,
    /// Scenario of the motor (plant parameters, x0, h: the drive's cycle time, which the
    /// master must use too).
    #[arg(long, default_value = "paper-1khz")]
    pub scenario: String,
    /// Override a scenario field by dotted path, e.g. --set plant.theta=[…] (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Force constant, N/A.
    #[arg(long, default_value_t = 10.0)]
    pub force_constant: f64,
    /// Rated current, A.
    #[arg(long, default_value_t = 4.0)]
    pub rated_current: f64,
    /// Encoder increments per metre.
    #[arg(long, default_value_t = 1e7)]
    pub counts_per_m: f64,
    /// Watchdog: no datagram for this many periods while the power stage is on → fault 0x8130.
    #[arg(long, default_value_t = 50)]
    pub watchdog_periods: u64,
    /// Inject an encoder glitch at this drive cycle (counted from 1 at the first datagram).
    #[arg(long)]
    pub glitch_at: Option<u64>,
    /// Size of the encoder glitch, increments.
    #[arg(long, default_value_t = 1 << 20)]
    pub glitch_counts: i32,
    /// Inject an over-current trip (fault 0x2310) at this drive cycle.
    #[arg(long)]
    pub trip_at: Option<u64>,
    /// Drop every N-th datagram received (no answer).
    #[arg(long)]
    pub drop_every: Option<u64>,
    /// Start dropping at this datagram.
    #[arg(long, default_value_t = 1)]
    pub drop_from: u64,
    /// SCHED_FIFO priority (0 = default scheduler; warns once where not permitted). Above
    /// the bridge's (60) by default: a real drive is its own hardware, and an emulator
    /// sharing a core with the bridge must answer as one would.
    #[arg(long, default_value_t = 65)]
    pub rt_priority: i32,
    /// Write the counters here (JSON) at exit.
    #[arg(long)]
    pub report: Option<std::path::PathBuf>,
    /// Exit after this many seconds (a safety net for tests).
    #[arg(long)]
    pub max_runtime: Option<f64>,
}

/// Runs the emulator until SIGINT/SIGTERM (or `--max-runtime`); returns the exit code.
pub fn run(a: EmuArgs) -> i32 {
    match run_inner(a) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("drive-emu: error: {e}");
            2
        }
    }
}

fn run_inner(a: EmuArgs) -> Result<(), String> {
    smiarc_ipc::signals::install();
    // off the controller's core (the last one), like the plant
    if let Some(c) = smiarc_ipc::rt::last_core() {
        smiarc_ipc::rt::restrict_to_cores(&smiarc_ipc::rt::other_cores(c));
    }
    if a.rt_priority > 0 {
        smiarc_ipc::rt::realtime(a.rt_priority);
    }
    let sc = smiarc_contract::load_scenario(&a.scenario, &a.set).map_err(|e| e.to_string())?;
    let units =
        Units { force_constant: a.force_constant, rated_current: a.rated_current, counts_per_m: a.counts_per_m };
    units.validate()?;
    let faults = Faults {
        encoder_glitch_at: a.glitch_at,
        glitch_counts: a.glitch_counts,
        trip_at: a.trip_at,
        drop_every: a.drop_every,
        drop_from: a.drop_from,
    };
    let h_s = sc.rates.control_period_s;
    let cycle_time = CycleTime::from_seconds(h_s).ok_or_else(|| {
        format!("rates.control_period_s = {h_s} s is not a drive cycle time (0x60C2: 1..=255 · 10^-9..0 s)")
    })?;
    let mut emu = DriveEmu::new(ClassOnePlant::from_scenario(&sc), units, faults, cycle_time);
    let sock = UdpSocket::bind(&a.listen).map_err(|e| format!("cannot bind {}: {e}", a.listen))?;
    let h = Duration::from_secs_f64(sc.rates.control_period_s);
    sock.set_read_timeout(Some(h.max(Duration::from_micros(200)))).map_err(|e| e.to_string())?;
    let local = sock.local_addr().map_err(|e| e.to_string())?;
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
        faults
    );
    let started = Instant::now();
    let mut last_rx = Instant::now();
    let watchdog = h * a.watchdog_periods.max(1) as u32;
    let mut buf = [0u8; 256];
    let mut master: Option<SocketAddr> = None;
    while !smiarc_ipc::signals::stop_requested() {
        if a.max_runtime.is_some_and(|m| started.elapsed().as_secs_f64() > m) {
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
                        "drive-emu: master {from} cycles at {}, the drive at {cycle_time}: not enabled",
                        crate::image::RxImage::decode(&buf[..n]).map(|r| r.cycle_time).unwrap_or_default()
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
    if let Some(p) = &a.report {
        let mut v = serde_json::to_value(&emu.counters).map_err(|e| e.to_string())?;
        v["final_state"] = serde_json::json!(emu.sm.state().name());
        v["final_error_code"] = serde_json::json!(format!("0x{:04X}", emu.sm.error_code()));
        std::fs::write(p, serde_json::to_string_pretty(&v).map_err(|e| e.to_string())? + "\n")
            .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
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
