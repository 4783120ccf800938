//! FMMUs (ETG.1000.4 §6.6, 16 bytes each from 0x0600: logical start u32, length u16,
//! logical start/end bit, physical start u16, physical start bit, type: bit 0 read, bit 1
//! write, activate) and sync managers (§6.7, 8 bytes each from 0x0800: physical start,
//! length, control, status, activate, PDI control) as the master configured them.
//! Logical datagrams reach the process data buffers through the FMMUs, byte-wise (bit
//! mapping is not supported, the support flags say so).

use super::registers::{reg, Registers, FMMUS, SMS};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fmmu {
    pub logical: u32,
    pub len: u16,
    pub physical: u16,
    pub read: bool,
    pub write: bool,
    pub enabled: bool,
}

impl Fmmu {
    pub fn of(r: &Registers, i: u8) -> Fmmu {
        let b = reg::FMMU0 + 16 * i as u16;
        let ty = r.u8(b + 11);
        Fmmu {
            logical: r.u32(b),
            len: r.u16(b + 4),
            physical: r.u16(b + 8),
            read: ty & 1 != 0,
            write: ty & 2 != 0,
            enabled: r.u8(b + 12) & 1 != 0,
        }
    }

    /// The overlap of a datagram at logical `addr` of `len` bytes with this FMMU:
    /// (offset in the datagram, physical address, bytes).
    pub fn overlap(&self, addr: u32, len: usize) -> Option<(usize, u16, usize)> {
        if !self.enabled || self.len == 0 {
            return None;
        }
        let (a0, a1) = (addr as u64, addr as u64 + len as u64);
        let (f0, f1) = (self.logical as u64, self.logical as u64 + self.len as u64);
        let (s, e) = (a0.max(f0), a1.min(f1));
        (s < e).then(|| ((s - a0) as usize, self.physical.wrapping_add((s - f0) as u16), (e - s) as usize))
    }
}

/// All FMMUs.
pub fn fmmus(r: &Registers) -> [Fmmu; FMMUS as usize] {
    std::array::from_fn(|i| Fmmu::of(r, i as u8))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sm {
    pub start: u16,
    pub len: u16,
    pub control: u8,
    pub enabled: bool,
}

/// SM status register bit: mailbox full.
pub const SM_STATUS_MAILBOX_FULL: u8 = 0x08;

impl Sm {
    pub fn of(r: &Registers, i: u8) -> Sm {
        let b = reg::SM0 + 8 * i as u16;
        Sm { start: r.u16(b), len: r.u16(b + 2), control: r.u8(b + 4), enabled: r.u8(b + 6) & 1 != 0 }
    }
    /// Address of its status byte.
    pub fn status_addr(i: u8) -> u16 {
        reg::SM0 + 8 * i as u16 + 5
    }
    /// The last byte of its buffer (a write or read of it completes a buffer access).
    pub fn last(&self) -> u16 {
        self.start.wrapping_add(self.len.saturating_sub(1))
    }
    /// Whether [a, a + n) covers its last byte.
    pub fn completed_by(&self, a: u16, n: usize) -> bool {
        self.enabled && self.len > 0 && (a as u32) <= self.last() as u32 && (self.last() as u32) < a as u32 + n as u32
    }
}

pub fn sms(r: &Registers) -> [Sm; SMS as usize] {
    std::array::from_fn(|i| Sm::of(r, i as u8))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmmu_overlaps_and_sm_completion() {
        let mut r = Registers::new();
        // FMMU0: logical 0x10..0x18 → physical 0x1100, write
        let mut f = [0u8; 16];
        f[0..4].copy_from_slice(&0x10u32.to_le_bytes());
        f[4..6].copy_from_slice(&8u16.to_le_bytes());
        f[7] = 7;
        f[8..10].copy_from_slice(&0x1100u16.to_le_bytes());
        f[11] = 2;
        f[12] = 1;
        r.write(reg::FMMU0, &f);
        let m = Fmmu::of(&r, 0);
        assert!(m.write && !m.read && m.enabled);
        assert_eq!(m.overlap(0x0C, 8), Some((4, 0x1100, 4)));
        assert_eq!(m.overlap(0x14, 16), Some((0, 0x1104, 4)));
        assert_eq!(m.overlap(0x18, 4), None);
        let mut s = [0u8; 8];
        s[0..2].copy_from_slice(&0x1000u16.to_le_bytes());
        s[2..4].copy_from_slice(&128u16.to_le_bytes());
        s[4] = 0x26;
        s[6] = 1;
        r.write(reg::SM0, &s);
        let sm = Sm::of(&r, 0);
        assert_eq!((sm.start, sm.len, sm.control, sm.enabled), (0x1000, 128, 0x26, true));
        assert!(sm.completed_by(0x1000, 128));
        assert!(!sm.completed_by(0x1000, 127));
        assert_eq!(Sm::status_addr(1), 0x080D);
    }
}
