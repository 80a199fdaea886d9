//! Thin wrappers over iceoryx2 publish-subscribe (`ipc::Service`) for the daemons: a node,
//! typed publishers and subscribers with non-blocking reads, and the clean-up of a crashed
//! predecessor's resources.
//!
//! Delivery policy (the same for every LOCH service): iceoryx2 "safe overflow". A publisher
//! never blocks and never fails because a subscriber is slow: when a subscriber's queue
//! ([`Qos::buffer`](crate::Qos)) is full, the oldest unread sample in it is replaced by the new
//! one. A subscriber sees the loss as a gap in `seq` ([`RecvCounters::seq_gaps`]). Nothing is
//! lost while a subscriber drains its queue at least once per `buffer` samples.

use core::time::Duration;

use iceoryx2::node::{Node, NodeBuilder, NodeState, NodeWaitFailure};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{BackpressureStrategy, CallbackProgression, NodeName, ServiceName, ipc};
use iceoryx2::service::port_factory::event::PortFactory as EventPortFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::config::IpcConfig;
use crate::error::{IpcError, IpcSetupError, MsgError};
use crate::messages::Message;

/// A LOCH process's iceoryx2 node: owns every port created from it (ports keep it alive).
#[derive(Debug)]
pub struct IpcNode {
    node: Node<ipc::Service>,
    config: IpcConfig,
    /// A termination request once seen: iceoryx2 reports it to one `wait` only.
    terminating: std::sync::atomic::AtomicBool,
}

/// Opens the node `name` (e.g. `"loch-planner"`) under `config`.
///
/// Before: the root directory is created or checked ([`IpcConfig::secure_root`]) and the
/// shared-memory segments of the prefix are checked to be ours. iceoryx2 itself removes the
/// resources of dead nodes here (`cleanup_dead_nodes_on_creation`). After: the segments are
/// tightened to owner-only ([`IpcConfig::secure_shm`]).
///
/// # Errors
/// [`IpcSetupError`] naming the node, the prefix and the root.
pub fn open_node(config: &IpcConfig, name: &str) -> Result<IpcNode, IpcSetupError> {
    config.secure_root()?;
    config.secure_shm(false)?;
    let iox = config.iceoryx2_config()?;
    let node_name = NodeName::new(name).map_err(|e| IpcSetupError::InvalidName {
        what: "node",
        name: name.to_owned(),
        reason: format!("{e:?}"),
    })?;
    let node =
        NodeBuilder::new().name(&node_name).config(&iox).create::<ipc::Service>().map_err(|source| {
            IpcSetupError::Node {
                name: name.to_owned(),
                prefix: config.prefix().to_owned(),
                root: config.root().to_path_buf(),
                source,
            }
        })?;
    config.secure_shm(true)?;
    Ok(IpcNode { node, config: config.clone(), terminating: std::sync::atomic::AtomicBool::new(false) })
}

impl IpcNode {
    /// The config the node was opened with.
    #[must_use]
    pub fn config(&self) -> &IpcConfig {
        &self.config
    }

    /// The node's name.
    #[must_use]
    pub fn name(&self) -> &str {
        self.node.name().as_str()
    }

    /// A publisher of `T` on `service` (one of the `*_SERVICE` names).
    ///
    /// # Errors
    /// As [`Publisher::open`].
    pub fn publisher<T: Message>(&self, service: &str) -> Result<Publisher<T>, IpcSetupError> {
        Publisher::open(self, service)
    }

    /// A subscriber of `T` on `service`.
    ///
    /// # Errors
    /// As [`Subscriber::open`].
    pub fn subscriber<T: Message>(&self, service: &str) -> Result<Subscriber<T>, IpcSetupError> {
        Subscriber::open(self, service)
    }

    /// Sleeps for `cycle` unless a termination signal (SIGINT, SIGTERM) has arrived: the
    /// loop condition of an iceoryx2 `main` (`while node.wait(cycle).is_ok()`).
    /// `Duration::ZERO` only checks. A termination request, once seen, is reported by every
    /// later call too (iceoryx2 reports it once), so a loop that checks in two places cannot
    /// miss it.
    ///
    /// # Errors
    /// iceoryx2's [`NodeWaitFailure`] (interrupt or termination request).
    pub fn wait(&self, cycle: Duration) -> Result<(), NodeWaitFailure> {
        use std::sync::atomic::Ordering;
        if self.terminating.load(Ordering::Relaxed) {
            return Err(NodeWaitFailure::TerminationRequest);
        }
        let result = self.node.wait(cycle);
        if result == Err(NodeWaitFailure::TerminationRequest) {
            self.terminating.store(true, Ordering::Relaxed);
        }
        result
    }

