//! `package://PKG/...` resolved as ROS does (client/src/load.rs, the one
//! resolver of revctl and revctld): ROS_PACKAGE_PATH entries crawled for
//! packages (by directory name or package.xml `<name>`, not inside another
//! package), then AMENT_PREFIX_PATH's `share/PKG`.

use std::path::{Path, PathBuf};
use std::process::Command;

const REVCTL: &str = env!("CARGO_BIN_EXE_revctl");

struct Tree(PathBuf);

impl Tree {
    fn new(name: &str) -> Tree {
        let d = std::env::temp_dir().join(format!("revctl-pkg-{}-{name}", std::process::id()));
        std::fs::remove_dir_all(&d).ok();
        std::fs::create_dir_all(&d).unwrap();
        Tree(d)
    }

    /// A package at `rel` named `name` in its package.xml, holding a URDF
    /// whose robot is called `robot`.
    fn package(&self, rel: &str, name: Option<&str>, robot: &str) -> PathBuf {
        let dir = self.0.join(rel);
        std::fs::create_dir_all(dir.join("urdf")).unwrap();
        if let Some(n) = name {
            std::fs::write(
                dir.join("package.xml"),
                format!("<?xml version=\"1.0\"?>\n<package format=\"3\">\n  <name>{n}</name>\n</package>\n"),
            )
            .unwrap();
        }
        let urdf = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("config/robots/hrp2.urdf"),
        )
        .unwrap()
        .replace(
            "<robot name=\"hrp2\">",
            &format!("<robot name=\"{robot}\">"),
        );
        std::fs::write(dir.join("urdf/bot.urdf"), urdf).unwrap();
        dir
    }
}

impl Drop for Tree {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

/// `revctl model --robot URI --layout --json` with these variables: the
/// robot's name, or the error line.
fn robot_name(uri: &str, ros: Option<&Path>, ament: Option<&Path>) -> Result<String, String> {
    let mut c = Command::new(REVCTL);
    c.args(["model", "--layout", "--json", "--robot", uri])
        .env_remove("ROS_PACKAGE_PATH")
        .env_remove("AMENT_PREFIX_PATH");
    if let Some(r) = ros {
        c.env("ROS_PACKAGE_PATH", r);
    }
    if let Some(a) = ament {
        c.env("AMENT_PREFIX_PATH", a);
    }
    let out = c.output().unwrap();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    Ok(v["robot"].as_str().unwrap().to_owned())
}

#[test]
fn ros_package_path_is_crawled_for_packages_by_directory_or_package_xml_name() {
    let t = Tree::new("crawl");
    t.package(
        "ws/src/group/my_description",
        Some("my_description"),
        "deep",
    );
    t.package("ws/src/renamed_dir", Some("xml_name"), "renamed");
    t.package("ws/src/plain", None, "plain");
    let ws = t.0.join("ws");
    let uri = |p: &str| format!("package://{p}/urdf/bot.urdf");
    assert_eq!(
        robot_name(&uri("my_description"), Some(&ws), None).unwrap(),
        "deep"
    );
    assert_eq!(
        robot_name(&uri("xml_name"), Some(&ws), None).unwrap(),
        "renamed"
    );
    // An entry that is the package itself.
    let pkg = ws.join("src/group/my_description");
    assert_eq!(
        robot_name(&uri("my_description"), Some(&pkg), None).unwrap(),
        "deep"
    );
    // A directory of that name directly in an entry, package.xml or not.
    assert_eq!(
        robot_name(&uri("plain"), Some(&ws.join("src")), None).unwrap(),
        "plain"
    );
}

#[test]
fn a_package_inside_another_is_not_found() {
    let t = Tree::new("nested");
    t.package("ws/outer", Some("outer"), "outer");
    t.package("ws/outer/sub/inner", Some("inner"), "inner");
    let e = robot_name("package://inner/urdf/bot.urdf", Some(&t.0.join("ws")), None).unwrap_err();
    assert!(e.contains("package 'inner' found nowhere"), "{e}");
}

#[test]
fn ament_prefix_path_is_searched_after_ros_package_path() {
    let t = Tree::new("ament");
    t.package("prefix/share/both", Some("both"), "from_ament");
    t.package("prefix/share/ament_only", Some("ament_only"), "ament_only");
    t.package("ros/both", Some("both"), "from_ros");
    let (ros, prefix) = (t.0.join("ros"), t.0.join("prefix"));
    let uri = |p: &str| format!("package://{p}/urdf/bot.urdf");
    assert_eq!(
        robot_name(&uri("both"), Some(&ros), Some(&prefix)).unwrap(),
        "from_ros"
    );
    assert_eq!(
        robot_name(&uri("both"), None, Some(&prefix)).unwrap(),
        "from_ament"
    );
    assert_eq!(
        robot_name(&uri("ament_only"), Some(&ros), Some(&prefix)).unwrap(),
        "ament_only"
    );
    let e = robot_name(&uri("absent"), Some(&ros), Some(&prefix)).unwrap_err();
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(
        e.contains("package 'absent' found nowhere")
            && e.contains(&format!("ROS_PACKAGE_PATH '{}'", ros.display()))
            && e.contains(&format!("AMENT_PREFIX_PATH '{}'", prefix.display())),
        "{e}"
    );
}
