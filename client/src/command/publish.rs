//! The example controller (`revctl simulate --publish`): publishes a
//! simulated motion as JointState samples over iceoryx2, at the scenario's
//! rate, stamped with CLOCK_MONOTONIC; and `revctl inject` (hidden), which
//! sends a faulty sample between good ones, for the tests.
//!
//! Stamps are the sampling instants of a fixed-period controller: the
//! run's start plus k periods on CLOCK_MONOTONIC, i.e. "now" when the
//! process is on time. The recogniser needs uniformly spaced samples; a
//! late wake-up delays the publication, not the stamp. `--rate 0` stamps
//! with the actual time of each publication.

use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result};
use revctl::msg::{check_capacity, layout_hash, JointState, MAX_NQ};
use revctl::robot::Robot;

use crate::cli::{Fault, InjectArgs, SimulateArgs};
use crate::simulation::generate;
use revctl::ipc::{self, ControllerPorts};

/// Pause between runs of `--loop` and between scenarios.
const PAUSE: Duration = Duration::from_millis(500);
/// After the last sample, before dropping the publisher.
const LINGER: Duration = Duration::from_millis(200);
/// How long a controller waits for a subscriber (the daemon) before each run.
pub const SUBSCRIBER_WAIT: Duration = Duration::from_secs(2);

/// No subscriber came: nothing was published. `revctl` exits with code 1.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no subscriber on service '{service}' within {} s: nothing published (is revctld running, with the same --config?)", waited.as_secs_f64())]
pub struct NoSubscriber {
    /// The joint-state service.
    pub service: String,
    /// How long it waited.
    pub waited: Duration,
}

/// Waits for a subscriber: `Ok(true)` when there is one, `Ok(false)` on
/// SIGINT/SIGTERM, [`NoSubscriber`] if none came in time.
fn heard(ports: &ControllerPorts) -> Result<bool> {
    match ports.wait_for_subscriber(SUBSCRIBER_WAIT) {
        None => Ok(false),
        Some(true) => Ok(true),
        Some(false) => Err(NoSubscriber {
            service: ports.service.clone(),
            waited: SUBSCRIBER_WAIT,
        }
        .into()),
    }
}

struct Motion {
    name: String,
    dt: f64,
    q: Vec<Vec<f64>>,
    /// With `--velocities`: each sample's velocity (nv), sent with
    /// `FLAG_VELOCITIES`.
    v: Option<Vec<Vec<f64>>>,
    layout_hash: u64,
}

/// The velocities a controller would send with its samples: the commanded
/// joint velocities after the free-flyer's, which is the configuration's
/// difference to the next sample over the period (the last sample's, the
/// previous one's).
fn measured_velocities(
    model: &revctl::model::Model,
    q: &[Vec<f64>],
    qdot: &[Vec<f64>],
    dt: f64,
) -> Result<Vec<Vec<f64>>> {
    let first = model.actuated_idx_v();
    let mut out = Vec::with_capacity(q.len());
    for (k, joints) in qdot.iter().enumerate().take(q.len()) {
        let mut v = vec![0.0; model.nv];
        if first > 0 && q.len() > 1 {
            let (a, b) = if k + 1 < q.len() {
                (k, k + 1)
            } else {
                (k - 1, k)
            };
            revctl::model::difference(model, &q[a], &q[b], &mut v)?;
            v.iter_mut().for_each(|x| *x /= dt);
        }
        v[first..].copy_from_slice(joints);
        out.push(v);
    }
    Ok(out)
}

/// `revctl simulate --publish`: the scenario files' motions, one after the
/// other (`--loop`: again and again), each at its rate.
pub fn simulate_and_publish(args: &SimulateArgs) -> Result<()> {
    ipc::init_iceoryx_log();
    let mut motions = Vec::new();
    for path in &args.scenario {
        let g = generate(path, args)?;
        check_capacity(&g.robot.model).with_context(|| format!("file {}", path.display()))?;
        let v = if args.velocities {
            Some(measured_velocities(&g.robot.model, &g.q, &g.qdot, g.dt())?)
        } else {
            None
        };
        motions.push(Motion {
            name: g.name().to_owned(),
            dt: g.dt(),
            layout_hash: layout_hash(&g.robot.model),
            q: g.q,
            v,
        });
    }
    let (cfg, _) = ipc::load_config(args.config.as_deref())?;
    let ports = ControllerPorts::open(&cfg, "revctl-simulate")?;
    let mut seq = 0u64;
    let mut first = true;
    loop {
        for m in &motions {
            if !first && !pause(&ports, PAUSE) {
                return Ok(());
            }
            first = false;
            if !heard(&ports)? {
                return Ok(());
            }
            let rate = args.rate.unwrap_or(1.0 / m.dt);
            let started = ipc::now_ns();
            let Some((sent, received)) = publish_run(&ports, m, rate, &mut seq)? else {
                return Ok(());
            };
            if !args.quiet {
                let secs = (ipc::now_ns() - started) as f64 * 1e-9;
                writeln!(
                    std::io::stderr(),
                    "scenario {}: published {sent} samples in {secs:.2} s ({:.0} Hz) on '{}', {received} of them received",
                    m.name,
                    sent as f64 / secs.max(1e-9),
                    cfg.services.joint_state
                )?;
            }
        }
        if !args.repeat {
            break;
        }
    }
    pause(&ports, LINGER);
    Ok(())
}

