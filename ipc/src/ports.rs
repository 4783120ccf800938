//! The stack's services, opened with the same sizes by every process (iceoryx2 requires
//! openers' requirements to be met by the creator's settings), with retries for the
//! transient states iceoryx2 reports while another process creates or cleans a service.
//!
//! Sizing (from the scenario's rates):
//! * samples and telemetry: subscriber buffers hold `stream_buffer_s` (0.5 s) of samples
//!   (5000 at 10 kHz), at least two SMI periods, so a subscriber that stalls briefly loses
//!   nothing; on overflow the oldest is dropped (safe overflow: a real-time publisher never
//!   blocks), and the subscriber sees the gap in `k`/`seq` and counts it.
//! * commands: 16; horizons: 4 (only the newest matters); bounds: 64 with history 1 (a late controller gets the last β);
//!   status: 64; control: 16 with history 1 (a process that rejoins sees Start).
//! * up to 4 publishers per service (the real one, a fault injector, spares), 8 subscribers.

use crate::domain::Domain;
use crate::error::{IpcError, PortKind};
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;
use smiarc_contract::health::StackHealth;
use smiarc_contract::messages::{Bounds, Command, Horizon, PlantSample, ProcessStatus, RunControl, Telemetry};
use smiarc_contract::Scenario;
use std::fmt::Debug;
use std::time::{Duration, Instant};

pub type Pub<T> = Publisher<ipc::Service, T, ()>;
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;
pub type Factory<T> = PortFactory<ipc::Service, T, ()>;
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;
pub type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;

/// Seconds of samples a stream subscriber can buffer.
pub const STREAM_BUFFER_S: f64 = 0.5;
pub const MAX_PUBLISHERS: usize = 4;
pub const MAX_SUBSCRIBERS: usize = 8;
pub const MAX_NODES: usize = 16;

/// Buffer sizes of a stack, from its rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizing {
    pub stream: usize,
    pub command: usize,
    pub horizon: usize,
    pub bounds: usize,
    pub status: usize,
    pub control: usize,
}

impl Sizing {
    pub fn for_scenario(sc: &Scenario) -> Self {
        let rate = 1.0 / sc.rates.control_period_s;
        let stream = ((rate * STREAM_BUFFER_S).ceil() as usize).max(2 * sc.smi_ratio() as usize + 16).clamp(64, 16_384);
        Sizing { stream, command: 16, horizon: 4, bounds: 64, status: 64, control: 16 }
    }
}

fn retryable(e: &PublishSubscribeOpenOrCreateError) -> bool {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    use PublishSubscribeOpenOrCreateError as E;
    matches!(
        e,
        E::SystemInFlux
            | E::PublishSubscribeOpenError(
                O::IsMarkedForDestruction | O::ServiceInCorruptedState | O::HangsInCreation | O::DoesNotExist
            )
            | E::PublishSubscribeCreateError(
                C::AlreadyExists | C::IsBeingCreatedByAnotherInstance | C::ServiceInCorruptedState | C::HangsInCreation
            )
    )
}

/// Opens (or creates) a publish/subscribe service, retrying transient states for up to 3 s.
/// A full subscriber buffer overwrites its oldest entry (safe overflow): nothing waits.
pub fn open_pubsub<T: Debug + ZeroCopySend + 'static>(
    d: &Domain,
    name: &str,
    buffer: usize,
    history: usize,
) -> Result<Factory<T>, IpcError> {
    open_pubsub_with(d, name, buffer, history, true)
}

