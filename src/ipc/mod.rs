//! The iceoryx2 bridge of `revctld`, the live client commands (`revctl
//! watch|status|demo|replay|simulate --publish|inject`), the bench and the
//! examples: the clock, the configuration file, the node and every service
//! with the quality of service both sides must agree on. Every error names
//! the service it is about. Behind the `ipc` feature; the engine never uses
//! it.
//!
//! - [`clock`]: CLOCK_MONOTONIC stamps ([`now_ns`]).
//! - [`config`]: which `daemon.toml` is in force ([`load_config`]).
//! - [`services`]: the services and their quality of service.
//! - [`controller`]: controller → daemon ([`ControllerPorts`]).
//! - [`watcher`]: daemon → clients ([`WatchPorts`]).
//! - [`request`]: client ↔ daemon, status and description.
//! - [`encode`]: the engine's hypothesis on the wire.
//!
//! `examples/controller.rs` and `examples/listener.rs` use it as a robot's
//! controller and an application would.

pub mod clock;
pub mod config;
pub mod controller;
pub mod encode;
pub mod request;
pub mod services;
pub mod watcher;

use std::fmt::Debug;

use anyhow::{anyhow, Result};
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetGuard, WaitSetRunResult};

use crate::description::{Description, DescriptionRequest};
use crate::msg::{Hypothesis, JointState, Status, StatusRequest};

pub use clock::{now_ns, unix_now_ns};
pub use config::{config_file, load_config, CONFIG_ENV};
pub use controller::ControllerPorts;
pub use encode::encode_hypothesis;
pub use request::{query_description, query_status, StatusPoller};
pub use services::{
    claim_daemon, description_service, event_service, hypothesis_service, joint_state_service,
    status_service,
};
pub use watcher::WatchPorts;

/// The service type: inter-process, ports stay on one thread.
pub type Svc = iceoryx2::service::ipc::Service;
/// Publisher of joint states.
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

/// A WaitSet, for the wake-up mode `event`'s loop to wait on with
/// [`wait_for_notification`].
pub fn waitset() -> Result<WaitSet<Svc>> {
    WaitSetBuilder::new()
        .create::<Svc>()
        .ctx(|| "creating the WaitSet".into())
}

/// Waits on `waitset` up to `timeout` and consumes the notifications of
/// `listener`, attached to it as `guard` (the samples they announce are the
/// caller's to drain). `Some(reason)`: the process is asked to stop
/// (SIGINT, SIGTERM); `None`: a notification came, or the timeout passed.
pub fn wait_for_notification(
    waitset: &WaitSet<Svc>,
    guard: &WaitSetGuard<'_, '_, Svc>,
    listener: &Listener<Svc>,
    timeout: std::time::Duration,
) -> Result<Option<WaitSetRunResult>> {
    let r = waitset
        .wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(guard) {
                    listener.try_wait(|_| {}).ok();
                }
                CallbackProgression::Continue
            },
            timeout,
        )
        .ctx(|| "waiting on the WaitSet".into())?;
    Ok(matches!(
        r,
        WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
    )
    .then_some(r))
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