    /// The underlying iceoryx2 node, for what the wrappers do not cover (events, other
    /// patterns).
    #[must_use]
    pub fn iceoryx2(&self) -> &Node<ipc::Service> {
        &self.node
    }
}

/// Opens or creates the publish-subscribe service `service` for `T` with `T::QOS`.
fn open_service<T: Message>(
    node: &IpcNode,
    service: &str,
) -> Result<PortFactory<ipc::Service, T, ()>, IpcSetupError> {
    let name = ServiceName::new(service).map_err(|e| IpcSetupError::InvalidName {
        what: "service",
        name: service.to_owned(),
        reason: e.to_string(),
    })?;
    let qos = T::QOS;
    node.node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.buffer)
        .subscriber_max_borrowed_samples(2)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .open_or_create()
        .map_err(|source| IpcSetupError::Service {
            service: service.to_owned(),
            type_name: T::TYPE_NAME,
            source,
        })
}

/// Opens or creates the arrival event of `service`; returns it and its name.
fn open_event(
    node: &IpcNode,
    service: &str,
) -> Result<(EventPortFactory<ipc::Service>, String), IpcSetupError> {
    let event = crate::arrival_service(service);
    let name = ServiceName::new(&event).map_err(|e| IpcSetupError::InvalidName {
        what: "service",
        name: event.clone(),
        reason: e.to_string(),
    })?;
    let factory = node
        .node
        .service_builder(&name)
        .event()
        .open_or_create()
        .map_err(|source| IpcSetupError::Event { service: event.clone(), source })?;
    Ok((factory, event))
}

/// Waits for the samples of a service whose publisher announces them
/// ([`Publisher::announcing`]): a loop that runs on fresh data wakes when it arrives rather
/// than on a timer of its own.
#[derive(Debug)]
pub struct Arrivals {
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    _service: EventPortFactory<ipc::Service>,
    service: String,
}

impl Arrivals {
    /// Opens (or creates) the arrival event of `service` and a listener on it.
    ///
    /// # Errors
    /// [`IpcSetupError::Event`], [`IpcSetupError::Listener`].
    pub fn open(node: &IpcNode, service: &str) -> Result<Self, IpcSetupError> {
        let (factory, name) = open_event(node, service)?;
        let listener = factory
            .listener_builder()
            .create()
            .map_err(|source| IpcSetupError::Listener { service: name, source })?;
        Ok(Self { listener, _service: factory, service: service.to_owned() })
    }

    /// Waits at most `timeout` for announced samples; returns how many were announced since
    /// the last call (0: none in time, or a termination signal ended the wait: the caller's
    /// loop condition sees the signal).
    ///
    /// # Errors
    /// [`IpcError::Wait`] from iceoryx2, [`IpcError::Poll`] from the sleep.
    pub fn wait(&self, timeout: Duration) -> Result<u64, IpcError> {
        Ok(self.sleep(timeout)?.unwrap_or(0))
    }

    /// Waits for a sample until the deadline of `window`, polling `waiting` without sleeping
    /// within the window, where the next sample is expected, so that a sample that comes then
    /// is seen as soon as it is sent, without the scheduler's wake-up latency or the cost of
    /// its announcement; between polls it yields the CPU. `waiting` says whether a sample is
    /// there to read (e.g. [`Subscriber::has_samples`]). Before and after the window the wait sleeps on the
    /// announcements as [`wait`](Self::wait) does, and an announcement of a sample already read
    /// does not end it. Returns whether a sample is waiting (false: the deadline passed, or a
    /// termination signal ended the wait: the caller's loop sees the signal).
    ///
    /// # Errors
    /// [`IpcError::Wait`] or [`IpcError::Poll`].
    pub fn wait_expecting(
        &self,
        window: PollWindow,
        mut waiting: impl FnMut() -> bool,
    ) -> Result<bool, IpcError> {
        loop {
            let now = crate::monotonic_ns();
            match window.phase(now) {
                PollPhase::SleepUntil(t) => match self.sleep(Duration::from_nanos(t - now))? {
                    None => return Ok(false),
                    Some(0) => {}
                    Some(_) if waiting() => return Ok(true),
                    // The announcement of a sample read while polling.
                    Some(_) => {}
                },
                PollPhase::Poll => {
                    if waiting() {
                        return Ok(true);
                    }
                    // Any other thread runnable on this CPU (the sample's producer among
                    // them) runs first.
                    std::thread::yield_now();
                }
                PollPhase::Done => return Ok(waiting()),
            }
        }
    }

