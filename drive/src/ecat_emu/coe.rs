//! The mailbox (ETG.1000.4 §5.6: 6-byte header: length, address, channel/priority, type
//! and counter) and CoE SDO services on it (ETG.1000.6 §5.6.2: 2-byte CoE header with the
//! service in bits 12–15, then the CiA 301 SDO: command specifier, index, sub-index, 4
//! data bytes). The drive serves expedited and normal (≤ one mailbox) uploads and
//! downloads; anything else is aborted with "command specifier not valid".

use super::od::{abort, Od};

pub const MAILBOX_HEADER_LEN: usize = 6;
/// Mailbox type CoE.
pub const TYPE_COE: u8 = 3;
/// CoE services (ETG.1000.6 Table 29).
pub const SERVICE_SDO_REQUEST: u8 = 2;
pub const SERVICE_SDO_RESPONSE: u8 = 3;

/// Client (master) command specifiers, bits 5–7 of the SDO's first byte.
const CCS_DOWNLOAD: u8 = 1;
const CCS_UPLOAD: u8 = 2;
const SDO_EXPEDITED: u8 = 0x02;
const SDO_SIZE_INDICATED: u8 = 0x01;
const SDO_COMPLETE_ACCESS: u8 = 0x10;
/// Offset of the SDO in a mailbox message: mailbox header, CoE header.
const SDO_AT: usize = MAILBOX_HEADER_LEN + 2;

/// What the mailbox did with one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handled {
    /// Answered (the response is in the buffer given).
    Answered,
    /// Not a CoE SDO request: not answered (counted).
    Ignored,
}

fn u16_at(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}

/// The mailbox server: counts and the response counter (1..=7, as ETG.1000.4 wants).
#[derive(Debug, Default)]
pub struct Mailbox {
    counter: u8,
    pub requests: u64,
    pub ignored: u64,
}

impl Mailbox {
    /// Handles one message written to the receive mailbox; writes the response (a whole
    /// mailbox: zero-padded to `resp.len()`).
    pub fn handle(&mut self, od: &mut Od, req: &[u8], resp: &mut [u8]) -> Handled {
        self.requests += 1;
        if req.len() < SDO_AT + 8 || resp.len() < SDO_AT + 8 {
            self.ignored += 1;
            return Handled::Ignored;
        }
        let len = u16_at(req, 0) as usize;
        let ty = req[5] & 0x0F;
        let service = (u16_at(req, MAILBOX_HEADER_LEN) >> 12) as u8;
        if ty != TYPE_COE || service != SERVICE_SDO_REQUEST || len < 10 || MAILBOX_HEADER_LEN + len > req.len() {
            self.ignored += 1;
            return Handled::Ignored;
        }
        let sdo = &req[SDO_AT..MAILBOX_HEADER_LEN + len];
        let (cmd, index, sub) = (sdo[0], u16_at(sdo, 1), sdo[3]);
        resp.fill(0);
        let answer = if cmd & SDO_COMPLETE_ACCESS != 0 {
            od.aborts += 1;
            Err(abort::UNSUPPORTED_ACCESS)
        } else {
            match cmd >> 5 {
                CCS_DOWNLOAD => {
                    download_data(sdo).and_then(|d| od.download(index, sub, d)).map(|_| (0x60u8, 0u32, 0usize))
                }
                CCS_UPLOAD => od
                    .upload(index, sub)
                    .map(|(v, n)| (0x40 | SDO_EXPEDITED | SDO_SIZE_INDICATED | (((4 - n) as u8) << 2), v, n)),
                _ => {
                    od.aborts += 1;
                    Err(abort::COMMAND_SPECIFIER)
                }
            }
        };
        let (scs, value) = match answer {
            Ok((scs, v, _)) => (scs, v),
            Err(code) => (0x80, code),
        };
        self.counter = if self.counter >= 7 { 1 } else { self.counter + 1 };
        resp[0..2].copy_from_slice(&10u16.to_le_bytes());
        resp[5] = TYPE_COE | (self.counter << 4);
        resp[MAILBOX_HEADER_LEN..SDO_AT].copy_from_slice(&((SERVICE_SDO_RESPONSE as u16) << 12).to_le_bytes());
        resp[SDO_AT] = scs;
        resp[SDO_AT + 1..SDO_AT + 3].copy_from_slice(&index.to_le_bytes());
        resp[SDO_AT + 3] = sub;
        resp[SDO_AT + 4..SDO_AT + 8].copy_from_slice(&value.to_le_bytes());
        Handled::Answered
    }
}

