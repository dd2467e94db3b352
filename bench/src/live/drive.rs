//! The bench's side of a live run: the far end started, samples made and
//! sent at the plan's rate, what comes back received with its receive time
//! (spin: one thread busy-polls; event: a second thread waits on the event).

use std::ffi::OsString;
use std::fmt::Debug;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use revctl::config::Wake;
use revctl::ipc::{now_ns, wait_for_notification, ControllerPorts, Ctx, Svc};
use revctl::model::Model;
use revctl::msg::{layout_hash, JointState};
use revctl::process::Guard;

use super::session::Session;
use super::{LivePlan, LiveResult};
use crate::machine::pin_self_raw;
use crate::motion::LoopedMotion;
use crate::stats::Percentiles;

/// Starts a run: its far end (the daemon or the echo) `program args` as
/// `what`, its log `log` in the session's folder, pinned to the plan's first
/// CPU; the calling thread pinned to the second; the controller ports on
/// the session's configuration.
pub(super) fn start(
    plan: &LivePlan,
    session: &Session,
    what: &str,
    program: &Path,
    args: &[OsString],
    log: &str,
) -> Result<(Guard, ControllerPorts)> {
    let child = spawn_far_end(
        what,
        program,
        args,
        plan.cpus.map(|c| c.0),
        session.dir.join(log),
    )?;
    if let Some((_, cpu)) = plan.cpus {
        crate::machine::pin_current_thread(cpu)?;
    }
    let ports = ControllerPorts::open(&session.cfg, "revctl-bench-controller")?;
    Ok((child, ports))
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

/// The controller side: makes and sends samples of a motion.
pub(super) struct Sender<'a> {
    motion: &'a LoopedMotion,
    model: &'a Model,
    layout: u64,
    q: Vec<f64>,
    seq: u64,
    t0: u64,
    /// Stamp of every sample sent, index = seq − 1.
    pub(super) stamps: Vec<u64>,
}

impl<'a> Sender<'a> {
    /// A sender of `motion` on `model`, with room for the plan's stamps.
    pub(super) fn new(plan: &LivePlan, model: &'a Model, motion: &'a LoopedMotion) -> Sender<'a> {
        Sender {
            motion,
            model,
            layout: layout_hash(model),
            q: vec![0.0; model.nq],
            seq: 0,
            t0: 0,
            stamps: Vec::with_capacity(((plan.warmup + plan.seconds + 1.0) * plan.rate) as usize),
        }
    }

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
pub(super) struct Span {
    /// Start of the measured period.
    pub(super) measure: u64,
    /// Its end: the last sample is sent before.
    pub(super) stop: u64,
}

impl Span {
    pub(super) fn contains(&self, stamp: u64) -> bool {
        stamp >= self.measure && stamp < self.stop
    }
}

