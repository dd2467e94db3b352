//! End to end through the real daemon: every sample's latency to the first
//! hypothesis that covers it.

use std::ffi::OsString;
use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Result};
use iceoryx2::prelude::*;
use revctl::ipc::{self, ControllerPorts};
use revctl::model::Model;
use revctl::msg::{layout_hash, pool_hash};
use revctl::task::Pool;
use revctl::window::StreamSettings;

use super::drive::{drive, sent_stats, spawn_far_end, Receiver, Sender, Sent, Span};
use super::session::{wake_name, Session};
use super::{LivePlan, LiveResult};
use crate::motion::LoopedMotion;
use crate::stats::Recorder;

/// End to end through the real daemon: `daemon` (target/release/revctld)
/// started with a temporary configuration, pinned to the plan's first CPU;
/// the calling thread pinned to the second, sending `motion` on the
/// shipped humanoid and receiving hypotheses.
///
/// Per sample sent in the measured period: answered by the first
/// hypothesis whose stamp is at or after its own, latency = that
/// hypothesis' receive time − the sample's stamp. Not counted: samples the
/// recogniser could not answer by design (its window restarted after them,
/// or held fewer than its minimum of samples). Drops: `skipped` (answered
/// only by a later sample's hypothesis: the daemon fell behind and batched,
/// or the sample or its hypothesis was lost) + `unanswered` (no hypothesis
/// at all by the end of the drain).
pub fn end_to_end(
    plan: &LivePlan,
    daemon: &Path,
    model: &Model,
    pool: &Pool,
    motion: &LoopedMotion,
) -> Result<LiveResult> {
    let session = Session::new(wake_name(plan.wake), plan.wake, plan.window, plan.hop)?;
    let cfg = &session.cfg;
    let args: Vec<OsString> = vec!["--config".into(), session.cfg_path.clone().into()];
    let mut child = spawn_far_end(
        "revctld",
        daemon,
        &args,
        plan.cpus.map(|c| c.0),
        session.dir.join("revctld.log"),
    )?;
    if let Some((_, cpu)) = plan.cpus {
        crate::machine::pin_current_thread(cpu)?;
    }
    let ports = ControllerPorts::open(cfg, "revctl-bench-controller")?;
    let js_service = ipc::joint_state_service(&ports.node, cfg)?;
    let h_service = ipc::hypothesis_service(&ports.node, cfg)?;
    let mut sender = Sender {
        motion,
        model,
        layout: layout_hash(model),
        q: vec![0.0; model.nq],
        seq: 0,
        t0: 0,
        stamps: Vec::with_capacity(((plan.warmup + plan.seconds + 1.0) * plan.rate) as usize),
    };
    let make_receiver = || -> Result<Receiver<revctl::msg::Hypothesis>> {
        let w = ipc::WatchPorts::open(cfg, "revctl-bench-watch")?;
        Ok(Receiver {
            _node: w.node,
            subscriber: w.subscriber,
            listener: w.listener,
            service: cfg.services.hypothesis.clone(),
        })
    };
    let (
        Sent {
            span,
            late_slots,
            others,
        },
        got,
    ) = drive(plan, &ports, &mut child, &mut sender, make_receiver, || {
        js_service.dynamic_config().number_of_subscribers() >= 1
            && h_service.dynamic_config().number_of_publishers() >= 1
    })?;
    let min_samples = StreamSettings::default().min_samples.max(3) as i64;
    let mut acc = E2eAccount {
        hashes: (layout_hash(model), pool_hash(model, pool)),
        ..E2eAccount::default()
    };
    // Samples are classified against the measured period afterwards.
    let mut answers: Vec<Answer> = Vec::new();
    for (h, t_recv) in &got {
        acc.hypothesis(h, *t_recv, &sender.stamps, min_samples, &mut answers);
    }
    // The daemon's own figures over its last hypotheses (the end of the run).
    let status = ipc::query_status(cfg, Duration::from_secs(2)).unwrap_or(None);
    child.stop()?;
    if acc.foreign > 0 {
        bail!(
            "{} hypotheses of another robot or pool than the bench's (the daemon runs the shipped humanoid and pool)",
            acc.foreign
        );
    }
    let (sent, achieved_rate) = sent_stats(&sender.stamps, span);
    let mut hist = Recorder::new();
    let (mut skipped, mut excluded) = (0u64, 0u64);
    let mut answered = vec![false; sender.stamps.len()];
    for a in &answers {
        answered[a.index] = true;
        let stamp = sender.stamps[a.index];
        if !span.contains(stamp) {
            continue;
        }
        match a.kind {
            AnswerKind::Excluded => excluded += 1,
            AnswerKind::Own => hist.record(a.t_recv - stamp),
            AnswerKind::Later => {
                skipped += 1;
                hist.record(a.t_recv - stamp);
            }
        }
    }
    if let Some(path) = std::env::var_os("REVCTL_BENCH_RAW") {
        let mut text = String::from("stamp_ns,latency_ns,kind\n");
        for a in &answers {
            let stamp = sender.stamps[a.index];
            text += &format!("{stamp},{},{:?}\n", a.t_recv.saturating_sub(stamp), a.kind);
        }
        std::fs::write(path, text)?;
    }
    let unanswered = sender
        .stamps
        .iter()
        .zip(&answered)
        .filter(|(s, a)| span.contains(**s) && !**a)
        .count() as u64;
    let (dropped_at_daemon, rejected) = acc.counters_in(span);
    let summary = hist
        .summary(skipped + unanswered)
        .with("skipped", skipped)
        .with("unanswered", unanswered)
        .with("lost_hypotheses", acc.lost_hypotheses)
        .with("dropped_at_daemon", dropped_at_daemon)
        .with("rejected_at_daemon", rejected)
        .with("excluded_window_short", excluded)
        .with(
            "daemon_status",
            status.map_or(serde_json::Value::Null, |st| {
                serde_json::json!({
                    "hop_p50_us": st.hop_p50_us,
                    "hop_p99_us": st.hop_p99_us,
                    "latency_p50_us": st.latency_p50_us,
                    "latency_p99_us": st.latency_p99_us,
                    "latency_max_us": st.latency_max_us,
                    "over_hypotheses": st.latency_count,
                    "covers": "revctld's own: hop = pushes since the last hypothesis + selection; latency = publish time − newest sample's stamp",
                })
            }),
        )
        .with("hypotheses", acc.hypotheses)
        .with("window_restarts", acc.switched)
        .with(
            "mean_window_samples",
            acc.window_sum / acc.hypotheses.max(1) as f64,
        )
        .with("sent", sent)
        .with("achieved_rate_hz", achieved_rate)
        .with("late_slots", late_slots)
        .with("other_processes_cpus", crate::machine::Interfered::json(others).0)
        .with("steal_cpus", crate::machine::Interfered::json(others).1);
    Ok(LiveResult {
        summary,
        sent,
        achieved_rate,
        late_slots,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AnswerKind {
    /// By its own hypothesis (the newest sample of the hypothesis).
    Own,
    /// By a later sample's hypothesis.
    Later,
    /// The recogniser could not answer it (window restarted or too short).
    Excluded,
}

#[derive(Debug, Clone, Copy)]
struct Answer {
    index: usize,
    t_recv: u64,
    kind: AnswerKind,
}

/// Bookkeeping of the hypotheses received.
#[derive(Debug, Default)]
struct E2eAccount {
    /// Index of the first sample not yet answered.
    next: usize,
    last_seq: Option<u64>,
    lost_hypotheses: u64,
    hypotheses: u64,
    /// (stamp, dropped, rejected) of every hypothesis: the daemon's counters.
    counters: Vec<(u64, u64, u64)>,
    /// The bench's layout and pool hashes.
    hashes: (u64, u64),
    /// Hypotheses with other hashes.
    foreign: u64,
    /// Hypotheses flagged `switched` (the window restarted since the previous one).
    switched: u64,
    /// Sum of the hypotheses' window lengths (samples).
    window_sum: f64,
}

impl E2eAccount {
    fn hypothesis(
        &mut self,
        h: &revctl::msg::Hypothesis,
        t_recv: u64,
        stamps: &[u64],
        min_samples: i64,
        answers: &mut Vec<Answer>,
    ) {
        self.hypotheses += 1;
        if (h.layout_hash, h.pool_hash) != self.hashes {
            self.foreign += 1;
        }
        if let Some(l) = self.last_seq {
            if h.seq > l + 1 {
                self.lost_hypotheses += h.seq - l - 1;
            }
        }
        self.last_seq = Some(h.seq);
        self.switched += u64::from(h.flags & revctl::msg::HYPOTHESIS_SWITCHED != 0);
        self.window_sum += f64::from(h.samples);
        self.counters.push((h.stamp_ns, h.dropped, h.rejected));
        let mut j = self.next;
        while j < stamps.len() && stamps[j] <= h.stamp_ns {
            j += 1;
        }
        if j == self.next {
            return;
        }
        let newest = j - 1;
        for (i, &stamp) in stamps.iter().enumerate().take(j).skip(self.next) {
            let restarted = stamp + 1_000 < h.window_start_ns;
            let entries = i64::from(h.samples) - (newest - i) as i64;
            let kind = if restarted || entries < min_samples {
                AnswerKind::Excluded
            } else if i == newest {
                AnswerKind::Own
            } else {
                AnswerKind::Later
            };
            answers.push(Answer {
                index: i,
                t_recv,
                kind,
            });
        }
        self.next = j;
    }

    /// The daemon's dropped and rejected counters over the measured period.
    fn counters_in(&self, span: Span) -> (u64, u64) {
        let inside: Vec<&(u64, u64, u64)> = self
            .counters
            .iter()
            .filter(|c| span.contains(c.0))
            .collect();
        match (inside.first(), inside.last()) {
            (Some(a), Some(b)) => (b.1 - a.1, b.2 - a.2),
            _ => (0, 0),
        }
    }
}
