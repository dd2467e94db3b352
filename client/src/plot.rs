//! SVG figures of an analysis (placeholder until plotting lands).

use std::path::Path;

use anyhow::Result;
use revctl::recognize::Recognition;

pub fn write(_dir: &Path, _r: &Recognition) -> Result<()> {
    anyhow::bail!("--plot is not implemented yet")
}
