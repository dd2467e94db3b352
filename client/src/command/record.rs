//! `revctl record FILE.mcap`: what the daemon sees and says, as a ROS 2
//! bag that any ROS 2 tool, Foxglove or rerun opens (docs/mcap.md):
//!
//! - every joint state on the daemon's joint-state service of its robot's
//!   layout: the joints on `/joint_states` (`sensor_msgs/msg/JointState`,
//!   CDR), the free-flyer on `/revctl/base_pose`
//!   (`geometry_msgs/msg/PoseStamped`), `header.stamp` the sample's own
//!   stamp (CLOCK_MONOTONIC, as sent);
//! - every hypothesis on `/revctl/hypothesis` as JSON with a JSON schema
//!   made from the daemon's task names (active tasks, residues, gains,
//!   norms, window, flags; per task an `active` flag for Foxglove's
//!   state-transition panel);
//! - the daemon's robot, pool and layout hash as the `revctl` metadata.
//!
//! Log times are the stamps moved onto the Unix clock (CLOCK_REALTIME −
//! CLOCK_MONOTONIC, read once at the start), so a viewer's timeline shows
//! wall-clock time while joint states and hypotheses stay aligned.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use revctl::bag::{BagWriter, BASE_POSE_TOPIC, HYPOTHESIS_TOPIC, JOINT_STATES_TOPIC};
use revctl::description::Description;
use revctl::msg::{
    Hypothesis, JointState, HYPOTHESIS_HELD, HYPOTHESIS_MEASURED, HYPOTHESIS_SWITCHED,
};
use serde_json::{json, Value};

use crate::cli::RecordArgs;
use revctl::ipc::{self as transport, Ctx};

/// How long to wait for the daemon's description.
const DESCRIBE_TIMEOUT: Duration = Duration::from_secs(2);
/// Longest wait for a sample before checking the clock and signals.
const POLL: Duration = Duration::from_millis(20);
/// After the end, for the hypotheses of the last samples.
const LINGER: Duration = Duration::from_millis(200);
/// The hypothesis schema's name.
pub const HYPOTHESIS_SCHEMA: &str = "revctl.Hypothesis";

