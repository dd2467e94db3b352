//! Generated robots and task pools for the scaling sweeps: subsets and
//! enlargements of the shipped pool, the shipped pool moved onto Talos'
//! frames, and a synthetic serial chain of any number of joints (URDF text)
//! with a pool on its links.

use anyhow::{anyhow, Context, Result};
use revctl::model::Model;
use revctl::task::Pool;
use toml::{Table, Value};

pub use revctl::task::HUMANOID_POOL;

/// The shipped pool on Talos (`config/pools/talos.toml`): the humanoid
/// pool's tasks on Talos' corresponding frames.
pub const TALOS_POOL: &str = include_str!("../../config/pools/talos.toml");

/// The frames a pool's contacts and tasks use, in the order they first
/// appear (the task frames the kinematics benches time).
pub fn pool_frames(pool_toml: &str) -> Vec<String> {
    let t: Table = pool_toml.parse().expect("a shipped pool is TOML");
    let mut out: Vec<String> = Vec::new();
    for key in ["contact", "task"] {
        for item in t.get(key).and_then(Value::as_array).into_iter().flatten() {
            let one = item.get("frame").into_iter();
            let many = item
                .get("frames")
                .and_then(Value::as_array)
                .into_iter()
                .flatten();
            for f in one.chain(many).filter_map(Value::as_str) {
                if !out.iter().any(|x| x == f) {
                    out.push(f.to_owned());
                }
            }
        }
    }
    out
}

fn shipped() -> Table {
    HUMANOID_POOL
        .parse::<Table>()
        .expect("the shipped pool is TOML")
}

fn tasks_of(t: &Table) -> Vec<Table> {
    t.get("task")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(|v| v.as_table().cloned()).collect())
        .unwrap_or_default()
}

fn with_tasks(mut t: Table, tasks: Vec<Table>) -> String {
    t.insert(
        "task".into(),
        Value::Array(tasks.into_iter().map(Value::Table).collect()),
    );
    toml::to_string(&t).expect("a pool serialises")
}

fn name_of(t: &Table) -> String {
    t.get("name")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_owned()
}

/// A pool of `size` tasks from the shipped one, as TOML: for `size` ≤ 9, the
/// tasks named in `first` (e.g. the motion's stack), then the others in file
/// order, cut at `size`; above 9, every task, then copies of the tasks in
/// file order renamed `<name>_copy<k>` until `size` (a copy has the same
/// kind, frames and model: a second, indistinguishable candidate).
pub fn humanoid_pool_of_size(size: usize, first: &[String]) -> Result<String> {
    let t = shipped();
    let all = tasks_of(&t);
    anyhow::ensure!(size >= 1, "a pool needs at least one task");
    let mut ordered: Vec<Table> = Vec::new();
    for name in first {
        let task = all
            .iter()
            .find(|x| name_of(x) == *name)
            .ok_or_else(|| anyhow!("no task '{name}' in the shipped pool"))?;
        ordered.push(task.clone());
    }
    for x in &all {
        if !first.contains(&name_of(x)) {
            ordered.push(x.clone());
        }
    }
    let mut out: Vec<Table> = ordered.iter().take(size).cloned().collect();
    let mut k = 0;
    while out.len() < size {
        let mut copy = all[k % all.len()].clone();
        let name = format!("{}_copy{}", name_of(&copy), k / all.len() + 1);
        copy.insert("name".into(), Value::String(name));
        copy.remove("description");
        out.push(copy);
        k += 1;
    }
    Ok(with_tasks(t, out))
}

/// The shipped pool on Talos ([`TALOS_POOL`]).
pub fn talos_pool() -> String {
    TALOS_POOL.to_owned()
}

