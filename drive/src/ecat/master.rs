//! The EtherCAT master of the bridge (ethercrab's MainDevice): the drive's start-up INIT →
//! PRE-OP → SAFE-OP → OP, with the CiA 402 set-up by SDO in PRE-OP (0x6060 = 10, cycle
//! time 0x60C2, PDO assignment and mapping), then the cyclic exchange (one LRW frame with
//! the AL status check per period), and the ordered stop (OP → INIT).

use super::error::EcatError;
use super::pdo_map::{bytes, entry_value, Entry, PdoVariant};
use super::pump::{block_on, FrameIo, Pump};
use crate::cia402::MODE_CST;
use crate::cycle_time::CycleTime;
use ethercrab::subdevice_group::Op;
use ethercrab::{
    error::Error, std::ethercat_now, AlStatusCode, DefaultLock, MainDevice, MainDeviceConfig, PduStorage,
    RegisterAddress, SubDeviceGroup, SubDeviceState, Timeouts, TxRxResponse,
};
use smiarc_ipc::clock::now_ns;
use std::future::Future;

pub const MAX_SUBDEVICES: usize = 2;
pub const MAX_PDI: usize = 64;
const MAX_FRAMES: usize = 4;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

pub type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, DefaultLock, Op>;
pub type Md = MainDevice<'static>;
pub type Response = Result<TxRxResponse<MAX_SUBDEVICES>, Error>;

/// What the start-up found and did.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Startup {
    pub device: String,
    pub vendor_id: String,
    pub product_code: String,
    pub sdo_writes: u64,
    pub setup_ms: f64,
    pub input_bytes: usize,
    pub output_bytes: usize,
}

/// A master with its drive in OP. The MainDevice and the group live for the process (a
/// cyclic exchange future borrows both).
pub struct Master {
    pub md: &'static Md,
    pub group: &'static OpGroup,
    pub pump: Pump,
    pub pdo: PdoVariant,
    pub startup: Startup,
}

/// The cyclic exchange of a group: one `tx_rx` (LRW of the PDI + AL status check).
pub fn exchange(g: &'static OpGroup, md: &'static Md) -> impl Future<Output = Response> + 'static {
    g.tx_rx(md)
}

fn err(what: &'static str) -> impl Fn(Error) -> EcatError {
    move |source| EcatError::Step { what, source }
}

/// Runs a set-up step, bounded by `deadline`.
fn step<T>(
    pump: &mut Pump,
    what: &'static str,
    f: impl Future<Output = Result<T, Error>>,
    deadline: u64,
) -> Result<T, EcatError> {
    block_on(pump, f, deadline).ok_or(EcatError::Timeout { what })?.map_err(err(what))
}

/// Writes a PDO mapping and assigns it (CiA 301 order: assignment off, mapping count 0,
/// entries, count, assignment, assignment count).
async fn map_pdo(
    sd: &ethercrab::SubDeviceRef<'_, &ethercrab::SubDevice>,
    assign: u16,
    pdo: u16,
    m: &[Entry],
) -> Result<u64, Error> {
    sd.sdo_write(assign, 0, 0u8).await?;
    sd.sdo_write(pdo, 0, 0u8).await?;
    for (i, e) in m.iter().enumerate() {
        sd.sdo_write(pdo, (i + 1) as u8, entry_value(*e)).await?;
    }
    sd.sdo_write(pdo, 0, m.len() as u8).await?;
    sd.sdo_write(assign, 1, pdo).await?;
    sd.sdo_write(assign, 0, 1u8).await?;
    Ok(5 + m.len() as u64)
}

/// The CiA 402 set-up in PRE-OP.
async fn configure(
    sd: ethercrab::SubDeviceRef<'_, &ethercrab::SubDevice>,
    ct: CycleTime,
    pdo: PdoVariant,
) -> Result<u64, Error> {
    sd.sdo_write(0x6060, 0, MODE_CST as u8).await?;
    sd.sdo_write(0x60C2, 1, ct.value).await?;
    sd.sdo_write(0x60C2, 2, ct.index as u8).await?;
    let n = map_pdo(&sd, 0x1C12, 0x1600, pdo.rx()).await? + map_pdo(&sd, 0x1C13, 0x1A00, pdo.tx()).await?;
    Ok(3 + n)
}

