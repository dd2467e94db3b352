//! The daemon's configuration, `config/daemon.toml`: iceoryx2 service names
//! and capacities, how the daemon waits for samples, the rolling window,
//! and the robot and task pool it serves (`[robot]`; the files it names are
//! read by the binaries, not here).
//! Shared by `revctld` and the live client commands, which must agree on
//! the service names.

use serde::Deserialize;

use crate::window::StreamSettings;

/// The shipped `config/daemon.toml`, embedded: the default configuration.
pub const DEFAULT_DAEMON_TOML: &str = include_str!("../config/daemon.toml");

/// A daemon configuration that cannot be used; the message is one line and
/// names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// Not TOML, an unknown key, or a value of the wrong type.
    #[error("{}{message}{}", key.as_ref().map(|k| format!("key '{k}': ")).unwrap_or_default(), position.map(|(l, c)| format!(" (line {l}, column {c})")).unwrap_or_default())]
    Toml {
        /// The offending key (`window.seconds`), where it could be located.
        key: Option<String>,
        /// The parser's message, on one line.
        message: String,
        /// Line and column (1-based).
        position: Option<(usize, usize)>,
    },
    /// A value of the right type that cannot be used.
    #[error("key '{key}': {problem}")]
    Invalid {
        /// The offending key.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
}

/// How the daemon waits for samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Wake {
    /// WaitSet on the joint-state event: no CPU while idle.
    Event,
    /// Busy-poll the subscriber: lowest latency, one core.
    Spin,
}

/// Log verbosity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogLevel {
    /// Errors only.
    Error,
    /// And warnings.
    Warn,
    /// And start/stop, sessions.
    Info,
    /// And more.
    Debug,
    /// Everything, per sample.
    Trace,
}

/// `[services]`: iceoryx2 service names.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Services {
    /// Pub/sub (and event) service of [`crate::msg::JointState`].
    pub joint_state: String,
    /// Pub/sub (and event) service of [`crate::msg::Hypothesis`].
    pub hypothesis: String,
    /// Request-response service of [`crate::msg::Status`].
    pub status: String,
    /// Request-response service of [`crate::description::Description`]:
    /// the robot's coordinate names and the pool's task names.
    pub description: String,
    /// Held by the running daemon alone (one publisher at most).
    pub daemon: String,
}

/// `[capacities]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capacities {
    /// Samples buffered by the daemon's subscriber.
    pub subscriber_buffer: usize,
    /// Hypotheses kept for late joiners.
    pub history: usize,
    /// Publishers per pub/sub service.
    pub max_publishers: usize,
    /// Subscribers per pub/sub service.
    pub max_subscribers: usize,
    /// Clients of the status service.
    pub max_clients: usize,
}

/// `[window]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowConfig {
    /// Window length (s).
    pub seconds: f64,
    /// A hypothesis every `hop` samples.
    pub hop: usize,
    /// The differentiator's smoothing: chosen from the noise estimated
    /// online (`"auto"`, the default), or a fixed Savitzky–Golay width (s).
    #[serde(default)]
    pub smoothing: Smoothing,
    /// A fixed stop threshold on `∫‖Pq̇‖²dt` (rad²/s, the paper's ε);
    /// absent: the noise-aware stop test.
    #[serde(default)]
    pub epsilon: Option<f64>,
    /// Use the velocities a controller measures (`FLAG_VELOCITIES`) instead
    /// of differentiating its angles (default: true).
    #[serde(default = "yes")]
    pub velocities: bool,
}

fn yes() -> bool {
    true
}

impl Default for WindowConfig {
    fn default() -> Self {
        DaemonConfig::default().window
    }
}

impl WindowConfig {
    /// The streaming recogniser's settings for this window: what `revctld`
    /// runs, and `revctl analyze --live` with it. The hop is the configured
    /// one (the daemon, which decides itself when a hypothesis is due,
    /// replaces it).
    pub fn stream_settings(&self) -> StreamSettings {
        let mut s = StreamSettings {
            window: self.seconds,
            hop: self.hop,
            ..StreamSettings::default()
        };
        s.recognize.smooth = self.smoothing.seconds();
        s.recognize.epsilon = self.epsilon;
        s.recognize.use_velocities = self.velocities;
        s
    }
}

impl std::fmt::Display for Smoothing {
    /// As the file spells it: `auto`, or the width in seconds.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Smoothing::Auto => f.write_str("auto"),
            Smoothing::Seconds(s) => write!(f, "{s}"),
        }
    }
}

