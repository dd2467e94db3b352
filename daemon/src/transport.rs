//! The iceoryx2 bridge shared by `revctld` and the live client commands
//! (`revctl watch|status|demo|simulate --publish|inject`, which include this
//! file): the clock, the configuration file, the node and every service with
//! the quality of service both sides must agree on. Every error names the
//! service it is about.

#![allow(dead_code)] // each binary uses its own part

use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};
use revctl::config::DaemonConfig;
use revctl::description::{Description, DescriptionRequest};
use revctl::msg::{Hypothesis, JointState, Status, StatusRequest};

/// The service type: inter-process, ports stay on one thread.
pub type Svc = ipc::Service;
/// Publisher / subscriber of joint states.
pub type JointStatePublisher = Publisher<Svc, JointState, ()>;
/// Subscriber of joint states.
pub type JointStateSubscriber = Subscriber<Svc, JointState, ()>;
/// Publisher of hypotheses.
pub type HypothesisPublisher = Publisher<Svc, Hypothesis, ()>;
/// Subscriber of hypotheses.
pub type HypothesisSubscriber = Subscriber<Svc, Hypothesis, ()>;
/// The daemon's status server.
pub type StatusServer = Server<Svc, StatusRequest, (), Status, ()>;
/// A status client.
pub type StatusClient = Client<Svc, StatusRequest, (), Status, ()>;
/// The daemon's description server.
pub type DescriptionServer = Server<Svc, DescriptionRequest, (), Description, ()>;
/// A description client.
pub type DescriptionClient = Client<Svc, DescriptionRequest, (), Description, ()>;

/// Buffer of a hypothesis subscriber (`revctl watch`).
pub const HYPOTHESIS_BUFFER: usize = 64;
/// Environment variable naming the daemon configuration for the clients.
pub const CONFIG_ENV: &str = "REVCTL_CONFIG";

/// CLOCK_MONOTONIC now, in nanoseconds: the time base of every stamp.
pub fn now_ns() -> u64 {
    clock(libc::CLOCK_MONOTONIC)
}

/// CLOCK_REALTIME now, in nanoseconds since the Unix epoch.
pub fn unix_now_ns() -> u64 {
    clock(libc::CLOCK_REALTIME)
}

