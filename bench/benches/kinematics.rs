//! Per-configuration kinematics, criterion: `cargo bench -p revctl-bench --bench kinematics`.
//!
//! Groups (one bench per robot in each; see bench/README.md):
//! - `fk_frames`: forward kinematics + the world placement of every frame;
//! - `jacobians`: forward kinematics + the Jacobians of the 7 task frames;
//! - `total`: forward kinematics + every frame placement + the task-frame
//!   Jacobians + CoM + CoM Jacobian.
//!
//! Robots: the shipped humanoid, and Talos when its URDF is found
//! (`REVCTL_TALOS_URDF`, or the reference venv's example-robot-data).
//! Each iteration takes the next of 64 random configurations.

use criterion::{criterion_group, criterion_main, Criterion};
use revctl_bench::{Buffers, Workload};

type Kernel = fn(&Workload, &mut Buffers, &[f64]);

fn kinematics(c: &mut Criterion) {
    let workloads = Workload::all();
    let groups: [(&str, Kernel); 3] = [
        ("fk_frames", Workload::fk_frames),
        ("jacobians", Workload::jacobians),
        ("total", Workload::total),
    ];
    for (group, kernel) in groups {
        let mut g = c.benchmark_group(group);
        for w in &workloads {
            let mut buf = w.buffers();
            let mut k = 0usize;
            g.bench_function(w.name.as_str(), |b| {
                b.iter(|| {
                    k = k.wrapping_add(1);
                    kernel(w, &mut buf, w.q(k));
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
