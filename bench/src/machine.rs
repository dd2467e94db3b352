//! Where a result comes from: the git commit and the machine, written with
//! every JSON result; and the CPU pinning of threads and child processes.

use std::process::Command;

use anyhow::{bail, Result};
use serde_json::{json, Value};

use crate::repo_root;

/// Output of a command run in the repository, trimmed, if it runs and succeeds.
pub fn command_output(program: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(program)
        .args(args)
        .current_dir(repo_root())
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

/// The CPU model of `/proc/cpuinfo`.
pub fn cpu_model() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    text.lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_owned())
}

/// CPUs online (not limited by this thread's affinity, unlike
/// `available_parallelism`).
pub fn nproc() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n > 0 {
        n as usize
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

/// `{"git_commit", "git_dirty", "machine": {"uname", "nproc", "cpu_model"}}`
/// as fields of a JSON object.
pub fn provenance() -> serde_json::Map<String, Value> {
    let dirty = command_output("git", &["status", "--porcelain"]).map(|s| !s.is_empty());
    let mut m = serde_json::Map::new();
    m.insert(
        "git_commit".into(),
        json!(command_output("git", &["rev-parse", "HEAD"])),
    );
    m.insert("git_dirty".into(), json!(dirty));
    m.insert(
        "machine".into(),
        json!({
            "uname": command_output("uname", &["-a"]),
            "nproc": nproc(),
            "cpu_model": cpu_model(),
        }),
    );
    m
}

/// Pins the calling thread to `cpu` (any online CPU, whatever the thread's
/// current affinity).
pub fn pin_current_thread(cpu: usize) -> Result<()> {
    let n = nproc();
    if cpu >= n {
        bail!("CPU {cpu} does not exist (CPUs online: 0–{})", n - 1);
    }
    pin_self_raw(cpu).map_err(|e| anyhow::anyhow!("cannot pin to CPU {cpu}: {e}"))
}

/// Pins the calling process (thread) to `cpu` with `sched_setaffinity`;
/// async-signal-safe, for `CommandExt::pre_exec`.
pub fn pin_self_raw(cpu: usize) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is valid; CPU_SET writes inside it (cpu is
    // checked against its capacity); sched_setaffinity reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if cpu >= 8 * std::mem::size_of::<libc::cpu_set_t>() {
            return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
        }
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// CPU time (clock ticks) since boot, all CPUs: (busy in this machine —
/// user, nice, system, irq, softirq —, stolen by the hypervisor for other
/// machines).
pub fn busy_and_steal_ticks() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let line = text.lines().next()?;
    let v: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    // user nice system idle iowait irq softirq steal …
    (v.len() >= 8).then(|| (v[0] + v[1] + v[2] + v[5] + v[6], v[7]))
}

/// CPU time (clock ticks, user + system, every thread) of process `pid`.
pub fn process_ticks(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name may hold spaces: fields count from the last ')'.
    let rest = &text[text.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

/// Clock ticks per second.
pub fn ticks_per_second() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 {
        t as f64
    } else {
        100.0
    }
}

/// Measures, over a period, the CPU that other processes than the given
/// ones took (`(busy − ours) / wall`) and the CPU the hypervisor stole
/// from this machine (`steal / wall`), in CPUs (0.05 = 5 % of one CPU).
#[derive(Debug, Clone)]
pub struct Interference {
    pids: Vec<u32>,
    ticks: Option<(u64, u64)>,
    ours: Option<u64>,
    start: std::time::Instant,
}

/// What [`Interference::end`] found.
#[derive(Debug, Clone, Copy)]
pub struct Interfered {
    /// CPUs other processes took.
    pub others: f64,
    /// CPUs stolen by the hypervisor.
    pub steal: f64,
}

impl Interfered {
    /// Both, as JSON fields `other_processes_cpus`, `steal_cpus`.
    pub fn json(this: Option<Interfered>) -> (serde_json::Value, serde_json::Value) {
        match this {
            Some(i) => (json!(i.others), json!(i.steal)),
            None => (Value::Null, Value::Null),
        }
    }

    /// A warning line when either is above 5 % of a CPU.
    pub fn warning(&self, what: &str) -> Option<String> {
        (self.others > 0.05 || self.steal > 0.05).then(|| {
            format!(
                "warning: {what}: other processes took {:.0} % of a CPU and the hypervisor stole {:.0} % meanwhile: its percentiles are not the code's alone",
                self.others * 100.0,
                self.steal * 100.0
            )
        })
    }
}

impl Interference {
    /// Starts measuring; `pids` are ours (this process is added).
    pub fn start(pids: &[u32]) -> Interference {
        let mut pids = pids.to_vec();
        pids.push(std::process::id());
        let ours = pids.iter().map(|&p| process_ticks(p)).sum::<Option<u64>>();
        Interference {
            ticks: busy_and_steal_ticks(),
            ours,
            pids,
            start: std::time::Instant::now(),
        }
    }

    /// What happened since `start` (None if /proc cannot be read).
    pub fn end(&self) -> Option<Interfered> {
        let (busy1, steal1) = busy_and_steal_ticks()?;
        let (busy0, steal0) = self.ticks?;
        let ours = self
            .pids
            .iter()
            .map(|&p| process_ticks(p))
            .sum::<Option<u64>>()?
            .checked_sub(self.ours?)?;
        let per_s = ticks_per_second() * self.start.elapsed().as_secs_f64();
        Some(Interfered {
            others: ((busy1.saturating_sub(busy0)).saturating_sub(ours) as f64 / per_s).max(0.0),
            steal: steal1.saturating_sub(steal0) as f64 / per_s,
        })
    }
}
