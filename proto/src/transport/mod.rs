//! The thin typed layer over iceoryx2: domains, nodes, publishers and subscribers of encoded
//! [`Envelope`]s, and event wake-ups. This is the only module of the workspace that names
//! `iceoryx2`; the process shells of `world`, `agent` and `broker` use it and nothing else.
//!
//! Guarantees it gives its users:
//! - **isolation**: a [`Domain`] sets iceoryx2's file prefix and root path, so two domains never
//!   share a resource, and [`Domain::remove_leftovers`] deletes what a domain left behind;
//! - **no silent loss**: services are created without safe overflow; a sample that does not
//!   fit a subscriber's buffer is counted, logged as an error and reported by [`Outlet::send`];
//! - **no spinning**: [`Sleeper::sleep`] blocks on an iceoryx2 event listener with a finite
//!   timeout, so a lost wake-up costs at most one timeout and never a hang.

use crate::codec::{self, DecodeError, Envelope};
use iceoryx2::node::NodeView;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
mod wake;
use thiserror::Error;
pub use wake::{Bell, Ipc, Ringer, Sleeper, Wake, TIMER_EVENT, TIMER_PERIOD};

/// Why a process that follows the world's ticks (an agent or the broker) failed.
#[derive(Debug, Error)]
pub enum FollowerError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The world process is gone.
    #[error("the world process is gone (last tick seen: {0})")]
    WorldGone(u64),
    /// SIGINT or SIGTERM.
    #[error("stopped by a termination signal")]
    Terminated,
}

/// A failure of the transport, with the service or node it concerns.
#[derive(Debug, Error)]
pub enum TransportError {
    /// The domain name is not usable as a file prefix.
    #[error(
        "domain `{0}`: use 1 to {MAX_DOMAIN_LEN} characters of a-z, A-Z, 0-9, '-' and '_' \
         (iceoryx2's event sockets carry the name twice in a path of at most 107 bytes)"
    )]
    BadDomain(String),
    /// The node could not be created.
    #[error("cannot create node `{name}` in domain `{domain}`: {detail}")]
    NodeCreate {
        /// The node name.
        name: String,
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// A service or port could not be opened or created.
    #[error("service `{service}`: {detail}")]
    Service {
        /// The service name.
        service: String,
        /// What failed.
        detail: String,
    },
    /// A sample could not be sent (or not to every subscriber).
    #[error("send on `{service}` failed: {detail}")]
    Send {
        /// The service name.
        service: String,
        /// What failed.
        detail: String,
    },
    /// Receiving failed.
    #[error("receive on `{service}` failed: {detail}")]
    Receive {
        /// The service name.
        service: String,
        /// What failed.
        detail: String,
    },
    /// Waiting failed.
    #[error("wait failed: {0}")]
    Wait(String),
    /// Listing the domain's nodes failed.
    #[error("listing nodes failed: {0}")]
    List(String),
}

/// An isolated iceoryx2 domain: every resource of a run carries its prefix and lives under its
/// root path.
#[derive(Clone, Debug)]
pub struct Domain {
    name: String,
    config: Config,
}

/// The directory under which every domain's root path lives.
pub const ROOT_BASE: &str = "/tmp/iceoryx2/rw";

/// The longest domain name: an event socket's path is `ROOT_BASE/<name>/rw_<name>_<39-digit
/// id>.event`, 67 + 2 · len bytes, and a Unix socket path holds at most 107.
pub const MAX_DOMAIN_LEN: usize = 20;

