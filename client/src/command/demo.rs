//! `revctl demo`: the whole pipeline on one machine. Starts `revctld` (the
//! binary next to this one) unless one already answers, starts the example
//! controller (this binary's `simulate --publish --loop` over the shipped
//! scenarios 1a..5b), and shows the live view. Quitting (q, Ctrl-C,
//! SIGTERM) stops the children with SIGTERM and waits for them, so their
//! iceoryx2 resources are removed.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::cli::DemoArgs;
use crate::live_view::{live, LiveOptions};
use revctl::ipc;

/// The paper's motions, in the order the demo plays them.
const MOTIONS: [&str; 9] = ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"];

/// How long a child has to exit on SIGTERM before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// A child process stopped (SIGTERM, then SIGKILL after [`STOP_GRACE`]) when dropped.
struct Managed {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

impl Managed {
    fn exited(&mut self) -> Option<String> {
        match self.child.try_wait() {
            Ok(Some(status)) => Some(format!(
                "{} exited ({status}); its log: {}",
                self.name,
                tail(&self.log)
            )),
            _ => None,
        }
    }
}

impl Drop for Managed {
    fn drop(&mut self) {
        revctl::process::terminate(&mut self.child, STOP_GRACE);
    }
}

fn tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let t: Vec<&str> = text.lines().rev().take(3).collect();
    let t: Vec<&str> = t.into_iter().rev().collect();
    revctl::text::one_line(&t.join(" | "))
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
    let spawn = |name: &'static str, program: &Path, argv: &[String]| -> Result<Managed> {
        let log = logs.join(format!("{name}.log"));
        let file = std::fs::File::create(&log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let mut cmd = Command::new(program);
        cmd.args(argv)
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file);
        if let Some(c) = &args.config {
            cmd.env(ipc::CONFIG_ENV, c);
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {}", program.display()))?;
        Ok(Managed { name, child, log })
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
            if let Some(e) = d.exited() {
                anyhow::bail!(e);
            }
            if ipc::query_status(&cfg, Duration::from_millis(200))?.is_some() {
                break;
            }
            anyhow::ensure!(
                t0.elapsed() < Duration::from_secs(5),
                "revctld does not answer after 5 s; its log: {}",
                tail(&d.log)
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
        controller
            .exited()
            .or_else(|| daemon.as_mut().and_then(Managed::exited))
    });
    drop(controller);
    drop(daemon);
    std::fs::remove_dir_all(&logs).ok();
    result
}