/// [`open_pubsub`] with the overflow behaviour given: `safe_overflow = false` makes a
/// full subscriber buffer refuse new data, so a publisher with
/// [`BackpressureStrategy::RetryUntilDelivered`] waits for the subscriber (lock-step's
/// telemetry: the recording must lose nothing). Every process that opens the service must
/// ask the same.
pub fn open_pubsub_with<T: Debug + ZeroCopySend + 'static>(
    d: &Domain,
    name: &str,
    buffer: usize,
    history: usize,
    safe_overflow: bool,
) -> Result<Factory<T>, IpcError> {
    let sname = ServiceName::new(name).map_err(|e| IpcError::name("service name", name, e))?;
    let until = Instant::now() + Duration::from_secs(3);
    loop {
        let r = d
            .node
            .service_builder(&sname)
            .publish_subscribe::<T>()
            .history_size(history)
            .subscriber_max_buffer_size(buffer.max(history).max(1))
            .subscriber_max_borrowed_samples(4)
            .enable_safe_overflow(safe_overflow)
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create();
        match r {
            Ok(f) => return Ok(f),
            Err(e) if retryable(&e) && Instant::now() < until => {
                let _ = d.cleanup_dead_nodes();
                if matches!(
                    e,
                    PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                        PublishSubscribeOpenError::HangsInCreation
                    )
                ) {
                    remove_stuck_service_configs(d, Duration::from_secs(2));
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(IpcError::Service { service: name.into(), detail: format!("{e:?}") }),
        }
    }
}

/// A creator SIGKILLed while writing a service's static config leaves a file of mode 0600
/// that makes every later open report `HangsInCreation` for good; iceoryx2's dead-node
/// cleanup does not remove it. Such files older than `min_age` (twice iceoryx2's 1 s
/// creation timeout: no live creator takes that long) are removed. Nothing in /dev/shm is
/// touched.
pub fn remove_stuck_service_configs(d: &Domain, min_age: Duration) -> usize {
    use std::os::unix::fs::PermissionsExt;
    let dir = d.config.global.service_dir().to_string();
    let mut n = 0;
    for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let Ok(md) = e.metadata() else { continue };
        let name = e.file_name().to_string_lossy().into_owned();
        let old = md.modified().ok().and_then(|m| m.elapsed().ok()).is_some_and(|a| a >= min_age);
        if md.is_file()
            && name.ends_with(".service")
            && md.permissions().mode() & 0o777 == 0o600
            && old
            && std::fs::remove_file(e.path()).is_ok()
        {
            n += 1;
        }
    }
    n
}

/// Opens (or creates) an event service.
pub fn open_event(d: &Domain, name: &str) -> Result<EventFactory<ipc::Service>, IpcError> {
    let sname = ServiceName::new(name).map_err(|e| IpcError::name("service name", name, e))?;
    let until = Instant::now() + Duration::from_secs(3);
    loop {
        let r = d
            .node
            .service_builder(&sname)
            .event()
            .max_notifiers(MAX_PUBLISHERS)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .open_or_create();
        match r {
            Ok(f) => return Ok(f),
            Err(_) if Instant::now() < until => {
                let _ = d.cleanup_dead_nodes();
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(IpcError::EventService { service: name.into(), detail: format!("{e:?}") }),
        }
    }
}

/// Every service of a stack (factories; each process makes the ports it needs).
pub struct StackPorts {
    pub sizing: Sizing,
    pub sample: Factory<PlantSample>,
    pub command: Factory<Command>,
    pub horizon: Factory<Horizon>,
    pub telemetry: Factory<Telemetry>,
    pub bounds: Factory<Bounds>,
    pub status: Factory<ProcessStatus>,
    pub control: Factory<RunControl>,
    pub sample_ready: EventFactory<ipc::Service>,
}

impl StackPorts {
    /// The services of a real-time stack (every stream overwrites its oldest entry when a
    /// reader falls behind: the loop never waits for a reader).
    pub fn open(d: &Domain, sc: &Scenario) -> Result<Self, IpcError> {
        Self::open_for(d, sc, false)
    }

    /// The services of a stack; `lockstep`: the telemetry stream is lossless (the
    /// controller waits for a recorder that fell a buffer behind, so the trace is the
    /// same as `simulate`'s whatever the host's load). Every process of a stack passes
    /// the same.
    pub fn open_for(d: &Domain, sc: &Scenario, lockstep: bool) -> Result<Self, IpcError> {
        let s = Sizing::for_scenario(sc);
        let n = &d.names;
        Ok(StackPorts {
            sizing: s,
            sample: open_pubsub(d, &n.sample, s.stream, 0)?,
            command: open_pubsub(d, &n.command, s.command, 0)?,
            horizon: open_pubsub(d, &n.horizon, s.horizon, 0)?,
            telemetry: open_pubsub_with(d, &n.telemetry, s.stream, 0, !lockstep)?,
            bounds: open_pubsub(d, &n.bounds, s.bounds, 1)?,
            status: open_pubsub(d, &n.status, s.status, 0)?,
            control: open_pubsub(d, &n.control, s.control, 1)?,
            sample_ready: open_event(d, &n.sample_ready)?,
        })
    }
}

impl StackPorts {
    /// A notifier on the sample-ready event (the plant side, `--notify-samples`).
    pub fn sample_notifier(&self) -> Result<Notifier, IpcError> {
        let n = self.sample_ready.notifier_builder().create();
        n.map_err(|e| IpcError::port(PortKind::Notifier, self.sample_ready.name(), e))
    }

    /// A listener on the sample-ready event (the controller, `--wait event`).
    pub fn sample_listener(&self) -> Result<Listener, IpcError> {
        let l = self.sample_ready.listener_builder().create();
        l.map_err(|e| IpcError::port(PortKind::Listener, self.sample_ready.name(), e))
    }
}

/// The launcher's health service (history 1: a monitor that attaches gets the latest at
/// once). Opened by the launcher and by monitors only, never by the loop's processes.
pub fn open_health(d: &Domain) -> Result<Factory<StackHealth>, IpcError> {
    open_pubsub(d, &d.names.health, 2, 1)
}

/// A publisher for a factory.
pub fn publisher<T: Debug + ZeroCopySend + 'static>(f: &Factory<T>) -> Result<Pub<T>, IpcError> {
    f.publisher_builder().max_loaned_samples(2).create().map_err(|e| IpcError::port(PortKind::Publisher, f.name(), e))
}

