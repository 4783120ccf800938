//! ethercrab against the emulated drive, in one process without a socket: frames go from
//! ethercrab's PDU loop straight into the emulator's ESC and back. Every reply of the
//! emulator is decoded by ethercrab's own code here (start-up, SII, mailbox, AL status,
//! process data); the emulator's constants are checked against ethercrab's types.

use super::error::EcatError;
use super::link::transport;
use super::master::Master;
use super::pdo_map::PdoVariant;
use super::pump::FrameIo;
use crate::cia402::{cw, next_controlword, State, Target};
use crate::cycle_time::CycleTime;
use crate::ecat_emu::app::App;
use crate::ecat_emu::faults::{Every, LinkFaults};
use crate::ecat_emu::{al, od, registers::reg, sii, Esc};
use crate::emu::{DriveEmu, Faults};
use crate::link::Link;
use crate::units::Units;
use ethercrab::error::CoeAbortCode;
use ethercrab::{AlStatusCode, EtherCrabWireRead, RegisterAddress, SubDeviceState};
use smiarc_ipc::clock::now_ns;
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::rc::Rc;

const MS1: CycleTime = CycleTime { value: 1, index: -3 };

/// The wire: the emulator on the far end; `skew` moves the emulator's clock ahead.
struct Wire {
    esc: Rc<RefCell<Esc>>,
    back: VecDeque<Vec<u8>>,
    skew: Rc<Cell<u64>>,
}

impl FrameIo for Wire {
    fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        let mut f = frame.to_vec();
        if self.esc.borrow_mut().on_frame(&mut f, now_ns() + self.skew.get()) {
            self.back.push_back(f);
        }
        Ok(())
    }
    fn recv(&mut self, buf: &mut [u8], _timeout_ns: u64) -> std::io::Result<Option<usize>> {
        Ok(self.back.pop_front().map(|f| {
            buf[..f.len()].copy_from_slice(&f);
            f.len()
        }))
    }
}

fn esc(cycle_time: CycleTime, link: LinkFaults, drive: Faults) -> Rc<RefCell<Esc>> {
    let sc = smiarc_contract::load_scenario("paper-1khz", &[]).unwrap();
    let d = DriveEmu::new(smiarc_plant::ClassOnePlant::from_scenario(&sc), Units::default(), drive, cycle_time);
    Rc::new(RefCell::new(Esc::new(App::new(d), link)))
}

fn master_t(
    e: &Rc<RefCell<Esc>>,
    skew: &Rc<Cell<u64>>,
    ct: CycleTime,
    pdo: PdoVariant,
    t: f64,
) -> Result<Master, EcatError> {
    let wire = Wire { esc: e.clone(), back: VecDeque::new(), skew: skew.clone() };
    Master::open(Box::new(wire), ct, pdo, t)
}

fn master(e: &Rc<RefCell<Esc>>, skew: &Rc<Cell<u64>>, ct: CycleTime, pdo: PdoVariant) -> Result<Master, EcatError> {
    master_t(e, skew, ct, pdo, 5.0)
}

/// Cycles the link until the drive is enabled (bounded).
fn enable(link: &mut Link) {
    for _ in 0..20 {
        let c = next_controlword(link.state(), Target::Enabled, link.last_cw);
        link.send(c, 0);
        assert!(link.wait_answer(now_ns() + 50_000_000), "no answer");
        if link.state() == State::OperationEnabled {
            return;
        }
    }
    panic!("not enabled: {:?}", link.state());
}