    /// A sleeping wait: `None` when a signal ended it. It sleeps in `ppoll` on the listener's
    /// descriptor, whose timeout is as fine as the kernel's high-resolution timers; iceoryx2's
    /// own timed wait is a socket receive timeout, which the kernel rounds up to its tick (4 ms
    /// at 250 Hz), far coarser than a sensor period.
    ///
    /// It drains the listener first, as iceoryx2's own waits do: a notifier sends nothing on
    /// the socket while the listener's "notified" flag is still set, and an announcement that
    /// came while the last drain was under way can leave the flag set with the socket empty.
    /// Sleeping then would miss every announcement until the timeout.
    #[allow(unsafe_code)]
    fn sleep(&self, timeout: Duration) -> Result<Option<u64>, IpcError> {
        use iceoryx2::prelude::FileDescriptorBased;
        let mut count = 0u64;
        self.listener.try_wait(|a| count += a.count).map_err(IpcError::Wait)?;
        if count > 0 {
            return Ok(Some(count));
        }
        // SAFETY: the descriptor is the listener's, open for as long as `self` lives; ppoll
        // only reads it.
        let fd = unsafe { self.listener.file_descriptor().native_handle() };
        let mut pfd = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
        let ts = libc::timespec {
            tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: one valid pollfd and a valid timespec, both on this stack frame; no signal
        // mask is changed.
        let rc = unsafe { libc::ppoll(&raw mut pfd, 1, &raw const ts, core::ptr::null()) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            return match e.raw_os_error() {
                Some(libc::EINTR) => Ok(None),
                errno => Err(IpcError::Poll(errno.unwrap_or(0))),
            };
        }
        self.listener.try_wait(|a| count += a.count).map_err(IpcError::Wait)?;
        Ok(Some(count))
    }

    /// The announced service's name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// When a wait for an expected sample sleeps and when it polls
/// ([`Arrivals::wait_expecting`]): it polls from some time before the expected time to some
/// time after it, and sleeps before and after, up to the deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PollWindow {
    start_ns: u64,
    end_ns: u64,
    deadline_ns: u64,
}

/// What a wait does at a given time ([`PollWindow::phase`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PollPhase {
    /// Sleep on the event until this time (ns), or until a sample is announced.
    SleepUntil(u64),
    /// Poll without sleeping.
    Poll,
    /// The deadline has passed.
    Done,
}

impl PollWindow {
    /// Polling from `before_ns` before `expected_ns` to `after_ns` after it, cut at
    /// `deadline_ns` (all on [`monotonic_ns`](crate::monotonic_ns)'s clock). Both 0 is no
    /// window ([`none`](Self::none)): the wait sleeps on the event alone, without waking at
    /// the expected time.
    #[must_use]
    pub fn around(expected_ns: u64, before_ns: u64, after_ns: u64, deadline_ns: u64) -> Self {
        if before_ns == 0 && after_ns == 0 {
            return Self::none(deadline_ns);
        }
        let end_ns = expected_ns.saturating_add(after_ns).min(deadline_ns);
        Self { start_ns: expected_ns.saturating_sub(before_ns).min(end_ns), end_ns, deadline_ns }
    }

    /// No polling: sleep until `deadline_ns`.
    #[must_use]
    pub fn none(deadline_ns: u64) -> Self {
        Self { start_ns: 0, end_ns: 0, deadline_ns }
    }

    /// What to do at `now_ns`.
    #[must_use]
    pub fn phase(&self, now_ns: u64) -> PollPhase {
        if now_ns >= self.deadline_ns {
            PollPhase::Done
        } else if now_ns < self.start_ns {
            PollPhase::SleepUntil(self.start_ns)
        } else if now_ns < self.end_ns {
            PollPhase::Poll
        } else {
            PollPhase::SleepUntil(self.deadline_ns)
        }
    }
}