impl Master {
    /// Brings the one drive on the segment to OP.
    pub fn open(io: Box<dyn FrameIo>, ct: CycleTime, pdo: PdoVariant, timeout_s: f64) -> Result<Master, EcatError> {
        let t0 = now_ns();
        let deadline = t0 + (timeout_s * 1e9) as u64;
        let storage: &'static PduStorage<MAX_FRAMES, MAX_PDU_DATA> = Box::leak(Box::new(PduStorage::new()));
        let (tx, rx, pdu_loop) = storage.try_split().map_err(|_| EcatError::Storage)?;
        // a refused transition shows as ethercrab's state-transition timeout: it must end
        // before the set-up's deadline, so that the drive's AL status code can be read
        let st = std::time::Duration::from_secs_f64((0.4 * timeout_s).clamp(0.5, 5.0));
        let timeouts =
            Timeouts { pdu: std::time::Duration::from_millis(100), state_transition: st, ..Timeouts::default() };
        let md: &'static Md = Box::leak(Box::new(MainDevice::new(pdu_loop, timeouts, MainDeviceConfig::default())));
        let mut pump = Pump::new(tx, rx, io);
        let group = step(
            &mut pump,
            "start-up (INIT → PRE-OP)",
            md.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(ethercat_now),
            deadline,
        )?;
        if group.len() != 1 {
            return Err(EcatError::DeviceCount(group.len()));
        }
        let mut startup = Startup::default();
        {
            let sd = group.iter(md).next().ok_or(EcatError::Gone)?;
            let id = sd.identity();
            startup.device = sd.name().to_string();
            startup.vendor_id = format!("0x{:08X}", id.vendor_id);
            startup.product_code = format!("0x{:08X}", id.product_id);
            startup.sdo_writes = step(&mut pump, "CiA 402 set-up by SDO (PRE-OP)", configure(sd, ct, pdo), deadline)?;
        }
        let group = match block_on(&mut pump, group.into_op(md), deadline) {
            Some(Ok(g)) => g,
            Some(Err(e)) => return Err(refused(&mut pump, md, e, ct, deadline)),
            None => return Err(EcatError::Timeout { what: "PRE-OP → OP" }),
        };
        let group: &'static OpGroup = Box::leak(Box::new(group));
        {
            let sd = group.subdevice(md, 0).map_err(err("process data"))?;
            let io = sd.io_raw();
            (startup.input_bytes, startup.output_bytes) = (io.inputs().len(), io.outputs().len());
        }
        if startup.output_bytes != bytes(pdo.rx()) || startup.input_bytes != bytes(pdo.tx()) {
            return Err(EcatError::Mapping {
                outputs: startup.output_bytes,
                inputs: startup.input_bytes,
                want_outputs: bytes(pdo.rx()),
                want_inputs: bytes(pdo.tx()),
            });
        }
        startup.setup_ms = (now_ns() - t0) as f64 / 1e6;
        Ok(Master { md, group, pump, pdo, startup })
    }

    /// The drive's AL status code (register 0x0134), read once off the cycle (a drive that
    /// left OP says why there), with its meaning; None when it does not answer in 200 ms.
    pub fn al_status_code(&mut self) -> Option<(u16, String)> {
        let read =
            ethercrab::Command::fprd(0x1000, RegisterAddress::AlStatusCode.into()).receive::<AlStatusCode>(self.md);
        match block_on(&mut self.pump, read, now_ns() + 200_000_000) {
            Some(Ok(code)) => Some((u16::from(code), code.to_string())),
            _ => None,
        }
    }

    /// Ordered stop: AL control INIT, waited for (bounded).
    pub fn stop(&mut self) -> Result<(), EcatError> {
        let (md, g) = (self.md, self.group);
        let deadline = now_ns() + 1_000_000_000;
        let sd = g.subdevice(md, 0).map_err(err("stop"))?;
        // INIT with the error acknowledge (a drive that left OP with an AL error goes too)
        step(&mut self.pump, "OP → INIT", sd.register_write(RegisterAddress::AlControl, 0x0011u16), deadline)?;
        loop {
            let st = step(&mut self.pump, "OP → INIT", sd.register_read::<u16>(RegisterAddress::AlStatus), deadline)?;
            if st & 0x0F == u8::from(SubDeviceState::Init) as u16 {
                return Ok(());
            }
            if now_ns() > deadline {
                return Err(EcatError::StaysIn(st));
            }
        }
    }
}

/// Why the drive refused SAFE-OP or OP: its AL status code (the first device's
/// configured address is ethercrab's base address 0x1000).
fn refused(pump: &mut Pump, md: &'static Md, source: Error, cycle: CycleTime, deadline: u64) -> EcatError {
    let read = ethercrab::Command::fprd(0x1000, RegisterAddress::AlStatusCode.into()).receive::<AlStatusCode>(md);
    match block_on(pump, read, deadline.max(now_ns() + 200_000_000)) {
        Some(Ok(code)) => EcatError::RefusedWithCode { code: u16::from(code), text: code.to_string(), source, cycle },
        _ => EcatError::Refused(source),
    }
}
