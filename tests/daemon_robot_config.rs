//! daemon.toml's `[robot]` table refused at start, before any service is
//! created: one line `revctld: error: ...` naming the configuration file and
//! the key (and the file it names, where there is one), exit code 2.
#![cfg(feature = "cli")]

mod stream_support;

use std::fmt::Write as _;
use std::path::Path;

use stream_support::{Env, REVCTLD};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Runs `revctld --print-layout` on the test's daemon.toml with `table`
/// appended; asserts exit 2 and one line containing every needle.
fn refused(name: &str, table: &str, needles: &[&str]) {
    let env = Env::new(name, |t| t).var("ROS_PACKAGE_PATH", Path::new("/nonexistent"));
    env.append_config(table);
    let out = env
        .command(REVCTLD)
        .arg("--print-layout")
        .env_remove("AMENT_PREFIX_PATH")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
    assert!(err.starts_with("revctld: error: file "), "{name}: {err}");
    let config = env.config.display().to_string();
    for n in [config.as_str()].iter().chain(needles) {
        assert!(err.contains(n), "{name}: '{n}' not in: {err}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn a_missing_urdf_names_the_robot_toml_and_its_key() {
    refused(
        "missing-urdf",
        "\n[robot]\nmodel = \"absent.urdf\"\n",
        &["key 'robot.model'", "absent.urdf", "cannot read"],
    );
    let env = Env::new("missing-urdf-toml", |t| t);
    let robot = write(&env.dir, "bot.toml", "urdf = \"nowhere/bot.urdf\"\n");
    refused(
        "missing-urdf-toml",
        &format!("\n[robot]\nmodel = \"{robot}\"\n"),
        &[
            "key 'robot.model'",
            "bot.toml, key 'urdf'",
            "nowhere/bot.urdf",
            "cannot read",
        ],
    );
}

#[test]
fn a_package_uri_that_resolves_nowhere_names_the_package_and_the_search() {
    refused(
        "no-package",
        "\n[robot]\nmodel = \"package://no_such_robot_pkg/urdf/x.urdf\"\n",
        &[
            "key 'robot.model'",
            "package 'no_such_robot_pkg' found nowhere",
            "ROS_PACKAGE_PATH '/nonexistent'",
            "AMENT_PREFIX_PATH unset",
        ],
    );
}

#[test]
fn a_pool_frame_absent_from_the_urdf_names_the_pool_task_and_frame() {
    let env = Env::new("pool-frame", |t| t);
    let pool = std::fs::read_to_string(Path::new(ROOT).join("config/pools/humanoid.toml"))
        .unwrap()
        .replace("frame = \"head_camera\"", "frame = \"no_such_camera\"");
    let pool = write(&env.dir, "pool.toml", &pool);
    let robot = Path::new(ROOT).join("config/robots/hrp2.toml");
    refused(
        "pool-frame",
        &format!(
            "\n[robot]\nmodel = \"{}\"\npool = \"{pool}\"\n",
            robot.display()
        ),
        &[
            "key 'robot.pool'",
            "pool.toml",
            "task 'gaze', field 'frame'",
            "unknown frame 'no_such_camera' in robot 'hrp2'",
        ],
    );
}

#[test]
fn an_unknown_contact_names_the_key_and_the_pools_contacts() {
    let robot = Path::new(ROOT).join("config/robots/hrp2.toml");
    let pool = Path::new(ROOT).join("config/pools/humanoid.toml");
    refused(
        "contact",
        &format!(
            "\n[robot]\nmodel = \"{}\"\npool = \"{}\"\ncontact = \"right_foot\"\n",
            robot.display(),
            pool.display()
        ),
        &[
            "key 'robot.contact'",
            "no contact 'right_foot'",
            "known: left_foot",
        ],
    );
}

#[test]
fn nq_above_the_wires_capacity_is_refused() {
    // A chain of revolute joints one coordinate beyond the capacity (with
    // the free-flyer's 7).
    let joints = revctl::msg::MAX_NQ + 1 - 7;
    let mut urdf = String::from("<robot name=\"long_chain\">\n<link name=\"l0\"/>\n");
    for k in 1..=joints {
        let _ = writeln!(
            urdf,
            "<link name=\"l{k}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n<joint name=\"j{k}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{k}\"/><origin xyz=\"0 0 0.1\"/><axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>",
            k - 1
        );
    }
    urdf.push_str("</robot>\n");
    let env = Env::new("nq", |t| t);
    let path = write(&env.dir, "long.urdf", &urdf);
    let nq = format!(
        "robot 'long_chain' has nq {} and nv {}: more than the wire format's {} coordinates",
        revctl::msg::MAX_NQ + 1,
        revctl::msg::MAX_NQ,
        revctl::msg::MAX_NQ
    );
    write(
        &env.dir,
        "long.urdf.pool.toml",
        "name = \"chain\"\n[[contact]]\nname = \"base\"\nframe = \"l0\"\n[[task]]\nname = \"com\"\nkind = \"com\"\n",
    );
    refused(
        "nq",
        &format!("\n[robot]\nmodel = \"{path}\"\npool = \"{path}.pool.toml\"\n"),
        &["key 'robot.model'", &nq],
    );
}
