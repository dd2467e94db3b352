//! `revctl replay FILE`: publishes a recorded motion (a recording, or a ROS
//! 2 bag: `motion/`) into the daemon as a controller would. The coordinates
//! are matched by name to the daemon's layout (from its description
//! service; a bag is read for the robot of `--robot`, which must be the
//! daemon's, to place its free-flyer), each sample is sent at its
//! recorded time (scaled by `--speed`) and stamped with CLOCK_MONOTONIC at
//! the moment it is sent: the stamps carry the replay's real timing, its
//! wake-up lateness included, as a live robot's would.

use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result};
use revctl::msg::JointState;

use crate::cli::ReplayArgs;
use crate::motion::{self, Mapping};
use revctl::ipc::{self, ControllerPorts};

/// How long to wait for the daemon's description.
const DESCRIBE_TIMEOUT: Duration = Duration::from_secs(2);
/// Pause between runs of `--loop`.
const PAUSE: Duration = Duration::from_millis(500);
/// After the last sample, before dropping the publisher.
const LINGER: Duration = Duration::from_millis(200);

pub fn run(args: ReplayArgs) -> Result<()> {
    ipc::init_iceoryx_log();
    anyhow::ensure!(
        args.speed > 0.0 && args.speed.is_finite(),
        "--speed {} is not a positive factor",
        args.speed
    );
    let (cfg, _) = ipc::load_config(args.config.as_deref())?;
    let mut source = motion::open(&args.file, &args.bag, || {
        let robot = revctl::load::robot(args.robot.as_deref(), false)?;
        let pool = revctl::load::pool(args.pool.as_deref(), &robot.model)?;
        Ok((robot, pool))
    })?;
    let ports = ControllerPorts::open(&cfg, "revctl-replay")?;
    let d = ipc::query_description(&ports.node, &cfg, DESCRIBE_TIMEOUT)?.with_context(|| {
        format!(
            "no daemon answers on service '{}' within {} s: the replay needs its layout (is revctld running, with the same --config?)",
            cfg.services.description,
            DESCRIBE_TIMEOUT.as_secs()
        )
    })?;
    let layout = d.coordinates();
    if let Some(hash) = source.layout_hash().filter(|h| *h != d.layout_hash) {
        anyhow::bail!(
            "{}: the daemon's robot '{}' (layout hash {:#018x}) is not the robot the bag was read for (layout hash {hash:#018x}): give the daemon's robot with --robot",
            source.origin(),
            d.robot_name(),
            d.layout_hash
        );
    }
    let mapping = Mapping::new(&layout, source.coordinates()).map_err(|missing| {
        anyhow::anyhow!(
            "{}: {} of the {} coordinates of the daemon's robot '{}' are missing: {}",
            source.origin(),
            missing.len(),
            layout.len(),
            d.robot_name(),
            missing.join(", ")
        )
    })?;
    let mut err = std::io::stderr().lock();
    if !args.quiet {
        for note in source.notes() {
            writeln!(err, "{}: {note}", source.origin())?;
        }
    }
    if !args.quiet && !mapping.ignored.is_empty() {
        writeln!(
            err,
            "{}: {} columns not in the daemon's layout, not sent: {}",
            source.origin(),
            mapping.ignored.len(),
            mapping.ignored.join(", ")
        )?;
    }
    let mut seq = 0u64;
    let mut q = Vec::with_capacity(layout.len());
    let mut last_stamp = 0u64;
    loop {
        let started = ipc::now_ns();
        let mut t0 = None;
        let mut sent = 0usize;
        while let Some((t, values)) = source.next_sample()? {
            let t0 = *t0.get_or_insert(t);
            let due = started + ((t - t0) / args.speed * 1e9).round() as u64;
            let now = ipc::now_ns();
            if due > now && ports.node.wait(Duration::from_nanos(due - now)).is_err() {
                return Ok(()); // SIGINT / SIGTERM
            }
            mapping.apply(values, &mut q);
            // stamped at send time, as a controller does; a burst after a
            // late wake-up stays a valid recording's step apart (what
            // `revctl record` writes of it reads back)
            let stamp = ipc::now_ns().max(last_stamp + revctl::limits::SAMPLE_STEP_MIN_NS);
            last_stamp = stamp;
            let sample = JointState::new(seq, stamp, d.layout_hash, &q, None)
                .context("the daemon's layout exceeds the wire's capacity")?;
            ports.send(sample)?;
            seq += 1;
            sent += 1;
        }
        if !args.quiet {
            let secs = ipc::now_ns().saturating_sub(started) as f64 * 1e-9;
            writeln!(
                err,
                "{}: replayed {sent} samples in {secs:.2} s ({:.0} Hz) on '{}' (robot {}, {} coordinates)",
                source.origin(),
                sent as f64 / secs.max(1e-9),
                cfg.services.joint_state,
                d.robot_name(),
                layout.len()
            )?;
        }
        if !args.repeat {
            break;
        }
        if ports.node.wait(PAUSE).is_err() {
            return Ok(());
        }
        source.rewind()?;
    }
    ports.node.wait(LINGER).ok();
    Ok(())
}
