//! Live latency over iceoryx2, in the style of iceoryx2's benchmarks: two
//! participants pinned to two CPUs and started together, every sample's
//! latency recorded in an hdrhistogram.
//!
//! - [`end_to_end`]: the bench's controller publishes `JointState` at a
//!   rate to the real `revctld` (a child process with a temporary
//!   configuration: unique service names, the chosen wake-up mode) and
//!   receives its `Hypothesis`; latency = receive time − the sample's stamp.
//! - [`transport_floor`]: the same samples, the same services and wake-up
//!   mode, echoed back by a trivial process (`revctl-bench echo`): the
//!   transport's own cost, the floor the end-to-end number is compared to.
//!
//! The bench's side is one thread: it publishes when a sample is due and in
//! between receives (spin: busy-polls; event: waits on the event with a
//! timeout until the next sample is due). Stamps are CLOCK_MONOTONIC ns,
//! taken when the sample is made, as the daemon's `ipc::now_ns`.
//! The services are those of `revctl::ipc`, as revctld opens them, so both
//! sides agree on every quality of service.

pub mod echo;

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use std::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use revctl::config::{DaemonConfig, Wake, DEFAULT_DAEMON_TOML};
use revctl::model::Model;
use revctl::msg::{layout_hash, pool_hash, JointState};
use revctl::process::Guard;
use revctl::task::Pool;
use revctl::window::StreamSettings;

use crate::machine::pin_self_raw;
use crate::motion::LoopedMotion;
use crate::stats::{Recorder, Summary};
use revctl::ipc::{self, now_ns, ControllerPorts, Ctx, HypothesisPublisher, Svc};

/// The wake-up mode's name in the configuration.
pub fn wake_name(w: Wake) -> &'static str {
    match w {
        Wake::Event => "event",
        Wake::Spin => "spin",
    }
}

/// A temporary daemon configuration with service names of its own, in a
/// temporary folder removed on drop.
#[derive(Debug)]
pub struct Session {
    /// The folder (config file, child logs).
    pub dir: PathBuf,
    /// The configuration.
    pub cfg: DaemonConfig,
    /// Its file.
    pub cfg_path: PathBuf,
    /// Service of the echoed samples (transport floor).
    pub echo_service: String,
}

impl Session {
    /// The shipped configuration with unique service names
    /// (`revctl-bench-<pid>-<n>-<tag>/…`), `wake`, the window, and logs at
    /// `warn`.
    pub fn new(tag: &str, wake: Wake, window_s: f64, hop: usize) -> Result<Session> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let prefix = format!("revctl-bench-{}-{n}-{tag}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let mut t: toml::Table = DEFAULT_DAEMON_TOML
            .parse()
            .context("the shipped config/daemon.toml")?;
        t.insert("log_level".into(), "warn".into());
        t.insert("wake".into(), wake_name(wake).into());
        let services = t
            .get_mut("services")
            .and_then(toml::Value::as_table_mut)
            .context("config/daemon.toml has no [services]")?;
        for key in ["joint_state", "hypothesis", "status", "daemon"] {
            services.insert(key.into(), format!("{prefix}/{key}").into());
        }
        let window = t
            .get_mut("window")
            .and_then(toml::Value::as_table_mut)
            .context("config/daemon.toml has no [window]")?;
        window.insert("seconds".into(), window_s.into());
        window.insert("hop".into(), (hop as i64).into());
        let text = toml::to_string(&t)?;
        let cfg = DaemonConfig::from_toml(&text).context("the bench's daemon configuration")?;
        let cfg_path = dir.join("daemon.toml");
        std::fs::write(&cfg_path, &text)
            .with_context(|| format!("cannot write {}", cfg_path.display()))?;
        Ok(Session {
            dir,
            cfg,
            cfg_path,
            echo_service: format!("{prefix}/echo"),
        })
    }

