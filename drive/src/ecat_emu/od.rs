//! The drive's object dictionary, as far as a CiA 402 master in cyclic synchronous torque
//! mode uses it (CiA 301 communication objects, CiA 402 drive objects). Values of the
//! drive's state (statusword, position, …) are read from the live inputs; the PDO
//! assignment and mapping can be written in PRE-OP only.

use super::pdo::{self, Dir, Inputs, Mapping, DEFAULT_RX, DEFAULT_TX};
use super::sii::IDENTITY;
use crate::cia402::MODE_CST;
use crate::cycle_time::CycleTime;

/// SDO abort codes (CiA 301 Table 22; ethercrab's `CoeAbortCode`).
pub mod abort {
    pub const COMMAND_SPECIFIER: u32 = 0x0504_0001;
    pub const UNSUPPORTED_ACCESS: u32 = 0x0601_0000;
    pub const WRITE_ONLY: u32 = 0x0601_0001;
    pub const READ_ONLY: u32 = 0x0601_0002;
    pub const SUBINDEX0_NOT_ZERO: u32 = 0x0601_0003;
    pub const NO_OBJECT: u32 = 0x0602_0000;
    pub const NOT_MAPPABLE: u32 = 0x0604_0041;
    pub const PDO_LENGTH: u32 = 0x0604_0042;
    pub const LENGTH: u32 = 0x0607_0010;
    pub const NO_SUBINDEX: u32 = 0x0609_0011;
    pub const VALUE_RANGE: u32 = 0x0609_0030;
    pub const DEVICE_STATE: u32 = 0x0800_0022;
}

/// CiA 402 device type: servo drive (0x0192 = 402, type 0x0002).
pub const DEVICE_TYPE: u32 = 0x0002_0192;
/// 0x6502 supported drive modes: cyclic synchronous torque (bit 9).
pub const SUPPORTED_MODES: u32 = 1 << 9;

/// The dictionary's writable state.
#[derive(Debug, Clone)]
pub struct Od {
    /// 0x1C12 / 0x1C13: the assigned PDO (one of each here) or none.
    pub rx_assign: Option<u16>,
    pub tx_assign: Option<u16>,
    pub rx_map: Mapping,
    pub tx_map: Mapping,
    /// 0x6060 as written by SDO (a mapped 0x6060 overrides it cyclically).
    pub mode: i8,
    /// 0x60C2 as written by the master (the drive's own at power-on).
    pub cycle_time: CycleTime,
    /// Live values for uploads.
    pub inputs: Inputs,
    pub controlword: u16,
    pub target_torque: i16,
    /// PDO configuration allowed (PRE-OP).
    pub pdo_config_open: bool,
    pub downloads: u64,
    pub uploads: u64,
    pub aborts: u64,
    /// (index, sub, value) of each download, in order (the report shows the set-up).
    pub written: Vec<(u16, u8, u32)>,
}

/// A value and its size in bytes.
pub type Value = (u32, usize);

fn size_ok(data: &[u8], n: usize) -> Result<u32, u32> {
    if data.len() != n {
        return Err(abort::LENGTH);
    }
    Ok(data.iter().enumerate().fold(0u32, |v, (i, b)| v | (*b as u32) << (8 * i)))
}

impl Od {
    pub fn new(cycle_time: CycleTime) -> Self {
        Od {
            rx_assign: Some(0x1600),
            tx_assign: Some(0x1A00),
            rx_map: DEFAULT_RX,
            tx_map: DEFAULT_TX,
            mode: MODE_CST,
            cycle_time,
            inputs: Inputs::default(),
            controlword: 0,
            target_torque: 0,
            pdo_config_open: false,
            downloads: 0,
            uploads: 0,
            aborts: 0,
            written: Vec::new(),
        }
    }

    /// Bytes of the assigned outputs (RxPDO) and inputs (TxPDO).
    pub fn output_bytes(&self) -> usize {
        self.rx_assign.map(|_| self.rx_map.bits().div_ceil(8)).unwrap_or(0)
    }
    pub fn input_bytes(&self) -> usize {
        self.tx_assign.map(|_| self.tx_map.bits().div_ceil(8)).unwrap_or(0)
    }

