//! The recogniser's throughput fixture: a paper scenario simulated at 200 Hz
//! (3 s), recognised with the shipped 9-task pool.

use std::path::Path;

use revctl::recognize::{recognize, Recognition, Settings};
use revctl::recording::Trajectory;
use revctl::robot::Robot;
use revctl::sot::{resolve_targets, simulate, PinvSettings, Scenario};
use revctl::task::Pool;

/// A simulated motion ready to be recognised.
pub struct Fixture {
    /// Robot.
    pub robot: Robot,
    /// Pool.
    pub pool: Pool,
    /// The trajectory (positions only, optionally noisy).
    pub traj: Trajectory,
    /// The scenario's stack (task names).
    pub stack: Vec<String>,
}

impl Fixture {
    /// Scenario `name` of config/scenarios, with joint noise `sigma` (rad).
    pub fn new(name: &str, sigma: f64) -> Fixture {
        Fixture::with_dt(name, sigma, None)
    }

    /// As [`Fixture::new`], simulated with control period `dt` (s) instead
    /// of the scenario's (the same motion, sampled more or less densely).
    pub fn with_dt(name: &str, sigma: f64, dt: Option<f64>) -> Fixture {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios");
        let robot = Robot::hrp2();
        let pool = Pool::humanoid(&robot.model).expect("shipped pool");
        let text =
            std::fs::read_to_string(dir.join(format!("{name}.toml"))).expect("scenario file");
        let mut sc = Scenario::from_toml(&text, &pool).expect("scenario");
        if let Some(dt) = dt {
            sc.header.dt = dt;
        }
        let mut read = |p: &str| std::fs::read_to_string(dir.join(p)).map_err(|e| e.to_string());
        resolve_targets(&robot, &pool, &mut sc, &mut read).expect("targets");
        let q0 = robot.posture(&sc.header.posture).expect("posture").to_vec();
        let sim = simulate(
            &robot.model,
            &pool,
            &sc,
            &q0,
            sc.header.duration,
            PinvSettings::default(),
        )
        .expect("simulation");
        let mut q = sim.q;
        revctl::noise::add_joint_noise(&mut q, 7, sigma, 1);
        let stack = sc.stack.iter().map(|e| e.name.clone()).collect();
        Fixture {
            robot,
            pool,
            traj: Trajectory {
                times: sim.times,
                q,
                qdot: None,
            },
            stack,
        }
    }

    /// Runs the recogniser once.
    pub fn run(&self) -> Recognition {
        recognize(
            &self.robot.model,
            &self.pool,
            &self.traj,
            &Settings::default(),
        )
        .expect("recognition")
    }
}
