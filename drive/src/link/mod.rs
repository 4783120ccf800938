//! The bridge's link to the drive: one master image out and one answer back per cycle,
//! over a [`Transport`] ([`udp::Udp`], or EtherCAT: `crate::ecat::link::Ecat`). The
//! link's own part is the same for both: the cycle counter, which answer belongs to the
//! cycle in flight, what is lost or late or invalid, the round-trip histogram.

pub mod udp;

use crate::bridge::DriveReport;
use crate::cia402::{State, MODE_CST};
use crate::cycle_time::CycleTime;
use crate::image::{RxImage, TxImage};
use smiarc_ipc::clock::now_ns;
use smiarc_ipc::latency::Latency;

/// What a transport received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recv {
    Nothing,
    /// An answer (its `cycle` says to which master cycle).
    Answer(TxImage),
    /// An answer that matched no cycle in flight.
    Stale,
    /// Not decodable.
    Invalid,
    /// The exchange came back with a wrong working counter: a lost cycle.
    WrongWkc,
}

/// How images go to the drive and answers come back.
pub trait Transport {
    /// Sends the master image; false when it could not go out (a lost cycle).
    fn send(&mut self, img: &RxImage) -> bool;
    /// What arrived, waiting at most `timeout_ns` (0: without blocking).
    fn recv(&mut self, timeout_ns: u64) -> Recv;
    /// When the last image went out, if the transport knows it better than the caller
    /// (the frame's own send time).
    fn sent_at(&self) -> Option<u64> {
        None
    }
    /// A fault of the device beyond its statusword (EtherCAT: it left OP).
    fn device_fault(&self) -> Option<&str> {
        None
    }
    /// The code of that fault and its meaning (EtherCAT: the AL status code, read when the
    /// link is closed, since the drive keeps it until acknowledged).
    fn device_fault_code(&self) -> Option<(u16, String)> {
        None
    }
    /// The transport's part of the report.
    fn report(&self, _rep: &mut DriveReport) {}
    /// Ordered end of the link (EtherCAT: OP → INIT).
    fn close(&mut self) {}
}

/// The link: a transport and the per-cycle bookkeeping.
pub struct Link {
    pub t: Box<dyn Transport>,
    pub cycle: u32,
    sent_at: u64,
    answered: bool,
    pub last: Option<TxImage>,
    pub rtt: Latency,
    pub rep: DriveReport,
    pub last_cw: u16,
    /// The stack's period, sent in every image (0x60C2).
    cycle_time: CycleTime,
}

impl Link {
    pub fn new(t: Box<dyn Transport>, rep: DriveReport, cycle_time: CycleTime) -> Self {
        Link {
            t,
            cycle: 0,
            sent_at: 0,
            answered: true,
            last: None,
            rtt: Latency::new("drive_cycle_round_trip"),
            rep,
            last_cw: 0,
            cycle_time,
        }
    }

    /// Sends the next cycle's image.
    pub fn send(&mut self, controlword: u16, torque: i16) {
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
        if self.t.send(&img) {
            self.rep.datagrams_sent += 1;
        }
        if let Some(t) = self.t.sent_at() {
            self.sent_at = t;
        }
    }

    fn take(&mut self, r: Recv) {
        match r {
            Recv::Answer(tx) if tx.cycle == self.cycle && !self.answered => {
                self.answered = true;
                self.rep.answers_received += 1;
                self.rtt.record(now_ns().saturating_sub(self.sent_at));
                self.last = Some(tx);
            }
            Recv::Answer(_) | Recv::Stale => self.rep.answers_late += 1,
            Recv::Invalid => self.rep.answers_invalid += 1,
            Recv::WrongWkc => self.rep.wkc_errors += 1,
            Recv::Nothing => {}
        }
    }

    /// Takes what arrived (without blocking); true once the current cycle is answered.
    pub fn poll(&mut self) -> bool {
        loop {
            match self.t.recv(0) {
                Recv::Nothing => return self.answered,
                r => self.take(r),
            }
        }
    }

    /// Waits until the current cycle is answered or `until`, blocked in the kernel (the
    /// drive, or an emulator on the same core, gets the CPU at once).
    pub fn wait_answer(&mut self, until: u64) -> bool {
        loop {
            if self.poll() {
                return true;
            }
            let now = now_ns();
            if now + 5_000 >= until {
                return false;
            }
            let r = self.t.recv(until - now);
            self.take(r);
        }
    }

    pub fn state(&self) -> State {
        self.last.map(|t| State::from_statusword(t.statusword)).unwrap_or(State::NotReadyToSwitchOn)
    }

    pub fn note_error(&mut self, code: u16) {
        if code != 0 {
            let s = format!("0x{code:04X}");
            if self.rep.error_codes.last() != Some(&s) {
                self.rep.error_codes.push(s);
            }
        }
    }
}
