//! The process data the bridge maps on the drive (CiA 402 cyclic synchronous torque),
//! written by SDO in PRE-OP (0x1C12/0x1C13 assignment, 0x1600/0x1A00 mapping), and its
//! byte layout: the master's own encoding of its outputs and decoding of the inputs, from
//! the same entry list it writes (not from the drive's code).

use crate::image::TxImage;

/// (index, sub-index, bits) of a mapped object.
pub type Entry = (u16, u8, u8);

/// The mapping variants the bridge can configure (docs/drive-bridge.md: what drives use).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PdoVariant {
    /// RxPDO 0x6040, 0x6071; TxPDO 0x6041, 0x603F, 0x6061, 0x6064, 0x606C, 0x6077 (the
    /// mode 0x6060 by SDO only).
    #[default]
    Cst,
    /// As `cst`, with the mode of operation 0x6060 in the RxPDO too (drives with a fixed
    /// multi-mode PDO).
    CstMode,
}

pub const TX: [Entry; 6] =
    [(0x6041, 0, 16), (0x603F, 0, 16), (0x6061, 0, 8), (0x6064, 0, 32), (0x606C, 0, 32), (0x6077, 0, 16)];
const RX_CST: [Entry; 2] = [(0x6040, 0, 16), (0x6071, 0, 16)];
const RX_CST_MODE: [Entry; 3] = [(0x6040, 0, 16), (0x6071, 0, 16), (0x6060, 0, 8)];

impl PdoVariant {
    pub fn rx(self) -> &'static [Entry] {
        match self {
            PdoVariant::Cst => &RX_CST,
            PdoVariant::CstMode => &RX_CST_MODE,
        }
    }
    pub fn tx(self) -> &'static [Entry] {
        &TX
    }
    pub fn name(self) -> &'static str {
        match self {
            PdoVariant::Cst => "cst",
            PdoVariant::CstMode => "cst-mode",
        }
    }
}

/// A mapping entry's 0x1600/0x1A00 value.
pub fn entry_value(e: Entry) -> u32 {
    (e.0 as u32) << 16 | (e.1 as u32) << 8 | e.2 as u32
}

/// Bytes of a mapping.
pub fn bytes(m: &[Entry]) -> usize {
    m.iter().map(|e| e.2 as usize).sum::<usize>().div_ceil(8)
}

fn put(b: &mut [u8], o: usize, n: usize, v: u32) {
    for k in 0..n {
        if let Some(x) = b.get_mut(o + k) {
            *x = (v >> (8 * k)) as u8;
        }
    }
}

fn get(b: &[u8], o: usize, n: usize) -> u32 {
    (0..n).fold(0, |v, k| v | (b.get(o + k).copied().unwrap_or(0) as u32) << (8 * k))
}

/// The outputs of one cycle into the PDI.
pub fn encode_outputs(m: &[Entry], controlword: u16, torque: i16, mode: i8, b: &mut [u8]) {
    let mut o = 0;
    for &(index, _, bits) in m {
        let n = bits as usize / 8;
        let v = match index {
            0x6040 => controlword as u32,
            0x6071 => torque as u16 as u32,
            0x6060 => mode as u8 as u32,
            _ => 0,
        };
        put(b, o, n, v);
        o += n;
    }
}

/// The inputs of one cycle from the PDI (the cycle counter and cycle time are the
/// link's).
pub fn decode_inputs(m: &[Entry], b: &[u8]) -> TxImage {
    let mut t = TxImage::default();
    let mut o = 0;
    for &(index, _, bits) in m {
        let n = bits as usize / 8;
        let v = get(b, o, n);
        match index {
            0x6041 => t.statusword = v as u16,
            0x603F => t.error_code = v as u16,
            0x6061 => t.mode_display = v as u8 as i8,
            0x6064 => t.position = v as i32,
            0x606C => t.velocity = v as i32,
            0x6077 => t.torque_actual = v as u16 as i16,
            _ => {}
        }
        o += n;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layouts_are_packed_in_mapping_order() {
        assert_eq!(bytes(PdoVariant::Cst.rx()), 4);
        assert_eq!(bytes(PdoVariant::CstMode.rx()), 5);
        assert_eq!(bytes(&TX), 2 + 2 + 1 + 4 + 4 + 2);
        assert_eq!(entry_value((0x6064, 0, 32)), 0x6064_0020);
        let mut b = [0u8; 5];
        encode_outputs(PdoVariant::CstMode.rx(), 0x000F, -1000, 10, &mut b);
        assert_eq!(b, [0x0F, 0, 0x18, 0xFC, 10]);
        let mut i = [0u8; 15];
        i[0..2].copy_from_slice(&0x0637u16.to_le_bytes());
        i[2..4].copy_from_slice(&0x2310u16.to_le_bytes());
        i[4] = 10;
        i[5..9].copy_from_slice(&(-7i32).to_le_bytes());
        i[9..13].copy_from_slice(&123i32.to_le_bytes());
        i[13..15].copy_from_slice(&(-2i16).to_le_bytes());
        let t = decode_inputs(&TX, &i);
        assert_eq!((t.statusword, t.error_code, t.mode_display), (0x0637, 0x2310, 10));
        assert_eq!((t.position, t.velocity, t.torque_actual), (-7, 123, -2));
    }
}
