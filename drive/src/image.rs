//! The cyclic process image of cyclic synchronous torque mode, and its UDP datagram: one
//! datagram per cycle each way, fixed little-endian layout.
//!
//! Master → drive (`RxImage`, 16 bytes):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 2 | magic 0x5D03 ("smiarc drive", version 3 of the layout) |
//! | 2 | 1 | kind = 1 (master → drive) |
//! | 3 | 1 | reserved (0) |
//! | 4 | 4 | cycle counter u32 (the master's, +1 per cycle, wraps) |
//! | 8 | 2 | controlword 0x6040 u16 |
//! | 10 | 1 | mode of operation 0x6060 i8 (10 = CST) |
//! | 11 | 1 | reserved (0) |
//! | 12 | 2 | target torque 0x6071 i16, per-mille of rated torque |
//! | 14 | 1 | interpolation time period 0x60C2 sub 1, value u8 (the master's cycle time) |
//! | 15 | 1 | interpolation time period 0x60C2 sub 2, index i8 (period = value · 10^index s) |
//!
//! Drive → master (`TxImage`, 30 bytes):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 2 | magic 0x5D03 |
//! | 2 | 1 | kind = 2 (drive → master) |
//! | 3 | 1 | reserved |
//! | 4 | 4 | cycle counter u32: the master cycle this answers |
//! | 8 | 2 | statusword 0x6041 u16 |
//! | 10 | 1 | mode display 0x6061 i8 |
//! | 11 | 1 | reserved |
//! | 12 | 2 | error code 0x603F u16 |
//! | 14 | 2 | torque actual 0x6077 i16, per-mille (applied over the cycle that ended) |
//! | 16 | 4 | position actual 0x6064 i32, increments |
//! | 20 | 4 | velocity actual 0x606C i32, increments/s |
//! | 24 | 4 | drive cycles processed u32 (the drive's own counter) |
//! | 28 | 1 | the drive's cycle time, 0x60C2 value u8 |
//! | 29 | 1 | the drive's cycle time, 0x60C2 index i8 |

use crate::cycle_time::CycleTime;

pub const MAGIC: u16 = 0x5D03;
pub const KIND_RX: u8 = 1;
pub const KIND_TX: u8 = 2;
pub const RX_LEN: usize = 16;
pub const TX_LEN: usize = 30;

/// Master → drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxImage {
    pub cycle: u32,
    pub controlword: u16,
    pub mode: i8,
    pub target_torque: i16,
    /// The master's cycle time (0x60C2).
    pub cycle_time: CycleTime,
}

/// Drive → master.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxImage {
    pub cycle: u32,
    pub statusword: u16,
    pub mode_display: i8,
    pub error_code: u16,
    pub torque_actual: i16,
    pub position: i32,
    pub velocity: i32,
    pub drive_cycles: u32,
    /// The drive's cycle time (0x60C2).
    pub cycle_time: CycleTime,
}

/// Why a datagram was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    Length(usize),
    Magic(u16),
    Kind(u8),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Length(n) => write!(f, "wrong datagram length {n}"),
            DecodeError::Magic(m) => write!(f, "wrong magic 0x{m:04X}"),
            DecodeError::Kind(k) => write!(f, "wrong kind {k}"),
        }
    }
}

fn head(b: &[u8], len: usize, kind: u8) -> Result<(), DecodeError> {
    if b.len() != len {
        return Err(DecodeError::Length(b.len()));
    }
    let m = u16::from_le_bytes([b[0], b[1]]);
    if m != MAGIC {
        return Err(DecodeError::Magic(m));
    }
    if b[2] != kind {
        return Err(DecodeError::Kind(b[2]));
    }
    Ok(())
}

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