pub fn run(args: RecordArgs) -> Result<()> {
    transport::init_iceoryx_log();
    let path = &args.file;
    anyhow::ensure!(
        crate::motion::is_bag(path),
        "file {}: a recording is written as a ROS 2 bag: give a file ending in .mcap",
        path.display()
    );
    let (cfg, _) = transport::load_config(args.config.as_deref())?;
    let (node, _) = transport::node("revctl-record")?;
    let d = transport::query_description(&node, &cfg, DESCRIBE_TIMEOUT)?.with_context(|| {
        format!(
            "no daemon answers on service '{}' within {} s: recording needs its robot and pool (is revctld running, with the same --config?)",
            cfg.services.description,
            DESCRIBE_TIMEOUT.as_secs()
        )
    })?;
    let js = &cfg.services.joint_state;
    let samples = transport::joint_state_service(&node, &cfg)?
        .subscriber_builder()
        .buffer_size(cfg.capacities.subscriber_buffer)
        .create()
        .ctx(|| format!("service '{js}': creating the joint-state subscriber"))?;
    let wake = transport::event_service(&node, &cfg, js)?
        .listener_builder()
        .create()
        .ctx(|| format!("service '{js}' (event): creating the listener"))?;
    let hs = &cfg.services.hypothesis;
    let hypotheses = transport::hypothesis_service(&node, &cfg)?
        .subscriber_builder()
        .buffer_size(transport::HYPOTHESIS_BUFFER)
        .create()
        .ctx(|| format!("service '{hs}': creating the hypothesis subscriber"))?;

    let file = std::fs::File::create(path)
        .with_context(|| format!("file {}: cannot create", path.display()))?;
    let coordinates = d.coordinates();
    let free_flyer = d.flags & revctl::description::DESCRIPTION_FREE_FLYER != 0;
    let offset = if free_flyer { 7 } else { 0 };
    let at = || format!("file {}", path.display());
    let mut bag = BagWriter::new(BufWriter::new(file), &coordinates[offset..], free_flyer)
        .with_context(at)?;
    let tasks = d.task_names();
    let channel = bag
        .add_json_channel(
            HYPOTHESIS_TOPIC,
            HYPOTHESIS_SCHEMA,
            &hypothesis_schema(&tasks).to_string(),
        )
        .with_context(at)?;
    let clock = (transport::unix_now_ns() as i128) - (transport::now_ns() as i128);
    bag.metadata(&metadata(&d, &cfg.services, free_flyer, clock))
        .with_context(at)?;
    let log_time = |stamp: u64| (stamp as i128 + clock).clamp(0, u64::MAX as i128) as u64;

    let mut err = std::io::stderr().lock();
    if !args.quiet {
        writeln!(
            err,
            "revctl record: recording robot {} ({} coordinates, pool {}) from '{js}' and '{hs}' into {}{}",
            d.robot_name(),
            coordinates.len(),
            d.pool_name(),
            path.display(),
            match args.duration {
                Some(s) => format!(" for {s} s"),
                None => " until Ctrl-C".to_owned(),
            }
        )?;
    }
    let mut counts = Counts::default();
    let started = Instant::now();
    let end = args.duration.map(Duration::from_secs_f64);
    let mut last_seq: Option<u64> = None;
    let mut drain =
        |bag: &mut BagWriter<BufWriter<std::fs::File>>, counts: &mut Counts| -> Result<()> {
            while let Some(s) = samples
                .receive()
                .ctx(|| format!("service '{js}': receiving a joint state"))?
            {
                let s: &JointState = s.payload();
                if s.layout_hash != d.layout_hash || s.nq != d.nq {
                    counts.foreign += 1;
                    continue;
                }
                if last_seq.is_some_and(|p| s.seq > p + 1) {
                    counts.lost += s.seq - last_seq.unwrap_or(0) - 1;
                }
                last_seq = Some(s.seq);
                let q = s.positions();
                // the joints' velocities follow the free-flyer's six
                let v: &[f64] = if s.has_velocities() {
                    &s.v[if free_flyer { 6 } else { 0 }..d.nv as usize]
                } else {
                    &[]
                };
                let stamp = s.stamp_ns as i64;
                bag.joint_state(log_time(s.stamp_ns), stamp, &q[offset..], v)
                    .with_context(at)?;
                if free_flyer {
                    bag.base_pose(log_time(s.stamp_ns), stamp, &q[..7])
                        .with_context(at)?;
                }
                counts.samples += 1;
            }
            while let Some(h) = hypotheses
                .receive()
                .ctx(|| format!("service '{hs}': receiving a hypothesis"))?
            {
                let h: &Hypothesis = h.payload();
                if h.pool_hash != d.pool_hash {
                    counts.other_pool += 1;
                    continue;
                }
                let text = hypothesis_json(h, &tasks).to_string();
                bag.json(channel, log_time(h.stamp_ns), &text)
                    .with_context(at)?;
                counts.hypotheses += 1;
            }
            Ok(())
        };
    loop {
        if end.is_some_and(|e| started.elapsed() >= e) {
            break;
        }
        let wait = end.map_or(POLL, |e| POLL.min(e.saturating_sub(started.elapsed())));
        let interrupted =
            wake.timed_wait(|_| {}, wait).is_err() || node.wait(Duration::ZERO).is_err();
        drain(&mut bag, &mut counts)?;
        if interrupted {
            break;
        }
    }
    let linger = Instant::now();
    while linger.elapsed() < LINGER {
        if node.wait(Duration::from_millis(10)).is_err() {
            break;
        }
        drain(&mut bag, &mut counts)?;
    }
    drain(&mut bag, &mut counts)?;
    bag.finish()
        .with_context(at)?
        .flush()
        .with_context(|| format!("file {}: cannot write", path.display()))?;
    if !args.quiet {
        let mut notes = Vec::new();
        if counts.lost > 0 {
            notes.push(format!(
                "{} joint states lost (sequence gaps: the subscriber buffer overflowed)",
                counts.lost
            ));
        }
        if counts.foreign > 0 {
            notes.push(format!(
                "{} joint states of another layout not recorded",
                counts.foreign
            ));
        }
        if counts.other_pool > 0 {
            notes.push(format!(
                "{} hypotheses of another pool (the daemon restarted) not recorded",
                counts.other_pool
            ));
        }
        writeln!(
            err,
            "revctl record: {} joint states and {} hypotheses in {:.2} s written to {}{}",
            counts.samples,
            counts.hypotheses,
            started.elapsed().as_secs_f64(),
            path.display(),
            if notes.is_empty() {
                String::new()
            } else {
                format!(" ({})", notes.join("; "))
            }
        )?;
    }
    Ok(())
}

/// What was recorded.
#[derive(Default)]
struct Counts {
    samples: u64,
    hypotheses: u64,
    lost: u64,
    foreign: u64,
    other_pool: u64,
}

/// The `revctl` metadata record: the daemon's robot, pool and hashes.
fn metadata(
    d: &Description,
    services: &revctl::config::Services,
    free_flyer: bool,
    clock: i128,
) -> Vec<(String, String)> {
    let mut m = vec![
        ("robot".to_owned(), d.robot_name()),
        ("pool".to_owned(), d.pool_name()),
        ("layout_hash".to_owned(), format!("{:#018x}", d.layout_hash)),
        ("pool_hash".to_owned(), format!("{:#018x}", d.pool_hash)),
        ("coordinates".to_owned(), d.coordinates().join(",")),
        ("tasks".to_owned(), d.task_names().join(",")),
        (
            "joint_states_topic".to_owned(),
            JOINT_STATES_TOPIC.to_owned(),
        ),
        ("hypothesis_topic".to_owned(), HYPOTHESIS_TOPIC.to_owned()),
        (
            "joint_state_service".to_owned(),
            services.joint_state.clone(),
        ),
        ("hypothesis_service".to_owned(), services.hypothesis.clone()),
        (
            "log_time".to_owned(),
            format!("stamp + {clock} ns (CLOCK_REALTIME - CLOCK_MONOTONIC at the start)"),
        ),
        (
            "recorder".to_owned(),
            concat!("revctl record ", env!("CARGO_PKG_VERSION")).to_owned(),
        ),
    ];
    if free_flyer {
        m.push(("contact".to_owned(), d.contact_frame()));
        m.push(("base_topic".to_owned(), BASE_POSE_TOPIC.to_owned()));
    }
    m
}