#[test]
fn ethercrab_brings_the_emulated_drive_to_op_with_the_cia_402_set_up() {
    let e = esc(MS1, LinkFaults::default(), Faults::default());
    let skew = Rc::new(Cell::new(0));
    let m = master(&e, &skew, MS1, PdoVariant::Cst).expect("start-up");
    // ethercrab read the SII: the name from the strings category, the identity
    assert_eq!(m.startup.device, sii::DEVICE_NAME);
    assert_eq!(m.startup.product_code, format!("0x{:08X}", sii::IDENTITY.product_code));
    assert_eq!((m.startup.output_bytes, m.startup.input_bytes), (4, 15));
    let x = e.borrow();
    assert_eq!(x.al.state, al::state::OP);
    assert_eq!(x.od.mode, 10, "CST by SDO");
    assert_eq!(x.od.cycle_time, MS1);
    let rx: Vec<u32> = x.od.rx_map.entries().iter().map(|e| e.encode()).collect();
    assert_eq!(rx, [0x6040_0010, 0x6071_0010]);
    let tx: Vec<u16> = x.od.tx_map.entries().iter().map(|e| e.index).collect();
    assert_eq!(tx, [0x6041, 0x603F, 0x6061, 0x6064, 0x606C, 0x6077]);
    assert_eq!(x.od.downloads, m.startup.sdo_writes);
    assert_eq!(x.od.aborts, 0);
    // ethercrab read the mapping back (SM sizes) over SDO uploads too
    assert!(x.od.uploads >= 4, "{}", x.od.uploads);
    assert!(x.sii.reads > 10);
}

#[test]
fn the_cyclic_exchange_enables_the_drive_moves_the_motor_and_counts_wrong_wkc() {
    let faults = LinkFaults { drop: Every { every: Some(7), from: 40 }, wrong_wkc: Every { every: Some(5), from: 40 } };
    let e = esc(MS1, faults, Faults::default());
    let skew = Rc::new(Cell::new(0));
    let m = master(&e, &skew, MS1, PdoVariant::CstMode).expect("start-up");
    let mut link = Link::new(transport(m, MS1), Default::default(), MS1);
    enable(&mut link);
    let x0 = link.last.unwrap().position;
    let (mut answered, mut sent) = (0, 0);
    for _ in 0..60 {
        link.send(cw::ENABLE_OPERATION, 250);
        sent += 1;
        if link.wait_answer(now_ns() + 20_000_000) {
            answered += 1;
            assert_eq!(link.last.unwrap().torque_actual, 250, "the torque applied, as the drive reports it");
        }
    }
    assert!(link.last.unwrap().position - x0 > 1000, "the motor moved");
    let c = e.borrow().counters.clone();
    // every lost or wrong cycle is counted at both ends; the rest answered
    let n = c.process_data_frames;
    assert_eq!(c.frames_dropped_injected, (40..=n).filter(|k| k % 7 == 0).count() as u64, "{c:?}");
    assert_eq!(c.wkc_errors_injected, (40..=n).filter(|k| k % 5 == 0 && k % 7 != 0).count() as u64, "{c:?}");
    assert!(c.frames_dropped_injected >= 3 && c.wkc_errors_injected >= 3, "{c:?}");
    assert_eq!(link.rep.wkc_errors, c.wkc_errors_injected);
    assert_eq!(answered + c.frames_dropped_injected + c.wkc_errors_injected, sent);
    assert_eq!(e.borrow().od.mode, 10);
}

#[test]
fn outputs_stopped_longer_than_the_sm_watchdog_fault_the_drive_and_leave_op() {
    let e = esc(MS1, LinkFaults::default(), Faults::default());
    let skew = Rc::new(Cell::new(0));
    let m = master(&e, &skew, MS1, PdoVariant::Cst).expect("start-up");
    let mut link = Link::new(transport(m, MS1), Default::default(), MS1);
    enable(&mut link);
    // 150 ms without outputs (on the emulator's clock), then the next frame
    skew.set(150_000_000);
    link.send(cw::ENABLE_OPERATION, 0);
    assert!(link.wait_answer(now_ns() + 50_000_000), "SAFE-OP still answers with its inputs");
    let tx = link.last.unwrap();
    assert!(State::from_statusword(tx.statusword).is_fault());
    assert_eq!(tx.error_code, crate::cia402::error_code::WATCHDOG);
    assert!(link.t.device_fault().unwrap().contains("SAFE-OP"), "{:?}", link.t.device_fault());
    let x = e.borrow();
    assert_eq!((x.al.state, x.al.error, x.al.code), (al::state::SAFE_OP, true, al::code::SM_WATCHDOG));
    assert_eq!(x.counters.sm_watchdog_trips, 1);
}

