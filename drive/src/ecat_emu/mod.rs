//! An emulated EtherCAT CiA 402 drive: the slave controller (ESC) a master talks to, and
//! the drive behind it (issue 14). It implements what ethercrab's start-up and cyclic
//! exchange use, and nothing more (docs/drive-bridge.md lists it):
//!
//! * [`frame`]: frames and datagrams; NOP, APRD/APWR/APRW, FPRD/FPWR/FPRW, BRD/BWR/BRW,
//!   LRD/LWR/LRW, ARMW/FRMW (read only: DC is not supported), working counters (+1 read,
//!   +1 write, +3 read-write), auto-increment addresses incremented, the frame returned as
//!   a one-device segment returns it;
//! * [`registers`]: the register file and process RAM (type, FMMU/SM counts, support
//!   flags, station address, DL status, AL, watchdog, SII, FMMU and SM registers);
//! * [`sii`]: the EEPROM image (identity, mailbox, strings, general, FMMU, SM, PDOs) and
//!   its interface;
//! * [`al`]: the AL state machine with status codes and the device's own checks (mailbox
//!   SMs for PRE-OP; process data SMs against the PDO mapping and the cycle time 0x60C2
//!   for SAFE-OP);
//! * [`coe`] and [`od`]: the CoE mailbox with SDO upload/download and the object
//!   dictionary (PDO assignment and mapping, CiA 402 objects);
//! * [`pdo`] and [`fmmu`]: the mapped process image through the FMMUs;
//! * [`watchdog`]: the SM watchdog (100 ms);
//! * [`app`]: the CiA 402 drive and motor of `crate::emu`;
//! * [`faults`]: frames lost on the way back, wrong working counters.
//!
//! Choice (documented in docs/drive-bridge.md): the drive's clock is the master's process
//! data frames (one cycle per frame; in SAFE-OP too, with its outputs not followed), and in
//! OP the cycle runs when the outputs of an LRW are written, before its inputs are read: the frame that brings u_k returns the
//! state after the period of u_k, exactly as the UDP emulator answers, so the loop through
//! the emulator has the timing of `simulate`. A real ESC reads the inputs as the frame
//! passes; with a real drive they are those latched at its last cycle (one period older,
//! or aligned to SYNC0 with distributed clocks).

pub mod al;
pub mod app;
pub mod coe;
pub mod faults;
pub mod fmmu;
pub mod frame;
pub mod od;
pub mod pdo;
pub mod process;
pub mod registers;
pub mod sii;
pub mod watchdog;

use al::{state, Al};
use app::App;
use coe::Mailbox;
use faults::LinkFaults;
use fmmu::{fmmus, sms, Sm, SM_STATUS_MAILBOX_FULL};
use frame::{cmd, Datagram};
use od::Od;
use registers::{reg, Registers};
use serde::Serialize;
use sii::Sii;
use watchdog::SmWatchdog;

/// What the ESC counts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EscCounters {
    pub frames_received: u64,
    pub frames_answered: u64,
    pub frames_invalid: u64,
    /// Frames with a logical (process data) datagram.
    pub process_data_frames: u64,
    pub frames_dropped_injected: u64,
    pub wkc_errors_injected: u64,
    pub datagrams: u64,
    pub datagrams_unsupported: u64,
    pub outputs_written: u64,
    pub sm_watchdog_trips: u64,
}

/// The emulated device.
pub struct Esc {
    pub regs: Registers,
    pub sii: Sii,
    pub al: Al,
    pub od: Od,
    pub mbx: Mailbox,
    pub app: App,
    pub wd: SmWatchdog,
    pub faults: LinkFaults,
    pub counters: EscCounters,
    /// A datagram of this frame wrote the SM2 buffer: the drive cycles.
    outputs_event: bool,
    /// This frame's LRW is injected a wrong WKC (outputs not taken).
    inject_wkc: bool,
    scratch: Vec<u8>,
}

impl Esc {
    pub fn new(app: App, faults: LinkFaults) -> Self {
        let od = Od::new(app.drive.cycle_time);
        Esc {
            regs: Registers::new(),
            sii: Sii::default(),
            al: Al::default(),
            od,
            mbx: Mailbox::default(),
            app,
            wd: SmWatchdog::default(),
            faults,
            counters: EscCounters::default(),
            outputs_event: false,
            inject_wkc: false,
            scratch: vec![0; 2048],
        }
    }

