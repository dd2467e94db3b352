//! `revctl model` end to end: the JSON the other tools read, and bad input
//! reported as one line on stderr with exit code 2 (never a panic).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use serde_json::Value;

/// Path of the `revctl` binary.
///
/// - When `revctl` is a binary of this (root) package, Cargo builds it before
///   running this test and passes its path at compile time in
///   `CARGO_BIN_EXE_revctl`.
/// - When it is a binary of another package (`revctl-client`), Cargo does not
///   build it for this package's tests (`cargo test -p revctl` would not, and
///   a workspace `cargo test` builds only its unit-test harness), so it is
///   built here, once, with `cargo build -p revctl-client --bin revctl` in the
///   same target directory and profile as this test, then found with
///   `assert_cmd::cargo::cargo_bin` (next to this test's `deps/`). Cargo
///   releases the build-directory lock before running tests, so the nested
///   build does not deadlock; it is a no-op when the binary is up to date.
///   (Not supported: `--target <triple>` layouts and a custom `build-dir`.)
fn bin() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        if let Some(path) = option_env!("CARGO_BIN_EXE_revctl") {
            return PathBuf::from(path);
        }
        let exe = std::env::current_exe().expect("test executable path");
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("test executable in <target>/<profile>/deps");
        let target_dir = profile_dir.parent().expect("target directory");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") | None => "dev",
            Some(other) => other,
        };
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["build", "--quiet", "-p", "revctl-client", "--bin", "revctl"])
            .args(["--profile", profile, "--target-dir"])
            .arg(target_dir)
            .status()
            .expect("run cargo build");
        assert!(status.success(), "cargo build -p revctl-client failed");
        assert_cmd::cargo::cargo_bin("revctl")
    })
}

/// A scratch directory under the system temp dir, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "revctl-model-cli-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        Scratch(dir)
    }

    fn file(&self, name: &str, contents: &str) -> String {
        let path = self.0.join(name);
        std::fs::write(&path, contents).expect("write scratch file");
        path.to_str().expect("UTF-8 temp path").to_owned()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run(args: &[&str]) -> Output {
    assert_cmd::Command::new(bin())
        .args(args)
        .output()
        .expect("run revctl")
}

fn json(args: &[&str]) -> Value {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "revctl {args:?} failed: {stderr}");
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// Runs revctl expecting failure: exit code 2, exactly one line on stderr
/// containing every `needle`, no panic. Returns the line.
fn fails(args: &[&str], needles: &[&str]) -> String {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !stderr.contains("panicked"),
        "revctl {args:?} panicked: {stderr}"
    );
    assert_eq!(out.status.code(), Some(2), "revctl {args:?}: {stderr}");
    assert_eq!(
        stderr.lines().count(),
        1,
        "revctl {args:?}: stderr is not one line: {stderr:?}"
    );
    assert!(stderr.ends_with('\n'));
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "revctl {args:?}: {stderr:?} does not mention {needle:?}"
        );
    }
    stderr
}

