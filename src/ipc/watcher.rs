//! Daemon → clients: the hypothesis subscriber and the event it waits on.

use std::time::Duration;

use anyhow::{anyhow, Result};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::prelude::*;

use super::services::{event_service, hypothesis_service};
use super::{node, Ctx, HypothesisSubscriber, Svc, HYPOTHESIS_BUFFER};
use crate::config::DaemonConfig;
use crate::msg::Hypothesis;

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
