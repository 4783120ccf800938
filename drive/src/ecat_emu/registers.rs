//! The ESC's physical memory: the register area (0x0000–0x0FFF, ETG.1000.4 §6) and the
//! process data RAM (0x1000–0x1FFF: the mailbox and process data buffers of the sync
//! managers). Only what the master uses is given meaning (see the module docs of
//! `ecat_emu`); every other register reads as its reset value (0) and takes writes
//! where an ESC would.

/// Register addresses (the names of ethercrab's `RegisterAddress`).
pub mod reg {
    pub const TYPE: u16 = 0x0000;
    pub const REVISION: u16 = 0x0001;
    pub const BUILD: u16 = 0x0002;
    pub const FMMU_COUNT: u16 = 0x0004;
    pub const SM_COUNT: u16 = 0x0005;
    pub const RAM_SIZE: u16 = 0x0006;
    pub const PORT_DESCRIPTORS: u16 = 0x0007;
    pub const SUPPORT_FLAGS: u16 = 0x0008;
    pub const STATION_ADDRESS: u16 = 0x0010;
    pub const STATION_ALIAS: u16 = 0x0012;
    pub const DL_STATUS: u16 = 0x0110;
    pub const AL_CONTROL: u16 = 0x0120;
    pub const AL_STATUS: u16 = 0x0130;
    pub const AL_STATUS_CODE: u16 = 0x0134;
    pub const WATCHDOG_DIVIDER: u16 = 0x0400;
    pub const SM_WATCHDOG: u16 = 0x0420;
    pub const SM_WATCHDOG_STATUS: u16 = 0x0440;
    pub const SII_CONFIG: u16 = 0x0500;
    pub const SII_CONTROL: u16 = 0x0502;
    pub const SII_ADDRESS: u16 = 0x0504;
    pub const SII_DATA: u16 = 0x0508;
    pub const FMMU0: u16 = 0x0600;
    pub const SM0: u16 = 0x0800;
    pub const DC_SYSTEM_TIME: u16 = 0x0910;
}

/// Size of the emulated memory: registers and 4 KiB of process data RAM.
pub const MEM_LEN: usize = 0x2000;
/// FMMUs and sync managers the emulated ESC has.
pub const FMMUS: u8 = 4;
pub const SMS: u8 = 4;

/// The ESC memory.
pub struct Registers {
    mem: Vec<u8>,
}

impl Default for Registers {
    fn default() -> Self {
        Self::new()
    }
}

impl Registers {
    /// Power-on values: an ESC with 4 FMMUs, 4 SMs, 4 KiB RAM, port 0 (EBUS) open and the
    /// others not implemented, no distributed clocks; the SM watchdog at 100 ms (divider
    /// 2498 → 100 µs, 1000 of those).
    pub fn new() -> Self {
        let mut r = Registers { mem: vec![0; MEM_LEN] };
        r.mem[reg::TYPE as usize] = 0x11;
        r.mem[reg::REVISION as usize] = 0x01;
        r.mem[reg::FMMU_COUNT as usize] = FMMUS;
        r.mem[reg::SM_COUNT as usize] = SMS;
        r.mem[reg::RAM_SIZE as usize] = 4;
        // port 0: EBUS (0b11), ports 1–3: not implemented
        r.mem[reg::PORT_DESCRIPTORS as usize] = 0b0000_0011;
        // support flags: FMMU bit operation not supported, DC not supported
        r.set_u16(reg::SUPPORT_FLAGS, 0);
        // DL status: PDI operational (bit 0), port 0 physical link (bit 4), loop port 0
        // open with communication (bit 9: communication on port 0), ports 1–3 closed (loop)
        r.set_u16(reg::DL_STATUS, 0x0001 | 0x0010 | 0x0200 | 0x0400 | 0x1000 | 0x4000);
        r.set_u16(reg::AL_STATUS, 0x0001);
        r.set_u16(reg::WATCHDOG_DIVIDER, 2498);
        r.set_u16(reg::SM_WATCHDOG, 1000);
        r
    }

    pub fn u8(&self, a: u16) -> u8 {
        self.mem.get(a as usize).copied().unwrap_or(0)
    }
    pub fn u16(&self, a: u16) -> u16 {
        u16::from_le_bytes([self.u8(a), self.u8(a.wrapping_add(1))])
    }
    pub fn u32(&self, a: u16) -> u32 {
        (self.u16(a) as u32) | ((self.u16(a.wrapping_add(2)) as u32) << 16)
    }
    pub fn set_u16(&mut self, a: u16, v: u16) {
        self.set(a, &v.to_le_bytes());
    }

    /// Writes bytes as the device itself does (no write protection).
    pub fn set(&mut self, a: u16, b: &[u8]) {
        let a = a as usize;
        if a < MEM_LEN {
            let n = b.len().min(MEM_LEN - a);
            self.mem[a..a + n].copy_from_slice(&b[..n]);
        }
    }

    /// Reads into `out` (bytes past the memory read 0); false when nothing is mapped there.
    pub fn read(&self, a: u16, out: &mut [u8]) -> bool {
        let a = a as usize;
        if a >= MEM_LEN {
            return false;
        }
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.mem.get(a + i).copied().unwrap_or(0);
        }
        true
    }

    /// A master's write: only the writable registers change (identity, DL status, AL
    /// status and the SM status bytes are the device's).
    pub fn write(&mut self, a: u16, b: &[u8]) -> bool {
        if a as usize >= MEM_LEN {
            return false;
        }
        for (i, &v) in b.iter().enumerate() {
            let x = a as usize + i;
            if x < MEM_LEN && writable(x as u16) {
                self.mem[x] = v;
            }
        }
        true
    }

    /// The memory a datagram hits, for the process data buffers.
    pub fn slice(&self, a: u16, len: usize) -> &[u8] {
        let a = (a as usize).min(MEM_LEN);
        &self.mem[a..(a + len).min(MEM_LEN)]
    }
}

/// Whether the master may write the byte at `a`.
fn writable(a: u16) -> bool {
    match a {
        0x0010..=0x0013 => true,                   // station address, alias
        0x0120..=0x0121 => true,                   // AL control
        0x0400..=0x0401 | 0x0410..=0x0421 => true, // watchdog divider and times
        0x0500..=0x0501 => true,                   // SII owner
        0x0502..=0x050F => true,                   // SII control, address, data
        0x0600..=0x06FF => true,                   // FMMUs
        0x0800..=0x087F => (a - 0x0800) % 8 != 5,  // SMs, except the status byte
        0x0900..=0x09FF => true,                   // DC (not supported: memory only)
        0x1000..=0x1FFF => true,                   // RAM (the SM rules are the device's)
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_and_status_registers_are_read_only_for_the_master() {
        let mut r = Registers::new();
        r.write(0, &[0xAA; 8]);
        assert_eq!(r.u8(reg::FMMU_COUNT), FMMUS);
        r.write(reg::AL_STATUS, &[8, 0]);
        assert_eq!(r.u16(reg::AL_STATUS), 1);
        r.write(reg::STATION_ADDRESS, &0x1000u16.to_le_bytes());
        assert_eq!(r.u16(reg::STATION_ADDRESS), 0x1000);
        // SM1's status byte (0x080D) is the device's; its control byte (0x080C) is not
        r.write(0x080C, &[0x22, 0x08]);
        assert_eq!((r.u8(0x080C), r.u8(0x080D)), (0x22, 0));
        let mut b = [0u8; 2];
        assert!(!r.read(0x3000, &mut b));
        assert_eq!(r.u32(reg::SM_WATCHDOG), 1000);
    }
}
