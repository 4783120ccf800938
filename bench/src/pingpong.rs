//! The transport cases of the latency benchmark: ping-pong round trips between a "plant"
//! side on core 0 (the ping, which timestamps) and a "controller" side on core 1 (the pong),
//! with the stack's message types: an 88-byte `PlantSample` out, a 48-byte `Command` back
//! (docs/plant-contract.md says 96 bytes for `PlantSample`; `size_of` gives 88).
//!
//! * iceoryx2 (`iceoryx2-raw`): two processes, publish/subscribe with the stack's own
//!   service settings and port code (`smiarc_ipc::ports`: loan + write + send, receive and
//!   copy out), both sides spinning on `receive()`. Variants for the analysis: paced at
//!   10 kHz like the plant, `send_copy`, small buffers, a second (idle) subscriber, a
//!   smaller iceoryx2 `subscriber_expired_connection_buffer`.
//! * `uds`: two processes, a Unix stream socket, blocking reads.
//! * `crossbeam`: two threads of one process, bounded(1) channels, blocking `recv`.
//! * `cacheline`: two threads bouncing a counter in one cache line (acquire/release, spin).
//!
//! The ping records `now_ns()` after the reply minus `now_ns()` before the request
//! (CLOCK_MONOTONIC, as the plant does), after a warm-up. Every wait is bounded.

use crate::error::BenchError;
use crate::hist::{new_hist, record};
use hdrhistogram::Histogram;
use smiarc_contract::messages::{Command, Header, PlantSample};
use smiarc_ipc::clock::{nap, now_ns, sleep_until};
use smiarc_ipc::domain::{self, Domain};
use smiarc_ipc::ports::{open_pubsub, publisher, recv, send, subscriber, Sizing};
use smiarc_ipc::{rt, signals, IpcError};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::Child;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The ping's core (the plant's side in the stack).
pub const PING_CORE: usize = 0;
/// The pong's core (the controller's: the last core).
pub const PONG_CORE: usize = 1;
/// Request and reply sizes: the stack's messages.
pub const REQUEST_BYTES: usize = std::mem::size_of::<PlantSample>();
pub const REPLY_BYTES: usize = std::mem::size_of::<Command>();
const _: () = assert!(REQUEST_BYTES == 88 && REPLY_BYTES == 48);

/// Sample index that tells a pong to exit.
pub const STOP_K: u64 = u64::MAX;
/// Sample index of the connection handshake.
pub const HELLO_K: u64 = u64::MAX - 1;
/// The longest any side waits for the other.
pub const PEER_TIMEOUT_NS: u64 = 10_000_000_000;

/// How many round trips: `warmup` unrecorded, then `n` recorded.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub warmup: usize,
    pub n: usize,
}

/// Options of the iceoryx2 ping-pong (the defaults are `iceoryx2-raw`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IoxVariant {
    /// Publish each request at the next multiple of this period (ns), as the plant does
    /// (absolute sleep to 60 µs before, then spin).
    pub pace_ns: Option<u64>,
    /// Paced, but spinning through the whole period instead of sleeping to 60 µs before.
    pub pace_spin_all: bool,
    /// `publisher.send_copy(v)` instead of loan + write + send.
    pub copy: bool,
    /// Subscriber buffer of both services (default: the stack's: 0.5 s of samples, 16).
    pub buffer: Option<usize>,
    /// A second subscriber on the request service (the identifier's place), drained
    /// between round trips.
    pub second_subscriber: bool,
    /// iceoryx2's `defaults.publish_subscribe.subscriber_expired_connection_buffer`: every
    /// `receive()` scans that many slots plus `max_publishers`. `None`: iceoryx2's own
    /// default (128), which makes the raw ping-pong the naive one; the stack's domain sets
    /// [`smiarc_ipc::domain::EXPIRED_CONNECTION_BUFFER`] (4).
    pub expired_buffer: Option<usize>,
}

impl IoxVariant {
    pub fn args(&self) -> Vec<String> {
        let mut v = vec![];
        if self.copy {
            v.push("--copy".to_string());
        }
        if let Some(b) = self.buffer {
            v.extend(["--buffer".to_string(), b.to_string()]);
        }
        if let Some(b) = self.expired_buffer {
            v.extend(["--expired-buffer".to_string(), b.to_string()]);
        }
        v
    }
}

/// iceoryx2's default `subscriber_expired_connection_buffer` (its config.rs).
pub const ICEORYX2_DEFAULT_EXPIRED_BUFFER: usize = 128;