/// The data of a download request: expedited (1–4 bytes in the request) or normal (the
/// size in the 4 data bytes, the data after them, within this one message).
fn download_data(sdo: &[u8]) -> Result<&[u8], u32> {
    let cmd = sdo[0];
    if cmd & SDO_EXPEDITED != 0 {
        let n = if cmd & SDO_SIZE_INDICATED != 0 { 4 - ((cmd >> 2) & 3) as usize } else { 4 };
        return Ok(&sdo[4..4 + n]);
    }
    let n = u32::from_le_bytes([sdo[4], sdo[5], sdo[6], sdo[7]]) as usize;
    sdo.get(8..8 + n).ok_or(abort::LENGTH)
}

/// Builds an SDO request message (mailbox header, CoE header, SDO), for tests and tools.
pub fn request(cmd: u8, index: u16, sub: u8, data: [u8; 4]) -> [u8; 16] {
    let mut m = [0u8; 16];
    m[0..2].copy_from_slice(&10u16.to_le_bytes());
    m[5] = TYPE_COE | (1 << 4);
    m[6..8].copy_from_slice(&((SERVICE_SDO_REQUEST as u16) << 12).to_le_bytes());
    m[8] = cmd;
    m[9..11].copy_from_slice(&index.to_le_bytes());
    m[11] = sub;
    m[12..16].copy_from_slice(&data);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle_time::CycleTime;

    #[test]
    fn expedited_uploads_and_downloads_and_aborts_follow_cia_301() {
        let mut od = Od::new(CycleTime { value: 1, index: -3 });
        let mut mb = Mailbox::default();
        let mut resp = [0u8; 128];
        // upload 0x6502 (4 bytes): 0x43, value
        assert_eq!(mb.handle(&mut od, &request(0x40, 0x6502, 0, [0; 4]), &mut resp), Handled::Answered);
        assert_eq!(resp[5] & 0x0F, TYPE_COE);
        assert_eq!(u16::from_le_bytes([resp[6], resp[7]]) >> 12, 3);
        assert_eq!(resp[8], 0x43);
        assert_eq!(u32::from_le_bytes([resp[12], resp[13], resp[14], resp[15]]), 1 << 9);
        // upload a u8 (0x6060): 0x4F
        mb.handle(&mut od, &request(0x40, 0x6060, 0, [0; 4]), &mut resp);
        assert_eq!((resp[8], resp[12]), (0x4F, 10));
        // expedited download of 1 byte: 0x2F → 0x60
        mb.handle(&mut od, &request(0x2F, 0x6060, 0, [8, 0, 0, 0]), &mut resp);
        assert_eq!(resp[8], 0x60);
        assert_eq!(od.mode, 8);
        // abort: 0x80 with the code
        mb.handle(&mut od, &request(0x40, 0x1234, 0, [0; 4]), &mut resp);
        assert_eq!(resp[8], 0x80);
        assert_eq!(u32::from_le_bytes([resp[12], resp[13], resp[14], resp[15]]), abort::NO_OBJECT);
        assert_eq!(&resp[9..12], &[0x34, 0x12, 0]);
        // not CoE: ignored
        let mut eoe = request(0x40, 0x6060, 0, [0; 4]);
        eoe[5] = 2;
        assert_eq!(mb.handle(&mut od, &eoe, &mut resp), Handled::Ignored);
    }
}