fn clock(id: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; both clocks exist on Linux.
    let rc = unsafe { libc::clock_gettime(id, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The configuration file in force: `path`, else the file named by
/// `REVCTL_CONFIG`; `None`: the embedded one.
pub fn config_file(path: Option<&Path>) -> Option<PathBuf> {
    path.map(Path::to_path_buf)
        .or_else(|| std::env::var_os(CONFIG_ENV).map(PathBuf::from))
}

/// The configuration: `path`, else the file named by `REVCTL_CONFIG`, else
/// the embedded `config/daemon.toml`. Returns it with where it came from.
pub fn load_config(path: Option<&Path>) -> Result<(DaemonConfig, String)> {
    match config_file(path) {
        None => Ok((
            DaemonConfig::default(),
            "built-in config/daemon.toml".into(),
        )),
        Some(p) => {
            let text = std::fs::read_to_string(&p)
                .with_context(|| format!("file {}: cannot read", p.display()))?;
            let c =
                DaemonConfig::from_toml(&text).with_context(|| format!("file {}", p.display()))?;
            Ok((c, format!("file {}", p.display())))
        }
    }
}

/// iceoryx2's own log: errors only unless `IOX2_LOG_LEVEL` says otherwise
/// (our errors carry iceoryx2's error values).
pub fn init_iceoryx_log() {
    set_log_level_from_env_or(LogLevel::Fatal);
}

/// An iceoryx2 error as anyhow, naming what failed.
pub trait Ctx<T> {
    /// Maps the error to `"{what}: {error:?}"`.
    fn ctx(self, what: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: Debug> Ctx<T> for std::result::Result<T, E> {
    fn ctx(self, what: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| {
            let e = format!("{e:?}");
            match explain(&e) {
                Some(why) => anyhow!("{}: {why} ({e})", what()),
                None => anyhow!("{}: {e}", what()),
            }
        })
    }
}

/// What the iceoryx2 errors a user can cause mean, in words.
fn explain(debug: &str) -> Option<&'static str> {
    [
        ("IncompatibleTypes", "the service exists with another payload type: another program, or another part of this configuration, uses the name; give each service its own name"),
        ("IncompatibleMessagingPattern", "the service exists with another messaging pattern: another program uses the name; choose other service names"),
        ("DoesNotSupportRequested", "the service exists with smaller capacities than this configuration asks for: the programs on it must use the same [capacities]"),
        ("IncompatibleOverflowBehavior", "the service exists with another overflow behaviour: another program uses the name"),
        ("InsufficientPermissions", "no permission to open the service's shared memory (another user's?)"),
    ]
    .iter()
    .find(|(k, _)| debug.contains(k))
    .map(|(_, why)| *why)
}

/// Removes the resources of dead nodes (processes killed with SIGKILL), so
/// that a restarted daemon or controller finds its services clean. Returns
/// how many dead nodes were cleaned up.
pub fn cleanup_dead_nodes() -> Result<usize> {
    let mut cleaned = 0;
    Node::<Svc>::list(Config::global_config(), |state| {
        if let NodeState::<Svc>::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    })
    .ctx(|| "listing iceoryx2 nodes".into())?;
    Ok(cleaned)
}

/// A node named `name` (cleans up dead nodes first).
pub fn node(name: &str) -> Result<(Node<Svc>, usize)> {
    let cleaned = cleanup_dead_nodes()?;
    let node_name: NodeName = name.try_into().ctx(|| format!("node name '{name}'"))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .create::<Svc>()
        .ctx(|| format!("creating iceoryx2 node '{name}'"))?;
    Ok((node, cleaned))
}

fn service_name(s: &str) -> Result<ServiceName> {
    s.try_into().ctx(|| format!("service name '{s}'"))
}

/// The joint-state pub/sub service.
pub fn joint_state_service(
    node: &Node<Svc>,
    cfg: &DaemonConfig,
) -> Result<publish_subscribe::PortFactory<Svc, JointState, ()>> {
    let s = &cfg.services.joint_state;
    let c = &cfg.capacities;
    node.service_builder(&service_name(s)?)
        .publish_subscribe::<JointState>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(c.subscriber_buffer)
        .history_size(0)
        .max_publishers(c.max_publishers)
        .max_subscribers(c.max_subscribers)
        .open_or_create()
        .ctx(|| format!("service '{s}' (pub/sub revctl::JointState)"))
}

/// The hypothesis pub/sub service (history for late joiners).
pub fn hypothesis_service(
    node: &Node<Svc>,
    cfg: &DaemonConfig,
) -> Result<publish_subscribe::PortFactory<Svc, Hypothesis, ()>> {
    let s = &cfg.services.hypothesis;
    let c = &cfg.capacities;
    node.service_builder(&service_name(s)?)
        .publish_subscribe::<Hypothesis>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(HYPOTHESIS_BUFFER.max(c.history))
        .history_size(c.history)
        .max_publishers(c.max_publishers)
        .max_subscribers(c.max_subscribers)
        .open_or_create()
        .ctx(|| format!("service '{s}' (pub/sub revctl::Hypothesis)"))
}

/// The event service of the same name as a pub/sub service.
pub fn event_service(
    node: &Node<Svc>,
    cfg: &DaemonConfig,
    name: &str,
) -> Result<event::PortFactory<Svc>> {
    let c = &cfg.capacities;
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(c.max_publishers.max(2))
        .max_listeners(c.max_subscribers)
        .open_or_create()
        .ctx(|| format!("service '{name}' (event)"))
}

/// The status request-response service.
pub fn status_service(
    node: &Node<Svc>,
    cfg: &DaemonConfig,
) -> Result<request_response::PortFactory<Svc, StatusRequest, (), Status, ()>> {
    let s = &cfg.services.status;
    node.service_builder(&service_name(s)?)
        .request_response::<StatusRequest, Status>()
        .max_servers(2)
        .max_clients(cfg.capacities.max_clients)
        .open_or_create()
        .ctx(|| format!("service '{s}' (request-response revctl::Status)"))
}

/// The description request-response service.
pub fn description_service(
    node: &Node<Svc>,
    cfg: &DaemonConfig,
) -> Result<request_response::PortFactory<Svc, DescriptionRequest, (), Description, ()>> {
    let s = &cfg.services.description;
    node.service_builder(&service_name(s)?)
        .request_response::<DescriptionRequest, Description>()
        .max_servers(2)
        .max_clients(cfg.capacities.max_clients)
        .open_or_create()
        .ctx(|| format!("service '{s}' (request-response revctl::Description)"))
}

/// The daemon's marker service: one publisher at most, held by the running
/// daemon. Fails with a clear message if another daemon holds it.
pub fn claim_daemon(node: &Node<Svc>, cfg: &DaemonConfig) -> Result<Publisher<Svc, u64, ()>> {
    let s = &cfg.services.daemon;
    let svc = node
        .service_builder(&service_name(s)?)
        .publish_subscribe::<u64>()
        .max_publishers(1)
        .max_subscribers(cfg.capacities.max_subscribers)
        .open_or_create()
        .ctx(|| format!("service '{s}' (pub/sub u64)"))?;
    match svc.publisher_builder().create() {
        Ok(p) => Ok(p),
        Err(iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers) => {
            Err(anyhow!(
                "another revctld is already running on these services (service '{s}' has its publisher); stop it first, or give this one other service names with --config"
            ))
        }
        Err(e) => Err(anyhow!("service '{s}': cannot create the daemon's publisher: {e:?}")),
    }
}

/// Ports of a controller: joint-state publisher and the event to wake the daemon.
pub struct ControllerPorts {
    /// Keeps the services alive.
    pub node: Node<Svc>,
    /// Joint-state publisher.
    pub publisher: JointStatePublisher,
    /// Wakes the daemon after each sample.
    pub notifier: Notifier<Svc>,
    /// Service name, for errors.
    pub service: String,
    /// The joint-state service (its subscriber count).
    factory: publish_subscribe::PortFactory<Svc, JointState, ()>,
}

impl ControllerPorts {
    /// Opens (or creates) the joint-state services.
    pub fn open(cfg: &DaemonConfig, node_name: &str) -> Result<ControllerPorts> {
        let (node, _) = node(node_name)?;
        let s = cfg.services.joint_state.clone();
        let svc = joint_state_service(&node, cfg)?;
        let publisher = svc
            .publisher_builder()
            .create()
            .ctx(|| format!("service '{s}': creating the joint-state publisher"))?;
        let notifier = event_service(&node, cfg, &s)?
            .notifier_builder()
            .create()
            .ctx(|| format!("service '{s}' (event): creating the notifier"))?;
        Ok(ControllerPorts {
            node,
            publisher,
            notifier,
            service: s,
            factory: svc,
        })
    }

    /// Subscribers of the joint-state service now.
    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Waits up to `timeout` for a subscriber (the daemon) on the
    /// joint-state service: `Some(true)` when there is one, `Some(false)`
    /// if none came, `None` on SIGINT/SIGTERM.
    pub fn wait_for_subscriber(&self, timeout: Duration) -> Option<bool> {
        let start = std::time::Instant::now();
        loop {
            if self.subscribers() > 0 {
                return Some(true);
            }
            if start.elapsed() >= timeout {
                return Some(false);
            }
            self.node.wait(Duration::from_millis(10)).ok()?;
        }
    }

    /// Publishes one sample and notifies the daemon; how many subscribers
    /// it was delivered to.
    pub fn send(&self, sample: JointState) -> Result<usize> {
        let s = &self.service;
        let uninit = self
            .publisher
            .loan_uninit()
            .ctx(|| format!("service '{s}': loaning a sample"))?;
        let delivered = uninit
            .write_payload(sample)
            .send()
            .ctx(|| format!("service '{s}': sending a sample"))?;
        self.notifier
            .notify()
            .ctx(|| format!("service '{s}' (event): notifying"))?;
        Ok(delivered)
    }
}

/// Ports of a hypothesis client: subscriber and the event it waits on.
pub struct WatchPorts {
    /// Keeps the services alive.
    pub node: Node<Svc>,
    /// Hypothesis subscriber (asks for the history: the latest hypothesis).
    pub subscriber: HypothesisSubscriber,
    /// Notified by the daemon after each hypothesis.
    pub listener: Listener<Svc>,
}

impl WatchPorts {
    /// Opens (or creates) the hypothesis services.
    pub fn open(cfg: &DaemonConfig, node_name: &str) -> Result<WatchPorts> {
        let (node, _) = node(node_name)?;
        let s = &cfg.services.hypothesis;
        let subscriber = hypothesis_service(&node, cfg)?
            .subscriber_builder()
            .buffer_size(HYPOTHESIS_BUFFER)
            .create()
            .ctx(|| format!("service '{s}': creating the hypothesis subscriber"))?;
        let listener = event_service(&node, cfg, s)?
            .listener_builder()
            .create()
            .ctx(|| format!("service '{s}' (event): creating the listener"))?;
        Ok(WatchPorts {
            node,
            subscriber,
            listener,
        })
    }

    /// Whether SIGINT or SIGTERM asked this process to stop.
    pub fn stopped(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// Waits up to `timeout` for a notification, then returns every
    /// hypothesis received (oldest first). `Ok(None)` on SIGINT/SIGTERM.
    pub fn wait(&self, timeout: Duration) -> Result<Option<Vec<Hypothesis>>> {
        if self.node.wait(Duration::ZERO).is_err() {
            return Ok(None);
        }
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) => {}
            Err(ListenerWaitError::InterruptSignal) => return Ok(None),
            Err(e) => return Err(anyhow!("waiting on the hypothesis event: {e:?}")),
        }
        if self.node.wait(Duration::ZERO).is_err() {
            return Ok(None);
        }
        let mut out = Vec::new();
        while let Some(s) = self
            .subscriber
            .receive()
            .ctx(|| "receiving a hypothesis".into())?
        {
            out.push(*s.payload());
        }
        Ok(Some(out))
    }
}

/// Sends `request` (again every 200 ms: the daemon's server may need a
/// moment to see a new client) until a response that `accept` takes
/// arrives, or `timeout` is up (`Ok(None)`, also on SIGINT/SIGTERM).
fn ask<Req, Resp>(
    node: &Node<Svc>,
    client: &Client<Svc, Req, (), Resp, ()>,
    request: Req,
    timeout: Duration,
    service: &str,
    accept: impl Fn(&Resp) -> bool,
) -> Result<Option<Resp>>
where
    Req: Debug + Copy + ZeroCopySend,
    Resp: Debug + Copy + ZeroCopySend,
{
    let start = std::time::Instant::now();
    while start.elapsed() < timeout {
        let pending = client
            .send_copy(request)
            .ctx(|| format!("service '{service}': sending a request"))?;
        let round = std::time::Instant::now();
        while round.elapsed() < Duration::from_millis(200) && start.elapsed() < timeout {
            if let Some(r) = pending
                .receive()
                .ctx(|| format!("service '{service}': receiving the response"))?
            {
                let r = *r.payload();
                if accept(&r) {
                    return Ok(Some(r));
                }
            }
            if node.wait(Duration::from_millis(2)).is_err() {
                return Ok(None);
            }
        }
    }
    Ok(None)
}

/// Asks the daemon for its status; `Ok(None)` if no daemon answers within `timeout`.
pub fn query_status(cfg: &DaemonConfig, timeout: Duration) -> Result<Option<Status>> {
    let (node, _) = node("revctl-status")?;
    let s = &cfg.services.status;
    let client: StatusClient = status_service(&node, cfg)?
        .client_builder()
        .create()
        .ctx(|| format!("service '{s}': creating the status client"))?;
    ask(&node, &client, StatusRequest::default(), timeout, s, |_| {
        true
    })
}

/// Asks the daemon for its description on `node`; `Ok(None)` if no daemon
/// answers with a consistent one within `timeout`.
pub fn query_description(
    node: &Node<Svc>,
    cfg: &DaemonConfig,
    timeout: Duration,
) -> Result<Option<Description>> {
    let s = &cfg.services.description;
    let client: DescriptionClient = description_service(node, cfg)?
        .client_builder()
        .create()
        .ctx(|| format!("service '{s}': creating the description client"))?;
    ask(
        node,
        &client,
        DescriptionRequest::default(),
        timeout,
        s,
        |d| d.is_consistent(),
    )
}

/// A status client that polls without blocking (the live view).
pub struct StatusPoller {
    client: StatusClient,
    pending:
        Option<iceoryx2::pending_response::PendingResponse<Svc, StatusRequest, (), Status, ()>>,
    sent_at: Option<std::time::Instant>,
}

impl StatusPoller {
    /// A client of the status service on `node`.
    pub fn new(node: &Node<Svc>, cfg: &DaemonConfig) -> Result<StatusPoller> {
        let s = &cfg.services.status;
        let client = status_service(node, cfg)?
            .client_builder()
            .create()
            .ctx(|| format!("service '{s}': creating the status client"))?;
        Ok(StatusPoller {
            client,
            pending: None,
            sent_at: None,
        })
    }

    /// The status, if a response arrived since the last call; asks again
    /// every `period` (an unanswered request is then given up).
    pub fn poll(&mut self, period: Duration) -> Option<Status> {
        let mut got = None;
        if let Some(p) = &self.pending {
            if let Ok(Some(r)) = p.receive() {
                got = Some(*r.payload());
                self.pending = None;
            }
        }
        if self.sent_at.is_none_or(|t| t.elapsed() >= period) {
            self.pending = self.client.send_copy(StatusRequest::default()).ok();
            self.sent_at = Some(std::time::Instant::now());
        }
        got
    }
}
