//! PDO mappings (CiA 301 §7.5.2.35/36: 0x1600 RxPDO, 0x1A00 TxPDO; entry = index << 16 |
//! sub-index << 8 | bit length) and the process image they give: which CiA 402 objects
//! sit where in the sync manager 2 (outputs) and 3 (inputs) buffers.

/// CiA 301 data type codes of the mappable objects.
pub mod data_type {
    pub const INTEGER8: u8 = 0x02;
    pub const INTEGER16: u8 = 0x03;
    pub const INTEGER32: u8 = 0x04;
    pub const UNSIGNED16: u8 = 0x06;
}

/// Mapping capacity per PDO.
pub const MAX_ENTRIES: usize = 8;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Entry {
    pub index: u16,
    pub sub: u8,
    pub bits: u8,
    pub data_type: u8,
}

impl Entry {
    /// The entry's value in 0x1600/0x1A00.
    pub fn encode(&self) -> u32 {
        (self.index as u32) << 16 | (self.sub as u32) << 8 | self.bits as u32
    }
}

/// Direction of a PDO (as the drive sees it: Rx = the master's outputs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dir {
    Rx,
    Tx,
}

/// The objects the emulated drive maps, and their size and type.
pub fn mappable(index: u16, sub: u8, dir: Dir) -> Option<Entry> {
    use data_type::*;
    let (bits, data_type) = match (dir, index, sub) {
        (Dir::Rx, 0x6040, 0) => (16, UNSIGNED16), // controlword
        (Dir::Rx, 0x6060, 0) => (8, INTEGER8),    // modes of operation
        (Dir::Rx, 0x6071, 0) => (16, INTEGER16),  // target torque
        (Dir::Tx, 0x6041, 0) => (16, UNSIGNED16), // statusword
        (Dir::Tx, 0x603F, 0) => (16, UNSIGNED16), // error code
        (Dir::Tx, 0x6061, 0) => (8, INTEGER8),    // modes of operation display
        (Dir::Tx, 0x6064, 0) => (32, INTEGER32),  // position actual value
        (Dir::Tx, 0x606C, 0) => (32, INTEGER32),  // velocity actual value
        (Dir::Tx, 0x6077, 0) => (16, INTEGER16),  // torque actual value
        _ => return None,
    };
    Some(Entry { index, sub, bits, data_type })
}

/// A PDO's mapping (fixed capacity: no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mapping {
    entries: [Entry; MAX_ENTRIES],
    n: usize,
}

const fn e(index: u16, bits: u8, data_type: u8) -> Entry {
    Entry { index, sub: 0, bits, data_type }
}

const fn pad(list: [Entry; 5], n: usize) -> Mapping {
    let mut entries = [Entry { index: 0, sub: 0, bits: 0, data_type: 0 }; MAX_ENTRIES];
    let mut i = 0;
    while i < n {
        entries[i] = list[i];
        i += 1;
    }
    Mapping { entries, n }
}

const Z: Entry = Entry { index: 0, sub: 0, bits: 0, data_type: 0 };

/// The drive's power-on RxPDO 0x1600: controlword, target torque, mode of operation.
pub const DEFAULT_RX: Mapping = pad(
    [
        e(0x6040, 16, data_type::UNSIGNED16),
        e(0x6071, 16, data_type::INTEGER16),
        e(0x6060, 8, data_type::INTEGER8),
        Z,
        Z,
    ],
    3,
);
/// The drive's power-on TxPDO 0x1A00: statusword, position, velocity, torque, mode display
/// (no error code: a master that wants 0x603F cyclically maps it).
pub const DEFAULT_TX: Mapping = pad(
    [
        e(0x6041, 16, data_type::UNSIGNED16),
        e(0x6064, 32, data_type::INTEGER32),
        e(0x606C, 32, data_type::INTEGER32),
        e(0x6077, 16, data_type::INTEGER16),
        e(0x6061, 8, data_type::INTEGER8),
    ],
    5,
);

impl Mapping {
    pub const EMPTY: Mapping = Mapping { entries: [Z; MAX_ENTRIES], n: 0 };

