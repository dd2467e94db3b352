//! Bad pool and scenario files are refused with an error naming the task and
//! the field (the engine's typed errors), and `revctl simulate` reports them
//! as one line on stderr naming the file, with exit code 2, never a panic.

use revctl::robot::Robot;
use revctl::sot::{resolve_targets, Scenario, ScenarioError};
use revctl::task::{Pool, PoolError};

/// A pool with the left-sole contact and the given `[[task]]` tables.
fn pool_with(tasks: &str) -> String {
    format!("name = \"bad\"\n\n[[contact]]\nname = \"left_foot\"\nframe = \"left_sole\"\n\n{tasks}")
}

const UNKNOWN_KIND: &str = "[[task]]\nname = \"reach\"\nkind = \"grasp\"\nframe = \"right_hand\"\n";
const UNKNOWN_FRAME: &str = "[[task]]\nname = \"reach\"\nkind = \"grab\"\nframe = \"right_palm\"\n";
/// Twofeet and a Gaze whose point the pool does not give (to be estimated by
/// the recogniser): a scenario must then give it.
const GAZE_NO_POINT_POOL: &str = "[[task]]\nname = \"twofeet\"\nkind = \"two_feet\"\nframes = [\"left_sole\", \"right_sole\"]\n\n[[task]]\nname = \"gaze\"\nkind = \"gaze\"\nframe = \"head_camera\"\n";
const UNKNOWN_FEET: &str =
    "[[task]]\nname = \"feet\"\nkind = \"two_feet\"\nframes = [\"left_sole\", \"right_heel\"]\n";

/// A scenario: twofeet held, then the given `[[stack]]` entry.
fn scenario_with(entry: &str) -> String {
    format!("name = \"bad\"\nduration = 0.1\n\n[[stack]]\ntask = \"twofeet\"\n\n[[stack]]\n{entry}")
}

const UNKNOWN_TASK: &str = "task = \"left_kick\"\ntarget = [0.3, 0.2, 0.7]\n";
const EMPTY_SCREW_TARGET: &str = "task = \"right_screw\"\ntarget = {}\n";
const GAZE_WITHOUT_POINT: &str = "task = \"gaze\"\ngain = 2.0\n";
const GRAB_2_VECTOR: &str = "task = \"right_grab\"\ntarget = [0.3, 0.2]\n";
const FINAL_OF_MISSING: &str = "task = \"left_grab\"\ntarget = { final_of = \"missing.toml\" }\n";
const MALFORMED: &str = "name = \"bad\"\n\n[[stack]\ntask = \"com\"\n";

fn robot() -> Robot {
    Robot::hrp2()
}

fn pool_error(tasks: &str) -> PoolError {
    let r = robot();
    Pool::from_toml(&pool_with(tasks), &r.model).expect_err("the pool must be refused")
}

fn scenario_error(text: &str) -> ScenarioError {
    let r = robot();
    scenario_error_in(text, &r, &Pool::humanoid(&r.model).unwrap())
}

fn scenario_error_in(text: &str, r: &Robot, pool: &Pool) -> ScenarioError {
    let mut s = match Scenario::from_toml(text, pool) {
        Err(e) => return e,
        Ok(s) => s,
    };
    let mut read = |rel: &str| -> Result<String, String> { Err(format!("cannot read {rel}")) };
    resolve_targets(r, pool, &mut s, &mut read).expect_err("the scenario must be refused")
}

fn assert_mentions(message: &str, words: &[&str]) {
    for w in words {
        assert!(message.contains(w), "'{message}' does not mention {w}");
    }
    assert!(!message.contains('\n'), "'{message}' is not one line");
}

// ------------------------------------------------------------------ pools

#[test]
fn pool_unknown_task_kind_names_task_and_field_kind() {
    let e = pool_error(UNKNOWN_KIND);
    match &e {
        PoolError::Task { task, field, .. } => {
            assert_eq!(task, "reach");
            assert_eq!(*field, "kind");
        }
        other => panic!("expected PoolError::Task, got {other:?}"),
    }
    assert_mentions(&e.to_string(), &["'reach'", "'kind'", "'grasp'"]);
}

#[test]
fn pool_unknown_frame_names_task_and_frame() {
    let e = pool_error(UNKNOWN_FRAME);
    match &e {
        PoolError::Task { task, field, .. } => {
            assert_eq!(task, "reach");
            assert_eq!(*field, "frame");
        }
        other => panic!("expected PoolError::Task, got {other:?}"),
    }
    assert_mentions(&e.to_string(), &["'reach'", "'frame'", "'right_palm'"]);
}

