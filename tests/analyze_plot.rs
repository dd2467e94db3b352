//! `revctl analyze FILE --plot DIR` end to end: a simulated motion 2.b is
//! analysed and DIR must hold the norm figure, one fit and one residue
//! figure per iteration, all valid SVG naming their tasks, and an
//! `index.html` embedding every one of them; an unusable DIR is a one-line
//! error naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use serde_json::Value;

fn revctl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_revctl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("revctl runs")
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("analyze_plot_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Motion 2.b, simulated once for all tests of this file (slow in debug).
fn motion_2b() -> &'static Path {
    static CSV: OnceLock<PathBuf> = OnceLock::new();
    CSV.get_or_init(|| {
        let csv = scratch("motion").join("2b.csv");
        ok(&revctl(&[
            "simulate",
            "--scenario",
            "config/scenarios/2b.toml",
            "--out",
            csv.to_str().unwrap(),
        ]));
        csv
    })
}

fn read_svg(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let head = text.trim_start();
    assert!(
        head.starts_with("<svg") || head.starts_with("<?xml"),
        "{} does not start as SVG: {:?}",
        path.display(),
        &head[..head.len().min(80)]
    );
    assert!(
        text.trim_end().ends_with("</svg>"),
        "{} is not a complete SVG",
        path.display()
    );
    text
}

#[test]
fn plot_writes_svg_figures_and_an_index() {
    let dir = scratch("ok");
    let csv = motion_2b();
    let plots = dir.join("plots"); // does not exist yet: created
    let out = revctl(&[
        "analyze",
        csv.to_str().unwrap(),
        "--plot",
        plots.to_str().unwrap(),
        "--json",
    ]);
    ok(&out);
    // --plot leaves stdout to the JSON.
    let v: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let detected: Vec<&str> = v["detected"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    let steps = v["steps"].as_array().unwrap();
    assert!(!steps.is_empty());
    let mut detected_sorted = detected.clone();
    detected_sorted.sort();
    assert_eq!(
        detected_sorted,
        ["com", "left_grab", "right_grab", "twofeet"],
        "motion 2.b"
    );

    // Fig. 6/15: the file name, every detected task, the threshold.
    let norm = read_svg(&plots.join("norm.svg"));
    assert!(norm.contains("2b.csv"), "norm.svg names the file");
    for t in &detected {
        assert!(norm.contains(t), "norm.svg names {t}");
    }
    assert!(norm.contains("initial"));
    assert!(norm.contains("ε"), "norm.svg shows the stop threshold");

    let mut expected = vec!["norm.svg".to_string()];
    for (i, s) in steps.iter().enumerate() {
        let k = i + 1;
        let task = s["task"].as_str().unwrap();
        // Fig. 7/9: observed vs fitted of the selected task.
        let name = format!("fit_{k}_{task}.svg");
        let fit = read_svg(&plots.join(&name));
        assert!(fit.contains(task), "{name} names its task");
        assert!(
            fit.contains("observed") && fit.contains("fitted"),
            "{name} legend"
        );
        assert!(fit.contains("time (s)"), "{name} x axis");
        expected.push(name);
        // Residues of all candidates, the selected one marked.
        let name = format!("residues_{k}.svg");
        let res = read_svg(&plots.join(&name));
        for c in s["candidates"].as_array().unwrap() {
            let t = c["task"].as_str().unwrap();
            assert!(res.contains(t), "{name} names candidate {t}");
            if c["residue"].is_null() {
                assert!(res.contains("skipped"), "{name} marks {t} skipped");
            }
        }
        assert!(res.contains("selected"), "{name} marks the selected task");
        expected.push(name);
    }

    // Exactly these SVGs, and index.html embeds each one.
    let mut written: Vec<String> = std::fs::read_dir(&plots)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".svg"))
        .collect();
    written.sort();
    let mut want = expected.clone();
    want.sort();
    assert_eq!(written, want);
    let index = std::fs::read_to_string(plots.join("index.html")).expect("index.html");
    assert!(index.starts_with("<!DOCTYPE html>"));
    for f in &expected {
        assert!(
            index.contains(&format!("<img src=\"{f}\"")),
            "index.html embeds {f}"
        );
    }
    for t in &detected {
        assert!(index.contains(t), "index.html names {t}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plot_into_an_unusable_directory_is_an_error_naming_it() {
    let dir = scratch("bad");
    let csv = motion_2b();
    // A directory cannot be made under a regular file (whoever runs this).
    let file = dir.join("not-a-directory");
    std::fs::write(&file, "").unwrap();
    let bad = file.join("plots");
    let out = revctl(&[
        "analyze",
        csv.to_str().unwrap(),
        "--plot",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("revctl: error:"), "{err}");
    assert!(
        err.contains(bad.to_str().unwrap()),
        "names the directory: {err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}
