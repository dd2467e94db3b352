//! The C example controller's revctl part (examples/c/recording.h, against
//! daemon/include/revctl_msg.h): compiled with `cc -std=c11 -Wall -Wextra
//! -Werror`, run on `revctld --print-layout` and on a recording whose columns
//! are shuffled, it must fill in the JointStates the Rust side would send.
//! (examples/c/controller.c itself needs iceoryx2's C bindings, which this
//! repository cannot build: examples/c/README.md.)
#![cfg(feature = "cli")]

mod stream_support;

use std::path::Path;
use std::process::Command;

use stream_support::{Env, REVCTL, REVCTLD};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

const DRIVER: &str = r#"
#include "recording.h"
int main(int argc, char **argv) {
    revctl_layout l;
    revctl_recording r;
    revctl_JointState js;
    double t;
    int more;
    if (argc != 3 || revctl_read_layout(argv[1], &l) != 0 || revctl_recording_open(argv[2], &l, &r) != 0) return 2;
    printf("nq %u hash %llu\n", l.nq, (unsigned long long)l.hash);
    while ((more = revctl_recording_next(&r, &l, &t, &js)) == 1) {
        printf("%.17g", t);
        for (uint32_t i = 0; i < js.nq; ++i) printf(" %.17g", js.q[i]);
        printf(" %llu\n", (unsigned long long)js.layout_hash);
    }
    return more == 0 ? 0 : 3;
}
"#;

#[test]
fn recording_h_fills_the_joint_states_the_daemon_expects() {
    let env = Env::new("c-example", |t| t);
    let exe = env.dir.join("driver");
    let src = env.dir.join("driver.c");
    std::fs::write(&src, DRIVER).unwrap();
    let out = Command::new("cc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&exe)
        .arg(&src)
        .arg("-I")
        .arg(Path::new(ROOT).join("examples/c"))
        .arg("-I")
        .arg(Path::new(ROOT).join("daemon/include"))
        .output()
        .expect("a C compiler `cc` on PATH");
    assert!(
        out.status.success(),
        "cc: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let layout = env.dir.join("layout.txt");
    let out = env.command(REVCTLD).arg("--print-layout").output().unwrap();
    assert!(out.status.success());
    std::fs::write(&layout, &out.stdout).unwrap();
    let csv = env.dir.join("2a.csv");
    let out = env
        .command(REVCTL)
        .args([
            "simulate",
            "-q",
            "--velocities",
            "--duration",
            "0.5",
            "--scenario",
        ])
        .arg(Path::new(ROOT).join("config/scenarios/2a.toml"))
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success());
    // Columns reversed (t kept first): the mapping goes by name.
    let text = std::fs::read_to_string(&csv).unwrap();
    let shuffled: String = text
        .lines()
        .map(|l| {
            if l.starts_with('#') {
                return format!("{l}\n");
            }
            let mut cells: Vec<&str> = l.split(',').collect();
            cells[1..].reverse();
            format!("{}\n", cells.join(","))
        })
        .collect();
    std::fs::write(&csv, shuffled).unwrap();

    let out = Command::new(&exe).arg(&layout).arg(&csv).output().unwrap();
    assert!(
        out.status.success(),
        "driver: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let robot = revctl::robot::Robot::hrp2();
    let hash = revctl::msg::layout_hash(&robot.model);
    let rec = revctl::recording::Recording::parse(&text).unwrap();
    let traj = rec.trajectory(&robot.model).unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    let mut lines = stdout.lines();
    assert_eq!(
        lines.next().unwrap(),
        format!("nq {} hash {hash}", robot.model.nq)
    );
    let mut n = 0;
    for (line, (t, q)) in lines.zip(traj.times.iter().zip(&traj.q)) {
        let v: Vec<&str> = line.split(' ').collect();
        assert_eq!(v.len(), 1 + q.len() + 1, "{line}");
        assert_eq!(v[0].parse::<f64>().unwrap(), *t);
        for (k, (c, r)) in v[1..=q.len()].iter().zip(q).enumerate() {
            let c: f64 = c.parse().unwrap();
            // The recording's text, read by strtod and by Rust: the same
            // number (the quaternion, normalised by Rust, within 1e-12).
            assert!(
                (c - r).abs() <= 1e-12,
                "sample {n}, coordinate {k}: {c} vs {r}"
            );
        }
        assert_eq!(v[q.len() + 1], hash.to_string());
        n += 1;
    }
    assert_eq!(n, traj.q.len());
}
