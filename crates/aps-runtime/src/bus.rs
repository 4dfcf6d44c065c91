//! The transport of the runtime: one iceoryx2 node per process, and for each
//! topic a publish–subscribe service paired with an event service, so that a receiver sleeps
//! until a sender has published (event-driven, never busy polling).
//!
//! Service names carry the mission id ([`crate::msg::service_name`]); a [`Bus`] built with its own
//! [`BusConfig`] (prefix and root path) shares nothing with other configurations, which is how
//! tests run in parallel and clean up after themselves.

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::msg::{ImageHeader, service_name};

/// The iceoryx2 service flavour of the runtime (inter-process, one thread per port).
pub type Ipc = ipc::Service;

/// A transport failure, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("inter-process transport: {0}")]
pub struct BusError(pub String);

fn bad(what: impl std::fmt::Display, e: impl Debug) -> BusError {
    BusError(format!("{what}: {e:?}"))
}

/// Where the runtime's shared state lives: a file-name prefix and a root directory. Two
/// configurations with different prefixes or roots never see each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusConfig {
    /// Prefix of every shared-memory object and file (letters, digits, `_`, `-`).
    pub prefix: String,
    /// Directory of the node and service records (`None`: iceoryx2's default, /tmp/iceoryx2/).
    pub root: Option<std::path::PathBuf>,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            prefix: "aps_".into(),
            root: None,
        }
    }
}

impl BusConfig {
    fn to_iceoryx(&self) -> Result<Config, BusError> {
        let mut c = Config::default();
        c.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| bad(format!("the prefix `{}`", self.prefix), e))?;
        if let Some(root) = &self.root {
            let mut text = root.display().to_string();
            if !text.ends_with('/') {
                text.push('/');
            }
            let p = Path::new(text.as_bytes())
                .map_err(|e| bad(format!("the root path {}", root.display()), e))?;
            c.global.set_root_path(&p);
        }
        // The clean-up of dead nodes is done by `Bus::new` itself, so that what it removed
        // (or failed to) is counted and told, not done out of sight in the node's creation.
        c.global.node.cleanup_dead_nodes_on_creation = false;
        Ok(c)
    }
}

/// One process's connection to a mission's services.
pub struct Bus {
    node: Node<Ipc>,
    mission: u64,
    config: Config,
    bus_config: BusConfig,
    /// Dead nodes' records removed at creation, and those that could not be.
    cleaned: (usize, usize),
}

impl Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("mission", &self.mission)
            .finish()
    }
}

/// A topic's sending end: publishes, then wakes the receivers.
pub struct Sender<T: Debug + ZeroCopySend + 'static> {
    service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
}

/// A topic's receiving end.
pub struct Receiver<T: Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
}

/// The sending end of the camera images' topic: a slice of bytes (the RGB pixels) behind an
/// [`ImageHeader`], in shared memory sized for the largest image at set-up.
pub struct ImageSender {
    publisher: Publisher<Ipc, [u8], ImageHeader>,
    notifier: Notifier<Ipc>,
    max_bytes: usize,
}

/// The receiving end of the camera images' topic.
pub struct ImageReceiver {
    subscriber: Subscriber<Ipc, [u8], ImageHeader>,
}

/// An image received: its header and its bytes, in shared memory until dropped.
pub type ImageSample = iceoryx2::sample::Sample<Ipc, [u8], ImageHeader>;

impl Bus {
    /// A node of mission `mission` named `name`. Records of dead nodes (a `kill -9` of an earlier
    /// run) are cleaned up first, so that they never block a start. iceoryx2's own signal
    /// handling is off: the caller owns Ctrl-C.
    pub fn new(mission: u64, name: &str, config: &BusConfig) -> Result<Self, BusError> {
        let c = config.to_iceoryx()?;
        let name = Self::node_name(mission, name);
        let node_name = NodeName::new(&name).map_err(|e| bad(format!("node name `{name}`"), e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&c)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| bad("cannot create the node", e))?;
        let cleaned = node.try_cleanup_dead_nodes();
        Ok(Self {
            node,
            mission,
            config: c,
            bus_config: config.clone(),
            cleaned: (cleaned.cleanups as usize, cleaned.failed_cleanups as usize),
        })
    }