#[test]
fn pool_unknown_frame_in_frames_names_task_and_frame() {
    let e = pool_error(UNKNOWN_FEET);
    match &e {
        PoolError::Task { task, field, .. } => {
            assert_eq!(task, "feet");
            assert_eq!(*field, "frames");
        }
        other => panic!("expected PoolError::Task, got {other:?}"),
    }
    assert_mentions(&e.to_string(), &["'feet'", "'right_heel'"]);
}

#[test]
fn pool_unknown_contact_frame_names_contact_and_frame() {
    let r = robot();
    let text = "[[contact]]\nname = \"left_foot\"\nframe = \"left_toe\"\n";
    let e = Pool::from_toml(text, &r.model).expect_err("refused");
    match &e {
        PoolError::Task { task, field, .. } => {
            assert_eq!(task, "left_foot");
            assert_eq!(*field, "frame");
        }
        other => panic!("expected PoolError::Task, got {other:?}"),
    }
    assert_mentions(&e.to_string(), &["'left_foot'", "'left_toe'"]);
}

// -------------------------------------------------------------- scenarios

fn entry(e: &ScenarioError) -> (usize, &str, &'static str, &str) {
    match e {
        ScenarioError::Entry {
            index,
            task,
            field,
            problem,
        } => (*index, task.as_str(), *field, problem.as_str()),
        other => panic!("expected ScenarioError::Entry, got {other:?}"),
    }
}

#[test]
fn stack_entry_outside_the_pool_names_field_task() {
    let e = scenario_error(&scenario_with(UNKNOWN_TASK));
    let (index, task, field, problem) = entry(&e);
    assert_eq!((index, task, field), (2, "left_kick", "task"));
    // the message lists what the pool has
    assert!(problem.contains("right_grab"), "{problem}");
    assert_mentions(&e.to_string(), &["entry 2", "'left_kick'", "'task'"]);
}

#[test]
fn screw_target_table_without_fields_is_a_missing_target() {
    let e = scenario_error(&scenario_with(EMPTY_SCREW_TARGET));
    let (index, task, field, problem) = entry(&e);
    assert_eq!((index, task, field), (2, "right_screw", "target"));
    assert!(problem.contains("missing target"), "{problem}");
    assert_mentions(&e.to_string(), &["'right_screw'", "'target'"]);
}

#[test]
fn gaze_entry_without_point_names_field_point() {
    let r = robot();
    let pool = Pool::from_toml(&pool_with(GAZE_NO_POINT_POOL), &r.model).unwrap();
    assert!(!pool.task("gaze").unwrap().point_known);
    let e = scenario_error_in(&scenario_with(GAZE_WITHOUT_POINT), &r, &pool);
    let (index, task, field, problem) = entry(&e);
    assert_eq!((index, task, field), (2, "gaze", "point"));
    assert!(problem.contains("missing"), "{problem}");
    assert_mentions(&e.to_string(), &["'gaze'", "'point'"]);
}

#[test]
fn grab_with_a_2_vector_target_names_field_target() {
    let e = scenario_error(&scenario_with(GRAB_2_VECTOR));
    let (index, task, field, problem) = entry(&e);
    assert_eq!((index, task, field), (2, "right_grab", "target"));
    assert!(
        problem.contains("3-vector") && problem.contains("2 values"),
        "{problem}"
    );
    assert_mentions(&e.to_string(), &["'right_grab'", "'target'"]);
}

#[test]
fn final_of_an_unreadable_file_names_field_target_and_file() {
    let e = scenario_error(&scenario_with(FINAL_OF_MISSING));
    let (index, task, field, problem) = entry(&e);
    assert_eq!((index, task, field), (2, "left_grab", "target"));
    assert!(problem.contains("missing.toml"), "{problem}");
}

#[test]
fn malformed_toml_names_the_line() {
    let e = scenario_error(MALFORMED);
    match &e {
        ScenarioError::Toml(m) => assert_mentions(m, &["line 3"]),
        other => panic!("expected ScenarioError::Toml, got {other:?}"),
    }
    // Scenario::paths (what the CLI parses first) refuses it the same way
    assert!(matches!(
        Scenario::paths(MALFORMED),
        Err(ScenarioError::Toml(_))
    ));
}

// -------------------------------------------------------------------- CLI

#[cfg(feature = "cli")]
mod cli {
    use std::path::{Path, PathBuf};
    use std::process::Command;

    use super::*;

    struct Dir(PathBuf);

    impl Dir {
        fn new(case: &str) -> Dir {
            let d = std::env::temp_dir().join(format!(
                "revctl-scenario-errors-{}-{case}",
                std::process::id()
            ));
            let _ = std::fs::remove_dir_all(&d);
            std::fs::create_dir_all(&d).unwrap();
            Dir(d)
        }

