//! The daemon's loop: receive joint states, feed the stream, publish
//! hypotheses and notify, answer status requests. One thread; iceoryx2's
//! node and WaitSet turn SIGINT/SIGTERM into a clean return.

use std::time::{Duration, Instant};

use anyhow::Result;
use iceoryx2::port::update_connections::UpdateConnections;
use revctl::config::{DaemonConfig, Wake};
use revctl::description::{Description, REQUEST_DESCRIPTION};
use revctl::msg::{self, Status, MAX_ACTIVE};
use revctl::window::{Stream, StreamSettings};
use tracing::{debug, info, trace, warn};

use crate::ingest::{ByReason, Ingest, Reject, Verdict};
use revctl::ipc::{
    self, Ctx, DescriptionServer, HypothesisPublisher, JointStateSubscriber, StatusServer, Svc,
};
use revctl::load::Served;
use revctl::stats::{Rate, Recent};

/// Longest sleep of the event loop: status requests and late joiners are
/// served at least this often.
const TICK: Duration = Duration::from_millis(10);
/// Latency percentiles over this many hypotheses.
const RECENT: usize = 1024;
/// Most work per batch of samples before a hypothesis and the status
/// requests are served (when the daemon falls behind).
const BATCH: Duration = Duration::from_millis(20);
/// A sample younger than this when it is taken still gets its own
/// hypothesis (hop 1) while the daemon catches up after a stall (this
/// host's hypervisor stalls last up to ~7 ms; a sample costs ~2 % of a
/// 1 kHz period, so they are caught up within a few periods); older ones
/// are batched (one hypothesis at the newest), so that a daemon
/// persistently slower than its controller sheds selections, not samples,
/// and its latency stays bounded.
const CATCH_UP_NS: u64 = 20_000_000;
/// A summary log line this often.
const SUMMARY: Duration = Duration::from_secs(10);

struct Daemon {
    cfg: DaemonConfig,
    ingest: Ingest,
    seq: u64,
    hypotheses: u64,
    active: Vec<u8>,
    latency_us: Recent,
    hop_us: Recent,
    /// `prepare` after each drain: the next sample's work done ahead.
    prepare_us: Recent,
    rate: Rate,
    up_since_ns: u64,
    up_since_unix_ns: u64,
    /// The reasons already logged at `warn` (the first sample of each).
    warned: ByReason<bool>,
    /// The last foreign layout hash warned about (each new one is logged).
    warned_layout: Option<u64>,
    /// Time spent pushing samples since the last hypothesis.
    work: Duration,
    /// The robot and pool by name, for the description service.
    description: Description,
}

