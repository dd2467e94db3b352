//! In-process timings of the recogniser, sample by sample, with the
//! engine's own pieces (it has no timing hooks):
//!
//! - [`measure_stages`]: the daemon's per-sample work split into stages —
//!   validation, kinematics, cache update, selection, publish, and the
//!   next sample's work done ahead (`prepare`) — on the samples the live
//!   run sends (what each covers: bench/README.md);
//! - [`time_stream`]: `Stream::push` + selection (+ `prepare`) per sample,
//!   for the scaling sweeps (window length, pool size, robot size).
//!
//! Every duration is measured with `Instant` (CLOCK_MONOTONIC) around the
//! call and recorded in ns.

use std::hint::black_box;
use std::time::Instant;

use revctl::model::Model;
use revctl::task::{Evaluator, Pool};
use revctl::window::{Hypothesis, Stream, StreamSettings};

use crate::motion::LoopedMotion;
use crate::stats::Recorder;

/// Histograms of the daemon's stages, one value per sample.
#[derive(Debug, Default)]
pub struct Stages {
    /// `Stream::validate`: time order + forward kinematics of `q` (the
    /// finite / size / unit-quaternion checks).
    pub validation: Recorder,
    /// `Evaluator::update`: forward kinematics, contact elimination and
    /// every pool task's Jacobian reduced to the actuated joints (done
    /// ahead, in `prepare`, for the next sample).
    pub kinematics: Recorder,
    /// `Stream::push` (its own hop disabled, as in the daemon) minus the
    /// validation of the same sample: velocity, `J q̇`, the energies of the
    /// cached levels, the fit moments and running sums. Clamped at 0.
    pub cache_update: Recorder,
    /// `Stream::push` as a whole (validation + cache update).
    pub push: Recorder,
    /// `Stream::prepare` after publishing, off the latency path: the next
    /// sample's kinematics, projector chain and `J V`, the bounded rebuild,
    /// the window slide and the merge of the fit blocks.
    pub prepare: Recorder,
    /// `Stream::hypothesis`: the selection over the window (Algorithm 1 on
    /// the running sums, switch check).
    pub selection: Recorder,
    /// Encoding the hypothesis for the wire and publishing it: as returned
    /// by the publish callback.
    pub publish: Recorder,
    /// Notifying the hypothesis event, as returned by the publish callback.
    pub notify: Recorder,
    /// Samples refused by the stream (none expected).
    pub rejected: u64,
    /// Samples without a hypothesis (the window shorter than its minimum).
    pub no_hypothesis: u64,
    /// Window restarts at detected task switches.
    pub switches: u64,
}

/// Samples to replay: `samples` samples of `motion` at `rate` (stamps
/// `k / rate`), the first `skip` not recorded.
#[derive(Debug, Clone, Copy)]
pub struct Replay<'a> {
    /// The motion.
    pub motion: &'a LoopedMotion,
    /// Samples per second.
    pub rate: f64,
    /// Samples in all.
    pub samples: usize,
    /// Samples not recorded (warm-up).
    pub skip: usize,
    /// Paced in real time: each sample waits (busy) until `k / rate` after
    /// the start, as in the daemon, which polls between samples.
    pub paced: bool,
}