    /// Processes a frame in place; true when it goes back to the master (false: not an
    /// EtherCAT frame for us, our own returned frame, or lost by injection).
    pub fn on_frame(&mut self, f: &mut [u8], now_ns: u64) -> bool {
        if f.len() > 6 && f[6] & 0x02 != 0 {
            return false; // already processed (our own, returned)
        }
        if frame::payload_range(f).is_err() {
            if f.len() >= 14 && u16::from_be_bytes([f[12], f[13]]) == frame::ETHERTYPE {
                self.counters.frames_invalid += 1;
            }
            return false;
        }
        self.counters.frames_received += 1;
        let logical = has_logical(f);
        if logical {
            self.counters.process_data_frames += 1;
            self.inject_wkc = self.faults.wrong_wkc(self.counters.process_data_frames);
        }
        self.tick(now_ns);
        let r = frame::for_each_datagram(f, |d| self.datagram(d, now_ns));
        self.inject_wkc = false;
        if r.is_err() {
            self.counters.frames_invalid += 1;
            return false;
        }
        if logical && self.faults.drop(self.counters.process_data_frames) {
            self.counters.frames_dropped_injected += 1;
            return false;
        }
        frame::mark_returned(f);
        self.counters.frames_answered += 1;
        true
    }

    /// Time passes: the SM watchdog.
    pub fn tick(&mut self, now_ns: u64) {
        let t = watchdog::time_ns(self.regs.u16(reg::WATCHDOG_DIVIDER), self.regs.u16(reg::SM_WATCHDOG));
        if self.al.state == state::OP && self.wd.expired(now_ns, t) {
            self.counters.sm_watchdog_trips += 1;
            self.al.fall_back(state::SAFE_OP, al::code::SM_WATCHDOG);
            self.app.outputs_lost();
            self.sync_al();
            self.refresh_inputs();
        }
    }

    fn datagram(&mut self, d: &mut Datagram, now: u64) {
        self.counters.datagrams += 1;
        let me = self.regs.u16(reg::STATION_ADDRESS);
        match d.command {
            cmd::NOP => {}
            cmd::APRD | cmd::APWR | cmd::APRW | cmd::ARMW => {
                let hit = d.adp() == 0;
                d.set_adp(d.adp().wrapping_add(1));
                if hit {
                    self.physical(d, rw(d.command), false, now);
                }
            }
            cmd::FPRD | cmd::FPWR | cmd::FPRW | cmd::FRMW if d.adp() == me => {
                self.physical(d, rw(d.command), false, now)
            }
            cmd::FPRD | cmd::FPWR | cmd::FPRW | cmd::FRMW => {}
            cmd::BRD | cmd::BWR | cmd::BRW => {
                d.set_adp(d.adp().wrapping_add(1));
                self.physical(d, rw(d.command), true, now);
            }
            cmd::LRD | cmd::LWR | cmd::LRW => self.logical(d, now),
            _ => self.counters.datagrams_unsupported += 1,
        }
    }

    /// A register/memory access: (read, write) as the command says; broadcast reads OR
    /// the device's bytes into the datagram.
    fn physical(&mut self, d: &mut Datagram, (read, write): (bool, bool), broadcast: bool, now: u64) {
        let (a, n) = (d.ado(), d.data.len());
        if a as usize >= registers::MEM_LEN || n == 0 {
            return;
        }
        let n_scratch = n.min(self.scratch.len());
        self.scratch[..n_scratch].copy_from_slice(&d.data[..n_scratch]);
        let mut wkc = 0;
        if read && self.readable(a, n) {
            let mut tmp = [0u8; 1];
            for (i, x) in d.data.iter_mut().enumerate() {
                self.regs.read(a.wrapping_add(i as u16), &mut tmp);
                *x = if broadcast { *x | tmp[0] } else { tmp[0] };
            }
            self.after_read(a, n);
            wkc += 1;
        }
        if write {
            self.regs.write(a, &self.scratch[..n_scratch]);
            self.after_write(a, n_scratch, now);
            wkc += if read { 2 } else { 1 };
        }
        d.wkc = d.wkc.wrapping_add(wkc);
    }

