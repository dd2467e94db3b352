//! Exact-match rate of the recogniser on the paper scenarios under joint noise:
//! `cargo run --release -p revctl-bench --example noise_sweep -- SIGMA SEEDS`.
use revctl::recognize::{recognize, Settings};
use revctl_bench::recognize_fixture::Fixture;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sigma: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.001);
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut misses = Vec::new();
    let mut runs = 0;
    for name in ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"] {
        let clean = Fixture::new(name, 0.0);
        let mut want = clean.stack.clone();
        want.sort();
        for seed in 1..=seeds {
            let mut q = clean.traj.q.clone();
            revctl::noise::add_joint_noise(&mut q, 7, sigma, seed);
            let traj = revctl::recording::Trajectory {
                times: clean.traj.times.clone(),
                q,
                qdot: None,
            };
            let r =
                recognize(&clean.robot.model, &clean.pool, &traj, &Settings::default()).unwrap();
            let mut got = r.detected.clone();
            got.sort();
            runs += 1;
            if got != want {
                misses.push(format!("{name}/{seed}: {:?}", r.order));
            }
        }
    }
    println!(
        "sigma {sigma}: {}/{runs} exact; misses: {misses:?}",
        runs - misses.len()
    );
}