    /// The records of dead nodes (an earlier run killed) this node removed when it was
    /// created, and those it failed to remove: (removed, failed). A failed one is someone
    /// else's to remove (another user's, or a live process's files): it never blocks a start,
    /// but a node prints it.
    pub fn cleaned_up(&self) -> (usize, usize) {
        self.cleaned
    }

    /// Removes the records of dead nodes now (e.g. of a node found dead): (removed, failed).
    pub fn clean_up_dead_nodes(&self) -> (usize, usize) {
        let c = self.node.try_cleanup_dead_nodes();
        (c.cleanups as usize, c.failed_cleanups as usize)
    }

    fn node_name(mission: u64, name: &str) -> String {
        format!("{name}-{mission:016x}")
    }

    /// Whether a live node of this mission named `name` exists (a process killed with SIGKILL
    /// shows as dead at once: iceoryx2 watches its owner process).
    pub fn alive(&self, name: &str) -> Result<bool, BusError> {
        let wanted = Self::node_name(self.mission, name);
        let mut found = false;
        Node::<Ipc>::list(&self.config, |state| {
            if let NodeState::Alive(view) = &state
                && view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_bytes() == wanted.as_bytes())
            {
                found = true;
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })
        .map_err(|e| bad("cannot list the nodes", e))?;
        Ok(found)
    }

    /// The configuration this bus was made with (for another node of the same process).
    pub fn bus_config(&self) -> &BusConfig {
        &self.bus_config
    }

    /// The mission id.
    pub fn mission(&self) -> u64 {
        self.mission
    }

    fn names(&self, topic: &str) -> Result<(ServiceName, ServiceName), BusError> {
        let data = service_name(self.mission, topic);
        let wake = format!("{data}/wake");
        let n = |s: &str| ServiceName::new(s).map_err(|e| bad(format!("service name `{s}`"), e));
        Ok((n(&data)?, n(&wake)?))
    }

    fn pubsub<T: Debug + ZeroCopySend + 'static>(
        &self,
        name: &ServiceName,
        topic: &str,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>, BusError>
    {
        // The log stream may fall behind for a while (a recorder writing to disk) and has one
        // subscriber; the control topics hold little and may have several.
        let (subscribers, buffer) = if topic == crate::msg::RECORDS {
            (2, crate::msg::RECORD_BUFFER)
        } else {
            (8, 64)
        };
        self.node
            .service_builder(name)
            .publish_subscribe::<T>()
            .max_publishers(4)
            .max_subscribers(subscribers)
            .subscriber_max_buffer_size(buffer)
            .history_size(0)
            .open_or_create()
            .map_err(|e| bad(format!("service {name}"), e))
    }

    fn event(
        &self,
        name: &ServiceName,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, BusError> {
        self.node
            .service_builder(name)
            .event()
            .max_notifiers(8)
            .max_listeners(8)
            .open_or_create()
            .map_err(|e| bad(format!("event service {name}"), e))
    }

    /// The sending end of `topic`.
    pub fn sender<T: Debug + ZeroCopySend + 'static>(
        &self,
        topic: &str,
    ) -> Result<Sender<T>, BusError> {
        let (data, wake) = self.names(topic)?;
        let service = self.pubsub::<T>(&data, topic)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| bad(format!("publisher of {topic}"), e))?;
        let notifier = self
            .event(&wake)?
            .notifier_builder()
            .create()
            .map_err(|e| bad(format!("notifier of {topic}"), e))?;
        Ok(Sender {
            service,
            publisher,
            notifier,
        })
    }

    /// The receiving end of `topic`.
    pub fn receiver<T: Debug + ZeroCopySend + 'static>(
        &self,
        topic: &str,
    ) -> Result<Receiver<T>, BusError> {
        let (data, wake) = self.names(topic)?;
        let subscriber = self
            .pubsub::<T>(&data, topic)?
            .subscriber_builder()
            .create()
            .map_err(|e| bad(format!("subscriber of {topic}"), e))?;
        let listener = self
            .event(&wake)?
            .listener_builder()
            .create()
            .map_err(|e| bad(format!("listener of {topic}"), e))?;
        Ok(Receiver {
            subscriber,
            listener,
        })
    }
}