/// The stack's domain for `prefix` (`smiarc_ipc::Domain::open`) with the
/// `subscriber_expired_connection_buffer` given (`None`: iceoryx2's default, 128).
pub fn open_domain(prefix: &str, node: &str, expired_buffer: Option<usize>) -> Result<Domain, BenchError> {
    let b = expired_buffer.unwrap_or(ICEORYX2_DEFAULT_EXPIRED_BUFFER);
    use iceoryx2::prelude::*;
    let mut config = domain::config(prefix)?;
    config.defaults.publish_subscribe.subscriber_expired_connection_buffer = b;
    let cleaned_at_open = domain::cleanup_dead_nodes(&config).unwrap_or_default();
    let name = NodeName::new(node).map_err(|e| IpcError::name("node name", node, e))?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::Node { node: node.into(), prefix: prefix.into(), detail: format!("{e:?}") })?;
    signals::install();
    Ok(Domain {
        prefix: prefix.to_string(),
        names: smiarc_contract::services::ServiceNames::new(prefix),
        config,
        node,
        cleaned_at_open,
    })
}

/// The stack's buffer sizes at 10 kHz (the paper scenario).
pub fn stack_sizing() -> Sizing {
    let sc = smiarc_contract::load_scenario("paper", &[]).expect("the embedded paper scenario is valid");
    Sizing::for_scenario(&sc)
}

/// The CPU set of the calling thread.
fn thread_affinity() -> Option<libc::cpu_set_t> {
    // SAFETY: a zeroed cpu_set_t is valid; sched_getaffinity writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        (libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0).then_some(set)
    }
}

fn set_thread_affinity(set: &libc::cpu_set_t) {
    // SAFETY: a valid cpu_set_t of the right size.
    unsafe {
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set);
    }
}

/// Runs `f` with the calling thread pinned to `core`, then restores its CPU set.
pub fn on_core<R>(core: usize, f: impl FnOnce() -> R) -> R {
    let before = thread_affinity();
    rt::pin_to_core(core);
    let r = f();
    if let Some(b) = before {
        set_thread_affinity(&b);
    }
    r
}

/// Lets the calling thread run on every core again (after `run_stack`, which restricts
/// its caller to the launcher's cores).
pub fn allow_all_cores() {
    rt::restrict_to_cores(&rt::all_cores());
}

/// A child process of this executable in a pong role; killed if still running on drop.
pub struct RoleChild(Option<Child>);

impl RoleChild {
    /// Starts `<this exe> pong <args>`, stdout silenced, SIGTERM if this process dies
    /// ([`smiarc_ipc::launch::spawn`], as the stack's launcher starts its children).
    pub fn spawn(args: &[String]) -> Result<RoleChild, BenchError> {
        let exe = std::env::current_exe().map_err(BenchError::io("cannot find this executable"))?;
        let mut words = vec!["pong".to_string()];
        words.extend(args.iter().cloned());
        let child = smiarc_ipc::launch::spawn(&exe, &words, smiarc_ipc::launch::Output::Quiet)?;
        Ok(RoleChild(Some(child)))
    }

    fn exited(&mut self) -> bool {
        self.0.as_mut().is_none_or(|c| matches!(c.try_wait(), Ok(Some(_))))
    }

    /// Waits up to `timeout` for the child to exit, then kills it. Its exit code.
    pub fn finish(mut self, timeout: Duration) -> Option<i32> {
        smiarc_ipc::launch::reap_one(self.0.as_mut()?, timeout)
    }
}

impl Drop for RoleChild {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn request(k: u64, stamp_ns: u64) -> PlantSample {
    PlantSample {
        header: Header { seq: k.wrapping_add(1), stamp_ns, run_id: 1 },
        k,
        t: 0.0,
        xbar: [0.0; 4],
        u_applied: 0.0,
        order: 2,
        status: 0,
    }
}

fn reply(s: &PlantSample, seq: u64) -> Command {
    Command {
        header: Header { seq, stamp_ns: s.header.stamp_ns, run_id: 1 },
        sample_k: s.k,
        u: 0.0,
        status: 0,
        _reserved: 0,
    }
}

// ---------------------------------------------------------------- iceoryx2

fn iox_services(
    d: &Domain,
    prefix: &str,
    v: &IoxVariant,
) -> Result<(smiarc_ipc::ports::Factory<PlantSample>, smiarc_ipc::ports::Factory<Command>, usize, usize), BenchError> {
    let s = stack_sizing();
    let (rb, cb) = match v.buffer {
        Some(b) => (b, b),
        None => (s.stream, s.command),
    };
    let req = open_pubsub::<PlantSample>(d, &format!("{prefix}/ping"), rb, 0)?;
    let rep = open_pubsub::<Command>(d, &format!("{prefix}/pong"), cb, 0)?;
    Ok((req, rep, rb, cb))
}

#[inline]
fn iox_send<T: std::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend + 'static>(
    p: &smiarc_ipc::ports::Pub<T>,
    v: T,
    copy: bool,
) -> Option<usize> {
    if copy {
        p.send_copy(v).ok()
    } else {
        send(p, v)
    }
}

