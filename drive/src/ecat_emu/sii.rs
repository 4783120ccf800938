//! The SII EEPROM image (ETG.2010) of the emulated drive, and the SII interface registers
//! 0x0500–0x050F through which a master reads it (ETG.1000.4 §6.4).
//!
//! Image: the fixed header words 0x00–0x3F (station alias, checksum, identity, the
//! standard mailbox: receive 0x1000/128 bytes, send 0x1080/128 bytes, protocols: CoE)
//! and the categories Strings (10), General (30), FMMU (40), SyncManager (41), TxPDO (50),
//! RxPDO (51), End (0xFFFF). The PDO categories give the default mapping; a CoE master
//! (ethercrab) reads the mapping over SDO instead.

use super::pdo::{Mapping, DEFAULT_RX, DEFAULT_TX};

/// SII category types (ETG.2010 Table 3; ethercrab's `CategoryType`).
pub mod category {
    pub const STRINGS: u16 = 10;
    pub const GENERAL: u16 = 30;
    pub const FMMU: u16 = 40;
    pub const SYNC_MANAGER: u16 = 41;
    pub const TXPDO: u16 = 50;
    pub const RXPDO: u16 = 51;
    pub const END: u16 = 0xFFFF;
}

/// Identity (object 0x1018 and SII words 0x08–0x0F). The vendor ID is none that the
/// EtherCAT Technology Group assigned: 0 marks a development device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub vendor_id: u32,
    pub product_code: u32,
    pub revision: u32,
    pub serial: u32,
}

pub const IDENTITY: Identity = Identity { vendor_id: 0, product_code: 0x5D1A_0402, revision: 1, serial: 1 };
pub const DEVICE_NAME: &str = "smiarc CiA 402 drive (emulated)";

/// Sync managers: (start, length, control byte, type) of SM0–SM3 (ETG.2010 Table 12:
/// 1 = mailbox out, 2 = mailbox in, 3 = process data outputs, 4 = inputs).
pub const MBX_OUT: (u16, u16) = (0x1000, 128);
pub const MBX_IN: (u16, u16) = (0x1080, 128);
pub const PD_OUT_START: u16 = 0x1100;
pub const PD_IN_START: u16 = 0x1180;
pub const SYNC_MANAGERS: [(u16, u16, u8, u8); 4] = [
    (MBX_OUT.0, MBX_OUT.1, 0x26, 1),
    (MBX_IN.0, MBX_IN.1, 0x22, 2),
    (PD_OUT_START, 0, 0x64, 3),
    (PD_IN_START, 0, 0x20, 4),
];

fn push_category(img: &mut Vec<u8>, ty: u16, mut data: Vec<u8>) {
    if data.len() % 2 == 1 {
        data.push(0);
    }
    img.extend_from_slice(&ty.to_le_bytes());
    img.extend_from_slice(&((data.len() / 2) as u16).to_le_bytes());
    img.extend_from_slice(&data);
}

/// CRC-8 of the first 14 bytes (poly 0x07, init 0xFF), SII word 7.
pub fn header_crc(b: &[u8]) -> u8 {
    let mut crc = 0xFFu8;
    for &x in b {
        crc ^= x;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x07 } else { crc << 1 };
        }
    }
    crc
}

fn pdo_category(index: u16, sm: u8, m: &Mapping) -> Vec<u8> {
    let mut d = index.to_le_bytes().to_vec();
    d.extend_from_slice(&[m.len() as u8, sm, 0, 0, 0, 0]);
    for e in m.entries() {
        d.extend_from_slice(&e.index.to_le_bytes());
        d.extend_from_slice(&[e.sub, 0, e.data_type, e.bits, 0, 0]);
    }
    d
}

