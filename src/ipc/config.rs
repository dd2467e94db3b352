//! Which `daemon.toml` is in force: the one given, else the file named by
//! `REVCTL_CONFIG`, else the embedded `config/daemon.toml`. Every process
//! on the same services must read the same one.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::config::DaemonConfig;

/// Environment variable naming the daemon configuration for the clients.
pub const CONFIG_ENV: &str = "REVCTL_CONFIG";

/// The configuration file in force: `path`, else the file named by
/// `REVCTL_CONFIG`; `None`: the embedded one.
pub fn config_file(path: Option<&Path>) -> Option<PathBuf> {
    path.map(Path::to_path_buf)
        .or_else(|| std::env::var_os(CONFIG_ENV).map(PathBuf::from))
}

/// The configuration: `path`, else the file named by `REVCTL_CONFIG`, else
/// the embedded `config/daemon.toml`. Returns it with where it came from.
pub fn load_config(path: Option<&Path>) -> Result<(DaemonConfig, String)> {
    match config_file(path) {
        None => Ok((
            DaemonConfig::default(),
            "built-in config/daemon.toml".into(),
        )),
        Some(p) => {
            let text = std::fs::read_to_string(&p)
                .with_context(|| format!("file {}: cannot read", p.display()))?;
            let c =
                DaemonConfig::from_toml(&text).with_context(|| format!("file {}", p.display()))?;
            Ok((c, format!("file {}", p.display())))
        }
    }
}