impl Bus {
    fn images_service(
        &self,
        name: &ServiceName,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ImageHeader>,
        BusError,
    > {
        // An image is megabytes: the world's publisher and one subscriber (two while a
        // restarted autopilot replaces a dead one), each holding at most one image beyond the
        // one it reads (the newest replaces an unread one), no history.
        self.node
            .service_builder(name)
            .publish_subscribe::<[u8]>()
            .user_header::<ImageHeader>()
            .max_publishers(1)
            .max_subscribers(2)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(true)
            .history_size(0)
            .open_or_create()
            .map_err(|e| bad(format!("service {name}"), e))
    }

    /// The sending end of the images' topic `topic`, for images of at most `max_bytes`.
    pub fn image_sender(&self, topic: &str, max_bytes: usize) -> Result<ImageSender, BusError> {
        let (data, wake) = self.names(topic)?;
        let publisher = self
            .images_service(&data)?
            .publisher_builder()
            .initial_max_slice_len(max_bytes.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| {
                bad(
                    format!("publisher of {topic} ({max_bytes} bytes an image)"),
                    e,
                )
            })?;
        let notifier = self
            .event(&wake)?
            .notifier_builder()
            .create()
            .map_err(|e| bad(format!("notifier of {topic}"), e))?;
        Ok(ImageSender {
            publisher,
            notifier,
            max_bytes,
        })
    }

    /// The receiving end of the images' topic `topic`.
    pub fn image_receiver(&self, topic: &str) -> Result<ImageReceiver, BusError> {
        let (data, _) = self.names(topic)?;
        let subscriber = self
            .images_service(&data)?
            .subscriber_builder()
            .create()
            .map_err(|e| bad(format!("subscriber of {topic}"), e))?;
        Ok(ImageReceiver { subscriber })
    }
}

impl ImageSender {
    /// Publishes `pixels` behind `header` (copied into shared memory once) and wakes the
    /// receivers. An image larger than the set-up's is refused.
    pub fn send(&self, header: ImageHeader, pixels: &[u8]) -> Result<(), BusError> {
        if pixels.len() > self.max_bytes {
            return Err(BusError(format!(
                "an image of {} bytes is larger than the {} the images' topic was set up for",
                pixels.len(),
                self.max_bytes
            )));
        }
        let mut sample = self
            .publisher
            .loan_slice_uninit(pixels.len())
            .map_err(|e| bad("cannot loan an image", e))?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(pixels)
            .send()
            .map_err(|e| bad("cannot publish an image", e))?;
        self.notifier
            .notify()
            .map_err(|e| bad("cannot notify", e))?;
        Ok(())
    }
}

impl ImageReceiver {
    /// The next image received, if any (only the newest is kept).
    pub fn try_recv(&self) -> Result<Option<ImageSample>, BusError> {
        self.subscriber
            .receive()
            .map_err(|e| bad("cannot receive an image", e))
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Sender<T> {
    /// How many receivers of the topic are connected now.
    pub fn receivers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Publishes `msg` and wakes the receivers.
    pub fn send(&self, msg: T) -> Result<(), BusError> {
        self.publisher
            .send_copy(msg)
            .map_err(|e| bad("cannot publish", e))?;
        self.notifier
            .notify()
            .map_err(|e| bad("cannot notify", e))?;
        Ok(())
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    /// The next message received, if any (oldest first).
    pub fn try_recv(&self) -> Result<Option<T>, BusError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(|e| bad("cannot receive", e))?
            .map(|s| *s))
    }

    /// Whether a message is waiting to be received.
    pub fn pending(&self) -> Result<bool, BusError> {
        self.subscriber
            .has_samples()
            .map_err(|e| bad("cannot look for messages", e))
    }

    /// Spins (without sleeping) for up to `budget` until a message is waiting; returns whether
    /// one is. With a budget of zero it only looks once. See [`spin_until`].
    pub fn spin(&self, budget: Duration) -> Result<bool, BusError> {
        spin_until(budget, || self.pending())
    }

    /// Sleeps until a sender has published or `timeout` has passed; returns whether woken.
    /// A signal that interrupts the sleep (e.g. `SIGSTOP`/`SIGCONT`) counts as a wake-up with
    /// nothing received: the caller looks again.
    pub fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        // A zero timeout only looks. A timeout under a microsecond would reach the socket
        // layer as a zero receive timeout, which means "block forever" (a world that spun to
        // within a few hundred ns of its deadline hung so): wait at least SHORTEST_WAIT.
        let outcome = if timeout.is_zero() {
            self.listener.try_wait(|_| {})
        } else {
            self.listener.timed_wait(|_| {}, timeout.max(SHORTEST_WAIT))
        };
        match outcome {
            Ok(n) => Ok(n > 0),
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(false),
            Err(e) => Err(bad("cannot wait", e)),
        }
    }
}

/// The shortest sleep a wait makes (a shorter, non-zero timeout is rounded up to it).
pub const SHORTEST_WAIT: Duration = Duration::from_micros(10);

/// The runtime's default spin budget before a receiver sleeps on its event ([`spin_until`]):
/// longer than the other side's usual work on a tick (the world's physics step, about 50 µs;
/// the autopilot's tracker, about 1 µs), so that in lock step the next message is usually
/// seen at once (about 1.5 µs for the exchange, against some 60 µs through a sleep and a
/// wake-up); when it is not (a trajectory solve), the spin costs 0.1 ms of one core.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(100);

/// Spins on `ready` for up to `budget` (checking at least once); returns whether it became
/// true. This is the first, bounded phase of every wait of the runtime's nodes: waking a
/// sleeping thread through an event costs tens of microseconds (a system call on each side
/// and a context switch), while an answer that comes within the budget is seen at once.
/// After the budget the caller sleeps on the event as before (event-driven, never an
/// unbounded busy poll); a budget of zero turns the spin off.
pub fn spin_until(
    budget: Duration,
    mut ready: impl FnMut() -> Result<bool, BusError>,
) -> Result<bool, BusError> {
    if ready()? {
        return Ok(true);
    }
    if budget.is_zero() {
        return Ok(false);
    }
    let t0 = std::time::Instant::now();
    loop {
        std::hint::spin_loop();
        if ready()? {
            return Ok(true);
        }
        if t0.elapsed() >= budget {
            return Ok(false);
        }
    }
}

/// A bounded log of per-tick durations (set-up allocates it; recording never does): how long
/// each tick's exchange took, by sequence number. Beyond its capacity it counts and drops.
#[derive(Debug, Clone, Default)]
pub struct TickTimes {
    seq: Vec<u64>,
    nanos: Vec<u64>,
    dropped: u64,
}

impl TickTimes {
    /// Room for `capacity` ticks.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            seq: Vec::with_capacity(capacity),
            nanos: Vec::with_capacity(capacity),
            dropped: 0,
        }
    }

    /// Records tick `seq`'s duration (dropped and counted when full).
    pub fn record(&mut self, seq: u64, d: Duration) {
        if self.seq.len() < self.seq.capacity() {
            self.seq.push(seq);
            self.nanos
                .push(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        } else {
            self.dropped += 1;
        }
    }

    /// The ticks recorded, in order: (sequence number, duration).
    pub fn iter(&self) -> impl Iterator<Item = (u64, Duration)> + '_ {
        self.seq
            .iter()
            .zip(&self.nanos)
            .map(|(&s, &n)| (s, Duration::from_nanos(n)))
    }

    /// How many ticks were recorded.
    pub fn len(&self) -> usize {
        self.seq.len()
    }

    /// Whether none was.
    pub fn is_empty(&self) -> bool {
        self.seq.is_empty()
    }

    /// How many did not fit.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// Something a [`Waiter`] can sleep on: a receiver's wake-up event.
