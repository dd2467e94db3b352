//! The long-run soak of the streaming recogniser (issue 13, "Long runs stay
//! exact"): paper motion 2a simulated at 1 kHz with 1 mrad joint noise,
//! looped as `revctl simulate --loop` loops (a 0.5 s pause between loops,
//! so the stream restarts at every loop) and fed sample after sample into
//! one [`Stream`], times increasing continuously. The run is whole loops
//! for the given duration of motion, then the last loop up to 1.5 s, where
//! 2a still moves (so the final hypothesis is made from the last window,
//! not held from before it). Memory (VmRSS) is read after the first loop
//! and at the end.
//!
//! At the end the long stream's final hypothesis is compared (task set,
//! gains, residues) with:
//! - a fresh stream fed the samples the long stream's last window was made
//!   from: those since its last restart, the start of the last loop. This is
//!   the check: nothing of the millions of samples before may remain;
//! - the long stream itself at the same point of an earlier loop (the
//!   motion and its noise repeat exactly, so a difference there is rounding
//!   grown with the absolute times);
//! - diagnostics: a fresh stream fed only the last window's samples (its
//!   smoothing half-width is chosen from the noise of its own first samples,
//!   so it may differ by one from the long stream's), and the same with the
//!   long stream's half-width imposed.
//!
//! `SOAK_PAUSE=0` loops without a pause (each loop start a jump back to the
//! initial posture, the stream restarting at the velocity jump);
//! `SOAK_END=T` ends the last loop at T s; `SOAK_NO_SWITCHES=1` turns the
//! switch detection off (memory diagnostic); `SOAK_EVERY_LOOP=1` prints
//! memory at every loop.
//!
//! `cargo build --release -p revctl-bench --example soak &&
//!  target/release/examples/soak [SECONDS_OF_MOTION=3600] [SIGMA=1e-3]`
use std::time::Instant;

use revctl::robot::Robot;
use revctl::task::Pool;
use revctl::window::{Hypothesis, Stream, StreamSettings};
use revctl_bench::recognize_fixture::Fixture;

const DT: f64 = 0.001;

/// The pause between loops (s), as `revctl simulate --loop` makes: more
/// than the stream's 0.5 s gap, so every loop is a restart of the stream.
const PAUSE: f64 = 0.5;

/// Where the run ends in its last loop (s after the loop's start): 2a still
/// moves there (its hypotheses are held from about 1.6 s on), so the final
/// hypothesis is made from the last window, not held from before it.
const END_TK: f64 = 1.5;

/// Resident set size (MiB), from /proc/self/status.
fn rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// The looped motion: sample `i` is the motion's sample `i mod len` of loop
/// `i / len`, at `loop·(duration + dt + pause) + t_k`: one period and the
/// pause after the previous loop's last sample (at `t_k = duration`).
struct Looped {
    times: Vec<f64>,
    q: Vec<Vec<f64>>,
    duration: f64,
    pause: f64,
}

impl Looped {
    fn len(&self) -> usize {
        self.times.len()
    }
    fn t(&self, i: usize) -> f64 {
        let (l, k) = (i / self.len(), i % self.len());
        l as f64 * (self.duration + DT + self.pause) + self.times[k]
    }
    fn q(&self, i: usize) -> &[f64] {
        &self.q[i % self.len()]
    }
}

/// The settings: the defaults; diagnostic only, `SOAK_NO_SWITCHES=1`
/// turns the switch detection off (one window segment for the whole run).
fn settings() -> StreamSettings {
    StreamSettings {
        detect_switches: std::env::var_os("SOAK_NO_SWITCHES").is_none(),
        ..StreamSettings::default()
    }
}

fn stream(robot: &Robot) -> Stream {
    let pool = Pool::humanoid(&robot.model).expect("shipped pool");
    Stream::new(robot.model.clone(), pool, settings())
}