/// The iceoryx2 ping-pong: this thread pings from [`PING_CORE`], a child process pongs
/// from [`PONG_CORE`]. `prefix` must be unused (an isolated iceoryx2 domain).
pub fn iox_case(prefix: &str, plan: Plan, v: IoxVariant) -> Result<Histogram<u64>, BenchError> {
    let r = iox_case_inner(prefix, plan, v);
    let _ = domain::remove_leftovers(prefix);
    r
}

fn iox_case_inner(prefix: &str, plan: Plan, v: IoxVariant) -> Result<Histogram<u64>, BenchError> {
    let d = open_domain(prefix, "ping", v.expired_buffer)?;
    let (req_f, rep_f, rb, cb) = iox_services(&d, prefix, &v)?;
    let publ = publisher(&req_f)?;
    let sub = subscriber(&rep_f, cb)?;
    let idle = if v.second_subscriber { Some(subscriber(&req_f, rb)?) } else { None };
    let mut args = vec!["iox".to_string(), "--prefix".into(), prefix.into(), "--core".into(), PONG_CORE.to_string()];
    args.extend(v.args());
    let mut child = RoleChild::spawn(&args)?;

    // handshake: HELLO every ms until the pong answers one
    let until = now_ns() + PEER_TIMEOUT_NS;
    'hello: loop {
        let _ = iox_send(&publ, request(HELLO_K, now_ns()), v.copy);
        nap(1_000_000);
        while let Ok(Some(c)) = recv(&sub) {
            if c.sample_k == HELLO_K {
                break 'hello;
            }
        }
        if child.exited() {
            return Err("the iceoryx2 pong exited during the handshake".into());
        }
        if now_ns() > until {
            return Err("the iceoryx2 pong did not answer within 10 s".into());
        }
    }
    nap(20_000_000);
    while let Ok(Some(_)) = recv(&sub) {}
    if let Some(s) = &idle {
        while let Ok(Some(_)) = recv(s) {}
    }

    let h = on_core(PING_CORE, || -> Result<Histogram<u64>, BenchError> {
        let mut h = new_hist();
        let spin_ns = if v.pace_spin_all { u64::MAX } else { 60_000 };
        let t_start = now_ns() + 1_000_000;
        for i in 0..plan.warmup + plan.n {
            let k = i as u64;
            if let Some(p) = v.pace_ns {
                sleep_until(t_start + k * p, spin_ns);
            }
            let t0 = now_ns();
            if iox_send(&publ, request(k, t0), v.copy).is_none() {
                return Err(format!("iceoryx2 send failed at round trip {i}").into());
            }
            let mut spins = 0u32;
            loop {
                match recv(&sub) {
                    Ok(Some(c)) if c.sample_k == k => break,
                    Ok(_) => {}
                    Err(_) => return Err(format!("iceoryx2 receive failed at round trip {i}").into()),
                }
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(1 << 16) && now_ns() - t0 > PEER_TIMEOUT_NS {
                    return Err(format!("no reply from the iceoryx2 pong within 10 s (round trip {i})").into());
                }
                std::hint::spin_loop();
            }
            let t1 = now_ns();
            if i >= plan.warmup {
                record(&mut h, t1 - t0);
            }
            if let Some(s) = &idle {
                if i % 256 == 255 {
                    while let Ok(Some(_)) = recv(s) {}
                }
            }
        }
        Ok(h)
    });
    let _ = iox_send(&publ, request(STOP_K, now_ns()), v.copy);
    let code = child.finish(Duration::from_secs(5));
    let h = h?;
    if code != Some(0) {
        return Err(format!("the iceoryx2 pong ended with {code:?}").into());
    }
    Ok(h)
}

