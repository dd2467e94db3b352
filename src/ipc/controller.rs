//! Controller → daemon: the joint-state publisher and the event that
//! wakes the daemon after each sample.

use std::time::Duration;

use anyhow::Result;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use super::services::{event_service, joint_state_service};
use super::{node, Ctx, JointStatePublisher, Svc};
use crate::config::DaemonConfig;
use crate::msg::JointState;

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