impl Domain {
    /// A domain of this name; errors when the name is not a safe file prefix.
    pub fn new(name: &str) -> Result<Domain, TransportError> {
        let ok = !name.is_empty()
            && name.len() <= MAX_DOMAIN_LEN
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            return Err(TransportError::BadDomain(name.to_string()));
        }
        let mut config = Config::default();
        let prefix = format!("rw_{name}_");
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|_| TransportError::BadDomain(name.to_string()))?;
        let root = format!("{ROOT_BASE}/{name}/");
        config.global.set_root_path(
            &Path::new(root.as_bytes()).map_err(|_| TransportError::BadDomain(name.to_string()))?,
        );
        // A node going down would otherwise clean up the domain's dead nodes, and one caught
        // without readable details with iceoryx2's global default config: the wrong domain, and
        // a "No config file was loaded" warning in the process's log at random. Dead nodes are
        // cleaned by `Domain::nodes` (with their own config) and the launcher cleans the
        // domain at the end of a run.
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        Ok(Domain {
            name: name.to_string(),
            config,
        })
    }

    /// A fresh domain name, unique on this machine: `tag` (cut to 4 characters), then the pid
    /// and the clock in base 36, at most 20 characters in all.
    pub fn unique_name(tag: &str) -> String {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        let tag: String = tag.chars().take(4).collect();
        format!(
            "{tag}-{}-{}",
            base36(std::process::id() as u64),
            base36(nanos % 36u64.pow(8))
        )
    }

    /// The domain's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The file prefix of every shared-memory object of the domain.
    pub fn prefix(&self) -> String {
        format!("rw_{}_", self.name)
    }

    /// The domain's root directory (node and service records, event sockets).
    pub fn root(&self) -> PathBuf {
        PathBuf::from(format!("{ROOT_BASE}/{}", self.name))
    }

    /// The state of every node of the domain by name, without creating a node. Dead nodes'
    /// stale resources (ports, shared memory) are removed on the way, with the dead node's own
    /// config.
    pub fn nodes(&self) -> Result<Vec<(String, PeerState)>, TransportError> {
        let mut found = Vec::new();
        let mut dead = Vec::new();
        Node::<Ipc>::list(&self.config, |state| {
            match state {
                NodeState::Alive(view) => {
                    if let Some(d) = view.details() {
                        found.push((d.name().to_string(), PeerState::Alive));
                    }
                }
                NodeState::Dead(view) => {
                    // Only a dead node whose details are readable is cleaned up: without them
                    // iceoryx2 would clean with its global default config, not this domain's
                    // (and, loading that config mid-run, log a "No config file was loaded"
                    // warning into the logs at random). A node caught while it removes its own
                    // files has no details; the launcher cleans the domain at the end anyway.
                    if let Some(d) = view.details() {
                        found.push((d.name().to_string(), PeerState::Dead));
                        dead.push(view);
                    }
                }
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|e| TransportError::List(format!("{e:?}")))?;
        for view in dead {
            if let Err(e) = view.try_remove_stale_resources() {
                tracing::debug!(error = ?e, "stale_resources_not_removed");
            }
        }
        Ok(found)
    }

    /// The names of the domain's live nodes (a domain with none is free to use or clean).
    pub fn live_nodes(&self) -> Vec<String> {
        self.nodes()
            .unwrap_or_default()
            .into_iter()
            .filter(|(_, s)| *s == PeerState::Alive)
            .map(|(n, _)| n)
            .collect()
    }

    /// Every file or directory the domain owns right now: `/dev/shm/<prefix>*`, and the root
    /// directory if it exists.
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let prefix = self.prefix();
        let mut found: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .map(|e| e.path())
            .collect();
        let root = self.root();
        if root.exists() {
            found.push(root);
        }
        found.sort();
        found
    }

    /// Deletes every leftover of the domain (run it only when no process of the domain is alive).
    /// Returns how many entries it removed.
    pub fn remove_leftovers(&self) -> std::io::Result<usize> {
        let mut removed = 0;
        for path in self.leftovers() {
            let result = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            match result {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
        Ok(removed)
    }
}

fn base36(mut v: u64) -> String {
    let digits = b"0123456789abcdefghijklmnopqrstuvwxyz";
    let mut out = Vec::new();
    loop {
        out.push(digits[(v % 36) as usize]);
        v /= 36;
        if v == 0 {
            break;
        }
    }
    out.reverse();
    String::from_utf8(out).expect("ascii")
}

/// The shape of a publish-subscribe service. Everyone who opens a service passes the same
/// shape, so `open_or_create` never fails on mismatched limits.
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    /// Publishers at most.
    pub publishers: usize,
    /// Subscribers at most.
    pub subscribers: usize,
    /// Nodes at most.
    pub nodes: usize,
    /// Samples a subscriber queues per publisher.
    pub buffer: usize,
}

impl Shape {
    /// A service with one writer (world or broker) and one reader per agent, for `agents` agents:
    /// room for a restarted agent's ports beside its dead predecessor's until those are removed.
    pub fn one_to_one() -> Shape {
        Shape {
            publishers: 2,
            subscribers: 4,
            nodes: 8,
            buffer: 16,
        }
    }

    /// The steps service: every agent publishes, broker and world read.
    pub fn many_to_few(agents: usize) -> Shape {
        Shape {
            publishers: 2 * agents + 8,
            subscribers: 4,
            nodes: 2 * agents + 12,
            buffer: 16,
        }
    }
}

/// One process's presence in a domain: an iceoryx2 node and the ports it opens.
pub struct Endpoint {
    node: Node<Ipc>,
    domain: Domain,
    undeliverable: Arc<AtomicU64>,
}

/// Whether a peer process's node is there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeerState {
    /// Its node is alive.
    Alive,
    /// Its process died; its stale resources were removed just now.
    Dead,
    /// No node of that name.
    Absent,
}

