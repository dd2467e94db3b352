//! Every service with the quality of service both sides must agree on
//! (buffer, history, capacities from the configuration's `[capacities]`),
//! opened or created by whichever side comes first.

use anyhow::{anyhow, Result};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

use super::{Ctx, Svc, HYPOTHESIS_BUFFER};
use crate::config::DaemonConfig;
use crate::description::{Description, DescriptionRequest};
use crate::msg::{Hypothesis, JointState, Status, StatusRequest};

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
