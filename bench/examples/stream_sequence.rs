//! Streams the shipped sequence (config/scenarios/seq_reach_release.toml)
//! through the live recogniser; prints, per phase, the delay until the
//! hypothesis equals the phase's stack and the flicker inside the phase:
//! `cargo run --release -p revctl-bench --example stream_sequence -- [SIGMA] [SMOOTH] [FILE | random:SEED:INDEX]`.
use std::path::Path;

use revctl::robot::Robot;
use revctl::sot::{resolve_sequence_targets, simulate_sequence, PinvSettings, Sequence};
use revctl::task::Pool;
use revctl::window::{Stream, StreamSettings};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sigma: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let smooth: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let file = args
        .get(3)
        .cloned()
        .unwrap_or_else(|| "seq_reach_release.toml".into());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios");
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    // `random:SEED:INDEX`: the random sequence `evaluate --live` draws
    let sim = if let Some(spec) = file.strip_prefix("random:") {
        let (seed, index) = spec.split_once(':').expect("random:SEED:INDEX");
        let (seed, index) = (seed.parse().unwrap(), index.parse().unwrap());
        revctl::sot::random_sequence(&robot, &pool, seed, index, None)
            .unwrap()
            .simulation
    } else {
        let text = std::fs::read_to_string(dir.join(&file)).unwrap();
        let mut seq = Sequence::from_toml(&text, &pool).unwrap();
        let mut read = |p: &str| std::fs::read_to_string(dir.join(p)).map_err(|e| e.to_string());
        resolve_sequence_targets(&robot, &pool, &mut seq, &mut read).unwrap();
        let q0 = robot.posture(&seq.header.posture).unwrap().to_vec();
        simulate_sequence(&robot.model, &pool, &seq, &q0, PinvSettings::default()).unwrap()
    };
    let mut q = sim.q.clone();
    revctl::noise::add_joint_noise(&mut q, 7, sigma, 1);
    let pool2 = Pool::humanoid(&robot.model).unwrap();
    let mut s = Stream::new(
        robot.model.clone(),
        pool2,
        StreamSettings {
            recognize: revctl::recognize::Settings {
                smooth: (smooth > 0.0).then_some(smooth),
                ..StreamSettings::default().recognize
            },
            detect_switches: std::env::var_os("NOSW").is_none(),
            rebuild_budget: std::env::var("BUDGET")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(StreamSettings::default().rebuild_budget),
            hysteresis: std::env::var("HYST")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(StreamSettings::default().hysteresis),
            ..StreamSettings::default()
        },
    );
    let mut hyps: Vec<(f64, Vec<String>)> = Vec::new();
    for (t, qk) in sim.times.iter().zip(&q) {
        if let Some(h) = s.push(*t, qk).unwrap() {
            let names = s.pool().sorted_names(&h.active);
            if h.switched {
                println!("  window restarted at t={:.3}", h.stamp);
            }
            if std::env::var("TIMELINE")
                .ok()
                .and_then(|v| v.parse::<f64>().ok())
                .is_some_and(|a| {
                    h.stamp >= a
                        && h.stamp < a + 0.6
                        && ((h.stamp * 1000.0).round() as i64) % 10 == 0
                })
            {
                println!(
                    "  t={:.3} win=({:.3},{:.3}) n={} h={} sigma={:.2e} held={} E0={:.3e} Ef={:.3e} {:?}",
                    h.stamp, h.window.0, h.window.1, h.samples, s.half_width(), h.noise_sigma, h.held, h.norm_initial, h.norm_final, names
                );
            }
            hyps.push((h.stamp, names));
        }
    }
    for (k, (start, stack)) in sim.phases.iter().enumerate() {
        let end = sim.phases.get(k + 1).map_or(f64::INFINITY, |p| p.0);
        let mut want = stack.clone();
        want.sort();
        let inside: Vec<&(f64, Vec<String>)> = hyps
            .iter()
            .filter(|(t, _)| *t >= *start && *t < end)
            .collect();
        // first time from which the hypothesis equals the phase's stack until the phase ends
        let mut settled = None;
        for (i, (t, n)) in inside.iter().enumerate() {
            if *n == want && inside[i..].iter().all(|(_, m)| *m == want) {
                settled = Some(*t);
                break;
            }
        }
        let first_ok = inside.iter().find(|(_, n)| *n == want).map(|(t, _)| *t);
        let changes = inside.windows(2).filter(|w| w[0].1 != w[1].1).count();
        println!(
            "phase {k} at {start:.2} s {want:?}: first right after {:?} ms, settled after {:?} ms, {changes} changes inside, last {:?}",
            first_ok.map(|t| ((t - start) * 1e3).round()),
            settled.map(|t| ((t - start) * 1e3).round()),
            inside.last().map(|x| &x.1)
        );
    }
}