    /// The configuration with `joint_state` renamed to the echo service:
    /// the echoed samples travel with the joint-state quality of service.
    pub fn echo_cfg(&self) -> DaemonConfig {
        let mut c = self.cfg.clone();
        c.services.joint_state = self.echo_service.clone();
        c
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

/// Starts the far end of a run (the daemon or the echo): `program args`,
/// pinned to `cpu` if given, stdout and stderr to `log`, iceoryx2's log at
/// `IOX2_LOG_LEVEL` (default Error); stopped with SIGTERM on drop.
fn spawn_far_end(
    what: &str,
    program: &Path,
    args: &[OsString],
    cpu: Option<usize>,
    log: PathBuf,
) -> Result<Guard> {
    let mut cmd = Command::new(program);
    cmd.args(args).env(
        "IOX2_LOG_LEVEL",
        std::env::var("IOX2_LOG_LEVEL").unwrap_or_else(|_| "Error".into()),
    );
    if let Some(cpu) = cpu {
        // SAFETY: the closure only calls sched_setaffinity (async-signal-safe).
        unsafe {
            cmd.pre_exec(move || pin_self_raw(cpu));
        }
    }
    Guard::spawn(what, &mut cmd, log)
}

/// What a live run is asked to do.
#[derive(Debug, Clone)]
pub struct LivePlan {
    /// Samples per second.
    pub rate: f64,
    /// Seconds sent before the measurement (window fill, connections).
    pub warmup: f64,
    /// Seconds measured.
    pub seconds: f64,
    /// Wake-up mode of both sides.
    pub wake: Wake,
    /// CPU of the daemon / echo process, CPU of the bench's thread.
    pub cpus: Option<(usize, usize)>,
    /// Window length (s) and hop of the daemon.
    pub window: f64,
    /// A hypothesis every `hop` samples.
    pub hop: usize,
}

/// The result of a live run.
#[derive(Debug)]
pub struct LiveResult {
    /// Latency summary with drops and their breakdown.
    pub summary: Summary,
    /// Samples sent in the measured period.
    pub sent: u64,
    /// Achieved send rate over the measured period (Hz).
    pub achieved_rate: f64,
    /// Send slots skipped because the bench's thread was late by more than
    /// one period.
    pub late_slots: u64,
}

/// The controller side: makes and sends samples of a motion.
struct Sender<'a> {
    motion: &'a LoopedMotion,
    model: &'a Model,
    layout: u64,
    q: Vec<f64>,
    seq: u64,
    t0: u64,
    /// Stamp of every sample sent, index = seq − 1.
    stamps: Vec<u64>,
}

impl Sender<'_> {
    fn send(&mut self, ports: &ControllerPorts) -> Result<()> {
        let now = now_ns();
        let t = now.saturating_sub(self.t0) as f64 * 1e-9;
        self.motion.sample_into(self.model, t, &mut self.q);
        self.seq += 1;
        let js = JointState::new(self.seq, now, self.layout, &self.q, None)
            .context("the robot does not fit in a JointState")?;
        ports.send(js)?;
        self.stamps.push(now);
        Ok(())
    }
}

/// Times of a run (ns, CLOCK_MONOTONIC).
#[derive(Debug, Clone, Copy)]
struct Span {
    measure: u64,
    stop: u64,
}

impl Span {
    fn contains(&self, stamp: u64) -> bool {
        stamp >= self.measure && stamp < self.stop
    }
}

/// The receiving side: a subscriber, the event it waits on in event mode,
/// the node that keeps them.
pub struct Receiver<T: Debug + ZeroCopySend + Copy + 'static> {
    _node: Node<Svc>,
    subscriber: Subscriber<Svc, T, ()>,
    listener: Listener<Svc>,
    service: String,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    /// Takes every queued sample, each with its receive time.
    fn drain(&self, out: &mut Vec<(T, u64)>) -> Result<usize> {
        let mut n = 0;
        while let Some(s) = self
            .subscriber
            .receive()
            .ctx(|| format!("service '{}': receiving", self.service))?
        {
            let t = now_ns();
            out.push((*s.payload(), t));
            n += 1;
        }
        Ok(n)
    }
}

/// How long the receiver goes on after the last sample was sent: the
/// answers to the last samples.
const DRAIN_NS: u64 = 100_000_000;
/// Longest sleep of the event-mode receiver (stop checks).
const TICK: Duration = Duration::from_millis(10);

/// Sleeps until `t` (CLOCK_MONOTONIC ns), absolute.
fn sleep_until(t: u64) {
    let ts = libc::timespec {
        tv_sec: (t / 1_000_000_000) as libc::time_t,
        tv_nsec: (t % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        );
    }
}