/// The JSON schema of the hypothesis messages, with one property per task
/// of the pool under `tasks`.
pub fn hypothesis_schema(tasks: &[String]) -> Value {
    let number = json!({"type": ["number", "null"]});
    let numbers = json!({"type": "array", "items": {"type": ["number", "null"]}});
    let task = json!({
        "type": "object",
        "properties": {
            "active": {"type": "boolean", "description": "in the active set"},
            "rank": {"type": ["integer", "null"], "description": "selection order (0 first), null when inactive"},
            "residue": {"type": ["number", "null"], "description": "residue of its behaviour fit (eq. 8), null when inactive"},
            "gain": {"type": ["number", "null"], "description": "fitted gain (1/s), null when inactive"},
        },
        "required": ["active", "rank", "residue", "gain"],
        "additionalProperties": false,
    });
    let task_props: serde_json::Map<String, Value> =
        tasks.iter().map(|t| (t.clone(), task.clone())).collect();
    let counter = json!({"type": "integer", "minimum": 0});
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": HYPOTHESIS_SCHEMA,
        "description": "A hypothesis of revctld: the tasks it recognises as active over its window (revctl record, docs/mcap.md)",
        "type": "object",
        "properties": {
            "seq": counter,
            "stamp_ns": {"type": "integer", "minimum": 0, "description": "stamp of the newest sample used (the controller's clock)"},
            "window": {
                "type": "object",
                "properties": {
                    "start_ns": {"type": "integer", "minimum": 0},
                    "end_ns": {"type": "integer", "minimum": 0},
                    "seconds": {"type": "number", "minimum": 0},
                    "samples": counter,
                },
                "required": ["start_ns", "end_ns", "seconds", "samples"],
                "additionalProperties": false,
            },
            "active": {"type": "array", "items": {"enum": tasks}, "description": "active tasks, selection order"},
            "active_text": {"type": "string", "description": "the active tasks, sorted, joined by '+' (a state for the state-transition panel)"},
            "residues": numbers,
            "gains": numbers,
            "norms_after": numbers,
            "norm_initial": number,
            "norm_final": number,
            "tasks": {
                "type": "object",
                "properties": task_props,
                "required": tasks,
                "additionalProperties": false,
            },
            "flags": {
                "type": "object",
                "properties": {
                    "switched": {"type": "boolean", "description": "the window restarted at a task switch since the previous hypothesis"},
                    "held": {"type": "boolean", "description": "repeats the previous hypothesis"},
                    "measured_velocities": {"type": "boolean", "description": "the motion is the controller's measured velocities, not its differentiated angles"},
                },
                "required": ["switched", "held", "measured_velocities"],
                "additionalProperties": false,
            },
            "accepted": counter,
            "rejected": counter,
            "dropped": counter,
        },
        "required": ["seq", "stamp_ns", "window", "active", "active_text", "residues", "gains", "norms_after", "norm_initial", "norm_final", "tasks", "flags", "accepted", "rejected", "dropped"],
        "additionalProperties": false,
    })
}

/// A hypothesis as the JSON message of [`hypothesis_schema`].
pub fn hypothesis_json(h: &Hypothesis, tasks: &[String]) -> Value {
    let name = |i: u8| {
        tasks
            .get(i as usize)
            .cloned()
            .unwrap_or_else(|| format!("#{i}"))
    };
    let active: Vec<String> = h.active().iter().map(|&i| name(i)).collect();
    let mut sorted = active.clone();
    sorted.sort();
    let mut per_task = BTreeMap::new();
    for t in tasks {
        let rank = active.iter().position(|a| a == t);
        per_task.insert(
            t.clone(),
            json!({
                "active": rank.is_some(),
                "rank": rank,
                "residue": rank.map(|r| h.residues()[r]),
                "gain": rank.map(|r| h.gains()[r]),
            }),
        );
    }
    json!({
        "seq": h.seq,
        "stamp_ns": h.stamp_ns,
        "window": {
            "start_ns": h.window_start_ns,
            "end_ns": h.window_end_ns,
            "seconds": h.window_end_ns.saturating_sub(h.window_start_ns) as f64 * 1e-9,
            "samples": h.samples,
        },
        "active": active,
        "active_text": sorted.join("+"),
        "residues": h.residues(),
        "gains": h.gains(),
        "norms_after": h.norms_after(),
        "norm_initial": h.norm_initial,
        "norm_final": h.norm_final,
        "tasks": per_task,
        "flags": {
            "switched": h.flags & HYPOTHESIS_SWITCHED != 0,
            "held": h.flags & HYPOTHESIS_HELD != 0,
            "measured_velocities": h.flags & HYPOTHESIS_MEASURED != 0,
        },
        "accepted": h.accepted,
        "rejected": h.rejected,
        "dropped": h.dropped,
    })
}