fn matrix_shape(v: &Value) -> (usize, Vec<usize>) {
    let rows = v.as_array().expect("matrix is an array of rows");
    (
        rows.len(),
        rows.iter()
            .map(|r| r.as_array().expect("row").len())
            .collect(),
    )
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

/// Equal up to the last bit or so: serde_json's default float parser (no
/// `float_roundtrip` feature) may be one ulp off the printed value.
fn assert_close(json: &Value, exact: f64) {
    let got = num(json);
    assert!(
        (got - exact).abs() <= 4.0 * f64::EPSILON * exact.abs().max(1e-300),
        "{got} != {exact}"
    );
}

const FRAMES: [&str; 7] = [
    "left_sole",
    "right_sole",
    "left_hand",
    "right_hand",
    "head",
    "chest",
    "head_camera",
];

#[test]
fn model_json_on_the_shipped_robot() {
    let out = json(&["model", "--json", "--frames", &FRAMES.join(",")]);
    assert_eq!(out["robot"], "hrp2");
    assert_eq!(out["nq"], 37);
    assert_eq!(out["nv"], 36);
    let coords: Vec<&str> = out["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(coords.len(), 37);
    assert_eq!(
        coords[..7],
        ["root.x", "root.y", "root.z", "root.qx", "root.qy", "root.qz", "root.qw"]
    );
    assert!(coords[7..].iter().all(|c| c.contains("_JOINT")));
    assert!((num(&out["mass"]) - 58.1).abs() < 0.5, "{}", out["mass"]);
    let frames = out["frames"].as_object().unwrap();
    assert_eq!(frames.len(), FRAMES.len());
    for name in FRAMES {
        let f = &frames[name];
        assert_eq!(f["translation"].as_array().unwrap().len(), 3, "{name}");
        assert_eq!(matrix_shape(&f["rotation"]), (3, vec![3; 3]), "{name}");
        assert_eq!(matrix_shape(&f["jacobian"]), (6, vec![36; 6]), "{name}");
    }
    assert_eq!(out["com"].as_array().unwrap().len(), 3);
    assert_eq!(matrix_shape(&out["com_jacobian"]), (3, vec![36; 3]));
}

#[test]
fn model_json_default_frames_are_every_link() {
    let out = json(&["model", "--json"]);
    let frames = out["frames"].as_object().unwrap();
    assert_eq!(frames.len(), 38);
    for name in FRAMES.iter().chain(&["BODY", "RLEG_LINK5", "LARM_LINK6"]) {
        assert!(frames.contains_key(*name), "{name}");
    }
    // at the neutral configuration the base is at the origin: the root
    // columns of the CoM Jacobian start with the identity
    let jc = out["com_jacobian"].as_array().unwrap();
    for (r, row) in jc.iter().enumerate() {
        for c in 0..3 {
            assert_eq!(num(&row[c]), if r == c { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn half_sitting_has_both_soles_on_the_ground() {
    let out = json(&[
        "model",
        "--json",
        "--posture",
        "half_sitting",
        "--frames",
        "left_sole,right_sole",
    ]);
    for sole in ["left_sole", "right_sole"] {
        let t = out["frames"][sole]["translation"].as_array().unwrap();
        assert!(num(&t[2]).abs() < 1e-9, "{sole} z = {}", t[2]);
    }
    let left = num(&out["frames"]["left_sole"]["translation"][1]);
    let right = num(&out["frames"]["right_sole"]["translation"][1]);
    assert!(left > 0.0 && right < 0.0 && (left + right).abs() < 1e-9);
}

#[test]
fn cli_agrees_with_the_library() {
    let robot = revctl::robot::Robot::hrp2();
    let model = &robot.model;
    let q = robot.posture("half_sitting").unwrap();
    let mut data = revctl::model::Data::new(model);
    let kin = revctl::model::forward_kinematics(model, &mut data, q).unwrap();
    let out = json(&[
        "model",
        "--json",
        "--posture",
        "half_sitting",
        "--frames",
        "right_hand",
    ]);
    let id = model.frame_id("right_hand").unwrap();
    let m = kin.frame_placement(id);
    let mut j = nalgebra::Matrix6xX::zeros(model.nv);
    kin.frame_jacobian(id, &mut j);
    let f = &out["frames"]["right_hand"];
    for i in 0..3 {
        assert_close(&f["translation"][i], m.translation[i]);
        for k in 0..3 {
            assert_close(&f["rotation"][i][k], m.rotation[(i, k)]);
        }
    }
    for r in 0..6 {
        for c in 0..model.nv {
            assert_close(&f["jacobian"][r][c], j[(r, c)]);
        }
    }
    let com = kin.com();
    for i in 0..3 {
        assert_close(&out["com"][i], com[i]);
    }
}

#[test]
fn configuration_from_a_file_and_from_stdin() {
    let dir = Scratch::new();
    let mut q = vec![0.0; 37];
    q[2] = 0.5; // root.z
    q[6] = 1.0; // root.qw
    let text = serde_json::to_string(&q).unwrap();
    let path = dir.file("q.json", &text);
    let from_file = json(&["model", "--json", "--q", &path, "--frames", "BODY"]);
    assert_eq!(num(&from_file["frames"]["BODY"]["translation"][2]), 0.5);
    let out = assert_cmd::Command::new(bin())
        .args(["model", "--json", "--q", "-", "--frames", "BODY"])
        .write_stdin(text)
        .output()
        .unwrap();
    assert!(out.status.success());
    let from_stdin: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(from_stdin, from_file);
}

#[test]
fn robot_from_a_urdf_and_from_a_toml() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/config/robots/hrp2.urdf");
    let toml = concat!(env!("CARGO_MANIFEST_DIR"), "/config/robots/hrp2.toml");
    let floating = json(&["model", "--json", "--robot", urdf, "--frames", "BODY"]);
    assert_eq!(
        (floating["nq"].as_u64(), floating["nv"].as_u64()),
        (Some(37), Some(36))
    );
    let fixed = json(&[
        "model",
        "--json",
        "--robot",
        urdf,
        "--fixed-base",
        "--frames",
        "BODY",
    ]);
    assert_eq!(
        (fixed["nq"].as_u64(), fixed["nv"].as_u64()),
        (Some(30), Some(30))
    );
    assert_eq!(fixed["coordinates"][0], "CHEST_JOINT0");
    let described = json(&[
        "model",
        "--json",
        "--robot",
        toml,
        "--posture",
        "half_sitting",
        "--frames",
        "left_sole",
    ]);
    assert!(num(&described["frames"]["left_sole"]["translation"][2]).abs() < 1e-9);
}

#[test]
fn text_output() {
    let out = run(&["model", "--frames", "head"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with("robot hrp2: nq 37, nv 36, mass 58.100 kg\n"),
        "{text}"
    );
    assert!(text.contains("frame head: translation"));
    assert!(out.stderr.is_empty());
}

// ---- bad input: exit code 2, one line on stderr naming the problem ----

#[test]
fn malformed_urdf_names_the_file() {
    let dir = Scratch::new();
    let path = dir.file("broken.urdf", "<robot name=\"r\"><link name=\"a\"></robot>");
    fails(&["model", "--robot", &path], &[&path, "malformed URDF"]);
}

#[test]
fn truncated_urdf_names_the_file() {
    let dir = Scratch::new();
    let full = revctl::robot::HRP2_URDF;
    for cut in [full.len() / 3, full.len() - 20] {
        let path = dir.file(&format!("cut{cut}.urdf"), &full[..cut]);
        fails(
            &["model", "--json", "--robot", &path],
            &[&path, "malformed URDF"],
        );
    }
}

#[test]
fn unknown_frame_is_named() {
    fails(
        &["model", "--json", "--frames", "left_sole,left_foot_typo"],
        &["unknown frame", "left_foot_typo"],
    );
}

#[test]
fn configuration_of_the_wrong_length_says_how_many() {
    let dir = Scratch::new();
    let path = dir.file("short.json", "[0, 0, 0, 0, 0, 0, 1, 0.1, 0.2]");
    fails(
        &["model", "--json", "--q", &path],
        &[&path, "has 9 values", "needs 37"],
    );
}

#[test]
fn non_unit_quaternion_is_refused() {
    let dir = Scratch::new();
    let mut q = vec![0.0; 37];
    q[6] = 1.5;
    let path = dir.file("q.json", &serde_json::to_string(&q).unwrap());
    fails(
        &["model", "--json", "--q", &path],
        &[&path, "root_joint", "quaternion norm is 1.5"],
    );
}

#[test]
fn nan_in_the_configuration_is_refused_naming_the_coordinate() {
    // JSON has no NaN: the loader maps `null` and the string "nan" to NaN.
    let dir = Scratch::new();
    let mut q: Vec<Value> = vec![0.0.into(); 37];
    q[6] = 1.0.into();
    for nan in [Value::Null, "nan".into(), "NaN".into()] {
        q[10] = nan;
        let path = dir.file("q.json", &serde_json::to_string(&q).unwrap());
        fails(
            &["model", "--json", "--q", &path],
            &[&path, "coordinate 10", "HEAD_JOINT1", "not finite"],
        );
    }
    // anything else that is not a number is refused by the loader
    q[10] = "zero".into();
    let path = dir.file("q.json", &serde_json::to_string(&q).unwrap());
    fails(&["model", "--json", "--q", &path], &[&path, "element 10"]);
    let path = dir.file("q.json", "{\"q\": [1, 2]}");
    fails(
        &["model", "--json", "--q", &path],
        &[&path, "not a JSON array"],
    );
}

/// Mimic joints are independent joints, as in Pinocchio's default; an
/// empty `<texture/>` (iCub) and whatever else visuals hold are skipped.
#[test]
fn mimic_joints_and_odd_visuals_load() {
    let dir = Scratch::new();
    let urdf = r#"<robot name="gripper">
      <material name="grey"><texture/></material>
      <link name="palm"><visual><geometry><mesh/></geometry><material name="m"><texture/></material></visual></link>
      <link name="finger_a"/><link name="finger_b"/>
      <joint name="finger_a_joint" type="revolute">
        <parent link="palm"/><child link="finger_a"/><axis xyz="0 0 1"/>
        <limit lower="0" upper="1" effort="1" velocity="1"/>
      </joint>
      <joint name="finger_b_joint" type="revolute">
        <parent link="palm"/><child link="finger_b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="0" effort="1" velocity="1"/>
        <mimic joint="finger_a_joint" multiplier="-1"/>
      </joint>
    </robot>"#;
    let path = dir.file("gripper.urdf", urdf);
    let out = json(&["model", "--json", "--robot", &path]);
    assert_eq!(out["nq"], 9);
    assert_eq!(out["coordinates"][8], "finger_b_joint");
    // the same joint declared fixed (as Talos does) is no coordinate
    let path = dir.file(
        "fixed.urdf",
        &urdf.replacen(
            "name=\"finger_b_joint\" type=\"revolute\"",
            "name=\"finger_b_joint\" type=\"fixed\"",
            1,
        ),
    );
    let out = json(&["model", "--json", "--robot", &path]);
    assert_eq!(out["nq"], 8);
}

/// Issue 13: 20,000 and 200,000 nested elements overflowed the stack
/// (SIGABRT) or ran past 20 s, in `model`, `analyze --robot` and a
/// scenario's `robot =`. Now one line, exit 2, naming the limit, at once.
#[test]
fn deeply_nested_urdf_is_refused_naming_the_limit() {
    let dir = Scratch::new();
    for depth in [20_000, 200_000] {
        let text = format!(
            "<robot name=\"deep\"><link name=\"base\"/>{}{}</robot>",
            "<a>".repeat(depth),
            "</a>".repeat(depth)
        );
        let urdf = dir.file(&format!("deep{depth}.urdf"), &text);
        let scenario = dir.file(
            &format!("deep{depth}.toml"),
            &std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/2a.toml"),
            )
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("robot") && !l.starts_with("pool"))
            .fold(format!("robot = \"deep{depth}.urdf\"\n"), |s, l| {
                s + l + "\n"
            }),
        );
        let csv = dir.file("empty.csv", "t\n");
        for args in [
            vec!["model", "--robot", &urdf],
            vec!["analyze", &csv, "--robot", &urdf],
            vec!["simulate", "--scenario", &scenario, "--out", "-"],
        ] {
            let started = std::time::Instant::now();
            fails(&args, &["deep", "nest deeper than the limit of 64 levels"]);
            assert!(
                started.elapsed().as_secs_f64() < 20.0,
                "{args:?}: {:?}",
                started.elapsed()
            );
        }
    }
}

#[test]
fn oversize_urdf_is_refused_without_reading_it_all() {
    let dir = Scratch::new();
    let path = dir.0.join("big.urdf");
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(1 << 30).unwrap(); // 1 GiB, sparse
    let path = path.to_str().unwrap();
    let started = std::time::Instant::now();
    fails(
        &["model", "--robot", path],
        &[path, "larger than the URDF limit of 16777216 bytes"],
    );
    assert!(started.elapsed().as_secs_f64() < 20.0);
}

#[test]
fn missing_files_are_named() {
    let dir = Scratch::new();
    let urdf = dir.0.join("nowhere.urdf");
    let urdf = urdf.to_str().unwrap();
    fails(&["model", "--robot", urdf], &[urdf, "cannot read"]);
    let q = dir.0.join("nowhere.json");
    let q = q.to_str().unwrap();
    fails(&["model", "--json", "--q", q], &[q, "cannot read"]);
    // a robot TOML whose URDF is missing names the URDF
    let toml = dir.file("robot.toml", "urdf = \"absent.urdf\"\n");
    fails(
        &["model", "--robot", &toml],
        &["absent.urdf", "cannot read"],
    );
}

#[test]
fn unknown_posture_lists_the_known_ones() {
    fails(
        &["model", "--posture", "squatting"],
        &["squatting", "half_sitting"],
    );
}

/// `revctl model --json | head -c 1` must not be an error (main.rs: "a
/// closed pipe is not an error").
///
/// Fails: `serde_json::to_writer` wraps the EPIPE `io::Error` in a
/// `serde_json::Error` whose `source()` is the io error's *source* (None),
/// so the `e.chain()…downcast_ref::<io::Error>()` check in
/// `client/src/main.rs` never sees it; revctl prints
/// "revctl: error: Broken pipe (os error 32)" and exits 2.
#[test]
fn closed_stdout_is_not_an_error() {
    let mut child = Command::new(bin())
        .args(["model", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // close the read end before revctl writes anything
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "exit {:?}: {stderr}",
        out.status.code()
    );
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn help_works() {
    let out = run(&["model", "--help"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("--frames"));
}
