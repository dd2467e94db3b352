//! `revctl status`: asks the daemon for its state over the status service
//! (request-response). No answer within 1 s: a message and exit code 1.

use std::io::Write;
use std::time::Duration;

use anyhow::Result;
use revctl::msg::Status;

use crate::cli::StatusArgs;
use crate::names::Names;
use revctl::ipc;

/// How long to wait for the daemon.
const TIMEOUT: Duration = Duration::from_secs(1);

pub fn run(args: StatusArgs) -> Result<()> {
    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(args.config.as_deref())?;
    let Some(s) = ipc::query_status(&cfg, TIMEOUT)? else {
        if args.json {
            println!(
                "{}",
                serde_json::json!({"up": false, "service": cfg.services.status})
            );
        }
        eprintln!(
            "revctl: no daemon answers on service '{}' within {} s (is revctld running, with the same --config?)",
            cfg.services.status,
            TIMEOUT.as_secs()
        );
        std::process::exit(1);
    };
    let (node, _) = ipc::node("revctl-status")?;
    let mut names = Names::default();
    names.learn(&node, &cfg, s.pool_hash)?;
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", status_json(&s, &names))?;
    } else {
        write_text(&mut out, &s, &names)?;
    }
    Ok(())
}

/// The status as one JSON object.
pub fn status_json(s: &Status, names: &Names) -> serde_json::Value {
    serde_json::json!({
        "up": true,
        "pid": s.pid,
        "up_since_unix_ns": s.up_since_unix_ns,
        "uptime_s": s.now_ns.saturating_sub(s.up_since_ns) as f64 * 1e-9,
        "rate_hz": s.rate_hz,
        "accepted": s.accepted,
        "rejected": {
            "nan": s.rejected_nan,
            "nq": s.rejected_nq,
            "layout": s.rejected_layout,
            "time": s.rejected_time,
            "other": s.rejected_other,
            "total": s.rejected(),
        },
        "dropped": s.dropped,
        "filled": s.filled,
        "sessions": s.sessions,
        "hypotheses": s.hypotheses,
        "last_sample_ns": s.last_sample_ns,
        "window_s": s.window_s,
        "hop": s.hop,
        "active": names.names(s.active(), s.pool_hash),
        "latency_us": {
            "p50": s.latency_p50_us,
            "p99": s.latency_p99_us,
            "max": s.latency_max_us,
            "count": s.latency_count,
        },
        "hop_us": {"p50": s.hop_p50_us, "p99": s.hop_p99_us},
        "layout_hash": format!("{:#018x}", s.layout_hash),
        "pool_hash": format!("{:#018x}", s.pool_hash),
        "robot": names.description().filter(|_| names.knows(s.pool_hash)).map(|d| d.robot_name()),
        "nq": names.description().filter(|_| names.knows(s.pool_hash)).map(|d| d.nq),
        "pool": names.description().filter(|_| names.knows(s.pool_hash)).map(|d| d.pool_name()),
        "tasks": names.description().filter(|_| names.knows(s.pool_hash)).map(|d| d.task_names()),
    })
}

fn write_text(out: &mut impl Write, s: &Status, names: &Names) -> Result<()> {
    let uptime = s.now_ns.saturating_sub(s.up_since_ns) as f64 * 1e-9;
    writeln!(out, "revctld      up, pid {}, for {uptime:.1} s", s.pid)?;
    match names.description().filter(|_| names.knows(s.pool_hash)) {
        Some(d) => {
            writeln!(
                out,
                "robot        {}, nq {}, layout hash {:#018x}",
                d.robot_name(),
                d.nq,
                d.layout_hash
            )?;
            writeln!(
                out,
                "pool         {}, {} tasks ({}), pool hash {:#018x}",
                d.pool_name(),
                d.n_tasks,
                d.task_names().join(", "),
                d.pool_hash
            )?;
        }
        None => writeln!(
            out,
            "robot        no description (layout hash {:#018x}, pool hash {:#018x}): tasks shown as #index",
            s.layout_hash, s.pool_hash
        )?,
    }
    writeln!(
        out,
        "samples      {:.1} Hz, accepted {}, dropped {}, filled {}, controller sessions {}",
        s.rate_hz, s.accepted, s.dropped, s.filled, s.sessions
    )?;
    writeln!(out, "rejected     {}", s.rejected_by_reason())?;
    writeln!(
        out,
        "window       {} s, a hypothesis every {} samples",
        s.window_s, s.hop
    )?;
    let active = names.names(s.active(), s.pool_hash);
    writeln!(
        out,
        "hypothesis   {} ({} published)",
        if active.is_empty() {
            "(none)".to_owned()
        } else {
            active.join(", ")
        },
        s.hypotheses
    )?;
    writeln!(
        out,
        "latency      p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs over the last {} hypotheses",
        s.latency_p50_us, s.latency_p99_us, s.latency_max_us, s.latency_count
    )?;
    writeln!(
        out,
        "per hop      p50 {:.0} µs, p99 {:.0} µs (the hop's samples and the selection)",
        s.hop_p50_us, s.hop_p99_us
    )?;
    Ok(())
}