/// The identity of a publisher port (as seen by subscribers as a sample's origin).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PublisherId(pub u128);

/// A publisher of `T`. [`publish_copy`](Self::publish_copy) never blocks.
#[derive(Debug)]
pub struct Publisher<T: Message> {
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    _service: PortFactory<ipc::Service, T, ()>,
    service: String,
    sent: u64,
    /// Announces every sample on the service's arrival event ([`Publisher::announcing`]).
    announce: Option<(iceoryx2::port::notifier::Notifier<ipc::Service>, EventPortFactory<ipc::Service>)>,
}

impl<T: Message> Publisher<T> {
    /// Opens (or creates) `service` and a publisher on it.
    ///
    /// # Errors
    /// [`IpcSetupError::Service`] if the service exists with another type or smaller
    /// capacities; [`IpcSetupError::Publisher`] if its publishers are all taken (for
    /// `loch/command` there is one: a second planner is refused here).
    pub fn open(node: &IpcNode, service: &str) -> Result<Self, IpcSetupError> {
        let factory = open_service::<T>(node, service)?;
        let port = factory
            .publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|source| IpcSetupError::Publisher { service: service.to_owned(), source })?;
        Ok(Self { port, _service: factory, service: service.to_owned(), sent: 0, announce: None })
    }

    /// From now on announces every sample it sends on the service's arrival event
    /// ([`crate::arrival_service`]), so that a reader can wait for it ([`Arrivals`]) instead of
    /// polling on a timer of its own.
    ///
    /// # Errors
    /// [`IpcSetupError::Event`], [`IpcSetupError::Notifier`].
    pub fn announcing(mut self, node: &IpcNode) -> Result<Self, IpcSetupError> {
        let (factory, name) = open_event(node, &self.service)?;
        let notifier = factory
            .notifier_builder()
            .create()
            .map_err(|source| IpcSetupError::Notifier { service: name, source })?;
        self.announce = Some((notifier, factory));
        Ok(self)
    }

    /// Validates `msg`, loans a shared-memory sample, copies `msg` into it and sends it.
    /// Returns the number of subscribers it was delivered to (0 is not an error).
    ///
    /// # Errors
    /// [`IpcError::Invalid`] if `msg` fails `validate` (nothing is sent: a NaN never leaves
    /// the process); [`IpcError::Loan`] / [`IpcError::Send`] from iceoryx2.
    pub fn publish_copy(&mut self, msg: &T) -> Result<usize, IpcError> {
        msg.validate().map_err(|error| IpcError::Invalid { seq: msg.seq(), error })?;
        let sample = self.port.loan_uninit().map_err(IpcError::Loan)?;
        let sample = sample.write_payload(*msg);
        let delivered = sample.send().map_err(IpcError::Send)?;
        self.sent += 1;
        if let Some((notifier, _)) = &self.announce {
            notifier.notify().map_err(IpcError::Notify)?;
        }
        Ok(delivered)
    }

    /// Connects subscribers that arrived since the last send (and hands them the history)
    /// without sending. `publish_copy` does this by itself.
    ///
    /// # Errors
    /// [`IpcError::Send`] with iceoryx2's connection failure.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.port
            .update_connections()
            .map_err(|e| IpcError::Send(iceoryx2::port::SendError::ConnectionError(e)))
    }

    /// This port's identity.
    #[must_use]
    pub fn id(&self) -> PublisherId {
        PublisherId(self.port.id().value())
    }

    /// The service name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Messages sent since the port was opened.
    #[must_use]
    pub fn sent(&self) -> u64 {
        self.sent
    }
}

/// Counters of a [`Subscriber`], since it was opened.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecvCounters {
    /// Samples taken from the queue (valid or not; not those of an ignored publisher).
    pub received: u64,
    /// Samples refused by `validate`.
    pub rejected: u64,
    /// Valid samples that [`Subscriber::try_latest`] dropped for a newer one.
    pub superseded: u64,
    /// Sequence numbers missing between consecutive samples of the same publisher: samples
    /// overwritten in a full queue (or never sent). Counted in both read modes.
    pub seq_gaps: u64,
}

/// A sample refused at the boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejected {
    /// Its `seq`.
    pub seq: u64,
    /// Why.
    pub error: MsgError,
}

