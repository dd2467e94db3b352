//! A ROS 2 bag (MCAP, `sensor_msgs/msg/JointState`) as a motion: read by
//! the engine (`revctl::bag`) into the robot's coordinates, the free-flyer
//! from the base topic or placed on the pool's first contact. As a replay
//! source its samples keep their recorded stamps (no resampling); for the
//! batch commands ([`load`]) jittered stamps are resampled onto a uniform
//! grid. [`describe`] and [`report_json`] say what was done.

use std::path::Path;

use anyhow::{Context, Result};
use revctl::bag::{Bag, FreeFlyer, Motion, Report, StampSource, Start, Topics};
use revctl::recording::Trajectory;
use revctl::robot::Robot;
use revctl::task::Pool;
use serde_json::json;

use super::MotionSource;
use crate::cli::BagArgs;

/// The posture whose contact placement a bag without base poses keeps.
const START_POSTURE: &str = "half_sitting";

/// The bag's bytes and its topics parsed.
fn parse(path: &Path, args: &BagArgs) -> Result<Bag> {
    let origin = format!("file {}", path.display());
    let bytes = std::fs::read(path).with_context(|| format!("{origin}: cannot read"))?;
    let topics = Topics {
        joint_states: args
            .topic
            .clone()
            .unwrap_or_else(|| revctl::bag::JOINT_STATES_TOPIC.to_owned()),
        base: args.base_topic.clone(),
    };
    Bag::parse(&bytes, &topics).with_context(|| origin.clone())
}

/// Where a free-flyer without base poses starts: the robot's half-sitting
/// posture, else its first named posture, else the neutral configuration.
fn start(robot: &Robot) -> (String, Vec<f64>) {
    let named = robot
        .postures
        .get_key_value(START_POSTURE)
        .or_else(|| robot.postures.iter().next());
    match named {
        Some((name, q)) => (format!("posture {name}"), q.clone()),
        None => (
            "the neutral configuration".to_owned(),
            revctl::model::neutral(&robot.model),
        ),
    }
}

/// Reads a bag as a motion of `robot` (`resample`: onto a uniform grid).
fn motion(
    path: &Path,
    args: &BagArgs,
    robot: &Robot,
    pool: &Pool,
    resample: bool,
) -> Result<(Bag, Motion)> {
    let bag = parse(path, args)?;
    let (name, q) = start(robot);
    let m = bag
        .motion(&robot.model, pool, Start { name: &name, q: &q }, resample)
        .with_context(|| format!("file {}", path.display()))?;
    Ok((bag, m))
}

/// What reading a bag did, and the pose topics it has (a hint when none
/// was asked for).
pub struct BagInfo {
    /// What reading did.
    pub report: Report,
    /// Pose topics of the bag (candidates for `--base-topic`).
    pub pose_topics: Vec<String>,
}

/// Reads a bag for the batch commands: its trajectory on a uniform grid,
/// the reference stack of its `revctl` metadata (as a recording's
/// `# stack:`), and what was done.
pub fn load(
    path: &Path,
    args: &BagArgs,
    robot: &Robot,
    pool: &Pool,
) -> Result<(Trajectory, Option<Vec<String>>, BagInfo)> {
    let (bag, m) = motion(path, args, robot, pool, true)?;
    let reference = bag
        .reference(pool)
        .with_context(|| format!("file {}", path.display()))?;
    let info = BagInfo {
        report: m.report,
        pose_topics: bag.pose_topics(),
    };
    Ok((m.trajectory, reference, info))
}