impl Endpoint {
    /// Creates the node `name` in `domain`. The node handles SIGINT and SIGTERM: a waiting
    /// [`Bell::sleep`] then returns [`Wake::Terminate`].
    pub fn create(domain: &Domain, name: &str) -> Result<Endpoint, TransportError> {
        let err = |detail: String| TransportError::NodeCreate {
            name: name.to_string(),
            domain: domain.name.clone(),
            detail,
        };
        let node_name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&domain.config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .map_err(|e| err(format!("{e:?}")))?;
        Ok(Endpoint {
            node,
            domain: domain.clone(),
            undeliverable: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Samples that could not be delivered because a subscriber's queue was full, so far.
    pub fn undeliverable(&self) -> u64 {
        self.undeliverable.load(Ordering::Relaxed)
    }

    fn service_name(service: &str) -> Result<ServiceName, TransportError> {
        ServiceName::new(service).map_err(|e| TransportError::Service {
            service: service.to_string(),
            detail: format!("bad name: {e:?}"),
        })
    }

    fn pubsub(
        &self,
        service: &str,
        shape: Shape,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>,
        TransportError,
    > {
        self.node
            .service_builder(&Self::service_name(service)?)
            .publish_subscribe::<[u8]>()
            .enable_safe_overflow(false)
            .max_publishers(shape.publishers)
            .max_subscribers(shape.subscribers)
            .max_nodes(shape.nodes)
            .subscriber_max_buffer_size(shape.buffer)
            .history_size(0)
            .open_or_create()
            .map_err(|e| TransportError::Service {
                service: service.to_string(),
                detail: format!("open or create: {e:?}"),
            })
    }

    /// A publisher of envelopes on `service`.
    pub fn outlet(&self, service: &str, shape: Shape) -> Result<Outlet, TransportError> {
        let factory = self.pubsub(service, shape)?;
        let counter = self.undeliverable.clone();
        let name = service.to_string();
        let publisher = factory
            .publisher_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .set_backpressure_handler(move |info: &BackpressureInfo| {
                counter.fetch_add(1, Ordering::Relaxed);
                tracing::error!(
                    service = %name,
                    receiver_port = info.receiver_port_id,
                    "subscriber_queue_full"
                );
                BackpressureAction::DiscardDataAndFail
            })
            .create()
            .map_err(|e| TransportError::Service {
                service: service.to_string(),
                detail: format!("publisher: {e:?}"),
            })?;
        Ok(Outlet {
            publisher,
            service: service.to_string(),
            buf: Vec::with_capacity(4096),
        })
    }

    /// A subscriber of envelopes on `service`.
    pub fn inlet(&self, service: &str, shape: Shape) -> Result<Inlet, TransportError> {
        let factory = self.pubsub(service, shape)?;
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(shape.buffer)
            .create()
            .map_err(|e| TransportError::Service {
                service: service.to_string(),
                detail: format!("subscriber: {e:?}"),
            })?;
        Ok(Inlet {
            subscriber,
            service: service.to_string(),
        })
    }

    fn event(
        &self,
        service: &str,
        peers: usize,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, TransportError> {
        self.node
            .service_builder(&Self::service_name(service)?)
            .event()
            .max_notifiers(peers)
            .max_listeners(4)
            .max_nodes(peers + 8)
            .event_id_max_value(TIMER_EVENT)
            .open_or_create()
            .map_err(|e| TransportError::Service {
                service: service.to_string(),
                detail: format!("open or create event: {e:?}"),
            })
    }

    /// The listening side of the wake-up event `service`; `peers` bounds its notifiers.
    pub fn bell(&self, service: &str, peers: usize) -> Result<Bell, TransportError> {
        let listener = self
            .event(service, peers)?
            .listener_builder()
            .create()
            .map_err(|e| TransportError::Service {
                service: service.to_string(),
                detail: format!("listener: {e:?}"),
            })?;
        Ok(Bell {
            listener,
            domain: self.domain.clone(),
            service: service.to_string(),
            peers,
            node: self.node.name().to_string(),
        })
    }

    /// The notifying side of the wake-up event `service`.
    pub fn ringer(&self, service: &str, peers: usize) -> Result<Ringer, TransportError> {
        let notifier = self
            .event(service, peers)?
            .notifier_builder()
            .create()
            .map_err(|e| TransportError::Service {
                service: service.to_string(),
                detail: format!("notifier: {e:?}"),
            })?;
        Ok(Ringer {
            notifier,
            service: service.to_string(),
        })
    }

    /// The state of every node of the domain by name. Dead nodes' stale resources (their ports,
    /// shared memory) are removed on the way, so a dead process never blocks a service.
    pub fn peers(&self) -> Result<Vec<(String, PeerState)>, TransportError> {
        self.domain.nodes()
    }

    /// The state of the node called `name` (alive wins over a dead predecessor of that name).
    pub fn peer(&self, name: &str) -> Result<PeerState, TransportError> {
        Ok(state_of(&self.peers()?, name))
    }
}

/// The state of the node called `name` in a listing from [`Endpoint::peers`]: alive wins over
/// a dead predecessor of the same name, and a name not listed is absent.
pub fn state_of(peers: &[(String, PeerState)], name: &str) -> PeerState {
    let mut state = PeerState::Absent;
    for (n, s) in peers {
        if n == name && state != PeerState::Alive {
            state = *s;
        }
    }
    state
}

/// A publisher of encoded envelopes.
pub struct Outlet {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], ()>,
    service: String,
    buf: Vec<u8>,
}

impl Outlet {
    /// Encodes and sends `envelope` to every subscriber. An error means at least one subscriber
    /// did not get it (its queue was full, which is logged, or the connection broke).
    pub fn send(&mut self, envelope: &Envelope) -> Result<usize, TransportError> {
        codec::encode(envelope, &mut self.buf);
        self.send_bytes_buffered()
    }

    /// Sends raw bytes as they are (for tests that feed foreign or corrupt data).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<usize, TransportError> {
        self.buf.clear();
        self.buf.extend_from_slice(bytes);
        self.send_bytes_buffered()
    }

    fn send_bytes_buffered(&mut self) -> Result<usize, TransportError> {
        let err = |detail: String| TransportError::Send {
            service: self.service.clone(),
            detail,
        };
        let sample = self
            .publisher
            .loan_slice_uninit(self.buf.len())
            .map_err(|e| err(format!("loan of {} bytes: {e:?}", self.buf.len())))?;
        let sample = sample.write_from_slice(&self.buf);
        sample.send().map_err(|e| err(format!("{e:?}")))
    }
}

/// A subscriber of encoded envelopes.
pub struct Inlet {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], ()>,
    service: String,
}

impl Inlet {
    /// Receives one sample, if any, and decodes it. The outer error is the transport's; the
    /// inner one says why the bytes did not decode (the sample is consumed either way).
    pub fn receive(&self) -> Result<Option<Result<Envelope, DecodeError>>, TransportError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(codec::decode(sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(TransportError::Receive {
                service: self.service.clone(),
                detail: format!("{e:?}"),
            }),
        }
    }

    /// The service name, for logs.
    pub fn service(&self) -> &str {
        &self.service
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::codec::{Message, Origin};
    use crate::ids::Tick;

    struct Scratch(Domain);
    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = self.0.remove_leftovers();
        }
    }

    fn scratch(tag: &str) -> Scratch {
        Scratch(Domain::new(&Domain::unique_name(tag)).unwrap())
    }

    fn hello(seq: u32) -> Envelope {
        Envelope {
            from: Origin::World,
            tick: Tick(1),
            seq,
            body: Message::Hello(crate::agent_to_broker::Hello { pid: 1 }),
        }
    }

    #[test]
    fn a_bell_wakes_on_a_ring_and_on_its_timer() {
        let d = scratch("bell");
        {
            let ep = Endpoint::create(&d.0, "sut").unwrap();
            let bell = ep.bell("test/wake", 4).unwrap();
            let ringer = ep.ringer("test/wake", 4).unwrap();
            bell.with_sleeper(|s| {
                assert_eq!(
                    s.sleep(TIMER_PERIOD).unwrap(),
                    Wake::Timeout,
                    "the timer ends a sleep"
                );
                ringer.ring().unwrap();
                assert_eq!(s.sleep(TIMER_PERIOD).unwrap(), Wake::Notified);
                ringer.ring().unwrap();
                ringer.ring().unwrap();
                assert_eq!(
                    s.sleep(TIMER_PERIOD).unwrap(),
                    Wake::Notified,
                    "rings coalesce"
                );
            })
            .unwrap();
        }
        assert!(
            d.0.nodes().unwrap().is_empty(),
            "the timer's node is gone too"
        );
    }

    #[test]
    fn samples_arrive_in_order_and_a_full_queue_is_an_error_that_is_counted() {
        let d = scratch("queue");
        let ep = Endpoint::create(&d.0, "sut").unwrap();
        let shape = Shape {
            publishers: 2,
            subscribers: 2,
            nodes: 4,
            buffer: 4,
        };
        let mut out = ep.outlet("test/queue", shape).unwrap();
        let inlet = ep.inlet("test/queue", shape).unwrap();
        for k in 0..4 {
            assert_eq!(out.send(&hello(k)).unwrap(), 1);
        }
        assert!(out.send(&hello(4)).is_err(), "a fifth sample does not fit");
        assert_eq!(ep.undeliverable(), 1);
        for k in 0..4 {
            assert_eq!(inlet.receive().unwrap().unwrap().unwrap().seq, k);
        }
        assert!(
            inlet.receive().unwrap().is_none(),
            "nothing was overwritten or invented"
        );
        out.send_raw(b"garbage").unwrap();
        assert!(
            inlet.receive().unwrap().unwrap().is_err(),
            "garbage decodes to an error"
        );
    }

    #[test]
    fn generated_domain_names_are_valid_and_distinct() {
        let a = Domain::unique_name("run");
        std::thread::sleep(std::time::Duration::from_millis(1));
        let b = Domain::unique_name("run");
        assert_ne!(a, b);
        assert!(a.len() <= MAX_DOMAIN_LEN, "{a}");
        Domain::new(&a).unwrap();
    }

    #[test]
    fn unsafe_or_too_long_domain_names_are_refused() {
        for bad in [
            "",
            "a/b",
            "a b",
            "x".repeat(MAX_DOMAIN_LEN + 1).as_str(),
            "..",
            "é",
        ] {
            assert!(Domain::new(bad).is_err(), "{bad:?}");
        }
        assert!(Domain::new(&"x".repeat(MAX_DOMAIN_LEN)).is_ok());
    }
}
