//! How much a sequence's joint angles say about each of its switches: the
//! bound that no recogniser beats, however it works.
//!
//! For every switch `k` of a sequence, the sequence is simulated again
//! without that phase and those after it (the stack of phase `k − 1`
//! goes on). Up to the
//! switch both runs are the same; after it their joint angles part by
//! `Δq(t)`. Under white joint-angle noise σ, telling the two runs apart
//! from the samples in `[tₖ, tₖ + T]` is at best the matched filter of a
//! known signal: its normal deviate is `d(T) = ‖Δq‖ / σ`, the norm over
//! every actuated coordinate of every sample in the span. A detector that
//! knows neither the switch's instant nor the run it would have been
//! does worse. Printed: `d(T)` at 1 mrad for a few spans (it scales as
//! 1/σ), and the shortest span where `d` reaches `z` at each σ (at the
//! stream's confidence `z` = 5 a false switch is a 3·10⁻⁷ event per
//! test).
//!
//! `cargo run --release -p revctl-bench --example switch_evidence -- [FILE | random:SEED:INDEX] [Z]`
//! (FILE under config/scenarios, default seq_reach_release.toml;
//! `random:SEED:INDEX` the random sequence `evaluate --live` draws).
use std::path::Path;

use revctl::robot::Robot;
use revctl::sot::{resolve_sequence_targets, simulate_sequence, PinvSettings, Sequence};
use revctl::task::Pool;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "seq_reach_release.toml".into());
    let z: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios");
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).expect("shipped pool");
    let seq = if let Some(spec) = file.strip_prefix("random:") {
        let (seed, index) = spec.split_once(':').expect("random:SEED:INDEX");
        let (seed, index) = (seed.parse().expect("seed"), index.parse().expect("index"));
        revctl::sot::random_sequence(&robot, &pool, seed, index, None)
            .expect("a random sequence")
            .sequence
    } else {
        let text = std::fs::read_to_string(dir.join(&file)).expect("sequence file");
        let mut seq = Sequence::from_toml(&text, &pool).expect("a sequence");
        let mut read = |p: &str| std::fs::read_to_string(dir.join(p)).map_err(|e| e.to_string());
        resolve_sequence_targets(&robot, &pool, &mut seq, &mut read).expect("targets");
        seq
    };
    let q0 = robot
        .posture(&seq.header.posture)
        .expect("posture")
        .to_vec();
    let simulate = |s: &Sequence| {
        simulate_sequence(&robot.model, &pool, s, &q0, PinvSettings::default()).expect("simulates")
    };
    let sim = simulate(&seq);
    let first = robot.model.actuated_idx_q();
    let spans = [0.05, 0.1, 0.15, 0.2, 0.3];
    let sigmas = [0.001, 0.002, 0.005];
    println!("{file}: z = {z}; d(T) at σ = 1 mrad; shortest T with d ≥ z at σ = 1, 2, 5 mrad");
    for k in 1..seq.phases.len() {
        // the stack before the switch goes on (later phases may
        // remove what phase k added)
        let mut without = seq.clone();
        without.phases.truncate(k);
        let other = simulate(&without);
        let (t0, stack) = &sim.phases[k];
        // up to the next switch, where both runs change again
        let end = sim.phases.get(k + 1).map_or(f64::INFINITY, |p| p.0);
        let mut acc = 0.0;
        let mut d_at: Vec<(f64, f64)> = Vec::new();
        for (i, &t) in sim.times.iter().enumerate() {
            if t < *t0 || t >= end {
                continue;
            }
            acc += sim.q[i][first..]
                .iter()
                .zip(&other.q[i][first..])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>();
            d_at.push((t - t0, acc.sqrt()));
        }
        let at = |span: f64| {
            d_at.iter()
                .take_while(|(dt, _)| *dt <= span + 1e-9)
                .last()
                .map_or(0.0, |x| x.1)
        };
        let row: Vec<String> = spans
            .iter()
            .map(|&s| format!("{:.0} ms {:.1}", s * 1e3, at(s) / 0.001))
            .collect();
        let reach: Vec<String> = sigmas
            .iter()
            .map(|&sigma| {
                d_at.iter()
                    .find(|(_, d)| d / sigma >= z)
                    .map_or("never".into(), |(dt, _)| format!("{:.0} ms", dt * 1e3))
            })
            .collect();
        println!(
            "switch at {t0:.2} s to {stack:?}:\n  d: {}\n  d ≥ {z}: {}",
            row.join(", "),
            reach.join(" / ")
        );
    }
}