/// The iceoryx2 pong (a child process): answers every request until STOP, or until no
/// request came for 10 s.
pub fn iox_pong(prefix: &str, core: usize, v: IoxVariant) -> Result<(), BenchError> {
    rt::pin_to_core(core);
    let d = open_domain(prefix, "pong", v.expired_buffer)?;
    let (req_f, rep_f, rb, _) = iox_services(&d, prefix, &v)?;
    let sub = subscriber(&req_f, rb)?;
    let publ = publisher(&rep_f)?;
    let mut last = now_ns();
    let mut seq = 0u64;
    let mut spins = 0u32;
    loop {
        match recv(&sub) {
            Ok(Some(s)) => {
                if s.k == STOP_K {
                    return Ok(());
                }
                seq += 1;
                let _ = iox_send(&publ, reply(&s, seq), v.copy);
                last = now_ns();
            }
            Ok(None) => {
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(1 << 14) {
                    if signals::stop_requested() {
                        return Ok(());
                    }
                    if now_ns() - last > PEER_TIMEOUT_NS {
                        return Err("no request for 10 s".into());
                    }
                }
                std::hint::spin_loop();
            }
            Err(_) => return Err("receive failed".into()),
        }
    }
}

// ---------------------------------------------------------------- Unix domain socket

fn encode_k(buf: &mut [u8], k: u64) {
    buf[24..32].copy_from_slice(&k.to_le_bytes());
}

fn decode_k(buf: &[u8]) -> u64 {
    u64::from_le_bytes(buf[24..32].try_into().expect("8 bytes"))
}

/// The Unix-socket ping-pong: this thread pings from [`PING_CORE`] over a stream socket
/// at `path`, a child process pongs from [`PONG_CORE`]; both block in read.
pub fn uds_case(path: &str, plan: Plan) -> Result<Histogram<u64>, BenchError> {
    let _ = std::fs::remove_file(path);
    let r = uds_case_inner(path, plan);
    let _ = std::fs::remove_file(path);
    r
}

fn uds_case_inner(path: &str, plan: Plan) -> Result<Histogram<u64>, BenchError> {
    let listener = UnixListener::bind(path).map_err(BenchError::io(format!("cannot bind {path}")))?;
    listener.set_nonblocking(true).map_err(BenchError::io("socket set-up"))?;
    let mut child =
        RoleChild::spawn(&["uds".into(), "--path".into(), path.into(), "--core".into(), PONG_CORE.to_string()])?;
    let until = now_ns() + PEER_TIMEOUT_NS;
    let mut stream = loop {
        match listener.accept() {
            Ok((s, _)) => break s,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if child.exited() {
                    return Err("the socket pong exited before connecting".into());
                }
                if now_ns() > until {
                    return Err("the socket pong did not connect within 10 s".into());
                }
                nap(1_000_000);
            }
            Err(e) => return Err(format!("accept: {e}").into()),
        }
    };
    stream.set_nonblocking(false).map_err(BenchError::io("socket set-up"))?;
    stream.set_read_timeout(Some(Duration::from_secs(10))).map_err(BenchError::io("socket set-up"))?;
    let h = on_core(PING_CORE, || -> Result<Histogram<u64>, BenchError> {
        let mut h = new_hist();
        let mut out = [0u8; REQUEST_BYTES];
        let mut back = [0u8; REPLY_BYTES];
        for i in 0..plan.warmup + plan.n {
            let k = i as u64;
            let t0 = now_ns();
            encode_k(&mut out, k);
            stream.write_all(&out).map_err(BenchError::io("socket write"))?;
            stream.read_exact(&mut back).map_err(BenchError::io(format!("socket read (round trip {i})")))?;
            let t1 = now_ns();
            if decode_k(&back) != k {
                return Err(format!("socket reply out of order at round trip {i}").into());
            }
            if i >= plan.warmup {
                record(&mut h, t1 - t0);
            }
        }
        Ok(h)
    });
    let mut stop = [0u8; REQUEST_BYTES];
    encode_k(&mut stop, STOP_K);
    let _ = stream.write_all(&stop);
    let code = child.finish(Duration::from_secs(5));
    let h = h?;
    if code != Some(0) {
        return Err(format!("the socket pong ended with {code:?}").into());
    }
    Ok(h)
}

/// The Unix-socket pong (a child process).
pub fn uds_pong(path: &str, core: usize) -> Result<(), BenchError> {
    rt::pin_to_core(core);
    let until = now_ns() + PEER_TIMEOUT_NS;
    let mut s = loop {
        match UnixStream::connect(path) {
            Ok(s) => break s,
            Err(e) if now_ns() > until => return Err(format!("cannot connect to {path}: {e}").into()),
            Err(_) => nap(1_000_000),
        }
    };
    s.set_read_timeout(Some(Duration::from_secs(10))).map_err(BenchError::io("socket set-up"))?;
    let mut buf = [0u8; REQUEST_BYTES];
    let mut back = [0u8; REPLY_BYTES];
    loop {
        s.read_exact(&mut buf).map_err(BenchError::io("socket read"))?;
        let k = decode_k(&buf);
        if k == STOP_K {
            return Ok(());
        }
        encode_k(&mut back, k);
        s.write_all(&back).map_err(BenchError::io("socket write"))?;
    }
}