    /// SDO upload (read).
    pub fn upload(&mut self, index: u16, sub: u8) -> Result<Value, u32> {
        let r = self.read(index, sub);
        match r {
            Ok(_) => self.uploads += 1,
            Err(_) => self.aborts += 1,
        }
        r
    }

    fn read(&self, index: u16, sub: u8) -> Result<Value, u32> {
        let i = &self.inputs;
        let only0 = |v: Value| if sub == 0 { Ok(v) } else { Err(abort::NO_SUBINDEX) };
        match index {
            0x1000 => only0((DEVICE_TYPE, 4)),
            0x1018 => match sub {
                0 => Ok((4, 1)),
                1 => Ok((IDENTITY.vendor_id, 4)),
                2 => Ok((IDENTITY.product_code, 4)),
                3 => Ok((IDENTITY.revision, 4)),
                4 => Ok((IDENTITY.serial, 4)),
                _ => Err(abort::NO_SUBINDEX),
            },
            0x1C00 => match sub {
                0 => Ok((4, 1)),
                1..=4 => Ok((sub as u32, 1)),
                _ => Err(abort::NO_SUBINDEX),
            },
            0x1C12 | 0x1C13 => {
                let a = if index == 0x1C12 { self.rx_assign } else { self.tx_assign };
                match sub {
                    0 => Ok((a.is_some() as u32, 1)),
                    1 => a.map(|p| (p as u32, 2)).ok_or(abort::NO_SUBINDEX),
                    _ => Err(abort::NO_SUBINDEX),
                }
            }
            0x1600 | 0x1A00 => {
                let m = if index == 0x1600 { &self.rx_map } else { &self.tx_map };
                if sub == 0 {
                    Ok((m.len() as u32, 1))
                } else {
                    m.get(sub).map(|e| (e.encode(), 4)).ok_or(abort::NO_SUBINDEX)
                }
            }
            0x603F => only0((i.error_code as u32, 2)),
            0x6040 => only0((self.controlword as u32, 2)),
            0x6041 => only0((i.statusword as u32, 2)),
            0x6060 => only0((self.mode as u8 as u32, 1)),
            0x6061 => only0((i.mode_display as u8 as u32, 1)),
            0x6064 => only0((i.position as u32, 4)),
            0x606C => only0((i.velocity as u32, 4)),
            0x6071 => only0((self.target_torque as u16 as u32, 2)),
            0x6077 => only0((i.torque_actual as u16 as u32, 2)),
            0x60C2 => match sub {
                0 => Ok((2, 1)),
                1 => Ok((self.cycle_time.value as u32, 1)),
                2 => Ok((self.cycle_time.index as u8 as u32, 1)),
                _ => Err(abort::NO_SUBINDEX),
            },
            0x6502 => only0((SUPPORTED_MODES, 4)),
            _ => Err(abort::NO_OBJECT),
        }
    }

