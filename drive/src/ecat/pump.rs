//! Driving ethercrab without an executor: its frames go out through a [`FrameIo`] (the
//! raw socket, or an in-process emulator in tests) from the caller's own thread, using
//! ethercrab's public driver interface (`PduTx::next_sendable_frame`, `PduRx::receive_frame`,
//! the one its io_uring and XDP drivers use), and a future is polled with a no-op waker
//! between frames. No task, no extra thread for the frames: the bridge's period thread
//! sends the cycle's frame and takes its answer itself. (ethercrab's timeouts are
//! `async_io` timers: async-io runs its timer thread; it is idle but for the timers.)

use ethercrab::{PduRx, PduTx, ReceiveAction};
use smiarc_ipc::clock::now_ns;
use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Poll, Waker};

/// Where frames go and come from.
pub trait FrameIo {
    fn send(&mut self, frame: &[u8]) -> std::io::Result<()>;
    /// One received frame into `buf`, waiting at most `timeout_ns`.
    fn recv(&mut self, buf: &mut [u8], timeout_ns: u64) -> std::io::Result<Option<usize>>;
}

impl FrameIo for super::raw_socket::RawSocket {
    fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        super::raw_socket::RawSocket::send(self, frame)
    }
    fn recv(&mut self, buf: &mut [u8], timeout_ns: u64) -> std::io::Result<Option<usize>> {
        super::raw_socket::RawSocket::recv(self, buf, timeout_ns)
    }
}

/// Frames counted by the pump.
#[derive(Debug, Clone, Copy, Default)]
pub struct PumpCounts {
    pub frames_sent: u64,
    pub send_errors: u64,
    pub frames_received: u64,
    /// Frames that came back but matched no frame in flight (late: its future was given up).
    pub frames_unmatched: u64,
}

/// The frame side of ethercrab's PDU loop.
pub struct Pump {
    pub tx: PduTx<'static>,
    pub rx: PduRx<'static>,
    pub io: Box<dyn FrameIo>,
    buf: Vec<u8>,
    pub counts: PumpCounts,
}

impl Pump {
    pub fn new(tx: PduTx<'static>, rx: PduRx<'static>, io: Box<dyn FrameIo>) -> Self {
        Pump { tx, rx, io, buf: vec![0; 1600], counts: PumpCounts::default() }
    }

    /// Sends every frame ethercrab has ready; the time the last one went out.
    pub fn send_ready(&mut self) -> Option<u64> {
        let mut at = None;
        while let Some(f) = self.tx.next_sendable_frame() {
            let io = &mut self.io;
            let r = f.send_blocking(|d| match io.send(d) {
                Ok(()) => Ok(d.len()),
                Err(_) => Err(ethercrab::error::Error::SendFrame),
            });
            match r {
                Ok(_) => {
                    self.counts.frames_sent += 1;
                    at = Some(now_ns());
                }
                Err(_) => self.counts.send_errors += 1,
            }
        }
        at
    }

    /// Receives (at most `timeout_ns`) and hands frames to ethercrab; true when one was
    /// taken.
    pub fn receive(&mut self, timeout_ns: u64) -> bool {
        let mut took = false;
        let mut wait = timeout_ns;
        while let Ok(Some(n)) = self.io.recv(&mut self.buf, wait) {
            self.counts.frames_received += 1;
            match self.rx.receive_frame(&self.buf[..n]) {
                Ok(ReceiveAction::Processed) => took = true,
                Ok(ReceiveAction::Ignored) => {}
                Err(_) => self.counts.frames_unmatched += 1,
            }
            wait = 0;
        }
        took
    }
}

/// Polls once with a no-op waker.
pub fn poll_once<F: Future + ?Sized>(f: Pin<&mut F>) -> Poll<F::Output> {
    f.poll(&mut Context::from_waker(Waker::noop()))
}

/// Runs a (set-up) future to its end, or gives up at `deadline_ns` (None).
pub fn block_on<F: Future>(pump: &mut Pump, f: F, deadline_ns: u64) -> Option<F::Output> {
    let mut f = std::pin::pin!(f);
    loop {
        if let Poll::Ready(v) = poll_once(f.as_mut()) {
            return Some(v);
        }
        pump.send_ready();
        if now_ns() > deadline_ns {
            return None;
        }
        // short waits: the future may be pending on a timer, not on a frame
        pump.receive(200_000);
    }
}
