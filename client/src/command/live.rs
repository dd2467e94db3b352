//! The streaming recogniser over a recorded motion, driven as `revctld`
//! drives it (`analyze --live`, `evaluate --live`): the settings of
//! `daemon.toml`'s `[window]` ([`revctl::config::WindowConfig::stream_settings`]),
//! the stream's own hop unused; each sample pushed, a hypothesis when
//! `hop` samples were taken since the last one, then `prepare_until` (the
//! daemon does the next sample's work after each drain, stopping when a
//! sample comes; offline every sample is a drain of its own and none comes
//! early, as when the daemon keeps up with its controller).
//! Times are relative to the first sample, as the daemon's are to its
//! session's first stamp; the hypotheses come back in the recording's time.

use revctl::model::Model;
use revctl::task::Pool;
use revctl::window::{Hypothesis, SampleError, Stream, StreamSettings};

/// A sample the stream refused: its index and why.
#[derive(Debug)]
pub struct Refused {
    pub index: usize,
    pub t: f64,
    pub error: SampleError,
}

/// Streams `q` at `times` through a new stream on `model` and `pool` with
/// `settings` (its `hop`: a hypothesis every `hop` samples); every
/// hypothesis, in the recording's time. `qdot`: the actuated joints'
/// measured velocities, pushed with each sample (a recording's `v.`
/// columns, as a controller sets `FLAG_VELOCITIES`). With the lost samples
/// the stream filled ([`Stream::filled`]), and with each hypothesis the
/// scene points the stream had estimated for Gaze tasks without one
/// ([`Stream::gaze_points`]: pool index, world point).
pub fn stream(
    model: &Model,
    pool: Pool,
    settings: StreamSettings,
    times: &[f64],
    q: &[Vec<f64>],
    qdot: Option<&[Vec<f64>]>,
) -> Result<Streamed, Refused> {
    let hop = settings.hop.max(1);
    let settings = StreamSettings {
        hop: usize::MAX,
        ..settings
    };
    let mut s = Stream::new(model.clone(), pool, settings);
    let t0 = times.first().copied().unwrap_or(0.0);
    let mut out = Streamed {
        hypotheses: Vec::with_capacity(times.len() / hop + 1),
        gaze_points: Vec::with_capacity(times.len() / hop + 1),
        filled: 0,
    };
    let mut since = 0usize;
    for (index, (&t, qk)) in times.iter().zip(q).enumerate() {
        let vk = qdot.and_then(|v| v.get(index)).map(|v| v.as_slice());
        s.push_state(t - t0, qk, vk)
            .map_err(|error| Refused { index, t, error })?;
        since += 1;
        if since >= hop {
            since = 0;
            if let Some(mut h) = s.hypothesis() {
                h.stamp += t0;
                h.window.0 += t0;
                h.window.1 += t0;
                out.hypotheses.push(h);
                out.gaze_points.push(s.gaze_points());
            }
        }
        s.prepare_until(|| false);
    }
    out.filled = s.filled();
    Ok(out)
}

/// What [`stream`] gives.
pub struct Streamed {
    pub hypotheses: Vec<Hypothesis>,
    /// Per hypothesis, the Gaze points estimated by then.
    pub gaze_points: Vec<Vec<(usize, nalgebra::Vector3<f64>)>>,
    /// Lost samples filled.
    pub filled: u64,
}

/// The task names of a hypothesis' active set.
pub fn names(h: &Hypothesis, tasks: &[String]) -> Vec<String> {
    h.active
        .iter()
        .map(|&i| tasks.get(i).cloned().unwrap_or_else(|| format!("#{i}")))
        .collect()
}
