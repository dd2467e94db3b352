//! Shared pieces of the revctl benchmarks: the robots and frames measured,
//! the pools of random configurations, and the per-configuration workloads
//! timed both by the criterion bench (`benches/kinematics.rs`) and by
//! `revctl-bench compare-pinocchio`; the latency harness (`live`, `engine`,
//! `stats`) and the scaling sweeps' robots, pools and motions (`pools`,
//! `motion`). What each number measures is described in `bench/README.md`.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use anyhow::{bail, Context, Result};
use nalgebra::{Matrix3xX, Matrix6xX};
use revctl::model::{forward_kinematics, random_configuration, Data, FrameId, Model, Se3};
use revctl::robot::Robot;
use revctl::task::HUMANOID_POOL;

use crate::pools::{pool_frames, TALOS_POOL};

/// Number of distinct random configurations a workload cycles through, so
/// that the same few inputs staying in cache do not flatter the timings.
pub const POOL_SIZE: usize = 64;

/// Talos' URDF, relative to a `sys.path` entry of the reference venv.
const TALOS_SUBPATH: &str =
    "cmeel.prefix/share/example-robot-data/robots/talos_data/robots/talos_reduced.urdf";

/// The repository root (the bench package lives in `bench/`).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("bench/ has a parent")
        .to_path_buf()
}

/// The Python of the Pinocchio reference venv: `$REVCTL_PYTHON` if set,
/// otherwise the venv created (or reused) by `scripts/setup-venv.sh`, which
/// is run at most once per process.
pub fn reference_python() -> Result<PathBuf> {
    static PYTHON: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    PYTHON
        .get_or_init(|| find_reference_python().map_err(|e| format!("{e:#}")))
        .clone()
        .map_err(anyhow::Error::msg)
}

fn find_reference_python() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("REVCTL_PYTHON").filter(|p| !p.is_empty()) {
        return Ok(PathBuf::from(p));
    }
    let script = repo_root().join("scripts").join("setup-venv.sh");
    let out = Command::new("bash")
        .arg(&script)
        .stderr(std::process::Stdio::inherit())
        .output()
        .with_context(|| format!("cannot run {}", script.display()))?;
    if !out.status.success() {
        bail!("{} failed ({})", script.display(), out.status);
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let venv = stdout
        .lines()
        .last()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .with_context(|| format!("{} printed no venv path", script.display()))?;
    Ok(Path::new(venv).join("bin").join("python"))
}

/// Talos' URDF: `$REVCTL_TALOS_URDF`, or found on the reference venv's `sys.path`.
pub fn talos_urdf() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("REVCTL_TALOS_URDF").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if !p.is_file() {
            bail!("REVCTL_TALOS_URDF={}: no such file", p.display());
        }
        return Ok(p);
    }
    let python = reference_python()?;
    let code = format!(
        "import os, sys\n\
         for e in sys.path:\n    \
             c = os.path.join(e or '.', {TALOS_SUBPATH:?})\n    \
             if os.path.isfile(c):\n        \
                 print(c)\n        \
                 sys.exit(0)\n\
         sys.exit(1)\n"
    );
    let out = Command::new(&python)
        .arg("-c")
        .arg(code)
        .output()
        .with_context(|| format!("cannot run {}", python.display()))?;
    if !out.status.success() {
        bail!(
            "{}: no {TALOS_SUBPATH} on its sys.path (is example-robot-data installed?)",
            python.display()
        );
    }
    Ok(PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
}

/// SplitMix64: a small, seeded, dependency-free source of uniform numbers.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next uniform number in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A robot, the frames whose Jacobians are computed, and a pool of random
/// configurations to cycle through.
#[derive(Debug, Clone)]
pub struct Workload {
    /// Short name (`hrp2`, `talos`), as in `scripts/pinocchio_timing.py`.
    pub name: String,
    /// The model.
    pub model: Model,
    /// The task frames.
    pub frames: Vec<FrameId>,
    /// [`POOL_SIZE`] random configurations.
    pub pool: Vec<Vec<f64>>,
}

/// Per-thread output buffers of a workload: what one configuration yields.
#[derive(Debug, Clone)]
pub struct Buffers {
    data: Data,
    /// World placement of every frame of the model.
    placements: Vec<Se3>,
    /// One 6×nv Jacobian per task frame.
    jacobians: Vec<Matrix6xX<f64>>,
    /// The 3×nv CoM Jacobian.
    com_jacobian: Matrix3xX<f64>,
}

