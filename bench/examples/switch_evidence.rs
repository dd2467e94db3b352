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
//! test). For a swap (a phase that removes tasks and adds others) also
//! its release alone: against the run where the phase adds its tasks and
//! removes none; and each released task's error norm when released (a
//! converged task's release leaves little to see).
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
    let sim = simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default())
        .expect("simulates");
    let first = robot.model.actuated_idx_q();
    let spans = [0.05, 0.1, 0.15, 0.2, 0.3];
    let sigmas = [0.001, 0.002, 0.005];
    println!("{file}: z = {z}; d(T) at σ = 1 mrad; shortest T with d ≥ z at σ = 1, 2, 5 mrad");
    for k in 1..seq.phases.len() {
        let (t0, stack) = &sim.phases[k];
        // up to the next switch, where both runs change again
        let end = sim.phases.get(k + 1).map_or(f64::INFINITY, |p| p.0);
        // the stack before the switch goes on (later phases may
        // remove what phase k added)
        let mut before = seq.clone();
        before.phases.truncate(k + 1);
        let mut without = before.clone();
        without.phases.truncate(k);
        println!("switch at {t0:.2} s to {stack:?}:");
        // the tasks it releases: how far from their targets, how fast
        for span in sim.spans.iter().filter(|s| s.removed == Some(*t0)) {
            println!(
                "  releases {} (gain {:.2} 1/s): error {:.2e} when added, {:.2e} when released",
                span.name, span.gain, span.error_norms.0, span.error_norms.1
            );
        }
        let mut alternatives = vec![("the switch", without)];
        // a swap: its release alone, the tasks joining added all the same
        let phase = &seq.phases[k];
        if !phase.remove.is_empty() && !phase.add.is_empty() {
            let mut kept = before.clone();
            kept.phases[k].remove.clear();
            alternatives.push(("its release of the swap", kept));
        }
        for (what, alternative) in alternatives {
            let Ok(other) = simulate_sequence(
                &robot.model,
                &pool,
                &alternative,
                &q0,
                PinvSettings::default(),
            ) else {
                println!("  {what}: the alternative does not simulate");
                continue;
            };
            let d_at = parting(&sim, &other, first, *t0, end);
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
                "  {what}: d {}; d ≥ {z}: {}",
                row.join(", "),
                reach.join(" / ")
            );
        }
    }
}

/// `‖Δq‖` over the actuated coordinates of the samples of `a` and `b` in
/// `[t0, end)`, at each sample's time after `t0`.
fn parting(
    a: &revctl::sot::SequenceSimulation,
    b: &revctl::sot::SequenceSimulation,
    first: usize,
    t0: f64,
    end: f64,
) -> Vec<(f64, f64)> {
    let mut acc = 0.0;
    let mut d_at = Vec::new();
    for (i, &t) in a.times.iter().enumerate() {
        if t < t0 || t >= end || i >= b.q.len() {
            continue;
        }
        acc += a.q[i][first..]
            .iter()
            .zip(&b.q[i][first..])
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>();
        d_at.push((t - t0, acc.sqrt()));
    }
    d_at
}
