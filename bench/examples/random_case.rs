//! Writes random stack `INDEX` of `SEED` (the case `evaluate --random`
//! draws, `random-INDEX`), with the joint noise `evaluate` adds (σ, noise
//! seed), as a recording, for `revctl analyze` to show its steps:
//! `cargo run --release -p revctl-bench --example random_case -- SEED INDEX SIGMA NOISE_SEED OUT.csv`.
use revctl::recording::write_recording;
use revctl::robot::Robot;
use revctl::task::Pool;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, what: &str| args.get(i).unwrap_or_else(|| panic!("{what}")).clone();
    let seed: u64 = arg(1, "SEED").parse().expect("SEED");
    let index: usize = arg(2, "INDEX").parse().expect("INDEX");
    let sigma: f64 = arg(3, "SIGMA").parse().expect("SIGMA");
    let noise_seed: u64 = arg(4, "NOISE_SEED").parse().expect("NOISE_SEED");
    let out = arg(5, "OUT");
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).expect("shipped pool");
    let case = revctl::sot::random_case(&robot, &pool, seed, index).expect("a random case");
    let model = &robot.model;
    let mut q = case.simulation.q.clone();
    if sigma > 0.0 {
        revctl::noise::add_joint_noise(&mut q, model.actuated_idx_q(), sigma, noise_seed);
    }
    let stack: Vec<String> = case.scenario.stack.iter().map(|e| e.name.clone()).collect();
    let meta = vec![
        ("robot".to_string(), "hrp2".to_string()),
        (
            "scenario".to_string(),
            format!("random-{index} of seed {seed}"),
        ),
        ("stack".to_string(), stack.join(",")),
        ("noise".to_string(), format!("{sigma}")),
    ];
    std::fs::write(
        &out,
        write_recording(&meta, model, &case.simulation.times, &q, None),
    )
    .expect("write");
    println!("{out}: stack {}", stack.join(", "));
}
