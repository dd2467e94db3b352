//! The `publish` stage of `revctl-bench latency`: a hypothesis published as
//! the daemon publishes it, on services of its own.

use std::time::Instant;

use anyhow::Result;
use iceoryx2::prelude::*;
use revctl::config::Wake;
use revctl::ipc::{self, Ctx, HypothesisPublisher, Svc};
use revctl::model::Model;
use revctl::msg::{layout_hash, pool_hash};
use revctl::task::Pool;

use super::session::Session;

/// A hypothesis publisher of its own (and a subscriber draining it, on the
/// same thread), for the `publish` stage: encode + loan + write + send,
/// then notify, as the daemon's `publish`.
pub struct StagePublisher {
    _node: Node<Svc>,
    publisher: HypothesisPublisher,
    notifier: iceoryx2::port::notifier::Notifier<Svc>,
    subscriber: ipc::HypothesisSubscriber,
    _session: Session,
    layout: u64,
    pool: u64,
}

impl StagePublisher {
    /// On services of their own.
    pub fn new(model: &Model, pool: &Pool) -> Result<StagePublisher> {
        let session = Session::new("stages", Wake::Spin, 1.0, 1)?;
        let cfg = &session.cfg;
        let (node, _) = ipc::node("revctl-bench-stages")?;
        let service = ipc::hypothesis_service(&node, cfg)?;
        let publisher = service
            .publisher_builder()
            .create()
            .ctx(|| "creating the stage publisher".into())?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(ipc::HYPOTHESIS_BUFFER)
            .create()
            .ctx(|| "creating the stage subscriber".into())?;
        let notifier = ipc::event_service(&node, cfg, &cfg.services.hypothesis)?
            .notifier_builder()
            .create()
            .ctx(|| "creating the stage notifier".into())?;
        Ok(StagePublisher {
            _node: node,
            publisher,
            notifier,
            subscriber,
            _session: session,
            layout: layout_hash(model),
            pool: pool_hash(model, pool),
        })
    }

    /// Publishes `h` (sample `k`); returns (encode + loan + write + send ns, notify ns).
    pub fn publish(&self, h: &revctl::window::Hypothesis, k: usize) -> (u64, u64) {
        let t0 = Instant::now();
        let stamp = (h.stamp * 1e9) as u64;
        let mut m = ipc::encode_hypothesis(h, k as u64, stamp, 0);
        m.layout_hash = self.layout;
        m.pool_hash = self.pool;
        m.accepted = k as u64;
        if let Ok(s) = self.publisher.loan_uninit() {
            s.write_payload(m).send().ok();
        }
        let t1 = Instant::now();
        self.notifier.notify().ok();
        let t2 = Instant::now();
        while let Ok(Some(s)) = self.subscriber.receive() {
            std::hint::black_box(s.payload().seq);
        }
        ((t1 - t0).as_nanos() as u64, (t2 - t1).as_nanos() as u64)
    }
}
