//! Issue 13, "Bad input never crashes, hangs or lies": every case its "Why"
//! lists (but the deep URDF, the URDF reader's), run with the real
//! binaries. Each must end with exit code 2 and one line `revctl: error:
//! ...` (or `revctld: error: ...`) naming the flag, field or cell and the
//! limit — except a recording with a UTF-8 byte-order mark, which must just
//! work, and publishing to nobody, which says so with exit code 1.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const REVCTL: &str = env!("CARGO_BIN_EXE_revctl");
const REVCTLD: &str = env!("CARGO_BIN_EXE_revctld");
/// Every case must end within this (the acceptance check's bound).
const BOUND: Duration = Duration::from_secs(20);

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A scratch directory, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "revctl-badinput-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs a binary with quiet iceoryx2 and no inherited daemon configuration;
/// checks it ends within [`BOUND`].
fn run(bin: &str, args: &[&str]) -> Output {
    run_in(bin, args, root())
}

fn run_in(bin: &str, args: &[&str], cwd: &Path) -> Output {
    let t0 = Instant::now();
    let out = Command::new(bin)
        .args(args)
        .current_dir(cwd)
        .env("IOX2_LOG_LEVEL", "Error")
        .env_remove("REVCTL_CONFIG")
        .stdin(Stdio::null())
        .output()
        .expect("run the binary");
    assert!(t0.elapsed() < BOUND, "{args:?} took {:?}", t0.elapsed());
    out
}

/// The case failed as it must: exit code 2, no panic, one error line on
/// stderr starting `<name>: error:` and mentioning every word. Returns it.
fn refused(out: &Output, name: &str, words: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "exit code; stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let errors: Vec<&&str> = lines
        .iter()
        .filter(|l| l.starts_with(&format!("{name}: error:")))
        .collect();
    assert_eq!(errors.len(), 1, "one error line: {err}");
    let line = errors[0].to_string();
    for w in words {
        assert!(line.contains(w), "'{line}' does not mention {w}");
    }
    line
}

fn revctl_refuses(args: &[&str], words: &[&str]) -> String {
    refused(&run(REVCTL, args), "revctl", words)
}

/// A clean recording of motion 2a, written once per test run.
fn ok_csv() -> &'static str {
    static TEXT: OnceLock<String> = OnceLock::new();
    TEXT.get_or_init(|| {
        let out = run(
            REVCTL,
            &["simulate", "--scenario", "config/scenarios/2a.toml", "-q"],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    })
}

/// `ok_csv` with `edit(cells)` applied to the cells of data row `row`
/// (0-based), column names in `header`.
fn edit_row(row: usize, edit: impl Fn(&[&str], &mut Vec<String>)) -> String {
    let text = ok_csv();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let h = lines.iter().position(|l| !l.starts_with('#')).unwrap();
    let header: Vec<String> = lines[h].split(',').map(str::to_owned).collect();
    let names: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut cells: Vec<String> = lines[h + 1 + row].split(',').map(str::to_owned).collect();
    edit(&names, &mut cells);
    lines[h + 1 + row] = cells.join(",");
    lines.join("\n") + "\n"
}

fn column(names: &[&str], name: &str) -> usize {
    names.iter().position(|n| *n == name).unwrap()
}

fn pool_text() -> String {
    std::fs::read_to_string(root().join("config/pools/humanoid.toml")).unwrap()
}

fn scenario_text(name: &str) -> String {
    std::fs::read_to_string(root().join(format!("config/scenarios/{name}.toml"))).unwrap()
}

fn analyze(s: &Scratch, csv: &str, extra: &[&str]) -> Output {
    let p = s.write("rec.csv", csv);
    let mut args = vec!["analyze", p.to_str().unwrap()];
    args.extend_from_slice(extra);
    run(REVCTL, &args)
}