    /// Reading the send mailbox (SM1) buffer is refused while it is empty.
    fn readable(&self, a: u16, n: usize) -> bool {
        let sm1 = Sm::of(&self.regs, 1);
        let touches =
            sm1.enabled && (a as u32) < sm1.start as u32 + sm1.len as u32 && a as u32 + n as u32 > sm1.start as u32;
        !touches || self.regs.u8(Sm::status_addr(1)) & SM_STATUS_MAILBOX_FULL != 0
    }

    fn after_read(&mut self, a: u16, n: usize) {
        let sm1 = Sm::of(&self.regs, 1);
        if sm1.completed_by(a, n) {
            let s = self.regs.u8(Sm::status_addr(1)) & !SM_STATUS_MAILBOX_FULL;
            self.regs.set(Sm::status_addr(1), &[s]);
        }
    }

    fn after_write(&mut self, a: u16, n: usize, now: u64) {
        let end = a as u32 + n as u32;
        let covers = |r: u16| (a as u32) <= r as u32 && (r as u32) < end;
        if covers(reg::AL_CONTROL) {
            self.al_control(now);
        }
        if covers(reg::SII_CONTROL + 1) {
            let (c, w) = (self.regs.u16(reg::SII_CONTROL), self.regs.u32(reg::SII_ADDRESS));
            if let Some((c, data)) = self.sii.command(c, w) {
                self.regs.set(reg::SII_CONTROL, &c.to_le_bytes());
                self.regs.set(reg::SII_DATA, &data);
            }
        }
        let [sm0, _, sm2, _] = sms(&self.regs);
        if sm0.completed_by(a, n) {
            self.mailbox();
        }
        if sm2.completed_by(a, n) {
            self.outputs_event = true;
            self.counters.outputs_written += 1;
            self.wd.kick(now);
        }
    }

    fn mailbox(&mut self) {
        let [sm0, sm1, ..] = sms(&self.regs);
        if !sm1.enabled {
            return;
        }
        let req = self.regs.slice(sm0.start, sm0.len as usize).to_vec();
        let mut resp = vec![0u8; sm1.len as usize];
        if self.mbx.handle(&mut self.od, &req, &mut resp) == coe::Handled::Answered {
            self.regs.set(sm1.start, &resp);
            let s = self.regs.u8(Sm::status_addr(1)) | SM_STATUS_MAILBOX_FULL;
            self.regs.set(Sm::status_addr(1), &[s]);
        }
    }

    fn al_control(&mut self, now: u64) {
        let was = self.al.state;
        let control = self.regs.u8(reg::AL_CONTROL);
        let own = self.app.drive.cycle_time;
        let (regs, od) = (&self.regs, &self.od);
        let entered = self.al.request(control, |from, to| check_transition(regs, od, own, from, to));
        if let Some(s) = entered {
            self.od.pdo_config_open = s == state::PRE_OP;
            if was == state::OP {
                self.wd.stop();
                self.app.outputs_lost();
            }
            match s {
                state::SAFE_OP => self.refresh_inputs(),
                state::OP => self.wd.kick(now),
                _ => {}
            }
        }
        self.sync_al();
    }

    fn sync_al(&mut self) {
        self.regs.set(reg::AL_STATUS, &self.al.status().to_le_bytes());
        self.regs.set(reg::AL_STATUS_CODE, &self.al.code.to_le_bytes());
    }

    /// The drive's present state into the SM3 buffer.
    fn refresh_inputs(&mut self) {
        let i = self.app.inputs(&mut self.od);
        self.write_inputs(&i);
    }

    fn write_inputs(&mut self, i: &pdo::Inputs) {
        let sm3 = Sm::of(&self.regs, 3);
        let n = self.od.input_bytes().min(sm3.len as usize).min(64);
        let mut b = [0u8; 64];
        pdo::encode_inputs(&self.od.tx_map, i, &mut b[..n]);
        self.regs.set(sm3.start, &b[..n]);
    }

