//! A raw Ethernet (AF_PACKET) socket on one interface for EtherCAT frames (EtherType
//! 0x88A4), used by both ends: the bridge's master (ethercrab's frames go through it) and
//! the emulated drive. Needs CAP_NET_RAW. The socket does not see the frames it sends
//! itself (PACKET_IGNORE_OUTGOING), so a master reads only what came back.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};

const ETH_P_ETHERCAT: u16 = 0x88A4;
/// Linux ≥ 4.20.
const PACKET_IGNORE_OUTGOING: libc::c_int = 23;

pub struct RawSocket {
    fd: OwnedFd,
    pub iface: String,
}

fn last() -> io::Error {
    io::Error::last_os_error()
}

impl RawSocket {
    /// Opens and binds the socket to `iface`.
    pub fn open(iface: &str) -> io::Result<RawSocket> {
        let name = std::ffi::CString::new(iface).map_err(|_| io::Error::other("interface name with a NUL byte"))?;
        // SAFETY: plain libc calls with valid arguments; the fd is owned right after.
        let ifindex = unsafe { libc::if_nametoindex(name.as_ptr()) } as i32;
        if ifindex == 0 {
            return Err(io::Error::new(io::ErrorKind::NotFound, format!("no network interface {iface}")));
        }
        let proto = ETH_P_ETHERCAT.to_be() as i32;
        let fd = unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW | libc::SOCK_CLOEXEC, proto) };
        if fd < 0 {
            let e = last();
            return Err(io::Error::new(e.kind(), format!("raw socket on {iface}: {e} (CAP_NET_RAW is needed)")));
        }
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        let mut sll: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        sll.sll_family = libc::AF_PACKET as u16;
        sll.sll_protocol = ETH_P_ETHERCAT.to_be();
        sll.sll_ifindex = ifindex;
        let r = unsafe {
            libc::bind(
                fd.as_raw_fd(),
                (&sll as *const libc::sockaddr_ll).cast(),
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        };
        if r < 0 {
            return Err(io::Error::new(last().kind(), format!("bind to {iface}: {}", last())));
        }
        let one: libc::c_int = 1;
        // best effort: an older kernel shows our own frames too (the master and the
        // emulator both tell them by the source address)
        unsafe {
            libc::setsockopt(
                fd.as_raw_fd(),
                libc::SOL_PACKET,
                PACKET_IGNORE_OUTGOING,
                (&one as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as u32,
            );
        }
        Ok(RawSocket { fd, iface: iface.into() })
    }

    /// Sends one frame.
    pub fn send(&self, frame: &[u8]) -> io::Result<()> {
        // SAFETY: valid buffer of the given length.
        let n = unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
        if n < 0 {
            return Err(last());
        }
        Ok(())
    }

    /// Receives one frame, waiting at most `timeout_ns` (0: only what is there).
    pub fn recv(&self, buf: &mut [u8], timeout_ns: u64) -> io::Result<Option<usize>> {
        loop {
            // SAFETY: valid buffer; MSG_DONTWAIT never blocks.
            let n = unsafe { libc::recv(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len(), libc::MSG_DONTWAIT) };
            if n >= 0 {
                return Ok(Some(n as usize));
            }
            let e = last();
            if e.kind() != io::ErrorKind::WouldBlock {
                return if e.kind() == io::ErrorKind::Interrupted { Ok(None) } else { Err(e) };
            }
            if timeout_ns == 0 || !self.wait_readable(timeout_ns)? {
                return Ok(None);
            }
        }
    }

    /// Waits (ppoll, ns resolution) until a frame is there; false on timeout.
    fn wait_readable(&self, timeout_ns: u64) -> io::Result<bool> {
        let mut p = libc::pollfd { fd: self.fd.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        let ts = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as i64,
            tv_nsec: (timeout_ns % 1_000_000_000) as i64,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let r = unsafe { libc::ppoll(&mut p, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let e = last();
            return if e.kind() == io::ErrorKind::Interrupted { Ok(false) } else { Err(e) };
        }
        Ok(r > 0)
    }

    /// Brings the interface down or up (SIOCSIFFLAGS; CAP_NET_ADMIN): the emulator's
    /// injected link loss.
    pub fn set_link(&self, up: bool) -> io::Result<()> {
        let mut ifr: libc::ifreq = unsafe { std::mem::zeroed() };
        for (i, b) in self.iface.bytes().take(libc::IFNAMSIZ - 1).enumerate() {
            ifr.ifr_name[i] = b as libc::c_char;
        }
        // SAFETY: a valid ifreq for the ioctls; the union member read is the flags.
        unsafe {
            if libc::ioctl(self.fd.as_raw_fd(), libc::SIOCGIFFLAGS, &mut ifr) < 0 {
                return Err(last());
            }
            let f = ifr.ifr_ifru.ifru_flags;
            ifr.ifr_ifru.ifru_flags = if up { f | libc::IFF_UP as i16 } else { f & !(libc::IFF_UP as i16) };
            if libc::ioctl(self.fd.as_raw_fd(), libc::SIOCSIFFLAGS, &ifr) < 0 {
                return Err(last());
            }
        }
        Ok(())
    }
}
