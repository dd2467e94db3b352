//! Resolving derived targets: `target = { final_of = "2a.toml" }` takes the
//! task's feature at the end of another scenario, by running it (paper
//! §V-C: 2b's left-hand target is 2a's final left-hand position).

use super::scenario::{Scenario, ScenarioError, Target};
use super::simulate::{feature_at, simulate};
use super::PinvSettings;
use crate::robot::Robot;
use crate::task::Pool;

/// Reads a scenario file named relative to the one referring to it.
pub type ReadScenario<'a> = dyn FnMut(&str) -> Result<String, String> + 'a;

/// Replaces every `final_of` target of `scenario` by the feature it names,
/// running the referenced scenarios (at most 4 levels deep).
pub fn resolve_targets(
    robot: &Robot,
    pool: &Pool,
    scenario: &mut Scenario,
    read: &mut ReadScenario<'_>,
) -> Result<(), ScenarioError> {
    resolve_depth(robot, pool, scenario, read, 0)
}

fn resolve_depth(
    robot: &Robot,
    pool: &Pool,
    scenario: &mut Scenario,
    read: &mut ReadScenario<'_>,
    depth: usize,
) -> Result<(), ScenarioError> {
    for k in 0..scenario.stack.len() {
        let Target::FinalOf(path) = scenario.stack[k].target.clone() else {
            continue;
        };
        let entry = &scenario.stack[k];
        let err = |problem: String| ScenarioError::Entry {
            index: k + 1,
            task: entry.name.clone(),
            field: "target",
            problem,
        };
        if depth >= 4 {
            return Err(err(format!("final_of '{path}' nests too deep (a cycle?)")));
        }
        let text = read(&path).map_err(|e| err(format!("final_of '{path}': {e}")))?;
        let mut other =
            Scenario::from_toml(&text, pool).map_err(|e| err(format!("final_of '{path}': {e}")))?;
        resolve_depth(robot, pool, &mut other, read, depth + 1)?;
        let q0 = robot
            .posture(&other.header.posture)
            .map_err(|e| err(format!("final_of '{path}': {e}")))?;
        let sim = simulate(
            &robot.model,
            pool,
            &other,
            q0,
            other.header.duration,
            PinvSettings::default(),
        )
        .map_err(|e| err(format!("final_of '{path}': {e}")))?;
        let last = sim.q.last().expect("a simulation has samples");
        let f = feature_at(&robot.model, pool, last, entry.task, entry.point)
            .map_err(|e| err(format!("final_of '{path}': {e}")))?;
        scenario.stack[k].target = Target::Fixed(f);
    }
    Ok(())
}