    /// A logical datagram: outputs through write FMMUs (OP only), the drive's cycle, then
    /// inputs through read FMMUs (SAFE-OP and OP).
    fn logical(&mut self, d: &mut Datagram, now: u64) {
        let fm = fmmus(&self.regs);
        let (addr, n) = (d.address, d.data.len());
        let (mut read, mut wrote) = (false, false);
        let op = self.al.state == state::OP;
        if d.command != cmd::LRD && op && !self.inject_wkc {
            for f in fm.iter().filter(|f| f.write) {
                if let Some((off, phys, k)) = f.overlap(addr, n) {
                    self.regs.write(phys, &d.data[off..off + k]);
                    self.after_write(phys, k, now);
                    wrote = true;
                }
            }
        }
        if self.inject_wkc && op && d.command != cmd::LRD {
            self.counters.wkc_errors_injected += 1;
            self.outputs_event = true; // the drive cycles with the outputs it holds
        }
        let safe_op = self.al.state == state::SAFE_OP;
        if std::mem::take(&mut self.outputs_event) && op || safe_op && d.command != cmd::LWR {
            // OP: the outputs just written (or held); SAFE-OP: the drive's clock runs on
            // the frames, its outputs are not followed (no torque, the controlword held)
            let sm2 = Sm::of(&self.regs, 2);
            let mut out = pdo::decode_outputs(&self.od.rx_map, self.regs.slice(sm2.start, sm2.len as usize));
            if safe_op {
                out = pdo::Outputs { controlword: self.od.controlword, mode: None, target_torque: 0 };
            }
            let i = self.app.cycle(&mut self.od, out);
            self.write_inputs(&i);
        }
        if d.command != cmd::LWR && self.al.state >= state::SAFE_OP {
            for f in fm.iter().filter(|f| f.read) {
                if let Some((off, phys, k)) = f.overlap(addr, n) {
                    let src = self.regs.slice(phys, k);
                    d.data[off..off + src.len()].copy_from_slice(src);
                    read = true;
                }
            }
        }
        let wkc = match d.command {
            cmd::LRW => read as u16 + 2 * wrote as u16,
            _ => (read || wrote) as u16,
        };
        d.wkc = d.wkc.wrapping_add(wkc);
    }
}

/// (read, write) of a command.
fn rw(c: u8) -> (bool, bool) {
    match c {
        cmd::APRD | cmd::FPRD | cmd::BRD | cmd::ARMW | cmd::FRMW => (true, false),
        cmd::APWR | cmd::FPWR | cmd::BWR => (false, true),
        _ => (true, true),
    }
}

fn has_logical(f: &[u8]) -> bool {
    let Ok(r) = frame::payload_range(f) else { return false };
    let mut o = r.start;
    while o + frame::DATAGRAM_HEADER_LEN <= r.end {
        if matches!(f[o], cmd::LRD | cmd::LWR | cmd::LRW) {
            return true;
        }
        let lf = u16::from_le_bytes([f[o + 6], f[o + 7]]);
        if lf & 0x8000 == 0 {
            return false;
        }
        o += frame::DATAGRAM_HEADER_LEN + (lf & 0x07FF) as usize + frame::WKC_LEN;
    }
    false
}

/// The device's checks of an upward AL transition.
fn check_transition(r: &Registers, od: &Od, own: crate::cycle_time::CycleTime, from: u8, to: u8) -> Result<(), u16> {
    let [sm0, sm1, sm2, sm3] = sms(r);
    match (from, to) {
        (state::INIT, state::PRE_OP) => {
            let ok = |s: Sm, (start, len): (u16, u16)| s.enabled && s.start == start && s.len == len;
            if ok(sm0, sii::MBX_OUT) && ok(sm1, sii::MBX_IN) {
                Ok(())
            } else {
                Err(al::code::INVALID_MAILBOX_CONFIG)
            }
        }
        (state::PRE_OP, state::SAFE_OP) => {
            let ok = |s: Sm, n: usize| s.len as usize == n && (n == 0 || s.enabled);
            if !ok(sm2, od.output_bytes()) {
                Err(al::code::INVALID_OUTPUT_CONFIG)
            } else if !ok(sm3, od.input_bytes()) {
                Err(al::code::INVALID_INPUT_CONFIG)
            } else if !od.cycle_time.same_as(own) {
                Err(al::code::INVALID_SYNC_CYCLE_TIME)
            } else {
                Ok(())
            }
        }
        _ => Ok(()),
    }
}