/// Runs the daemon on the robot and pool `served` until SIGINT/SIGTERM.
pub fn run(cfg: DaemonConfig, origin: &str, served: Served) -> Result<()> {
    let Served {
        robot,
        pool,
        description,
        origin: robot_origin,
    } = served;
    // The daemon decides when to run the selection (every hop, or at the
    // newest sample when it falls behind): the stream's own hop is unused.
    // The window's settings (`WindowConfig::stream_settings`, shared with
    // `revctl analyze --live`), the hop replaced.
    let settings = StreamSettings {
        hop: usize::MAX,
        ..cfg.window.stream_settings()
    };
    let robot_name = robot.model.name.clone();
    let (nq, n_tasks) = (robot.model.nq, pool.tasks.len());
    let ingest = Ingest::new(Stream::new(robot.model, pool, settings));

    let (node, cleaned) = ipc::node("revctld")?;
    if cleaned > 0 {
        info!(
            cleaned,
            "removed the stale resources of dead iceoryx2 nodes"
        );
    }
    let _claim = ipc::claim_daemon(&node, &cfg)?;
    let s = &cfg.services;
    let subscriber: JointStateSubscriber = ipc::joint_state_service(&node, &cfg)?
        .subscriber_builder()
        .buffer_size(cfg.capacities.subscriber_buffer)
        .create()
        .ctx(|| format!("service '{}': creating the subscriber", s.joint_state))?;
    let listener = ipc::event_service(&node, &cfg, &s.joint_state)?
        .listener_builder()
        .create()
        .ctx(|| format!("service '{}' (event): creating the listener", s.joint_state))?;
    let publisher: HypothesisPublisher = ipc::hypothesis_service(&node, &cfg)?
        .publisher_builder()
        .create()
        .ctx(|| format!("service '{}': creating the publisher", s.hypothesis))?;
    let notifier = ipc::event_service(&node, &cfg, &s.hypothesis)?
        .notifier_builder()
        .create()
        .ctx(|| format!("service '{}' (event): creating the notifier", s.hypothesis))?;
    let server: StatusServer = ipc::status_service(&node, &cfg)?
        .server_builder()
        .create()
        .ctx(|| format!("service '{}': creating the server", s.status))?;
    let describer: DescriptionServer = ipc::description_service(&node, &cfg)?
        .server_builder()
        .create()
        .ctx(|| format!("service '{}': creating the server", s.description))?;
    info!(
        pid = std::process::id(),
        config = origin,
        joint_state = %s.joint_state,
        hypothesis = %s.hypothesis,
        status = %s.status,
        description = %s.description,
        robot = %robot_name,
        nq,
        tasks = n_tasks,
        from = %robot_origin,
        wake = ?cfg.wake,
        window_s = cfg.window.seconds,
        hop = cfg.window.hop,
        smoothing = %cfg.window.smoothing,
        epsilon = %cfg
            .window
            .epsilon
            .map_or_else(|| "noise-test".to_owned(), |e| e.to_string()),
        layout_hash = format_args!("{:#018x}", ingest.layout_hash()),
        pool_hash = format_args!("{:#018x}", ingest.pool_hash()),
        "revctld up"
    );

    let mut d = Daemon {
        cfg,
        ingest,
        seq: 0,
        hypotheses: 0,
        active: Vec::new(),
        latency_us: Recent::new(RECENT),
        hop_us: Recent::new(RECENT),
        prepare_us: Recent::new(RECENT),
        rate: Rate::new(201),
        up_since_ns: ipc::now_ns(),
        up_since_unix_ns: ipc::unix_now_ns(),
        warned: ByReason::default(),
        warned_layout: None,
        work: Duration::ZERO,
        description,
    };
    let mut last_summary = Instant::now();
    let mut last_refresh = Instant::now();
    let mut housekeeping = |d: &mut Daemon, server: &StatusServer| -> Result<()> {
        d.serve_status(server)?;
        d.serve_description(&describer)?;
        if last_refresh.elapsed() >= TICK {
            // Delivers the history (the latest hypothesis) to late joiners.
            publisher.update_connections().ok();
            last_refresh = Instant::now();
        }
        if last_summary.elapsed() >= SUMMARY {
            d.summary();
            last_summary = Instant::now();
        }
        Ok(())
    };

    match d.cfg.wake {
        Wake::Event => {
            let waitset = ipc::waitset()?;
            let guard = waitset
                .attach_notification(&listener)
                .ctx(|| "attaching the joint-state listener to the WaitSet".into())?;
            let mut backlog = false;
            loop {
                if backlog {
                    // Behind: no waiting, but still stop on a signal.
                    if let Err(e) = node.wait(Duration::ZERO) {
                        info!(reason = ?e, "stopping");
                        break;
                    }
                    backlog = d.drain(&subscriber, &publisher, &notifier)?.1;
                    housekeeping(&mut d, &server)?;
                    continue;
                }
                if let Some(r) = ipc::wait_for_notification(&waitset, &guard, &listener, TICK)? {
                    info!(reason = ?r, "stopping");
                    break;
                }
                backlog = d.drain(&subscriber, &publisher, &notifier)?.1;
                housekeeping(&mut d, &server)?;
            }
        }
        Wake::Spin => {
            let mut idle = 0u32;
            loop {
                let (n, backlog) = d.drain(&subscriber, &publisher, &notifier)?;
                if n == 0 {
                    idle = idle.wrapping_add(1);
                    std::hint::spin_loop();
                } else {
                    idle = 0;
                }
                if idle % 1024 == 1 || backlog {
                    if let Err(e) = node.wait(Duration::ZERO) {
                        info!(reason = ?e, "stopping");
                        break;
                    }
                    housekeeping(&mut d, &server)?;
                }
            }
        }
    }
    d.summary();
    Ok(())
}