/// A publisher that waits for a subscriber whose buffer is full (on a service opened
/// without safe overflow; see [`open_pubsub_with`]).
pub fn publisher_lossless<T: Debug + ZeroCopySend + 'static>(f: &Factory<T>) -> Result<Pub<T>, IpcError> {
    f.publisher_builder()
        .max_loaned_samples(2)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(|e| IpcError::port(PortKind::Publisher, f.name(), e))
}

/// A subscriber with the service's full buffer.
pub fn subscriber<T: Debug + ZeroCopySend + 'static>(f: &Factory<T>, buffer: usize) -> Result<Sub<T>, IpcError> {
    f.subscriber_builder().buffer_size(buffer).create().map_err(|e| IpcError::port(PortKind::Subscriber, f.name(), e))
}

/// Sends a copy of `v` zero-copy (loan, write, send). Returns the number of receivers, or
/// `None` on failure (the caller counts it; nothing panics).
#[inline]
pub fn send<T: Debug + ZeroCopySend + Copy + 'static>(p: &Pub<T>, v: T) -> Option<usize> {
    match p.loan_uninit() {
        Ok(s) => s.write_payload(v).send().ok(),
        Err(_) => None,
    }
}

/// A sample loaned ahead of its send, so that the loan (the pool allocation and the
/// reclaim of returned chunks) is off the critical path of the send.
pub type Loan<T> = iceoryx2::sample_mut_uninit::SampleMutUninit<ipc::Service, std::mem::MaybeUninit<T>, ()>;

/// Loans a sample now for a send later ([`send_in`]); `None` on failure (the send then
/// loans itself).
#[inline]
pub fn loan_ahead<T: Debug + ZeroCopySend + Copy + 'static>(p: &Pub<T>) -> Option<Loan<T>> {
    p.loan_uninit().ok()
}

/// Sends a copy of `v` in `loan` (loaned ahead by [`loan_ahead`]), or as [`send`] does
/// where there is none.
#[inline]
pub fn send_in<T: Debug + ZeroCopySend + Copy + 'static>(p: &Pub<T>, loan: Option<Loan<T>>, v: T) -> Option<usize> {
    match loan {
        Some(s) => s.write_payload(v).send().ok(),
        None => send(p, v),
    }
}

/// A receive that failed at the port (the caller counts it and goes on).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReceiveFailed;

/// Takes the next message, copied out (the sample is released at once). `Err` on a port
/// failure, which the caller counts.
#[inline]
pub fn recv<T: Debug + ZeroCopySend + Copy + 'static>(s: &Sub<T>) -> Result<Option<T>, ReceiveFailed> {
    match s.receive() {
        Ok(Some(smp)) => Ok(Some(*smp.payload())),
        Ok(None) => Ok(None),
        Err(_) => Err(ReceiveFailed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_port_past_the_service_limit_is_an_error_naming_the_service() {
        let prefix = format!("t{}_ipc_port_limit", std::process::id());
        {
            let d = Domain::open(&prefix, "test").expect("domain");
            let name = format!("{prefix}/limit");
            let f = open_pubsub::<Command>(&d, &name, 4, 0).expect("service");
            let held: Vec<_> =
                (0..MAX_PUBLISHERS).map(|_| publisher(&f).expect("a publisher within the limit")).collect();
            let Err(e) = publisher(&f) else { panic!("one publisher too many was created") };
            assert!(
                matches!(&e, IpcError::Port { port: PortKind::Publisher, service, .. } if *service == name),
                "{e:?}"
            );
            assert!(e.to_string().starts_with(&format!("cannot create publisher on `{name}`: ")), "{e}");
            drop(held);
        }
        assert!(crate::domain::remove_leftovers(&prefix).expect("a valid prefix"), "no node of the test is left");
    }

    #[test]
    fn a_bad_prefix_is_refused_before_iceoryx2_sees_it() {
        let Err(e) = Domain::open("bad/prefix", "test") else { panic!("a bad prefix was accepted") };
        assert!(matches!(e, IpcError::Prefix(_)), "{e:?}");
        assert_eq!(e.to_string(), "prefix `bad/prefix` may only hold letters, digits, `_` and `-` (found `/`)");
    }
}