/// Feeds samples `from..=to` into `s`; its last hypothesis.
fn feed(s: &mut Stream, m: &Looped, from: usize, to: usize) -> Option<Hypothesis> {
    let mut last = None;
    for i in from..=to {
        if let Some(h) = s.push(m.t(i), m.q(i)).expect("sample accepted") {
            last = Some(h);
        }
    }
    last
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

/// Same active set (as sets), and the largest relative differences of
/// gains and residues task by task (NaN if the sets differ).
fn compare(a: &Hypothesis, b: &Hypothesis) -> (bool, f64, f64) {
    let mut sa = a.active.clone();
    let mut sb = b.active.clone();
    sa.sort();
    sb.sort();
    if sa != sb {
        return (false, f64::NAN, f64::NAN);
    }
    let (mut g, mut r) = (0.0f64, 0.0f64);
    for (ia, t) in a.active.iter().enumerate() {
        let ib = b.active.iter().position(|x| x == t).expect("same set");
        g = g.max(rel(a.gains[ia], b.gains[ib]));
        r = r.max(rel(a.residues[ia], b.residues[ib]));
    }
    (true, g, r)
}

fn show(label: &str, s: &Stream, h: &Hypothesis) {
    let names: Vec<&str> = h
        .active
        .iter()
        .map(|&i| s.pool().tasks[i].name.as_str())
        .collect();
    println!(
        "  {label}: stamp {:.3} window ({:.3}, {:.3}) samples {} held {} lag {:.3} h {} sigma {:.4e}\n    active {:?}\n    gains    {:?}\n    residues {:?}\n    E0 {:.6e} Ef {:.6e} norms_after {:?}",
        h.stamp,
        h.window.0,
        h.window.1,
        h.samples,
        h.held,
        h.lag,
        s.half_width(),
        h.noise_sigma,
        names,
        h.gains,
        h.residues,
        h.norm_initial,
        h.norm_final,
        h.norms_after
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3600.0);
    let sigma: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1e-3);
    let pause: f64 = std::env::var("SOAK_PAUSE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(PAUSE);

    // motion 2a at 1 kHz, 1 mrad joint noise
    let f = Fixture::with_dt("2a", sigma, Some(DT));
    let robot = f.robot;
    let duration = *f.traj.times.last().expect("samples");
    let m = Looped {
        times: f.traj.times,
        q: f.traj.q,
        duration,
        pause,
    };
    // whole loops, then the last one up to END_TK: the end is in motion,
    // where the hypothesis is the window's own (not one held from before)
    let end_tk: f64 = std::env::var("SOAK_END")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(END_TK);
    let k_end = m
        .times
        .iter()
        .position(|&t| t >= end_tk - 1e-9)
        .unwrap_or(m.len() - 1);
    let total = ((seconds / DT).round() as usize / m.len()).max(1) * m.len() + k_end + 1;
    println!(
        "soak: motion 2a ({} samples, {} s per loop), {} samples, sigma {sigma}",
        m.len(),
        m.duration,
        total
    );

    // the long stream
    let mut s = stream(&robot);
    let mut hyps = 0u64;
    let mut held = 0u64;
    let mut last: Option<Hypothesis> = None;
    let mut last_switch = f64::NAN;
    let mut last_unheld = f64::NAN;
    // per loop: where its window restarted (t_k index) and its hypothesis
    // at the final sample's t_k (the motion repeats exactly, noise too)
    let mut per_loop: Vec<(Vec<usize>, Option<Hypothesis>)> = Vec::new();
    let mut rss_start = f64::NAN;
    let (mut rss_lo, mut rss_hi) = (f64::INFINITY, 0.0f64);
    let started = Instant::now();
    let mut loop_start = 0;
    for i in 0..total {
        if i % m.len() == 0 {
            loop_start = i;
            if i > 0 {
                let r = rss_mib();
                if rss_start.is_nan() {
                    rss_start = r;
                }
                rss_lo = rss_lo.min(r);
                rss_hi = rss_hi.max(r);
            }
            let l = i / m.len();
            if l > 0 && (l.is_power_of_two() || std::env::var_os("SOAK_EVERY_LOOP").is_some()) {
                eprintln!(
                    "  loop {l}: {:.0} s wall, switches {}, rss {:.1} MiB",
                    started.elapsed().as_secs_f64(),
                    s.switches(),
                    rss_mib()
                );
            }
        }
        if let Some(h) = s.push(m.t(i), m.q(i)).expect("sample accepted") {
            hyps += 1;
            held += h.held as u64;
            if h.switched {
                last_switch = h.stamp;
                let l = i / m.len();
                if l < 3 || i + 2 * m.len() > total {
                    let t0 = m.t(loop_start);
                    println!(
                        "  restart in loop {l}: at t_k {:.3} s, new window from t_k {:.3} s, h {}, sigma {:.3e}",
                        h.stamp - t0,
                        h.window.0 - t0,
                        s.half_width(),
                        s.noise_sigma()
                    );
                }
            }
            if !h.held {
                last_unheld = h.stamp;
            }
            let (l, k) = (i / m.len(), i % m.len());
            if per_loop.len() <= l {
                per_loop.push((Vec::new(), None));
            }
            if h.switched {
                per_loop[l].0.push(k);
            }
            if k == k_end {
                per_loop[l].1 = Some(h.clone());
            }
            last = Some(h);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let rss_end = rss_mib();
    rss_lo = rss_lo.min(rss_end);
    rss_hi = rss_hi.max(rss_end);
    let end = total - 1;
    let long = last.expect("a hypothesis");
    let loops = total as f64 / m.len() as f64;
    println!(
        "long: {total} samples ({loops:.2} loops), {wall:.1} s wall, switches {} ({:.3} per loop), hypotheses {hyps} (held {held}), last restart at {last_switch:.3} s, final t {:.3} s (t_k {:.3} s)",
        s.switches(),
        s.switches() as f64 / loops,
        m.t(end),
        m.times[end % m.len()]
    );
    println!(
        "long: last hypothesis not held at {last_unheld:.3} s (t_k {:.3} s)",
        last_unheld - m.t(loop_start)
    );
    println!("rss: after first loop {rss_start:.1} MiB, end {rss_end:.1} MiB, range {rss_lo:.1}..{rss_hi:.1} MiB");

    // the raw samples the long stream holds for its last window: from the
    // kernel start (h increments before) of its oldest output
    let h_long = s.half_width();
    let mut w0 = end;
    while w0 > 0 && m.t(w0) > long.window.0 {
        w0 -= 1;
    }
    assert_eq!(m.t(w0), long.window.0, "the window starts at a raw sample");
    let from = w0.saturating_sub(h_long);
    let mut fresh = stream(&robot);
    let fh = feed(&mut fresh, &m, from, end).expect("a fresh hypothesis");
    let (same, g, r) = compare(&long, &fh);
    println!(
        "diagnostic: fresh over the last window only: samples {}..={} ({:.3}..{:.3} s), switches inside {}",
        from,
        end,
        m.t(from),
        m.t(end),
        fresh.switches()
    );
    show("long ", &s, &long);
    show("fresh", &fresh, &fh);
    println!(
        "  same set {}, max rel diff gains {g:.3e} residues {r:.3e}",
        if same { "yes" } else { "no" }
    );

    // the check: a fresh stream fed the samples since the long stream's
    // last restart (the last loop's start, after the pause)
    let mut fresh2 = stream(&robot);
    let fh2 = feed(&mut fresh2, &m, loop_start, end).expect("a fresh hypothesis");
    let (same2, g2, r2) = compare(&long, &fh2);
    println!(
        "check: fresh from the last loop start ({:.3} s), switches inside {}:",
        m.t(loop_start),
        fresh2.switches()
    );
    show("fresh2", &fresh2, &fh2);
    println!(
        "  same set {}, max rel diff gains {g2:.3e} residues {r2:.3e}",
        if same2 { "yes" } else { "no" }
    );

    // diagnostic, NOT the same settings: a fresh stream over the last
    // window with the long stream's smoothing half-width imposed (smooth =
    // 2 h dt), so the same outputs, kernels and lag; what is left is the
    // noise estimate (third differences of the samples held) and the
    // free-flyer anchor (the session's first sample)
    let mut forced = settings();
    forced.recognize.smooth = Some(2.0 * h_long as f64 * DT);
    let mut fresh3 = Stream::new(
        robot.model.clone(),
        Pool::humanoid(&robot.model).expect("shipped pool"),
        forced,
    );
    let fh3 = feed(&mut fresh3, &m, from, end).expect("a fresh hypothesis");
    let (same4, g4, r4) = compare(&long, &fh3);
    println!("diagnostic: fresh over the last window with the long stream's h = {h_long} imposed:");
    show("fresh3", &fresh3, &fh3);
    println!(
        "  same set {}, max rel diff gains {g4:.3e} residues {r4:.3e}",
        if same4 { "yes" } else { "no" }
    );

    // the same loop earlier: the same restarts up to the final t_k, so the
    // same computation, only at earlier times and fewer samples seen
    let last_loop = per_loop.len() - 1;
    let pattern = |l: usize| -> Vec<usize> {
        per_loop[l]
            .0
            .iter()
            .copied()
            .filter(|&k| k <= k_end)
            .collect()
    };
    let earlier = (1..last_loop).find(|&l| pattern(l) == pattern(last_loop));
    match earlier.and_then(|l| per_loop[l].1.clone().map(|h| (l, h))) {
        Some((l, h)) => {
            let (same3, g3, r3) = compare(&long, &h);
            println!(
                "the same loop earlier (loop {l} of {last_loop}, restarts at t_k {:?} ms): same set {}, max rel diff gains {g3:.3e} residues {r3:.3e}, E0 rel diff {:.3e}, Ef rel diff {:.3e}",
                pattern(l),
                if same3 { "yes" } else { "no" },
                rel(long.norm_initial, h.norm_initial),
                rel(long.norm_final, h.norm_final)
            );
        }
        None => println!(
            "no earlier loop with the last loop's restarts {:?}",
            pattern(last_loop)
        ),
    }

    println!(
        "soak: {total} samples, {:.0} s of motion, {} loops, switches {}, hypotheses {hyps}, {:.1} us/sample, RSS {rss_start:.1} MiB -> {rss_end:.1} MiB; against a fresh stream since the last restart: same set {}, max rel diff gains {g2:.3e} residues {r2:.3e}",
        total as f64 * DT,
        last_loop + 1,
        s.switches(),
        wall / total as f64 * 1e6,
        if same2 { "yes" } else { "no" }
    );
    let exact = same2 && g2 <= 1e-6 && r2 <= 1e-6;
    println!(
        "soak: {} (same set, gains and residues within 1e-6 relative)",
        if exact { "pass" } else { "FAIL" }
    );
    if !exact {
        std::process::exit(1);
    }
}
