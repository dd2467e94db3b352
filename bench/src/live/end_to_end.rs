//! End to end through the real daemon: every sample's latency to the first
//! hypothesis that covers it.

use std::ffi::OsString;
use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Result};
use iceoryx2::prelude::*;
use revctl::ipc;
use revctl::model::Model;
use revctl::msg::{layout_hash, pool_hash};
use revctl::task::Pool;
use revctl::window::StreamSettings;

use super::drive::{drive, start, Receiver, Sender, Span};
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
    let (mut child, ports) = start(plan, &session, "revctld", daemon, &args, "revctld.log")?;
    let js_service = ipc::joint_state_service(&ports.node, cfg)?;
    let h_service = ipc::hypothesis_service(&ports.node, cfg)?;
    let mut sender = Sender::new(plan, model, motion);
    let make_receiver = || -> Result<Receiver<revctl::msg::Hypothesis>> {
        let w = ipc::WatchPorts::open(cfg, "revctl-bench-watch")?;
        Ok(Receiver {
            _node: w.node,
            subscriber: w.subscriber,
            listener: w.listener,
            service: cfg.services.hypothesis.clone(),
        })
    };
    let (run, got) = drive(plan, &ports, &mut child, &mut sender, make_receiver, || {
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
    let span = run.span;
    let Tally {
        hist,
        skipped,
        excluded,
        unanswered,
    } = tally(&answers, &sender.stamps, span);
    if let Some(path) = std::env::var_os("REVCTL_BENCH_RAW") {
        std::fs::write(path, raw_csv(&answers, &sender.stamps))?;
    }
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
        );
    Ok(run.result(summary))
}

/// The samples of the measured period by how they were answered.
struct Tally {
    /// Latencies of the samples answered (by their own or a later hypothesis).
    hist: Recorder,
    /// Answered only by a later sample's hypothesis.
    skipped: u64,
    /// Not answerable by design (window restarted or too short).
    excluded: u64,
    /// Not answered at all.
    unanswered: u64,
}

