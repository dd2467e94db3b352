//! Pushes paper motion 2b (looped) through the streaming recogniser at
//! 1 kHz, one hypothesis per sample, the configurations computed up front,
//! and prints the mean cost per sample — a steady loop to profile:
//! `perf record --call-graph dwarf target/release/examples/ingest_profile [SECONDS]`.
//! `INGEST_TIMES=FILE`: per-sample push times as CSV instead;
//! `EVALUATOR_ONLY=1`: the task evaluator alone, repeatedly;
//! `PREPARE=1`: `Stream::prepare` after each push, as the daemon does
//! (the mean of both, and of the push alone, printed);
//! `PACED=FILE`: the samples arrive in real time, one per period (a
//! spin-wait on the clock, no transport), each pushed when it has arrived
//! (the latency is from its arrival to its hypothesis) and the time until
//! the next one spent in `prepare` (`PACED_UNTIL=1`: `prepare_until`,
//! stopping once the next has arrived, as revctld does); the latencies as
//! CSV `t,latency_ns,prepare_ns`.
use std::hint::black_box;
use std::time::Instant;

use revctl::robot::Robot;
use revctl::task::Pool;
use revctl::window::{Stream, StreamSettings};
use revctl_bench::motion::LoopedMotion;

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let rate = 1000.0;
    let robot = Robot::hrp2();
    let motion = LoopedMotion::paper("2b", 1.0 / rate, 1.0);
    let samples = (seconds * rate) as usize;
    let mut q = vec![0.0; robot.model.nq];
    let qs: Vec<Vec<f64>> = (0..samples)
        .map(|k| {
            motion.sample_into(&robot.model, k as f64 / rate, &mut q);
            q.clone()
        })
        .collect();
    if let Some(path) = std::env::var_os("PACED") {
        paced(&robot, &qs, rate, &path);
        return;
    }
    if let Some(path) = std::env::var_os("INGEST_TIMES") {
        per_sample(&robot, &qs, rate, &path);
        return;
    }
    if std::env::var_os("EVALUATOR_ONLY").is_some() {
        for _ in 0..20 {
            evaluator_only(&robot, &qs);
            fk_only(&robot, &qs);
        }
        return;
    }
    // three passes over the same samples; the fastest is the least disturbed
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let pool = Pool::humanoid(&robot.model).expect("shipped pool");
        let mut stream = Stream::new(robot.model.clone(), pool, StreamSettings::default());
        let prepare = std::env::var_os("PREPARE").is_some();
        let start = Instant::now();
        let mut hypotheses = 0usize;
        let mut in_push = std::time::Duration::ZERO;
        for (k, q) in qs.iter().enumerate() {
            let t0 = Instant::now();
            if black_box(stream.push(k as f64 / rate, q).expect("valid sample")).is_some() {
                hypotheses += 1;
            }
            if prepare {
                in_push += t0.elapsed();
                stream.prepare();
            }
        }
        let per = start.elapsed().as_secs_f64() / samples as f64;
        if prepare {
            println!(
                "push alone (prepared ahead): {:.2} µs per sample",
                in_push.as_secs_f64() / samples as f64 * 1e6
            );
        }
        best = best.min(per);
        println!(
            "{samples} samples, {hypotheses} hypotheses, {:.2} µs per sample, {} switches",
            per * 1e6,
            stream.switches()
        );
    }
    println!("fastest pass: {:.2} µs per sample", best * 1e6);
    evaluator_only(&robot, &qs);
    fk_only(&robot, &qs);
}

fn evaluator_only(robot: &Robot, qs: &[Vec<f64>]) {
    let pool = Pool::humanoid(&robot.model).expect("shipped pool");
    let mut ev = revctl::task::Evaluator::new(&robot.model, &pool);
    let start = Instant::now();
    for q in qs {
        ev.update(&robot.model, &pool, q, &[]).expect("valid");
        black_box(ev.stacked());
    }
    println!(
        "evaluator alone: {:.2} µs per sample",
        start.elapsed().as_secs_f64() / qs.len() as f64 * 1e6
    );
}

fn fk_only(robot: &Robot, qs: &[Vec<f64>]) {
    let mut data = revctl::model::Data::new(&robot.model);
    let mut jac = nalgebra::Matrix6xX::zeros(robot.model.nv);
    let frame = robot
        .model
        .frame_id("r_sole")
        .or_else(|_| robot.model.frame_id("right_sole"))
        .ok();
    let start = Instant::now();
    for q in qs {
        let kin = revctl::model::forward_kinematics(&robot.model, &mut data, q).expect("valid");
        if let Some(f) = frame {
            for _ in 0..10 {
                kin.frame_jacobian(f, &mut jac);
                black_box(&jac);
            }
        }
    }
    println!(
        "forward kinematics + 10 frame Jacobians: {:.2} µs per sample (frame found: {})",
        start.elapsed().as_secs_f64() / qs.len() as f64 * 1e6,
        frame.is_some()
    );
}

/// Per-sample push time (one pass, back to back) written as CSV `t,ns`
/// to the file named by `INGEST_TIMES`, for finding where the tail sits.
fn per_sample(robot: &Robot, qs: &[Vec<f64>], rate: f64, path: &std::ffi::OsStr) {
    let pool = Pool::humanoid(&robot.model).expect("shipped pool");
    let mut stream = Stream::new(robot.model.clone(), pool, StreamSettings::default());
    let prepare = std::env::var_os("PREPARE").is_some();
    let mut out = String::from("t,ns,held,prepare_ns\n");
    for (k, q) in qs.iter().enumerate() {
        let t = k as f64 / rate;
        let t0 = Instant::now();
        let h = black_box(stream.push(t, q).expect("valid sample"));
        let ns = t0.elapsed().as_nanos();
        let t1 = Instant::now();
        if prepare {
            stream.prepare();
        }
        let prep = t1.elapsed().as_nanos();
        out += &format!("{t},{ns},{},{prep}\n", h.is_some_and(|h| h.held));
    }
    std::fs::write(path, out).expect("write");
}

/// The samples in real time (`PACED`): each pushed once its arrival time
/// has come, the hypothesis taken, then `prepare` (or `prepare_until` the
/// next arrival, `PACED_UNTIL`) while waiting for the next; the latency of
/// each sample from its arrival to its hypothesis, CSV `t,latency_ns,prepare_ns`.
fn paced(robot: &Robot, qs: &[Vec<f64>], rate: f64, path: &std::ffi::OsStr) {
    let pool = Pool::humanoid(&robot.model).expect("shipped pool");
    let mut stream = Stream::new(robot.model.clone(), pool, StreamSettings::default());
    let until = std::env::var_os("PACED_UNTIL").is_some();
    let period = std::time::Duration::from_secs_f64(1.0 / rate);
    let mut out = String::from("t,latency_ns,prepare_ns\n");
    let start = Instant::now() + period;
    for (k, q) in qs.iter().enumerate() {
        let arrival = start + period * k as u32;
        while Instant::now() < arrival {
            std::hint::spin_loop();
        }
        let t = k as f64 / rate;
        black_box(stream.push(t, q).expect("valid sample"));
        let latency = arrival.elapsed().as_nanos();
        let t1 = Instant::now();
        let next = arrival + period;
        if until {
            stream.prepare_until(|| Instant::now() >= next);
        } else {
            stream.prepare();
        }
        out += &format!("{t},{latency},{}\n", t1.elapsed().as_nanos());
    }
    std::fs::write(path, out).expect("write");
}
