//! The harness' verbs: `latency`, `sweep` (one file each), the hidden
//! `echo`, and what they share: finding revctld, the CPUs, JSON output.

pub mod formats;
pub mod latency;
pub mod sweep;

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use revctl::config::Wake;
use revctl_bench::repo_root;
use serde_json::Value;

/// `revctl-bench echo` (internal).
#[derive(Debug, clap::Args)]
pub struct EchoArgs {
    /// Daemon configuration (services, wake-up mode).
    #[arg(long)]
    pub config: PathBuf,
    /// Service the samples are echoed to.
    #[arg(long)]
    pub service: String,
}

/// Wake-up mode(s) to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Daemon waits on the joint-state event (WaitSet); the bench waits on
    /// the hypothesis event.
    Event,
    /// Both busy-poll.
    Spin,
    /// Spin, then event.
    Both,
}

impl ModeArg {
    /// The modes, in run order.
    pub fn wakes(self) -> Vec<Wake> {
        match self {
            ModeArg::Event => vec![Wake::Event],
            ModeArg::Spin => vec![Wake::Spin],
            ModeArg::Both => vec![Wake::Spin, Wake::Event],
        }
    }
}

/// CPU options shared by the live commands.
#[derive(Debug, Clone, clap::Args)]
pub struct CpuArgs {
    /// CPU of the daemon / echo process (and of the in-process engine timings).
    #[arg(long, default_value_t = 0)]
    pub daemon_cpu: usize,
    /// CPU of the bench's controller + subscriber thread.
    #[arg(long, default_value_t = 1)]
    pub bench_cpu: usize,
    /// Do not pin anything.
    #[arg(long)]
    pub no_pin: bool,
}

impl CpuArgs {
    /// (daemon CPU, bench CPU), unless `--no-pin`.
    pub fn pair(&self) -> Option<(usize, usize)> {
        (!self.no_pin).then_some((self.daemon_cpu, self.bench_cpu))
    }
}

/// revctld: `--daemon`, else `$REVCTLD`, else next to this executable
/// (target/release/revctld when run by `cargo run --release`). Warns when
/// it is older than a source file of the engine or the daemon (stale
/// build: `cargo build --release` first).
pub fn find_daemon(explicit: Option<&Path>) -> Result<PathBuf> {
    let path = match explicit
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os("REVCTLD").map(PathBuf::from))
    {
        Some(p) => p,
        None => std::env::current_exe()
            .context("cannot locate this executable")?
            .with_file_name("revctld"),
    };
    if !path.is_file() {
        bail!(
            "no revctld at {} (build it: cargo build --release; or pass --daemon PATH)",
            path.display()
        );
    }
    if let Some((newest, when)) = newest_source() {
        let built = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
        if built.is_some_and(|b| b < when) {
            eprintln!(
                "warning: {} is older than {} (stale build? cargo build --release)",
                path.display(),
                newest.display()
            );
        }
    }
    Ok(path)
}

fn newest_source() -> Option<(PathBuf, SystemTime)> {
    let root = repo_root();
    let mut best: Option<(PathBuf, SystemTime)> = None;
    let mut stack = vec![root.join("src"), root.join("daemon").join("src")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).ok()?.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs" || x == "toml") {
                if let Ok(t) = e.metadata().and_then(|m| m.modified()) {
                    if best.as_ref().is_none_or(|(_, b)| t > *b) {
                        best = Some((p, t));
                    }
                }
            }
        }
    }
    best
}

/// Writes `v` pretty-printed to `path`.
pub fn write_json(path: &Path, v: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v)? + "\n";
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