impl Workload {
    /// A workload on `model` with the named frames.
    pub fn new(name: &str, model: Model, frames: &[impl AsRef<str>]) -> Result<Workload> {
        let frames = frames
            .iter()
            .map(|f| model.frame_id(f.as_ref()))
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("robot {name}"))?;
        let mut rng = SplitMix64::new(0x5eed_0000 + name.len() as u64);
        let pool = (0..POOL_SIZE)
            .map(|_| random_configuration(&model, 3.0, &mut || rng.uniform()))
            .collect();
        Ok(Workload {
            name: name.to_owned(),
            model,
            frames,
            pool,
        })
    }

    /// The shipped humanoid with its task frames.
    pub fn hrp2() -> Workload {
        Workload::new("hrp2", Robot::hrp2().model, &pool_frames(HUMANOID_POOL))
            .expect("hrp2 has its pool's frames")
    }

    /// Talos with its task frames, from the URDF found by [`talos_urdf`].
    pub fn talos() -> Result<Workload> {
        let path = talos_urdf()?;
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let robot = Robot::from_urdf(&text, true).with_context(|| format!("{}", path.display()))?;
        Workload::new("talos", robot.model, &pool_frames(TALOS_POOL))
    }

    /// The shipped humanoid, and Talos when its URDF can be found (otherwise
    /// a note on stderr says why it is skipped).
    pub fn all() -> Vec<Workload> {
        let mut out = vec![Workload::hrp2()];
        match Workload::talos() {
            Ok(w) => out.push(w),
            Err(e) => eprintln!("note: Talos skipped: {e:#}"),
        }
        out
    }

    /// Fresh output buffers for this workload.
    pub fn buffers(&self) -> Buffers {
        let nv = self.model.nv;
        Buffers {
            data: Data::new(&self.model),
            placements: vec![Se3::identity(); self.model.frames.len()],
            jacobians: vec![Matrix6xX::zeros(nv); self.frames.len()],
            com_jacobian: Matrix3xX::zeros(nv),
        }
    }

    /// Configuration `k` of the pool, cyclically.
    pub fn q(&self, k: usize) -> &[f64] {
        &self.pool[k % self.pool.len()]
    }

    /// `fk_frames`: forward kinematics + the world placement of every frame
    /// of the model (as Pinocchio's `framesForwardKinematics`).
    pub fn fk_frames(&self, buf: &mut Buffers, q: &[f64]) {
        let kin = forward_kinematics(&self.model, &mut buf.data, q).expect("valid configuration");
        for (i, m) in buf.placements.iter_mut().enumerate() {
            *m = kin.frame_placement(FrameId(i));
        }
        black_box(&buf.placements);
    }

    /// `jacobians`: forward kinematics + the Jacobian of each task frame.
    pub fn jacobians(&self, buf: &mut Buffers, q: &[f64]) {
        let kin = forward_kinematics(&self.model, &mut buf.data, q).expect("valid configuration");
        for (id, j) in self.frames.iter().zip(&mut buf.jacobians) {
            kin.frame_jacobian(*id, j);
        }
        black_box(&buf.jacobians);
    }

    /// `total`: forward kinematics + every frame placement + the task-frame
    /// Jacobians + CoM + CoM Jacobian: everything one sample needs.
    pub fn total(&self, buf: &mut Buffers, q: &[f64]) {
        let kin = forward_kinematics(&self.model, &mut buf.data, q).expect("valid configuration");
        for (i, m) in buf.placements.iter_mut().enumerate() {
            *m = kin.frame_placement(FrameId(i));
        }
        for (id, j) in self.frames.iter().zip(&mut buf.jacobians) {
            kin.frame_jacobian(*id, j);
        }
        black_box(kin.com());
        kin.com_jacobian(&mut buf.com_jacobian);
        black_box(&buf.placements);
        black_box(&buf.jacobians);
        black_box(&buf.com_jacobian);
    }
}

pub mod engine;
pub mod live;
pub mod machine;
pub mod motion;
pub mod pools;
pub mod recognize_fixture;
pub mod stats;