        fn write(&self, name: &str, text: &str) -> PathBuf {
            let p = self.0.join(name);
            std::fs::write(&p, text).unwrap();
            p
        }
    }

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// Runs `revctl simulate --scenario FILE` and checks the refusal: exit
    /// code 2, nothing written, one stderr line mentioning every word.
    fn refused(dir: &Dir, scenario: &Path, words: &[&str]) {
        let out_csv = dir.0.join("out.csv");
        let out = Command::new(env!("CARGO_BIN_EXE_revctl"))
            .arg("simulate")
            .arg("--scenario")
            .arg(scenario)
            .arg("--out")
            .arg(&out_csv)
            .output()
            .expect("run revctl");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{}: exit status {:?}, stderr: {stderr}",
            scenario.display(),
            out.status
        );
        assert!(!stderr.contains("panicked"), "panic: {stderr}");
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), 1, "not one line on stderr: {stderr}");
        for w in words {
            assert!(
                lines[0].contains(w),
                "stderr '{}' does not mention {w}",
                lines[0]
            );
        }
        assert!(
            out.stdout.is_empty(),
            "stdout: {}",
            String::from_utf8_lossy(&out.stdout)
        );
        assert!(!out_csv.exists(), "a trajectory was written");
    }

    fn scenario_using_pool(pool_file: &str) -> String {
        format!(
            "name = \"bad\"\npool = \"{pool_file}\"\nduration = 0.1\n\n[[stack]]\ntask = \"reach\"\ntarget = [0.3, -0.3, 0.7]\n"
        )
    }

    #[test]
    fn unknown_task_kind_in_the_pool() {
        let d = Dir::new("kind");
        d.write("bad_kind_pool.toml", &pool_with(UNKNOWN_KIND));
        let s = d.write(
            "uses_bad_kind.toml",
            &scenario_using_pool("bad_kind_pool.toml"),
        );
        refused(
            &d,
            &s,
            &["bad_kind_pool.toml", "'reach'", "'kind'", "'grasp'"],
        );
    }

    #[test]
    fn unknown_frame_in_the_pool() {
        let d = Dir::new("frame");
        d.write("bad_frame_pool.toml", &pool_with(UNKNOWN_FRAME));
        let s = d.write(
            "uses_bad_frame.toml",
            &scenario_using_pool("bad_frame_pool.toml"),
        );
        refused(
            &d,
            &s,
            &["bad_frame_pool.toml", "'reach'", "'frame'", "'right_palm'"],
        );
    }

    #[test]
    fn stack_entry_outside_the_pool() {
        let d = Dir::new("task");
        let s = d.write("unknown_task.toml", &scenario_with(UNKNOWN_TASK));
        refused(&d, &s, &["unknown_task.toml", "'left_kick'", "'task'"]);
    }

    #[test]
    fn screw_target_without_fields() {
        let d = Dir::new("screw");
        let s = d.write(
            "empty_screw_target.toml",
            &scenario_with(EMPTY_SCREW_TARGET),
        );
        refused(
            &d,
            &s,
            &[
                "empty_screw_target.toml",
                "'right_screw'",
                "'target'",
                "missing target",
            ],
        );
    }

    #[test]
    fn gaze_without_point() {
        let d = Dir::new("gaze");
        d.write("gaze_pool.toml", &pool_with(GAZE_NO_POINT_POOL));
        let text = scenario_with(GAZE_WITHOUT_POINT).replacen(
            "duration",
            "pool = \"gaze_pool.toml\"\nduration",
            1,
        );
        let s = d.write("gaze_without_point.toml", &text);
        refused(&d, &s, &["gaze_without_point.toml", "'gaze'", "'point'"]);
    }

    #[test]
    fn grab_with_a_2_vector_target() {
        let d = Dir::new("grab");
        let s = d.write("grab_2_vector.toml", &scenario_with(GRAB_2_VECTOR));
        refused(&d, &s, &["grab_2_vector.toml", "'right_grab'", "'target'"]);
    }

    #[test]
    fn final_of_a_missing_file() {
        let d = Dir::new("final_of");
        let s = d.write("final_of_missing.toml", &scenario_with(FINAL_OF_MISSING));
        refused(
            &d,
            &s,
            &["final_of_missing.toml", "'target'", "missing.toml"],
        );
    }

    #[test]
    fn malformed_toml() {
        let d = Dir::new("malformed");
        let s = d.write("malformed.toml", MALFORMED);
        refused(&d, &s, &["malformed.toml", "line 3"]);
    }

    #[test]
    fn missing_scenario_file() {
        let d = Dir::new("missing");
        refused(
            &d,
            &d.0.join("no_such_scenario.toml"),
            &["no_such_scenario.toml"],
        );
    }
}
