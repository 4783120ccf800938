//! The EtherCAT transport of the bridge: per cycle the outputs (controlword, target
//! torque) go into the PDI and one `tx_rx` frame goes out (LRW of the process data and
//! the AL status of the drive); its answer is the cycle's feedback when the working
//! counter is the one of the drive's state (OP: 3 = inputs read + outputs written;
//! SAFE-OP: 1 = inputs only), else a lost cycle (counted, no sample). A drive that
//! reports a state other than OP is a device fault (the bridge safe-stops; the AL error
//! needs a new start-up of the bridge).
//!
//! The exchange future lives in a slot allocated once; a frame that has not come back
//! when the next cycle is sent is given up (ethercrab releases its frame; if it comes
//! back later it matches nothing and is counted as unmatched).

use super::master::{exchange, Master, Md, OpGroup, Response};
use super::pdo_map::{decode_inputs, encode_outputs};
use super::pump::poll_once;
use crate::bridge::DriveReport;
use crate::cycle_time::CycleTime;
use crate::image::RxImage;
use crate::link::{Recv, Transport};
use ethercrab::SubDeviceState;
use std::future::Future;
use std::pin::Pin;
use std::task::Poll;

/// Working counter of the LRW in OP (read + 2 × write) and in SAFE-OP (read).
pub const WKC_OP: u16 = 3;
pub const WKC_SAFE_OP: u16 = 1;

pub struct Ecat<F: Future<Output = Response>> {
    m: Master,
    mk: fn(&'static OpGroup, &'static Md) -> F,
    slot: Pin<Box<Option<F>>>,
    cycle: u32,
    cycle_time: CycleTime,
    sent_at: Option<u64>,
    state: Option<SubDeviceState>,
    fault: Option<String>,
    /// The AL status code of a device fault, read at close.
    al_code: Option<(u16, String)>,
    exchange_errors: u64,
}

/// The transport over a master whose drive is in OP.
pub fn transport(m: Master, cycle_time: CycleTime) -> Box<dyn Transport> {
    Box::new(Ecat {
        m,
        mk: exchange,
        slot: Box::pin(None),
        cycle: 0,
        cycle_time,
        sent_at: None,
        state: None,
        fault: None,
        al_code: None,
        exchange_errors: 0,
    })
}

fn state_name(s: SubDeviceState) -> &'static str {
    match s {
        SubDeviceState::Init => "INIT",
        SubDeviceState::PreOp => "PRE-OP",
        SubDeviceState::SafeOp => "SAFE-OP",
        SubDeviceState::Op => "OP",
        SubDeviceState::Bootstrap => "BOOT",
        _ => "unknown",
    }
}

impl<F: Future<Output = Response> + 'static> Ecat<F> {
    /// The finished exchange, if it finished.
    fn poll_slot(&mut self) -> Option<Recv> {
        let fut = self.slot.as_mut().as_pin_mut()?;
        let Poll::Ready(r) = poll_once(fut) else { return None };
        self.slot.set(None);
        Some(match r {
            Ok(resp) => self.answer(resp.working_counter, resp.subdevice_states.first().copied()),
            Err(_) => {
                self.exchange_errors += 1;
                Recv::Invalid
            }
        })
    }

    fn answer(&mut self, wkc: u16, state: Option<SubDeviceState>) -> Recv {
        self.state = state;
        let expected = match state {
            Some(SubDeviceState::Op) => WKC_OP,
            Some(SubDeviceState::SafeOp) => WKC_SAFE_OP,
            _ => u16::MAX,
        };
        if let Some(s) = state.filter(|s| *s != SubDeviceState::Op) {
            if self.fault.is_none() {
                self.fault = Some(format!("the drive left OP: AL state {}", state_name(s)));
            }
        }
        if wkc != expected {
            return Recv::WrongWkc;
        }
        let (md, g) = (self.m.md, self.m.group);
        let Ok(sd) = g.subdevice(md, 0) else { return Recv::Invalid };
        let mut tx = decode_inputs(self.m.pdo.tx(), sd.inputs_raw().as_ref());
        tx.cycle = self.cycle;
        tx.cycle_time = self.cycle_time;
        Recv::Answer(tx)
    }
}

impl<F: Future<Output = Response> + 'static> Transport for Ecat<F> {
    fn send(&mut self, img: &RxImage) -> bool {
        // the frame of the last cycle, if still out, is given up (and its PDI lock freed)
        self.slot.set(None);
        let (md, g) = (self.m.md, self.m.group);
        if let Ok(sd) = g.subdevice(md, 0) {
            encode_outputs(self.m.pdo.rx(), img.controlword, img.target_torque, img.mode, &mut sd.outputs_raw_mut());
        }
        self.cycle = img.cycle;
        self.slot.set(Some((self.mk)(g, md)));
        // the first poll makes the frame sendable (or fails at once: no free frame)
        if let Some(Recv::Invalid) = self.poll_slot() {
            return false;
        }
        self.sent_at = self.m.pump.send_ready();
        self.sent_at.is_some()
    }

    fn recv(&mut self, timeout_ns: u64) -> Recv {
        if let Some(r) = self.poll_slot() {
            return r;
        }
        if self.slot.is_none() || !self.m.pump.receive(timeout_ns) {
            return Recv::Nothing;
        }
        self.poll_slot().unwrap_or(Recv::Nothing)
    }

    fn sent_at(&self) -> Option<u64> {
        self.sent_at
    }

    fn device_fault(&self) -> Option<&str> {
        self.fault.as_deref()
    }

    fn device_fault_code(&self) -> Option<(u16, String)> {
        self.al_code.clone()
    }

    fn report(&self, rep: &mut DriveReport) {
        let c = self.m.pump.counts;
        rep.link = "ethercat".into();
        rep.frames_sent = c.frames_sent;
        rep.frames_received = c.frames_received;
        rep.frames_unmatched = c.frames_unmatched;
        rep.send_errors = c.send_errors;
        rep.exchange_errors = self.exchange_errors;
        rep.ethercat = Some(self.m.startup.clone());
        rep.al_state = self.state.map(state_name).unwrap_or("not seen").into();
        rep.pdo = self.m.pdo.name().into();
    }

    fn close(&mut self) {
        self.slot.set(None);
        if self.fault.is_some() {
            self.al_code = self.m.al_status_code();
        }
        if let Err(e) = self.m.stop() {
            eprintln!("drive-bridge: {e}");
        } else {
            self.state = Some(SubDeviceState::Init);
        }
    }
}
