//! `revctl demo`: the whole pipeline on one machine. Starts `revctld` (the
//! binary next to this one) unless one already answers, starts the example
//! controller (this binary's `simulate --publish --loop` over the shipped
//! scenarios 1a..5b), and shows the live view. Quitting (q, Ctrl-C,
//! SIGTERM) stops the children with SIGTERM and waits for them, so their
//! iceoryx2 resources are removed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::cli::DemoArgs;
use crate::live_view::{live, LiveOptions};
use revctl::ipc;
use revctl::process::Guard;

/// The paper's motions, in the order the demo plays them.
const MOTIONS: [&str; 9] = ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"];

/// Why a child stopped early, for the live view: its exit status and the
/// end of its log; `None` while it runs.
fn exited(child: &mut Guard) -> Option<String> {
    match child.exited() {
        Ok(Some(status)) => Some(format!(
            "{} exited ({status}); its log: {}",
            child.name(),
            tail(child)
        )),
        _ => None,
    }
}

/// The last 3 lines of a child's log, on one line.
fn tail(child: &Guard) -> String {
    revctl::text::one_line(&child.log_tail(3).join(" | "))
}

/// `config/scenarios` here, else in the source tree this binary was built from.
fn scenario_dir(arg: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = arg {
        anyhow::ensure!(d.is_dir(), "--scenarios {}: not a directory", d.display());
        return Ok(d.to_path_buf());
    }
    let here = PathBuf::from("config/scenarios");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios");
    for d in [here, repo.clone()] {
        if d.is_dir() {
            return Ok(d);
        }
    }
    anyhow::bail!(
        "no scenario directory: neither ./config/scenarios nor {} exists (run from the repository, or pass --scenarios DIR)",
        repo.display()
    )
}

/// The scenarios must be for the daemon's robot (else every sample would be
/// rejected): their layout against the daemon's description.
fn check_robot(cfg: &revctl::config::DaemonConfig, scenario: &Path) -> Result<()> {
    let (node, _) = ipc::node("revctl-demo")?;
    let Some(d) = ipc::query_description(&node, cfg, Duration::from_secs(2))? else {
        return Ok(()); // an older daemon: its rejections will show
    };
    let robot = revctl::load::scenario(scenario)?.robot;
    anyhow::ensure!(
        revctl::msg::layout_hash(&robot.model) == d.layout_hash,
        "the daemon serves robot '{}', the scenarios in {} are for robot '{}': pass --scenarios with scenarios for '{}' (e.g. config/scenarios/talos or config/scenarios/g1)",
        d.robot_name(),
        scenario.parent().unwrap_or(Path::new(".")).display(),
        robot.model.name,
        d.robot_name()
    );
    Ok(())
}

pub fn run(args: DemoArgs) -> Result<()> {
    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(args.config.as_deref())?;
    let dir = scenario_dir(args.scenarios.as_deref())?;
    let files: Vec<PathBuf> = MOTIONS
        .iter()
        .map(|m| dir.join(format!("{m}.toml")))
        .filter(|p| p.is_file())
        .collect();
    anyhow::ensure!(
        !files.is_empty(),
        "{}: none of the scenarios {} is there",
        dir.display(),
        MOTIONS.join(", ")
    );
    let exe = std::env::current_exe().context("cannot find this executable")?;
    let bin_dir = exe.parent().context("executable without a directory")?;
    let daemon_exe = bin_dir.join("revctld");
    let logs = std::env::temp_dir().join(format!("revctl-demo-{}", std::process::id()));
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let spawn = |name: &str, program: &Path, argv: &[String]| -> Result<Guard> {
        let mut cmd = Command::new(program);
        cmd.args(argv);
        if let Some(c) = &args.config {
            cmd.env(ipc::CONFIG_ENV, c);
        }
        Guard::spawn(name, &mut cmd, logs.join(format!("{name}.log")))
    };

    // The daemon: ours, unless one already answers.
    let mut daemon = None;
    if ipc::query_status(&cfg, Duration::from_millis(300))?.is_none() {
        anyhow::ensure!(
            daemon_exe.is_file(),
            "{} not found next to {} (build both: cargo build --release)",
            daemon_exe.display(),
            exe.display()
        );
        let mut d = spawn("revctld", &daemon_exe, &[])?;
        let t0 = Instant::now();
        loop {
            if let Some(e) = exited(&mut d) {
                anyhow::bail!(e);
            }
            if ipc::query_status(&cfg, Duration::from_millis(200))?.is_some() {
                break;
            }
            anyhow::ensure!(
                t0.elapsed() < Duration::from_secs(5),
                "revctld does not answer after 5 s; its log: {}",
                tail(&d)
            );
        }
        daemon = Some(d);
    } else {
        eprintln!("revctl demo: a daemon is already running: using it");
    }
    check_robot(&cfg, &files[0])?;

    let mut argv: Vec<String> = vec![
        "simulate".into(),
        "--publish".into(),
        "--loop".into(),
        "--quiet".into(),
    ];
    for f in &files {
        argv.push("--scenario".into());
        argv.push(f.display().to_string());
    }
    let mut controller = spawn("controller", &exe, &argv)?;
    let opts = LiveOptions {
        json: args.json,
        count: args.count,
    };
    let result = live(&cfg, &opts, &mut || {
        exited(&mut controller).or_else(|| daemon.as_mut().and_then(exited))
    });
    drop(controller);
    drop(daemon);
    std::fs::remove_dir_all(&logs).ok();
    result
}