/// Sends at the plan's rate from the calling thread and collects what
/// comes back, with receive times, until the end of the measured period
/// plus [`DRAIN_NS`].
///
/// Spin: one thread publishes when a sample is due and busy-polls the
/// subscriber in between. Event: the calling thread sleeps until each
/// sample is due (`clock_nanosleep`, absolute, timer slack 1 ns) and
/// publishes; a second thread on the same CPU waits on the returning event
/// (a WaitSet, as the daemon) and receives. `make_receiver` builds the
/// receiving ports on the thread that uses them (ports are not `Send`);
/// `far_end_ready` says when the far end's ports are connected.
fn drive<T: Debug + ZeroCopySend + Copy + Send + 'static>(
    plan: &LivePlan,
    ports: &ControllerPorts,
    child: &mut Guard,
    sender: &mut Sender<'_>,
    make_receiver: impl FnOnce() -> Result<Receiver<T>> + Send,
    far_end_ready: impl FnMut() -> bool,
) -> Result<(Sent, Vec<(T, u64)>)> {
    match plan.wake {
        Wake::Spin => {
            let receiver = make_receiver()?;
            wait_ready(child, far_end_ready)?;
            let mut got = Vec::new();
            let r = send_loop(plan, ports, child, sender, |until| {
                receiver.drain(&mut got)?;
                // Busy-poll until the next sample is due.
                while now_ns() < until {
                    if receiver.drain(&mut got)? == 0 {
                        std::hint::spin_loop();
                    }
                }
                Ok(())
            })?;
            let end = now_ns() + DRAIN_NS;
            while now_ns() < end {
                receiver.drain(&mut got)?;
            }
            Ok((r, got))
        }
        Wake::Event => {
            let stop = AtomicBool::new(false);
            let ready = std::sync::Barrier::new(2);
            let cpu = plan.cpus.map(|c| c.1);
            std::thread::scope(|scope| {
                let receiving = scope.spawn(|| -> Result<Vec<(T, u64)>> {
                    // The barrier is passed whatever happens, so that the
                    // sending side never waits for a thread that failed.
                    let made = cpu
                        .map_or(Ok(()), crate::machine::pin_current_thread)
                        .and_then(|()| make_receiver());
                    ready.wait();
                    let receiver = made?;
                    let waitset = WaitSetBuilder::new()
                        .create::<Svc>()
                        .ctx(|| "creating the WaitSet".into())?;
                    let guard = waitset
                        .attach_notification(&receiver.listener)
                        .ctx(|| "attaching the listener".into())?;
                    let mut got = Vec::new();
                    while !stop.load(Ordering::Relaxed) {
                        waitset
                            .wait_and_process_once_with_timeout(
                                |id| {
                                    if id.has_event_from(&guard) {
                                        receiver.listener.try_wait(|_| {}).ok();
                                    }
                                    CallbackProgression::Continue
                                },
                                TICK,
                            )
                            .ctx(|| "waiting on the WaitSet".into())?;
                        receiver.drain(&mut got)?;
                    }
                    Ok(got)
                });
                ready.wait();
                let sent = (|| {
                    wait_ready(child, far_end_ready)?;
                    // SAFETY: prctl on the calling thread's timer slack (ns).
                    unsafe {
                        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
                    }
                    let r = send_loop(plan, ports, child, sender, |until| {
                        sleep_until(until);
                        Ok(())
                    })?;
                    sleep_until(now_ns() + DRAIN_NS);
                    Ok::<_, anyhow::Error>(r)
                })();
                stop.store(true, Ordering::Relaxed);
                let got = receiving
                    .join()
                    .map_err(|_| anyhow::anyhow!("the receiving thread panicked"))??;
                Ok((sent?, got))
            })
        }
    }
}

/// What the sending side reports.
#[derive(Debug, Clone, Copy)]
struct Sent {
    /// The measured period.
    span: Span,
    /// Send slots skipped (the thread was late).
    late_slots: u64,
    /// CPU taken by other processes and stolen during the measured period.
    others: Option<crate::machine::Interfered>,
}

/// Sends one sample per period until the end of the measured period;
/// `pause(until)` passes the time until the next sample is due.
fn send_loop(
    plan: &LivePlan,
    ports: &ControllerPorts,
    child: &mut Guard,
    sender: &mut Sender<'_>,
    mut pause: impl FnMut(u64) -> Result<()>,
) -> Result<Sent> {
    let period = 1e9 / plan.rate;
    let t_start = now_ns();
    sender.t0 = t_start;
    let measure = t_start + (plan.warmup * 1e9) as u64;
    let span = Span {
        measure,
        stop: measure + (plan.seconds * 1e9) as u64,
    };
    let mut next = t_start as f64;
    let mut late_slots = 0u64;
    let mut last_check = t_start;
    let mut interference = None;
    loop {
        let now = now_ns();
        if now >= span.stop {
            break;
        }
        if interference.is_none() && now >= span.measure {
            interference = Some(crate::machine::Interference::start(
                &child.pid().into_iter().collect::<Vec<_>>(),
            ));
        }
        if now as f64 >= next {
            sender.send(ports)?;
            next += period;
            // Late (the thread was not running): skip the missed slots, and
            // keep at least half a period to the next sample, so that the
            // recogniser never sees a burst of samples a few µs apart (a
            // time step 20 times shorter than the next restarts its stream).
            let now = now_ns() as f64;
            if next < now + 0.5 * period {
                let missed = ((now + 0.5 * period - next) / period).ceil();
                late_slots += missed as u64;
                next += missed * period;
            }
        }
        if now.saturating_sub(last_check) > 100_000_000 {
            last_check = now;
            child.check()?;
            if ports.node.wait(Duration::ZERO).is_err() {
                bail!("interrupted");
            }
        }
        pause(next as u64)?;
    }
    Ok(Sent {
        span,
        late_slots,
        others: interference.and_then(|i| i.end()),
    })
}