/// Counts the answers to the samples stamped in `span` (`stamps`: every
/// sample sent, index = seq − 1).
fn tally(answers: &[Answer], stamps: &[u64], span: Span) -> Tally {
    let mut hist = Recorder::new();
    let (mut skipped, mut excluded) = (0u64, 0u64);
    let mut answered = vec![false; stamps.len()];
    for a in answers {
        answered[a.index] = true;
        let stamp = stamps[a.index];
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
    let unanswered = stamps
        .iter()
        .zip(&answered)
        .filter(|(s, a)| span.contains(**s) && !**a)
        .count() as u64;
    Tally {
        hist,
        skipped,
        excluded,
        unanswered,
    }
}

/// Every answer as a CSV row `stamp_ns,latency_ns,kind` (`REVCTL_BENCH_RAW`).
fn raw_csv(answers: &[Answer], stamps: &[u64]) -> String {
    let mut text = String::from("stamp_ns,latency_ns,kind\n");
    for a in answers {
        let stamp = stamps[a.index];
        text += &format!("{stamp},{},{:?}\n", a.t_recv.saturating_sub(stamp), a.kind);
    }
    text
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

#[cfg(test)]
mod tests {
    use revctl::msg::{Hypothesis, HYPOTHESIS_SWITCHED};

    use super::*;

    /// Samples every 10 µs from 10 µs on.
    fn stamps() -> Vec<u64> {
        (1..=10).map(|k| k * 10_000).collect()
    }

    fn hyp(seq: u64, stamp_ns: u64, window_start_ns: u64, samples: u32) -> Hypothesis {
        Hypothesis {
            seq,
            stamp_ns,
            window_start_ns,
            samples,
            layout_hash: 1,
            pool_hash: 2,
            ..Hypothesis::ZERO
        }
    }

    /// Four hypotheses over the ten samples: a short window, a batch (one
    /// hypothesis lost before it), a restart, and one that answers nothing.
    fn account() -> (E2eAccount, Vec<Answer>) {
        let mut acc = E2eAccount {
            hashes: (1, 2),
            ..E2eAccount::default()
        };
        let mut answers = Vec::new();
        let s = stamps();
        let mut restart = hyp(4, 80_000, 75_000, 1);
        restart.flags = HYPOTHESIS_SWITCHED;
        restart.dropped = 5;
        restart.rejected = 1;
        let mut again = hyp(5, 80_000, 75_000, 2);
        (again.dropped, again.rejected) = (7, 4);
        let mut batch = hyp(3, 60_000, 10_000, 6);
        (batch.dropped, batch.rejected) = (2, 1);
        for (h, t) in [
            (hyp(1, 30_000, 10_000, 3), 33_000),
            (batch, 64_000),
            (restart, 81_000),
            (again, 90_500),
        ] {
            acc.hypothesis(&h, t, &s, 3, &mut answers);
        }
        (acc, answers)
    }

    #[test]
    fn each_sample_is_answered_by_the_first_hypothesis_that_covers_it() {
        let (acc, answers) = account();
        let got: Vec<(usize, u64, AnswerKind)> = answers
            .iter()
            .map(|a| (a.index, a.t_recv, a.kind))
            .collect();
        use AnswerKind::*;
        assert_eq!(
            got,
            [
                // Window of 3: the two oldest had fewer than 3 samples behind them.
                (0, 33_000, Excluded),
                (1, 33_000, Excluded),
                (2, 33_000, Own),
                (3, 64_000, Later),
                (4, 64_000, Later),
                (5, 64_000, Own),
                // Sample 6 is older than the restarted window; 7 alone in it.
                (6, 81_000, Excluded),
                (7, 81_000, Excluded),
            ]
        );
        assert_eq!(acc.hypotheses, 4);
        assert_eq!(acc.lost_hypotheses, 1);
        assert_eq!(acc.switched, 1);
        assert_eq!(acc.foreign, 0);
        assert_eq!(acc.window_sum, 12.0);
    }

    #[test]
    fn the_daemon_s_counters_are_taken_over_the_measured_period() {
        let (acc, _) = account();
        let all = Span {
            measure: 0,
            stop: 100_000,
        };
        assert_eq!(acc.counters_in(all), (7, 4));
        let late = Span {
            measure: 50_000,
            stop: 100_000,
        };
        assert_eq!(acc.counters_in(late), (5, 3));
        let none = Span {
            measure: 90_000,
            stop: 100_000,
        };
        assert_eq!(acc.counters_in(none), (0, 0));
    }

    #[test]
    fn hypotheses_of_another_robot_or_pool_are_counted() {
        let mut acc = E2eAccount {
            hashes: (1, 3),
            ..E2eAccount::default()
        };
        acc.hypothesis(
            &hyp(1, 30_000, 10_000, 3),
            33_000,
            &stamps(),
            3,
            &mut Vec::new(),
        );
        assert_eq!(acc.foreign, 1);
    }

    #[test]
    fn the_tally_counts_only_the_samples_of_the_measured_period() {
        let (_, answers) = account();
        // Samples 1 to 8 (20 µs to 90 µs).
        let span = Span {
            measure: 20_000,
            stop: 95_000,
        };
        let t = tally(&answers, &stamps(), span);
        assert_eq!(t.excluded, 3);
        assert_eq!(t.skipped, 2);
        assert_eq!(t.hist.len(), 4);
        // Sample 8 had no hypothesis; 9 is outside.
        assert_eq!(t.unanswered, 1);
        let s = t.hist.summary(0);
        // Latencies 3, 24, 14 and 4 µs (3 significant digits).
        assert!((s.max_us - 24.0).abs() < 0.05, "{}", s.max_us);
        assert!((s.p50_us - 4.0).abs() < 0.05, "{}", s.p50_us);
    }

    #[test]
    fn the_raw_rows_give_stamp_latency_and_kind() {
        let (_, answers) = account();
        let csv = raw_csv(&answers, &stamps());
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + answers.len());
        assert_eq!(lines[0], "stamp_ns,latency_ns,kind");
        assert_eq!(lines[3], "30000,3000,Own");
        assert_eq!(lines[4], "40000,24000,Later");
    }
}