/// `window.smoothing`: `"auto"` or a width in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Smoothing {
    /// Chosen from the estimated noise (the batch's rule, within the live
    /// recogniser's largest lag).
    #[default]
    Auto,
    /// A fixed Savitzky–Golay window (s); 0: central differences.
    Seconds(f64),
}

impl Smoothing {
    /// The fixed width, if any (`Settings::smooth`).
    pub fn seconds(self) -> Option<f64> {
        match self {
            Smoothing::Auto => None,
            Smoothing::Seconds(s) => Some(s),
        }
    }
}

impl std::str::FromStr for Smoothing {
    type Err = String;

    /// `auto` or a width in seconds, checked against [`crate::limits::SMOOTH`].
    fn from_str(s: &str) -> Result<Smoothing, String> {
        let s = s.trim();
        if s == "auto" {
            return Ok(Smoothing::Auto);
        }
        let x: f64 = s.parse().map_err(|_| {
            format!(
                "'{s}' is neither \"auto\" nor a number ({})",
                crate::limits::SMOOTH
            )
        })?;
        crate::limits::SMOOTH
            .check(x)
            .map(Smoothing::Seconds)
            .map_err(|e| e.to_string())
    }
}

impl<'de> Deserialize<'de> for Smoothing {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Smoothing, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Smoothing;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"auto\" or a smoothing width in seconds")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Smoothing, E> {
                if v == "auto" {
                    Ok(Smoothing::Auto)
                } else {
                    Err(E::custom(format!(
                        "'{v}' is not \"auto\" (give \"auto\" or a width in seconds)"
                    )))
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Smoothing, E> {
                Ok(Smoothing::Seconds(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Smoothing, E> {
                Ok(Smoothing::Seconds(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Smoothing, E> {
                Ok(Smoothing::Seconds(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[robot]`: the robot and task pool the daemon serves. Absent: the
/// shipped humanoid and its pool (embedded). Paths are relative to the
/// configuration file, or `package://PKG/...` URIs.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// A robot TOML (`*.toml`) or a URDF (a free-flyer root is added).
    pub model: String,
    /// The task pool TOML; default: the shipped humanoid pool.
    pub pool: Option<String>,
    /// The pool contact that holds the free-flyer; default: the pool's first.
    pub contact: Option<String>,
}

/// The whole of `daemon.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Log verbosity.
    pub log_level: LogLevel,
    /// How the daemon waits.
    pub wake: Wake,
    /// Service names.
    pub services: Services,
    /// Capacities.
    pub capacities: Capacities,
    /// The rolling window.
    pub window: WindowConfig,
    /// The robot and pool served; `None`: the shipped ones.
    #[serde(default)]
    pub robot: Option<RobotConfig>,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        DaemonConfig::from_toml(DEFAULT_DAEMON_TOML).expect("shipped config/daemon.toml")
    }
}

impl DaemonConfig {
    /// Parses and checks a configuration; every key is required (start
    /// from the shipped file).
    pub fn from_toml(text: &str) -> Result<DaemonConfig, ConfigError> {
        let c: DaemonConfig = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
        c.check()?;
        Ok(c)
    }

    fn check(&self) -> Result<(), ConfigError> {
        use crate::limits;
        let bad = |key: &'static str, problem: String| Err(ConfigError::Invalid { key, problem });
        if let Err(e) = limits::WINDOW.check(self.window.seconds) {
            return bad("window.seconds", e.to_string());
        }
        if let Err(e) = limits::HOP.check_usize(self.window.hop) {
            return bad("window.hop", e.to_string());
        }
        if let Some(w) = self.window.smoothing.seconds() {
            if let Err(e) = limits::SMOOTH.check(w) {
                return bad("window.smoothing", e.to_string());
            }
        }
        if let Some(eps) = self.window.epsilon {
            if let Err(e) = limits::EPSILON.check(eps) {
                return bad("window.epsilon", e.to_string());
            }
        }
        // Shared memory is sized from these up front: bounded, so that a
        // typo cannot take gigabytes (or leave a huge sparse file behind).
        let c = &self.capacities;
        let caps = [
            (
                "capacities.subscriber_buffer",
                c.subscriber_buffer,
                limits::SUBSCRIBER_BUFFER,
            ),
            ("capacities.history", c.history, limits::HISTORY),
            (
                "capacities.max_publishers",
                c.max_publishers,
                limits::PUBLISHERS,
            ),
            (
                "capacities.max_subscribers",
                c.max_subscribers,
                limits::SUBSCRIBERS,
            ),
            ("capacities.max_clients", c.max_clients, limits::CLIENTS),
        ];
        for (key, v, limit) in caps {
            if let Err(e) = limit.check_usize(v) {
                return bad(key, e.to_string());
            }
        }
        let names = [
            ("services.joint_state", &self.services.joint_state),
            ("services.hypothesis", &self.services.hypothesis),
            ("services.status", &self.services.status),
            ("services.description", &self.services.description),
            ("services.daemon", &self.services.daemon),
        ];
        for (k, (key, v)) in names.iter().enumerate() {
            if v.trim().is_empty() {
                return bad(key, "empty service name".into());
            }
            if let Some((other, _)) = names[..k].iter().find(|(_, o)| o == v) {
                return bad(
                    key,
                    format!(
                        "'{}' is also {other}: each service needs its own name",
                        v.escape_debug()
                    ),
                );
            }
        }
        if let Some(r) = &self.robot {
            let files = [
                ("robot.model", Some(&r.model)),
                ("robot.pool", r.pool.as_ref()),
            ];
            for (key, v) in files {
                if v.is_some_and(|v| v.trim().is_empty()) {
                    return bad(key, "empty path".into());
                }
            }
        }
        Ok(())
    }
}

/// A toml error on one line, with the key it is about: the key on the
/// error's line, prefixed by the enclosing `[table]`.
fn toml_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let message = crate::text::one_line(e.message());
    let Some(span) = e.span() else {
        return ConfigError::Toml {
            key: None,
            message,
            position: None,
        };
    };
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_no = text[..start].matches('\n').count() + 1;
    let column = text[line_start..start].chars().count() + 1;
    let line = text[line_start..].lines().next().unwrap_or("");
    let local = line
        .split_once('=')
        .map(|(k, _)| k.trim().trim_matches('"').to_owned())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    let table = text[..line_start].lines().rev().find_map(|l| {
        let l = l.trim();
        (l.starts_with('[') && !l.starts_with("[["))
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_owned())
    });
    // A table header line itself (`[windw]`) names the key.
    let header = line.trim();
    let key = match (local, table) {
        (Some(k), Some(t)) => Some(format!("{t}.{k}")),
        (Some(k), None) => Some(k),
        (None, _) if header.starts_with('[') => Some(
            header
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_owned(),
        ),
        (None, t) => t,
    };
    ConfigError::Toml {
        key,
        message,
        position: Some((line_no, column)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_config_parses() {
        let c = DaemonConfig::default();
        assert_eq!(c.services.joint_state, "revctl/joint_state");
        assert_eq!(c.wake, Wake::Event);
        assert_eq!(c.window.hop, 1);
        assert_eq!(c.window.seconds, 1.0);
    }

    #[test]
    fn unknown_key_is_named_on_one_line() {
        let text = DEFAULT_DAEMON_TOML.replace("hop = 1", "hop = 1\nhopp = 2");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("hopp"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let text = DEFAULT_DAEMON_TOML.replace("seconds = 1.0", "seconds = \"long\"");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("window.seconds"), "{e}");
        assert!(!e.contains('\n'), "{e}");
        let text = DEFAULT_DAEMON_TOML.replace("wake = \"event\"", "wake = \"sleep\"");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("wake"), "{e}");
    }

    #[test]
    fn robot_table_is_optional_and_checked() {
        assert_eq!(DaemonConfig::default().robot, None);
        let text = format!(
            "{DEFAULT_DAEMON_TOML}\n[robot]\nmodel = \"robots/talos.toml\"\npool = \"pools/talos.toml\"\n"
        );
        let c = DaemonConfig::from_toml(&text).unwrap();
        let r = c.robot.unwrap();
        assert_eq!(r.model, "robots/talos.toml");
        assert_eq!(r.pool.as_deref(), Some("pools/talos.toml"));
        assert_eq!(r.contact, None);
        let text = format!("{DEFAULT_DAEMON_TOML}\n[robot]\nmodel = \"x.urdf\"\nmodle = 1\n");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("robot.modle"), "{e}");
        let text = format!("{DEFAULT_DAEMON_TOML}\n[robot]\nmodel = \" \"\n");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("robot.model"), "{e}");
    }

    #[test]
    fn capacities_and_window_are_bounded() {
        for (from, to, key) in [
            ("history = 1", "history = 1000000000", "capacities.history"),
            (
                "subscriber_buffer = 256",
                "subscriber_buffer = 100000",
                "capacities.subscriber_buffer",
            ),
            ("seconds = 1.0", "seconds = 1e12", "window.seconds"),
            ("seconds = 1.0", "seconds = nan", "window.seconds"),
        ] {
            let text = DEFAULT_DAEMON_TOML.replace(from, to);
            let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
            assert!(e.starts_with(&format!("key '{key}'")), "{e}");
            assert!(e.contains("outside") || e.contains("finite"), "{e}");
        }
    }

    #[test]
    fn smoothing_is_shown_as_the_file_spells_it() {
        assert_eq!(Smoothing::Auto.to_string(), "auto");
        assert_eq!(Smoothing::Seconds(0.05).to_string(), "0.05");
    }

    #[test]
    fn smoothing_and_epsilon_are_optional_parsed_and_bounded() {
        let c = DaemonConfig::default();
        assert_eq!(c.window.smoothing, Smoothing::Auto);
        assert_eq!(c.window.epsilon, None);
        let s = c.window.stream_settings();
        assert_eq!(s.recognize.smooth, None);
        assert_eq!(s.recognize.epsilon, None);
        assert_eq!(s.window, 1.0);
        assert_eq!(s.hop, 1);
        // Without the keys (a configuration written before them): the defaults.
        let old: String = DEFAULT_DAEMON_TOML
            .lines()
            .filter(|l| !l.starts_with("smoothing") && !l.starts_with("epsilon"))
            .collect::<Vec<_>>()
            .join("\n");
        let c = DaemonConfig::from_toml(&old).unwrap();
        assert_eq!(c.window.smoothing, Smoothing::Auto);
        assert_eq!(c.window.epsilon, None);
        let with =
            |extra: &str| DEFAULT_DAEMON_TOML.replace("hop = 1\n", &format!("hop = 1\n{extra}\n"));
        let text = with("epsilon = 0.07").replace("smoothing = \"auto\"", "smoothing = 0.04");
        let c = DaemonConfig::from_toml(&text).unwrap();
        assert_eq!(c.window.smoothing, Smoothing::Seconds(0.04));
        let s = c.window.stream_settings();
        assert_eq!(s.recognize.smooth, Some(0.04));
        assert_eq!(s.recognize.epsilon, Some(0.07));
        let c =
            DaemonConfig::from_toml(&text.replace("smoothing = 0.04", "smoothing = 0")).unwrap();
        assert_eq!(c.window.smoothing, Smoothing::Seconds(0.0));
        for (text, key) in [
            (
                text.replace("smoothing = 0.04", "smoothing = 11.0"),
                "window.smoothing",
            ),
            (
                text.replace("smoothing = 0.04", "smoothing = -1"),
                "window.smoothing",
            ),
            (
                text.replace("smoothing = 0.04", "smoothing = nan"),
                "window.smoothing",
            ),
            (
                text.replace("smoothing = 0.04", "smoothing = \"fast\""),
                "window.smoothing",
            ),
            (
                text.replace("smoothing = 0.04", "smoothing = true"),
                "window.smoothing",
            ),
            (
                text.replace("epsilon = 0.07", "epsilon = -0.5"),
                "window.epsilon",
            ),
            (
                text.replace("epsilon = 0.07", "epsilon = 1e9"),
                "window.epsilon",
            ),
            (
                text.replace("epsilon = 0.07", "epsilon = \"auto\""),
                "window.epsilon",
            ),
        ] {
            let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
            assert!(e.contains(&format!("key '{key}'")), "{e}");
            assert!(!e.contains('\n'), "{e}");
        }
        assert_eq!("auto".parse::<Smoothing>(), Ok(Smoothing::Auto));
        assert_eq!("0.05".parse::<Smoothing>(), Ok(Smoothing::Seconds(0.05)));
        assert!("inf"
            .parse::<Smoothing>()
            .unwrap_err()
            .contains("[0, 10] s"));
        assert!("x".parse::<Smoothing>().unwrap_err().contains("auto"));
    }

    #[test]
    fn two_services_with_one_name_are_refused() {
        let text = DEFAULT_DAEMON_TOML.replace(
            "status = \"revctl/status\"",
            "status = \"revctl/joint_state\"",
        );
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert_eq!(
            e,
            "key 'services.status': 'revctl/joint_state' is also services.joint_state: each service needs its own name"
        );
        // a name with a line break (found by tests/fuzz.rs) is shown escaped, on one line
        let text = DEFAULT_DAEMON_TOML
            .replace(
                "joint_state = \"revctl/joint_state\"",
                "joint_state = \"multi\\nline\"",
            )
            .replace("status = \"revctl/status\"", "status = \"multi\\nline\"");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert_eq!(
            e,
            "key 'services.status': 'multi\\nline' is also services.joint_state: each service needs its own name"
        );
    }

    #[test]
    fn invalid_values_are_refused() {
        let text = DEFAULT_DAEMON_TOML.replace("hop = 1", "hop = 0");
        let e = DaemonConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("window.hop"), "{e}");
    }
}
