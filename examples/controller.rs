//! A robot controller feeding revctld: runs one of the paper's motions
//! through the stack-of-tasks generator and publishes its joint states
//! over iceoryx2, one per control period, stamped on CLOCK_MONOTONIC.
//!
//! ```text
//! target/release/revctld &
//! cargo run --release --example controller -- config/scenarios/2b.toml
//! ```
//!
//! The services are those of the daemon's configuration (`REVCTL_CONFIG`,
//! else the shipped `config/daemon.toml`). Ctrl-C stops it.

use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use revctl::ipc::{self, ControllerPorts};
use revctl::msg::{layout_hash, JointState};
use revctl::sot::{simulate, PinvSettings};

fn main() -> Result<()> {
    let file = std::env::args()
        .nth(1)
        .unwrap_or("config/scenarios/2b.toml".into());
    // The motion: q(t) of a scenario's stack of tasks, every dt.
    let l = revctl::load::scenario(Path::new(&file))?;
    let (model, scenario) = (&l.robot.model, &l.scenario);
    let q0 = l.robot.posture(&scenario.header.posture)?;
    let settings = PinvSettings::default();
    let motion = simulate(
        model,
        &l.pool,
        scenario,
        q0,
        scenario.header.duration,
        settings,
    )?;

    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(None)?;
    let ports = ControllerPorts::open(&cfg, "example-controller")?;
    if ports.wait_for_subscriber(Duration::from_secs(2)) != Some(true) {
        bail!("no revctld subscribes to '{}'", cfg.services.joint_state);
    }
    // The daemon refuses samples of another robot: the layout hash says which.
    let hash = layout_hash(model);
    let period_ns = (scenario.header.dt * 1e9).round() as u64;
    let start = ipc::now_ns();
    for (k, q) in motion.q.iter().enumerate() {
        let due = start + k as u64 * period_ns;
        let sleep = Duration::from_nanos(due.saturating_sub(ipc::now_ns()));
        if ports.node.wait(sleep).is_err() {
            break; // Ctrl-C, SIGTERM
        }
        let sample = JointState::new(k as u64, due, hash, q, None).context("nq too large")?;
        ports.send(sample)?;
    }
    println!("{}: {} samples sent", scenario.header.name, motion.q.len());
    Ok(())
}