impl RxImage {
    pub fn encode(&self) -> [u8; RX_LEN] {
        let mut b = [0u8; RX_LEN];
        b[0..2].copy_from_slice(&MAGIC.to_le_bytes());
        b[2] = KIND_RX;
        b[4..8].copy_from_slice(&self.cycle.to_le_bytes());
        b[8..10].copy_from_slice(&self.controlword.to_le_bytes());
        b[10] = self.mode as u8;
        b[12..14].copy_from_slice(&self.target_torque.to_le_bytes());
        b[14] = self.cycle_time.value;
        b[15] = self.cycle_time.index as u8;
        b
    }
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        head(b, RX_LEN, KIND_RX)?;
        Ok(RxImage {
            cycle: u32_at(b, 4),
            controlword: u16_at(b, 8),
            mode: b[10] as i8,
            target_torque: u16_at(b, 12) as i16,
            cycle_time: CycleTime { value: b[14], index: b[15] as i8 },
        })
    }
}

impl TxImage {
    pub fn encode(&self) -> [u8; TX_LEN] {
        let mut b = [0u8; TX_LEN];
        b[0..2].copy_from_slice(&MAGIC.to_le_bytes());
        b[2] = KIND_TX;
        b[4..8].copy_from_slice(&self.cycle.to_le_bytes());
        b[8..10].copy_from_slice(&self.statusword.to_le_bytes());
        b[10] = self.mode_display as u8;
        b[12..14].copy_from_slice(&self.error_code.to_le_bytes());
        b[14..16].copy_from_slice(&self.torque_actual.to_le_bytes());
        b[16..20].copy_from_slice(&self.position.to_le_bytes());
        b[20..24].copy_from_slice(&self.velocity.to_le_bytes());
        b[24..28].copy_from_slice(&self.drive_cycles.to_le_bytes());
        b[28] = self.cycle_time.value;
        b[29] = self.cycle_time.index as u8;
        b
    }
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        head(b, TX_LEN, KIND_TX)?;
        Ok(TxImage {
            cycle: u32_at(b, 4),
            statusword: u16_at(b, 8),
            mode_display: b[10] as i8,
            error_code: u16_at(b, 12),
            torque_actual: u16_at(b, 14) as i16,
            position: u32_at(b, 16) as i32,
            velocity: u32_at(b, 20) as i32,
            drive_cycles: u32_at(b, 24),
            cycle_time: CycleTime { value: b[28], index: b[29] as i8 },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rx_round_trips_with_a_fixed_little_endian_layout() {
        let r = RxImage {
            cycle: 0x0102_0304,
            controlword: 0x000F,
            mode: 10,
            target_torque: -1000,
            cycle_time: CycleTime { value: 1, index: -4 },
        };
        let b = r.encode();
        assert_eq!(&b[0..4], &[0x03, 0x5D, 1, 0]);
        assert_eq!(&b[14..16], &[1, 0xFC]);
        assert_eq!(&b[4..8], &[4, 3, 2, 1]);
        assert_eq!(&b[8..10], &[0x0F, 0]);
        assert_eq!(b[10], 10);
        assert_eq!(&b[12..14], &(-1000i16).to_le_bytes());
        assert_eq!(RxImage::decode(&b), Ok(r));
    }

    #[test]
    fn tx_round_trips_and_bad_datagrams_are_refused() {
        let t = TxImage {
            cycle: u32::MAX,
            statusword: 0x0637,
            mode_display: 10,
            error_code: 0x2310,
            torque_actual: 999,
            position: -123_456_789,
            velocity: 42,
            drive_cycles: 7,
            cycle_time: CycleTime { value: 1, index: -3 },
        };
        let b = t.encode();
        assert_eq!(TxImage::decode(&b), Ok(t));
        assert_eq!(TxImage::decode(&b[..29]), Err(DecodeError::Length(29)));
        assert_eq!(RxImage::decode(&b[..16]), Err(DecodeError::Kind(2)));
        let mut bad = b;
        bad[0] = 0;
        assert_eq!(TxImage::decode(&bad), Err(DecodeError::Magic(0x5D00)));
    }
}
