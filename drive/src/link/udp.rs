//! The UDP transport: the image of `crate::image` in one datagram each way (to
//! `drive-emu`, or to a gateway that speaks it).

use super::{Recv, Transport};
use crate::image::{RxImage, TxImage};
use smiarc_ipc::shell::ShellError;
use std::net::UdpSocket;
use std::os::fd::AsRawFd;

pub struct Udp {
    sock: UdpSocket,
    buf: [u8; 64],
}

impl Udp {
    pub fn open(bind: &str, drive: &str) -> Result<Self, ShellError> {
        let sock = UdpSocket::bind(bind).map_err(|e| ShellError::Device(format!("cannot bind {bind}: {e}")))?;
        sock.connect(drive).map_err(|e| ShellError::Device(format!("cannot reach the drive at {drive}: {e}")))?;
        Ok(Udp { sock, buf: [0; 64] })
    }

    fn decode(&self, n: usize) -> Recv {
        match TxImage::decode(&self.buf[..n]) {
            Ok(tx) => Recv::Answer(tx),
            Err(_) => Recv::Invalid,
        }
    }
}

impl Transport for Udp {
    fn send(&mut self, img: &RxImage) -> bool {
        // a send error (e.g. ICMP unreachable reported on a connected socket) is a lost cycle
        self.sock.send(&img.encode()).is_ok()
    }

    fn recv(&mut self, timeout_ns: u64) -> Recv {
        // SAFETY: valid buffer of the given length; MSG_DONTWAIT never blocks.
        let n = unsafe {
            libc::recv(self.sock.as_raw_fd(), self.buf.as_mut_ptr().cast(), self.buf.len(), libc::MSG_DONTWAIT)
        };
        if n >= 0 {
            return self.decode(n as usize);
        }
        if timeout_ns == 0 {
            return Recv::Nothing; // EAGAIN, or e.g. ECONNREFUSED: nothing listens (yet)
        }
        let _ = self.sock.set_read_timeout(Some(std::time::Duration::from_nanos(timeout_ns.max(1_000))));
        let mut b = [0u8; 64];
        match self.sock.recv(&mut b) {
            Ok(n) => {
                self.buf[..n.min(64)].copy_from_slice(&b[..n.min(64)]);
                self.decode(n.min(64))
            }
            Err(_) => Recv::Nothing,
        }
    }
}
