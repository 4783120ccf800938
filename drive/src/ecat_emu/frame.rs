//! The EtherCAT frame and datagram codec (ETG.1000.4 §5.3–5.4): an Ethernet II frame of
//! EtherType 0x88A4, a 2-byte EtherCAT header (length: 11 bits, type: 4 bits, 1 = DL PDUs),
//! then datagrams, each a 10-byte header (command, index, 4-byte address, length: 11
//! bits with the circulating bit 14 and the more-follows bit 15, IRQ), its data and a
//! 2-byte working counter. Everything little-endian.
//!
//! The emulator processes a frame in place, as an ESC does on the fly: [`for_each_datagram`]
//! hands each datagram's header fields and its mutable data, and writes back the address
//! (auto-increment addressing increments it) and the working counter.

/// EtherType of EtherCAT frames.
pub const ETHERTYPE: u16 = 0x88A4;
/// Ethernet II header: destination, source, EtherType.
pub const ETH_HEADER_LEN: usize = 14;
/// EtherCAT frame header.
pub const ECAT_HEADER_LEN: usize = 2;
/// Datagram header: command, index, address (4), length/flags (2), IRQ (2).
pub const DATAGRAM_HEADER_LEN: usize = 10;
/// Working counter after each datagram's data.
pub const WKC_LEN: usize = 2;
/// The frame type of DL PDUs (datagrams) in the EtherCAT header.
pub const TYPE_DL_PDU: u8 = 1;
const LEN_MASK: u16 = 0x07FF;
const MORE_FOLLOWS: u16 = 0x8000;

/// Datagram commands (ETG.1000.4 Table 21).
pub mod cmd {
    pub const NOP: u8 = 0;
    pub const APRD: u8 = 1;
    pub const APWR: u8 = 2;
    pub const APRW: u8 = 3;
    pub const FPRD: u8 = 4;
    pub const FPWR: u8 = 5;
    pub const FPRW: u8 = 6;
    pub const BRD: u8 = 7;
    pub const BWR: u8 = 8;
    pub const BRW: u8 = 9;
    pub const LRD: u8 = 10;
    pub const LWR: u8 = 11;
    pub const LRW: u8 = 12;
    pub const ARMW: u8 = 13;
    pub const FRMW: u8 = 14;
}

/// Why a frame is not processed (an ESC would pass it on untouched or drop it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    TooShort(usize),
    NotEtherCat(u16),
    NotDlPdu(u8),
    /// A datagram's length runs past the frame (offset of its header).
    Truncated(usize),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::TooShort(n) => write!(f, "frame of {n} bytes is too short"),
            FrameError::NotEtherCat(t) => write!(f, "EtherType 0x{t:04X} is not EtherCAT"),
            FrameError::NotDlPdu(t) => write!(f, "EtherCAT frame type {t} is not DL PDU"),
            FrameError::Truncated(o) => write!(f, "datagram at byte {o} runs past the frame"),
        }
    }
}

/// One datagram as the device sees it while the frame passes.
pub struct Datagram<'a> {
    pub command: u8,
    pub index: u8,
    /// ADP (position or station address) in the low 16 bits, ADO (register) in the high
    /// 16 bits; for logical commands the 32-bit logical address.
    pub address: u32,
    pub data: &'a mut [u8],
    pub wkc: u16,
}

impl Datagram<'_> {
    /// The position / station address (ADP).
    pub fn adp(&self) -> u16 {
        self.address as u16
    }
    /// The register address (ADO).
    pub fn ado(&self) -> u16 {
        (self.address >> 16) as u16
    }
    pub fn set_adp(&mut self, adp: u16) {
        self.address = (self.address & 0xFFFF_0000) | adp as u32;
    }
}

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}

/// The EtherCAT payload's range in an Ethernet frame (after the EtherCAT header), checked.
pub fn payload_range(frame: &[u8]) -> Result<std::ops::Range<usize>, FrameError> {
    if frame.len() < ETH_HEADER_LEN + ECAT_HEADER_LEN {
        return Err(FrameError::TooShort(frame.len()));
    }
    let et = u16::from_be_bytes([frame[12], frame[13]]);
    if et != ETHERTYPE {
        return Err(FrameError::NotEtherCat(et));
    }
    let h = u16_at(frame, ETH_HEADER_LEN);
    let ty = (h >> 12) as u8;
    if ty != TYPE_DL_PDU {
        return Err(FrameError::NotDlPdu(ty));
    }
    let start = ETH_HEADER_LEN + ECAT_HEADER_LEN;
    let len = (h & LEN_MASK) as usize;
    if start + len > frame.len() {
        return Err(FrameError::Truncated(start));
    }
    Ok(start..start + len)
}

