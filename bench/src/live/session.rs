//! The temporary daemon configuration of a live run: service names of its
//! own, the wake-up mode and window asked for, in a folder removed on drop.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, Result};
use revctl::config::{DaemonConfig, Wake, DEFAULT_DAEMON_TOML};

/// The wake-up mode's name in the configuration.
pub fn wake_name(w: Wake) -> &'static str {
    match w {
        Wake::Event => "event",
        Wake::Spin => "spin",
    }
}

/// A temporary daemon configuration with service names of its own, in a
/// temporary folder removed on drop.
#[derive(Debug)]
pub struct Session {
    /// The folder (config file, child logs).
    pub dir: PathBuf,
    /// The configuration.
    pub cfg: DaemonConfig,
    /// Its file.
    pub cfg_path: PathBuf,
    /// Service of the echoed samples (transport floor).
    pub echo_service: String,
}

impl Session {
    /// The shipped configuration with unique service names
    /// (`revctl-bench-<pid>-<n>-<tag>/…`), `wake`, the window, and logs at
    /// `warn`.
    pub fn new(tag: &str, wake: Wake, window_s: f64, hop: usize) -> Result<Session> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let prefix = format!("revctl-bench-{}-{n}-{tag}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let mut t: toml::Table = DEFAULT_DAEMON_TOML
            .parse()
            .context("the shipped config/daemon.toml")?;
        t.insert("log_level".into(), "warn".into());
        t.insert("wake".into(), wake_name(wake).into());
        let services = t
            .get_mut("services")
            .and_then(toml::Value::as_table_mut)
            .context("config/daemon.toml has no [services]")?;
        for key in ["joint_state", "hypothesis", "status", "daemon"] {
            services.insert(key.into(), format!("{prefix}/{key}").into());
        }
        let window = t
            .get_mut("window")
            .and_then(toml::Value::as_table_mut)
            .context("config/daemon.toml has no [window]")?;
        window.insert("seconds".into(), window_s.into());
        window.insert("hop".into(), (hop as i64).into());
        let text = toml::to_string(&t)?;
        let cfg = DaemonConfig::from_toml(&text).context("the bench's daemon configuration")?;
        let cfg_path = dir.join("daemon.toml");
        std::fs::write(&cfg_path, &text)
            .with_context(|| format!("cannot write {}", cfg_path.display()))?;
        Ok(Session {
            dir,
            cfg,
            cfg_path,
            echo_service: format!("{prefix}/echo"),
        })
    }

    /// The configuration with `joint_state` renamed to the echo service:
    /// the echoed samples travel with the joint-state quality of service.
    pub fn echo_cfg(&self) -> DaemonConfig {
        let mut c = self.cfg.clone();
        c.services.joint_state = self.echo_service.clone();
        c
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.dir).ok();
    }
}