/// Runs the daemon's per-sample sequence over the replayed samples,
/// recording all but the first `skip`: `push` (as the daemon, hop off), `hypothesis`, then
/// `publish(h, k)` which returns its own (publish ns, notify ns), then
/// `prepare` (as the daemon after each drain); then `validate` on a second
/// stream and `Evaluator::update` on a separate evaluator for the same `q`
/// (so that `push` runs as it does in the daemon, first on the new
/// sample). `cache_update = push − validation`.
pub fn measure_stages(
    model: &Model,
    pool_toml: &str,
    settings: StreamSettings,
    replay: Replay<'_>,
    mut publish: impl FnMut(&Hypothesis, usize) -> (u64, u64),
) -> anyhow::Result<Stages> {
    let Replay {
        motion,
        rate,
        samples,
        skip,
        paced,
    } = replay;
    let start = Instant::now();
    let pool = Pool::from_toml(pool_toml, model)?;
    let shadow_pool = Pool::from_toml(pool_toml, model)?;
    let ev_pool = Pool::from_toml(pool_toml, model)?;
    let settings = StreamSettings {
        hop: usize::MAX,
        ..settings
    };
    let mut stream = Stream::new(model.clone(), pool, settings);
    let mut shadow = Stream::new(model.clone(), shadow_pool, settings);
    let mut ev = Evaluator::new(model, &ev_pool);
    let mut q = vec![0.0; model.nq];
    let mut s = Stages::default();
    let ns = |t: Instant| t.elapsed().as_nanos() as u64;
    for k in 0..samples {
        let t = k as f64 / rate;
        motion.sample_into(model, t, &mut q);
        if paced {
            while start.elapsed().as_secs_f64() < t {
                std::hint::spin_loop();
            }
        }
        let t0 = Instant::now();
        let pushed = stream.push(t, &q);
        let push_ns = ns(t0);
        if pushed.is_err() {
            s.rejected += 1;
            continue;
        }
        let t0 = Instant::now();
        let h = stream.hypothesis();
        let sel_ns = ns(t0);
        let published = h.as_ref().map(|h| publish(h, k));
        let t0 = Instant::now();
        stream.prepare();
        let prep_ns = ns(t0);
        let t0 = Instant::now();
        let valid = shadow.validate(t, &q);
        let val_ns = ns(t0);
        black_box(&valid);
        let t0 = Instant::now();
        let kin = ev.update(model, &ev_pool, &q, &[]);
        let kin_ns = ns(t0);
        black_box(&kin);
        black_box(ev.velocity_jacobian(0));
        if k < skip {
            continue;
        }
        s.push.record(push_ns);
        s.prepare.record(prep_ns);
        s.validation.record(val_ns);
        s.kinematics.record(kin_ns);
        s.cache_update.record(push_ns.saturating_sub(val_ns));
        s.selection.record(sel_ns);
        match published {
            Some((p, n)) => {
                s.publish.record(p);
                s.notify.record(n);
            }
            None => s.no_hypothesis += 1,
        }
    }
    s.switches = stream.switches();
    Ok(s)
}

/// Per-sample cost of the streaming recogniser.
#[derive(Debug, Default)]
pub struct StreamTiming {
    /// `Stream::push` + `Stream::hypothesis` + `Stream::prepare` per
    /// sample: all the work a sample costs (one hop at hop 1).
    pub sample: Recorder,
    /// `Stream::push` + `Stream::hypothesis`: the part on the latency path.
    pub critical: Recorder,
    /// `Stream::hypothesis` alone.
    pub selection: Recorder,
    /// Window restarts at detected task switches.
    pub switches: u64,
    /// Recorded hypotheses that repeated the previous one (`held`: the
    /// motion converged, or levels being rebuilt): the selection's short path.
    pub held: u64,
    /// Mean window length over the recorded samples (samples).
    pub mean_window: f64,
    /// Samples refused.
    pub rejected: u64,
}

/// Pushes `samples` samples of `motion` at `rate` through a stream on
/// `model` and `pool` and times, per sample, `push` (own hop off) followed
/// by `hypothesis` and `prepare`, recording from sample `skip` on.
pub fn time_stream(
    model: &Model,
    pool: Pool,
    settings: StreamSettings,
    motion: &LoopedMotion,
    rate: f64,
    samples: usize,
    skip: usize,
) -> StreamTiming {
    let settings = StreamSettings {
        hop: usize::MAX,
        ..settings
    };
    let mut stream = Stream::new(model.clone(), pool, settings);
    let mut q = vec![0.0; model.nq];
    let mut out = StreamTiming::default();
    let mut window_sum = 0.0;
    for k in 0..samples {
        let t = k as f64 / rate;
        motion.sample_into(model, t, &mut q);
        let t0 = Instant::now();
        let pushed = stream.push(t, &q);
        let t1 = Instant::now();
        let h = stream.hypothesis();
        let t2 = Instant::now();
        black_box(&h);
        stream.prepare();
        let t3 = Instant::now();
        if pushed.is_err() {
            out.rejected += 1;
            continue;
        }
        if k >= skip {
            out.sample.record((t3 - t0).as_nanos() as u64);
            out.held += h.as_ref().is_some_and(|h| h.held) as u64;
            out.critical.record((t2 - t0).as_nanos() as u64);
            out.selection.record((t2 - t1).as_nanos() as u64);
            window_sum += stream.len() as f64;
        }
    }
    out.switches = stream.switches();
    out.mean_window = window_sum / out.sample.len().max(1) as f64;
    out
}
