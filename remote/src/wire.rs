//! What crosses the network: each Zenoh payload is one envelope, a 32-byte head and
//! `count` messages of one kind, each the message's own `#[repr(C)]` bytes (the layout of
//! `contract::messages`, so both hosts must share byte order and the contract's version:
//! the head carries the message size, and an envelope whose size does not match is
//! rejected, never misread).
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | magic `SMZ1` |
//! | 4..8 | kind ([`Kind`]) |
//! | 8..12 | size of one message, bytes |
//! | 12..16 | count |
//! | 16..24 | envelope sequence number (per sender and kind, from 1, +1 per envelope) |
//! | 24..32 | the sender's run id |

use smiarc_contract::health::StackHealth;
use smiarc_contract::messages::{Bounds, PlantSample, ProcessStatus, RunControl};

pub const MAGIC: [u8; 4] = *b"SMZ1";
pub const HEAD: usize = 32;

/// The kinds of envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Kind {
    Samples = 1,
    Bounds = 2,
    Status = 3,
    Control = 4,
    Health = 5,
}

/// A message that crosses the network as its own bytes.
///
/// # Safety
/// The type is `#[repr(C)]`, `Copy`, has no padding (every byte of a value is
/// initialised) and every bit pattern of its size is a valid value (integers, floats and
/// arrays of them only). `the_layouts_have_no_padding` checks the first for each type.
pub unsafe trait Pod: Copy {
    const KIND: Kind;
}

// SAFETY (all five): repr(C) structs of u64/u32/f64/u8 fields and arrays of them, laid out
// without padding (checked in the tests below).
unsafe impl Pod for PlantSample {
    const KIND: Kind = Kind::Samples;
}
unsafe impl Pod for Bounds {
    const KIND: Kind = Kind::Bounds;
}
unsafe impl Pod for ProcessStatus {
    const KIND: Kind = Kind::Status;
}
unsafe impl Pod for RunControl {
    const KIND: Kind = Kind::Control;
}
unsafe impl Pod for StackHealth {
    const KIND: Kind = Kind::Health;
}

/// The head of a decoded envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Head {
    pub kind: u32,
    pub size: u32,
    pub count: u32,
    pub seq: u64,
    pub run_id: u64,
}

/// Why an envelope was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    Short,
    Magic,
    /// Another kind than the key expression carries.
    Kind(u32),
    /// The message size differs: another contract version or byte layout.
    Size {
        got: u32,
        want: u32,
    },
    Length,
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WireError::Short => f.write_str("shorter than the envelope head"),
            WireError::Magic => f.write_str("not a smiarc envelope (magic)"),
            WireError::Kind(k) => write!(f, "unexpected kind {k}"),
            WireError::Size { got, want } => {
                write!(f, "message size {got} bytes, this build's is {want} (another contract version?)")
            }
            WireError::Length => f.write_str("length does not match the count"),
        }
    }
}

/// Starts an envelope of `T` in `out` (cleared); push messages with [`push`], then
/// [`finish`] writes the count.
pub fn begin<T: Pod>(out: &mut Vec<u8>, seq: u64, run_id: u64) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&(T::KIND as u32).to_le_bytes());
    out.extend_from_slice(&(std::mem::size_of::<T>() as u32).to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&run_id.to_le_bytes());
}

/// Appends one message's bytes.
pub fn push<T: Pod>(out: &mut Vec<u8>, v: &T) {
    // SAFETY: T: Pod has no padding, so all size_of::<T>() bytes of *v are initialised.
    let bytes = unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) };
    out.extend_from_slice(bytes);
}

/// Writes the count into the head (call once all messages are pushed).
pub fn finish<T: Pod>(out: &mut [u8]) {
    let n = ((out.len() - HEAD) / std::mem::size_of::<T>()) as u32;
    out[12..16].copy_from_slice(&n.to_le_bytes());
}

/// One message in an envelope of its own.
pub fn single<T: Pod>(v: &T, seq: u64, run_id: u64) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEAD + std::mem::size_of::<T>());
    begin::<T>(&mut out, seq, run_id);
    push(&mut out, v);
    finish::<T>(&mut out);
    out
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

