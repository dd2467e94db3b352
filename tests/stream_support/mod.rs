//! Shared by the end-to-end tests `tests/stream_*.rs`: the real `revctld`
//! and `revctl` binaries over real iceoryx2. Each test gets its own service
//! names (a daemon.toml in a temporary directory), so tests running in
//! parallel do not see each other; iceoryx2's own log is kept to errors.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde_json::Value;

pub const REVCTL: &str = env!("CARGO_BIN_EXE_revctl");
pub const REVCTLD: &str = env!("CARGO_BIN_EXE_revctld");

/// The end-to-end tests of one binary run one at a time: they measure
/// timings on a 2-core machine.
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// One test's directory and daemon configuration.
pub struct Env {
    pub dir: PathBuf,
    pub config: PathBuf,
    pub prefix: String,
    /// Environment variables given to every command (`ROS_PACKAGE_PATH`).
    pub vars: Vec<(String, PathBuf)>,
}

impl Env {
    /// Fresh service names `t<pid>-<n>-<name>/…`, the shipped settings
    /// otherwise, with `edit` applied to the TOML text.
    pub fn new(name: &str, edit: impl Fn(String) -> String) -> Env {
        static N: AtomicUsize = AtomicUsize::new(0);
        let prefix = format!(
            "t{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        );
        let dir = std::env::temp_dir().join(format!("revctl-{prefix}"));
        std::fs::create_dir_all(&dir).unwrap();
        let text =
            revctl::config::DEFAULT_DAEMON_TOML.replace("\"revctl/", &format!("\"{prefix}/"));
        let text = edit(text);
        let config = dir.join("daemon.toml");
        std::fs::write(&config, text).unwrap();
        Env {
            dir,
            config,
            prefix,
            vars: Vec::new(),
        }
    }

    /// Gives every command of this test the variable `key`.
    pub fn var(mut self, key: &str, value: &Path) -> Env {
        self.vars.push((key.to_owned(), value.to_path_buf()));
        self
    }

    /// Appends `text` (a `[robot]` table, say) to this test's daemon.toml.
    pub fn append_config(&self, text: &str) {
        let mut t = std::fs::read_to_string(&self.config).unwrap();
        t.push_str(text);
        std::fs::write(&self.config, t).unwrap();
    }

    /// A command of `bin` with this test's configuration and quiet iceoryx2.
    pub fn command(&self, bin: &str) -> Command {
        let mut c = Command::new(bin);
        c.env("IOX2_LOG_LEVEL", "Error")
            .env("REVCTL_CONFIG", &self.config)
            .stdin(Stdio::null());
        for (k, v) in &self.vars {
            c.env(k, v);
        }
        c
    }

    /// Starts revctld; its stderr goes to `<dir>/<log>`.
    pub fn daemon(&self, log: &str) -> Proc {
        let path = self.dir.join(log);
        let f = std::fs::File::create(&path).unwrap();
        let child = self
            .command(REVCTLD)
            .arg("--config")
            .arg(&self.config)
            .stdout(Stdio::null())
            .stderr(f)
            .spawn()
            .expect("start revctld");
        Proc {
            child,
            log: Some(path),
        }
    }

    /// Starts revctld and waits until it answers `revctl status`.
    pub fn daemon_up(&self, log: &str) -> Proc {
        let mut d = self.daemon(log);
        let t0 = Instant::now();
        loop {
            if let Some(s) = d.child.try_wait().unwrap() {
                panic!("revctld exited at start ({s}): {}", d.log_text());
            }
            if self.status().is_some() {
                return d;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "revctld does not answer: {}",
                d.log_text()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// `revctl status --json`, `None` if no daemon answers.
    pub fn status(&self) -> Option<Value> {
        let out = self
            .command(REVCTL)
            .args(["status", "--json"])
            .output()
            .unwrap();
        if !out.status.success() {
            return None;
        }
        Some(serde_json::from_slice(&out.stdout).expect("status JSON"))
    }

    /// Polls the status until `f` holds (or panics after `timeout`).
    pub fn status_until(&self, timeout: Duration, what: &str, f: impl Fn(&Value) -> bool) -> Value {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.status() {
                if f(&s) {
                    return s;
                }
                assert!(t0.elapsed() < timeout, "{what}: last status {s}");
            } else {
                assert!(t0.elapsed() < timeout, "{what}: no status");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// `revctl simulate --scenario config/scenarios/<name>.toml --publish …`.
    pub fn controller(&self, scenario: &str, extra: &[&str]) -> Proc {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/scenarios")
            .join(format!("{scenario}.toml"));
        let log = self.dir.join(format!("controller-{scenario}.log"));
        let f = std::fs::File::create(&log).unwrap();
        let child = self
            .command(REVCTL)
            .args(["simulate", "--publish", "--scenario"])
            .arg(path)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(f)
            .spawn()
            .expect("start the controller");
        Proc {
            child,
            log: Some(log),
        }
    }

    /// `revctl inject --fault <fault>`, to completion.
    pub fn inject(&self, fault: &str) -> Output {
        let out = self
            .command(REVCTL)
            .args(["inject", "--fault", fault])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "inject {fault}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        out
    }

    /// `revctl watch --json`, its lines collected with their arrival time.
    pub fn watch(&self) -> Watch {
        let mut child = self
            .command(REVCTL)
            .args(["watch", "--json", "--count", "1000000"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start watch");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let out = child.stdout.take().unwrap();
        let sink = lines.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                let v: Value = serde_json::from_str(&line).expect("watch JSON line");
                sink.lock().unwrap().push((Instant::now(), v));
            }
        });
        Watch {
            proc: Proc { child, log: None },
            lines,
        }
    }
}

impl Drop for Env {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            std::fs::remove_dir_all(&self.dir).ok();
        }
    }
}

/// A child process, stopped with SIGTERM (then SIGKILL) when dropped.
pub struct Proc {
    pub child: Child,
    pub log: Option<PathBuf>,
}

impl Proc {
    pub fn log_text(&self) -> String {
        self.log
            .as_ref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .unwrap_or_default()
    }

    pub fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    /// SIGTERM, and the exit status (SIGKILL after 5 s).
    pub fn terminate(&mut self) -> ExitStatus {
        revctl::process::terminate(&mut self.child, Duration::from_secs(5))
            .status()
            .expect("the child is reaped")
    }

    /// SIGKILL: no cleanup at all.
    pub fn sigkill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    pub fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(s) = self.child.try_wait().unwrap() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.terminate();
    }
}

/// A running `revctl watch --json`.
pub struct Watch {
    pub proc: Proc,
    pub lines: Arc<Mutex<Vec<(Instant, Value)>>>,
}

impl Watch {
    /// Hypotheses so far.
    pub fn hypotheses(&self) -> Vec<(Instant, Value)> {
        self.lines.lock().unwrap().clone()
    }

    /// Waits until `f` holds for some hypothesis; it and its arrival time.
    pub fn until(
        &self,
        timeout: Duration,
        what: &str,
        f: impl Fn(&Value) -> bool,
    ) -> (Instant, Value) {
        let t0 = Instant::now();
        loop {
            if let Some(x) = self.lines.lock().unwrap().iter().find(|(_, v)| f(v)) {
                return x.clone();
            }
            assert!(
                t0.elapsed() < timeout,
                "{what}: not within {timeout:?} ({} hypotheses)",
                self.lines.lock().unwrap().len()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// The task names of a hypothesis, sorted.
pub fn active(v: &Value) -> Vec<String> {
    let mut a: Vec<String> = v["active"]
        .as_array()
        .expect("active")
        .iter()
        .map(|x| x.as_str().unwrap().to_owned())
        .collect();
    a.sort();
    a
}

/// 2b's stack, sorted.
pub fn stack_2b() -> Vec<String> {
    let mut s: Vec<String> = ["left_grab", "right_grab", "com", "twofeet"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    s.sort();
    s
}
