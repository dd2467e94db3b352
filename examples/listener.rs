//! An application listening to revctld: prints each hypothesis, the active
//! tasks named as the daemon names them (its description service, asked
//! again whenever the pool changes).
//!
//! ```text
//! cargo run --release --example listener -- --count 20
//! ```
//!
//! The services are those of the daemon's configuration (`REVCTL_CONFIG`,
//! else the shipped `config/daemon.toml`). Ctrl-C stops it.

use std::time::Duration;

use anyhow::{Context, Result};
use revctl::description::Description;
use revctl::ipc::{self, WatchPorts};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let count: Option<u64> = match args.iter().position(|a| a == "--count") {
        Some(i) => Some(args.get(i + 1).context("--count N")?.parse()?),
        None => None,
    };
    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(None)?;
    let ports = WatchPorts::open(&cfg, "example-listener")?;
    let mut names: Option<Description> = None;
    let mut seen = 0u64;
    // `None`: Ctrl-C or SIGTERM.
    while let Some(hypotheses) = ports.wait(Duration::from_millis(100))? {
        for h in hypotheses {
            if names.is_none_or(|d| d.pool_hash != h.pool_hash) {
                names = ipc::query_description(&ports.node, &cfg, Duration::from_secs(1))?;
            }
            let d = names.filter(|d| d.pool_hash == h.pool_hash);
            let d = d.context("the daemon does not describe its pool")?;
            let tasks = d.task_names();
            let name = |i: &u8| tasks.get(*i as usize).map_or("?", String::as_str);
            let active: Vec<&str> = h.active().iter().map(name).collect();
            println!("{} {} samples: {}", h.seq, h.samples, active.join(" "));
            seen += 1;
            if count.is_some_and(|n| seen >= n) {
                return Ok(());
            }
        }
    }
    Ok(())
}