    /// SDO download (write).
    pub fn download(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32> {
        let r = self.write(index, sub, data);
        match r {
            Ok(v) => {
                self.downloads += 1;
                self.written.push((index, sub, v));
                Ok(())
            }
            Err(e) => {
                self.aborts += 1;
                Err(e)
            }
        }
    }

    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<u32, u32> {
        match index {
            0x1C12 | 0x1C13 => self.write_assign(index, sub, data),
            0x1600 | 0x1A00 => self.write_mapping(index, sub, data),
            0x6060 if sub == 0 => {
                let v = size_ok(data, 1)?;
                self.mode = v as u8 as i8;
                Ok(v)
            }
            0x6040 if sub == 0 => {
                let v = size_ok(data, 2)?;
                self.controlword = v as u16;
                Ok(v)
            }
            0x6071 if sub == 0 => {
                let v = size_ok(data, 2)?;
                self.target_torque = v as u16 as i16;
                Ok(v)
            }
            0x60C2 => self.write_cycle_time(sub, data),
            _ => match self.read(index, sub) {
                Ok(_) => Err(abort::READ_ONLY),
                Err(e) => Err(e),
            },
        }
    }

    fn write_cycle_time(&mut self, sub: u8, data: &[u8]) -> Result<u32, u32> {
        let v = size_ok(data, 1)?;
        match sub {
            0 => Err(abort::READ_ONLY),
            1 => {
                self.cycle_time.value = v as u8;
                Ok(v)
            }
            2 => {
                self.cycle_time.index = v as u8 as i8;
                Ok(v)
            }
            _ => Err(abort::NO_SUBINDEX),
        }
    }

    fn write_assign(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<u32, u32> {
        if !self.pdo_config_open {
            return Err(abort::DEVICE_STATE);
        }
        let (pdo, a) = if index == 0x1C12 { (0x1600, &mut self.rx_assign) } else { (0x1A00, &mut self.tx_assign) };
        match sub {
            0 => {
                let n = size_ok(data, 1)?;
                match n {
                    0 => *a = None,
                    1 => *a = Some(pdo),
                    _ => return Err(abort::VALUE_RANGE),
                }
                Ok(n)
            }
            1 => {
                let v = size_ok(data, 2)?;
                if a.is_some() {
                    return Err(abort::SUBINDEX0_NOT_ZERO);
                }
                if v != pdo as u32 {
                    return Err(abort::VALUE_RANGE);
                }
                Ok(v)
            }
            _ => Err(abort::NO_SUBINDEX),
        }
    }

    fn write_mapping(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<u32, u32> {
        if !self.pdo_config_open {
            return Err(abort::DEVICE_STATE);
        }
        let (m, dir) = if index == 0x1600 { (&mut self.rx_map, Dir::Rx) } else { (&mut self.tx_map, Dir::Tx) };
        let map_err = |e: pdo::Abort| match e {
            pdo::Abort::SubIndex => abort::NO_SUBINDEX,
            pdo::Abort::NotMappable => abort::NOT_MAPPABLE,
            pdo::Abort::ValueRange => abort::PDO_LENGTH,
        };
        if sub == 0 {
            let n = size_ok(data, 1)?;
            m.set_len(n as u8).map_err(map_err)?;
            return Ok(n);
        }
        let v = size_ok(data, 4)?;
        if !m.is_empty() {
            return Err(abort::SUBINDEX0_NOT_ZERO);
        }
        m.set(sub, v, dir).map_err(map_err)?;
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS1: CycleTime = CycleTime { value: 1, index: -3 };

    #[test]
    fn the_pdo_mapping_is_written_in_the_cia_301_order_in_pre_op_only() {
        let mut od = Od::new(MS1);
        assert_eq!(od.download(0x1C12, 0, &[0]), Err(abort::DEVICE_STATE));
        od.pdo_config_open = true;
        od.download(0x1C12, 0, &[0]).unwrap();
        od.download(0x1600, 0, &[0]).unwrap();
        od.download(0x1600, 1, &0x6040_0010u32.to_le_bytes()).unwrap();
        od.download(0x1600, 2, &0x6071_0010u32.to_le_bytes()).unwrap();
        assert_eq!(od.download(0x1600, 3, &0x6041_0010u32.to_le_bytes()), Err(abort::NOT_MAPPABLE));
        od.download(0x1600, 0, &[2]).unwrap();
        assert_eq!(od.download(0x1600, 1, &0x6040_0010u32.to_le_bytes()), Err(abort::SUBINDEX0_NOT_ZERO));
        od.download(0x1C12, 1, &0x1600u16.to_le_bytes()).unwrap();
        od.download(0x1C12, 0, &[1]).unwrap();
        assert_eq!(od.output_bytes(), 4);
        assert_eq!(od.upload(0x1600, 2), Ok((0x6071_0010, 4)));
        assert_eq!(od.upload(0x1C12, 1), Ok((0x1600, 2)));
        assert_eq!(od.download(0x6041, 0, &[0, 0]), Err(abort::READ_ONLY));
        assert_eq!(od.download(0x6060, 0, &[10, 0]), Err(abort::LENGTH));
        assert_eq!(od.upload(0x2000, 0), Err(abort::NO_OBJECT));
        assert_eq!(od.upload(0x6041, 1), Err(abort::NO_SUBINDEX));
        od.download(0x60C2, 2, &[(-4i8) as u8]).unwrap();
        assert_eq!(od.cycle_time, CycleTime { value: 1, index: -4 });
        assert_eq!(od.aborts, 7);
    }
}
