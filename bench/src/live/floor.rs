//! The transport floor: the end-to-end run's samples and services, echoed
//! back by `revctl-bench echo` instead of answered by the daemon.

use std::ffi::OsString;
use std::path::Path;

use anyhow::Result;
use iceoryx2::prelude::*;
use revctl::ipc::{self, Ctx};
use revctl::model::Model;
use revctl::msg::JointState;

use super::drive::{drive, start, Receiver, Sender, Span};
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
    let (mut child, ports) = start(plan, &session, "the echo", exe, &args, "echo.log")?;
    let js_service = ipc::joint_state_service(&ports.node, cfg)?;
    let echo_service = ipc::joint_state_service(&ports.node, &ecfg)?;
    let mut sender = Sender::new(plan, model, motion);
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
    let (run, got) = drive(plan, &ports, &mut child, &mut sender, make_receiver, || {
        js_service.dynamic_config().number_of_subscribers() >= 1
            && echo_service.dynamic_config().number_of_publishers() >= 1
    })?;
    child.stop()?;
    let hist = latencies(&got, run.span);
    if let Some(path) = std::env::var_os("REVCTL_BENCH_RAW") {
        let mut path = std::path::PathBuf::from(path);
        path.as_mut_os_string().push(".transport");
        std::fs::write(path, raw_csv(&got))?;
    }
    let drops = run.sent.saturating_sub(hist.len());
    Ok(run.result(hist.summary(drops)))
}

/// The latencies (receive time − stamp) of the echoes of samples stamped in
/// the measured period.
fn latencies(got: &[(JointState, u64)], span: Span) -> Recorder {
    let mut hist = Recorder::new();
    for (js, t) in got {
        if span.contains(js.stamp_ns) {
            hist.record(t - js.stamp_ns);
        }
    }
    hist
}

/// Every echo as a CSV row `stamp_ns,latency_ns` (`REVCTL_BENCH_RAW`).
fn raw_csv(got: &[(JointState, u64)]) -> String {
    let mut text = String::from("stamp_ns,latency_ns\n");
    for (js, t) in got {
        text += &format!("{},{}\n", js.stamp_ns, t.saturating_sub(js.stamp_ns));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn echoes() -> Vec<(JointState, u64)> {
        [
            (10_000, 11_000),
            (20_000, 22_000),
            (30_000, 30_500),
            (40_000, 47_000),
        ]
        .into_iter()
        .enumerate()
        .map(|(k, (stamp, t))| {
            let js = JointState::new(k as u64 + 1, stamp, 0, &[0.0], None).unwrap();
            (js, t)
        })
        .collect()
    }

    #[test]
    fn only_echoes_of_samples_of_the_measured_period_count() {
        let span = Span {
            measure: 20_000,
            stop: 40_000,
        };
        let hist = latencies(&echoes(), span);
        assert_eq!(hist.len(), 2);
        let s = hist.summary(0);
        assert_eq!((s.p50_us, s.max_us), (0.5, 2.0));
    }

    #[test]
    fn the_raw_rows_give_stamp_and_latency_of_every_echo() {
        assert_eq!(
            raw_csv(&echoes()),
            "stamp_ns,latency_ns\n10000,1000\n20000,2000\n30000,500\n40000,7000\n"
        );
    }
}
