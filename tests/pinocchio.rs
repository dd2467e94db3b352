//! Cross-check of `revctl model --json` against Pinocchio, the reference
//! rigid-body library: `scripts/pinocchio_check.py` on 50 random
//! configurations per robot (placements, frame Jacobians, CoM, CoM Jacobian,
//! mass; tolerance 1e-9).
//!
//! Python: `$REVCTL_PYTHON` (set by scripts/test.sh), otherwise this test
//! runs `scripts/setup-venv.sh` itself (network to PyPI on first run), so a
//! plain `cargo test` works too.

use std::path::Path;
use std::process::Command;

mod venv_support;

use venv_support::{python, ROOT};

fn check(robot: &str) {
    let python = python();
    let revctl = env!("CARGO_BIN_EXE_revctl");
    let out = Command::new(python)
        .arg(Path::new(ROOT).join("scripts/pinocchio_check.py"))
        .arg(revctl)
        .args(["--trials", "50", "--robot", robot])
        .current_dir(ROOT)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python.display()));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    eprintln!("{stderr}");
    assert!(
        out.status.success(),
        "pinocchio_check.py --robot {robot} failed ({}):\n{stdout}\n{stderr}",
        out.status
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
