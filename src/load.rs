//! Reading the files the commands take, with the file named in every error;
//! where a file names another (a robot TOML its URDF and SRDF, a scenario
//! its robot and pool, `daemon.toml` its `[robot]`), [`resolve`] finds it.
//! Used by `revctl` and `revctld` (behind the `cli` feature: the engine
//! itself reads no file).

use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::config::DaemonConfig;
use crate::description::{Description, DescriptionError};
use crate::model::MAX_URDF_BYTES;
use crate::robot::Robot;
use crate::task::Pool;
use anyhow::{Context, Result};

/// Searched first for `package://PKG/...`: directories holding packages
/// (crawled as rospack does) or packages themselves, `:`-separated.
pub const ROS_PACKAGE_PATH: &str = "ROS_PACKAGE_PATH";
/// Searched next: install prefixes whose `share/PKG` is the package (ament).
pub const AMENT_PREFIX_PATH: &str = "AMENT_PREFIX_PATH";
/// How deep a `ROS_PACKAGE_PATH` entry is crawled for packages.
const CRAWL_DEPTH: usize = 6;

/// Reads a text file, naming it on failure.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("file {}: cannot read", path.display()))
}

/// Reads a URDF file, refusing one longer than the URDF reader takes
/// without reading more of it (a huge file, or a device that never ends).
fn read_urdf(path: &Path) -> Result<String> {
    let cannot = || format!("file {}: cannot read", path.display());
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_URDF_BYTES as u64 + 1).read_to_end(&mut bytes))
        .with_context(cannot)?;
    anyhow::ensure!(
        bytes.len() <= MAX_URDF_BYTES,
        "file {}: larger than the URDF limit of {MAX_URDF_BYTES} bytes",
        path.display()
    );
    String::from_utf8(bytes).with_context(cannot)
}

/// Where a file reference of a configuration file points: `package://PKG/REL`
/// is `REL` inside package `PKG`, found as ROS finds it (the entries of
/// `ROS_PACKAGE_PATH` — a package itself, a directory `PKG` in it, or a
/// package named `PKG` below it, by directory name or `package.xml`
/// `<name>` — then `share/PKG` of each `AMENT_PREFIX_PATH` prefix);
/// `file:///abs` is that path; anything else is a path relative to `base`
/// (the directory of the file that names it), or absolute.
pub fn resolve(base: &Path, reference: &str) -> Result<PathBuf> {
    if let Some(rest) = reference.strip_prefix("package://") {
        let (package, rel) = rest.split_once('/').unwrap_or((rest, ""));
        anyhow::ensure!(!package.is_empty(), "'{reference}': no package name");
        let ros = std::env::var_os(ROS_PACKAGE_PATH);
        let ament = std::env::var_os(AMENT_PREFIX_PATH);
        let dir = find_package(package, ros.as_ref(), ament.as_ref()).with_context(|| {
            let show = |v: &Option<OsString>| match v {
                Some(v) if !v.is_empty() => format!("'{}'", v.to_string_lossy()),
                _ => "unset".to_owned(),
            };
            format!(
                "'{reference}': package '{package}' found nowhere (ROS_PACKAGE_PATH {}, AMENT_PREFIX_PATH {}; point ROS_PACKAGE_PATH at the directory that holds it)",
                show(&ros),
                show(&ament)
            )
        })?;
        return Ok(dir.join(rel));
    }
    if let Some(abs) = reference.strip_prefix("file://") {
        return Ok(PathBuf::from(abs));
    }
    Ok(base.join(reference))
}

/// A path given on the command line, which may be a `package://` URI.
pub fn cli_path(path: &Path) -> Result<PathBuf> {
    match path.to_str() {
        Some(s) if s.starts_with("package://") || s.starts_with("file://") => {
            resolve(Path::new(""), s)
        }
        _ => Ok(path.to_path_buf()),
    }
}

/// The directory of package `package`, searching `ros` (ROS_PACKAGE_PATH)
/// then `ament` (AMENT_PREFIX_PATH).
pub fn find_package(
    package: &str,
    ros: Option<&OsString>,
    ament: Option<&OsString>,
) -> Option<PathBuf> {
    let entries = |v: Option<&OsString>| -> Vec<PathBuf> {
        v.map(|v| {
            std::env::split_paths(v)
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        })
        .unwrap_or_default()
    };
    for entry in entries(ros) {
        if let Some(d) = crawl(&entry, package, 0) {
            return Some(d);
        }
    }
    entries(ament)
        .into_iter()
        .map(|prefix| prefix.join("share").join(package))
        .find(|d| d.is_dir())
}

/// The `<name>` of a package.xml.
fn package_xml_name(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("package.xml")).ok()?;
    let start = text.find("<name>")? + "<name>".len();
    let end = start + text[start..].find("</name>")?;
    Some(text[start..end].trim().to_owned())
}