/// Calls `f` for each datagram of the frame, in order, and writes back each one's
/// address and working counter. Returns the number of datagrams.
pub fn for_each_datagram(frame: &mut [u8], mut f: impl FnMut(&mut Datagram)) -> Result<usize, FrameError> {
    let range = payload_range(frame)?;
    let end = range.end;
    let mut o = range.start;
    let mut n = 0;
    loop {
        if o + DATAGRAM_HEADER_LEN + WKC_LEN > end {
            return Err(FrameError::Truncated(o));
        }
        let lf = u16_at(frame, o + 6);
        let len = (lf & LEN_MASK) as usize;
        let data_at = o + DATAGRAM_HEADER_LEN;
        let wkc_at = data_at + len;
        if wkc_at + WKC_LEN > end {
            return Err(FrameError::Truncated(o));
        }
        let (head, rest) = frame.split_at_mut(data_at);
        let (data, tail) = rest.split_at_mut(len);
        let mut d = Datagram {
            command: head[o],
            index: head[o + 1],
            address: u32::from_le_bytes([head[o + 2], head[o + 3], head[o + 4], head[o + 5]]),
            data,
            wkc: u16_at(tail, 0),
        };
        f(&mut d);
        head[o + 2..o + 6].copy_from_slice(&d.address.to_le_bytes());
        tail[0..2].copy_from_slice(&d.wkc.to_le_bytes());
        n += 1;
        if lf & MORE_FOLLOWS == 0 {
            return Ok(n);
        }
        o = wkc_at + WKC_LEN;
    }
}

/// The frame as a one-device segment returns it: the source address's U/L bit set (the
/// first device sets it on the way back, which is how a master tells its own frames from
/// the returned ones), the destination unchanged.
pub fn mark_returned(frame: &mut [u8]) {
    if frame.len() > 6 {
        frame[6] |= 0x02;
    }
}

/// Builds a frame of datagrams (for tests and tools): `(command, index, address, data)`.
pub fn build(datagrams: &[(u8, u8, u32, &[u8])]) -> Vec<u8> {
    let mut f = vec![0xFF; 6];
    f.extend_from_slice(&[0x10; 6]);
    f.extend_from_slice(&ETHERTYPE.to_be_bytes());
    let body: usize = datagrams.iter().map(|d| DATAGRAM_HEADER_LEN + d.3.len() + WKC_LEN).sum();
    f.extend_from_slice(&((body as u16) | ((TYPE_DL_PDU as u16) << 12)).to_le_bytes());
    for (i, (c, idx, a, data)) in datagrams.iter().enumerate() {
        f.push(*c);
        f.push(*idx);
        f.extend_from_slice(&a.to_le_bytes());
        let more = if i + 1 < datagrams.len() { MORE_FOLLOWS } else { 0 };
        f.extend_from_slice(&((data.len() as u16) | more).to_le_bytes());
        f.extend_from_slice(&[0, 0]);
        f.extend_from_slice(data);
        f.extend_from_slice(&[0, 0]);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datagrams_are_walked_in_order_and_their_counters_written_back() {
        let mut f = build(&[(cmd::BRD, 1, 0x0000_0000, &[0, 0]), (cmd::FPWR, 2, 0x0120_1000, &[4, 0])]);
        let mut seen = vec![];
        let n = for_each_datagram(&mut f, |d| {
            seen.push((d.command, d.index, d.adp(), d.ado(), d.data.to_vec()));
            d.wkc += 1;
            d.set_adp(d.adp().wrapping_add(1));
        })
        .unwrap();
        assert_eq!(n, 2);
        assert_eq!(seen[0], (cmd::BRD, 1, 0, 0, vec![0, 0]));
        assert_eq!(seen[1], (cmd::FPWR, 2, 0x1000, 0x0120, vec![4, 0]));
        // first datagram's WKC (after its 2 data bytes) and incremented ADP
        let o = ETH_HEADER_LEN + ECAT_HEADER_LEN;
        assert_eq!(u16_at(&f, o + 2), 1);
        assert_eq!(u16_at(&f, o + DATAGRAM_HEADER_LEN + 2), 1);
    }

    #[test]
    fn bad_frames_are_refused() {
        let mut f = build(&[(cmd::BRD, 1, 0, &[0, 0])]);
        f[12] = 0x08;
        assert_eq!(for_each_datagram(&mut f.clone(), |_| {}), Err(FrameError::NotEtherCat(0x08A4)));
        let mut g = build(&[(cmd::BRD, 1, 0, &[0; 4])]);
        g.truncate(g.len() - 3);
        assert!(for_each_datagram(&mut g, |_| {}).is_err());
        assert_eq!(for_each_datagram(&mut [0u8; 10], |_| {}), Err(FrameError::TooShort(10)));
    }
}