/// Sleeps (waking on SIGINT/SIGTERM); false if a signal asks to stop.
fn pause(ports: &ControllerPorts, d: Duration) -> bool {
    ports.node.wait(d).is_ok()
}

/// Publishes one motion at `rate` Hz (0: as fast as possible); the number
/// of samples sent and of those a subscriber received, or `None` if a
/// signal stopped it.
fn publish_run(
    ports: &ControllerPorts,
    m: &Motion,
    rate: f64,
    seq: &mut u64,
) -> Result<Option<(usize, usize)>> {
    let start = ipc::now_ns();
    let period_ns = if rate > 0.0 { 1e9 / rate } else { 0.0 };
    let mut last_stamp = 0u64;
    let mut received = 0;
    for (k, q) in m.q.iter().enumerate() {
        let stamp = if rate > 0.0 {
            let due = start + (k as f64 * period_ns).round() as u64;
            let now = ipc::now_ns();
            if due > now && !pause(ports, Duration::from_nanos(due - now)) {
                return Ok(None);
            }
            due
        } else {
            if k % 64 == 0 && !pause(ports, Duration::ZERO) {
                return Ok(None);
            }
            ipc::now_ns().max(last_stamp + 1)
        };
        last_stamp = stamp;
        let v = m.v.as_ref().map(|v| v[k].as_slice());
        let sample = JointState::new(*seq, stamp, m.layout_hash, q, v).with_context(|| {
            format!(
                "scenario {}: nq {} exceeds the wire format's {MAX_NQ}",
                m.name,
                q.len()
            )
        })?;
        if ports.send(sample)? > 0 {
            received += 1;
        }
        *seq += 1;
    }
    Ok(Some((m.q.len(), received)))
}

/// `revctl inject`: `good` samples of the half-sitting posture at 200 Hz,
/// the faulty one, `good` more, from one publisher, sequence continuous.
pub fn inject(args: InjectArgs) -> Result<()> {
    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(args.config.as_deref())?;
    let robot = Robot::hrp2();
    let hash = layout_hash(&robot.model);
    let q = robot
        .posture("half_sitting")
        .context("shipped posture")?
        .to_vec();
    let ports = ControllerPorts::open(&cfg, "revctl-inject")?;
    if !heard(&ports)? {
        return Ok(());
    }
    let period = 5_000_000u64;
    let start = ipc::now_ns();
    let mut seq = 0u64;
    let mut stamp = start;
    let send = |s: JointState| -> Result<()> {
        ports.send(s)?;
        std::thread::sleep(Duration::from_nanos(period));
        Ok(())
    };
    for _ in 0..args.good {
        send(JointState::new(seq, stamp, hash, &q, None).expect("fits"))?;
        seq += 1;
        stamp += period;
    }
    let bad = match args.fault {
        Fault::None => None,
        Fault::Nan => {
            let mut b = q.clone();
            b[10] = f64::NAN;
            JointState::new(seq, stamp, hash, &b, None)
        }
        Fault::Nq => JointState::new(seq, stamp, hash, &q[..q.len() - 1], None),
        Fault::Layout => JointState::new(seq, stamp, hash ^ 0x5a5a, &q, None),
        Fault::Backwards => JointState::new(seq, stamp - 3 * period, hash, &q, None),
        Fault::Quaternion => {
            let mut b = q.clone();
            b[6] = 2.0;
            JointState::new(seq, stamp, hash, &b, None)
        }
        Fault::Late => {
            stamp += 2 * period;
            JointState::new(seq, stamp, hash, &q, None)
        }
    };
    if let Some(b) = bad {
        send(b)?;
        seq += 1;
        stamp += period;
    }
    for _ in 0..args.good {
        send(JointState::new(seq, stamp, hash, &q, None).expect("fits"))?;
        seq += 1;
        stamp += period;
    }
    pause(&ports, LINGER);
    Ok(())
}
