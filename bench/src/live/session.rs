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

#[cfg(test)]
mod tests {
    use revctl::config::LogLevel;

    use super::*;

    #[test]
    fn a_session_has_service_names_of_its_own_and_the_plan_s_settings() {
        let a = Session::new("t", Wake::Event, 0.75, 7).unwrap();
        let b = Session::new("t", Wake::Spin, 1.0, 1).unwrap();
        let s = &a.cfg.services;
        let own = [&s.joint_state, &s.hypothesis, &s.status, &s.daemon];
        let prefix = a.dir.file_name().unwrap().to_str().unwrap();
        assert!(prefix.starts_with(&format!("revctl-bench-{}-", std::process::id())));
        assert!(prefix.ends_with("-t"), "{prefix}");
        for (name, key) in own
            .iter()
            .zip(["joint_state", "hypothesis", "status", "daemon"])
        {
            assert_eq!(**name, format!("{prefix}/{key}"));
        }
        assert_ne!(a.cfg.services.joint_state, b.cfg.services.joint_state);
        assert_eq!(a.cfg.wake, Wake::Event);
        assert_eq!(b.cfg.wake, Wake::Spin);
        assert_eq!((a.cfg.window.seconds, a.cfg.window.hop), (0.75, 7));
        assert_eq!(a.cfg.log_level, LogLevel::Warn);
        // The file holds the same configuration.
        let text = std::fs::read_to_string(&a.cfg_path).unwrap();
        assert_eq!(DaemonConfig::from_toml(&text).unwrap(), a.cfg);
    }

    #[test]
    fn the_echo_configuration_differs_only_in_its_joint_state_service() {
        let s = Session::new("echo", Wake::Spin, 1.0, 1).unwrap();
        let e = s.echo_cfg();
        assert_eq!(e.services.joint_state, s.echo_service);
        assert_ne!(e.services.joint_state, s.cfg.services.joint_state);
        let mut back = e.clone();
        back.services.joint_state = s.cfg.services.joint_state.clone();
        assert_eq!(back, s.cfg);
    }

    #[test]
    fn the_folder_goes_with_the_session() {
        let s = Session::new("drop", Wake::Spin, 1.0, 1).unwrap();
        let dir = s.dir.clone();
        assert!(s.cfg_path.is_file());
        drop(s);
        assert!(!dir.exists());
    }
}