fn simulate(s: &Scratch, scenario: &str, extra: &[&str]) -> Output {
    let p = s.write("scenario.toml", scenario);
    let out = s.path("out.csv");
    let mut args = vec![
        "simulate",
        "--scenario",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run(REVCTL, &args)
}

// ------------------------------------------------------- panics and aborts

#[test]
fn issue13_smoothing_windows_that_overflow_are_refused_by_the_flag() {
    let s = Scratch::new("smooth");
    let p = s.write("ok.csv", ok_csv());
    let p = p.to_str().unwrap();
    for v in ["inf", "1e300", "1e17", "-1", "nan"] {
        let arg = format!("--smooth={v}");
        revctl_refuses(&["analyze", p, &arg], &["--smooth", "[0, 10] s"]);
    }
}

#[test]
fn issue13_a_pool_without_tasks_is_refused() {
    let s = Scratch::new("notasks");
    let p = s.write("ok.csv", ok_csv());
    let head = pool_text().split("[[task]]").next().unwrap().to_owned();
    let pool = s.write("pool.toml", &head);
    revctl_refuses(
        &[
            "analyze",
            p.to_str().unwrap(),
            "--pool",
            pool.to_str().unwrap(),
        ],
        &["pool.toml", "no [[task]]"],
    );
}

#[test]
fn issue13_a_fixed_base_robot_with_a_name_only_pool_is_refused() {
    let s = Scratch::new("fixedbase");
    let urdf = root().join("config/robots/hrp2.urdf");
    let robot = s.write(
        "fixed.toml",
        &format!("urdf = {:?}\nfree_flyer = false\n", urdf.to_str().unwrap()),
    );
    let pool = s.write("pool.toml", "name = \"only a name\"\n");
    let p = s.write("ok.csv", ok_csv());
    let args = [
        "analyze",
        p.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        "--pool",
        pool.to_str().unwrap(),
    ];
    revctl_refuses(&args, &["pool.toml", "no [[task]]"]);
}

#[test]
fn issue13_durations_and_steps_that_would_exhaust_memory_are_refused() {
    let s = Scratch::new("duration");
    revctl_refuses(
        &[
            "simulate",
            "--scenario",
            "config/scenarios/2a.toml",
            "--duration",
            "1e9",
        ],
        &["--duration", "1e9 s", "(0, 1000] s"],
    );
    let tiny = scenario_text("2a").replace("dt = 0.005", "dt = 1e-12");
    let line = refused(
        &simulate(&s, &tiny, &[]),
        "revctl",
        &["field 'dt'", "1e-12"],
    );
    assert!(line.contains("[0.0001, 0.1] s"), "{line}");
    // Within range each, but too many steps together.
    let long = scenario_text("2a")
        .replace("dt = 0.005", "dt = 0.0001")
        .replace("duration = 3.0", "duration = 100.0");
    refused(
        &simulate(&s, &long, &[]),
        "revctl",
        &["field 'dt'", "1000000 steps", "10..=200000"],
    );
}

// ---------------------------------------------------- resource exhaustion

fn daemon_config(s: &Scratch, edit: impl Fn(&str) -> String) -> PathBuf {
    let prefix = s.0.file_name().unwrap().to_str().unwrap().to_owned();
    let text = revctl::config::DEFAULT_DAEMON_TOML.replace("\"revctl/", &format!("\"{prefix}/"));
    s.write("daemon.toml", &edit(&text))
}

#[test]
fn issue13_a_huge_history_is_refused_up_front_naming_the_key() {
    let s = Scratch::new("history");
    let cfg = daemon_config(&s, |t| t.replace("history = 1", "history = 1000000000"));
    let t0 = Instant::now();
    let out = run(REVCTLD, &["--config", cfg.to_str().unwrap()]);
    refused(&out, "revctld", &["capacities.history", "0..=1024"]);
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
}

#[test]
fn issue13_an_endless_window_is_refused() {
    let s = Scratch::new("window");
    let cfg = daemon_config(&s, |t| t.replace("seconds = 1.0", "seconds = 1e12"));
    let out = run(REVCTLD, &["--config", cfg.to_str().unwrap()]);
    refused(&out, "revctld", &["window.seconds", "1e12", "[0.01, 10] s"]);
}

// ------------------------------------------------- silent wrong results

#[test]
fn issue13_an_absurd_joint_value_is_refused_naming_line_and_column() {
    let s = Scratch::new("huge");
    let csv = edit_row(4, |names, cells| {
        cells[column(names, "RLEG_JOINT5")] = "1e300".into();
    });
    let header: Vec<&str> = ok_csv()
        .lines()
        .find(|l| !l.starts_with('#'))
        .unwrap()
        .split(',')
        .collect();
    let at = column(&header, "RLEG_JOINT5");
    let line = refused(
        &analyze(&s, &csv, &[]),
        "revctl",
        &["rec.csv", "1e300", "'RLEG_JOINT5'"],
    );
    assert!(
        line.contains(&format!("column {} ", at + 1)),
        "1-based: {line}"
    );
}

#[test]
fn issue13_an_absurd_velocity_cell_is_refused() {
    let s = Scratch::new("vcell");
    let out = run(
        REVCTL,
        &[
            "simulate",
            "--scenario",
            "config/scenarios/2a.toml",
            "-q",
            "--velocities",
        ],
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let h = lines.iter().position(|l| !l.starts_with('#')).unwrap();
    let names: Vec<String> = lines[h].split(',').map(str::to_owned).collect();
    let v = names.iter().position(|n| n == "v.RARM_JOINT0").unwrap();
    let mut cells: Vec<String> = lines[h + 3].split(',').map(str::to_owned).collect();
    cells[v] = "1e300".into();
    lines[h + 3] = cells.join(",");
    refused(
        &analyze(&s, &(lines.join("\n") + "\n"), &[]),
        "revctl",
        &["'v.RARM_JOINT0'", "1e300", "a joint velocity"],
    );
}

#[test]
fn issue13_time_scaled_to_nothing_is_refused() {
    let s = Scratch::new("time");
    let text = ok_csv();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let h = lines.iter().position(|l| !l.starts_with('#')).unwrap();
    for l in &mut lines[h + 1..] {
        let mut cells: Vec<String> = l.split(',').map(str::to_owned).collect();
        let t: f64 = cells[0].parse().unwrap();
        cells[0] = format!("{:e}", t * 1e-300);
        *l = cells.join(",");
    }
    refused(
        &analyze(&s, &(lines.join("\n") + "\n"), &[]),
        "revctl",
        &["column 1 ('t')", "time step", "1e-6 s"],
    );
}

#[test]
fn issue13_a_root_position_of_1e300_is_refused() {
    let s = Scratch::new("rootx");
    let csv = edit_row(7, |names, cells| {
        cells[column(names, "root.x")] = "1e300".into();
    });
    refused(
        &analyze(&s, &csv, &[]),
        "revctl",
        &["column 2 ('root.x')", "1e300", "[-1000, 1000]"],
    );
}

#[test]
fn issue13_epsilon_must_be_a_threshold() {
    let s = Scratch::new("epsilon");
    let p = s.write("ok.csv", ok_csv());
    for v in ["nan", "NaN", "-1", "inf"] {
        let arg = format!("--epsilon={v}");
        revctl_refuses(
            &["analyze", p.to_str().unwrap(), &arg],
            &["--epsilon", "[0, 1e6]"],
        );
    }
}

#[test]
fn issue13_a_nan_scene_point_is_refused() {
    let s = Scratch::new("nanscene");
    let p = s.write("ok.csv", ok_csv());
    let pool = s.write(
        "pool.toml",
        &pool_text().replace("object = [1.3, -0.6, 0.6]", "object = [nan, 0.0, 1.0]"),
    );
    revctl_refuses(
        &[
            "analyze",
            p.to_str().unwrap(),
            "--pool",
            pool.to_str().unwrap(),
        ],
        &["[scene] point 'object'", "coordinate 1", "NaN"],
    );
}

#[test]
fn issue13_two_feet_on_one_sole_is_refused() {
    let s = Scratch::new("samesole");
    let p = s.write("ok.csv", ok_csv());
    let pool = s.write(
        "pool.toml",
        &pool_text().replace(
            "frames = [\"left_sole\", \"right_sole\"]",
            "frames = [\"left_sole\", \"left_sole\"]",
        ),
    );
    revctl_refuses(
        &[
            "analyze",
            p.to_str().unwrap(),
            "--pool",
            pool.to_str().unwrap(),
        ],
        &[
            "task 'twofeet'",
            "field 'frames'",
            "'left_sole' is given twice",
        ],
    );
}

#[test]
fn issue13_unreachable_targets_and_wild_gains_are_refused() {
    let s = Scratch::new("far");
    let sc = scenario_text("2a");
    let with_target = |t: &str| sc.replace("target = [0.45, -0.35, 0.55]", t);
    refused(
        &simulate(&s, &with_target("target = [1e300, 0.0, 0.0]"), &[]),
        "revctl",
        &["stack entry 3 ('right_grab')", "field 'target'", "1e300"],
    );
    // 45 m away: in range, but the joints leave their limits.
    let far = with_target("target = [45.0, -0.35, 0.55]");
    refused(
        &simulate(&s, &far, &[]),
        "revctl",
        &[
            "not physical",
            "joint '",
            "leaves its limits",
            "t = ",
            "--allow-unphysical",
        ],
    );
    let out = simulate(&s, &far, &["--allow-unphysical", "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let gain = sc.replace("gain = 2.0", "gain = 1e6");
    refused(
        &simulate(&s, &gain, &[]),
        "revctl",
        &[
            "stack entry 3 ('right_grab')",
            "field 'gain'",
            "1e6 1/s",
            "(0, 100]",
        ],
    );
    // In range, but too fast for the control period.
    let fast = sc
        .replace("gain = 2.0", "gain = 60.0")
        .replace("dt = 0.005", "dt = 0.01");
    refused(
        &simulate(&s, &fast, &[]),
        "revctl",
        &["field 'gain'", "gain × dt = 0.6", "exceeds 0.5"],
    );
}

/// The shipped humanoid with its joint limits moved out of the way, so that
/// a drift shows before a joint limit.
fn unlimited_hrp2() -> revctl::robot::Robot {
    let mut out = String::new();
    let mut rest = revctl::robot::HRP2_URDF;
    while let Some(i) = rest.find("<limit ") {
        out.push_str(&rest[..i]);
        out.push_str(r#"<limit lower="-100" upper="100" effort="100" velocity="10"/>"#);
        let j = i + rest[i..].find("/>").unwrap() + 2;
        rest = &rest[j..];
    }
    out.push_str(rest);
    revctl::robot::Robot::from_toml_and_urdf(revctl::robot::HRP2_TOML, &out).unwrap()
}

/// A head held below a gaze that must turn it: the conflict drags the held
/// feet and balance along.
const DRIFT: &str = "name = \"drift\"\n[[stack]]\ntask = \"twofeet\"\ngain = 3.0\n[[stack]]\ntask = \"com\"\ngain = 3.0\n[[stack]]\ntask = \"gaze\"\n[[stack]]\ntask = \"head\"\n";

#[test]
fn issue13_a_held_task_that_drifts_is_refused() {
    use revctl::sot::{check_simulation, simulate, PinvSettings, Scenario, Unphysical};
    let robot = unlimited_hrp2();
    let pool = revctl::task::Pool::humanoid(&robot.model).unwrap();
    let sc = Scenario::from_toml(DRIFT, &pool).unwrap();
    let q0 = robot.posture("half_sitting").unwrap();
    let sim = simulate(
        &robot.model,
        &pool,
        &sc,
        q0,
        sc.header.duration,
        PinvSettings::default(),
    )
    .unwrap();
    let e = check_simulation(&robot.model, &sc, &sim).unwrap_err();
    let Unphysical::Drift {
        ref task,
        drift,
        time,
        ..
    } = e
    else {
        panic!("expected a drift, got {e}");
    };
    assert_eq!(task, "twofeet");
    assert!(drift > revctl::sot::HELD_TOLERANCE && time > 0.0, "{e}");
    assert!(
        e.to_string().starts_with("held task 'twofeet' drifts by"),
        "{e}"
    );
    // The shipped robot, with its limits, refuses the same motion.
    let s = Scratch::new("drift");
    refused(&simulate_file(&s, DRIFT), "revctl", &["not physical"]);
}

fn simulate_file(s: &Scratch, text: &str) -> Output {
    simulate(s, text, &[])
}

#[test]
fn issue13_a_step_longer_than_the_duration_is_refused() {
    let s = Scratch::new("bigdt");
    revctl_refuses(
        &[
            "simulate",
            "--scenario",
            "config/scenarios/2a.toml",
            "--dt",
            "5",
        ],
        &["--dt", "[0.0001, 0.1] s"],
    );
    let short = scenario_text("2a").replace("duration = 3.0", "duration = 0.05");
    refused(
        &simulate(&s, &short, &["--dt", "0.1"]),
        "revctl",
        &[
            "--dt 0.1",
            "field 'dt'",
            "does not divide the duration 0.05 s",
        ],
    );
    refused(
        &simulate(&s, &short.replace("dt = 0.005", "dt = 0.01"), &[]),
        "revctl",
        &["field 'dt'", "5 steps", "10..=200000"],
    );
}

/// A daemon configuration of unique service names that no daemon serves.
fn nobody(s: &Scratch) -> PathBuf {
    daemon_config(s, str::to_owned)
}

#[test]
fn issue13_publishing_to_nobody_is_said() {
    let s = Scratch::new("nobody");
    let cfg = nobody(&s);
    let cfg = cfg.to_str().unwrap();
    for args in [
        vec![
            "simulate",
            "--publish",
            "--scenario",
            "config/scenarios/2a.toml",
            "--config",
            cfg,
        ],
        vec!["inject", "--fault", "nan", "--config", cfg],
    ] {
        let t0 = Instant::now();
        let out = run(REVCTL, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.starts_with("revctl: no subscriber on service '")
                && err.contains("within 2 s: nothing published"),
            "{err}"
        );
        assert!(!err.contains("published 601"), "{err}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    }
}

// ---------------------------------------------------- misleading messages

#[test]
fn issue13_nan_targets_and_points_name_the_entry_and_field() {
    let s = Scratch::new("nantarget");
    let sc = scenario_text("2a").replace("[0.45, -0.35, 0.55]", "[nan, 0.0, 0.5]");
    let line = refused(
        &simulate(&s, &sc, &[]),
        "revctl",
        &[
            "stack entry 3 ('right_grab')",
            "field 'target'",
            "element 1",
            "NaN",
        ],
    );
    assert!(!line.contains("configuration coordinate"), "{line}");
    let sc = scenario_text("4a");
    let point = if sc.contains("point =") {
        regex_point(&sc)
    } else {
        sc.replace(
            "task = \"gaze\"",
            "task = \"gaze\"\npoint = [1.0, nan, 0.5]",
        )
    };
    let line = refused(
        &simulate(&s, &point, &[]),
        "revctl",
        &["('gaze')", "field 'point'", "element 2", "NaN"],
    );
    assert!(!line.contains("configuration coordinate"), "{line}");
}

/// `point = [..]` replaced by one with a NaN y.
fn regex_point(sc: &str) -> String {
    let i = sc.find("point =").unwrap();
    let j = i + sc[i..].find(']').unwrap() + 1;
    format!("{}point = [1.0, nan, 0.5]{}", &sc[..i], &sc[j..])
}

#[test]
fn issue13_nan_and_quaternion_errors_are_said_once_with_1_based_columns() {
    let s = Scratch::new("nanq");
    let header: Vec<String> = ok_csv()
        .lines()
        .find(|l| !l.starts_with('#'))
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let chest = header.iter().position(|n| n == "CHEST_JOINT0").unwrap();
    let csv = edit_row(2, |names, cells| {
        cells[column(names, "CHEST_JOINT0")] = "NaN".into();
    });
    let line = refused(
        &analyze(&s, &csv, &[]),
        "revctl",
        &["'CHEST_JOINT0'", "NaN"],
    );
    assert!(line.contains(&format!("column {} ", chest + 1)), "{line}");
    assert_eq!(line.matches("not a finite number").count(), 1, "{line}");
    let csv = edit_row(2, |names, cells| {
        cells[column(names, "root.qw")] = "2".into();
    });
    let line = refused(
        &analyze(&s, &csv, &[]),
        "revctl",
        &[
            "columns 5, 6, 7, 8",
            "'root.qx' .. 'root.qw'",
            "quaternion norm 2",
        ],
    );
    assert_eq!(line.matches("quaternion norm").count(), 1, "{line}");
}

#[test]
fn issue13_a_byte_order_mark_is_skipped() {
    let s = Scratch::new("bom");
    let plain = analyze(&s, ok_csv(), &["--json"]);
    assert!(plain.status.success());
    let bom = analyze(&s, &format!("\u{feff}{}", ok_csv()), &["--json"]);
    assert!(
        bom.status.success(),
        "{}",
        String::from_utf8_lossy(&bom.stderr)
    );
    let strip = |o: &Output| {
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v.as_object_mut().unwrap().remove("file");
        v
    };
    assert_eq!(strip(&plain), strip(&bom));
}

#[test]
fn issue13_too_few_samples_give_one_minimum() {
    let s = Scratch::new("few");
    let text = ok_csv();
    let lines: Vec<&str> = text.lines().collect();
    let h = lines.iter().position(|l| !l.starts_with('#')).unwrap();
    let mut messages = Vec::new();
    for n in [0, 1, 2, 3, 4] {
        let csv = lines[..h + 1 + n].join("\n") + "\n";
        let line = refused(&analyze(&s, &csv, &[]), "revctl", &["needs at least 5"]);
        messages.push(line.replace(&format!("{n} samples"), "N samples"));
    }
    assert!(messages.windows(2).all(|w| w[0] == w[1]), "{messages:?}");
    let csv = lines[..h + 1 + 5].join("\n") + "\n";
    let out = analyze(&s, &csv, &["--smooth", "0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn issue13_two_services_with_one_name_are_named_not_dumped() {
    let s = Scratch::new("samename");
    let cfg = daemon_config(&s, |t| {
        let js = t
            .lines()
            .find(|l| l.starts_with("joint_state"))
            .unwrap()
            .split('=')
            .nth(1)
            .unwrap()
            .trim()
            .to_owned();
        t.lines()
            .map(|l| {
                if l.starts_with("hypothesis = ") {
                    format!("hypothesis = {js}")
                } else {
                    l.to_owned()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    });
    let line = refused(
        &run(REVCTLD, &["--config", cfg.to_str().unwrap()]),
        "revctld",
        &[
            "services.hypothesis",
            "services.joint_state",
            "its own name",
        ],
    );
    assert!(!line.contains("Error("), "{line}");
}

#[test]
fn issue13_an_unknown_task_in_the_stack_comment_is_refused() {
    let s = Scratch::new("unknownstack");
    let csv = ok_csv().replace(
        "# stack: twofeet, com, right_grab",
        "# stack: twofeet, com, right_kick",
    );
    assert_ne!(csv, ok_csv());
    refused(
        &analyze(&s, &csv, &[]),
        "revctl",
        &["line 4", "'right_kick'", "pool 'humanoid'"],
    );
}

// ---------------------------------------------- failed starts clean up

/// Files of a private iceoryx2 instance (`config/iceoryx2.toml` in `dir`,
/// read by processes started there): its root directory and its
/// shared-memory files.
fn iceoryx_files(dir: &Path, prefix: &str) -> Vec<String> {
    fn walk(p: &Path, out: &mut Vec<String>) {
        if let Ok(rd) = std::fs::read_dir(p) {
            for e in rd.flatten() {
                out.push(e.path().display().to_string());
                walk(&e.path(), out);
            }
        }
    }
    let mut out = Vec::new();
    walk(&dir.join("iox"), &mut out);
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(prefix) {
            out.push(format!("/dev/shm/{name}"));
        }
    }
    out.sort();
    out
}

#[test]
fn issue13_failed_daemon_starts_leave_nothing_in_shared_memory() {
    let s = Scratch::new("cleanup");
    let prefix = format!("rvbi{}_", std::process::id());
    std::fs::create_dir_all(s.path("config")).unwrap();
    std::fs::create_dir_all(s.path("iox")).unwrap();
    s.write(
        "config/iceoryx2.toml",
        &format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"{prefix}\"\n",
            s.path("iox").display()
        ),
    );
    let base = revctl::config::DEFAULT_DAEMON_TOML;
    let a = s.write("a.toml", &base.replace("\"revctl/", "\"a/"));
    // Refused before anything is created: nothing at all.
    let huge = s.write(
        "huge.toml",
        &base.replace("history = 1", "history = 1000000000"),
    );
    let out = run_in(REVCTLD, &["--config", huge.to_str().unwrap()], &s.0);
    refused(&out, "revctld", &["capacities.history"]);
    assert!(
        iceoryx_files(&s.0, &prefix)
            .iter()
            .all(|f| f.ends_with("/iox/nodes") || f.ends_with("/iox/services")),
        "{:?}",
        iceoryx_files(&s.0, &prefix)
    );

    let mut daemon = Command::new(REVCTLD)
        .args(["--config", a.to_str().unwrap()])
        .current_dir(&s.0)
        .env("IOX2_LOG_LEVEL", "Error")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let st = run_in(REVCTL, &["status", "--config", a.to_str().unwrap()], &s.0);
        if st.status.success() {
            break;
        }
        assert!(daemon.try_wait().unwrap().is_none(), "the daemon exited");
        assert!(t0.elapsed() < Duration::from_secs(15), "no daemon answers");
        std::thread::sleep(Duration::from_millis(50));
    }
    let before = iceoryx_files(&s.0, &prefix);
    assert!(
        before.iter().any(|f| f.starts_with("/dev/shm/")),
        "{before:?}"
    );
    // A second daemon on the same services, and one whose hypothesis
    // service is the first's joint-state service (another payload type):
    // both fail after creating their node and some services.
    let clash = s.write(
        "b.toml",
        &base.replace("\"revctl/", "\"b/").replace(
            "hypothesis = \"b/hypothesis\"",
            "hypothesis = \"a/joint_state\"",
        ),
    );
    for (cfg, words) in [
        (&a, vec!["another revctld is already running"]),
        (&clash, vec!["'a/joint_state'", "another payload type"]),
    ] {
        let out = run_in(REVCTLD, &["--config", cfg.to_str().unwrap()], &s.0);
        refused(&out, "revctld", &words);
        let left: Vec<String> = iceoryx_files(&s.0, &prefix)
            .into_iter()
            .filter(|f| !before.contains(f))
            .collect();
        assert!(left.is_empty(), "{cfg:?} left {left:?}");
    }
    // SAFETY: signalling our own child.
    unsafe { libc::kill(daemon.id() as i32, libc::SIGINT) };
    assert!(daemon.wait().unwrap().success());
}

// -------------------------------------- simulate --dt and --quantize

fn rows(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn simulate_stdout(args: &[&str]) -> String {
    let mut a = vec!["simulate", "-q"];
    a.extend_from_slice(args);
    let out = run(REVCTL, &a);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn simulate_quantize_rounds_the_noisy_joint_angles_to_the_encoder_step() {
    let sc = ["--scenario", "config/scenarios/2a.toml"];
    let noisy = simulate_stdout(&[&sc[..], &["--noise", "0.001", "--seed", "3"]].concat());
    let quantized = simulate_stdout(
        &[
            &sc[..],
            &["--noise", "0.001", "--seed", "3", "--quantize", "12"],
        ]
        .concat(),
    );
    assert!(quantized.contains("# quantize: 12 bits per turn (step 1.534e-3 rad)"));
    let (header, a) = rows(&noisy);
    let (_, b) = rows(&quantized);
    let step = std::f64::consts::TAU / 4096.0;
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(&b) {
        for (c, (x, y)) in ra.iter().zip(rb).enumerate() {
            if c <= 7 {
                // time and free-flyer: untouched
                assert_eq!(x, y, "{}", header[c]);
            } else {
                assert_eq!(*y, (x / step).round() * step, "{}", header[c]);
            }
        }
    }
    for bits in ["3", "33", "-1", "12.5"] {
        let arg = format!("--quantize={bits}");
        revctl_refuses(
            &[&["simulate"][..], &sc[..], &[&arg]].concat(),
            &["--quantize"],
        );
    }
}

#[test]
fn simulate_dt_sets_the_control_period() {
    let text = simulate_stdout(&["--scenario", "config/scenarios/2a.toml", "--dt", "0.001"]);
    assert!(text.contains("# dt: 0.001\n"), "{}", &text[..300]);
    let (_, r) = rows(&text);
    assert_eq!(r.len(), 3001);
    assert!((r[3000][0] - 3.0).abs() < 1e-9);
    assert!((r[1][0] - 0.001).abs() < 1e-12);
    // A sequence too: phase times stay where they are.
    let seq = simulate_stdout(&[
        "--scenario",
        "config/scenarios/seq_reach_release.toml",
        "--dt",
        "0.001",
    ]);
    assert!(
        seq.contains("# phases: 0=twofeet+com+right_grab; 2="),
        "{}",
        &seq[..400]
    );
    assert_eq!(rows(&seq).1.len(), 6001);
    // The 1 kHz recording is recognised as the 200 Hz one.
    let s = Scratch::new("dt1k");
    let out = analyze(&s, &text, &["--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut det: Vec<String> = serde_json::from_value(v["detected"].clone()).unwrap();
    det.sort();
    assert_eq!(det, ["com", "right_grab", "twofeet"]);
    revctl_refuses(
        &[
            "simulate",
            "--scenario",
            "config/scenarios/2a.toml",
            "--dt",
            "0.007",
        ],
        &["--dt 0.007", "does not divide the duration 3 s"],
    );
}

#[test]
fn every_shipped_scenario_is_physical() {
    let dir = root().join("config/scenarios");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "toml") {
            for dt in [None, Some("0.001")] {
                let mut args = vec!["simulate", "-q", "--scenario", p.to_str().unwrap()];
                if let Some(dt) = dt {
                    args.extend(["--dt", dt]);
                }
                let out = run(REVCTL, &args);
                assert!(
                    out.status.success(),
                    "{}: {}",
                    p.display(),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            n += 1;
        }
    }
    assert_eq!(n, 10);
}