#[test]
fn a_master_with_another_cycle_time_is_refused_safe_op_with_the_al_code() {
    let e = esc(MS1, LinkFaults::default(), Faults::default());
    let skew = Rc::new(Cell::new(0));
    let err = master_t(&e, &skew, CycleTime { value: 1, index: -4 }, PdoVariant::Cst, 2.0).err().expect("refused");
    assert!(matches!(err, EcatError::RefusedWithCode { code: 0x0035, .. }), "{err:?}");
    assert!(err.to_string().contains("0x0035"), "{err}");
    // the hint: the period the master set, and a scenario at the drive's
    assert!(err.to_string().contains("the stack's period 0.1 ms") && err.to_string().contains("paper-1khz"), "{err}");
    assert_eq!(e.borrow().al.state, al::state::PRE_OP);
}

#[test]
fn the_emulator_speaks_ethercrabs_constants() {
    let regs = [
        (reg::TYPE, RegisterAddress::Type),
        (reg::FMMU_COUNT, RegisterAddress::FmmuCount),
        (reg::SM_COUNT, RegisterAddress::SyncManagerChannels),
        (reg::SUPPORT_FLAGS, RegisterAddress::SupportFlags),
        (reg::STATION_ADDRESS, RegisterAddress::ConfiguredStationAddress),
        (reg::STATION_ALIAS, RegisterAddress::ConfiguredStationAlias),
        (reg::DL_STATUS, RegisterAddress::DlStatus),
        (reg::AL_CONTROL, RegisterAddress::AlControl),
        (reg::AL_STATUS, RegisterAddress::AlStatus),
        (reg::AL_STATUS_CODE, RegisterAddress::AlStatusCode),
        (reg::WATCHDOG_DIVIDER, RegisterAddress::WatchdogDivider),
        (reg::SM_WATCHDOG, RegisterAddress::SyncManagerWatchdog),
        (reg::SII_CONFIG, RegisterAddress::SiiConfig),
        (reg::SII_CONTROL, RegisterAddress::SiiControl),
        (reg::SII_ADDRESS, RegisterAddress::SiiAddress),
        (reg::SII_DATA, RegisterAddress::SiiData),
        (reg::FMMU0, RegisterAddress::Fmmu0),
        (reg::SM0, RegisterAddress::Sm0),
        (reg::DC_SYSTEM_TIME, RegisterAddress::DcSystemTime),
    ];
    for (ours, theirs) in regs {
        assert_eq!(ours, u16::from(theirs), "{theirs:?}");
    }
    let codes = [
        (al::code::INVALID_STATE_CHANGE, AlStatusCode::InvalidRequestedStateChange),
        (al::code::UNKNOWN_STATE, AlStatusCode::UnknownRequestedState),
        (al::code::BOOTSTRAP_NOT_SUPPORTED, AlStatusCode::BootstrapNotSupported),
        (al::code::INVALID_MAILBOX_CONFIG, AlStatusCode::InvalidMailboxConfiguration2),
        (al::code::SM_WATCHDOG, AlStatusCode::SyncManagerWatchdog),
        (al::code::INVALID_OUTPUT_CONFIG, AlStatusCode::InvalidOutputConfiguration),
        (al::code::INVALID_INPUT_CONFIG, AlStatusCode::InvalidInputConfiguration),
        (al::code::INVALID_SYNC_CYCLE_TIME, AlStatusCode::DcInvalidSyncCycleTime),
    ];
    for (ours, theirs) in codes {
        assert_eq!(AlStatusCode::unpack_from_slice(&ours.to_le_bytes()).unwrap(), theirs);
    }
    for (ours, theirs) in [
        (al::state::INIT, SubDeviceState::Init),
        (al::state::PRE_OP, SubDeviceState::PreOp),
        (al::state::SAFE_OP, SubDeviceState::SafeOp),
        (al::state::OP, SubDeviceState::Op),
    ] {
        assert_eq!(SubDeviceState::unpack_from_slice(&[ours]).unwrap(), theirs);
    }
    let aborts = [
        (od::abort::COMMAND_SPECIFIER, CoeAbortCode::InvalidCommand),
        (od::abort::READ_ONLY, CoeAbortCode::ReadOnlyWrite),
        (od::abort::NO_OBJECT, CoeAbortCode::NotFound),
        (od::abort::UNSUPPORTED_ACCESS, CoeAbortCode::UnsupportedAccess),
    ];
    for (ours, theirs) in aborts {
        assert_eq!(CoeAbortCode::unpack_from_slice(&ours.to_le_bytes()).unwrap(), theirs);
    }
}