/// The EEPROM image, bytes (little-endian words).
pub fn image() -> Vec<u8> {
    let mut img = vec![0u8; 0x80];
    let id = IDENTITY;
    for (w, v) in [(0x08, id.vendor_id), (0x0A, id.product_code), (0x0C, id.revision), (0x0E, id.serial)] {
        img[w * 2..w * 2 + 4].copy_from_slice(&v.to_le_bytes());
    }
    for (w, v) in [(0x18, MBX_OUT.0), (0x19, MBX_OUT.1), (0x1A, MBX_IN.0), (0x1B, MBX_IN.1), (0x1C, 0x0004)] {
        img[w * 2..w * 2 + 2].copy_from_slice(&v.to_le_bytes());
    }
    // size: 2 kbit − 1 → 1 kbit units (ETG.2010: (size in kbit) − 1); version 1
    img[0x3E * 2..0x3E * 2 + 2].copy_from_slice(&1u16.to_le_bytes());
    img[0x3F * 2..0x3F * 2 + 2].copy_from_slice(&1u16.to_le_bytes());
    let crc = header_crc(&img[0..14]);
    img[14] = crc;
    // strings: 1 = name, 2 = group
    let mut s = vec![2u8];
    for t in [DEVICE_NAME, "Drives"] {
        s.push(t.len() as u8);
        s.extend_from_slice(t.as_bytes());
    }
    push_category(&mut img, category::STRINGS, s);
    // general: group 2, image 0, order 1, name 1, reserved, CoE details (SDO, PDO assign,
    // PDO config), FoE 0, EoE 0, SoE 0, DS402 channels 1, sysman 0, flags 0, EBUS current
    // 0, group 0, reserved, ports (port 0 EBUS), physical memory address 0, 12 reserved
    let mut g = vec![2, 0, 1, 1, 0, 0x01 | 0x04 | 0x08, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0x03, 0x00, 0, 0];
    g.resize(32, 0);
    push_category(&mut img, category::GENERAL, g);
    // FMMU usage: 1 = outputs, 2 = inputs, 3 = SM status
    push_category(&mut img, category::FMMU, vec![1, 2, 3, 0]);
    let mut sm = vec![];
    for (start, len, control, ty) in SYNC_MANAGERS {
        sm.extend_from_slice(&start.to_le_bytes());
        sm.extend_from_slice(&len.to_le_bytes());
        sm.extend_from_slice(&[control, 0, 0x01, ty]);
    }
    push_category(&mut img, category::SYNC_MANAGER, sm);
    push_category(&mut img, category::TXPDO, pdo_category(0x1A00, 3, &DEFAULT_TX));
    push_category(&mut img, category::RXPDO, pdo_category(0x1600, 2, &DEFAULT_RX));
    img.extend_from_slice(&category::END.to_le_bytes());
    img.extend_from_slice(&[0, 0]);
    img
}

/// The SII interface's control word bits (0x0502).
mod ctl {
    pub const READ_8_BYTES: u16 = 0x0040;
    pub const READ: u16 = 0x0100;
    pub const WRITE: u16 = 0x0200;
    pub const RELOAD: u16 = 0x0400;
    pub const COMMAND_ERROR: u16 = 0x2000;
}

/// The EEPROM behind the SII interface.
pub struct Sii {
    pub image: Vec<u8>,
    pub reads: u64,
}

impl Default for Sii {
    fn default() -> Self {
        Sii { image: image(), reads: 0 }
    }
}

impl Sii {
    /// A master wrote the control register: execute the command at once (the interface
    /// is never busy). Returns the new control value and the 8 data bytes, or `None`
    /// when the write carried no command.
    pub fn command(&mut self, control: u16, word_address: u32) -> Option<(u16, [u8; 8])> {
        let mut data = [0u8; 8];
        if control & ctl::READ != 0 {
            let a = word_address as usize * 2;
            for (i, d) in data.iter_mut().enumerate() {
                *d = self.image.get(a + i).copied().unwrap_or(0xFF);
            }
            self.reads += 1;
            return Some((ctl::READ_8_BYTES, data));
        }
        if control & (ctl::WRITE | ctl::RELOAD) != 0 {
            // the image is not writable here (no station alias programming)
            return Some((ctl::READ_8_BYTES | ctl::COMMAND_ERROR, data));
        }
        None
    }
}

/// The categories of an image: (type, word offset of the data, length in words).
pub fn categories(img: &[u8]) -> Vec<(u16, usize, usize)> {
    let mut out = vec![];
    let mut w = 0x40;
    while w * 2 + 4 <= img.len() {
        let ty = u16::from_le_bytes([img[w * 2], img[w * 2 + 1]]);
        let len = u16::from_le_bytes([img[w * 2 + 2], img[w * 2 + 3]]) as usize;
        out.push((ty, w + 2, len));
        if ty == category::END {
            break;
        }
        w += 2 + len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_image_has_its_categories_in_order_and_a_valid_header_crc() {
        let img = image();
        let types: Vec<u16> = categories(&img).iter().map(|c| c.0).collect();
        assert_eq!(types, [10, 30, 40, 41, 50, 51, 0xFFFF]);
        assert_eq!(img[14], header_crc(&img[0..14]));
        // a Beckhoff EL2828's header and checksum (ethercrab's EEPROM dump test: 0xE2)
        assert_eq!(header_crc(&[0x04, 0x01, 0, 0, 0, 0, 0xFF, 0, 0, 0, 0, 0, 0, 0]), 0xE2);
        let mut s = Sii::default();
        let (c, d) = s.command(0x0100, 0x0008).unwrap();
        assert_eq!(c & 0x0040, 0x0040);
        assert_eq!(u32::from_le_bytes([d[0], d[1], d[2], d[3]]), IDENTITY.vendor_id);
        assert_eq!(u32::from_le_bytes([d[4], d[5], d[6], d[7]]), IDENTITY.product_code);
    }
}