// ---------------------------------------------------------------- threads

/// Two threads pinned to [`PING_CORE`] and [`PONG_CORE`], bounded(1) crossbeam channels
/// carrying the stack's message types, blocking `recv` on both sides.
pub fn crossbeam_case(plan: Plan) -> Result<Histogram<u64>, BenchError> {
    let (tx_s, rx_s) = crossbeam_channel::bounded::<PlantSample>(1);
    let (tx_c, rx_c) = crossbeam_channel::bounded::<Command>(1);
    let pong = std::thread::spawn(move || {
        rt::pin_to_core(PONG_CORE);
        let mut seq = 0;
        while let Ok(s) = rx_s.recv_timeout(Duration::from_nanos(PEER_TIMEOUT_NS)) {
            if s.k == STOP_K {
                break;
            }
            seq += 1;
            if tx_c.send(reply(&s, seq)).is_err() {
                break;
            }
        }
    });
    let ping = std::thread::spawn(move || -> Result<Histogram<u64>, BenchError> {
        rt::pin_to_core(PING_CORE);
        let mut h = new_hist();
        for i in 0..plan.warmup + plan.n {
            let k = i as u64;
            let t0 = now_ns();
            tx_s.send(request(k, t0)).map_err(|_| "the crossbeam pong is gone")?;
            let c = rx_c
                .recv_timeout(Duration::from_nanos(PEER_TIMEOUT_NS))
                .map_err(|e| format!("crossbeam reply (round trip {i}): {e}"))?;
            let t1 = now_ns();
            if c.sample_k != k {
                return Err(format!("crossbeam reply out of order at round trip {i}").into());
            }
            if i >= plan.warmup {
                record(&mut h, t1 - t0);
            }
        }
        let _ = tx_s.send(request(STOP_K, 0));
        Ok(h)
    });
    let h = ping.join().map_err(|_| "the crossbeam ping panicked")?;
    pong.join().map_err(|_| "the crossbeam pong panicked")?;
    h
}

/// One cache line, alone.
#[repr(C, align(128))]
struct Line {
    v: AtomicU64,
}

/// The physical floor: two threads pinned to [`PING_CORE`] and [`PONG_CORE`] bouncing a
/// counter through one cache line. The ping stores 2i+1 (release) and spins until it
/// reads 2i+2 (acquire); the pong spins until it reads an odd value and stores it + 1.
pub fn cacheline_case(plan: Plan) -> Result<Histogram<u64>, BenchError> {
    let line = Arc::new(Line { v: AtomicU64::new(0) });
    let l2 = line.clone();
    let pong = std::thread::spawn(move || {
        rt::pin_to_core(PONG_CORE);
        let mut expect = 1u64;
        let mut last = now_ns();
        let mut checked = expect;
        let mut spins = 0u32;
        loop {
            let v = l2.v.load(Ordering::Acquire);
            if v == STOP_K {
                return;
            }
            if v == expect {
                l2.v.store(v + 1, Ordering::Release);
                expect += 2;
                continue;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1 << 16) {
                // progress is checked here, off the answering path
                let n = now_ns();
                if expect != checked {
                    checked = expect;
                    last = n;
                } else if n - last > PEER_TIMEOUT_NS {
                    return;
                }
            }
            std::hint::spin_loop();
        }
    });
    let ping = std::thread::spawn(move || -> Result<Histogram<u64>, BenchError> {
        rt::pin_to_core(PING_CORE);
        let mut h = new_hist();
        for i in 0..plan.warmup + plan.n {
            let odd = 2 * i as u64 + 1;
            let t0 = now_ns();
            line.v.store(odd, Ordering::Release);
            let mut spins = 0u32;
            while line.v.load(Ordering::Acquire) != odd + 1 {
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(1 << 16) && now_ns() - t0 > PEER_TIMEOUT_NS {
                    line.v.store(STOP_K, Ordering::Release);
                    return Err(format!("the cache-line pong did not answer (round trip {i})").into());
                }
                std::hint::spin_loop();
            }
            let t1 = now_ns();
            if i >= plan.warmup {
                record(&mut h, t1 - t0);
            }
        }
        line.v.store(STOP_K, Ordering::Release);
        Ok(h)
    });
    let h = ping.join().map_err(|_| "the cache-line ping panicked")?;
    pong.join().map_err(|_| "the cache-line pong panicked")?;
    h
}