/// Package `package` at or below `dir`, as rospack crawls: a directory with
/// a package.xml is a package (not searched further); ignore markers stop
/// the crawl. A directory named `package` is taken even without a
/// package.xml, as Pinocchio's package directories are.
fn crawl(dir: &Path, package: &str, depth: usize) -> Option<PathBuf> {
    if !dir.is_dir() {
        return None;
    }
    let is_package = dir.join("package.xml").is_file();
    if is_package
        && (dir.file_name().is_some_and(|n| n == package)
            || package_xml_name(dir).is_some_and(|n| n == package))
    {
        return Some(dir.to_path_buf());
    }
    let direct = dir.join(package);
    if direct.is_dir() {
        return Some(direct);
    }
    let ignored = ["CATKIN_IGNORE", "AMENT_IGNORE", "COLCON_IGNORE"]
        .iter()
        .any(|m| dir.join(m).exists());
    if is_package || ignored || depth >= CRAWL_DEPTH {
        return None;
    }
    let mut subs: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| e.path())
        .collect();
    subs.sort();
    subs.iter().find_map(|s| crawl(s, package, depth + 1))
}

/// The robot of `--robot` (a URDF or a robot TOML, a path or a
/// `package://` URI), or the shipped humanoid.
pub fn robot(path: Option<&Path>, fixed_base: bool) -> Result<Robot> {
    match path {
        None => Ok(Robot::hrp2()),
        Some(p) => robot_file(&cli_path(p)?, fixed_base),
    }
}

/// A robot TOML (with the URDF and SRDF it names, resolved relative to it)
/// or a URDF (free-flyer unless `fixed_base`).
pub fn robot_file(path: &Path, fixed_base: bool) -> Result<Robot> {
    let ctx = || format!("file {}", path.display());
    if path.extension().is_some_and(|e| e == "toml") {
        let text = read_text(path)?;
        let desc = Robot::parse_toml(&text).with_context(ctx)?;
        let base = path.parent().unwrap_or(Path::new("."));
        let named = |key: &str, reference: &str, read: fn(&Path) -> Result<String>| {
            resolve(base, reference)
                .and_then(|p| read(&p))
                .with_context(|| format!("file {}, key '{key}'", path.display()))
        };
        let urdf = named("urdf", &desc.urdf, read_urdf)?;
        let srdf = desc
            .srdf
            .as_deref()
            .map(|s| named("srdf", s, read_text))
            .transpose()?;
        Robot::from_description(&text, &urdf, srdf.as_deref()).with_context(ctx)
    } else {
        let text = read_urdf(path)?;
        Robot::from_urdf(&text, !fixed_base).with_context(ctx)
    }
}

/// A scenario file with its robot and pool (the scenario's own, relative to
/// it, or the shipped ones), every `final_of` target resolved.
pub struct LoadedScenario {
    /// The scenario's robot.
    pub robot: Robot,
    /// The scenario's pool.
    pub pool: Pool,
    /// The scenario, its targets resolved.
    pub scenario: crate::sot::Scenario,
}

/// The robot named by a reference relative to `base`, or the shipped one.
pub fn robot_rel(base: &Path, rel: Option<&str>) -> Result<Robot> {
    match rel {
        None => Ok(Robot::hrp2()),
        Some(r) => robot_file(&resolve(base, r)?, false),
    }
}

/// The pool at `path` (a path or a `package://` URI), or the shipped
/// humanoid pool.
pub fn pool(path: Option<&Path>, model: &crate::model::Model) -> Result<Pool> {
    match path {
        None => Pool::humanoid(model).context("shipped pool"),
        Some(p) => pool_file(&cli_path(p)?, model),
    }
}

/// A pool file checked against a model.
pub fn pool_file(path: &Path, model: &crate::model::Model) -> Result<Pool> {
    let text = read_text(path)?;
    Pool::from_toml(&text, model).with_context(|| format!("file {}", path.display()))
}

/// What the daemon serves: the robot and pool of `daemon.toml`'s `[robot]`
/// (the shipped ones without it), with the pool's chosen contact first, and
/// their description for the wire.
pub struct Served {
    /// The robot.
    pub robot: Robot,
    /// The pool, its chosen contact first.
    pub pool: Pool,
    /// Robot and pool by name, for the description service.
    pub description: Description,
    /// Where they came from, for the log.
    pub origin: String,
}