impl Daemon {
    /// Takes the queued samples (at most a buffer's worth, or [`BATCH`] of
    /// work), publishing a hypothesis whenever one is due for a sample
    /// younger than [`CATCH_UP_NS`], then, if still due, one at the newest:
    /// a daemon slower than the controller skips hypotheses, never samples,
    /// unless its buffer overflows (the lost samples are then counted as
    /// dropped).
    /// Returns how many samples it took, and whether it stopped with
    /// samples possibly left (the caller serves status requests, then
    /// drains again without waiting).
    fn drain(
        &mut self,
        subscriber: &JointStateSubscriber,
        publisher: &HypothesisPublisher,
        notifier: &iceoryx2::port::notifier::Notifier<Svc>,
    ) -> Result<(usize, bool)> {
        let mut n = 0;
        let started = Instant::now();
        let mut backlog = false;
        loop {
            if n >= self.cfg.capacities.subscriber_buffer || started.elapsed() >= BATCH {
                backlog = true;
                break;
            }
            let Some(sample) = subscriber
                .receive()
                .ctx(|| format!("service '{}': receiving", self.cfg.services.joint_state))?
            else {
                break;
            };
            let from = sample.header().publisher_id().value();
            let js = *sample.payload();
            drop(sample);
            n += 1;
            let t0 = Instant::now();
            let verdict = self.ingest.push(from, &js);
            self.work += t0.elapsed();
            match verdict {
                Verdict::Accepted { new_session } => {
                    self.rate.push(js.stamp_ns);
                    if self.ingest.due(self.cfg.window.hop)
                        && ipc::now_ns().saturating_sub(js.stamp_ns) < CATCH_UP_NS
                    {
                        self.publish(publisher, notifier);
                    }
                    if new_session {
                        info!(
                            session = self.ingest.counters().sessions,
                            publisher = format_args!("{from:x}"),
                            seq = js.seq,
                            "controller session starts"
                        );
                    }
                    trace!(seq = js.seq, stamp_ns = js.stamp_ns, "accepted");
                }
                Verdict::Rejected(Reject::Layout) => {
                    trace!(seq = js.seq, reason = %Reject::Layout.name(), "rejected");
                    self.warned[Reject::Layout] = true;
                    if self.warned_layout.replace(js.layout_hash) != Some(js.layout_hash) {
                        warn!(
                            seq = js.seq,
                            reason = %Reject::Layout.name(),
                            expected = format_args!("{:#018x}", self.ingest.layout_hash()),
                            received = format_args!("{:#018x}", js.layout_hash),
                            robot = %self.description.robot_name(),
                            nq = js.nq,
                            "sample rejected: another robot's layout (revctld --print-layout shows the expected order; counted in the status from now on)"
                        );
                    }
                }
                Verdict::Rejected(r) => {
                    trace!(seq = js.seq, reason = %r.name(), "rejected");
                    if !std::mem::replace(&mut self.warned[r], true) {
                        warn!(
                            seq = js.seq,
                            reason = %r.name(),
                            "first sample rejected for this reason (counted in the status from now on)"
                        );
                    }
                }
            }
        }
        if n > 0 && self.ingest.due(self.cfg.window.hop) {
            self.publish(publisher, notifier);
        }
        if n > 0 {
            // Idle until the next sample: do its sample-independent work now.
            let t0 = Instant::now();
            self.ingest
                .prepare(|| subscriber.has_samples().unwrap_or(false));
            self.prepare_us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        Ok((n, backlog))
    }

    fn publish(
        &mut self,
        publisher: &HypothesisPublisher,
        notifier: &iceoryx2::port::notifier::Notifier<Svc>,
    ) {
        let t0 = Instant::now();
        let h = self.ingest.hypothesis(self.seq);
        // The hop's cost: its samples' pushes (per-sample caches) and the selection.
        let work = std::mem::take(&mut self.work) + t0.elapsed();
        self.hop_us.push(work.as_secs_f64() * 1e6);
        let Some(h) = h else { return };
        let sent = publisher
            .loan_uninit()
            .map_err(|e| format!("{e:?}"))
            .and_then(|s| s.write_payload(h).send().map_err(|e| format!("{e:?}")));
        if let Err(e) = sent {
            warn!(error = %e, service = %self.cfg.services.hypothesis, "cannot publish the hypothesis");
            return;
        }
        let latency_ns = ipc::now_ns().saturating_sub(h.stamp_ns);
        if let Err(e) = notifier.notify() {
            warn!(error = ?e, service = %self.cfg.services.hypothesis, "cannot notify");
        }
        self.latency_us.push(latency_ns as f64 * 1e-3);
        self.active = h.active().to_vec();
        self.seq += 1;
        self.hypotheses += 1;
        trace!(seq = h.seq, active = ?self.active, latency_ns, "hypothesis");
    }

    fn status(&self) -> Status {
        let c = self.ingest.counters();
        let now = ipc::now_ns();
        let mut s = Status {
            up_since_ns: self.up_since_ns,
            up_since_unix_ns: self.up_since_unix_ns,
            now_ns: now,
            pid: std::process::id(),
            hop: self.cfg.window.hop.min(u32::MAX as usize) as u32,
            layout_hash: self.ingest.layout_hash(),
            pool_hash: self.ingest.pool_hash(),
            accepted: c.accepted,
            rejected_nan: c.rejected.nan,
            rejected_nq: c.rejected.nq,
            rejected_layout: c.rejected.layout,
            rejected_time: c.rejected.time,
            rejected_other: c.rejected.other,
            dropped: c.dropped,
            filled: self.ingest.filled(),
            sessions: c.sessions,
            hypotheses: self.hypotheses,
            last_sample_ns: self.ingest.newest_stamp_ns(),
            window_s: self.cfg.window.seconds,
            rate_hz: self.rate.hz(now, 1_000_000_000),
            latency_p50_us: self.latency_us.quantile(0.5),
            latency_p99_us: self.latency_us.quantile(0.99),
            latency_max_us: self.latency_us.max(),
            hop_p50_us: self.hop_us.quantile(0.5),
            hop_p99_us: self.hop_us.quantile(0.99),
            latency_count: self.latency_us.len() as u32,
            n_active: 0,
            ..Status::ZERO
        };
        let n = self.active.len().min(MAX_ACTIVE);
        s.active[..n].copy_from_slice(&self.active[..n]);
        s.n_active = n as u32;
        s
    }

    fn serve_status(&self, server: &StatusServer) -> Result<()> {
        while let Some(request) = server.receive().ctx(|| {
            format!(
                "service '{}': receiving a request",
                self.cfg.services.status
            )
        })? {
            if request.payload().kind != msg::REQUEST_STATUS {
                debug!(kind = request.payload().kind, "unknown request kind");
                continue;
            }
            if let Err(e) = request.send_copy(self.status()) {
                warn!(error = ?e, service = %self.cfg.services.status, "cannot answer a status request");
            }
        }
        Ok(())
    }

    fn serve_description(&self, server: &DescriptionServer) -> Result<()> {
        while let Some(request) = server.receive().ctx(|| {
            format!(
                "service '{}': receiving a request",
                self.cfg.services.description
            )
        })? {
            if request.payload().kind != REQUEST_DESCRIPTION {
                debug!(
                    kind = request.payload().kind,
                    "unknown description request kind"
                );
                continue;
            }
            if let Err(e) = request.send_copy(self.description) {
                warn!(error = ?e, service = %self.cfg.services.description, "cannot answer a description request");
            }
        }
        Ok(())
    }

    fn summary(&self) {
        let c = self.ingest.counters();
        if c.accepted + c.rejected_total() == 0 {
            return;
        }
        info!(
            accepted = c.accepted,
            rejected = c.rejected_total(),
            dropped = c.dropped,
            filled = self.ingest.filled(),
            sessions = c.sessions,
            hypotheses = self.hypotheses,
            hop_p50_us = format_args!("{:.0}", self.hop_us.quantile(0.5)),
            hop_p99_us = format_args!("{:.0}", self.hop_us.quantile(0.99)),
            prepare_p50_us = format_args!("{:.0}", self.prepare_us.quantile(0.5)),
            prepare_p99_us = format_args!("{:.0}", self.prepare_us.quantile(0.99)),
            latency_p50_us = format_args!("{:.0}", self.latency_us.quantile(0.5)),
            latency_p99_us = format_args!("{:.0}", self.latency_us.quantile(0.99)),
            "summary"
        );
    }
}
