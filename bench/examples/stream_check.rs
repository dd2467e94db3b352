//! Streams the paper motions through the live recogniser and prints the
//! final hypotheses and per-sample cost:
//! `cargo run --release -p revctl-bench --example stream_check -- [SIGMA] [SMOOTH]`.
use revctl::window::{Stream, StreamSettings};
use revctl_bench::recognize_fixture::Fixture;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sigma: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let smooth: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    for name in ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"] {
        let f = Fixture::new(name, sigma);
        let pool = revctl::task::Pool::humanoid(&f.robot.model).unwrap();
        let mut s = Stream::new(
            f.robot.model.clone(),
            pool,
            StreamSettings {
                recognize: revctl::recognize::Settings {
                    smooth: (smooth > 0.0).then_some(smooth),
                    ..StreamSettings::default().recognize
                },
                ..StreamSettings::default()
            },
        );
        let mut want = f.stack.clone();
        want.sort();
        let mut last = Vec::new();
        let started = std::time::Instant::now();
        let mut worst = 0.0f64;
        for (t, q) in f.traj.times.iter().zip(&f.traj.q) {
            let t0 = std::time::Instant::now();
            if let Some(h) = s.push(*t, q).unwrap() {
                let names = s.pool().sorted_names(&h.active);
                if std::env::var_os("VERBOSE").is_some()
                    && (h.stamp * 200.0).round() as i64 % 50 == 0
                {
                    println!(
                        "  t={:.2} {:?} res {:?} norm0 {:.2e} final {:.2e} after {:?}",
                        h.stamp, names, h.residues, h.norm_initial, h.norm_final, h.norms_after
                    );
                }
                if h.switched {
                    println!(
                        "  {name}: switched at {:.3}, window {:?}",
                        h.stamp, h.window
                    );
                }
                last.push(names == want);
            }
            worst = worst.max(t0.elapsed().as_secs_f64());
        }
        let el = started.elapsed().as_secs_f64();
        let ok = last.iter().rev().take(20).filter(|x| **x).count();
        let total_ok = last.iter().filter(|x| **x).count();
        println!("{name}: last 20 exact {ok}/20, all {total_ok}/{}, switches {}, {:.1} us/sample, worst {:.0} us", last.len(), s.switches(), el / f.traj.q.len() as f64 * 1e6, worst * 1e6);
    }
}