/// URDF text of a fixed-base serial chain of `dof` revolute joints
/// (axes z, y, x in turn, 8 cm apart, 1 kg links, limits ±π), with a `tip`
/// link and a `camera` link fixed to the last one.
pub fn chain_urdf(dof: usize) -> String {
    let inertial = r#"<inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial>"#;
    let mut s = format!("<?xml version=\"1.0\"?>\n<robot name=\"chain{dof}\">\n");
    s.push_str(&format!("  <link name=\"link0\">{inertial}</link>\n"));
    for i in 1..=dof {
        let axis = ["0 0 1", "0 1 0", "1 0 0"][(i - 1) % 3];
        s.push_str(&format!(
            "  <joint name=\"j{i:02}\" type=\"revolute\"><parent link=\"link{}\"/><child link=\"link{i}\"/>\
             <origin xyz=\"0 0 0.08\" rpy=\"0 0 0\"/><axis xyz=\"{axis}\"/>\
             <limit lower=\"-3.14159\" upper=\"3.14159\" effort=\"100\" velocity=\"10\"/></joint>\n",
            i - 1
        ));
        s.push_str(&format!("  <link name=\"link{i}\">{inertial}</link>\n"));
    }
    for (name, xyz, rpy) in [
        ("tip", "0 0 0.08", "0 0 0"),
        ("camera", "0.03 0 0.05", "0 0.3 0"),
    ] {
        s.push_str(&format!(
            "  <joint name=\"{name}_joint\" type=\"fixed\"><parent link=\"link{dof}\"/><child link=\"{name}\"/>\
             <origin xyz=\"{xyz}\" rpy=\"{rpy}\"/></joint>\n  <link name=\"{name}\"/>\n"
        ));
    }
    s.push_str("</robot>\n");
    s
}

/// A 9-task pool on [`chain_urdf`]`(dof)`, the kinds of the shipped pool on
/// links along the chain: com; gaze from `camera`; grab and screw at `tip`
/// and at the middle link; head at ¾; chest at ¼; two_feet between the
/// links at ⅓ and ⅔. No contact (fixed base).
pub fn chain_pool(dof: usize) -> String {
    let at = |num: usize, den: usize| format!("link{}", (dof * num / den).max(1));
    format!(
        r#"name = "chain{dof}"

[[task]]
name = "com"
kind = "com"

[[task]]
name = "gaze"
kind = "gaze"
frame = "camera"
point = [1.0, 0.5, 0.5]

[[task]]
name = "twofeet"
kind = "two_feet"
frames = ["{third}", "{two_thirds}"]

[[task]]
name = "tip_grab"
kind = "grab"
frame = "tip"

[[task]]
name = "mid_grab"
kind = "grab"
frame = "{half}"

[[task]]
name = "tip_screw"
kind = "screw"
frame = "tip"

[[task]]
name = "mid_screw"
kind = "screw"
frame = "{half}"

[[task]]
name = "head"
kind = "head"
frame = "{three_quarters}"

[[task]]
name = "chest"
kind = "chest"
frame = "{quarter}"
"#,
        third = at(1, 3),
        two_thirds = at(2, 3),
        half = at(1, 2),
        three_quarters = at(3, 4),
        quarter = at(1, 4),
    )
}

/// Parses a pool TOML on a model, naming what it is in the error.
pub fn load_pool(text: &str, model: &Model, what: &str) -> Result<Pool> {
    Pool::from_toml(text, model).with_context(|| format!("generated pool for {what}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use revctl::robot::Robot;

    #[test]
    fn pool_sizes_are_met_and_names_unique() {
        let robot = Robot::hrp2();
        let first: Vec<String> = ["twofeet", "com", "left_grab", "right_grab"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for size in [4, 6, 9, 12, 16] {
            let text = humanoid_pool_of_size(size, &first).unwrap();
            let pool = load_pool(&text, &robot.model, "test").unwrap();
            assert_eq!(pool.tasks.len(), size);
            assert_eq!(pool.tasks[0].name, "twofeet");
        }
    }

    #[test]
    fn chain_pools_load() {
        for dof in [12, 60] {
            let robot = Robot::from_urdf(&chain_urdf(dof), false).unwrap();
            assert_eq!(robot.model.nv, dof);
            let pool = load_pool(&chain_pool(dof), &robot.model, "chain").unwrap();
            assert_eq!(pool.tasks.len(), 9);
        }
    }

    #[test]
    fn the_pools_give_their_task_frames_once_each_in_order() {
        assert_eq!(
            pool_frames(HUMANOID_POOL),
            [
                "left_sole",
                "head_camera",
                "right_sole",
                "left_hand",
                "right_hand",
                "head",
                "chest"
            ]
        );
        let talos = pool_frames(TALOS_POOL);
        assert_eq!(talos.len(), 7);
        assert_eq!(talos[0], "left_sole_link");
        assert!(talos.iter().any(|f| f == "rgbd_rgb_optical_frame"));
        // a pool's frames need not exist: they are names, checked by the loader
        assert!(pool_frames("name = \"empty\"\n").is_empty());
    }
}