/// What one [`Subscriber::try_recv_all`] call did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Drained {
    /// Valid samples handed to the callback.
    pub delivered: usize,
    /// Samples refused by `validate` (not handed on).
    pub rejected: usize,
    /// The first refused sample, for the log line.
    pub first_rejected: Option<Rejected>,
}

/// A subscriber of `T` with non-blocking reads. Every sample is validated before it is
/// handed on.
#[derive(Debug)]
pub struct Subscriber<T: Message> {
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    _service: PortFactory<ipc::Service, T, ()>,
    service: String,
    max_per_call: usize,
    counters: RecvCounters,
    last_origin: Option<(u128, u64)>,
    ignored: Option<u128>,
}

/// One sample taken from the queue, checked.
enum Taken<T> {
    Empty,
    Valid(T),
    Invalid(Rejected),
}

impl<T: Message> Subscriber<T> {
    /// Whether a sample is waiting to be read (connecting new publishers first). A failure to
    /// connect counts as waiting: the read that follows reports it.
    #[must_use]
    pub fn has_samples(&self) -> bool {
        self.port.has_samples().unwrap_or(true)
    }

    /// Opens (or creates) `service` and a subscriber on it with a queue of `T::QOS.buffer`
    /// samples; it receives the publishers' history (`T::QOS.history`) once they next send.
    ///
    /// # Errors
    /// [`IpcSetupError::Service`], [`IpcSetupError::Subscriber`].
    pub fn open(node: &IpcNode, service: &str) -> Result<Self, IpcSetupError> {
        let factory = open_service::<T>(node, service)?;
        let port = factory
            .subscriber_builder()
            .buffer_size(T::QOS.buffer)
            .create()
            .map_err(|source| IpcSetupError::Subscriber { service: service.to_owned(), source })?;
        Ok(Self {
            port,
            _service: factory,
            service: service.to_owned(),
            max_per_call: 2 * T::QOS.buffer + 1,
            counters: RecvCounters::default(),
            last_origin: None,
            ignored: None,
        })
    }

    /// Drops the samples of `publisher` from now on (a simulated CAN node does not hear its
    /// own frames).
    pub fn ignore_publisher(&mut self, publisher: PublisherId) {
        self.ignored = Some(publisher.0);
    }

    fn take(&mut self) -> Result<Taken<T>, IpcError> {
        loop {
            let Some(sample) = self.port.receive().map_err(IpcError::Receive)? else {
                return Ok(Taken::Empty);
            };
            let origin = sample.header().publisher_id().value();
            let value: T = *sample.payload();
            drop(sample);
            if self.ignored == Some(origin) {
                continue;
            }
            self.counters.received += 1;
            let seq = value.seq();
            if let Some((last_origin, last_seq)) = self.last_origin
                && last_origin == origin
                && seq > last_seq
            {
                self.counters.seq_gaps += seq - last_seq - 1;
            }
            self.last_origin = Some((origin, seq));
            return Ok(match value.validate() {
                Ok(()) => Taken::Valid(value),
                Err(error) => {
                    self.counters.rejected += 1;
                    Taken::Invalid(Rejected { seq, error })
                }
            });
        }
    }

    /// As [`try_latest`](Self::try_latest), for a loop that must go on: a newest sample that
    /// fails `validate` is not returned (`Ok(None)`, as if nothing new had come) but handed to
    /// `refused` with its `seq` and what is wrong; only a failure to receive is an error.
    ///
    /// # Errors
    /// [`IpcError::Receive`].
    pub fn try_latest_or(&mut self, refused: impl FnOnce(u64, &MsgError)) -> Result<Option<T>, IpcError> {
        match self.try_latest() {
            Err(IpcError::Invalid { seq, error }) => {
                refused(seq, &error);
                Ok(None)
            }
            other => other,
        }
    }

