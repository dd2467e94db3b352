//! `revctl evaluate`: the command runs over the shipped scenarios with noise
//! and reports rates for all nine; random stacks (src/sot/random.rs) are
//! deterministic for a seed and every accepted draw meets the acceptance
//! conditions.

use std::process::Command;

use revctl::robot::Robot;
use revctl::sot::random::{
    case_rng, check, draw_stack, random_case, random_cases, BASE_TASKS, CONVERGED, EXTRA_TASKS,
    HELD_FINAL, HELD_INITIAL, MAX_EXTRA, POSTURE,
};
use revctl::sot::Target;
use revctl::task::Pool;

#[test]
fn evaluate_json_has_rates_for_the_nine_scenarios() {
    let out = Command::new(env!("CARGO_BIN_EXE_revctl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["evaluate", "--seeds", "2", "--noise", "0.001", "--json"])
        .output()
        .expect("revctl runs");
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let rates = v["rates"]["0.001"]
        .as_object()
        .expect("rates for σ = 0.001");
    assert_eq!(rates.len(), 9, "{rates:?}");
    for name in ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"] {
        let r = &rates[name];
        assert_eq!(r["runs"], 2, "{name}: {r}");
        let k = r["exact"].as_u64().unwrap();
        assert!(k <= 2, "{name}: {r}");
    }
    let total = &v["total"]["0.001"];
    assert_eq!(total["runs"], 18, "{total}");
    let exact: u64 = rates.values().map(|r| r["exact"].as_u64().unwrap()).sum();
    assert_eq!(total["exact"].as_u64().unwrap(), exact);
    let failures = v["failures"].as_array().expect("a failure list");
    assert_eq!(failures.len() as u64, 18 - exact);
}

#[test]
fn random_draws_are_deterministic_and_acceptable() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let model = &robot.model;
    let q0 = robot.posture(POSTURE).unwrap();
    let cases = random_cases(&robot, &pool, 5, 11).unwrap();
    // The whole case again, simulation included.
    let again = random_case(&robot, &pool, 11, 0).unwrap();
    assert_eq!(again.scenario, cases[0].scenario);
    assert_eq!(again.simulation.q, cases[0].simulation.q);
    assert_eq!(again.attempts, cases[0].attempts);
    for (i, a) in cases.iter().enumerate() {
        let sc = &a.scenario;
        assert_eq!(sc.header.name, format!("random-{i}"));
        assert_eq!(a.attempts, a.rejected.len() + 1);
        // Replaying the case's own stream gives the same draws.
        let mut rng = case_rng(11, i);
        let mut replay = None;
        for _ in 0..a.attempts {
            replay = Some(draw_stack(&mut rng, &pool, q0, &sc.header.name).unwrap());
        }
        let replay = replay.unwrap();
        assert_eq!(replay.stack, sc.stack, "case {i} differs on replay");
        assert_eq!(
            (replay.header.duration, replay.header.dt),
            (sc.header.duration, sc.header.dt)
        );

        // Composition.
        let names: Vec<&str> = sc.stack.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(&names[..2], &BASE_TASKS, "{names:?}");
        for e in &sc.stack[..2] {
            assert_eq!(e.target, Target::Hold);
        }
        let extra = &names[2..];
        assert!(!extra.is_empty() && extra.len() <= MAX_EXTRA, "{names:?}");
        assert!(extra.iter().all(|n| EXTRA_TASKS.contains(n)), "{names:?}");
        for hand in ["left", "right"] {
            let n = extra.iter().filter(|n| n.starts_with(hand)).count();
            assert!(n <= 1, "{names:?}");
        }
        assert!(
            !(extra.contains(&"gaze") && extra.contains(&"head")),
            "{names:?}"
        );
        for e in &sc.stack {
            assert!(
                e.gain * sc.header.duration >= 4.7 && e.gain <= 4.0,
                "{}",
                e.gain
            );
        }

        // Acceptance, on the case's simulation.
        let sim = &a.simulation;
        assert_eq!(
            sim.q.len(),
            (sc.header.duration / sc.header.dt).round() as usize + 1
        );
        check(&robot, &pool, sc, sim).unwrap();
        for q in &sim.q {
            for (c, &x) in q.iter().enumerate().skip(7) {
                assert!(
                    x >= model.lower_limit[c] && x <= model.upper_limit[c],
                    "case {i}: {} = {x}",
                    model.coordinate_names[c],
                );
            }
        }
        for step in &sim.reports {
            for (r, e) in step.iter().zip(&sc.stack) {
                assert_eq!(r.rank, pool.tasks[e.task].dim, "case {i}: {}", e.name);
            }
        }
        let mut driven = 0;
        for (&(e0, e1), e) in sim.error_norms.iter().zip(&sc.stack) {
            if e0 > HELD_INITIAL {
                driven += 1;
                assert!(e1 < CONVERGED * e0, "case {i}: {} {e0} -> {e1}", e.name);
            } else {
                assert!(e1 <= HELD_FINAL, "case {i}: {} drifted to {e1}", e.name);
            }
        }
        assert!(driven >= 1, "case {i}: nothing moves");
    }
    // Another seed, other draws.
    let a = draw_stack(&mut case_rng(11, 0), &pool, q0, "x").unwrap();
    let b = draw_stack(&mut case_rng(12, 0), &pool, q0, "x").unwrap();
    assert_ne!(a.stack, b.stack);
}