    pub fn len(&self) -> usize {
        self.n
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    pub fn entries(&self) -> &[Entry] {
        &self.entries[..self.n]
    }
    /// Sub-index i (1-based) of the mapping object.
    pub fn get(&self, i: u8) -> Option<Entry> {
        (1..=self.n).contains(&(i as usize)).then(|| self.entries[i as usize - 1])
    }
    /// Sets entry i (1-based, ≤ MAX_ENTRIES) from its 0x1600/0x1A00 value.
    pub fn set(&mut self, i: u8, value: u32, dir: Dir) -> Result<(), Abort> {
        let i = i as usize;
        if !(1..=MAX_ENTRIES).contains(&i) {
            return Err(Abort::SubIndex);
        }
        let (index, sub, bits) = ((value >> 16) as u16, (value >> 8) as u8, value as u8);
        let m = mappable(index, sub, dir).ok_or(Abort::NotMappable)?;
        if m.bits != bits {
            return Err(Abort::NotMappable);
        }
        self.entries[i - 1] = m;
        Ok(())
    }
    /// Sets the number of entries (sub-index 0); every entry up to it must be set.
    pub fn set_len(&mut self, n: u8) -> Result<(), Abort> {
        let n = n as usize;
        if n > MAX_ENTRIES || self.entries[..n].iter().any(|e| e.bits == 0) {
            return Err(Abort::ValueRange);
        }
        self.n = n;
        Ok(())
    }
    pub fn bits(&self) -> usize {
        self.entries().iter().map(|e| e.bits as usize).sum()
    }
    /// (byte offset, entry) of each entry in the image (entries are byte-aligned here).
    pub fn layout(&self) -> impl Iterator<Item = (usize, Entry)> + '_ {
        let mut off = 0;
        self.entries().iter().map(move |e| {
            let o = off;
            off += e.bits as usize / 8;
            (o, *e)
        })
    }
}

/// SDO abort reasons the mappings give (the codes are in `coe`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Abort {
    SubIndex,
    NotMappable,
    ValueRange,
}

/// The master's outputs (RxPDO) as the drive takes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Outputs {
    pub controlword: u16,
    /// `None` when 0x6060 is not mapped (the SDO value applies).
    pub mode: Option<i8>,
    pub target_torque: i16,
}

/// The drive's inputs (TxPDO).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Inputs {
    pub statusword: u16,
    pub error_code: u16,
    pub mode_display: i8,
    pub position: i32,
    pub velocity: i32,
    pub torque_actual: i16,
}

fn le(b: &[u8], o: usize, n: usize) -> u32 {
    let mut v = 0u32;
    for i in 0..n {
        v |= (b.get(o + i).copied().unwrap_or(0) as u32) << (8 * i);
    }
    v
}

/// Decodes the outputs from the SM2 buffer by the RxPDO mapping.
pub fn decode_outputs(m: &Mapping, b: &[u8]) -> Outputs {
    let mut o = Outputs::default();
    for (off, e) in m.layout() {
        let v = le(b, off, e.bits as usize / 8);
        match e.index {
            0x6040 => o.controlword = v as u16,
            0x6060 => o.mode = Some(v as u8 as i8),
            0x6071 => o.target_torque = v as u16 as i16,
            _ => {}
        }
    }
    o
}

/// Encodes the inputs into the SM3 buffer by the TxPDO mapping.
pub fn encode_inputs(m: &Mapping, i: &Inputs, b: &mut [u8]) {
    for (off, e) in m.layout() {
        let v: u32 = match e.index {
            0x6041 => i.statusword as u32,
            0x603F => i.error_code as u32,
            0x6061 => i.mode_display as u8 as u32,
            0x6064 => i.position as u32,
            0x606C => i.velocity as u32,
            0x6077 => i.torque_actual as u16 as u32,
            _ => 0,
        };
        for k in 0..e.bits as usize / 8 {
            if let Some(x) = b.get_mut(off + k) {
                *x = (v >> (8 * k)) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mapping_gives_the_image_layout_and_refuses_what_cannot_be_mapped() {
        let mut m = Mapping::EMPTY;
        m.set(1, 0x6041_0010, Dir::Tx).unwrap();
        m.set(2, 0x6064_0020, Dir::Tx).unwrap();
        m.set(3, 0x6077_0010, Dir::Tx).unwrap();
        m.set_len(3).unwrap();
        assert_eq!(m.bits(), 64);
        assert_eq!(m.get(2).unwrap().encode(), 0x6064_0020);
        assert_eq!(m.set(4, 0x6071_0010, Dir::Tx), Err(Abort::NotMappable), "an output is no input");
        assert_eq!(m.set(4, 0x6064_0010, Dir::Tx), Err(Abort::NotMappable), "wrong size");
        assert_eq!(m.set_len(5), Err(Abort::ValueRange), "entries 4, 5 unset");
        let inp = Inputs { statusword: 0x0637, position: -5, torque_actual: -2, ..Default::default() };
        let mut b = [0u8; 8];
        encode_inputs(&m, &inp, &mut b);
        assert_eq!(b, [0x37, 0x06, 0xFB, 0xFF, 0xFF, 0xFF, 0xFE, 0xFF]);
        let out = decode_outputs(&DEFAULT_RX, &[0x0F, 0, 0x18, 0xFC, 10]);
        assert_eq!(out, Outputs { controlword: 0x0F, mode: Some(10), target_torque: -1000 });
        assert_eq!(DEFAULT_TX.bits(), 16 + 32 + 32 + 16 + 8);
    }
}
