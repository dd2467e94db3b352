//! Cross-check of `revctl model --json` against Pinocchio, the reference
//! rigid-body library: `scripts/pinocchio_check.py` on 50 random
//! configurations per robot (placements, frame Jacobians, CoM, CoM Jacobian,
//! mass; tolerance 1e-9).
//!
//! Python: `$REVCTL_PYTHON` (set by scripts/test.sh), otherwise this test
//! runs `scripts/setup-venv.sh` itself (network to PyPI on first run), so a
//! plain `cargo test` works too.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The reference venv's Python, set up at most once per test binary (the
/// tests run in parallel and must not both create the venv).
fn python() -> &'static Path {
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

/// Runs `scripts/SCRIPT REVCTL ARGS...` with the reference venv's Python,
/// echoing its output; its exit status and stdout.
fn run_script(script: &str, args: &[&str]) -> (std::process::ExitStatus, String) {
    let python = python();
    let out = Command::new(python)
        .arg(Path::new(ROOT).join("scripts").join(script))
        .arg(env!("CARGO_BIN_EXE_revctl"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python.display()));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{stdout}");
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    (out.status, stdout)
}

fn check(robot: &str) {
    let (status, stdout) = run_script("pinocchio_check.py", &["--trials", "50", "--robot", robot]);
    assert!(
        status.success(),
        "pinocchio_check.py --robot {robot} failed ({status}):\n{stdout}"
    );
    assert!(
        stdout.contains(&format!("{robot}: 50 configurations")) && stdout.contains("-> OK"),
        "unexpected output of pinocchio_check.py --robot {robot}:\n{stdout}"
    );
}

#[test]
fn hrp2_matches_pinocchio() {
    check("hrp2");
}

#[test]
fn talos_matches_pinocchio() {
    check("talos");
}

/// Every URDF of example-robot-data that Pinocchio loads with a free-flyer
/// root also loads in revctl and matches it to 1e-9 (issue 12):
/// `scripts/pinocchio_robots.py`, 3 random configurations per file, every
/// uniquely named body frame, the CoM and its Jacobian.
#[test]
fn every_example_robot_data_urdf_matches_pinocchio() {
    let (status, stdout) = run_script("pinocchio_robots.py", &[]);
    let summary = stdout.lines().last().unwrap_or_default();
    let counts = summary
        .strip_prefix("example-robot-data: ")
        .and_then(|s| s.split_once(" URDFs match"))
        .and_then(|(n, _)| n.split_once('/'))
        .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)));
    let Some((matched, total)) = counts else {
        panic!("unexpected output of pinocchio_robots.py:\n{stdout}");
    };
    assert!(
        status.success() && matched == total && total > 0,
        "pinocchio_robots.py ({status}): {summary}"
    );
}