    /// Drains the queue and returns the newest sample (what the planner does each tick with
    /// `loch/sensor`); older ones are dropped (counted as `superseded`). `Ok(None)`: nothing
    /// new since the last call. Takes at most `2 * buffer + 1` samples per call, so a fast
    /// publisher cannot keep it looping.
    ///
    /// # Errors
    /// [`IpcError::Invalid`] if the newest sample fails `validate` (it is not returned, and
    /// older ones are not used instead: the newest data is bad); [`IpcError::Receive`].
    pub fn try_latest(&mut self) -> Result<Option<T>, IpcError> {
        let mut newest: Option<Result<T, Rejected>> = None;
        for _ in 0..self.max_per_call {
            match self.take()? {
                Taken::Empty => break,
                Taken::Valid(v) => {
                    if let Some(Ok(_)) = newest {
                        self.counters.superseded += 1;
                    }
                    newest = Some(Ok(v));
                }
                Taken::Invalid(r) => {
                    if let Some(Ok(_)) = newest {
                        self.counters.superseded += 1;
                    }
                    newest = Some(Err(r));
                }
            }
        }
        match newest {
            None => Ok(None),
            Some(Ok(v)) => Ok(Some(v)),
            Some(Err(Rejected { seq, error })) => Err(IpcError::Invalid { seq, error }),
        }
    }

    /// Hands every valid queued sample to `f`, oldest first (what the actuation does with
    /// `loch/command` and the planner with `loch/walk`: none may be lost). Refused samples are
    /// counted in the returned [`Drained`], not handed on. Takes at most `2 * buffer + 1`
    /// samples per call.
    ///
    /// # Errors
    /// [`IpcError::Receive`]; the samples handed on before it stay handed on.
    pub fn try_recv_all(&mut self, mut f: impl FnMut(T)) -> Result<Drained, IpcError> {
        let mut drained = Drained::default();
        for _ in 0..self.max_per_call {
            match self.take()? {
                Taken::Empty => break,
                Taken::Valid(v) => {
                    drained.delivered += 1;
                    f(v);
                }
                Taken::Invalid(r) => {
                    drained.rejected += 1;
                    drained.first_rejected.get_or_insert(r);
                }
            }
        }
        Ok(drained)
    }

    /// The counters since the port was opened.
    #[must_use]
    pub fn counters(&self) -> RecvCounters {
        self.counters
    }

    /// The service name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }

    /// The capacity of this subscriber's queue.
    #[must_use]
    pub fn buffer_size(&self) -> usize {
        self.port.buffer_size()
    }
}

/// What [`cleanup_dead_nodes`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: usize,
    /// Dead nodes whose resources could not be removed (permissions, another process is
    /// cleaning them, version mismatch).
    pub failed: usize,
    /// Nodes alive.
    pub alive: usize,
    /// Nodes whose state this process may not inspect (another user's).
    pub inaccessible: usize,
    /// Nodes in an inconsistent state.
    pub undefined: usize,
}

/// Removes the resources (node files, ports, their shared memory, service registrations) of
/// every dead node under `config`: a crashed predecessor's. Call it at daemon start, before
/// creating ports; a service with a single publisher (`loch/command`) stays blocked by a dead
/// publisher until then. (Opening a node also cleans up, see [`open_node`]; this reports.)
///
/// # Errors
/// [`IpcSetupError::ListNodes`], and the errors of [`IpcConfig::secure_root`].
pub fn cleanup_dead_nodes(config: &IpcConfig) -> Result<CleanupReport, IpcSetupError> {
    config.secure_root()?;
    let mut report = CleanupReport::default();
    for_each_node(config, |state| match state {
        NodeState::Alive(_) => report.alive += 1,
        NodeState::Dead(view) => match view.try_remove_stale_resources() {
            Ok(()) => report.cleaned += 1,
            Err(_) => report.failed += 1,
        },
        NodeState::Inaccessible(_) => report.inaccessible += 1,
        NodeState::Undefined(_) => report.undefined += 1,
    })?;
    Ok(report)
}

/// Hands every node under `config` to `visit`.
fn for_each_node(
    config: &IpcConfig,
    mut visit: impl FnMut(NodeState<ipc::Service>),
) -> Result<(), IpcSetupError> {
    let iox = config.iceoryx2_config()?;
    Node::<ipc::Service>::list(&iox, |state| {
        visit(state);
        CallbackProgression::Continue
    })
    .map_err(|source| IpcSetupError::ListNodes {
        prefix: config.prefix().to_owned(),
        root: config.root().to_path_buf(),
        source,
    })
}

/// How many nodes under a config are in each state ([`list_nodes`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCounts {
    /// Alive.
    pub alive: usize,
    /// Dead, with resources left behind.
    pub dead: usize,
    /// Not inspectable by this process (another user's).
    pub inaccessible: usize,
    /// Inconsistent.
    pub undefined: usize,
}

