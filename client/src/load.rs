//! Reading the files the commands take, with the file named in every error.

use std::path::Path;

use anyhow::{Context, Result};
use revctl::robot::Robot;

/// Reads a text file, naming it on failure.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("file {}: cannot read", path.display()))
}

/// The robot of `--robot` (a URDF or a robot TOML), or the shipped humanoid.
pub fn robot(path: Option<&Path>, fixed_base: bool) -> Result<Robot> {
    let Some(path) = path else {
        return Ok(Robot::hrp2());
    };
    let text = read_text(path)?;
    let ctx = || format!("file {}", path.display());
    if path.extension().is_some_and(|e| e == "toml") {
        let desc = Robot::parse_toml(&text).with_context(ctx)?;
        let urdf_path = path.parent().unwrap_or(Path::new(".")).join(&desc.urdf);
        let urdf = read_text(&urdf_path)?;
        Robot::from_toml_and_urdf(&text, &urdf).with_context(ctx)
    } else {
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
