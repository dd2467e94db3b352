//! The streaming recogniser (src/window/): the paper motions sample by
//! sample, a sequence with task switches, and refused samples.

use std::path::Path;

use revctl::robot::Robot;
use revctl::sot::{
    resolve_sequence_targets, resolve_targets, simulate, simulate_sequence, PinvSettings, Scenario,
    Sequence, SequenceSimulation, Simulation,
};
use revctl::task::Pool;
use revctl::window::{SampleError, Stream, StreamSettings};

fn dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios")
}

fn stream(robot: &Robot) -> Stream {
    Stream::new(
        robot.model.clone(),
        Pool::humanoid(&robot.model).unwrap(),
        StreamSettings::default(),
    )
}

/// The shipped sequence `seq_reach_release.toml`, simulated.
fn reach_and_release(robot: &Robot) -> SequenceSimulation {
    reach_and_release_at(robot, None)
}

/// The same, at control period `dt` instead of its own.
fn reach_and_release_at(robot: &Robot, dt: Option<f64>) -> SequenceSimulation {
    let pool = Pool::humanoid(&robot.model).unwrap();
    let text = std::fs::read_to_string(dir().join("seq_reach_release.toml")).unwrap();
    let mut seq = Sequence::from_toml(&text, &pool).unwrap();
    if let Some(dt) = dt {
        seq.set_dt(dt).unwrap();
    }
    let mut read = |p: &str| std::fs::read_to_string(dir().join(p)).map_err(|e| e.to_string());
    resolve_sequence_targets(robot, &pool, &mut seq, &mut read).unwrap();
    simulate_sequence(
        &robot.model,
        &pool,
        &seq,
        robot.posture(&seq.header.posture).unwrap(),
        PinvSettings::default(),
    )
    .unwrap()
}

/// Paper motion `name` (config/scenarios/NAME.toml), resolved and simulated.
fn paper_motion(robot: &Robot, pool: &Pool, name: &str) -> (Scenario, Simulation) {
    let text = std::fs::read_to_string(dir().join(format!("{name}.toml"))).unwrap();
    let mut sc = Scenario::from_toml(&text, pool).unwrap();
    let mut read = |p: &str| std::fs::read_to_string(dir().join(p)).map_err(|e| e.to_string());
    resolve_targets(robot, pool, &mut sc, &mut read).unwrap();
    let sim = simulate(
        &robot.model,
        pool,
        &sc,
        robot.posture(&sc.header.posture).unwrap(),
        sc.header.duration,
        PinvSettings::default(),
    )
    .unwrap();
    (sc, sim)
}

fn names(s: &Stream, active: &[usize]) -> Vec<String> {
    let mut v: Vec<String> = active
        .iter()
        .map(|&i| s.pool().tasks[i].name.clone())
        .collect();
    v.sort();
    v
}

#[test]
fn paper_motions_streamed_end_with_their_stack() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    for name in ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"] {
        let (sc, sim) = paper_motion(&robot, &pool, name);
        let mut want: Vec<String> = sc.stack.iter().map(|e| e.name.clone()).collect();
        want.sort();
        let mut s = stream(&robot);
        let mut hyps = Vec::new();
        for (t, q) in sim.times.iter().zip(&sim.q) {
            if let Some(h) = s.push(*t, q).unwrap() {
                hyps.push(names(&s, &h.active));
            }
        }
        let good = hyps.iter().filter(|h| **h == want).count();
        assert!(
            hyps.iter().rev().take(20).all(|h| *h == want),
            "motion {name}: last hypotheses {:?}",
            &hyps[hyps.len() - 3..]
        );
        // no flicker: every hypothesis once the first exact one appeared is exact
        let first = hyps.iter().position(|h| *h == want).unwrap();
        assert_eq!(
            good,
            hyps.len() - first,
            "motion {name}: flicker after the first exact hypothesis"
        );
    }
}

/// Paper motion 4b under 1 mrad (seed 2, as `revctl simulate --noise
/// 0.001 --seed 2`): the greedy order takes a head, a right hand and the
/// chest for what the CoM task does; the minimal explanation's exchange
/// (`recognize::select`) puts the CoM back, and the stream ends, as
/// `analyze` does, with the stack.
#[test]
fn motion_4b_under_noise_ends_with_its_com() {
    let (last, want) = paper_motion_streamed_under_noise("4b", 2);
    assert_eq!(last.as_ref(), Some(&want));
}

/// Paper motion `name` under 1 mrad of noise (`seed`, as `revctl simulate
/// --noise 0.001 --seed S`), streamed: the last hypothesis' tasks, and
/// the scenario's stack (both sorted).
fn paper_motion_streamed_under_noise(name: &str, seed: u64) -> (Option<Vec<String>>, Vec<String>) {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let (sc, mut sim) = paper_motion(&robot, &pool, name);
    revctl::noise::add_joint_noise(&mut sim.q, robot.model.actuated_idx_q(), 1e-3, seed);
    let mut want: Vec<String> = sc.stack.iter().map(|e| e.name.clone()).collect();
    want.sort();
    let mut s = stream(&robot);
    let mut last = None;
    for (t, q) in sim.times.iter().zip(&sim.q) {
        if let Some(h) = s.push(*t, q).unwrap() {
            last = Some(names(&s, &h.active));
        }
    }
    (last, want)
}

/// Paper motion 5b under 1 mrad (seed 16, as `revctl simulate --noise
/// 0.001 --seed 16`): the right hand converges (exactly exponentially)
/// while the robot is still, and the held hypothesis' drift test dropped
/// it at 1.965 s, its behaviour at the recognised gain (2.108 for 2) taken
/// as exact; with the rate's error counted the stream ends, as `analyze`
/// does, with the stack. (Seed 5 still loses it, to the stop test.)
#[test]
fn motion_5b_under_noise_keeps_its_converging_hand() {
    let (last, want) = paper_motion_streamed_under_noise("5b", 16);
    assert_eq!(last.as_ref(), Some(&want));
}