/// Counts the nodes under `config` by state, without changing anything.
///
/// # Errors
/// [`IpcSetupError::ListNodes`].
pub fn list_nodes(config: &IpcConfig) -> Result<NodeCounts, IpcSetupError> {
    let mut counts = NodeCounts::default();
    for_each_node(config, |state| match state {
        NodeState::Alive(_) => counts.alive += 1,
        NodeState::Dead(_) => counts.dead += 1,
        NodeState::Inaccessible(_) => counts.inaccessible += 1,
        NodeState::Undefined(_) => counts.undefined += 1,
    })?;
    Ok(counts)
}

/// Removes what iceoryx2 leaves behind for `config` once none of its nodes exists: the
/// persistent global management segment in `/dev/shm` (a 16-byte node counter that iceoryx2
/// never removes) and the empty directories under the root (the root included). Returns the
/// number of files and directories removed. Meant for tests and [`IsolatedIpc`]; a deployment
/// keeps its segment.
///
/// # Errors
/// [`IpcSetupError::InUse`] if a node (alive or dead) still exists under `config`;
/// [`IpcSetupError::ListNodes`].
pub fn remove_leftovers(config: &IpcConfig) -> Result<usize, IpcSetupError> {
    let mut removed = 0;
    if config.root().is_dir() {
        let n = list_nodes(config)?;
        let nodes = n.alive + n.dead + n.inaccessible + n.undefined;
        if nodes > 0 {
            return Err(IpcSetupError::InUse { prefix: config.prefix().to_owned(), nodes });
        }
        removed += remove_empty_dirs(config.root());
    }
    let prefix = config.effective_prefix();
    let euid = crate::config::euid();
    if let Ok(entries) = std::fs::read_dir(crate::config::SHM_DIR) {
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if name.starts_with(&prefix) && name.ends_with(".global_mgmt") {
                use std::os::unix::fs::MetadataExt;
                let ours = entry.metadata().map(|m| m.uid() == euid).unwrap_or(false);
                if ours && std::fs::remove_file(entry.path()).is_ok() {
                    removed += 1;
                }
            }
        }
    }
    Ok(removed)
}

/// Removes `dir` and every directory below it that is (then) empty; never a file.
fn remove_empty_dirs(dir: &std::path::Path) -> usize {
    let mut removed = 0;
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                removed += remove_empty_dirs(&entry.path());
            }
        }
    }
    if std::fs::remove_dir(dir).is_ok() {
        removed += 1;
    }
    removed
}

/// An [`IpcConfig::isolated`] config that cleans up after itself: on drop it calls
/// [`remove_leftovers`] (best effort). Create it before the nodes so that it drops after them.
///
/// ```no_run
/// let ipc = loch_msg::IsolatedIpc::new("my_test");
/// let node = loch_msg::open_node(&ipc, "test-node")?;
/// # Ok::<(), loch_msg::IpcSetupError>(())
/// ```
#[derive(Debug)]
pub struct IsolatedIpc {
    config: IpcConfig,
}

impl IsolatedIpc {
    /// A fresh isolated config (see [`IpcConfig::isolated`]).
    #[must_use]
    pub fn new(tag: &str) -> Self {
        Self { config: IpcConfig::isolated(tag) }
    }

    /// Takes over the clean-up of `config` (for a second config in a test, e.g. one that
    /// shares another's root).
    #[must_use]
    pub fn adopt(config: IpcConfig) -> Self {
        Self { config }
    }

    /// The config.
    #[must_use]
    pub fn config(&self) -> &IpcConfig {
        &self.config
    }
}

impl core::ops::Deref for IsolatedIpc {
    type Target = IpcConfig;

    fn deref(&self) -> &IpcConfig {
        &self.config
    }
}

impl Drop for IsolatedIpc {
    fn drop(&mut self) {
        let _ = remove_leftovers(&self.config);
    }
}

/// Samples refused at a daemon's boundary, logged at the 1st, 2nd, 4th, 8th.. refusal so a
/// flood of bad samples cannot flood the log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// Refused so far.
    pub count: u64,
}

impl Refusals {
    /// Counts one refused `what` (e.g. "sensor frame") and logs it when due.
    pub fn log(&mut self, what: &str, seq: u64, error: &MsgError) {
        self.count += 1;
        if self.count.is_power_of_two() {
            tracing::warn!("{what} {seq} refused at the boundary ({} so far): {error}", self.count);
        }
    }
}
