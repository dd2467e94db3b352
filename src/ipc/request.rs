//! Client ↔ daemon, request-response: the status and the description
//! (robot, coordinate and task names), asked once or polled.

use std::fmt::Debug;
use std::time::Duration;

use anyhow::Result;
use iceoryx2::port::client::Client;
use iceoryx2::prelude::*;

use super::services::{description_service, status_service};
use super::{node, Ctx, DescriptionClient, StatusClient, Svc};
use crate::config::DaemonConfig;
use crate::description::{Description, DescriptionRequest};
use crate::msg::{Status, StatusRequest};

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