pub trait Wakeable {
    /// The event listener beside the receiver's service.
    fn listener(&self) -> &Listener<Ipc>;
    /// Whether a message is waiting to be received.
    fn pending(&self) -> Result<bool, BusError>;
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Wakeable for Receiver<T> {
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
    fn pending(&self) -> Result<bool, BusError> {
        Receiver::pending(self)
    }
}

/// Sleeps on several receivers at once (an iceoryx2 WaitSet over their wake-up events): the
/// world waits for the autopilot's answer and its heartbeat in one call.
pub struct Waiter {
    ws: iceoryx2::waitset::WaitSet<Ipc>,
}

impl Debug for Waiter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Waiter").finish()
    }
}

impl Waiter {
    /// A waiter (its own WaitSet).
    pub fn new() -> Result<Self, BusError> {
        let ws = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| bad("cannot create a WaitSet", e))?;
        Ok(Self { ws })
    }

    /// Spins for up to `budget` until one of `on` has a message waiting ([`spin_until`]);
    /// returns whether one has.
    pub fn spin(&self, on: &[&dyn Wakeable], budget: Duration) -> Result<bool, BusError> {
        spin_until(budget, || {
            for w in on {
                if w.pending()? {
                    return Ok(true);
                }
            }
            Ok(false)
        })
    }

    /// Sleeps until one of `on` has been sent to, or `timeout` has passed; returns whether
    /// woken by a sender. (The wake-ups are consumed; the messages stay to be received.)
    pub fn wait(&self, on: &[&dyn Wakeable], timeout: Duration) -> Result<bool, BusError> {
        let mut guards = Vec::with_capacity(on.len());
        for w in on {
            guards.push(
                self.ws
                    .attach_notification(w.listener())
                    .map_err(|e| bad("cannot attach to the WaitSet", e))?,
            );
        }
        let mut woken = false;
        self.ws
            .wait_and_process_once_with_timeout(
                |_| {
                    woken = true;
                    CallbackProgression::Continue
                },
                timeout.max(SHORTEST_WAIT),
            )
            .map_err(|e| bad("cannot wait on the WaitSet", e))?;
        drop(guards);
        if woken {
            for w in on {
                match w.listener().try_wait(|_| {}) {
                    Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                    Err(e) => return Err(bad("cannot take the wake-ups", e)),
                }
            }
        }
        Ok(woken)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_spin_ends_when_ready_or_after_its_budget_and_a_zero_budget_looks_once() {
        let mut looks = 0;
        assert!(
            spin_until(Duration::from_secs(10), || {
                looks += 1;
                Ok(looks == 3)
            })
            .unwrap()
        );
        assert_eq!(looks, 3);
        let t0 = std::time::Instant::now();
        assert!(!spin_until(Duration::from_micros(200), || Ok(false)).unwrap());
        assert!(t0.elapsed() >= Duration::from_micros(200));
        let mut looks = 0;
        assert!(
            !spin_until(Duration::ZERO, || {
                looks += 1;
                Ok(false)
            })
            .unwrap()
        );
        assert_eq!(looks, 1);
        assert!(spin_until(Duration::ZERO, || Err(BusError("gone".into()))).is_err());
    }

    #[test]
    fn a_wait_of_under_a_microsecond_returns_instead_of_blocking() {
        // (On its own thread: a wait that blocks for good fails the test instead of hanging it.)
        let (done, finished) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let root = std::env::temp_dir().join(format!("apsbus-{}", std::process::id()));
            let cfg = BusConfig {
                prefix: format!("apsbus_{}_", std::process::id()),
                root: Some(root.clone()),
            };
            let bus = Bus::new(7, "waiter", &cfg).unwrap();
            let rx = bus
                .receiver::<crate::msg::MotorMsg>(crate::msg::MOTORS)
                .unwrap();
            for timeout in [
                Duration::ZERO,
                Duration::from_nanos(300),
                Duration::from_micros(2),
            ] {
                assert!(!rx.wait(timeout).unwrap());
            }
            drop((rx, bus));
            if let Ok(entries) = std::fs::read_dir("/dev/shm") {
                for e in entries.flatten() {
                    if e.file_name().to_string_lossy().starts_with(&cfg.prefix) {
                        let _ = std::fs::remove_file(e.path());
                    }
                }
            }
            let _ = std::fs::remove_dir_all(root);
            let _ = done.send(());
        });
        assert!(
            finished.recv_timeout(Duration::from_secs(20)).is_ok(),
            "a wait of under a microsecond blocked"
        );
    }

    #[test]
    fn tick_times_keep_their_capacity_and_count_what_did_not_fit() {
        let mut t = TickTimes::with_capacity(2);
        for seq in 0..5 {
            t.record(seq, Duration::from_nanos(seq * 10));
        }
        assert_eq!(t.len(), 2);
        assert_eq!(t.dropped(), 3);
        assert_eq!(
            t.iter().collect::<Vec<_>>(),
            vec![(0, Duration::ZERO), (1, Duration::from_nanos(10))]
        );
        assert!(TickTimes::default().is_empty());
    }
}
