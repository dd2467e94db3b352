//! The transport floor: the end-to-end run's samples and services, echoed
//! back by `revctl-bench echo` instead of answered by the daemon.

use std::ffi::OsString;
use std::path::Path;

use anyhow::Result;
use iceoryx2::prelude::*;
use revctl::ipc::{self, ControllerPorts, Ctx};
use revctl::model::Model;
use revctl::msg::{layout_hash, JointState};

use super::drive::{drive, sent_stats, spawn_far_end, Receiver, Sender, Sent};
use super::session::{wake_name, Session};
use super::{LivePlan, LiveResult};
use crate::motion::LoopedMotion;
use crate::stats::Recorder;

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
