//! The Python reference venv (scripts/setup-venv.sh: Pinocchio,
//! example-robot-data, iceoryx2's Python bindings), shared by the tests that
//! need it: `$REVCTL_PYTHON` (set by scripts/test.sh), otherwise the test
//! runs `scripts/setup-venv.sh` itself (network to PyPI on first run), so a
//! plain `cargo test` works too.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The reference venv's Python, set up at most once per test binary (the
/// tests run in parallel and must not both create the venv).
pub fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| {
        if let Some(p) = std::env::var_os("REVCTL_PYTHON").filter(|p| !p.is_empty()) {
            return PathBuf::from(p);
        }
        let script = Path::new(ROOT).join("scripts/setup-venv.sh");
        let out = Command::new("bash")
            .arg(&script)
            .current_dir(ROOT)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", script.display()));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success(),
            "{} failed ({}):\n{stderr}",
            script.display(),
            out.status
        );
        eprint!("{stderr}");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let venv = stdout
            .lines()
            .last()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .unwrap_or_else(|| panic!("{} printed no venv path", script.display()));
        Path::new(venv).join("bin/python")
    })
}

/// The directory holding the `example-robot-data` package in the venv (its
/// `cmeel.prefix/share`): what `ROS_PACKAGE_PATH` points at for the shipped
/// Talos and G1 configurations.
pub fn example_robot_data() -> &'static Path {
    static SHARE: OnceLock<PathBuf> = OnceLock::new();
    SHARE.get_or_init(|| {
        let out = Command::new(python())
            .args([
                "-c",
                "import os, sys; print(next(os.path.join(p, 'cmeel.prefix', 'share') for p in sys.path if os.path.isdir(os.path.join(p, 'cmeel.prefix', 'share', 'example-robot-data'))))",
            ])
            .output()
            .expect("run the venv's python");
        assert!(
            out.status.success(),
            "no example-robot-data in the venv: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
    })
}