/// Checks an envelope of `T` and returns its head.
pub fn head<T: Pod>(b: &[u8]) -> Result<Head, WireError> {
    if b.len() < HEAD {
        return Err(WireError::Short);
    }
    if b[0..4] != MAGIC {
        return Err(WireError::Magic);
    }
    let h = Head {
        kind: u32_at(b, 4),
        size: u32_at(b, 8),
        count: u32_at(b, 12),
        seq: u64_at(b, 16),
        run_id: u64_at(b, 24),
    };
    if h.kind != T::KIND as u32 {
        return Err(WireError::Kind(h.kind));
    }
    let want = std::mem::size_of::<T>() as u32;
    if h.size != want {
        return Err(WireError::Size { got: h.size, want });
    }
    if b.len() != HEAD + h.count as usize * want as usize {
        return Err(WireError::Length);
    }
    Ok(h)
}

/// The `i`-th message of a checked envelope (`i < head.count`).
pub fn item<T: Pod>(b: &[u8], i: usize) -> T {
    let n = std::mem::size_of::<T>();
    let s = &b[HEAD + i * n..HEAD + (i + 1) * n];
    // SAFETY: s holds size_of::<T>() bytes; every bit pattern is a valid T (T: Pod);
    // read_unaligned since the payload has no alignment guarantee.
    unsafe { std::ptr::read_unaligned(s.as_ptr().cast::<T>()) }
}

/// All messages of an envelope of `T`.
pub fn decode<T: Pod>(b: &[u8]) -> Result<(Head, Vec<T>), WireError> {
    let h = head::<T>(b)?;
    Ok((h, (0..h.count as usize).map(|i| item(b, i)).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use smiarc_contract::health::{LatencyWindow, RoleHealth, HEALTH_ROLES, NAME_BYTES};
    use smiarc_contract::messages::{Header, MAX_ORDER, MAX_PARAMS};
    use std::mem::size_of;

    #[test]
    fn the_layouts_have_no_padding() {
        let hdr = 3 * 8;
        assert_eq!(size_of::<Header>(), hdr);
        assert_eq!(size_of::<PlantSample>(), hdr + 8 + 8 + 8 * MAX_ORDER + 8 + 4 + 4);
        assert_eq!(size_of::<Bounds>(), hdr + 8 + 8 + 4 * 4 + 4 * 8 * MAX_PARAMS + 5 * 8 + 8);
        assert_eq!(size_of::<ProcessStatus>(), hdr + 4 + 4 + 8 + 8);
        assert_eq!(size_of::<RunControl>(), hdr + 4 + 4 + 8);
        assert_eq!(size_of::<RoleHealth>(), 4 + 4 + 8 + 8);
        assert_eq!(size_of::<LatencyWindow>(), 5 * 8);
        let health = hdr + 4 * 8 + 2 * 8 + 2 * 4 + HEALTH_ROLES * 24 + 8 * 8 + 2 * 40 + 3 * 8;
        assert_eq!(size_of::<StackHealth>(), health + 8 * 8 * MAX_PARAMS + 2 * NAME_BYTES * MAX_PARAMS);
    }

    fn sample(k: u64) -> PlantSample {
        PlantSample {
            header: Header { seq: k + 1, stamp_ns: 1000 + k, run_id: 7 },
            k,
            t: k as f64 * 1e-4,
            xbar: [k as f64; MAX_ORDER],
            u_applied: -1.5,
            order: 2,
            status: 4,
        }
    }

    #[test]
    fn a_batch_round_trips_in_order() {
        let mut b = vec![];
        begin::<PlantSample>(&mut b, 9, 7);
        for k in 0..50 {
            push(&mut b, &sample(k));
        }
        finish::<PlantSample>(&mut b);
        let (h, v) = decode::<PlantSample>(&b).unwrap();
        assert_eq!((h.seq, h.run_id, h.count), (9, 7, 50));
        assert_eq!(v.len(), 50);
        for (k, s) in v.iter().enumerate() {
            assert_eq!(*s, sample(k as u64));
        }
    }

    #[test]
    fn bad_envelopes_are_rejected_with_the_reason() {
        let good = single(&sample(3), 1, 7);
        assert_eq!(decode::<PlantSample>(&good).unwrap().1[0], sample(3));
        assert_eq!(head::<PlantSample>(&good[..10]), Err(WireError::Short));
        let mut m = good.clone();
        m[0] = b'X';
        assert_eq!(head::<PlantSample>(&m), Err(WireError::Magic));
        assert_eq!(head::<Bounds>(&good), Err(WireError::Kind(Kind::Samples as u32)));
        let mut s = good.clone();
        s[8] = s[8].wrapping_add(8);
        assert!(matches!(head::<PlantSample>(&s), Err(WireError::Size { .. })));
        let mut l = good.clone();
        l.push(0);
        assert_eq!(head::<PlantSample>(&l), Err(WireError::Length));
    }
}