/// The receiving side: a subscriber, the event it waits on in event mode,
/// the node that keeps them.
pub struct Receiver<T: Debug + ZeroCopySend + Copy + 'static> {
    pub(super) _node: Node<Svc>,
    pub(super) subscriber: Subscriber<Svc, T, ()>,
    pub(super) listener: Listener<Svc>,
    pub(super) service: String,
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
pub(super) fn drive<T: Debug + ZeroCopySend + Copy + Send + 'static>(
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
                    let waitset = revctl::ipc::waitset()?;
                    let guard = waitset
                        .attach_notification(&receiver.listener)
                        .ctx(|| "attaching the listener".into())?;
                    let mut got = Vec::new();
                    while !stop.load(Ordering::Relaxed) {
                        // A stop request ends the sending side, which stops this one.
                        wait_for_notification(&waitset, &guard, &receiver.listener, TICK)?;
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
pub(super) struct Sent {
    /// The measured period.
    pub(super) span: Span,
    /// Samples sent in the measured period.
    pub(super) sent: u64,
    /// Achieved send rate over the measured period (Hz).
    achieved_rate: f64,
    /// Send slots skipped (the thread was late).
    late_slots: u64,
    /// CPU taken by other processes and stolen during the measured period.
    others: Option<crate::machine::Interfered>,
}

impl Sent {
    /// The run's result: `summary` (latencies and drops) with the sending
    /// side's figures added (samples sent, achieved rate, late slots, the CPU
    /// other processes took and the steal).
    pub(super) fn result(&self, summary: Percentiles) -> LiveResult {
        let (others, steal) = crate::machine::Interfered::json(self.others);
        LiveResult {
            summary: summary
                .with("sent", self.sent)
                .with("achieved_rate_hz", self.achieved_rate)
                .with("late_slots", self.late_slots)
                .with("other_processes_cpus", others)
                .with("steal_cpus", steal),
            sent: self.sent,
            achieved_rate: self.achieved_rate,
            late_slots: self.late_slots,
        }
    }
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
            let (caught_up, missed) = catch_up(next, now_ns() as f64, period);
            next = caught_up;
            late_slots += missed;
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
    let others = interference.and_then(|i| i.end());
    let (sent, achieved_rate) = sent_stats(&sender.stamps, span);
    Ok(Sent {
        span,
        sent,
        achieved_rate,
        late_slots,
        others,
    })
}

/// The next send time after a send at `now`, when the next is due at
/// `next`: moved on by whole periods until it is at least half a period
/// after `now`; and the number of slots skipped so.
fn catch_up(next: f64, now: f64, period: f64) -> (f64, u64) {
    if next < now + 0.5 * period {
        let missed = ((now + 0.5 * period - next) / period).ceil();
        (next + missed * period, missed as u64)
    } else {
        (next, 0)
    }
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

/// Samples stamped in `span`, and their rate (Hz) from the first to the last.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_send_skips_whole_periods_and_keeps_half_a_period() {
        // On time: the next slot stands.
        assert_eq!(catch_up(2_000.0, 1_000.0, 1_000.0), (2_000.0, 0));
        assert_eq!(catch_up(1_500.0, 1_000.0, 1_000.0), (1_500.0, 0));
        // Less than half a period left: one slot skipped.
        assert_eq!(catch_up(1_400.0, 1_000.0, 1_000.0), (2_400.0, 1));
        // 2.3 periods late: three slots skipped, 0.7 of a period left.
        assert_eq!(catch_up(1_000.0, 3_300.0, 1_000.0), (4_000.0, 3));
    }

    #[test]
    fn the_send_figures_cover_the_measured_period() {
        let span = Span {
            measure: 1_000_000,
            stop: 3_000_000,
        };
        assert!(!span.contains(999_999));
        assert!(span.contains(1_000_000));
        assert!(!span.contains(3_000_000));
        // Every 0.5 ms from 0 to 4 ms: 1, 1.5, 2 and 2.5 ms are inside.
        let stamps: Vec<u64> = (0..=8).map(|k| k * 500_000).collect();
        let (n, rate) = sent_stats(&stamps, span);
        assert_eq!(n, 4);
        assert!((rate - 2_000.0).abs() < 1e-9, "{rate}");
        assert_eq!(sent_stats(&stamps[..3], span), (1, 0.0));
    }

    #[test]
    fn the_far_end_is_pinned_and_gets_the_iceoryx2_log_level() {
        let dir = std::env::temp_dir().join(format!("revctl-bench-drive-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let args: Vec<OsString> = vec![
            "-c".into(),
            "echo \"level $IOX2_LOG_LEVEL\"; grep Cpus_allowed_list /proc/self/status".into(),
        ];
        // The last CPU this process may run on.
        let cpu = core_affinity::get_core_ids().unwrap().last().unwrap().id;
        let mut child =
            spawn_far_end("sh", Path::new("sh"), &args, Some(cpu), dir.join("sh.log")).unwrap();
        let t = Instant::now();
        while child.exited().unwrap().is_none() {
            assert!(t.elapsed() < Duration::from_secs(5), "sh did not exit");
            std::thread::sleep(Duration::from_millis(5));
        }
        let level = std::env::var("IOX2_LOG_LEVEL").unwrap_or_else(|_| "Error".into());
        let log = child.log_tail(2);
        assert_eq!(log[0], format!("level {level}"));
        assert_eq!(
            log[1].split_whitespace().collect::<Vec<_>>(),
            ["Cpus_allowed_list:", &cpu.to_string()]
        );
        child.stop().unwrap();
        std::fs::remove_dir_all(dir).ok();
    }
}
