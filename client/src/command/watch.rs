//! `revctl watch`: the daemon's hypotheses, live. `--json`: one object per
//! hypothesis per line; otherwise a terminal view (active tasks with
//! residues and gains, a timeline, latency, counters; q or Ctrl-C quits).
//!
//! Task names come from the daemon itself (its description service, see
//! `names.rs`); the view is `live_view.rs`, shared with `revctl demo`.

use anyhow::Result;
use revctl::ipc;

use crate::cli::WatchArgs;
use crate::live_view::{live, LiveOptions};

pub fn run(args: WatchArgs) -> Result<()> {
    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(args.config.as_deref())?;
    let opts = LiveOptions {
        json: args.json,
        count: args.count,
    };
    live(&cfg, &opts, &mut || None)
}
