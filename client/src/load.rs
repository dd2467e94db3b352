//! Reading the files the commands take, with the file named in every error.

use std::io::Read;
use std::path::Path;

use anyhow::{Context, Result};
use revctl::model::MAX_URDF_BYTES;
use revctl::robot::Robot;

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

/// The robot of `--robot` (a URDF or a robot TOML), or the shipped humanoid.
pub fn robot(path: Option<&Path>, fixed_base: bool) -> Result<Robot> {
    let Some(path) = path else {
        return Ok(Robot::hrp2());
    };
    let ctx = || format!("file {}", path.display());
    if path.extension().is_some_and(|e| e == "toml") {
        let text = read_text(path)?;
        let desc = Robot::parse_toml(&text).with_context(ctx)?;
        let urdf_path = path.parent().unwrap_or(Path::new(".")).join(&desc.urdf);
        let urdf = read_urdf(&urdf_path)?;
        Robot::from_toml_and_urdf(&text, &urdf).with_context(ctx)
    } else {
        let text = read_urdf(path)?;
        Robot::from_urdf(&text, !fixed_base).with_context(ctx)
    }
}

/// A JSON array of numbers from a file or `-` (stdin).
pub fn vector(source: &str) -> Result<Vec<f64>> {
    let (name, text) = if source == "-" {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin(), &mut s)
            .context("stdin: cannot read")?;
        ("stdin".to_owned(), s)
    } else {
        (format!("file {source}"), read_text(Path::new(source))?)
    };
    let values: Vec<serde_json::Value> =
        serde_json::from_str(&text).with_context(|| format!("{name}: not a JSON array"))?;
    values
        .iter()
        .enumerate()
        .map(|(i, v)| match v {
            serde_json::Value::Number(n) => n.as_f64().context("not representable"),
            serde_json::Value::String(s) if s.eq_ignore_ascii_case("nan") => Ok(f64::NAN),
            serde_json::Value::Null => Ok(f64::NAN),
            _ => anyhow::bail!("{name}: element {i} is not a number ({v})"),
        })
        .collect()
}

/// A scenario file with its robot and pool (the scenario's own, relative to
/// it, or the shipped ones), every `final_of` target resolved.
pub struct LoadedScenario {
    pub robot: Robot,
    pub pool: revctl::task::Pool,
    pub scenario: revctl::sot::Scenario,
}

/// The robot named by a path relative to `base`, or the shipped one.
pub fn robot_rel(base: &Path, rel: Option<&str>) -> Result<Robot> {
    match rel {
        None => Ok(Robot::hrp2()),
        Some(r) => robot(Some(&base.join(r)), false),
    }
}

/// The pool at `path`, or the shipped humanoid pool.
pub fn pool(path: Option<&Path>, model: &revctl::model::Model) -> Result<revctl::task::Pool> {
    match path {
        None => revctl::task::Pool::humanoid(model).context("shipped pool"),
        Some(p) => {
            let text = read_text(p)?;
            revctl::task::Pool::from_toml(&text, model)
                .with_context(|| format!("file {}", p.display()))
        }
    }
}

/// Loads and resolves a scenario file.
pub fn scenario(path: &Path) -> Result<LoadedScenario> {
    let text = read_text(path)?;
    let ctx = || format!("file {}", path.display());
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let (robot_path, pool_path) = revctl::sot::Scenario::header(&text).with_context(ctx)?;
    let robot = robot_rel(&base, robot_path.as_deref())?;
    let pool = pool(pool_path.map(|p| base.join(p)).as_deref(), &robot.model)?;
    let mut scenario = revctl::sot::Scenario::from_toml(&text, &pool).with_context(ctx)?;
    let mut read = |rel: &str| -> std::result::Result<String, String> {
        std::fs::read_to_string(base.join(rel))
            .map_err(|e| format!("cannot read {}: {e}", base.join(rel).display()))
    };
    revctl::sot::resolve_targets(&robot, &pool, &mut scenario, &mut read).with_context(ctx)?;
    Ok(LoadedScenario {
        robot,
        pool,
        scenario,
    })
}

/// A sequence file (phases adding and removing tasks) with its robot and
/// pool, every `final_of` target resolved.
pub fn sequence(path: &Path) -> Result<(Robot, revctl::task::Pool, revctl::sot::Sequence)> {
    let text = read_text(path)?;
    let ctx = || format!("file {}", path.display());
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let (robot_path, pool_path) = revctl::sot::Sequence::header(&text).with_context(ctx)?;
    let robot = robot_rel(&base, robot_path.as_deref())?;
    let pool = pool(pool_path.map(|p| base.join(p)).as_deref(), &robot.model)?;
    let mut seq = revctl::sot::Sequence::from_toml(&text, &pool).with_context(ctx)?;
    let mut read = |rel: &str| -> std::result::Result<String, String> {
        std::fs::read_to_string(base.join(rel))
            .map_err(|e| format!("cannot read {}: {e}", base.join(rel).display()))
    };
    revctl::sot::resolve_sequence_targets(&robot, &pool, &mut seq, &mut read).with_context(ctx)?;
    Ok((robot, pool, seq))
}