/// The robot and pool of a daemon configuration read from `config_file`
/// (`None`: the built-in configuration); errors name the file and the key.
pub fn served(cfg: &DaemonConfig, config_file: Option<&Path>) -> Result<Served> {
    let file = config_file.map_or("built-in config/daemon.toml".to_owned(), |p| {
        format!("file {}", p.display())
    });
    let at = |key: &str| format!("{file}, key '{key}'");
    let (robot, mut pool, origin) = match &cfg.robot {
        None => {
            let robot = Robot::hrp2();
            let pool = Pool::humanoid(&robot.model).context("shipped pool")?;
            (robot, pool, "the shipped robot and pool".to_owned())
        }
        Some(r) => {
            let base = config_file.and_then(Path::parent).unwrap_or(Path::new(""));
            let model_path = resolve(base, &r.model).with_context(|| at("robot.model"))?;
            let robot = robot_file(&model_path, false).with_context(|| at("robot.model"))?;
            let (pool, pool_origin) = match &r.pool {
                None => (
                    Pool::humanoid(&robot.model)
                        .context("the shipped humanoid pool (no robot.pool given)")
                        .with_context(|| at("robot.pool"))?,
                    "the shipped pool".to_owned(),
                ),
                Some(p) => {
                    let path = resolve(base, p).with_context(|| at("robot.pool"))?;
                    let pool = pool_file(&path, &robot.model).with_context(|| at("robot.pool"))?;
                    (pool, path.display().to_string())
                }
            };
            (
                robot,
                pool,
                format!("{} and {pool_origin}", model_path.display()),
            )
        }
    };
    // A robot too large for the wire would have every sample rejected.
    crate::msg::check_capacity(&robot.model).with_context(|| at("robot.model"))?;
    if let Some(c) = cfg.robot.as_ref().and_then(|r| r.contact.as_deref()) {
        pool.use_contact(c).with_context(|| at("robot.contact"))?;
    }
    let description = Description::new(&robot.model, &pool).map_err(|e| {
        let key = match &e {
            DescriptionError::TooManyTasks { .. } => "robot.pool",
            DescriptionError::NameTooLong { what, .. }
                if what.starts_with("task") || *what == "pool name" =>
            {
                "robot.pool"
            }
            _ => "robot.model",
        };
        anyhow::Error::new(e).context(at(key))
    })?;
    Ok(Served {
        robot,
        pool,
        description,
        origin,
    })
}

/// A file named by a scenario (`final_of`), for the engine's resolver.
fn read_named(base: &Path, rel: &str) -> std::result::Result<String, String> {
    let path = resolve(base, rel).map_err(|e| format!("{e:#}"))?;
    std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The robot and pool that a scenario or sequence file names (its `robot`
/// and `pool` keys, relative to it), or the shipped ones.
fn named_robot_and_pool(
    path: &Path,
    robot: Option<&str>,
    pool: Option<&str>,
) -> Result<(Robot, Pool)> {
    let base = path.parent().unwrap_or(Path::new("."));
    let at = |key: &str| format!("file {}, key '{key}'", path.display());
    let robot = robot_rel(base, robot).with_context(|| at("robot"))?;
    let pool = match pool {
        None => Pool::humanoid(&robot.model).context("shipped pool")?,
        Some(p) => resolve(base, p)
            .and_then(|p| pool_file(&p, &robot.model))
            .with_context(|| at("pool"))?,
    };
    Ok((robot, pool))
}

/// Loads and resolves a scenario file.
pub fn scenario(path: &Path) -> Result<LoadedScenario> {
    let text = read_text(path)?;
    let ctx = || format!("file {}", path.display());
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let (robot_path, pool_path) = crate::sot::Scenario::paths(&text).with_context(ctx)?;
    let (robot, pool) = named_robot_and_pool(path, robot_path.as_deref(), pool_path.as_deref())?;
    let mut scenario = crate::sot::Scenario::from_toml(&text, &pool).with_context(ctx)?;
    let mut read = |rel: &str| read_named(&base, rel);
    crate::sot::resolve_targets(&robot, &pool, &mut scenario, &mut read).with_context(ctx)?;
    Ok(LoadedScenario {
        robot,
        pool,
        scenario,
    })
}

/// A sequence file (phases adding and removing tasks) with its robot and
/// pool, every `final_of` target resolved.
pub fn sequence(path: &Path) -> Result<(Robot, Pool, crate::sot::Sequence)> {
    let text = read_text(path)?;
    let ctx = || format!("file {}", path.display());
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let (robot_path, pool_path) = crate::sot::Sequence::paths(&text).with_context(ctx)?;
    let (robot, pool) = named_robot_and_pool(path, robot_path.as_deref(), pool_path.as_deref())?;
    let mut seq = crate::sot::Sequence::from_toml(&text, &pool).with_context(ctx)?;
    let mut read = |rel: &str| read_named(&base, rel);
    crate::sot::resolve_sequence_targets(&robot, &pool, &mut seq, &mut read).with_context(ctx)?;
    Ok((robot, pool, seq))
}