fn wait_ready(child: &mut Guard, mut ready: impl FnMut() -> bool) -> Result<()> {
    let t = Instant::now();
    while !ready() {
        child.check()?;
        if t.elapsed() > Duration::from_secs(20) {
            bail!(
                "{} did not come up within 20 s; its log:\n{}",
                child.name(),
                child.log_tail(8).join("\n")
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // Let the publishers see the new subscribers.
    std::thread::sleep(Duration::from_millis(50));
    Ok(())
}

fn sent_stats(stamps: &[u64], span: Span) -> (u64, f64) {
    let inside: Vec<u64> = stamps
        .iter()
        .copied()
        .filter(|s| span.contains(*s))
        .collect();
    let n = inside.len() as u64;
    let rate = if n > 1 {
        (n - 1) as f64 / ((inside[inside.len() - 1] - inside[0]) as f64 * 1e-9)
    } else {
        0.0
    };
    (n, rate)
}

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

/// The transport floor: the same controller ports, samples and wake-up
/// mode, each sample echoed back by `revctl-bench echo` (the bench's own
/// binary, `exe`), pinned where the daemon would be; latency = receive time
/// of the echo − the sample's stamp. Drops: samples of the measured period
/// not echoed back.
pub fn transport_floor(
    plan: &LivePlan,
    exe: &Path,
    model: &Model,
    motion: &LoopedMotion,
) -> Result<LiveResult> {
    let session = Session::new(
        &format!("floor-{}", wake_name(plan.wake)),
        plan.wake,
        plan.window,
        plan.hop,
    )?;
    let cfg = &session.cfg;
    let ecfg = session.echo_cfg();
    let args: Vec<OsString> = vec![
        "echo".into(),
        "--config".into(),
        session.cfg_path.clone().into(),
        "--service".into(),
        session.echo_service.clone().into(),
    ];
    let mut child = spawn_far_end(
        "the echo",
        exe,
        &args,
        plan.cpus.map(|c| c.0),
        session.dir.join("echo.log"),
    )?;
    if let Some((_, cpu)) = plan.cpus {
        crate::machine::pin_current_thread(cpu)?;
    }
    let ports = ControllerPorts::open(cfg, "revctl-bench-controller")?;
    let js_service = ipc::joint_state_service(&ports.node, cfg)?;
    let echo_service = ipc::joint_state_service(&ports.node, &ecfg)?;
    let mut sender = Sender {
        motion,
        model,
        layout: layout_hash(model),
        q: vec![0.0; model.nq],
        seq: 0,
        t0: 0,
        stamps: Vec::with_capacity(((plan.warmup + plan.seconds + 1.0) * plan.rate) as usize),
    };
    let name = session.echo_service.clone();
    let make_receiver = || -> Result<Receiver<JointState>> {
        let (node, _) = ipc::node("revctl-bench-floor")?;
        let subscriber = ipc::joint_state_service(&node, &ecfg)?
            .subscriber_builder()
            .buffer_size(ecfg.capacities.subscriber_buffer)
            .create()
            .ctx(|| format!("service '{name}': creating the subscriber"))?;
        let listener = ipc::event_service(&node, &ecfg, &name)?
            .listener_builder()
            .create()
            .ctx(|| format!("service '{name}' (event): creating the listener"))?;
        Ok(Receiver {
            _node: node,
            subscriber,
            listener,
            service: name.clone(),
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
            && echo_service.dynamic_config().number_of_publishers() >= 1
    })?;
    child.stop()?;
    let (sent, achieved_rate) = sent_stats(&sender.stamps, span);
    let mut hist = Recorder::new();
    for (js, t) in &got {
        if span.contains(js.stamp_ns) {
            hist.record(t - js.stamp_ns);
        }
    }
    if let Some(path) = std::env::var_os("REVCTL_BENCH_RAW") {
        let mut text = String::from("stamp_ns,latency_ns\n");
        for (js, t) in &got {
            text += &format!("{},{}\n", js.stamp_ns, t.saturating_sub(js.stamp_ns));
        }
        let mut path = std::path::PathBuf::from(path);
        path.as_mut_os_string().push(".transport");
        std::fs::write(path, text)?;
    }
    let drops = sent.saturating_sub(hist.len());
    let summary = hist
        .summary(drops)
        .with("sent", sent)
        .with("achieved_rate_hz", achieved_rate)
        .with("late_slots", late_slots)
        .with(
            "other_processes_cpus",
            crate::machine::Interfered::json(others).0,
        )
        .with("steal_cpus", crate::machine::Interfered::json(others).1);
    Ok(LiveResult {
        summary,
        sent,
        achieved_rate,
        late_slots,
    })
}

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