/// What reading the bag did, in lines for a person.
pub fn describe(loaded: &BagInfo) -> Vec<String> {
    let r = &loaded.report;
    let t = &r.timing;
    let mut lines = Vec::new();
    let stamps = match r.stamps {
        StampSource::Header => "stamps from header.stamp".to_owned(),
        StampSource::LogTime { unstamped } => {
            format!("stamps from the log time ({unstamped} messages have no header.stamp)")
        }
    };
    let gaps = if t.gaps > 0 {
        format!(
            ", {} gaps ({} messages lost, longest step {:.3} ms)",
            t.gaps,
            t.missing,
            t.longest_step * 1e3
        )
    } else {
        String::new()
    };
    let grid = match r.resampled {
        Some(n) => format!(
            "resampled by linear interpolation onto a uniform {:.3} ms grid ({n} samples)",
            t.period * 1e3
        ),
        None if t.is_uniform() => "uniform, samples used as they are".to_owned(),
        None => "samples kept at their stamps (not resampled)".to_owned(),
    };
    lines.push(format!(
        "ROS 2 bag, topic {}: {} messages, {stamps}; period {:.3} ms, jitter max {:.1} % rms {:.1} % of the period{gaps}: {grid}",
        r.topic,
        r.messages,
        t.period * 1e3,
        t.jitter_max * 100.0,
        t.jitter_rms * 100.0,
    ));
    match &r.free_flyer {
        FreeFlyer::None => {}
        FreeFlyer::Topic {
            topic,
            kind,
            poses,
            held,
        } => lines.push(format!(
            "free-flyer from topic {topic} ({}, {poses} poses, interpolated at the joint stamps{})",
            kind.schema(),
            if *held > 0 {
                format!("; {held} joint states past its ends took the nearest pose")
            } else {
                String::new()
            }
        )),
        FreeFlyer::Placed {
            contact,
            frame,
            start,
            position: p,
        } => {
            let hint = if loaded.pose_topics.is_empty() {
                String::new()
            } else {
                format!(
                    " (pose topics in the bag: {}; --base-topic reads one)",
                    loaded.pose_topics.join(", ")
                )
            };
            // no "-0.0000" for a rounding error below the printed digits
            let p = p.map(|x| if x.abs() < 5e-5 { 0.0 } else { x });
            lines.push(format!(
                "free-flyer not in the bag: placed so that contact '{contact}' (frame {frame}) stays where it is in {start}, at ({:.4}, {:.4}, {:.4}) m{hint}",
                p[0], p[1], p[2]
            ));
        }
    }
    if !r.ignored.is_empty() {
        lines.push(format!(
            "{} joints not in the robot, ignored: {}",
            r.ignored.len(),
            r.ignored.join(", ")
        ));
    }
    lines
}

/// What reading the bag did, as JSON (`analyze --json`'s `bag` object).
pub fn report_json(loaded: &BagInfo) -> serde_json::Value {
    let r = &loaded.report;
    let t = &r.timing;
    let free_flyer = match &r.free_flyer {
        FreeFlyer::None => json!(null),
        FreeFlyer::Topic {
            topic,
            kind,
            poses,
            held,
        } => {
            json!({"source": "topic", "topic": topic, "type": kind.schema(), "poses": poses, "held": held})
        }
        FreeFlyer::Placed {
            contact,
            frame,
            start,
            position,
        } => {
            json!({"source": "placed", "contact": contact, "frame": frame, "start": start, "position": position})
        }
    };
    json!({
        "topic": r.topic,
        "messages": r.messages,
        "stamps": match r.stamps { StampSource::Header => "header", StampSource::LogTime { .. } => "log_time" },
        "period": t.period,
        "jitter_max": t.jitter_max,
        "jitter_rms": t.jitter_rms,
        "gaps": t.gaps,
        "missing": t.missing,
        "resampled": r.resampled,
        "free_flyer": free_flyer,
        "ignored": r.ignored,
        "velocities": r.velocities,
        "pose_topics": loaded.pose_topics,
    })
}

/// A bag as a replay source: every sample of the robot's coordinates at
/// its recorded stamp.
pub struct Bagged {
    origin: String,
    notes: Vec<String>,
    coordinates: Vec<String>,
    times: Vec<f64>,
    q: Vec<Vec<f64>>,
    layout_hash: u64,
    next: usize,
}

impl Bagged {
    /// Reads a bag for the replay of `robot`'s coordinates.
    pub fn open(path: &Path, args: &BagArgs, robot: &Robot, pool: &Pool) -> Result<Bagged> {
        let (bag, m) = motion(path, args, robot, pool, false)?;
        let notes = describe(&BagInfo {
            report: m.report,
            pose_topics: bag.pose_topics(),
        });
        Ok(Bagged {
            origin: format!("file {}", path.display()),
            notes,
            coordinates: robot.model.coordinate_names.clone(),
            times: m.trajectory.times,
            q: m.trajectory.q,
            layout_hash: revctl::msg::layout_hash(&robot.model),
            next: 0,
        })
    }
}

impl MotionSource for Bagged {
    fn origin(&self) -> &str {
        &self.origin
    }

    fn coordinates(&self) -> &[String] {
        &self.coordinates
    }

    fn next_sample(&mut self) -> Result<Option<(f64, &[f64])>> {
        let k = self.next;
        let Some(q) = self.q.get(k) else {
            return Ok(None);
        };
        self.next += 1;
        Ok(Some((self.times[k], q)))
    }

    fn rewind(&mut self) -> Result<()> {
        self.next = 0;
        Ok(())
    }

    fn layout_hash(&self) -> Option<u64> {
        Some(self.layout_hash)
    }

    fn notes(&self) -> &[String] {
        &self.notes
    }
}