#[test]
fn sequence_switches_are_followed_within_300_ms_without_flicker() {
    let robot = Robot::hrp2();
    let sim = reach_and_release(&robot);
    let mut s = stream(&robot);
    let mut hyps: Vec<(f64, Vec<String>)> = Vec::new();
    for (t, q) in sim.times.iter().zip(&sim.q) {
        if let Some(h) = s.push(*t, q).unwrap() {
            hyps.push((h.stamp, names(&s, &h.active)));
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
        let first = inside
            .iter()
            .position(|(_, n)| *n == want)
            .unwrap_or_else(|| panic!("phase {k}: never {want:?}"));
        let delay = inside[first].0 - start;
        eprintln!("phase {k} at {start} s: right after {:.0} ms", delay * 1e3);
        assert!(delay <= 0.3, "phase {k}: {delay} s after the switch");
        assert!(
            inside[first..].iter().all(|(_, n)| *n == want),
            "phase {k}: flicker inside the phase"
        );
    }
}

/// Phase `phase` of `seq_reach_release` at control period `dt` (its own
/// if `None`), under `sigma` rad of joint noise (seed `seed`): the delay
/// from the phase's start to its first right hypothesis, and the share of
/// right ones from there to the phase's end; `None` if never right.
fn phase_under_noise(dt: Option<f64>, sigma: f64, seed: u64, phase: usize) -> Option<(f64, f64)> {
    phase_read(dt, phase, |q| {
        revctl::noise::add_joint_noise(q, 7, sigma, seed)
    })
}

/// The same with the joint angles read through `sensors`.
fn phase_read(
    dt: Option<f64>,
    phase: usize,
    sensors: impl Fn(&mut [Vec<f64>]),
) -> Option<(f64, f64)> {
    phase_read_every(dt, phase, 1, sensors)
}

/// The same with a hypothesis every `hop` samples.
fn phase_read_every(
    dt: Option<f64>,
    phase: usize,
    hop: usize,
    sensors: impl Fn(&mut [Vec<f64>]),
) -> Option<(f64, f64)> {
    phase_read_stamped(dt, phase, hop, sensors, |t| t.to_vec())
}

/// The same with the samples stamped by `stamps` (of their true times).
fn phase_read_stamped(
    dt: Option<f64>,
    phase: usize,
    hop: usize,
    sensors: impl Fn(&mut [Vec<f64>]),
    stamps: impl Fn(&[f64]) -> Vec<f64>,
) -> Option<(f64, f64)> {
    let robot = Robot::hrp2();
    let mut sim = reach_and_release_at(&robot, dt);
    sensors(&mut sim.q);
    sim.times = stamps(&sim.times);
    phase_found(&robot, &sim, None, hop, phase)
}

/// Phase `phase` of the simulated `sim` streamed with a hypothesis every
/// `hop` samples, its samples carrying the velocities `qdot` if some: as
/// [`phase_read`].
fn phase_found(
    robot: &Robot,
    sim: &SequenceSimulation,
    qdot: Option<&[Vec<f64>]>,
    hop: usize,
    phase: usize,
) -> Option<(f64, f64)> {
    let (s, hyps) = stream_all(robot, sim, qdot, hop);
    phase_of(&s, &hyps, sim, phase)
}

/// Every hypothesis of `sim` streamed with a hypothesis every `hop`
/// samples (its samples carrying `qdot` if some), and the stream after.
fn stream_all(
    robot: &Robot,
    sim: &SequenceSimulation,
    qdot: Option<&[Vec<f64>]>,
    hop: usize,
) -> (Stream, Vec<revctl::window::Hypothesis>) {
    let mut s = Stream::new(
        robot.model.clone(),
        Pool::humanoid(&robot.model).unwrap(),
        StreamSettings {
            hop,
            ..StreamSettings::default()
        },
    );
    let mut out = Vec::new();
    for (k, (t, q)) in sim.times.iter().zip(&sim.q).enumerate() {
        let v = qdot.map(|v| v[k].as_slice());
        out.extend(s.push_state(*t, q, v).unwrap());
    }
    (s, out)
}

/// Phase `phase` of `sim` in the hypotheses `hyps` of stream `s`: the
/// delay from its start to its first right hypothesis, and the share of
/// right ones from there to its end; `None` if never right.
fn phase_of(
    s: &Stream,
    hyps: &[revctl::window::Hypothesis],
    sim: &SequenceSimulation,
    phase: usize,
) -> Option<(f64, f64)> {
    let (start, stack) = sim.phases[phase].clone();
    let end = sim.phases.get(phase + 1).map_or(f64::INFINITY, |p| p.0);
    let mut want = stack;
    want.sort();
    let inside: Vec<(f64, Vec<String>)> = hyps
        .iter()
        .filter(|h| h.stamp >= start && h.stamp < end)
        .map(|h| (h.stamp, names(s, &h.active)))
        .collect();
    let first = inside.iter().position(|(_, n)| *n == want)?;
    let right = inside[first..].iter().filter(|(_, n)| *n == want).count();
    Some((
        inside[first].0 - start,
        right as f64 / (inside.len() - first) as f64,
    ))
}

/// A phase's first right hypothesis within `max_delay` s of its start,
/// and at least `min_share` right from there (`found` from
/// [`phase_read`]; `what` names the run).
fn assert_phase(found: Option<(f64, f64)>, what: &str, max_delay: f64, min_share: f64) {
    eprintln!("{what}: {found:?}");
    let (delay, share) = found.unwrap_or_else(|| panic!("{what}: never right"));
    assert!(
        delay <= max_delay,
        "{what}: right {delay} s after the switch"
    );
    assert!(
        share >= min_share,
        "{what}: right {share} after the first right one"
    );
}

/// After the release of the right hand at 4 s, under 1 mrad of noise.
fn release_under_noise(dt: Option<f64>, seed: u64) -> (f64, f64) {
    phase_under_noise(dt, 1e-3, seed, 2)
        .unwrap_or_else(|| panic!("never right after the release (seed {seed})"))
}

/// Under 5 mrad at 200 Hz the left reach joining at 2 s is found within
/// the 300 ms: the selection over a noise-fitted window changes
/// its order and subsets every hop, and within the hop's rebuild budget it
/// never completed (the phase-0 hypothesis was held through the whole
/// phase for seed 2); a stream now completes one after 50 ms without. The
/// reach joins a converged stack, whose hypothesis is held: the window
/// restarts when the newest 0.1 s move beyond the noise
/// (`resumed_switch`). The new window's first selections have no motion
/// of the converged right hand to see (0.32 and 0.345 s until they did);
/// the right hand is now kept from before the switch while its coordinates
/// do not move (`Stream::carry`): 0.105 and 0.125 s.
#[test]
fn a_task_joining_under_5_mrad_is_found() {
    for seed in 1..=2 {
        let found = phase_under_noise(None, 5e-3, seed, 1);
        assert_phase(found, &format!("seed {seed}"), 0.3, 0.9);
    }
}

/// Random sequence `index` of seed 1 (as `evaluate --live` draws it),
/// noise-free, streamed: phase `phase` as [`phase_of`].
fn random_phase(index: usize, phase: usize) -> Option<(f64, f64)> {
    random_phase_under_noise(index, phase, 0.0)
}

/// The same under `sigma` rad of joint noise (seed 1, as `evaluate
/// --live`'s first).
fn random_phase_under_noise(index: usize, phase: usize, sigma: f64) -> Option<(f64, f64)> {
    let (robot, sim) = noisy_random_sequence(index, sigma);
    let (s, hyps) = stream_all(&robot, &sim, None, 1);
    phase_of(&s, &hyps, &sim, phase)
}

/// Random sequence `index` of seed 1 (`evaluate --live`'s), simulated,
/// under `sigma` rad of joint noise (seed 1).
fn noisy_random_sequence(index: usize, sigma: f64) -> (Robot, SequenceSimulation) {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let mut sim = revctl::sot::random_sequence(&robot, &pool, 1, index, None)
        .unwrap()
        .simulation;
    revctl::noise::add_joint_noise(&mut sim.q, robot.model.actuated_idx_q(), sigma, 1);
    (robot, sim)
}

/// A switch keeps the tasks of the hypothesis before it whose coordinates
/// do not move, or move beyond what the selected tasks explain
/// (`Stream::carry`), and only those. Random sequence 4 adds
/// the left hand's reach at 3.55 s to a stack whose gaze has converged:
/// the new window has no motion of the gaze to see, and its selection
/// left it out for 160 ms; kept, the stack is right after 40 ms. The
/// gaze's own slow motion shows after 90 ms, before the window's selection
/// takes it (its two dimensions among the free ones): dropped there, the
/// gaze was out for 70 ms (97 % right from the first right hypothesis);
/// kept while the selected tasks do not explain its motion, 100 %. Random
/// sequence 2 releases the gaze at 6.45 s as the right hand's reach
/// joins: the gaze moves with what the reach does to the head, and the
/// released gaze is left out 85 ms after the switch (40 ms when nothing
/// was kept: a converged task's release costs the time its coordinates
/// take to move beyond the noise).
#[test]
fn a_switch_keeps_the_tasks_whose_coordinates_do_not_move() {
    assert_phase(random_phase(4, 2), "join (random 4)", 0.05, 0.99);
    assert_phase(random_phase(2, 3), "swap (random 2)", 0.1, 0.98);
}

/// A task joining a converged stack with little motion of its own,
/// against the window's peak, restarts the window once the newest 0.1 s
/// move significantly more than the 0.1 s before (`resumed_switch`).
/// Random sequence 6 brings the gaze back at 4.05 s as the right hand,
/// converged since its reach at 1.7 s, is released; random sequence 11
/// does the same with the left hand at 3.85 s. The gaze's motion stayed
/// under a tenth of the reaches' peak rates, the hypothesis was held, and
/// neither phase was ever right (0.1 and 1 mrad); now after 100 and
/// 135 ms.
#[test]
fn a_task_joining_a_converged_stack_with_little_motion_is_found() {
    assert_phase(
        random_phase_under_noise(6, 2, 1e-4),
        "random 6, 0.1 mrad",
        0.15,
        0.95,
    );
    assert_phase(
        random_phase_under_noise(11, 2, 1e-3),
        "random 11, 1 mrad",
        0.15,
        0.95,
    );
}

/// Under 1 mrad at 200 Hz the left reach joining at 2 s is right within
/// the 150 ms: the first selection after the switch, over 10
/// outputs, took head and chest for the centre of mass for 55-60 ms
/// (160 and 165 ms for seeds 1 and 2) until the previous hypothesis'
/// tasks became the selection's prior (`Evidence::prior`).
#[test]
fn a_task_joining_under_1_mrad_is_found_within_150_ms() {
    for seed in 1..=4 {
        let found = phase_under_noise(None, 1e-3, seed, 1);
        assert_phase(found, &format!("seed {seed}"), 0.15, 0.98);
    }
}

/// The release of the right hand at 4 s, under 1 mrad of noise at 1 kHz:
/// the hand hardly moves (1 mm in the first 0.3 s), no velocity test sees
/// it; the stop test does (src/window/release.rs: the joint motion that
/// only the hand explained stops), within the 150 ms for each of
/// four noise seeds, and the hypothesis then stays right. Measured with
/// the Jacobians at each sample as predicted from the samples before it
/// (`recognize::samples::jacobian_configuration`): 74, 104, 114 and 64 ms
/// with the behaviours fitted once per release test (73, 103, 113 and
/// 63 ms when each stop test fitted its own; at the mean of each sample and its neighbours 73, 123, 113 and 93 ms;
/// seed 3 took 65 ms with the Jacobians at the noisy sample; over
/// `evaluate --live --dt 0.001 --seeds 16` the largest delay is 133 ms,
/// 123 ms at the mean, 163 ms at the noisy sample).
#[test]
fn a_released_task_leaves_the_hypothesis_under_noise() {
    for seed in 1..=4 {
        let (delay, share) = release_under_noise(Some(0.001), seed);
        eprintln!("seed {seed}: {delay} s, {share}");
        assert!(
            delay <= 0.15,
            "seed {seed}: right {delay} s after the release"
        );
        assert!(
            share >= 0.98,
            "seed {seed}: right {share} of the hypotheses after the first right one"
        );
    }
}

/// The same at the sequence's 200 Hz, where the hand's drift over the
/// first 0.3 s (0.3 mm on average) is within a sample's noise (0.8 mm):
/// the feature's drift alone took 0.32–0.39 s; the stop test, in the
/// joints' quiet directions, finds the release within 0.25 s for every
/// seed (0.190, 0.120, 0.220 and 0.175 s for seeds 1–4).
#[test]
fn a_released_task_leaves_the_hypothesis_under_noise_at_200_hz() {
    for seed in 1..=4 {
        let (delay, share) = release_under_noise(None, seed);
        eprintln!("seed {seed}: delay {delay:.3} s, right {share:.3}");
        assert!(
            delay <= 0.25,
            "seed {seed}: right {delay} s after the release"
        );
        assert!(
            share >= 0.98,
            "seed {seed}: right {share} after the first right one"
        );
    }
}

/// A hypothesis every 2 to 5 samples (`hop`, as revctld's `[window] hop`)
/// still tests for a release every 10 ms: with the test at outputs whose
/// index was a multiple of the period's 2 samples, hops of 2 and 4 never
/// tested (or always), and the release at 4 s was never found.
#[test]
fn a_released_task_is_found_whatever_the_hop() {
    for hop in 2..=5 {
        let found = phase_read_every(None, 2, hop, |q| {
            revctl::noise::add_joint_noise(q, 7, 1e-3, 1)
        });
        assert_phase(found, &format!("hop {hop}"), 0.25, 0.98);
    }
}

/// Stamps off the sampling instants by up to 10 % of the period (a
/// controller stamping at send time), with 1 mrad of noise: every phase
/// as without jitter (the stream differentiates over the mean period of
/// the samples it holds, not the stamps' differences). Measured: seeds 1
/// and 2 as without jitter (0.12/0.105/0.215 s and 0.11/0.105/0.115 s).
#[test]
fn jittered_stamps_are_one_more_noise() {
    for seed in 1..=2 {
        for phase in 0..3 {
            let jittered = phase_read_stamped(
                None,
                phase,
                1,
                |q| revctl::noise::add_joint_noise(q, 7, 1e-3, seed),
                |t| revctl::noise::jitter_stamps(t, 0.1, seed),
            );
            let plain = phase_under_noise(None, 1e-3, seed, phase);
            eprintln!("seed {seed} phase {phase}: {jittered:?}, without jitter {plain:?}");
            let ((delay, share), (plain_delay, _)) = (
                jittered.unwrap_or_else(|| panic!("seed {seed}: phase {phase} never right")),
                plain.expect("right without jitter"),
            );
            // the delay is read on the jittered stamps: up to a tenth of a
            // period (0.5 ms) off the sampling instant
            assert!(
                delay <= plain_delay + 0.02 + 0.1 * 0.005,
                "seed {seed}, phase {phase}: right after {delay} s, {plain_delay} s without jitter"
            );
            assert!(share >= 0.98, "seed {seed}, phase {phase}: right {share}");
        }
    }
}

/// Lost samples (a controller's late cycle, a dropped message: a step of
/// two periods) are slots on the line between their neighbours, as a
/// bag's are: they restart no window. Without that, on the noise-free
/// sequence with every 97th sample lost, each loss was a velocity jump (its
/// increment over two periods read as one): 15 switches instead of 3.
#[test]
fn lost_samples_are_no_switch() {
    let robot = Robot::hrp2();
    let sim = reach_and_release(&robot);
    let mut lossy = sim.clone();
    let kept = |k: &usize| k % 97 != 50;
    lossy.q = (0..sim.q.len())
        .filter(kept)
        .map(|k| sim.q[k].clone())
        .collect();
    lossy.times = (0..sim.times.len())
        .filter(kept)
        .map(|k| sim.times[k])
        .collect();
    assert!(lossy.q.len() + 10 < sim.q.len(), "samples lost");
    let (plain, plain_hyps) = stream_all(&robot, &sim, None, 1);
    let (lost, lost_hyps) = stream_all(&robot, &lossy, None, 1);
    assert_eq!(
        lost.filled() as usize,
        sim.q.len() - lossy.q.len(),
        "lost samples filled"
    );
    assert_eq!(plain.filled(), 0, "nothing filled without losses");
    assert_eq!(
        lost.switches(),
        plain.switches(),
        "restarts with lost samples"
    );
    for phase in 0..sim.phases.len() {
        let (delay, share) = phase_of(&lost, &lost_hyps, &lossy, phase)
            .unwrap_or_else(|| panic!("phase {phase} never right with lost samples"));
        let (plain_delay, _) = phase_of(&plain, &plain_hyps, &sim, phase).expect("right");
        eprintln!("phase {phase}: {delay} s, {share} right; {plain_delay} s without losses");
        assert!(
            delay <= plain_delay + 0.02,
            "phase {phase}: right after {delay} s"
        );
        assert!(share >= 0.98, "phase {phase}: right {share}");
    }
}

/// Measured velocities (a controller's `FLAG_VELOCITIES`) at most as
/// noisy as the differentiated angles are the outputs' velocities, one
/// sample behind, unsmoothed: exact ones on noise-free angles find the
/// switches of `seq_reach_release` within 50 ms (40 / 50 ms, the start
/// 75 ms, as the angles); with
/// 1 mrad on the angles (whose smoothing gives 0.0099 rad/s) and exact or
/// 0.005 rad/s velocities the joins within 100 ms (measured 45–75 ms), the
/// release within 250 ms (210 / 130 ms for seeds 1 / 2 at 0.005 rad/s, as
/// the angles' 215 / 115 ms; the issue asks for 150). The stop test sums
/// the angles' increments, not the velocities (whose sum walks): on the
/// velocities it never found the release. Noisier velocities (0.05 rad/s
/// at 1 mrad) change nothing: the stream differentiates the angles, with
/// the same hypotheses as without velocities.
#[test]
fn measured_velocities_follow_the_sequence() {
    let robot = Robot::hrp2();
    let sim = reach_and_release(&robot);
    for (sigma, sigma_v, seed) in [
        (0.0, 0.0, 0),
        (1e-3, 0.0, 1),
        (1e-3, 0.005, 1),
        (1e-3, 0.005, 2),
    ] {
        let mut noisy = sim.clone();
        revctl::noise::add_joint_noise(&mut noisy.q, 7, sigma, seed);
        revctl::noise::add_velocity_noise(&mut noisy.qdot, sigma_v, seed);
        let (s, hyps) = stream_all(&robot, &noisy, Some(&noisy.qdot), 1);
        let what = format!("{sigma} rad, {sigma_v} rad/s, seed {seed}");
        assert!(s.measured_velocities(), "{what}: the velocities used");
        for phase in 0..3 {
            let found = phase_of(&s, &hyps, &noisy, phase);
            let bound = match (sigma > 0.0, phase) {
                // the start: the noise estimate (7 samples) and 10 outputs
                (false, 0) => 0.08,
                (false, _) => 0.06,
                (true, 2) => 0.25,
                (true, _) => 0.1,
            };
            assert_phase(found, &format!("{what}, phase {phase}"), bound, 0.98);
        }
    }
    let mut noisy = sim.clone();
    revctl::noise::add_joint_noise(&mut noisy.q, 7, 1e-3, 1);
    revctl::noise::add_velocity_noise(&mut noisy.qdot, 0.05, 1);
    let (s, with) = stream_all(&robot, &noisy, Some(&noisy.qdot), 1);
    assert!(
        !s.measured_velocities(),
        "0.05 rad/s at 1 mrad: the angles used"
    );
    let (_, without) = stream_all(&robot, &noisy, None, 1);
    assert!(
        with == without,
        "0.05 rad/s at 1 mrad: as without velocities"
    );
}

/// A sample whose velocities are the wrong count or not finite is refused
/// with the joint named, and the stream goes on; samples that start or
/// stop carrying velocities restart it (one window, one source).
#[test]
fn measured_velocities_are_checked_and_one_source_per_window() {
    let robot = Robot::hrp2();
    let mut s = stream(&robot);
    let q = robot.posture("half_sitting").unwrap().to_vec();
    let n = robot.model.nv - 6;
    let v = vec![0.0; n];
    s.push_state(0.0, &q, Some(&v)).unwrap();
    let short = s.push_state(0.005, &q, Some(&v[..n - 1]));
    assert!(
        matches!(&short, Err(SampleError::Model(e)) if e.to_string().contains("joint velocity")),
        "{short:?}"
    );
    let mut nan = v.clone();
    nan[3] = f64::NAN;
    let e = s.push_state(0.005, &q, Some(&nan)).unwrap_err().to_string();
    let joint = &robot.model.joints[robot.model.column_joint[6 + 3]].name;
    assert!(e.contains(joint.as_str()), "{e}");
    // a still robot: no noise in either, the velocities are the motion
    for k in 1..20 {
        s.push_state(0.005 * k as f64, &q, Some(&v)).unwrap();
    }
    assert!(s.measured_velocities());
    assert!(!s.is_empty());
    // the angles only from here: a new stream, no output yet
    s.push(0.1, &q).unwrap();
    assert!(!s.measured_velocities());
    assert_eq!(s.len(), 0);
}

/// Through 12- and 14-bit joint encoders (quanta of 1.5 and 0.38 mrad):
/// the stream dequantises the staircase of the slow joints
/// (src/recognize/dequantise.rs) and adds no task while the hand reaches
/// and while the second hand joins (before, 12 bits gave gaze, head and a
/// screw for a grab: 29.9 % right); both phases within 150 ms and then
/// right throughout. The release at 4 s is not asserted: a converged
/// hand's release moves no joint by a 12-bit quantum within 0.15 s, and
/// neither encoder's is found yet (docs/live.md).
#[test]
fn quantised_joint_states_add_no_task() {
    let robot = Robot::hrp2();
    for bits in [12, 14] {
        for phase in 0..2 {
            let found = phase_read(None, phase, |q| {
                revctl::noise::quantize_joints(&robot.model, q, bits)
            });
            eprintln!("{bits} bits, phase {phase}: {found:?}");
            let (delay, share) =
                found.unwrap_or_else(|| panic!("{bits} bits: phase {phase} never right"));
            assert!(
                delay <= 0.15,
                "{bits} bits: phase {phase} right after {delay} s"
            );
            assert!(
                share == 1.0,
                "{bits} bits: phase {phase} right {share} of the time after"
            );
        }
    }
}

#[test]
fn refused_samples_leave_the_stream_working() {
    let robot = Robot::hrp2();
    let mut s = stream(&robot);
    let q = robot.posture("half_sitting").unwrap().to_vec();
    s.push(0.0, &q).unwrap();
    s.push(0.005, &q).unwrap();
    let mut nan = q.clone();
    nan[12] = f64::NAN;
    assert!(matches!(s.push(0.010, &nan), Err(SampleError::Model(_))));
    assert!(matches!(
        s.push(0.010, &q[..36]),
        Err(SampleError::Model(_))
    ));
    assert!(matches!(
        s.push(0.001, &q),
        Err(SampleError::TimeNotIncreasing { .. })
    ));
    assert!(s.push(0.010, &q).is_ok());
}

/// `Stream::prepare` between samples (the daemon's idle time) does the
/// next sample's Jacobians, projector chain, rebuild and slide ahead: the
/// hypotheses must be the same, bit for bit, as without it — through task
/// switches (window restarts, order changes, bounded rebuilds), refused
/// samples between `prepare` and `push`, repeated `prepare` calls, uneven
/// time steps, and with smoothed velocities.
#[test]
fn prepared_samples_give_the_same_hypotheses() {
    let robot = Robot::hrp2();
    let sim = reach_and_release(&robot);
    for smooth in [None, Some(0.02)] {
        let settings = StreamSettings {
            recognize: revctl::recognize::Settings {
                smooth,
                ..StreamSettings::default().recognize
            },
            ..StreamSettings::default()
        };
        let new = || {
            Stream::new(
                robot.model.clone(),
                Pool::humanoid(&robot.model).unwrap(),
                settings,
            )
        };
        let (mut plain, mut ahead) = (new(), new());
        let (mut held, mut switched, mut hypotheses) = (0, 0, 0);
        for (k, (t, q)) in sim.times.iter().zip(&sim.q).enumerate() {
            // uneven steps: every 5th sample a little late
            let t = t + if k % 5 == 0 { 1e-4 } else { 0.0 };
            if k % 13 == 0 {
                let mut nan = q.clone();
                nan[10] = f64::NAN;
                assert!(ahead.push(t, &nan).is_err());
                ahead.prepare();
            }
            let a = plain.push(t, q).unwrap();
            let b = ahead.push(t, q).unwrap();
            assert_eq!(a, b, "smooth {smooth:?}: sample {k} at {t} s");
            if let Some(h) = &a {
                hypotheses += 1;
                held += h.held as usize;
                switched += h.switched as usize;
            }
            ahead.prepare();
            if k % 7 == 0 {
                ahead.prepare();
            }
        }
        eprintln!(
            "smooth {smooth:?}: {hypotheses} hypotheses, {held} held, {switched} after a switch"
        );
        assert!(hypotheses > 100 && held > 0 && switched > 0);
        assert_eq!(plain.switches(), ahead.switches());
    }
}

/// The "one core" check: the stream's hypothesis over a window
/// (one selection at its end, no switch test) and `analyze`'s result on the
/// same samples give the same detected set, and fitted gains within
/// [`GAIN_AGREEMENT`], on the nine paper motions at 1 mrad. The stream's
/// window ends its smoothing lag before the newest sample and its first
/// outputs wait for the noise estimate, so the two see nearly, not
/// exactly, the same outputs.
/// The same at 1 kHz under 1 mrad, where a release test takes one unit
/// per sample over the samples after its hop (`release_work`), between
/// them when `prepare` is called: the hypotheses are the same, and the
/// release at 4 s is found within the 150 ms (114 ms; 65 ms with
/// the Jacobians at the noisy sample, whose seed-3 noise happened to
/// favour it: see `a_released_task_leaves_the_hypothesis_under_noise`).
#[test]
fn prepared_samples_give_the_same_hypotheses_at_1_khz() {
    let robot = Robot::hrp2();
    let mut sim = reach_and_release_at(&robot, Some(0.001));
    revctl::noise::add_joint_noise(&mut sim.q, 7, 1e-3, 3);
    let (mut plain, mut ahead) = (stream(&robot), stream(&robot));
    let mut released_at = None;
    for (k, (t, q)) in sim.times.iter().zip(&sim.q).enumerate() {
        let a = plain.push(*t, q).unwrap();
        let b = ahead.push(*t, q).unwrap();
        assert_eq!(a, b, "sample {k} at {t} s");
        if let Some(h) = &a {
            if *t >= 4.0 && released_at.is_none() && h.active.len() == 3 {
                released_at = Some(*t);
            }
        }
        if k % 3 != 0 {
            ahead.prepare();
        }
    }
    let at = released_at.expect("the release found");
    eprintln!("released at {at} s");
    assert!(at <= 4.15, "released at {at} s");
}

/// A real-time caller (`Stream::prepare_until`, the daemon's) at 1 kHz
/// under 1 mrad, as in the test before: called after every sample and never
/// stopped, the hypotheses are those without it; stopped before a step
/// now and then and missing every fourth sample (a sample that came
/// early), or stopped at once every time (a caller always behind), a
/// hypothesis still comes every sample and the release at 4 s is found
/// within 30 ms of the caller on time (4.114 s; 4.126 and 4.122 s): the
/// shares owed are done at the next calls.
#[test]
fn a_late_real_time_caller_still_has_the_release_found() {
    let robot = Robot::hrp2();
    let mut sim = reach_and_release_at(&robot, Some(0.001));
    revctl::noise::add_joint_noise(&mut sim.q, 7, 1e-3, 3);
    let released = |late: &dyn Fn(usize, usize) -> bool, skip: &dyn Fn(usize) -> bool| {
        let (mut plain, mut timed) = (stream(&robot), stream(&robot));
        let (mut same, mut hypotheses, mut released_at) = (true, 0, None);
        for (k, (t, q)) in sim.times.iter().zip(&sim.q).enumerate() {
            let a = plain.push(*t, q).unwrap();
            let b = timed.push(*t, q).unwrap();
            same &= a == b;
            if let Some(h) = &b {
                hypotheses += 1;
                if *t >= 4.0 && released_at.is_none() && h.active.len() == 3 {
                    released_at = Some(*t);
                }
            }
            if !skip(k) {
                let mut step = 0;
                timed.prepare_until(|| {
                    step += 1;
                    late(k, step)
                });
            }
        }
        (same, hypotheses, released_at)
    };
    let (same, on_time, at) = released(&|_, _| false, &|_| false);
    eprintln!("on time: released at {at:?} s");
    assert!(
        same,
        "never stopped, the hypotheses are those without prepare"
    );
    let on_time_at = at.expect("the release found");
    type Late<'a> = &'a dyn Fn(usize, usize) -> bool;
    type Skip<'a> = &'a dyn Fn(usize) -> bool;
    let cases: [(&str, Late, Skip); 2] = [
        ("late", &|k, step| (k + step) % 3 == 0, &|k| k % 4 == 3),
        ("always behind", &|_, _| true, &|_| false),
    ];
    for (name, late, skip) in cases {
        let (_, hypotheses, at) = released(late, skip);
        eprintln!("{name}: {hypotheses} hypotheses (on time {on_time}), released at {at:?} s");
        assert_eq!(hypotheses, on_time, "{name}");
        let at = at.unwrap_or_else(|| panic!("{name}: the release found"));
        assert!(
            (at - on_time_at).abs() <= 0.03,
            "{name}: released at {at} s, on time at {on_time_at} s"
        );
    }
}

#[test]
fn the_stream_and_analyze_agree_on_the_same_window() {
    agree_on_the_same_window(None);
}

/// With the velocities measured (a controller's `FLAG_VELOCITIES`, a
/// recording's `v.` columns; 0.005 rad/s of white noise on them, less than
/// the smoothed angles' 0.0099 rad/s at 1 mrad), both use
/// them, each sample's own.
#[test]
fn the_stream_and_analyze_agree_on_measured_velocities() {
    agree_on_the_same_window(Some(0.005));
}

/// The stream's hypothesis over the first 1.5 s of each paper motion at
/// 1 mrad and the batch's detected set and gains over the same samples;
/// with `velocity_noise`, both read the commanded velocities with that
/// noise (rad/s).
fn agree_on_the_same_window(velocity_noise: Option<f64>) {
    use revctl::recognize::{recognize, Settings};
    use revctl::recording::Trajectory;
    const GAIN_AGREEMENT: f64 = 0.2;
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let (mut same, mut total, mut worst_gain) = (0, 0, 0.0f64);
    for name in ["1a", "2a", "2b", "3a", "3b", "4a", "4b", "5a", "5b"] {
        let (sc, sim) = paper_motion(&robot, &pool, name);
        // a held task (no motion) has no gain to fit
        let moving: Vec<&str> = sc
            .stack
            .iter()
            .filter(|e| e.target != revctl::sot::Target::Hold)
            .map(|e| e.name.as_str())
            .collect();
        for seed in [1, 2] {
            let mut q = sim.q.clone();
            revctl::noise::add_joint_noise(&mut q, 7, 1e-3, seed);
            // the first 1.5 s: the stream's window holds all of it
            let n = sim.times.iter().filter(|&&t| t <= 1.5 + 1e-9).count();
            let qdot = velocity_noise.map(|sigma| {
                let mut v = sim.qdot[..n].to_vec();
                revctl::noise::add_velocity_noise(&mut v, sigma, seed);
                v
            });
            let traj = Trajectory {
                times: sim.times[..n].to_vec(),
                q: q[..n].to_vec(),
                qdot,
            };
            let batch = recognize(&robot.model, &pool, &traj, &Settings::default()).unwrap();
            let mut s = Stream::new(
                robot.model.clone(),
                Pool::humanoid(&robot.model).unwrap(),
                StreamSettings {
                    window: 2.0,
                    hop: usize::MAX,
                    detect_switches: false,
                    ..StreamSettings::default()
                },
            );
            for (k, (t, qk)) in traj.times.iter().zip(&traj.q).enumerate() {
                let v = traj.qdot.as_ref().map(|v| v[k].as_slice());
                s.push_state(*t, qk, v).unwrap();
            }
            assert_eq!(s.measured_velocities(), velocity_noise.is_some());
            assert_eq!(batch.smooth_half_width == 0, velocity_noise.is_some());
            let h = s.hypothesis().expect("a hypothesis");
            assert!(
                !h.held,
                "{name} seed {seed}: a selection, not a held hypothesis"
            );
            let mut want = batch.detected.clone();
            want.sort();
            let got = names(&s, &h.active);
            total += 1;
            if got == want {
                same += 1;
                for (&task, &gain) in h.active.iter().zip(&h.gains) {
                    let tname = &s.pool().tasks[task].name;
                    if !moving.contains(&tname.as_str()) {
                        continue;
                    }
                    if let Some(step) = batch.steps.iter().find(|st| &st.task == tname) {
                        let rel = (gain - step.rate).abs() / step.rate.abs().max(1e-9);
                        worst_gain = worst_gain.max(rel);
                        assert!(
                            rel <= GAIN_AGREEMENT,
                            "{name} seed {seed}: {tname} gain {gain:.3} live, {:.3} batch",
                            step.rate
                        );
                    }
                }
            } else {
                eprintln!("{name} seed {seed}: live {got:?}, analyze {want:?}");
            }
        }
    }
    eprintln!(
        "same detected set {same}/{total}, worst gain difference {:.1} %",
        100.0 * worst_gain
    );
    assert_eq!(
        same, total,
        "same detected set on {same} of {total} windows"
    );
}

/// A week into a session at 1 kHz (6.048e8 samples, t = 604 800 s) the
/// stamps keep 1.2e-10 s of resolution: the same motion and noise stamped
/// from there give the same hypotheses as stamped from 0 (issue 13: long
/// runs stay exact; the counters are u64, 3e10 weeks at 1 kHz).
#[test]
fn a_week_into_a_session_the_hypotheses_are_the_same() {
    const WEEK: f64 = 7.0 * 24.0 * 3600.0;
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let (_, mut sim) = paper_motion(&robot, &pool, "2b");
    revctl::noise::add_joint_noise(&mut sim.q, 7, 1e-3, 5);
    let run = |offset: f64| {
        let mut s = stream(&robot);
        let mut hyps = Vec::new();
        for (t, q) in sim.times.iter().zip(&sim.q) {
            if let Some(h) = s.push(offset + t, q).unwrap() {
                hyps.push(h);
            }
        }
        hyps
    };
    let (a, b) = (run(0.0), run(WEEK));
    assert_eq!(a.len(), b.len());
    let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(y.abs()).max(1e-300);
    let mut worst = 0.0f64;
    for (ha, hb) in a.iter().zip(&b) {
        assert_eq!(ha.active, hb.active, "at t = {}", ha.stamp);
        assert_eq!(ha.held, hb.held, "at t = {}", ha.stamp);
        assert!((hb.stamp - WEEK - ha.stamp).abs() < 1e-9);
        for (ga, gb) in ha.gains.iter().zip(&hb.gains) {
            worst = worst.max(rel(*ga, *gb));
        }
        for (ra, rb) in ha.residues.iter().zip(&hb.residues) {
            worst = worst.max(rel(*ra, *rb));
        }
    }
    assert!(
        worst <= 1e-6,
        "gains or residues differ by {worst:e} relative"
    );
}

/// A motion looped back to its start posture (the bench's and `simulate
/// --loop`'s, without the pause) jumps in joint angle: the window restarts
/// there, and its smoothing is chosen from the noise over the most values
/// seen, not from the few samples after the restart of which a fifth are
/// the jump's third differences (noise-free 2b at 200 Hz: half-width 1;
/// without that, the restarted windows took up to 9).
#[test]
fn a_loop_back_to_the_start_posture_keeps_the_smoothing() {
    let robot = Robot::hrp2();
    let pool = Pool::humanoid(&robot.model).unwrap();
    let (sc, sim) = paper_motion(&robot, &pool, "2b");
    let period = sc.header.duration + sc.header.dt;
    let mut s = stream(&robot);
    let mut widths = vec![Vec::new(); 3];
    for (k, w) in widths.iter_mut().enumerate() {
        for (t, q) in sim.times.iter().zip(&sim.q) {
            s.push(k as f64 * period + t, q).unwrap();
            if s.half_width() > 0 {
                w.push(s.half_width());
            }
        }
    }
    assert!(s.switches() >= 2, "the loops restart the window");
    let first = *widths[0].iter().max().expect("a smoothing");
    for (k, w) in widths.iter().enumerate().skip(1) {
        let most = *w.iter().max().expect("a smoothing");
        assert!(
            most <= first,
            "loop {k}: half-width up to {most}, against {first} in the first"
        );
    }
}

/// Phase `phase` of random sequence `index` (seed 1) under `sigma` rad of
/// joint noise, recognised with the shipped pool's gaze scene point
/// removed (the stream estimates it, `src/window/gaze.rs`), and the angle
/// (rad) between the estimated point and the pool's, seen from the gaze's
/// camera at the last sample.
fn random_phase_gaze_unknown(index: usize, phase: usize, sigma: f64) -> (Option<(f64, f64)>, f64) {
    let (robot, sim) = noisy_random_sequence(index, sigma);
    let pool = Pool::humanoid(&robot.model).unwrap();
    let text = revctl::task::HUMANOID_POOL.replace("point = \"object\"\n", "");
    assert_ne!(
        text,
        revctl::task::HUMANOID_POOL,
        "the gaze's point removed"
    );
    let unknown = Pool::from_toml(&text, &robot.model).unwrap();
    let gaze = unknown.tasks.iter().position(|t| t.name == "gaze").unwrap();
    assert!(!unknown.tasks[gaze].point_known);
    let camera = unknown.tasks[gaze].frames()[0];
    let mut s = Stream::new(robot.model.clone(), unknown, StreamSettings::default());
    let mut hyps = Vec::new();
    for (t, q) in sim.times.iter().zip(&sim.q) {
        hyps.extend(s.push(*t, q).unwrap());
    }
    let (_, point) = s
        .gaze_points()
        .into_iter()
        .find(|&(t, _)| t == gaze)
        .expect("an estimate");
    let truth = pool.scene["object"];
    let mut data = revctl::model::Data::new(&robot.model);
    let last = sim.q.last().unwrap();
    let eye = revctl::model::forward_kinematics(&robot.model, &mut data, last)
        .unwrap()
        .frame_placement(camera);
    let angle = (point - eye.translation).angle(&(truth - eye.translation));
    (phase_of(&s, &hyps, &sim, phase), angle)
}

/// A Gaze whose pool gives no scene point is scored at a point the
/// stream estimates from its window (`src/window/gaze.rs`); with the
/// pool's placeholder instead, `evaluate --live --gaze-unknown` was right
/// 68 % of the time clean and 75 % at 1 mrad on the 20 random sequences
/// (98.8 and 95.4 % with the point known). Random sequence 0 brings the
/// gaze in at 4.5 s (right after 135 and 180 ms, clean and 1 mrad);
/// random sequence 8 starts with it and holds it converged while the chest
/// joins at 1.85 s and the left hand at 4 s: a held Gaze keeps its point
/// still in the image while the camera moves, and the estimate stays.
/// The point is seen along the camera's axis (within 0.02 rad of the
/// pool's); its depth is the least determined coordinate.
#[test]
fn a_gaze_without_scene_point_is_found_and_its_point_estimated() {
    for (index, phase, delay) in [(0, 2, 0.2), (8, 1, 0.15), (8, 2, 0.15)] {
        for sigma in [0.0, 1e-3] {
            let (found, angle) = random_phase_gaze_unknown(index, phase, sigma);
            let what = format!("random {index} phase {phase} at {sigma} rad");
            eprintln!("{what}: point {angle:.4} rad from the pool's");
            assert_phase(found, &what, delay, 0.95);
            assert!(angle < 0.02, "{what}: point {angle} rad off");
        }
    }
}
